// Expected: an argument that is not a layer spec.
#include "dvs/layers/conv.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/max_unpool.hpp"
#include "dvs/layers/relu.hpp"
#include "dvs/net/sequential.hpp"
#ifdef DVS_EXPECT_OK
using Net = dvs::Sequential<dvs::Input<2, 4, 4, 4>, dvs::ReLU>;
#else
using Net = dvs::Sequential<dvs::Input<2, 4, 4, 4>, dvs::ReLU, int>;
#endif
int main() { return static_cast<int>(Net::out_shape::size % 2); }

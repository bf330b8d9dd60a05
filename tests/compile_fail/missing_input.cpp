// Expected: Sequential must start with Input<C,D,H,W>.
#include "dvs/layers/conv.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/max_unpool.hpp"
#include "dvs/layers/relu.hpp"
#include "dvs/net/sequential.hpp"
#ifdef DVS_EXPECT_OK
using Net = dvs::Sequential<dvs::Input<1, 8, 8, 8>, dvs::Conv<8, 3>>;
#else
using Net = dvs::Sequential<dvs::Conv<8, 3>, dvs::Conv<8, 3>>;
#endif
int main() { return static_cast<int>(Net::out_shape::size % 2); }

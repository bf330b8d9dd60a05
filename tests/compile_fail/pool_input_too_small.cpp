// Expected: MaxPool<2> at position 2 gets a 1-voxel input.
#include "dvs/layers/conv.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/max_unpool.hpp"
#include "dvs/layers/relu.hpp"
#include "dvs/net/sequential.hpp"
#ifdef DVS_EXPECT_OK
using Net = dvs::Sequential<dvs::Input<4, 6, 6, 6>, dvs::MaxPool<2>, dvs::MaxPool<2>>;
#else
using Net = dvs::Sequential<dvs::Input<4, 6, 6, 6>, dvs::MaxPool<4>, dvs::MaxPool<2>>;
#endif
int main() { return static_cast<int>(Net::out_shape::size % 2); }

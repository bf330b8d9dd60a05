// Expected: Conv<8,3> at position 4 gets a 2-voxel input (6 -> 4 -> 2 after three convs... the
// fourth cannot fit a 3-voxel kernel).
#include "dvs/layers/conv.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/max_unpool.hpp"
#include "dvs/layers/relu.hpp"
#include "dvs/net/sequential.hpp"
#ifdef DVS_EXPECT_OK
using Net = dvs::Sequential<dvs::Input<1, 8, 8, 8>, dvs::Conv<8, 3>, dvs::Conv<8, 3>, dvs::Conv<8, 3>>;
#else
using Net = dvs::Sequential<dvs::Input<1, 8, 8, 8>, dvs::Conv<8, 3>, dvs::Conv<8, 3>, dvs::Conv<8, 3>, dvs::Conv<8, 3>>;
#endif
int main() { return static_cast<int>(Net::num_params % 2); }

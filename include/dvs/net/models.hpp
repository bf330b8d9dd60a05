#pragma once
/// \file
/// Ready-made models: the paper's MS_K DeepVoxScene (MS1_DVS, MS3_DVS, MSK_DVS) and VoxNet.
///
/// DVSExtractor (per scale, the paper's network exactly): Conv(32,3) Conv(32,3) MaxPool(2)
/// Conv(64,3) Conv(64,3) MaxPool(2) FC(1024), each Conv and the FC followed by BatchNorm -> PReLU
/// -> SE(r = 16). Grid 32^3 -> 30 -> 28 -> 14 -> 12 -> 10 -> 5; 64 x 5^3 = 8000 -> 1024.
/// Its template arguments shrink it for tests (same layer types, same combinators).
#include <array>
#include <string_view>

#include "dvs/layers/batch_norm.hpp"
#include "dvs/layers/conv.hpp"
#include "dvs/layers/fc.hpp"
#include "dvs/layers/leaky_relu.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/prelu.hpp"
#include "dvs/layers/relu.hpp"
#include "dvs/layers/se.hpp"
#include "dvs/net/multi_scale.hpp"
#include "dvs/net/sequential.hpp"

namespace dvs {

template <index_t Grid = 32, index_t C1 = 32, index_t C2 = 32, index_t C3 = 64, index_t C4 = 64, index_t F = 1024,
          index_t R = 16>
using DVSExtractor = Sequential<Input<1, Grid, Grid, Grid>,                     //
                                Conv<C1, 3>, BatchNorm, PReLU, SE<R>,           // block1
                                Conv<C2, 3>, BatchNorm, PReLU, SE<R>,           // block2
                                MaxPool<2>,                                     //
                                Conv<C3, 3>, BatchNorm, PReLU, SE<R>,           // block3
                                Conv<C4, 3>, BatchNorm, PReLU, SE<R>,           // block4
                                MaxPool<2>,                                     //
                                FC<F>, BatchNorm, PReLU, SE<R>>;                // block5

/// MS_K DeepVoxScene with K scales; the class count is given to Network at run time; voxel sizes
/// are set in Network::info().
template <index_t K, class Extractor = DVSExtractor<>>
struct MSK_DVS : MultiScale<K, Extractor> {
  static constexpr std::string_view model_type = "MSK_DVS";
};

/// One scale, 10 cm voxels (BasicMS1_DVS<Extractor>: the same with a smaller extractor, for tests).
template <class Extractor>
struct BasicMS1_DVS : MultiScale<1, Extractor> {
  static constexpr std::string_view model_type = "MS1_DVS";
  static constexpr std::array<double, 1> default_voxel_sizes{0.10};
};
using MS1_DVS = BasicMS1_DVS<DVSExtractor<>>;

/// Three scales, 5, 10 and 15 cm voxels.
template <class Extractor>
struct BasicMS3_DVS : MultiScale<3, Extractor> {
  static constexpr std::string_view model_type = "MS3_DVS";
  static constexpr std::array<double, 3> default_voxel_sizes{0.05, 0.10, 0.15};
};
using MS3_DVS = BasicMS3_DVS<DVSExtractor<>>;

/// VoxNet's layers before its classifier: Conv(C,5,2) LeakyReLU(0.1) Conv(C,3) LeakyReLU(0.1)
/// MaxPool(2) FC(Hidden) ReLU.
template <index_t Grid = 32, index_t C = 32, index_t Hidden = 128>
using VoxNetBody = Sequential<Input<1, Grid, Grid, Grid>, Conv<C, 5, 2>, LeakyReLU<0.1f>, Conv<C, 3>, LeakyReLU<0.1f>,
                              MaxPool<2>, FC<Hidden>, ReLU>;

/// VoxNet (Maturana & Scherer 2015): VoxNetBody then FC(classes), on one grid (32^3 and 10 cm
/// voxels by default); its tensors keep the names of one chain (block1 ... block4).
template <index_t Grid = 32, index_t C = 32, index_t Hidden = 128>
struct BasicVoxNet : MultiScale<1, VoxNetBody<Grid, C, Hidden>, SequentialNames> {
  static constexpr std::string_view model_type = "VoxNet";
  static constexpr std::array<double, 1> default_voxel_sizes{0.10};
};
using VoxNet = BasicVoxNet<>;

}  // namespace dvs

#ifdef DVS_PREBUILT_MODELS
#include "dvs/net/prebuilt_models.hpp"
#endif

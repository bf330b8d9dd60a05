#pragma once
// Small networks built from the same layer types and combinators as the paper's, matching the
// PyTorch fixtures net_tiny_*.safetensors (tools/torch_reference.py).
#include "dvs/net/models.hpp"
#include "dvs/net/network.hpp"

namespace dvs::test {
using TinyExtractor = DVSExtractor<20, 4, 4, 8, 8, 16, 2>;  // 20 -> 18 -> 16 -> 8 -> 6 -> 4 -> 2; 64 -> 16
using TinyMS2 = MSK_DVS<2, TinyExtractor>;
using TinyMS1 = BasicMS1_DVS<TinyExtractor>;
using TinyVoxNet = BasicVoxNet<16, 8, 16>;  // 16 -> 6 -> 4 -> 2; 64 -> 16 -> classes
/// The fixtures' class count (net_tiny_*.safetensors).
inline constexpr index_t tiny_classes = 3;
}  // namespace dvs::test

// Compiled once, in tiny_models.cpp, for every test file that runs them (see prebuilt_models.hpp).
namespace dvs {
extern template struct ArchitecturePasses<test::TinyMS2>;
extern template struct ArchitecturePasses<test::TinyMS1>;
extern template struct ArchitecturePasses<test::TinyVoxNet>;
}  // namespace dvs

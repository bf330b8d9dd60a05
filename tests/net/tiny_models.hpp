#pragma once
// Small networks built from the same layer types and combinators as the paper's, matching the
// PyTorch fixtures net_tiny_*.safetensors (tools/torch_reference.py).
#include "dvs/net/models.hpp"

namespace dvs::test {
using TinyExtractor = DVSExtractor<20, 4, 4, 8, 8, 16, 2>;  // 20 -> 18 -> 16 -> 8 -> 6 -> 4 -> 2; 64 -> 16
using TinyMS2 = MSK_DVS<2, 3, TinyExtractor>;
using TinyMS1 = MS1_DVS<3, TinyExtractor>;
using TinyVoxNet = VoxNet<3, 16, 8, 16>;  // 16 -> 6 -> 4 -> 2; 64 -> 16 -> 3
}  // namespace dvs::test

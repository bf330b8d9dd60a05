// MS3_DVS and MS1_DVS share their extractor type, so one file compiles both sets of passes
// and the extractor's kernels once (dvs/net/prebuilt_models.hpp).
#include "dvs/net/prebuilt_models.hpp"

namespace dvs {
template struct ArchitecturePasses<MS3_DVS>;
template struct ArchitecturePasses<MS1_DVS>;
}  // namespace dvs

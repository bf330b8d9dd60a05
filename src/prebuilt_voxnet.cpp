// VoxNet's passes, in a file of their own so a parallel build compiles them beside MS_DVS's.
#include "dvs/net/prebuilt_models.hpp"

namespace dvs {
template struct ArchitecturePasses<VoxNet>;
}  // namespace dvs

#pragma once
/// \file
/// Opt-in shorter builds: declares the ready-made models' forward and backward passes
/// (ArchitecturePasses of MS3_DVS, MS1_DVS and VoxNet) as compiled once, in the
/// dvs_prebuilt library, so the files that include this header do not instantiate them
/// again. Those passes are most of the compile time of any file that uses a full-size model
/// (25-40 s of it at -O3). The library stays header-only for everyone else: without this header
/// (and without linking dvs_prebuilt) every file instantiates what it uses.
///
/// Linking dvs_prebuilt defines DVS_PREBUILT_MODELS, and models.hpp then includes this
/// header; the library must be compiled with the same flags (-march, DVS_ENABLE_ASSERT) as the
/// program, which the CMake target sees to for the project's own programs.
#include "dvs/net/models.hpp"
#include "dvs/net/network.hpp"

namespace dvs {

extern template struct ArchitecturePasses<MS3_DVS>;
extern template struct ArchitecturePasses<MS1_DVS>;
extern template struct ArchitecturePasses<VoxNet>;

}  // namespace dvs

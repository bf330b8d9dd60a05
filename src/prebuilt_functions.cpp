// The library's non-template functions, compiled once for every program and test of the project
// (dvs/core/linkage.hpp): CMake defines DVS_DEFINE_PREBUILT_FUNCTIONS for this file alone, so it
// is the one that sees their bodies.
#include "dvs/library_functions.hpp"

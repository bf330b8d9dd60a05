#pragma once
/// \file
/// Where the library's non-template functions are compiled.
///
/// dvs is header-only by default: every function is `inline`, defined in its header, and each
/// file that calls one compiles it again (at -O3, ~3 s a file for the readers, writers and
/// metrics that a program links, plus the templates their bodies name). A project that builds
/// many programs can compile them once instead: it defines `DVS_PREBUILT_FUNCTIONS` for every
/// file, and compiles one file that also defines `DVS_DEFINE_PREBUILT_FUNCTIONS` and includes
/// dvs/library_functions.hpp (this project's dvs_prebuilt library does both, in
/// src/prebuilt_functions.cpp; tests/consumer/project shows it for an installed dvs). The headers
/// then declare those functions, and only that file sees their bodies.
///
/// In a header, a non-template function reads
///
///     DVS_INLINE PointCloud read_ply(const std::string& path, const PlyReadOptions& options = {});
///     #if DVS_BODIES
///     DVS_INLINE PointCloud read_ply(const std::string& path, const PlyReadOptions& options) { ... }
///     #endif
///
/// Small functions that hot loops call stay plain `inline` in both modes.
#if defined(DVS_PREBUILT_FUNCTIONS)
#define DVS_INLINE
#if defined(DVS_DEFINE_PREBUILT_FUNCTIONS)
#define DVS_BODIES 1
#else
#define DVS_BODIES 0
#endif
#else
#define DVS_INLINE inline
#define DVS_BODIES 1
#endif

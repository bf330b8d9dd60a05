#pragma once
/// \file
/// synthesize_street(): the built-in synthetic street, a labelled mobile-laser-scanning cloud
/// with known truth that needs no download. See docs/synthetic_street.md.
///
///     dvs::StreetConfig config = dvs::StreetConfig::small();
///     config.seed = 7;
///     dvs::PointCloud cloud = dvs::synthesize_street(config);  // labels: dvs::StreetClass ids
///
/// The result is deterministic for a config (thread count included or not). Coordinates are
/// metres, x along the street from 0 to config.length, y across (0 = road crown), z up
/// (0 = crown height); with config.utm_offset they are shifted by config.utm_origin, which is
/// also the cloud's offset.
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/synth/build_street_scene.hpp"
#include "dvs/synth/mls_scanner.hpp"
#include "dvs/synth/street_class.hpp"
#include "dvs/synth/street_config.hpp"

namespace dvs {

/// Scans `scene` with the scanner of `config` (same seed, threads and offset handling as
/// synthesize_street); for callers that keep the scene to compare points with the geometry.
DVS_INLINE PointCloud scan_street(const StreetScene& scene, const StreetConfig& config);
#if DVS_BODIES
DVS_INLINE PointCloud scan_street(const StreetScene& scene, const StreetConfig& config) {
  PointCloud cloud = MlsScanner(config.scanner).scan(scene, config.seed, config.threads);
  if (config.utm_offset) {
    const auto& o = config.utm_origin;
    for (auto& v : cloud.x) v += o[0];
    for (auto& v : cloud.y) v += o[1];
    for (auto& v : cloud.z) v += o[2];
    cloud.offset = o;
  }
  return cloud;
}
#endif  // DVS_BODIES

/// Builds the street of `config` and scans it.
inline PointCloud synthesize_street(const StreetConfig& config) {
  return scan_street(build_street_scene(config), config);
}

}  // namespace dvs

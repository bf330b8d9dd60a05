#pragma once
/// \file
/// MlsScanner: simulates a mobile laser scanner (2D profile scanner on a moving car) over a
/// StreetScene and returns the labelled points.
///
/// Ray k of profile l leaves the sensor at time (l + k/n) / line_rate, from the position the
/// sensor has reached then (so a profile is a slight helix, as on a real system), in direction
/// angle 2*pi*k/n of the scan plane (0 = to the right of the lateral axis, then upwards). The
/// nearest hit wins (occlusion); hits nearer than min_range or farther than max_range are lost,
/// as is each return with probability `dropout`. The range gets Gaussian noise, the point takes
/// the label of the primitive hit. Attributes: "intensity" in [0, 1] (the primitive's
/// reflectance times a Lambert-like term 0.25 + 0.75 cos(incidence), fading with range, plus a
/// little noise) and "gps_time" (seconds since the first profile).
///
/// Profiles are independent: each draws from its own random stream (seed, profile index) and
/// threads take chunks of profiles, so the cloud is identical for any thread count. Points come
/// in acquisition order.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <thread>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/core/random.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/synth/scanner_config.hpp"
#include "dvs/synth/street_scene.hpp"

namespace dvs {

class MlsScanner {
 public:
  explicit MlsScanner(const ScannerConfig& config);

  const ScannerConfig& config() const { return cfg_; }

  /// Rays per profile (one full turn).
  index_t rays_per_line() const { return std::max<index_t>(4, std::lround(360.0 / cfg_.angular_step_deg)); }

  /// Profiles over the trajectory of `scene` (start_x to end_x, or to the street's end).
  index_t line_count(const StreetScene& scene) const {
    const double end = cfg_.end_x < 0 ? scene.length() : cfg_.end_x;
    if (end <= cfg_.start_x) return 0;
    return static_cast<index_t>(std::floor((end - cfg_.start_x) / cfg_.speed * cfg_.line_rate)) + 1;
  }

  /// Scans `scene`; `threads` = 0 uses one per hardware thread.
  PointCloud scan(const StreetScene& scene, std::uint64_t seed, int threads = 0) const;

 private:
  struct Chunk {
    std::vector<double> x, y, z;
    std::vector<std::int32_t> label;
    std::vector<float> intensity, time;
  };

  void scan_line(const StreetScene& scene, std::uint64_t seed, index_t line, StreetScene::RayQuery& query,
                 Chunk& out) const;

  ScannerConfig cfg_;
};

#if DVS_BODIES
DVS_INLINE MlsScanner::MlsScanner(const ScannerConfig& config) : cfg_(config) {
  const char* where = "MlsScanner";
  if (!(cfg_.line_rate > 0)) fail(where, "line rate must be positive");
  if (!(cfg_.angular_step_deg > 0 && cfg_.angular_step_deg <= 90)) fail(where, "angular step must be in (0, 90] degrees");
  if (!(cfg_.speed > 0)) fail(where, "speed must be positive");
  if (!(cfg_.min_range >= 0 && cfg_.max_range > cfg_.min_range)) fail(where, "need 0 <= min_range < max_range");
  if (!(cfg_.range_noise >= 0)) fail(where, "range noise must be non-negative");
  if (!(cfg_.dropout >= 0 && cfg_.dropout < 1)) fail(where, "dropout must be in [0, 1)");
}

DVS_INLINE PointCloud MlsScanner::scan(const StreetScene& scene, std::uint64_t seed, int threads) const {
  const index_t lines = line_count(scene);
  constexpr index_t chunk_lines = 8;
  const index_t chunks = (lines + chunk_lines - 1) / chunk_lines;
  std::vector<Chunk> results(static_cast<std::size_t>(chunks));
  std::atomic<index_t> next{0};
  auto work = [&] {
    StreetScene::RayQuery query(scene);
    for (index_t c; (c = next.fetch_add(1)) < chunks;) {
      auto& out = results[static_cast<std::size_t>(c)];
      for (index_t l = c * chunk_lines; l < std::min(lines, (c + 1) * chunk_lines); ++l)
        scan_line(scene, seed, l, query, out);
    }
  };
  int n = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  n = static_cast<int>(std::min<index_t>(n, std::max<index_t>(1, chunks)));
  if (n == 1) {
    work();
  } else {
    std::vector<std::jthread> pool;
    for (int i = 0; i < n; ++i) pool.emplace_back(work);
  }
  index_t total = 0;
  for (const auto& r : results) total += static_cast<index_t>(r.label.size());
  PointCloud cloud;
  cloud.reserve(total);
  cloud.labels.reserve(static_cast<std::size_t>(total));
  std::vector<float> intensity, time;
  intensity.reserve(static_cast<std::size_t>(total));
  time.reserve(static_cast<std::size_t>(total));
  for (auto& r : results) {
    cloud.x.insert(cloud.x.end(), r.x.begin(), r.x.end());
    cloud.y.insert(cloud.y.end(), r.y.begin(), r.y.end());
    cloud.z.insert(cloud.z.end(), r.z.begin(), r.z.end());
    cloud.labels.insert(cloud.labels.end(), r.label.begin(), r.label.end());
    intensity.insert(intensity.end(), r.intensity.begin(), r.intensity.end());
    time.insert(time.end(), r.time.begin(), r.time.end());
    r = Chunk{};
  }
  cloud.set_attribute("intensity", std::move(intensity));
  cloud.set_attribute("gps_time", std::move(time));
  return cloud;
}

DVS_INLINE void MlsScanner::scan_line(const StreetScene& scene, std::uint64_t seed, index_t line, StreetScene::RayQuery& query,
                                      Chunk& out) const {
  using synth_detail::V3;
  Rng rng(synth_detail::mix64(seed * 0x9E3779B97F4A7C15ULL ^ (static_cast<std::uint64_t>(line) + 0x632BE59BD9B4E019ULL)));
  const index_t n = rays_per_line();
  const double yaw = cfg_.yaw_tilt_deg * std::numbers::pi / 180.0;
  const V3 lateral{-std::sin(yaw), std::cos(yaw), 0.0}, up{0.0, 0.0, 1.0};
  const double z0 = scene.profile().ground_height(cfg_.track_y) + cfg_.height;
  const auto& prims = scene.primitives();
  for (index_t k = 0; k < n; ++k) {
    const double time = (static_cast<double>(line) + static_cast<double>(k) / static_cast<double>(n)) / cfg_.line_rate;
    const double angle = 2.0 * std::numbers::pi * static_cast<double>(k) / static_cast<double>(n);
    const SceneRay ray({cfg_.start_x + cfg_.speed * time, cfg_.track_y, z0},
                       std::cos(angle) * lateral + std::sin(angle) * up);
    SceneHit hit;
    index_t p = -1;
    if (!scene.intersect(ray, cfg_.min_range, cfg_.max_range, hit, p, query)) continue;
    if (cfg_.dropout > 0 && rng.bernoulli(cfg_.dropout)) continue;
    const double range = hit.t + cfg_.range_noise * rng.normal();
    const V3 q = ray.origin + range * ray.dir;
    const auto& prim = prims[static_cast<std::size_t>(p)];
    const double incidence = std::abs(synth_detail::dot(hit.normal, ray.dir));
    const double fade = 1.0 / (1.0 + (hit.t / 40.0) * (hit.t / 40.0));
    const double value = prim.reflectance * (0.25 + 0.75 * incidence) * fade + 0.01 * rng.normal();
    out.x.push_back(q.x);
    out.y.push_back(q.y);
    out.z.push_back(q.z);
    out.label.push_back(prim.label);
    out.intensity.push_back(static_cast<float>(std::clamp(value, 0.0, 1.0)));
    out.time.push_back(static_cast<float>(time));
  }
}
#endif  // DVS_BODIES

}  // namespace dvs

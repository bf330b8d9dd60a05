#pragma once
/// \file
/// Augment: the paper's training-time perturbations of one neighbourhood, given relative to its
/// centre point (the centre is the origin, z is up). Each step is switchable and configurable;
/// every draw comes from the caller's Rng, so (config, rng state, input) fixes the output.
///
/// Mixing in a second neighbourhood (AugmentConfig::mix_probability) needs the cloud: the Voxelizer
/// does it, before these steps.
///
/// Order (each step only if enabled): thin the points to a lower density (sparsify, off by default:
/// not the paper's); remove a uniform fraction in [0, max_remove] of the points;
/// flip x, flip y (each with flip_probability); rotate about z by a uniform angle in [0, 2 pi);
/// scale by a uniform factor in [scale_min, scale_max]; add Gaussian noise (sigma) to every
/// coordinate; insert a uniform fraction in [0, max_insert] (of the count after thinning) of points uniform
/// in the cube of the given half-size. Insertion comes last so the added clutter is uniform in the
/// final frame. Removal reorders the points (swap with the last); callers never rely on order.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/core/random.hpp"

namespace dvs {

/// Switches and ranges of augment(); the defaults are the paper's.
struct AugmentConfig {
  bool flip = true;
  double flip_probability = 0.5;
  bool rotate = true;
  bool scale = true;
  double scale_min = 0.95;
  double scale_max = 1.05;
  bool remove = true;
  double max_remove_fraction = 0.05;
  bool insert = true;
  double max_insert_fraction = 0.05;
  bool noise = true;
  double noise_sigma = 0.01;  ///< metres
  /// With probability sparsify_probability, keep a random subset of the points whose share is drawn
  /// log-uniformly in [sparsify_min_keep, 1]: the same surfaces as a scanner sees them from farther
  /// away. Why: far from the scanner the ground of a mobile scan thins to a few scan lines a metre
  /// apart, which a network trained at close-range density alone takes for wires (measured on
  /// Oakland 3-D: docs/results.md). Log-uniform, so a tenth of the density is drawn as often as a
  /// third.
  bool sparsify = false;
  double sparsify_probability = 0.5;
  double sparsify_min_keep = 0.1;
  /// With probability mix_probability (0: off, the default; not the paper's), the Voxelizer adds to
  /// a training neighbourhood the points around another point of the training cloud, drawn
  /// uniformly, turned by a uniform angle about z and centred where the sample's centre is, less
  /// those within mix_clear_radius metres of it so the centre's own shape stays its own; the other
  /// steps then apply to both together. Why: a class met only in one context is learned with that
  /// context; on Oakland 3-D the scoring files' wires run within a grid's reach of tree crowns
  /// where no training wire does (docs/results.md). Out-of-context mixing as in Mix3D (Nekrasov et
  /// al., 3DV 2021), which mixes whole scenes; here the label is the centre's alone.
  double mix_probability = 0.0;
  double mix_clear_radius = 0.25;

  /// Every step off (augment() then leaves the points untouched).
  static AugmentConfig none() {
    AugmentConfig c;
    c.flip = c.rotate = c.scale = c.remove = c.insert = c.noise = c.sparsify = false;
    c.mix_probability = 0.0;
    return c;
  }

  /// Throws dvs::error for ranges that make no sense (negative fractions, scale_min > scale_max ...).
  void check() const {
    const auto bad = [](const std::string& what) { fail("AugmentConfig", what); };
    if (!(flip_probability >= 0.0 && flip_probability <= 1.0)) bad("flip_probability must lie in [0, 1]");
    if (!(scale_min > 0.0 && scale_min <= scale_max)) bad("need 0 < scale_min <= scale_max");
    if (!(max_remove_fraction >= 0.0 && max_remove_fraction <= 1.0)) bad("max_remove_fraction must lie in [0, 1]");
    if (!(max_insert_fraction >= 0.0 && max_insert_fraction <= 1.0)) bad("max_insert_fraction must lie in [0, 1]");
    if (!(noise_sigma >= 0.0)) bad("noise_sigma must be non-negative");
    if (!(sparsify_probability >= 0.0 && sparsify_probability <= 1.0)) bad("sparsify_probability must lie in [0, 1]");
    if (!(sparsify_min_keep > 0.0 && sparsify_min_keep <= 1.0)) bad("sparsify_min_keep must lie in (0, 1]");
    if (!(mix_probability >= 0.0 && mix_probability <= 1.0)) bad("mix_probability must lie in [0, 1]");
    if (!(mix_clear_radius >= 0.0 && std::isfinite(mix_clear_radius))) bad("mix_clear_radius must be finite and non-negative");
  }
};

/// Augments interleaved positions x0 y0 z0 x1 ... (relative to the centre) in place.
/// `half_size` is the half-size of the cube that inserted points fill.
DVS_INLINE void augment(std::vector<float>& xyz, float half_size, const AugmentConfig& config, Rng& rng);
#if DVS_BODIES
DVS_INLINE void augment(std::vector<float>& xyz, float half_size, const AugmentConfig& config, Rng& rng) {
  config.check();
  if (xyz.size() % 3 != 0) fail("augment", "positions must hold 3 floats per point");
  // Keeps a uniformly random subset of `count` points: each step drops a random one of the first
  // n points by moving the n-th over it.
  const auto keep_random_subset = [&](std::size_t count) {
    for (std::size_t n = xyz.size() / 3; n > count; --n) {
      const auto j = static_cast<std::size_t>(rng.below(n));
      for (int a = 0; a < 3; ++a) xyz[3 * j + a] = xyz[3 * (n - 1) + a];
    }
    xyz.resize(3 * count);
  };
  if (config.sparsify && !xyz.empty() && rng.bernoulli(config.sparsify_probability)) {
    const double share = std::exp(rng.uniform(std::log(config.sparsify_min_keep), 0.0));
    const auto count = static_cast<double>(xyz.size() / 3);
    keep_random_subset(static_cast<std::size_t>(std::max(1.0, std::round(share * count))));
  }
  const std::size_t input_count = xyz.size() / 3;
  if (config.remove && input_count > 0) {
    const double fraction = rng.uniform(0.0, config.max_remove_fraction);
    const auto remove = static_cast<std::size_t>(std::llround(fraction * static_cast<double>(input_count)));
    keep_random_subset(input_count - remove);
  }
  const std::size_t n = xyz.size() / 3;
  // Flip, rotation and scale compose into one 2x2 map of (x, y) and a factor on z.
  double m00 = 1.0, m01 = 0.0, m10 = 0.0, m11 = 1.0, sz = 1.0;
  if (config.flip) {
    if (rng.bernoulli(config.flip_probability)) m00 = -m00;
    if (rng.bernoulli(config.flip_probability)) m11 = -m11;
  }
  if (config.rotate) {
    const double angle = rng.uniform(0.0, 2.0 * std::numbers::pi);
    const double c = std::cos(angle), s = std::sin(angle);
    const double r00 = c * m00 - s * m10, r01 = c * m01 - s * m11;
    const double r10 = s * m00 + c * m10, r11 = s * m01 + c * m11;
    m00 = r00, m01 = r01, m10 = r10, m11 = r11;
  }
  if (config.scale) {
    const double f = rng.uniform(config.scale_min, config.scale_max);
    m00 *= f, m01 *= f, m10 *= f, m11 *= f, sz = f;
  }
  if (config.flip || config.rotate || config.scale) {
    const auto a00 = static_cast<float>(m00), a01 = static_cast<float>(m01);
    const auto a10 = static_cast<float>(m10), a11 = static_cast<float>(m11), az = static_cast<float>(sz);
    for (std::size_t i = 0; i < n; ++i) {
      const float x = xyz[3 * i], y = xyz[3 * i + 1];
      xyz[3 * i] = a00 * x + a01 * y;
      xyz[3 * i + 1] = a10 * x + a11 * y;
      xyz[3 * i + 2] *= az;
    }
  }
  if (config.noise && config.noise_sigma > 0.0)
    for (auto& v : xyz) v += static_cast<float>(rng.normal(0.0, config.noise_sigma));
  if (config.insert) {
    const double fraction = rng.uniform(0.0, config.max_insert_fraction);
    const auto add = static_cast<std::size_t>(std::llround(fraction * static_cast<double>(input_count)));
    xyz.reserve(xyz.size() + 3 * add);
    for (std::size_t k = 0; k < 3 * add; ++k) xyz.push_back(static_cast<float>(rng.uniform(-half_size, half_size)));
  }
}
#endif  // DVS_BODIES

/// The same on separate x, y, z arrays (same draws, so the same result as the interleaved form).
DVS_INLINE void augment(std::vector<float>& x, std::vector<float>& y, std::vector<float>& z, float half_size,
                        const AugmentConfig& config, Rng& rng);
#if DVS_BODIES
DVS_INLINE void augment(std::vector<float>& x, std::vector<float>& y, std::vector<float>& z, float half_size,
                        const AugmentConfig& config, Rng& rng) {
  if (y.size() != x.size() || z.size() != x.size()) fail("augment", "x, y and z differ in length");
  std::vector<float> xyz(3 * x.size());
  for (std::size_t i = 0; i < x.size(); ++i) xyz[3 * i] = x[i], xyz[3 * i + 1] = y[i], xyz[3 * i + 2] = z[i];
  augment(xyz, half_size, config, rng);
  const std::size_t n = xyz.size() / 3;
  x.resize(n), y.resize(n), z.resize(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = xyz[3 * i], y[i] = xyz[3 * i + 1], z[i] = xyz[3 * i + 2];
}
#endif  // DVS_BODIES

}  // namespace dvs

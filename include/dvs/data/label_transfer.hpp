#pragma once
/// \file
/// Label transfer: every original point gets the class (and, on request, the probability vector)
/// of a classified point near it.
///
/// - From a voxel subsample of the same cloud (the usual case: the network classified the kept
///   points): point i takes the result of its own cell's representative, kept[representative[i]].
///   That point lies in the same cell (within s*sqrt(3)); it is the nearest classified point in
///   the grid's sense, and a plain gather: tens of millions of points per second.
/// - From any other classified set: the exact nearest classified point (k-d tree), ties broken
///   by the tree.
#include <algorithm>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/spatial_index.hpp"
#include "dvs/data/subsample.hpp"

namespace dvs {

/// Classes of all N original points from the classes of the M subsampled points (`classes[j]` is
/// the class of sub.kept[j]).
inline std::vector<std::int32_t> transfer_labels(const Subsample& sub, std::span<const std::int32_t> classes) {
  if (static_cast<index_t>(classes.size()) != sub.size())
    fail("transfer_labels", std::to_string(classes.size()) + " classes for a subsample of " + std::to_string(sub.size()));
  std::vector<std::int32_t> out(sub.representative.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = classes[static_cast<std::size_t>(sub.representative[i])];
  return out;
}

/// Probability rows (num_classes floats per point) of all N original points from the M rows of
/// the subsampled points; row-major [N][num_classes].
inline std::vector<float> transfer_probabilities(const Subsample& sub, std::span<const float> probabilities,
                                                 index_t num_classes) {
  if (num_classes <= 0 || static_cast<index_t>(probabilities.size()) != sub.size() * num_classes)
    fail("transfer_probabilities", std::to_string(probabilities.size()) + " floats for " + std::to_string(sub.size()) +
                                       " points of " + std::to_string(num_classes) + " classes");
  const auto c = static_cast<std::size_t>(num_classes);
  std::vector<float> out(sub.representative.size() * c);
  for (std::size_t i = 0; i < sub.representative.size(); ++i) {
    const float* row = probabilities.data() + static_cast<std::size_t>(sub.representative[i]) * c;
    std::copy(row, row + c, out.data() + i * c);
  }
  return out;
}

/// For each target position (interleaved xyz), the index of its nearest point in `source`.
DVS_INLINE std::vector<index_t> nearest_points(const SpatialIndex& source, std::span<const float> target_xyz);
#if DVS_BODIES
DVS_INLINE std::vector<index_t> nearest_points(const SpatialIndex& source, std::span<const float> target_xyz) {
  if (target_xyz.size() % 3 != 0) fail("nearest_points", "positions must hold 3 floats per point");
  if (source.size() == 0 && !target_xyz.empty()) fail("nearest_points", "no classified point to transfer from");
  std::vector<index_t> out(target_xyz.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = source.nearest({target_xyz[3 * i], target_xyz[3 * i + 1], target_xyz[3 * i + 2]});
  return out;
}
#endif  // DVS_BODIES

/// Classes of the target points from the nearest classified source point (`classes[j]` is the
/// class of source point j).
DVS_INLINE std::vector<std::int32_t> transfer_labels(const SpatialIndex& source, std::span<const std::int32_t> classes,
                                                     std::span<const float> target_xyz);
#if DVS_BODIES
DVS_INLINE std::vector<std::int32_t> transfer_labels(const SpatialIndex& source, std::span<const std::int32_t> classes,
                                                     std::span<const float> target_xyz) {
  if (static_cast<index_t>(classes.size()) != source.size())
    fail("transfer_labels", std::to_string(classes.size()) + " classes for " + std::to_string(source.size()) + " points");
  const auto nearest = nearest_points(source, target_xyz);
  std::vector<std::int32_t> out(nearest.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = classes[static_cast<std::size_t>(nearest[i])];
  return out;
}
#endif  // DVS_BODIES

/// Reference for nearest_points(): a scan over all source points; returns the squared distance
/// to the nearest (the index may differ from the tree's among equally near points).
DVS_INLINE std::vector<float> nearest_distance2_ref(std::span<const float> source_xyz, std::span<const float> target_xyz);
#if DVS_BODIES
DVS_INLINE std::vector<float> nearest_distance2_ref(std::span<const float> source_xyz, std::span<const float> target_xyz) {
  std::vector<float> out(target_xyz.size() / 3, std::numeric_limits<float>::infinity());
  for (std::size_t i = 0; i < out.size(); ++i)
    for (std::size_t j = 0; 3 * j + 2 < source_xyz.size(); ++j) {
      const float dx = source_xyz[3 * j] - target_xyz[3 * i], dy = source_xyz[3 * j + 1] - target_xyz[3 * i + 1],
                  dz = source_xyz[3 * j + 2] - target_xyz[3 * i + 2];
      out[i] = std::min(out[i], dx * dx + dy * dy + dz * dz);
    }
  return out;
}
#endif  // DVS_BODIES

}  // namespace dvs

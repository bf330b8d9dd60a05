#pragma once
/// \file
/// Voxel-grid subsampling: one point per occupied cell of size s, the point nearest the cell's
/// centre (ties: the lowest index). Deterministic and O(N): cells are hashed, never sorted.
///
/// Cell coordinates are floor((x - offset) / s) computed in double, so a cloud in UTM coordinates
/// gets the same cells as the same cloud shifted to the origin (up to the offset's own rounding).
/// `kept` lists the representatives in increasing point index; `representative[i]` is the position
/// in `kept` of point i's representative, so `kept[representative[i]]` is a point of the same cell.
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/cell_hash_map.hpp"
#include "dvs/data/point_cloud.hpp"

namespace dvs {

/// The result of a voxel-grid subsample of a cloud of N points into M cells.
struct Subsample {
  /// The M kept points, in increasing index.
  std::vector<index_t> kept;
  /// For each of the N points, the position in `kept` of its cell's representative.
  std::vector<index_t> representative;
  /// The cell size used.
  double cell_size = 0.0;

  index_t size() const { return static_cast<index_t>(kept.size()); }
};

namespace detail {

/// Cell coordinate of one value; throws when it is not finite or beyond the hashable range.
DVS_INLINE std::int64_t subsample_cell(double value, double cell_size, index_t point);
#if DVS_BODIES
DVS_INLINE std::int64_t subsample_cell(double value, double cell_size, index_t point) {
  const double c = std::floor(value / cell_size);
  if (!(c > -static_cast<double>(cell_coordinate_limit) && c < static_cast<double>(cell_coordinate_limit)))
    fail("subsample", "point " + std::to_string(point) +
                          " is not finite or lies more than 2^20 cells from the cloud's offset; "
                          "call PointCloud::choose_offset() or use a larger cell");
  return static_cast<std::int64_t>(c);
}
#endif  // DVS_BODIES

/// Squared distance of a point (relative to the offset) to the centre of cell (ix, iy, iz).
/// Written with explicit fma so that every build (with or without -march=native and its implicit
/// contraction) rounds alike: exact ties are common in scans stored at centimetre resolution, and
/// the tie-break must not depend on compiler flags.
inline double distance2_to_centre(double px, double py, double pz, std::int64_t ix, std::int64_t iy, std::int64_t iz,
                                  double cell_size) {
  const double dx = std::fma(-(static_cast<double>(ix) + 0.5), cell_size, px);
  const double dy = std::fma(-(static_cast<double>(iy) + 0.5), cell_size, py);
  const double dz = std::fma(-(static_cast<double>(iz) + 0.5), cell_size, pz);
  return std::fma(dx, dx, std::fma(dy, dy, dz * dz));
}

inline void check_cell_size(double cell_size, const char* where) {
  if (!(cell_size > 0.0) || !std::isfinite(cell_size))
    fail(where, "cell size must be positive and finite, got " + std::to_string(cell_size));
}

}  // namespace detail

/// Subsamples `cloud` on a grid of cubic cells of size `cell_size` (metres), aligned on the cloud's
/// offset. Throws dvs::error for a non-positive cell size or a point outside the hashable range.
DVS_INLINE Subsample subsample(const PointCloud& cloud, double cell_size);
#if DVS_BODIES
DVS_INLINE Subsample subsample(const PointCloud& cloud, double cell_size) {
  detail::check_cell_size(cell_size, "subsample");
  cloud.check_consistent("subsample");
  const index_t n = cloud.size();
  CellHashMap cells(n / 8 + 16);
  std::vector<index_t> best;          // per cell: current representative
  std::vector<double> best_distance;  // per cell: its squared distance to the centre
  std::vector<index_t> cell_of(static_cast<std::size_t>(n));
  for (index_t i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const double px = cloud.x[k] - cloud.offset[0];
    const double py = cloud.y[k] - cloud.offset[1];
    const double pz = cloud.z[k] - cloud.offset[2];
    const std::int64_t ix = detail::subsample_cell(px, cell_size, i);
    const std::int64_t iy = detail::subsample_cell(py, cell_size, i);
    const std::int64_t iz = detail::subsample_cell(pz, cell_size, i);
    const double d2 = detail::distance2_to_centre(px, py, pz, ix, iy, iz, cell_size);
    const index_t slot = cells.insert(ix, iy, iz);
    cell_of[k] = slot;
    if (slot == static_cast<index_t>(best.size())) {
      best.push_back(i);
      best_distance.push_back(d2);
    } else if (d2 < best_distance[static_cast<std::size_t>(slot)]) {  // strict: ties keep the lower index
      best[static_cast<std::size_t>(slot)] = i;
      best_distance[static_cast<std::size_t>(slot)] = d2;
    }
  }
  // Number the representatives in index order with one pass over a mark array, not a sort.
  std::vector<index_t> position(static_cast<std::size_t>(n), -1);
  for (const index_t rep : best) position[static_cast<std::size_t>(rep)] = 0;
  Subsample out;
  out.cell_size = cell_size;
  out.kept.reserve(best.size());
  for (index_t i = 0; i < n; ++i)
    if (position[static_cast<std::size_t>(i)] == 0) {
      position[static_cast<std::size_t>(i)] = static_cast<index_t>(out.kept.size());
      out.kept.push_back(i);
    }
  out.representative.resize(static_cast<std::size_t>(n));
  for (index_t i = 0; i < n; ++i)
    out.representative[static_cast<std::size_t>(i)] =
        position[static_cast<std::size_t>(best[static_cast<std::size_t>(cell_of[static_cast<std::size_t>(i)])])];
  return out;
}
#endif  // DVS_BODIES

/// The sub-cloud of the given points: coordinates, offset, labels and every attribute.
DVS_INLINE PointCloud select_points(const PointCloud& cloud, std::span<const index_t> indices);
#if DVS_BODIES
DVS_INLINE PointCloud select_points(const PointCloud& cloud, std::span<const index_t> indices) {
  cloud.check_consistent("select_points");
  PointCloud out;
  out.offset = cloud.offset;
  out.reserve(static_cast<index_t>(indices.size()));
  for (const index_t i : indices) {
    if (i < 0 || i >= cloud.size())
      fail("select_points", "index " + std::to_string(i) + " outside a cloud of " + std::to_string(cloud.size()));
    const auto k = static_cast<std::size_t>(i);
    out.push_back(cloud.x[k], cloud.y[k], cloud.z[k]);
    if (cloud.has_labels()) out.labels.push_back(cloud.labels[k]);
  }
  for (const auto& a : cloud.attributes) {
    std::vector<float> values;
    values.reserve(indices.size());
    for (const index_t i : indices) values.push_back(a.values[static_cast<std::size_t>(i)]);
    out.attributes.push_back({a.name, std::move(values)});
  }
  return out;
}
#endif  // DVS_BODIES

/// subsample() followed by select_points() of the kept points.
inline PointCloud subsample_cloud(const PointCloud& cloud, double cell_size) {
  const Subsample s = subsample(cloud, cell_size);
  return select_points(cloud, s.kept);
}

}  // namespace dvs

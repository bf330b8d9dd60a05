#pragma once
/// \file
/// Voxel-grid subsampling: one point per occupied cell of size s, the point nearest the cell's
/// centre (ties: the lowest index). Deterministic and O(N): cells are hashed, never sorted.
///
/// Cells are computed exactly on a micrometre lattice relative to the cloud's offset
/// (MicrometreGrid): a cloud in UTM coordinates gets the same cells, representatives and tie-breaks
/// as the same cloud shifted to the origin by whole cells. The cell size is rounded to whole micrometres.
/// `kept` lists the representatives in increasing point index; `representative[i]` is the position
/// in `kept` of point i's representative, so `kept[representative[i]]` is a point of the same cell.
#include <array>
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
#include "dvs/data/micrometre_grid.hpp"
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

/// The cell of point i of `cloud` on `grid`, and the point's squared offset from the cell's centre
/// (in units of (micrometre / 2)^2, exact).
struct PointCell {
  std::array<std::int64_t, 3> cell;
  std::int64_t distance2;
};
inline PointCell point_cell(const PointCloud& cloud, index_t i, const MicrometreGrid& grid, const char* where) {
  const auto k = static_cast<std::size_t>(i);
  const double relative[3] = {cloud.x[k] - cloud.offset[0], cloud.y[k] - cloud.offset[1], cloud.z[k] - cloud.offset[2]};
  PointCell out{};
  for (int a = 0; a < 3; ++a) {
    const double m = MicrometreGrid::micrometres(relative[a], i, where);
    out.cell[static_cast<std::size_t>(a)] = grid.cell_of(m, i, where);
    const std::int64_t d = grid.twice_from_centre(m, out.cell[static_cast<std::size_t>(a)]);
    out.distance2 += d * d;
  }
  return out;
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
  const MicrometreGrid grid(cell_size, "subsample");
  cloud.check_consistent("subsample");
  const index_t n = cloud.size();
  CellHashMap cells(n / 8 + 16);
  std::vector<index_t> best;                // per cell: current representative
  std::vector<std::int64_t> best_distance;  // per cell: its squared distance to the centre
  std::vector<index_t> cell_of(static_cast<std::size_t>(n));
  for (index_t i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const detail::PointCell pc = detail::point_cell(cloud, i, grid, "subsample");
    const std::int64_t d2 = pc.distance2;
    const index_t slot = cells.insert(pc.cell[0], pc.cell[1], pc.cell[2]);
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

#pragma once
/// \file
/// class_boundary_points(): the points of a labelled cloud that lie near a class boundary, at the
/// resolution of a cell size.
///
/// A point is near a boundary when its cell (cubes of `cell` metres aligned on the cloud's offset,
/// the exact micrometre cells subsample() uses) or one of the 26 cells around it holds a point of another class. Whole
/// cells are marked or not, so subsampling the marked points at the same cell keeps exactly the
/// representatives a subsample of the whole cloud keeps in those cells. classify_cloud() uses it to
/// classify again, at finer cells, only where a coarse pass changes class: inside a facade or a
/// road every point of a coarse cell already has the right label, and most points are there.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/cell_hash_map.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/data/subsample.hpp"

namespace dvs {

/// One flag per point of `cloud` (1: near a boundary); `classes` holds one class per point.
DVS_INLINE std::vector<std::uint8_t> class_boundary_points(const PointCloud& cloud, std::span<const std::int32_t> classes,
                                                           double cell);
#if DVS_BODIES
DVS_INLINE std::vector<std::uint8_t> class_boundary_points(const PointCloud& cloud, std::span<const std::int32_t> classes,
                                                           double cell) {
  detail::check_cell_size(cell, "class_boundary_points");
  const MicrometreGrid grid(cell, "class_boundary_points");
  if (static_cast<index_t>(classes.size()) != cloud.size())
    fail("class_boundary_points", std::to_string(classes.size()) + " classes for " + std::to_string(cloud.size()) + " points");
  constexpr std::int32_t mixed = -1;  // a cell holding two classes or more
  CellHashMap cells(cloud.size() / 8 + 16);
  std::vector<std::array<std::int64_t, 3>> coordinates;  // per cell
  std::vector<std::int32_t> cell_class;                  // per cell: its one class, or `mixed`
  std::vector<index_t> cell_of(classes.size());
  for (index_t i = 0; i < cloud.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const std::array<std::int64_t, 3> c = detail::point_cell(cloud, i, grid, "class_boundary_points").cell;
    const index_t slot = cells.insert(c[0], c[1], c[2]);
    cell_of[k] = slot;
    if (slot == static_cast<index_t>(cell_class.size())) {
      coordinates.push_back(c);
      cell_class.push_back(classes[k]);
    } else if (cell_class[static_cast<std::size_t>(slot)] != classes[k]) {
      cell_class[static_cast<std::size_t>(slot)] = mixed;
    }
  }
  std::vector<std::uint8_t> cell_near(cell_class.size(), 0);
  for (std::size_t s = 0; s < cell_class.size(); ++s) {
    const std::int32_t own = cell_class[s];
    bool near = own == mixed;
    for (int dx = -1; dx <= 1 && !near; ++dx)
      for (int dy = -1; dy <= 1 && !near; ++dy)
        for (int dz = -1; dz <= 1 && !near; ++dz) {
          const index_t other = cells.find(coordinates[s][0] + dx, coordinates[s][1] + dy, coordinates[s][2] + dz);
          if (other >= 0 && cell_class[static_cast<std::size_t>(other)] != own) near = true;
        }
    cell_near[s] = near ? 1 : 0;
  }
  std::vector<std::uint8_t> out(classes.size());
  for (std::size_t k = 0; k < out.size(); ++k) out[k] = cell_near[static_cast<std::size_t>(cell_of[k])];
  return out;
}
#endif  // DVS_BODIES

/// Reference for class_boundary_points(): for every pair of points, compares their cells' coordinates.
DVS_INLINE std::vector<std::uint8_t> class_boundary_points_ref(const PointCloud& cloud, std::span<const std::int32_t> classes,
                                                               double cell);
#if DVS_BODIES
DVS_INLINE std::vector<std::uint8_t> class_boundary_points_ref(const PointCloud& cloud, std::span<const std::int32_t> classes,
                                                               double cell) {
  // The cells of subsample(): whole micrometres relative to the offset, here divided in double
  // (exact enough: the quotient of integers below 2^52 never rounds onto the next integer).
  const double cell_um = static_cast<double>(std::llround(cell * 1e6));
  const auto axis_cell = [&](double v) { return static_cast<std::int64_t>(std::floor(static_cast<double>(std::llround(v * 1e6)) / cell_um)); };
  const auto cell_of = [&](std::size_t k) {
    return std::array<std::int64_t, 3>{axis_cell(cloud.x[k] - cloud.offset[0]), axis_cell(cloud.y[k] - cloud.offset[1]),
                                       axis_cell(cloud.z[k] - cloud.offset[2])};
  };
  std::vector<std::uint8_t> out(classes.size(), 0);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto a = cell_of(i);
    for (std::size_t j = 0; j < out.size() && out[i] == 0; ++j) {
      const auto b = cell_of(j);
      const bool adjacent = std::abs(a[0] - b[0]) <= 1 && std::abs(a[1] - b[1]) <= 1 && std::abs(a[2] - b[2]) <= 1;
      if (adjacent && classes[j] != classes[i]) out[i] = 1;
    }
  }
  return out;
}
#endif  // DVS_BODIES

}  // namespace dvs

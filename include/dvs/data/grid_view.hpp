#pragma once
/// \file
/// GridView: one of the eight symmetries of the voxel grid about the vertical axis, for
/// test-time augmentation.
///
/// Training turns every neighbourhood about z at random and flips it in x and y, so the quarter
/// turns and their mirror images are all views the network has learned; averaging its
/// probabilities over several of them lowers the variance of a single look. On the grid these
/// symmetries are exact permutations of the z columns: with voxel v = floor(r / d) + n/2
/// (voxelizer.hpp), the point turned (x, y) -> (-y, x) falls in voxel (n-1-iy, ix) and the mirrored
/// one x -> -x in voxel n-1-ix, as floor(-v) = -floor(v) - 1. A view therefore costs one copy of
/// the grids instead of a second neighbourhood query and voxelization, and gives exactly the grids
/// of the transformed points (tested against the Voxelizer), except for points on a voxel face
/// (v an integer, as the centre point itself at r = 0): those go to the mirror of their voxel,
/// one voxel off where floor puts the transformed point; the grid's own symmetry holds exactly.
#include <algorithm>
#include <array>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"

namespace dvs {

struct GridView {
  bool mirror = false;    ///< x -> -x first
  int quarter_turns = 0;  ///< then this many turns of 90 degrees about z, (x, y) -> (-y, x) each

  /// The same view applied to a position relative to the grid's centre.
  std::array<float, 3> apply(std::array<float, 3> r) const {
    if (mirror) r[0] = -r[0];
    for (int q = 0; q < quarter_turns; ++q) r = {-r[1], r[0], r[2]};
    return r;
  }

  /// Where the z column (ix, iy) of an n-grid goes.
  std::array<index_t, 2> column(index_t ix, index_t iy, index_t n) const {
    if (mirror) ix = n - 1 - ix;
    for (int q = 0; q < quarter_turns; ++q) {
      const index_t turned_x = n - 1 - iy;
      iy = ix;
      ix = turned_x;
    }
    return {ix, iy};
  }
};

/// The views averaged by test-time augmentation: 1 (none), 2 (and the half turn), 4 (the four
/// quarter turns) or 8 (and their mirror images). The first is always the identity.
DVS_INLINE std::vector<GridView> test_time_views(index_t count);
#if DVS_BODIES
DVS_INLINE std::vector<GridView> test_time_views(index_t count) {
  if (count != 1 && count != 2 && count != 4 && count != 8)
    fail("test_time_views", "expected 1, 2, 4 or 8 views, got " + std::to_string(count));
  if (count == 2) return {GridView{false, 0}, GridView{false, 2}};
  std::vector<GridView> views;
  for (int m = 0; m < (count == 8 ? 2 : 1); ++m)
    for (int q = 0; q < (count == 1 ? 1 : 4); ++q) views.push_back(GridView{m == 1, q});
  return views;
}
#endif  // DVS_BODIES

/// Writes `view` of every n^3 grid of `grids` (x-major, voxel (ix, iy, iz) at (ix*n + iy)*n + iz,
/// as the Voxelizer writes them; any number of grids back to back) into `out`, of the same size.
DVS_INLINE void apply_grid_view(std::span<const float> grids, std::span<float> out, index_t n, GridView view);
#if DVS_BODIES
DVS_INLINE void apply_grid_view(std::span<const float> grids, std::span<float> out, index_t n, GridView view) {
  const auto n3 = static_cast<std::size_t>(n * n * n);
  if (n <= 0 || grids.size() % n3 != 0 || out.size() != grids.size())
    fail("apply_grid_view", "expected whole " + std::to_string(n) + "^3 grids and an output of the same size, got " +
                                std::to_string(grids.size()) + " and " + std::to_string(out.size()) + " floats");
  if (grids.data() == out.data()) fail("apply_grid_view", "the output must not be the input");
  const auto column_length = static_cast<std::size_t>(n);
  for (std::size_t g = 0; g < grids.size(); g += n3)
    for (index_t ix = 0; ix < n; ++ix)
      for (index_t iy = 0; iy < n; ++iy) {
        const auto [tx, ty] = view.column(ix, iy, n);
        const float* from = grids.data() + g + static_cast<std::size_t>(ix * n + iy) * column_length;
        float* to = out.data() + g + static_cast<std::size_t>(tx * n + ty) * column_length;
        std::copy(from, from + column_length, to);
      }
}
#endif  // DVS_BODIES

}  // namespace dvs

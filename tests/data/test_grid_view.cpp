#include <doctest/doctest.h>

#include <algorithm>
#include <set>
#include <utility>

#include "data/helpers.hpp"
#include "dvs/data/grid_view.hpp"
#include "dvs/data/voxelizer.hpp"

TEST_CASE("test_time_views: 1, 2, 4 or 8 distinct views, the identity first") {
  for (const dvs::index_t count : {1, 2, 4, 8}) {
    const auto views = dvs::test_time_views(count);
    REQUIRE(static_cast<dvs::index_t>(views.size()) == count);
    CHECK_FALSE(views[0].mirror);
    CHECK(views[0].quarter_turns == 0);
    std::set<std::pair<bool, int>> distinct;
    for (const auto& v : views) distinct.insert({v.mirror, v.quarter_turns});
    CHECK(static_cast<dvs::index_t>(distinct.size()) == count);
  }
  CHECK(dvs::test_time_views(2)[1].quarter_turns == 2);  // the half turn
  for (const dvs::index_t bad : {0, 3, 5, 16})
    CHECK_THROWS_WITH_AS(dvs::test_time_views(bad), doctest::Contains("expected 1, 2, 4 or 8 views"), dvs::error);
}

TEST_CASE("GridView: each view permutes the columns, and four quarter turns or two mirrors are the identity") {
  const dvs::index_t n = 6;
  for (const auto& view : dvs::test_time_views(8)) {
    std::set<std::pair<dvs::index_t, dvs::index_t>> targets;
    for (dvs::index_t ix = 0; ix < n; ++ix)
      for (dvs::index_t iy = 0; iy < n; ++iy) {
        const auto [tx, ty] = view.column(ix, iy, n);
        REQUIRE(tx >= 0);
        REQUIRE(tx < n);
        REQUIRE(ty >= 0);
        REQUIRE(ty < n);
        targets.insert({tx, ty});
      }
    CHECK(static_cast<dvs::index_t>(targets.size()) == n * n);
  }
  const dvs::GridView full_turn{false, 4}, quarter{false, 1}, mirror{true, 0};
  CHECK(full_turn.column(1, 4, n) == std::array<dvs::index_t, 2>{1, 4});
  CHECK(quarter.column(1, 4, n) == std::array<dvs::index_t, 2>{1, 1});  // (n-1-iy, ix)
  CHECK(mirror.column(1, 4, n) == std::array<dvs::index_t, 2>{4, 4});   // (n-1-ix, iy)
  CHECK(quarter.apply({1.0f, 2.0f, 3.0f}) == std::array<float, 3>{-2.0f, 1.0f, 3.0f});
  CHECK(mirror.apply({1.0f, 2.0f, 3.0f}) == std::array<float, 3>{-1.0f, 2.0f, 3.0f});
}

TEST_CASE("apply_grid_view gives exactly the grids the Voxelizer makes of the transformed points") {
  const auto cloud = dvs_test::clustered_cloud(20000, 6.0, 43, 0.6);
  const std::vector<float> xyz = cloud.local_positions();
  // Centres off the points, so no point sits exactly on a voxel face (faces are the null set
  // where floor(-v) != -floor(v) - 1).
  std::vector<std::array<float, 3>> centres;
  for (int i = 1; i <= 3; ++i) centres.push_back({1.2345f * static_cast<float>(i), 1.1111f * static_cast<float>(i), 0.777f});
  dvs::VoxelizerConfig config;
  config.voxel_sizes = {0.1f, 0.25f};
  config.grid = 16;
  config.threads = 1;
  const dvs::SpatialIndex index(xyz, 0.5f);
  const dvs::Voxelizer plain(index, config);
  std::vector<float> grids(static_cast<std::size_t>(plain.output_size(3)));
  plain.voxelize(std::span<const std::array<float, 3>>(centres), grids);
  REQUIRE(std::count(grids.begin(), grids.end(), 1.0f) > 100);

  for (const auto& view : dvs::test_time_views(8)) {
    // The transformed cloud and centres: p - c of a transformed pair is the transformed p - c,
    // bit for bit, as negation commutes with float subtraction.
    std::vector<float> turned_xyz(xyz.size());
    for (std::size_t i = 0; i < xyz.size(); i += 3) {
      const auto p = view.apply({xyz[i], xyz[i + 1], xyz[i + 2]});
      std::copy(p.begin(), p.end(), turned_xyz.begin() + static_cast<std::ptrdiff_t>(i));
    }
    std::vector<std::array<float, 3>> turned_centres;
    for (const auto& c : centres) turned_centres.push_back(view.apply(c));
    const dvs::SpatialIndex turned_index(turned_xyz, 0.5f);
    const dvs::Voxelizer turned(turned_index, config);
    std::vector<float> expected(grids.size()), got(grids.size());
    turned.voxelize(std::span<const std::array<float, 3>>(turned_centres), expected);
    dvs::apply_grid_view(grids, got, config.grid, view);
    CAPTURE(view.mirror);
    CAPTURE(view.quarter_turns);
    CHECK(got == expected);
  }
}

TEST_CASE("apply_grid_view: errors") {
  std::vector<float> grids(2 * 64), out(2 * 64);
  CHECK_NOTHROW(dvs::apply_grid_view(grids, out, 4, dvs::GridView{true, 1}));
  std::vector<float> short_out(64);
  CHECK_THROWS_WITH_AS(dvs::apply_grid_view(grids, short_out, 4, {}), doctest::Contains("same size"), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::apply_grid_view(std::span<const float>(grids).first(100), std::span<float>(out).first(100), 4, {}),
                       doctest::Contains("whole 4^3 grids"), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::apply_grid_view(grids, grids, 4, {}), doctest::Contains("must not be the input"), dvs::error);
}

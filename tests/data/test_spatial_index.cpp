#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "data/helpers.hpp"
#include "dvs/data/spatial_index.hpp"
#include "dvs/data/subsample.hpp"
#include "support/skip.hpp"

namespace {

std::vector<dvs::index_t> sorted(std::vector<dvs::index_t> v) {
  std::sort(v.begin(), v.end());
  return v;
}

}  // namespace

TEST_CASE("SpatialIndex: cube queries match the full scan for many centres, sizes and cell sizes") {
  const auto cloud = dvs_test::clustered_cloud(20000, 8.0, 11, 0.5);
  const auto xyz = cloud.local_positions();
  dvs::Rng rng(5);
  for (const float cell : {0.1f, 0.4f, 1.3f}) {
    const dvs::SpatialIndex index(xyz, cell);
    CHECK(index.size() == cloud.size());
    for (int q = 0; q < 60; ++q) {
      // Centres on points (faces pass through points: inclusive bounds matter) and anywhere.
      std::array<float, 3> c{};
      if (q % 2 == 0) {
        c = index.point(static_cast<dvs::index_t>(rng.below(static_cast<std::uint64_t>(cloud.size()))));
      } else {
        for (auto& v : c) v = static_cast<float>(rng.uniform(-1.0, 9.0));
      }
      const float h = std::array<float, 5>{0.0f, 0.05f, 0.4f, 0.8f, 100.0f}[static_cast<std::size_t>(q % 5)];
      CAPTURE(cell);
      CAPTURE(h);
      const auto got = sorted(index.cube(c, h));
      CHECK(got == dvs::cube_query_ref(xyz, c, h));
      if (h == 0.0f && q % 2 == 0) CHECK(!got.empty());  // the centre point itself
    }
  }
}

TEST_CASE("SpatialIndex: points exactly on the cube's faces are inside") {
  std::vector<float> xyz{0.0f, 0.0f, 0.0f, 0.5f, 0.0f, 0.0f, -0.5f, 0.5f, -0.5f, 0.50001f, 0.0f, 0.0f};
  const dvs::SpatialIndex index(xyz, 0.25f);
  CHECK(sorted(index.cube({0.0f, 0.0f, 0.0f}, 0.5f)) == std::vector<dvs::index_t>{0, 1, 2});
  CHECK(index.cube({100.0f, 0.0f, 0.0f}, 0.5f).empty());
  CHECK(index.cube({std::nanf(""), 0.0f, 0.0f}, 0.5f).empty());
}

TEST_CASE("SpatialIndex: knn and nearest match the full sort") {
  const auto cloud = dvs_test::clustered_cloud(5000, 4.0, 2, 0.4);
  const auto xyz = cloud.local_positions();
  const dvs::SpatialIndex index(xyz);
  dvs::Rng rng(9);
  std::vector<dvs::index_t> idx;
  std::vector<float> d2;
  for (int q = 0; q < 50; ++q) {
    const std::array<float, 3> c{static_cast<float>(rng.uniform(0, 4)), static_cast<float>(rng.uniform(0, 4)),
                                 static_cast<float>(rng.uniform(0, 1))};
    const dvs::index_t k = 1 + q % 16;
    index.knn(c, k, idx, d2);
    const auto want = dvs::knn_ref(xyz, c, k);
    REQUIRE(idx.size() == want.size());
    for (std::size_t i = 0; i < want.size(); ++i) {
      // Distances agree (to rounding: the tree sums squares its own way); each index's distance too.
      CHECK(d2[i] == doctest::Approx(want[i].first).epsilon(1e-5));
      const auto p = index.point(idx[i]);
      const float dx = p[0] - c[0], dy = p[1] - c[1], dz = p[2] - c[2];
      CHECK(dx * dx + dy * dy + dz * dz == doctest::Approx(d2[i]).epsilon(1e-5));
    }
    float nd2 = -1.0f;
    const auto nearest = index.nearest(c, &nd2);
    CHECK(nearest >= 0);
    CHECK(nd2 == doctest::Approx(want[0].first).epsilon(1e-5));
  }
  index.knn({0, 0, 0}, 100000, idx, d2);
  CHECK(static_cast<dvs::index_t>(idx.size()) == index.size());
}

TEST_CASE("SpatialIndex: moves keep working, errors on bad input, empty index") {
  const auto cloud = dvs_test::clustered_cloud(500, 2.0, 4);
  dvs::SpatialIndex a(cloud.local_positions(), 0.2f);
  a.prepare_knn();
  const auto before = a.nearest({1.0f, 1.0f, 0.2f});
  dvs::SpatialIndex b(std::move(a));
  CHECK(b.nearest({1.0f, 1.0f, 0.2f}) == before);
  CHECK(sorted(b.cube({1.0f, 1.0f, 0.2f}, 0.3f)) == dvs::cube_query_ref(b.positions(), {1.0f, 1.0f, 0.2f}, 0.3f));
  CHECK_THROWS_AS(dvs::SpatialIndex(std::vector<float>{1.0f, 2.0f}), dvs::error);
  CHECK_THROWS_AS(dvs::SpatialIndex(std::vector<float>{1.0f, 2.0f, 3.0f}, 0.0f), dvs::error);
  CHECK_THROWS_AS(dvs::SpatialIndex(std::vector<float>{1.0f, std::nanf(""), 3.0f}), dvs::error);
  const dvs::SpatialIndex empty(std::vector<float>{});
  CHECK(empty.nearest({0, 0, 0}) == -1);
  CHECK(empty.cube({0, 0, 0}, 1.0f).empty());
}

TEST_CASE("SpatialIndex: cube queries of 0.8 m on a real Oakland segment subsampled at 2 cm" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const auto cloud = dvs::subsample_cloud(dvs_test::read_oakland_ascii(dvs_test::oakland_file("ad")), 0.02);
  const auto xyz = cloud.local_positions();
  const dvs::SpatialIndex index(xyz);
  dvs::Rng rng(1);
  std::size_t total = 0;
  for (int q = 0; q < 30; ++q) {
    const auto c = index.point(static_cast<dvs::index_t>(rng.below(static_cast<std::uint64_t>(index.size()))));
    const auto got = sorted(index.cube(c, 0.8f));
    CHECK(got == dvs::cube_query_ref(xyz, c, 0.8f));
    total += got.size();
  }
  CHECK(total >= 30);
}

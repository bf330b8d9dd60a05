#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "data/helpers.hpp"
#include "dvs/core/random.hpp"
#include "dvs/data/class_boundary.hpp"

TEST_CASE("class_boundary_points marks the cells next to another class, and only those") {
  // Cells of 1 m along x: classes 0 0 | 1 at x = 0.5, 1.5, 2.5; a class-1 point three cells away.
  dvs::PointCloud cloud;
  for (const double x : {0.5, 1.5, 2.5, 5.5, 8.5}) cloud.push_back(x, 0.5, 0.5);
  const std::vector<std::int32_t> classes{0, 0, 1, 1, 1};
  CHECK(dvs::class_boundary_points(cloud, classes, 1.0) == std::vector<std::uint8_t>{0, 1, 1, 0, 0});
  // One cell of 4 m holds the first three: it is mixed, and so is its neighbour holding 5.5.
  CHECK(dvs::class_boundary_points(cloud, classes, 4.0) == std::vector<std::uint8_t>{1, 1, 1, 1, 0});
  CHECK(dvs::class_boundary_points(cloud, std::vector<std::int32_t>(5, 2), 1.0) == std::vector<std::uint8_t>(5, 0));
}

TEST_CASE("class_boundary_points equals the pairwise reference on random clouds") {
  dvs::Rng rng(11);
  for (const double cell : {0.3, 0.7, 1.2}) {
    dvs::PointCloud cloud;
    std::vector<std::int32_t> classes;
    for (int i = 0; i < 600; ++i) {
      const double x = rng.uniform(-6.0, 6.0), y = rng.uniform(-6.0, 6.0), z = rng.uniform(-2.0, 2.0);
      cloud.push_back(x, y, z);
      // Classes in slabs, with some noise, so there are both wide one-class zones and boundaries.
      classes.push_back(rng.bernoulli(0.01) ? 3 : static_cast<std::int32_t>(std::floor(x / 3.0)) & 1);
    }
    const auto fast = dvs::class_boundary_points(cloud, classes, cell);
    const auto ref = dvs::class_boundary_points_ref(cloud, classes, cell);
    CHECK(fast == ref);
    std::size_t marked = 0;
    for (const auto f : fast) marked += f;
    CHECK(marked > 0);
    CHECK(marked < fast.size());
  }
}

TEST_CASE("class_boundary_points rejects a bad cell and a class count that is not the point count") {
  dvs::PointCloud cloud;
  cloud.push_back(0.0, 0.0, 0.0);
  CHECK_THROWS_WITH_AS(dvs::class_boundary_points(cloud, std::vector<std::int32_t>{0, 1}, 1.0),
                       doctest::Contains("2 classes for 1 points"), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::class_boundary_points(cloud, std::vector<std::int32_t>{0}, 0.0),
                       doctest::Contains("cell size must be positive"), dvs::error);
}

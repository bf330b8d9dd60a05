#include <doctest/doctest.h>

#include <cstdint>
#include <vector>

#include "data/helpers.hpp"
#include "dvs/core/random.hpp"
#include "dvs/core/thread_pool.hpp"
#include "dvs/data/label_smoothing.hpp"
#include "support/skip.hpp"

namespace {

/// Points on an integer lattice nx x ny x nz (metres): every distance repeats many times, so the
/// neighbourhoods are decided by the index tie-break.
std::vector<float> lattice(int nx, int ny, int nz) {
  std::vector<float> xyz;
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x) xyz.insert(xyz.end(), {static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)});
  return xyz;
}

void check_same(const dvs::SmoothedLabels& fast, const dvs::SmoothedLabels& ref) {
  REQUIRE(fast.classes.size() == ref.classes.size());
  std::size_t class_diff = 0, source_diff = 0;
  for (std::size_t i = 0; i < ref.classes.size(); ++i) {
    class_diff += fast.classes[i] != ref.classes[i] ? 1 : 0;
    source_diff += fast.source[i] != ref.source[i] ? 1 : 0;
  }
  CHECK(class_diff == 0);
  CHECK(source_diff == 0);
  CHECK(fast.changed == ref.changed);
}

}  // namespace

TEST_CASE("smooth_labels equals the brute-force reference on random clouds, ties and duplicates included") {
  dvs::Rng rng(71);
  // Clustered points with exact duplicates, and a lattice where nearly every distance ties.
  const auto clustered = dvs_test::clustered_cloud(1000, 6.0, 72, 0.4).local_positions();
  const auto grid = lattice(12, 10, 3);
  for (const auto* xyz : {&clustered, &grid}) {
    const auto n = xyz->size() / 3;
    std::vector<std::int32_t> classes(n);
    for (auto& c : classes) c = static_cast<std::int32_t>(rng.below(4));
    const dvs::SpatialIndex index(*xyz);
    for (const dvs::index_t k : {2, 5, 10, 27})
      for (const float radius : {0.0f, 0.35f, 1.5f}) {
        CAPTURE(n);
        CAPTURE(k);
        CAPTURE(radius);
        const dvs::SmoothingOptions options{k, radius};
        const auto ref = dvs::smooth_labels_ref(*xyz, classes, options);
        check_same(dvs::smooth_labels(index, classes, options), ref);
        // Something to compare: k = 2 is always a tie and the lattice's spacing is 1 m.
        if (k > 2 && !(xyz == &grid && radius < 1.0f)) CHECK(ref.changed > 0);
        std::size_t wrong_source = 0;  // a source holds the class it gave
        for (std::size_t i = 0; i < n; ++i)
          wrong_source += classes[static_cast<std::size_t>(ref.source[i])] != ref.classes[i] ? 1 : 0;
        CHECK(wrong_source == 0);
      }
  }
  // The thread count does not change the result.
  const dvs::SpatialIndex index(clustered);
  std::vector<std::int32_t> classes(clustered.size() / 3);
  for (auto& c : classes) c = static_cast<std::int32_t>(rng.below(3));
  const auto one = dvs::smooth_labels(index, classes);
  dvs::ThreadPool::set_num_threads(3);
  const auto three = dvs::smooth_labels(index, classes);
  dvs::ThreadPool::set_num_threads(dvs::ThreadPool::default_threads());
  check_same(three, one);
}

TEST_CASE("smooth_labels fixes an isolated wrong label in a uniform region and leaves the rest") {
  const auto xyz = lattice(9, 9, 2);
  std::vector<std::int32_t> classes(xyz.size() / 3, 2);
  const std::size_t wrong = 4 * 9 + 4;  // the middle of the bottom layer
  classes[wrong] = 5;
  const auto out = dvs::smooth_labels(dvs::SpatialIndex(xyz), classes);
  CHECK(out.changed == 1);
  CHECK(out.classes[wrong] == 2);
  for (std::size_t i = 0; i < classes.size(); ++i)
    if (i != wrong) CHECK(out.classes[i] == 2);
  // Its class now comes from its nearest neighbour (lowest index among the four at 1 m).
  CHECK(out.source[wrong] == static_cast<dvs::index_t>(wrong - 9));
}

TEST_CASE("smooth_labels with kept classes: their points keep their class and still vote") {
  // A line of class 4 (a wire) through a block of class 2: a plain vote takes the line away.
  const auto xyz = lattice(9, 9, 3);
  std::vector<std::int32_t> classes(xyz.size() / 3, 2);
  for (std::size_t x = 0; x < 9; ++x) classes[9 * 9 + 4 * 9 + x] = 4;  // middle layer, middle row
  classes[5] = 3;  // and a lone class-3 point in the bottom layer
  const dvs::SmoothingOptions plain_options{10, 0.0f};
  const auto plain = dvs::smooth_labels(dvs::SpatialIndex(xyz), classes, plain_options);
  std::size_t line_left = 0;
  for (std::size_t x = 0; x < 9; ++x) line_left += plain.classes[9 * 9 + 4 * 9 + x] == 4 ? 1 : 0;
  REQUIRE(line_left < 9);
  dvs::SmoothingOptions keep = plain_options;
  keep.kept_classes = {4};
  const auto kept = dvs::smooth_labels(dvs::SpatialIndex(xyz), classes, keep);
  check_same(kept, dvs::smooth_labels_ref(xyz, classes, keep));
  for (std::size_t i = 0; i < classes.size(); ++i) {
    if (classes[i] == 4) {
      REQUIRE(kept.classes[i] == 4);
      REQUIRE(kept.source[i] == static_cast<dvs::index_t>(i));
    } else {
      REQUIRE(kept.classes[i] == plain.classes[i]);  // the others vote as before, the line's votes included
      REQUIRE(kept.source[i] == plain.source[i]);
    }
  }
  CHECK(kept.classes[5] == 2);  // class 3 is not kept
  CHECK(kept.changed == plain.changed - static_cast<dvs::index_t>(9 - line_left));
}

TEST_CASE("smooth_labels with k = 1 is the identity") {
  const auto xyz = dvs_test::clustered_cloud(800, 3.0, 73).local_positions();
  std::vector<std::int32_t> classes(xyz.size() / 3);
  for (std::size_t i = 0; i < classes.size(); ++i) classes[i] = static_cast<std::int32_t>(i % 5);
  const auto out = dvs::smooth_labels(dvs::SpatialIndex(xyz), classes, {1, 0.0f});
  CHECK(out.classes == classes);
  CHECK(out.changed == 0);
  for (std::size_t i = 0; i < classes.size(); ++i) CHECK(out.source[i] == static_cast<dvs::index_t>(i));
}

TEST_CASE("smooth_labels: ties keep the point's own class, else go to the nearest voter; the radius limits the vote") {
  // Point 0 at the origin, the others along x at 1, 2, 3, 4 m.
  const std::vector<float> line{0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0, 4, 0, 0};
  const auto class_of_first = [](const std::vector<float>& xyz, std::vector<std::int32_t> classes, dvs::index_t k,
                                 float radius = 0.0f) {
    const dvs::SmoothingOptions options{k, radius};
    const auto ref = dvs::smooth_labels_ref(xyz, classes, options);
    check_same(dvs::smooth_labels(dvs::SpatialIndex(xyz), classes, options), ref);
    return ref.classes[0];
  };
  CHECK(class_of_first(line, {0, 1, 2, 2, 2}, 3) == 0);  // one vote each: the own class stays
  CHECK(class_of_first(line, {0, 2, 1, 1, 2}, 5) == 2);  // 2:2 without the own class: 2 votes at 1 m
  CHECK(class_of_first(line, {0, 1, 2, 2, 1}, 5) == 1);
  CHECK(class_of_first(line, {0, 1, 1, 1, 1}, 2) == 0);  // k = 2 is always a tie
  // Four points at 1 m around the origin: k = 4 takes the three of lowest index.
  const std::vector<float> star{0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0};
  CHECK(class_of_first(star, {0, 1, 1, 2, 2}, 4) == 1);
  CHECK(class_of_first(star, {0, 2, 2, 1, 1}, 4) == 2);
  // The radius: at 1.5 m only the point at 1 m votes with point 0 (a tie); the bound is inclusive.
  CHECK(class_of_first(line, {0, 1, 1, 1, 1}, 5) == 1);
  CHECK(class_of_first(line, {0, 1, 1, 1, 1}, 5, 1.5f) == 0);
  CHECK(class_of_first(line, {0, 1, 1, 1, 1}, 5, 2.0f) == 1);

  CHECK_THROWS_AS(dvs::smooth_labels_ref(line, std::vector<std::int32_t>{0, 1}), dvs::error);
  const dvs::SpatialIndex index(line);
  const std::vector<std::int32_t> classes{0, 1, 1, 1, 1};
  CHECK_THROWS_AS(dvs::smooth_labels(index, classes, {0, 0.0f}), dvs::error);
  CHECK_THROWS_AS(dvs::smooth_labels(index, classes, {3, -1.0f}), dvs::error);
}

TEST_CASE("smooth_labels on a real Oakland segment: the reference agrees, the ground truth barely changes" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const auto cloud = dvs_test::read_oakland_ascii(dvs_test::oakland_file("ai"));
  const auto xyz = cloud.local_positions();
  const auto out = dvs::smooth_labels(dvs::SpatialIndex(xyz), cloud.labels);
  // Labels of a real scan are spatially coherent: the vote moves only points on class borders.
  CHECK(out.changed > 0);
  CHECK(out.changed < cloud.size() / 20);
  // The reference is quadratic: compare on the first 2000 points (a scan line run, with duplicates).
  const std::vector<float> part(xyz.begin(), xyz.begin() + 3 * 2000);
  const std::vector<std::int32_t> part_labels(cloud.labels.begin(), cloud.labels.begin() + 2000);
  check_same(dvs::smooth_labels(dvs::SpatialIndex(part), part_labels, {10, 0.5f}),
             dvs::smooth_labels_ref(part, part_labels, {10, 0.5f}));
}

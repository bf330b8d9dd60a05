#include <doctest/doctest.h>

#include <cmath>

#include "data/helpers.hpp"
#include "dvs/data/label_transfer.hpp"

TEST_CASE("transfer_labels from a subsample: every point takes its own cell's result") {
  const auto cloud = dvs_test::clustered_cloud(20000, 5.0, 51);
  const double s = 0.05;
  const auto sub = dvs::subsample(cloud, s);
  // Neighbouring kept points get different classes, so a wrong source shows.
  std::vector<std::int32_t> classes(sub.kept.size());
  for (std::size_t j = 0; j < classes.size(); ++j) classes[j] = static_cast<std::int32_t>(j % 7);
  const auto labels = dvs::transfer_labels(sub, classes);
  REQUIRE(static_cast<dvs::index_t>(labels.size()) == cloud.size());
  for (std::size_t j = 0; j < sub.kept.size(); ++j)
    CHECK(labels[static_cast<std::size_t>(sub.kept[j])] == classes[j]);  // kept points keep their own
  const auto xyz = cloud.local_positions();
  for (std::size_t i = 0; i < labels.size(); i += 13) {
    const auto src = static_cast<std::size_t>(sub.kept[static_cast<std::size_t>(sub.representative[i])]);
    CHECK(labels[i] == classes[static_cast<std::size_t>(sub.representative[i])]);
    const double d = std::hypot(xyz[3 * i] - xyz[3 * src], xyz[3 * i + 1] - xyz[3 * src + 1], xyz[3 * i + 2] - xyz[3 * src + 2]);
    CHECK(d <= s * std::sqrt(3.0) + 1e-5);
  }
  // Probabilities: rows move with the labels.
  const dvs::index_t nc = 3;
  std::vector<float> probs(sub.kept.size() * 3);
  for (std::size_t k = 0; k < probs.size(); ++k) probs[k] = static_cast<float>(k);
  const auto all = dvs::transfer_probabilities(sub, probs, nc);
  REQUIRE(all.size() == labels.size() * 3);
  for (std::size_t i = 0; i < labels.size(); i += 17)
    for (std::size_t c = 0; c < 3; ++c)
      CHECK(all[3 * i + c] == probs[3 * static_cast<std::size_t>(sub.representative[i]) + c]);
  CHECK_THROWS_AS(dvs::transfer_labels(sub, std::vector<std::int32_t>(3)), dvs::error);
  CHECK_THROWS_AS(dvs::transfer_probabilities(sub, probs, 4), dvs::error);
}

TEST_CASE("transfer_labels between unrelated sets: the nearest classified point") {
  const auto source_cloud = dvs_test::clustered_cloud(3000, 4.0, 61, 0.5);
  const auto target_cloud = dvs_test::clustered_cloud(2000, 4.0, 62, 0.5);
  auto source_xyz = source_cloud.local_positions();
  auto target_xyz = target_cloud.local_positions();
  const dvs::SpatialIndex source(source_xyz);
  const auto nearest = dvs::nearest_points(source, target_xyz);
  const auto want = dvs::nearest_distance2_ref(source_xyz, target_xyz);
  REQUIRE(nearest.size() == want.size());
  for (std::size_t i = 0; i < nearest.size(); ++i) {
    const auto p = source.point(nearest[i]);
    const float dx = p[0] - target_xyz[3 * i], dy = p[1] - target_xyz[3 * i + 1], dz = p[2] - target_xyz[3 * i + 2];
    CHECK(dx * dx + dy * dy + dz * dz == doctest::Approx(want[i]).epsilon(1e-5).scale(1e-9));
  }
  std::vector<std::int32_t> classes(3000);
  for (std::size_t j = 0; j < classes.size(); ++j) classes[j] = static_cast<std::int32_t>(j);
  const auto labels = dvs::transfer_labels(source, classes, target_xyz);
  for (std::size_t i = 0; i < labels.size(); ++i) CHECK(labels[i] == static_cast<std::int32_t>(nearest[i]));
  // Transferring a set onto itself returns every point's own class (distinct points here).
  const auto self = dvs::transfer_labels(source, classes, source_xyz);
  int same = 0;
  for (std::size_t j = 0; j < self.size(); ++j) same += self[j] == classes[j] ? 1 : 0;
  CHECK(same >= 2900);  // the cloud holds exact duplicates, which may answer for each other
  CHECK_THROWS_AS(dvs::transfer_labels(source, std::vector<std::int32_t>(2), target_xyz), dvs::error);
  const dvs::SpatialIndex empty(std::vector<float>{});
  CHECK_THROWS_AS(dvs::nearest_points(empty, target_xyz), dvs::error);
}

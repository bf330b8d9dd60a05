#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "dvs/pipeline/classify_cloud.hpp"
#include "tiny_street.hpp"

using dvs_test::TinyStreetNet;

namespace {

dvs::Network<TinyStreetNet> tiny_network() {
  dvs::Network<TinyStreetNet> net(9, 7);
  net.info().voxel_sizes = {0.1, 0.25};  // reach 8 * 0.25 = 2 m
  return net;
}

/// 0.5 m classification cells over a 5 cm input: a few hundred centres of the tiny street.
dvs::ClassifyConfig coarse_config() {
  dvs::ClassifyConfig config;
  config.cell = 0.5;
  config.refine_cells.clear();
  config.input_cell = 0.05;
  return config;
}

}  // namespace

TEST_CASE("classify_cloud labels every point, and small tiles give exactly the single-pass labels") {
  const dvs::PointCloud cloud = dvs_test::tiny_street(3, 10.0);
  auto net = tiny_network();
  dvs::ClassifyConfig config = coarse_config();
  config.tile_size = 0.0;
  const dvs::Classification single = dvs::classify_cloud(net, cloud, config);
  REQUIRE(single.classes.size() == static_cast<std::size_t>(cloud.size()));
  REQUIRE(single.confidence.size() == single.classes.size());
  CHECK(single.tiles == 1);
  CHECK(single.centres > 100);
  for (std::size_t i = 0; i < single.classes.size(); ++i) {
    REQUIRE(single.classes[i] >= 0);
    REQUIRE(single.classes[i] < 9);
    REQUIRE(single.confidence[i] >= 1.0f / 9.0f - 1e-6f);
    REQUIRE(single.confidence[i] <= 1.0f + 1e-6f);
  }

  config.tile_size = 1.5;  // smaller than the 2 m reach: every grid crosses tile borders
  dvs::index_t last_done = 0, calls = 0;
  const dvs::Classification tiled = dvs::classify_cloud(net, cloud, config, [&](dvs::index_t done, dvs::index_t total) {
    CHECK(done > last_done);
    CHECK(total == single.centres);
    last_done = done;
    ++calls;
  });
  CHECK(tiled.tiles > 20);
  CHECK(last_done == single.centres);
  CHECK(calls >= tiled.tiles);
  CHECK(tiled.classes == single.classes);
  float worst = 0.0f;
  for (std::size_t i = 0; i < tiled.confidence.size(); ++i)
    worst = std::max(worst, std::abs(tiled.confidence[i] - single.confidence[i]));
  CHECK(worst <= 1e-5f);
}

namespace {

/// The tiny street at millimetre resolution, as scans store it (so many points lie on cell faces).
dvs::PointCloud millimetre_street() {
  dvs::PointCloud cloud = dvs_test::tiny_street(5, 10.0);
  for (auto* axis : {&cloud.x, &cloud.y, &cloud.z})
    for (double& v : *axis) v = std::round(v * 1000.0) / 1000.0;
  return cloud;
}

/// `copies` of the cloud's points, copy c moved by start + c * step (labels dropped).
dvs::PointCloud copies_of(const dvs::PointCloud& cloud, int copies, std::array<double, 3> step,
                          std::array<double, 3> start = {0.0, 0.0, 0.0}) {
  dvs::PointCloud out;
  for (int c = 0; c < copies; ++c)
    for (std::size_t i = 0; i < cloud.x.size(); ++i)
      out.push_back(cloud.x[i] + start[0] + c * step[0], cloud.y[i] + start[1] + c * step[1],
                    cloud.z[i] + start[2] + c * step[2]);
  out.choose_offset();
  return out;
}

}  // namespace

TEST_CASE("classify_cloud: the labels do not depend on where the scan lies") {
  const dvs::PointCloud local = copies_of(millimetre_street(), 1, {0.0, 0.0, 0.0});
  auto net = tiny_network();
  for (float& w : net.parameters()) w *= 3.0f;  // sharpen, so the untrained network predicts several classes
  dvs::ClassifyConfig config = coarse_config();
  config.tile_size = 4.0;
  config.refine_cells = {0.25};
  const dvs::Classification want = dvs::classify_cloud(net, local, config);
  std::vector<int> seen(9, 0);
  for (const auto c : want.classes) seen[static_cast<std::size_t>(c)] = 1;
  REQUIRE(std::count(seen.begin(), seen.end(), 1) >= 2);
  const auto n = static_cast<std::size_t>(local.size());
  const auto same_labels = [&](const dvs::Classification& got, std::size_t copy) {
    return std::equal(want.classes.begin(), want.classes.end(), got.classes.begin() + static_cast<std::ptrdiff_t>(copy * n));
  };

  SUBCASE("moved into UTM coordinates by whole metres") {
    const dvs::PointCloud moved = copies_of(local, 1, {0.0, 0.0, 0.0}, {512000.0, 4100000.0, 150.0});
    CHECK(same_labels(dvs::classify_cloud(net, moved, config), 0));
  }
  SUBCASE("repeated side by side, 137 m apart (not whole tiles), in one cloud") {
    const dvs::Classification got = dvs::classify_cloud(net, copies_of(local, 3, {137.0, 0.0, 2.0}), config);
    for (std::size_t copy = 0; copy < 3; ++copy) CHECK(same_labels(got, copy));
  }
  SUBCASE("two sites 250 km apart in one cloud, each in its own tiles") {
    const dvs::Classification got = dvs::classify_cloud(net, copies_of(local, 2, {250000.0, -31000.0, 0.0}), config);
    CHECK(same_labels(got, 0));
    CHECK(same_labels(got, 1));
  }
}

TEST_CASE("classify_cloud: the margin is the network's reach plus one input cell") {
  CHECK(dvs::classify_margin({0.05, 0.10, 0.15}, 32, 0.02) == doctest::Approx(16 * 0.15 + 0.02).epsilon(1e-3));
}

TEST_CASE("classify_cloud rejects an empty cloud and a network without voxel sizes") {
  auto net = tiny_network();
  CHECK_THROWS_WITH_AS(dvs::classify_cloud(net, dvs::PointCloud{}), doctest::Contains("no point"), dvs::error);
  net.info().voxel_sizes = {0.1};
  const dvs::PointCloud cloud = dvs_test::tiny_street(3, 10.0);
  CHECK_THROWS_WITH_AS(dvs::classify_cloud(net, cloud), doctest::Contains("voxel sizes"), dvs::error);
}

TEST_CASE("classify_cloud keeps the probability rows on request and applies class weights to them") {
  const dvs::PointCloud cloud = dvs_test::tiny_street(3, 10.0);
  auto net = tiny_network();
  dvs::ClassifyConfig config = coarse_config();
  const dvs::Classification plain = dvs::classify_cloud(net, cloud, config);
  CHECK(plain.probabilities.empty());
  config.keep_probabilities = true;
  const dvs::Classification kept = dvs::classify_cloud(net, cloud, config);
  REQUIRE(kept.probabilities.size() == kept.classes.size() * 9);
  CHECK(kept.classes == plain.classes);
  for (std::size_t i = 0; i < kept.classes.size(); ++i) {
    const float* row = kept.probabilities.data() + 9 * i;
    double sum = 0.0;
    for (int c = 0; c < 9; ++c) sum += row[c];
    REQUIRE(sum == doctest::Approx(1.0).epsilon(1e-5));
    REQUIRE(row[kept.classes[i]] == kept.confidence[i]);
  }

  // All-one weights change nothing; other weights give argmax(p * w) of the kept rows.
  config.class_weights.assign(9, 1.0);
  const dvs::Classification ones = dvs::classify_cloud(net, cloud, config);
  CHECK(ones.classes == plain.classes);
  CHECK(ones.confidence == plain.confidence);
  config.class_weights = {1.0, 0.5, 3.0, 0.0, 1.0, 2.0, 0.1, 1.0, 0.0};
  const dvs::Classification weighted = dvs::classify_cloud(net, cloud, config);
  CHECK(weighted.probabilities == kept.probabilities);  // the network's rows, before the weights
  std::size_t changed = 0;
  for (std::size_t i = 0; i < weighted.classes.size(); ++i) {
    const dvs::WeightedChoice expect = dvs::apply_class_weights(kept.probabilities.data() + 9 * i, config.class_weights);
    REQUIRE(weighted.classes[i] == expect.best);
    REQUIRE(weighted.confidence[i] == expect.confidence);
    REQUIRE(weighted.classes[i] != 3);
    changed += weighted.classes[i] != plain.classes[i] ? 1 : 0;
  }
  CHECK(changed > 0);  // the weights were strong enough to matter on this cloud
  config.class_weights = {1.0, 1.0};
  CHECK_THROWS_WITH_AS(dvs::classify_cloud(net, cloud, config), doctest::Contains("2 weight(s) for 9 classes"), dvs::error);
}

TEST_CASE("classify_cloud with views averages the network's probabilities over the turned grids") {
  const dvs::PointCloud cloud = dvs_test::tiny_street(3, 10.0);
  auto net = tiny_network();
  // Sharpen the untrained network (near-uniform outputs hardly depend on the view).
  for (float& w : net.parameters()) w *= 3.0f;
  dvs::ClassifyConfig config = coarse_config();
  config.tile_size = 0.0;
  config.keep_probabilities = true;
  config.views = 4;
  const dvs::Classification averaged = dvs::classify_cloud(net, cloud, config);
  config.views = 1;
  const dvs::Classification single = dvs::classify_cloud(net, cloud, config);

  // The same by hand for the first centres: one tile, so the network's input is the whole cloud
  // subsampled at input_cell, and each centre's own row is its probabilities.
  const dvs::Subsample centres = dvs::subsample(cloud, config.cell);
  const dvs::Subsample input = dvs::subsample(cloud, config.input_cell);
  const dvs::detail::TileFrame frame = dvs::detail::tile_frame(cloud, input.kept);
  const dvs::SpatialIndex index(frame.local_positions(cloud, input.kept), 1.0f);
  dvs::VoxelizerConfig vc;
  vc.voxel_sizes = {0.1f, 0.25f};
  vc.grid = 16;
  vc.threads = 1;
  const dvs::Voxelizer voxelizer(index, vc);
  const dvs::index_t batch = 12;
  std::vector<std::array<float, 3>> positions;
  for (dvs::index_t j = 0; j < batch; ++j) positions.push_back(frame.local(cloud, centres.kept[static_cast<std::size_t>(j)]));
  std::vector<float> grids(static_cast<std::size_t>(voxelizer.output_size(batch))), turned(grids.size());
  voxelizer.voxelize(std::span<const std::array<float, 3>>(positions), grids);
  std::vector<double> expected(static_cast<std::size_t>(batch * 9), 0.0);
  for (const auto& view : dvs::test_time_views(4)) {
    dvs::apply_grid_view(grids, turned, vc.grid, view);
    const std::vector<float> p = net.predict(turned.data(), batch);
    for (std::size_t i = 0; i < p.size(); ++i) expected[i] += p[i] / 4.0;
  }
  double worst = 0.0, moved = 0.0;
  for (dvs::index_t j = 0; j < batch; ++j) {
    const auto point = static_cast<std::size_t>(centres.kept[static_cast<std::size_t>(j)]);
    for (std::size_t c = 0; c < 9; ++c) {
      const float got = averaged.probabilities[point * 9 + c];
      worst = std::max(worst, std::abs(got - expected[static_cast<std::size_t>(j) * 9 + c]));
      moved = std::max(moved, std::abs(static_cast<double>(got) - single.probabilities[point * 9 + c]));
    }
  }
  CHECK(worst <= 1e-6);
  CHECK(moved > 1e-3);  // the views did change the rows, so the check above tells averaging from none
  for (std::size_t i = 0; i < averaged.classes.size(); ++i) {
    const float* row = averaged.probabilities.data() + 9 * i;
    REQUIRE(row[averaged.classes[i]] == averaged.confidence[i]);
    REQUIRE(*std::max_element(row, row + 9) == averaged.confidence[i]);
  }

  config.views = 3;
  CHECK_THROWS_WITH_AS(dvs::classify_cloud(net, cloud, config), doctest::Contains("1, 2, 4 or 8 views"), dvs::error);
}

TEST_CASE("classify_cloud with refine cells relabels the boundary points as a pass at the finer cell does") {
  const dvs::PointCloud cloud = dvs_test::tiny_street(3, 10.0);
  auto net = tiny_network();
  for (float& w : net.parameters()) w *= 3.0f;  // sharpen, so the untrained network predicts several classes
  dvs::ClassifyConfig config = coarse_config();
  config.tile_size = 3.0;
  config.keep_probabilities = true;
  const dvs::Classification coarse = dvs::classify_cloud(net, cloud, config);
  config.cell = 0.25;
  const dvs::Classification fine = dvs::classify_cloud(net, cloud, config);
  config.cell = 0.5;
  config.refine_cells = {0.25};
  dvs::index_t last_done = 0, last_total = 0;
  const dvs::Classification refined = dvs::classify_cloud(net, cloud, config, [&](dvs::index_t done, dvs::index_t total) {
    last_done = done;
    last_total = total;
  });

  const std::vector<std::uint8_t> near = dvs::class_boundary_points_ref(cloud, coarse.classes, 0.25);
  const dvs::Subsample fine_cells = dvs::subsample(cloud, 0.25);
  dvs::index_t marked = 0, fine_centres_near = 0;
  for (const auto f : near) marked += f;
  for (const dvs::index_t k : fine_cells.kept) fine_centres_near += near[static_cast<std::size_t>(k)];
  REQUIRE(marked > 0);
  REQUIRE(marked < cloud.size());
  CHECK(refined.refined_points == marked);
  CHECK(refined.centres == coarse.centres + fine_centres_near);
  CHECK(refined.refined_centres == fine_centres_near);
  CHECK(last_done == refined.centres);
  CHECK(last_total == refined.centres);

  // Where the time went: every step measured, none counted twice (the steps fit in the whole).
  const dvs::ClassifyTimings& t = refined.timings;
  const double steps = t.subsampling + t.gathering + t.voxelization + t.network + t.boundaries + t.transfer;
  CHECK(t.network > 0.0);
  CHECK(t.voxelization > 0.0);
  CHECK(t.gathering > 0.0);
  CHECK(t.subsampling > 0.0);
  CHECK(t.boundaries > 0.0);
  CHECK(t.transfer > 0.0);
  CHECK(steps <= t.total);

  std::size_t wrong = 0, differ = 0;
  float worst = 0.0f;
  for (std::size_t i = 0; i < near.size(); ++i) {
    const dvs::Classification& expected = near[i] != 0 ? fine : coarse;
    wrong += refined.classes[i] != expected.classes[i] ? 1 : 0;
    differ += fine.classes[i] != coarse.classes[i] ? 1 : 0;
    worst = std::max(worst, std::abs(refined.confidence[i] - expected.confidence[i]));
    for (std::size_t c = 0; c < 9; ++c)
      worst = std::max(worst, std::abs(refined.probabilities[9 * i + c] - expected.probabilities[9 * i + c]));
  }
  CHECK(wrong == 0);
  CHECK(worst <= 1e-5f);
  CHECK(differ > 0);  // the two passes disagree somewhere, so the check above can tell them apart
  CHECK(refined.classes != coarse.classes);

  config.refine_cells = {0.25, 0.25};
  CHECK_THROWS_WITH_AS(dvs::classify_cloud(net, cloud, config), doctest::Contains("finer than the cell before it"),
                       dvs::error);
  config.refine_cells = {0.5};
  CHECK_THROWS_WITH_AS(dvs::classify_cloud(net, cloud, config), doctest::Contains("0.500000 m after 0.500000 m"),
                       dvs::error);
}

TEST_CASE("classify_cloud with adapted priors: EM on the coarse centres, then those weights in every pass") {
  const dvs::PointCloud cloud = dvs_test::tiny_street(3, 10.0);
  auto net = tiny_network();
  for (float& w : net.parameters()) w *= 3.0f;  // several classes predicted, with unequal shares
  dvs::ClassifyConfig config = coarse_config();
  config.tile_size = 3.0;
  config.keep_probabilities = true;
  const dvs::Classification plain = dvs::classify_cloud(net, cloud, config);
  config.adapt_prior_exponent = 1.0;
  const dvs::Classification adapted = dvs::classify_cloud(net, cloud, config);
  // Every point carries its centre's row, so EM over the points is EM over the centres counted
  // for their points.
  const dvs::PriorAdaptation expect = dvs::adapt_priors(plain.probabilities, 9);
  REQUIRE(adapted.adapted_priors.size() == 9);
  for (std::size_t c = 0; c < 9; ++c) CHECK(adapted.adapted_priors[c] == doctest::Approx(expect.priors[c]).epsilon(1e-6));
  CHECK(adapted.adapted_weights == dvs::prior_weights(adapted.adapted_priors, 1.0));
  CHECK(adapted.probabilities == plain.probabilities);  // the network's rows, before the weights
  std::size_t changed = 0;
  for (std::size_t i = 0; i < adapted.classes.size(); ++i) {
    const dvs::WeightedChoice choice = dvs::apply_class_weights(plain.probabilities.data() + 9 * i, adapted.adapted_weights);
    REQUIRE(adapted.classes[i] == choice.best);
    REQUIRE(adapted.confidence[i] == choice.confidence);
    changed += adapted.classes[i] != plain.classes[i] ? 1 : 0;
  }
  CHECK(changed > 0);

  // With refinement: the same as giving those weights from the start, boundaries included.
  config.refine_cells = {0.25};
  config.keep_probabilities = false;
  const dvs::Classification refined = dvs::classify_cloud(net, cloud, config);
  CHECK(refined.adapted_weights == adapted.adapted_weights);
  dvs::ClassifyConfig fixed = config;
  fixed.adapt_prior_exponent = -1.0;
  fixed.class_weights = adapted.adapted_weights;
  const dvs::Classification weighted = dvs::classify_cloud(net, cloud, fixed);
  CHECK(refined.refined_centres > 0);
  CHECK(refined.refined_centres == weighted.refined_centres);
  CHECK(refined.classes == weighted.classes);
  CHECK(refined.confidence == weighted.confidence);
  CHECK(weighted.adapted_priors.empty());

  // Exponent 0 weighs nothing: the network's own classes.
  config.refine_cells.clear();
  config.adapt_prior_exponent = 0.0;
  CHECK(dvs::classify_cloud(net, cloud, config).classes == plain.classes);
  config.class_weights.assign(9, 1.0);
  CHECK_THROWS_WITH_AS(dvs::classify_cloud(net, cloud, config), doctest::Contains("not both"), dvs::error);
  config.class_weights.clear();
  config.adapt_prior_exponent = -0.5;
  CHECK_THROWS_AS(dvs::classify_cloud(net, cloud, config), dvs::error);
}

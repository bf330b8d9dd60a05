#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "dvs/io/las.hpp"
#include "dvs/io/ply.hpp"
#include "dvs/io/read_cloud.hpp"
#include "dvs/io/write_cloud.hpp"
#include "dvs/pipeline/classify_cloud.hpp"
#include "dvs/pipeline/out_of_core.hpp"
#include "tiny_street.hpp"

using dvs_test::TinyStreetNet;

namespace {

dvs::Network<TinyStreetNet> sharp_network() {
  dvs::Network<TinyStreetNet> net(9, 7);
  net.info().voxel_sizes = {0.1, 0.25};  // reach 8 * 0.25 = 2 m
  for (float& w : net.parameters()) w *= 3.0f;  // several classes from an untrained network
  return net;
}

/// A 1 m pass refined at 0.5 m over a 5 cm input, as dvs classify runs (coarser).
dvs::ClassifyConfig refined_config() {
  dvs::ClassifyConfig config;
  config.cell = 1.0;
  config.refine_cells = {0.5};
  config.input_cell = 0.05;
  return config;
}

/// Copies of the tiny street at millimetres in UTM-like coordinates, each 250 m from the last.
dvs::PointCloud streets(int copies) {
  const dvs::PointCloud street = dvs_test::tiny_street(3, 10.0);
  dvs::PointCloud out;
  for (int copy = 0; copy < copies; ++copy)
    for (std::size_t i = 0; i < street.x.size(); ++i) {
      out.push_back(std::round((street.x[i] + 651234.0 + 250.0 * copy) * 1000.0) / 1000.0,
                    std::round((street.y[i] + 5412345.0 + 3.0 * copy) * 1000.0) / 1000.0,
                    std::round((street.z[i] + 40.0) * 1000.0) / 1000.0);
      out.labels.push_back(street.labels[i]);
    }
  return out;
}

struct Labels {
  std::vector<std::int32_t> classes;
  std::vector<float> confidence;
};

Labels read_results(const dvs::OutOfCoreResult& r) {
  Labels out;
  out.classes.resize(static_cast<std::size_t>(r.points));
  out.confidence.resize(out.classes.size());
  dvs::OutOfCoreResults results(r.results_path);
  results.read(0, out.classes, out.confidence);
  return out;
}

/// The out-of-core results, checked against the in-memory ones: the same classes, confidences
/// within float rounding.
Labels check_same_labels(const dvs::OutOfCoreResult& r, const dvs::Classification& memory) {
  Labels labels = read_results(r);
  CHECK(labels.classes == memory.classes);
  float worst = 0.0f;
  for (std::size_t i = 0; i < labels.confidence.size(); ++i)
    worst = std::max(worst, std::abs(labels.confidence[i] - memory.confidence[i]));
  CHECK(worst <= 1e-5f);
  return labels;
}

/// Small chunks and a small spill buffer: many appends to every tile file.
dvs::OutOfCoreConfig spilling_config(const std::string& work) {
  dvs::OutOfCoreConfig ooc;
  ooc.work_dir = work;
  ooc.chunk_points = 1000;
  ooc.spill_buffer_bytes = 20000;
  return ooc;
}

void check_equal_to_in_memory(const std::string& path) {
  auto net = sharp_network();
  dvs::PointCloud cloud = dvs::read_cloud(path);
  cloud.choose_offset();
  dvs::ClassifyConfig config = refined_config();
  const dvs::Classification memory = dvs::classify_cloud(net, cloud, config);
  REQUIRE(memory.refined_points > 0);

  config.tile_size = 1.4;  // rounded up to 2 m, a multiple of both cells: as small as the reach, so
                           // every grid crosses tile borders
  const std::string work = dvs_test::fresh_folder("ooc_" + std::filesystem::path(path).filename().string());
  std::vector<std::string> stages;
  const dvs::OutOfCoreResult r =
      dvs::classify_out_of_core(net, path, config, spilling_config(work), [&](const std::string& s, dvs::index_t, dvs::index_t) {
        if (stages.empty() || stages.back() != s) stages.push_back(s);
      });
  CHECK(r.tile_size == doctest::Approx(2.0));
  CHECK(r.points == cloud.size());
  CHECK(r.offset == cloud.offset);
  CHECK(r.tiles > 20);
  CHECK(r.tile_passes == 2 * r.tiles);
  CHECK(r.resumed == 0);
  CHECK(r.centres == memory.centres);
  CHECK(r.refined_centres == memory.refined_centres);
  CHECK(r.refined_points == memory.refined_points);
  CHECK(stages == std::vector<std::string>{"summary", "spill", "pass 1 of 2", "pass 2 of 2", "merge"});
  const Labels labels = check_same_labels(r, memory);
  std::set<std::int32_t> distinct(labels.classes.begin(), labels.classes.end());
  CHECK(distinct.size() > 1);  // so equal labels say something
  dvs::remove_out_of_core_work(work);
  CHECK(!std::filesystem::exists(work));
}

/// Runs classify_out_of_core and stops it, as a kill would, halfway through its second pass;
/// returns the tiles of that pass done by then (at least one).
dvs::index_t kill_halfway_through_pass_2(dvs::Network<TinyStreetNet>& net, const std::string& input,
                                         const dvs::ClassifyConfig& config, const dvs::OutOfCoreConfig& ooc) {
  struct Killed {};
  dvs::index_t seen = 0;
  CHECK_THROWS_AS(dvs::classify_out_of_core(net, input, config, ooc,
                                            [&](const std::string& stage, dvs::index_t done, dvs::index_t total) {
                                              if (stage == "pass 2 of 2" && done == total / 2) {
                                                seen = done;
                                                throw Killed{};
                                              }
                                            }),
                  Killed);
  REQUIRE(seen > 0);
  return seen;
}

}  // namespace

TEST_CASE("classify_out_of_core gives the in-memory labels point for point (LAS, binary PLY, CSV)") {
  const dvs::PointCloud two = streets(2);
  const std::string folder = dvs_test::fresh_folder("ooc_inputs");
  SUBCASE("LAS") {
    const std::string las = folder + "/streets.las";
    dvs::write_las(las, two);
    check_equal_to_in_memory(las);
  }
  SUBCASE("binary PLY") {
    const std::string ply = folder + "/streets.ply";
    dvs::write_ply(ply, two);
    check_equal_to_in_memory(ply);
  }
  SUBCASE("CSV") {
    const std::string csv = folder + "/streets.csv";
    dvs::write_cloud(csv, two);
    check_equal_to_in_memory(csv);
  }
}

TEST_CASE("classify_out_of_core adapts the priors as classify_cloud does, and resumes after the adaptation") {
  const std::string folder = dvs_test::fresh_folder("ooc_adapt");
  const std::string las = folder + "/streets.las";
  dvs::write_las(las, streets(2));
  auto net = sharp_network();
  dvs::PointCloud cloud = dvs::read_cloud(las);
  cloud.choose_offset();
  dvs::ClassifyConfig config = refined_config();
  const dvs::Classification plain = dvs::classify_cloud(net, cloud, config);
  config.adapt_prior_exponent = 1.0;
  const dvs::Classification memory = dvs::classify_cloud(net, cloud, config);
  REQUIRE(memory.adapted_weights.size() == 9);
  CHECK(memory.classes != plain.classes);  // the weights change labels, so equal labels below say something

  config.tile_size = 1.4;  // tiles smaller than the reach, as above
  const std::string work = folder + "/work";
  std::vector<std::string> stages;
  const dvs::OutOfCoreResult r =
      dvs::classify_out_of_core(net, las, config, spilling_config(work), [&](const std::string& s, dvs::index_t, dvs::index_t) {
        if (stages.empty() || stages.back() != s) stages.push_back(s);
      });
  CHECK(stages == std::vector<std::string>{"summary", "spill", "pass 1 of 2", "priors", "pass 2 of 2", "merge"});
  REQUIRE(r.adapted_priors.size() == memory.adapted_priors.size());
  // The EM sums the centres in another order and stops within its tolerance (1e-7 a prior).
  for (std::size_t c = 0; c < r.adapted_priors.size(); ++c) {
    CHECK(r.adapted_priors[c] == doctest::Approx(memory.adapted_priors[c]).epsilon(1e-5));
    CHECK(r.adapted_weights[c] == doctest::Approx(memory.adapted_weights[c]).epsilon(1e-5));
  }
  CHECK(r.refined_points == memory.refined_points);
  check_same_labels(r, memory);
  dvs::remove_out_of_core_work(work);

  // Killed in the refine pass, after the adaptation: started again, it keeps the recorded priors
  // and classifies only the tiles left.
  const dvs::index_t seen = kill_halfway_through_pass_2(net, las, config, spilling_config(work));
  CHECK(std::filesystem::exists(work + "/adapted.txt"));
  const dvs::OutOfCoreResult resumed = dvs::classify_out_of_core(net, las, config, spilling_config(work));
  CHECK(resumed.resumed == r.tiles + seen);
  CHECK(resumed.adapted_priors == r.adapted_priors);
  CHECK(read_results(resumed).classes == memory.classes);
  dvs::remove_out_of_core_work(work);
}

TEST_CASE("classify_out_of_core resumes a killed run without classifying done tiles again") {
  const std::string folder = dvs_test::fresh_folder("ooc_resume");
  const std::string las = folder + "/streets.las";
  dvs::write_las(las, streets(1));
  auto net = sharp_network();
  dvs::ClassifyConfig config = refined_config();
  config.tile_size = 2.0;
  const std::string work = folder + "/work";
  const dvs::OutOfCoreConfig ooc = spilling_config(work);
  const dvs::OutOfCoreResult whole = dvs::classify_out_of_core(net, las, config, ooc);
  const Labels expected = read_results(whole);
  dvs::remove_out_of_core_work(work);

  // Killed in the middle of the second pass.
  const dvs::index_t seen = kill_halfway_through_pass_2(net, las, config, ooc);
  CHECK(!std::filesystem::exists(work + "/results.bin"));
  const dvs::OutOfCoreResult resumed = dvs::classify_out_of_core(net, las, config, ooc);
  CHECK(resumed.resumed == whole.tiles + seen);
  CHECK(resumed.tile_passes == whole.tiles - seen);
  CHECK(read_results(resumed).classes == expected.classes);

  // A run with other settings does not take the folder's tiles.
  config.refine_cells = {};
  const dvs::OutOfCoreResult other = dvs::classify_out_of_core(net, las, config, ooc);
  CHECK(other.resumed == 0);
  CHECK(other.tile_passes == other.tiles);
  dvs::remove_out_of_core_work(work);
}

TEST_CASE("classify_out_of_core refuses what it cannot do, naming it") {
  const std::string folder = dvs_test::fresh_folder("ooc_errors");
  auto net = sharp_network();
  const dvs::ClassifyConfig config = refined_config();
  dvs::OutOfCoreConfig ooc = spilling_config(folder + "/work");
  const std::string ascii = folder + "/streets.ply";
  dvs::PlyWriteOptions as_text;
  as_text.encoding = dvs::PlyEncoding::ascii;
  dvs::write_ply(ascii, streets(1), as_text);
  CHECK_THROWS_WITH_AS(dvs::classify_out_of_core(net, ascii, config, ooc),
                       doctest::Contains("cannot be classified out of core: an ascii PLY file"), dvs::error);
  const std::string las = folder + "/streets.las";
  dvs::write_las(las, streets(1));
  dvs::ClassifyConfig keep = config;
  keep.keep_probabilities = true;
  CHECK_THROWS_WITH_AS(dvs::classify_out_of_core(net, las, keep, ooc), doctest::Contains("keep_probabilities"), dvs::error);
  // A folder of the user's is never cleared.
  const std::string mine = folder + "/mine";
  std::filesystem::create_directories(mine);
  std::ofstream(mine + "/notes.txt") << "mine\n";
  ooc.work_dir = mine;
  CHECK_THROWS_WITH_AS(dvs::classify_out_of_core(net, las, config, ooc), doctest::Contains("is not an out-of-core work folder"),
                       dvs::error);
  CHECK_THROWS_WITH_AS(dvs::remove_out_of_core_work(mine), doctest::Contains("not removed"), dvs::error);
  CHECK(std::filesystem::exists(mine + "/notes.txt"));
  // A tile fuller than the memory allows stops the run after the spill, asking for smaller tiles.
  dvs::OutOfCoreConfig tight = ooc;
  tight.work_dir = folder + "/tight";
  tight.max_tile_points = 100;
  CHECK_THROWS_WITH_AS(dvs::classify_out_of_core(net, las, config, tight),
                       doctest::Contains("points, more than the 100 the memory limit allows; classify it with a smaller tile size"),
                       dvs::error);
  dvs::ClassifyConfig odd = config;
  odd.cell = 0.3;
  odd.refine_cells = {0.123457};
  ooc.work_dir = folder + "/work";
  CHECK_THROWS_WITH_AS(dvs::classify_out_of_core(net, las, odd, ooc), doctest::Contains("no tile edge up to 1000 m"), dvs::error);
}

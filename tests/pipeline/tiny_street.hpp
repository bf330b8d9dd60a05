#pragma once
// Shared fixtures of the pipeline tests: a short synthetic street and a tiny two-scale network
// built from the paper's layer types (16^3 grids, 2-8 channels) so training takes milliseconds.
#include <filesystem>
#include <string>

#include "support/temp_dir.hpp"
#include "dvs/net/models.hpp"
#include "dvs/net/network.hpp"
#include "dvs/synth/synthesize_street.hpp"

namespace dvs_test {

using TinyExtractor = dvs::DVSExtractor<16, 2, 2, 4, 4, 8, 2>;  // 16 -> 14 -> 12 -> 6 -> 4 -> 2 -> 1; 4 -> 8
using TinyStreetNet = dvs::MSK_DVS<2, TinyExtractor>;        // the street's 9 classes
}  // namespace dvs_test

// Compiled once, in tiny_street.cpp, for the test files that train or run it.
extern template struct dvs::ArchitecturePasses<dvs_test::TinyStreetNet>;

namespace dvs_test {

/// A street of `length` metres (at least 10).
inline dvs::PointCloud tiny_street(std::uint64_t seed, double length = 10.0) {
  dvs::StreetConfig c = dvs::StreetConfig::small();
  c.seed = seed;
  c.length = length;
  c.threads = 1;
  return dvs::synthesize_street(c);
}

/// A fresh, empty folder `name` inside this run's own scratch folder (removed at exit).
inline std::string fresh_folder(const std::string& name) {
  static const dvs::test::TempDir scratch("pipeline");
  const std::string path = scratch.file(name);
  std::filesystem::remove_all(path);
  std::filesystem::create_directories(path);
  return path;
}

}  // namespace dvs_test

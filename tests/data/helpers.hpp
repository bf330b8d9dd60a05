#pragma once
// Test helpers of the data area. A reader of the Oakland 3-D ascii segments ('#' header lines, then `x y z label conf`),
// so the data tests do not depend on the io area.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "dvs/core/error.hpp"
#include "support/error_message.hpp"
#include "dvs/data/point_cloud.hpp"

namespace dvs_test {

/// An Oakland 3-D part2 segment under $DVS_DATA_DIR (the tests check that it is set first:
/// support/skip.hpp's DVS_REQUIRE_DATA; the benchmarks fall back to synthetic data).
inline std::string oakland_file(const std::string& segment = "ac") {
  const char* dir = std::getenv("DVS_DATA_DIR");
  return std::string(dir != nullptr ? dir : "") + "/oakland3d/oakland_part2_" + segment + ".xyz_label_conf";
}

inline dvs::PointCloud read_oakland_ascii(const std::string& path) {
  std::ifstream in(path);
  if (!in) dvs::fail("read_oakland_ascii", "cannot open '" + path + "'");
  dvs::PointCloud cloud;
  std::string line;
  long long line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty() || line[0] == '#') continue;
    const char* s = line.c_str();
    char* end = nullptr;
    double v[3];
    for (double& x : v) {
      x = std::strtod(s, &end);
      if (end == s) dvs::fail_at_line(path, line_number, "expected x y z label confidence");
      s = end;
    }
    const long label = std::strtol(s, &end, 10);
    if (end == s) dvs::fail_at_line(path, line_number, "expected an integer label");
    cloud.push_back(v[0], v[1], v[2]);
    cloud.labels.push_back(static_cast<std::int32_t>(label));
  }
  cloud.choose_offset();
  return cloud;
}

}  // namespace dvs_test

namespace dvs_test {

using dvs::test::error_message;

}  // namespace dvs_test

#include <vector>
#include "dvs/core/random.hpp"

namespace dvs_test {

/// A cloud of `clusters` blobs of points (many per cell at centimetre cell sizes), with some exact
/// duplicates, over a box of `extent` metres; labels raw 1..4.
inline dvs::PointCloud clustered_cloud(dvs::index_t n, double extent, std::uint64_t seed, double spread = 0.3,
                                       int clusters = 20) {
  dvs::Rng rng(seed);
  std::vector<std::array<double, 3>> centres(static_cast<std::size_t>(clusters));
  for (auto& c : centres) c = {rng.uniform(0.0, extent), rng.uniform(0.0, extent), rng.uniform(0.0, extent / 4)};
  dvs::PointCloud cloud;
  for (dvs::index_t i = 0; i < n; ++i) {
    if (i > 0 && rng.bernoulli(0.02)) {  // an exact duplicate of an earlier point
      const auto j = static_cast<std::size_t>(rng.below(static_cast<std::uint64_t>(i)));
      cloud.push_back(cloud.x[j], cloud.y[j], cloud.z[j]);
    } else {
      const auto& c = centres[rng.below(centres.size())];
      cloud.push_back(c[0] + rng.normal(0.0, spread), c[1] + rng.normal(0.0, spread), c[2] + rng.normal(0.0, spread));
    }
    cloud.labels.push_back(static_cast<std::int32_t>(1 + rng.below(4)));
  }
  cloud.choose_offset();
  return cloud;
}

}  // namespace dvs_test

// dvs-info: what a point file holds, as dvs reads it.
// Usage: dvs-info FILE [--label-field NAME] [--columns SPEC]
// Prints the format, point count, attributes (with their ranges), the bounding box in the file's
// own coordinates and the label histogram. Exit 0; on a bad file, exit 1 with one line on stderr
// that names the file and the problem.
#include <algorithm>
#include <cstdio>
#include <limits>
#include <map>
#include <string>

#include <CLI/CLI.hpp>

#include "dvs/io/read_cloud.hpp"

namespace {

template <class T>
std::pair<T, T> range_of(const std::vector<T>& v) {
  if (v.empty()) return {T{}, T{}};
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  return {*lo, *hi};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Prints what a point file holds: format, points, attributes, bounding box, labels."};
  std::string path;
  dvs::ReadOptions options;
  app.add_option("file", path, "point file (.ply .las .csv .txt .xyz .pts .bin .npy .xyz_label_conf)")->required();
  app.add_option("--label-field", options.label_field, "name of the label field (default: class, label, scalar_class, classification, scalar_label)");
  app.add_option("--columns", options.columns, "column spec for text files, e.g. x,y,z,label,skip");
  CLI11_PARSE(app, argc, argv);

  try {
    const dvs::PointCloud cloud = dvs::read_cloud(path, options);
    std::printf("file:       %s\n", path.c_str());
    std::printf("format:     %s\n", std::string(dvs::cloud_format_name(dvs::cloud_format_of(path))).c_str());
    std::printf("points:     %td\n", cloud.size());
    if (!cloud.empty()) {
      const auto x = range_of(cloud.x), y = range_of(cloud.y), z = range_of(cloud.z);
      std::printf("bbox x:     %.6f .. %.6f\n", x.first, x.second);
      std::printf("bbox y:     %.6f .. %.6f\n", y.first, y.second);
      std::printf("bbox z:     %.6f .. %.6f\n", z.first, z.second);
    }
    std::printf("attributes: %zu\n", cloud.attributes.size());
    for (const auto& a : cloud.attributes) {
      const auto r = range_of(a.values);
      std::printf("  %-20s %g .. %g\n", a.name.c_str(), static_cast<double>(r.first), static_cast<double>(r.second));
    }
    if (!cloud.has_labels()) {
      std::printf("labels:     none\n");
    } else {
      std::map<std::int32_t, std::int64_t> histogram;
      for (auto l : cloud.labels) ++histogram[l];
      std::printf("labels:     %zu distinct\n", histogram.size());
      for (const auto& [label, count] : histogram)
        std::printf("  %11d %12lld  %6.2f%%\n", label, static_cast<long long>(count),
                    100.0 * static_cast<double>(count) / static_cast<double>(cloud.size()));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dvs-info: %s\n", e.what());
    return 1;
  }
  return 0;
}

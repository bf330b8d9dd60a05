// Helper of the train_ms3 example's test (train_ms3_check.cmake):
//   train_ms3_case write DIR             two small labelled streets, DIR/train_a.ply and
//                                        DIR/train_b.csv, and a strip of a third, DIR/test.ply
//   train_ms3_case check IN OUT CLASSES  OUT holds every point of IN in order, each with a class
//                                        in [0, CLASSES), a confidence in (0, 1] and IN's label
#include <cstdio>
#include <string>

#include "dvs/io/read_cloud.hpp"
#include "dvs/io/write_cloud.hpp"
#include "pipeline/tiny_street.hpp"

namespace {

/// The points of `cloud` with x - min x below `width` metres.
dvs::PointCloud strip(const dvs::PointCloud& cloud, double width) {
  double low = cloud.x[0];
  for (const double x : cloud.x) low = std::min(low, x);
  dvs::PointCloud out;
  for (dvs::index_t i = 0; i < cloud.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (cloud.x[k] - low >= width) continue;
    out.push_back(cloud.x[k], cloud.y[k], cloud.z[k]);
    out.labels.push_back(cloud.labels[k]);
  }
  return out;
}

int check(const std::string& in_path, const std::string& out_path, dvs::index_t classes) {
  const dvs::PointCloud in = dvs::read_cloud(in_path), out = dvs::read_cloud(out_path);
  const dvs::Attribute* confidence = out.find_attribute("confidence");
  const dvs::Attribute* truth = out.find_attribute("label");
  if (out.size() != in.size() || !out.has_labels() || confidence == nullptr || truth == nullptr) {
    std::fprintf(stderr, "%s: %lld points (%lld in %s), labels %d, confidence %d, label %d\n", out_path.c_str(),
                 static_cast<long long>(out.size()), static_cast<long long>(in.size()), in_path.c_str(),
                 out.has_labels(), confidence != nullptr, truth != nullptr);
    return 1;
  }
  for (std::size_t i = 0; i < in.x.size(); ++i) {
    const bool same = in.x[i] == out.x[i] && in.y[i] == out.y[i] && in.z[i] == out.z[i] &&
                      static_cast<float>(in.labels[i]) == truth->values[i];
    const bool valid = out.labels[i] >= 0 && out.labels[i] < classes && confidence->values[i] > 0.0f &&
                       confidence->values[i] <= 1.0f;
    if (!same || !valid) {
      std::fprintf(stderr, "%s: point %zu differs from the input or has class %d, confidence %g\n", out_path.c_str(),
                   i, out.labels[i], static_cast<double>(confidence->values[i]));
      return 1;
    }
  }
  std::printf("%s: %lld points, each with a class in [0, %lld)\n", out_path.c_str(), static_cast<long long>(out.size()),
              static_cast<long long>(classes));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  try {
    if (mode == "write" && argc == 3) {
      const std::string dir = argv[2];
      dvs::write_cloud(dir + "/train_a.ply", dvs_test::tiny_street(1));
      dvs::write_cloud(dir + "/train_b.csv", dvs_test::tiny_street(2));
      dvs::write_cloud(dir + "/test.ply", strip(dvs_test::tiny_street(3), 2.0));
      return 0;
    }
    if (mode == "check" && argc == 5) return check(argv[2], argv[3], std::stoll(argv[4]));
  } catch (const dvs::error& e) {
    std::fprintf(stderr, "train_ms3_case: %s\n", e.what());
    return 1;
  }
  std::fprintf(stderr, "usage: train_ms3_case write DIR | check IN OUT CLASSES\n");
  return 2;
}

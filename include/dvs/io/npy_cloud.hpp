#pragma once
/// \file
/// Point clouds stored as NPY arrays (ScanNet's VoteNet export and similar):
/// points (N, K) of any numeric dtype with K >= 3: columns x, y, z; with K == 6 the last three are
/// `red`, `green`, `blue`; otherwise columns beyond z become attributes `column_3`, `column_4`, ...
/// Labels (optional): an integer array of shape (N) or (N, 1) (ScanNet `_sem_label.npy`, uint32).
#include <cmath>
#include <string>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/npy.hpp"

namespace dvs {

/// Builds a PointCloud from a points array and an optional labels array; names label errors.
DVS_INLINE PointCloud npy_to_cloud(const NpyArray& points, std::string_view points_name, const NpyArray* labels = nullptr,
                                   std::string_view labels_name = {});
#if DVS_BODIES
DVS_INLINE PointCloud npy_to_cloud(const NpyArray& points, std::string_view points_name, const NpyArray* labels,
                                   std::string_view labels_name) {
  if (points.ndim() != 2 || points.shape[1] < 3)
    fail(points_name, "expected a points array of shape (N, K) with K >= 3");
  const auto n = static_cast<std::size_t>(points.shape[0]);
  const auto k = static_cast<std::size_t>(points.shape[1]);
  const std::vector<double> values = points.to_double();
  PointCloud cloud;
  cloud.x.resize(n);
  cloud.y.resize(n);
  cloud.z.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double* row = values.data() + i * k;
    if (!std::isfinite(row[0]) || !std::isfinite(row[1]) || !std::isfinite(row[2]))
      fail(points_name, "row " + std::to_string(i) + ": non-finite coordinate (NaN/Inf coordinates are rejected)");
    cloud.x[i] = row[0];
    cloud.y[i] = row[1];
    cloud.z[i] = row[2];
  }
  for (std::size_t c = 3; c < k; ++c) {
    std::string name = k == 6 ? std::string(c == 3 ? "red" : c == 4 ? "green" : "blue") : "column_" + std::to_string(c);
    std::vector<float> column(n);
    for (std::size_t i = 0; i < n; ++i) column[i] = static_cast<float>(values[i * k + c]);
    cloud.attributes.push_back({std::move(name), std::move(column)});
  }
  if (labels != nullptr) {
    const bool shape_ok = (labels->ndim() == 1 || (labels->ndim() == 2 && labels->shape[1] == 1)) &&
                          labels->shape[0] == points.shape[0];
    if (!shape_ok)
      fail(labels_name, "expected a label array of shape (" + std::to_string(n) + ") or (" + std::to_string(n) + ", 1)");
    try {
      cloud.labels = labels->to_int32();
    } catch (const error& e) {
      fail(labels_name, e.what());
    }
  }
  return cloud;
}
#endif  // DVS_BODIES

/// Reads a points .npy file, with labels from `labels_path` when it is not empty.
inline PointCloud read_npy_cloud(const std::string& points_path, const std::string& labels_path = {}) {
  const NpyArray points = read_npy(points_path);
  if (labels_path.empty()) return npy_to_cloud(points, points_path);
  const NpyArray labels = read_npy(labels_path);
  return npy_to_cloud(points, points_path, &labels, labels_path);
}

/// Reads a ScanNet scan: `*_vert.npy` (N, 6 float32: x y z r g b) and `*_sem_label.npy` (N uint32).
inline PointCloud read_scannet(const std::string& vert_path, const std::string& sem_label_path = {}) {
  return read_npy_cloud(vert_path, sem_label_path);
}

}  // namespace dvs

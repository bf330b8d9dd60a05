#pragma once
/// \file
/// PointCloud: the points of one scan, as read from a file, structure of arrays.
///
/// Coordinates are kept as the doubles the file gave, so writing restores them exactly (UTM
/// coordinates lose centimetres in float). Float maths (neighbourhoods, voxelization) runs on
/// coordinates relative to `offset`, a per-cloud origin chosen once (see choose_offset()).
/// Named float attributes hold intensity, red/green/blue or any other per-point scalar; each
/// remembers the type its file stored it in, so a writer can store it the same way.
/// Labels are the dataset's raw integer ids (a ClassMap turns them into training classes);
/// an empty label vector means the cloud is unlabelled.
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"

namespace dvs {

/// Scalar types of file fields (PLY's eight).
enum class ScalarType : std::uint8_t { int8, uint8, int16, uint16, int32, uint32, float32, float64 };

struct Attribute {
  std::string name;
  std::vector<float> values;
  /// The type the values had in the file they came from (float32 for columns made in memory).
  /// A hint for writers: write_ply keeps an integer type while the values still fit it.
  ScalarType stored = ScalarType::float32;
};

class PointCloud {
 public:
  std::vector<double> x, y, z;
  std::vector<Attribute> attributes;
  std::vector<std::int32_t> labels;
  /// Subtracted before any float maths; restored on write by simply writing x, y, z.
  std::array<double, 3> offset{0.0, 0.0, 0.0};

  index_t size() const { return static_cast<index_t>(x.size()); }
  bool empty() const { return x.empty(); }
  bool has_labels() const { return !labels.empty(); }

  void reserve(index_t n) {
    x.reserve(static_cast<std::size_t>(n));
    y.reserve(static_cast<std::size_t>(n));
    z.reserve(static_cast<std::size_t>(n));
  }

  /// Appends a point with no attributes or label (callers fill those columns themselves).
  void push_back(double px, double py, double pz) {
    x.push_back(px);
    y.push_back(py);
    z.push_back(pz);
  }

  /// Position of point i relative to `offset`, in float.
  std::array<float, 3> local(index_t i) const {
    const auto k = static_cast<std::size_t>(i);
    return {static_cast<float>(x[k] - offset[0]), static_cast<float>(y[k] - offset[1]),
            static_cast<float>(z[k] - offset[2])};
  }

  /// All positions relative to `offset`, interleaved x0 y0 z0 x1 ...
  std::vector<float> local_positions() const {
    std::vector<float> out(3 * x.size());
    for (std::size_t i = 0; i < x.size(); ++i) {
      out[3 * i + 0] = static_cast<float>(x[i] - offset[0]);
      out[3 * i + 1] = static_cast<float>(y[i] - offset[1]);
      out[3 * i + 2] = static_cast<float>(z[i] - offset[2]);
    }
    return out;
  }

  /// Sets `offset` to the bounding-box minimum rounded down to whole metres, so local
  /// coordinates are small and non-negative and the offset itself prints cleanly.
  void choose_offset() {
    if (x.empty()) {
      offset = {0.0, 0.0, 0.0};
      return;
    }
    std::array<double, 3> low{x[0], y[0], z[0]};
    for (std::size_t i = 1; i < x.size(); ++i) {
      low[0] = std::min(low[0], x[i]);
      low[1] = std::min(low[1], y[i]);
      low[2] = std::min(low[2], z[i]);
    }
    for (auto& v : low) v = std::floor(v);
    offset = low;
  }

  Attribute* find_attribute(std::string_view name) {
    for (auto& a : attributes)
      if (a.name == name) return &a;
    return nullptr;
  }
  const Attribute* find_attribute(std::string_view name) const {
    for (const auto& a : attributes)
      if (a.name == name) return &a;
    return nullptr;
  }
  /// Adds (or replaces) an attribute column; it must have one value per point.
  Attribute& set_attribute(std::string name, std::vector<float> values) {
    if (static_cast<index_t>(values.size()) != size())
      fail("PointCloud::set_attribute", "attribute '" + name + "' has " + std::to_string(values.size()) +
                                            " values for " + std::to_string(size()) + " points");
    if (auto* existing = find_attribute(name)) {
      existing->values = std::move(values);
      return *existing;
    }
    attributes.push_back({std::move(name), std::move(values)});
    return attributes.back();
  }

  /// Throws unless every column has one entry per point.
  void check_consistent(std::string_view where) const {
    const auto n = x.size();
    if (y.size() != n || z.size() != n) fail(where, "x, y and z columns differ in length");
    if (!labels.empty() && labels.size() != n)
      fail(where, "label column has " + std::to_string(labels.size()) + " entries for " + std::to_string(n) + " points");
    for (const auto& a : attributes)
      if (a.values.size() != n) fail(where, "attribute '" + a.name + "' differs in length from the points");
  }
};

}  // namespace dvs

#pragma once
/// \file
/// describe_cloud(): what a point file holds, as text (format, points, bounding box in the file's
/// own coordinates, attributes with their ranges, label histogram). `dvs info` prints it.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/read_cloud.hpp"

namespace dvs {

namespace detail {

template <class T>
std::pair<T, T> range_of(const std::vector<T>& v) {
  if (v.empty()) return {T{}, T{}};
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  return {*lo, *hi};
}

template <class... A>
std::string format_text(const char* format, A... args) {
  char buf[512];
  std::snprintf(buf, sizeof buf, format, args...);
  return buf;
}

}  // namespace detail

/// The description of `cloud`, read from `path` (whose extension names the format).
DVS_INLINE std::string describe_cloud(const PointCloud& cloud, const std::string& path);
#if DVS_BODIES
DVS_INLINE std::string describe_cloud(const PointCloud& cloud, const std::string& path) {
  using detail::format_text;
  std::string out;
  out += format_text("file:       %s\n", path.c_str());
  out += format_text("format:     %s\n", std::string(cloud_format_name(cloud_format_of(path))).c_str());
  out += format_text("points:     %lld\n", static_cast<long long>(cloud.size()));
  if (!cloud.empty()) {
    const auto x = detail::range_of(cloud.x), y = detail::range_of(cloud.y), z = detail::range_of(cloud.z);
    out += format_text("bbox x:     %.6f .. %.6f\n", x.first, x.second);
    out += format_text("bbox y:     %.6f .. %.6f\n", y.first, y.second);
    out += format_text("bbox z:     %.6f .. %.6f\n", z.first, z.second);
  }
  out += format_text("attributes: %zu\n", cloud.attributes.size());
  for (const auto& a : cloud.attributes) {
    const auto r = detail::range_of(a.values);
    out += format_text("  %-20s %g .. %g\n", a.name.c_str(), static_cast<double>(r.first), static_cast<double>(r.second));
  }
  if (!cloud.has_labels()) {
    out += "labels:     none\n";
  } else {
    std::map<std::int32_t, std::int64_t> histogram;
    for (auto l : cloud.labels) ++histogram[l];
    out += format_text("labels:     %zu distinct\n", histogram.size());
    for (const auto& [label, count] : histogram)
      out += format_text("  %11d %12lld  %6.2f%%\n", label, static_cast<long long>(count),
                         100.0 * static_cast<double>(count) / static_cast<double>(cloud.size()));
  }
  return out;
}
#endif  // DVS_BODIES

}  // namespace dvs

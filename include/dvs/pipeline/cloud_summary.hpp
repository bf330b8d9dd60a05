#pragma once
/// \file
/// CloudSummary: what a point file holds, as text (format, points, bounding box in the file's own
/// coordinates, attributes with their ranges, label histogram); `dvs info` prints it. It is
/// accumulated chunk by chunk, so describe_cloud_file() reads a LAS or binary PLY file of any size
/// in chunks (LasPointReader, PlyPointReader) with about one chunk in memory; other files are read
/// whole.
#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/cloud_chunk_reader.hpp"
#include "dvs/io/read_cloud.hpp"

namespace dvs {

namespace detail {

template <class... A>
std::string format_text(const char* format, A... args) {
  char buf[512];
  std::snprintf(buf, sizeof buf, format, args...);
  return buf;
}

}  // namespace detail

class CloudSummary {
 public:
  /// Adds a chunk of the file's points (every chunk with the same attributes, as a reader gives them).
  DVS_INLINE void add(const PointCloud& chunk);
  /// The description of the points added so far, read from `path` (whose extension names the format).
  DVS_INLINE std::string describe(const std::string& path) const;

 private:
  struct Range {
    std::string name;
    float low = std::numeric_limits<float>::infinity(), high = -std::numeric_limits<float>::infinity();
  };
  std::int64_t points_ = 0;
  std::array<double, 3> low_{}, high_{};
  std::vector<Range> attributes_;
  bool labelled_ = false;
  std::map<std::int32_t, std::int64_t> histogram_;
};

#if DVS_BODIES
DVS_INLINE void CloudSummary::add(const PointCloud& chunk) {
  if (attributes_.empty())
    for (const auto& a : chunk.attributes) attributes_.push_back({a.name});
  labelled_ = labelled_ || chunk.has_labels();
  const std::vector<double>* axes[3] = {&chunk.x, &chunk.y, &chunk.z};
  for (std::size_t a = 0; a < 3; ++a) {
    if (axes[a]->empty()) continue;
    const auto [lo, hi] = std::minmax_element(axes[a]->begin(), axes[a]->end());
    low_[a] = points_ == 0 ? *lo : std::min(low_[a], *lo);
    high_[a] = points_ == 0 ? *hi : std::max(high_[a], *hi);
  }
  for (std::size_t k = 0; k < chunk.attributes.size() && k < attributes_.size(); ++k) {
    const auto& v = chunk.attributes[k].values;
    if (v.empty()) continue;
    const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
    attributes_[k].low = std::min(attributes_[k].low, *lo);
    attributes_[k].high = std::max(attributes_[k].high, *hi);
  }
  for (const auto l : chunk.labels) ++histogram_[l];
  points_ += chunk.size();
}

DVS_INLINE std::string CloudSummary::describe(const std::string& path) const {
  using detail::format_text;
  std::string out;
  out += format_text("file:       %s\n", path.c_str());
  out += format_text("format:     %s\n", std::string(cloud_format_name(cloud_format_of(path))).c_str());
  out += format_text("points:     %lld\n", static_cast<long long>(points_));
  if (points_ > 0) {
    out += format_text("bbox x:     %.6f .. %.6f\n", low_[0], high_[0]);
    out += format_text("bbox y:     %.6f .. %.6f\n", low_[1], high_[1]);
    out += format_text("bbox z:     %.6f .. %.6f\n", low_[2], high_[2]);
  }
  out += format_text("attributes: %zu\n", attributes_.size());
  for (const auto& a : attributes_) {
    const bool seen = a.low <= a.high;
    out += format_text("  %-20s %g .. %g\n", a.name.c_str(), seen ? static_cast<double>(a.low) : 0.0,
                       seen ? static_cast<double>(a.high) : 0.0);
  }
  if (!labelled_) {
    out += "labels:     none\n";
  } else {
    out += format_text("labels:     %zu distinct\n", histogram_.size());
    for (const auto& [label, count] : histogram_)
      out += format_text("  %11d %12lld  %6.2f%%\n", label, static_cast<long long>(count),
                         100.0 * static_cast<double>(count) / static_cast<double>(points_));
  }
  return out;
}
#endif  // DVS_BODIES

/// The description of `cloud`, read from `path` (whose extension names the format).
inline std::string describe_cloud(const PointCloud& cloud, const std::string& path) {
  CloudSummary summary;
  summary.add(cloud);
  return summary.describe(path);
}

/// The description of the file at `path`: a file CloudChunkReader supports (LAS, binary PLY,
/// delimited text) is read in chunks of `chunk_points` (about one chunk in memory, whatever its
/// size), other files whole (read_cloud).
DVS_INLINE std::string describe_cloud_file(const std::string& path, const ReadOptions& options = {},
                                           index_t chunk_points = 1 << 20);
#if DVS_BODIES
DVS_INLINE std::string describe_cloud_file(const std::string& path, const ReadOptions& options, index_t chunk_points) {
  const auto summarise = [&](auto reader) {
    CloudSummary summary;
    PointCloud chunk;
    index_t n = 0;
    do {  // at least once: an empty file still lists its fields
      n = reader.read(chunk, std::max<index_t>(chunk_points, 1));
      summary.add(chunk);
    } while (n > 0);
    return summary.describe(path);
  };
  if (CloudChunkReader::supports(path, nullptr, options)) return summarise(CloudChunkReader::open(path, options));
  return describe_cloud(read_cloud(path, options), path);
}
#endif  // DVS_BODIES

}  // namespace dvs

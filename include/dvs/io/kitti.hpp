#pragma once
/// \file
/// SemanticKITTI scans: `.bin` (float32 little endian x, y, z, remission per point, no header)
/// and the optional `.label` (uint32 little endian per point: semantic id in the low 16 bits,
/// instance id in the high 16).
/// Reading: remission -> attribute `remission`; semantic id -> labels; instance id -> attribute
/// `instance` (exact in float: at most 65535). Sizes must be multiples of 16 and 4 bytes and the
/// two counts must agree. Non-finite coordinates are rejected.
/// Writing: float32 coordinates (a KITTI scan is float32 by nature: doubles are rounded),
/// remission from the attribute (0 when absent); labels, if any, must lie in 0..65535.
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/byte_order.hpp"
#include "dvs/io/mapped_file.hpp"

namespace dvs {

/// Decodes a KITTI scan (and optionally its labels) held in memory; the names label errors.
DVS_INLINE PointCloud parse_kitti(std::span<const std::byte> points, std::string_view points_name,
                                  std::span<const std::byte> labels = {}, std::string_view labels_name = {});
#if DVS_BODIES
DVS_INLINE PointCloud parse_kitti(std::span<const std::byte> points, std::string_view points_name,
                                  std::span<const std::byte> labels, std::string_view labels_name) {
  if (points.size() % 16 != 0)
    fail_at_byte(points_name, static_cast<std::int64_t>(points.size() / 16 * 16),
                 "file size " + std::to_string(points.size()) + " is not a multiple of 16 bytes (x y z remission float32)");
  const std::size_t n = points.size() / 16;
  const bool labelled = !labels_name.empty();
  if (labelled && labels.size() != 4 * n)
    fail_at_byte(labels_name, static_cast<std::int64_t>(std::min(labels.size(), 4 * n)),
                 "expected " + std::to_string(4 * n) + " bytes (one uint32 per point of " + std::string(points_name) +
                     "), found " + std::to_string(labels.size()));
  PointCloud cloud;
  cloud.x.resize(n);
  cloud.y.resize(n);
  cloud.z.resize(n);
  std::vector<float> remission(n);
  const std::byte* p = points.data();
  for (std::size_t i = 0; i < n; ++i, p += 16) {
    const float x = load_le<float>(p), y = load_le<float>(p + 4), z = load_le<float>(p + 8);
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
      fail_at_byte(points_name, static_cast<std::int64_t>(16 * i), "non-finite coordinate (NaN/Inf coordinates are rejected)");
    cloud.x[i] = x;
    cloud.y[i] = y;
    cloud.z[i] = z;
    remission[i] = load_le<float>(p + 12);
  }
  cloud.attributes.push_back({"remission", std::move(remission)});
  if (labelled) {
    cloud.labels.resize(n);
    std::vector<float> instance(n);
    for (std::size_t i = 0; i < n; ++i) {
      const auto v = load_le<std::uint32_t>(labels.data() + 4 * i);
      cloud.labels[i] = static_cast<std::int32_t>(v & 0xFFFFu);
      instance[i] = static_cast<float>(v >> 16);
    }
    cloud.attributes.push_back({"instance", std::move(instance)});
  }
  return cloud;
}
#endif  // DVS_BODIES

/// Reads a KITTI `.bin` scan, with labels from `label_path` when it is not empty.
inline PointCloud read_kitti(const std::string& bin_path, const std::string& label_path = {}) {
  MappedFile points(bin_path);
  if (label_path.empty()) return parse_kitti(points.bytes(), bin_path);
  MappedFile labels(label_path);
  return parse_kitti(points.bytes(), bin_path, labels.bytes(), label_path);
}

/// Writes a KITTI `.bin` scan and, when `label_path` is given and the cloud has labels, its `.label`.
DVS_INLINE void write_kitti(const std::string& bin_path, const PointCloud& cloud, const std::string& label_path = {});
#if DVS_BODIES
DVS_INLINE void write_kitti(const std::string& bin_path, const PointCloud& cloud, const std::string& label_path) {
  cloud.check_consistent(bin_path);
  const auto n = static_cast<std::size_t>(cloud.size());
  const Attribute* remission = cloud.find_attribute("remission");
  std::vector<std::byte> buffer(16 * n);
  for (std::size_t i = 0; i < n; ++i) {
    std::byte* p = buffer.data() + 16 * i;
    store_le(p, static_cast<float>(cloud.x[i]));
    store_le(p + 4, static_cast<float>(cloud.y[i]));
    store_le(p + 8, static_cast<float>(cloud.z[i]));
    store_le(p + 12, remission != nullptr ? remission->values[i] : 0.0f);
  }
  std::vector<std::byte> label_bytes;
  const bool write_labels = !label_path.empty() && cloud.has_labels();
  if (write_labels) {
    const Attribute* instance = cloud.find_attribute("instance");
    label_bytes.resize(4 * n);
    for (std::size_t i = 0; i < n; ++i) {
      const std::int32_t s = cloud.labels[i];
      if (s < 0 || s > 0xFFFF) fail("write_kitti", label_path + ": label " + std::to_string(s) + " outside 0..65535");
      const float inst = instance != nullptr ? instance->values[i] : 0.0f;
      if (!(inst >= 0.0f && inst <= 65535.0f)) fail("write_kitti", label_path + ": instance id outside 0..65535");
      store_le(label_bytes.data() + 4 * i, static_cast<std::uint32_t>(s) | (static_cast<std::uint32_t>(inst) << 16));
    }
  }
  AtomicFile out(bin_path);
  out.write(buffer.data(), buffer.size());
  if (write_labels) {
    AtomicFile labels(label_path);
    labels.write(label_bytes.data(), label_bytes.size());
    out.commit();
    labels.commit();
  } else {
    out.commit();
  }
}
#endif  // DVS_BODIES

}  // namespace dvs

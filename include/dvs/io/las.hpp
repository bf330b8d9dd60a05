#pragma once
/// \file
/// LAS point files (ASPRS LAS 1.0-1.4, uncompressed, point formats 0-10): read_las, parse_las,
/// write_las. The classified copy of a LAS file is write_classified_las (las_copy.hpp).
///
/// Reading: coordinates are `X * scale + offset` from the header (doubles); classification ->
/// labels (formats 0-5: the low 5 bits of byte 15, the flag bits dropped; formats 6-10: the whole
/// classification byte, extended classes up to 255); attributes `intensity`, `return_number`,
/// `number_of_returns`, plus `red`, `green`, `blue` (formats 2, 3, 5, 7, 8, 10, values as stored,
/// usually 0-65535) and `nir` (8, 10), and every scalar extra-bytes dimension the Extra Bytes
/// record describes, under its name. A label field naming such a dimension takes the labels from
/// it ("class" also finds dvs's `dvs_class`). GPS time is not kept: a float attribute cannot hold it.
/// The header's point-data offset and record length are respected (records may carry extra
/// bytes), and the 64-bit point count of LAS 1.4 is used when present. Counts are checked against
/// the file size before anything is allocated. LAZ (compressed point format bits) is refused with
/// a message asking to decompress the file.
///
/// Writing: LAS 1.4, point format 6, or 7 when the cloud has `red`, `green` and `blue`;
/// scale 0.001 on each axis and the offset floor(min) of each axis (so X, Y, Z are non-negative
/// and any extent below 2,147 km fits); coordinates are therefore rounded to the millimetre.
/// Classification = label clamped to 0..255, or with LasWriteOptions::class_codes the code of the
/// label's class and the label in the extra-bytes dimension `dvs_class`; every other attribute
/// is a float32 extra-bytes dimension, described in one Extra Bytes VLR. Intensity and colours
/// rounded and clamped to 0..65535; return_number and number_of_returns clamped to 1..15 (1 when
/// absent).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/byte_order.hpp"
#include "dvs/io/las_vlr.hpp"
#include "dvs/io/mapped_file.hpp"

namespace dvs {

/// Least record length of each LAS point format.
inline constexpr std::array<std::uint16_t, 11> las_record_sizes{20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};

/// How to write a LAS file.
struct LasWriteOptions {
  /// Quantum of the stored coordinates on each axis.
  std::array<double, 3> scale{0.001, 0.001, 0.001};
  /// ASPRS code of each class index. Given: the labels are class indices, the classification
  /// holds their codes and the extra-bytes dimension `dvs_class` the indices; empty: the labels
  /// are written as classification codes (clamped to 0..255).
  std::vector<std::uint8_t> class_codes;
};

/// What the LAS header says (also for dvs-info).
struct LasHeader {
  int version_major = 1, version_minor = 2;
  int point_format = 0;
  std::uint16_t header_size = 0, record_length = 0;
  std::uint32_t point_offset = 0;
  std::uint64_t point_count = 0;
  std::array<double, 3> scale{}, offset{};
  std::uint32_t vlr_count = 0;
  std::uint64_t waveform_offset = 0;  ///< LAS 1.3-1.4: start of the waveform data packets (0: none)
  std::uint64_t evlr_offset = 0;      ///< LAS 1.4: start of the first EVLR
  std::uint32_t evlr_count = 0;       ///< LAS 1.4: number of EVLRs

  /// Byte after the last point record.
  std::size_t point_end() const { return point_offset + static_cast<std::size_t>(point_count) * record_length; }
  LasRecordLayout layout() const { return {header_size, point_offset, point_end(), vlr_count, evlr_offset, evlr_count}; }
};

namespace detail {

/// Byte offset of red in a record, or -1 when the format has no colour.
constexpr int las_rgb_offset(int format) {
  switch (format) {
    case 2: return 20;
    case 3: case 5: return 28;
    case 7: case 8: case 10: return 30;
    default: return -1;
  }
}

}  // namespace detail

/// Decodes and checks a LAS public header; `name` labels the errors.
DVS_INLINE LasHeader parse_las_header(std::span<const std::byte> data, std::string_view name);
#if DVS_BODIES
DVS_INLINE LasHeader parse_las_header(std::span<const std::byte> data, std::string_view name) {
  if (data.size() < 4 || std::memcmp(data.data(), "LASF", 4) != 0)
    fail_at_byte(name, 0, "not a LAS file (expected the signature 'LASF')");
  if (data.size() < 227) fail_at_byte(name, static_cast<std::int64_t>(data.size()), "file ends inside the 227-byte LAS header");
  const std::byte* p = data.data();
  LasHeader h;
  h.version_major = static_cast<int>(p[24]);
  h.version_minor = static_cast<int>(p[25]);
  if (h.version_major != 1 || h.version_minor > 4)
    fail_at_byte(name, 24, "unsupported LAS version " + std::to_string(h.version_major) + "." + std::to_string(h.version_minor) + " (expected 1.0-1.4)");
  h.header_size = load_le<std::uint16_t>(p + 94);
  h.point_offset = load_le<std::uint32_t>(p + 96);
  const int format_byte = static_cast<int>(p[104]);
  h.record_length = load_le<std::uint16_t>(p + 105);
  if ((format_byte & 0xC0) != 0)
    fail_at_byte(name, 104, "LAZ-compressed points (point format byte " + std::to_string(format_byte) +
                                ") are not supported; decompress the file to plain LAS first (e.g. `laszip -i in.laz -o out.las` or `pdal translate in.laz out.las`)");
  h.point_format = format_byte;
  if (h.point_format > 10) fail_at_byte(name, 104, "unknown point format " + std::to_string(h.point_format) + " (expected 0-10)");
  if (h.header_size < 227 || h.header_size > data.size())
    fail_at_byte(name, 94, "header size " + std::to_string(h.header_size) + " is below 227 or beyond the end of the file");
  if (h.point_offset < h.header_size || h.point_offset > data.size())
    fail_at_byte(name, 96, "point data offset " + std::to_string(h.point_offset) + " is inside the header or beyond the end of the file");
  const auto least = las_record_sizes[static_cast<std::size_t>(h.point_format)];
  if (h.record_length < least)
    fail_at_byte(name, 105, "point record length " + std::to_string(h.record_length) + " is below the " +
                                std::to_string(least) + " bytes of point format " + std::to_string(h.point_format));
  h.point_count = load_le<std::uint32_t>(p + 107);
  h.vlr_count = load_le<std::uint32_t>(p + 100);
  if (h.version_minor >= 3 && h.header_size >= 235) h.waveform_offset = load_le<std::uint64_t>(p + 227);
  if (h.version_minor >= 4 && h.header_size >= 375) {
    const auto count64 = load_le<std::uint64_t>(p + 247);
    if (count64 != 0 || h.point_count == 0) h.point_count = count64;
    h.evlr_offset = load_le<std::uint64_t>(p + 235);
    h.evlr_count = load_le<std::uint32_t>(p + 243);
  }
  for (int a = 0; a < 3; ++a) {
    h.scale[static_cast<std::size_t>(a)] = load_le<double>(p + 131 + 8 * a);
    h.offset[static_cast<std::size_t>(a)] = load_le<double>(p + 155 + 8 * a);
    if (!std::isfinite(h.scale[static_cast<std::size_t>(a)]) || h.scale[static_cast<std::size_t>(a)] == 0.0)
      fail_at_byte(name, 131 + 8 * a, "scale factor must be finite and non-zero");
    if (!std::isfinite(h.offset[static_cast<std::size_t>(a)])) fail_at_byte(name, 155 + 8 * a, "offset must be finite");
  }
  const std::size_t left = data.size() - h.point_offset;
  if (h.point_count > left / h.record_length)
    fail_at_byte(name, h.point_offset, "header claims " + std::to_string(h.point_count) + " points of " +
                                           std::to_string(h.record_length) + " bytes, only " + std::to_string(left) +
                                           " bytes of point data follow");
  return h;
}
#endif  // DVS_BODIES

/// The dimensions of the Extra Bytes record (VLR or EVLR) of a LAS image, none when it has
/// none. Strict: a damaged record list or descriptor, a second Extra Bytes record, or
/// descriptors that need more bytes than the records carry are errors; lenient: no dimension.
DVS_INLINE std::vector<LasExtraDim> las_extra_dims(std::span<const std::byte> data, const LasHeader& h, std::string_view name,
                                                   bool strict);
#if DVS_BODIES
DVS_INLINE std::vector<LasExtraDim> las_extra_dims(std::span<const std::byte> data, const LasHeader& h, std::string_view name,
                                                   bool strict) {
  const auto standard = las_record_sizes[static_cast<std::size_t>(h.point_format)];
  const LasVlr* found = nullptr;
  const auto vlrs = las_vlrs(data, h.layout(), name, strict);
  for (const auto& v : vlrs) {
    if (!v.is_extra_bytes()) continue;
    if (found != nullptr) {
      if (!strict) return {};
      fail_at_byte(name, static_cast<std::int64_t>(v.header_at), "a second Extra Bytes record (the first is at byte " +
                                                                     std::to_string(found->header_at) + ")");
    }
    found = &v;
  }
  if (found == nullptr) return {};
  auto dims = parse_extra_bytes(data.subspan(found->payload_at, static_cast<std::size_t>(found->payload_size)), standard,
                                name, found->payload_at, strict);
  const std::size_t described = dims.empty() ? standard : dims.back().offset + dims.back().size;
  if (described > h.record_length) {
    if (!strict) return {};
    fail_at_byte(name, static_cast<std::int64_t>(found->payload_at),
                 "the Extra Bytes record describes " + std::to_string(described - standard) + " bytes per point, the records carry " +
                     std::to_string(h.record_length - standard));
  }
  return dims;
}
#endif  // DVS_BODIES

/// Writes `cloud` as LAS 1.4 point format 6 or 7 with its other attributes as extra bytes (see
/// the file comment), atomically.
DVS_INLINE void write_las(const std::string& path, const PointCloud& cloud, const LasWriteOptions& options = {});
#if DVS_BODIES
DVS_INLINE void write_las(const std::string& path, const PointCloud& cloud, const LasWriteOptions& options) {
  cloud.check_consistent(path);
  const auto n = static_cast<std::size_t>(cloud.size());
  const Attribute* r = cloud.find_attribute("red");
  const Attribute* g = cloud.find_attribute("green");
  const Attribute* b = cloud.find_attribute("blue");
  const bool colour = r != nullptr && g != nullptr && b != nullptr;
  const Attribute* intensity = cloud.find_attribute("intensity");
  const Attribute* return_number = cloud.find_attribute("return_number");
  const Attribute* number_of_returns = cloud.find_attribute("number_of_returns");
  const int format = colour ? 7 : 6;
  const bool coded = !options.class_codes.empty();
  if (coded && !cloud.has_labels()) fail("write_las", path + ": class codes given for a cloud without labels");

  // Every other attribute (and dvs_class) follows the standard fields as a described dimension.
  std::vector<float> class_index;
  std::vector<LasExtraColumn> columns;
  std::vector<std::string> names;
  if (coded) {
    class_index.assign(cloud.labels.begin(), cloud.labels.end());
    columns.push_back({"dvs_class", options.class_codes.size() <= 256 ? LasType::uint8 : LasType::uint16, "dvs class index", class_index});
    names.push_back("dvs_class");
  }
  for (const auto& a : cloud.attributes) {
    const bool standard = a.name == "intensity" || a.name == "return_number" || a.name == "number_of_returns" ||
                          (colour && (a.name == "red" || a.name == "green" || a.name == "blue"));
    if (standard || (coded && a.name == "dvs_class")) continue;
    names.push_back(las_dimension_name(a.name, names));
    columns.push_back({names.back(), LasType::float32, "", a.values});
  }
  std::size_t record = las_record_sizes[static_cast<std::size_t>(format)];
  std::vector<std::size_t> column_at;
  for (const auto& c : columns) {
    column_at.push_back(record);
    record += las_type_size(static_cast<int>(c.type), 0);
  }
  if (record > 65535) fail("write_las", path + ": " + std::to_string(columns.size()) + " attributes do not fit a LAS record of 65535 bytes");
  const std::size_t vlr_bytes = columns.empty() ? 0 : 54 + 192 * columns.size();
  if (vlr_bytes > 54 + 65535) fail("write_las", path + ": too many attributes for one Extra Bytes record");

  const std::array<const std::vector<double>*, 3> coords{&cloud.x, &cloud.y, &cloud.z};
  std::array<double, 3> offset{0, 0, 0}, low{0, 0, 0}, high{0, 0, 0};
  for (std::size_t a = 0; a < 3; ++a) {
    const auto& c = *coords[a];
    if (!(std::isfinite(options.scale[a]) && options.scale[a] > 0)) fail("write_las", path + ": scale must be positive");
    if (n == 0) continue;
    const auto [lo, hi] = std::minmax_element(c.begin(), c.end());
    if (!std::isfinite(*lo) || !std::isfinite(*hi)) fail("write_las", path + ": non-finite coordinate");
    offset[a] = std::floor(*lo);
    if ((*hi - offset[a]) / options.scale[a] > 2147483647.0)
      fail("write_las", path + ": the cloud's extent on axis " + std::string(1, "xyz"[a]) +
                            " does not fit 32-bit integers at scale " + std::to_string(options.scale[a]));
  }
  auto quantize = [&](std::size_t a, double v) {
    return static_cast<std::int32_t>(std::llround((v - offset[a]) / options.scale[a]));
  };
  auto clamp_u16 = [](float v) {
    return static_cast<std::uint16_t>(std::isnan(v) ? 0.0f : std::clamp(std::nearbyint(v), 0.0f, 65535.0f));
  };
  auto clamp_return = [](const Attribute* attr, std::size_t i) {
    if (attr == nullptr || std::isnan(attr->values[i])) return 1;
    return static_cast<int>(std::clamp(std::nearbyint(attr->values[i]), 1.0f, 15.0f));
  };
  auto class_byte = [&](std::size_t i) -> int {
    if (!cloud.has_labels()) return 0;
    if (!coded) return std::clamp(cloud.labels[i], 0, 255);
    const auto c = cloud.labels[i];
    if (c < 0 || static_cast<std::size_t>(c) >= options.class_codes.size())
      fail("write_las", path + ": point " + std::to_string(i) + " has class " + std::to_string(c) + ", outside the " +
                            std::to_string(options.class_codes.size()) + " class codes");
    return options.class_codes[static_cast<std::size_t>(c)];
  };

  std::array<std::uint64_t, 15> by_return{};
  for (std::size_t i = 0; i < n; ++i) ++by_return[static_cast<std::size_t>(clamp_return(return_number, i) - 1)];
  for (std::size_t a = 0; a < 3; ++a) {
    if (n == 0) continue;
    const auto [lo, hi] = std::minmax_element(coords[a]->begin(), coords[a]->end());
    low[a] = quantize(a, *lo) * options.scale[a] + offset[a];
    high[a] = quantize(a, *hi) * options.scale[a] + offset[a];
  }

  std::array<std::byte, 375> header{};
  std::byte* h = header.data();
  std::memcpy(h, "LASF", 4);
  store_le<std::uint16_t>(h + 6, 0x10);  // WKT bit: required with point formats 6-10
  h[24] = std::byte{1};
  h[25] = std::byte{4};
  std::memcpy(h + 26, "dvs", 3);
  std::memcpy(h + 58, "dvs", 3);
  store_le<std::uint16_t>(h + 94, 375);
  store_le<std::uint32_t>(h + 96, static_cast<std::uint32_t>(375 + vlr_bytes));
  store_le<std::uint32_t>(h + 100, columns.empty() ? 0 : 1);
  h[104] = static_cast<std::byte>(format);
  store_le<std::uint16_t>(h + 105, static_cast<std::uint16_t>(record));
  // Legacy 32-bit counts stay 0: LAS 1.4 requires that for point formats 6-10.
  for (int a = 0; a < 3; ++a) {
    store_le(h + 131 + 8 * a, options.scale[static_cast<std::size_t>(a)]);
    store_le(h + 155 + 8 * a, offset[static_cast<std::size_t>(a)]);
    store_le(h + 179 + 16 * a, high[static_cast<std::size_t>(a)]);
    store_le(h + 187 + 16 * a, low[static_cast<std::size_t>(a)]);
  }
  store_le<std::uint64_t>(h + 247, n);
  for (std::size_t k = 0; k < 15; ++k) store_le<std::uint64_t>(h + 255 + 8 * k, by_return[k]);

  AtomicFile out(path);
  out.write(header.data(), header.size());
  if (!columns.empty()) {
    const auto vlr = extra_bytes_vlr_header(vlr_bytes - 54);
    out.write(vlr.data(), vlr.size());
    for (const auto& c : columns) {
      const auto d = extra_bytes_descriptor(c.name, static_cast<int>(c.type), 0, c.description);
      out.write(d.data(), d.size());
    }
  }
  constexpr std::size_t block = 8192;
  std::vector<std::byte> buffer(block * record);
  for (std::size_t begin = 0; begin < n; begin += block) {
    const std::size_t end = std::min(n, begin + block);
    std::memset(buffer.data(), 0, buffer.size());
    std::byte* p = buffer.data();
    for (std::size_t i = begin; i < end; ++i, p += record) {
      store_le(p, quantize(0, cloud.x[i]));
      store_le(p + 4, quantize(1, cloud.y[i]));
      store_le(p + 8, quantize(2, cloud.z[i]));
      if (intensity != nullptr) store_le(p + 12, clamp_u16(intensity->values[i]));
      p[14] = static_cast<std::byte>(clamp_return(return_number, i) | (clamp_return(number_of_returns, i) << 4));
      p[16] = static_cast<std::byte>(class_byte(i));
      if (colour) {
        store_le(p + 30, clamp_u16(r->values[i]));
        store_le(p + 32, clamp_u16(g->values[i]));
        store_le(p + 34, clamp_u16(b->values[i]));
      }
      for (std::size_t k = 0; k < columns.size(); ++k) store_extra_value(p + column_at[k], columns[k].type, columns[k].values[i]);
    }
    out.write(buffer.data(), (end - begin) * record);
  }
  out.commit();
}
#endif  // DVS_BODIES

}  // namespace dvs

// parse_las and read_las decode through LasPointReader (the chunked reader).
#include "dvs/io/las_point_reader.hpp"

#pragma once
/// \file
/// LAS variable-length records: LasVlr (where a VLR or EVLR lies in the file) and LasExtraDim
/// (one dimension of the Extra Bytes record, user id "LASF_Spec", record id 4, LAS 1.4 R15).
///
/// A VLR is a 54-byte header (reserved u16, user id char[16], record id u16, payload length u16,
/// description char[32]) and its payload; an EVLR (LAS 1.4, after the points) the same with a u64
/// payload length (60 bytes). The Extra Bytes payload is a list of 192-byte descriptors, one per
/// dimension; the dimensions follow each other in each record, the first right after the
/// standard fields of the point format. Data type 0 is "undocumented bytes", `options` of them;
/// 1-10 are u8 i8 u16 i16 u32 i32 u64 i64 f32 f64; 11-30 the deprecated arrays of 2 or 3 of those.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/io/byte_order.hpp"

namespace dvs {

/// One variable-length record as found in a file.
struct LasVlr {
  std::string user_id;
  std::uint16_t record_id = 0;
  std::string description;
  std::size_t header_at = 0;   ///< byte of its header in the file
  std::size_t payload_at = 0;  ///< byte of its payload
  std::uint64_t payload_size = 0;
  bool extended = false;       ///< an EVLR (after the points)

  std::size_t header_size() const { return extended ? 60 : 54; }
  bool is_extra_bytes() const { return user_id == "LASF_Spec" && record_id == 4; }
};

/// Where the records lie: the fields of the public header that locate them.
struct LasRecordLayout {
  std::size_t header_size = 0, point_offset = 0, point_end = 0;
  std::uint32_t vlr_count = 0;
  std::uint64_t evlr_offset = 0;
  std::uint32_t evlr_count = 0;
};

/// LAS data types used by the writers.
enum class LasType : std::uint8_t { uint8 = 1, uint16 = 3, int32 = 6, float32 = 9, float64 = 10 };

/// One dimension described by the Extra Bytes record.
struct LasExtraDim {
  std::string name;
  int data_type = 0;
  int options = 0;
  std::size_t size = 0;    ///< bytes in each record
  std::size_t offset = 0;  ///< byte of the value inside a record
  double scale = 1.0, add_offset = 0.0;  ///< applied when options bits 3 / 4 say so
  std::string description;

  /// True for a single number of type 1-10 (the kinds readers turn into attributes).
  bool scalar() const { return data_type >= 1 && data_type <= 10; }
};

namespace detail {

inline std::string las_text(const std::byte* p, std::size_t n) {
  std::size_t k = 0;
  while (k < n && p[k] != std::byte{0}) ++k;
  return std::string(reinterpret_cast<const char*>(p), k);
}

inline void put_las_text(std::byte* p, std::size_t n, std::string_view text) {
  std::memcpy(p, text.data(), std::min(n, text.size()));
}

/// The VLR (or, `extended`, EVLR) whose header starts at byte `at` (60 bytes there are readable).
DVS_INLINE LasVlr las_vlr_at(const std::byte* data, std::size_t at, bool extended);
#if DVS_BODIES
DVS_INLINE LasVlr las_vlr_at(const std::byte* data, std::size_t at, bool extended) {
  const std::byte* p = data + at;
  LasVlr v;
  v.user_id = las_text(p + 2, 16);
  v.record_id = load_le<std::uint16_t>(p + 18);
  v.payload_size = extended ? load_le<std::uint64_t>(p + 20) : load_le<std::uint16_t>(p + 20);
  v.description = las_text(p + (extended ? 28 : 22), 32);
  v.header_at = at;
  v.extended = extended;
  v.payload_at = at + v.header_size();
  return v;
}
#endif  // DVS_BODIES

}  // namespace detail

/// Bytes of one value of LAS data type `type` (0: `options` bytes); 0 for unknown types.
inline std::size_t las_type_size(int type, int options) {
  static constexpr std::array<std::size_t, 11> sizes{0, 1, 1, 2, 2, 4, 4, 8, 8, 4, 8};
  if (type == 0) return static_cast<std::size_t>(options);
  if (type >= 1 && type <= 10) return sizes[static_cast<std::size_t>(type)];
  if (type >= 11 && type <= 30) return sizes[static_cast<std::size_t>((type - 11) % 10 + 1)] * (type <= 20 ? 2 : 3);
  return 0;
}

/// Lists the VLRs (and, in LAS 1.4, the EVLRs) of a LAS image. Strict: a record that runs past
/// the point data (a VLR) or the file (an EVLR) is an error naming the byte; lenient: the list
/// stops before it (readers that only want the Extra Bytes record tolerate damaged VLRs).
DVS_INLINE std::vector<LasVlr> las_vlrs(std::span<const std::byte> data, const LasRecordLayout& layout,
                                        std::string_view name, bool strict);
#if DVS_BODIES
DVS_INLINE std::vector<LasVlr> las_vlrs(std::span<const std::byte> data, const LasRecordLayout& layout,
                                        std::string_view name, bool strict) {
  std::vector<LasVlr> out;
  std::size_t at = layout.header_size;
  for (std::uint32_t k = 0; k < layout.vlr_count; ++k) {
    if (at + 54 > layout.point_offset) {
      if (!strict) return out;
      fail_at_byte(name, static_cast<std::int64_t>(at), "VLR " + std::to_string(k) + " of " + std::to_string(layout.vlr_count) +
                                                            " does not fit before the point data");
    }
    LasVlr v = detail::las_vlr_at(data.data(), at, false);
    if (v.payload_at + v.payload_size > layout.point_offset) {
      if (!strict) return out;
      fail_at_byte(name, static_cast<std::int64_t>(at + 20), "VLR " + std::to_string(k) + " ('" + v.user_id + "' " +
                                                                 std::to_string(v.record_id) + ") of " + std::to_string(v.payload_size) +
                                                                 " bytes runs into the point data");
    }
    at = v.payload_at + static_cast<std::size_t>(v.payload_size);
    out.push_back(std::move(v));
  }
  if (layout.evlr_count == 0) return out;
  if (layout.evlr_offset < layout.point_end || layout.evlr_offset > data.size()) {
    if (!strict) return out;
    fail_at_byte(name, 235, "start of the first EVLR " + std::to_string(layout.evlr_offset) +
                                " is inside the point data or beyond the end of the file");
  }
  std::uint64_t e = layout.evlr_offset;
  for (std::uint32_t k = 0; k < layout.evlr_count; ++k) {
    if (data.size() < 60 || e > data.size() - 60) {
      if (!strict) return out;
      fail_at_byte(name, static_cast<std::int64_t>(e), "EVLR " + std::to_string(k) + " of " + std::to_string(layout.evlr_count) +
                                                           " does not fit in the file");
    }
    LasVlr v = detail::las_vlr_at(data.data(), static_cast<std::size_t>(e), true);
    if (v.payload_size > data.size() - v.payload_at) {
      if (!strict) return out;
      fail_at_byte(name, static_cast<std::int64_t>(e + 20), "EVLR " + std::to_string(k) + " of " + std::to_string(v.payload_size) +
                                                                " bytes runs past the end of the file");
    }
    e = v.payload_at + v.payload_size;
    out.push_back(std::move(v));
  }
  return out;
}
#endif  // DVS_BODIES

/// Decodes the descriptors of an Extra Bytes payload; the first dimension starts at byte
/// `first_offset` of a record (the standard size of the point format).
/// Strict: a malformed payload is an error naming the byte; lenient: it gives no dimension.
DVS_INLINE std::vector<LasExtraDim> parse_extra_bytes(std::span<const std::byte> payload, std::size_t first_offset,
                                                      std::string_view name, std::size_t payload_at, bool strict = true);
#if DVS_BODIES
DVS_INLINE std::vector<LasExtraDim> parse_extra_bytes(std::span<const std::byte> payload, std::size_t first_offset,
                                                      std::string_view name, std::size_t payload_at, bool strict) {
  if (payload.size() % 192 != 0) {
    if (!strict) return {};
    fail_at_byte(name, static_cast<std::int64_t>(payload_at), "Extra Bytes record of " + std::to_string(payload.size()) +
                                                                  " bytes is not a whole number of 192-byte descriptors");
  }
  std::vector<LasExtraDim> dims;
  std::size_t offset = first_offset;
  for (std::size_t at = 0; at < payload.size(); at += 192) {
    const std::byte* p = payload.data() + at;
    LasExtraDim d;
    d.data_type = static_cast<int>(p[2]);
    d.options = static_cast<int>(p[3]);
    d.name = detail::las_text(p + 4, 32);
    d.size = las_type_size(d.data_type, d.options);
    if (d.size == 0) {
      if (!strict) return {};
      fail_at_byte(name, static_cast<std::int64_t>(payload_at + at + 2),
                   "extra-bytes dimension '" + d.name + "' has data type " + std::to_string(d.data_type) +
                       (d.data_type == 0 ? " and a size of 0 bytes" : ", not one of 0-30"));
    }
    if (d.scalar() && (d.options & 8) != 0) d.scale = load_le<double>(p + 112);
    if (d.scalar() && (d.options & 16) != 0) d.add_offset = load_le<double>(p + 136);
    d.description = detail::las_text(p + 160, 32);
    d.offset = offset;
    offset += d.size;
    dims.push_back(std::move(d));
  }
  return dims;
}
#endif  // DVS_BODIES

/// A 192-byte descriptor of a dimension `name` (at most 32 characters) of type `type`.
DVS_INLINE std::array<std::byte, 192> extra_bytes_descriptor(std::string_view name, int type, int options,
                                                             std::string_view description);
#if DVS_BODIES
DVS_INLINE std::array<std::byte, 192> extra_bytes_descriptor(std::string_view name, int type, int options,
                                                             std::string_view description) {
  std::array<std::byte, 192> d{};
  d[2] = static_cast<std::byte>(type);
  d[3] = static_cast<std::byte>(options);
  detail::put_las_text(d.data() + 4, 32, name);
  detail::put_las_text(d.data() + 160, 32, description);
  return d;
}
#endif  // DVS_BODIES

/// The 54-byte header of an Extra Bytes VLR whose payload holds `payload_size` bytes (at most 65535).
DVS_INLINE std::array<std::byte, 54> extra_bytes_vlr_header(std::size_t payload_size);
#if DVS_BODIES
DVS_INLINE std::array<std::byte, 54> extra_bytes_vlr_header(std::size_t payload_size) {
  std::array<std::byte, 54> h{};
  detail::put_las_text(h.data() + 2, 16, "LASF_Spec");
  store_le<std::uint16_t>(h.data() + 18, 4);
  store_le<std::uint16_t>(h.data() + 20, static_cast<std::uint16_t>(payload_size));
  detail::put_las_text(h.data() + 22, 32, "Extra Bytes");
  return h;
}
#endif  // DVS_BODIES

/// The value of a scalar extra-bytes dimension in the record at `record`, scale and offset applied.
DVS_INLINE double read_extra_value(const std::byte* record, const LasExtraDim& d);
#if DVS_BODIES
DVS_INLINE double read_extra_value(const std::byte* record, const LasExtraDim& d) {
  const std::byte* p = record + d.offset;
  double v = 0.0;
  switch (d.data_type) {
    case 1: v = static_cast<double>(load_le<std::uint8_t>(p)); break;
    case 2: v = static_cast<double>(load_le<std::int8_t>(p)); break;
    case 3: v = static_cast<double>(load_le<std::uint16_t>(p)); break;
    case 4: v = static_cast<double>(load_le<std::int16_t>(p)); break;
    case 5: v = static_cast<double>(load_le<std::uint32_t>(p)); break;
    case 6: v = static_cast<double>(load_le<std::int32_t>(p)); break;
    case 7: v = static_cast<double>(load_le<std::uint64_t>(p)); break;
    case 8: v = static_cast<double>(load_le<std::int64_t>(p)); break;
    case 9: v = static_cast<double>(load_le<float>(p)); break;
    case 10: v = load_le<double>(p); break;
    default: return std::numeric_limits<double>::quiet_NaN();
  }
  return v * d.scale + d.add_offset;
}
#endif  // DVS_BODIES

/// Stores `v` at `p` as a value of one of the writers' types (integers rounded and clamped, NaN 0).
DVS_INLINE void store_extra_value(std::byte* p, LasType type, float v);
#if DVS_BODIES
DVS_INLINE void store_extra_value(std::byte* p, LasType type, float v) {
  auto integer = [v](double hi, double lo = 0.0) { return std::isnan(v) ? 0.0 : std::clamp(std::nearbyint(static_cast<double>(v)), lo, hi); };
  switch (type) {
    case LasType::uint8: store_le(p, static_cast<std::uint8_t>(integer(255))); break;
    case LasType::uint16: store_le(p, static_cast<std::uint16_t>(integer(65535))); break;
    case LasType::int32: store_le(p, static_cast<std::int32_t>(integer(2147483647.0, -2147483648.0))); break;
    case LasType::float32: store_le(p, v); break;
    case LasType::float64: store_le(p, static_cast<double>(v)); break;
  }
}
#endif  // DVS_BODIES

/// One column a writer adds to every record as an extra-bytes dimension.
struct LasExtraColumn {
  std::string name;  ///< at most 32 characters (las_dimension_name shortens longer ones)
  LasType type = LasType::float32;
  std::string description;  ///< at most 32 characters kept
  std::span<const float> values;  ///< one per point
};

/// `name` cut to the 32 characters of a descriptor, made distinct from `taken` by a numbered
/// suffix where cutting made two names equal.
DVS_INLINE std::string las_dimension_name(std::string_view name, const std::vector<std::string>& taken);
#if DVS_BODIES
DVS_INLINE std::string las_dimension_name(std::string_view name, const std::vector<std::string>& taken) {
  auto is_taken = [&](const std::string& n) {
    for (const auto& t : taken)
      if (t == n) return true;
    return false;
  };
  std::string out(name.substr(0, 32));
  for (int k = 2; is_taken(out) && name.size() > 32 && k < 1000; ++k) out = std::string(name.substr(0, 28)) + "~" + std::to_string(k);
  return out;
}
#endif  // DVS_BODIES

}  // namespace dvs

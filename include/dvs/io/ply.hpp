#pragma once
/// \file
/// PLY point files: read_ply, parse_ply, write_ply.
///
/// Reading accepts `ascii`, `binary_little_endian` and `binary_big_endian` PLY 1.0 with any
/// elements and properties of every scalar type (char uchar short ushort int uint float double and
/// the int8 ... float64 aliases). The points are the `vertex` element (else the first element with
/// x, y and z properties): x, y, z become the double coordinates; the label property (the caller's
/// name, else the first of default_label_fields) becomes the labels (it must hold integral values);
/// every other scalar property becomes a float attribute of the same name; list properties and
/// other elements are skipped. `comment` and `obj_info` lines are ignored.
/// Every count is checked against the bytes left in the file before anything is allocated;
/// truncated data, unknown types, malformed header lines, non-finite coordinates and
/// non-integral labels are dvs::errors naming the file and the line (header, ascii) or byte.
///
/// Writing: one `vertex` element; x, y, z as float when every coordinate survives the round trip
/// through float exactly, else as double. Attributes: `red`, `green`, `blue` (and `alpha`) as
/// uchar when every value is a whole number 0-255, which is what viewers (CloudCompare, Open3D,
/// MeshLab, PDAL) read as colour; 16-bit colours (whole numbers up to 65535, from a LAS file or a
/// ushort PLY) stay ushort, unscaled, so nothing is lost; fractional colours stay float. Other
/// attributes keep the integer type they were read with (Attribute::stored) while every value
/// still fits it, else float (double where the file had double). Labels as the narrowest of
/// uchar, ushort and int that holds them, named PlyWriteOptions::label_field ("class").
/// PlyWriteOptions::scalar_prefix goes before every name but x, y, z and the colours.
/// Binary little endian unless told otherwise.
#include <algorithm>
#include <array>
#include <charconv>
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
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/byte_order.hpp"
#include "dvs/io/label_field.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/number_text.hpp"

namespace dvs {

/// The three PLY encodings.
enum class PlyEncoding { ascii, binary_little_endian, binary_big_endian };

/// How to read a PLY file.
struct PlyReadOptions {
  /// Label property name; empty: the first of default_label_fields present.
  std::string label_field;
};

/// How to write a PLY file.
struct PlyWriteOptions {
  PlyEncoding encoding = PlyEncoding::binary_little_endian;
  /// Name of the integer label property.
  std::string label_field = "class";
  /// Put before the names of the label and the attributes other than colours; "scalar_" makes
  /// CloudCompare's command-line mode (which loads only `scalar_*` and `intensity` properties
  /// without asking) load them as scalar fields, named without the prefix.
  std::string scalar_prefix;
  /// Extra `comment` lines for the header.
  std::vector<std::string> comments;
};

/// PLY scalar types (the order of ScalarType, which attributes remember).
using PlyType = ScalarType;

/// Bytes of a PLY scalar type.
constexpr std::size_t ply_type_size(PlyType t) {
  constexpr std::size_t sizes[] = {1, 1, 2, 2, 4, 4, 4, 8};
  return sizes[static_cast<int>(t)];
}

namespace detail {

DVS_INLINE bool ply_type_from_name(std::string_view name, PlyType& t);
#if DVS_BODIES
DVS_INLINE bool ply_type_from_name(std::string_view name, PlyType& t) {
  struct Entry {
    std::string_view a, b;
    PlyType type;
  };
  constexpr Entry table[] = {{"char", "int8", PlyType::int8},       {"uchar", "uint8", PlyType::uint8},
                             {"short", "int16", PlyType::int16},    {"ushort", "uint16", PlyType::uint16},
                             {"int", "int32", PlyType::int32},      {"uint", "uint32", PlyType::uint32},
                             {"float", "float32", PlyType::float32}, {"double", "float64", PlyType::float64}};
  for (const auto& e : table)
    if (name == e.a || name == e.b) {
      t = e.type;
      return true;
    }
  return false;
}
#endif  // DVS_BODIES

/// Calls f(T{}) with the C++ type of a PLY scalar type.
template <class F>
decltype(auto) visit_ply_type(PlyType t, F&& f) {
  switch (t) {
    case PlyType::int8: return f(std::int8_t{});
    case PlyType::uint8: return f(std::uint8_t{});
    case PlyType::int16: return f(std::int16_t{});
    case PlyType::uint16: return f(std::uint16_t{});
    case PlyType::int32: return f(std::int32_t{});
    case PlyType::uint32: return f(std::uint32_t{});
    case PlyType::float32: return f(float{});
    case PlyType::float64: break;
  }
  return f(double{});
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::float32;
  bool is_list = false;
  PlyType count_type = PlyType::uint8;  // lists only
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
  bool has_list() const {
    return std::any_of(properties.begin(), properties.end(), [](const PlyProperty& p) { return p.is_list; });
  }
  /// Bytes of one record when it has no lists; the least bytes of one record otherwise.
  std::size_t min_record_size() const {
    std::size_t s = 0;
    for (const auto& p : properties) s += ply_type_size(p.is_list ? p.count_type : p.type);
    return s;
  }
};

struct PlyHeader {
  PlyEncoding encoding = PlyEncoding::ascii;
  std::vector<PlyElement> elements;
  std::size_t data_offset = 0;
  std::int64_t lines = 0;  // header lines, for ascii line numbers
};

/// Splits a header line into at most words.size() words (counting all).
DVS_INLINE std::size_t split_ply_words(std::string_view line, std::vector<std::string_view>& words);
#if DVS_BODIES
DVS_INLINE std::size_t split_ply_words(std::string_view line, std::vector<std::string_view>& words) {
  std::size_t n = 0, i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i == line.size()) break;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (n < words.size()) words[n] = line.substr(start, i - start);
    ++n;
  }
  return n;
}
#endif  // DVS_BODIES

DVS_INLINE PlyHeader parse_ply_header(std::string_view text, std::string_view name);
#if DVS_BODIES
DVS_INLINE PlyHeader parse_ply_header(std::string_view text, std::string_view name) {
  PlyHeader header;
  std::size_t pos = 0;
  std::int64_t line_number = 0;
  bool have_format = false;
  auto next_line = [&](std::string_view& line) {
    if (pos >= text.size()) return false;
    const auto end = text.find('\n', pos);
    if (end == std::string_view::npos) return false;
    line = text.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = end + 1;
    ++line_number;
    return true;
  };
  std::string_view line;
  if (!next_line(line) || line != "ply") fail_at_line(name, 1, "not a PLY file (expected the first line 'ply')");
  std::vector<std::string_view> words(8);
  while (true) {
    if (!next_line(line)) fail_at_line(name, line_number + 1, "header ends before 'end_header'");
    if (line.size() > 4096) fail_at_line(name, line_number, "header line longer than 4096 characters");
    const std::size_t n = split_ply_words(line, words);
    if (n == 0) continue;
    const auto key = words[0];
    if (key == "comment" || key == "obj_info") continue;
    if (key == "end_header") break;
    if (key == "format") {
      if (n != 3) fail_at_line(name, line_number, "expected 'format <encoding> 1.0'");
      if (words[1] == "ascii") header.encoding = PlyEncoding::ascii;
      else if (words[1] == "binary_little_endian") header.encoding = PlyEncoding::binary_little_endian;
      else if (words[1] == "binary_big_endian") header.encoding = PlyEncoding::binary_big_endian;
      else fail_at_line(name, line_number, "unknown PLY format '" + std::string(words[1]) + "' (expected ascii, binary_little_endian or binary_big_endian)");
      if (words[2] != "1.0") fail_at_line(name, line_number, "unsupported PLY version '" + std::string(words[2]) + "' (expected 1.0)");
      have_format = true;
    } else if (key == "element") {
      if (n != 3) fail_at_line(name, line_number, "expected 'element <name> <count>'");
      PlyElement e;
      e.name = std::string(words[1]);
      const auto [end, ec] = std::from_chars(words[2].data(), words[2].data() + words[2].size(), e.count);
      if (ec != std::errc() || end != words[2].data() + words[2].size())
        fail_at_line(name, line_number, "element count '" + std::string(words[2]) + "' is not a non-negative integer");
      if (header.elements.size() >= 1024) fail_at_line(name, line_number, "more than 1024 elements");
      header.elements.push_back(std::move(e));
    } else if (key == "property") {
      if (header.elements.empty()) fail_at_line(name, line_number, "property before any element");
      PlyProperty p;
      if (n >= 2 && words[1] == "list") {
        if (n != 5) fail_at_line(name, line_number, "expected 'property list <count type> <item type> <name>'");
        p.is_list = true;
        if (!ply_type_from_name(words[2], p.count_type))
          fail_at_line(name, line_number, "unknown list count type '" + std::string(words[2]) + "'");
        if (p.count_type == PlyType::float32 || p.count_type == PlyType::float64)
          fail_at_line(name, line_number, "list count type must be an integer type");
        if (!ply_type_from_name(words[3], p.type))
          fail_at_line(name, line_number, "unknown list item type '" + std::string(words[3]) + "'");
        p.name = std::string(words[4]);
      } else {
        if (n != 3) fail_at_line(name, line_number, "expected 'property <type> <name>'");
        if (!ply_type_from_name(words[1], p.type))
          fail_at_line(name, line_number, "unknown property type '" + std::string(words[1]) +
                                              "' (expected char uchar short ushort int uint float double or int8 ... float64)");
        p.name = std::string(words[2]);
      }
      auto& props = header.elements.back().properties;
      if (props.size() >= 1024) fail_at_line(name, line_number, "more than 1024 properties");
      for (const auto& q : props)
        if (q.name == p.name) fail_at_line(name, line_number, "duplicate property '" + p.name + "'");
      props.push_back(std::move(p));
    } else {
      fail_at_line(name, line_number, "unexpected header line starting '" + std::string(key.substr(0, 40)) + "'");
    }
  }
  if (!have_format) fail_at_line(name, line_number, "header has no 'format' line");
  header.data_offset = pos;
  header.lines = line_number;
  return header;
}
#endif  // DVS_BODIES

/// Where each vertex property goes.
struct PlyTarget {
  enum Kind : std::uint8_t { none, coordinate, label, attribute } kind = none;
  int index = 0;  // axis, or attribute number
};

/// Destination columns of the point element.
struct PlySink {
  std::array<double*, 3> xyz{};
  std::int32_t* labels = nullptr;
  std::vector<float*> attributes;
};

/// Converts a decoded value to its destination; returns false for bad labels or coordinates.
template <class T>
inline bool store_ply_value(const PlyTarget& t, T v, std::size_t i, PlySink& sink) {
  switch (t.kind) {
    case PlyTarget::coordinate: {
      const double d = static_cast<double>(v);
      if constexpr (std::is_floating_point_v<T>)
        if (!std::isfinite(d)) return false;
      sink.xyz[static_cast<std::size_t>(t.index)][i] = d;
      return true;
    }
    case PlyTarget::label:
      if constexpr (std::is_floating_point_v<T>) {
        return label_from_double(static_cast<double>(v), sink.labels[i]);
      } else {
        if (!std::in_range<std::int32_t>(v)) return false;
        sink.labels[i] = static_cast<std::int32_t>(v);
        return true;
      }
    case PlyTarget::attribute:
      sink.attributes[static_cast<std::size_t>(t.index)][i] = static_cast<float>(v);
      return true;
    case PlyTarget::none:
      break;
  }
  return true;
}

[[noreturn]] inline void ply_bad_value(std::string_view name, std::int64_t where, bool ascii, const PlyTarget& t,
                                       const std::string& property) {
  const std::string what = t.kind == PlyTarget::label
                               ? "label property '" + property + "' holds a value that is not an integer in int32 range"
                               : "non-finite coordinate " + property + " (NaN/Inf coordinates are rejected)";
  if (ascii) fail_at_line(name, where, what);
  fail_at_byte(name, where, what);
}

/// Decodes one scalar column of fixed-size binary records, in blocks (the records stay in cache).
/// Record i goes to row i - first_row of the sink.
template <class T>
void decode_ply_column(const std::byte* base, std::size_t stride, std::size_t begin, std::size_t end, bool little,
                       const PlyTarget& t, PlySink& sink, std::string_view name, std::size_t data_offset,
                       std::size_t column_offset, const std::string& property, std::size_t first_row) {
  const std::byte* p = base + begin * stride;
  for (std::size_t i = begin; i < end; ++i, p += stride) {
    const T v = load<T>(p, little);
    if (!store_ply_value(t, v, i - first_row, sink))
      ply_bad_value(name, static_cast<std::int64_t>(data_offset + i * stride + column_offset), false, t, property);
  }
}

/// Reads ascii tokens, counting lines.
class PlyTokens {
 public:
  PlyTokens(std::string_view text, std::size_t pos, std::int64_t line) : text_(text), pos_(pos), line_(line + 1) {}
  bool next(std::string_view& token) {
    while (pos_ < text_.size()) {
      const char c = text_[pos_];
      if (c == '\n') ++line_;
      else if (c != ' ' && c != '\t' && c != '\r') break;
      ++pos_;
    }
    if (pos_ >= text_.size()) return false;
    const std::size_t start = pos_;
    while (pos_ < text_.size() && text_[pos_] != ' ' && text_[pos_] != '\t' && text_[pos_] != '\r' && text_[pos_] != '\n')
      ++pos_;
    token = text_.substr(start, pos_ - start);
    return true;
  }
  std::int64_t line() const { return line_; }
  std::size_t remaining() const { return text_.size() - pos_; }

 private:
  std::string_view text_;
  std::size_t pos_;
  std::int64_t line_;
};

inline int find_ply_property(const PlyElement& e, std::string_view wanted) {
  for (std::size_t i = 0; i < e.properties.size(); ++i)
    if (!e.properties[i].is_list && e.properties[i].name == wanted) return static_cast<int>(i);
  return -1;
}

/// Fails unless `element`'s records (at least min_record_size() bytes each) fit in the bytes of
/// the file after `pos`.
inline void check_ply_element_fits(const PlyElement& element, std::size_t pos, std::size_t size, std::string_view name) {
  const std::size_t record = element.min_record_size(), left = size - pos;
  if (record > 0 && element.count > left / record)
    fail_at_byte(name, static_cast<std::int64_t>(pos),
                 "element '" + element.name + "' claims " + std::to_string(element.count) + " records of at least " +
                     std::to_string(record) + " bytes, only " + std::to_string(left) + " bytes follow");
}

/// How a PLY image's points are laid out: its header, the point element (`vertex`, else the
/// first with x, y and z), and where each of its properties goes.
struct PlyPointLayout {
  PlyHeader header;
  int point_element = -1;
  std::vector<PlyTarget> targets;  ///< per property of the point element
  int label = -1;                  ///< the label property, -1: none
  std::vector<std::string> attribute_names;
  std::vector<PlyType> attribute_types;
  const PlyElement& points() const { return header.elements[static_cast<std::size_t>(point_element)]; }
};

/// The layout of the PLY image `text` (errors as parse_ply's: the header, no point element, a
/// label field it lacks).
DVS_INLINE PlyPointLayout ply_point_layout(std::string_view text, std::string_view name, const PlyReadOptions& options);
#if DVS_BODIES
DVS_INLINE PlyPointLayout ply_point_layout(std::string_view text, std::string_view name, const PlyReadOptions& options) {
  PlyPointLayout layout;
  layout.header = parse_ply_header(text, name);
  const PlyHeader& header = layout.header;

  // The point element: `vertex`, else the first with x, y and z.
  int& point_element = layout.point_element;
  auto has_xyz = [](const PlyElement& e) {
    return find_ply_property(e, "x") >= 0 && find_ply_property(e, "y") >= 0 && find_ply_property(e, "z") >= 0;
  };
  for (std::size_t i = 0; i < header.elements.size() && point_element < 0; ++i)
    if (header.elements[i].name == "vertex") point_element = static_cast<int>(i);
  if (point_element < 0 || !has_xyz(header.elements[static_cast<std::size_t>(point_element)])) {
    point_element = -1;
    for (std::size_t i = 0; i < header.elements.size() && point_element < 0; ++i)
      if (has_xyz(header.elements[i])) point_element = static_cast<int>(i);
  }
  if (point_element < 0) fail_at_line(name, header.lines, "no vertex element with x, y and z properties");
  const auto& points = header.elements[static_cast<std::size_t>(point_element)];

  // Roles of the point properties.
  std::vector<PlyTarget>& targets = layout.targets;
  targets.assign(points.properties.size(), PlyTarget{});
  std::vector<std::string> scalar_names;
  for (const auto& p : points.properties)
    scalar_names.push_back(p.is_list ? std::string() : p.name);
  const int label = layout.label = find_label_field(scalar_names, options.label_field);
  if (label < 0 && !options.label_field.empty())
    fail_at_line(name, header.lines, "no vertex property named '" + options.label_field + "' for the labels");
  std::vector<std::string>& attribute_names = layout.attribute_names;
  std::vector<PlyType>& attribute_types = layout.attribute_types;
  for (std::size_t i = 0; i < points.properties.size(); ++i) {
    const auto& p = points.properties[i];
    if (p.is_list) continue;
    if (static_cast<int>(i) == label) {
      targets[i] = {PlyTarget::label, 0};
    } else if (p.name == "x" || p.name == "y" || p.name == "z") {
      targets[i] = {PlyTarget::coordinate, p.name[0] - 'x'};
    } else {
      targets[i] = {PlyTarget::attribute, static_cast<int>(attribute_names.size())};
      attribute_names.push_back(p.name);
      attribute_types.push_back(p.type);
    }
  }
  return layout;
}
#endif  // DVS_BODIES

/// Makes `cloud` n points with the layout's fields (zero), and a sink writing into them.
DVS_INLINE PlySink allocate_ply_points(const PlyPointLayout& layout, std::size_t n, PointCloud& cloud);
#if DVS_BODIES
DVS_INLINE PlySink allocate_ply_points(const PlyPointLayout& layout, std::size_t n, PointCloud& cloud) {
  cloud = PointCloud{};
  PlySink sink;
  cloud.x.resize(n);
  cloud.y.resize(n);
  cloud.z.resize(n);
  sink.xyz = {cloud.x.data(), cloud.y.data(), cloud.z.data()};
  if (layout.label >= 0) {
    cloud.labels.resize(n);
    sink.labels = cloud.labels.data();
  }
  for (std::size_t a = 0; a < layout.attribute_names.size(); ++a)
    cloud.attributes.push_back({layout.attribute_names[a], std::vector<float>(n), layout.attribute_types[a]});
  for (auto& a : cloud.attributes) sink.attributes.push_back(a.values.data());
  return sink;
}
#endif  // DVS_BODIES

/// Decodes binary point records [begin, end) of a point element without lists, whose first record
/// is at `records` (file byte `pos`), into sink rows from `begin - first_row` on; in blocks, so
/// the records stay in cache while each column is decoded.
DVS_INLINE void decode_ply_records(const PlyPointLayout& layout, const std::byte* records, std::size_t pos, std::size_t begin,
                                   std::size_t end, std::size_t first_row, PlySink& sink, std::string_view name);
#if DVS_BODIES
DVS_INLINE void decode_ply_records(const PlyPointLayout& layout, const std::byte* records, std::size_t pos, std::size_t begin,
                                   std::size_t end, std::size_t first_row, PlySink& sink, std::string_view name) {
  const PlyElement& element = layout.points();
  const std::size_t record = element.min_record_size();
  const bool little = layout.header.encoding == PlyEncoding::binary_little_endian;
  constexpr std::size_t block = 4096;
  for (std::size_t from = begin; from < end; from += block) {
    const std::size_t to = std::min(end, from + block);
    std::size_t offset = 0;
    for (std::size_t k = 0; k < element.properties.size(); ++k) {
      const auto& prop = element.properties[k];
      if (layout.targets[k].kind != PlyTarget::none) {
        visit_ply_type(prop.type, [&](auto tag) {
          using T = decltype(tag);
          decode_ply_column<T>(records + offset, record, from, to, little, layout.targets[k], sink, name, pos, offset, prop.name,
                               first_row);
        });
      }
      offset += ply_type_size(prop.type);
    }
  }
}
#endif  // DVS_BODIES

}  // namespace detail

/// Decodes a PLY image held in memory; `name` labels the errors (a file name).
DVS_INLINE PointCloud parse_ply(std::span<const std::byte> data, std::string_view name, const PlyReadOptions& options = {});
#if DVS_BODIES
DVS_INLINE PointCloud parse_ply(std::span<const std::byte> data, std::string_view name, const PlyReadOptions& options) {
  using detail::PlyTarget;
  const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
  const detail::PlyPointLayout layout = detail::ply_point_layout(text, name, options);
  const detail::PlyHeader& header = layout.header;
  const bool ascii = header.encoding == PlyEncoding::ascii;
  const bool little = header.encoding == PlyEncoding::binary_little_endian;
  const int point_element = layout.point_element;
  const std::vector<PlyTarget>& targets = layout.targets;

  // Every element's records must fit in what is left of the file before anything is allocated.
  std::size_t pos = header.data_offset;
  PointCloud cloud;
  detail::PlySink sink;
  auto allocate = [&](std::size_t n) { sink = detail::allocate_ply_points(layout, n, cloud); };

  if (!ascii) {
    for (std::size_t e = 0; e < header.elements.size(); ++e) {
      const auto& element = header.elements[e];
      const std::size_t record = element.min_record_size();
      if (record == 0) continue;  // no properties: no bytes, whatever the count
      detail::check_ply_element_fits(element, pos, data.size(), name);
      const auto count = static_cast<std::size_t>(element.count);
      const bool is_points = static_cast<int>(e) == point_element;
      if (is_points) allocate(count);
      if (!element.has_list()) {
        if (is_points) {
          detail::decode_ply_records(layout, data.data() + pos, pos, 0, count, 0, sink, name);
        }
        pos += count * record;
        continue;
      }
      // Records with lists: walk them one by one, every step bounds-checked.
      for (std::size_t i = 0; i < count; ++i) {
        for (std::size_t k = 0; k < element.properties.size(); ++k) {
          const auto& prop = element.properties[k];
          if (prop.is_list) {
            const std::size_t cs = ply_type_size(prop.count_type);
            if (data.size() - pos < cs) fail_at_byte(name, static_cast<std::int64_t>(pos), "file ends inside a list count");
            const std::int64_t items = detail::visit_ply_type(prop.count_type, [&](auto tag) {
              using T = decltype(tag);
              return static_cast<std::int64_t>(load<T>(data.data() + pos, little));
            });
            if (items < 0) fail_at_byte(name, static_cast<std::int64_t>(pos), "negative list length");
            pos += cs;
            const std::size_t bytes = static_cast<std::size_t>(items) * ply_type_size(prop.type);
            if (data.size() - pos < bytes)
              fail_at_byte(name, static_cast<std::int64_t>(pos), "file ends inside a list of " + std::to_string(items) + " items");
            pos += bytes;
          } else {
            const std::size_t s = ply_type_size(prop.type);
            if (data.size() - pos < s)
              fail_at_byte(name, static_cast<std::int64_t>(pos), "file ends inside element '" + element.name + "' record " + std::to_string(i));
            if (is_points && targets[k].kind != PlyTarget::none) {
              const bool ok = detail::visit_ply_type(prop.type, [&](auto tag) {
                using T = decltype(tag);
                return detail::store_ply_value(targets[k], load<T>(data.data() + pos, little), i, sink);
              });
              if (!ok) detail::ply_bad_value(name, static_cast<std::int64_t>(pos), false, targets[k], prop.name);
            }
            pos += s;
          }
        }
      }
    }
  } else {
    detail::PlyTokens tokens(text, header.data_offset, header.lines);
    std::string_view token;
    auto need = [&](const detail::PlyElement& element, std::size_t i) {
      if (!tokens.next(token))
        fail_at_line(name, tokens.line(), "file ends inside element '" + element.name + "' record " + std::to_string(i) +
                                              " of " + std::to_string(element.count));
    };
    for (std::size_t e = 0; e < header.elements.size(); ++e) {
      const auto& element = header.elements[e];
      if (element.properties.empty()) continue;
      // Each record needs at least one character and one separator per property.
      const std::size_t least = 2 * element.properties.size();
      if (element.count > tokens.remaining() / least + 1)
        fail_at_line(name, tokens.line(), "element '" + element.name + "' claims " + std::to_string(element.count) +
                                              " records, more than the " + std::to_string(tokens.remaining()) +
                                              " bytes left can hold");
      const auto count = static_cast<std::size_t>(element.count);
      const bool is_points = static_cast<int>(e) == point_element;
      if (is_points) allocate(count);
      for (std::size_t i = 0; i < count; ++i) {
        for (std::size_t k = 0; k < element.properties.size(); ++k) {
          const auto& prop = element.properties[k];
          need(element, i);
          if (prop.is_list) {
            std::int64_t items = -1;
            const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), items);
            if (ec != std::errc() || end != token.data() + token.size() || items < 0)
              fail_at_line(name, tokens.line(), "list length '" + std::string(token.substr(0, 40)) + "' is not a non-negative integer");
            if (static_cast<std::uint64_t>(items) > tokens.remaining())
              fail_at_line(name, tokens.line(), "list of " + std::to_string(items) + " items is longer than the rest of the file");
            for (std::int64_t j = 0; j < items; ++j) need(element, i);
            continue;
          }
          if (!is_points || targets[k].kind == PlyTarget::none) continue;
          double v;
          if (!detail::parse_number(token, v))
            fail_at_line(name, tokens.line(), "'" + std::string(token.substr(0, 40)) + "' is not a number (property " + prop.name + ")");
          if (!detail::store_ply_value(targets[k], v, i, sink))
            detail::ply_bad_value(name, tokens.line(), true, targets[k], prop.name);
        }
      }
    }
  }
  return cloud;
}
#endif  // DVS_BODIES

/// Reads a PLY file.
inline PointCloud read_ply(const std::string& path, const PlyReadOptions& options = {}) {
  MappedFile file(path);
  return parse_ply(file.bytes(), path, options);
}

namespace detail {
inline bool survives_float(const std::vector<double>& v) {
  for (double d : v)
    if (static_cast<double>(static_cast<float>(d)) != d) return false;
  return true;
}
inline void check_ply_name(const std::string& path, const std::string& n) {
  if (n.empty() || n.find_first_of(" \t\r\n") != std::string::npos)
    fail("write_ply", path + ": property name '" + n + "' is empty or contains blanks");
}
inline bool is_colour_channel(std::string_view n) { return n == "red" || n == "green" || n == "blue" || n == "alpha"; }

/// Whether every value is a whole number in [low, high].
template <class T>
bool whole_within(std::span<const T> values, double low, double high) {
  for (const T v : values) {
    const auto d = static_cast<double>(v);
    if (!(d >= low && d <= high) || d != std::trunc(d)) return false;
  }
  return true;
}

/// The PLY type write_ply gives an attribute: colour channels uchar (0-255) or ushort (16-bit
/// values kept), an integer type the reader remembered while the values still fit it, else float
/// (double where the file had double).
DVS_INLINE PlyType ply_attribute_type(const Attribute& a);
#if DVS_BODIES
DVS_INLINE PlyType ply_attribute_type(const Attribute& a) {
  const std::span<const float> v = a.values;
  if (is_colour_channel(a.name)) {
    if (whole_within(v, 0.0, 255.0)) return PlyType::uint8;
    if (whole_within(v, 0.0, 65535.0)) return PlyType::uint16;
    return PlyType::float32;
  }
  if (a.stored == PlyType::float32 || a.stored == PlyType::float64) return a.stored;
  const bool fits = visit_ply_type(a.stored, [&](auto tag) {
    using T = decltype(tag);
    return whole_within(v, static_cast<double>(std::numeric_limits<T>::lowest()), static_cast<double>(std::numeric_limits<T>::max()));
  });
  return fits ? a.stored : PlyType::float32;
}
#endif  // DVS_BODIES

/// The narrowest of uchar, ushort and int that holds every label.
inline PlyType ply_label_type(std::span<const std::int32_t> labels) {
  if (whole_within(labels, 0.0, 255.0)) return PlyType::uint8;
  if (whole_within(labels, 0.0, 65535.0)) return PlyType::uint16;
  return PlyType::int32;
}

inline const char* ply_type_name(PlyType t) {
  constexpr const char* names[] = {"char", "uchar", "short", "ushort", "int", "uint", "float", "double"};
  return names[static_cast<int>(t)];
}

/// One property of the written vertex element: its type and the column it comes from.
struct PlyColumn {
  PlyType type;
  const double* coordinate = nullptr;
  const float* attribute = nullptr;
  const std::int32_t* label = nullptr;
  double value(std::size_t i) const {
    return coordinate ? coordinate[i] : attribute ? static_cast<double>(attribute[i]) : static_cast<double>(label[i]);
  }
};
}  // namespace detail

/// Writes `cloud` as a PLY file (see the file comment for the layout), atomically.
DVS_INLINE void write_ply(const std::string& path, const PointCloud& cloud, const PlyWriteOptions& options = {});
#if DVS_BODIES
DVS_INLINE void write_ply(const std::string& path, const PointCloud& cloud, const PlyWriteOptions& options) {
  cloud.check_consistent(path);
  const auto scalar_name = [&](const std::string& n) { return detail::is_colour_channel(n) ? n : options.scalar_prefix + n; };
  for (const auto& a : cloud.attributes) detail::check_ply_name(path, scalar_name(a.name));
  if (cloud.has_labels()) detail::check_ply_name(path, scalar_name(options.label_field));
  const bool as_float = detail::survives_float(cloud.x) && detail::survives_float(cloud.y) && detail::survives_float(cloud.z);
  std::vector<detail::PlyColumn> columns;
  std::vector<std::string> names{"x", "y", "z"};
  for (const auto* c : {&cloud.x, &cloud.y, &cloud.z}) columns.push_back({as_float ? PlyType::float32 : PlyType::float64, c->data()});
  for (const auto& a : cloud.attributes) {
    columns.push_back({detail::ply_attribute_type(a), nullptr, a.values.data()});
    names.push_back(scalar_name(a.name));
  }
  if (cloud.has_labels()) {
    columns.push_back({detail::ply_label_type(cloud.labels), nullptr, nullptr, cloud.labels.data()});
    names.push_back(scalar_name(options.label_field));
  }

  std::string header = "ply\nformat ";
  header += options.encoding == PlyEncoding::ascii                  ? "ascii"
            : options.encoding == PlyEncoding::binary_little_endian ? "binary_little_endian"
                                                                    : "binary_big_endian";
  header += " 1.0\n";
  for (const auto& c : options.comments) {
    if (c.find('\n') != std::string::npos) fail("write_ply", path + ": a comment holds a line break");
    header += "comment " + c + "\n";
  }
  header += "element vertex " + std::to_string(cloud.size()) + "\n";
  for (std::size_t k = 0; k < columns.size(); ++k)
    header += std::string("property ") + detail::ply_type_name(columns[k].type) + " " + names[k] + "\n";
  header += "end_header\n";

  AtomicFile out(path);
  out.write(header);
  const auto n = static_cast<std::size_t>(cloud.size());
  if (options.encoding == PlyEncoding::ascii) {
    std::string text;
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < columns.size(); ++k) {
        if (k > 0) text += ' ';
        const double v = columns[k].value(i);
        detail::visit_ply_type(columns[k].type, [&](auto tag) {
          using T = decltype(tag);
          if constexpr (std::is_integral_v<T>) detail::append_number(text, static_cast<long long>(v));
          else detail::append_number(text, static_cast<T>(v));
        });
      }
      text += '\n';
      if (text.size() > (1u << 20)) {
        out.write(text);
        text.clear();
      }
    }
    out.write(text);
  } else {
    const bool swap = (options.encoding == PlyEncoding::binary_big_endian) == (std::endian::native == std::endian::little);
    std::size_t record = 0;
    for (const auto& c : columns) record += ply_type_size(c.type);
    constexpr std::size_t block = 4096;
    std::vector<std::byte> buffer(block * record);
    for (std::size_t begin = 0; begin < n; begin += block) {
      const std::size_t end = std::min(n, begin + block);
      // Column by column within a block, so each inner loop is one simple strided store.
      std::size_t offset = 0;
      for (const auto& c : columns) {
        detail::visit_ply_type(c.type, [&](auto tag) {
          using T = decltype(tag);
          std::byte* p = buffer.data() + offset;
          for (std::size_t i = begin; i < end; ++i, p += record) {
            T v = static_cast<T>(c.value(i));
            if (swap) v = byteswap_value(v);
            std::memcpy(p, &v, sizeof(v));
          }
        });
        offset += ply_type_size(c.type);
      }
      out.write(buffer.data(), (end - begin) * record);
    }
  }
  out.commit();
}
#endif  // DVS_BODIES

}  // namespace dvs

#pragma once
/// \file
/// Delimited text point files (CSV, TXT, XYZ, PTS): read_csv, parse_csv, write_csv.
///
/// Reading:
/// - Lines starting with `#` (after blanks) and empty lines are skipped; `\r\n` is accepted.
/// - Delimiter: the caller's, else detected from the first data line: ',' if present, else ';',
///   else blanks (spaces and tabs, a run of them is one delimiter). Blanks around fields are trimmed.
/// - Column names come from, in this order: the caller's column spec; a header line (the first
///   non-comment line has a token that is not a number; a leading `//` as CloudCompare writes is
///   dropped); else defaults by column count: 3 x y z, 4 + intensity, 6 + red green blue,
///   7 + intensity red green blue (Semantic3D / PTS), otherwise x y z column_3 column_4 ...
/// - A PTS point-count line (a first line with a single integer) is skipped.
/// - Names x, y, z (any case) are the coordinates; the label field (CsvOptions::label_field, else
///   the default_label_fields search order, or the spec name `label`) becomes the labels; `skip`
///   (or `_`) columns are ignored; every other column is a float attribute of that name.
/// - Column spec: positional names ("x,y,z,label,skip") or name=index pairs ("x=0,y=1,z=2,label=3").
/// - Every data line must have the same number of fields; a field that is not a number, a
///   non-integral label or a non-finite coordinate is a dvs::error naming the file and line.
/// Writing: a header line of names, then one line per point, shortest exact decimal text.
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/label_field.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/number_text.hpp"

namespace dvs {

/// How to read a delimited text file.
struct CsvOptions {
  /// Column spec; empty: header line or defaults (see the file comment).
  std::string columns;
  /// Field delimiter; '\0': detect. ' ' means runs of blanks.
  char delimiter = '\0';
  /// Label column name; empty: search default_label_fields.
  std::string label_field;
};

/// How to write a delimited text file.
struct CsvWriteOptions {
  char delimiter = ',';
  /// Header name of the label column.
  std::string label_field = "class";
};

namespace detail {

enum class ColumnRole : std::uint8_t { x, y, z, label, skip, attribute };

struct TextColumn {
  ColumnRole role = ColumnRole::skip;
  std::string name;
  int attribute = -1;  // index into the cloud's attributes
};

inline std::string_view trim_blanks(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

/// Splits a trimmed line into fields; delimiter ' ' splits on runs of blanks. Returns the count
/// (fields beyond `fields.size()` are counted but not stored).
DVS_INLINE std::size_t split_fields(std::string_view line, char delimiter, std::vector<std::string_view>& fields);
#if DVS_BODIES
DVS_INLINE std::size_t split_fields(std::string_view line, char delimiter, std::vector<std::string_view>& fields) {
  std::size_t n = 0;
  auto store = [&](std::string_view f) {
    if (n < fields.size()) fields[n] = f;
    ++n;
  };
  if (delimiter == ' ') {
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
      if (i == line.size()) break;
      const std::size_t start = i;
      while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
      store(line.substr(start, i - start));
    }
  } else {
    std::size_t start = 0;
    while (true) {
      const auto end = line.find(delimiter, start);
      store(trim_blanks(line.substr(start, end == std::string_view::npos ? std::string_view::npos : end - start)));
      if (end == std::string_view::npos) break;
      start = end + 1;
    }
  }
  return n;
}
#endif  // DVS_BODIES

/// Walks the lines of a text, counting them from 1.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  /// Next line without its '\n' (and trailing '\r'); false at the end.
  bool next(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    const auto end = text_.find('\n', pos_);
    const auto stop = end == std::string_view::npos ? text_.size() : end;
    line = text_.substr(pos_, stop - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = stop + 1;
    ++number_;
    return true;
  }
  std::int64_t line_number() const { return number_; }
  /// Bytes of the text passed so far.
  std::size_t offset() const { return std::min(pos_, text_.size()); }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::int64_t number_ = 0;
};

inline bool is_comment_or_blank(std::string_view trimmed) { return trimmed.empty() || trimmed.front() == '#'; }

DVS_INLINE std::vector<std::string> default_column_names(std::size_t count);
#if DVS_BODIES
DVS_INLINE std::vector<std::string> default_column_names(std::size_t count) {
  std::vector<std::string> names{"x", "y", "z"};
  if (count == 4) names.push_back("intensity");
  else if (count == 6) names.insert(names.end(), {"red", "green", "blue"});
  else if (count == 7) names.insert(names.end(), {"intensity", "red", "green", "blue"});
  for (std::size_t i = names.size(); i < count; ++i) names.push_back("column_" + std::to_string(i));
  names.resize(count < 3 ? 3 : count);
  return names;
}
#endif  // DVS_BODIES

/// Assigns roles to named columns: x/y/z, the label field, skip, attributes.
DVS_INLINE std::vector<TextColumn> assign_roles(const std::vector<std::string>& names, std::string_view label_field,
                                                std::string_view where);
#if DVS_BODIES
DVS_INLINE std::vector<TextColumn> assign_roles(const std::vector<std::string>& names, std::string_view label_field,
                                                std::string_view where) {
  std::vector<TextColumn> columns(names.size());
  int label = find_label_field(names, label_field);
  if (label < 0 && label_field.empty()) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (iequals(names[i], "label")) label = static_cast<int>(i);
  }
  if (label < 0 && !label_field.empty()) fail(where, "no column named '" + std::string(label_field) + "' for the labels");
  bool seen[3] = {false, false, false};
  for (std::size_t i = 0; i < names.size(); ++i) {
    auto& c = columns[i];
    c.name = names[i];
    if (static_cast<int>(i) == label) {
      c.role = ColumnRole::label;
    } else if (names[i] == "skip" || names[i] == "_" || names[i].empty()) {
      c.role = ColumnRole::skip;
    } else {
      c.role = ColumnRole::attribute;
      for (int axis = 0; axis < 3; ++axis) {
        if (iequals(names[i], std::string_view("xyz").substr(static_cast<std::size_t>(axis), 1))) {
          if (seen[axis]) fail(where, "two columns named '" + names[i] + "'");
          seen[axis] = true;
          c.role = static_cast<ColumnRole>(axis);
        }
      }
    }
  }
  if (!seen[0] || !seen[1] || !seen[2]) fail(where, "the columns must include x, y and z");
  return columns;
}
#endif  // DVS_BODIES

/// Parses a column spec: positional names, or name=index pairs.
DVS_INLINE std::vector<std::string> parse_column_spec(std::string_view spec, std::string_view where);
#if DVS_BODIES
DVS_INLINE std::vector<std::string> parse_column_spec(std::string_view spec, std::string_view where) {
  std::vector<std::string_view> tokens(256);
  const std::size_t n = split_fields(trim_blanks(spec), spec.find(',') != std::string_view::npos ? ',' : ' ', tokens);
  if (n > tokens.size()) fail(where, "column spec has more than 256 entries");
  tokens.resize(n);
  const bool indexed = spec.find('=') != std::string_view::npos;
  std::vector<std::string> names;
  if (!indexed) {
    for (auto t : tokens) names.emplace_back(t);
    return names;
  }
  for (auto t : tokens) {
    const auto eq = t.find('=');
    int index = -1;
    if (eq == std::string_view::npos) fail(where, "column spec entry '" + std::string(t) + "' is not name=index");
    const auto digits = trim_blanks(t.substr(eq + 1));
    const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), index);
    if (ec != std::errc() || end != digits.data() + digits.size() || index < 0 || index >= 4096)
      fail(where, "column spec entry '" + std::string(t) + "' needs an index 0..4095");
    if (static_cast<std::size_t>(index) >= names.size()) names.resize(static_cast<std::size_t>(index) + 1, "skip");
    names[static_cast<std::size_t>(index)] = std::string(trim_blanks(t.substr(0, eq)));
  }
  return names;
}
#endif  // DVS_BODIES

}  // namespace detail

namespace detail {

/// How a text file's data lines are laid out: found from its first lines (see the file comment).
struct CsvLayout {
  char delimiter = ',';
  std::vector<TextColumn> columns;  ///< one per field of a data line
  std::vector<std::string> attribute_names;
  std::vector<int> attribute_of;  ///< per column: its attribute number, -1: none
  bool has_label = false;
};

/// Reads the lines of `lines` up to the first data line: the layout, and that line in `pending`
/// (empty: the file has no data line) with its number in `pending_line`.
DVS_INLINE CsvLayout csv_layout(LineReader& lines, const std::string& where, const CsvOptions& options, std::string_view& pending,
                                std::int64_t& pending_line);

/// Parses one data line into `cloud` (coordinates, labels when the layout has them) and the
/// attribute columns; `fields` is scratch space of the layout's column count.
DVS_INLINE void parse_csv_line(const CsvLayout& layout, std::string_view data, std::int64_t number, const std::string& where,
                               std::vector<std::string_view>& fields, PointCloud& cloud, std::vector<std::vector<float>>& attributes);

#if DVS_BODIES
DVS_INLINE CsvLayout csv_layout(LineReader& lines, const std::string& where, const CsvOptions& options, std::string_view& pending,
                                std::int64_t& pending_line) {
  std::string_view line;
  // First data line: decides the delimiter, header and field count.
  std::string_view first;
  bool found = false;
  while (lines.next(line)) {
    first = trim_blanks(line);
    if (!is_comment_or_blank(first)) {
      found = true;
      break;
    }
  }
  if (!found) fail(where, "no data lines (only comments or blank lines)");
  CsvLayout layout;
  char delimiter = options.delimiter;
  if (delimiter == '\t') delimiter = ' ';
  if (delimiter == '\0')
    delimiter = first.find(',') != std::string_view::npos ? ',' : first.find(';') != std::string_view::npos ? ';' : ' ';
  layout.delimiter = delimiter;

  std::vector<std::string_view> fields(4096);
  std::size_t count = split_fields(first, delimiter, fields);
  if (count > fields.size()) fail_at_line(where, lines.line_number(), "more than 4096 fields");
  bool header = false;
  for (std::size_t i = 0; i < count; ++i) {
    double v;
    if (!parse_number(fields[i], v)) header = true;
  }
  std::vector<std::string> names;
  bool need_first_line_as_data = !header;
  if (header) {
    for (std::size_t i = 0; i < count; ++i) {
      std::string_view f = fields[i];
      if (i == 0 && f.starts_with("//")) f.remove_prefix(2);
      names.emplace_back(trim_blanks(f));
    }
  } else if (count == 1) {
    need_first_line_as_data = false;  // a PTS point count: not trusted, not needed
  }
  if (!options.columns.empty()) {
    names = parse_column_spec(options.columns, where);
  }

  std::int64_t first_data_line = lines.line_number();
  pending = need_first_line_as_data ? first : std::string_view();
  if (!need_first_line_as_data) {
    // Field count and default names follow the first real data line.
    found = false;
    while (lines.next(line)) {
      pending = trim_blanks(line);
      if (!is_comment_or_blank(pending)) {
        found = true;
        break;
      }
    }
    first_data_line = lines.line_number();
    if (!found) {
      pending = {};
    } else {
      count = split_fields(pending, delimiter, fields);
    }
  }
  pending_line = first_data_line;
  if (header && names.size() != count && options.columns.empty() && !pending.empty())
    fail_at_line(where, first_data_line,
                 "expected " + std::to_string(names.size()) + " fields as in the header, found " + std::to_string(count));
  if (names.empty()) names = default_column_names(count);
  const std::size_t expected = options.columns.empty() ? names.size() : count;
  if (names.size() > expected && !pending.empty())
    fail_at_line(where, first_data_line,
                 "column spec names " + std::to_string(names.size()) + " columns, the line has " + std::to_string(count));
  names.resize(expected, "skip");
  layout.columns = assign_roles(names, options.label_field, where);
  layout.attribute_of.assign(layout.columns.size(), -1);
  for (std::size_t i = 0; i < layout.columns.size(); ++i) {
    if (layout.columns[i].role == ColumnRole::attribute) {
      layout.attribute_of[i] = static_cast<int>(layout.attribute_names.size());
      layout.attribute_names.push_back(layout.columns[i].name);
    }
    layout.has_label |= layout.columns[i].role == ColumnRole::label;
  }
  return layout;
}

DVS_INLINE void parse_csv_line(const CsvLayout& layout, std::string_view data, std::int64_t number, const std::string& where,
                               std::vector<std::string_view>& fields, PointCloud& cloud, std::vector<std::vector<float>>& attributes) {
  const std::size_t expected = layout.columns.size();
  const std::size_t n = split_fields(data, layout.delimiter, fields);
  if (n != expected)
    fail_at_line(where, number, "expected " + std::to_string(expected) + " fields, found " + std::to_string(n));
  double xyz[3] = {0, 0, 0};
  for (std::size_t i = 0; i < expected; ++i) {
    const auto& c = layout.columns[i];
    switch (c.role) {
      case ColumnRole::x:
      case ColumnRole::y:
      case ColumnRole::z: {
        double v;
        if (!parse_number(fields[i], v))
          fail_at_line(where, number, "field " + std::to_string(i + 1) + " ('" + std::string(fields[i].substr(0, 40)) +
                                          "') is not a number; expected coordinate " + c.name);
        if (!std::isfinite(v))
          fail_at_line(where, number, "non-finite coordinate " + c.name + " (NaN/Inf coordinates are rejected)");
        xyz[static_cast<int>(c.role)] = v;
        break;
      }
      case ColumnRole::label: {
        std::int32_t v;
        if (!parse_label(fields[i], v))
          fail_at_line(where, number, "field " + std::to_string(i + 1) + " ('" + std::string(fields[i].substr(0, 40)) +
                                          "') is not an integer label in int32 range");
        cloud.labels.push_back(v);
        break;
      }
      case ColumnRole::attribute: {
        float v;
        if (!parse_number(fields[i], v)) {
          // Out-of-float-range values still parse as doubles; keep them as +-Inf.
          double d;
          if (!parse_number(fields[i], d))
            fail_at_line(where, number, "field " + std::to_string(i + 1) + " ('" + std::string(fields[i].substr(0, 40)) +
                                            "') is not a number; expected attribute " + c.name);
          v = static_cast<float>(d);
        }
        attributes[static_cast<std::size_t>(layout.attribute_of[i])].push_back(v);
        break;
      }
      case ColumnRole::skip:
        break;
    }
  }
  cloud.push_back(xyz[0], xyz[1], xyz[2]);
}
#endif  // DVS_BODIES

}  // namespace detail

/// Parses delimited text held in memory; `name` labels the errors (a file name).
DVS_INLINE PointCloud parse_csv(std::string_view text, std::string_view name, const CsvOptions& options = {});
#if DVS_BODIES
DVS_INLINE PointCloud parse_csv(std::string_view text, std::string_view name, const CsvOptions& options) {
  const std::string where(name);
  detail::LineReader lines(text);
  std::string_view pending;
  std::int64_t pending_line = 0;
  const detail::CsvLayout layout = detail::csv_layout(lines, where, options, pending, pending_line);
  PointCloud cloud;
  std::vector<std::vector<float>> attributes(layout.attribute_names.size());
  std::vector<std::string_view> fields(layout.columns.size());
  if (!pending.empty()) detail::parse_csv_line(layout, pending, pending_line, where, fields, cloud, attributes);
  std::string_view line;
  while (lines.next(line)) {
    const auto data = detail::trim_blanks(line);
    if (detail::is_comment_or_blank(data)) continue;
    detail::parse_csv_line(layout, data, lines.line_number(), where, fields, cloud, attributes);
  }
  if (!layout.has_label) cloud.labels.clear();
  for (std::size_t a = 0; a < attributes.size(); ++a) cloud.attributes.push_back({layout.attribute_names[a], std::move(attributes[a])});
  cloud.check_consistent(where);
  return cloud;
}
#endif  // DVS_BODIES

/// Reads a delimited text point file.
inline PointCloud read_csv(const std::string& path, const CsvOptions& options = {}) {
  MappedFile file(path);
  const auto bytes = file.bytes();
  return parse_csv(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), path, options);
}

/// Writes a delimited text point file a chunk of points at a time (write_csv's lines), atomically:
/// the header line from the first chunk's fields, which every chunk must share; nothing is left
/// at the path unless commit() is reached.
class CsvPointWriter {
 public:
  CsvPointWriter(std::string path, CsvWriteOptions options) : path_(std::move(path)), options_(std::move(options)), out_(path_) {}
  /// Appends the chunk's points: x, y, z, the attributes, then the labels.
  DVS_INLINE void write(const PointCloud& chunk);
  /// Writes the header of a file of no point (when no chunk came), and renames the file into place.
  void commit() {
    if (!header_written_) write(PointCloud{});
    out_.write(text_);
    out_.commit();
  }

 private:
  std::string path_;
  CsvWriteOptions options_;
  AtomicFile out_;
  std::string text_;
  bool header_written_ = false;
};

#if DVS_BODIES
DVS_INLINE void CsvPointWriter::write(const PointCloud& cloud) {
  cloud.check_consistent(path_);
  const char d = options_.delimiter;
  std::string& text = text_;
  if (!header_written_) {
    text += "x";
    text += d;
    text += 'y';
    text += d;
    text += 'z';
    for (const auto& a : cloud.attributes) {
      if (a.name.find(d) != std::string::npos || a.name.find_first_of(" \t\r\n#") != std::string::npos)
        fail("write_csv", path_ + ": attribute name '" + a.name + "' contains the delimiter, a blank or '#'");
      text += d;
      text += a.name;
    }
    if (cloud.has_labels()) {
      text += d;
      text += options_.label_field;
    }
    text += '\n';
    header_written_ = true;
  }
  const std::size_t n = static_cast<std::size_t>(cloud.size());
  for (std::size_t i = 0; i < n; ++i) {
    detail::append_number(text, cloud.x[i]);
    text += d;
    detail::append_number(text, cloud.y[i]);
    text += d;
    detail::append_number(text, cloud.z[i]);
    for (const auto& a : cloud.attributes) {
      text += d;
      detail::append_number(text, a.values[i]);
    }
    if (cloud.has_labels()) {
      text += d;
      detail::append_number(text, cloud.labels[i]);
    }
    text += '\n';
    if (text.size() > (1u << 20)) {
      out_.write(text);
      text.clear();
    }
  }
}
#endif  // DVS_BODIES

/// Writes a header line and one line per point: x, y, z, the attributes, then the labels.
inline void write_csv(const std::string& path, const PointCloud& cloud, const CsvWriteOptions& options = {}) {
  CsvPointWriter writer(path, options);
  writer.write(cloud);
  writer.commit();
}

}  // namespace dvs

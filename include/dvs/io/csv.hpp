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

/// Parses delimited text held in memory; `name` labels the errors (a file name).
DVS_INLINE PointCloud parse_csv(std::string_view text, std::string_view name, const CsvOptions& options = {});
#if DVS_BODIES
DVS_INLINE PointCloud parse_csv(std::string_view text, std::string_view name, const CsvOptions& options) {
  using detail::ColumnRole;
  const std::string where(name);
  detail::LineReader lines(text);
  std::string_view line;

  // First data line: decides the delimiter, header and field count.
  std::string_view first;
  bool found = false;
  while (lines.next(line)) {
    first = detail::trim_blanks(line);
    if (!detail::is_comment_or_blank(first)) {
      found = true;
      break;
    }
  }
  if (!found) fail(where, "no data lines (only comments or blank lines)");
  char delimiter = options.delimiter;
  if (delimiter == '\t') delimiter = ' ';
  if (delimiter == '\0')
    delimiter = first.find(',') != std::string_view::npos ? ',' : first.find(';') != std::string_view::npos ? ';' : ' ';

  std::vector<std::string_view> fields(4096);
  std::size_t count = detail::split_fields(first, delimiter, fields);
  if (count > fields.size()) fail_at_line(where, lines.line_number(), "more than 4096 fields");
  bool header = false;
  for (std::size_t i = 0; i < count; ++i) {
    double v;
    if (!detail::parse_number(fields[i], v)) header = true;
  }
  std::vector<std::string> names;
  bool need_first_line_as_data = !header;
  if (header) {
    for (std::size_t i = 0; i < count; ++i) {
      std::string_view f = fields[i];
      if (i == 0 && f.starts_with("//")) f.remove_prefix(2);
      names.emplace_back(detail::trim_blanks(f));
    }
  } else if (count == 1) {
    need_first_line_as_data = false;  // a PTS point count: not trusted, not needed
  }
  if (!options.columns.empty()) {
    names = detail::parse_column_spec(options.columns, where);
  }

  std::int64_t first_data_line = lines.line_number();
  std::string_view pending = need_first_line_as_data ? first : std::string_view();
  if (!need_first_line_as_data) {
    // Field count and default names follow the first real data line.
    found = false;
    while (lines.next(line)) {
      pending = detail::trim_blanks(line);
      if (!detail::is_comment_or_blank(pending)) {
        found = true;
        break;
      }
    }
    first_data_line = lines.line_number();
    if (!found) {
      pending = {};
    } else {
      count = detail::split_fields(pending, delimiter, fields);
    }
  }
  if (header && names.size() != count && options.columns.empty() && !pending.empty())
    fail_at_line(where, first_data_line,
                 "expected " + std::to_string(names.size()) + " fields as in the header, found " + std::to_string(count));
  if (names.empty()) names = detail::default_column_names(count);
  const std::size_t expected = options.columns.empty() ? names.size() : count;
  if (names.size() > expected && !pending.empty())
    fail_at_line(where, first_data_line,
                 "column spec names " + std::to_string(names.size()) + " columns, the line has " + std::to_string(count));
  names.resize(expected, "skip");
  const auto columns = detail::assign_roles(names, options.label_field, where);

  PointCloud cloud;
  std::vector<std::vector<float>> attributes;
  std::vector<std::string> attribute_names;
  std::vector<int> attribute_of(columns.size(), -1);
  bool has_label = false;
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (columns[i].role == ColumnRole::attribute) {
      attribute_of[i] = static_cast<int>(attributes.size());
      attributes.emplace_back();
      attribute_names.push_back(columns[i].name);
    }
    has_label |= columns[i].role == ColumnRole::label;
  }
  fields.resize(expected);

  auto parse_line = [&](std::string_view data, std::int64_t number) {
    const std::size_t n = detail::split_fields(data, delimiter, fields);
    if (n != expected)
      fail_at_line(where, number, "expected " + std::to_string(expected) + " fields, found " + std::to_string(n));
    double xyz[3] = {0, 0, 0};
    for (std::size_t i = 0; i < expected; ++i) {
      const auto& c = columns[i];
      switch (c.role) {
        case ColumnRole::x:
        case ColumnRole::y:
        case ColumnRole::z: {
          double v;
          if (!detail::parse_number(fields[i], v))
            fail_at_line(where, number, "field " + std::to_string(i + 1) + " ('" + std::string(fields[i].substr(0, 40)) +
                                            "') is not a number; expected coordinate " + c.name);
          if (!std::isfinite(v))
            fail_at_line(where, number, "non-finite coordinate " + c.name + " (NaN/Inf coordinates are rejected)");
          xyz[static_cast<int>(c.role)] = v;
          break;
        }
        case ColumnRole::label: {
          std::int32_t v;
          if (!detail::parse_label(fields[i], v))
            fail_at_line(where, number, "field " + std::to_string(i + 1) + " ('" + std::string(fields[i].substr(0, 40)) +
                                            "') is not an integer label in int32 range");
          cloud.labels.push_back(v);
          break;
        }
        case ColumnRole::attribute: {
          float v;
          if (!detail::parse_number(fields[i], v)) {
            // Out-of-float-range values still parse as doubles; keep them as +-Inf.
            double d;
            if (!detail::parse_number(fields[i], d))
              fail_at_line(where, number, "field " + std::to_string(i + 1) + " ('" + std::string(fields[i].substr(0, 40)) +
                                              "') is not a number; expected attribute " + c.name);
            v = static_cast<float>(d);
          }
          attributes[static_cast<std::size_t>(attribute_of[i])].push_back(v);
          break;
        }
        case ColumnRole::skip:
          break;
      }
    }
    cloud.push_back(xyz[0], xyz[1], xyz[2]);
  };

  if (!pending.empty()) parse_line(pending, first_data_line);
  while (lines.next(line)) {
    const auto data = detail::trim_blanks(line);
    if (detail::is_comment_or_blank(data)) continue;
    parse_line(data, lines.line_number());
  }
  if (!has_label) cloud.labels.clear();
  for (std::size_t a = 0; a < attributes.size(); ++a)
    cloud.attributes.push_back({std::move(attribute_names[a]), std::move(attributes[a])});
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

/// Writes a header line and one line per point: x, y, z, the attributes, then the labels.
DVS_INLINE void write_csv(const std::string& path, const PointCloud& cloud, const CsvWriteOptions& options = {});
#if DVS_BODIES
DVS_INLINE void write_csv(const std::string& path, const PointCloud& cloud, const CsvWriteOptions& options) {
  cloud.check_consistent(path);
  const char d = options.delimiter;
  std::string text = "x";
  text += d;
  text += 'y';
  text += d;
  text += 'z';
  for (const auto& a : cloud.attributes) {
    if (a.name.find(d) != std::string::npos || a.name.find_first_of(" \t\r\n#") != std::string::npos)
      fail("write_csv", path + ": attribute name '" + a.name + "' contains the delimiter, a blank or '#'");
    text += d;
    text += a.name;
  }
  if (cloud.has_labels()) {
    text += d;
    text += options.label_field;
  }
  text += '\n';
  AtomicFile out(path);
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
      out.write(text);
      text.clear();
    }
  }
  out.write(text);
  out.commit();
}
#endif  // DVS_BODIES

}  // namespace dvs

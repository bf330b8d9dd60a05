#pragma once
/// \file
/// Semantic3D scans: `.txt` with `x y z intensity r g b` per line (blank separated, no header)
/// and the optional `.labels` file with one integer label per line, in the same order.
/// Reading maps the columns to x, y, z and attributes `intensity`, `red`, `green`, `blue` (via
/// read_csv, so comments, other delimiters and column specs work too); the label count must match
/// the point count. Writing produces the same two files.
#include <cstdint>
#include <string>
#include <string_view>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/csv.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/number_text.hpp"

namespace dvs {

/// Parses a `.labels` text held in memory (one integer per line, blank lines ignored).
DVS_INLINE std::vector<std::int32_t> parse_label_lines(std::string_view text, std::string_view name, std::size_t expected);
#if DVS_BODIES
DVS_INLINE std::vector<std::int32_t> parse_label_lines(std::string_view text, std::string_view name, std::size_t expected) {
  std::vector<std::int32_t> labels;
  labels.reserve(expected);
  detail::LineReader lines(text);
  std::string_view line;
  while (lines.next(line)) {
    const auto token = detail::trim_blanks(line);
    if (token.empty()) continue;
    std::int32_t v;
    if (!detail::parse_label(token, v))
      fail_at_line(name, lines.line_number(), "expected one integer label, found '" + std::string(token.substr(0, 40)) + "'");
    if (labels.size() == expected)
      fail_at_line(name, lines.line_number(), "more labels than the " + std::to_string(expected) + " points");
    labels.push_back(v);
  }
  if (labels.size() != expected)
    fail_at_line(name, lines.line_number(), "found " + std::to_string(labels.size()) + " labels for " +
                                                std::to_string(expected) + " points");
  return labels;
}
#endif  // DVS_BODIES

/// Reads a Semantic3D `.txt` scan, with labels from `labels_path` when it is not empty.
DVS_INLINE PointCloud read_semantic3d(const std::string& txt_path, const std::string& labels_path = {},
                                      CsvOptions options = {});
#if DVS_BODIES
DVS_INLINE PointCloud read_semantic3d(const std::string& txt_path, const std::string& labels_path,
                                      CsvOptions options) {
  if (options.columns.empty()) options.columns = "x,y,z,intensity,red,green,blue";
  PointCloud cloud = read_csv(txt_path, options);
  if (!labels_path.empty()) {
    MappedFile file(labels_path);
    const auto bytes = file.bytes();
    cloud.labels = parse_label_lines(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                                     labels_path, static_cast<std::size_t>(cloud.size()));
  }
  return cloud;
}
#endif  // DVS_BODIES

/// Writes `x y z intensity r g b` lines (missing attributes as 0) and, when `labels_path` is given
/// and the cloud has labels, the `.labels` file.
DVS_INLINE void write_semantic3d(const std::string& txt_path, const PointCloud& cloud, const std::string& labels_path = {});
#if DVS_BODIES
DVS_INLINE void write_semantic3d(const std::string& txt_path, const PointCloud& cloud, const std::string& labels_path) {
  cloud.check_consistent(txt_path);
  const Attribute* columns[4] = {cloud.find_attribute("intensity"), cloud.find_attribute("red"),
                                 cloud.find_attribute("green"), cloud.find_attribute("blue")};
  AtomicFile out(txt_path);
  std::string text;
  for (std::size_t i = 0; i < static_cast<std::size_t>(cloud.size()); ++i) {
    detail::append_number(text, cloud.x[i]);
    text += ' ';
    detail::append_number(text, cloud.y[i]);
    text += ' ';
    detail::append_number(text, cloud.z[i]);
    for (const Attribute* a : columns) {
      text += ' ';
      detail::append_number(text, a != nullptr ? a->values[i] : 0.0f);
    }
    text += '\n';
    if (text.size() > (1u << 20)) {
      out.write(text);
      text.clear();
    }
  }
  out.write(text);
  if (!labels_path.empty() && cloud.has_labels()) {
    AtomicFile labels(labels_path);
    std::string lines;
    for (auto l : cloud.labels) {
      detail::append_number(lines, l);
      lines += '\n';
    }
    labels.write(lines);
    out.commit();
    labels.commit();
  } else {
    out.commit();
  }
}
#endif  // DVS_BODIES

}  // namespace dvs

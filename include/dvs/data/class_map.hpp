#pragma once
/// \file
/// ClassMap: a dataset's raw label ids -> training class 0..Nc-1 -> name -> RGB colour.
///
/// A raw id the map does not list, or lists with class -1, is *ignored*: class_of() returns -1 and
/// such points are neither trained on nor scored. Built-in maps cover the datasets the project
/// knows (see builtin_names() and docs/data.md); others come from CSV files:
///
///     raw_id,class_index,name,r,g,b        (header optional; '#' lines and blank lines skipped)
///     1203,0,ground,150,110,70
///     1004,-1,ignore                       (colour optional; class -1 lists an ignored id)
///
/// The header may also name the columns `fine_id`/`id`/`raw` and `class`/`train_id`/`class_name`
/// (the form of oakland3d/classmap-5.csv); columns are then found by name, and a missing colour
/// gets the built-in palette. Every class index 0..Nc-1 must occur, with one name (and one colour).
///
/// map_labels() maps a cloud's labels and counts what it left out (a LabelMapReport): points whose
/// id the map lists as ignored, and, per id, points whose id the map does not know at all. The
/// latter usually mean a wrong map or label field, so the tools print them instead of dropping
/// those points silently.
///
/// Each class also has an ASPRS code, the LAS classification it is written as: an optional
/// column `asprs` (or `asprs_code`, `las_code`, `las_class`) gives it, 0..255; a class without
/// one gets a user-definable code, the lowest from 64 up that no class of the map uses
/// (complete_asprs_codes; 1, "unclassified", once 64..255 are used up). Built-in maps use the
/// ASPRS standard codes where one fits (docs/data.md lists them).
#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <map>
#include <span>
#include <sstream>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"

namespace dvs {

using Colour = std::array<std::uint8_t, 3>;

/// What mapping raw labels through a ClassMap left without a class, raw id by raw id.
struct LabelMapReport {
  index_t points = 0;                       ///< labels mapped
  std::map<std::int32_t, index_t> ignored;  ///< ids the map lists with class -1 -> their points
  std::map<std::int32_t, index_t> unknown;  ///< ids the map does not list -> their points

  index_t ignored_points() const { return sum(ignored); }
  index_t unknown_points() const { return sum(unknown); }

  /// Adds another cloud's counts (e.g. all training files together).
  void merge(const LabelMapReport& other) {
    points += other.points;
    for (const auto& [id, n] : other.ignored) ignored[id] += n;
    for (const auto& [id, n] : other.unknown) unknown[id] += n;
  }

  /// The report as lines for a log, each prefixed "`file`: " when `file` is not empty:
  ///     120 points with ignored labels (id 0: 100, id 1005: 20)
  ///     3 points with label 77, not in the class map 'oakland3d-5', ignored
  /// One line for the ignored ids (intended: the map lists them), one per unknown id, the most
  /// frequent first; after `max_ids` unknown ids one line sums the rest. No line when all mapped.
  std::vector<std::string> lines(std::string_view file, std::string_view map_name, std::size_t max_ids = 20) const;

 private:
  static std::string count(index_t n) { return std::to_string(n) + (n == 1 ? " point" : " points"); }
  static index_t sum(const std::map<std::int32_t, index_t>& counts) {
    index_t total = 0;
    for (const auto& [id, n] : counts) total += n;
    return total;
  }
};

#if DVS_BODIES
DVS_INLINE std::vector<std::string> LabelMapReport::lines(std::string_view file, std::string_view map_name, std::size_t max_ids) const {
  const std::string prefix = file.empty() ? std::string() : std::string(file) + ": ";
  const std::string map = map_name.empty() ? std::string("the class map") : "the class map '" + std::string(map_name) + "'";
  std::vector<std::string> out;
  if (!ignored.empty()) {
    std::string ids;
    std::size_t shown = 0;
    for (const auto& [id, n] : ignored) {
      if (shown++ == max_ids) {
        ids += ", ...";
        break;
      }
      ids += (ids.empty() ? "id " : ", id ") + std::to_string(id) + ": " + std::to_string(n);
    }
    out.push_back(prefix + count(ignored_points()) + " with ignored labels (" + ids + ")");
  }
  std::vector<std::pair<std::int32_t, index_t>> by_count(unknown.begin(), unknown.end());
  std::stable_sort(by_count.begin(), by_count.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  index_t rest_points = 0;
  for (std::size_t k = 0; k < by_count.size(); ++k) {
    if (k < max_ids)
      out.push_back(prefix + count(by_count[k].second) + " with label " +
                    std::to_string(by_count[k].first) + ", not in " + map + ", ignored");
    else
      rest_points += by_count[k].second;
  }
  if (by_count.size() > max_ids)
    out.push_back(prefix + count(rest_points) + " with " + std::to_string(by_count.size() - max_ids) +
                  (by_count.size() - max_ids == 1 ? " more label" : " more labels") + " not in " + map + ", ignored");
  return out;
}
#endif  // DVS_BODIES

/// Class indices of raw labels (-1 ignored) and what was left without a class.
struct MappedLabels {
  std::vector<std::int32_t> classes;
  LabelMapReport report;
};
/// ASPRS codes of `classes` classes from `given` (empty, or one per class; -1: none given):
/// given codes kept, the others the lowest unused codes from 64 up (the LAS 1.4 user-definable
/// range), in class order, 1 ("unclassified") once those run out. Also the codes of a
/// checkpoint that stores none (given empty: class c -> 64 + c). Throws on a code outside
/// -1..255 or a count that is neither 0 nor `classes`.
DVS_INLINE std::vector<std::uint8_t> complete_asprs_codes(const std::vector<int>& given, index_t classes);
#if DVS_BODIES
DVS_INLINE std::vector<std::uint8_t> complete_asprs_codes(const std::vector<int>& given, index_t classes) {
  if (!given.empty() && static_cast<index_t>(given.size()) != classes)
    fail("complete_asprs_codes", std::to_string(given.size()) + " ASPRS codes for " + std::to_string(classes) + " classes");
  std::array<bool, 256> used{};
  for (const int code : given) {
    if (code < -1 || code > 255) fail("complete_asprs_codes", "ASPRS code " + std::to_string(code) + " outside 0..255");
    if (code >= 0) used[static_cast<std::size_t>(code)] = true;
  }
  std::vector<std::uint8_t> out(static_cast<std::size_t>(classes));
  std::size_t next = 64;
  for (std::size_t c = 0; c < out.size(); ++c) {
    const int code = given.empty() ? -1 : given[c];
    if (code >= 0) {
      out[c] = static_cast<std::uint8_t>(code);
      continue;
    }
    while (next < 256 && used[next]) ++next;
    out[c] = next < 256 ? static_cast<std::uint8_t>(next++) : std::uint8_t{1};
  }
  return out;
}
#endif  // DVS_BODIES

class ClassMap {
 public:
  /// One raw id and the class it trains (-1: ignored).
  struct Entry {
    std::int32_t raw_id;
    std::int32_t class_index;
  };

  ClassMap() = default;

  /// Builds a map from class names (index = position), their colours and the raw-id entries.
  /// Throws dvs::error on duplicate raw ids, class indices out of range, or unused classes.
  /// `asprs`: empty or one per class, -1 for "a user code" (complete_asprs_codes).
  ClassMap(std::vector<std::string> names, std::vector<Colour> colours, std::vector<Entry> entries,
           const std::vector<int>& asprs = {})
      : names_(std::move(names)), colours_(std::move(colours)), entries_(std::move(entries)) {
    asprs_ = complete_asprs_codes(asprs, static_cast<index_t>(names_.size()));
    finish("ClassMap");
  }

  /// Names accepted by builtin().
  static std::vector<std::string> builtin_names() {
    return {"oakland3d-5", "semantickitti", "scannet20", "semantic3d", "paris_lille3d", "s3dis", "synthetic_street"};
  }

  /// builtin_names() as one line, "oakland3d-5, semantickitti, ...", for messages.
  static std::string builtin_list() {
    std::string known;
    for (const auto& n : builtin_names()) known += (known.empty() ? "" : ", ") + n;
    return known;
  }

  /// A built-in map by name (see builtin_names(); docs/data.md lists every id of each).
  /// An unknown name is an error that lists the built-in ones.
  static ClassMap builtin(std::string_view name) {
    ClassMap map = make_builtin(name);
    map.source_ = std::string(name);
    return map;
  }

  /// Reads a CSV class map; errors name the file and line.
  static ClassMap load(const std::string& path);

  /// What a `--class-map` option names: a built-in map (builtin_names()) or a CSV file. Neither is
  /// an error that lists the built-in names; one that looks like a path (holds '/' or '.') is
  /// reported as a missing file.
  static ClassMap resolve(const std::string& name_or_path);

  /// Parses CSV text; `source` names it in error messages ("source:line: ...").
  static ClassMap parse(std::string_view text, std::string_view source);

  /// The map as CSV text (header `raw_id,class_index,name,r,g,b,asprs`), entries by raw id;
  /// parse() reads it back.
  std::string to_csv() const;

  /// Writes to_csv() to `path`.
  void save(const std::string& path) const;

  index_t num_classes() const { return static_cast<index_t>(names_.size()); }
  /// Training class of a raw id, -1 when ignored (listed with class -1 or not listed).
  std::int32_t class_of(std::int64_t raw_id) const { return std::max(lookup(raw_id), std::int32_t{-1}); }
  /// Whether the map lists this raw id (with a class or as ignored).
  bool lists(std::int64_t raw_id) const { return lookup(raw_id) != unlisted; }
  /// Where the map came from: the built-in name, the CSV file or parse()'s source; empty for a
  /// map built in code. Messages quote it.
  const std::string& source() const { return source_; }
  const std::string& name(index_t c) const { return names_.at(static_cast<std::size_t>(c)); }
  Colour colour(index_t c) const { return colours_.at(static_cast<std::size_t>(c)); }
  /// ASPRS code (LAS classification) of class c.
  std::uint8_t asprs_code(index_t c) const { return asprs_.at(static_cast<std::size_t>(c)); }
  /// ASPRS code of every class, by class index.
  const std::vector<std::uint8_t>& asprs_codes() const { return asprs_; }
  /// Index of the class with this name, -1 when none.
  index_t find(std::string_view class_name) const {
    for (std::size_t c = 0; c < names_.size(); ++c)
      if (names_[c] == class_name) return static_cast<index_t>(c);
    return -1;
  }
  /// Every listed raw id, by increasing id (ignored ones with class -1).
  const std::vector<Entry>& entries() const { return entries_; }
  const std::vector<std::string>& names() const { return names_; }

  /// Class indices of raw labels (-1 for ignored ids).
  std::vector<std::int32_t> apply(std::span<const std::int32_t> labels) const {
    std::vector<std::int32_t> out(labels.size());
    for (std::size_t i = 0; i < labels.size(); ++i) out[i] = class_of(labels[i]);
    return out;
  }

  /// apply() and a count, per raw id, of the labels left without a class (listed as ignored or
  /// not listed at all).
  MappedLabels map_labels(std::span<const std::int32_t> labels) const;

  /// A distinct, readable colour for class c of a map without colours.
  static Colour palette(index_t c) {
    static constexpr std::array<Colour, 20> colours{{{31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},
                                                     {148, 103, 189}, {140, 86, 75},  {227, 119, 194}, {127, 127, 127},
                                                     {188, 189, 34},  {23, 190, 207}, {174, 199, 232}, {255, 187, 120},
                                                     {152, 223, 138}, {255, 152, 150}, {197, 176, 213}, {196, 156, 148},
                                                     {247, 182, 210}, {199, 199, 199}, {219, 219, 141}, {158, 218, 229}}};
    return colours[static_cast<std::size_t>(c) % colours.size()];
  }

 private:
  static ClassMap make_builtin(std::string_view name);

  static constexpr std::int32_t unlisted = -2;  // lookup() of an id the map does not list

  std::int32_t lookup(std::int64_t raw_id) const {
    if (raw_id >= lut_base_ && raw_id - lut_base_ < static_cast<std::int64_t>(lut_.size()))
      return lut_[static_cast<std::size_t>(raw_id - lut_base_)];
    if (!lut_.empty()) return unlisted;  // the table spans every listed id
    const auto it = std::lower_bound(entries_.begin(), entries_.end(), raw_id,
                                     [](const Entry& e, std::int64_t id) { return e.raw_id < id; });
    return (it != entries_.end() && it->raw_id == raw_id) ? it->class_index : unlisted;
  }

  void finish(std::string_view where);

  std::vector<std::string> names_;
  std::vector<Colour> colours_;
  std::vector<Entry> entries_;
  std::vector<std::uint8_t> asprs_;
  std::vector<std::int32_t> lut_;
  std::int64_t lut_base_ = 0;
  std::string source_;
};

#if DVS_BODIES
DVS_INLINE ClassMap ClassMap::load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail("ClassMap::load", "cannot open '" + path + "'");
  std::ostringstream text;
  text << in.rdbuf();
  return parse(text.str(), path);
}

DVS_INLINE ClassMap ClassMap::resolve(const std::string& name_or_path) {
  for (const auto& n : builtin_names())
    if (n == name_or_path) return builtin(n);
  std::error_code ec;
  if (std::filesystem::exists(name_or_path, ec)) return load(name_or_path);
  if (name_or_path.find_first_of("/\\.") != std::string::npos)
    fail("ClassMap", "class map file '" + name_or_path + "' does not exist (built-in maps: " + builtin_list() + ")");
  fail("ClassMap", "'" + name_or_path + "' is neither a built-in class map (" + builtin_list() + ") nor a file");
}

DVS_INLINE std::string ClassMap::to_csv() const {
  std::string out = "raw_id,class_index,name,r,g,b,asprs\n";
  for (const auto& e : entries_) {
    out += std::to_string(e.raw_id) + "," + std::to_string(e.class_index) + ",";
    if (e.class_index < 0) {
      out += "ignore\n";
      continue;
    }
    const auto c = static_cast<std::size_t>(e.class_index);
    out += names_[c] + "," + std::to_string(colours_[c][0]) + "," + std::to_string(colours_[c][1]) + "," +
           std::to_string(colours_[c][2]) + "," + std::to_string(asprs_[c]) + "\n";
  }
  return out;
}

DVS_INLINE void ClassMap::save(const std::string& path) const {
  std::ofstream out(path, std::ios::binary);
  if (!out) fail("ClassMap::save", "cannot write '" + path + "'");
  out << to_csv();
  if (!out) fail("ClassMap::save", "writing '" + path + "' failed");
}

DVS_INLINE MappedLabels ClassMap::map_labels(std::span<const std::int32_t> labels) const {
  MappedLabels out;
  out.classes.resize(labels.size());
  out.report.points = static_cast<index_t>(labels.size());
  // Runs of one id are common (files are often written class by class): count a run at once.
  std::int32_t run_id = 0, run_value = 0;
  index_t run_length = 0;
  const auto end_run = [&] {
    if (run_length == 0 || run_value >= 0) return;
    (run_value == unlisted ? out.report.unknown : out.report.ignored)[run_id] += run_length;
  };
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (run_length == 0 || labels[i] != run_id) {
      end_run();
      run_id = labels[i];
      run_value = lookup(run_id);
      run_length = 0;
    }
    ++run_length;
    out.classes[i] = std::max(run_value, std::int32_t{-1});
  }
  end_run();
  return out;
}

DVS_INLINE void ClassMap::finish(std::string_view where) {
  const auto nc = static_cast<std::int32_t>(names_.size());
  if (colours_.size() != names_.size())
    fail(where, std::to_string(names_.size()) + " class names but " + std::to_string(colours_.size()) + " colours");
  std::sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) { return a.raw_id < b.raw_id; });
  std::vector<bool> used(names_.size(), false);
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    if (i > 0 && entries_[i].raw_id == entries_[i - 1].raw_id)
      fail(where, "raw id " + std::to_string(entries_[i].raw_id) + " is listed twice");
    if (entries_[i].class_index < -1 || entries_[i].class_index >= nc)
      fail(where, "raw id " + std::to_string(entries_[i].raw_id) + " maps to class " +
                      std::to_string(entries_[i].class_index) + ", outside -1.." + std::to_string(nc - 1));
    if (entries_[i].class_index >= 0) used[static_cast<std::size_t>(entries_[i].class_index)] = true;
  }
  for (std::size_t c = 0; c < used.size(); ++c)
    if (!used[c]) fail(where, "class " + std::to_string(c) + " ('" + names_[c] + "') has no raw id");
  // A dense table makes apply() one load per point; ids spread wider fall back to binary search.
  lut_.clear();
  lut_base_ = 0;
  if (!entries_.empty()) {
    const std::int64_t span = static_cast<std::int64_t>(entries_.back().raw_id) - entries_.front().raw_id + 1;
    if (span <= (std::int64_t{1} << 20)) {
      lut_base_ = entries_.front().raw_id;
      lut_.assign(static_cast<std::size_t>(span), unlisted);
      for (const auto& e : entries_) lut_[static_cast<std::size_t>(e.raw_id - lut_base_)] = e.class_index;
    }
  }
}
#endif  // DVS_BODIES

/// map.map_labels(labels), handing each line of its report (prefixed "`file`: ") to `on_line`:
/// the one call for a tool that maps a file's labels and logs what stayed without a class.
template <class OnLine>
std::vector<std::int32_t> map_labels_reporting(const ClassMap& map, std::span<const std::int32_t> labels,
                                               std::string_view file, OnLine&& on_line) {
  MappedLabels mapped = map.map_labels(labels);
  for (const auto& line : mapped.report.lines(file, map.source())) on_line(line);
  return std::move(mapped.classes);
}

namespace detail {

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

DVS_INLINE std::vector<std::string_view> split_csv(std::string_view line);
#if DVS_BODIES
DVS_INLINE std::vector<std::string_view> split_csv(std::string_view line) {
  std::vector<std::string_view> fields;
  while (true) {
    const auto comma = line.find(',');
    fields.push_back(trim(line.substr(0, comma)));
    if (comma == std::string_view::npos) return fields;
    line.remove_prefix(comma + 1);
  }
}
#endif  // DVS_BODIES

inline bool parse_int(std::string_view s, std::int64_t& value) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  return ec == std::errc() && end == s.data() + s.size() && !s.empty();
}

inline std::string lower(std::string_view s) {
  std::string out(s);
  for (auto& ch : out) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return out;
}

}  // namespace detail

#if DVS_BODIES
DVS_INLINE ClassMap ClassMap::parse(std::string_view text, std::string_view source) {
  // Column positions; the defaults are the header-less order raw,class,name,r,g,b.
  int col_raw = 0, col_class = 1, col_name = 2, col_r = 3, col_g = 4, col_b = 5, col_asprs = 6;
  bool header_seen = false, data_seen = false;
  std::vector<std::string> names;
  std::vector<Colour> colours;
  std::vector<bool> has_colour;
  std::vector<int> asprs;  // per class, -1 until a line gives one
  std::vector<std::int64_t> first_line;  // per class: line that named it
  std::vector<Entry> entries;
  std::unordered_map<std::int64_t, std::int64_t> line_of_raw;
  std::int64_t line_number = 0;
  while (!text.empty()) {
    ++line_number;
    const auto eol = text.find('\n');
    std::string_view line = text.substr(0, eol);
    text = eol == std::string_view::npos ? std::string_view{} : text.substr(eol + 1);
    line = detail::trim(line);
    if (line.empty() || line.front() == '#') continue;
    const auto fields = detail::split_csv(line);
    std::int64_t probe = 0;
    if (!header_seen && !data_seen && !detail::parse_int(fields[0], probe)) {
      header_seen = true;
      col_raw = col_class = col_name = col_r = col_g = col_b = col_asprs = -1;
      for (std::size_t i = 0; i < fields.size(); ++i) {
        const std::string f = detail::lower(fields[i]);
        const int c = static_cast<int>(i);
        if (f == "raw_id" || f == "fine_id" || f == "id" || f == "raw" || f == "label") col_raw = c;
        else if (f == "class_index" || f == "class" || f == "train_id" || f == "index") col_class = c;
        else if (f == "name" || f == "class_name") col_name = c;
        else if (f == "r" || f == "red") col_r = c;
        else if (f == "g" || f == "green") col_g = c;
        else if (f == "b" || f == "blue") col_b = c;
        else if (f == "asprs" || f == "asprs_code" || f == "las_code" || f == "las_class") col_asprs = c;
      }
      if (col_raw < 0 || col_class < 0 || col_name < 0)
        fail_at_line(source, line_number,
                     "header must name a raw id column (raw_id or fine_id), a class column (class_index) "
                     "and a name column (name or class_name)");
      if ((col_r < 0) != (col_g < 0) || (col_r < 0) != (col_b < 0))
        fail_at_line(source, line_number, "header names some but not all of the colour columns r, g, b");
      continue;
    }
    data_seen = true;
    const auto field = [&](int col) -> std::string_view {
      return col >= 0 && col < static_cast<int>(fields.size()) ? fields[static_cast<std::size_t>(col)] : std::string_view{};
    };
    const int needed = std::max({col_raw, col_class, col_name});
    if (static_cast<int>(fields.size()) <= needed)
      fail_at_line(source, line_number, "expected at least " + std::to_string(needed + 1) + " comma-separated fields, got " +
                                            std::to_string(fields.size()));
    std::int64_t raw = 0, cls = 0;
    if (!detail::parse_int(field(col_raw), raw) || raw < INT32_MIN || raw > INT32_MAX)
      fail_at_line(source, line_number, "expected an integer raw id, got '" + std::string(field(col_raw)) + "'");
    if (!detail::parse_int(field(col_class), cls) || cls < -1 || cls > 65535)
      fail_at_line(source, line_number,
                   "expected a class index in -1..65535, got '" + std::string(field(col_class)) + "'");
    const std::string_view name = field(col_name);
    if (const auto [it, fresh] = line_of_raw.emplace(raw, line_number); !fresh)
      fail_at_line(source, line_number,
                   "raw id " + std::to_string(raw) + " already listed on line " + std::to_string(it->second));
    entries.push_back({static_cast<std::int32_t>(raw), static_cast<std::int32_t>(cls)});
    if (cls < 0) continue;  // an ignored id: its name and colour carry no meaning
    if (name.empty()) fail_at_line(source, line_number, "class " + std::to_string(cls) + " needs a name");
    const auto c = static_cast<std::size_t>(cls);
    if (c >= names.size()) {
      names.resize(c + 1);
      colours.resize(c + 1);
      has_colour.resize(c + 1, false);
      asprs.resize(c + 1, -1);
      first_line.resize(c + 1, 0);
    }
    if (names[c].empty()) {
      names[c] = std::string(name);
      first_line[c] = line_number;
    } else if (names[c] != name) {
      fail_at_line(source, line_number, "class " + std::to_string(cls) + " is named '" + std::string(name) +
                                            "' here but '" + names[c] + "' on line " + std::to_string(first_line[c]));
    }
    const bool colour_given = col_r >= 0 && !field(col_r).empty();
    if (colour_given) {
      Colour rgb{};
      const int cols[3] = {col_r, col_g, col_b};
      for (int k = 0; k < 3; ++k) {
        std::int64_t v = 0;
        if (!detail::parse_int(field(cols[k]), v) || v < 0 || v > 255)
          fail_at_line(source, line_number, "expected a colour component in 0..255, got '" + std::string(field(cols[k])) + "'");
        rgb[static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(v);
      }
      if (has_colour[c] && colours[c] != rgb)
        fail_at_line(source, line_number, "class " + std::to_string(cls) + " has another colour on an earlier line");
      colours[c] = rgb;
      has_colour[c] = true;
    }
    if (const std::string_view code_text = field(col_asprs); !code_text.empty()) {
      std::int64_t code = 0;
      if (!detail::parse_int(code_text, code) || code < 0 || code > 255)
        fail_at_line(source, line_number, "expected an ASPRS code in 0..255, got '" + std::string(code_text) + "'");
      if (asprs[c] >= 0 && asprs[c] != code)
        fail_at_line(source, line_number, "class " + std::to_string(cls) + " has ASPRS code " + std::to_string(asprs[c]) +
                                              " on an earlier line");
      asprs[c] = static_cast<int>(code);
    }
  }
  if (names.empty()) fail(source, "lists no raw id with a class (expected lines raw_id,class_index,name[,r,g,b])");
  for (std::size_t c = 0; c < names.size(); ++c) {
    if (names[c].empty())  // name the line of the highest class, the one that implies the gap
      fail_at_line(source, first_line.back(), "class " + std::to_string(c) + " never occurs, but this line uses class " +
                                                  std::to_string(names.size() - 1) +
                                                  " (class indices must run 0..Nc-1 without gaps)");
    if (!has_colour[c]) colours[c] = palette(static_cast<index_t>(c));
  }
  ClassMap map(std::move(names), std::move(colours), std::move(entries), asprs);
  map.source_ = std::string(source);
  return map;
}
#endif  // DVS_BODIES

namespace detail {

struct BuiltinClass {
  const char* name;
  Colour colour;
  int asprs = -1;  ///< ASPRS code; -1: a user code from 64 up
};

DVS_INLINE ClassMap make_class_map(std::initializer_list<BuiltinClass> classes,
                                   std::initializer_list<ClassMap::Entry> entries);
#if DVS_BODIES
DVS_INLINE ClassMap make_class_map(std::initializer_list<BuiltinClass> classes,
                                   std::initializer_list<ClassMap::Entry> entries) {
  std::vector<std::string> names;
  std::vector<Colour> colours;
  std::vector<int> asprs;
  for (const auto& c : classes) {
    names.emplace_back(c.name);
    colours.push_back(c.colour);
    asprs.push_back(c.asprs);
  }
  return ClassMap(std::move(names), std::move(colours), std::vector<ClassMap::Entry>(entries), asprs);
}
#endif  // DVS_BODIES

// Paris-Lille-3D's coarse classes and the synthetic street share these names, order and colours
// (the colours of synth/street_class.hpp);
// raw 0 is "unclassified" in both and listed as ignored.
inline ClassMap street_map() {
  return make_class_map({{"ground", {170, 170, 170}, 2}, {"building", {230, 120, 60}, 6}, {"pole", {250, 230, 30}, 15},
                         {"bollard", {240, 60, 200}}, {"trash_can", {120, 60, 20}}, {"barrier", {60, 220, 230}},
                         {"pedestrian", {230, 20, 20}}, {"car", {30, 60, 230}}, {"vegetation", {40, 170, 40}, 5}},
                        {{0, -1}, {1, 0}, {2, 1}, {3, 2}, {4, 3}, {5, 4}, {6, 5}, {7, 6}, {8, 7}, {9, 8}});
}

}  // namespace detail

#if DVS_BODIES
DVS_INLINE ClassMap ClassMap::make_builtin(std::string_view name) {
  if (name == "oakland3d-5") {
    // The 5-class protocol of Munoz et al. 2009, id for id as in oakland3d/classmap-5.csv.
    return detail::make_class_map(
        {{"ground", {150, 110, 70}, 2}, {"facade", {200, 60, 50}, 6}, {"vegetation", {40, 170, 40}, 5},
         {"pole", {250, 210, 0}, 15}, {"wire", {0, 120, 255}, 14}},
        {{1000, -1}, {1001, -1}, {1002, -1}, {1003, -1}, {1004, 2},  {1005, -1}, {1100, 4},  {1101, 4},
         {1102, 4},  {1103, 3},  {1104, -1}, {1105, -1}, {1106, -1}, {1107, -1}, {1108, -1}, {1109, -1},
         {1110, 3},  {1111, -1}, {1112, -1}, {1113, -1}, {1114, -1}, {1115, -1}, {1116, -1}, {1117, -1},
         {1118, -1}, {1119, -1}, {1200, 0},  {1201, -1}, {1202, 0},  {1203, 0},  {1204, -1}, {1205, -1},
         {1206, 0},  {1207, -1}, {1300, 2},  {1301, 0},  {1302, 3},  {1303, 3},  {1304, -1}, {1305, -1},
         {1306, 2},  {1400, 1},  {1401, 1},  {1402, -1}, {1403, -1}, {1404, -1}, {1405, -1}, {1406, -1},
         {1407, -1}, {1408, -1}, {1409, -1}, {1410, -1}, {1411, -1}, {1412, 1},  {1413, -1}, {1500, -1},
         {1501, -1}, {1600, -1}, {1601, -1}, {9999, -1}});
  }
  if (name == "semantickitti") {
    // learning_map of semantic-kitti.yaml: training ids 1..19 become classes 0..18, training id 0
    // (unlabeled, outlier, other-structure, other-object) is ignored. Raw = label & 0xFFFF.
    return detail::make_class_map(
        {{"car", {100, 150, 245}},          {"bicycle", {100, 230, 245}},   {"motorcycle", {30, 60, 150}},
         {"truck", {80, 30, 180}},          {"other-vehicle", {0, 0, 255}}, {"person", {255, 30, 30}},
         {"bicyclist", {255, 40, 200}},     {"motorcyclist", {150, 30, 90}}, {"road", {255, 0, 255}, 11},
         {"parking", {255, 150, 255}},      {"sidewalk", {75, 0, 75}},      {"other-ground", {175, 0, 75}},
         {"building", {255, 200, 0}, 6},    {"fence", {255, 120, 50}},      {"vegetation", {0, 175, 0}, 5},
         {"trunk", {135, 60, 0}},           {"terrain", {150, 240, 80}, 2}, {"pole", {255, 240, 150}, 15},
         {"traffic-sign", {255, 0, 0}}},
        {{0, -1},   {1, -1},   {10, 0},   {11, 1},   {13, 4},   {15, 2},   {16, 4},   {18, 3},   {20, 4},
         {30, 5},   {31, 6},   {32, 7},   {40, 8},   {44, 9},   {48, 10},  {49, 11},  {50, 12},  {51, 13},
         {52, -1},  {60, 8},   {70, 14},  {71, 15},  {72, 16},  {80, 17},  {81, 18},  {99, -1},  {252, 0},
         {253, 6},  {254, 5},  {255, 7},  {256, 4},  {257, 4},  {258, 3},  {259, 4}});
  }
  if (name == "scannet20") {
    // The 20 benchmark classes from NYU40 ids; every other id 0..40 (0 = unannotated) is ignored.
    auto map = detail::make_class_map(
        {{"wall", {174, 199, 232}},   {"floor", {152, 223, 138}},   {"cabinet", {31, 119, 180}},
         {"bed", {255, 187, 120}},    {"chair", {188, 189, 34}},    {"sofa", {140, 86, 75}},
         {"table", {255, 152, 150}},  {"door", {214, 39, 40}},      {"window", {197, 176, 213}},
         {"bookshelf", {148, 103, 189}}, {"picture", {196, 156, 148}}, {"counter", {23, 190, 207}},
         {"desk", {247, 182, 210}},   {"curtain", {219, 219, 141}}, {"refrigerator", {255, 127, 14}},
         {"shower curtain", {158, 218, 229}}, {"toilet", {44, 160, 44}}, {"sink", {112, 128, 144}},
         {"bathtub", {227, 119, 194}}, {"otherfurniture", {82, 84, 163}}},
        {{1, 0},   {2, 1},   {3, 2},   {4, 3},   {5, 4},   {6, 5},   {7, 6},   {8, 7},   {9, 8},  {10, 9},
         {11, 10}, {12, 11}, {14, 12}, {16, 13}, {24, 14}, {28, 15}, {33, 16}, {34, 17}, {36, 18}, {39, 19},
         {0, -1},  {13, -1}, {15, -1}, {17, -1}, {18, -1}, {19, -1}, {20, -1}, {21, -1}, {22, -1}, {23, -1},
         {25, -1}, {26, -1}, {27, -1}, {29, -1}, {30, -1}, {31, -1}, {32, -1}, {35, -1}, {37, -1}, {38, -1},
         {40, -1}});
    return map;
  }
  if (name == "semantic3d") {
    // Semantic3D's .labels: 0 unlabelled (ignored), 1..8 the benchmark classes.
    return detail::make_class_map(
        {{"man-made terrain", {160, 160, 160}, 11}, {"natural terrain", {150, 110, 70}, 2},
         {"high vegetation", {0, 120, 0}, 5},       {"low vegetation", {120, 220, 60}, 3},
         {"buildings", {200, 60, 50}, 6},           {"hard scape", {250, 210, 0}},
         {"scanning artefacts", {255, 0, 255}},  {"cars", {0, 200, 230}}},
        {{0, -1}, {1, 0}, {2, 1}, {3, 2}, {4, 3}, {5, 4}, {6, 5}, {7, 6}, {8, 7}});
  }
  if (name == "paris_lille3d") {
    // The coarse `class` field of the Paris-Lille-3D files (0 unclassified, 1..9), as in the paper.
    return detail::street_map();
  }
  if (name == "s3dis") {
    // S3DIS has no numeric ids of its own; raw ids are the usual 0..12 order of its 13 classes.
    return detail::make_class_map(
        {{"ceiling", {120, 170, 255}}, {"floor", {150, 110, 70}},  {"wall", {200, 200, 200}},
         {"beam", {255, 200, 0}},      {"column", {255, 120, 50}}, {"window", {100, 230, 245}},
         {"door", {200, 60, 50}},      {"table", {170, 120, 200}}, {"chair", {255, 30, 30}},
         {"sofa", {0, 160, 100}},      {"bookcase", {10, 200, 100}}, {"board", {0, 80, 200}},
         {"clutter", {90, 90, 90}}},
        {{0, 0}, {1, 1}, {2, 2}, {3, 3}, {4, 4}, {5, 5}, {6, 6}, {7, 7}, {8, 8}, {9, 9}, {10, 10}, {11, 11}, {12, 12}});
  }
  if (name == "synthetic_street") {
    // The procedural street generator's ids: 0 unlabelled (ignored), 1..9 the street classes.
    return detail::street_map();
  }
  fail("ClassMap::builtin", "no built-in class map '" + std::string(name) + "' (built-in maps: " + builtin_list() + ")");
}
#endif  // DVS_BODIES

/// ASPRS codes of a model's classes, first found of: the codes its checkpoint stores (`stored`),
/// those of the class map the user names (`map`, may be null), those of the built-in map whose
/// class names are the model's (older checkpoints store names only), and 64 + class index.
DVS_INLINE std::vector<std::uint8_t> model_asprs_codes(const std::vector<int>& stored, const std::vector<std::string>& names,
                                                       index_t classes, const ClassMap* map);
#if DVS_BODIES
DVS_INLINE std::vector<std::uint8_t> model_asprs_codes(const std::vector<int>& stored, const std::vector<std::string>& names,
                                                       index_t classes, const ClassMap* map) {
  if (!stored.empty()) return complete_asprs_codes(stored, classes);
  if (map != nullptr && map->num_classes() == classes) return map->asprs_codes();
  for (const auto& builtin : ClassMap::builtin_names()) {
    ClassMap candidate = ClassMap::builtin(builtin);
    if (!names.empty() && candidate.names() == names) return candidate.asprs_codes();
  }
  return complete_asprs_codes({}, classes);
}
#endif  // DVS_BODIES

}  // namespace dvs

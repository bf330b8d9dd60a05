#pragma once
/// \file
/// CsvPointReader: a delimited text point file (CSV, TXT, XYZ, PTS, Oakland's .xyz_label_conf)
/// read in chunks of points, through parse_csv's own layout and line parser: the same values and
/// the same errors (file, line, what was expected). The file is mapped, and the pages behind the
/// reader are given back, so about one chunk's text is resident whatever the file's size. The
/// point count is known only at the end (text has no header that says it).
#include <algorithm>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/csv.hpp"
#include "dvs/io/mapped_file.hpp"

namespace dvs {

class CsvPointReader {
 public:
  /// A reader of the text file at `path`; throws dvs::error naming the file and line for a
  /// damaged header or first data line (as read_csv).
  static CsvPointReader open(const std::string& path, const CsvOptions& options = {}) {
    auto file = std::make_shared<MappedFile>(path);
    const auto bytes = file->bytes();
    return CsvPointReader(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), path, options,
                          std::move(file));
  }

  /// Points read so far.
  index_t position() const { return read_; }
  /// Bytes of the file passed so far, and in all.
  std::size_t bytes_read() const { return lines_.offset(); }
  std::size_t bytes() const { return text_.size(); }
  bool done() const { return pending_.empty() && lines_.offset() >= text_.size(); }

  /// Replaces `chunk`'s points with the next `count` points (fewer at the end); returns how many
  /// (0 once every line was read). Every chunk has the same attributes, in the same order, and
  /// labels when the file has a label column.
  DVS_INLINE index_t read(PointCloud& chunk, index_t count);

 private:
  CsvPointReader(std::string_view text, std::string name, const CsvOptions& options, std::shared_ptr<MappedFile> file)
      : text_(text), name_(std::move(name)), lines_(text), file_(std::move(file)) {
    layout_ = detail::csv_layout(lines_, name_, options, pending_, pending_line_);
    fields_.resize(layout_.columns.size());
  }

  std::string_view text_;
  std::string name_;
  detail::LineReader lines_;
  detail::CsvLayout layout_;
  std::string_view pending_;  ///< the first data line, until it is parsed
  std::int64_t pending_line_ = 0;
  std::vector<std::string_view> fields_;
  index_t read_ = 0;
  std::size_t released_ = 0;
  std::shared_ptr<MappedFile> file_;
};

#if DVS_BODIES
DVS_INLINE index_t CsvPointReader::read(PointCloud& chunk, index_t count) {
  chunk = PointCloud{};
  std::vector<std::vector<float>> attributes(layout_.attribute_names.size());
  index_t n = 0;
  if (count > 0 && !pending_.empty()) {
    detail::parse_csv_line(layout_, pending_, pending_line_, name_, fields_, chunk, attributes);
    pending_ = {};
    ++n;
  }
  std::string_view line;
  while (n < count && lines_.next(line)) {
    const auto data = detail::trim_blanks(line);
    if (detail::is_comment_or_blank(data)) continue;
    detail::parse_csv_line(layout_, data, lines_.line_number(), name_, fields_, chunk, attributes);
    ++n;
  }
  if (!layout_.has_label) chunk.labels.clear();
  for (std::size_t a = 0; a < attributes.size(); ++a) chunk.attributes.push_back({layout_.attribute_names[a], std::move(attributes[a])});
  read_ += n;
  if (file_ != nullptr && lines_.offset() > released_ + (std::size_t{1} << 24)) {
    file_->release(0, lines_.offset());
    released_ = lines_.offset();
  }
  return n;
}
#endif  // DVS_BODIES

}  // namespace dvs

#pragma once
/// \file
/// PlyPointReader: the points of a binary PLY image in chunks, for files larger than memory,
/// decoded by parse_ply's own code (the same values, fields and errors; ply.hpp says what is read).
///
/// It reads binary PLY (either byte order) whose point element, and every element before it,
/// has fixed-size records (no list property): what dvs, CloudCompare, PDAL and Open3D write for
/// point clouds. `PlyPointReader::supports` says whether a file is such; others are read whole
/// (read_ply). The header, and that every element's records fit in the file, are checked when the
/// reader is made (parse_ply's errors); a bad value is an error naming its byte when its chunk is
/// read. Over a file (`open`), the mapping's pages behind the reader are given back after each
/// chunk, so a pass over a file of any size keeps about one chunk resident.
#include <algorithm>
#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/ply.hpp"

namespace dvs {

class PlyPointReader {
 public:
  /// A reader of the PLY image `data` (which must outlive it); `name` labels the errors. Throws
  /// dvs::error for a damaged header, and for a file supports() refuses.
  PlyPointReader(std::span<const std::byte> data, std::string name, const PlyReadOptions& options = {});

  /// A reader of the file at `path` that keeps only the pages of about one chunk resident.
  static PlyPointReader open(const std::string& path, const PlyReadOptions& options = {}) {
    auto file = std::make_shared<MappedFile>(path);
    PlyPointReader reader(file->bytes(), path, options);
    reader.file_ = std::move(file);
    return reader;
  }

  /// Whether the PLY image can be read in chunks: binary, with no list property in the point
  /// element or any element before it (a damaged header: false, read_ply then says why).
  static bool supports(std::span<const std::byte> data);

  index_t size() const { return static_cast<index_t>(layout_.points().count); }
  index_t position() const { return static_cast<index_t>(next_); }

  /// Replaces `chunk`'s points with the next `count` records (fewer at the end); returns how many
  /// (0 once every record was read). Every chunk has the same attributes, in the same order.
  index_t read(PointCloud& chunk, index_t count);

 private:
  std::span<const std::byte> data_;
  std::string name_;
  detail::PlyPointLayout layout_;
  std::size_t points_at_ = 0;  ///< file byte of the first point record
  std::size_t next_ = 0;
  std::shared_ptr<MappedFile> file_;
};

#if DVS_BODIES
DVS_INLINE bool PlyPointReader::supports(std::span<const std::byte> data) {
  try {
    const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
    const detail::PlyPointLayout layout = detail::ply_point_layout(text, "", {});
    if (layout.header.encoding == PlyEncoding::ascii) return false;
    for (int e = 0; e <= layout.point_element; ++e)
      if (layout.header.elements[static_cast<std::size_t>(e)].has_list()) return false;
    return true;
  } catch (const error&) {
    return false;
  }
}

DVS_INLINE PlyPointReader::PlyPointReader(std::span<const std::byte> data, std::string name, const PlyReadOptions& options)
    : data_(data), name_(std::move(name)) {
  const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
  layout_ = detail::ply_point_layout(text, name_, options);
  if (layout_.header.encoding == PlyEncoding::ascii)
    fail(name_, "an ascii PLY file is read whole (read_ply), not in chunks");
  // Where the points start, and that each element before them fits, as parse_ply checks.
  std::size_t pos = layout_.header.data_offset;
  for (int e = 0; e <= layout_.point_element; ++e) {
    const auto& element = layout_.header.elements[static_cast<std::size_t>(e)];
    if (element.has_list())
      fail(name_, "element '" + element.name + "' has a list property: this PLY file is read whole (read_ply), not in chunks");
    const std::size_t record = element.min_record_size();
    if (record == 0) continue;
    detail::check_ply_element_fits(element, pos, data.size(), name_);
    if (e == layout_.point_element) points_at_ = pos;
    pos += static_cast<std::size_t>(element.count) * record;
  }
}

DVS_INLINE index_t PlyPointReader::read(PointCloud& chunk, index_t count) {
  const std::size_t first = next_;
  const auto n = static_cast<std::size_t>(std::clamp<index_t>(count, 0, size() - position()));
  detail::PlySink sink = detail::allocate_ply_points(layout_, n, chunk);
  const std::size_t record = layout_.points().min_record_size();
  detail::decode_ply_records(layout_, data_.data() + points_at_, points_at_, first, first + n, first, sink, name_);
  next_ = first + n;
  if (file_ != nullptr) file_->release(points_at_ + first * record, points_at_ + next_ * record);
  return static_cast<index_t>(n);
}
#endif  // DVS_BODIES

}  // namespace dvs

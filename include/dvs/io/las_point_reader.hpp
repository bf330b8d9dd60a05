#pragma once
/// \file
/// LasPointReader: the points of a LAS image in chunks, for files larger than memory; parse_las
/// and read_las (the whole file at once) decode through it, so both give the same values, fields
/// and errors (las.hpp's file comment says what is read).
///
/// The header and the Extra Bytes record are decoded and checked when the reader is made (the
/// errors read_las gives for a damaged file); then read() decodes the next records into a
/// PointCloud chunk. Over a file (LasPointReader::open), the mapping's pages behind the reader
/// are given back to the kernel after each chunk, so a pass over a file of any size keeps about
/// one chunk resident.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/byte_order.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/las_vlr.hpp"
#include "dvs/io/mapped_file.hpp"

namespace dvs {

class LasPointReader {
 public:
  /// A reader of the LAS image `data` (which must outlive it); `name` labels the errors.
  /// `label_field` names an extra-bytes dimension to take the labels from instead of the
  /// classification ("class" also finds dvs's `dvs_class`); empty, or a name the file lacks: the
  /// classification.
  LasPointReader(std::span<const std::byte> data, std::string name, std::string_view label_field = {});

  /// A reader of the file at `path` (a `.laz` file gets the decompress-first error), which keeps
  /// only the pages of about one chunk resident.
  static LasPointReader open(const std::string& path, std::string_view label_field = {}) {
    auto file = std::make_shared<MappedFile>(path);
    LasPointReader reader(file->bytes(), path, label_field);
    reader.file_ = std::move(file);
    return reader;
  }

  const LasHeader& header() const { return header_; }
  index_t size() const { return static_cast<index_t>(header_.point_count); }
  /// Records decoded so far.
  index_t position() const { return static_cast<index_t>(next_); }

  /// Replaces `chunk`'s points with the next `count` records (fewer at the end); returns how many
  /// (0 once every record was read). Every chunk has the same attributes, in the same order.
  index_t read(PointCloud& chunk, index_t count);

 private:
  std::span<const std::byte> data_;
  std::string name_;
  LasHeader header_;
  std::vector<LasExtraDim> dims_;
  std::ptrdiff_t label_dim_ = -1;  ///< index in dims_ of the dimension holding the labels
  std::size_t next_ = 0;
  std::shared_ptr<MappedFile> file_;  ///< set by open(): the mapping, given back behind the reader
};

#if DVS_BODIES
DVS_INLINE LasPointReader::LasPointReader(std::span<const std::byte> data, std::string name, std::string_view label_field)
    : data_(data), name_(std::move(name)), header_(parse_las_header(data, name_)) {
  dims_ = las_extra_dims(data, header_, name_, false);
  for (std::size_t k = 0; k < dims_.size(); ++k) {
    const LasExtraDim& d = dims_[k];
    if (d.scalar() && !label_field.empty() && (d.name == label_field || (label_field == "class" && d.name == "dvs_class"))) {
      if (label_dim_ < 0 || d.name == label_field) label_dim_ = static_cast<std::ptrdiff_t>(k);
    }
  }
}

DVS_INLINE index_t LasPointReader::read(PointCloud& chunk, index_t count) {
  const LasHeader& h = header_;
  const std::size_t first = next_;
  const auto n = static_cast<std::size_t>(std::clamp<index_t>(count, 0, size() - position()));
  const bool extended = h.point_format >= 6;
  const int rgb = detail::las_rgb_offset(h.point_format);
  const bool nir = h.point_format == 8 || h.point_format == 10;

  chunk = PointCloud{};
  chunk.x.resize(n);
  chunk.y.resize(n);
  chunk.z.resize(n);
  chunk.labels.resize(n);
  std::vector<float> intensity(n), return_number(n), number_of_returns(n);
  std::vector<float> red(rgb >= 0 ? n : 0), green(rgb >= 0 ? n : 0), blue(rgb >= 0 ? n : 0), infrared(nir ? n : 0);
  const std::size_t stride = h.record_length;
  const std::byte* records = data_.data() + h.point_offset + first * stride;
  const std::byte* p = records;
  const std::size_t class_at = extended ? 16 : 15;
  const int class_mask = extended ? 0xFF : 0x1F;
  const int return_mask = extended ? 0x0F : 0x07;
  const int returns_shift = extended ? 4 : 3;
  for (std::size_t i = 0; i < n; ++i, p += stride) {
    chunk.x[i] = static_cast<double>(load_le<std::int32_t>(p)) * h.scale[0] + h.offset[0];
    chunk.y[i] = static_cast<double>(load_le<std::int32_t>(p + 4)) * h.scale[1] + h.offset[1];
    chunk.z[i] = static_cast<double>(load_le<std::int32_t>(p + 8)) * h.scale[2] + h.offset[2];
    intensity[i] = load_le<std::uint16_t>(p + 12);
    const int returns = static_cast<int>(p[14]);
    return_number[i] = static_cast<float>(returns & return_mask);
    number_of_returns[i] = static_cast<float>((returns >> returns_shift) & return_mask);
    chunk.labels[i] = static_cast<int>(p[class_at]) & class_mask;
    if (rgb >= 0) {
      red[i] = load_le<std::uint16_t>(p + rgb);
      green[i] = load_le<std::uint16_t>(p + rgb + 2);
      blue[i] = load_le<std::uint16_t>(p + rgb + 4);
    }
    if (nir) infrared[i] = load_le<std::uint16_t>(p + 36);
  }
  chunk.attributes.push_back({"intensity", std::move(intensity)});
  chunk.attributes.push_back({"return_number", std::move(return_number)});
  chunk.attributes.push_back({"number_of_returns", std::move(number_of_returns)});
  if (rgb >= 0) {
    chunk.attributes.push_back({"red", std::move(red)});
    chunk.attributes.push_back({"green", std::move(green)});
    chunk.attributes.push_back({"blue", std::move(blue)});
  }
  if (nir) chunk.attributes.push_back({"nir", std::move(infrared)});

  // Described extra bytes become attributes under their names; a dimension named as the label
  // field becomes the labels.
  for (std::size_t k = 0; k < dims_.size(); ++k) {
    const LasExtraDim& d = dims_[k];
    if (!d.scalar() || d.name.empty()) continue;
    if (static_cast<std::ptrdiff_t>(k) == label_dim_) {
      for (std::size_t i = 0; i < n; ++i) chunk.labels[i] = static_cast<std::int32_t>(read_extra_value(records + i * stride, d));
      continue;
    }
    std::vector<float> values(n);
    for (std::size_t i = 0; i < n; ++i) values[i] = static_cast<float>(read_extra_value(records + i * stride, d));
    chunk.set_attribute(chunk.find_attribute(d.name) != nullptr ? "extra_" + d.name : d.name, std::move(values));
  }
  next_ = first + n;
  if (file_ != nullptr) file_->release(h.point_offset + first * stride, h.point_offset + next_ * stride);
  return static_cast<index_t>(n);
}
#endif  // DVS_BODIES

/// Decodes a LAS image held in memory, every record at once (see LasPointReader).
DVS_INLINE PointCloud parse_las(std::span<const std::byte> data, std::string_view name, std::string_view label_field = {});
#if DVS_BODIES
DVS_INLINE PointCloud parse_las(std::span<const std::byte> data, std::string_view name, std::string_view label_field) {
  LasPointReader reader(data, std::string(name), label_field);
  PointCloud cloud;
  reader.read(cloud, reader.size());
  return cloud;
}
#endif  // DVS_BODIES

/// Reads a LAS file (a `.laz` file gets the decompress-first error); see parse_las.
inline PointCloud read_las(const std::string& path, std::string_view label_field = {}) {
  MappedFile file(path);
  return parse_las(file.bytes(), path, label_field);
}

}  // namespace dvs

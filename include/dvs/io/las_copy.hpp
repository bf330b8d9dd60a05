#pragma once
/// \file
/// write_classified_las: a LAS file copied with new classes, as a LAS tool would write it.
///
/// The output is the input, byte for byte (public header, every VLR, every point record, the
/// bytes between the VLRs and the points, the waveform data and every EVLR, the version and
/// point format), except:
/// - the classification of each point becomes its ASPRS code: formats 6-10 the classification
///   byte (16); formats 0-5 the 5-bit class of byte 15, its synthetic / key-point / withheld
///   flag bits kept. A code of 32 or more does not fit 5 bits and is written as 1 ("unclassified");
///   nothing is lost, the class is always in the `dvs_class` dimension the caller passes;
/// - each record gets the caller's columns as LAS 1.4 extra-bytes dimensions appended after the
///   bytes it already has (existing extra bytes stay in place), described by 192-byte descriptors
///   appended to the Extra Bytes record (VLR or EVLR, user id "LASF_Spec", record id 4), or by
///   a new Extra Bytes VLR after the last VLR. Extra bytes the input does not describe get a
///   descriptor of data type 0 ("undocumented", their size) first, so the new dimensions sit
///   where readers look for them. A column named as an existing dimension of the same type
///   (a file that dvs classified before) is overwritten in place instead;
/// - what must follow: point record length, point data offset, VLR count, and the offsets of
///   the waveform data (LAS 1.3-1.4) and the first EVLR (LAS 1.4).
/// The version stays the input's: LAS 1.0-1.3 readers skip extra bytes they do not know, and
/// PDAL, LASlib (lidR, LAStools) and QGIS read the Extra Bytes VLR in any version, while
/// rewriting a 1.2 file as 1.4 would grow its header and drop it for 1.2-only readers.
///
/// The input is mapped and streamed record by record into an AtomicFile: memory stays a few
/// megabytes whatever the file size, and a failed write leaves nothing behind. Every count and
/// offset is checked (parse_las_header, las_vlrs) before anything is written.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/byte_order.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/las_vlr.hpp"
#include "dvs/io/mapped_file.hpp"

namespace dvs {

/// The classification written for ASPRS code `code` in point format `format` (see the file comment).
constexpr std::uint8_t las_class_code_for_format(int format, std::uint8_t code) {
  return format >= 6 || code < 32 ? code : std::uint8_t{1};
}

/// Gives the classification codes and the columns' values of records [begin, end): codes[i - begin]
/// and values[k][i - begin] for column k (both sized end - begin by the caller).
using LasBlockFill = std::function<void(std::size_t begin, std::size_t end, std::span<std::uint8_t> codes,
                                        std::vector<std::vector<float>>& values)>;

/// Copies the LAS file `input` to `output` with the classification codes `codes` (one per point)
/// and the extra-bytes `columns` (see the file comment). Throws dvs::error naming the file.
DVS_INLINE void write_classified_las(const std::string& input, const std::string& output, std::span<const std::uint8_t> codes,
                                     std::span<const LasExtraColumn> columns);
/// The same copy with the codes and values given a block of records at a time by `fill` (a
/// classification held on disk); the columns' `values` are not read. The input's pages are given
/// back behind the copy, so memory stays a few megabytes for any file.
DVS_INLINE void write_classified_las(const std::string& input, const std::string& output, std::span<const LasExtraColumn> columns,
                                     const LasBlockFill& fill);
#if DVS_BODIES
DVS_INLINE void write_classified_las(const std::string& input, const std::string& output, std::span<const std::uint8_t> codes,
                                     std::span<const LasExtraColumn> columns) {
  constexpr const char* where = "write_classified_las";
  const std::size_t n = codes.size();
  const auto points = static_cast<std::size_t>(parse_las_header(MappedFile(input).bytes(), input).point_count);
  if (n != points) fail(where, input + ": " + std::to_string(n) + " class codes for " + std::to_string(points) + " points");
  for (const auto& c : columns)
    if (c.values.size() != n)
      fail(where, "column '" + c.name + "' has " + std::to_string(c.values.size()) + " values for " + std::to_string(n) + " codes");
  write_classified_las(input, output, columns,
                       [&](std::size_t begin, std::size_t end, std::span<std::uint8_t> block, std::vector<std::vector<float>>& values) {
                         std::copy(codes.begin() + static_cast<std::ptrdiff_t>(begin), codes.begin() + static_cast<std::ptrdiff_t>(end), block.begin());
                         for (std::size_t k = 0; k < columns.size(); ++k)
                           std::copy(columns[k].values.begin() + static_cast<std::ptrdiff_t>(begin),
                                     columns[k].values.begin() + static_cast<std::ptrdiff_t>(end), values[k].begin());
                       });
}

DVS_INLINE void write_classified_las(const std::string& input, const std::string& output, std::span<const LasExtraColumn> columns,
                                     const LasBlockFill& fill) {
  constexpr const char* where = "write_classified_las";
  const MappedFile in(input);
  const auto data = in.bytes();
  const LasHeader h = parse_las_header(data, input);
  const auto n = static_cast<std::size_t>(h.point_count);
  for (std::size_t k = 0; k < columns.size(); ++k) {
    const auto& c = columns[k];
    if (c.name.empty() || c.name.size() > 32) fail(where, "extra-bytes name '" + c.name + "' must have 1 to 32 characters");
    for (std::size_t j = 0; j < k; ++j)
      if (columns[j].name == c.name) fail(where, "column '" + c.name + "' is given twice");
  }

  // The Extra Bytes record, its dimensions, and where each column goes in a record.
  const auto vlrs = las_vlrs(data, h.layout(), input, true);
  const std::vector<LasExtraDim> dims = las_extra_dims(data, h, input, true);
  const LasVlr* eb = nullptr;
  std::size_t vlr_end = h.header_size;
  for (const auto& v : vlrs) {
    if (v.is_extra_bytes()) eb = &v;
    if (!v.extended) vlr_end = v.payload_at + static_cast<std::size_t>(v.payload_size);
  }
  const std::size_t standard = las_record_sizes[static_cast<std::size_t>(h.point_format)];
  const std::size_t described = dims.empty() ? standard : dims.back().offset + dims.back().size;
  std::vector<std::size_t> column_at;
  std::vector<std::byte> descriptors;  // appended to the Extra Bytes payload
  auto append = [&](const std::array<std::byte, 192>& d) { descriptors.insert(descriptors.end(), d.begin(), d.end()); };
  std::size_t record = h.record_length;
  for (const auto& c : columns) {
    const auto existing = std::find_if(dims.begin(), dims.end(), [&](const LasExtraDim& d) { return d.name == c.name; });
    if (existing != dims.end()) {
      if (existing->data_type != static_cast<int>(c.type) || (existing->options & 24) != 0)
        fail(where, input + " already has an extra-bytes dimension '" + c.name + "' of data type " +
                        std::to_string(existing->data_type) + "; dvs writes it as type " + std::to_string(static_cast<int>(c.type)) +
                        " (remove the dimension first, or write another format)");
      column_at.push_back(existing->offset);
      continue;
    }
    if (descriptors.empty())
      for (std::size_t gap = h.record_length - described, k = 1; gap > 0; ++k) {
        const std::size_t bytes = std::min<std::size_t>(gap, 255);
        append(extra_bytes_descriptor("undescribed_" + std::to_string(k), 0, static_cast<int>(bytes), "bytes of the input"));
        gap -= bytes;
      }
    column_at.push_back(record);
    record += las_type_size(static_cast<int>(c.type), 0);
    append(extra_bytes_descriptor(c.name, static_cast<int>(c.type), 0, c.description));
  }
  if (record > 65535)
    fail(where, input + ": records of " + std::to_string(h.record_length) + " bytes and " + std::to_string(columns.size()) +
                    " new dimensions exceed the 65535 bytes of a LAS record");

  // What grows: the VLR region (a longer or a new Extra Bytes VLR) or the Extra Bytes EVLR.
  const bool in_evlr = eb != nullptr && eb->extended;
  const bool new_vlr = eb == nullptr && !descriptors.empty();
  std::vector<std::byte> vlr_insert;
  std::size_t vlr_insert_at = vlr_end;
  if (new_vlr) {
    if (descriptors.size() > 65535) fail(where, input + ": too many new dimensions for one Extra Bytes VLR");
    const auto header = extra_bytes_vlr_header(descriptors.size());
    vlr_insert.assign(header.begin(), header.end());
    vlr_insert.insert(vlr_insert.end(), descriptors.begin(), descriptors.end());
  } else if (eb != nullptr && !in_evlr && !descriptors.empty()) {
    if (eb->payload_size + descriptors.size() > 65535)
      fail(where, input + ": the Extra Bytes VLR would exceed 65535 bytes with " + std::to_string(columns.size()) + " new dimensions");
    vlr_insert = descriptors;
    vlr_insert_at = eb->payload_at + static_cast<std::size_t>(eb->payload_size);
  }
  const std::size_t evlr_insert_at = in_evlr ? eb->payload_at + static_cast<std::size_t>(eb->payload_size) : data.size();
  const std::size_t evlr_insert = in_evlr ? descriptors.size() : 0;
  const std::size_t point_offset = h.point_offset + vlr_insert.size();
  if (point_offset > 0xFFFFFFFFu) fail(where, input + ": the point data offset would exceed 32 bits");
  const std::size_t old_end = h.point_end();
  const std::size_t new_end = point_offset + n * record;
  auto relocate = [&](std::uint64_t at) -> std::uint64_t {
    if (at < h.point_offset) return at + (at >= vlr_insert_at ? vlr_insert.size() : 0);
    if (at < old_end) return at;  // not an offset that dvs knows of; left as it was
    return at - old_end + new_end + (at >= evlr_insert_at ? evlr_insert : 0);
  };

  // Header.
  std::vector<std::byte> head(data.begin(), data.begin() + h.header_size);
  store_le<std::uint32_t>(head.data() + 96, static_cast<std::uint32_t>(point_offset));
  if (new_vlr) store_le<std::uint32_t>(head.data() + 100, h.vlr_count + 1);
  store_le<std::uint16_t>(head.data() + 105, static_cast<std::uint16_t>(record));
  if (h.version_minor >= 3 && h.header_size >= 235 && h.waveform_offset != 0)
    store_le<std::uint64_t>(head.data() + 227, relocate(h.waveform_offset));
  if (h.version_minor >= 4 && h.header_size >= 375 && h.evlr_count > 0)
    store_le<std::uint64_t>(head.data() + 235, relocate(h.evlr_offset));

  AtomicFile out(output);
  out.write(head.data(), head.size());
  // VLRs and the bytes up to the points, with the insertion.
  if (eb != nullptr && !in_evlr && !descriptors.empty()) {
    std::array<std::byte, 54> vh{};
    std::memcpy(vh.data(), data.data() + eb->header_at, 54);
    store_le<std::uint16_t>(vh.data() + 20, static_cast<std::uint16_t>(eb->payload_size + descriptors.size()));
    out.write(data.data() + h.header_size, eb->header_at - h.header_size);
    out.write(vh.data(), vh.size());
    out.write(data.data() + eb->payload_at, vlr_insert_at - eb->payload_at);
  } else {
    out.write(data.data() + h.header_size, vlr_insert_at - h.header_size);
  }
  out.write(vlr_insert.data(), vlr_insert.size());
  out.write(data.data() + vlr_insert_at, h.point_offset - vlr_insert_at);

  // Points, a block at a time.
  const bool legacy = h.point_format < 6;
  constexpr std::size_t block = 4096;
  std::vector<std::byte> buffer(std::min(n, block) * record);
  std::vector<std::uint8_t> codes(std::min(n, block));
  std::vector<std::vector<float>> values(columns.size(), std::vector<float>(std::min(n, block)));
  const std::byte* src = data.data() + h.point_offset;
  for (std::size_t begin = 0; begin < n; begin += block) {
    const std::size_t end = std::min(n, begin + block);
    for (auto& v : values) v.resize(end - begin);
    fill(begin, end, std::span<std::uint8_t>(codes.data(), end - begin), values);
    std::byte* p = buffer.data();
    for (std::size_t i = begin; i < end; ++i, p += record, src += h.record_length) {
      std::memcpy(p, src, h.record_length);
      const std::uint8_t code = las_class_code_for_format(h.point_format, codes[i - begin]);
      if (legacy) p[15] = static_cast<std::byte>((static_cast<unsigned>(p[15]) & 0xE0u) | code);
      else p[16] = static_cast<std::byte>(code);
      for (std::size_t k = 0; k < columns.size(); ++k) store_extra_value(p + column_at[k], columns[k].type, values[k][i - begin]);
    }
    out.write(buffer.data(), (end - begin) * record);
    if ((begin / block) % 64 == 63) in.release(h.point_offset, h.point_offset + end * h.record_length);
  }

  // Everything after the points (waveform data, EVLRs), with the Extra Bytes EVLR grown.
  if (in_evlr && !descriptors.empty()) {
    std::array<std::byte, 60> eh{};
    std::memcpy(eh.data(), data.data() + eb->header_at, 60);
    store_le<std::uint64_t>(eh.data() + 20, eb->payload_size + descriptors.size());
    out.write(data.data() + old_end, eb->header_at - old_end);
    out.write(eh.data(), eh.size());
    out.write(data.data() + eb->payload_at, evlr_insert_at - eb->payload_at);
    out.write(descriptors.data(), descriptors.size());
    out.write(data.data() + evlr_insert_at, data.size() - evlr_insert_at);
  } else {
    out.write(data.data() + old_end, data.size() - old_end);
  }
  out.commit();
}
#endif  // DVS_BODIES

}  // namespace dvs

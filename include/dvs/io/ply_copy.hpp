#pragma once
/// \file
/// write_classified_ply: a binary PLY file copied with a class and a confidence per point.
///
/// The output is the input, byte for byte (header lines, comments, every element before and
/// after the points, each point record), except:
/// - each point record gets two properties appended: `class` (uchar below 257 classes, ushort
///   below 65537, else int) and `confidence` (float), in the file's byte order;
/// - a point property already named `class` is renamed `label` (`input_label` when a `label`
///   exists too), and one named `confidence` becomes `input_confidence`: the input's labels and
///   an earlier classification are kept beside the new one, as write_classified_cloud keeps them.
/// It is the out-of-core writer of a PLY input (classify_out_of_core): the input is mapped and
/// streamed a block of records at a time into an AtomicFile, its pages given back behind the
/// copy, so memory stays a few megabytes for any file. Inputs: those PlyPointReader reads in
/// chunks (binary, no list in the point element or before it).
#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/byte_order.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/ply.hpp"
#include "dvs/io/ply_point_reader.hpp"

namespace dvs {

/// Gives the classes and confidences of point records [begin, end) (spans of end - begin).
using PlyBlockFill = std::function<void(std::size_t begin, std::size_t end, std::span<std::int32_t> classes,
                                        std::span<float> confidence)>;

/// Copies the PLY file `input` to `output` with `classes` classes (see the file comment), the
/// values from `fill`. Throws dvs::error naming the file.
DVS_INLINE void write_classified_ply(const std::string& input, const std::string& output, std::int64_t classes,
                                     const PlyBlockFill& fill);

#if DVS_BODIES
DVS_INLINE void write_classified_ply(const std::string& input, const std::string& output, std::int64_t classes,
                                     const PlyBlockFill& fill) {
  constexpr const char* where = "write_classified_ply";
  const MappedFile in(input);
  const auto data = in.bytes();
  if (!PlyPointReader::supports(data))
    fail(input, "cannot be copied in blocks: an ascii PLY file, or one with a list property before or in its point element");
  const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
  const detail::PlyPointLayout layout = detail::ply_point_layout(text, input, {});
  const detail::PlyHeader& header = layout.header;
  const detail::PlyElement& element = layout.points();
  const auto has = [&](std::string_view name) { return detail::find_ply_property(element, name) >= 0; };
  const PlyType class_type = classes <= 256 ? PlyType::uint8 : classes <= 65536 ? PlyType::uint16 : PlyType::int32;

  // The header, line by line: renamed point properties, the new ones after the point element's last.
  std::string head;
  std::size_t pos = 0;
  int element_index = -1;
  const auto add_new = [&] {
    head += std::string("property ") + detail::ply_type_name(class_type) + " class\nproperty float confidence\n";
  };
  while (pos < header.data_offset) {
    const std::size_t end = text.find('\n', pos);
    std::string line(text.substr(pos, end - pos + 1));
    pos = end + 1;
    std::string_view body(line);
    while (!body.empty() && (body.back() == '\n' || body.back() == '\r')) body.remove_suffix(1);
    std::vector<std::string_view> words(5);
    const std::size_t n = detail::split_ply_words(body, words);
    if (n > 0 && (words[0] == "element" || words[0] == "end_header")) {
      if (element_index == layout.point_element) add_new();
      if (words[0] == "element") ++element_index;
    }
    if (n == 3 && words[0] == "property" && element_index == layout.point_element &&
        (words[2] == "class" || words[2] == "confidence")) {
      const std::string renamed = words[2] == "confidence" ? "input_confidence" : has("label") ? "input_label" : "label";
      if (has(renamed)) fail(where, input + ": its points have properties '" + std::string(words[2]) + "' and '" + renamed +
                                        "'; rename one before classifying again");
      line = "property " + std::string(words[1]) + " " + renamed + (line.size() > body.size() + 1 ? "\r\n" : "\n");
    }
    head += line;
  }

  // Where the points start (each element before them fits: supports() and the reader check it).
  std::size_t points_at = header.data_offset;
  for (int e = 0; e < layout.point_element; ++e) {
    const auto& before = header.elements[static_cast<std::size_t>(e)];
    points_at += static_cast<std::size_t>(before.count) * before.min_record_size();
  }
  const std::size_t record = element.min_record_size();
  const auto count = static_cast<std::size_t>(element.count);
  detail::check_ply_element_fits(element, points_at, data.size(), input);
  const std::size_t points_end = points_at + count * record;
  const std::size_t added = ply_type_size(class_type) + 4;
  const bool swap = (header.encoding == PlyEncoding::binary_big_endian) == (std::endian::native == std::endian::little);

  AtomicFile out(output);
  out.write(head);
  out.write(data.data() + header.data_offset, points_at - header.data_offset);
  constexpr std::size_t block = 4096;
  std::vector<std::byte> buffer(std::min(count, block) * (record + added));
  std::vector<std::int32_t> block_classes(std::min(count, block));
  std::vector<float> block_confidence(block_classes.size());
  for (std::size_t begin = 0; begin < count; begin += block) {
    const std::size_t end = std::min(count, begin + block);
    const std::size_t n = end - begin;
    fill(begin, end, std::span<std::int32_t>(block_classes.data(), n), std::span<float>(block_confidence.data(), n));
    const std::byte* src = data.data() + points_at + begin * record;
    std::byte* p = buffer.data();
    for (std::size_t i = 0; i < n; ++i, src += record) {
      std::memcpy(p, src, record);
      p += record;
      const std::int32_t c = block_classes[i];
      if (c < 0 || c >= classes)
        fail(where, output + ": point " + std::to_string(begin + i) + " has class " + std::to_string(c) + " of " +
                        std::to_string(classes));
      detail::visit_ply_type(class_type, [&](auto tag) {
        using T = decltype(tag);
        T v = static_cast<T>(c);
        if (swap) v = byteswap_value(v);
        std::memcpy(p, &v, sizeof v);
        p += sizeof v;
      });
      float v = block_confidence[i];
      if (swap) v = byteswap_value(v);
      std::memcpy(p, &v, sizeof v);
      p += sizeof v;
    }
    out.write(buffer.data(), n * (record + added));
    if ((begin / block) % 64 == 63) in.release(points_at, points_at + end * record);
  }
  out.write(data.data() + points_end, data.size() - points_end);
  out.commit();
}
#endif  // DVS_BODIES

}  // namespace dvs

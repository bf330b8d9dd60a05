// write_classified_ply: every byte of a binary PLY input kept, two properties appended to each
// point record, an existing `class` renamed; in both byte orders, with elements before and after
// the points.
#include <doctest/doctest.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "dvs/io/byte_order.hpp"
#include "dvs/io/ply.hpp"
#include "dvs/io/ply_copy.hpp"
#include "io_test_util.hpp"

using dvs::test::read_bytes;
using dvs::test::write_bytes;

namespace {

template <class T>
void append(std::string& out, T value, bool big) {
  if (big != (std::endian::native == std::endian::big)) value = dvs::byteswap_value(value);
  out.append(reinterpret_cast<const char*>(&value), sizeof value);
}

/// A PLY of `n` points (x, y, z double, intensity ushort, class uchar) between a one-record
/// `camera` element and a `face` element with a list.
std::string sample_ply(int n, bool big) {
  std::string head = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                     " 1.0\ncomment made by hand\nelement camera 1\nproperty float focal\nelement vertex " + std::to_string(n) +
                     "\nproperty double x\nproperty double y\nproperty double z\nproperty ushort intensity\nproperty uchar class\n"
                     "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  std::string body;
  append(body, 35.5f, big);
  for (int i = 0; i < n; ++i) {
    append(body, 651234.001 + i, big);
    append(body, 5412345.002 - 0.5 * i, big);
    append(body, 40.25 + 0.001 * i, big);
    append(body, static_cast<std::uint16_t>(1000 + i), big);
    append(body, static_cast<std::uint8_t>(i % 5), big);
  }
  append(body, std::uint8_t{3}, big);
  for (int v : {0, 1, 2}) append(body, static_cast<std::int32_t>(v), big);
  return head + body;
}

}  // namespace

TEST_CASE("write_classified_ply keeps every byte of the input and appends class and confidence") {
  dvs::test::TempDir dir;
  for (const bool big : {false, true}) {
    CAPTURE(big);
    const int n = 5000;  // more than one block of records
    const std::string input = dir.file(big ? "big.ply" : "little.ply"), output = dir.file(big ? "big_out.ply" : "little_out.ply");
    const std::string original = sample_ply(n, big);
    write_bytes(input, original);
    std::vector<std::size_t> blocks;
    dvs::write_classified_ply(input, output, 9, [&](std::size_t begin, std::size_t end, std::span<std::int32_t> classes,
                                                  std::span<float> confidence) {
      blocks.push_back(begin);
      REQUIRE(classes.size() == end - begin);
      for (std::size_t i = begin; i < end; ++i) {
        classes[i - begin] = static_cast<std::int32_t>((i * 7) % 9);
        confidence[i - begin] = 0.5f + static_cast<float>(i % 100) / 200.0f;
      }
    });
    CHECK(blocks == std::vector<std::size_t>{0, 4096});
    const std::string copied = read_bytes(output);
    const std::string head = copied.substr(0, copied.find("end_header\n") + 11);
    CHECK(head.find("property uchar label\nproperty uchar class\nproperty float confidence\nelement face 1\n") != std::string::npos);
    CHECK(head.find("comment made by hand\nelement camera 1\n") != std::string::npos);
    // Record by record: the input's 27 bytes, then the class and the confidence.
    const std::size_t in_at = original.find("end_header\n") + 11, out_at = head.size();
    CHECK(copied.substr(out_at, 4) == original.substr(in_at, 4));  // the camera
    for (int i = 0; i < n; i += 997) {
      CHECK(copied.substr(out_at + 4 + static_cast<std::size_t>(i) * 32, 27) == original.substr(in_at + 4 + static_cast<std::size_t>(i) * 27, 27));
    }
    CHECK(copied.substr(copied.size() - 13) == original.substr(original.size() - 13));  // the face
    CHECK(copied.size() == original.size() + head.size() - in_at + 5 * static_cast<std::size_t>(n));

    const dvs::PointCloud cloud = dvs::read_ply(output);
    REQUIRE(cloud.size() == n);
    const dvs::Attribute* label = cloud.find_attribute("label");
    const dvs::Attribute* confidence = cloud.find_attribute("confidence");
    const dvs::Attribute* intensity = cloud.find_attribute("intensity");
    REQUIRE(label != nullptr);
    REQUIRE(confidence != nullptr);
    REQUIRE(intensity != nullptr);
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      REQUIRE(cloud.x[k] == 651234.001 + i);
      REQUIRE(cloud.labels[k] == static_cast<std::int32_t>((k * 7) % 9));
      REQUIRE(label->values[k] == static_cast<float>(i % 5));
      REQUIRE(intensity->values[k] == static_cast<float>(1000 + i));
      REQUIRE(confidence->values[k] == 0.5f + static_cast<float>(i % 100) / 200.0f);
    }
  }
}

TEST_CASE("write_classified_ply refuses an ascii PLY, and a class outside the count, leaving nothing") {
  dvs::test::TempDir dir;
  write_bytes(dir.file("a.ply"), "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n");
  const auto fill = [](std::size_t, std::size_t, std::span<std::int32_t> c, std::span<float> f) {
    std::fill(c.begin(), c.end(), 12);
    std::fill(f.begin(), f.end(), 1.0f);
  };
  CHECK_THROWS_WITH_AS(dvs::write_classified_ply(dir.file("a.ply"), dir.file("a_out.ply"), 9, fill),
                       doctest::Contains("cannot be copied in blocks: an ascii PLY file"), dvs::error);
  write_bytes(dir.file("b.ply"), sample_ply(10, false));
  CHECK_THROWS_WITH_AS(dvs::write_classified_ply(dir.file("b.ply"), dir.file("b_out.ply"), 9, fill),
                       doctest::Contains("point 0 has class 12 of 9"), dvs::error);
  CHECK(dvs::test::file_count(dir) == 2);
}

#include <doctest/doctest.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "cloud_test_util.hpp"
#include "dvs/io/byte_order.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/las_point_reader.hpp"
#include "dvs/pipeline/cloud_summary.hpp"
#include "io_test_util.hpp"

using dvs::test::bytes_of;
using dvs::test::put;

using dvs::test::error_message;

namespace {


struct HandPoint {
  std::int32_t X, Y, Z;
  std::uint16_t intensity;
  int return_number, returns;
  std::uint8_t class_byte;  // as stored, flag bits included for formats 0-5
  std::uint16_t r, g, b, nir;
};

/// A LAS file built byte by byte: `extra` bytes after each record, a `gap` of (VLR) bytes between
/// header and points, and version 1.minor (1.4 puts the count in the 64-bit field only).
std::string hand_las(int format, int minor, std::size_t extra, std::size_t gap, const std::vector<HandPoint>& pts) {
  const std::size_t header_size = minor >= 4 ? 375 : minor == 3 ? 235 : 227;
  const std::size_t record = dvs::las_record_sizes[static_cast<std::size_t>(format)] + extra;
  std::string s(header_size + gap + record * pts.size(), '\0');
  std::memcpy(s.data(), "LASF", 4);
  s[24] = 1;
  s[25] = static_cast<char>(minor);
  put<std::uint16_t>(s, 94, static_cast<std::uint16_t>(header_size));
  put<std::uint32_t>(s, 96, static_cast<std::uint32_t>(header_size + gap));
  s[104] = static_cast<char>(format);
  put<std::uint16_t>(s, 105, static_cast<std::uint16_t>(record));
  if (minor >= 4) put<std::uint64_t>(s, 247, pts.size());
  else put<std::uint32_t>(s, 107, static_cast<std::uint32_t>(pts.size()));
  const double scale[3] = {0.01, 0.001, 0.5}, offset[3] = {500000.0, 5400000.0, -10.0};
  for (int a = 0; a < 3; ++a) {
    put(s, 131 + 8 * static_cast<std::size_t>(a), scale[a]);
    put(s, 155 + 8 * static_cast<std::size_t>(a), offset[a]);
  }
  const bool ext = format >= 6;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const std::size_t at = header_size + gap + i * record;
    const auto& p = pts[i];
    put(s, at, p.X);
    put(s, at + 4, p.Y);
    put(s, at + 8, p.Z);
    put(s, at + 12, p.intensity);
    s[at + 14] = static_cast<char>(ext ? (p.return_number | (p.returns << 4)) : (p.return_number | (p.returns << 3)));
    s[at + (ext ? 16 : 15)] = static_cast<char>(p.class_byte);
    if (ext) s[at + 15] = '\x0F';  // classification flags: must not leak into the class
    int rgb = -1;
    if (format == 2) rgb = 20;
    if (format == 3 || format == 5) rgb = 28;
    if (format == 7 || format == 8 || format == 10) rgb = 30;
    if (rgb >= 0) {
      put(s, at + static_cast<std::size_t>(rgb), p.r);
      put(s, at + static_cast<std::size_t>(rgb) + 2, p.g);
      put(s, at + static_cast<std::size_t>(rgb) + 4, p.b);
    }
    if (format == 8 || format == 10) put(s, at + 36, p.nir);
    for (std::size_t k = 0; k < extra; ++k) s[at + record - extra + k] = '\x5A';
  }
  return s;
}


}  // namespace

TEST_CASE("las: every point format 0-10, long records, a VLR gap, versions 1.2-1.4") {
  const std::vector<HandPoint> pts{{12345, -678, 40, 300, 1, 2, 0xE2, 1, 2, 3, 4},
                                   {-5, 2000000, -1, 65535, 2, 2, 0x1F, 65535, 0, 255, 9}};
  for (int format = 0; format <= 10; ++format) {
    for (int minor : {2, 3, 4}) {
      if (format >= 6 && minor < 4) continue;
      CAPTURE(format);
      CAPTURE(minor);
      const std::string image = hand_las(format, minor, 7, 54, pts);
      const auto c = dvs::parse_las(bytes_of(image), "t.las");
      REQUIRE(c.size() == 2);
      CHECK(c.x[0] == 12345 * 0.01 + 500000.0);
      CHECK(c.y[1] == 2000000 * 0.001 + 5400000.0);
      CHECK(c.z[1] == -1 * 0.5 - 10.0);
      // Formats 0-5: low 5 bits (0xE2 -> 2); 6-10: the whole byte.
      CHECK(c.labels[0] == (format >= 6 ? 0xE2 : 2));
      CHECK(c.labels[1] == 31);
      REQUIRE(c.find_attribute("intensity") != nullptr);
      CHECK(c.find_attribute("intensity")->values == std::vector<float>{300, 65535});
      CHECK(c.find_attribute("return_number")->values == std::vector<float>{1, 2});
      CHECK(c.find_attribute("number_of_returns")->values == std::vector<float>{2, 2});
      const bool rgb = format == 2 || format == 3 || format == 5 || format == 7 || format == 8 || format == 10;
      REQUIRE((c.find_attribute("red") != nullptr) == rgb);
      if (rgb) {
        CHECK(c.find_attribute("red")->values == std::vector<float>{1, 65535});
        CHECK(c.find_attribute("green")->values == std::vector<float>{2, 0});
        CHECK(c.find_attribute("blue")->values == std::vector<float>{3, 255});
      }
      const bool nir = format == 8 || format == 10;
      REQUIRE((c.find_attribute("nir") != nullptr) == nir);
      if (nir) CHECK(c.find_attribute("nir")->values == std::vector<float>{4, 9});
    }
  }
}

TEST_CASE("las: write/read round trip at UTM magnitudes, formats 6 and 7, labels clamped") {
  dvs::test::TempDir dir;
  for (bool colour : {false, true}) {
    CAPTURE(colour);
    auto cloud = dvs::test::mm_grid_cloud(3000, 5, colour);
    dvs::write_las(dir.file("c.las"), cloud);
    const std::string raw = dvs::test::read_bytes(dir.file("c.las"));
    REQUIRE(raw.size() == 375 + 3000 * (colour ? 36u : 30u));
    CHECK(static_cast<int>(raw[104]) == (colour ? 7 : 6));
    CHECK(raw[25] == 4);
    const auto back = dvs::read_las(dir.file("c.las"));
    dvs::test::check_same_cloud(cloud, back);
    CHECK(back.x[0] == 512345.678);
  }
  // Labels outside 0..255 clamp; no labels write class 0.
  dvs::PointCloud c;
  c.push_back(1, 2, 3);
  c.push_back(4, 5, 6);
  c.push_back(7, 8, 9);
  c.labels = {-5, 300, 17};
  dvs::write_las(dir.file("l.las"), c);
  CHECK(dvs::read_las(dir.file("l.las")).labels == std::vector<std::int32_t>{0, 255, 17});
  c.labels.clear();
  dvs::write_las(dir.file("n.las"), c);
  CHECK(dvs::read_las(dir.file("n.las")).labels == std::vector<std::int32_t>{0, 0, 0});
  // An empty cloud is a valid file.
  dvs::write_las(dir.file("e.las"), dvs::PointCloud{});
  CHECK(dvs::read_las(dir.file("e.las")).empty());
  // An extent that does not fit 32 bits at 1 mm is refused, and nothing is left behind.
  c.x[2] = 1e7;
  CHECK(error_message([&] { dvs::write_las(dir.file("big.las"), c); }).find("does not fit 32-bit integers") != std::string::npos);
  CHECK(dvs::test::file_count(dir) == 4);
}

TEST_CASE("las: bad files are errors naming the file and the byte") {
  const std::vector<HandPoint> pts{{1, 2, 3, 4, 1, 1, 2, 0, 0, 0, 0}};
  const std::string good = hand_las(3, 2, 0, 0, pts);
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(good), "t.las"); }).empty());
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(good.substr(0, good.size() - 1)), "t.las"); })
            .find("t.las: byte 227: header claims 1 points of 34 bytes, only 33 bytes of point data follow") == 0);
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(good.substr(0, 100)), "t.las"); }).find("file ends inside the 227-byte LAS header") != std::string::npos);
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of("garbage garbage"), "t.las"); }).find("t.las: byte 0: not a LAS file") == 0);
  std::string huge = hand_las(6, 4, 0, 0, pts);
  put<std::uint64_t>(huge, 247, 1000000000000ULL);
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(huge), "t.las"); }).find("header claims 1000000000000 points") != std::string::npos);
  std::string laz = good;
  laz[104] = static_cast<char>(0x83);
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(laz), "t.laz"); }).find("LAZ-compressed points") != std::string::npos);
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(laz), "t.laz"); }).find("decompress") != std::string::npos);
  std::string short_record = good;
  put<std::uint16_t>(short_record, 105, 20);
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(short_record), "t.las"); }).find("byte 105: point record length 20 is below the 34 bytes") != std::string::npos);
  std::string format11 = good;
  format11[104] = 11;
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(format11), "t.las"); }).find("unknown point format 11") != std::string::npos);
  std::string offset_out = good;
  put<std::uint32_t>(offset_out, 96, 100000);
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(offset_out), "t.las"); }).find("byte 96: point data offset 100000") != std::string::npos);
  std::string zero_scale = good;
  put(zero_scale, 139, 0.0);
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(zero_scale), "t.las"); }).find("byte 139: scale factor") != std::string::npos);
  std::string version = good;
  version[25] = 9;
  CHECK(error_message([&] { (void)dvs::parse_las(bytes_of(version), "t.las"); }).find("unsupported LAS version 1.9") != std::string::npos);
}

TEST_CASE("las: LasPointReader gives read_las's points in chunks of any size; dvs info reads a LAS in chunks") {
  dvs::test::TempDir dir;
  dvs::PointCloud cloud = dvs::test::mm_grid_cloud(2500, 9, true);
  std::vector<float> reflect(cloud.x.size()), tag(cloud.x.size());
  for (std::size_t i = 0; i < reflect.size(); ++i) reflect[i] = 0.25f * static_cast<float>(i % 17), tag[i] = static_cast<float>(i % 5);
  cloud.set_attribute("reflectance", reflect);
  cloud.set_attribute("tag", tag);
  dvs::write_las(dir.file("c.las"), cloud);
  for (const std::string field : {"", "tag"}) {
    CAPTURE(field);
    const dvs::PointCloud whole = dvs::read_las(dir.file("c.las"), field);
    REQUIRE(whole.size() == 2500);
    for (const dvs::index_t chunk_points : {1, 7, 1000, 2500, 9999}) {
      CAPTURE(chunk_points);
      dvs::LasPointReader reader = dvs::LasPointReader::open(dir.file("c.las"), field);
      CHECK(reader.size() == 2500);
      dvs::test::check_same_cloud(dvs::test::read_in_chunks(std::move(reader), chunk_points), whole);
    }
    // The labels came from the extra-bytes dimension where one was named.
    if (!field.empty()) CHECK(whole.labels[7] == 2);
  }
  // dvs info's description, read in chunks, is the one of the whole cloud; an empty file too.
  for (const dvs::index_t chunk_points : {1, 7, 1 << 20})
    CHECK(dvs::describe_cloud_file(dir.file("c.las"), {}, chunk_points) ==
          dvs::describe_cloud(dvs::read_las(dir.file("c.las")), dir.file("c.las")));
  dvs::write_las(dir.file("e.las"), dvs::PointCloud{});
  CHECK(dvs::describe_cloud_file(dir.file("e.las")) == dvs::describe_cloud(dvs::read_las(dir.file("e.las")), dir.file("e.las")));
  CHECK(dvs::describe_cloud_file(dir.file("c.las")).find("points:     2500\n") != std::string::npos);
  // A truncated file fails when the reader is made, with read_las's message.
  const std::string raw = dvs::test::read_bytes(dir.file("c.las"));
  {
    std::FILE* f = std::fopen(dir.file("cut.las").c_str(), "wb");
    std::fwrite(raw.data(), 1, raw.size() - 10, f);
    std::fclose(f);
  }
  const std::string whole_error = error_message([&] { (void)dvs::read_las(dir.file("cut.las")); });
  CHECK_FALSE(whole_error.empty());
  CHECK(error_message([&] { (void)dvs::LasPointReader::open(dir.file("cut.las")); }) == whole_error);
  CHECK(error_message([&] { (void)dvs::describe_cloud_file(dir.file("cut.las")); }) == whole_error);
}

#include <doctest/doctest.h>

#include <cstring>
#include <string>
#include <vector>

#include "cloud_test_util.hpp"
#include "dvs/io/byte_order.hpp"
#include "dvs/io/ply.hpp"
#include "dvs/io/ply_point_reader.hpp"
#include "dvs/pipeline/cloud_summary.hpp"
#include "io_test_util.hpp"

using dvs::test::bytes_of;

using dvs::test::error_message;

namespace {


dvs::PointCloud parse(const std::string& image, const dvs::PlyReadOptions& o = {}) {
  return dvs::parse_ply(bytes_of(image), "t.ply", o);
}

template <class T>
void append_value(std::string& out, T v, bool big) {
  if (big) v = dvs::byteswap_value(v);
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out.append(b, sizeof(T));
}

}  // namespace

TEST_CASE("ply: binary little endian, big endian and ascii round trips keep UTM doubles exactly") {
  dvs::test::TempDir dir;
  const auto cloud = dvs::test::utm_cloud(1000, 1);
  for (auto enc : {dvs::PlyEncoding::binary_little_endian, dvs::PlyEncoding::binary_big_endian, dvs::PlyEncoding::ascii}) {
    CAPTURE(static_cast<int>(enc));
    dvs::PlyWriteOptions o;
    o.encoding = enc;
    dvs::write_ply(dir.file("c.ply"), cloud, o);
    const std::string raw = dvs::test::read_bytes(dir.file("c.ply"));
    CHECK(raw.find("property double x") != std::string::npos);
    CHECK(raw.find("property int class") != std::string::npos);
    const auto back = dvs::read_ply(dir.file("c.ply"));
    dvs::test::check_same_cloud(cloud, back);
    CHECK(back.x[0] == 512345.678);
  }
}

TEST_CASE("ply: float coordinates are written as float when exact, labels under a chosen name") {
  dvs::test::TempDir dir;
  dvs::PointCloud c;
  c.push_back(1.5, -2.25, 3.0);
  c.push_back(0.1f, 7.0, -0.0);
  c.labels = {4, -1};
  dvs::PlyWriteOptions o;
  o.label_field = "my_label";
  dvs::write_ply(dir.file("f.ply"), c, o);
  const std::string raw = dvs::test::read_bytes(dir.file("f.ply"));
  CHECK(raw.find("property float x") != std::string::npos);
  CHECK(raw.find("property int my_label") != std::string::npos);
  CHECK(raw.size() == raw.find("end_header\n") + 11 + 2 * 16);
  // Not in the default search order: an attribute unless named.
  const auto plain = dvs::read_ply(dir.file("f.ply"));
  CHECK_FALSE(plain.has_labels());
  REQUIRE(plain.find_attribute("my_label") != nullptr);
  dvs::PlyReadOptions r;
  r.label_field = "my_label";
  const auto named = dvs::read_ply(dir.file("f.ply"), r);
  dvs::test::check_same_cloud(c, named);
  r.label_field = "absent";
  CHECK(error_message([&] { (void)dvs::read_ply(dir.file("f.ply"), r); }).find("no vertex property named 'absent'") != std::string::npos);
}

TEST_CASE("ply: every scalar type and alias decodes in all three encodings") {
  struct Prop {
    const char* type;
    double value;
  };
  const std::vector<Prop> props{{"char", -7},      {"int8", 100},    {"uchar", 250},         {"uint8", 3},
                                {"short", -30000}, {"int16", 1234},  {"ushort", 65535},      {"uint16", 2},
                                {"int", -2000000000}, {"int32", 77}, {"uint", 4000000000.0}, {"uint32", 9},
                                {"float", 1.25},   {"float32", -0.5}, {"double", 512345.678}, {"float64", 1e-300}};
  for (int enc = 0; enc < 3; ++enc) {
    CAPTURE(enc);
    const bool big = enc == 2;
    std::string image = std::string("ply\nformat ") + (enc == 0 ? "ascii" : enc == 1 ? "binary_little_endian" : "binary_big_endian") +
                        " 1.0\ncomment any text\nobj_info scanner 1\nelement vertex 1\n";
    for (std::size_t i = 0; i < props.size(); ++i) image += std::string("property ") + props[i].type + " p" + std::to_string(i) + "\n";
    image += "property double x\nproperty float y\nproperty int z\nend_header\n";
    for (std::size_t i = 0; i < props.size(); ++i) {
      const std::string t = props[i].type;
      const double v = props[i].value;
      if (enc == 0) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.17g ", v);
        image += buf;
      } else if (t == "char" || t == "int8") append_value(image, static_cast<std::int8_t>(v), big);
      else if (t == "uchar" || t == "uint8") append_value(image, static_cast<std::uint8_t>(v), big);
      else if (t == "short" || t == "int16") append_value(image, static_cast<std::int16_t>(v), big);
      else if (t == "ushort" || t == "uint16") append_value(image, static_cast<std::uint16_t>(v), big);
      else if (t == "int" || t == "int32") append_value(image, static_cast<std::int32_t>(v), big);
      else if (t == "uint" || t == "uint32") append_value(image, static_cast<std::uint32_t>(v), big);
      else if (t == "float" || t == "float32") append_value(image, static_cast<float>(v), big);
      else append_value(image, v, big);
    }
    if (enc == 0) image += "512345.678 2.5 -3\n";
    else {
      append_value(image, 512345.678, big);
      append_value(image, 2.5f, big);
      append_value(image, std::int32_t{-3}, big);
    }
    const auto c = parse(image);
    REQUIRE(c.size() == 1);
    CHECK(c.x[0] == 512345.678);
    CHECK(c.y[0] == 2.5);
    CHECK(c.z[0] == -3.0);
    REQUIRE(c.attributes.size() == props.size());
    for (std::size_t i = 0; i < props.size(); ++i) {
      CAPTURE(props[i].type);
      CHECK(c.attributes[i].name == "p" + std::to_string(i));
      CHECK(c.attributes[i].values[0] == static_cast<float>(props[i].value));
    }
  }
}

TEST_CASE("ply: faces and other elements are skipped, labels found by the search order") {
  for (int enc = 0; enc < 2; ++enc) {
    CAPTURE(enc);
    std::string image = std::string("ply\r\nformat ") + (enc == 0 ? "ascii" : "binary_little_endian") +
                        " 1.0\r\nelement camera 1\r\nproperty float f\r\nproperty list uchar int ids\r\n"
                        "element vertex 2\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
                        "property list uint8 float normals\r\nproperty float scalar_class\r\nproperty uchar red\r\n"
                        "element face 2\r\nproperty list uchar int vertex_indices\r\nend_header\r\n";
    if (enc == 0) {
      image += "0.5 3 1 2 3\n1 2 3 2 0.1 0.2 7 255\n4 5 6 0 2 0\n3 0 1 2\n3 1 0 2\n";
    } else {
      append_value(image, 0.5f, false);
      image += '\3';
      for (int k = 1; k <= 3; ++k) append_value(image, std::int32_t{k}, false);
      const float v[2][3] = {{1, 2, 3}, {4, 5, 6}};
      for (int p = 0; p < 2; ++p) {
        for (float f : v[p]) append_value(image, f, false);
        image += p == 0 ? '\2' : '\0';
        if (p == 0) {
          append_value(image, 0.1f, false);
          append_value(image, 0.2f, false);
        }
        append_value(image, p == 0 ? 7.0f : 2.0f, false);
        image += p == 0 ? '\xFF' : '\0';
      }
      for (int f = 0; f < 2; ++f) {
        image += '\3';
        for (int k = 0; k < 3; ++k) append_value(image, std::int32_t{k}, false);
      }
    }
    const auto c = parse(image);
    REQUIRE(c.size() == 2);
    CHECK(c.x == std::vector<double>{1, 4});
    CHECK(c.z == std::vector<double>{3, 6});
    CHECK(c.labels == std::vector<std::int32_t>{7, 2});
    REQUIRE(c.attributes.size() == 1);
    CHECK(c.attributes[0].name == "red");
    CHECK(c.attributes[0].values == std::vector<float>{255, 0});
  }
}

TEST_CASE("ply: bad files are errors naming the file and the line or byte") {
  const std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  CHECK(error_message([&] { (void)parse(head + std::string(24, '\0')); }).empty());
  CHECK(error_message([&] { (void)parse(head + std::string(23, '\0')); }).find("t.ply: byte " + std::to_string(head.size()) + ": element 'vertex' claims 2 records of at least 12 bytes, only 23 bytes follow") == 0);
  // A small file claiming 10^12 vertices is refused before any allocation.
  std::string huge = head;
  huge.replace(huge.find("vertex 2"), 8, "vertex 1000000000000");
  CHECK(error_message([&] { (void)parse(huge + std::string(1000, '\0')); }).find("claims 1000000000000 records") != std::string::npos);
  std::string ascii_huge = "ply\nformat ascii 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n";
  CHECK(error_message([&] { (void)parse(ascii_huge); }).find("t.ply:8: element 'vertex' claims 1000000000000 records") == 0);
  CHECK(error_message([&] { (void)parse("garbage\x01\x02"); }).find("t.ply:1: not a PLY file") == 0);
  CHECK(error_message([&] { (void)parse("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n"); })
            .find("t.ply:4: unknown property type 'float128'") == 0);
  CHECK(error_message([&] { (void)parse("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"); }).find("header ends before 'end_header'") != std::string::npos);
  CHECK(error_message([&] { (void)parse("ply\nformat utf8 1.0\nend_header\n"); }).find("t.ply:2: unknown PLY format 'utf8'") == 0);
  CHECK(error_message([&] { (void)parse("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2\n"); })
            .find("file ends inside element 'vertex' record 0") != std::string::npos);
  CHECK(error_message([&] { (void)parse("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 abc\n"); })
            .find("t.ply:8: 'abc' is not a number") == 0);
  CHECK(error_message([&] { (void)parse("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 nan 3\n"); })
            .find("non-finite coordinate y") != std::string::npos);
  CHECK(error_message([&] { (void)parse("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty float label\nend_header\n1 2 3 4.5\n"); })
            .find("label property 'label' holds a value that is not an integer") != std::string::npos);
  CHECK(error_message([&] { (void)parse("ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int v\nend_header\n3 1 2 3\n"); })
            .find("no vertex element with x, y and z") != std::string::npos);
  CHECK(error_message([&] { (void)parse("ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uint int v\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n\xFF\xFF\xFF\x7F"); })
            .find("file ends inside a list of 2147483647 items") != std::string::npos);
  CHECK(error_message([&] { (void)dvs::read_ply("/nonexistent/x.ply"); }).find("/nonexistent/x.ply: cannot open") == 0);
  std::string nan_bin = head;
  for (int i = 0; i < 5; ++i) append_value(nan_bin, 1.0f, false);
  append_value(nan_bin, std::numeric_limits<float>::quiet_NaN(), false);
  CHECK(error_message([&] { (void)parse(nan_bin); }).find("byte " + std::to_string(head.size() + 20) + ": non-finite coordinate z") != std::string::npos);
}

TEST_CASE("ply: a failed write leaves nothing and keeps an existing file") {
  dvs::test::TempDir dir;
  dvs::PointCloud c;
  c.push_back(1, 2, 3);
  dvs::write_ply(dir.file("keep.ply"), c);
  const std::string before = dvs::test::read_bytes(dir.file("keep.ply"));
  c.attributes.push_back({"bad name", {1.0f}});
  CHECK(error_message([&] { dvs::write_ply(dir.file("keep.ply"), c); }).find("contains blanks") != std::string::npos);
  CHECK(dir.files() == std::vector<std::string>{"keep.ply"});
  CHECK(dvs::test::read_bytes(dir.file("keep.ply")) == before);
}

TEST_CASE("ply: the blocked column decoder matches the record-by-record walker") {
  // The same points once as fixed-size records (blocked, column-wise fast path) and once with an
  // empty list property appended to each record, which forces the bounds-checked record walker.
  dvs::test::TempDir dir;
  const auto cloud = dvs::test::utm_cloud(10000, 11);
  for (auto enc : {dvs::PlyEncoding::binary_little_endian, dvs::PlyEncoding::binary_big_endian}) {
    dvs::PlyWriteOptions o;
    o.encoding = enc;
    dvs::write_ply(dir.file("fast.ply"), cloud, o);
    const std::string fast = dvs::test::read_bytes(dir.file("fast.ply"));
    const auto body = fast.find("end_header\n") + 11;
    const std::size_t record = 3 * 8 + 2 * 4 + 4;
    REQUIRE(fast.size() - body == record * 10000);
    std::string walked = fast.substr(0, body);
    walked.insert(walked.find("end_header\n"), "property list uchar int extra\n");
    for (std::size_t i = 0; i < 10000; ++i) {
      walked += fast.substr(body + i * record, record);
      walked += '\0';
    }
    const auto a = parse(fast);
    const auto b = parse(walked);
    dvs::test::check_same_cloud(a, b);
    dvs::test::check_same_cloud(cloud, b);
  }
}

namespace {

/// The `property ...` lines of a PLY header, in order.
std::vector<std::string> property_lines(const std::string& raw) {
  std::vector<std::string> out;
  const std::string header = raw.substr(0, raw.find("end_header\n"));
  for (std::size_t pos = 0; (pos = header.find("property ", pos)) != std::string::npos;) {
    const auto end = header.find('\n', pos);
    out.push_back(header.substr(pos, end - pos));
    pos = end;
  }
  return out;
}

}  // namespace

TEST_CASE("ply: colours are written as uchar, the class as the narrowest integer, confidence as float") {
  dvs::test::TempDir dir;
  dvs::PointCloud c;
  for (int i = 0; i < 5; ++i) c.push_back(i, 2.0 * i, 0.5);
  c.set_attribute("red", {255, 0, 10, 0, 128});
  c.set_attribute("green", {0, 255, 20, 0, 128});
  c.set_attribute("blue", {0, 0, 30, 255, 128});
  c.set_attribute("confidence", {0.5f, 0.25f, 1.0f, 0.125f, 0.75f});
  c.labels = {0, 1, 2, 3, 7};
  const std::vector<std::string> expect{"property float x",      "property float y",         "property float z",
                                        "property uchar red",    "property uchar green",     "property uchar blue",
                                        "property float confidence", "property uchar class"};
  for (auto enc : {dvs::PlyEncoding::binary_little_endian, dvs::PlyEncoding::binary_big_endian, dvs::PlyEncoding::ascii}) {
    CAPTURE(static_cast<int>(enc));
    dvs::PlyWriteOptions o;
    o.encoding = enc;
    dvs::write_ply(dir.file("c.ply"), c, o);
    const std::string raw = dvs::test::read_bytes(dir.file("c.ply"));
    CHECK(property_lines(raw) == expect);
    if (enc == dvs::PlyEncoding::ascii) {
      CHECK(raw.find("end_header\n0 0 0.5 255 0 0 0.5 0\n1 2 0.5 0 255 0 0.25 1\n") != std::string::npos);
    } else {
      CHECK(raw.size() - (raw.find("end_header\n") + 11) == 5 * (3 * 4 + 3 + 4 + 1));
    }
    const auto back = dvs::read_ply(dir.file("c.ply"));
    dvs::test::check_same_cloud(c, back);
    CHECK(back.find_attribute("red")->stored == dvs::ScalarType::uint8);
    CHECK(back.find_attribute("confidence")->stored == dvs::ScalarType::float32);
  }
  // Labels beyond a byte take ushort, negative ones int.
  c.labels = {0, 1, 2, 3, 1000};
  dvs::write_ply(dir.file("u.ply"), c);
  CHECK(property_lines(dvs::test::read_bytes(dir.file("u.ply"))).back() == "property ushort class");
  c.labels = {0, 1, 2, 3, -1};
  dvs::write_ply(dir.file("i.ply"), c);
  CHECK(property_lines(dvs::test::read_bytes(dir.file("i.ply"))).back() == "property int class");
  dvs::test::check_same_cloud(c, dvs::read_ply(dir.file("i.ply")));
}

TEST_CASE("ply: 16-bit colours stay ushort, fractional ones float, old float-colour files are read and upgraded") {
  dvs::test::TempDir dir;
  dvs::PointCloud c;
  c.push_back(0, 0, 0);
  c.push_back(1, 1, 1);
  c.set_attribute("red", {65535, 256});
  c.set_attribute("green", {0.5f, 1.0f});
  c.set_attribute("blue", {0, 255});
  dvs::write_ply(dir.file("c.ply"), c);
  const auto props = property_lines(dvs::test::read_bytes(dir.file("c.ply")));
  CHECK(props[3] == "property ushort red");
  CHECK(props[4] == "property float green");
  CHECK(props[5] == "property uchar blue");
  dvs::test::check_same_cloud(c, dvs::read_ply(dir.file("c.ply")));

  // A file written before colours were uchar: float red/green/blue 0-255 and a float class.
  const std::string old = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
                          "property float red\nproperty float green\nproperty float blue\nproperty float class\nend_header\n"
                          "0 0 0 255 128 0 3\n1 1 1 0 0 255 5\n";
  const auto read = parse(old);
  CHECK(read.find_attribute("red")->values == std::vector<float>{255, 0});
  CHECK(read.find_attribute("green")->stored == dvs::ScalarType::float32);
  CHECK(read.labels == std::vector<std::int32_t>{3, 5});
  dvs::write_ply(dir.file("new.ply"), read);
  const auto upgraded = property_lines(dvs::test::read_bytes(dir.file("new.ply")));
  CHECK(upgraded == std::vector<std::string>{"property float x", "property float y", "property float z", "property uchar red",
                                             "property uchar green", "property uchar blue", "property uchar class"});
  dvs::test::check_same_cloud(read, dvs::read_ply(dir.file("new.ply")));
}

TEST_CASE("ply: other properties keep the integer type they were read with while their values fit it") {
  dvs::test::TempDir dir;
  const std::string image = "ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\n"
                            "property char flag\nproperty ushort intensity\nproperty uint point_id\nproperty short dx\n"
                            "property double time\nproperty float curvature\nproperty int label\nend_header\n"
                            "0 0 0 -7 65535 16777216 -300 0.5 0.25 2\n1 1 1 100 0 7 300 1e9 -1 70000\n";
  auto cloud = parse(image);
  REQUIRE(cloud.attributes.size() == 6);
  for (auto enc : {dvs::PlyEncoding::binary_big_endian, dvs::PlyEncoding::ascii}) {
    dvs::PlyWriteOptions o;
    o.encoding = enc;
    o.label_field = "label";
    dvs::write_ply(dir.file("t.ply"), cloud, o);
    CHECK(property_lines(dvs::test::read_bytes(dir.file("t.ply"))) ==
          std::vector<std::string>{"property float x", "property float y", "property float z", "property char flag",
                                   "property ushort intensity", "property uint point_id", "property short dx",
                                   "property double time", "property float curvature", "property int label"});
    dvs::test::check_same_cloud(cloud, dvs::read_ply(dir.file("t.ply")));
  }
  // A value that no longer fits the remembered type (or is no longer whole) falls back to float.
  cloud.find_attribute("flag")->values = {-7, 200};
  cloud.find_attribute("intensity")->values = {1.5f, 2};
  dvs::write_ply(dir.file("f.ply"), cloud);
  const auto props = property_lines(dvs::test::read_bytes(dir.file("f.ply")));
  CHECK(props[3] == "property float flag");
  CHECK(props[4] == "property float intensity");
  dvs::test::check_same_cloud(cloud, dvs::read_ply(dir.file("f.ply")));
}

TEST_CASE("ply: scalar_prefix names the label and attributes the CloudCompare way, colours and x y z as they are") {
  dvs::test::TempDir dir;
  dvs::PointCloud c;
  c.push_back(0, 0, 0);
  c.set_attribute("red", {1});
  c.set_attribute("confidence", {0.5f});
  c.labels = {2};
  dvs::PlyWriteOptions o;
  o.scalar_prefix = "scalar_";
  dvs::write_ply(dir.file("p.ply"), c, o);
  CHECK(property_lines(dvs::test::read_bytes(dir.file("p.ply"))) ==
        std::vector<std::string>{"property float x", "property float y", "property float z", "property uchar red",
                                 "property float scalar_confidence", "property uchar scalar_class"});
  const auto back = dvs::read_ply(dir.file("p.ply"));  // scalar_class is one of the default label names
  CHECK(back.labels == std::vector<std::int32_t>{2});
  REQUIRE(back.find_attribute("scalar_confidence") != nullptr);
}

TEST_CASE("ply: PlyPointReader gives read_ply's points in chunks; dvs info reads binary PLY in chunks") {
  dvs::test::TempDir dir;
  const auto cloud = dvs::test::utm_cloud(3000, 4);
  for (auto enc : {dvs::PlyEncoding::binary_little_endian, dvs::PlyEncoding::binary_big_endian}) {
    CAPTURE(static_cast<int>(enc));
    dvs::PlyWriteOptions o;
    o.encoding = enc;
    dvs::write_ply(dir.file("c.ply"), cloud, o);
    const auto whole = dvs::read_ply(dir.file("c.ply"));
    CHECK(dvs::PlyPointReader::supports(dvs::MappedFile(dir.file("c.ply")).bytes()));
    for (const dvs::index_t chunk_points : {1, 7, 1000, 3000, 5000}) {
      CAPTURE(chunk_points);
      dvs::test::check_same_cloud(dvs::test::read_in_chunks(dvs::PlyPointReader::open(dir.file("c.ply")), chunk_points), whole);
    }
    for (const dvs::index_t chunk_points : {7, 1 << 20})
      CHECK(dvs::describe_cloud_file(dir.file("c.ply"), {}, chunk_points) == dvs::describe_cloud(whole, dir.file("c.ply")));
  }
  // A label field chosen by name; an element before the points and faces after them.
  std::string image = "ply\nformat binary_little_endian 1.0\nelement camera 1\nproperty float f\n"
                      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar tag\n"
                      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  append_value(image, 0.5f, false);
  for (int p = 0; p < 3; ++p) {
    for (int a = 0; a < 3; ++a) append_value(image, static_cast<float>(10 * p + a), false);
    image += static_cast<char>(p + 4);
  }
  image += '\3';
  for (int k = 0; k < 3; ++k) append_value(image, std::int32_t{k}, false);
  dvs::PlyReadOptions by_tag;
  by_tag.label_field = "tag";
  REQUIRE(dvs::PlyPointReader::supports(bytes_of(image)));
  const auto joined = dvs::test::read_in_chunks(dvs::PlyPointReader(bytes_of(image), "t.ply", by_tag), 2);
  dvs::test::check_same_cloud(joined, dvs::parse_ply(bytes_of(image), "t.ply", by_tag));
  CHECK(joined.labels == std::vector<std::int32_t>{4, 5, 6});
  CHECK(joined.x == std::vector<double>{0, 10, 20});
  // Read whole, not in chunks: ascii, and a list among the point properties.
  dvs::PlyWriteOptions ascii;
  ascii.encoding = dvs::PlyEncoding::ascii;
  dvs::write_ply(dir.file("a.ply"), cloud, ascii);
  CHECK_FALSE(dvs::PlyPointReader::supports(dvs::MappedFile(dir.file("a.ply")).bytes()));
  CHECK(dvs::describe_cloud_file(dir.file("a.ply")) == dvs::describe_cloud(dvs::read_ply(dir.file("a.ply")), dir.file("a.ply")));
  const std::string listed = "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                             "property float z\nproperty list uchar float n\nend_header\n";
  CHECK_FALSE(dvs::PlyPointReader::supports(bytes_of(listed)));
  CHECK(error_message([&] { (void)dvs::PlyPointReader(bytes_of(listed), "l.ply"); }).find("read whole") != std::string::npos);
  // Truncated points: read_ply's error when the reader is made.
  const std::string raw = dvs::test::read_bytes(dir.file("c.ply"));
  const std::string cut = raw.substr(0, raw.size() - 5);
  const std::string want = error_message([&] { (void)dvs::parse_ply(bytes_of(cut), "cut.ply"); });
  CHECK(want.find("claims 3000 records") != std::string::npos);
  CHECK(error_message([&] { (void)dvs::PlyPointReader(bytes_of(cut), "cut.ply"); }) == want);
}

#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "cloud_test_util.hpp"
#include "dvs/io/cloud_chunk_reader.hpp"
#include "dvs/io/csv.hpp"
#include "dvs/io/csv_point_reader.hpp"
#include "dvs/io/read_cloud.hpp"
#include "dvs/io/semantic3d.hpp"
#include "dvs/io/write_cloud.hpp"
#include "io_test_util.hpp"

using dvs::test::error_message;

namespace {
dvs::PointCloud parse_text(const std::string& text, const dvs::CsvOptions& o = {}) { return dvs::parse_csv(text, "t.csv", o); }
}  // namespace

TEST_CASE("csv: delimiters are detected, runs of blanks are one, comments and CRLF skipped") {
  const std::vector<std::string> texts{"1,2,3\n4,5,6\n", "1;2;3\r\n4;5;6\r\n", "1\t2\t3\n4\t5\t6\n",
                                       "# comment\n  1    2 \t 3  \n\n# more\n4 5 6", "1 , 2 , 3\n4,5 ,6\n"};
  for (const auto& t : texts) {
    CAPTURE(t);
    const auto c = parse_text(t);
    CHECK(c.x == std::vector<double>{1, 4});
    CHECK(c.y == std::vector<double>{2, 5});
    CHECK(c.z == std::vector<double>{3, 6});
    CHECK(c.attributes.empty());
    CHECK_FALSE(c.has_labels());
  }
}

TEST_CASE("csv: header names map to coordinates, labels and attributes") {
  const auto c = parse_text("//X,Y,Z,Intensity,scalar_class,Nx\n512345.678,2,3,10,7,0.5\n-1e3,5,6,20,2,-0.25\n");
  CHECK(c.x == std::vector<double>{512345.678, -1000});
  CHECK(c.labels == std::vector<std::int32_t>{7, 2});
  REQUIRE(c.attributes.size() == 2);
  CHECK(c.attributes[0].name == "Intensity");
  CHECK(c.attributes[1].values == std::vector<float>{0.5f, -0.25f});
  // The search order prefers `class` over `label`.
  const auto d = parse_text("x y z label class\n1 2 3 4 5\n");
  CHECK(d.labels == std::vector<std::int32_t>{5});
  CHECK(d.find_attribute("label") != nullptr);
  dvs::CsvOptions o;
  o.label_field = "label";
  CHECK(parse_text("x y z label class\n1 2 3 4 5\n", o).labels == std::vector<std::int32_t>{4});
  // Defaults by count: 7 columns are Semantic3D / PTS (x y z intensity r g b); a PTS count line is skipped.
  const auto p = parse_text("2\n1 2 3 -1200 10 20 30\n4 5 6 300 40 50 60\n");
  REQUIRE(p.size() == 2);
  REQUIRE(p.find_attribute("green") != nullptr);
  CHECK(p.find_attribute("intensity")->values == std::vector<float>{-1200, 300});
  CHECK(p.find_attribute("green")->values == std::vector<float>{20, 50});
  const auto q = parse_text("1 2 3 4 5\n");
  CHECK(q.attributes.size() == 2);
  CHECK(q.attributes[1].name == "column_4");
}

TEST_CASE("csv: column specs, positional and by index") {
  dvs::CsvOptions o;
  o.columns = "x,y,z,label,skip";
  const auto c = parse_text("# Oakland style\n1 2 3 1400 2\n4 5 6 1004 2\n", o);
  CHECK(c.labels == std::vector<std::int32_t>{1400, 1004});
  CHECK(c.attributes.empty());
  o.columns = "label=0, z=1, x=3, y=4, echo=2";
  const auto d = parse_text("7,30,99,10,20\n", o);
  CHECK(d.labels == std::vector<std::int32_t>{7});
  CHECK(d.x == std::vector<double>{10});
  CHECK(d.z == std::vector<double>{30});
  REQUIRE(d.attributes.size() == 1);
  CHECK(d.attributes[0].name == "echo");
  // A spec also overrides a header line.
  o.columns = "a,x,y,z";
  const auto e = parse_text("p q r s\n9 1 2 3\n", o);
  CHECK(e.x == std::vector<double>{1});
  CHECK(e.find_attribute("a")->values == std::vector<float>{9});
}

TEST_CASE("csv: bad lines are errors with the line number") {
  CHECK(error_message([] { (void)parse_text("1 2 3\n4 5\n"); }).find("t.csv:2: expected 3 fields, found 2") == 0);
  CHECK(error_message([] { (void)parse_text("x,y,z\n1,2,3\n4,b,6\n"); }).find("t.csv:3: field 2 ('b') is not a number; expected coordinate y") == 0);
  CHECK(error_message([] { (void)parse_text("1 2 nan\n"); }).find("t.csv:1: non-finite coordinate z") == 0);
  CHECK(error_message([] { (void)parse_text("x y z class\n1 2 3 4.5\n"); }).find("t.csv:2: field 4 ('4.5') is not an integer label") == 0);
  CHECK(error_message([] { (void)parse_text("a b c\n1 2 3\n"); }).find("must include x, y and z") != std::string::npos);
  CHECK(error_message([] { (void)parse_text("# only comments\n\n"); }).find("no data lines") != std::string::npos);
  CHECK(error_message([] { (void)parse_text("x y z\n1 2 3 4\n"); }).find("t.csv:2: expected 3 fields as in the header, found 4") == 0);
  dvs::CsvOptions o;
  o.columns = "x,y,z,label,skip,more";
  CHECK(error_message([&] { (void)parse_text("1 2 3 4 5\n", o); }).find("column spec names 6 columns, the line has 5") != std::string::npos);
  o.columns = "x=0,y=1,z=banana";
  CHECK(error_message([&] { (void)parse_text("1 2 3\n", o); }).find("needs an index") != std::string::npos);
  // NaN attributes are fine (CloudCompare writes them for missing scalar values).
  CHECK(std::isnan(parse_text("x y z v\n1 2 3 nan\n").attributes[0].values[0]));
}

TEST_CASE("csv and txt: write/read round trips keep UTM doubles exactly") {
  dvs::test::TempDir dir;
  const auto cloud = dvs::test::utm_cloud(500, 3);
  for (const char* name : {"c.csv", "c.txt", "c.xyz", "c.pts"}) {
    CAPTURE(name);
    dvs::write_cloud(dir.file(name), cloud);
    const std::string raw = dvs::test::read_bytes(dir.file(name));
    CHECK(raw.substr(0, raw.find('\n')).find("intensity") != std::string::npos);
    dvs::test::check_same_cloud(cloud, dvs::read_cloud(dir.file(name)));
  }
}

TEST_CASE("semantic3d: txt + labels round trip; the label count must match") {
  dvs::test::TempDir dir;
  dvs::PointCloud c;
  c.push_back(512345.678, 2.5, -3);
  c.push_back(1, 2, 3);
  c.attributes = {{"intensity", {-1204, 33}}, {"red", {1, 2}}, {"green", {3, 4}}, {"blue", {5, 6}}};
  c.labels = {0, 8};
  dvs::write_semantic3d(dir.file("s.txt"), c, dir.file("s.labels"));
  CHECK(dvs::test::read_bytes(dir.file("s.labels")) == "0\n8\n");
  dvs::test::check_same_cloud(c, dvs::read_semantic3d(dir.file("s.txt"), dir.file("s.labels")));
  // read_cloud finds the .labels beside the .txt.
  dvs::test::check_same_cloud(c, dvs::read_cloud(dir.file("s.txt")));
  dvs::test::write_bytes(dir.file("s.labels"), "0\n8\n3\n");
  CHECK(error_message([&] { (void)dvs::read_cloud(dir.file("s.txt")); }).find("s.labels:3: more labels than the 2 points") != std::string::npos);
  dvs::test::write_bytes(dir.file("s.labels"), "0\n");
  CHECK(error_message([&] { (void)dvs::read_cloud(dir.file("s.txt")); }).find("found 1 labels for 2 points") != std::string::npos);
  dvs::test::write_bytes(dir.file("s.labels"), "0\nx\n");
  CHECK(error_message([&] { (void)dvs::read_cloud(dir.file("s.txt")); }).find("s.labels:2: expected one integer label") != std::string::npos);
}

TEST_CASE("read_cloud: the Oakland extension reads x y z label conf with the label column as labels") {
  dvs::test::TempDir dir;
  std::string text;
  for (int i = 0; i < 63; ++i) text += "#  1" + std::to_string(i) + " -- header line\n";
  text += "-16.97 -27.84 5.72 1400 2\n-17.09 -28 5.73 1203 2\n";
  dvs::test::write_bytes(dir.file("o.xyz_label_conf"), text);
  const auto c = dvs::read_cloud(dir.file("o.xyz_label_conf"));
  CHECK(c.x == std::vector<double>{-16.97, -17.09});
  CHECK(c.labels == std::vector<std::int32_t>{1400, 1203});
  CHECK(c.attributes.empty());
  CHECK(error_message([&] { (void)dvs::read_cloud(dir.file("o.unknown")); }).find("unknown point file extension") != std::string::npos);
}

TEST_CASE("CsvPointReader: chunks of any size give read_csv's points and errors; CloudChunkReader reads text") {
  dvs::test::TempDir dir;
  const std::string path = dir.file("c.csv");
  std::string text = "# a comment\n//X,Y,Z,intensity,class\n";
  for (int i = 0; i < 2500; ++i) {
    text += std::to_string(512345.678 + i) + "," + std::to_string(5403210.5 - 0.25 * i) + ",250.125," + std::to_string(i % 700) +
            "," + std::to_string(i % 9) + (i % 3 == 0 ? "\r\n" : "\n");
    if (i % 500 == 7) text += "\n# between\n";
  }
  dvs::test::write_bytes(path, text);
  const dvs::PointCloud whole = dvs::read_csv(path);
  REQUIRE(whole.size() == 2500);
  for (const dvs::index_t chunk_points : {1, 7, 1000, 2500, 5000}) {
    CAPTURE(chunk_points);
    dvs::test::check_same_cloud(dvs::test::read_in_chunks(dvs::CsvPointReader::open(path), chunk_points), whole);
  }
  // Through CloudChunkReader, as read_cloud reads the format (Oakland's columns by default).
  dvs::PointCloud chunk;
  dvs::CloudChunkReader any = dvs::CloudChunkReader::open(path);
  CHECK(any.read(chunk, 10) == 10);
  CHECK(any.bytes() == text.size());
  CHECK(any.bytes_read() > 0);
  CHECK(any.bytes_read() < any.bytes());
  const std::string oakland = dir.file("o.xyz_label_conf");
  dvs::test::write_bytes(oakland, "1.5 2.5 3.5 1004 0.9\n4 5 6 1200 0.1\n");
  dvs::CloudChunkReader o = dvs::CloudChunkReader::open(oakland);
  REQUIRE(o.read(chunk, 5) == 2);
  CHECK(chunk.labels == std::vector<std::int32_t>{1004, 1200});
  CHECK(chunk.attributes.empty());
  CHECK(o.read(chunk, 5) == 0);
  CHECK(o.position() == 2);

  // A bad line deep in the file: the same error as read_csv, when its chunk is read.
  std::string bad = text;
  bad.replace(bad.rfind("250.125"), 7, "2x0.125");
  const std::string bad_path = dir.file("bad.csv");
  dvs::test::write_bytes(bad_path, bad);
  const std::string expected = error_message([&] { dvs::read_csv(bad_path); });
  CHECK(expected.find("bad.csv:") != std::string::npos);
  CHECK(expected.find("is not a number; expected coordinate Z") != std::string::npos);
  dvs::CsvPointReader reader = dvs::CsvPointReader::open(bad_path);
  CHECK(reader.read(chunk, 2000) == 2000);
  CHECK(error_message([&] { reader.read(chunk, 1000); }) == expected);
  // Files chunks cannot serve.
  std::string why;
  dvs::test::write_bytes(dir.file("s.txt"), "1 2 3\n");
  dvs::test::write_bytes(dir.file("s.labels"), "1\n");
  CHECK_FALSE(dvs::CloudChunkReader::supports(dir.file("s.txt"), &why));
  CHECK(why.find("Semantic3D") != std::string::npos);
  dvs::ReadOptions no_labels;
  no_labels.find_labels = false;
  CHECK(dvs::CloudChunkReader::supports(dir.file("s.txt"), nullptr, no_labels));
}

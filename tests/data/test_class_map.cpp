#include <doctest/doctest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "data/helpers.hpp"
#include "dvs/data/class_map.hpp"

#if __has_include("dvs/synth/street_class.hpp")
#include "dvs/synth/street_class.hpp"
#include "support/temp_dir.hpp"
#include "support/skip.hpp"
#define DVS_TEST_HAVE_STREET_CLASS 1
#endif

using dvs::ClassMap;

TEST_CASE("ClassMap: every built-in map is well formed and has the documented class count") {
  const std::map<std::string, dvs::index_t> expected{{"oakland3d-5", 5},   {"semantickitti", 19}, {"scannet20", 20},
                                                     {"semantic3d", 8},    {"paris_lille3d", 9},  {"s3dis", 13},
                                                     {"synthetic_street", 9}};
  CHECK(ClassMap::builtin_names().size() == expected.size());
  for (const auto& name : ClassMap::builtin_names()) {
    CAPTURE(name);
    const ClassMap m = ClassMap::builtin(name);
    REQUIRE(expected.count(name) == 1);
    CHECK(m.num_classes() == expected.at(name));
    // Each class is reachable from some raw id and names are unique.
    for (dvs::index_t c = 0; c < m.num_classes(); ++c) {
      bool reached = false;
      for (const auto& e : m.entries()) reached |= e.class_index == c;
      CHECK(reached);
      CHECK(m.find(m.name(c)) == c);
    }
  }
  CHECK_THROWS_AS(ClassMap::builtin("no-such-map"), dvs::error);
}

TEST_CASE("ClassMap: unknown ids are ignored and apply() maps a label vector") {
  const ClassMap m = ClassMap::builtin("synthetic_street");
  const std::vector<std::int32_t> raw{0, 1, 9, 5, 10, -3, 123456};
  const auto classes = m.apply(raw);
  const std::vector<std::int32_t> want{-1, 0, 8, 4, -1, -1, -1};
  CHECK(classes == want);
  CHECK(m.name(8) == "vegetation");
  CHECK(m.name(4) == "trash_can");
  const ClassMap pl = ClassMap::builtin("paris_lille3d");
  CHECK(pl.names() == m.names());
  for (std::int32_t raw_id = -1; raw_id <= 10; ++raw_id) CHECK(pl.class_of(raw_id) == m.class_of(raw_id));
}

TEST_CASE("ClassMap: map_labels counts ignored and unknown ids, and the report says so") {
  const ClassMap m = ClassMap::builtin("oakland3d-5");
  CHECK(m.source() == "oakland3d-5");
  // 1200 ground, 1400 facade, 1000 and 1005 listed as ignored, 77 and 5 unknown to the map.
  const std::vector<std::int32_t> raw{1200, 1200, 77, 1004, 1000, 77, 1000, 1000, 5, 77, 1200, 1400, 1005, 77};
  const dvs::MappedLabels mapped = m.map_labels(raw);
  CHECK(mapped.classes == m.apply(raw));
  CHECK(mapped.classes == std::vector<std::int32_t>{0, 0, -1, 2, -1, -1, -1, -1, -1, -1, 0, 1, -1, -1});
  const dvs::LabelMapReport& r = mapped.report;
  CHECK(r.points == 14);
  CHECK(r.ignored == std::map<std::int32_t, dvs::index_t>{{1000, 3}, {1005, 1}});
  CHECK(r.unknown == std::map<std::int32_t, dvs::index_t>{{5, 1}, {77, 4}});
  CHECK(r.ignored_points() == 4);
  CHECK(r.unknown_points() == 5);
  CHECK(m.lists(1005));
  CHECK_FALSE(m.lists(77));
  // Unknown ids by decreasing count, each on its line; the ignored ones on one line.
  const std::vector<std::string> want{
      "a.ply: 4 points with ignored labels (id 1000: 3, id 1005: 1)",
      "a.ply: 4 points with label 77, not in the class map 'oakland3d-5', ignored",
      "a.ply: 1 point with label 5, not in the class map 'oakland3d-5', ignored"};
  CHECK(r.lines("a.ply", m.source()) == want);
  // Everything mapped: nothing to say.
  CHECK(m.map_labels(std::vector<std::int32_t>{1200, 1400}).report.lines("b.ply", "x").empty());

  // A map whose ids span more than the lookup table (binary search) counts the same way; a map
  // built in code has no source.
  const ClassMap wide({"a", "b"}, {dvs::Colour{1, 2, 3}, dvs::Colour{4, 5, 6}}, {{0, -1}, {3, 0}, {5000000, 1}});
  const dvs::MappedLabels w = wide.map_labels(std::vector<std::int32_t>{5000000, 0, 4, 4, 3, -7});
  CHECK(w.classes == std::vector<std::int32_t>{1, -1, -1, -1, 0, -1});
  CHECK(w.report.ignored == std::map<std::int32_t, dvs::index_t>{{0, 1}});
  CHECK(w.report.unknown == std::map<std::int32_t, dvs::index_t>{{-7, 1}, {4, 2}});
  CHECK(w.report.lines("", wide.source()) ==
        std::vector<std::string>{"1 point with ignored labels (id 0: 1)",
                                 "2 points with label 4, not in the class map, ignored",
                                 "1 point with label -7, not in the class map, ignored"});

  // Many unknown ids: the first max_ids by count, then one line for the rest; merge() adds up.
  dvs::LabelMapReport many;
  many.unknown = {{1, 5}, {2, 4}, {3, 3}, {4, 2}};
  dvs::LabelMapReport more;
  more.unknown = {{4, 7}};
  more.points = 7;
  many.merge(more);
  CHECK(many.points == 7);
  CHECK(many.lines("", "m", 2) == std::vector<std::string>{"9 points with label 4, not in the class map 'm', ignored",
                                                          "5 points with label 1, not in the class map 'm', ignored",
                                                          "7 points with 2 more labels not in the class map 'm', ignored"});

  // map_labels_reporting hands each line to the callback and returns the classes.
  std::vector<std::string> seen;
  const auto classes = dvs::map_labels_reporting(m, raw, "a.ply", [&](const std::string& line) { seen.push_back(line); });
  CHECK(classes == mapped.classes);
  CHECK(seen == want);
}

TEST_CASE("ClassMap::resolve: built-in names, files, and errors that list the built-in maps") {
  using dvs_test::error_message;
  CHECK(ClassMap::resolve("semantic3d").num_classes() == 8);
  const std::string list = ClassMap::builtin_list();
  CHECK(list.find("oakland3d-5, semantickitti") == 0);
  for (const auto& name : ClassMap::builtin_names()) CHECK(list.find(name) != std::string::npos);

  const std::string unknown = error_message([] { ClassMap::resolve("oakland"); });
  CHECK(unknown.find("'oakland' is neither a built-in class map (" + list + ") nor a file") != std::string::npos);
  const std::string missing = error_message([] { ClassMap::resolve("/nonexistent/dir/map.csv"); });
  CHECK(missing.find("class map file '/nonexistent/dir/map.csv' does not exist (built-in maps: " + list + ")") !=
        std::string::npos);
  CHECK(error_message([] { ClassMap::resolve("maps.csv"); }).find("does not exist") != std::string::npos);
  CHECK(error_message([] { ClassMap::builtin("no-such-map"); }).find("(built-in maps: " + list + ")") != std::string::npos);

  const dvs::test::TempDir dir("classmap");
  const std::string path = dir.file("resolve_map.csv");
  { std::ofstream(path) << "7,0,road\n8,1,tree\n"; }
  const ClassMap file = ClassMap::resolve(path);
  CHECK(file.num_classes() == 2);
  CHECK(file.source() == path);  // reports name the file
}

#ifdef DVS_TEST_HAVE_STREET_CLASS
TEST_CASE("ClassMap: synthetic_street agrees with the street generator's ids, names and colours") {
  const ClassMap m = ClassMap::builtin("synthetic_street");
  CHECK(m.class_of(0) == -1);
  for (std::int32_t id = 1; id <= dvs::street_class_count; ++id) {
    const auto c = m.class_of(id);
    REQUIRE(c >= 0);
    CHECK(m.name(c) == std::string(dvs::street_classes[static_cast<std::size_t>(id)].name));
    CHECK(m.colour(c) == dvs::street_classes[static_cast<std::size_t>(id)].colour);
  }
}
#endif

TEST_CASE("ClassMap: ScanNet-20 and S3DIS keep their benchmark order") {
  const ClassMap s = ClassMap::builtin("scannet20");
  const std::vector<int> nyu{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 14, 16, 24, 28, 33, 34, 36, 39};
  for (std::size_t c = 0; c < nyu.size(); ++c) CHECK(s.class_of(nyu[c]) == static_cast<std::int32_t>(c));
  int ignored = 0;
  for (int id = 0; id <= 40; ++id) ignored += s.class_of(id) == -1 ? 1 : 0;
  CHECK(ignored == 41 - 20);
  CHECK(s.name(s.class_of(24)) == "refrigerator");
  const ClassMap d = ClassMap::builtin("s3dis");
  CHECK(d.name(0) == "ceiling");
  CHECK(d.name(12) == "clutter");
  const ClassMap s3 = ClassMap::builtin("semantic3d");
  CHECK(s3.class_of(0) == -1);
  CHECK(s3.name(s3.class_of(8)) == "cars");
}

TEST_CASE("ClassMap: CSV round trip keeps ids, classes, names and colours") {
  for (const auto& name : ClassMap::builtin_names()) {
    CAPTURE(name);
    const ClassMap m = ClassMap::builtin(name);
    const ClassMap back = ClassMap::parse(m.to_csv(), "round-trip");
    REQUIRE(back.num_classes() == m.num_classes());
    REQUIRE(back.entries().size() == m.entries().size());
    for (std::size_t i = 0; i < m.entries().size(); ++i) {
      CHECK(back.entries()[i].raw_id == m.entries()[i].raw_id);
      CHECK(back.entries()[i].class_index == m.entries()[i].class_index);
    }
    for (dvs::index_t c = 0; c < m.num_classes(); ++c) {
      CHECK(back.name(c) == m.name(c));
      CHECK(back.colour(c) == m.colour(c));
      CHECK(back.asprs_code(c) == m.asprs_code(c));
    }
  }
  const dvs::test::TempDir dir("classmap");
  ClassMap::builtin("semantickitti").save(dir.file("class_map.csv"));
  const ClassMap loaded = ClassMap::load(dir.file("class_map.csv"));
  CHECK(loaded.class_of(252) == loaded.find("car"));
}

TEST_CASE("ClassMap: header-less files, comments and the fine_id,class_index,class_name form") {
  const ClassMap a = ClassMap::parse("# comment\n\n7,0,road,1,2,3\n8,1,tree,4,5,6\n9,-1,ignore\n", "a.csv");
  CHECK(a.num_classes() == 2);
  CHECK(a.class_of(8) == 1);
  CHECK(a.class_of(9) == -1);
  CHECK(a.colour(1) == dvs::Colour{4, 5, 6});
  const ClassMap b = ClassMap::parse("fine_id,class_index,class_name\n5,1,b\n4,0,a\n6,0,a\n", "b.csv");
  CHECK(b.num_classes() == 2);
  CHECK(b.class_of(6) == 0);
  CHECK(b.colour(0) == ClassMap::palette(0));  // no colour column: the palette
  // Columns found by name in any order.
  const ClassMap c = ClassMap::parse("name,r,g,b,class_index,raw_id\nx,9,8,7,0,42\n", "c.csv");
  CHECK(c.class_of(42) == 0);
  CHECK(c.colour(0) == dvs::Colour{9, 8, 7});
}

TEST_CASE("ClassMap: file errors name the file, the line and what was expected") {
  using dvs_test::error_message;
  const auto parse = [](const char* text) { return [text] { ClassMap::parse(text, "m.csv"); }; };
  CHECK(error_message(parse("raw_id,class_index,name\n1,0,a\n1,0,a\n")).find("m.csv:3: raw id 1 already listed on line 2") !=
        std::string::npos);
  CHECK(error_message(parse("1,0,a\n2,1,b\n3,0,c\n")).find("m.csv:3: class 0 is named 'c'") != std::string::npos);
  CHECK(error_message(parse("1,0,a\n2,2,c\n3,0,a\n"))
            .find("m.csv:2: class 1 never occurs, but this line uses class 2 (class indices must run 0..Nc-1") !=
        std::string::npos);
  CHECK(error_message(parse("raw_id,class_index,name,r,g\n1,0,a,1,2\n")).find("m.csv:1: header names some but not all") !=
        std::string::npos);
  CHECK(error_message(parse("1,0,a,1,2\n")).find("m.csv:1: expected a colour component in 0..255, got ''") !=
        std::string::npos);
  // A file without a single class is refused, naming the file (an empty or all-ignored map
  // would train nothing and score nothing).
  CHECK(error_message(parse("")).find("m.csv: lists no raw id with a class") == 0);
  CHECK(error_message(parse("# only comments\nraw_id,class_index,name\n0,-1,ignore\n")).find("m.csv: lists no raw id with a class") ==
        0);
  CHECK(error_message(parse("1,0,a,300,0,0\n")).find("m.csv:1: expected a colour component") != std::string::npos);
  CHECK(error_message(parse("1,0,a\nx1,0,a\n")).find("m.csv:2: expected an integer raw id") != std::string::npos);
  CHECK(error_message(parse("1,-2,a\n")).find("m.csv:1: expected a class index") != std::string::npos);
  CHECK(error_message(parse("1,0\n")).find("m.csv:1: expected at least 3") != std::string::npos);
  CHECK(error_message(parse("id,name\n1,a\n")).find("m.csv:1: header must name") != std::string::npos);
  CHECK(error_message(parse("1,0,\n")).find("m.csv:1: class 0 needs a name") != std::string::npos);
  CHECK(error_message(parse("raw_id,class_index,name,r,g,b\n1,0,a,1,2,3\n2,0,a,3,2,1\n")).find("m.csv:3:") !=
        std::string::npos);
  CHECK(error_message([] { ClassMap::load("/nonexistent/dir/map.csv"); }).find("/nonexistent/dir/map.csv") !=
        std::string::npos);
}

TEST_CASE("ClassMap: oakland3d-5 agrees id for id with the dataset's classmap-5.csv" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(dir);
  const std::string path = dir + "/oakland3d/classmap-5.csv";
  const ClassMap file = ClassMap::load(path);
  const ClassMap builtin = ClassMap::builtin("oakland3d-5");
  REQUIRE(file.num_classes() == builtin.num_classes());
  CHECK(file.entries().size() == builtin.entries().size());
  for (const auto& e : file.entries()) {
    CAPTURE(e.raw_id);
    CHECK(builtin.class_of(e.raw_id) == e.class_index);
    if (e.class_index >= 0) CHECK(builtin.name(e.class_index) == file.name(e.class_index));
  }
}

TEST_CASE("ClassMap: semantickitti agrees with the learning_map table of the dataset README" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(dir);
  std::ifstream in(dir + "/semantickitti/README.md");
  REQUIRE(in);
  const ClassMap m = ClassMap::builtin("semantickitti");
  std::string line;
  int rows = 0;
  while (std::getline(in, line)) {
    // Rows of the form "| 252 | moving-car | 1 |".
    int raw = 0, train = 0;
    char name[64] = {};
    if (std::sscanf(line.c_str(), "| %d | %63[^|]| %d |", &raw, name, &train) != 3) continue;
    CAPTURE(line);
    CHECK(m.class_of(raw) == train - 1);  // training id 0 is ignored (-1)
    ++rows;
  }
  CHECK(rows == 34);
}

TEST_CASE("ClassMap: ASPRS codes, standard where one fits, distinct user codes from 64 otherwise") {
  using dvs::test::error_message;
  const ClassMap oak = ClassMap::builtin("oakland3d-5");
  CHECK(oak.asprs_codes() == std::vector<std::uint8_t>{2, 6, 5, 15, 14});
  const ClassMap street = ClassMap::builtin("paris_lille3d");
  CHECK(street.asprs_code(street.find("ground")) == 2);
  CHECK(street.asprs_code(street.find("building")) == 6);
  CHECK(street.asprs_code(street.find("vegetation")) == 5);
  CHECK(street.asprs_code(street.find("bollard")) == 64);  // the first class without a standard code
  CHECK(street.asprs_code(street.find("car")) == 68);
  const ClassMap kitti = ClassMap::builtin("semantickitti");
  CHECK(kitti.asprs_code(kitti.find("road")) == 11);
  CHECK(kitti.asprs_code(kitti.find("terrain")) == 2);
  CHECK(kitti.asprs_code(kitti.find("car")) == 64);
  const ClassMap s3d = ClassMap::builtin("semantic3d");
  CHECK(s3d.asprs_codes() == std::vector<std::uint8_t>{11, 2, 5, 3, 6, 64, 65, 66});
  for (const auto& name : ClassMap::builtin_names()) {
    CAPTURE(name);
    const auto codes = ClassMap::builtin(name).asprs_codes();
    CHECK(std::set<std::uint8_t>(codes.begin(), codes.end()).size() == codes.size());
  }

  // A CSV column gives codes; classes without one get the lowest unused from 64 up.
  const ClassMap m = ClassMap::parse("raw_id,class_index,name,asprs\n1,0,ground,2\n2,1,car,\n3,1,car,\n4,2,sign,64\n5,3,wire,14\n",
                                     "m.csv");
  CHECK(m.asprs_codes() == std::vector<std::uint8_t>{2, 65, 64, 14});
  CHECK(ClassMap::parse(m.to_csv(), "again").asprs_codes() == m.asprs_codes());
  CHECK(error_message([] { (void)ClassMap::parse("raw_id,class_index,name,asprs\n1,0,ground,256\n", "m.csv"); })
            .find("m.csv:2: expected an ASPRS code in 0..255, got '256'") != std::string::npos);
  CHECK(error_message([] { (void)ClassMap::parse("raw_id,class_index,name,asprs\n1,0,ground,2\n2,0,ground,3\n", "m.csv"); })
            .find("m.csv:3: class 0 has ASPRS code 2 on an earlier line") != std::string::npos);

  // A checkpoint without codes: class c -> 64 + c; past 255 the rest are 1 (unclassified).
  CHECK(dvs::complete_asprs_codes({}, 3) == std::vector<std::uint8_t>{64, 65, 66});
  const auto many = dvs::complete_asprs_codes({}, 200);
  CHECK(many[191] == 255);
  CHECK(many[192] == 1);
  CHECK(error_message([] { (void)dvs::complete_asprs_codes({2, 3}, 3); }).find("2 ASPRS codes for 3 classes") !=
        std::string::npos);
}

TEST_CASE("model_asprs_codes: stored codes, else the named map's, else the built-in map of the same names, else 64 + c") {
  const ClassMap oak = ClassMap::builtin("oakland3d-5");
  const ClassMap street = ClassMap::builtin("synthetic_street");
  CHECK(dvs::model_asprs_codes({3, 4, 5, 6, 7}, oak.names(), 5, &street) == std::vector<std::uint8_t>{3, 4, 5, 6, 7});
  CHECK(dvs::model_asprs_codes({}, {"a", "b", "c", "d", "e"}, 5, &oak) == oak.asprs_codes());
  CHECK(dvs::model_asprs_codes({}, oak.names(), 5, nullptr) == oak.asprs_codes());
  CHECK(dvs::model_asprs_codes({}, {"a", "b"}, 2, nullptr) == std::vector<std::uint8_t>{64, 65});
  CHECK(dvs::model_asprs_codes({}, {}, 2, &oak) == std::vector<std::uint8_t>{64, 65});  // a map of another class count
}

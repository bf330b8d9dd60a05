// The classified PLY files write_ply makes, read by the programs users open them with: CloudCompare
// (command-line mode under xvfb-run, exporting ASCII with a header) and Open3D (Debian's
// python3-open3d). Each check reads back the class colours, and the class and confidence fields.
// A program that is not installed makes its test case skip (support/skip.hpp: exit 77, which
// ctest reports as skipped; scripts/install-deps.sh --with-viewers installs them, CI does).
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "dvs/io/ply.hpp"
#include "io/io_test_util.hpp"
#include "support/skip.hpp"

namespace {

/// Skips the rest of a test case, visibly, when `why` is not empty.
#define DVS_SKIP_UNLESS(why)                                        \
  if (const std::string reason = (why); !reason.empty()) DVS_SKIP_WITHOUT_TOOL(reason)

std::string quoted(const std::string& s) { return "'" + s + "'"; }

int shell(const std::string& command) { return std::system(command.c_str()); }

bool on_path(const std::string& program) { return shell("command -v " + program + " > /dev/null 2>&1") == 0; }

using Rgb = std::array<int, 3>;
const Rgb class_colours[] = {{200, 30, 40}, {10, 160, 60}, {250, 220, 5}, {0, 90, 255}, {128, 128, 128}};

/// 30 points on a grid, class i % 5 with its colour, confidence (i + 1) / 32.
dvs::PointCloud classified_cloud() {
  dvs::PointCloud c;
  std::vector<float> red, green, blue, confidence;
  for (int i = 0; i < 30; ++i) {
    c.push_back(0.5 * (i % 6), 0.25 * (i / 6), 0.125 * (i % 3));
    const auto k = static_cast<std::size_t>(i % 5);
    c.labels.push_back(static_cast<std::int32_t>(k));
    red.push_back(class_colours[k][0]);
    green.push_back(class_colours[k][1]);
    blue.push_back(class_colours[k][2]);
    confidence.push_back(static_cast<float>(i + 1) / 32.0f);
  }
  c.set_attribute("red", red);
  c.set_attribute("green", green);
  c.set_attribute("blue", blue);
  c.set_attribute("confidence", confidence);
  return c;
}

/// A table of numbers with named columns (a CloudCompare ASC export or our Open3D script's output).
struct Table {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
  int column(const std::string& name) const {
    for (std::size_t k = 0; k < columns.size(); ++k)
      if (columns[k] == name) return static_cast<int>(k);
    return -1;
  }
};

/// Reads a header line (after an optional "//") of blank-separated names, then rows of numbers.
Table read_table(const std::string& path) {
  Table t;
  std::ifstream in(path);
  std::string line;
  REQUIRE(std::getline(in, line));
  if (line.rfind("//", 0) == 0) line = line.substr(2);
  std::istringstream names(line);
  for (std::string n; names >> n;) t.columns.push_back(n);
  while (std::getline(in, line)) {
    std::istringstream values(line);
    std::vector<double> row;
    for (double v; values >> v;) row.push_back(v);
    if (row.empty()) continue;
    REQUIRE(row.size() == t.columns.size());
    t.rows.push_back(row);
  }
  return t;
}

/// The point of `cloud` at (x, y, z), found by coordinates (exports may reorder points).
std::size_t point_at(const dvs::PointCloud& cloud, double x, double y, double z) {
  for (std::size_t i = 0; i < cloud.x.size(); ++i)
    if (std::abs(cloud.x[i] - x) < 1e-6 && std::abs(cloud.y[i] - y) < 1e-6 && std::abs(cloud.z[i] - z) < 1e-6) return i;
  FAIL("no point at " << x << " " << y << " " << z);
  return 0;
}

/// Runs CloudCompare on `ply` (in its own folder) and reads the one ASC file it exports.
Table cloudcompare_export(const dvs::test::TempDir& dir, const std::string& ply) {
  const std::string log = dir.file("cloudcompare.log");
  const int rc = shell("cd " + quoted(dir.file("")) + " && timeout 120 xvfb-run -a CloudCompare -SILENT -NO_TIMESTAMP -O " +
                       quoted(ply) + " -C_EXPORT_FMT ASC -ADD_HEADER -SAVE_CLOUDS > " + quoted(log) + " 2>&1");
  INFO("CloudCompare's output: " << dvs::test::read_bytes(log));
  REQUIRE(rc == 0);
  std::vector<std::string> exports;
  for (const auto& f : dir.files())
    if (f.size() > 4 && f.substr(f.size() - 4) == ".asc") exports.push_back(f);
  REQUIRE(exports.size() == 1);
  Table t = read_table(dir.file(exports[0]));
  std::remove(dir.file(exports[0]).c_str());
  return t;
}

void check_colours(const Table& t, const dvs::PointCloud& cloud, const std::string& r, const std::string& g,
                   const std::string& b, double scale) {
  const int x = t.column("X") >= 0 ? t.column("X") : t.column("x");
  const int cr = t.column(r), cg = t.column(g), cb = t.column(b);
  REQUIRE(x >= 0);
  REQUIRE(cr >= 0);
  REQUIRE(cg >= 0);
  REQUIRE(cb >= 0);
  REQUIRE(t.rows.size() == cloud.x.size());
  for (const auto& row : t.rows) {
    const std::size_t i = point_at(cloud, row[static_cast<std::size_t>(x)], row[static_cast<std::size_t>(x) + 1],
                                   row[static_cast<std::size_t>(x) + 2]);
    const Rgb want = class_colours[static_cast<std::size_t>(cloud.labels[i])];
    CAPTURE(i);
    CHECK(std::lround(row[static_cast<std::size_t>(cr)] * scale) == want[0]);
    CHECK(std::lround(row[static_cast<std::size_t>(cg)] * scale) == want[1]);
    CHECK(std::lround(row[static_cast<std::size_t>(cb)] * scale) == want[2]);
  }
}

/// The class and confidence columns of `t` against the cloud's, point by point (by position).
void check_class_and_confidence(const Table& t, const dvs::PointCloud& cloud, const std::string& class_column,
                                const std::string& confidence_column) {
  const int x = t.column("X") >= 0 ? t.column("X") : t.column("x");
  const int cls = t.column(class_column), conf = t.column(confidence_column);
  REQUIRE(cls >= 0);
  REQUIRE(conf >= 0);
  for (const auto& row : t.rows) {
    const std::size_t i = point_at(cloud, row[static_cast<std::size_t>(x)], row[static_cast<std::size_t>(x) + 1],
                                   row[static_cast<std::size_t>(x) + 2]);
    CAPTURE(i);
    CHECK(row[static_cast<std::size_t>(cls)] == cloud.labels[i]);
    CHECK(row[static_cast<std::size_t>(conf)] == doctest::Approx(cloud.find_attribute("confidence")->values[i]).epsilon(1e-6));
  }
}

/// A python3 that imports open3d (Debian's is /usr/bin/python3; a PATH python3 may be another).
std::string python_with_open3d() {
  for (const std::string python : {"/usr/bin/python3", "python3"})
    if (shell(python + " -c 'import open3d' > /dev/null 2>&1") == 0) return python;
  return {};
}

/// Writes classified_cloud() as dir/classified.ply, binary then ascii, and runs `check` on each.
void in_both_encodings(const std::function<void(const dvs::test::TempDir&, dvs::PlyWriteOptions&)>& check) {
  const dvs::PointCloud cloud = classified_cloud();
  for (auto enc : {dvs::PlyEncoding::binary_little_endian, dvs::PlyEncoding::ascii}) {
    CAPTURE(static_cast<int>(enc));
    dvs::test::TempDir dir;
    dvs::PlyWriteOptions o;
    o.encoding = enc;
    dvs::write_ply(dir.file("classified.ply"), cloud, o);
    check(dir, o);
  }
}

}  // namespace

TEST_CASE("CloudCompare shows the class colours of write_ply's files and loads class and confidence") {
  DVS_SKIP_UNLESS(!on_path("CloudCompare") || !on_path("xvfb-run")
                      ? "CloudCompare or xvfb-run is not installed (scripts/install-deps.sh --with-viewers); "
                        "the CloudCompare checks did not run"
                      : "");
  const dvs::PointCloud cloud = classified_cloud();
  in_both_encodings([&](const dvs::test::TempDir& dir, dvs::PlyWriteOptions& o) {
    // As `dvs classify --colour` writes it: CloudCompare's command-line mode loads the colours.
    check_colours(cloudcompare_export(dir, "classified.ply"), cloud, "R", "G", "B", 1.0);
    // With CloudCompare's scalar_ names it loads the class and confidence as scalar fields too.
    o.scalar_prefix = "scalar_";
    dvs::write_ply(dir.file("scalar.ply"), cloud, o);
    const Table t = cloudcompare_export(dir, "scalar.ply");
    check_colours(t, cloud, "R", "G", "B", 1.0);
    check_class_and_confidence(t, cloud, "class", "confidence");
  });
}

TEST_CASE("Open3D reads the class colours, the class and the confidence of write_ply's files") {
  const std::string python = python_with_open3d();
  DVS_SKIP_UNLESS(python.empty() ? "no python3 imports open3d (python3-open3d; scripts/install-deps.sh --with-viewers); "
                                   "the Open3D checks did not run"
                                 : "");
  const dvs::PointCloud cloud = classified_cloud();
  in_both_encodings([&](const dvs::test::TempDir& dir, dvs::PlyWriteOptions&) {
    // The legacy reader gives colours in 0-1 (uchar / 255); the tensor reader keeps every
    // property with its type, so `class` must come back as an integer and `confidence` as float.
    const std::string script =
        "import sys, open3d as o3d\n"
        "ply, out = sys.argv[1], sys.argv[2]\n"
        "legacy = o3d.io.read_point_cloud(ply)\n"
        "t = o3d.t.io.read_point_cloud(ply)\n"
        "cls, conf = t.point['class'], t.point['confidence']\n"
        "assert str(cls.dtype) == 'UInt8', cls.dtype\n"
        "assert str(conf.dtype) == 'Float32', conf.dtype\n"
        "with open(out, 'w') as f:\n"
        "    f.write('x y z r g b class confidence\\n')\n"
        "    for p, c, k, q in zip(legacy.points, legacy.colors, cls.numpy().ravel(), conf.numpy().ravel()):\n"
        "        f.write('%r %r %r %r %r %r %d %r\\n' % (p[0], p[1], p[2], c[0], c[1], c[2], k, float(q)))\n";
    std::ofstream(dir.file("read.py")) << script;
    const std::string log = dir.file("open3d.log");
    const int rc = shell(python + " " + quoted(dir.file("read.py")) + " " + quoted(dir.file("classified.ply")) + " " +
                         quoted(dir.file("open3d.txt")) + " > " + quoted(log) + " 2>&1");
    INFO("Open3D's output: " << dvs::test::read_bytes(log));
    REQUIRE(rc == 0);
    const Table t = read_table(dir.file("open3d.txt"));
    check_colours(t, cloud, "r", "g", "b", 255.0);
    check_class_and_confidence(t, cloud, "class", "confidence");
  });
}

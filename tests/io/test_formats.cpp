#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "cloud_test_util.hpp"
#include "dvs/io/kitti.hpp"
#include "dvs/io/npy_cloud.hpp"
#include "dvs/io/read_cloud.hpp"
#include "dvs/io/write_cloud.hpp"
#include "io_test_util.hpp"

using dvs::test::error_message;

TEST_CASE("kitti: bin + label round trip keeps semantic and instance ids") {
  dvs::test::TempDir dir;
  dvs::PointCloud c;
  c.push_back(1.5, -2.25, 0.125);
  c.push_back(40.0f, 0.1f, -1.7f);
  c.attributes = {{"remission", {0.25f, 0.99f}}, {"instance", {0, 65535}}};
  c.labels = {10, 252};
  dvs::write_kitti(dir.file("000000.bin"), c, dir.file("000000.label"));
  const std::string labels = dvs::test::read_bytes(dir.file("000000.label"));
  REQUIRE(labels.size() == 8);
  CHECK(labels.substr(4) == std::string("\xFC\x00\xFF\xFF", 4));
  dvs::test::check_same_cloud(c, dvs::read_kitti(dir.file("000000.bin"), dir.file("000000.label")));
  dvs::test::check_same_cloud(c, dvs::read_cloud(dir.file("000000.bin")));
  const auto unlabelled = dvs::read_kitti(dir.file("000000.bin"));
  CHECK_FALSE(unlabelled.has_labels());
  CHECK(unlabelled.attributes.size() == 1);
  // Bad sizes.
  dvs::test::write_bytes(dir.file("bad.bin"), std::string(17, '\0'));
  CHECK(error_message([&] { (void)dvs::read_kitti(dir.file("bad.bin")); }).find("bad.bin: byte 16: file size 17 is not a multiple of 16") != std::string::npos);
  dvs::test::write_bytes(dir.file("short.label"), std::string(4, '\0'));
  CHECK(error_message([&] { (void)dvs::read_kitti(dir.file("000000.bin"), dir.file("short.label")); }).find("expected 8 bytes") != std::string::npos);
  c.labels[0] = 70000;
  CHECK(error_message([&] { dvs::write_kitti(dir.file("x.bin"), c, dir.file("x.label")); }).find("outside 0..65535") != std::string::npos);
  std::string nan_scan(16, '\0');
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(nan_scan.data() + 4, &nan, 4);
  dvs::test::write_bytes(dir.file("nan.bin"), nan_scan);
  CHECK(error_message([&] { (void)dvs::read_kitti(dir.file("nan.bin")); }).find("non-finite coordinate") != std::string::npos);
}

TEST_CASE("npy clouds: (N,6) points + (N,) labels, ScanNet naming found by read_cloud") {
  dvs::test::TempDir dir;
  const std::vector<float> vert{1, 2, 3, 10, 20, 30, 4, 5, 6, 40, 50, 60};
  const std::vector<std::int32_t> sem{5, 39};
  dvs::write_npy(dir.file("scene_vert.npy"), std::span<const float>(vert), {2, 6});
  dvs::write_npy(dir.file("scene_sem_label.npy"), std::span<const std::int32_t>(sem), {2});
  const auto c = dvs::read_cloud(dir.file("scene_vert.npy"));
  CHECK(c.x == std::vector<double>{1, 4});
  CHECK(c.z == std::vector<double>{3, 6});
  CHECK(c.labels == sem);
  REQUIRE(c.attributes.size() == 3);
  CHECK(c.attributes[1].name == "green");
  CHECK(c.attributes[1].values == std::vector<float>{20, 50});
  dvs::write_npy(dir.file("bad_label.npy"), std::span<const std::int32_t>(sem), {1, 2});
  CHECK(error_message([&] { (void)dvs::read_npy_cloud(dir.file("scene_vert.npy"), dir.file("bad_label.npy")); })
            .find("expected a label array of shape (2)") != std::string::npos);
  dvs::write_npy(dir.file("flat.npy"), std::span<const float>(vert), {12});
  CHECK(error_message([&] { (void)dvs::read_npy_cloud(dir.file("flat.npy")); }).find("shape (N, K) with K >= 3") != std::string::npos);
}

TEST_CASE("write_cloud: every writable extension round trips through read_cloud") {
  dvs::test::TempDir dir;
  const auto utm = dvs::test::utm_cloud(200, 9);
  for (const char* name : {"a.ply", "a.csv", "a.xyz"}) {
    CAPTURE(name);
    dvs::write_cloud(dir.file(name), utm);
    dvs::test::check_same_cloud(utm, dvs::read_cloud(dir.file(name)));
  }
  dvs::WriteOptions ascii;
  ascii.ascii = true;
  dvs::write_cloud(dir.file("b.ply"), utm, ascii);
  CHECK(dvs::test::read_bytes(dir.file("b.ply")).find("format ascii 1.0") != std::string::npos);
  dvs::test::check_same_cloud(utm, dvs::read_cloud(dir.file("b.ply")));
  const auto grid = dvs::test::mm_grid_cloud(200, 9, true);
  dvs::write_cloud(dir.file("a.las"), grid);
  dvs::test::check_same_cloud(grid, dvs::read_cloud(dir.file("a.las")));
  CHECK(error_message([&] { dvs::write_cloud(dir.file("a.npy"), grid); }).find("cannot write this extension") != std::string::npos);
  CHECK(error_message([&] { (void)dvs::read_cloud(dir.file("missing.laz")); }).find("missing.laz: cannot open") != std::string::npos);
  const auto before = dir.files().size();
  CHECK(error_message([&] { dvs::write_cloud(dir.file("no-folder/a.ply"), grid); }).find("cannot create a temporary file") != std::string::npos);
  CHECK(dir.files().size() == before);
}

// Real scans under $DVS_DATA_DIR: counts and label histograms as their READMEs and stats give them.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "dvs/io/read_cloud.hpp"
#include "io_test_util.hpp"
#include "support/error_message.hpp"

namespace {

std::map<std::int32_t, std::int64_t> histogram(const std::vector<std::int32_t>& labels) {
  std::map<std::int32_t, std::int64_t> h;
  for (auto l : labels) ++h[l];
  return h;
}

/// The non-zero rows "  <id> -- <name> -- <count>" of an Oakland .stats file, and its total.
std::map<std::int32_t, std::int64_t> oakland_stats(const std::string& path, std::int64_t& total) {
  std::ifstream in(path);
  REQUIRE(in.good());
  std::map<std::int32_t, std::int64_t> h;
  std::string line;
  total = -1;
  while (std::getline(in, line)) {
    const auto a = line.find(" -- ");
    if (a == std::string::npos) continue;
    const auto b = line.rfind(" -- ");
    const std::string head = line.substr(0, a);
    const std::int64_t count = std::stoll(line.substr(b + 4));
    if (head.find("Total") != std::string::npos) total = count;
    else if (a != b && count > 0) h[std::stoi(head)] = count;
  }
  return h;
}

}  // namespace

TEST_CASE("real data: Oakland 3-D part2 files match their .stats histograms" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const std::vector<std::string> parts{"ac", "ad", "ae", "ag", "ah", "ai", "aj", "ak", "al", "ao"};
  std::int64_t all = 0;
  for (const auto& part : parts) {
    CAPTURE(part);
    const std::string base = data + "/oakland3d/oakland_part2_" + part;
    const auto cloud = dvs::read_cloud(base + ".xyz_label_conf");
    std::int64_t total = 0;
    const auto expected = oakland_stats(data + "/oakland3d/stats/oakland_part2_" + part + ".stats", total);
    CHECK(cloud.size() == total);
    CHECK(cloud.size() == (part == "ah" ? 99998 : 100000));
    CHECK(histogram(cloud.labels) == expected);
    CHECK(cloud.attributes.empty());
    all += cloud.size();
  }
  CHECK(all == 999998);
}

TEST_CASE("real data: SemanticKITTI sequence 00 scans and labels" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const std::string seq = data + "/semantickitti/sequences/00/";
  const std::int64_t counts[3] = {124668, 124605, 124478};
  for (int f = 0; f < 3; ++f) {
    CAPTURE(f);
    const auto cloud = dvs::read_cloud(seq + "velodyne/00000" + std::to_string(f) + ".bin");
    CHECK(cloud.size() == counts[f]);
    REQUIRE(cloud.has_labels());
    const auto* remission = cloud.find_attribute("remission");
    REQUIRE(remission != nullptr);
    CHECK(*std::min_element(remission->values.begin(), remission->values.end()) >= 0.0f);
    CHECK(*std::max_element(remission->values.begin(), remission->values.end()) < 1.0f);
    const auto h = histogram(cloud.labels);
    CHECK(h.rbegin()->first <= 259);  // raw SemanticKITTI ids stop at 259
    if (f == 0) {
      const std::map<std::int32_t, std::int64_t> expected{{0, 2184},   {1, 4},      {10, 4234}, {40, 34228}, {44, 3268},
                                                          {48, 26360}, {50, 18268}, {51, 370},  {52, 1471},  {60, 1053},
                                                          {70, 27123}, {71, 1192},  {72, 2964}, {80, 532},   {81, 102},
                                                          {99, 1227},  {255, 88}};
      CHECK(h == expected);
      const auto* instance = cloud.find_attribute("instance");
      REQUIRE(instance != nullptr);
      CHECK(*std::max_element(instance->values.begin(), instance->values.end()) > 0.0f);
    }
  }
}

TEST_CASE("real data: ScanNet VoteNet npy scans and full vertices" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const std::vector<std::string> scans{"0000_00", "0000_01", "0000_02", "0001_00", "0001_01", "0002_00",
                                       "0002_01", "0003_00", "0003_01", "0003_02", "0004_00", "0005_00",
                                       "0005_01", "0006_00", "0006_01", "0006_02", "0007_00"};
  for (const auto& s : scans) {
    CAPTURE(s);
    const auto cloud = dvs::read_cloud(data + "/scannet/votenet_50k/scene" + s + "_vert.npy");
    CHECK(cloud.size() == 50000);
    REQUIRE(cloud.labels.size() == 50000);
    CHECK(*std::max_element(cloud.labels.begin(), cloud.labels.end()) <= 40);
    CHECK(*std::min_element(cloud.labels.begin(), cloud.labels.end()) >= 0);
    REQUIRE(cloud.find_attribute("red") != nullptr);
    if (s == "0000_00") {
      const auto h = histogram(cloud.labels);
      CHECK(h.size() == 24);
      CHECK(h.at(0) == 2698);
    }
  }
  const auto full = dvs::read_scannet(data + "/scannet/full_vertices/scene0000_00_vert_all.npy",
                                      data + "/scannet/full_vertices/scene0000_00_sem_label_all.npy");
  CHECK(full.size() == 81369);
  const std::map<std::int32_t, std::int64_t> expected{
      {0, 4357},  {1, 13899}, {2, 10234}, {3, 9809},  {4, 2954},  {6, 5099},  {7, 4479},  {8, 1414},
      {9, 824},   {12, 462},  {14, 1897}, {15, 4173}, {16, 5519}, {18, 269},  {19, 151},  {22, 2509},
      {24, 1404}, {25, 521},  {32, 558},  {33, 454},  {34, 362},  {38, 2049}, {39, 642},  {40, 7330}};
  CHECK(histogram(full.labels) == expected);
}

TEST_CASE("real data: ODMSemantic3D brighton_small.las and its LAZ original" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const auto cloud = dvs::read_cloud(data + "/odm_semantic3d/brighton_small.las");
  CHECK(cloud.size() == 401286);
  const std::map<std::int32_t, std::int64_t> expected{{0, 2791}, {2, 383325}, {3, 12451}, {6, 2719}};
  CHECK(histogram(cloud.labels) == expected);
  REQUIRE(cloud.find_attribute("red") != nullptr);
  const auto& red = cloud.find_attribute("red")->values;
  CHECK(*std::max_element(red.begin(), red.end()) <= 255.0f);
  CHECK(*std::min_element(cloud.z.begin(), cloud.z.end()) > 156.0);
  CHECK(*std::max_element(cloud.z.begin(), cloud.z.end()) < 168.0);
  const std::string message = dvs::test::error_message([&] { (void)dvs::read_cloud(data + "/odm_semantic3d/brighton_small.laz"); });
  CHECK(message.find("LAZ-compressed points") != std::string::npos);
  CHECK(message.find("brighton_small.laz") != std::string::npos);
}

TEST_CASE("real data: Lille street PLY (CloudCompare binary)" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const auto cloud = dvs::read_cloud(data + "/npm3d_lille_street/Lille_street_small.ply");
  CHECK(cloud.size() == 170610);
  CHECK_FALSE(cloud.has_labels());
  CHECK(cloud.attributes.empty());
  CHECK(*std::min_element(cloud.x.begin(), cloud.x.end()) > -903.0);
  CHECK(*std::max_element(cloud.x.begin(), cloud.x.end()) < -877.0);
  CHECK(*std::min_element(cloud.z.begin(), cloud.z.end()) > 20.0);
}

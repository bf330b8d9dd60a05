#include <doctest/doctest.h>

#include <cmath>
#include <map>
#include <tuple>

#include "data/helpers.hpp"
#include "dvs/data/subsample.hpp"
#include "support/skip.hpp"

namespace {

// Reference: cells in an ordered map, the nearest point to the centre chosen by a scan of each
// cell (ties: lowest index); representatives listed by index. It shares the library's distance
// formula, whose rounding is part of the contract (exact ties are common in real scans).
dvs::Subsample subsample_ref(const dvs::PointCloud& cloud, double s) {
  std::map<std::tuple<long long, long long, long long>, std::vector<dvs::index_t>> cells;
  const auto cell = [&](double v, int a) { return static_cast<long long>(std::floor((v - cloud.offset[a]) / s)); };
  for (dvs::index_t i = 0; i < cloud.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    cells[{cell(cloud.x[k], 0), cell(cloud.y[k], 1), cell(cloud.z[k], 2)}].push_back(i);
  }
  std::vector<dvs::index_t> rep_of_point(static_cast<std::size_t>(cloud.size()));
  std::vector<bool> is_rep(static_cast<std::size_t>(cloud.size()), false);
  for (const auto& [key, members] : cells) {
    dvs::index_t best = -1;
    double best_d2 = 0.0;
    for (const auto i : members) {
      const auto k = static_cast<std::size_t>(i);
      const double d2 = dvs::detail::distance2_to_centre(cloud.x[k] - cloud.offset[0], cloud.y[k] - cloud.offset[1],
                                                         cloud.z[k] - cloud.offset[2], std::get<0>(key),
                                                         std::get<1>(key), std::get<2>(key), s);
      if (best < 0 || d2 < best_d2 || (d2 == best_d2 && i < best)) best = i, best_d2 = d2;
    }
    is_rep[static_cast<std::size_t>(best)] = true;
    for (const auto i : members) rep_of_point[static_cast<std::size_t>(i)] = best;
  }
  dvs::Subsample out;
  std::vector<dvs::index_t> position(static_cast<std::size_t>(cloud.size()), -1);
  for (dvs::index_t i = 0; i < cloud.size(); ++i)
    if (is_rep[static_cast<std::size_t>(i)]) {
      position[static_cast<std::size_t>(i)] = static_cast<dvs::index_t>(out.kept.size());
      out.kept.push_back(i);
    }
  for (const auto r : rep_of_point) out.representative.push_back(position[static_cast<std::size_t>(r)]);
  return out;
}

void check_same(const dvs::Subsample& got, const dvs::Subsample& want) {
  REQUIRE(got.kept.size() == want.kept.size());
  CHECK(got.kept == want.kept);
  CHECK(got.representative == want.representative);
}

}  // namespace

TEST_CASE("subsample: matches the reference on clustered clouds with duplicates, several cell sizes") {
  const auto cloud = dvs_test::clustered_cloud(20000, 10.0, 7);
  for (const double s : {0.02, 0.05, 0.1, 0.5}) {
    CAPTURE(s);
    const auto got = dvs::subsample(cloud, s);
    check_same(got, subsample_ref(cloud, s));
    CHECK(got.cell_size == s);
    CHECK(got.size() < cloud.size());
    // Every point's representative lies in its own cell.
    for (dvs::index_t i = 0; i < cloud.size(); i += 97) {
      const auto r = static_cast<std::size_t>(got.kept[static_cast<std::size_t>(got.representative[static_cast<std::size_t>(i)])]);
      const auto k = static_cast<std::size_t>(i);
      CHECK(std::floor((cloud.x[k] - cloud.offset[0]) / s) == std::floor((cloud.x[r] - cloud.offset[0]) / s));
      CHECK(std::floor((cloud.z[k] - cloud.offset[2]) / s) == std::floor((cloud.z[r] - cloud.offset[2]) / s));
    }
  }
}

TEST_CASE("subsample: the point nearest the centre wins, ties go to the lowest index") {
  dvs::PointCloud cloud;
  cloud.push_back(0.9, 0.9, 0.9);  // cell (0,0,0), far from the centre 0.5
  cloud.push_back(0.6, 0.5, 0.5);  // nearer
  cloud.push_back(0.4, 0.5, 0.5);  // equally near: loses to index 1
  cloud.push_back(1.5, 0.5, 0.5);  // cell (1,0,0) alone
  cloud.push_back(0.6, 0.5, 0.5);  // duplicate of 1: loses
  const auto s = dvs::subsample(cloud, 1.0);
  CHECK(s.kept == std::vector<dvs::index_t>{1, 3});
  CHECK(s.representative == std::vector<dvs::index_t>{0, 0, 0, 1, 0});
}

TEST_CASE("subsample: cells follow the offset, so a cloud in UTM coordinates subsamples like the same cloud at 0") {
  auto local = dvs_test::clustered_cloud(5000, 5.0, 3);
  local.offset = {0.0, 0.0, 0.0};
  auto utm = local;
  for (std::size_t i = 0; i < utm.x.size(); ++i) utm.x[i] += 500000.0, utm.y[i] += 5400000.0, utm.z[i] += 200.0;
  utm.offset = {500000.0, 5400000.0, 200.0};
  const auto a = dvs::subsample(local, 0.03);
  const auto b = dvs::subsample(utm, 0.03);
  // The shifts are whole metres far larger than the coordinates, so a few points may round across
  // a cell face; nearly all cells must agree.
  CHECK(std::abs(static_cast<double>(a.size() - b.size())) <= 0.001 * static_cast<double>(a.size()) + 2);
  check_same(b, subsample_ref(utm, 0.03));
}

TEST_CASE("subsample: select_points carries labels, attributes and offset; errors") {
  auto cloud = dvs_test::clustered_cloud(1000, 2.0, 5);
  std::vector<float> intensity(1000);
  for (std::size_t i = 0; i < intensity.size(); ++i) intensity[i] = static_cast<float>(i);
  cloud.set_attribute("intensity", intensity);
  const auto s = dvs::subsample(cloud, 0.1);
  const auto sub = dvs::select_points(cloud, s.kept);
  REQUIRE(sub.size() == s.size());
  sub.check_consistent("test");
  CHECK(sub.offset == cloud.offset);
  for (std::size_t j = 0; j < s.kept.size(); ++j) {
    const auto i = static_cast<std::size_t>(s.kept[j]);
    CHECK(sub.x[j] == cloud.x[i]);
    CHECK(sub.labels[j] == cloud.labels[i]);
    CHECK(sub.find_attribute("intensity")->values[j] == static_cast<float>(i));
  }
  CHECK(dvs::subsample_cloud(cloud, 0.1).size() == s.size());
  CHECK_THROWS_AS(dvs::subsample(cloud, 0.0), dvs::error);
  CHECK_THROWS_AS(dvs::subsample(cloud, -1.0), dvs::error);
  CHECK_THROWS_AS(dvs::subsample(cloud, std::nan("")), dvs::error);
  auto bad = cloud;
  bad.x[3] = std::nan("");
  CHECK(dvs_test::error_message([&] { dvs::subsample(bad, 0.1); }).find("point 3") != std::string::npos);
  bad.x[3] = 1e12;  // far beyond 2^20 cells of 1 cm
  CHECK_THROWS_AS(dvs::subsample(bad, 0.01), dvs::error);
  const std::vector<dvs::index_t> outside{5000};
  CHECK_THROWS_AS(dvs::select_points(cloud, outside), dvs::error);
  CHECK(dvs::subsample(dvs::PointCloud{}, 0.1).size() == 0);
}

TEST_CASE("subsample: a real Oakland segment matches the reference at 2 and 10 cm" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const auto cloud = dvs_test::read_oakland_ascii(dvs_test::oakland_file("ac"));
  REQUIRE(cloud.size() == 100000);
  for (const double s : {0.02, 0.1}) {
    CAPTURE(s);
    const auto got = dvs::subsample(cloud, s);
    check_same(got, subsample_ref(cloud, s));
    MESSAGE("oakland_part2_ac at " << s << " m: " << got.size() << " of " << cloud.size() << " points kept");
  }
}

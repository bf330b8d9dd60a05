#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <tuple>

#include "data/helpers.hpp"
#include "dvs/data/subsample.hpp"
#include "support/skip.hpp"

namespace {

// Reference: cells in an ordered map, the nearest point to the centre chosen by a scan of each
// cell (ties: lowest index); representatives listed by index. The contract is exact arithmetic on
// whole micrometres relative to the offset (exact ties are common in real scans); here the cell
// is a floor of a double quotient of those integers and the distance is taken in long double.
std::int64_t micrometres(double v) { return std::llround(v * 1e6); }

dvs::Subsample subsample_ref(const dvs::PointCloud& cloud, double s) {
  std::map<std::tuple<long long, long long, long long>, std::vector<dvs::index_t>> cells;
  const double s_um = static_cast<double>(std::llround(s * 1e6));
  const auto cell = [&](double v, int a) {
    return static_cast<long long>(std::floor(static_cast<double>(micrometres(v - cloud.offset[a])) / s_um));
  };
  for (dvs::index_t i = 0; i < cloud.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    cells[{cell(cloud.x[k], 0), cell(cloud.y[k], 1), cell(cloud.z[k], 2)}].push_back(i);
  }
  std::vector<dvs::index_t> rep_of_point(static_cast<std::size_t>(cloud.size()));
  std::vector<bool> is_rep(static_cast<std::size_t>(cloud.size()), false);
  for (const auto& [key, members] : cells) {
    dvs::index_t best = -1;
    long double best_d2 = 0.0L;
    const long long c[3] = {std::get<0>(key), std::get<1>(key), std::get<2>(key)};
    for (const auto i : members) {
      const auto k = static_cast<std::size_t>(i);
      const double v[3] = {cloud.x[k], cloud.y[k], cloud.z[k]};
      long double d2 = 0.0L;
      for (int a = 0; a < 3; ++a) {
        const long double d = static_cast<long double>(micrometres(v[a] - cloud.offset[a])) -
                              (static_cast<long double>(c[a]) + 0.5L) * static_cast<long double>(s_um);
        d2 += d * d;
      }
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

// Scans store coordinates at millimetre or centimetre resolution: points on cell faces are common.
dvs::PointCloud rounded_to_millimetres(dvs::PointCloud cloud) {
  for (auto* axis : {&cloud.x, &cloud.y, &cloud.z})
    for (double& v : *axis) v = std::round(v * 1000.0) / 1000.0;
  return cloud;
}

TEST_CASE("subsample: cells follow the offset, so a cloud in UTM coordinates subsamples exactly like the same cloud at 0") {
  auto local = rounded_to_millimetres(dvs_test::clustered_cloud(5000, 5.0, 3));
  local.offset = {0.0, 0.0, 0.0};
  auto utm = local;
  for (std::size_t i = 0; i < utm.x.size(); ++i) utm.x[i] += 500000.0, utm.y[i] += 5400000.0, utm.z[i] += 200.0;
  utm.offset = {500000.0, 5400000.0, 200.0};
  for (const double s : {0.02, 0.03, 0.25}) {
    CAPTURE(s);
    const auto a = dvs::subsample(local, s);
    std::size_t on_faces = 0;  // points whose x lies exactly on a cell face: the cases rounding used to decide
    for (const double x : local.x) on_faces += std::llround(x * 1e6) % std::llround(s * 1e6) == 0 ? 1 : 0;
    CHECK(on_faces > 0);
    check_same(dvs::subsample(utm, s), a);
    check_same(a, subsample_ref(local, s));
    auto chosen = utm;
    chosen.choose_offset();  // another whole-metre offset: the same cells where 1 m is whole cells
    if (s != 0.03) check_same(dvs::subsample(chosen, s), a);
  }
}

TEST_CASE("subsample: sites 250 km apart in one cloud subsample as each site alone") {
  const auto site = rounded_to_millimetres(dvs_test::clustered_cloud(3000, 5.0, 11));
  dvs::PointCloud both = site;
  for (std::size_t i = 0; i < site.x.size(); ++i) both.push_back(site.x[i] + 250000.0, site.y[i] - 40000.0, site.z[i] + 3.0);
  both.labels.clear();
  both.choose_offset();
  dvs::PointCloud far;
  for (std::size_t i = 0; i < site.x.size(); ++i) far.push_back(site.x[i] + 250000.0, site.y[i] - 40000.0, site.z[i] + 3.0);
  far.choose_offset();
  auto near = site;
  near.labels.clear();
  near.choose_offset();
  const auto whole = dvs::subsample(both, 0.05);  // 5 million cells across: beyond the old 2^20
  const auto a = dvs::subsample(near, 0.05);
  const auto b = dvs::subsample(far, 0.05);
  REQUIRE(whole.size() == a.size() + b.size());
  const auto n = static_cast<dvs::index_t>(site.x.size());
  for (std::size_t j = 0; j < a.kept.size(); ++j) CHECK(whole.kept[j] == a.kept[j]);
  for (std::size_t j = 0; j < b.kept.size(); ++j) CHECK(whole.kept[a.kept.size() + j] == b.kept[j] + n);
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
  bad.x[3] = 1e12;  // beyond the 10^9 m that micrometres can hold exactly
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

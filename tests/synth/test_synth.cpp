#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "dvs/synth/synthesize_street.hpp"

namespace {

using dvs::StreetClass;

// Sanitizer builds run the same checks on a shorter street, to keep the suite fast there.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool sanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool sanitized = true;
#else
constexpr bool sanitized = false;
#endif
#else
constexpr bool sanitized = false;
#endif

dvs::StreetConfig short_street(std::uint64_t seed = 1) {
  auto c = dvs::StreetConfig::small();
  c.seed = seed;
  c.length = 30.0;
  c.threads = 1;
  return c;
}

std::array<double, 10> class_fractions(const dvs::PointCloud& cloud) {
  std::array<double, 10> f{};
  const bool in_range = std::all_of(cloud.labels.begin(), cloud.labels.end(), [](std::int32_t l) { return l >= 0 && l <= 9; });
  REQUIRE(in_range);
  for (auto l : cloud.labels) f[static_cast<std::size_t>(l)] += 1.0;
  for (auto& v : f) v /= static_cast<double>(cloud.size());
  return f;
}

bool identical(const dvs::PointCloud& a, const dvs::PointCloud& b) {
  if (a.x != b.x || a.y != b.y || a.z != b.z || a.labels != b.labels || a.attributes.size() != b.attributes.size())
    return false;
  for (std::size_t i = 0; i < a.attributes.size(); ++i)
    if (a.attributes[i].name != b.attributes[i].name || a.attributes[i].values != b.attributes[i].values) return false;
  return true;
}

/// Points of class `c` on the road within `half_width` of the sensor's track, away from the ends.
std::vector<std::size_t> road_patch(const dvs::PointCloud& cloud, const dvs::StreetConfig& c, double half_width,
                                    double x0, double x1) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < cloud.x.size(); ++i)
    if (cloud.labels[i] == dvs::street_label(StreetClass::ground) && std::abs(cloud.y[i] - c.scanner.track_y) < half_width &&
        cloud.x[i] > x0 && cloud.x[i] < x1)
      out.push_back(i);
  return out;
}

}  // namespace

TEST_CASE("synthesize_street: the same config gives the identical cloud for any thread count") {
  auto c = short_street(5);
  const auto one = dvs::synthesize_street(c);
  c.threads = 2;
  const auto two = dvs::synthesize_street(c);
  c.threads = 3;
  const auto three = dvs::synthesize_street(c);
  REQUIRE(one.size() > 10000);
  CHECK(identical(one, two));
  CHECK(identical(one, three));
  one.check_consistent("test");
  CHECK(one.find_attribute("intensity") != nullptr);
  CHECK(one.find_attribute("gps_time") != nullptr);
}

TEST_CASE("synthesize_street: different seeds give different streets") {
  const auto a = dvs::synthesize_street(short_street(1));
  const auto b = dvs::synthesize_street(short_street(2));
  CHECK_FALSE(identical(a, b));
  // Not only the noise differs: the layout does, so the class histograms differ.
  const auto fa = class_fractions(a), fb = class_fractions(b);
  double l1 = 0.0;
  for (std::size_t k = 0; k < fa.size(); ++k) l1 += std::abs(fa[k] - fb[k]);
  CHECK(l1 > 0.005);
}

TEST_CASE("synthesize_street: every class is present, with plausible fractions") {
  // Bounds (fraction of all points): ground 35-65%, building 20-55%, car 2-20%, vegetation
  // 0.5-15%, pole/barrier/pedestrian 0.05-3%, bollard/trash can 0.02-1%, unlabelled none. Real
  // MLS streets (Paris-Lille-3D) are dominated by ground and facades with rare furniture.
  struct Bound {
    StreetClass c;
    double lo, hi;
  };
  const std::array<Bound, 9> bounds{{{StreetClass::ground, 0.35, 0.65},
                                     {StreetClass::building, 0.20, 0.55},
                                     {StreetClass::pole, 0.0005, 0.03},
                                     {StreetClass::bollard, 0.0002, 0.01},
                                     {StreetClass::trash_can, 0.0002, 0.01},
                                     {StreetClass::barrier, 0.0005, 0.03},
                                     {StreetClass::pedestrian, 0.0005, 0.03},
                                     {StreetClass::car, 0.02, 0.20},
                                     {StreetClass::vegetation, 0.005, 0.15}}};
  auto check = [&](const dvs::StreetConfig& c) {
    const auto cloud = dvs::synthesize_street(c);
    const auto f = class_fractions(cloud);
    CHECK(f[0] == 0.0);
    for (const auto& b : bounds) {
      INFO("seed " << c.seed << ", class " << dvs::street_class_name(dvs::street_label(b.c)));
      CHECK(f[static_cast<std::size_t>(b.c)] >= b.lo);
      CHECK(f[static_cast<std::size_t>(b.c)] <= b.hi);
    }
    return cloud.size();
  };
  SUBCASE("small preset") {
    for (std::uint64_t seed : {1, 2, 3}) {
      auto c = dvs::StreetConfig::small();
      c.seed = seed;
      const auto n = check(c);
      CHECK(n >= 200000);
      CHECK(n <= 320000);
    }
  }
  SUBCASE("default preset") {
    dvs::StreetConfig c;
    // The same street; under sanitizers a coarser scanner keeps this test quick.
    if (sanitized) {
      c.scanner.line_rate /= 5.0;
      c.scanner.angular_step_deg *= 2.0;
    }
    const auto n = check(c);
    if (!sanitized) {
      CHECK(n >= 2000000);
      CHECK(n <= 4000000);
    }
  }
}

TEST_CASE("MlsScanner: the nearest hit occludes what lies behind it") {
  // A windowless wall 6 m from the track with a car-sized box behind it; the control scene lacks
  // the wall, so the test sees the box when nothing hides it.
  auto make = [](bool wall) {
    dvs::StreetScene scene(dvs::StreetProfile{}, 20.0);
    scene.add(dvs::ScenePrimitive::sloped_rect(-5, 25, -10, 20, 0.0, 0.0, dvs::street_label(StreetClass::ground)));
    if (wall) scene.add(dvs::ScenePrimitive::box({-5, 6.0, 0.0}, {25, 6.3, 8.0}, dvs::street_label(StreetClass::building)));
    scene.add(dvs::ScenePrimitive::box({5, 8.0, 0.0}, {10, 10.0, 1.5}, dvs::street_label(StreetClass::car)));
    scene.build_index();
    return scene;
  };
  dvs::ScannerConfig sc;
  sc.track_y = 0.0;
  sc.line_rate = 20.0;
  sc.angular_step_deg = 0.5;
  sc.range_noise = 0.01;
  const dvs::MlsScanner scanner(sc);
  const auto open = scanner.scan(make(false), 3, 1);
  const auto hidden = scanner.scan(make(true), 3, 1);
  auto count = [](const dvs::PointCloud& cloud, auto&& pred) {
    return std::count_if(cloud.labels.begin(), cloud.labels.end(), [&, i = std::size_t{0}](std::int32_t) mutable {
      const bool r = pred(cloud, i);
      ++i;
      return r;
    });
  };
  auto is_car = [](const dvs::PointCloud& cl, std::size_t i) { return cl.labels[i] == dvs::street_label(StreetClass::car); };
  auto behind_wall = [](const dvs::PointCloud& cl, std::size_t i) { return cl.y[i] > 6.0 + 6 * 0.01; };
  CHECK(count(open, is_car) > 100);
  CHECK(count(hidden, is_car) == 0);
  CHECK(count(hidden, behind_wall) == 0);
  CHECK(count(hidden, [](const dvs::PointCloud& cl, std::size_t i) {
          return cl.labels[i] == dvs::street_label(StreetClass::building);
        }) > 1000);
}

TEST_CASE("synthesize_street: road density below the sensor is that of a profile scanner") {
  auto c = short_street(4);
  const auto cloud = dvs::synthesize_street(c);
  const double x0 = 5.0, x1 = c.length - 5.0, half = 0.5;
  const auto patch = road_patch(cloud, c, half, x0, x1);
  const double density = static_cast<double>(patch.size()) / ((x1 - x0) * 2.0 * half);
  // Profiles per metre times points per metre across, for a ray straight down at height h.
  const auto& s = c.scanner;
  const double expected = (s.line_rate / s.speed) / (s.height * s.angular_step_deg * std::numbers::pi / 180.0);
  INFO("density " << density << " points/m^2, expected " << expected);
  CHECK(density > 0.9 * expected);
  CHECK(density < 1.1 * expected);
  // Mobile mapping systems give hundreds to tens of thousands of points per m^2 near the car.
  CHECK(density > 200.0);
  CHECK(density < 30000.0);
  dvs::StreetConfig full;
  const double full_expected = (full.scanner.line_rate / full.scanner.speed) /
                               (full.scanner.height * full.scanner.angular_step_deg * std::numbers::pi / 180.0);
  CHECK(full_expected > 1000.0);
  CHECK(full_expected < 30000.0);
}

TEST_CASE("synthesize_street: range noise has the configured sigma") {
  for (double sigma : {0.005, 0.02}) {
    auto c = short_street(6);
    c.scanner.range_noise = sigma;
    const auto scene = dvs::build_street_scene(c);
    const auto cloud = dvs::scan_street(scene, c);
    // Near the nadir the rays are almost vertical, so the height residual over the (analytic)
    // road plane is the range noise times cos(angle) >= 0.985.
    const auto patch = road_patch(cloud, c, 0.4, 2.0, c.length - 2.0);
    REQUIRE(patch.size() > 2000);
    double sum = 0.0, sum2 = 0.0;
    for (auto i : patch) {
      const double r = cloud.z[i] - scene.profile().ground_height(cloud.y[i]);
      sum += r;
      sum2 += r * r;
    }
    const double n = static_cast<double>(patch.size()), mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    INFO("sigma " << sigma << ": measured " << sd << ", mean " << mean);
    CHECK(std::abs(mean) < 0.1 * sigma);
    CHECK(sd > 0.94 * sigma);
    CHECK(sd < 1.06 * sigma);
  }
}

TEST_CASE("synthesize_street: labels match the geometry") {
  auto c = dvs::StreetConfig::small();
  if (sanitized) c.length = 30.0;
  c.scanner.range_noise = 0.005;
  c.seed = 2;
  const auto scene = dvs::build_street_scene(c);
  const auto cloud = dvs::scan_street(scene, c);
  const double margin = 6.0 * c.scanner.range_noise + 1e-6;
  const auto& prims = scene.primitives();
  const auto& profile = scene.profile();
  const double W = profile.road_half_width();
  std::array<dvs::index_t, 10> bad{}, seen{};
  dvs::index_t pole_points = 0, pole_on_axis = 0;
  for (std::size_t i = 0; i < cloud.x.size(); ++i) {
    const std::array<double, 3> p{cloud.x[i], cloud.y[i], cloud.z[i]};
    const auto label = cloud.labels[i];
    ++seen[static_cast<std::size_t>(label)];
    // Some primitive of the point's own class lies within the noise margin of it.
    // (Noise may carry a point into the next grid column, so the columns at +-margin count.)
    bool near_own = false;
    for (double dx : {-margin, margin})
      for (double dy : {-margin, margin})
        for (auto k : scene.primitives_near(p[0] + dx, p[1] + dy))
          near_own = near_own || (prims[static_cast<std::size_t>(k)].label == label &&
                                  prims[static_cast<std::size_t>(k)].contains(p, margin));
    if (!near_own) ++bad[static_cast<std::size_t>(label)];
    if (label == dvs::street_label(StreetClass::ground)) {
      // On the analytic surface, or on the vertical curb face between road edge and pavement.
      const double u = std::abs(p[1]);
      const bool on_surface = std::abs(p[2] - profile.ground_height(p[1])) <= margin;
      const bool on_curb = std::abs(u - W) <= margin && p[2] >= profile.road_edge_height() - margin &&
                           p[2] <= profile.pavement_height() + margin;
      if (!on_surface && !on_curb) ++bad[0];
    }
    if (label == dvs::street_label(StreetClass::pole)) {
      ++pole_points;
      // Within the radius (plus noise) of a vertical pole's axis, or on its arm, lamp or sign.
      for (auto k : scene.primitives_near(p[0], p[1])) {
        const auto& q = prims[static_cast<std::size_t>(k)];
        if (q.label != label || q.kind != dvs::PrimitiveKind::cylinder || q.axis != 2) continue;
        if (p[2] < q.lo[2] || p[2] > q.hi[2]) continue;
        if (std::hypot(p[0] - q.centre(0), p[1] - q.centre(1)) <= q.radius(0) + margin) ++pole_on_axis;
      }
    }
  }
  for (std::size_t k = 0; k < bad.size(); ++k) {
    INFO("class " << dvs::street_class_name(static_cast<std::int32_t>(k)) << ": " << bad[k] << " of " << seen[k]);
    CHECK(bad[k] == 0);
  }
  CHECK(pole_points > 100);
  // Most pole returns come from the shafts themselves.
  CHECK(pole_on_axis > pole_points / 3);
}

TEST_CASE("synthesize_street: the UTM-like offset shifts coordinates exactly and sets the cloud offset") {
  auto c = short_street(3);
  const auto plain = dvs::synthesize_street(c);
  c.utm_offset = true;
  const auto shifted = dvs::synthesize_street(c);
  REQUIRE(shifted.size() == plain.size());
  CHECK(shifted.offset == c.utm_origin);
  CHECK(shifted.labels == plain.labels);
  double worst = 0.0, worst_local = 0.0;
  for (dvs::index_t i = 0; i < plain.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    worst = std::max({worst, std::abs(shifted.x[k] - c.utm_origin[0] - plain.x[k]),
                      std::abs(shifted.y[k] - c.utm_origin[1] - plain.y[k]),
                      std::abs(shifted.z[k] - c.utm_origin[2] - plain.z[k])});
    const auto local = shifted.local(i);
    worst_local = std::max({worst_local, std::abs(local[0] - plain.x[k]), std::abs(local[1] - plain.y[k])});
  }
  CHECK(worst < 1e-8);
  // Float coordinates relative to the offset keep the local precision (well under a millimetre).
  CHECK(worst_local < 1e-4);
  CHECK(plain.offset == std::array<double, 3>{0.0, 0.0, 0.0});
}

TEST_CASE("synthesize_street: intensity and gps_time attributes") {
  const auto c = short_street(7);
  const auto cloud = dvs::synthesize_street(c);
  const auto& intensity = cloud.find_attribute("intensity")->values;
  const auto& time = cloud.find_attribute("gps_time")->values;
  CHECK(*std::min_element(intensity.begin(), intensity.end()) >= 0.0f);
  CHECK(*std::max_element(intensity.begin(), intensity.end()) <= 1.0f);
  CHECK(std::is_sorted(time.begin(), time.end()));
  CHECK(time.back() == doctest::Approx(c.length / c.scanner.speed).epsilon(0.02));
  // Reflectances differ by class: asphalt is darker on average than vegetation.
  double road = 0, veg = 0, nr = 0, nv = 0;
  for (std::size_t i = 0; i < intensity.size(); ++i) {
    if (cloud.labels[i] == dvs::street_label(StreetClass::ground) && std::abs(cloud.y[i]) < 5.0) road += intensity[i], ++nr;
    if (cloud.labels[i] == dvs::street_label(StreetClass::vegetation)) veg += intensity[i], ++nv;
  }
  REQUIRE(nr > 0);
  REQUIRE(nv > 0);
  CHECK(road / nr < veg / nv);
}

TEST_CASE("build_street_scene: object kinds switch off independently") {
  auto c = short_street(8);
  c.length = 60.0;
  const auto all = dvs::build_street_scene(c);
  c.include.cars = false;
  c.include.pedestrians = false;
  const auto fewer = dvs::build_street_scene(c);
  auto of_class = [](const dvs::StreetScene& s, StreetClass k) {
    std::vector<std::array<double, 6>> boxes;
    for (const auto& p : s.primitives())
      if (p.label == dvs::street_label(k)) boxes.push_back({p.lo[0], p.lo[1], p.lo[2], p.hi[0], p.hi[1], p.hi[2]});
    return boxes;
  };
  CHECK_FALSE(of_class(all, StreetClass::car).empty());
  CHECK(of_class(fewer, StreetClass::car).empty());
  CHECK(of_class(fewer, StreetClass::pedestrian).empty());
  // Buildings and furniture do not move when other kinds are switched off.
  CHECK(of_class(all, StreetClass::building) == of_class(fewer, StreetClass::building));
  CHECK(of_class(all, StreetClass::pole) == of_class(fewer, StreetClass::pole));
  const auto cloud = dvs::scan_street(fewer, c);
  CHECK(std::none_of(cloud.labels.begin(), cloud.labels.end(),
                     [](std::int32_t l) { return l == dvs::street_label(StreetClass::car); }));
}

TEST_CASE("synthesize_street: invalid settings are reported") {
  auto c = dvs::StreetConfig::small();
  c.length = 5.0;
  CHECK_THROWS_AS(dvs::synthesize_street(c), dvs::error);
  c = dvs::StreetConfig::small();
  c.scanner.speed = 0.0;
  CHECK_THROWS_AS(dvs::synthesize_street(c), dvs::error);
  c = dvs::StreetConfig::small();
  c.scanner.dropout = 1.0;
  CHECK_THROWS_AS(dvs::synthesize_street(c), dvs::error);
}

TEST_CASE("MlsScanner: dropout removes the configured share of returns") {
  auto c = short_street(9);
  const auto full = dvs::synthesize_street(c);
  c.scanner.dropout = 0.2;
  const auto thinned = dvs::synthesize_street(c);
  const double kept = static_cast<double>(thinned.size()) / static_cast<double>(full.size());
  CHECK(kept == doctest::Approx(0.8).epsilon(0.02));
}

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "data/helpers.hpp"
#include "dvs/data/augment.hpp"

namespace {

std::vector<float> random_points(std::size_t n, std::uint64_t seed, float h = 1.0f) {
  dvs::Rng rng(seed);
  std::vector<float> xyz(3 * n);
  for (auto& v : xyz) v = static_cast<float>(rng.uniform(-h, h));
  return xyz;
}

dvs::AugmentConfig only(bool dvs::AugmentConfig::*step) {
  auto c = dvs::AugmentConfig::none();
  c.*step = true;
  return c;
}

}  // namespace

TEST_CASE("augment: defaults are the paper's; none() leaves points alone") {
  const dvs::AugmentConfig d;
  CHECK(d.flip);
  CHECK(d.flip_probability == 0.5);
  CHECK(d.rotate);
  CHECK(d.scale_min == 0.95);
  CHECK(d.scale_max == 1.05);
  CHECK(d.max_remove_fraction == 0.05);
  CHECK(d.max_insert_fraction == 0.05);
  CHECK(d.noise_sigma == 0.01);
  CHECK_FALSE(d.sparsify);  // not the paper's
  CHECK(d.mix_probability == 0.0);  // nor this
  const auto p = random_points(100, 1);
  auto q = p;
  dvs::Rng rng(0);
  dvs::augment(q, 1.0f, dvs::AugmentConfig::none(), rng);
  CHECK(q == p);
}

TEST_CASE("augment: flips negate x and y with the given probability") {
  const auto p = random_points(50, 2);
  auto c = only(&dvs::AugmentConfig::flip);
  c.flip_probability = 1.0;
  auto q = p;
  dvs::Rng rng(0);
  dvs::augment(q, 1.0f, c, rng);
  for (std::size_t i = 0; i < 50; ++i) {
    CHECK(q[3 * i] == -p[3 * i]);
    CHECK(q[3 * i + 1] == -p[3 * i + 1]);
    CHECK(q[3 * i + 2] == p[3 * i + 2]);
  }
  c.flip_probability = 0.5;
  int flipped_x = 0;
  for (int t = 0; t < 2000; ++t) {
    auto r = p;
    dvs::augment(r, 1.0f, c, rng);
    flipped_x += r[0] == -p[0] ? 1 : 0;
  }
  CHECK(flipped_x > 900);
  CHECK(flipped_x < 1100);
}

TEST_CASE("augment: rotation keeps z and the distance to the z axis, angles uniform") {
  const auto p = random_points(200, 3);
  const auto c = only(&dvs::AugmentConfig::rotate);
  dvs::Rng rng(4);
  double sum_cos = 0.0, sum_sin = 0.0;
  const int trials = 2000;
  for (int t = 0; t < trials; ++t) {
    auto q = p;
    dvs::augment(q, 1.0f, c, rng);
    for (std::size_t i = 0; i < 200; i += 23) {
      CHECK(q[3 * i + 2] == p[3 * i + 2]);
      CHECK(std::hypot(q[3 * i], q[3 * i + 1]) == doctest::Approx(std::hypot(p[3 * i], p[3 * i + 1])).epsilon(1e-5));
    }
    const double a = std::atan2(q[1], q[0]) - std::atan2(p[1], p[0]);
    sum_cos += std::cos(a), sum_sin += std::sin(a);
  }
  CHECK(std::abs(sum_cos / trials) < 0.06);
  CHECK(std::abs(sum_sin / trials) < 0.06);
}

TEST_CASE("augment: scale is one factor in [0.95, 1.05]") {
  const auto p = random_points(100, 5);
  const auto c = only(&dvs::AugmentConfig::scale);
  dvs::Rng rng(6);
  double lo = 2.0, hi = 0.0;
  for (int t = 0; t < 500; ++t) {
    auto q = p;
    dvs::augment(q, 1.0f, c, rng);
    const double f = q[0] / p[0];
    lo = std::min(lo, f), hi = std::max(hi, f);
    for (std::size_t i = 0; i < q.size(); i += 7) CHECK(q[i] == doctest::Approx(p[i] * f).epsilon(1e-5));
  }
  CHECK(lo >= 0.95 - 1e-6);
  CHECK(hi <= 1.05 + 1e-6);
  CHECK(lo < 0.96);
  CHECK(hi > 1.04);
}

TEST_CASE("augment: removal keeps a subset of at least 95%, insertion adds up to 5% inside the cube") {
  const auto p = random_points(1000, 7);
  dvs::Rng rng(8);
  std::size_t fewest = 1000, most = 1000;
  auto sorted_points = [](const std::vector<float>& v) {
    std::vector<std::array<float, 3>> pts(v.size() / 3);
    for (std::size_t i = 0; i < pts.size(); ++i) pts[i] = {v[3 * i], v[3 * i + 1], v[3 * i + 2]};
    std::sort(pts.begin(), pts.end());
    return pts;
  };
  const auto all = sorted_points(p);
  for (int t = 0; t < 200; ++t) {
    auto q = p;
    dvs::augment(q, 1.0f, only(&dvs::AugmentConfig::remove), rng);
    const std::size_t n = q.size() / 3;
    fewest = std::min(fewest, n);
    CHECK(n >= 950);
    const auto kept = sorted_points(q);
    CHECK(std::includes(all.begin(), all.end(), kept.begin(), kept.end()));
    auto r = p;
    dvs::augment(r, 0.25f, only(&dvs::AugmentConfig::insert), rng);
    const std::size_t m = r.size() / 3;
    most = std::max(most, m);
    CHECK(m <= 1050);
    CHECK(std::equal(p.begin(), p.end(), r.begin()));  // the originals stay first, untouched
    for (std::size_t i = p.size(); i < r.size(); ++i) CHECK(std::abs(r[i]) <= 0.25f);
  }
  CHECK(fewest < 960);
  CHECK(most > 1040);
}

TEST_CASE("augment: sparsify keeps a random subset, its share log-uniform in [min_keep, 1], with its probability") {
  const auto p = random_points(2000, 13);
  std::vector<std::array<float, 3>> all(p.size() / 3);
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = {p[3 * i], p[3 * i + 1], p[3 * i + 2]};
  std::sort(all.begin(), all.end());
  auto config = only(&dvs::AugmentConfig::sparsify);
  config.sparsify_probability = 1.0;
  config.sparsify_min_keep = 0.1;
  dvs::Rng rng(14);
  const int trials = 1000;
  int below_root = 0, below_fifth = 0;
  for (int t = 0; t < trials; ++t) {
    auto q = p;
    dvs::augment(q, 1.0f, config, rng);
    const double share = static_cast<double>(q.size() / 3) / 2000.0;
    CHECK(share >= 0.1 - 0.0005);
    CHECK(share <= 1.0);
    std::vector<std::array<float, 3>> kept(q.size() / 3);
    for (std::size_t i = 0; i < kept.size(); ++i) kept[i] = {q[3 * i], q[3 * i + 1], q[3 * i + 2]};
    std::sort(kept.begin(), kept.end());
    CHECK(std::adjacent_find(kept.begin(), kept.end()) == kept.end());  // no point twice
    CHECK(std::includes(all.begin(), all.end(), kept.begin(), kept.end()));
    below_root += share < std::sqrt(0.1);
    below_fifth += share < 0.2;
  }
  // Log-uniform on [0.1, 1]: P(share < sqrt(0.1)) = 1/2, P(share < 0.2) = log10(2) = 0.301
  // (uniform would give 0.24 and 0.11); 1000 trials, about 3.5 standard deviations of slack.
  CHECK(below_root / double(trials) == doctest::Approx(0.5).epsilon(0.11));
  CHECK(below_fifth / double(trials) == doctest::Approx(0.301).epsilon(0.17));
  config.sparsify_probability = 0.5;
  int untouched = 0;
  for (int t = 0; t < trials; ++t) {
    auto q = p;
    dvs::augment(q, 1.0f, config, rng);
    untouched += q == p;
  }
  CHECK(untouched / double(trials) == doctest::Approx(0.5).epsilon(0.11));
  std::vector<float> one{0.1f, 0.2f, 0.3f};
  config.sparsify_probability = 1.0;
  config.sparsify_min_keep = 1e-6;
  for (int t = 0; t < 20; ++t) {
    auto q = one;
    dvs::augment(q, 1.0f, config, rng);
    CHECK(q == one);  // a lone point is kept
  }
  for (const double bad : {0.0, -0.1, 1.5}) {
    config.sparsify_min_keep = bad;
    CHECK_THROWS_WITH_AS(dvs::augment(one, 1.0f, config, rng), doctest::Contains("sparsify_min_keep"), dvs::error);
  }
  config.sparsify_min_keep = 0.5;
  config.sparsify_probability = 1.5;
  CHECK_THROWS_WITH_AS(dvs::augment(one, 1.0f, config, rng), doctest::Contains("sparsify_probability"), dvs::error);
}

TEST_CASE("augment: noise has the configured sigma") {
  const auto p = random_points(10000, 9);
  auto q = p;
  dvs::Rng rng(10);
  dvs::augment(q, 1.0f, only(&dvs::AugmentConfig::noise), rng);
  double sum = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double d = static_cast<double>(q[i]) - p[i];
    sum += d, sum2 += d * d;
  }
  const double n = static_cast<double>(p.size());
  CHECK(std::abs(sum / n) < 0.0005);
  CHECK(std::sqrt(sum2 / n) == doctest::Approx(0.01).epsilon(0.03));
}

TEST_CASE("augment: the full default pipeline is seeded; both layouts agree; bad configs throw") {
  const auto p = random_points(500, 11);
  auto a = p, b = p;
  dvs::Rng ra(12), rb(12);
  dvs::augment(a, 1.0f, dvs::AugmentConfig{}, ra);
  dvs::augment(b, 1.0f, dvs::AugmentConfig{}, rb);
  CHECK(a == b);
  std::vector<float> x, y, z;
  for (std::size_t i = 0; i < 500; ++i) x.push_back(p[3 * i]), y.push_back(p[3 * i + 1]), z.push_back(p[3 * i + 2]);
  dvs::Rng rc(12);
  dvs::augment(x, y, z, 1.0f, dvs::AugmentConfig{}, rc);
  REQUIRE(3 * x.size() == a.size());
  REQUIRE(y.size() == x.size());
  REQUIRE(z.size() == x.size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < x.size(); ++i) differing += x[i] != a[3 * i] || y[i] != a[3 * i + 1] || z[i] != a[3 * i + 2];
  CHECK(differing == 0);
  CHECK(a != p);  // the pipeline did change the points
  auto c = dvs::AugmentConfig{};
  c.scale_min = 1.2;
  CHECK_THROWS_AS(dvs::augment(a, 1.0f, c, ra), dvs::error);
  c = {};
  c.max_remove_fraction = -0.1;
  CHECK_THROWS_AS(dvs::augment(a, 1.0f, c, ra), dvs::error);
  std::vector<float> odd{1.0f, 2.0f};
  CHECK_THROWS_AS(dvs::augment(odd, 1.0f, dvs::AugmentConfig{}, ra), dvs::error);
}

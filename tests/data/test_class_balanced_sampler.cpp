#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "data/helpers.hpp"
#include "dvs/data/class_balanced_sampler.hpp"
#include "dvs/data/class_map.hpp"
#include "support/skip.hpp"

TEST_CASE("ClassBalancedSampler: N per class, without replacement where a class is large enough") {
  // Class 0: 5000 points, class 1: 300 (< N), class 2: none, class 3: exactly N; some ignored.
  std::vector<std::int32_t> classes;
  for (int i = 0; i < 5000; ++i) classes.push_back(0);
  for (int i = 0; i < 300; ++i) classes.push_back(1);
  for (int i = 0; i < 1000; ++i) classes.push_back(3);
  for (int i = 0; i < 700; ++i) classes.push_back(-1);
  dvs::Rng rng(3);  // interleave the classes
  for (std::size_t i = classes.size(); i > 1; --i) std::swap(classes[i - 1], classes[rng.below(i)]);
  const dvs::ClassBalancedSampler sampler(classes, 4, 1000, 42);
  CHECK(sampler.empty_classes() == std::vector<dvs::index_t>{2});
  CHECK(sampler.has_empty_classes());
  CHECK(sampler.epoch_size() == 3000);
  CHECK(sampler.class_size(1) == 300);
  const auto e0 = sampler.epoch(0);
  REQUIRE(e0.size() == 3000);
  std::map<int, std::vector<dvs::index_t>> by_class;
  for (const auto i : e0) by_class[classes[static_cast<std::size_t>(i)]].push_back(i);
  CHECK(by_class.size() == 3);
  for (const auto c : {0, 1, 3}) CHECK(by_class[c].size() == 1000);
  CHECK(std::set<dvs::index_t>(by_class[0].begin(), by_class[0].end()).size() == 1000);  // distinct
  CHECK(std::set<dvs::index_t>(by_class[3].begin(), by_class[3].end()).size() == 1000);  // all of them
  // With replacement: 1000 draws of 300 points repeat, and cover most of the class.
  const std::set<dvs::index_t> small(by_class[1].begin(), by_class[1].end());
  CHECK(small.size() < 300);
  CHECK(small.size() > 250);
  // Shuffled across classes: the first 100 draws are not all one class.
  std::set<int> first;
  for (int i = 0; i < 100; ++i) first.insert(classes[static_cast<std::size_t>(e0[static_cast<std::size_t>(i)])]);
  CHECK(first.size() == 3);
}

TEST_CASE("ClassBalancedSampler: deterministic per (seed, epoch), new draws each epoch, shards") {
  std::vector<std::int32_t> classes(20000);
  for (std::size_t i = 0; i < classes.size(); ++i) classes[i] = static_cast<std::int32_t>(i % 5 == 0 ? 1 : 0);
  const dvs::ClassBalancedSampler a(classes, 2, 500, 7), b(classes, 2, 500, 7), c(classes, 2, 500, 8);
  CHECK(a.epoch(3) == b.epoch(3));
  CHECK(a.epoch(3) != a.epoch(4));
  CHECK(a.epoch(3) != c.epoch(3));
  CHECK(!a.has_empty_classes());
  // Shards of 3 ranks concatenate to the epoch.
  std::vector<dvs::index_t> joined;
  for (dvs::index_t r = 0; r < 3; ++r) {
    const auto s = a.epoch_shard(3, r, 3);
    CHECK(std::abs(static_cast<double>(s.size()) - 1000.0 / 3.0) < 1.0);
    joined.insert(joined.end(), s.begin(), s.end());
  }
  CHECK(joined == a.epoch(3));
  // Every large-class point is equally likely over many epochs (without replacement, 500 of 16000).
  std::vector<int> hits(classes.size(), 0);
  for (std::uint64_t e = 0; e < 64; ++e)
    for (const auto i : a.epoch(e)) ++hits[static_cast<std::size_t>(i)];
  int total0 = 0, max0 = 0;
  for (std::size_t i = 0; i < classes.size(); ++i)
    if (classes[i] == 0) total0 += hits[i], max0 = std::max(max0, hits[i]);
  CHECK(total0 == 64 * 500);
  CHECK(max0 <= 12);  // mean 2, Poisson-like tail
}

TEST_CASE("ClassBalancedSampler: a frequency exponent shares the draws by class size") {
  // Sizes 8000, 2000, 0, 30, 2: far apart, as in street scans.
  const std::vector<std::int64_t> sizes{8000, 2000, 0, 30, 2};
  std::vector<std::int32_t> classes;
  for (std::size_t c = 0; c < sizes.size(); ++c)
    for (std::int64_t i = 0; i < sizes[c]; ++i) classes.push_back(static_cast<std::int32_t>(c));
  dvs::Rng rng(5);
  for (std::size_t i = classes.size(); i > 1; --i) std::swap(classes[i - 1], classes[rng.below(i)]);
  const auto drawn_per_class = [&](const std::vector<dvs::index_t>& epoch) {
    std::vector<dvs::index_t> n(sizes.size(), 0);
    for (const auto i : epoch) ++n[static_cast<std::size_t>(classes[static_cast<std::size_t>(i)])];
    return n;
  };
  // b = 0 is the balanced sampler, draw for draw.
  const dvs::ClassBalancedSampler balanced(classes, 5, 100, 9), zero(classes, 5, 100, 9, 0.0);
  CHECK(zero.epoch(2) == balanced.epoch(2));
  for (const double b : {0.3, 0.5, 1.0}) {
    CAPTURE(b);
    const dvs::ClassBalancedSampler s(classes, 5, 100, 9, b);
    CHECK(s.epoch_size() == 400);
    double sum = 0.0;
    for (const auto n : sizes)
      if (n > 0) sum += std::pow(static_cast<double>(n), b);
    dvs::index_t total = 0;
    for (std::size_t c = 0; c < sizes.size(); ++c) {
      const double exact = sizes[c] == 0 ? 0.0 : 400.0 * std::pow(static_cast<double>(sizes[c]), b) / sum;
      // Largest remainder: within one draw of the exact share; every present class drawn.
      CHECK(std::abs(static_cast<double>(s.draws(static_cast<dvs::index_t>(c))) - exact) < 1.0 + 1e-9);
      CHECK((s.draws(static_cast<dvs::index_t>(c)) > 0) == (sizes[c] > 0));
      total += s.draws(static_cast<dvs::index_t>(c));
    }
    CHECK(total == 400);
    const auto e = s.epoch(1);
    REQUIRE(static_cast<dvs::index_t>(e.size()) == 400);
    const auto n = drawn_per_class(e);
    for (std::size_t c = 0; c < sizes.size(); ++c) CHECK(n[c] == s.draws(static_cast<dvs::index_t>(c)));
    CHECK(s.draws(0) > s.draws(1));
    CHECK(s.draws(1) > s.draws(3));
  }
  // Natural frequencies: shares 318.98, 79.74, 1.20, 0.08 -> 319, 80, 1, 0 by largest remainder;
  // the 2-point class is then given one draw, taken from the largest.
  const dvs::ClassBalancedSampler natural(classes, 5, 100, 9, 1.0);
  CHECK(natural.draws(0) == 318);
  CHECK(natural.draws(1) == 80);
  CHECK(natural.draws(3) == 1);
  CHECK(natural.draws(4) == 1);
  // A class taken without replacement stays distinct at its new count.
  const auto e = natural.epoch(0);
  std::set<dvs::index_t> big;
  for (const auto i : e)
    if (classes[static_cast<std::size_t>(i)] == 0) big.insert(i);
  CHECK(big.size() == 318);
}

TEST_CASE("ClassBalancedSampler: errors") {
  const std::vector<std::int32_t> bad{0, 1, 5};
  CHECK(dvs_test::error_message([&] { dvs::ClassBalancedSampler(bad, 3, 10, 0); }).find("point 2 has class 5") !=
        std::string::npos);
  const std::vector<std::int32_t> ok{0, 1};
  CHECK_THROWS_AS(dvs::ClassBalancedSampler(ok, 2, 0, 0), dvs::error);
  CHECK_THROWS_AS(dvs::ClassBalancedSampler(ok, 0, 10, 0), dvs::error);
  CHECK_THROWS_AS(dvs::ClassBalancedSampler(ok, 2, 10, 0).epoch_shard(0, 2, 2), dvs::error);
  CHECK(dvs_test::error_message([&] { dvs::ClassBalancedSampler(ok, 2, 10, 0, -0.1); }).find("frequency_exponent") !=
        std::string::npos);
  CHECK_THROWS_AS(dvs::ClassBalancedSampler(ok, 2, 10, 0, 1.5), dvs::error);
  CHECK_THROWS_AS(dvs::ClassBalancedSampler(ok, 2, 10, 0, std::nan("")), dvs::error);
}

TEST_CASE("ClassBalancedSampler: a real Oakland segment under the 5-class map" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const auto cloud = dvs_test::read_oakland_ascii(dvs_test::oakland_file("ac"));
  const auto map = dvs::ClassMap::builtin("oakland3d-5");
  const auto classes = map.apply(cloud.labels);
  const dvs::ClassBalancedSampler sampler(classes, map.num_classes(), 1000, 1);
  std::vector<dvs::index_t> counts(5, 0);
  for (const auto c : classes)
    if (c >= 0) ++counts[static_cast<std::size_t>(c)];
  for (dvs::index_t c = 0; c < 5; ++c) CHECK(sampler.class_size(c) == counts[static_cast<std::size_t>(c)]);
  const auto e = sampler.epoch(0);
  for (const auto i : e) CHECK(classes[static_cast<std::size_t>(i)] >= 0);
  std::vector<dvs::index_t> drawn(5, 0);
  for (const auto i : e) ++drawn[static_cast<std::size_t>(classes[static_cast<std::size_t>(i)])];
  for (dvs::index_t c = 0; c < 5; ++c) CHECK(drawn[static_cast<std::size_t>(c)] == (counts[static_cast<std::size_t>(c)] > 0 ? 1000 : 0));
  MESSAGE("oakland_part2_ac classes (ground facade vegetation pole wire): " << counts[0] << " " << counts[1] << " "
                                                                            << counts[2] << " " << counts[3] << " "
                                                                            << counts[4]);
}

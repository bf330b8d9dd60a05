#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <vector>

#include "dvs/data/prior_adaptation.hpp"

namespace {

/// Posteriors under uniform priors of points drawn from a two-class scene with priors (p0, 1 - p0):
/// class c emits x ~ N(mu_c, 1), so p_u(c|x) = L_c(x) / (L_0(x) + L_1(x)).
std::vector<float> scene_posteriors(double p0, int points, unsigned seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution first(p0);
  std::normal_distribution<double> noise(0.0, 1.0);
  const double mu[2] = {-1.0, 1.0};
  std::vector<float> out;
  for (int i = 0; i < points; ++i) {
    const double x = mu[first(rng) ? 0 : 1] + noise(rng);
    const double l0 = std::exp(-0.5 * (x - mu[0]) * (x - mu[0])), l1 = std::exp(-0.5 * (x - mu[1]) * (x - mu[1]));
    out.push_back(static_cast<float>(l0 / (l0 + l1)));
    out.push_back(static_cast<float>(l1 / (l0 + l1)));
  }
  return out;
}

}  // namespace

TEST_CASE("adapt_priors recovers a scene's class priors from posteriors under uniform priors") {
  for (const double p0 : {0.9, 0.5, 0.2}) {
    const std::vector<float> p = scene_posteriors(p0, 200000, 7);
    // The mean posterior is biased towards 1/2 (the overlap of the two classes); EM is not.
    double mean0 = 0.0;
    for (std::size_t i = 0; i < p.size(); i += 2) mean0 += p[i];
    mean0 /= static_cast<double>(p.size() / 2);
    const dvs::PriorAdaptation a = dvs::adapt_priors(p, 2);
    CAPTURE(p0);
    CHECK(a.converged);
    CHECK(a.priors[0] + a.priors[1] == doctest::Approx(1.0));
    CHECK(std::abs(a.priors[0] - p0) < 0.01);
    if (p0 != 0.5) CHECK(std::abs(mean0 - p0) > 0.05);
  }
}

TEST_CASE("adapt_priors: trained priors other than uniform, and the fixed point of one-hot rows") {
  // Posteriors that assume priors q = (0.8, 0.2): p_q(c|x) ~ q_c L_c. A scene at (0.5, 0.5).
  std::vector<float> p = scene_posteriors(0.5, 100000, 3);
  const double q[2] = {0.8, 0.2};
  for (std::size_t i = 0; i < p.size(); i += 2) {
    const double a = q[0] * p[i], b = q[1] * p[i + 1];
    p[i] = static_cast<float>(a / (a + b));
    p[i + 1] = static_cast<float>(b / (a + b));
  }
  const dvs::PriorAdaptation a = dvs::adapt_priors(p, 2, q);
  CHECK(std::abs(a.priors[0] - 0.5) < 0.01);
  // Read as if trained with uniform priors, the same rows give a scene far from (0.5, 0.5).
  CHECK(dvs::adapt_priors(p, 2).priors[0] > 0.7);

  // Certain posteriors: the priors are the classes' fractions, whatever the start.
  const std::vector<float> onehot = {1, 0, 0, 0, 1, 0, 1, 0, 0, 0, 0, 1};
  const dvs::PriorAdaptation b = dvs::adapt_priors(onehot, 3);
  CHECK(b.priors[0] == doctest::Approx(0.5));
  CHECK(b.priors[1] == doctest::Approx(0.25));
  CHECK(b.priors[2] == doctest::Approx(0.25));
  CHECK(b.iterations <= 2);
  // Row weights count a row as that many points: the same as repeating it.
  const std::vector<float> rows = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const std::vector<double> counts = {3, 1, 0};
  const dvs::PriorAdaptation w = dvs::adapt_priors(rows, 3, {}, counts);
  CHECK(w.priors[0] == doctest::Approx(0.75));
  CHECK(w.priors[1] == doctest::Approx(0.25));
  CHECK(w.priors[2] == doctest::Approx(0.0));
  CHECK_THROWS_AS(dvs::adapt_priors(rows, 3, {}, std::vector<double>{1, 1}), dvs::error);
}

TEST_CASE("adapt_priors refuses what it cannot use") {
  const std::vector<float> p = {0.5f, 0.5f, 0.2f};
  CHECK_THROWS_AS(dvs::adapt_priors(p, 2), dvs::error);
  const std::vector<float> zero = {0.0f, 0.0f};
  CHECK_THROWS_WITH_AS(dvs::adapt_priors(zero, 2), doctest::Contains("positive sum"), dvs::error);
  const std::vector<float> ok = {0.5f, 0.5f};
  CHECK_THROWS_AS(dvs::adapt_priors(ok, 2, std::vector<double>{1.0}), dvs::error);
  CHECK_THROWS_AS(dvs::adapt_priors(ok, 2, std::vector<double>{1.0, 0.0}), dvs::error);
}

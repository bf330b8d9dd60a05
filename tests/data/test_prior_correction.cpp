#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "dvs/data/prior_correction.hpp"

TEST_CASE("class_frequencies counts classes 0..C-1 and ignores the rest") {
  const std::vector<std::int32_t> classes = {0, 0, 1, -1, 2, 0, 7, 1};
  const std::vector<double> f = dvs::class_frequencies(classes, 3);
  REQUIRE(f.size() == 3);
  CHECK(f[0] == doctest::Approx(3.0 / 6.0));
  CHECK(f[1] == doctest::Approx(2.0 / 6.0));
  CHECK(f[2] == doctest::Approx(1.0 / 6.0));
  const std::vector<std::int32_t> none = {-1, -1};
  CHECK_THROWS_WITH_AS(dvs::class_frequencies(none, 3), doctest::Contains("no point"), dvs::error);
}

TEST_CASE("prior_weights: f^exponent scaled to a largest weight of 1") {
  const std::vector<double> f = {0.75, 0.2, 0.05, 0.0};
  const std::vector<double> none = dvs::prior_weights(f, 0.0);
  CHECK(none == std::vector<double>{1.0, 1.0, 1.0, 1.0});
  const std::vector<double> full = dvs::prior_weights(f, 1.0);
  CHECK(full[0] == doctest::Approx(1.0));
  CHECK(full[1] == doctest::Approx(0.2 / 0.75));
  CHECK(full[2] == doctest::Approx(0.05 / 0.75));
  CHECK(full[3] == 0.0);
  const std::vector<double> half = dvs::prior_weights(f, 0.5);
  CHECK(half[2] == doctest::Approx(std::sqrt(0.05 / 0.75)));
  CHECK_THROWS_AS(dvs::prior_weights(f, -0.5), dvs::error);
  CHECK_THROWS_AS(dvs::prior_weights(std::vector<double>{0.0, 0.0}, 1.0), dvs::error);
  CHECK_THROWS_AS(dvs::prior_weights(std::vector<double>{}, 1.0), dvs::error);
}

TEST_CASE("apply_class_weights: Bayes' correction of one probability row") {
  // Uniform-prior posterior favours the rare class 1; a prior 5x smaller for it reverses that.
  const float p[2] = {0.3f, 0.7f};
  const std::vector<double> ones = {1.0, 1.0};
  CHECK(dvs::apply_class_weights(p, ones).best == 1);
  CHECK(dvs::apply_class_weights(p, ones).confidence == doctest::Approx(0.7));
  const std::vector<double> w = {1.0, 0.2};
  const dvs::WeightedChoice c = dvs::apply_class_weights(p, w);
  CHECK(c.best == 0);
  CHECK(c.confidence == doctest::Approx(0.3 / (0.3 + 0.14)));
  // Ties go to the first class, as the plain argmax; a weight of 0 rules a class out.
  const float tie[3] = {0.25f, 0.5f, 0.25f};
  CHECK(dvs::apply_class_weights(tie, std::vector<double>{2.0, 1.0, 2.0}).best == 0);
  CHECK(dvs::apply_class_weights(tie, std::vector<double>{1.0, 0.0, 1.0}).best == 0);
  CHECK(dvs::apply_class_weights(tie, std::vector<double>{0.0, 0.0, 1.0}).best == 2);
}

TEST_CASE("check_class_weights: one finite non-negative weight per class, one positive") {
  CHECK_NOTHROW(dvs::check_class_weights(std::vector<double>{1.0, 0.0}, 2));
  CHECK_THROWS_WITH_AS(dvs::check_class_weights(std::vector<double>{1.0}, 2), doctest::Contains("1 weight(s) for 2 classes"),
                       dvs::error);
  CHECK_THROWS_AS(dvs::check_class_weights(std::vector<double>{1.0, -1.0}, 2), dvs::error);
  CHECK_THROWS_AS(dvs::check_class_weights(std::vector<double>{1.0, NAN}, 2), dvs::error);
  CHECK_THROWS_AS(dvs::check_class_weights(std::vector<double>{0.0, 0.0}, 2), dvs::error);
}

// PriorTuner, recorded_prior_weights, choose_prior_correction and use_recorded_prior on hand-made cases.
#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "dvs/pipeline/prior_choice.hpp"
#include "dvs/pipeline/prior_tuning.hpp"

TEST_CASE("PriorTuner scores every exponent and picks the best mean IoU") {
  // Two classes of training frequencies 0.9 / 0.1; three points, truth 0, 0, 1.
  // a = 0:   argmax 1, 1, 1          -> IoU 0 and 1/3: mean 1/6
  // a = 0.5: weights 1, 1/3 -> 0, 0, 1 -> IoU 1 and 1: mean 1
  // a = 1:   weights 1, 1/9 -> 0, 0, 0 -> IoU 2/3 and 0: mean 1/3
  const std::vector<double> f{0.9, 0.1};
  dvs::PriorTuner tuner(f, {0.0, 0.5, 1.0});
  const std::vector<std::int32_t> truth{0, 0, 1, -1};
  const std::vector<float> p{0.4f, 0.6f, 0.45f, 0.55f, 0.2f, 0.8f, 0.9f, 0.1f};  // the ignored point counts nowhere
  tuner.add(truth, p);
  const dvs::PriorTuning t = tuner.result();
  REQUIRE(t.mean_iou.size() == 3);
  CHECK(t.mean_iou[0] == doctest::Approx(1.0 / 6.0));
  CHECK(t.mean_iou[1] == doctest::Approx(1.0));
  CHECK(t.mean_iou[2] == doctest::Approx(1.0 / 3.0));
  CHECK(t.chosen == 0.5);
  CHECK(t.chosen_miou == doctest::Approx(1.0));
  CHECK(dvs::format_prior_tuning(t).find("chosen 0.5 (mIoU 1.0000)") != std::string::npos);

  CHECK_THROWS_WITH_AS(tuner.add(truth, std::vector<float>(3, 0.5f)), doctest::Contains("probabilities for 4 points"),
                       dvs::error);
  dvs::PriorTuner empty(f, {0.0, 1.0});
  CHECK_THROWS_WITH_AS(empty.result(), doctest::Contains("no labelled point"), dvs::error);
}

TEST_CASE("PriorTuner: a tie goes to the smaller exponent") {
  // Every exponent gives the same labels: 0 wins.
  dvs::PriorTuner tuner(std::vector<double>{0.5, 0.5}, {0.0, 0.5, 1.0});
  tuner.add(std::vector<std::int32_t>{0, 1}, std::vector<float>{0.7f, 0.3f, 0.2f, 0.8f});
  CHECK(tuner.result().chosen == 0.0);
}

TEST_CASE("recorded_prior_weights follows the checkpoint unless an exponent is given") {
  dvs::ModelInfo info;
  CHECK(dvs::recorded_prior_weights(info).empty());  // nothing recorded
  info.class_frequencies = {0.8, 0.2};
  CHECK(dvs::recorded_prior_weights(info).empty());  // frequencies but no exponent
  info.prior_exponent = 1.0;
  const auto w = dvs::recorded_prior_weights(info);
  REQUIRE(w.size() == 2);
  CHECK(w[0] == doctest::Approx(1.0));
  CHECK(w[1] == doctest::Approx(0.25));
  const auto half = dvs::recorded_prior_weights(info, 0.5);
  CHECK(half[1] == doctest::Approx(0.5));
  CHECK(dvs::recorded_prior_weights(info, 0.0).empty());  // 0 switches the correction off
}

namespace {

/// Two classes, class c emitting x ~ N(2c - 1, 1); the rows are the posteriors under uniform
/// priors, as of a network trained on class-balanced samples.
void two_class_points(int points0, int points1, unsigned seed, std::vector<std::int32_t>& truth, std::vector<float>& rows) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < (c == 0 ? points0 : points1); ++i) {
      const double x = 2.0 * c - 1.0 + noise(rng);
      const double l0 = std::exp(-0.5 * (x + 1.0) * (x + 1.0)), l1 = std::exp(-0.5 * (x - 1.0) * (x - 1.0));
      truth.push_back(c);
      rows.push_back(static_cast<float>(l0 / (l0 + l1)));
      rows.push_back(static_cast<float>(l1 / (l0 + l1)));
    }
}

}  // namespace

TEST_CASE("choose_prior_correction adapts where a fixed correction fits the file's mix alone, and keeps a fixed fallback") {
  // The file has the training mix (class 1 at 5 %): f^1 is Bayes' rule there, but where class 1
  // is eight times as likely (odds) the scene's own priors label far better (tests/eval/
  // test_prior_shift.cpp works the same case through compare_prior_corrections).
  std::vector<std::int32_t> truth;
  std::vector<float> rows;
  two_class_points(9500, 500, 3, truth, rows);
  truth.push_back(-1);  // an unlabelled point counts nowhere
  rows.insert(rows.end(), {0.9f, 0.1f});
  const std::vector<double> f{0.95, 0.05};
  const std::vector<std::string> names{"a", "b"};
  const dvs::PriorChoice choice = dvs::choose_prior_correction(truth, rows, names, f);
  REQUIRE(choice.corrections.size() == 7);  // f^0 .. f^1 by 0.25, then EM^0.5 and EM^1
  CHECK(choice.corrections[0].name == "training-file frequencies ^ 0");
  CHECK(choice.corrections[6].name == "adapted priors ^ 1");
  REQUIRE(choice.scenes.size() == 5);  // own mix, each class times and divided by 8
  const dvs::PriorShiftComparison& r = choice.comparison;
  CHECK(choice.corrections[r.chosen].adapt);
  CHECK(choice.adapt_exponent == choice.corrections[r.chosen].exponent);
  // Recorded beside the adapted choice: the fixed correction of least regret.
  std::size_t fixed = 0;
  for (std::size_t k = 1; k < 5; ++k)
    if (r.regret[k] < r.regret[fixed]) fixed = k;
  CHECK(choice.exponent == choice.corrections[fixed].exponent);
  for (std::size_t k = 0; k < 5; ++k) CHECK(r.regret[k] > r.regret[r.chosen]);
  const std::string text = dvs::format_prior_choice(choice);
  CHECK(text.find("adapted priors ^ ") != std::string::npos);
  CHECK(text.find("<- chosen") != std::string::npos);
  CHECK(text.find("the fixed correction of least regret, recorded beside: training-file frequencies ^ ") != std::string::npos);

  // Without adapted candidates the choice is the fixed one of least regret, with no fallback line.
  dvs::PriorChoiceConfig fixed_only;
  fixed_only.adapt_exponents.clear();
  const dvs::PriorChoice f_only = dvs::choose_prior_correction(truth, rows, names, f, fixed_only);
  CHECK(f_only.adapt_exponent < 0.0);
  CHECK(f_only.exponent == choice.exponent);
  CHECK(f_only.comparison.chosen == fixed);
  CHECK(dvs::format_prior_choice(f_only).find("recorded beside") == std::string::npos);

  CHECK_THROWS_WITH_AS(dvs::choose_prior_correction(truth, rows, names, std::vector<double>{1.0}), doctest::Contains("1 class frequencies for 2 classes"),
                       dvs::error);
  dvs::PriorChoiceConfig none;
  none.exponents.clear();
  CHECK_THROWS_WITH_AS(dvs::choose_prior_correction(truth, rows, names, f, none), doctest::Contains("no fixed exponent"), dvs::error);
}

TEST_CASE("use_recorded_prior: adapted priors where recorded, else the recorded f^a") {
  dvs::ModelInfo info;
  info.class_frequencies = {0.8, 0.2};
  dvs::ClassifyConfig config;
  config.class_weights = {1.0, 2.0};
  dvs::use_recorded_prior(info, config);  // nothing recorded: no correction
  CHECK(config.class_weights.empty());
  CHECK(config.adapt_prior_exponent < 0.0);
  info.prior_exponent = 0.5;
  dvs::use_recorded_prior(info, config);
  CHECK(config.class_weights == dvs::prior_weights(info.class_frequencies, 0.5));
  CHECK(config.adapt_prior_exponent < 0.0);
  info.prior_adapt_exponent = 1.0;
  dvs::use_recorded_prior(info, config);
  CHECK(config.class_weights.empty());
  CHECK(config.adapt_prior_exponent == 1.0);
}

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "dvs/data/prior_adaptation.hpp"
#include "dvs/data/prior_correction.hpp"
#include "dvs/eval/confusion_matrix.hpp"
#include "dvs/eval/prior_shift.hpp"

namespace {

/// A labelled file of two classes: class c emits x ~ N(mu_c, 1); the rows are the posteriors
/// under uniform priors (as of a network trained on class-balanced samples).
struct TwoClassFile {
  std::vector<std::int32_t> truth;
  std::vector<float> probabilities;
};

TwoClassFile two_class_file(int points0, int points1, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const double mu[2] = {-1.0, 1.0};
  TwoClassFile f;
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < (c == 0 ? points0 : points1); ++i) {
      const double x = mu[c] + noise(rng);
      const double l0 = std::exp(-0.5 * (x - mu[0]) * (x - mu[0])), l1 = std::exp(-0.5 * (x - mu[1]) * (x - mu[1]));
      f.truth.push_back(c);
      f.probabilities.push_back(static_cast<float>(l0 / (l0 + l1)));
      f.probabilities.push_back(static_cast<float>(l1 / (l0 + l1)));
    }
  return f;
}

}  // namespace

TEST_CASE("shifted_class_mix multiplies one class's odds and keeps the others' ratios") {
  const std::vector<double> mix{0.7, 0.2, 0.1};
  const std::vector<double> up = dvs::shifted_class_mix(mix, 2, 8.0);
  CHECK(up[0] + up[1] + up[2] == doctest::Approx(1.0));
  CHECK(up[2] / (1.0 - up[2]) == doctest::Approx(8.0 * 0.1 / 0.9));
  CHECK(up[0] / up[1] == doctest::Approx(3.5));
  const std::vector<double> down = dvs::shifted_class_mix(mix, 0, 1.0 / 8.0);
  CHECK(down[0] / (1.0 - down[0]) == doctest::Approx(0.7 / 0.3 / 8.0));
  CHECK(down[1] / down[2] == doctest::Approx(2.0));
  CHECK_THROWS_WITH_AS(dvs::shifted_class_mix(std::vector<double>{1.0, 0.0}, 1, 8.0), doctest::Contains("share in (0, 1)"), dvs::error);
  CHECK_THROWS_AS(dvs::shifted_class_mix(mix, 3, 8.0), dvs::error);
  CHECK_THROWS_AS(dvs::shifted_class_mix(mix, 0, 0.0), dvs::error);
}

TEST_CASE("class_mix_scenes: the own mix, then each class present times and divided by each factor") {
  const std::vector<std::string> names{"ground", "wire", "pole"};
  const std::vector<double> factors{4.0, 8.0};
  const auto scenes = dvs::class_mix_scenes(std::vector<double>{0.9, 0.1, 0.0}, names, factors);
  REQUIRE(scenes.size() == 1 + 2 * 2 * 2);  // pole has no share to shift
  CHECK(scenes[0].name == "own mix");
  CHECK(scenes[1].name == "ground x4");
  CHECK(scenes[2].name == "ground /4");
  CHECK(scenes[8].name == "wire /8");
  CHECK(scenes[3].mix[1] / (1.0 - scenes[3].mix[1]) == doctest::Approx(4.0 * 0.1 / 0.9));
  for (const auto& s : scenes) CHECK(s.mix[2] == 0.0);
  CHECK_THROWS_AS(dvs::class_mix_scenes(std::vector<double>{0.5, 0.5}, names, factors), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::class_mix_scenes(std::vector<double>{0.5, 0.25, 0.25}, names, std::vector<double>{1.0}),
                       doctest::Contains("> 1"), dvs::error);
}

TEST_CASE("compare_prior_corrections equals scoring the file resampled by copying its points") {
  // Three classes of 40, 25 and 10 points with random rows; the scene copies them 1, 3 and 7
  // times. The reference builds those copies and scores them directly.
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.01f, 1.0f);
  std::vector<std::int32_t> truth;
  std::vector<float> rows;
  const int counts[3] = {40, 25, 10}, copies[3] = {1, 3, 7};
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < counts[c]; ++i) {
      truth.push_back(c);
      float r[3] = {u(rng), u(rng), u(rng)};
      r[c] *= 1.5f;  // a weak classifier
      const float s = r[0] + r[1] + r[2];
      for (float v : r) rows.push_back(v / s);
    }
  truth.push_back(-1);  // not scored, and no weight in the scene
  rows.insert(rows.end(), {0.0f, 0.0f, 1.0f});
  double total = 0.0;
  for (int c = 0; c < 3; ++c) total += counts[c] * copies[c];
  const dvs::ClassMixScene scene{"copies", {counts[0] * copies[0] / total, counts[1] * copies[1] / total, counts[2] * copies[2] / total}};
  const std::vector<dvs::PriorCorrection> corrections{
      {"none", {1.0, 1.0, 1.0}, false, 0.0}, {"fixed", {0.6, 0.3, 0.1}, false, 1.0}, {"adapted", {}, true, 1.0}, {"adapted half", {}, true, 0.5}};
  const dvs::PriorShiftComparison result = dvs::compare_prior_corrections(truth, rows, 3, std::vector{scene}, corrections);

  std::vector<std::int32_t> copied_truth;
  std::vector<float> copied_rows;
  for (std::size_t i = 0; i + 1 < truth.size(); ++i)
    for (int k = 0; k < copies[truth[i]]; ++k) {
      copied_truth.push_back(truth[i]);
      copied_rows.insert(copied_rows.end(), rows.begin() + static_cast<long>(3 * i), rows.begin() + static_cast<long>(3 * i + 3));
    }
  for (std::size_t k = 0; k < corrections.size(); ++k) {
    std::vector<double> weights = corrections[k].weights;
    if (corrections[k].adapt)
      weights = dvs::prior_weights(dvs::adapt_priors(copied_rows, 3).priors, corrections[k].exponent);
    dvs::ConfusionMatrix cm(3);
    for (std::size_t i = 0; i < copied_truth.size(); ++i)
      cm.add(copied_truth[i], dvs::apply_class_weights(copied_rows.data() + 3 * i, weights).best);
    CAPTURE(corrections[k].name);
    CHECK(result.mean_iou[k][0] == doctest::Approx(cm.mean_iou()).epsilon(1e-9));
    CHECK(result.worst[k] == result.mean_iou[k][0]);
    CHECK(result.mean[k] == doctest::Approx(result.mean_iou[k][0]));
  }
  // One scene: the regret is the gap to the scene's best correction, and the best is chosen.
  double best = 0.0;
  for (const auto& row : result.mean_iou) best = std::max(best, row[0]);
  for (std::size_t k = 0; k < corrections.size(); ++k) CHECK(result.regret[k] == doctest::Approx(best - result.mean_iou[k][0]));
  CHECK(result.mean_iou[result.chosen][0] == best);
}

TEST_CASE("a correction fixed to the training mix wins its own mix and loses the shifted scenes to adapted priors") {
  // The file has the training files' mix (class 1 at 5 %); the fixed correction f^1 is Bayes'
  // rule for that mix. Where class 1 is eight times as likely (odds), the scene's own priors
  // (EM) label far better; where it is an eighth, f^1 over-predicts it and, in IoU, gains a
  // little. The scene where class 1 is rarest is the worst for every correction, so the best
  // worst scene would keep f^1; the least regret chooses EM.
  const TwoClassFile file = two_class_file(95000, 5000, 3);
  const std::vector<double> f{0.95, 0.05};
  const std::vector<dvs::PriorCorrection> corrections{{"f^1", dvs::prior_weights(f, 1.0), false, 1.0},
                                                      {"none", {1.0, 1.0}, false, 0.0},
                                                      {"EM^1", {}, true, 1.0}};
  const std::vector<std::string> names{"a", "b"};
  const auto scenes = dvs::class_mix_scenes(f, names, std::vector<double>{8.0});
  REQUIRE(scenes.size() == 5);
  REQUIRE(scenes[2].mix[1] > 0.25);  // "a /8": class 1 common
  REQUIRE(scenes[1].mix[1] < 0.01);  // "a x8": class 1 rare
  const dvs::PriorShiftComparison r = dvs::compare_prior_corrections(file.truth, file.probabilities, 2, scenes, corrections);
  CHECK(r.mean_iou[0][0] >= r.mean_iou[2][0] - 0.005);  // EM recovers nearly the same priors there
  CHECK(r.mean_iou[0][0] > r.mean_iou[1][0] + 0.05);
  CHECK(r.mean_iou[2][2] > r.mean_iou[0][2] + 0.1);
  CHECK(r.mean_iou[0][1] > r.mean_iou[2][1]);
  CHECK(r.worst[0] > r.worst[2]);
  CHECK(r.mean[2] > r.mean[0]);
  CHECK(r.chosen == 2);
  for (std::size_t k = 0; k < corrections.size(); ++k) {
    double lowest = 1.0, regret = 0.0;
    for (std::size_t s = 0; s < scenes.size(); ++s) {
      lowest = std::min(lowest, r.mean_iou[k][s]);
      double best = 0.0;
      for (const auto& row : r.mean_iou) best = std::max(best, row[s]);
      regret = std::max(regret, best - r.mean_iou[k][s]);
    }
    CHECK(r.worst[k] == lowest);
    CHECK(r.regret[k] == doctest::Approx(regret));
  }
  CHECK(r.regret[2] < r.regret[0]);
  CHECK(r.regret[2] < r.regret[1]);
}

TEST_CASE("compare_prior_corrections refuses scenes it cannot draw and rows of the wrong size") {
  const TwoClassFile file = two_class_file(10, 0, 1);
  const std::vector<dvs::PriorCorrection> none{{"none", {1.0, 1.0}, false, 0.0}};
  CHECK_THROWS_WITH_AS(dvs::compare_prior_corrections(file.truth, file.probabilities, 2, std::vector{dvs::ClassMixScene{"half", {0.5, 0.5}}}, none),
                       doctest::Contains("no point has it"), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::compare_prior_corrections(file.truth, file.probabilities, 2, std::vector{dvs::ClassMixScene{"bad", {0.5, 0.4}}}, none),
                       doctest::Contains("sum to"), dvs::error);
  CHECK_THROWS_AS(dvs::compare_prior_corrections(file.truth, file.probabilities, 3, std::vector{dvs::ClassMixScene{"own", {1.0, 0.0, 0.0}}}, none),
                  dvs::error);
  CHECK_THROWS_AS(dvs::compare_prior_corrections(file.truth, file.probabilities, 2, std::vector<dvs::ClassMixScene>{}, none), dvs::error);
}

// PriorTuner and recorded_prior_weights on hand-made cases whose answers are worked out below.
#include <doctest/doctest.h>

#include <cmath>
#include <vector>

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

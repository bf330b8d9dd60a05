#pragma once
/// \file
/// The mean of several classifications' class probabilities for the same points (an ensemble).
///
/// Why: two trainings of one network on the same files, differing only in their seed, were
/// measured 6 mIoU points apart on the same scoring files (docs/results.md); averaging their
/// posteriors is the usual way to spend more training on less variance (soft voting, as the
/// test-time views of classify_cloud average one network's). The mean of posteriors is itself a
/// posterior, so the prior corrections (prior_correction.hpp, prior_adaptation.hpp) apply to it
/// unchanged.
#include <cmath>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"

namespace dvs {

/// The element-wise mean of `members` (each one row of num_classes probabilities per point, the
/// same points in the same order). Throws if there is no member, if the members differ in size,
/// if a size is not a whole number of rows, or if a value is not a probability (in [0, 1], with 1e-5 of slack above 1 for
/// rounding in files written by other programs).
DVS_INLINE std::vector<float> average_probability_rows(std::span<const std::vector<float>> members, index_t num_classes);
#if DVS_BODIES
DVS_INLINE std::vector<float> average_probability_rows(std::span<const std::vector<float>> members, index_t num_classes) {
  if (members.empty()) fail("average_probability_rows", "no classification to average");
  if (num_classes < 1) fail("average_probability_rows", "num_classes must be at least 1");
  const std::size_t size = members.front().size();
  if (size % static_cast<std::size_t>(num_classes) != 0)
    fail("average_probability_rows", std::to_string(size) + " values are not rows of " + std::to_string(num_classes) + " classes");
  for (std::size_t m = 1; m < members.size(); ++m)
    if (members[m].size() != size)
      fail("average_probability_rows", "classification " + std::to_string(m + 1) + " has " + std::to_string(members[m].size()) +
                                           " probabilities where the first has " + std::to_string(size));
  // Summed in double: with many members the float sum would round differently by member order.
  std::vector<double> sum(size, 0.0);
  for (std::size_t m = 0; m < members.size(); ++m)
    for (std::size_t i = 0; i < size; ++i) {
      const float p = members[m][i];
      if (!(p >= 0.0f && p <= 1.0f + 1e-5f))
        fail("average_probability_rows", "classification " + std::to_string(m + 1) + ", value " + std::to_string(i) +
                                             ": expected a probability in [0, 1], got " + std::to_string(p));
      sum[i] += static_cast<double>(p);
    }
  std::vector<float> mean(size);
  const double count = static_cast<double>(members.size());
  for (std::size_t i = 0; i < size; ++i) mean[i] = static_cast<float>(sum[i] / count);
  return mean;
}
#endif  // DVS_BODIES

}  // namespace dvs

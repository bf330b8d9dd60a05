#pragma once
/// \file
/// Prior correction of a class-balanced network's posteriors.
///
/// Training draws the same number of centres from every class, so the softmax estimates the
/// posterior under uniform class priors, p_u(c|x) ~ p(x|c). In a street scan the classes are far
/// from uniform (Oakland: ground ~75 % of the points, wire ~0.2 %), and the rare classes are then
/// predicted several times as often as they occur. Bayes' rule gives the posterior under the
/// scene's priors pi_c as p(c|x) ~ p_u(c|x) * pi_c; the full correction suits overall accuracy
/// but sacrifices the rare classes' recall, which mean IoU weighs as much as ground's. A tempered
/// weight w_c = pi_c^alpha, alpha in [0, 1] chosen on labelled data that is not scored, moves
/// between the two (alpha 0: the network's own argmax).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"

namespace dvs {

/// Fraction of each class 0..num_classes-1 among `classes`; entries outside that range (-1:
/// ignored points) are not counted. Throws if no entry is counted.
DVS_INLINE std::vector<double> class_frequencies(std::span<const std::int32_t> classes, index_t num_classes);
#if DVS_BODIES
DVS_INLINE std::vector<double> class_frequencies(std::span<const std::int32_t> classes, index_t num_classes) {
  if (num_classes < 1) fail("class_frequencies", "num_classes must be at least 1");
  std::vector<double> counts(static_cast<std::size_t>(num_classes), 0.0);
  double total = 0.0;
  for (const auto c : classes)
    if (c >= 0 && c < num_classes) {
      counts[static_cast<std::size_t>(c)] += 1.0;
      total += 1.0;
    }
  if (total == 0.0) fail("class_frequencies", "no point of classes 0.." + std::to_string(num_classes - 1));
  for (auto& v : counts) v /= total;
  return counts;
}
#endif  // DVS_BODIES

/// Weights w_c = f_c^exponent, scaled so that the largest is 1 (the argmax only depends on their
/// ratios; the scaling keeps them readable). exponent 0 gives all ones, also for a class of
/// frequency 0; with exponent > 0 such a class gets weight 0 (it cannot be predicted).
DVS_INLINE std::vector<double> prior_weights(std::span<const double> frequencies, double exponent);
#if DVS_BODIES
DVS_INLINE std::vector<double> prior_weights(std::span<const double> frequencies, double exponent) {
  if (frequencies.empty()) fail("prior_weights", "no class frequency");
  if (!(exponent >= 0.0) || !std::isfinite(exponent)) fail("prior_weights", "the exponent must be a number >= 0");
  std::vector<double> w(frequencies.size());
  for (std::size_t c = 0; c < w.size(); ++c) {
    const double f = frequencies[c];
    if (!(f >= 0.0) || !std::isfinite(f)) fail("prior_weights", "class frequencies must be finite and >= 0");
    w[c] = exponent == 0.0 ? 1.0 : std::pow(f, exponent);
  }
  const double top = *std::max_element(w.begin(), w.end());
  if (!(top > 0.0)) fail("prior_weights", "every class has frequency 0");
  for (auto& v : w) v /= top;
  return w;
}
#endif  // DVS_BODIES

/// Checks a weight vector for apply_class_weights(): one finite weight >= 0 per class, not all 0.
DVS_INLINE void check_class_weights(std::span<const double> weights, index_t num_classes);
#if DVS_BODIES
DVS_INLINE void check_class_weights(std::span<const double> weights, index_t num_classes) {
  if (static_cast<index_t>(weights.size()) != num_classes)
    fail("class weights", std::to_string(weights.size()) + " weight(s) for " + std::to_string(num_classes) + " classes");
  bool any = false;
  for (const double w : weights) {
    if (!(w >= 0.0) || !std::isfinite(w)) fail("class weights", "every weight must be finite and >= 0");
    any = any || w > 0.0;
  }
  if (!any) fail("class weights", "at least one weight must be positive");
}
#endif  // DVS_BODIES

/// The class of one probability row after weighting, and its weighted, renormalised probability.
struct WeightedChoice {
  std::int32_t best = 0;
  float confidence = 0.0f;
};

/// argmax_c p_c * w_c over one row of `weights.size()` probabilities; the first class wins ties,
/// as the plain argmax. Confidence: p_best w_best / sum_c p_c w_c (the corrected posterior).
/// Weights must satisfy check_class_weights().
DVS_INLINE WeightedChoice apply_class_weights(const float* probabilities, std::span<const double> weights);
#if DVS_BODIES
DVS_INLINE WeightedChoice apply_class_weights(const float* probabilities, std::span<const double> weights) {
  WeightedChoice out;
  double best = -1.0, sum = 0.0;
  for (std::size_t c = 0; c < weights.size(); ++c) {
    const double v = static_cast<double>(probabilities[c]) * weights[c];
    sum += v;
    if (v > best) {
      best = v;
      out.best = static_cast<std::int32_t>(c);
    }
  }
  out.confidence = sum > 0.0 ? static_cast<float>(best / sum) : 0.0f;
  return out;
}
#endif  // DVS_BODIES

}  // namespace dvs

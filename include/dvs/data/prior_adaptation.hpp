#pragma once
/// \file
/// Class priors of one scene estimated from the network's own posteriors (Saerens, Latinne and
/// Decaestecker, "Adjusting the outputs of a classifier to new a priori probabilities: a simple
/// procedure", Neural Computation 14, 2002).
///
/// Why: prior_correction.hpp multiplies the posteriors by the *training* files' class frequencies,
/// which suits a scene with the same class mix; a street where wire is eight times as frequent
/// then loses most of its wire. The scene's own priors pi are unknown, but they are the maximum of
/// the likelihood of its points, sum_i log sum_c (pi_c / q_c) p_q(c|x_i), where p_q are the
/// network's posteriors under the priors q it was trained with (uniform for dvs train's
/// class-balanced sampling). EM reaches that maximum: re-weight every point's posterior by
/// pi_c / q_c, renormalise, and take the mean as the next pi. The log-likelihood is concave in pi,
/// so the start does not change the answer, only the number of iterations.
#include <algorithm>
#include <cmath>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"

namespace dvs {

/// What adapt_priors() found.
struct PriorAdaptation {
  std::vector<double> priors;  ///< the scene's estimated class priors (sum 1)
  int iterations = 0;          ///< EM steps taken
  bool converged = false;      ///< the last step moved no prior by more than the tolerance
};

/// EM over `probabilities` (one row of num_classes values per point, each row summing to about 1;
/// rows summing to 0 are skipped). `trained_priors`: the priors q the posteriors assume (empty:
/// uniform, as after class-balanced training). `row_weights`: how many points each row stands for
/// (empty: one each; e.g. a subsampled centre's points). Stops when no prior moves by more than
/// `tolerance`, or after `max_iterations` steps.
DVS_INLINE PriorAdaptation adapt_priors(std::span<const float> probabilities, index_t num_classes,
                                        std::span<const double> trained_priors = {},
                                        std::span<const double> row_weights = {}, int max_iterations = 200,
                                        double tolerance = 1e-7);
#if DVS_BODIES
DVS_INLINE PriorAdaptation adapt_priors(std::span<const float> probabilities, index_t num_classes,
                                        std::span<const double> trained_priors, std::span<const double> row_weights,
                                        int max_iterations, double tolerance) {
  if (num_classes < 1) fail("adapt_priors", "num_classes must be at least 1");
  const auto classes = static_cast<std::size_t>(num_classes);
  if (probabilities.empty() || probabilities.size() % classes != 0)
    fail("adapt_priors", std::to_string(probabilities.size()) + " probabilities are not rows of " +
                             std::to_string(num_classes) + " classes");
  if (max_iterations < 1) fail("adapt_priors", "max_iterations must be at least 1");
  std::vector<double> q(classes, 1.0 / static_cast<double>(classes));
  if (!trained_priors.empty()) {
    if (trained_priors.size() != classes)
      fail("adapt_priors", std::to_string(trained_priors.size()) + " trained priors for " + std::to_string(num_classes) +
                               " classes");
    for (std::size_t c = 0; c < classes; ++c) {
      if (!(trained_priors[c] > 0.0) || !std::isfinite(trained_priors[c]))
        fail("adapt_priors", "trained priors must be finite and > 0");
      q[c] = trained_priors[c];
    }
  }
  const std::size_t rows = probabilities.size() / classes;
  if (!row_weights.empty() && row_weights.size() != rows)
    fail("adapt_priors", std::to_string(row_weights.size()) + " row weights for " + std::to_string(rows) + " rows");
  for (const double w : row_weights)
    if (!(w >= 0.0) || !std::isfinite(w)) fail("adapt_priors", "row weights must be finite and >= 0");
  PriorAdaptation out;
  out.priors = q;
  std::vector<double> ratio(classes), next(classes);
  for (out.iterations = 1; out.iterations <= max_iterations; ++out.iterations) {
    for (std::size_t c = 0; c < classes; ++c) ratio[c] = out.priors[c] / q[c];
    std::fill(next.begin(), next.end(), 0.0);
    double counted = 0.0;
    for (std::size_t i = 0; i < rows; ++i) {
      const float* p = probabilities.data() + i * classes;
      double sum = 0.0;
      for (std::size_t c = 0; c < classes; ++c) sum += ratio[c] * static_cast<double>(p[c]);
      const double weight = row_weights.empty() ? 1.0 : row_weights[i];
      if (!(sum > 0.0) || weight == 0.0) continue;
      for (std::size_t c = 0; c < classes; ++c) next[c] += weight * ratio[c] * static_cast<double>(p[c]) / sum;
      counted += weight;
    }
    if (counted == 0.0) fail("adapt_priors", "no row of probabilities has a positive sum (and weight)");
    double moved = 0.0;
    for (std::size_t c = 0; c < classes; ++c) {
      next[c] /= counted;
      moved = std::max(moved, std::abs(next[c] - out.priors[c]));
    }
    out.priors = next;
    if (moved <= tolerance) {
      out.converged = true;
      break;
    }
  }
  out.iterations = std::min(out.iterations, max_iterations);
  return out;
}
#endif  // DVS_BODIES

}  // namespace dvs

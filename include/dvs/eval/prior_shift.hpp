#pragma once
/// \file
/// Prior corrections compared under class-mix shifts of one labelled file.
///
/// Why: a prior correction chosen on a validation file is chosen for that file's class mix. When
/// the validation file's mix is that of the training files (as Oakland's al is of its half), a
/// correction that suppresses a class by its training frequency and one that follows the scene's
/// own priors score alike there, yet differ by points on a street where that class is eight times
/// as frequent. The scenes below keep the file's points but change how often each class occurs:
/// every point of true class c stands for m_c copies (m_c = mix_c / count_c, scaled to integers),
/// which is what resampling the file to that mix with replacement gives in expectation, without
/// its sampling noise. A fixed correction labels each point as in the file itself; a correction
/// that adapts to the scene (EM, prior_adaptation.hpp) sees the copies. Each correction is scored
/// by the mean IoU of every scene, and the one chosen is the one that falls least short of the
/// best correction of any scene (minimax regret). Not the best worst scene: a scene where a class
/// is rarest has the lowest mIoU under every correction, and there a correction that over-predicts
/// that class gains a little, while it may lose ten points where the class is common.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/prior_adaptation.hpp"
#include "dvs/data/prior_correction.hpp"
#include "dvs/eval/confusion_matrix.hpp"

namespace dvs {

/// One prior correction: fixed class weights, or weights pi^exponent from the scene's own priors
/// pi (EM on the probabilities of the scene's points, weighted as the scene weighs them).
struct PriorCorrection {
  std::string name;
  std::vector<double> weights;  ///< fixed weights (when !adapt)
  bool adapt = false;
  double exponent = 1.0;  ///< with adapt: pi^exponent
};

/// A scene: the labelled file with its classes at these shares (one per class, sum 1; 0: none).
struct ClassMixScene {
  std::string name;
  std::vector<double> mix;
};

/// What compare_prior_corrections() found.
struct PriorShiftComparison {
  std::vector<std::vector<double>> mean_iou;  ///< [correction][scene]
  std::vector<double> worst;                  ///< per correction: its lowest scene mIoU
  std::vector<double> mean;                   ///< per correction: the mean over scenes
  /// per correction: the most it falls short of the scene's best correction, over the scenes
  std::vector<double> regret;
  std::size_t chosen = 0;  ///< the least regret; ties: the best mean, then the first
};

/// `mix` with class c's odds multiplied by `factor` (the other classes keep their ratios):
/// s' = factor s / (factor s + 1 - s), so a share stays below 1 however large the factor.
DVS_INLINE std::vector<double> shifted_class_mix(std::span<const double> mix, index_t c, double factor);

/// The scenes: the file's own mix, then, for each factor F and each class present and not alone,
/// that class's odds times F and times 1/F.
DVS_INLINE std::vector<ClassMixScene> class_mix_scenes(std::span<const double> own_mix,
                                                       std::span<const std::string> class_names,
                                                       std::span<const double> factors);

/// Each correction on each scene. `truth`: one class per point (-1: not scored, no weight);
/// `probabilities`: one row of num_classes per point. A scene that gives weight to a class the
/// file lacks is refused.
DVS_INLINE PriorShiftComparison compare_prior_corrections(std::span<const std::int32_t> truth,
                                                          std::span<const float> probabilities, index_t num_classes,
                                                          std::span<const ClassMixScene> scenes,
                                                          std::span<const PriorCorrection> corrections);

#if DVS_BODIES
DVS_INLINE std::vector<double> shifted_class_mix(std::span<const double> mix, index_t c, double factor) {
  if (c < 0 || static_cast<std::size_t>(c) >= mix.size()) fail("shifted_class_mix", "class " + std::to_string(c) + " outside the mix");
  if (!(factor > 0.0) || !std::isfinite(factor)) fail("shifted_class_mix", "the factor must be finite and > 0");
  const double s = mix[static_cast<std::size_t>(c)];
  if (!(s > 0.0 && s < 1.0)) fail("shifted_class_mix", "class " + std::to_string(c) + " must have a share in (0, 1)");
  const double shifted = factor * s / (factor * s + 1.0 - s);
  std::vector<double> out(mix.begin(), mix.end());
  for (std::size_t k = 0; k < out.size(); ++k) out[k] *= (1.0 - shifted) / (1.0 - s);
  out[static_cast<std::size_t>(c)] = shifted;
  return out;
}

DVS_INLINE std::vector<ClassMixScene> class_mix_scenes(std::span<const double> own_mix,
                                                       std::span<const std::string> class_names,
                                                       std::span<const double> factors) {
  if (class_names.size() != own_mix.size())
    fail("class_mix_scenes", std::to_string(class_names.size()) + " names for " + std::to_string(own_mix.size()) + " classes");
  std::vector<ClassMixScene> out{{"own mix", std::vector<double>(own_mix.begin(), own_mix.end())}};
  for (const double f : factors) {
    if (!(f > 1.0) || !std::isfinite(f)) fail("class_mix_scenes", "a shift factor must be finite and > 1");
    for (std::size_t c = 0; c < own_mix.size(); ++c) {
      if (!(own_mix[c] > 0.0 && own_mix[c] < 1.0)) continue;
      char text[64];
      std::snprintf(text, sizeof text, "%g", f);
      for (const double g : {f, 1.0 / f})
        out.push_back({class_names[c] + (g > 1.0 ? " x" : " /") + text, shifted_class_mix(own_mix, static_cast<index_t>(c), g)});
    }
  }
  return out;
}

DVS_INLINE PriorShiftComparison compare_prior_corrections(std::span<const std::int32_t> truth,
                                                          std::span<const float> probabilities, index_t num_classes,
                                                          std::span<const ClassMixScene> scenes,
                                                          std::span<const PriorCorrection> corrections) {
  if (num_classes < 1) fail("compare_prior_corrections", "num_classes must be at least 1");
  const auto classes = static_cast<std::size_t>(num_classes);
  if (probabilities.size() != truth.size() * classes)
    fail("compare_prior_corrections", std::to_string(probabilities.size()) + " probabilities for " +
                                          std::to_string(truth.size()) + " points of " + std::to_string(num_classes) + " classes");
  if (scenes.empty() || corrections.empty()) fail("compare_prior_corrections", "no scene or no correction");
  std::vector<std::int64_t> count(classes, 0);
  for (const std::int32_t t : truth) {
    if (t == -1) continue;
    if (t < 0 || static_cast<std::size_t>(t) >= classes)
      fail("compare_prior_corrections", "true class " + std::to_string(t) + " outside 0.." + std::to_string(num_classes - 1));
    ++count[static_cast<std::size_t>(t)];
  }
  for (const PriorCorrection& k : corrections)
    if (!k.adapt) check_class_weights(k.weights, num_classes);

  // Integer copies keep ConfusionMatrix's counts exact. 2^50 copies in all: a class of n points
  // at share s is off by at most 0.5 n / (2^50 s) of its share (1e-7 for 10^6 points at 10^-4),
  // and every sum of counts stays exact in the doubles the metrics are taken in (< 2^53).
  const double total_copies = 1125899906842624.0;
  std::vector<std::vector<std::int64_t>> copies;
  for (const ClassMixScene& scene : scenes) {
    if (scene.mix.size() != classes)
      fail("compare_prior_corrections", "scene '" + scene.name + "' has " + std::to_string(scene.mix.size()) + " shares for " +
                                            std::to_string(num_classes) + " classes");
    double sum = 0.0;
    for (const double s : scene.mix) {
      if (!(s >= 0.0) || !std::isfinite(s)) fail("compare_prior_corrections", "scene '" + scene.name + "': shares must be >= 0");
      sum += s;
    }
    if (!(std::abs(sum - 1.0) < 1e-6)) fail("compare_prior_corrections", "scene '" + scene.name + "': shares sum to " + std::to_string(sum));
    std::vector<std::int64_t> m(classes, 0);
    for (std::size_t c = 0; c < classes; ++c) {
      if (scene.mix[c] == 0.0) continue;
      if (count[c] == 0)
        fail("compare_prior_corrections", "scene '" + scene.name + "' gives class " + std::to_string(c) + " a share, but no point has it");
      m[c] = std::max<std::int64_t>(1, std::llround(total_copies * scene.mix[c] / static_cast<double>(count[c])));
    }
    copies.push_back(std::move(m));
  }

  // The file's confusion matrix under some weights; a scene scales its row t by m_t, since every
  // point of class t stands for m_t copies labelled alike. A fixed correction's matrix is the same
  // in every scene; an adapted one's weights come from EM on the scene's copies.
  const auto file_matrix = [&](std::span<const double> weights) {
    ConfusionMatrix cm(num_classes);
    for (std::size_t i = 0; i < truth.size(); ++i)
      if (truth[i] >= 0) cm.add(truth[i], apply_class_weights(probabilities.data() + i * classes, weights).best);
    return cm;
  };
  const auto scene_miou = [&](const ConfusionMatrix& file, std::size_t s) {
    ConfusionMatrix cm(num_classes);
    for (index_t t = 0; t < num_classes; ++t)
      for (index_t p = 0; p < num_classes; ++p)
        cm.add(static_cast<std::int32_t>(t), static_cast<std::int32_t>(p), file.count(t, p) * copies[s][static_cast<std::size_t>(t)]);
    return cm.mean_iou();
  };
  PriorShiftComparison out;
  std::vector<double> row_weights(truth.size());
  for (const PriorCorrection& k : corrections) {
    std::vector<double> scores;
    const ConfusionMatrix fixed = k.adapt ? ConfusionMatrix(num_classes) : file_matrix(k.weights);
    for (std::size_t s = 0; s < scenes.size(); ++s) {
      if (!k.adapt) {
        scores.push_back(scene_miou(fixed, s));
        continue;
      }
      for (std::size_t i = 0; i < truth.size(); ++i)
        row_weights[i] = truth[i] < 0 ? 0.0 : static_cast<double>(copies[s][static_cast<std::size_t>(truth[i])]);
      scores.push_back(scene_miou(file_matrix(prior_weights(adapt_priors(probabilities, num_classes, {}, row_weights).priors, k.exponent)), s));
    }
    double worst = std::numeric_limits<double>::infinity(), mean = 0.0;
    for (const double v : scores) {
      worst = std::min(worst, v);
      mean += v / static_cast<double>(scores.size());
    }
    out.mean_iou.push_back(std::move(scores));
    out.worst.push_back(worst);
    out.mean.push_back(mean);
  }
  for (std::size_t k = 0; k < corrections.size(); ++k) {
    double regret = 0.0;
    for (std::size_t s = 0; s < scenes.size(); ++s) {
      double best = out.mean_iou[k][s];
      for (const auto& other : out.mean_iou) best = std::max(best, other[s]);
      regret = std::max(regret, best - out.mean_iou[k][s]);
    }
    out.regret.push_back(regret);
  }
  for (std::size_t k = 1; k < corrections.size(); ++k)
    if (out.regret[k] < out.regret[out.chosen] || (out.regret[k] == out.regret[out.chosen] && out.mean[k] > out.mean[out.chosen]))
      out.chosen = k;
  return out;
}
#endif  // DVS_BODIES

}  // namespace dvs

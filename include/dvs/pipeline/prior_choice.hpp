#pragma once
/// \file
/// Choosing the prior correction a trained network records for dvs classify, by the least regret
/// over shifted class mixes of labelled files (eval/prior_shift.hpp).
///
/// Why not the best mean IoU on the files (prior_tuning.hpp): a correction chosen that way is
/// chosen for the files' class mix, and on Oakland 3-D a street whose wire is eight times as
/// frequent as in the training files lost 10-15 IoU points of wire to it (docs/results.md). The
/// files are classified once, with their probabilities kept; every candidate, fixed weights f^A
/// from the training files' class frequencies or weights pi^A from each scene's own priors (EM,
/// data/prior_adaptation.hpp), is scored in the files' own mix and in mixes where each class's
/// odds are multiplied and divided by a factor; the one that falls least short of each scene's
/// best is chosen. Several files are pooled into one (their points together, their mix the
/// pooled one). Besides the choice, the fixed correction of least regret is kept: the out-of-core
/// path cannot adapt priors (it classifies tile by tile, and EM needs the whole cloud's
/// posteriors), and falls back to it.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/class_map.hpp"
#include "dvs/data/prior_correction.hpp"
#include "dvs/eval/prior_shift.hpp"
#include "dvs/io/read_cloud.hpp"
#include "dvs/net/model_info.hpp"
#include "dvs/pipeline/classify_cloud.hpp"
#include "dvs/pipeline/prior_tuning.hpp"

namespace dvs {

/// The candidates and scenes of choose_prior_by_regret(). The defaults are those of the held-out
/// study of docs/results.md (`dvs prior-shift`'s defaults).
struct PriorChoiceConfig {
  std::vector<double> exponents{0.0, 0.25, 0.5, 0.75, 1.0};  ///< fixed weights f^A
  std::vector<double> adapt_exponents{0.5, 1.0};             ///< weights pi^A, pi each scene's own priors (empty: none)
  std::vector<double> shift_factors{8.0};                    ///< each class's odds times F and 1/F
};

/// What choose_prior_by_regret() found.
struct PriorChoice {
  std::vector<PriorCorrection> corrections;  ///< the fixed ones first, then the adapted ones
  std::vector<ClassMixScene> scenes;
  PriorShiftComparison comparison;
  /// The fixed correction of least regret (ties: the best mean over the scenes, then the first):
  /// the choice when it is fixed; when the choice adapts, recorded beside it (dvs info shows it).
  double exponent = 0.0;
  /// >= 0: the choice adapts, weights pi^adapt_exponent; negative: the choice is f^exponent.
  double adapt_exponent = -1.0;
};

/// The choice from labelled points: `truth` one class per point (-1: not scored), `probabilities`
/// one row of num_classes per point, `frequencies` the training files' class frequencies f.
DVS_INLINE PriorChoice choose_prior_correction(std::span<const std::int32_t> truth, std::span<const float> probabilities,
                                               std::span<const std::string> class_names,
                                               std::span<const double> frequencies, const PriorChoiceConfig& choice = {});

/// Classifies each labelled file with `net` (config.keep_probabilities forced on, class weights
/// and adaptation off; files read one at a time) and chooses as choose_prior_correction() does.
template <class Arch>
PriorChoice choose_prior_by_regret(Network<Arch>& net, const std::vector<std::string>& files, const ReadOptions& read,
                                   const ClassMap& map, std::span<const double> frequencies, ClassifyConfig config,
                                   const ClassifyProgress& progress = {}, const PriorChoiceConfig& choice = {}) {
  if (static_cast<index_t>(frequencies.size()) != net.num_classes())
    fail("choose_prior_by_regret", std::to_string(frequencies.size()) + " class frequencies for a network of " +
                                       std::to_string(net.num_classes()) + " classes");
  if (files.empty()) fail("choose_prior_by_regret", "no labelled file to choose on");
  config.keep_probabilities = true;
  config.class_weights.clear();
  config.adapt_prior_exponent = -1.0;
  std::vector<std::int32_t> truth;
  std::vector<float> probabilities;
  classify_labelled_files(net, files, read, map, config, progress, "choose the prior correction on",
                          [&](const std::vector<std::int32_t>& t, const Classification& c) {
                            truth.insert(truth.end(), t.begin(), t.end());
                            probabilities.insert(probabilities.end(), c.probabilities.begin(), c.probabilities.end());
                          });
  return choose_prior_correction(truth, probabilities, map.names(), frequencies, choice);
}

/// Sets `config`'s prior correction to the one `info` records, dvs classify's default: the
/// cloud's own priors when recorded, else f^prior_exponent (none when nothing is recorded).
inline void use_recorded_prior(const ModelInfo& info, ClassifyConfig& config) {
  config.class_weights.clear();
  config.adapt_prior_exponent = -1.0;
  if (info.prior_adapt_exponent >= 0.0)
    config.adapt_prior_exponent = info.prior_adapt_exponent;
  else
    config.class_weights = recorded_prior_weights(info);
}

/// Lines for a log: each correction's regret, worst and mean scene mIoU, and the choice.
DVS_INLINE std::string format_prior_choice(const PriorChoice& choice);

#if DVS_BODIES
DVS_INLINE PriorChoice choose_prior_correction(std::span<const std::int32_t> truth, std::span<const float> probabilities,
                                               std::span<const std::string> class_names,
                                               std::span<const double> frequencies, const PriorChoiceConfig& choice) {
  const auto classes = static_cast<index_t>(class_names.size());
  if (static_cast<index_t>(frequencies.size()) != classes)
    fail("choose_prior_correction", std::to_string(frequencies.size()) + " class frequencies for " +
                                        std::to_string(classes) + " classes");
  if (choice.exponents.empty()) fail("choose_prior_correction", "no fixed exponent to compare (one is recorded even beside an adapted choice)");
  for (const double a : choice.exponents)
    if (!(a >= 0.0) || !std::isfinite(a)) fail("choose_prior_correction", "exponents must be finite and >= 0");
  for (const double a : choice.adapt_exponents)
    if (!(a >= 0.0) || !std::isfinite(a)) fail("choose_prior_correction", "adapt exponents must be finite and >= 0");
  PriorChoice out;
  char text[64];
  for (const double a : choice.exponents) {
    std::snprintf(text, sizeof text, "training-file frequencies ^ %g", a);
    out.corrections.push_back({text, prior_weights(frequencies, a), false, a});
  }
  for (const double a : choice.adapt_exponents) {
    std::snprintf(text, sizeof text, "adapted priors ^ %g", a);
    out.corrections.push_back({text, {}, true, a});
  }
  out.scenes = class_mix_scenes(class_frequencies(truth, classes), class_names, choice.shift_factors);
  out.comparison = compare_prior_corrections(truth, probabilities, classes, out.scenes, out.corrections);
  const PriorShiftComparison& r = out.comparison;
  std::size_t fixed = 0;  // the fixed corrections come first
  for (std::size_t k = 1; k < choice.exponents.size(); ++k)
    if (r.regret[k] < r.regret[fixed] || (r.regret[k] == r.regret[fixed] && r.mean[k] > r.mean[fixed])) fixed = k;
  out.exponent = choice.exponents[fixed];
  if (out.corrections[r.chosen].adapt) out.adapt_exponent = out.corrections[r.chosen].exponent;
  return out;
}

DVS_INLINE std::string format_prior_choice(const PriorChoice& choice) {
  const PriorShiftComparison& r = choice.comparison;
  std::string out = "prior correction (regret, worst and mean mIoU over " + std::to_string(choice.scenes.size()) +
                    " class mixes of the files):";
  char buf[160];
  for (std::size_t k = 0; k < choice.corrections.size(); ++k) {
    std::snprintf(buf, sizeof buf, "\n  %-34s regret %.4f  worst %.4f  mean %.4f%s", choice.corrections[k].name.c_str(),
                  r.regret[k], r.worst[k], r.mean[k], k == r.chosen ? "  <- chosen" : "");
    out += buf;
  }
  if (choice.adapt_exponent >= 0.0) {
    std::snprintf(buf, sizeof buf, "\n  the fixed correction of least regret, recorded beside: training-file frequencies ^ %g",
                  choice.exponent);
    out += buf;
  }
  return out;
}
#endif  // DVS_BODIES

}  // namespace dvs

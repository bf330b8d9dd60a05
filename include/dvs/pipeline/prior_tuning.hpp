#pragma once
/// \file
/// Choosing the prior-correction exponent on labelled files (the training files when training
/// ends): each file is classified once with its probabilities kept, and every candidate exponent
/// a re-labels the points with weights f^a (data/prior_correction.hpp); the exponent with the best
/// mean IoU over all the files' points wins (ties: the smaller, i.e. the milder correction).
/// This is the protocol of docs/results.md, where the exponent was chosen on the training files and
/// then applied to files nobody tuned on.
#include <cstdint>
#include <cstdio>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/linkage.hpp"
#include "dvs/data/class_map.hpp"
#include "dvs/data/prior_correction.hpp"
#include "dvs/eval/confusion_matrix.hpp"
#include "dvs/io/read_cloud.hpp"
#include "dvs/pipeline/classify_cloud.hpp"

namespace dvs {

/// The exponents tried by default: 0 (no correction), 0.1, ..., 1.5 (a little past Bayes' full
/// prior, 1, since a class-balanced network's posteriors are not exactly calibrated).
inline std::vector<double> prior_exponent_candidates() {
  std::vector<double> out;
  for (int i = 0; i <= 15; ++i) out.push_back(i / 10.0);
  return out;
}

/// What choose_prior_exponent() found: each candidate's mean IoU and the winner.
struct PriorTuning {
  std::vector<double> exponents;
  std::vector<double> mean_iou;
  double chosen = 0.0;
  double chosen_miou = 0.0;
};

/// Accumulates, for every candidate exponent, the confusion matrix of the corrected classes.
class PriorTuner {
 public:
  PriorTuner(std::span<const double> frequencies, std::vector<double> exponents) : exponents_(std::move(exponents)) {
    if (exponents_.empty()) fail("PriorTuner", "no candidate exponent");
    for (const double a : exponents_) {
      weights_.push_back(prior_weights(frequencies, a));
      matrices_.emplace_back(static_cast<index_t>(frequencies.size()));
    }
  }

  /// Adds labelled points: truth classes (-1: ignored) and the network's probability rows.
  void add(std::span<const std::int32_t> truth, std::span<const float> probabilities) {
    const std::size_t classes = weights_.front().size();
    if (probabilities.size() != truth.size() * classes)
      fail("PriorTuner", std::to_string(probabilities.size()) + " probabilities for " + std::to_string(truth.size()) +
                             " points of " + std::to_string(classes) + " classes");
    for (std::size_t k = 0; k < exponents_.size(); ++k)
      for (std::size_t i = 0; i < truth.size(); ++i)
        if (truth[i] >= 0) matrices_[k].add(truth[i], apply_class_weights(probabilities.data() + i * classes, weights_[k]).best);
  }

  PriorTuning result() const;

 private:
  std::vector<double> exponents_;
  std::vector<std::vector<double>> weights_;
  std::vector<ConfusionMatrix> matrices_;
};

#if DVS_BODIES
DVS_INLINE PriorTuning PriorTuner::result() const {
  PriorTuning out;
  out.exponents = exponents_;
  out.chosen_miou = -1.0;
  for (std::size_t k = 0; k < exponents_.size(); ++k) {
    const double m = matrices_[k].mean_iou();
    out.mean_iou.push_back(m);
    if (m > out.chosen_miou) {  // strict: a tie keeps the earlier (smaller) exponent
      out.chosen_miou = m;
      out.chosen = exponents_[k];
    }
  }
  if (out.chosen_miou < 0.0) fail("PriorTuner", "no labelled point was added");
  return out;
}
#endif  // DVS_BODIES

/// Classifies each labelled file with `net`, read one at a time, and hands `use` its classes
/// (map applied; -1: unlabelled) and its classification. `purpose` ends the error for a file
/// without labels ("... has no labels to PURPOSE").
template <class Arch, class Use>
void classify_labelled_files(Network<Arch>& net, const std::vector<std::string>& files, const ReadOptions& read,
                             const ClassMap& map, const ClassifyConfig& config, const ClassifyProgress& progress,
                             const std::string& purpose, Use&& use) {
  for (const auto& path : files) {
    PointCloud cloud = read_cloud(path, read);
    if (!cloud.has_labels()) fail(path, "has no labels to " + purpose);
    cloud.choose_offset();
    const std::vector<std::int32_t> truth = map.apply(cloud.labels);
    use(truth, classify_cloud(net, cloud, config, progress));
  }
}

/// Classifies each labelled file with `net` (config.keep_probabilities is forced on, class
/// weights off) and chooses the exponent as the file comment says. `frequencies`: the class
/// frequencies f the correction uses (the training files'). Files are read one at a time.
template <class Arch>
PriorTuning choose_prior_exponent(Network<Arch>& net, const std::vector<std::string>& files, const ReadOptions& read,
                                  const ClassMap& map, std::span<const double> frequencies, ClassifyConfig config,
                                  const ClassifyProgress& progress = {},
                                  std::vector<double> exponents = prior_exponent_candidates()) {
  if (static_cast<index_t>(frequencies.size()) != net.num_classes())
    fail("choose_prior_exponent", std::to_string(frequencies.size()) + " class frequencies for a network of " +
                                      std::to_string(net.num_classes()) + " classes");
  config.keep_probabilities = true;
  config.class_weights.clear();
  PriorTuner tuner(frequencies, std::move(exponents));
  classify_labelled_files(net, files, read, map, config, progress, "choose the prior exponent on",
                          [&](const std::vector<std::int32_t>& truth, const Classification& c) { tuner.add(truth, c.probabilities); });
  return tuner.result();
}

/// "0.5 m", "1 m": a cell size for messages.
inline std::string format_metres(double metres) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g m", metres);
  return buf;
}

/// One line: every candidate's mean IoU and the chosen exponent.
DVS_INLINE std::string format_prior_tuning(const PriorTuning& t);
#if DVS_BODIES
DVS_INLINE std::string format_prior_tuning(const PriorTuning& t) {
  std::string out = "prior exponent (mean IoU on the files):";
  char buf[64];
  for (std::size_t k = 0; k < t.exponents.size(); ++k) {
    std::snprintf(buf, sizeof buf, " %g:%.4f", t.exponents[k], t.mean_iou[k]);
    out += buf;
  }
  std::snprintf(buf, sizeof buf, "; chosen %g (mIoU %.4f)", t.chosen, t.chosen_miou);
  return out + buf;
}
#endif  // DVS_BODIES

/// The class weights a checkpoint's recorded prior correction gives: f^a with the recorded class
/// frequencies f and exponent a (`exponent` >= 0 replaces a). Empty (no correction) when a is 0,
/// or when the checkpoint records no frequencies or (without `exponent`) no exponent.
inline std::vector<double> recorded_prior_weights(const ModelInfo& info, double exponent = -1.0) {
  const double a = exponent >= 0.0 ? exponent : info.prior_exponent;
  if (info.class_frequencies.empty() || !(a > 0.0)) return {};
  return prior_weights(info.class_frequencies, a);
}

}  // namespace dvs

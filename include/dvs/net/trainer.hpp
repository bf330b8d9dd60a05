#pragma once
/// \file
/// Trainer<Arch>: one optimisation step on a batch = forward (training mode) -> fused
/// cross-entropy on the logits -> backward -> Adam. Deterministic for a fixed seed.
/// Data-parallel when the network has a BatchReduction: each worker passes its share of the
/// batch; the loss's divisor, the gradients and the reported loss and counts are summed over the
/// workers before Adam, so every worker takes the step one process takes on the whole batch.
#include <cstdint>
#include <span>
#include <vector>

#include "dvs/net/network.hpp"
#include "dvs/train/adam.hpp"
#include "dvs/train/cross_entropy.hpp"

namespace dvs {

template <class Arch>
class Trainer {
 public:
  explicit Trainer(Network<Arch>& net, AdamConfig config = {}) : net_(net), adam_(net.num_params(), config) {}

  /// One step on the batch of `labels.size()` samples: grids scale-major
  /// `[num_scales][batch][sample]` (checked against the batch), labels class indices or
  /// ignore_label. Returns the batch's mean loss (over non-ignored samples).
  float train_step(std::span<const float> grids, std::span<const std::int32_t> labels) {
    const auto batch = static_cast<index_t>(labels.size());
    const auto expected = static_cast<std::size_t>(batch * Network<Arch>::num_scales * Network<Arch>::sample_size);
    if (batch < 1 || grids.size() != expected)
      fail("Trainer::train_step", std::to_string(grids.size()) + " input values for " + std::to_string(batch) +
                                      " labels; expected " + std::to_string(expected));
    return train_step(grids.data(), labels.data(), batch);
  }

  /// As above, for `batch` samples at `grids` and `labels` (not checked: prefer the span overload).
  float train_step(const float* grids, const std::int32_t* labels, index_t batch) {
    const float* logits = net_.forward(grids, batch, Mode::train);
    const index_t classes = net_.num_classes();
    dlogits_.resize(static_cast<std::size_t>(batch * classes));
    last_correct_ = 0;
    last_counted_ = 0;
    for (index_t n = 0; n < batch; ++n) {
      if (labels[n] == ignore_label) continue;
      ++last_counted_;
      const float* z = logits + n * classes;
      index_t best = 0;
      for (index_t c = 1; c < classes; ++c)
        if (z[c] > z[best]) best = c;
      if (best == labels[n]) ++last_correct_;
    }
    // Data-parallel (Network::set_batch_reduction): the loss is the mean over the whole batch,
    // so each worker divides by the labelled samples of every worker.
    const BatchReduction* across = net_.batch_reduction();
    index_t whole_counted = 0;
    if (across != nullptr) {
      double counted = static_cast<double>(last_counted_);
      across->sum(std::span<double>(&counted, 1));
      whole_counted = static_cast<index_t>(counted);
    }
    float loss = cross_entropy(logits, labels, batch, classes, dlogits_.data(), ignore_label, whole_counted);
    net_.backward(dlogits_.data());
    if (across != nullptr) {
      across->sum(net_.gradients());
      double totals[3] = {loss, static_cast<double>(last_correct_), static_cast<double>(last_counted_)};
      across->sum(std::span<double>(totals, 3));
      loss = static_cast<float>(totals[0]);
      last_correct_ = static_cast<index_t>(totals[1]);
      last_counted_ = static_cast<index_t>(totals[2]);
    }
    adam_.step(net_.parameters(), net_.gradients());
    return loss;
  }

  /// Samples of the last batch that the network classified right before its update, and counted.
  index_t last_correct() const { return last_correct_; }
  index_t last_counted() const { return last_counted_; }

  Adam& optimizer() { return adam_; }
  const Adam& optimizer() const { return adam_; }
  Network<Arch>& network() { return net_; }

 private:
  Network<Arch>& net_;
  Adam adam_;
  std::vector<float> dlogits_;
  index_t last_correct_ = 0, last_counted_ = 0;
};

}  // namespace dvs

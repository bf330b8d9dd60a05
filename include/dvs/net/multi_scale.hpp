#pragma once
/// \file
/// MultiScale<K, Extractor, Naming>: the paper's MS_K combinator. K copies of the Extractor (a
/// Sequential, separate weights), one per voxel size, read K input grids; their outputs are
/// flattened and concatenated (scale 0 first) and a final fully connected layer gives the logits.
/// The class count (that layer's width) is a run-time value (Run::classes; see ClassifierHead):
/// one compiled model serves every label set.
///
/// Input layout: scale-major, `[K][batch][Extractor::in_shape]`, so each extractor reads one
/// contiguous block and the voxelizer writes straight into it.
/// Checkpoint names (MultiScaleNames): `scale{k}.` + the extractor's names, then
/// `classifier.weight` / `.bias`. SequentialNames (a one-scale network such as VoxNet whose head
/// is the last block of one chain): the extractor's own names, then `block{n+1}.fc.*`.
/// Parameters: [extractor 0][extractor 1]...[classifier]; state likewise (the head has none).
#include <algorithm>
#include <cstring>
#include <string>

#include "dvs/net/classifier_head.hpp"
#include "dvs/net/sequential.hpp"

namespace dvs {

/// The PyTorch names of the paper's multi-scale module.
struct MultiScaleNames {
  static std::string scale_prefix(index_t k) { return "scale" + std::to_string(k) + "."; }
  template <class Extractor>
  static std::string head() { return "classifier"; }
};

/// The names of one Sequential chain whose last block is the head.
struct SequentialNames {
  static std::string scale_prefix(index_t) { return ""; }
  template <class Extractor>
  static std::string head() { return "block" + std::to_string(Extractor::num_blocks + 1) + ".fc"; }
};

template <index_t K, class Extractor, class Naming = MultiScaleNames>
class MultiScale {
  static_assert(K >= 1, "MultiScale<K, Extractor> needs K >= 1 scales");

 public:
  using extractor = Extractor;
  static constexpr index_t num_scales = K;
  static constexpr index_t features = Extractor::out_shape::size;
  using head = ClassifierHead<K * features>;
  using in_shape = typename Extractor::in_shape;
  static constexpr index_t extractor_params = Extractor::num_params;
  static constexpr index_t extractor_state = Extractor::num_state;
  static constexpr index_t head_offset = K * extractor_params;
  static constexpr index_t num_state = K * extractor_state;
  /// Parameters of the whole network for `classes` classes.
  static constexpr index_t param_count(index_t classes) { return head_offset + head::num_params(classes); }

  /// Each extractor keeps its own activations; the backward ping-pong buffers are shared (the
  /// scales' backward passes run one after the other), which saves K - 1 of them. An evaluation
  /// pass alone (Run::evaluation_plan) keeps nothing for backward: the scales run one after the
  /// other in one extractor arena laid out for evaluation, each output copied out as it ends.
  struct ArenaPlan {
    index_t extractor_bytes = 0;  ///< one extractor's arena, without its gradient buffers
    index_t extractor_stride = 0;  ///< from one scale's arena to the next (0: shared)
    index_t gradients = 0, concat = 0, concat_grad = 0, scale_grad = 0, output = 0, total = 0;
  };
  /// recompute: the plan of Run::recompute, whose recomputation buffer the scales share as
  /// they share the backward buffers.
  static constexpr ArenaPlan arena_plan(index_t batch, index_t classes, bool evaluation = false, bool recompute = false) {
    ArenaPlan plan;
    const auto floats = [](index_t n) { return detail::align_bytes(n * static_cast<index_t>(sizeof(float))); };
    if (evaluation) {
      plan.extractor_bytes = Extractor::arena_bytes(batch, false, true);
      index_t at = plan.extractor_bytes;
      plan.concat = at;
      at += floats(batch * K * features);
      plan.output = at;
      at += floats(batch * classes);
      plan.total = at;
      return plan;
    }
    plan.extractor_bytes = Extractor::arena_bytes(batch, false, false, recompute);
    plan.extractor_stride = plan.extractor_bytes;
    index_t at = K * plan.extractor_bytes;
    plan.gradients = at;
    at += Extractor::gradient_bytes(batch, recompute);
    plan.concat = at;
    at += floats(batch * K * features);
    plan.concat_grad = at;
    at += floats(batch * K * features);
    plan.scale_grad = at;
    at += floats(batch * features);
    plan.output = at;
    at += floats(batch * classes);
    plan.total = at;
    return plan;
  }
  static constexpr index_t arena_bytes(index_t batch, index_t classes, bool evaluation = false, bool recompute = false) {
    return arena_plan(batch, classes, evaluation, recompute).total;
  }
  static ArenaPlan plan_of(const Run& run) {
    const bool evaluation = run.evaluation_only();
    return arena_plan(run.batch, run.classes, evaluation, run.recompute && !evaluation);
  }

  static void init(float* params, float* state, Rng& rng, index_t classes) {
    for (index_t k = 0; k < K; ++k) Extractor::init(params + k * extractor_params, state + k * extractor_state, rng);
    head::init(params + head_offset, classes, rng);
  }

  static const float* forward(const float* input, const Run& run) {
    const ArenaPlan plan = plan_of(run);
    auto* concat = reinterpret_cast<float*>(run.arena + plan.concat);
    for (index_t k = 0; k < K; ++k) {
      const float* out = Extractor::forward(input + k * run.batch * in_shape::size, scale_run(run, plan, k));
      for (index_t n = 0; n < run.batch; ++n)
        std::copy(out + n * features, out + (n + 1) * features, concat + (n * K + k) * features);
    }
    auto* logits = reinterpret_cast<float*>(run.arena + plan.output);
    head::forward(concat, logits, run.params + head_offset, run.batch, run.classes);
    return logits;
  }

  /// Input gradients are not propagated into the grids (nobody needs them); `din` must be null.
  static void backward(const float* input, const float* dout, float* din, float* grads, const Run& run) {
    DVS_ASSERT(din == nullptr);
    (void)din;
    if (run.evaluation_only())
      fail("MultiScale::backward",
           "the evaluation forward pass overwrote the scales' activations as it went (Run::evaluation_plan); "
           "run it without (Network::set_fuse(false)) to take gradients in evaluation mode");
    const ArenaPlan plan = plan_of(run);
    const auto* concat = reinterpret_cast<const float*>(run.arena + plan.concat);
    auto* dconcat = reinterpret_cast<float*>(run.arena + plan.concat_grad);
    auto* dscale = reinterpret_cast<float*>(run.arena + plan.scale_grad);
    std::fill(dconcat, dconcat + run.batch * K * features, 0.0f);
    head::backward(concat, dout, dconcat, run.params + head_offset, grads + head_offset, run.batch, run.classes);
    for (index_t k = 0; k < K; ++k) {
      for (index_t n = 0; n < run.batch; ++n)
        std::copy(dconcat + (n * K + k) * features, dconcat + (n * K + k + 1) * features, dscale + n * features);
      Extractor::backward(input + k * run.batch * in_shape::size, dscale, nullptr, grads + k * extractor_params,
                          scale_run(run, plan, k));
    }
  }

  static void describe(const std::string& prefix, TensorList& list, index_t classes) {
    for (index_t k = 0; k < K; ++k)
      Extractor::describe(prefix + Naming::scale_prefix(k), list, k * extractor_params, k * extractor_state);
    head::describe(prefix + Naming::template head<Extractor>(), classes, head_offset, list);
  }

 private:
  static Run scale_run(const Run& run, const ArenaPlan& plan, index_t k) {
    Run r = run;
    r.params = run.params + k * extractor_params;
    r.state = run.state + k * extractor_state;
    r.arena = run.arena + k * plan.extractor_stride;
    r.gradients = run.arena + plan.gradients;
    r.compact_key = run.compact_key + k * Extractor::num_layers;
    r.seed = run.seed ^ (0xA0761D6478BD642FULL * static_cast<std::uint64_t>(k + 1));
    return r;
  }
};

}  // namespace dvs

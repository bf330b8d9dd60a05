#pragma once
/// \file
/// MultiScale<K, Extractor, Nc>: the paper's MS_K combinator. K copies of the Extractor (a
/// Sequential, separate weights), one per voxel size, read K input grids; their outputs are
/// flattened and concatenated (scale 0 first) and a final FC<Nc> gives the logits.
///
/// Input layout: scale-major, `[K][batch][Extractor::in_shape]`, so each extractor reads one
/// contiguous block and the voxelizer writes straight into it.
/// Checkpoint names: `scale{k}.` + the extractor's names, then `classifier.weight` / `.bias`.
/// Parameters: [extractor 0][extractor 1]...[classifier]; state likewise.
#include <algorithm>
#include <cstring>
#include <string>

#include "dvs/layers/fc.hpp"
#include "dvs/net/sequential.hpp"

namespace dvs {

template <index_t K, class Extractor, index_t Nc>
class MultiScale {
  static_assert(K >= 1, "MultiScale<K, Extractor, Nc> needs K >= 1 scales");
  static_assert(Nc >= 1, "MultiScale<K, Extractor, Nc> needs Nc >= 1 classes");

 public:
  using extractor = Extractor;
  static constexpr index_t num_scales = K;
  static constexpr index_t features = Extractor::out_shape::size;
  using head = FCLayer<Shape<K * features, 1, 1, 1>, Extractor::num_layers + 1, Nc>;
  using in_shape = typename Extractor::in_shape;
  using out_shape = Shape<Nc, 1, 1, 1>;
  static constexpr index_t num_classes = Nc;
  static constexpr index_t extractor_params = Extractor::num_params;
  static constexpr index_t extractor_state = Extractor::num_state;
  static constexpr index_t head_offset = K * extractor_params;
  static constexpr index_t num_params = head_offset + head::num_params;
  static constexpr index_t num_state = K * extractor_state;

  /// Each extractor keeps its own activations; the backward ping-pong buffers are shared (the
  /// scales' backward passes run one after the other), which saves K - 1 of them.
  struct ArenaPlan {
    index_t extractor_bytes = 0;  ///< one extractor's arena, without its gradient buffers
    index_t gradients = 0, concat = 0, concat_grad = 0, scale_grad = 0, output = 0, total = 0;
  };
  static constexpr ArenaPlan arena_plan(index_t batch) {
    ArenaPlan plan;
    const auto floats = [](index_t n) { return detail::align_bytes(n * static_cast<index_t>(sizeof(float))); };
    plan.extractor_bytes = Extractor::arena_bytes(batch, false);
    index_t at = K * plan.extractor_bytes;
    plan.gradients = at;
    at += Extractor::gradient_bytes(batch);
    plan.concat = at;
    at += floats(batch * K * features);
    plan.concat_grad = at;
    at += floats(batch * K * features);
    plan.scale_grad = at;
    at += floats(batch * features);
    plan.output = at;
    at += floats(batch * Nc);
    plan.total = at;
    return plan;
  }
  static constexpr index_t arena_bytes(index_t batch) { return arena_plan(batch).total; }

  static void init(float* params, float* state, Rng& rng) {
    for (index_t k = 0; k < K; ++k) Extractor::init(params + k * extractor_params, state + k * extractor_state, rng);
    head::init(params + head_offset, nullptr, rng);
  }

  static const float* forward(const float* input, const Run& run) {
    const ArenaPlan plan = arena_plan(run.batch);
    auto* concat = reinterpret_cast<float*>(run.arena + plan.concat);
    for (index_t k = 0; k < K; ++k) {
      const float* out = Extractor::forward(input + k * run.batch * in_shape::size, scale_run(run, plan, k));
      for (index_t n = 0; n < run.batch; ++n)
        std::copy(out + n * features, out + (n + 1) * features, concat + (n * K + k) * features);
    }
    auto* logits = reinterpret_cast<float*>(run.arena + plan.output);
    LayerContext ctx;
    ctx.batch = run.batch;
    ctx.mode = run.mode;
    head::forward(concat, logits, run.params + head_offset, nullptr, ctx);
    return logits;
  }

  /// Input gradients are not propagated into the grids (nobody needs them); `din` must be null.
  static void backward(const float* input, const float* dout, float* din, float* grads, const Run& run) {
    DVS_ASSERT(din == nullptr);
    (void)din;
    const ArenaPlan plan = arena_plan(run.batch);
    const auto* concat = reinterpret_cast<const float*>(run.arena + plan.concat);
    auto* dconcat = reinterpret_cast<float*>(run.arena + plan.concat_grad);
    auto* dscale = reinterpret_cast<float*>(run.arena + plan.scale_grad);
    std::fill(dconcat, dconcat + run.batch * K * features, 0.0f);
    LayerContext ctx;
    ctx.batch = run.batch;
    ctx.mode = run.mode;
    head::backward(concat, nullptr, dout, dconcat, run.params + head_offset, grads + head_offset, ctx);
    for (index_t k = 0; k < K; ++k) {
      for (index_t n = 0; n < run.batch; ++n)
        std::copy(dconcat + (n * K + k) * features, dconcat + (n * K + k + 1) * features, dscale + n * features);
      Extractor::backward(input + k * run.batch * in_shape::size, dscale, nullptr, grads + k * extractor_params,
                          scale_run(run, plan, k));
    }
  }

  static void describe(const std::string& prefix, TensorList& list, index_t param_base = 0, index_t state_base = 0) {
    for (index_t k = 0; k < K; ++k)
      Extractor::describe(prefix + "scale" + std::to_string(k) + ".", list, param_base + k * extractor_params,
                          state_base + k * extractor_state);
    TensorList own;
    head::describe(own);
    for (auto& t : own) {
      t.name = prefix + "classifier." + t.name;
      t.offset += param_base + head_offset;
      list.push_back(std::move(t));
    }
  }

 private:
  static Run scale_run(const Run& run, const ArenaPlan& plan, index_t k) {
    Run r = run;
    r.params = run.params + k * extractor_params;
    r.state = run.state + k * extractor_state;
    r.arena = run.arena + k * plan.extractor_bytes;
    r.gradients = run.arena + plan.gradients;
    r.seed = run.seed ^ (0xA0761D6478BD642FULL * static_cast<std::uint64_t>(k + 1));
    return r;
  }
};

}  // namespace dvs

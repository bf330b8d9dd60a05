#pragma once
/// \file
/// DropOut<p>: inverted dropout. Training: each element is zeroed with probability p and the
/// others are scaled by 1 / (1 - p); evaluation: identity.
/// Requirements: 0 <= p < 1. Any shape, output shape = input shape, no parameters.
/// Seeded: the mask of sample n depends only on (the step's seed, the layer's position, n), so a
/// run is reproducible whatever the thread count; in data-parallel training n counts in the whole
/// batch (LayerContext::first_sample), so the workers draw the masks one process
/// would. Workspace: the mask (one float per element).
#include <algorithm>
#include <string_view>

#include "dvs/layers/layer.hpp"

namespace dvs {

template <ShapeType In, index_t Position, float P>
struct DropOutLayer : LayerBase<In, In> {
  static_assert(P >= 0.0f && P < 1.0f, "DropOut<p> needs 0 <= p < 1 (see the position in the instantiation above)");
  static constexpr index_t position = Position;
  static constexpr float probability = P;
  static constexpr index_t workspace_per_sample = In::size * static_cast<index_t>(sizeof(float));
  static constexpr bool backward_reads_input = false;  // its workspace suffices (Run::recompute)
  static constexpr std::string_view name = "dropout";

  static void forward(const float* x, float* y, const float*, float*, const LayerContext& ctx) {
    const index_t total = ctx.batch * In::size;
    if (ctx.mode == Mode::eval) {
      std::copy(x, x + total, y);
      return;
    }
    float* mask = reinterpret_cast<float*>(ctx.workspace);
    const float keep_scale = 1.0f / (1.0f - P);
    for (index_t n = 0; n < ctx.batch; ++n) {
      Rng rng = Rng(ctx.seed ^ (0x9E3779B97F4A7C15ULL * static_cast<std::uint64_t>(ctx.first_sample + n + 1)));
      for (index_t i = 0; i < In::size; ++i) {
        const index_t at = n * In::size + i;
        mask[at] = rng.uniform() < P ? 0.0f : keep_scale;
        y[at] = x[at] * mask[at];
      }
    }
  }

  static void backward(const float*, const float*, const float* dy, float* dx, const float*, float*,
                       const LayerContext& ctx) {
    if (dx == nullptr) return;
    const index_t total = ctx.batch * In::size;
    if (ctx.mode == Mode::eval) {
      for (index_t i = 0; i < total; ++i) dx[i] += dy[i];
      return;
    }
    const float* mask = reinterpret_cast<const float*>(ctx.workspace);
    for (index_t i = 0; i < total; ++i) dx[i] += dy[i] * mask[i];
  }
};

/// Spec: inverted dropout with drop probability P.
template <float P = 0.5f>
struct DropOut {
  template <ShapeType In, index_t Position, class Pools>
  using bind = DropOutLayer<In, Position, P>;
};

}  // namespace dvs

#pragma once
/// \file
/// PReLU: y = x for x > 0, a_c * x otherwise, one learnt slope per channel (PyTorch's
/// PReLU(num_parameters = C, init = 0.25)).
/// Any shape, output shape = input shape. Parameters: slopes [C]; in PyTorch `prelu.weight` [C].
/// Cost: one pass forward, one backward (slope gradient and dx together).
#include <algorithm>
#include <vector>
#include <string_view>

#include "dvs/kernels/voxel_ops.hpp"
#include "dvs/layers/layer.hpp"

namespace dvs {

template <ShapeType In, index_t Position>
struct PReLULayer : LayerBase<In, In> {
  static constexpr index_t position = Position;
  static constexpr index_t num_params = In::channels;
  static constexpr bool replayable = true;  // a pure function of its input (Run::recompute)
  static constexpr std::string_view name = "prelu";
  static constexpr Activity activity = Activity::keeps;
  static constexpr bool can_overwrite_dx = true;
  static constexpr bool backward_in_place = true;  // one elementwise pass: dy read where dx is written
  static constexpr bool sparse_backward = true;
  static constexpr float initial_slope = 0.25f;

  static void init(float* params, float*, Rng&) { std::fill(params, params + In::channels, initial_slope); }

  static void forward(const float* x, float* y, const float* params, float*, const LayerContext& ctx) {
    kernels::prelu<In::channels>(x, y, ctx.batch * In::voxels, params);
  }

  static void backward(const float* x, const float*, const float* dy, float* dx, const float* params,
                       float* dparams, const LayerContext& ctx) {
    constexpr index_t C = In::channels;
    double slope_grad[C];
    const bool sparse = ctx.dy_inactive != nullptr;
    kernels::prelu_backward<C>(x, dy, dx, ctx.batch * In::voxels, params, slope_grad, ctx.overwrite_dx,
                               sparse ? ctx.in_mask : nullptr);
    if (sparse) {
      // Inactive voxels hold the background x of their sample.
      std::vector<float> background(static_cast<std::size_t>(ctx.batch * C));
      std::vector<index_t> inactive(static_cast<std::size_t>(ctx.batch));
      kernels::sample_backgrounds<C>(x, ctx.in_mask, ctx.batch, In::voxels, background.data(), inactive.data());
      for (index_t n = 0; n < ctx.batch; ++n)
        for (index_t c = 0; c < C; ++c) {
          const float bg = background[static_cast<std::size_t>(n * C + c)];
          const double s = ctx.dy_inactive[n * C + c];
          if (bg <= 0.0f) slope_grad[c] += s * bg;
          ctx.dx_inactive[n * C + c] = bg > 0.0f ? s : params[c] * s;
        }
    }
    for (index_t c = 0; c < C; ++c) dparams[c] = static_cast<float>(slope_grad[c]);
  }

  static void describe(TensorList& list) { list.push_back({"weight", {In::channels}, false, 0, In::channels, nullptr}); }
};

/// Spec: parametric ReLU with one slope per channel.
struct PReLU {
  template <ShapeType In, index_t Position, class Pools>
  using bind = PReLULayer<In, Position>;
};

}  // namespace dvs

#pragma once
/// \file
/// PReLU: y = x for x > 0, a_c * x otherwise, one learnt slope per channel (PyTorch's
/// PReLU(num_parameters = C, init = 0.25)).
/// Any shape, output shape = input shape. Parameters: slopes [C]; in PyTorch `prelu.weight` [C].
/// Cost: one op per element.
#include <algorithm>
#include <string_view>

#include "dvs/kernels/channel_ops.hpp"
#include "dvs/layers/layer.hpp"

namespace dvs {

template <ShapeType In, index_t Position>
struct PReLULayer : LayerBase<In, In> {
  static constexpr index_t position = Position;
  static constexpr index_t num_params = In::channels;
  static constexpr std::string_view name = "prelu";
  static constexpr Activity activity = Activity::keeps;
  static constexpr float initial_slope = 0.25f;

  static void init(float* params, float*, Rng&) { std::fill(params, params + In::channels, initial_slope); }

  static void forward(const float* x, float* y, const float* params, float*, const LayerContext& ctx) {
    constexpr index_t C = In::channels;
    kernels::for_voxels(ctx.batch * In::voxels, [&](index_t begin, index_t end, int) {
      for (index_t v = begin; v < end; ++v)
        for (index_t c = 0; c < C; ++c) {
          const float xv = x[v * C + c];
          y[v * C + c] = xv > 0.0f ? xv : params[c] * xv;
        }
    });
  }

  static void backward(const float* x, const float*, const float* dy, float* dx, const float* params,
                       float* dparams, const LayerContext& ctx) {
    constexpr index_t C = In::channels;
    const index_t count = ctx.batch * In::voxels;
    double slope_grad[C];
    kernels::channel_reduce(count, C, slope_grad, [&](index_t v, index_t c) {
      const index_t i = v * C + c;
      return x[i] > 0.0f ? 0.0 : static_cast<double>(dy[i]) * x[i];
    });
    for (index_t c = 0; c < C; ++c) dparams[c] = static_cast<float>(slope_grad[c]);
    if (dx == nullptr) return;
    kernels::for_voxels(count, [&](index_t begin, index_t end, int) {
      for (index_t v = begin; v < end; ++v)
        for (index_t c = 0; c < C; ++c) {
          const index_t i = v * C + c;
          dx[i] += x[i] > 0.0f ? dy[i] : params[c] * dy[i];
        }
    });
  }

  static void describe(TensorList& list) { list.push_back({"weight", {In::channels}, false, 0, In::channels, nullptr}); }
};

/// Spec: parametric ReLU with one slope per channel.
struct PReLU {
  template <ShapeType In, index_t Position, class Pools>
  using bind = PReLULayer<In, Position>;
};

}  // namespace dvs

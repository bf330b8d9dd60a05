#pragma once
/// \file
/// BatchNorm: per-channel normalisation (PyTorch's BatchNorm1d/3d, eps 1e-5, momentum 0.1).
///
/// Training: normalises with the batch's mean and biased variance over all samples and voxels,
/// and updates running_mean / running_var (the latter with the unbiased variance, as PyTorch).
/// Evaluation: normalises with the running statistics.
/// Any shape, output shape = input shape.
/// Parameters: weight [C] (init 1), bias [C] (init 0); state: running_mean [C] (0), running_var [C] (1).
/// In PyTorch: `bn.weight`, `bn.bias`, `bn.running_mean`, `bn.running_var`.
/// Workspace: the mean and 1/sqrt(var + eps) used by the forward pass (2C floats).
/// Cost: about 5 ops per element forward, 6 backward; sums are accumulated in double.
#include <algorithm>
#include <cmath>
#include <string_view>
#include <vector>

#include "dvs/kernels/channel_ops.hpp"
#include "dvs/layers/layer.hpp"

namespace dvs {

template <ShapeType In, index_t Position>
struct BatchNormLayer : LayerBase<In, In> {
  static constexpr index_t position = Position;
  static constexpr index_t C = In::channels;
  static constexpr index_t num_params = 2 * C;
  static constexpr index_t num_state = 2 * C;
  static constexpr index_t workspace_fixed = 2 * C * static_cast<index_t>(sizeof(float));
  static constexpr std::string_view name = "bn";
  static constexpr Activity activity = Activity::keeps;
  static constexpr double eps = 1e-5;
  static constexpr double momentum = 0.1;

  static void init(float* params, float* state, Rng&) {
    std::fill(params, params + C, 1.0f);
    std::fill(params + C, params + 2 * C, 0.0f);
    std::fill(state, state + C, 0.0f);
    std::fill(state + C, state + 2 * C, 1.0f);
  }

  static void forward(const float* x, float* y, const float* params, float* state, const LayerContext& ctx) {
    float* mean = reinterpret_cast<float*>(ctx.workspace);
    float* inv_std = mean + C;
    const index_t count = ctx.batch * In::voxels;
    if (ctx.mode == Mode::train) {
      double sum[C], sum_sq[C];
      kernels::channel_reduce(count, C, sum, [&](index_t v, index_t c) { return static_cast<double>(x[v * C + c]); });
      for (index_t c = 0; c < C; ++c) sum[c] /= static_cast<double>(count);
      kernels::channel_reduce(count, C, sum_sq, [&](index_t v, index_t c) {
        const double d = x[v * C + c] - sum[c];
        return d * d;
      });
      for (index_t c = 0; c < C; ++c) {
        const double var = sum_sq[c] / static_cast<double>(count);
        mean[c] = static_cast<float>(sum[c]);
        inv_std[c] = static_cast<float>(1.0 / std::sqrt(var + eps));
        const double unbiased = count > 1 ? sum_sq[c] / static_cast<double>(count - 1) : var;
        state[c] = static_cast<float>((1.0 - momentum) * state[c] + momentum * sum[c]);
        state[C + c] = static_cast<float>((1.0 - momentum) * state[C + c] + momentum * unbiased);
      }
    } else {
      for (index_t c = 0; c < C; ++c) {
        mean[c] = state[c];
        inv_std[c] = static_cast<float>(1.0 / std::sqrt(static_cast<double>(state[C + c]) + eps));
      }
    }
    // y = (x - mean) * inv_std * gamma + beta = x * scale + shift
    const float* gamma = params;
    const float* beta = params + C;
    float scale[C], shift[C];
    for (index_t c = 0; c < C; ++c) {
      scale[c] = inv_std[c] * gamma[c];
      shift[c] = beta[c] - mean[c] * scale[c];
    }
    kernels::channel_affine(x, y, count, C, scale, shift);
  }

  static void backward(const float* x, const float*, const float* dy, float* dx, const float* params,
                       float* dparams, const LayerContext& ctx) {
    const float* mean = reinterpret_cast<const float*>(ctx.workspace);
    const float* inv_std = mean + C;
    const index_t count = ctx.batch * In::voxels;
    double dgamma[C], dbeta[C];
    kernels::channel_reduce(count, C, dbeta, [&](index_t v, index_t c) { return static_cast<double>(dy[v * C + c]); });
    kernels::channel_reduce(count, C, dgamma, [&](index_t v, index_t c) {
      return static_cast<double>(dy[v * C + c]) * ((x[v * C + c] - mean[c]) * static_cast<double>(inv_std[c]));
    });
    for (index_t c = 0; c < C; ++c) {
      dparams[c] = static_cast<float>(dgamma[c]);
      dparams[C + c] = static_cast<float>(dbeta[c]);
    }
    if (dx == nullptr) return;
    const float* gamma = params;
    // train: dx += gamma * inv_std * (dy - mean(dy) - x_hat * mean(dy * x_hat)), which is
    // a[c] * dy + b[c] * x + d[c]; eval: dx += gamma * inv_std * dy.
    float a[C], b[C], d[C];
    for (index_t c = 0; c < C; ++c) {
      const double k = static_cast<double>(gamma[c]) * inv_std[c];
      const double mean_dy = dbeta[c] / count, mean_dy_xhat = dgamma[c] / count;
      const bool train = ctx.mode == Mode::train;
      a[c] = static_cast<float>(k);
      b[c] = train ? static_cast<float>(-k * mean_dy_xhat * inv_std[c]) : 0.0f;
      d[c] = train ? static_cast<float>(-k * mean_dy + k * mean_dy_xhat * inv_std[c] * mean[c]) : 0.0f;
    }
    kernels::for_voxels(count, [&](index_t begin, index_t end, int) {
      for (index_t v = begin; v < end; ++v)
        for (index_t c = 0; c < C; ++c) dx[v * C + c] += a[c] * dy[v * C + c] + b[c] * x[v * C + c] + d[c];
    });
  }

  static void describe(TensorList& list) {
    list.push_back({"weight", {C}, false, 0, C, nullptr});
    list.push_back({"bias", {C}, false, C, C, nullptr});
    list.push_back({"running_mean", {C}, true, 0, C, nullptr});
    list.push_back({"running_var", {C}, true, C, C, nullptr});
  }
};

/// Spec: batch normalisation over channels.
struct BatchNorm {
  template <ShapeType In, index_t Position, class Pools>
  using bind = BatchNormLayer<In, Position>;
};

}  // namespace dvs

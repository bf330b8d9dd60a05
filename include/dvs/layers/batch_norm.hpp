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
/// Cost: two passes forward (moments, affine), two backward; long sums end in double
/// (kernels/voxel_ops.hpp).
/// Synchronised over data-parallel workers (LayerContext::across): the moments, and backward's
/// sums for the input gradient, are summed over the workers, so each normalises with the whole
/// batch's statistics; the parameter gradients stay this worker's own (the trainer sums them).
#include <algorithm>
#include <cmath>
#include <span>
#include <string_view>
#include <vector>

#include "dvs/kernels/voxel_ops.hpp"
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
  static constexpr bool can_overwrite_dx = true;
  static constexpr bool backward_in_place = true;  // sums over dy first, then dx elementwise
  static constexpr bool sparse_backward = true;
  /// replay() gives forward's output again from the statistics forward stored (Run::recompute).
  static constexpr bool replayable = true;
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
      // One pass for both moments, shifted by the first voxel so that sum_sq / n - mean^2 does
      // not cancel when |mean| >> std (the shift is a sample of the data, within a few std).
      float shift_by[C];
      for (index_t c = 0; c < C; ++c) shift_by[c] = x[c];
      if (ctx.across != nullptr) {
        // Synchronised: every worker shifts by worker 0's first voxel (a sum with one term).
        double first[C];
        for (index_t c = 0; c < C; ++c) first[c] = ctx.across->rank() == 0 ? double{x[c]} : 0.0;
        ctx.across->sum(std::span<double>(first, C));
        for (index_t c = 0; c < C; ++c) shift_by[c] = static_cast<float>(first[c]);
      }
      double sums[2 * C];
      if (ctx.in_mask != nullptr) {
        // Under a mask, the active voxels' sums plus each sample's background times its inactive count.
        kernels::moments<C>(x, count, shift_by, sums, ctx.in_mask);
        std::vector<float> background(static_cast<std::size_t>(ctx.batch * C));
        std::vector<index_t> inactive(static_cast<std::size_t>(ctx.batch));
        kernels::sample_backgrounds<C>(x, ctx.in_mask, ctx.batch, In::voxels, background.data(), inactive.data());
        for (index_t n = 0; n < ctx.batch; ++n)
          for (index_t c = 0; c < C; ++c) {
            const double d = double{background[static_cast<std::size_t>(n * C + c)]} - shift_by[c];
            const auto k = static_cast<double>(inactive[static_cast<std::size_t>(n)]);
            sums[c] += k * d;
            sums[C + c] += k * d * d;
          }
      } else {
        kernels::moments<C>(x, count, shift_by, sums);
      }
      if (ctx.across != nullptr) ctx.across->sum(std::span<double>(sums, 2 * C));
      const index_t whole = (ctx.across != nullptr ? ctx.global_batch : ctx.batch) * In::voxels;
      for (index_t c = 0; c < C; ++c) {
        const double n = static_cast<double>(whole);
        const double shifted_mean = sums[c] / n;
        const double var = std::max(0.0, sums[C + c] / n - shifted_mean * shifted_mean);
        const double batch_mean = shift_by[c] + shifted_mean;
        mean[c] = static_cast<float>(batch_mean);
        inv_std[c] = static_cast<float>(1.0 / std::sqrt(var + eps));
        const double unbiased = whole > 1 ? var * n / (n - 1.0) : var;
        state[c] = static_cast<float>((1.0 - momentum) * state[c] + momentum * batch_mean);
        state[C + c] = static_cast<float>((1.0 - momentum) * state[C + c] + momentum * unbiased);
      }
    } else {
      for (index_t c = 0; c < C; ++c) {
        mean[c] = state[c];
        inv_std[c] = static_cast<float>(1.0 / std::sqrt(static_cast<double>(state[C + c]) + eps));
      }
    }
    replay(x, y, params, ctx);
  }

  /// y = (x - mean) * inv_std * gamma + beta = x * scale + shift, with the mean and inv_std of the
  /// last forward pass (its workspace): that pass's output again, with no statistics updated.
  static void replay(const float* x, float* y, const float* params, const LayerContext& ctx) {
    const float* mean = reinterpret_cast<const float*>(ctx.workspace);
    const float* inv_std = mean + C;
    const float* gamma = params;
    const float* beta = params + C;
    alignas(64) float scale[C], shift[C];
    for (index_t c = 0; c < C; ++c) {
      scale[c] = inv_std[c] * gamma[c];
      shift[c] = beta[c] - mean[c] * scale[c];
    }
    kernels::affine<C>(x, y, ctx.batch * In::voxels, scale, shift);
  }

  /// The evaluation transform y = x * scale + shift from the running statistics, computed as
  /// forward does in Mode::eval; Sequential folds it into a preceding convolution's weights.
  static void eval_affine(const float* params, const float* state, float* scale, float* shift) {
    for (index_t c = 0; c < C; ++c) {
      const auto inv_std = static_cast<float>(1.0 / std::sqrt(static_cast<double>(state[C + c]) + eps));
      scale[c] = inv_std * params[c];
      shift[c] = params[C + c] - state[c] * scale[c];
    }
  }

  static void backward(const float* x, const float*, const float* dy, float* dx, const float* params,
                       float* dparams, const LayerContext& ctx) {
    const float* mean = reinterpret_cast<const float*>(ctx.workspace);
    const float* inv_std = mean + C;
    const index_t count = ctx.batch * In::voxels;
    // One pass: sum dy and sum dy * (x - mean); dgamma = inv_std * the second.
    double sums[2 * C];
    const bool sparse = ctx.dy_inactive != nullptr;
    std::vector<float> background;
    std::vector<index_t> inactive;
    if (sparse) {
      // Inactive voxels hold the background x of their sample: add their sums analytically.
      background.resize(static_cast<std::size_t>(ctx.batch * C));
      inactive.resize(static_cast<std::size_t>(ctx.batch));
      kernels::sample_backgrounds<C>(x, ctx.in_mask, ctx.batch, In::voxels, background.data(), inactive.data());
      kernels::dy_moments<C>(x, dy, count, mean, sums, ctx.in_mask);
      for (index_t n = 0; n < ctx.batch; ++n)
        for (index_t c = 0; c < C; ++c) {
          const double s = ctx.dy_inactive[n * C + c];
          sums[c] += s;
          sums[C + c] += s * (double{background[static_cast<std::size_t>(n * C + c)]} - mean[c]);
        }
    } else {
      kernels::dy_moments<C>(x, dy, count, mean, sums);
    }
    // This worker's parameter gradients (the trainer sums them over the workers); the input
    // gradient needs the sums over the whole batch.
    for (index_t c = 0; c < C; ++c) {
      dparams[c] = static_cast<float>(sums[C + c] * inv_std[c]);
      dparams[C + c] = static_cast<float>(sums[c]);
    }
    if (dx == nullptr) return;
    index_t whole = count;
    if (ctx.across != nullptr && ctx.mode == Mode::train) {
      ctx.across->sum(std::span<double>(sums, 2 * C));
      whole = ctx.global_batch * In::voxels;
    }
    double dgamma[C], dbeta[C];
    for (index_t c = 0; c < C; ++c) {
      dbeta[c] = sums[c];
      dgamma[c] = sums[C + c] * inv_std[c];
    }
    const float* gamma = params;
    // train: dx += gamma * inv_std * (dy - mean(dy) - x_hat * mean(dy * x_hat)), which is
    // a[c] * dy + b[c] * x + d[c]; eval: dx += gamma * inv_std * dy.
    alignas(64) float a[C], b[C], d[C];
    for (index_t c = 0; c < C; ++c) {
      const double k = static_cast<double>(gamma[c]) * inv_std[c];
      const double mean_dy = dbeta[c] / static_cast<double>(whole), mean_dy_xhat = dgamma[c] / static_cast<double>(whole);
      const bool train = ctx.mode == Mode::train;
      a[c] = static_cast<float>(k);
      b[c] = train ? static_cast<float>(-k * mean_dy_xhat * inv_std[c]) : 0.0f;
      d[c] = train ? static_cast<float>(-k * mean_dy + k * mean_dy_xhat * inv_std[c] * mean[c]) : 0.0f;
    }
    kernels::bn_input_gradient<C>(x, dy, dx, count, a, b, d, ctx.overwrite_dx, sparse ? ctx.in_mask : nullptr);
    if (sparse)
      for (index_t n = 0; n < ctx.batch; ++n)
        for (index_t c = 0; c < C; ++c)
          ctx.dx_inactive[n * C + c] = a[c] * ctx.dy_inactive[n * C + c] +
                                       (double{b[c]} * background[static_cast<std::size_t>(n * C + c)] + d[c]) *
                                           static_cast<double>(inactive[static_cast<std::size_t>(n)]);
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

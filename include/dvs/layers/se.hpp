#pragma once
/// \file
/// SE<r = 16>: Squeeze-and-Excitation (Hu et al. 2018): global average pool over the voxels ->
/// FC(C -> H) -> ReLU -> FC(H -> C) -> sigmoid -> scale each channel, with H = max(1, C / r).
/// On a feature vector (Shape<C,1,1,1>) the average pool is the identity.
///
/// Requirements: r >= 1. Any shape, output shape = input shape.
/// Parameters (PyTorch's layouts and names): `se.fc1.weight` [H, C], `se.fc1.bias` [H],
/// `se.fc2.weight` [C, H], `se.fc2.bias` [C].
/// Workspace: per sample the pooled vector [C], the hidden pre-activation [H] and the scales [C].
/// Cost: 2 ops per element plus 4CH per sample.
#include <algorithm>
#include <cmath>
#include <string_view>
#include <vector>

#include "dvs/core/thread_pool.hpp"
#include "dvs/kernels/voxel_ops.hpp"
#include "dvs/layers/layer.hpp"

namespace dvs {

template <ShapeType In, index_t Position, index_t R>
struct SELayer : LayerBase<In, In> {
  static_assert(R >= 1, "SE<r> needs r >= 1 (see the position in the instantiation of SELayer above)");
  static constexpr index_t position = Position;
  static constexpr index_t C = In::channels;
  static constexpr index_t H = std::max<index_t>(1, C / std::max<index_t>(R, 1));
  static constexpr index_t hidden = H;
  static constexpr index_t w1 = 0, b1 = H * C, w2 = H * C + H, b2 = 2 * H * C + H;
  static constexpr index_t num_params = 2 * H * C + H + C;
  static constexpr index_t floats_per_sample = 2 * C + H;
  static constexpr index_t workspace_per_sample = floats_per_sample * static_cast<index_t>(sizeof(float));
  static constexpr bool replayable = true;  // a pure function of its input (Run::recompute)
  static constexpr std::string_view name = "se";
  static constexpr Activity activity = Activity::keeps;
  static constexpr bool can_overwrite_dx = true;
  static constexpr bool backward_in_place = true;  // sums over dy first, then dx elementwise
  static constexpr bool sparse_backward = true;

  static void init(float* params, float*, Rng& rng) {
    init_uniform_fan_in(params + w1, H * C, C, rng);
    init_uniform_fan_in(params + b1, H, C, rng);
    init_uniform_fan_in(params + w2, C * H, H, rng);
    init_uniform_fan_in(params + b2, C, H, rng);
  }

  static void forward(const float* x, float* y, const float* params, float*, const LayerContext& ctx) {
    parallel_for(ctx.batch, [&](index_t first, index_t last, int) {
      for (index_t n = first; n < last; ++n) forward_sample(x, y, params, ctx, n);
    });
  }

  static void forward_sample(const float* x, float* y, const float* params, const LayerContext& ctx, index_t n) {
    float* area = reinterpret_cast<float*>(ctx.workspace) + n * floats_per_sample;
    sample_factors(x, area, params, ctx, n);
    kernels::sample_scale<C>(x + n * In::size, y + n * In::size, In::voxels, area + factors_at, nullptr, true);
  }

  /// sum a[i] b[i] in double, over `lanes` interleaved partial sums added in a fixed order: one
  /// running sum was a chain of dependent additions, 2.3 % of MS3 inference for the SE after
  /// the FC (1024 channels) alone. dot_in_double_ref is the one-sum definition.
  static constexpr index_t lanes = 8;
  static double dot_in_double(const float* a, const float* b, index_t n) {
    double partial[lanes] = {};
    index_t i = 0;
    for (; i + lanes <= n; i += lanes)
      for (index_t l = 0; l < lanes; ++l) partial[l] += static_cast<double>(a[i + l]) * b[i + l];
    for (; i < n; ++i) partial[0] += static_cast<double>(a[i]) * b[i];
    double total = 0.0;
    for (const double p : partial) total += p;
    return total;
  }
  static double dot_in_double_ref(const float* a, const float* b, index_t n) {
    double total = 0.0;
    for (index_t i = 0; i < n; ++i) total += static_cast<double>(a[i]) * b[i];
    return total;
  }

  /// Where a sample's channel factors s lie in its floats_per_sample of workspace.
  static constexpr index_t factors_at = C + H;

  /// Sample n's pooled vector, hidden pre-activation and channel factors s (a sigmoid: in [0, 1]),
  /// into `area` (floats_per_sample floats), without scaling. Evaluation applies s after a MaxPool
  /// that follows instead (Sequential): s >= 0 and rounding is monotonic, so max(s x) = s max(x)
  /// in floats too, and the scaling touches 1/8 of the voxels.
  static void sample_factors(const float* x, float* area, const float* params, const LayerContext& ctx, index_t n) {
    {
      const float* xn = x + n * In::size;
      float* pooled = area;
      float* z = pooled + C;
      float* s = z + H;
      double sum[C];
      if (ctx.in_mask != nullptr) {
        // Under a mask, the active voxels' sum plus the background times the inactive count.
        const kernels::mask_t* mask = ctx.in_mask + n * In::voxels;
        float background[C];
        index_t inactive = 0;
        kernels::sample_backgrounds<C>(xn, mask, 1, In::voxels, background, &inactive);
        kernels::sample_sums<C>(xn, nullptr, In::voxels, sum, mask);
        for (index_t c = 0; c < C; ++c) sum[c] += double{background[c]} * static_cast<double>(inactive);
      } else {
        kernels::sample_sums<C>(xn, nullptr, In::voxels, sum);
      }
      for (index_t c = 0; c < C; ++c) pooled[c] = static_cast<float>(sum[c] / In::voxels);
      for (index_t h = 0; h < H; ++h) z[h] = static_cast<float>(params[b1 + h] + dot_in_double(params + w1 + h * C, pooled, C));
      float active[H];
      for (index_t h = 0; h < H; ++h) active[h] = std::max(z[h], 0.0f);
      for (index_t c = 0; c < C; ++c) {
        const double acc = params[b2 + c] + dot_in_double(params + w2 + c * H, active, H);
        s[c] = static_cast<float>(1.0 / (1.0 + std::exp(-acc)));
      }
    }
  }

  static void backward(const float* x, const float*, const float* dy, float* dx, const float* params,
                       float* dparams, const LayerContext& ctx) {
    // Per-thread parameter gradients, summed in thread order: reproducible for a thread count.
    const int threads = static_cast<int>(std::min<index_t>(ThreadPool::global().size(), ctx.batch));
    std::vector<std::vector<double>> partial(static_cast<std::size_t>(threads), std::vector<double>(num_params, 0.0));
    parallel_for(ctx.batch, [&](index_t first, index_t last, int thread) {
      for (index_t n = first; n < last; ++n)
        backward_sample(x, dy, dx, params, partial[static_cast<std::size_t>(thread)], ctx, n);
    });
    for (index_t i = 0; i < num_params; ++i) {
      double total = 0.0;
      for (const auto& p : partial) total += p[static_cast<std::size_t>(i)];
      dparams[i] = static_cast<float>(total);
    }
  }

  static void backward_sample(const float* x, const float* dy, float* dx, const float* params, std::vector<double>& grad,
                              const LayerContext& ctx, index_t n) {
    std::vector<double> ds(C), du(C), da(H), dz(H);
    {
      const float* xn = x + n * In::size;
      const float* dyn = dy + n * In::size;
      const float* pooled = reinterpret_cast<const float*>(ctx.workspace) + n * floats_per_sample;
      const float* z = pooled + C;
      const float* s = z + H;
      const bool sparse = ctx.dy_inactive != nullptr;
      const kernels::mask_t* mask = sparse ? ctx.in_mask + n * In::voxels : nullptr;
      float background[C];
      index_t inactive = 0;
      if (sparse) {
        // Inactive voxels hold the sample's background x: their part of ds is background * sum dy.
        kernels::sample_backgrounds<C>(xn, mask, 1, In::voxels, background, &inactive);
        kernels::sample_sums<C>(dyn, xn, In::voxels, ds.data(), mask);
        for (index_t c = 0; c < C; ++c) ds[c] += double{background[c]} * ctx.dy_inactive[n * C + c];
      } else {
        kernels::sample_sums<C>(dyn, xn, In::voxels, ds.data());
      }
      for (index_t c = 0; c < C; ++c) du[c] = ds[c] * s[c] * (1.0 - s[c]);
      std::fill(da.begin(), da.end(), 0.0);
      for (index_t c = 0; c < C; ++c) {
        grad[b2 + c] += du[c];
        for (index_t h = 0; h < H; ++h) {
          grad[w2 + c * H + h] += du[c] * std::max(z[h], 0.0f);
          da[h] += du[c] * params[w2 + c * H + h];
        }
      }
      for (index_t h = 0; h < H; ++h) {
        dz[h] = z[h] > 0.0f ? da[h] : 0.0;
        grad[b1 + h] += dz[h];
        for (index_t c = 0; c < C; ++c) grad[w1 + h * C + c] += dz[h] * pooled[c];
      }
      if (dx == nullptr) return;
      float* dxn = dx + n * In::size;
      alignas(64) float dpooled[C];
      for (index_t c = 0; c < C; ++c) {
        double acc = 0.0;
        for (index_t h = 0; h < H; ++h) acc += dz[h] * params[w1 + h * C + c];
        dpooled[c] = static_cast<float>(acc / In::voxels);
      }
      kernels::sample_scale<C>(dyn, dxn, In::voxels, s, dpooled, ctx.overwrite_dx, mask);
      if (sparse)
        for (index_t c = 0; c < C; ++c)
          ctx.dx_inactive[n * C + c] =
              double{s[c]} * ctx.dy_inactive[n * C + c] + double{dpooled[c]} * static_cast<double>(inactive);
    }
  }

  static void describe(TensorList& list) {
    list.push_back({"fc1.weight", {H, C}, false, w1, H * C, nullptr});
    list.push_back({"fc1.bias", {H}, false, b1, H, nullptr});
    list.push_back({"fc2.weight", {C, H}, false, w2, C * H, nullptr});
    list.push_back({"fc2.bias", {C}, false, b2, C, nullptr});
  }
};

/// Spec: squeeze-and-excitation with reduction ratio R.
template <index_t R = 16>
struct SE {
  template <ShapeType In, index_t Position, class Pools>
  using bind = SELayer<In, Position, R>;
};

}  // namespace dvs

#pragma once
/// \file
/// Conv<Out, K, S = 1, P = 0>: 3D convolution with bias (PyTorch's Conv3d).
///
/// Requirements: K >= 1, S >= 1, P >= 0, and the padded input at least K voxels per side.
/// Output shape: Out x ((D + 2P - K) / S + 1) per spatial axis (floor).
/// Parameters: weight [kd][kh][kw][in][out] (output channels innermost) then bias [out];
///   in PyTorch: `conv.weight` [Out, In, K, K, K] and `conv.bias` [Out].
/// Cost: 2 * K^3 * In * Out multiply-adds per output voxel (kernels/conv3d.hpp).
#include <algorithm>
#include <string_view>

#include "dvs/core/assert.hpp"
#include "dvs/kernels/conv3d.hpp"
#include "dvs/kernels/winograd.hpp"
#include "dvs/layers/layer.hpp"
#include "dvs/layers/shape_error.hpp"

namespace dvs {

namespace detail {
constexpr index_t conv_extent(index_t in, index_t k, index_t s, index_t p) {
  return (k >= 1 && s >= 1 && in + 2 * p >= k) ? (in + 2 * p - k) / s + 1 : 0;
}
template <ShapeType In, index_t Out, index_t K, index_t S, index_t P>
using conv_out_shape = Shape<Out, std::max<index_t>(1, conv_extent(In::depth, K, S, P)),
                                 std::max<index_t>(1, conv_extent(In::height, K, S, P)),
                                 std::max<index_t>(1, conv_extent(In::width, K, S, P))>;
}  // namespace detail

template <ShapeType In, index_t Position, index_t Out, index_t K, index_t S, index_t P>
struct ConvLayer
    : LayerBase<In, Shape<Out, std::max<index_t>(1, detail::conv_extent(In::depth, K, S, P)),
                          std::max<index_t>(1, detail::conv_extent(In::height, K, S, P)),
                          std::max<index_t>(1, detail::conv_extent(In::width, K, S, P))>> {
  static_assert(Out >= 1 && K >= 1 && S >= 1 && P >= 0,
                "Conv<Out,K,S,P> needs Out >= 1, K >= 1, S >= 1 and P >= 0 (see the position in the "
                "instantiation of ConvLayer above)");
  static_assert(detail::conv_extent(In::depth, K, S, P) >= 1 && detail::conv_extent(In::height, K, S, P) >= 1 &&
                    detail::conv_extent(In::width, K, S, P) >= 1,
                "Conv<Out,K,S,P> needs an input of at least K voxels per side after padding");
  static_assert(check_shape<(In::depth + 2 * P >= K && In::height + 2 * P >= K && In::width + 2 * P >= K),
                            Conv_at_position<Position>, needs_an_input_side_of_at_least<K - 2 * P>,
                            but_gets<std::min({In::depth, In::height, In::width})>>::value);
  using out_shape = detail::conv_out_shape<In, Out, K, S, P>;
  static constexpr index_t position = Position;
  static constexpr index_t in_channels = In::channels;
  static constexpr index_t out_channels = Out;
  static constexpr index_t kernel = K, stride = S, pad = P;
  static constexpr index_t weight_count = K * K * K * In::channels * Out;
  static constexpr index_t num_params = weight_count + Out;
  static constexpr std::string_view name = "conv";
  static constexpr bool opens_block = true;
  static constexpr Activity activity = Activity::conv;
  static constexpr bool can_overwrite_dx = true;

  static constexpr kernels::ConvGeometry geometry{In::channels, Out, In::depth, In::height, In::width,
                                                  out_shape::depth, out_shape::height, out_shape::width,
                                                  K, S, P};

  static void init(float* params, float*, Rng& rng) {
    const index_t fan_in = In::channels * K * K * K;
    init_uniform_fan_in(params, weight_count, fan_in, rng);
    init_uniform_fan_in(params + weight_count, Out, fan_in, rng);
  }

  /// Winograd F(2x2x2, 3x3x3) (kernels/winograd.hpp) for 3x3x3 stride-1 layers with SIMD-friendly
  /// channels, unless LayerContext::winograd is off: 1.8-2.8x faster than the direct kernels on
  /// the paper's layers (docs/performance.md).
  static constexpr bool winograd_forward = K == 3 && S == 1 && P <= 2 && kernels::winograd::fast_channels<In::channels, Out>;
  static constexpr bool winograd_backward = K == 3 && S == 1 && P <= 2 && kernels::winograd::fast_channels<Out, In::channels>;

  static void forward(const float* x, float* y, const float* params, float*, const LayerContext& ctx) {
    convolve(x, params, params + weight_count, y, ctx, kernels::NoEpilogue{});
  }

  /// Evaluation-mode Conv -> BatchNorm -> PReLU in one pass (Sequential's fusion): the
  /// BatchNorm transform x * scale[o] + shift[o] folded into the weights and bias, PReLU applied
  /// as the kernels store, so the convolution's output is written once, already activated.
  /// With masks, the inactive outputs' background goes through the same fold and PReLU.
  /// in_scale, idle_origins_only: as convolve.
  static void forward_batch_norm_prelu(const float* x, float* y, const float* params, const float* scale,
                                       const float* shift, const float* slopes, const LayerContext& ctx,
                                       const float* in_scale = nullptr, bool idle_origins_only = false) {
    // Folded per call: K^3 * In * Out multiplies, against that many multiply-adds per output voxel.
    thread_local AlignedBuffer<float> folded;  // kept: a fresh buffer per call costs page faults
    if (folded.size() != num_params) folded.resize(num_params);
    for (index_t t = 0; t < weight_count; t += Out)
      for (index_t o = 0; o < Out; ++o) folded[t + o] = params[t + o] * scale[o];
    const float* bias = params + weight_count;
    float* folded_bias = folded.data() + weight_count;
    for (index_t o = 0; o < Out; ++o) folded_bias[o] = bias[o] * scale[o] + shift[o];
    convolve(x, folded.data(), folded_bias, y, ctx, kernels::PReLUEpilogue{slopes}, in_scale, idle_origins_only);
  }

  /// y = epilogue(conv(x, w) + b): Winograd or direct, masked or dense. With in_scale
  /// ([batch][In::channels], Winograd only: Sequential folds an SE before this layer into it in
  /// evaluation), the input is read as x * in_scale per sample and channel. idle_origins_only
  /// (masked Winograd only; winograd::conv3d): of the 2x2x2 tiles without an active output only
  /// the first voxel is written, for a MaxPool<2> that reads no more of them.
  template <class Epilogue>
  static void convolve(const float* x, const float* w, const float* b, float* y, const LayerContext& ctx,
                       const Epilogue& epilogue, const float* in_scale = nullptr, bool idle_origins_only = false) {
    const bool masked = ctx.in_mask != nullptr && ctx.out_mask != nullptr;
    if constexpr (winograd_forward) {
      if (ctx.winograd) {
        if (masked)
          kernels::winograd::forward_masked<In::channels, Out>(geometry, x, w, b, y, ctx.batch, ctx.in_mask,
                                                               ctx.out_mask, epilogue, in_scale, idle_origins_only);
        else
          kernels::winograd::forward<In::channels, Out>(geometry, x, w, b, y, ctx.batch, epilogue, in_scale);
        return;
      }
    }
    DVS_ASSERT(in_scale == nullptr);
    if (masked)
      kernels::conv3d_forward_masked<Out>(geometry, x, w, b, y, ctx.batch, ctx.in_mask, ctx.out_mask, epilogue);
    else
      kernels::conv3d_forward<Out>(geometry, x, w, b, y, ctx.batch, epilogue);
  }

  /// Roles in Sequential's sparse backward pass (LayerContext::dy_inactive): as its first layer
  /// (dy sparse, no dx) and as the convolution that starts it (dx sparse).
  static constexpr bool sparse_bottom = P == 0 && kernels::conv_fast_channels<kernels::arch_for<Out>>(Out);
  static constexpr bool sparse_top =
      S == 1 && P == 0 && kernels::conv_fast_channels<kernels::arch_for<In::channels>>(In::channels) &&
      kernels::vector_channels<Out>;

  static void backward(const float* x, const float*, const float* dy, float* dx, const float* params,
                       float* dparams, const LayerContext& ctx) {
    const bool sparse_dy = ctx.dy_inactive != nullptr;
    const auto direct_weights = [&] {
      if constexpr (sparse_bottom)
        kernels::conv3d_backward_weights<In::channels, Out>(geometry, x, dy, dparams, dparams + weight_count,
                                                            ctx.batch, ctx.in_mask, sparse_dy ? ctx.out_mask : nullptr,
                                                            ctx.dy_inactive);
      else
        kernels::conv3d_backward_weights<In::channels, Out>(geometry, x, dy, dparams, dparams + weight_count,
                                                            ctx.batch, ctx.in_mask);
    };
    if constexpr (winograd_forward) {
      if (ctx.winograd && !sparse_dy)
        kernels::winograd::backward_weights<In::channels, Out>(geometry, x, dy, dparams, dparams + weight_count,
                                                               ctx.batch, ctx.in_mask);
      else
        direct_weights();
    } else {
      direct_weights();
    }
    if (dx == nullptr) return;
    if constexpr (sparse_top) {
      if (ctx.dx_inactive != nullptr) {
        if constexpr (winograd_backward) {
          if (ctx.winograd) {
            kernels::winograd::backward_data_masked<In::channels, Out>(geometry, dy, params, dx, ctx.batch,
                                                                       ctx.in_mask, ctx.dx_inactive);
            return;
          }
        }
        kernels::conv3d_backward_data_masked<In::channels, Out>(geometry, dy, params, dx, ctx.batch, ctx.in_mask,
                                                                ctx.dx_inactive);
        return;
      }
    }
    if constexpr (winograd_backward) {
      if (ctx.winograd) {
        kernels::winograd::backward_data<In::channels, Out>(geometry, dy, params, dx, ctx.batch, ctx.overwrite_dx);
        return;
      }
    }
    kernels::conv3d_backward_data<In::channels, Out>(geometry, dy, params, dx, ctx.batch, ctx.overwrite_dx);
  }

  /// PyTorch [o][i][kd][kh][kw] -> dvs [kd][kh][kw][i][o].
  static index_t weight_index(index_t t) {
    const index_t kw = t % K, kh = (t / K) % K, kd = (t / (K * K)) % K;
    const index_t i = (t / (K * K * K)) % In::channels, o = t / (K * K * K * In::channels);
    return (((kd * K + kh) * K + kw) * In::channels + i) * Out + o;
  }

  static void describe(TensorList& list) {
    list.push_back({"weight", {Out, In::channels, K, K, K}, false, 0, weight_count, &weight_index});
    list.push_back({"bias", {Out}, false, weight_count, Out, nullptr});
  }
};

/// Spec: 3D convolution with Out output channels, kernel K, stride S, zero padding P.
template <index_t Out, index_t K, index_t S = 1, index_t P = 0>
struct Conv {
  template <ShapeType In, index_t Position, class Pools>
  using bind = ConvLayer<In, Position, Out, K, S, P>;
};

}  // namespace dvs

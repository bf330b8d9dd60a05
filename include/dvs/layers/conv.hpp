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

#include "dvs/kernels/conv3d.hpp"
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

  static void forward(const float* x, float* y, const float* params, float*, const LayerContext& ctx) {
    if (ctx.in_mask != nullptr && ctx.out_mask != nullptr)
      kernels::conv3d_forward_masked<Out>(geometry, x, params, params + weight_count, y, ctx.batch, ctx.in_mask,
                                          ctx.out_mask);
    else
      kernels::conv3d_forward<Out>(geometry, x, params, params + weight_count, y, ctx.batch);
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
    if constexpr (sparse_bottom)
      kernels::conv3d_backward_weights<In::channels, Out>(geometry, x, dy, dparams, dparams + weight_count,
                                                          ctx.batch, ctx.in_mask, sparse_dy ? ctx.out_mask : nullptr,
                                                          ctx.dy_inactive);
    else
      kernels::conv3d_backward_weights<In::channels, Out>(geometry, x, dy, dparams, dparams + weight_count,
                                                          ctx.batch, ctx.in_mask);
    if (dx == nullptr) return;
    if constexpr (sparse_top) {
      if (ctx.dx_inactive != nullptr) {
        kernels::conv3d_backward_data_masked<In::channels, Out>(geometry, dy, params, dx, ctx.batch, ctx.in_mask,
                                                                ctx.dx_inactive);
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

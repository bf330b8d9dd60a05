#pragma once
/// \file
/// DeConv<Out, K, S = 1, P = 0>: transposed 3D convolution with bias (PyTorch's ConvTranspose3d,
/// output_padding 0).
///
/// Requirements: K >= 1, S >= 1, 0 <= P, and a positive output extent.
/// Output shape: Out x ((D - 1) * S - 2P + K) per spatial axis.
/// Parameters: weight [kd][kh][kw][in][out] then bias [out]; in PyTorch: `conv.weight`
///   [In, Out, K, K, K] (ConvTranspose3d's order) and `conv.bias` [Out].
/// Cost: 2 * K^3 * In * Out multiply-adds per input voxel; zero inputs are skipped.
#include <algorithm>
#include <string_view>

#include "dvs/kernels/conv3d_ref.hpp"
#include "dvs/layers/layer.hpp"
#include "dvs/layers/shape_error.hpp"

namespace dvs {

namespace detail {
constexpr index_t deconv_extent(index_t in, index_t k, index_t s, index_t p) { return (in - 1) * s - 2 * p + k; }
template <ShapeType In, index_t Out, index_t K, index_t S, index_t P>
using deconv_out_shape = Shape<Out, std::max<index_t>(1, deconv_extent(In::depth, K, S, P)),
                                 std::max<index_t>(1, deconv_extent(In::height, K, S, P)),
                                 std::max<index_t>(1, deconv_extent(In::width, K, S, P))>;
}  // namespace detail

template <ShapeType In, index_t Position, index_t Out, index_t K, index_t S, index_t P>
struct DeConvLayer
    : LayerBase<In, Shape<Out, std::max<index_t>(1, detail::deconv_extent(In::depth, K, S, P)),
                          std::max<index_t>(1, detail::deconv_extent(In::height, K, S, P)),
                          std::max<index_t>(1, detail::deconv_extent(In::width, K, S, P))>> {
  static_assert(Out >= 1 && K >= 1 && S >= 1 && P >= 0,
                "DeConv<Out,K,S,P> needs Out >= 1, K >= 1, S >= 1 and P >= 0 (see the position in the "
                "instantiation of DeConvLayer above)");
  static_assert(detail::deconv_extent(In::depth, K, S, P) >= 1 && detail::deconv_extent(In::height, K, S, P) >= 1 &&
                    detail::deconv_extent(In::width, K, S, P) >= 1,
                "DeConv<Out,K,S,P> gives an empty output: (D - 1) * S - 2P + K must be at least 1; the "
                "DeConvLayer instantiation above names the layer's position and its input shape");
  using out_shape = detail::deconv_out_shape<In, Out, K, S, P>;
  static constexpr index_t position = Position;
  static constexpr index_t weight_count = K * K * K * In::channels * Out;
  static constexpr index_t num_params = weight_count + Out;
  static constexpr std::string_view name = "conv";
  static constexpr bool opens_block = true;

  static constexpr kernels::ConvGeometry geometry{In::channels, Out, In::depth, In::height, In::width,
                                                  out_shape::depth, out_shape::height, out_shape::width,
                                                  K, S, P};

  static void init(float* params, float*, Rng& rng) {
    // PyTorch computes ConvTranspose's fan_in from weight.size(1) * K^3, i.e. the output channels.
    const index_t fan_in = Out * K * K * K;
    init_uniform_fan_in(params, weight_count, fan_in, rng);
    init_uniform_fan_in(params + weight_count, Out, fan_in, rng);
  }

  static void forward(const float* x, float* y, const float* params, float*, const LayerContext& ctx) {
    kernels::deconv3d_forward_ref(geometry, x, params, params + weight_count, y, ctx.batch);
  }

  static void backward(const float* x, const float*, const float* dy, float* dx, const float* params,
                       float* dparams, const LayerContext& ctx) {
    kernels::deconv3d_backward_ref(geometry, x, dy, params, dx, dparams, dparams + weight_count, ctx.batch);
  }

  /// PyTorch [i][o][kd][kh][kw] -> dvs [kd][kh][kw][i][o].
  static index_t weight_index(index_t t) {
    const index_t kw = t % K, kh = (t / K) % K, kd = (t / (K * K)) % K;
    const index_t o = (t / (K * K * K)) % Out, i = t / (K * K * K * Out);
    return (((kd * K + kh) * K + kw) * In::channels + i) * Out + o;
  }

  static void describe(TensorList& list) {
    list.push_back({"weight", {In::channels, Out, K, K, K}, false, 0, weight_count, &weight_index});
    list.push_back({"bias", {Out}, false, weight_count, Out, nullptr});
  }
};

/// Spec: transposed 3D convolution with Out output channels, kernel K, stride S, padding P.
template <index_t Out, index_t K, index_t S = 1, index_t P = 0>
struct DeConv {
  template <ShapeType In, index_t Position, class Pools>
  using bind = DeConvLayer<In, Position, Out, K, S, P>;
};

}  // namespace dvs

#pragma once
/// \file
/// FC<Out>: fully connected layer with bias (PyTorch's Linear after flatten).
///
/// Requirements: Out >= 1. Any input shape; it is flattened.
/// Output shape: Shape<Out,1,1,1>.
/// Parameters: weight [in][out] with the input in dvs's NDHWC order, then bias [out];
///   in PyTorch: `fc.weight` [Out, In] with the input in torch.flatten order of an N,C,D,H,W
///   tensor, and `fc.bias` [Out]. Checkpoints convert between the two orders.
/// Cost: 2 * In * Out multiply-adds per sample (Eigen GEMM).
#include <string_view>

#include "dvs/kernels/matmul.hpp"
#include "dvs/layers/layer.hpp"

namespace dvs {

template <ShapeType In, index_t Position, index_t Out>
struct FCLayer : LayerBase<In, Shape<Out, 1, 1, 1>> {
  static_assert(Out >= 1, "FC<Out> needs Out >= 1 (see the position in the instantiation of FCLayer above)");
  static constexpr index_t position = Position;
  static constexpr index_t in_features = In::size;
  static constexpr index_t weight_count = In::size * Out;
  static constexpr index_t num_params = weight_count + Out;
  static constexpr std::string_view name = "fc";
  static constexpr bool opens_block = true;

  static void init(float* params, float*, Rng& rng) {
    init_uniform_fan_in(params, weight_count, In::size, rng);
    init_uniform_fan_in(params + weight_count, Out, In::size, rng);
  }

  static void forward(const float* x, float* y, const float* params, float*, const LayerContext& ctx) {
    kernels::matmul_forward(x, params, params + weight_count, y, ctx.batch, In::size, Out);
  }

  static void backward(const float* x, const float*, const float* dy, float* dx, const float* params,
                       float* dparams, const LayerContext& ctx) {
    kernels::matmul_backward_weights(x, dy, dparams, dparams + weight_count, ctx.batch, In::size, Out);
    if (dx != nullptr) kernels::matmul_backward_data(dy, params, dx, ctx.batch, In::size, Out);
  }

  /// PyTorch [o][c*DHW + d*HW + h*W + w] -> dvs [((d*H + h)*W + w)*C + c][o].
  static index_t weight_index(index_t t) {
    const index_t o = t / In::size, f = t % In::size;
    const index_t c = f / In::voxels, v = f % In::voxels;
    return (v * In::channels + c) * Out + o;
  }

  static void describe(TensorList& list) {
    list.push_back({"weight", {Out, In::size}, false, 0, weight_count, &weight_index});
    list.push_back({"bias", {Out}, false, weight_count, Out, nullptr});
  }
};

/// Spec: fully connected layer with Out outputs.
template <index_t Out>
struct FC {
  template <ShapeType In, index_t Position, class Pools>
  using bind = FCLayer<In, Position, Out>;
};

}  // namespace dvs

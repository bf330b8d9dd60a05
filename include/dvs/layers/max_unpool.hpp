#pragma once
/// \file
/// MaxUnPool<K>: puts each value back where its MaxPool found the maximum, zeros elsewhere
/// (PyTorch's MaxUnpool3d with the pool's indices).
///
/// Pairing: a MaxUnPool belongs to the nearest preceding MaxPool not yet taken by another
/// MaxUnPool (like brackets), so encoder-decoder stacks nest naturally.
/// Requirements: such a MaxPool exists, has the same K, and its output shape is this layer's input.
/// Output shape: the input shape of that MaxPool (so odd sizes come back exactly; PyTorch's
/// default output size would be D * K instead).
/// No parameters. Cost: one store per input element.
#include <algorithm>
#include <cstdint>
#include <string_view>
#include <type_traits>

#include "dvs/layers/layer.hpp"

namespace dvs {

namespace detail {
template <class Pools>
struct pool_stack_top {
  static constexpr bool exists = false;
  using record = PoolRecord<-1, Shape<1, 1, 1, 1>, Shape<1, 1, 1, 1>>;
  static constexpr index_t window = 0;
};
template <class Top, class... Rest>
struct pool_stack_top<PoolStack<Top, Rest...>> {
  static constexpr bool exists = true;
  using record = Top;
};
}  // namespace detail

template <ShapeType In, index_t Position, index_t K, class Pools>
struct MaxUnPoolLayer
    : LayerBase<In, with_channels<typename detail::pool_stack_top<Pools>::record::in_shape, In::channels>> {
  using top = detail::pool_stack_top<Pools>;
  static_assert(top::exists,
                "MaxUnPool<K> needs a preceding MaxPool that no other MaxUnPool has taken; the MaxUnPoolLayer "
                "instantiation above names the layer's position");
  static_assert(!top::exists || std::is_same_v<typename top::record::out_shape, In>,
                "MaxUnPool<K> needs as input the shape its MaxPool produced; the MaxUnPoolLayer instantiation "
                "above names the layer's position, its input shape and the pool's record");
  using pool = typename top::record;
  static_assert(!top::exists || (K >= 1 && pool::in_shape::depth / K == In::depth &&
                                 pool::in_shape::height / K == In::height && pool::in_shape::width / K == In::width),
                "MaxUnPool<K> needs the same K as its MaxPool; the MaxUnPoolLayer instantiation above names the "
                "layer's position and the pool's record");
  using out_shape = with_channels<typename pool::in_shape, In::channels>;
  static constexpr index_t position = Position;
  static constexpr index_t partner_position = pool::position;
  static constexpr index_t window = K;
  static constexpr bool backward_reads_input = false;  // its workspace suffices (Run::recompute)
  static constexpr std::string_view name = "unpool";

  static void forward(const float* x, float* y, const float*, float*, const LayerContext& ctx) {
    const auto* argmax = reinterpret_cast<const std::int32_t*>(ctx.partner_workspace);
    std::fill(y, y + ctx.batch * out_shape::size, 0.0f);
    for (index_t n = 0; n < ctx.batch; ++n)
      for (index_t j = 0; j < In::size; ++j) y[n * out_shape::size + argmax[n * In::size + j]] = x[n * In::size + j];
  }

  static void backward(const float*, const float*, const float* dy, float* dx, const float*, float*,
                       const LayerContext& ctx) {
    if (dx == nullptr) return;
    const auto* argmax = reinterpret_cast<const std::int32_t*>(ctx.partner_workspace);
    for (index_t n = 0; n < ctx.batch; ++n)
      for (index_t j = 0; j < In::size; ++j) dx[n * In::size + j] += dy[n * out_shape::size + argmax[n * In::size + j]];
  }
};

/// Spec: max unpooling with window K, paired with the matching MaxPool<K>.
template <index_t K>
struct MaxUnPool {
  template <ShapeType In, index_t Position, class Pools>
  using bind = MaxUnPoolLayer<In, Position, K, Pools>;
};

}  // namespace dvs

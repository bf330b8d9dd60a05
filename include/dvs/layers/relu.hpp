#pragma once
/// \file
/// ReLU: y = max(x, 0). Any shape, output shape = input shape, no parameters, one op per element.
#include <string_view>

#include "dvs/layers/layer.hpp"

namespace dvs {

template <ShapeType In, index_t Position>
struct ReLULayer : LayerBase<In, In> {
  static constexpr index_t position = Position;
  static constexpr bool replayable = true;  // a pure function of its input (Run::recompute)
  static constexpr std::string_view name = "relu";
  static constexpr Activity activity = Activity::keeps;

  static void forward(const float* x, float* y, const float*, float*, const LayerContext& ctx) {
    for (index_t i = 0; i < ctx.batch * In::size; ++i) y[i] = x[i] > 0.0f ? x[i] : 0.0f;
  }
  static void backward(const float* x, const float*, const float* dy, float* dx, const float*, float*,
                       const LayerContext& ctx) {
    if (dx == nullptr) return;
    for (index_t i = 0; i < ctx.batch * In::size; ++i) dx[i] += x[i] > 0.0f ? dy[i] : 0.0f;
  }
};

/// Spec: rectified linear unit.
struct ReLU {
  template <ShapeType In, index_t Position, class Pools>
  using bind = ReLULayer<In, Position>;
};

}  // namespace dvs

#pragma once
/// \file
/// LeakyReLU<slope>: y = x for x > 0, slope * x otherwise (PyTorch's LeakyReLU(slope)).
/// Any shape, output shape = input shape, no parameters, one op per element.
#include <string_view>

#include "dvs/layers/layer.hpp"

namespace dvs {

template <ShapeType In, index_t Position, float Slope>
struct LeakyReLULayer : LayerBase<In, In> {
  static constexpr index_t position = Position;
  static constexpr float slope = Slope;
  static constexpr bool replayable = true;  // a pure function of its input (Run::recompute)
  static constexpr std::string_view name = "leaky_relu";
  static constexpr Activity activity = Activity::keeps;

  static void forward(const float* x, float* y, const float*, float*, const LayerContext& ctx) {
    for (index_t i = 0; i < ctx.batch * In::size; ++i) y[i] = x[i] > 0.0f ? x[i] : Slope * x[i];
  }
  static void backward(const float* x, const float*, const float* dy, float* dx, const float*, float*,
                       const LayerContext& ctx) {
    if (dx == nullptr) return;
    for (index_t i = 0; i < ctx.batch * In::size; ++i) dx[i] += x[i] > 0.0f ? dy[i] : Slope * dy[i];
  }
};

/// Spec: leaky rectified linear unit with a fixed negative slope (default 0.01, as PyTorch).
template <float Slope = 0.01f>
struct LeakyReLU {
  template <ShapeType In, index_t Position, class Pools>
  using bind = LeakyReLULayer<In, Position, Slope>;
};

}  // namespace dvs

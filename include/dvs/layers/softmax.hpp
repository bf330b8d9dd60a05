#pragma once
/// \file
/// SoftMax: normalised exponentials over the channels of each voxel (for a feature vector, over
/// its features; PyTorch's softmax(dim = 1)).
/// Any shape, output shape = input shape, no parameters. Cost: one exp per element.
/// For training, prefer the fused cross-entropy of train/cross_entropy.hpp on the logits: it is
/// exact where softmax saturates.
#include <algorithm>
#include <cmath>
#include <string_view>

#include "dvs/layers/layer.hpp"

namespace dvs {

template <ShapeType In, index_t Position>
struct SoftMaxLayer : LayerBase<In, In> {
  static constexpr index_t position = Position;
  static constexpr std::string_view name = "softmax";
  static constexpr Activity activity = Activity::keeps;

  static void forward(const float* x, float* y, const float*, float*, const LayerContext& ctx) {
    constexpr index_t C = In::channels;
    for (index_t v = 0; v < ctx.batch * In::voxels; ++v) {
      const float* xv = x + v * C;
      float* yv = y + v * C;
      const float top = *std::max_element(xv, xv + C);
      double sum = 0.0;
      for (index_t c = 0; c < C; ++c) {
        yv[c] = std::exp(xv[c] - top);
        sum += yv[c];
      }
      const float inv = static_cast<float>(1.0 / sum);
      for (index_t c = 0; c < C; ++c) yv[c] *= inv;
    }
  }

  static void backward(const float*, const float* y, const float* dy, float* dx, const float*, float*,
                       const LayerContext& ctx) {
    if (dx == nullptr) return;
    constexpr index_t C = In::channels;
    for (index_t v = 0; v < ctx.batch * In::voxels; ++v) {
      double dot = 0.0;
      for (index_t c = 0; c < C; ++c) dot += static_cast<double>(dy[v * C + c]) * y[v * C + c];
      for (index_t c = 0; c < C; ++c) dx[v * C + c] += y[v * C + c] * (dy[v * C + c] - static_cast<float>(dot));
    }
  }
};

/// Spec: softmax over channels.
struct SoftMax {
  template <ShapeType In, index_t Position, class Pools>
  using bind = SoftMaxLayer<In, Position>;
};

}  // namespace dvs

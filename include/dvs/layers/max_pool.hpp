#pragma once
/// \file
/// MaxPool<K>: 3D max pooling with window K and stride K, no padding (PyTorch's MaxPool3d(K)).
///
/// Requirements: K >= 1 and at least K voxels per side. Output shape: C x floor(D / K) per axis.
/// No parameters. Workspace: the argmax (int32, flat index inside the sample) of every output
/// element, kept in both modes because a matching MaxUnPool reads it.
/// Cost: K^3 comparisons per output element; none where the output mask (LayerContext::out_mask)
/// marks the window inactive: its inputs all hold the background, the first of them is taken.
#include <algorithm>
#include <cstdint>
#include <limits>
#include <string_view>

#include "dvs/core/thread_pool.hpp"
#include "dvs/layers/layer.hpp"
#include "dvs/layers/shape_error.hpp"

namespace dvs {

template <ShapeType In, index_t Position, index_t K>
struct MaxPoolLayer : LayerBase<In, Shape<In::channels, std::max<index_t>(1, In::depth / std::max<index_t>(K, 1)),
                                          std::max<index_t>(1, In::height / std::max<index_t>(K, 1)),
                                          std::max<index_t>(1, In::width / std::max<index_t>(K, 1))>> {
  static_assert(K >= 1, "MaxPool<K> needs K >= 1 (see the position in the instantiation of MaxPoolLayer above)");
  static_assert(In::depth >= K && In::height >= K && In::width >= K,
                "MaxPool<K> needs an input of at least K voxels per side");
  static_assert(check_shape<(In::depth >= K && In::height >= K && In::width >= K), MaxPool_at_position<Position>,
                            needs_an_input_side_of_at_least<K>, but_gets<std::min({In::depth, In::height, In::width})>>::value);
  using out_shape = Shape<In::channels, std::max<index_t>(1, In::depth / std::max<index_t>(K, 1)),
                          std::max<index_t>(1, In::height / std::max<index_t>(K, 1)),
                          std::max<index_t>(1, In::width / std::max<index_t>(K, 1))>;
  static constexpr index_t position = Position;
  static constexpr index_t window = K;
  static constexpr index_t workspace_per_sample = out_shape::size * static_cast<index_t>(sizeof(std::int32_t));
  static constexpr bool backward_reads_input = false;  // its workspace suffices (Run::recompute)
  static constexpr std::string_view name = "pool";
  static constexpr Activity activity = Activity::pool;

  static void forward(const float* x, float* y, const float*, float*, const LayerContext& ctx) {
    constexpr index_t C = In::channels;
    auto* argmax = reinterpret_cast<std::int32_t*>(ctx.workspace);
    parallel_for(ctx.batch, [&](index_t first, index_t last, int) {
      for (index_t n = first; n < last; ++n) {
        const float* xn = x + n * In::size;
        float* yn = y + n * out_shape::size;
        std::int32_t* an = argmax + n * out_shape::size;
        const std::uint8_t* mask_n = ctx.out_mask != nullptr ? ctx.out_mask + n * out_shape::voxels : nullptr;
        for (index_t od = 0; od < out_shape::depth; ++od)
          for (index_t oh = 0; oh < out_shape::height; ++oh)
            for (index_t ow = 0; ow < out_shape::width; ++ow) {
              // Channels innermost: the window scan vectorises over them. Strict > keeps the
              // first maximum in scan order, as PyTorch does.
              float* best = yn + out_shape::offset(od, oh, ow, 0);
              std::int32_t* best_at = an + out_shape::offset(od, oh, ow, 0);
              if (mask_n != nullptr && mask_n[(od * out_shape::height + oh) * out_shape::width + ow] == 0) {
                // Every input of an inactive window holds the background: the scan would keep
                // the first voxel (strict >), so take it without reading the others.
                const auto first_voxel = static_cast<std::int32_t>(In::offset(od * K, oh * K, ow * K, 0));
                for (index_t c = 0; c < C; ++c) {
                  best[c] = xn[first_voxel + c];
                  best_at[c] = first_voxel + static_cast<std::int32_t>(c);
                }
                continue;
              }
              for (index_t c = 0; c < C; ++c) {
                best[c] = -std::numeric_limits<float>::infinity();
                best_at[c] = static_cast<std::int32_t>(In::offset(od * K, oh * K, ow * K, c));
              }
              for (index_t a = 0; a < K; ++a)
                for (index_t b = 0; b < K; ++b)
                  for (index_t e = 0; e < K; ++e) {
                    const auto at = static_cast<std::int32_t>(In::offset(od * K + a, oh * K + b, ow * K + e, 0));
                    const float* xv = xn + at;
                    for (index_t c = 0; c < C; ++c) {
                      const bool better = xv[c] > best[c];
                      best[c] = better ? xv[c] : best[c];
                      best_at[c] = better ? at + static_cast<std::int32_t>(c) : best_at[c];
                    }
                  }
              for (index_t c = 0; c < C; ++c) best[c] = xn[best_at[c]];  // NaN-only windows keep a real input
            }
      }
    });
  }

  static void backward(const float*, const float*, const float* dy, float* dx, const float*, float*,
                       const LayerContext& ctx) {
    if (dx == nullptr) return;
    const auto* argmax = reinterpret_cast<const std::int32_t*>(ctx.workspace);
    for (index_t n = 0; n < ctx.batch; ++n)
      for (index_t j = 0; j < out_shape::size; ++j)
        dx[n * In::size + argmax[n * out_shape::size + j]] += dy[n * out_shape::size + j];
  }
};

/// Spec: max pooling over K x K x K windows with stride K.
template <index_t K>
struct MaxPool {
  static constexpr index_t window = K;
  template <ShapeType In, index_t Position, class Pools>
  using bind = MaxPoolLayer<In, Position, K>;
};

}  // namespace dvs

#pragma once
/// \file
/// Shape<C,D,H,W>: the per-sample shape of an activation, as a type.
///
/// Layout (declared here once for all of dvs): NDHWC, channels innermost, so SIMD runs over
/// channels and a voxel's features are contiguous. The batch size N is a run-time value.
/// Grids map to tensors as D = x index, H = y index, W = z index.
/// A feature vector (FC output) is Shape<C,1,1,1>.
#include <concepts>
#include <type_traits>

#include "dvs/core/index.hpp"

namespace dvs {

template <index_t C, index_t D, index_t H, index_t W>
struct Shape {
  static_assert(C > 0 && D > 0 && H > 0 && W > 0, "every extent of a Shape must be positive");
  static constexpr index_t channels = C;
  static constexpr index_t depth = D;
  static constexpr index_t height = H;
  static constexpr index_t width = W;
  static constexpr index_t voxels = D * H * W;
  /// Floats per sample.
  static constexpr index_t size = C * D * H * W;
  static constexpr bool is_vector = (D == 1 && H == 1 && W == 1);

  /// Offset of (d, h, w, c) inside one sample (NDHWC).
  static constexpr index_t offset(index_t d, index_t h, index_t w, index_t c) {
    return ((d * H + h) * W + w) * C + c;
  }
  /// Offset of the same element in PyTorch's N,C,D,H,W order (used by checkpoints and flatten).
  static constexpr index_t torch_offset(index_t d, index_t h, index_t w, index_t c) {
    return ((c * D + d) * H + h) * W + w;
  }
};

template <class T>
struct is_shape : std::false_type {};
template <index_t C, index_t D, index_t H, index_t W>
struct is_shape<Shape<C, D, H, W>> : std::true_type {};

template <class T>
concept ShapeType = is_shape<T>::value;

/// The same shape with another channel count.
template <ShapeType S, index_t C>
using with_channels = Shape<C, S::depth, S::height, S::width>;

}  // namespace dvs

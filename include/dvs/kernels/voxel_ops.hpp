#pragma once
/// \file
/// The passes of the per-voxel layers (BatchNorm, PReLU, SE) over NDHWC activations of C
/// channels, written with xsimd over the channels, each beside its plain reference (`*_ref`).
///
/// Why explicit SIMD: the layers' loops read and write several arrays through pointers the
/// compiler must assume may alias, so it leaves them scalar; these passes are memory-bound and
/// should run at memory speed. Channel counts the vectors do not tile take the reference.
///
/// Masks: the backward passes take an optional activity mask (activity.hpp, one byte per voxel);
/// with one they touch only the active voxels (the sparse backward pass, see Sequential), and
/// the `_ref` versions do the same.
///
/// Threading: the `count`-voxel passes split voxels into chunks_for(count) contiguous chunks
/// (channel_ops.hpp), sums are combined in chunk order; the `sample_*` passes are serial (the SE
/// layer threads over samples). Sums: float vectors over sum_block voxels, flushed into double.
#include <algorithm>
#include <vector>

#include <xsimd/xsimd.hpp>

#include "dvs/kernels/activity.hpp"
#include "dvs/kernels/channel_ops.hpp"
#include "dvs/kernels/simd_arch.hpp"

namespace dvs::kernels {

template <index_t C>
using channel_batch = xsimd::batch<float, arch_for<C>>;

namespace detail {

/// out[s * C + c] += sums over voxels [begin, end) of what body(at, c, acc) adds into acc(s),
/// for the vector of channels [c, c + lanes) at element `at`; voxels a non-null mask marks
/// inactive (0) are skipped.
template <index_t C, index_t S, class Body>
void vector_sums_range(index_t begin, index_t end, double* out, Body&& body, const mask_t* mask = nullptr) {
  using V = channel_batch<C>;
  constexpr index_t L = static_cast<index_t>(V::size), NV = C / L;
  for (index_t block = begin; block < end; block += sum_block) {
    V acc[S][NV];
    for (auto& row : acc)
      for (auto& a : row) a = V(0.0f);
    const index_t stop = std::min(end, block + sum_block);
    for (index_t v = block; v < stop; ++v) {
      if (mask != nullptr && mask[v] == 0) continue;
      for (index_t j = 0; j < NV; ++j) body(v * C + j * L, j * L, [&](index_t s) -> V& { return acc[s][j]; });
    }
    alignas(64) float lanes[L];
    for (index_t s = 0; s < S; ++s)
      for (index_t j = 0; j < NV; ++j) {
        acc[s][j].store_aligned(lanes);
        for (index_t l = 0; l < L; ++l) out[s * C + j * L + l] += lanes[l];
      }
  }
}

/// vector_sums_range over [0, count) in chunks, combined in chunk order; out is overwritten.
template <index_t C, index_t S, class Body>
void vector_sums(index_t count, double* out, Body&& body, const mask_t* mask = nullptr) {
  reduce_in_chunks(count, S * C, out, [&](index_t begin, index_t end, double* partial) {
    vector_sums_range<C, S>(begin, end, partial, body, mask);
  });
}

/// body(at, c) for every channel vector of voxels [begin, end) (the active ones under a mask).
template <index_t C, class Body>
void vector_range(index_t begin, index_t end, Body&& body, const mask_t* mask = nullptr) {
  constexpr index_t L = static_cast<index_t>(channel_batch<C>::size);
  for (index_t v = begin; v < end; ++v) {
    if (mask != nullptr && mask[v] == 0) continue;
    for (index_t c = 0; c < C; c += L) body(v * C + c, c);
  }
}

/// vector_range over [0, count), threaded.
template <index_t C, class Body>
void for_vectors(index_t count, Body&& body, const mask_t* mask = nullptr) {
  for_voxels(count, [&](index_t begin, index_t end, int) { vector_range<C>(begin, end, body, mask); });
}

template <bool Overwrite, class V>
inline void put(float* dst, const V& value) {
  if constexpr (Overwrite)
    value.store_unaligned(dst);
  else
    (V::load_unaligned(dst) + value).store_unaligned(dst);
}

}  // namespace detail

// --- BatchNorm ------------------------------------------------------------------------------

/// sums[c] = sum (x - shift[c]), sums[C + c] = sum (x - shift[c])^2 over count voxels (reference).
template <index_t C>
void moments_ref(const float* x, index_t count, const float* shift, double* sums, const mask_t* mask = nullptr) {
  const auto on = [&](index_t v) { return mask == nullptr || mask[v] != 0; };
  channel_reduce(count, C, sums, [&](index_t v, index_t c) { return on(v) ? double{x[v * C + c]} - shift[c] : 0.0; });
  channel_reduce(count, C, sums + C, [&](index_t v, index_t c) {
    const double d = double{x[v * C + c]} - shift[c];
    return on(v) ? d * d : 0.0;
  });
}

/// As moments_ref; with a mask, over the active voxels only.
template <index_t C>
void moments(const float* x, index_t count, const float* shift, double* sums, const mask_t* mask = nullptr) {
  if constexpr (!vector_channels<C>) {
    moments_ref<C>(x, count, shift, sums, mask);
  } else {
    using V = channel_batch<C>;
    detail::vector_sums<C, 2>(count, sums, [&](index_t at, index_t c, auto&& acc) {
      const V d = V::load_unaligned(x + at) - V::load_unaligned(shift + c);
      acc(0) += d;
      acc(1) = xsimd::fma(d, d, acc(1));
    }, mask);
  }
}

/// y = x * scale[c] + shift[c] (reference: channel_affine).
template <index_t C>
void affine(const float* x, float* y, index_t count, const float* scale, const float* shift) {
  if constexpr (!vector_channels<C>) {
    channel_affine(x, y, count, C, scale, shift);
  } else {
    using V = channel_batch<C>;
    detail::for_vectors<C>(count, [&](index_t at, index_t c) {
      xsimd::fma(V::load_unaligned(x + at), V::load_unaligned(scale + c), V::load_unaligned(shift + c))
          .store_unaligned(y + at);
    });
  }
}

/// sums[c] = sum dy, sums[C + c] = sum dy * (x - mean[c]) (reference).
template <index_t C>
void dy_moments_ref(const float* x, const float* dy, index_t count, const float* mean, double* sums,
                    const mask_t* mask = nullptr) {
  const auto on = [&](index_t v) { return mask == nullptr || mask[v] != 0; };
  channel_reduce(count, C, sums, [&](index_t v, index_t c) { return on(v) ? double{dy[v * C + c]} : 0.0; });
  channel_reduce(count, C, sums + C, [&](index_t v, index_t c) {
    return on(v) ? double{dy[v * C + c]} * (double{x[v * C + c]} - mean[c]) : 0.0;
  });
}

template <index_t C>
void dy_moments(const float* x, const float* dy, index_t count, const float* mean, double* sums,
                const mask_t* mask = nullptr) {
  if constexpr (!vector_channels<C>) {
    dy_moments_ref<C>(x, dy, count, mean, sums, mask);
  } else {
    using V = channel_batch<C>;
    detail::vector_sums<C, 2>(count, sums, [&](index_t at, index_t c, auto&& acc) {
      const V g = V::load_unaligned(dy + at);
      acc(0) += g;
      acc(1) = xsimd::fma(g, V::load_unaligned(x + at) - V::load_unaligned(mean + c), acc(1));
    }, mask);
  }
}

/// dx (+)= a[c] * dy + b[c] * x + d[c] (reference).
template <index_t C>
void bn_input_gradient_ref(const float* x, const float* dy, float* dx, index_t count, const float* a, const float* b,
                           const float* d, bool overwrite, const mask_t* mask = nullptr) {
  for (index_t v = 0; v < count; ++v)
    for (index_t c = 0; c < C && (mask == nullptr || mask[v] != 0); ++c) {
      const float g = a[c] * dy[v * C + c] + b[c] * x[v * C + c] + d[c];
      dx[v * C + c] = overwrite ? g : dx[v * C + c] + g;
    }
}

template <index_t C>
void bn_input_gradient(const float* x, const float* dy, float* dx, index_t count, const float* a, const float* b,
                       const float* d, bool overwrite, const mask_t* mask = nullptr) {
  if constexpr (!vector_channels<C>) {
    bn_input_gradient_ref<C>(x, dy, dx, count, a, b, d, overwrite, mask);
  } else {
    using V = channel_batch<C>;
    with_flag(overwrite, [&]<bool Overwrite>() {
      detail::for_vectors<C>(count, [&](index_t at, index_t c) {
        const V g = xsimd::fma(V::load_unaligned(a + c), V::load_unaligned(dy + at),
                               xsimd::fma(V::load_unaligned(b + c), V::load_unaligned(x + at), V::load_unaligned(d + c)));
        detail::put<Overwrite>(dx + at, g);
      }, mask);
    });
  }
}

// --- PReLU ----------------------------------------------------------------------------------

/// y = x > 0 ? x : slope[c] * x (reference).
template <index_t C>
void prelu_ref(const float* x, float* y, index_t count, const float* slope) {
  for (index_t v = 0; v < count; ++v)
    for (index_t c = 0; c < C; ++c) {
      const float xv = x[v * C + c];
      y[v * C + c] = xv > 0.0f ? xv : slope[c] * xv;
    }
}

template <index_t C>
void prelu(const float* x, float* y, index_t count, const float* slope) {
  if constexpr (!vector_channels<C>) {
    prelu_ref<C>(x, y, count, slope);
  } else {
    using V = channel_batch<C>;
    detail::for_vectors<C>(count, [&](index_t at, index_t c) {
      const V xv = V::load_unaligned(x + at);
      xsimd::select(xv > V(0.0f), xv, xv * V::load_unaligned(slope + c)).store_unaligned(y + at);
    });
  }
}

/// slope_grad[c] = sum over x <= 0 of dy * x; dx (+)= x > 0 ? dy : slope[c] * dy unless dx is
/// null (reference).
template <index_t C>
void prelu_backward_ref(const float* x, const float* dy, float* dx, index_t count, const float* slope,
                        double* slope_grad, bool overwrite, const mask_t* mask = nullptr) {
  const auto on = [&](index_t v) { return mask == nullptr || mask[v] != 0; };
  channel_reduce(count, C, slope_grad, [&](index_t v, index_t c) {
    const index_t i = v * C + c;
    return x[i] > 0.0f || !on(v) ? 0.0 : double{dy[i]} * x[i];
  });
  if (dx == nullptr) return;
  for (index_t v = 0; v < count; ++v)
    for (index_t c = 0; c < C && on(v); ++c) {
      const index_t i = v * C + c;
      const float g = x[i] > 0.0f ? dy[i] : slope[c] * dy[i];
      dx[i] = overwrite ? g : dx[i] + g;
    }
}

template <index_t C>
void prelu_backward(const float* x, const float* dy, float* dx, index_t count, const float* slope, double* slope_grad,
                    bool overwrite, const mask_t* mask = nullptr) {
  if constexpr (!vector_channels<C>) {
    prelu_backward_ref<C>(x, dy, dx, count, slope, slope_grad, overwrite, mask);
  } else {
    using V = channel_batch<C>;
    // One pass for both: the slope gradient's sum and dx.
    with_flag(dx != nullptr, [&]<bool WantDx>() {
      with_flag(overwrite, [&]<bool Overwrite>() {
        detail::vector_sums<C, 1>(count, slope_grad, [&](index_t at, index_t c, auto&& acc) {
          const V xv = V::load_unaligned(x + at), g = V::load_unaligned(dy + at);
          const auto positive = xv > V(0.0f);
          acc(0) += xsimd::select(positive, V(0.0f), g * xv);
          if constexpr (WantDx) detail::put<Overwrite>(dx + at, xsimd::select(positive, g, g * V::load_unaligned(slope + c)));
        }, mask);
      });
    });
  }
}

// --- Squeeze-and-Excitation (one sample, serial) --------------------------------------------

/// sums[c] = sum over voxels of a * b, or of a alone when b is null (reference).
template <index_t C>
void sample_sums_ref(const float* a, const float* b, index_t voxels, double* sums, const mask_t* mask = nullptr) {
  std::fill(sums, sums + C, 0.0);
  for (index_t v = 0; v < voxels; ++v)
    for (index_t c = 0; c < C && (mask == nullptr || mask[v] != 0); ++c) sums[c] += b == nullptr ? double{a[v * C + c]} : double{a[v * C + c]} * b[v * C + c];
}

/// sums[c] = sum over voxels of a (b null) or of a * b.
template <index_t C>
void sample_sums(const float* a, const float* b, index_t voxels, double* sums, const mask_t* mask = nullptr) {
  if constexpr (!vector_channels<C>) {
    sample_sums_ref<C>(a, b, voxels, sums, mask);
  } else {
    using V = channel_batch<C>;
    std::fill(sums, sums + C, 0.0);
    if (b == nullptr)
      detail::vector_sums_range<C, 1>(
          0, voxels, sums, [&](index_t at, index_t, auto&& acc) { acc(0) += V::load_unaligned(a + at); }, mask);
    else
      detail::vector_sums_range<C, 1>(
          0, voxels, sums,
          [&](index_t at, index_t, auto&& acc) {
            acc(0) = xsimd::fma(V::load_unaligned(a + at), V::load_unaligned(b + at), acc(0));
          },
          mask);
  }
}

/// y (+)= x * scale[c] + offset[c], offset may be null (reference).
template <index_t C>
void sample_scale_ref(const float* x, float* y, index_t voxels, const float* scale, const float* offset, bool overwrite,
                      const mask_t* mask = nullptr) {
  for (index_t v = 0; v < voxels; ++v)
    for (index_t c = 0; c < C && (mask == nullptr || mask[v] != 0); ++c) {
      const float g = x[v * C + c] * scale[c] + (offset == nullptr ? 0.0f : offset[c]);
      y[v * C + c] = overwrite ? g : y[v * C + c] + g;
    }
}

template <index_t C>
void sample_scale(const float* x, float* y, index_t voxels, const float* scale, const float* offset, bool overwrite,
                  const mask_t* mask = nullptr) {
  if constexpr (!vector_channels<C>) {
    sample_scale_ref<C>(x, y, voxels, scale, offset, overwrite, mask);
  } else {
    using V = channel_batch<C>;
    alignas(64) float zeros[C] = {};
    const float* add = offset == nullptr ? zeros : offset;
    with_flag(overwrite, [&]<bool Overwrite>() {
      detail::vector_range<C>(0, voxels, [&](index_t at, index_t c) {
        detail::put<Overwrite>(y + at, xsimd::fma(V::load_unaligned(x + at), V::load_unaligned(scale + c), V::load_unaligned(add + c)));
      }, mask);
    });
  }
}

/// For the sparse backward pass: per sample, the value of x at its first inactive voxel (the
/// background; zeros when every voxel is active) and the number of inactive voxels.
template <index_t C>
void sample_backgrounds(const float* x, const mask_t* mask, index_t batch, index_t voxels, float* background,
                        index_t* inactive) {
  for (index_t n = 0; n < batch; ++n) {
    const mask_t* m = mask + n * voxels;
    const index_t q = first_inactive(m, voxels);
    inactive[n] = static_cast<index_t>(std::count(m, m + voxels, mask_t{0}));
    for (index_t c = 0; c < C; ++c) background[n * C + c] = q < 0 ? 0.0f : x[(n * voxels + q) * C + c];
  }
}

}  // namespace dvs::kernels

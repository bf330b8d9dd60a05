#pragma once
/// \file
/// Fast 3D convolution kernels (xsimd, templated on the instruction set), NDHWC activations and
/// [kd][kh][kw][in][out] weights as in conv3d_ref.hpp, which stays the ground truth.
///
/// Forward and backward-data block the output in registers: R output voxels along w times
/// Out / lanes vectors of output channels, one broadcast input value feeding Out / lanes FMAs.
/// Backward-data is the forward kernel on dy with the kernel flipped and transposed (stride 1).
/// Backward-weights blocks input channels x output-channel vectors and walks the output rows.
/// Work is split over output rows (forward, data) or samples (weights) by the global ThreadPool;
/// per-thread weight gradients are summed in thread order, so results are reproducible for a
/// given thread count. Shapes the fast path does not cover fall back to the reference loops.
///
/// The forward kernels take an epilogue applied to every output value as it is stored
/// (NoEpilogue by default, which compiles to the plain store): a per-channel layer that follows
/// the convolution then runs in the same pass, without reading and writing the output again.
#include <algorithm>
#include <array>
#include <cmath>
#include <type_traits>
#include <vector>

#include <xsimd/xsimd.hpp>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/assert.hpp"
#include "dvs/core/thread_pool.hpp"
#include "dvs/kernels/activity.hpp"
#include "dvs/kernels/conv3d_ref.hpp"
#include "dvs/kernels/simd_arch.hpp"
#include "dvs/kernels/voxel_ops.hpp"

namespace dvs::kernels {

/// The forward kernels' default epilogue: store the convolution itself.
struct NoEpilogue {
  template <class T>
  T operator()(const T& value, index_t) const {
    return value;
  }
};

/// PReLU as a convolution epilogue (Sequential's Conv -> BatchNorm -> PReLU fusion): the same
/// select as kernels::prelu, on a float or on a SIMD batch of the channels from `channel` on.
struct PReLUEpilogue {
  const float* slopes = nullptr;  ///< one per output channel

  template <class T>
  T operator()(const T& value, index_t channel) const {
    if constexpr (std::is_same_v<T, float>)
      return value > 0.0f ? value : slopes[channel] * value;
    else
      return xsimd::select(value > T(0.0f), value, value * T::load_unaligned(slopes + channel));
  }
};

namespace detail {

/// Accumulator vectors a register block may hold: AVX-512 has 32 vector registers, AVX2 and SSE
/// 16, of which the block also needs one broadcast input (the weights can be FMA memory operands).
/// More accumulators than registers spill to the stack on every multiply-add.
#if XSIMD_WITH_AVX512F
constexpr index_t register_budget = 24;
#else
constexpr index_t register_budget = 12;
#endif
/// At least two output voxels per block even where their accumulators spill a little (64
/// channels on AVX2): with one, every weight vector loaded feeds a single FMA.
constexpr index_t min_block = 2;

/// Output voxels per register block for NV vectors of output channels.
constexpr index_t wide_block(index_t nv) { return std::clamp<index_t>(register_budget / nv, min_block, 12); }

/// R consecutive output voxels of one row, all of whose inputs lie inside the input row (no
/// bounds checks, accumulators stay in registers across every tap).
template <class Arch, index_t Out, index_t R, class Epilogue = NoEpilogue>
inline void conv_block_interior(const ConvGeometry& g, const float* x, const float* w, const float* b, float* yout,
                                index_t n, index_t od, index_t oh, index_t ow0, bool accumulate,
                                const Epilogue& epilogue = {}) {
  using V = xsimd::batch<float, Arch>;
  constexpr index_t L = static_cast<index_t>(V::size);
  constexpr index_t NV = Out / L;
  const index_t ci_n = g.in_channels, k = g.kernel, s = g.stride, p = g.pad;
  const index_t step = s * ci_n;
  V acc[R][NV];
  for (index_t j = 0; j < R; ++j)
    for (index_t v = 0; v < NV; ++v)
      acc[j][v] = accumulate ? V::load_unaligned(yout + j * Out + v * L) : V::load_unaligned(b + v * L);
  for (index_t kd = 0; kd < k; ++kd) {
    const index_t id = od * s - p + kd;
    if (id < 0 || id >= g.in_d) continue;
    for (index_t kh = 0; kh < k; ++kh) {
      const index_t ih = oh * s - p + kh;
      if (ih < 0 || ih >= g.in_h) continue;
      const float* xrow = x + (((n * g.in_d + id) * g.in_h + ih) * g.in_w + ow0 * s - p) * ci_n;
      const float* wrow = w + (kd * k + kh) * k * ci_n * Out;
      for (index_t kw = 0; kw < k; ++kw) {
        const float* xp = xrow + kw * ci_n;
        const float* wt = wrow + kw * ci_n * Out;
        for (index_t ci = 0; ci < ci_n; ++ci) {
          V wv[NV];
          for (index_t v = 0; v < NV; ++v) wv[v] = V::load_unaligned(wt + ci * Out + v * L);
          for (index_t j = 0; j < R; ++j) {
            const V xb(xp[j * step + ci]);
            for (index_t v = 0; v < NV; ++v) acc[j][v] = xsimd::fma(xb, wv[v], acc[j][v]);
          }
        }
      }
    }
  }
  for (index_t j = 0; j < R; ++j)
    for (index_t v = 0; v < NV; ++v) epilogue(acc[j][v], v * L).store_unaligned(yout + j * Out + v * L);
}

/// One output voxel with bounds checks on every tap (the edges of padded convolutions).
template <class Arch, index_t Out, class Epilogue = NoEpilogue>
inline void conv_voxel_checked(const ConvGeometry& g, const float* x, const float* w, const float* b, float* yout,
                               index_t n, index_t od, index_t oh, index_t ow, bool accumulate,
                               const Epilogue& epilogue = {}) {
  using V = xsimd::batch<float, Arch>;
  constexpr index_t L = static_cast<index_t>(V::size);
  constexpr index_t NV = Out / L;
  const index_t ci_n = g.in_channels, k = g.kernel, s = g.stride, p = g.pad;
  V acc[NV];
  for (index_t v = 0; v < NV; ++v) acc[v] = accumulate ? V::load_unaligned(yout + v * L) : V::load_unaligned(b + v * L);
  for (index_t kd = 0; kd < k; ++kd) {
    const index_t id = od * s - p + kd;
    if (id < 0 || id >= g.in_d) continue;
    for (index_t kh = 0; kh < k; ++kh) {
      const index_t ih = oh * s - p + kh;
      if (ih < 0 || ih >= g.in_h) continue;
      for (index_t kw = 0; kw < k; ++kw) {
        const index_t iw = ow * s - p + kw;
        if (iw < 0 || iw >= g.in_w) continue;
        const float* xp = x + (((n * g.in_d + id) * g.in_h + ih) * g.in_w + iw) * ci_n;
        const float* wt = w + ((kd * k + kh) * k + kw) * ci_n * Out;
        for (index_t ci = 0; ci < ci_n; ++ci) {
          const V xb(xp[ci]);
          for (index_t v = 0; v < NV; ++v) acc[v] = xsimd::fma(xb, V::load_unaligned(wt + ci * Out + v * L), acc[v]);
        }
      }
    }
  }
  for (index_t v = 0; v < NV; ++v) epilogue(acc[v], v * L).store_unaligned(yout + v * L);
}

/// Interior voxels [lo, hi) of a row in blocks of R, the rest in halving block sizes.
template <class Arch, index_t Out, index_t R, class Epilogue = NoEpilogue>
inline void conv_interior_span(const ConvGeometry& g, const float* x, const float* w, const float* b, float* yrow,
                               index_t n, index_t od, index_t oh, index_t lo, index_t hi, bool accumulate,
                               const Epilogue& epilogue = {}) {
  index_t ow = lo;
  for (; ow + R <= hi; ow += R)
    conv_block_interior<Arch, Out, R>(g, x, w, b, yrow + ow * Out, n, od, oh, ow, accumulate, epilogue);
  if constexpr (R > 1)
    conv_interior_span<Arch, Out, R / 2>(g, x, w, b, yrow, n, od, oh, ow, hi, accumulate, epilogue);
}

/// y rows [row_begin, row_end) (row = (n * OD + od) * OH + oh); y = epilogue(b + conv), or
/// y = epilogue(y + conv).
template <class Arch, index_t Out, class Epilogue = NoEpilogue>
void conv_forward_rows(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y,
                       index_t row_begin, index_t row_end, bool accumulate, const Epilogue& epilogue = {}) {
  constexpr index_t L = static_cast<index_t>(xsimd::batch<float, Arch>::size);
  static_assert(Out % L == 0);
  constexpr index_t R = wide_block(Out / L);
  // Output voxels whose taps all fall inside the row: ow * s - p >= 0 and ow * s - p + k - 1 < in_w.
  const index_t lo = std::min(g.out_w, (g.pad + g.stride - 1) / g.stride);
  const index_t hi = std::max(lo, std::min(g.out_w, (g.in_w - g.kernel + g.pad) / g.stride + 1));
  for (index_t row = row_begin; row < row_end; ++row) {
    const index_t n = row / (g.out_d * g.out_h), od = (row / g.out_h) % g.out_d, oh = row % g.out_h;
    float* yrow = y + row * g.out_w * Out;
    for (index_t ow = 0; ow < lo; ++ow)
      conv_voxel_checked<Arch, Out>(g, x, w, b, yrow + ow * Out, n, od, oh, ow, accumulate, epilogue);
    conv_interior_span<Arch, Out, R>(g, x, w, b, yrow, n, od, oh, lo, hi, accumulate, epilogue);
    for (index_t ow = hi; ow < g.out_w; ++ow)
      conv_voxel_checked<Arch, Out>(g, x, w, b, yrow + ow * Out, n, od, oh, ow, accumulate, epilogue);
  }
}

/// As conv_forward_rows, but output voxels the mask marks inactive get the background output
/// `background_out[n][o]` without computing their windows (copied as is: the epilogue, if any,
/// must have been applied to it already).
template <class Arch, index_t Out, class Epilogue = NoEpilogue>
void conv_forward_rows_masked(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y,
                              index_t row_begin, index_t row_end, const mask_t* out_mask,
                              const std::vector<float>& background_out, const std::vector<char>& has_background,
                              const Epilogue& epilogue = {}) {
  constexpr index_t L = static_cast<index_t>(xsimd::batch<float, Arch>::size);
  constexpr index_t R = wide_block(Out / L);
  const index_t lo = std::min(g.out_w, (g.pad + g.stride - 1) / g.stride);
  const index_t hi = std::max(lo, std::min(g.out_w, (g.in_w - g.kernel + g.pad) / g.stride + 1));
  for (index_t row = row_begin; row < row_end; ++row) {
    const index_t n = row / (g.out_d * g.out_h), od = (row / g.out_h) % g.out_d, oh = row % g.out_h;
    if (!has_background[static_cast<std::size_t>(n)]) {
      conv_forward_rows<Arch, Out>(g, x, w, b, y, row, row + 1, false, epilogue);
      continue;
    }
    float* yrow = y + row * g.out_w * Out;
    const mask_t* mrow = out_mask + row * g.out_w;
    const float* bg = background_out.data() + n * Out;
    index_t ow = 0;
    while (ow < g.out_w) {
      index_t end = ow;
      const mask_t state = mrow[ow];
      while (end < g.out_w && mrow[end] == state) ++end;
      if (state == 0) {
        for (index_t v = ow; v < end; ++v) std::copy_n(bg, Out, yrow + v * Out);
      } else {
        const index_t a = std::max(ow, lo), z = std::min(end, hi);
        for (index_t v = ow; v < std::min(end, a); ++v)
          conv_voxel_checked<Arch, Out>(g, x, w, b, yrow + v * Out, n, od, oh, v, false, epilogue);
        if (a < z) conv_interior_span<Arch, Out, R>(g, x, w, b, yrow, n, od, oh, a, z, false, epilogue);
        for (index_t v = std::max(a, z); v < end; ++v)
          conv_voxel_checked<Arch, Out>(g, x, w, b, yrow + v * Out, n, od, oh, v, false, epilogue);
      }
      ow = end;
    }
  }
}

/// dw (+=) over samples [n_begin, n_end): dw[t][ci][o] += sum_p x[p*S - P + t][ci] * dy[p][o].
/// With a mask (padding 0 only): only active inputs contribute, as x - background, and the
/// background term background[ci] * sum_p dy[p][o] is added for every tap.
/// With dy_mask (the sparse backward pass), dy holds values only at the active outputs and
/// dy_inactive[n][o] is the sum over the others; every output an active input reaches is active.
template <class Arch, index_t Out, index_t CB>
void conv_weight_grad_samples(const ConvGeometry& g, const float* x, const float* dy, float* dw, float* db,
                              index_t n_begin, index_t n_end, const mask_t* in_mask = nullptr,
                              const mask_t* dy_mask = nullptr, const double* dy_inactive = nullptr) {
  using V = xsimd::batch<float, Arch>;
  constexpr index_t L = static_cast<index_t>(V::size);
  constexpr index_t NV = Out / L;
  const index_t ci_n = g.in_channels, k = g.kernel, s = g.stride, p = g.pad;
  const index_t in_voxels = g.in_d * g.in_h * g.in_w;
  std::vector<float> background(static_cast<std::size_t>(ci_n), 0.0f);
  std::vector<float> dy_sum(static_cast<std::size_t>(Out), 0.0f);
  for (index_t n = n_begin; n < n_end; ++n) {
    if (dy_mask != nullptr)
      for (index_t o = 0; o < Out; ++o) db[o] += static_cast<float>(dy_inactive[n * Out + o]);
    const mask_t* mask = nullptr;
    if (in_mask != nullptr) {
      const index_t q = first_inactive(in_mask + n * in_voxels, in_voxels);
      if (q >= 0) {
        mask = in_mask + n * in_voxels;
        std::copy_n(x + (n * in_voxels + q) * ci_n, ci_n, background.begin());
        std::fill(dy_sum.begin(), dy_sum.end(), 0.0f);
        const float* dyn = dy + n * g.out_size();
        const index_t out_voxels = g.out_d * g.out_h * g.out_w;
        for (index_t v = 0; v < out_voxels; ++v)
          if (dy_mask == nullptr || dy_mask[n * out_voxels + v] != 0)
            for (index_t o = 0; o < Out; ++o) dy_sum[static_cast<std::size_t>(o)] += dyn[v * Out + o];
        if (dy_mask != nullptr)
          for (index_t o = 0; o < Out; ++o) dy_sum[static_cast<std::size_t>(o)] += static_cast<float>(dy_inactive[n * Out + o]);
        for (index_t t = 0; t < k * k * k; ++t)
          for (index_t ci = 0; ci < ci_n; ++ci)
            for (index_t o = 0; o < Out; ++o)
              dw[(t * ci_n + ci) * Out + o] += background[static_cast<std::size_t>(ci)] * dy_sum[static_cast<std::size_t>(o)];
      }
    }
    for (index_t od = 0; od < g.out_d; ++od)
      for (index_t oh = 0; oh < g.out_h; ++oh) {
        const float* dyrow = dy + ((n * g.out_d + od) * g.out_h + oh) * g.out_w * Out;
        const mask_t* dy_row_mask = dy_mask != nullptr ? dy_mask + ((n * g.out_d + od) * g.out_h + oh) * g.out_w : nullptr;
        for (index_t ow = 0; ow < g.out_w; ++ow)
          for (index_t v = 0; v < NV && (dy_row_mask == nullptr || dy_row_mask[ow] != 0); ++v)
            (V::load_unaligned(db + v * L) + V::load_unaligned(dyrow + ow * Out + v * L)).store_unaligned(db + v * L);
        for (index_t kd = 0; kd < k; ++kd) {
          const index_t id = od * s - p + kd;
          if (id < 0 || id >= g.in_d) continue;
          for (index_t kh = 0; kh < k; ++kh) {
            const index_t ih = oh * s - p + kh;
            if (ih < 0 || ih >= g.in_h) continue;
            const float* xrow = x + ((n * g.in_d + id) * g.in_h + ih) * g.in_w * ci_n;
            const mask_t* mrow = mask != nullptr ? mask + (id * g.in_h + ih) * g.in_w : nullptr;
            for (index_t kw = 0; kw < k; ++kw) {
              // Output positions whose input iw = ow * s - p + kw lies inside the row.
              const index_t ow_lo = std::max<index_t>(0, (p - kw + s - 1) / s);
              const index_t ow_hi = std::min<index_t>(g.out_w, (g.in_w - 1 + p - kw) / s + 1);
              if (ow_lo >= ow_hi) continue;
              float* dwt = dw + ((kd * k + kh) * k + kw) * ci_n * Out;
              for (index_t ci0 = 0; ci0 < ci_n; ci0 += CB) {
                V acc[CB][NV];
                for (index_t c = 0; c < CB; ++c)
                  for (index_t v = 0; v < NV; ++v) acc[c][v] = V::load_unaligned(dwt + (ci0 + c) * Out + v * L);
                for (index_t ow = ow_lo; ow < ow_hi; ++ow) {
                  const index_t iw = ow * s - p + kw;
                  const float* xp = xrow + iw * ci_n + ci0;
                  if (mrow != nullptr && mrow[iw] == 0) continue;  // x - background is 0 there
                  if constexpr (CB == 1) {
                    if (mrow == nullptr && xp[0] == 0.0f) continue;  // sparse inputs: skipping a zero term is exact
                  }
                  V dyv[NV];
                  for (index_t v = 0; v < NV; ++v) dyv[v] = V::load_unaligned(dyrow + ow * Out + v * L);
                  for (index_t c = 0; c < CB; ++c) {
                    const V xb(mrow != nullptr ? xp[c] - background[static_cast<std::size_t>(ci0 + c)] : xp[c]);
                    for (index_t v = 0; v < NV; ++v) acc[c][v] = xsimd::fma(xb, dyv[v], acc[c][v]);
                  }
                }
                for (index_t c = 0; c < CB; ++c)
                  for (index_t v = 0; v < NV; ++v) acc[c][v].store_unaligned(dwt + (ci0 + c) * Out + v * L);
              }
            }
          }
        }
      }
  }
}

template <index_t NV>
constexpr index_t input_block(index_t in_channels) {
  for (index_t cb : {8, 4, 2, 1})
    if (in_channels % cb == 0 && cb * NV <= register_budget) return cb;
  return 1;
}

}  // namespace detail

namespace detail {
/// The kernel flipped and transposed, [tap][out][in]: backward-data as a forward convolution.
inline void flip_kernel(const float* w, index_t in, index_t out, index_t taps, float* flipped) {
  for (index_t t = 0; t < taps; ++t)
    for (index_t i = 0; i < in; ++i)
      for (index_t o = 0; o < out; ++o) flipped[((taps - 1 - t) * out + o) * in + i] = w[(t * in + i) * out + o];
}
inline std::vector<float> flipped_kernel(const float* w, index_t in, index_t out, index_t taps) {
  std::vector<float> flipped(static_cast<std::size_t>(taps * in * out));
  flip_kernel(w, in, out, taps, flipped.data());
  return flipped;
}

/// sum over taps of w[t][i][o], [i][o] in double: what a constant input contributes per tap.
inline std::vector<double> tap_sums(const float* w, index_t in, index_t out, index_t taps) {
  std::vector<double> sums(static_cast<std::size_t>(in * out), 0.0);
  for (index_t t = 0; t < taps; ++t)
    for (index_t i = 0; i < in * out; ++i) sums[static_cast<std::size_t>(i)] += w[t * in * out + i];
  return sums;
}
}  // namespace detail

namespace detail {
/// What a masked convolution writes at its inactive outputs: per sample, epilogue(b + sum over
/// taps and input channels of background * w), the background being the value of the sample's
/// inactive input voxels (has_background[n] = 0 for a sample without any), times
/// in_scale[n][i] when given (winograd::conv3d's in_scale).
template <class Epilogue>
void background_outputs(const ConvGeometry& g, const float* x, const float* w, const float* b, index_t batch,
                        const mask_t* in_mask, const Epilogue& epilogue, std::vector<float>& background_out,
                        std::vector<char>& has_background, const float* in_scale = nullptr) {
  const index_t ci_n = g.in_channels, out = g.out_channels, taps = g.kernel * g.kernel * g.kernel;
  const index_t in_voxels = g.in_d * g.in_h * g.in_w;
  const std::vector<double> tap_sum = tap_sums(w, ci_n, out, taps);
  background_out.assign(static_cast<std::size_t>(batch * out), 0.0f);
  has_background.assign(static_cast<std::size_t>(batch), 0);
  std::vector<float> bg(static_cast<std::size_t>(ci_n));  // one sample's background, reused
  for (index_t n = 0; n < batch; ++n) {
    const index_t q = first_inactive(in_mask + n * in_voxels, in_voxels);
    if (q < 0) continue;
    has_background[static_cast<std::size_t>(n)] = 1;
    const float* at = x + (n * in_voxels + q) * ci_n;
    std::copy(at, at + ci_n, bg.begin());
    if (in_scale != nullptr)  // as SE's scaling: fma(x, s, 0)
      for (index_t ci = 0; ci < ci_n; ++ci) {
        float& v = bg[static_cast<std::size_t>(ci)];
        v = std::fma(v, in_scale[n * ci_n + ci], 0.0f);
      }
    for (index_t o = 0; o < out; ++o) {
      double acc = b[o];
      for (index_t ci = 0; ci < ci_n; ++ci)
        acc += static_cast<double>(bg[static_cast<std::size_t>(ci)]) * tap_sum[static_cast<std::size_t>(ci * out + o)];
      background_out[static_cast<std::size_t>(n * out + o)] = epilogue(static_cast<float>(acc), o);
    }
  }
}

/// The inactive sums of the sparse backward pass's input gradient (conv3d_backward_data_masked),
/// from dx holding the input gradient at the active voxels and 0 elsewhere.
template <index_t In, index_t Out>
void inactive_input_gradient(const ConvGeometry& g, const float* dy, const float* w, const float* dx, index_t batch,
                             double* dx_inactive) {
  const std::vector<double> tap_sum = tap_sums(w, In, Out, g.kernel * g.kernel * g.kernel);
  const index_t in_voxels = g.in_d * g.in_h * g.in_w, out_voxels = g.out_d * g.out_h * g.out_w;
  parallel_for(batch, [&](index_t first, index_t last, int) {
    double dy_total[Out], dx_active[In];
    for (index_t n = first; n < last; ++n) {
      sample_sums<Out>(dy + n * out_voxels * Out, nullptr, out_voxels, dy_total);
      sample_sums<In>(dx + n * in_voxels * In, nullptr, in_voxels, dx_active);  // zeros elsewhere
      for (index_t i = 0; i < In; ++i) {
        double total = 0.0;
        for (index_t o = 0; o < Out; ++o) total += tap_sum[static_cast<std::size_t>(i * Out + o)] * dy_total[o];
        dx_inactive[n * In + i] = total - dx_active[i];
      }
    }
  });
}
}  // namespace detail

/// True when the fast kernels handle this many output channels (a multiple of the SIMD width).
template <class Arch = simd_arch>
constexpr bool conv_fast_channels(index_t out_channels) {
  constexpr auto lanes = static_cast<index_t>(xsimd::batch<float, Arch>::size);
  return out_channels % lanes == 0 && out_channels / lanes <= detail::register_budget;
}

namespace detail {
/// The reference path's epilogue: a second pass over y (the fast kernels apply it as they store).
template <index_t Out, class Epilogue>
void apply_epilogue(float* y, index_t voxels, const Epilogue& epilogue) {
  if constexpr (!std::is_same_v<Epilogue, NoEpilogue>)
    for (index_t v = 0; v < voxels; ++v)
      for (index_t o = 0; o < Out; ++o) y[v * Out + o] = epilogue(y[v * Out + o], o);
}
}  // namespace detail

/// y = epilogue(conv(x, w) + b), as conv3d_forward_ref (then the epilogue). Out is the layer's
/// output channel count.
template <index_t Out, class Arch = arch_for<Out>, class Epilogue = NoEpilogue>
void conv3d_forward(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y, index_t batch,
                    const Epilogue& epilogue = {}) {
  if constexpr (!conv_fast_channels<Arch>(Out)) {
    conv3d_forward_ref(g, x, w, b, y, batch);
    detail::apply_epilogue<Out>(y, batch * g.out_d * g.out_h * g.out_w, epilogue);
  } else {
    parallel_for(batch * g.out_d * g.out_h, [&](index_t begin, index_t end, int) {
      detail::conv_forward_rows<Arch, Out>(g, x, w, b, y, begin, end, false, epilogue);
    });
  }
}


/// y = conv(x, w) + b using activity masks (activity.hpp): in_mask / out_mask hold one byte per
/// input / output voxel and sample. Inactive outputs get b + sum over taps and input channels of
/// background * w, the background being the value of the sample's inactive input voxels; the
/// epilogue applies to them too.
template <index_t Out, class Arch = arch_for<Out>, class Epilogue = NoEpilogue>
void conv3d_forward_masked(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y,
                           index_t batch, const mask_t* in_mask, const mask_t* out_mask,
                           const Epilogue& epilogue = {}) {
  if constexpr (!conv_fast_channels<Arch>(Out)) {
    conv3d_forward_ref(g, x, w, b, y, batch);
    detail::apply_epilogue<Out>(y, batch * g.out_d * g.out_h * g.out_w, epilogue);
  } else {
    std::vector<float> background_out;
    std::vector<char> has_background;
    detail::background_outputs(g, x, w, b, batch, in_mask, epilogue, background_out, has_background);
    parallel_for(batch * g.out_d * g.out_h, [&](index_t begin, index_t end, int) {
      detail::conv_forward_rows_masked<Arch, Out>(g, x, w, b, y, begin, end, out_mask, background_out, has_background,
                                                  epilogue);
    });
  }
}

/// dx += conv^T(dy, w), as conv3d_backward_data_ref; with overwrite, dx = conv^T(dy, w) (dx may
/// hold garbage). In is the layer's input channel count.
template <index_t In, index_t Out, class Arch = arch_for<In>>
void conv3d_backward_data(const ConvGeometry& g, const float* dy, const float* w, float* dx, index_t batch,
                          bool overwrite = false) {
  const auto reference = [&] {
    if (overwrite) std::fill(dx, dx + batch * g.in_d * g.in_h * g.in_w * In, 0.0f);
    conv3d_backward_data_ref(g, dy, w, dx, batch);
  };
  if constexpr (!conv_fast_channels<Arch>(In)) {
    reference();
  } else {
    if (g.stride != 1 || g.pad > g.kernel - 1) {
      reference();
      return;
    }
    // dx = correlation of dy (padded by K - 1 - P) with the flipped, transposed kernel.
    const index_t k = g.kernel, taps = k * k * k;
    const std::vector<float> flipped = detail::flipped_kernel(w, In, Out, taps);
    const std::vector<float> zero_bias(static_cast<std::size_t>(In), 0.0f);
    const ConvGeometry back{Out, In, g.out_d, g.out_h, g.out_w, g.in_d, g.in_h, g.in_w, k, 1, k - 1 - g.pad};
    parallel_for(batch * back.out_d * back.out_h, [&](index_t begin, index_t end, int) {
      detail::conv_forward_rows<Arch, In>(back, dy, flipped.data(), zero_bias.data(), dx, begin, end, !overwrite);
    });
  }
}

/// The sparse backward pass's input gradient (stride 1, padding 0): dx = conv^T(dy, w) at the
/// input voxels in_mask marks active (0 written elsewhere), and dx_inactive[n][i] = the sum of
/// the true dx over the inactive ones. Every dy[p] reaches all K^3 inputs of its window, so
/// sum over all inputs of dx[.][i] = sum_o (sum_p dy[p][o]) (sum_t w[t][i][o]); the inactive
/// part is that minus the active sum.
template <index_t In, index_t Out, class Arch = arch_for<In>>
void conv3d_backward_data_masked(const ConvGeometry& g, const float* dy, const float* w, float* dx, index_t batch,
                                 const mask_t* in_mask, double* dx_inactive) {
  static_assert(conv_fast_channels<Arch>(In) && vector_channels<Out>,
                "the sparse backward pass needs SIMD-friendly channel counts (Sequential checks)");
  DVS_ASSERT(g.stride == 1 && g.pad == 0);
  const index_t k = g.kernel, taps = k * k * k;
  const std::vector<float> flipped = detail::flipped_kernel(w, In, Out, taps);
  const std::vector<float> zeros(static_cast<std::size_t>(batch * In), 0.0f);
  const std::vector<char> all_masked(static_cast<std::size_t>(batch), 1);
  const ConvGeometry back{Out, In, g.out_d, g.out_h, g.out_w, g.in_d, g.in_h, g.in_w, k, 1, k - 1};
  parallel_for(batch * back.out_d * back.out_h, [&](index_t begin, index_t end, int) {
    detail::conv_forward_rows_masked<Arch, In>(back, dy, flipped.data(), zeros.data(), dx, begin, end, in_mask, zeros,
                                               all_masked);
  });
  detail::inactive_input_gradient<In, Out>(g, dy, w, dx, batch, dx_inactive);
}

/// dw, db = weight and bias gradients (overwritten), as conv3d_backward_weights_ref.
/// With in_mask (padding 0 only; ignored otherwise) only the active inputs are visited.
/// With dy_mask and dy_inactive (the sparse backward pass; needs in_mask and padding 0), dy holds
/// values only at the active outputs and dy_inactive[n][o] sums it over the others.
template <index_t In, index_t Out, class Arch = arch_for<Out>>
void conv3d_backward_weights(const ConvGeometry& g, const float* x, const float* dy, float* dw, float* db,
                             index_t batch, const mask_t* in_mask = nullptr, const mask_t* dy_mask = nullptr,
                             const double* dy_inactive = nullptr) {
  DVS_ASSERT(dy_mask == nullptr || (in_mask != nullptr && g.pad == 0 && conv_fast_channels<Arch>(Out)));
  if constexpr (!conv_fast_channels<Arch>(Out)) {
    conv3d_backward_weights_ref(g, x, dy, dw, db, batch);
  } else {
    constexpr index_t NV = Out / static_cast<index_t>(xsimd::batch<float, Arch>::size);
    constexpr index_t CB = detail::input_block<NV>(In);
    const index_t count = g.kernel * g.kernel * g.kernel * In * Out;
    const int threads = static_cast<int>(std::min<index_t>(ThreadPool::global().size(), batch));
    // Kept from call to call (resize zeroes them): a fresh 0.1-0.5 MB per thread and call costs
    // page faults.
    // (The pool threads reach them through this reference: a thread_local named in the lambda
    // would be each thread's own.)
    thread_local std::vector<AlignedBuffer<float>> kept_partial;
    std::vector<AlignedBuffer<float>>& partial = kept_partial;
    partial.resize(static_cast<std::size_t>(threads));
    for (auto& buffer : partial) buffer.resize(count + Out);
    parallel_for(batch, [&](index_t begin, index_t end, int thread) {
      float* mine = partial[static_cast<std::size_t>(thread)].data();
      detail::conv_weight_grad_samples<Arch, Out, CB>(g, x, dy, mine, mine + count, begin, end,
                                                      g.pad == 0 ? in_mask : nullptr, dy_mask, dy_inactive);
    });
    std::copy(partial[0].begin(), partial[0].begin() + count, dw);
    std::copy(partial[0].begin() + count, partial[0].end(), db);
    for (std::size_t t = 1; t < partial.size(); ++t) {
      for (index_t i = 0; i < count; ++i) dw[i] += partial[t][i];
      for (index_t o = 0; o < Out; ++o) db[o] += partial[t][count + o];
    }
  }
}

}  // namespace dvs::kernels

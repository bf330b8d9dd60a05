#pragma once
/// \file
/// Activity masks: the exact sparsity of occupancy-grid networks.
///
/// An occupancy grid is mostly empty, and after each layer the empty region still holds one value
/// per (sample, channel): bias -> BatchNorm -> PReLU -> SE of a constant is a constant. A mask byte
/// per voxel says whether the voxel is *active* (may differ from that background value); inactive
/// voxels all hold the background value of their (sample, channel). Masks propagate:
///   input      active where any channel is non-zero (background 0)
///   conv       active where the window touches an active input (or the zero padding)
///   max pool   active where the window holds an active voxel
///   per-voxel layers (BatchNorm, PReLU, ReLU, LeakyReLU, SoftMax, SE) keep the mask
/// Any other layer makes its output dense (no mask). Convolutions use the masks to compute only
/// active outputs and to write the background value everywhere else, and to form weight
/// gradients from the active inputs plus a background term: the same numbers as the dense path,
/// to float rounding, with less work where grids are empty.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "dvs/core/assert.hpp"
#include "dvs/core/index.hpp"

namespace dvs::kernels {

using mask_t = std::uint8_t;

/// mask[v] = 1 where any of the C channels of voxel v is non-zero; returns the active count.
inline index_t input_activity(const float* x, index_t voxels, index_t channels, mask_t* mask) {
  index_t active = 0;
  for (index_t v = 0; v < voxels; ++v) {
    bool any = false;
    for (index_t c = 0; c < channels; ++c) any |= x[v * channels + c] != 0.0f;
    mask[v] = any ? 1 : 0;
    active += any;
  }
  return active;
}

/// Output mask of a convolution (kernel k, stride s, padding p) for one sample: an output voxel is
/// active when its window holds an active input or reaches into the padding (zero padding differs
/// from a non-zero background). The plain definition, voxel by voxel: the reference of
/// conv_activity.
inline void conv_activity_ref(const mask_t* in, index_t id, index_t ih, index_t iw, index_t k, index_t s, index_t p,
                              mask_t* out, index_t od, index_t oh, index_t ow) {
  for (index_t d = 0; d < od; ++d)
    for (index_t h = 0; h < oh; ++h)
      for (index_t w = 0; w < ow; ++w) {
        const index_t d0 = d * s - p, h0 = h * s - p, w0 = w * s - p;
        mask_t any = (d0 < 0 || d0 + k > id || h0 < 0 || h0 + k > ih || w0 < 0 || w0 + k > iw) ? 1 : 0;
        for (index_t a = std::max<index_t>(0, d0); a < std::min(id, d0 + k); ++a)
          for (index_t b = std::max<index_t>(0, h0); b < std::min(ih, h0 + k); ++b)
            for (index_t e = std::max<index_t>(0, w0); e < std::min(iw, w0 + k); ++e) any |= in[(a * ih + b) * iw + e];
        out[(d * oh + h) * ow + w] = any;
      }
}

namespace detail {
/// One axis of conv_activity: dst[a][o][b] = OR over the window of src[a][.][b], or 1 where the
/// window reaches the padding. Loops are ordered so the compiler vectorises them: over the
/// contiguous inner rows, or (inner == 1) over the outputs of a line, tap by tap.
inline void activity_pass(const mask_t* src, mask_t* dst, index_t outer, index_t in_len, index_t out_len,
                          index_t inner, index_t k, index_t s, index_t p) {
  // Outputs [lo, hi) have their whole window inside the input; the others reach the padding.
  const index_t lo = std::min(out_len, (p + s - 1) / s);
  const index_t hi = std::max(lo, std::min(out_len, in_len + p - k >= 0 ? (in_len + p - k) / s + 1 : 0));
  for (index_t a = 0; a < outer; ++a) {
    const mask_t* line = src + a * in_len * inner;
    mask_t* to = dst + a * out_len * inner;
    for (index_t i = 0; i < lo * inner; ++i) to[i] = 1;
    for (index_t i = hi * inner; i < out_len * inner; ++i) to[i] = 1;
    if (inner == 1) {
      for (index_t o = lo; o < hi; ++o) to[o] = 0;
      for (index_t t = 0; t < k; ++t)
        for (index_t o = lo; o < hi; ++o) to[o] |= line[o * s - p + t];
    } else {
      for (index_t o = lo; o < hi; ++o) {
        mask_t* row = to + o * inner;
        const mask_t* first = line + (o * s - p) * inner;
        std::copy(first, first + inner, row);
        for (index_t t = 1; t < k; ++t)
          for (index_t b = 0; b < inner; ++b) row[b] |= first[t * inner + b];
      }
    }
  }
}
}  // namespace detail

/// As conv_activity_ref, separably: three passes of a 1D window OR (along w, then h, then d).
inline void conv_activity(const mask_t* in, index_t id, index_t ih, index_t iw, index_t k, index_t s, index_t p,
                          mask_t* out, index_t od, index_t oh, index_t ow) {
  thread_local std::vector<mask_t> w_done, h_done;  // one sample's intermediate masks, kept between calls
  w_done.resize(static_cast<std::size_t>(id * ih * ow));
  h_done.resize(static_cast<std::size_t>(id * oh * ow));
  detail::activity_pass(in, w_done.data(), id * ih, iw, ow, 1, k, s, p);
  detail::activity_pass(w_done.data(), h_done.data(), id, ih, oh, ow, k, s, p);
  detail::activity_pass(h_done.data(), out, 1, id, od, oh * ow, k, s, p);
}

/// Output mask of a K^3 max pool with stride K for one sample.
inline void pool_activity(const mask_t* in, index_t id, index_t ih, index_t iw, index_t k, mask_t* out, index_t od,
                          index_t oh, index_t ow) {
  DVS_ASSERT(od * k <= id && oh * k <= ih && ow * k <= iw);
  (void)id;
  for (index_t d = 0; d < od; ++d)
    for (index_t h = 0; h < oh; ++h)
      for (index_t w = 0; w < ow; ++w) {
        mask_t any = 0;
        for (index_t a = 0; a < k; ++a)
          for (index_t b = 0; b < k; ++b)
            for (index_t e = 0; e < k; ++e) any |= in[((d * k + a) * ih + h * k + b) * iw + w * k + e];
        out[(d * oh + h) * ow + w] = any;
      }
}

/// Index of an inactive voxel of one sample's mask, or -1 when every voxel is active.
inline index_t first_inactive(const mask_t* mask, index_t voxels) {
  const mask_t* at = std::find(mask, mask + voxels, mask_t{0});
  return at == mask + voxels ? -1 : at - mask;
}

}  // namespace dvs::kernels

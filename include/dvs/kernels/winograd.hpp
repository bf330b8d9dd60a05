#pragma once
/// \file
/// Winograd F(2x2x2, 3x3x3) for 3x3x3 stride-1 convolutions (any padding), NDHWC activations and
/// [kd][kh][kw][in][out] weights as in conv3d_ref.hpp.
///
/// Why: a 2x2x2 block of outputs costs 8 x 27 = 216 multiply-adds per (input, output) channel
/// pair directly, and 64 in the Winograd domain (3.4x fewer). The transforms are additions
/// over the channels (vectorised), so the work left is 64 independent products
/// [tiles x In] x [In x Out], one per point of the 4x4x4 transformed tile.
///
/// Transforms (Lavin & Gray 2015, applied along d, h and w): kernel U = G g G^T, input
/// V = B^T d B, output Y = A^T (U . V) A, with
///   G = [1 0 0; 1/2 1/2 1/2; 1/2 -1/2 1/2; 0 0 1],
///   B^T = [1 0 -1 0; 0 1 1 0; 0 -1 1 0; 0 1 0 -1],
///   A^T = [1 1 1 0; 0 1 -1 -1].
/// The kernel transform runs in double; the rest is float, within ~1e-6 relative of the direct
/// sums on the paper's layers (tests/layers/test_kernels.cpp checks 1e-4 against the reference).
///
/// Threads: static contiguous chunks of tile blocks; no reductions, so results do not depend on
/// the thread count.
#include <algorithm>
#include <vector>

#include <xsimd/xsimd.hpp>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/assert.hpp"
#include "dvs/core/thread_pool.hpp"
#include "dvs/kernels/activity.hpp"
#include "dvs/kernels/conv3d.hpp"
#include "dvs/kernels/conv3d_ref.hpp"
#include "dvs/kernels/simd_arch.hpp"

namespace dvs::kernels {

namespace winograd {

inline constexpr index_t points = 64;  ///< 4 x 4 x 4 points of a transformed tile
inline constexpr index_t tile = 2;     ///< outputs per tile side

/// True when the Winograd kernels take this geometry (3x3x3, stride 1).
inline bool applies(const ConvGeometry& g) { return g.kernel == 3 && g.stride == 1; }

/// U[point][i][o] = (G (x) G (x) G) w[.][.][.][i][o]: the transformed kernel, 64 * In * Out
/// floats, vectorised over the output channels (G's entries are 0, 1/2 and 1: the float sums of
/// at most 27 terms round like the direct convolution's).
template <index_t In, index_t Out>
void transform_kernel(const float* w, float* u) {
  using B = xsimd::batch<float, arch_for<Out>>;
  constexpr index_t L = static_cast<index_t>(B::size);
  static_assert(Out % L == 0);
  constexpr index_t pair_count = In * Out;
  const B half(0.5f);
  // G applied to (g0, g1, g2): (g0, (g0 + g1 + g2) / 2, (g0 - g1 + g2) / 2, g2).
  const auto g_1d = [&](const B& g0, const B& g1, const B& g2, B* out) {
    const B outer = g0 + g2;
    out[0] = g0;
    out[1] = (outer + g1) * half;
    out[2] = (outer - g1) * half;
    out[3] = g2;
  };
  parallel_for(In, [&](index_t first, index_t last, int) {
    for (index_t i = first; i < last; ++i)
      for (index_t o = 0; o < Out; o += L) {
        B g[3][3][3];
        for (index_t t = 0; t < 27; ++t) g[t / 9][(t / 3) % 3][t % 3] = B::load_unaligned(w + t * pair_count + i * Out + o);
        B along_w[3][3][4], along_h[3][4][4], along_d[4];
        for (index_t kd = 0; kd < 3; ++kd)
          for (index_t kh = 0; kh < 3; ++kh) g_1d(g[kd][kh][0], g[kd][kh][1], g[kd][kh][2], along_w[kd][kh]);
        for (index_t kd = 0; kd < 3; ++kd)
          for (index_t c = 0; c < 4; ++c) {
            B column[4];
            g_1d(along_w[kd][0][c], along_w[kd][1][c], along_w[kd][2][c], column);
            for (index_t b = 0; b < 4; ++b) along_h[kd][b][c] = column[b];
          }
        for (index_t b = 0; b < 4; ++b)
          for (index_t c = 0; c < 4; ++c) {
            g_1d(along_h[0][b][c], along_h[1][b][c], along_h[2][b][c], along_d);
            for (index_t a = 0; a < 4; ++a) along_d[a].store_unaligned(u + ((a * 4 + b) * 4 + c) * pair_count + i * Out + o);
          }
      }
  });
}

/// As transform_kernel, into a buffer of the calling thread that lives until its next call
/// (no page faults for a fresh 0.25-1 MB allocation on every convolution).
template <index_t In, index_t Out>
const float* transformed_kernel(const float* w) {
  thread_local AlignedBuffer<float> u;
  if (u.size() < points * In * Out) u.resize(points * In * Out);
  transform_kernel<In, Out>(w, u.data());
  return u.data();
}

/// The transformed kernel of the input gradient: w flipped and transposed ([tap][out][in]),
/// then transformed as a convolution from Out to In channels.
template <index_t In, index_t Out>
const float* transformed_flipped_kernel(const float* w) {
  thread_local AlignedBuffer<float> flipped;
  if (flipped.size() < 27 * In * Out) flipped.resize(27 * In * Out);
  kernels::detail::flip_kernel(w, In, Out, 27, flipped.data());
  return transformed_kernel<Out, In>(flipped.data());
}

namespace detail {

/// Tiles per block: the unit of the product stage (its V and M slices stay in L1/L2).
inline constexpr index_t block_tiles = 24;

template <class V>
inline void input_1d(V& x0, V& x1, V& x2, V& x3) {
  const V t0 = x0 - x2, t1 = x1 + x2, t2 = x2 - x1, t3 = x1 - x3;
  x0 = t0;
  x1 = t1;
  x2 = t2;
  x3 = t3;
}

/// V[point][slot][i] for the tile whose first input voxel is (d0, h0, w0) (may lie outside the
/// input: padding reads as 0). v points at slot 0 of point 0; point stride = block_tiles * In.
/// With `scale` (In values), each input channel is first multiplied by its factor, as SE's
/// sample_scale does (fma(x, s, 0): the same float), so an SE before the convolution need not
/// write its output.
template <class Arch, index_t In>
inline void transform_input_tile(const ConvGeometry& g, const float* x, index_t n, index_t d0, index_t h0,
                                 index_t w0, float* v, const mask_t* mask = nullptr, const float* background = nullptr,
                                 const float* scale = nullptr) {
  using B = xsimd::batch<float, Arch>;
  constexpr index_t L = static_cast<index_t>(B::size);
  constexpr index_t point_stride = block_tiles * In;
  const bool inside = d0 >= 0 && h0 >= 0 && w0 >= 0 && d0 + 4 <= g.in_d && h0 + 4 <= g.in_h && w0 + 4 <= g.in_w;
  for (index_t c0 = 0; c0 < In; c0 += L) {
    B d[4][4][4];
    const B factor = scale != nullptr ? B::load_unaligned(scale + c0) : B(1.0f);
    for (index_t a = 0; a < 4; ++a)
      for (index_t b = 0; b < 4; ++b)
        for (index_t c = 0; c < 4; ++c) {
          const index_t id = d0 + a, ih = h0 + b, iw = w0 + c;
          if (inside || (id >= 0 && id < g.in_d && ih >= 0 && ih < g.in_h && iw >= 0 && iw < g.in_w)) {
            const index_t voxel = ((n * g.in_d + id) * g.in_h + ih) * g.in_w + iw;
            if (scale != nullptr)
              d[a][b][c] = xsimd::fma(B::load_unaligned(x + voxel * In + c0), factor, B(0.0f));
            else if (mask == nullptr)
              d[a][b][c] = B::load_unaligned(x + voxel * In + c0);
            else  // the weight gradient's x - background: 0 at the inactive voxels
              d[a][b][c] = mask[voxel] != 0 ? B::load_unaligned(x + voxel * In + c0) - B::load_unaligned(background + c0)
                                            : B(0.0f);
          } else {
            d[a][b][c] = B(0.0f);
          }
        }
    for (index_t a = 0; a < 4; ++a)
      for (index_t b = 0; b < 4; ++b) input_1d(d[a][b][0], d[a][b][1], d[a][b][2], d[a][b][3]);
    for (index_t a = 0; a < 4; ++a)
      for (index_t c = 0; c < 4; ++c) input_1d(d[a][0][c], d[a][1][c], d[a][2][c], d[a][3][c]);
    for (index_t b = 0; b < 4; ++b)
      for (index_t c = 0; c < 4; ++c) input_1d(d[0][b][c], d[1][b][c], d[2][b][c], d[3][b][c]);
    for (index_t a = 0; a < 4; ++a)
      for (index_t b = 0; b < 4; ++b)
        for (index_t c = 0; c < 4; ++c) d[a][b][c].store_unaligned(v + ((a * 4 + b) * 4 + c) * point_stride + c0);
  }
}

/// M[slot][o] = sum_i V[slot][i] U[i][o] for `rows` slots from `first`, R slots at a time in
/// registers (one broadcast V value feeding Out / lanes FMAs, as the direct kernel).
template <class Arch, index_t In, index_t Out, index_t R>
inline void product_rows(const float* v, const float* u, float* m, index_t first, index_t rows) {
  using B = xsimd::batch<float, Arch>;
  constexpr index_t L = static_cast<index_t>(B::size);
  constexpr index_t NV = Out / L;
  index_t s = first;
  for (; s + R <= first + rows; s += R) {
    B acc[R][NV];
    for (index_t j = 0; j < R; ++j)
      for (index_t k = 0; k < NV; ++k) acc[j][k] = B(0.0f);
    for (index_t i = 0; i < In; ++i) {
      B uv[NV];
      for (index_t k = 0; k < NV; ++k) uv[k] = B::load_unaligned(u + i * Out + k * L);
      for (index_t j = 0; j < R; ++j) {
        const B xb(v[(s + j) * In + i]);
        for (index_t k = 0; k < NV; ++k) acc[j][k] = xsimd::fma(xb, uv[k], acc[j][k]);
      }
    }
    for (index_t j = 0; j < R; ++j)
      for (index_t k = 0; k < NV; ++k) acc[j][k].store_unaligned(m + (s + j) * Out + k * L);
  }
  if constexpr (R > 1) {
    if (s < first + rows) product_rows<Arch, In, Out, R / 2>(v, u, m, s, first + rows - s);
  }
}

template <class V>
inline void output_1d(const V& m0, const V& m1, const V& m2, const V& m3, V& y0, V& y1) {
  y0 = m0 + m1 + m2;
  y1 = m1 - m2 - m3;
}

/// Writes the tile's outputs at (d0, h0, w0) .. +1 that lie inside y: epilogue(bias + A^T M A)
/// (or epilogue(y + A^T M A) with accumulate). With a mask, inactive outputs get `background`
/// instead (as is: it has been through the epilogue).
template <class Arch, index_t Out, class Epilogue>
inline void transform_output_tile(const ConvGeometry& g, const float* m, const float* bias, float* y, index_t n,
                                  index_t d0, index_t h0, index_t w0, bool accumulate, const mask_t* out_mask,
                                  const float* background, const Epilogue& epilogue) {
  using B = xsimd::batch<float, Arch>;
  constexpr index_t L = static_cast<index_t>(B::size);
  constexpr index_t point_stride = block_tiles * Out;
  for (index_t c0 = 0; c0 < Out; c0 += L) {
    B t[4][4][4];
    for (index_t p = 0; p < points; ++p) t[p / 16][(p / 4) % 4][p % 4] = B::load_unaligned(m + p * point_stride + c0);
    B w2[4][4][2], h2[4][2][2], d2[2][2][2];
    for (index_t a = 0; a < 4; ++a)
      for (index_t b = 0; b < 4; ++b) output_1d(t[a][b][0], t[a][b][1], t[a][b][2], t[a][b][3], w2[a][b][0], w2[a][b][1]);
    for (index_t a = 0; a < 4; ++a)
      for (index_t c = 0; c < 2; ++c) output_1d(w2[a][0][c], w2[a][1][c], w2[a][2][c], w2[a][3][c], h2[a][0][c], h2[a][1][c]);
    for (index_t b = 0; b < 2; ++b)
      for (index_t c = 0; c < 2; ++c) output_1d(h2[0][b][c], h2[1][b][c], h2[2][b][c], h2[3][b][c], d2[0][b][c], d2[1][b][c]);
    const B bias_v = accumulate ? B(0.0f) : B::load_unaligned(bias + c0);
    for (index_t a = 0; a < 2; ++a)
      for (index_t b = 0; b < 2; ++b)
        for (index_t c = 0; c < 2; ++c) {
          const index_t od = d0 + a, oh = h0 + b, ow = w0 + c;
          if (od >= g.out_d || oh >= g.out_h || ow >= g.out_w) continue;
          const index_t voxel = ((n * g.out_d + od) * g.out_h + oh) * g.out_w + ow;
          float* out = y + voxel * Out + c0;
          if (out_mask != nullptr && out_mask[voxel] == 0) {
            B::load_unaligned(background + c0).store_unaligned(out);
          } else if (accumulate) {
            epilogue(B::load_unaligned(out) + d2[a][b][c], c0).store_unaligned(out);
          } else {
            epilogue(d2[a][b][c] + bias_v, c0).store_unaligned(out);
          }
        }
  }
}

/// W[point][slot][o] = (A (x) A (x) A) dy over the tile's 2x2x2 outputs at (d0, h0, w0)
/// (outputs beyond the map read 0), A = [1 0; 1 1; 1 -1; 0 -1]: the weight gradient's factor.
template <class Arch, index_t Out>
inline void transform_gradient_tile(const ConvGeometry& g, const float* dy, index_t n, index_t d0, index_t h0,
                                    index_t w0, float* w) {
  using B = xsimd::batch<float, Arch>;
  constexpr index_t L = static_cast<index_t>(B::size);
  constexpr index_t point_stride = block_tiles * Out;
  const auto expand = [](const B& a, const B& b, B* out, index_t stride) {
    out[0] = a;
    out[stride] = a + b;
    out[2 * stride] = a - b;
    out[3 * stride] = -b;
  };
  for (index_t c0 = 0; c0 < Out; c0 += L) {
    B t[2][2][2];
    for (index_t a = 0; a < 2; ++a)
      for (index_t b = 0; b < 2; ++b)
        for (index_t c = 0; c < 2; ++c) {
          const index_t od = d0 + a, oh = h0 + b, ow = w0 + c;
          t[a][b][c] = od < g.out_d && oh < g.out_h && ow < g.out_w
                           ? B::load_unaligned(dy + (((n * g.out_d + od) * g.out_h + oh) * g.out_w + ow) * Out + c0)
                           : B(0.0f);
        }
    B along_w[2][2][4], along_h[2][4][4], along_d[4][4][4];
    for (index_t a = 0; a < 2; ++a)
      for (index_t b = 0; b < 2; ++b) expand(t[a][b][0], t[a][b][1], &along_w[a][b][0], 1);
    for (index_t a = 0; a < 2; ++a)
      for (index_t c = 0; c < 4; ++c) expand(along_w[a][0][c], along_w[a][1][c], &along_h[a][0][c], 4);
    for (index_t b = 0; b < 4; ++b)
      for (index_t c = 0; c < 4; ++c) expand(along_h[0][b][c], along_h[1][b][c], &along_d[0][b][c], 16);
    for (index_t p = 0; p < points; ++p) along_d[p / 16][(p / 4) % 4][p % 4].store_unaligned(w + p * point_stride + c0);
  }
}

/// m[i][o] += sum over `count` slots of v[slot][i] * w[slot][o]: IB input channels x the
/// output-channel vectors in registers.
template <class Arch, index_t In, index_t Out, index_t IB>
inline void accumulate_outer_products(const float* v, const float* w, float* m, index_t count) {
  using B = xsimd::batch<float, Arch>;
  constexpr index_t L = static_cast<index_t>(B::size);
  constexpr index_t NV = Out / L;
  for (index_t i0 = 0; i0 < In; i0 += IB) {
    B acc[IB][NV];
    for (index_t j = 0; j < IB; ++j)
      for (index_t k = 0; k < NV; ++k) acc[j][k] = B::load_unaligned(m + (i0 + j) * Out + k * L);
    for (index_t s = 0; s < count; ++s) {
      B wv[NV];
      for (index_t k = 0; k < NV; ++k) wv[k] = B::load_unaligned(w + s * Out + k * L);
      for (index_t j = 0; j < IB; ++j) {
        const B xb(v[s * In + i0 + j]);
        for (index_t k = 0; k < NV; ++k) acc[j][k] = xsimd::fma(xb, wv[k], acc[j][k]);
      }
    }
    for (index_t j = 0; j < IB; ++j)
      for (index_t k = 0; k < NV; ++k) acc[j][k].store_unaligned(m + (i0 + j) * Out + k * L);
  }
}

/// Any voxel of the side^3 box at (d0, h0, w0) of sample n active in a d x h x w mask (the box
/// clipped to the map): a tile's outputs (side 2) or an input window (side 4).
inline bool box_active(const mask_t* mask, index_t n, index_t d, index_t h, index_t w, index_t d0, index_t h0,
                       index_t w0, index_t side) {
  for (index_t z = d0; z < std::min(d0 + side, d); ++z)
    for (index_t y = h0; y < std::min(h0 + side, h); ++y)
      for (index_t x = w0; x < std::min(w0 + side, w); ++x)
        if (mask[((n * d + z) * h + y) * w + x] != 0) return true;
  return false;
}

}  // namespace detail

/// True when the Winograd kernels are built for these channel counts (SIMD widths dividing them).
template <index_t In, index_t Out>
inline constexpr bool fast_channels = vector_channels<In> && vector_channels<Out> &&
                                      Out / kernels::detail::lanes_of<arch_for<Out>> <= 8;

/// y = epilogue(conv(x, w) + b) (or y = epilogue(y + conv(x, w)) with accumulate) for a 3x3x3
/// stride-1 geometry, from the transformed kernel u (transform_kernel). With out_mask (one byte
/// per output voxel and sample), tiles without an active output are not computed, and inactive
/// outputs get background_out[n][o] for the samples where has_background[n] is set (others are
/// computed whole), as conv3d_forward_masked. With in_scale ([batch][In]), x is read as
/// x[n][voxel][i] * in_scale[n][i] (transform_input_tile). With idle_origins_only, a tile without
/// an active output gets the background at its first voxel alone (the others are left as they
/// were): enough for a consumer that reads, of a 2x2x2 window at even coordinates whose outputs
/// are all inactive, the first voxel only (MaxPool<2> under its mask) and the background at the
/// first inactive voxel (SE's sums), which is the first voxel of its tile when that tile is idle.
template <index_t In, index_t Out, class Epilogue = NoEpilogue>
void conv3d(const ConvGeometry& g, const float* x, const float* u, const float* b, float* y, index_t batch,
            bool accumulate = false, const mask_t* out_mask = nullptr, const float* background_out = nullptr,
            const char* has_background = nullptr, const Epilogue& epilogue = {}, const float* in_scale = nullptr,
            bool idle_origins_only = false) {
  static_assert(fast_channels<In, Out>, "winograd::conv3d needs SIMD-friendly channel counts (check fast_channels)");
  DVS_ASSERT(applies(g) && g.in_channels == In && g.out_channels == Out);
  DVS_ASSERT(out_mask == nullptr || !accumulate);
  using namespace detail;
  using ArchIn = arch_for<In>;
  using ArchOut = arch_for<Out>;
  constexpr index_t NV = Out / kernels::detail::lanes_of<ArchOut>;
  constexpr index_t R = std::clamp<index_t>(kernels::detail::register_budget / NV, kernels::detail::min_block, 8);
  const index_t td = (g.out_d + 1) / 2, th = (g.out_h + 1) / 2, tw = (g.out_w + 1) / 2;
  const index_t tiles_per_sample = td * th * tw;
  const auto background_of = [&](index_t n) -> const mask_t* {
    return out_mask != nullptr && has_background[n] != 0 ? out_mask : nullptr;
  };
  // Tile t of a sample: its first output voxel (2x2x2 outputs a tile).
  const auto tile_origin = [&](index_t t, index_t& d0, index_t& h0, index_t& w0) {
    d0 = t / (th * tw) * 2;
    h0 = (t / tw) % th * 2;
    w0 = t % tw * 2;
  };

  // The tiles to compute, in order: every tile, or those with an active output.
  thread_local std::vector<index_t> work, idle;  // kept: their capacity serves the next call
  work.clear();
  idle.clear();
  if (out_mask != nullptr) {
    for (index_t n = 0; n < batch; ++n) {
      const bool all = has_background[n] == 0;
      for (index_t t = 0; t < tiles_per_sample; ++t) {
        index_t d0, h0, w0;
        tile_origin(t, d0, h0, w0);
        const bool active = all || box_active(out_mask, n, g.out_d, g.out_h, g.out_w, d0, h0, w0, tile);
        (active ? work : idle).push_back(n * tiles_per_sample + t);
      }
    }
    // Every output of an idle tile is inactive: the background, written over the pool (on this
    // thread alone these copies took ~2 % of MS3 inference).
    const index_t* idle_tiles = idle.data();
    parallel_for(static_cast<index_t>(idle.size()), [&](index_t first, index_t last, int) {
      for (index_t i = first; i < last; ++i) {
        const index_t n = idle_tiles[i] / tiles_per_sample;
        index_t d0, h0, w0;
        tile_origin(idle_tiles[i] % tiles_per_sample, d0, h0, w0);
        const index_t side = idle_origins_only ? 1 : 2;
        for (index_t od = d0; od < std::min(d0 + side, g.out_d); ++od)
          for (index_t oh = h0; oh < std::min(h0 + side, g.out_h); ++oh)
            for (index_t ow = w0; ow < std::min(w0 + side, g.out_w); ++ow)
              std::copy_n(background_out + n * Out, Out, y + (((n * g.out_d + od) * g.out_h + oh) * g.out_w + ow) * Out);
      }
    });
  }
  // The pool threads see their own thread_local `work`: hand them this thread's through a pointer.
  const index_t* listed = work.data();
  const index_t tile_count = out_mask != nullptr ? static_cast<index_t>(work.size()) : batch * tiles_per_sample;
  const index_t blocks = (tile_count + block_tiles - 1) / block_tiles;
  parallel_for(blocks, [&](index_t first_block, index_t last_block, int) {
    thread_local AlignedBuffer<float> v_buffer, m_buffer;
    if (v_buffer.size() < points * block_tiles * In) v_buffer.resize(points * block_tiles * In);
    if (m_buffer.size() < points * block_tiles * Out) m_buffer.resize(points * block_tiles * Out);
    float* v = v_buffer.data();
    float* m = m_buffer.data();
    for (index_t blk = first_block; blk < last_block; ++blk) {
      const index_t begin = blk * block_tiles, count = std::min(block_tiles, tile_count - begin);
      const auto tile_at = [&](index_t slot, index_t& n, index_t& d0, index_t& h0, index_t& w0) {
        const index_t id = out_mask != nullptr ? listed[begin + slot] : begin + slot;
        n = id / tiles_per_sample;
        tile_origin(id % tiles_per_sample, d0, h0, w0);
      };
      for (index_t slot = 0; slot < count; ++slot) {
        index_t n, d0, h0, w0;
        tile_at(slot, n, d0, h0, w0);
        transform_input_tile<ArchIn, In>(g, x, n, d0 - g.pad, h0 - g.pad, w0 - g.pad, v + slot * In, nullptr, nullptr,
                                         in_scale != nullptr ? in_scale + n * In : nullptr);
      }
      for (index_t p = 0; p < points; ++p)
        product_rows<ArchOut, In, Out, R>(v + p * block_tiles * In, u + p * In * Out, m + p * block_tiles * Out, 0, count);
      for (index_t slot = 0; slot < count; ++slot) {
        index_t n, d0, h0, w0;
        tile_at(slot, n, d0, h0, w0);
        const mask_t* mask = background_of(n);
        transform_output_tile<ArchOut, Out>(g, m + slot * Out, b, y, n, d0, h0, w0, accumulate, mask,
                                            mask != nullptr ? background_out + n * Out : nullptr, epilogue);
      }
    }
  });
}

/// y = epilogue(conv(x, w) + b) through the Winograd domain, as conv3d_forward (the kernel is
/// transformed on every call: a small cost next to the convolution, and the weights change
/// every training step). in_scale: as conv3d.
template <index_t In, index_t Out, class Epilogue = NoEpilogue>
void forward(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y, index_t batch,
             const Epilogue& epilogue = {}, const float* in_scale = nullptr) {
  conv3d<In, Out>(g, x, transformed_kernel<In, Out>(w), b, y, batch, false, nullptr, nullptr, nullptr, epilogue,
                  in_scale);
}

/// As conv3d_forward_masked: tiles without an active output take the background output
/// (idle_origins_only: at their first voxel alone, see conv3d).
template <index_t In, index_t Out, class Epilogue = NoEpilogue>
void forward_masked(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y, index_t batch,
                    const mask_t* in_mask, const mask_t* out_mask, const Epilogue& epilogue = {},
                    const float* in_scale = nullptr, bool idle_origins_only = false) {
  std::vector<float> background_out;
  std::vector<char> has_background;
  kernels::detail::background_outputs(g, x, w, b, batch, in_mask, epilogue, background_out, has_background, in_scale);
  conv3d<In, Out>(g, x, transformed_kernel<In, Out>(w), b, y, batch, false, out_mask, background_out.data(),
                  has_background.data(), epilogue, in_scale, idle_origins_only);
}

/// dx += conv^T(dy, w) (dx = with overwrite) for stride 1: the correlation of dy, padded by
/// 2 - P, with the flipped and transposed kernel, as conv3d_backward_data.
template <index_t In, index_t Out>
void backward_data(const ConvGeometry& g, const float* dy, const float* w, float* dx, index_t batch,
                   bool overwrite = false) {
  DVS_ASSERT(applies(g) && g.pad <= 2);
  const float* u = transformed_flipped_kernel<In, Out>(w);
  const std::vector<float> zero_bias(static_cast<std::size_t>(In), 0.0f);
  const ConvGeometry back{Out, In, g.out_d, g.out_h, g.out_w, g.in_d, g.in_h, g.in_w, 3, 1, 2 - g.pad};
  conv3d<Out, In>(back, dy, u, zero_bias.data(), dx, batch, !overwrite);
}

/// As conv3d_backward_data_masked (the sparse backward pass; stride 1, padding 0): dx at the
/// input voxels in_mask marks active (0 elsewhere) and the inactive sums dx_inactive[n][i].
template <index_t In, index_t Out>
void backward_data_masked(const ConvGeometry& g, const float* dy, const float* w, float* dx, index_t batch,
                          const mask_t* in_mask, double* dx_inactive) {
  DVS_ASSERT(applies(g) && g.pad == 0);
  const float* u = transformed_flipped_kernel<In, Out>(w);
  const std::vector<float> zeros(static_cast<std::size_t>(batch * In), 0.0f);
  const std::vector<char> all_masked(static_cast<std::size_t>(batch), 1);
  const ConvGeometry back{Out, In, g.out_d, g.out_h, g.out_w, g.in_d, g.in_h, g.in_w, 3, 1, 2};
  conv3d<Out, In>(back, dy, u, zeros.data(), dx, batch, false, in_mask, zeros.data(), all_masked.data());
  kernels::detail::inactive_input_gradient<In, Out>(g, dy, w, dx, batch, dx_inactive);
}

/// dw, db = weight and bias gradients (overwritten), as conv3d_backward_weights: the sum over
/// output tiles of the transformed products, M[point][i][o] = sum_tiles V[point][i] W[point][o]
/// (V the input tile's transform, W the dy tile's by A), then dw = (G^T (x) G^T (x) G^T) M. The
/// 1D identity: y = A^T ((G g) . (B^T d)) gives dy/dg = G^T ((A dy) . (B^T d)).
/// With in_mask (padding 0 only; ignored otherwise), as the direct kernel: active inputs count as
/// x - background, windows without an active input are skipped, and background (x) sum_p dy is
/// added at every tap. Per-thread sums are added in thread order (reproducible per thread count).
template <index_t In, index_t Out>
void backward_weights(const ConvGeometry& g, const float* x, const float* dy, float* dw, float* db, index_t batch,
                      const mask_t* in_mask = nullptr) {
  static_assert(fast_channels<In, Out>, "winograd::backward_weights needs SIMD-friendly channel counts");
  DVS_ASSERT(applies(g) && g.in_channels == In && g.out_channels == Out);
  using namespace detail;
  using ArchIn = arch_for<In>;
  using ArchOut = arch_for<Out>;
  constexpr index_t NV = Out / kernels::detail::lanes_of<ArchOut>;
  constexpr index_t IB = kernels::detail::input_block<NV>(In);
  const mask_t* mask = g.pad == 0 ? in_mask : nullptr;
  const index_t td = (g.out_d + 1) / 2, th = (g.out_h + 1) / 2, tw = (g.out_w + 1) / 2;
  const index_t in_voxels = g.in_d * g.in_h * g.in_w, out_voxels = g.out_d * g.out_h * g.out_w;
  const int threads = static_cast<int>(std::min<index_t>(ThreadPool::global().size(), batch));
  // Per thread: M [64][In][Out], then the background term [In][Out] and the bias sums [Out] (in
  // double). Kept from call to call (resize zeroes them); the pool threads reach them through
  // this reference, as in conv3d_backward_weights.
  constexpr index_t m_count = points * In * Out;
  thread_local std::vector<AlignedBuffer<float>> kept_m;
  thread_local std::vector<std::vector<double>> kept_sums;
  std::vector<AlignedBuffer<float>>& partial_m = kept_m;
  std::vector<std::vector<double>>& partial_sums = kept_sums;
  partial_m.resize(static_cast<std::size_t>(threads));
  partial_sums.resize(static_cast<std::size_t>(threads));
  for (int t = 0; t < threads; ++t) {
    partial_m[static_cast<std::size_t>(t)].resize(m_count);
    partial_sums[static_cast<std::size_t>(t)].assign(static_cast<std::size_t>(In * Out + Out), 0.0);
  }
  parallel_for(batch, [&](index_t first, index_t last, int thread) {
    thread_local AlignedBuffer<float> v_buffer, w_buffer;
    if (v_buffer.size() < points * block_tiles * In) v_buffer.resize(points * block_tiles * In);
    if (w_buffer.size() < points * block_tiles * Out) w_buffer.resize(points * block_tiles * Out);
    float* v = v_buffer.data();
    float* w = w_buffer.data();
    float* m = partial_m[static_cast<std::size_t>(thread)].data();
    double* background_term = partial_sums[static_cast<std::size_t>(thread)].data();
    double* bias_sum = background_term + In * Out;
    alignas(64) float background[In];
    for (index_t n = first; n < last; ++n) {
      double dy_sum[Out];
      sample_sums<Out>(dy + n * out_voxels * Out, nullptr, out_voxels, dy_sum);
      for (index_t o = 0; o < Out; ++o) bias_sum[o] += dy_sum[o];
      const mask_t* sample_mask = nullptr;
      if (mask != nullptr) {
        const index_t q = first_inactive(mask + n * in_voxels, in_voxels);
        if (q >= 0) {
          sample_mask = mask;
          std::copy_n(x + (n * in_voxels + q) * In, In, background);
          for (index_t i = 0; i < In; ++i)
            for (index_t o = 0; o < Out; ++o) background_term[i * Out + o] += double{background[i]} * dy_sum[o];
        }
      }
      index_t count = 0;
      const auto flush = [&] {
        for (index_t p = 0; p < points; ++p)
          accumulate_outer_products<ArchOut, In, Out, IB>(v + p * block_tiles * In, w + p * block_tiles * Out,
                                                          m + p * In * Out, count);
        count = 0;
      };
      for (index_t t = 0; t < td * th * tw; ++t) {
        const index_t d0 = t / (th * tw) * 2, h0 = (t / tw) % th * 2, w0 = t % tw * 2;
        if (sample_mask != nullptr && !box_active(sample_mask, n, g.in_d, g.in_h, g.in_w, d0, h0, w0, 4)) continue;
        transform_input_tile<ArchIn, In>(g, x, n, d0 - g.pad, h0 - g.pad, w0 - g.pad, v + count * In, sample_mask,
                                         background);
        transform_gradient_tile<ArchOut, Out>(g, dy, n, d0, h0, w0, w + count * Out);
        if (++count == block_tiles) flush();
      }
      if (count > 0) flush();
    }
  });
  // Thread order, then dw = G^T M G along each axis (G^T = [1 1/2 1/2 0; 0 1/2 -1/2 0; 0 1/2 1/2 1]).
  float* m = partial_m[0].data();
  for (int t = 1; t < threads; ++t) {
    const float* other = partial_m[static_cast<std::size_t>(t)].data();
    for (index_t i = 0; i < m_count; ++i) m[i] += other[i];
  }
  std::vector<double> sums(static_cast<std::size_t>(In * Out + Out), 0.0);
  for (int t = 0; t < threads; ++t)
    for (std::size_t i = 0; i < sums.size(); ++i) sums[i] += partial_sums[static_cast<std::size_t>(t)][i];
  using B = xsimd::batch<float, ArchOut>;
  constexpr index_t L = static_cast<index_t>(B::size);
  const B half(0.5f);
  const auto reduce = [&](const B& m0, const B& m1, const B& m2, const B& m3, B* out, index_t stride) {
    const B inner = (m1 + m2) * half;
    out[0] = m0 + inner;
    out[stride] = (m1 - m2) * half;
    out[2 * stride] = inner + m3;
  };
  for (index_t i = 0; i < In; ++i)
    for (index_t o = 0; o < Out; o += L) {
      B t[4][4][4];
      for (index_t p = 0; p < points; ++p) t[p / 16][(p / 4) % 4][p % 4] = B::load_unaligned(m + p * In * Out + i * Out + o);
      B along_w[4][4][3], along_h[4][3][3], along_d[3][3][3];
      for (index_t a = 0; a < 4; ++a)
        for (index_t b = 0; b < 4; ++b) reduce(t[a][b][0], t[a][b][1], t[a][b][2], t[a][b][3], &along_w[a][b][0], 1);
      for (index_t a = 0; a < 4; ++a)
        for (index_t c = 0; c < 3; ++c)
          reduce(along_w[a][0][c], along_w[a][1][c], along_w[a][2][c], along_w[a][3][c], &along_h[a][0][c], 3);
      for (index_t b = 0; b < 3; ++b)
        for (index_t c = 0; c < 3; ++c)
          reduce(along_h[0][b][c], along_h[1][b][c], along_h[2][b][c], along_h[3][b][c], &along_d[0][b][c], 9);
      alignas(64) float background_add[L];
      for (index_t k = 0; k < L; ++k) background_add[k] = static_cast<float>(sums[static_cast<std::size_t>(i * Out + o + k)]);
      const B extra = B::load_aligned(background_add);
      for (index_t tap = 0; tap < 27; ++tap)
        (along_d[tap / 9][(tap / 3) % 3][tap % 3] + extra).store_unaligned(dw + (tap * In + i) * Out + o);
    }
  for (index_t o = 0; o < Out; ++o) db[o] = static_cast<float>(sums[static_cast<std::size_t>(In * Out + o)]);
}

}  // namespace winograd

}  // namespace dvs::kernels

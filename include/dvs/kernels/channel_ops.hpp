#pragma once
/// \file
/// Per-channel reductions and element-wise passes over NDHWC activations (count voxels x C
/// channels), split over voxel ranges by the global ThreadPool. Reductions are combined in thread
/// order, so results are reproducible for a thread count. The inner loops run over contiguous
/// channels and vectorise.
///
/// These are the plain versions (one double per term); kernels/voxel_ops.hpp holds the SIMD
/// passes the layers use, which sum float vectors over sum_block voxels and flush them into
/// double: a block's float sum is accurate to ~sum_block * 2^-24 relative, and the double total
/// keeps long sums (millions of voxels) well inside the project's 1e-4.
#include <algorithm>
#include <vector>

#include "dvs/core/thread_pool.hpp"

namespace dvs::kernels {

/// Voxels per chunk below which a pass stays on one thread (thread start-up would dominate).
inline constexpr index_t parallel_grain = 4096;

inline int chunks_for(index_t count) {
  return static_cast<int>(std::clamp<index_t>(count / parallel_grain, 1, ThreadPool::global().size()));
}

/// Runs f(v_begin, v_end, thread) over [0, count) in at most chunks_for(count) pieces.
template <class F>
void for_voxels(index_t count, F&& f) {
  const int chunks = chunks_for(count);
  if (chunks == 1) {
    f(index_t{0}, count, 0);
    return;
  }
  parallel_for(chunks, [&](index_t begin, index_t end, int thread) {
    for (index_t c = begin; c < end; ++c) f(count * c / chunks, count * (c + 1) / chunks, thread);
  });
}

/// out[0, width) = the sum over [0, count) of what range(begin, end, partial) adds into a
/// zeroed `partial` of `width` doubles, run in chunks_for(count) chunks and combined in chunk
/// order (reproducible for a thread count). The chunking of every reduction here and in
/// voxel_ops.hpp.
template <class Range>
void reduce_in_chunks(index_t count, index_t width, double* out, Range&& range) {
  const int chunks = chunks_for(count);
  std::fill(out, out + width, 0.0);
  if (chunks == 1) {
    range(index_t{0}, count, out);
    return;
  }
  std::vector<double> partial(static_cast<std::size_t>(chunks * width), 0.0);
  parallel_for(chunks, [&](index_t first, index_t last, int) {
    for (index_t chunk = first; chunk < last; ++chunk)
      range(count * chunk / chunks, count * (chunk + 1) / chunks, partial.data() + chunk * width);
  });
  for (int chunk = 0; chunk < chunks; ++chunk)
    for (index_t i = 0; i < width; ++i) out[i] += partial[static_cast<std::size_t>(chunk * width + i)];
}

/// out[c] = sum over voxels of term(v, c), with term computed in double. out has C entries.
template <class Term>
void channel_reduce(index_t count, index_t channels, double* out, Term&& term) {
  reduce_in_chunks(count, channels, out, [&](index_t begin, index_t end, double* acc) {
    for (index_t v = begin; v < end; ++v)
      for (index_t c = 0; c < channels; ++c) acc[c] += term(v, c);
  });
}

/// Voxels summed in float before a flush into double by the SIMD passes (see the file comment).
inline constexpr index_t sum_block = 64;

/// Calls f.template operator()<true>() or <false>(): a loop body written once, compiled for both
/// values of a flag such as LayerContext::overwrite_dx, with no test inside the loop.
template <class F>
decltype(auto) with_flag(bool flag, F&& f) {
  return flag ? f.template operator()<true>() : f.template operator()<false>();
}

/// y[v][c] = x[v][c] * scale[c] + shift[c] (reference).
inline void channel_affine(const float* x, float* y, index_t count, index_t channels, const float* scale,
                           const float* shift) {
  for_voxels(count, [&](index_t begin, index_t end, int) {
    for (index_t v = begin; v < end; ++v) {
      const float* xv = x + v * channels;
      float* yv = y + v * channels;
      for (index_t c = 0; c < channels; ++c) yv[c] = xv[c] * scale[c] + shift[c];
    }
  });
}

}  // namespace dvs::kernels

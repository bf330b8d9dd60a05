#pragma once
/// \file
/// The three matrix products of a fully connected layer, row-major, batch in rows:
///   forward        Y[B x Out]  = X[B x In] W[In x Out] + b
///   backward data  dX[B x In] += dY[B x Out] W^T
///   backward W     dW[In x Out] = X^T dY,  db = column sums of dY
/// `*_ref` are plain loops (the ground truth); the others call Eigen's blocked GEMM, which is
/// well kept, vectorised and already a dependency: no reason to write a GEMM by hand here.
/// Eigen runs on one thread (dvs builds without OpenMP), so each product is split over the thread
/// pool by output columns (forward) or by input features (backward), in blocks of 16, and each
/// thread runs Eigen on its slice: MS3's 8000 x 1024 layer took a tenth of inference on one core.
#include <algorithm>

#include <Eigen/Core>

#include "dvs/core/index.hpp"
#include "dvs/core/thread_pool.hpp"

namespace dvs::kernels {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMap = Eigen::Map<RowMatrix>;
using ConstRowMap = Eigen::Map<const RowMatrix>;

inline void matmul_forward_ref(const float* x, const float* w, const float* b, float* y, index_t batch,
                               index_t in, index_t out) {
  for (index_t n = 0; n < batch; ++n) {
    float* yn = y + n * out;
    std::copy(b, b + out, yn);
    for (index_t i = 0; i < in; ++i) {
      const float xv = x[n * in + i];
      if (xv == 0.0f) continue;
      const float* wi = w + i * out;
      for (index_t o = 0; o < out; ++o) yn[o] += xv * wi[o];
    }
  }
}

inline void matmul_backward_data_ref(const float* dy, const float* w, float* dx, index_t batch, index_t in,
                                     index_t out) {
  for (index_t n = 0; n < batch; ++n)
    for (index_t i = 0; i < in; ++i) {
      double sum = 0.0;
      for (index_t o = 0; o < out; ++o) sum += static_cast<double>(dy[n * out + o]) * w[i * out + o];
      dx[n * in + i] += static_cast<float>(sum);
    }
}

inline void matmul_backward_weights_ref(const float* x, const float* dy, float* dw, float* db, index_t batch,
                                        index_t in, index_t out) {
  std::fill(dw, dw + in * out, 0.0f);
  std::fill(db, db + out, 0.0f);
  for (index_t n = 0; n < batch; ++n) {
    for (index_t o = 0; o < out; ++o) db[o] += dy[n * out + o];
    for (index_t i = 0; i < in; ++i) {
      const float xv = x[n * in + i];
      if (xv == 0.0f) continue;
      for (index_t o = 0; o < out; ++o) dw[i * out + o] += xv * dy[n * out + o];
    }
  }
}

using Stride = Eigen::OuterStride<>;
using RowBlock = Eigen::Map<RowMatrix, 0, Stride>;
using ConstRowBlock = Eigen::Map<const RowMatrix, 0, Stride>;

/// Calls f(first, last) for slices of [0, n) in blocks of 16, one contiguous slice per thread.
template <class F>
void over_slices(index_t n, F&& f) {
  constexpr index_t block = 16;
  parallel_for((n + block - 1) / block, [&](index_t first, index_t last, int) {
    const index_t lo = first * block, hi = std::min(n, last * block);
    if (lo < hi) f(lo, hi);
  });
}

inline void matmul_forward(const float* x, const float* w, const float* b, float* y, index_t batch, index_t in,
                           index_t out) {
  over_slices(out, [&](index_t o0, index_t o1) {
    RowBlock ym(y + o0, batch, o1 - o0, Stride(out));
    ym.noalias() = ConstRowMap(x, batch, in) * ConstRowBlock(w + o0, in, o1 - o0, Stride(out));
    ym.rowwise() += Eigen::Map<const Eigen::RowVectorXf>(b + o0, o1 - o0);
  });
}

inline void matmul_backward_data(const float* dy, const float* w, float* dx, index_t batch, index_t in,
                                 index_t out) {
  over_slices(in, [&](index_t i0, index_t i1) {
    RowBlock(dx + i0, batch, i1 - i0, Stride(in)).noalias() +=
        ConstRowMap(dy, batch, out) * ConstRowMap(w + i0 * out, i1 - i0, out).transpose();
  });
}

inline void matmul_backward_weights(const float* x, const float* dy, float* dw, float* db, index_t batch,
                                    index_t in, index_t out) {
  over_slices(in, [&](index_t i0, index_t i1) {
    RowMap(dw + i0 * out, i1 - i0, out).noalias() =
        ConstRowBlock(x + i0, batch, i1 - i0, Stride(in)).transpose() * ConstRowMap(dy, batch, out);
  });
  Eigen::Map<Eigen::RowVectorXf>(db, out) = ConstRowMap(dy, batch, out).colwise().sum();
}

}  // namespace dvs::kernels

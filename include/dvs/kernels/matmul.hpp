#pragma once
/// \file
/// The three matrix products of a fully connected layer, row-major, batch in rows:
///   forward        Y[B x Out]  = X[B x In] W[In x Out] + b
///   backward data  dX[B x In] += dY[B x Out] W^T
///   backward W     dW[In x Out] = X^T dY,  db = column sums of dY
/// `*_ref` are plain loops (the ground truth); the others call Eigen's blocked GEMM, which is
/// well kept, vectorised and already a dependency: no reason to write a GEMM by hand here.
#include <algorithm>

#include <Eigen/Core>

#include "dvs/core/index.hpp"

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

inline void matmul_forward(const float* x, const float* w, const float* b, float* y, index_t batch, index_t in,
                           index_t out) {
  RowMap ym(y, batch, out);
  ym.noalias() = ConstRowMap(x, batch, in) * ConstRowMap(w, in, out);
  ym.rowwise() += Eigen::Map<const Eigen::RowVectorXf>(b, out);
}

inline void matmul_backward_data(const float* dy, const float* w, float* dx, index_t batch, index_t in,
                                 index_t out) {
  RowMap(dx, batch, in).noalias() += ConstRowMap(dy, batch, out) * ConstRowMap(w, in, out).transpose();
}

inline void matmul_backward_weights(const float* x, const float* dy, float* dw, float* db, index_t batch,
                                    index_t in, index_t out) {
  RowMap(dw, in, out).noalias() = ConstRowMap(x, batch, in).transpose() * ConstRowMap(dy, batch, out);
  Eigen::Map<Eigen::RowVectorXf>(db, out) = ConstRowMap(dy, batch, out).colwise().sum();
}

}  // namespace dvs::kernels

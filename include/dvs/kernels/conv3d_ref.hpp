#pragma once
/// \file
/// Plain reference loops for 3D convolution and transposed convolution, NDHWC activations,
/// weights laid out [kd][kh][kw][in][out] (output channels innermost, so the inner loops run over
/// contiguous memory and the compiler vectorises them). These are the ground truth the fast
/// kernels are tested against; they are also the default path until a fast kernel exists.
///
/// Zero inputs are skipped: occupancy grids are mostly empty and skipping a zero term is exact.
#include <algorithm>
#include <cstring>

#include "dvs/core/index.hpp"

namespace dvs::kernels {

/// Geometry of one convolution, in the direction input -> output of the *layer*.
struct ConvGeometry {
  index_t in_channels, out_channels;
  index_t in_d, in_h, in_w;
  index_t out_d, out_h, out_w;
  index_t kernel, stride, pad;

  index_t in_size() const { return in_d * in_h * in_w * in_channels; }
  index_t out_size() const { return out_d * out_h * out_w * out_channels; }
  index_t tap_size() const { return in_channels * out_channels; }
};

/// Calls f(out_voxel, in_voxel, tap) for every output voxel of one sample and every kernel tap
/// whose input voxel lies inside the input (in = out * stride - pad + tap on each axis). All the
/// reference loops below are this one walk with a different body.
template <class F>
void for_each_tap(const ConvGeometry& g, F&& f) {
  const index_t k = g.kernel;
  for (index_t od = 0; od < g.out_d; ++od)
    for (index_t oh = 0; oh < g.out_h; ++oh)
      for (index_t ow = 0; ow < g.out_w; ++ow) {
        const index_t out = (od * g.out_h + oh) * g.out_w + ow;
        for (index_t kd = 0; kd < k; ++kd) {
          const index_t id = od * g.stride - g.pad + kd;
          if (id < 0 || id >= g.in_d) continue;
          for (index_t kh = 0; kh < k; ++kh) {
            const index_t ih = oh * g.stride - g.pad + kh;
            if (ih < 0 || ih >= g.in_h) continue;
            for (index_t kw = 0; kw < k; ++kw) {
              const index_t iw = ow * g.stride - g.pad + kw;
              if (iw < 0 || iw >= g.in_w) continue;
              f(out, (id * g.in_h + ih) * g.in_w + iw, (kd * k + kh) * k + kw);
            }
          }
        }
      }
}

/// The geometry of the convolution whose transpose is the given DeConv: input and output swap.
inline ConvGeometry transposed(const ConvGeometry& g) {
  return {g.out_channels, g.in_channels, g.out_d, g.out_h, g.out_w, g.in_d, g.in_h, g.in_w, g.kernel, g.stride, g.pad};
}

/// y = conv(x, w) + b for a batch; y is overwritten.
inline void conv3d_forward_ref(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y,
                               index_t batch) {
  const index_t ci = g.in_channels, co = g.out_channels;
  for (index_t n = 0; n < batch; ++n) {
    const float* xn = x + n * g.in_size();
    float* yn = y + n * g.out_size();
    for (index_t v = 0; v < g.out_d * g.out_h * g.out_w; ++v) std::copy(b, b + co, yn + v * co);
    for_each_tap(g, [&](index_t out, index_t in, index_t tap) {
      for (index_t i = 0; i < ci; ++i) {
        const float xv = xn[in * ci + i];
        if (xv == 0.0f) continue;
        const float* wi = w + (tap * ci + i) * co;
        for (index_t o = 0; o < co; ++o) yn[out * co + o] += xv * wi[o];
      }
    });
  }
}

/// dx += conv^T(dy, w).
inline void conv3d_backward_data_ref(const ConvGeometry& g, const float* dy, const float* w, float* dx,
                                     index_t batch) {
  const index_t ci = g.in_channels, co = g.out_channels;
  for (index_t n = 0; n < batch; ++n) {
    const float* dyn = dy + n * g.out_size();
    float* dxn = dx + n * g.in_size();
    for_each_tap(g, [&](index_t out, index_t in, index_t tap) {
      for (index_t i = 0; i < ci; ++i) {
        const float* wi = w + (tap * ci + i) * co;
        double sum = 0.0;  // the reference sums in double: it is the yardstick
        for (index_t o = 0; o < co; ++o) sum += static_cast<double>(dyn[out * co + o]) * wi[o];
        dxn[in * ci + i] += static_cast<float>(sum);
      }
    });
  }
}

/// dw = sum over batch and positions of x * dy; db = sum of dy. Both overwritten.
inline void conv3d_backward_weights_ref(const ConvGeometry& g, const float* x, const float* dy, float* dw,
                                        float* db, index_t batch) {
  const index_t ci = g.in_channels, co = g.out_channels, k = g.kernel;
  std::fill(dw, dw + k * k * k * ci * co, 0.0f);
  std::fill(db, db + co, 0.0f);
  for (index_t n = 0; n < batch; ++n) {
    const float* xn = x + n * g.in_size();
    const float* dyn = dy + n * g.out_size();
    for (index_t v = 0; v < g.out_d * g.out_h * g.out_w; ++v)
      for (index_t o = 0; o < co; ++o) db[o] += dyn[v * co + o];
    for_each_tap(g, [&](index_t out, index_t in, index_t tap) {
      for (index_t i = 0; i < ci; ++i) {
        const float xv = xn[in * ci + i];
        if (xv == 0.0f) continue;
        float* dwi = dw + (tap * ci + i) * co;
        for (index_t o = 0; o < co; ++o) dwi[o] += xv * dyn[out * co + o];
      }
    });
  }
}

// Transposed convolution (DeConv): the walk of the convolution it transposes, with the DeConv's
// input at that convolution's output positions and the DeConv's output at its inputs.

/// y = deconv(x, w) + b; y is overwritten. g is the DeConv's geometry (input -> output).
inline void deconv3d_forward_ref(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y,
                                 index_t batch) {
  const index_t ci = g.in_channels, co = g.out_channels;
  const ConvGeometry walk = transposed(g);
  for (index_t n = 0; n < batch; ++n) {
    const float* xn = x + n * g.in_size();
    float* yn = y + n * g.out_size();
    for (index_t v = 0; v < g.out_d * g.out_h * g.out_w; ++v) std::copy(b, b + co, yn + v * co);
    for_each_tap(walk, [&](index_t in, index_t out, index_t tap) {
      for (index_t i = 0; i < ci; ++i) {
        const float xv = xn[in * ci + i];
        if (xv == 0.0f) continue;
        const float* wi = w + (tap * ci + i) * co;
        for (index_t o = 0; o < co; ++o) yn[out * co + o] += xv * wi[o];
      }
    });
  }
}

/// dx += deconv^T(dy, w); dw, db overwritten with the weight gradients (either may be null).
inline void deconv3d_backward_ref(const ConvGeometry& g, const float* x, const float* dy, const float* w, float* dx,
                                  float* dw, float* db, index_t batch) {
  const index_t ci = g.in_channels, co = g.out_channels, k = g.kernel;
  const ConvGeometry walk = transposed(g);
  if (dw != nullptr) std::fill(dw, dw + k * k * k * ci * co, 0.0f);
  if (db != nullptr) std::fill(db, db + co, 0.0f);
  for (index_t n = 0; n < batch; ++n) {
    const float* xn = x + n * g.in_size();
    const float* dyn = dy + n * g.out_size();
    float* dxn = dx != nullptr ? dx + n * g.in_size() : nullptr;
    if (db != nullptr)
      for (index_t v = 0; v < g.out_d * g.out_h * g.out_w; ++v)
        for (index_t o = 0; o < co; ++o) db[o] += dyn[v * co + o];
    for_each_tap(walk, [&](index_t in, index_t out, index_t tap) {
      for (index_t i = 0; i < ci; ++i) {
        const float* wi = w + (tap * ci + i) * co;
        if (dxn != nullptr) {
          double sum = 0.0;
          for (index_t o = 0; o < co; ++o) sum += static_cast<double>(dyn[out * co + o]) * wi[o];
          dxn[in * ci + i] += static_cast<float>(sum);
        }
        const float xv = xn[in * ci + i];
        if (dw == nullptr || xv == 0.0f) continue;
        float* dwi = dw + (tap * ci + i) * co;
        for (index_t o = 0; o < co; ++o) dwi[o] += xv * dyn[out * co + o];
      }
    });
  }
}

}  // namespace dvs::kernels

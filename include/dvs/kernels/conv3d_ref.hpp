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
#include <vector>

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

/// y = conv(x, w) + b for a batch; y is overwritten.
inline void conv3d_forward_ref(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y,
                               index_t batch) {
  const index_t ci = g.in_channels, co = g.out_channels, k = g.kernel;
  std::vector<float> acc(static_cast<std::size_t>(co));
  for (index_t n = 0; n < batch; ++n) {
    const float* xn = x + n * g.in_size();
    float* yn = y + n * g.out_size();
    for (index_t od = 0; od < g.out_d; ++od)
      for (index_t oh = 0; oh < g.out_h; ++oh)
        for (index_t ow = 0; ow < g.out_w; ++ow) {
          std::copy(b, b + co, acc.begin());
          for (index_t kd = 0; kd < k; ++kd) {
            const index_t id = od * g.stride - g.pad + kd;
            if (id < 0 || id >= g.in_d) continue;
            for (index_t kh = 0; kh < k; ++kh) {
              const index_t ih = oh * g.stride - g.pad + kh;
              if (ih < 0 || ih >= g.in_h) continue;
              for (index_t kw = 0; kw < k; ++kw) {
                const index_t iw = ow * g.stride - g.pad + kw;
                if (iw < 0 || iw >= g.in_w) continue;
                const float* xi = xn + ((id * g.in_h + ih) * g.in_w + iw) * ci;
                const float* wk = w + ((kd * k + kh) * k + kw) * ci * co;
                for (index_t i = 0; i < ci; ++i) {
                  const float xv = xi[i];
                  if (xv == 0.0f) continue;
                  const float* wi = wk + i * co;
                  for (index_t o = 0; o < co; ++o) acc[o] += xv * wi[o];
                }
              }
            }
          }
          std::copy(acc.begin(), acc.end(), yn + ((od * g.out_h + oh) * g.out_w + ow) * co);
        }
  }
}

/// dx += conv^T(dy, w).
inline void conv3d_backward_data_ref(const ConvGeometry& g, const float* dy, const float* w, float* dx,
                                     index_t batch) {
  const index_t ci = g.in_channels, co = g.out_channels, k = g.kernel, taps = k * k * k;
  // Transposed weights [tap][out][in] so the inner loop runs over contiguous input channels.
  std::vector<float> wt(static_cast<std::size_t>(taps * ci * co));
  for (index_t t = 0; t < taps; ++t)
    for (index_t i = 0; i < ci; ++i)
      for (index_t o = 0; o < co; ++o) wt[(t * co + o) * ci + i] = w[(t * ci + i) * co + o];
  for (index_t n = 0; n < batch; ++n) {
    const float* dyn = dy + n * g.out_size();
    float* dxn = dx + n * g.in_size();
    for (index_t od = 0; od < g.out_d; ++od)
      for (index_t oh = 0; oh < g.out_h; ++oh)
        for (index_t ow = 0; ow < g.out_w; ++ow) {
          const float* dyo = dyn + ((od * g.out_h + oh) * g.out_w + ow) * co;
          for (index_t kd = 0; kd < k; ++kd) {
            const index_t id = od * g.stride - g.pad + kd;
            if (id < 0 || id >= g.in_d) continue;
            for (index_t kh = 0; kh < k; ++kh) {
              const index_t ih = oh * g.stride - g.pad + kh;
              if (ih < 0 || ih >= g.in_h) continue;
              for (index_t kw = 0; kw < k; ++kw) {
                const index_t iw = ow * g.stride - g.pad + kw;
                if (iw < 0 || iw >= g.in_w) continue;
                float* dxi = dxn + ((id * g.in_h + ih) * g.in_w + iw) * ci;
                const float* wk = wt.data() + ((kd * k + kh) * k + kw) * ci * co;
                for (index_t o = 0; o < co; ++o) {
                  const float g_out = dyo[o];
                  if (g_out == 0.0f) continue;
                  const float* wo = wk + o * ci;
                  for (index_t i = 0; i < ci; ++i) dxi[i] += g_out * wo[i];
                }
              }
            }
          }
        }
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
    for (index_t od = 0; od < g.out_d; ++od)
      for (index_t oh = 0; oh < g.out_h; ++oh)
        for (index_t ow = 0; ow < g.out_w; ++ow) {
          const float* dyo = dyn + ((od * g.out_h + oh) * g.out_w + ow) * co;
          for (index_t o = 0; o < co; ++o) db[o] += dyo[o];
          for (index_t kd = 0; kd < k; ++kd) {
            const index_t id = od * g.stride - g.pad + kd;
            if (id < 0 || id >= g.in_d) continue;
            for (index_t kh = 0; kh < k; ++kh) {
              const index_t ih = oh * g.stride - g.pad + kh;
              if (ih < 0 || ih >= g.in_h) continue;
              for (index_t kw = 0; kw < k; ++kw) {
                const index_t iw = ow * g.stride - g.pad + kw;
                if (iw < 0 || iw >= g.in_w) continue;
                const float* xi = xn + ((id * g.in_h + ih) * g.in_w + iw) * ci;
                float* dwk = dw + ((kd * k + kh) * k + kw) * ci * co;
                for (index_t i = 0; i < ci; ++i) {
                  const float xv = xi[i];
                  if (xv == 0.0f) continue;
                  float* dwi = dwk + i * co;
                  for (index_t o = 0; o < co; ++o) dwi[o] += xv * dyo[o];
                }
              }
            }
          }
        }
  }
}

// Transposed convolution: each input voxel scatters its kernel-weighted values into the output.
// Output position for input i and tap t along one axis: i * stride - pad + t.

/// y = deconv(x, w) + b; y is overwritten.
inline void deconv3d_forward_ref(const ConvGeometry& g, const float* x, const float* w, const float* b, float* y,
                                 index_t batch) {
  const index_t ci = g.in_channels, co = g.out_channels, k = g.kernel;
  for (index_t n = 0; n < batch; ++n) {
    const float* xn = x + n * g.in_size();
    float* yn = y + n * g.out_size();
    for (index_t v = 0; v < g.out_d * g.out_h * g.out_w; ++v) std::copy(b, b + co, yn + v * co);
    for (index_t id = 0; id < g.in_d; ++id)
      for (index_t ih = 0; ih < g.in_h; ++ih)
        for (index_t iw = 0; iw < g.in_w; ++iw) {
          const float* xi = xn + ((id * g.in_h + ih) * g.in_w + iw) * ci;
          for (index_t kd = 0; kd < k; ++kd) {
            const index_t od = id * g.stride - g.pad + kd;
            if (od < 0 || od >= g.out_d) continue;
            for (index_t kh = 0; kh < k; ++kh) {
              const index_t oh = ih * g.stride - g.pad + kh;
              if (oh < 0 || oh >= g.out_h) continue;
              for (index_t kw = 0; kw < k; ++kw) {
                const index_t ow = iw * g.stride - g.pad + kw;
                if (ow < 0 || ow >= g.out_w) continue;
                float* yo = yn + ((od * g.out_h + oh) * g.out_w + ow) * co;
                const float* wk = w + ((kd * k + kh) * k + kw) * ci * co;
                for (index_t i = 0; i < ci; ++i) {
                  const float xv = xi[i];
                  if (xv == 0.0f) continue;
                  const float* wi = wk + i * co;
                  for (index_t o = 0; o < co; ++o) yo[o] += xv * wi[o];
                }
              }
            }
          }
        }
  }
}

/// dx += deconv^T(dy, w); dw, db overwritten with the weight gradients (either may be null).
inline void deconv3d_backward_ref(const ConvGeometry& g, const float* x, const float* dy, const float* w, float* dx,
                                  float* dw, float* db, index_t batch) {
  const index_t ci = g.in_channels, co = g.out_channels, k = g.kernel;
  if (dw != nullptr) std::fill(dw, dw + k * k * k * ci * co, 0.0f);
  if (db != nullptr) std::fill(db, db + co, 0.0f);
  for (index_t n = 0; n < batch; ++n) {
    const float* xn = x + n * g.in_size();
    const float* dyn = dy + n * g.out_size();
    float* dxn = dx != nullptr ? dx + n * g.in_size() : nullptr;
    if (db != nullptr)
      for (index_t v = 0; v < g.out_d * g.out_h * g.out_w; ++v)
        for (index_t o = 0; o < co; ++o) db[o] += dyn[v * co + o];
    for (index_t id = 0; id < g.in_d; ++id)
      for (index_t ih = 0; ih < g.in_h; ++ih)
        for (index_t iw = 0; iw < g.in_w; ++iw) {
          const index_t in_offset = ((id * g.in_h + ih) * g.in_w + iw) * ci;
          for (index_t kd = 0; kd < k; ++kd) {
            const index_t od = id * g.stride - g.pad + kd;
            if (od < 0 || od >= g.out_d) continue;
            for (index_t kh = 0; kh < k; ++kh) {
              const index_t oh = ih * g.stride - g.pad + kh;
              if (oh < 0 || oh >= g.out_h) continue;
              for (index_t kw = 0; kw < k; ++kw) {
                const index_t ow = iw * g.stride - g.pad + kw;
                if (ow < 0 || ow >= g.out_w) continue;
                const float* dyo = dyn + ((od * g.out_h + oh) * g.out_w + ow) * co;
                const index_t tap = ((kd * k + kh) * k + kw) * ci * co;
                for (index_t i = 0; i < ci; ++i) {
                  const float* wi = w + tap + i * co;
                  if (dxn != nullptr) {
                    float sum = 0.0f;
                    for (index_t o = 0; o < co; ++o) sum += dyo[o] * wi[o];
                    dxn[in_offset + i] += sum;
                  }
                  if (dw != nullptr) {
                    const float xv = xn[in_offset + i];
                    if (xv == 0.0f) continue;
                    float* dwi = dw + tap + i * co;
                    for (index_t o = 0; o < co; ++o) dwi[o] += xv * dyo[o];
                  }
                }
              }
            }
          }
        }
  }
}

}  // namespace dvs::kernels

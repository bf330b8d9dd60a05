#pragma once
/// \file
/// Eigen Tensor overloads of Network and Trainer: grids in as an `Eigen::Tensor` or
/// `Eigen::TensorMap` (Eigen's unsupported Tensor module), logits and probabilities out as
/// `Eigen::Tensor<float, 2, Eigen::RowMajor>` of shape (N, classes), so a caller holding Eigen
/// tensors need not reorder them by hand.
///
/// Grids: rank 5, row-major, shape (N, K, D, H, W) = (samples, scales, x, y, z), float or
/// std::uint8_t (occupancy 0/1), for a network of K = num_scales single-channel D x H x W inputs.
/// The network wants scale-major `[K][batch][D*H*W]` (network.hpp); each chunk of `batch`
/// samples is copied into that order, except float grids of one scale, whose layout is already
/// the network's: they are passed through without a copy. Chunks bound the activation arena
/// (memory grows with the batch), so N may be any size. A wrong shape throws dvs::error naming
/// the expected and the given shapes; a column-major tensor, another scalar or rank fail to compile.
///
/// Cost: this is the only dvs header that includes <unsupported/Eigen/CXX11/Tensor>, so programs
/// that do not use it do not pay for it: that include adds ~1.4 s of compile time (GCC 12, -O3,
/// on top of <Eigen/Core>, which dvs includes anyway), against ~40 s for a TU running MS3_DVS.
#include <algorithm>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <type_traits>
#include <vector>

#include <unsupported/Eigen/CXX11/Tensor>

#include "dvs/core/error.hpp"
#include "dvs/net/network.hpp"
#include "dvs/net/trainer.hpp"

namespace dvs {

/// Logits or probabilities, one row per sample.
using ClassTensor = Eigen::Tensor<float, 2, Eigen::RowMajor>;
/// A view of grids the caller owns, (N, K, D, H, W).
template <class T>
using GridTensorMap = Eigen::TensorMap<const Eigen::Tensor<T, 5, Eigen::RowMajor>>;

/// An Eigen Tensor or TensorMap with its storage (not an unevaluated expression).
template <class G>
concept EigenDenseTensor = requires(const G& g) {
  typename G::Scalar;
  { G::NumIndices } -> std::convertible_to<int>;
  { G::Layout } -> std::convertible_to<int>;
  { g.data() };
  { g.dimension(0) } -> std::convertible_to<Eigen::Index>;
};

namespace detail {

inline std::string shape_text(std::initializer_list<std::string> extents) {
  std::string s;
  for (const std::string& e : extents) s += (s.empty() ? "(" : ", ") + e;
  return s + ")";
}

template <class Arch, EigenDenseTensor G>
void check_grid_tensor(const G& grids, const char* where) {
  using In = typename Arch::in_shape;
  using T = std::remove_const_t<typename G::Scalar>;
  static_assert(G::NumIndices == 5, "dvs: grid tensors have rank 5: (samples, scales, x, y, z)");
  static_assert(static_cast<int>(G::Layout) == static_cast<int>(Eigen::RowMajor),
                "dvs: grid tensors must be Eigen::RowMajor (z fastest, as the network reads them)");
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, std::uint8_t>,
                "dvs: grid tensors hold float or std::uint8_t occupancy");
  static_assert(In::channels == 1, "dvs: the tensor overloads take single-channel grids");
  const auto str = [](Eigen::Index e) { return std::to_string(e); };
  if (grids.dimension(0) < 1 || grids.dimension(1) != Arch::num_scales || grids.dimension(2) != In::depth ||
      grids.dimension(3) != In::height || grids.dimension(4) != In::width)
    fail(where, "grids of shape (N, K, x, y, z) = " +
                    shape_text({"N >= 1", str(Arch::num_scales), str(In::depth), str(In::height), str(In::width)}) +
                    " expected, got " +
                    shape_text({str(grids.dimension(0)), str(grids.dimension(1)), str(grids.dimension(2)),
                                str(grids.dimension(3)), str(grids.dimension(4))}));
}

/// Samples [first, first + count) of (N, K, D, H, W) grids in the network's scale-major order:
/// a pointer into the tensor itself when that is already the order, else into `buffer`.
template <class Arch, EigenDenseTensor G>
const float* scale_major(const G& grids, index_t first, index_t count, std::vector<float>& buffer) {
  constexpr index_t k = Arch::num_scales, sample = Arch::in_shape::size;
  using T = std::remove_const_t<typename G::Scalar>;
  const T* data = grids.data();
  if constexpr (k == 1 && std::is_same_v<T, float>) {
    return data + first * sample;
  } else {
    buffer.resize(static_cast<std::size_t>(k * count * sample));
    for (index_t s = 0; s < k; ++s)
      for (index_t n = 0; n < count; ++n) {
        const T* from = data + ((first + n) * k + s) * sample;
        float* to = buffer.data() + (s * count + n) * sample;
        for (index_t i = 0; i < sample; ++i) to[i] = static_cast<float>(from[i]);
      }
    return buffer.data();
  }
}

/// Runs `net` in evaluation mode over the grids in chunks of `batch`; `rows(chunk pointer, count)`
/// gives each chunk's (count x classes) rows.
template <class Arch, EigenDenseTensor G, class Rows>
ClassTensor per_chunk(Network<Arch>& net, const G& grids, index_t batch, const char* where, Rows rows) {
  check_grid_tensor<Arch>(grids, where);
  if (batch < 1) fail(where, "batch must be at least 1, got " + std::to_string(batch));
  const index_t n = grids.dimension(0), classes = net.num_classes();
  ClassTensor out(n, classes);
  std::vector<float> buffer;
  for (index_t first = 0; first < n; first += batch) {
    const index_t count = std::min(batch, n - first);
    const float* chunk = rows(scale_major<Arch>(grids, first, count, buffer), count);
    std::copy_n(chunk, count * classes, out.data() + first * classes);
  }
  return out;
}

}  // namespace detail

/// Logits (N, classes) of (N, K, D, H, W) grids, in evaluation mode, `batch` samples at a time.
template <class Arch, EigenDenseTensor G>
ClassTensor logits(Network<Arch>& net, const G& grids, index_t batch = 16) {
  return detail::per_chunk(net, grids, batch, "dvs::logits",
                           [&](const float* chunk, index_t count) { return net.forward(chunk, count, Mode::eval); });
}

/// Class probabilities (N, classes) of (N, K, D, H, W) grids (Network::predict), `batch` at a time.
template <class Arch, EigenDenseTensor G>
ClassTensor predict(Network<Arch>& net, const G& grids, index_t batch = 16) {
  std::vector<float> probabilities;
  return detail::per_chunk(net, grids, batch, "dvs::predict", [&](const float* chunk, index_t count) {
    probabilities = net.predict(chunk, count);
    return probabilities.data();
  });
}

/// One optimisation step (Trainer::train_step) on all N samples of (N, K, D, H, W) grids, as one
/// batch (BatchNorm's statistics are over the whole batch, so it is not split), with labels a rank-1
/// tensor of N class indices or ignore_label. Returns the batch's mean loss.
template <class Arch, EigenDenseTensor G, EigenDenseTensor L>
float train_step(Trainer<Arch>& trainer, const G& grids, const L& labels) {
  static_assert(L::NumIndices == 1 && std::is_same_v<std::remove_const_t<typename L::Scalar>, std::int32_t>,
                "dvs: labels are a rank-1 tensor of std::int32_t");
  detail::check_grid_tensor<Arch>(grids, "dvs::train_step");
  const index_t n = grids.dimension(0);
  if (labels.dimension(0) != n)
    fail("dvs::train_step", std::to_string(labels.dimension(0)) + " labels for " + std::to_string(n) + " samples");
  std::vector<float> buffer;
  return trainer.train_step(detail::scale_major<Arch>(grids, 0, n, buffer), labels.data(), n);
}

}  // namespace dvs

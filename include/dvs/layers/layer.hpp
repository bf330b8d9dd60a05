#pragma once
/// \file
/// The contract every bound layer fulfils, and what Sequential hands it on each call.
///
/// A layer *spec* (`Conv<32,3>`, `BatchNorm`, ...) is an empty type holding only settings. Its
/// member template `bind<In, Position, Pools>` gives the *bound layer*: a type that knows its
/// input and output shapes, parameter counts and workspace needs as `static constexpr` members
/// and computes with static functions over memory it is given:
///
///   using in_shape, out_shape;                       // Shape<C,D,H,W>
///   static constexpr index_t num_params;             // trainable floats
///   static constexpr index_t num_state;              // saved, non-trainable floats (BN running stats)
///   static constexpr index_t workspace_per_sample;   // bytes kept from forward to backward
///   static constexpr index_t workspace_fixed;        // bytes independent of the batch size
///   static constexpr std::string_view name;          // "conv", "bn", ... (checkpoint names)
///   static constexpr bool opens_block;               // Conv/DeConv/FC start the next block{j}
///   static void init(float* params, float* state, Rng&);
///   static void forward(const float* x, float* y, const float* params, float* state, const LayerContext&);
///   static void backward(const float* x, const float* y, const float* dy, float* dx,
///                        const float* params, float* dparams, const LayerContext&);
///   static void describe(TensorList&);              // tensors in PyTorch names and layouts
///
/// Backward rule: a layer *adds* its input gradient into dx (dx may be null when nobody needs it)
/// and *writes* its parameter gradients. Activations are per-sample NDHWC, batch-major.
/// A layer that declares `static constexpr bool can_overwrite_dx = true` also honours
/// LayerContext::overwrite_dx: it then *writes* every element of dx, so Sequential can skip
/// zeroing the buffer first (one pass over the largest tensors saved per layer).
/// Recomputation (Run::recompute): a layer that declares `replayable = true` promises that forward
/// (or a `static void replay(x, y, params, ctx)`) run again on the same input gives the same output
/// with no other effect, also in place (x == y), and that its backward does not read y; Sequential
/// then need not keep its output. `backward_reads_input = false` says backward needs neither x nor
/// y (MaxPool). `backward_in_place = true` (with can_overwrite_dx) says backward may be given
/// dx == dy: it takes every sum over dy before writing dx element by element.
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "dvs/core/batch_reduction.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/random.hpp"
#include "dvs/core/shape.hpp"

namespace dvs {

enum class Mode { train, eval };

/// How a layer's output activity mask follows from its input's (kernels/activity.hpp).
enum class Activity {
  dense,  ///< the output has no background structure (no mask)
  keeps,  ///< per-voxel layer: a constant background stays constant, the mask is the input's
  conv,   ///< active where the window touches an active input or the padding
  pool,   ///< active where the pooling window holds an active voxel
};

/// What a bound layer gets besides its tensors.
struct LayerContext {
  index_t batch = 1;
  Mode mode = Mode::eval;
  std::byte* workspace = nullptr;                ///< this layer's bytes, kept from forward to backward
  const std::byte* partner_workspace = nullptr;  ///< MaxUnPool: the workspace of its MaxPool
  std::uint64_t seed = 0;                        ///< DropOut: differs per step and per layer
  /// Activity masks (one byte per voxel and sample; null = dense): of the input, and of the output
  /// as computed by Sequential before the call (for Activity::conv and pool layers).
  const std::uint8_t* in_mask = nullptr;
  const std::uint8_t* out_mask = nullptr;
  /// dx holds garbage: write it rather than add into it (only for layers with can_overwrite_dx).
  bool overwrite_dx = false;
  /// Convolutions may use Winograd F(2x2x2, 3x3x3) where it applies (Run::winograd).
  bool winograd = true;
  /// The sparse backward pass (Sequential, for the layers under the second convolution): dy (and
  /// the dx written) hold values only at the voxels in_mask marks active; what the inactive
  /// voxels carry travels as one sum per sample and channel: dy_inactive [batch][out channels]
  /// in, dx_inactive [batch][in channels] out. Null outside that pass.
  const double* dy_inactive = nullptr;
  double* dx_inactive = nullptr;
  /// Data-parallel training: the workers sharing this step's batch (null: this process alone)
  /// and the samples of the whole batch over all of them. BatchNorm sums its statistics over
  /// the workers, so that they normalise as one process on the whole batch would.
  const BatchReduction* across = nullptr;
  index_t global_batch = 0;
  index_t first_sample = 0;  ///< this worker's first sample in the whole batch (DropOut's masks)
};

/// One named tensor of a layer, as PyTorch sees it.
struct TensorInfo {
  std::string name;                  ///< e.g. "weight", "running_mean", "fc1.bias"
  std::vector<index_t> torch_shape;  ///< PyTorch shape
  bool is_state = false;             ///< in the state buffer (not trained) rather than params
  index_t offset = 0;                ///< first float inside the layer's params or state
  index_t count = 0;                 ///< floats
  /// Maps a flat index in PyTorch's C-order layout to the flat index in dvs's layout;
  /// empty when both layouts agree. A std::function, since a classifier head's layout depends
  /// on its run-time class count.
  std::function<index_t(index_t)> internal_index;
};

using TensorList = std::vector<TensorInfo>;

/// Spec of the network input: the per-sample shape.
template <index_t C, index_t D, index_t H, index_t W>
struct Input {
  using shape = Shape<C, D, H, W>;
};

/// Compile-time list of the MaxPool layers still waiting for their MaxUnPool (innermost first).
template <class... Records>
struct PoolStack {};

/// A MaxPool bound at `Position` with input shape `In`, remembered for its MaxUnPool.
template <index_t Position, class In, class Out>
struct PoolRecord {
  static constexpr index_t position = Position;
  using in_shape = In;
  using out_shape = Out;
};

template <class L>
concept BoundLayer = requires {
  typename L::in_shape;
  typename L::out_shape;
  requires ShapeType<typename L::in_shape> && ShapeType<typename L::out_shape>;
  { L::num_params } -> std::convertible_to<index_t>;
  { L::num_state } -> std::convertible_to<index_t>;
  { L::workspace_per_sample } -> std::convertible_to<index_t>;
  { L::workspace_fixed } -> std::convertible_to<index_t>;
  { L::name } -> std::convertible_to<std::string_view>;
  { L::opens_block } -> std::convertible_to<bool>;
};

/// Defaults for layers without parameters, state, workspace or tensors.
template <ShapeType In, ShapeType Out>
struct LayerBase {
  using in_shape = In;
  using out_shape = Out;
  static constexpr index_t num_params = 0;
  static constexpr index_t num_state = 0;
  static constexpr index_t workspace_per_sample = 0;
  static constexpr index_t workspace_fixed = 0;
  static constexpr bool opens_block = false;
  static constexpr Activity activity = Activity::dense;
  static void init(float*, float*, Rng&) {}
  static void describe(TensorList&) {}
};

/// Bias/weight initialisation PyTorch uses by default for Conv and Linear (kaiming_uniform with
/// a = sqrt(5)): U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for both weights and biases.
inline void init_uniform_fan_in(float* values, index_t count, index_t fan_in, Rng& rng) {
  const double bound = 1.0 / std::sqrt(static_cast<double>(fan_in));
  for (index_t i = 0; i < count; ++i) values[i] = static_cast<float>(rng.uniform(-bound, bound));
}

}  // namespace dvs

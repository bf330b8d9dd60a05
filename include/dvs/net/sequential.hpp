#pragma once
/// \file
/// Sequential<Input<C,D,H,W>, Spec...>: a chain of layers bound to their shapes at compile time.
///
/// Binding is one flat pass over the specs: each spec is bound to the output shape of the one
/// before it and to its position (1 = the first layer after Input), so a shape error names the
/// layer and its position, and the network type stays a flat list (no nested types, short builds,
/// readable errors). The bound layers, their shapes and their parameter offsets are all
/// `static constexpr`; a Sequential object holds nothing: memory is handed in (see Network).
///
/// Memory: parameters, gradients and state are flat float buffers with each layer at a
/// compile-time offset. Activations live in one arena of arena_bytes(batch) bytes: every layer's
/// output, every layer's workspace, and two ping-pong buffers for the backward pass. An
/// evaluation pass that no backward pass will follow (Run::evaluation_plan) needs far less: each
/// output is read only by the next layer, so all outputs alternate between two buffers of the
/// largest one's size and the workspaces share one scratch (a MaxPool whose indices a MaxUnPool
/// reads keeps its own). For MS1_DVS's extractor at batch 16: 117 MB against 571 MB.
///
/// Recomputation (Run::recompute, which Network sets for training): the outputs of the per-voxel
/// layers that can run again from their input with identical results (`replayable`: BatchNorm
/// from the batch statistics its forward pass stored, PReLU, SE, ReLU, LeakyReLU), and a first
/// convolution's on a one-channel input (always at hand), are not kept; those of the convolutions
/// and pools with an activity mask are kept compact, as one background row per sample plus their
/// active voxels (CompactActivations, Run::compact). In the forward pass these outputs alternate
/// between the recomputation buffer and the first backward buffer (free until backward). The
/// backward pass recomputes (or loads) an output when a layer needs its input (layers that do not,
/// such as MaxPool, cost nothing), into the recomputation buffer and whichever backward buffer the
/// current layer leaves free: BatchNorm, PReLU and SE write their input gradient over their
/// output gradient, so along a block one backward buffer holds the gradient and the other is
/// free. Of a Conv -> BatchNorm -> PReLU -> SE block only the convolution's output is kept, and
/// compact: a fraction of one map instead of four. The gradients are those of the pass that keeps
/// everything, bit for bit (the same kernels on the same values; a compact map loads back exactly).
///
/// Fusion: in evaluation (Run::fuse, on by default), each Conv -> BatchNorm -> PReLU run whose
/// convolution takes the fast kernels is one pass: BatchNorm's running-statistics transform is
/// folded into the convolution's weights and bias, PReLU is applied as the kernels store, and the
/// result goes straight into the PReLU's output buffer. The Conv and BatchNorm outputs, the
/// largest maps of the network, are then neither written nor read again: two read+write passes
/// saved per block. An SE followed by a MaxPool is not applied before it: the pool runs on SE's
/// input and its output, 1/8 the size, is scaled by SE's channel factors (not negative, so the
/// maxima are the same bit for bit; the argmax may differ on ties, so not before a pool whose
/// argmax a MaxUnPool reads). An SE followed by a Conv that takes the Winograd kernels is not
/// applied either: the convolution multiplies SE's input by the factors as it loads it (the same
/// floats SE would have written) and its background by them too. Those outputs are left
/// unwritten, so backward refuses to follow such a pass.
///
/// Checkpoint names: every Conv/DeConv/FC opens the next `block{j}` (j from 1); the layers that
/// follow it take the names `block{j}.bn`, `block{j}.prelu`, `block{j}.se`.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/assert.hpp"
#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/shape.hpp"
#include "dvs/core/thread_pool.hpp"
#include "dvs/kernels/activity.hpp"
#include "dvs/layers/batch_norm.hpp"
#include "dvs/layers/conv.hpp"
#include "dvs/layers/layer.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/max_unpool.hpp"
#include "dvs/layers/prelu.hpp"
#include "dvs/layers/se.hpp"
#include "dvs/net/compact_activations.hpp"

namespace dvs {

template <class... Ts>
struct TypeList {};

/// The parts of a forward or backward call that are the same for every layer.
struct Run {
  index_t batch = 1;
  /// Width of a run-time classifier head (MultiScale); Sequential ignores it.
  index_t classes = 0;
  Mode mode = Mode::eval;
  const float* params = nullptr;
  float* state = nullptr;
  std::byte* arena = nullptr;
  std::uint64_t seed = 0;
  /// Use activity masks (kernels/activity.hpp) to skip the empty parts of sparse grids; the
  /// results are the dense path's to float rounding.
  bool sparse = true;
  /// Let 3x3x3 stride-1 convolutions use Winograd F(2x2x2, 3x3x3) (kernels/winograd.hpp); off:
  /// the direct kernels (tests and benchmarks compare the two).
  bool winograd = true;
  /// Where the two backward ping-pong buffers live (gradient_bytes(batch) bytes); null: inside
  /// the arena. MultiScale hands every scale the same ones, since the scales' backward passes
  /// run one after the other.
  std::byte* gradients = nullptr;
  /// In evaluation, run Conv -> BatchNorm -> PReLU as one pass (see the file comment); off: layer
  /// by layer, for comparison and for a backward pass after an evaluation forward.
  bool fuse = true;
  /// In evaluation, lay the arena out for the forward pass alone (see the file comment): the
  /// outputs of the layers are overwritten as the pass goes, so backward refuses to follow it.
  /// Network sets it for its fused evaluation passes; off, every output is kept, as in training.
  bool evaluation_plan = false;
  /// Keep only the outputs a backward pass cannot cheaply compute again (see the file comment);
  /// the recomputation buffer then lives beside the backward ones (gradient_bytes(batch, true)),
  /// and the outputs of masked convolutions and pools are kept compact in `compact`.
  bool recompute = false;
  /// Where Run::recompute keeps the masked outputs it needs again (required with it); each
  /// layer i stores under key compact_key + i (MultiScale moves the key per scale).
  CompactActivations* compact = nullptr;
  index_t compact_key = 0;
  /// Data-parallel training (core/batch_reduction.hpp): the workers sharing the batch, and the
  /// samples of the whole batch over them (LayerContext::across, global_batch).
  const BatchReduction* across = nullptr;
  index_t global_batch = 0;
  index_t first_sample = 0;  ///< of this worker's share, in the whole batch

  /// This pass runs in the evaluation plan (and no backward pass may follow it).
  bool evaluation_only() const { return evaluation_plan && mode == Mode::eval; }
};

namespace detail {

inline constexpr index_t align_bytes(index_t bytes) {
  constexpr auto a = static_cast<index_t>(simd_alignment);
  return (bytes + a - 1) / a * a;
}

// What the pool stack looks like after a layer: MaxPool pushes its record, MaxUnPool pops.
template <class Bound, class Pools>
struct pools_after {
  using type = Pools;
};
template <ShapeType In, index_t Pos, index_t K, class... Records>
struct pools_after<MaxPoolLayer<In, Pos, K>, PoolStack<Records...>> {
  using type = PoolStack<PoolRecord<Pos, In, typename MaxPoolLayer<In, Pos, K>::out_shape>, Records...>;
};
template <ShapeType In, index_t Pos, index_t K, class Top, class... Records>
struct pools_after<MaxUnPoolLayer<In, Pos, K, PoolStack<Top, Records...>>, PoolStack<Top, Records...>> {
  using type = PoolStack<Records...>;
};

template <class T>
concept LayerSpec = requires { typename T::template bind<Shape<1, 1, 1, 1>, 1, PoolStack<>>; };

template <index_t Position, class In, class Pools, class Done, class... Specs>
struct bind_all;

template <index_t Position, class In, class Pools, class... Done>
struct bind_all<Position, In, Pools, TypeList<Done...>> {
  using layers = std::tuple<Done...>;
  using out_shape = In;
};

template <index_t Position, class In, class Pools, class... Done, class Spec, class... Rest>
struct bind_all<Position, In, Pools, TypeList<Done...>, Spec, Rest...> {
  static_assert(LayerSpec<Spec>,
                "every Sequential argument after Input<...> must be a layer spec such as Conv<32,3> or BatchNorm; "
                "the bind_all instantiation above names its position");
  using bound = typename Spec::template bind<In, Position, Pools>;
  static_assert(BoundLayer<bound>, "a layer spec's bind<> must give a type that meets the BoundLayer contract");
  using next = bind_all<Position + 1, typename bound::out_shape, typename pools_after<bound, Pools>::type,
                        TypeList<Done..., bound>, Rest...>;
  using layers = typename next::layers;
  using out_shape = typename next::out_shape;
};

template <class T>
struct is_input : std::false_type {};
template <index_t C, index_t D, index_t H, index_t W>
struct is_input<Input<C, D, H, W>> : std::true_type {};

/// The layer's forward pass can run again on the same input with the same output and no other
/// effect (BatchNorm through its replay(), which reuses the stored statistics).
template <class L>
constexpr bool replayable_layer() {
  if constexpr (requires { L::replayable; })
    return L::replayable;
  else
    return false;
}

/// The layer's backward pass reads its input (MaxPool, MaxUnPool and DropOut read only their
/// workspaces).
template <class L>
constexpr bool reads_input_in_backward() {
  if constexpr (requires { L::backward_reads_input; })
    return L::backward_reads_input;
  else
    return true;
}

/// The layer's backward pass may write dx over dy (the same buffer): it takes every sum over dy
/// before writing, and writes dx element by element (LayerContext::overwrite_dx).
template <class L>
constexpr bool backward_in_place() {
  if constexpr (requires { L::backward_in_place; })
    return L::backward_in_place && L::can_overwrite_dx;
  else
    return false;
}

template <class L>
constexpr index_t partner_of() {
  if constexpr (requires { L::partner_position; })
    return L::partner_position;
  else
    return -1;
}


template <class L>
struct is_conv_layer : std::false_type {};
template <ShapeType In, index_t Position, index_t Out, index_t K, index_t S, index_t P>
struct is_conv_layer<ConvLayer<In, Position, Out, K, S, P>> : std::true_type {};
template <class L>
struct is_batch_norm_layer : std::false_type {};
template <ShapeType In, index_t Position>
struct is_batch_norm_layer<BatchNormLayer<In, Position>> : std::true_type {};
template <class L>
struct is_prelu_layer : std::false_type {};
template <ShapeType In, index_t Position>
struct is_prelu_layer<PReLULayer<In, Position>> : std::true_type {};
template <class L>
struct is_se_layer : std::false_type {};
template <ShapeType In, index_t Position, index_t R>
struct is_se_layer<SELayer<In, Position, R>> : std::true_type {};
template <class L>
struct is_max_pool_layer : std::false_type {};
template <ShapeType In, index_t Position, index_t K>
struct is_max_pool_layer<MaxPoolLayer<In, Position, K>> : std::true_type {};

/// Layer I is SE and layer I + 1 a MaxPool whose argmax no MaxUnPool reads (`partners`: the
/// 1-based partner of each layer), so evaluation may scale the pooled output instead.
template <class Layers, std::size_t I, std::size_t N>
constexpr bool se_before_max_pool_at(const std::array<index_t, N>& partners) {
  if constexpr (I + 1 >= std::tuple_size_v<Layers>) {
    return false;
  } else {
    if constexpr (is_se_layer<std::tuple_element_t<I, Layers>>::value &&
                  is_max_pool_layer<std::tuple_element_t<I + 1, Layers>>::value)
      return std::find(partners.begin(), partners.end(), static_cast<index_t>(I) + 2) == partners.end();
    else
      return false;
  }
}

/// Layer I is SE and layer I + 1 a Conv that takes the Winograd kernels, which can read SE's
/// input times its factors as they load it, so evaluation need not write SE's output.
template <class Layers, std::size_t I>
constexpr bool se_before_winograd_conv_at() {
  if constexpr (I + 1 >= std::tuple_size_v<Layers>) {
    return false;
  } else {
    using Next = std::tuple_element_t<I + 1, Layers>;
    if constexpr (is_se_layer<std::tuple_element_t<I, Layers>>::value && is_conv_layer<Next>::value)
      return Next::winograd_forward;
    else
      return false;
  }
}

/// Layer J is a MaxPool with an even window: under its mask it reads, of an inactive window, the
/// first voxel alone, which lies at even coordinates (the first voxel of a Winograd tile).
template <class Layers, std::size_t J>
constexpr bool even_max_pool_at() {
  if constexpr (J >= std::tuple_size_v<Layers>) {
    return false;
  } else {
    using L = std::tuple_element_t<J, Layers>;
    if constexpr (is_max_pool_layer<L>::value)
      return L::window % 2 == 0;
    else
      return false;
  }
}

/// Layers I, I + 1, I + 2 are Conv, BatchNorm, PReLU and the convolution takes the fast kernels
/// (the ones with a store epilogue worth fusing into).
template <class Layers, std::size_t I>
constexpr bool conv_batch_norm_prelu_at() {
  if constexpr (I + 2 >= std::tuple_size_v<Layers>) {
    return false;
  } else {
    using C = std::tuple_element_t<I, Layers>;
    if constexpr (is_conv_layer<C>::value && is_batch_norm_layer<std::tuple_element_t<I + 1, Layers>>::value &&
                  is_prelu_layer<std::tuple_element_t<I + 2, Layers>>::value)
      return kernels::conv_fast_channels<kernels::arch_for<C::out_channels>>(C::out_channels);
    else
      return false;
  }
}

/// One value per bound layer of a tuple, computed by f.template operator()<Layer>().
template <class Layers, class F>
constexpr auto per_layer(F f) {
  return [&]<std::size_t... I>(std::index_sequence<I...>) {
    return std::array<index_t, sizeof...(I)>{f.template operator()<std::tuple_element_t<I, Layers>>()...};
  }(std::make_index_sequence<std::tuple_size_v<Layers>>{});
}

inline constexpr index_t no_mask = -2;     ///< the activation is dense
inline constexpr index_t input_mask = -1;  ///< the activation uses the network input's mask

/// For each layer, which mask describes its output: no_mask, input_mask, or its own index.
template <std::size_t N>
constexpr std::array<index_t, N> mask_sources(const std::array<index_t, N>& activity) {
  std::array<index_t, N> out{};
  for (std::size_t i = 0; i < N; ++i) {
    const index_t in = i == 0 ? input_mask : out[i - 1];
    const auto a = static_cast<Activity>(activity[i]);
    if (a == Activity::keeps)
      out[i] = in;
    else if ((a == Activity::conv || a == Activity::pool) && in != no_mask)
      out[i] = static_cast<index_t>(i);
    else
      out[i] = no_mask;
  }
  return out;
}

template <std::size_t N>
constexpr std::array<index_t, N + 1> prefix_sums(const std::array<index_t, N>& v) {
  std::array<index_t, N + 1> out{};
  for (std::size_t i = 0; i < N; ++i) out[i + 1] = out[i] + v[i];
  return out;
}

}  // namespace detail

template <class InputSpec, class... Specs>
class Sequential {
  static_assert(detail::is_input<InputSpec>::value,
                "Sequential's first argument must be Input<C,D,H,W>, the per-sample input shape");
  using binding = detail::bind_all<1, typename InputSpec::shape, PoolStack<>, TypeList<>, Specs...>;

 public:
  using layers = typename binding::layers;
  using in_shape = typename InputSpec::shape;
  using out_shape = typename binding::out_shape;
  static constexpr index_t num_layers = static_cast<index_t>(sizeof...(Specs));
  static constexpr index_t num_scales = 1;
  /// The `block{j}` names used: each Conv, DeConv and FC opens the next one.
  static constexpr index_t num_blocks = [] {
    index_t n = 0;
    for (const index_t opens : detail::per_layer<layers>([]<class L>() -> index_t { return L::opens_block ? 1 : 0; }))
      n += opens;
    return n;
  }();
  static_assert(num_layers >= 1, "Sequential needs at least one layer after Input<...>");

  /// The bound layer at index I (0-based; its position in error messages is I + 1).
  template <index_t I>
  using layer = std::tuple_element_t<static_cast<std::size_t>(I), layers>;

 public:
  static constexpr auto out_sizes = detail::per_layer<layers>([]<class L>() { return L::out_shape::size; });
  static constexpr auto in_sizes = detail::per_layer<layers>([]<class L>() { return L::in_shape::size; });
  static constexpr auto param_offsets = detail::prefix_sums(detail::per_layer<layers>([]<class L>() { return L::num_params; }));
  static constexpr auto state_offsets = detail::prefix_sums(detail::per_layer<layers>([]<class L>() { return L::num_state; }));
  static constexpr auto workspace_per_sample = detail::per_layer<layers>([]<class L>() { return L::workspace_per_sample; });
  static constexpr auto workspace_fixed = detail::per_layer<layers>([]<class L>() { return L::workspace_fixed; });
  static constexpr auto partners = detail::per_layer<layers>([]<class L>() { return detail::partner_of<L>(); });
  static constexpr auto activities =
      detail::per_layer<layers>([]<class L>() { return static_cast<index_t>(L::activity); });
  static constexpr auto out_masks = detail::mask_sources(activities);
  static constexpr auto out_voxels = detail::per_layer<layers>([]<class L>() { return L::out_shape::voxels; });
  static constexpr bool uses_masks = [] {
    for (std::size_t i = 0; i < out_masks.size(); ++i)
      if (out_masks[i] == static_cast<index_t>(i)) return true;
    return false;
  }();
  /// The sparse backward pass. Under the second convolution of a network whose first layer is a
  /// convolution fed by the input mask, every gradient is needed only where that layer's output
  /// mask is active: inactive voxels hold one activation per (sample, channel), so the parameter
  /// gradients need only the sum of dy over them, and the first layer needs no input gradient.
  /// From that convolution (sparse_top_layer) down to the first, gradients are computed at the
  /// active voxels only, with the inactive sums carried beside them (LayerContext::dy_inactive);
  /// the layers in between must be per-voxel layers that support it. -1: no such structure.
  static constexpr auto sparse_roles = detail::per_layer<layers>([]<class L>() -> index_t {
    index_t roles = 0;
    if constexpr (requires { L::sparse_backward; }) roles |= L::sparse_backward ? 1 : 0;
    if constexpr (requires { L::sparse_top; }) roles |= L::sparse_top ? 2 : 0;
    if constexpr (requires { L::sparse_bottom; }) roles |= L::sparse_bottom ? 4 : 0;
    return roles;
  });
  static constexpr index_t sparse_top_layer = [] {
    if (!uses_masks || out_masks[0] != 0 || (sparse_roles[0] & 4) == 0) return index_t{-1};
    for (std::size_t i = 1; i < sparse_roles.size(); ++i) {
      if ((sparse_roles[i] & 2) != 0) return static_cast<index_t>(i);
      if ((sparse_roles[i] & 1) == 0 || out_masks[i] != 0) return index_t{-1};
    }
    return index_t{-1};
  }();
  /// For each layer, whether it starts a Conv -> BatchNorm -> PReLU run fused in evaluation.
  static constexpr auto fused_starts = []<std::size_t... I>(std::index_sequence<I...>) {
    return std::array<bool, sizeof...(I)>{detail::conv_batch_norm_prelu_at<layers, I>()...};
  }(std::make_index_sequence<sizeof...(Specs)>{});
  /// For each layer, whether it is an SE whose scaling evaluation applies to the output of the
  /// MaxPool after it (see the file comment).
  static constexpr auto deferred_scales = []<std::size_t... I>(std::index_sequence<I...>) {
    return std::array<bool, sizeof...(I)>{detail::se_before_max_pool_at<layers, I>(partners)...};
  }(std::make_index_sequence<sizeof...(Specs)>{});
  /// For each layer, whether it starts a fused run whose output only an even MaxPool reads (after
  /// a deferred SE, which reads the active voxels and the first inactive one): the masked
  /// Winograd pass then writes one voxel of each idle tile (winograd::conv3d, idle_origins_only).
  static constexpr auto pooled_fused_outputs = []<std::size_t... I>(std::index_sequence<I...>) {
    return std::array<bool, sizeof...(I)>{(fused_starts[I] && (detail::even_max_pool_at<layers, I + 3>() ||
                                                              (I + 3 < sizeof...(I) && deferred_scales[I + 3] &&
                                                               detail::even_max_pool_at<layers, I + 4>())))...};
  }(std::make_index_sequence<sizeof...(Specs)>{});
  /// For each layer, whether it is an SE that evaluation with Winograd folds into the Conv after
  /// it (that convolution scales its input as it reads it; see the file comment).
  static constexpr auto folded_scales = []<std::size_t... I>(std::index_sequence<I...>) {
    return std::array<bool, sizeof...(I)>{detail::se_before_winograd_conv_at<layers, I>()...};
  }(std::make_index_sequence<sizeof...(Specs)>{});
  static constexpr bool has_folded_scales =
      std::find(folded_scales.begin(), folded_scales.end(), true) != folded_scales.end();
  static constexpr bool has_fusions = std::find(fused_starts.begin(), fused_starts.end(), true) != fused_starts.end() ||
                                      std::find(deferred_scales.begin(), deferred_scales.end(), true) != deferred_scales.end() ||
                                      has_folded_scales;
  static constexpr index_t num_params = param_offsets.back();
  static constexpr index_t num_state = state_offsets.back();
  static constexpr index_t max_size = std::max(*std::max_element(out_sizes.begin(), out_sizes.end()), in_shape::size);

  /// Outputs not kept under Run::recompute: a replayable layer's, and a first convolution's (its
  /// input, the network's, is always at hand, and with one input channel it is the cheapest
  /// convolution), except the last output (returned).
  static constexpr auto recomputable = [] {
    const auto replayable = detail::per_layer<layers>([]<class L>() -> index_t { return detail::replayable_layer<L>(); });
    std::array<bool, sizeof...(Specs)> r{};
    for (std::size_t i = 0; i + 1 < r.size(); ++i) r[i] = replayable[i] != 0;
    if (r.size() > 1 && detail::is_conv_layer<layer<0>>::value && in_shape::channels == 1) r[0] = true;
    return r;
  }();
  /// Outputs kept compact under Run::recompute (CompactActivations): those of the convolutions
  /// and pools with their own activity mask (whose backward passes read x, never y), except the
  /// last. The backward pass loads them into the recomputation buffers when a layer reads them.
  static constexpr auto compactable = [] {
    std::array<bool, sizeof...(Specs)> c{};
    for (std::size_t i = 0; i + 1 < c.size(); ++i) c[i] = !recomputable[i] && out_masks[i] == static_cast<index_t>(i);
    return c;
  }();
  /// Which recomputation buffer holds output i in the forward pass: alternating along a run of
  /// outputs not kept in the arena, so a layer's input and output are never the same buffer.
  /// Buffer 0 is the recomputation buffer, buffer 1 the first backward buffer (free until then).
  static constexpr auto recompute_slot = [] {
    std::array<index_t, sizeof...(Specs)> slot{};
    const auto out = [](std::size_t i) { return recomputable[i] || compactable[i]; };
    for (std::size_t i = 0; i < slot.size(); ++i) slot[i] = out(i) && i > 0 && out(i - 1) ? 1 - slot[i - 1] : 0;
    return slot;
  }();
  static constexpr index_t recompute_size = [] {
    index_t size = 0;
    for (std::size_t i = 0; i < recomputable.size(); ++i)
      if (recomputable[i] || compactable[i]) size = std::max(size, out_sizes[i]);
    return size;
  }();
  /// Recomputation saves memory: the replayable outputs left out outweigh its buffer (a network
  /// whose only replayable layers sit on small maps may not). Where it does not, Run::recompute
  /// is ignored, compaction included.
  static constexpr bool recompute_pays = [] {
    index_t left_out = 0;
    for (std::size_t i = 0; i < recomputable.size(); ++i)
      if (recomputable[i]) left_out += out_sizes[i];
    return left_out > recompute_size;
  }();
  static constexpr auto reads_input = detail::per_layer<layers>(
      []<class L>() -> index_t { return detail::reads_input_in_backward<L>() ? 1 : 0; });
  /// Which backward buffer (0 or 1) holds the gradient of output i; -1: the caller's dout. A
  /// layer whose backward runs in place (BatchNorm, PReLU, SE) writes its input gradient over
  /// its output gradient, so a run of them uses one buffer and leaves the other free for the
  /// outputs the pass recomputes.
  static constexpr auto gradient_of = [] {
    const auto in_place = detail::per_layer<layers>([]<class L>() -> index_t { return detail::backward_in_place<L>() ? 1 : 0; });
    std::array<index_t, sizeof...(Specs)> g{};
    g.back() = -1;
    for (std::size_t i = g.size() - 1; i > 0; --i) g[i - 1] = in_place[i] != 0 && g[i] >= 0 ? g[i] : (g[i] == 0 ? 1 : 0);
    return g;
  }();

  /// Byte offsets inside the arena for a given batch size.
  struct ArenaPlan {
    std::array<index_t, sizeof...(Specs)> output{};
    std::array<index_t, sizeof...(Specs)> workspace{};
    std::array<index_t, 2> gradient{};  ///< in the arena, or in Run::gradients (own_gradients false)
    index_t replay = 0;                 ///< the recomputation buffer, placed like `gradient`
    /// Output i is not kept in the arena (Run::recompute): in the forward pass it lives at
    /// `output[i]`, among the backward buffers like `gradient`.
    std::array<bool, sizeof...(Specs)> recomputed{};
    /// ... and it is kept compact (Run::compact) rather than computed again.
    std::array<bool, sizeof...(Specs)> compacted{};
    bool own_gradients = true;
    std::array<index_t, sizeof...(Specs)> mask{};  ///< own masks (conv and pool layers fed by a mask)
    index_t input_mask = 0;
    index_t total = 0;
  };
  static constexpr index_t gradient_buffer_bytes(index_t batch) {
    return detail::align_bytes(batch * max_size * static_cast<index_t>(sizeof(float)));
  }
  static constexpr index_t recompute_buffer_bytes(index_t batch) {
    return detail::align_bytes(batch * recompute_size * static_cast<index_t>(sizeof(float)));
  }
  /// Bytes of the backward buffers (see Run::gradients): the two ping-pong buffers, and with
  /// `recompute` the recomputation buffer.
  static constexpr index_t gradient_bytes(index_t batch, bool recompute = false) {
    return 2 * gradient_buffer_bytes(batch) + (recompute && recompute_pays ? recompute_buffer_bytes(batch) : 0);
  }
  /// with_gradients = false: the plan for a Run whose `gradients` points elsewhere.
  /// evaluation = true: the plan of an evaluation pass alone (Run::evaluation_plan), which holds
  /// no gradient buffers. recompute = true: the plan of Run::recompute.
  /// folded_scales: the evaluation plan of a pass that folds SEs into the Conv after them (the
  /// same size, its outputs in other buffers).
  static constexpr ArenaPlan arena_plan(index_t batch, bool with_gradients = true, bool evaluation = false,
                                        bool recompute = false, bool folded_scales = false) {
    if (evaluation) return evaluation_arena_plan(batch, folded_scales);
    ArenaPlan plan;
    index_t at = 0;
    for (std::size_t i = 0; i < out_sizes.size(); ++i) {
      plan.recomputed[i] = recompute && recompute_pays && (recomputable[i] || compactable[i]);
      plan.compacted[i] = plan.recomputed[i] && compactable[i];
      if (plan.recomputed[i]) continue;
      plan.output[i] = at;
      at += detail::align_bytes(batch * out_sizes[i] * static_cast<index_t>(sizeof(float)));
    }
    for (std::size_t i = 0; i < out_sizes.size(); ++i) {
      plan.workspace[i] = at;
      at += detail::align_bytes(batch * workspace_per_sample[i] + workspace_fixed[i]);
    }
    // The backward buffers: here, or at Run::gradients (offsets from there).
    plan.own_gradients = with_gradients;
    const index_t backward_base = with_gradients ? at : 0;
    for (std::size_t g = 0; g < plan.gradient.size(); ++g)
      plan.gradient[g] = backward_base + static_cast<index_t>(g) * gradient_buffer_bytes(batch);
    plan.replay = backward_base + 2 * gradient_buffer_bytes(batch);
    for (std::size_t i = 0; i < out_sizes.size(); ++i)
      if (plan.recomputed[i]) plan.output[i] = recompute_slot[i] == 0 ? plan.replay : plan.gradient[0];
    if (with_gradients) at += gradient_bytes(batch, recompute);
    plan.total = place_masks(plan, batch, at);
    return plan;
  }
  static constexpr index_t arena_bytes(index_t batch, bool with_gradients = true, bool evaluation = false,
                                       bool recompute = false) {
    return arena_plan(batch, with_gradients, evaluation, recompute).total;
  }

  static void init(float* params, float* state, Rng& rng) {
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (layer<I>::init(params + param_offsets[I], state + state_offsets[I], rng), ...);
    }(std::make_index_sequence<sizeof...(Specs)>{});
  }

  /// Runs every layer; returns the output, which lives in the arena.
  static const float* forward(const float* input, const Run& run) {
    const ArenaPlan plan = plan_of(run);
    if (run.compact == nullptr && std::find(plan.compacted.begin(), plan.compacted.end(), true) != plan.compacted.end())
      fail("Sequential::forward", "Run::recompute keeps the masked layers' outputs compact: it needs Run::compact");
    if constexpr (uses_masks) {
      if (run.sparse) {
        auto* mask = reinterpret_cast<kernels::mask_t*>(at(run, plan.input_mask));
        for (index_t n = 0; n < run.batch; ++n)
          kernels::input_activity(input + n * in_shape::size, in_shape::voxels, in_shape::channels,
                                  mask + n * in_shape::voxels);
      }
    }
    const float* x = input;
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      ((x = forward_one<I>(x, plan, run)), ...);
    }(std::make_index_sequence<sizeof...(Specs)>{});
    return x;
  }

  /// Given dout (the gradient of the output), writes every parameter gradient into `grads` and
  /// adds the input gradient into `din` unless it is null. Needs the arena of the forward pass.
  static void backward(const float* input, const float* dout, float* din, float* grads, const Run& run) {
    if (run.evaluation_only())
      fail("Sequential::backward",
           "the evaluation forward pass overwrote the layers' outputs as it went (Run::evaluation_plan); "
           "run it without (Network::set_fuse(false)) to take gradients in evaluation mode");
    if constexpr (has_fusions) {
      if (fuses(run))
        fail("Sequential::backward",
             "the evaluation forward pass fused Conv, BatchNorm and PReLU (and SE into the MaxPool or Conv after it) and left their own outputs unwritten; "
             "run it with Run::fuse = false (Network::set_fuse(false)) to take gradients in evaluation mode");
    }
    const ArenaPlan plan = plan_of(run);
    // Per (sample, channel) sums over the inactive voxels for the sparse backward pass, alternating
    // like the gradient buffers; empty when the pass is not used.
    std::array<std::vector<double>, 2> inactive;
    if (sparse_top_layer > 0 && run.sparse && din == nullptr) {
      index_t channels = 0;
      for (index_t i = 0; i < sparse_top_layer; ++i)
        channels = std::max(channels, out_sizes[static_cast<std::size_t>(i)] / out_voxels[static_cast<std::size_t>(i)]);
      for (auto& sums : inactive) sums.resize(static_cast<std::size_t>(run.batch * channels));
    }
    Held held;  // nothing recomputed yet
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (backward_one<sizeof...(Specs) - 1 - I>(input, dout, din, grads, plan, run, inactive, held), ...);
    }(std::make_index_sequence<sizeof...(Specs)>{});
  }

  /// Appends every tensor with its full name (prefix + block{j}.<layer>.<tensor>) and its offset
  /// inside this network's params or state buffer, moved by the given base offsets.
  static void describe(const std::string& prefix, TensorList& list, index_t param_base = 0, index_t state_base = 0) {
    int block = 0;
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (describe_one<I>(prefix, list, block, param_base, state_base), ...);
    }(std::make_index_sequence<sizeof...(Specs)>{});
  }

 private:
  /// Layer I is a MaxPool whose workspace (its argmax indices) a later MaxUnPool reads.
  static constexpr bool read_by_partner(std::size_t i) {
    return std::find(partners.begin(), partners.end(), static_cast<index_t>(i) + 1) != partners.end();
  }
  /// Layer i is the BatchNorm or PReLU of a fused run: the pass at its Conv computes its output.
  static constexpr bool fused_away_at(std::size_t i) {
    return (i >= 1 && fused_starts[i - 1]) || (i >= 2 && fused_starts[i - 2]);
  }
  /// Which of the two ping-pong buffers holds each output in an evaluation pass. Output i is
  /// written by layer i and read by layer i + 1 only, so buffer i % 2; a fused run (Conv at i
  /// writes output i + 2, read by layer i + 3) keeps input and output apart in it too. A Conv
  /// that an SE is folded into reads the output before the SE, of its own output's parity: with
  /// folds, the buffers follow the outputs the pass writes, each taking the buffer its input
  /// does not hold (the pool after a deferred SE writes a region of its own).
  static constexpr std::array<index_t, sizeof...(Specs)> evaluation_buffers(bool folds) {
    std::array<index_t, sizeof...(Specs)> buffer{};
    for (std::size_t i = 0; i < buffer.size(); ++i) buffer[i] = static_cast<index_t>(i % 2);
    if (!folds) return buffer;
    index_t source = -1;  // the output the next layer reads; -1: the network's input or a region of its own
    for (std::size_t i = 0; i < buffer.size(); ++i) {
      if (fused_away_at(i) || deferred_scales[i] || folded_scales[i]) continue;  // writes nothing
      const std::size_t written = fused_starts[i] ? i + 2 : i;
      if (follows(deferred_scales, i)) {
        source = -1;
        continue;
      }
      if (source >= 0) buffer[written] = 1 - buffer[static_cast<std::size_t>(source)];
      source = static_cast<index_t>(written);
    }
    return buffer;
  }
  static constexpr ArenaPlan evaluation_arena_plan(index_t batch, bool folds) {
    ArenaPlan plan;
    const index_t buffer = gradient_buffer_bytes(batch);
    const auto buffers = evaluation_buffers(folds);
    for (std::size_t i = 0; i < out_sizes.size(); ++i) plan.output[i] = buffers[i] * buffer;
    index_t at = 2 * buffer;
    index_t scratch = 0;
    for (std::size_t i = 0; i < out_sizes.size(); ++i)
      if (!read_by_partner(i))
        scratch = std::max(scratch, detail::align_bytes(batch * workspace_per_sample[i] + workspace_fixed[i]));
    for (std::size_t i = 0; i < out_sizes.size(); ++i) {
      if (read_by_partner(i)) continue;
      plan.workspace[i] = at;
    }
    at += scratch;
    // A pool after a deferred SE reads the output before the SE, which lives in the buffer the
    // pool's own output would take: it gets a region of its own (1/8 of its input).
    for (std::size_t i = 1; i < out_sizes.size(); ++i) {
      if (!follows(deferred_scales, i)) continue;
      plan.output[i] = at;
      at += detail::align_bytes(batch * out_sizes[i] * static_cast<index_t>(sizeof(float)));
    }
    for (std::size_t i = 0; i < out_sizes.size(); ++i) {
      if (!read_by_partner(i)) continue;
      plan.workspace[i] = at;
      at += detail::align_bytes(batch * workspace_per_sample[i] + workspace_fixed[i]);
    }
    plan.own_gradients = false;
    plan.total = place_masks(plan, batch, at);
    return plan;
  }
  /// Puts the activity masks (one byte per voxel, small) from `at` on; returns the end.
  static constexpr index_t place_masks(ArenaPlan& plan, index_t batch, index_t at) {
    if (uses_masks) {
      plan.input_mask = at;
      at += detail::align_bytes(batch * in_shape::voxels);
      for (std::size_t i = 0; i < out_masks.size(); ++i)
        if (out_masks[i] == static_cast<index_t>(i)) {
          plan.mask[i] = at;
          at += detail::align_bytes(batch * out_voxels[i]);
        }
    }
    return at;
  }
  static ArenaPlan plan_of(const Run& run) {
    const bool evaluation = run.evaluation_only();
    return arena_plan(run.batch, run.gradients == nullptr, evaluation, run.recompute && !evaluation, folds(run));
  }
  static std::byte* at(const Run& run, index_t offset) { return run.arena + offset; }
  /// Where layer i's output lives: in the arena, or among the backward buffers (recomputed).
  static std::byte* output_at(const Run& run, const ArenaPlan& plan, std::size_t i) {
    return (plan.recomputed[i] && !plan.own_gradients ? run.gradients : run.arena) + plan.output[i];
  }

  /// Which output each buffer the backward pass recomputes into holds (-1: none): [0] the
  /// recomputation buffer, [1 + g] backward buffer g while no gradient lives there.
  struct Held {
    std::array<index_t, 3> output{-1, -1, -1};
  };
  static float* held_buffer(const Run& run, const ArenaPlan& plan, std::size_t b) {
    if (b > 0) return reinterpret_cast<float*>(gradient_at(run, plan, b - 1));
    return reinterpret_cast<float*>((plan.own_gradients ? run.arena : run.gradients) + plan.replay);
  }

  using Replayer = void (*)(const float*, float*, const ArenaPlan&, const Run&);
  /// Runs layer I's forward pass again from x into y (x == y: in place, which the per-voxel
  /// replayable layers allow); a compacted output is loaded instead (see the file comment).
  template <std::size_t I>
  static void replay_one(const float* x, float* y, const ArenaPlan& plan, const Run& run) {
    if constexpr (compactable[I]) {
      if (plan.compacted[I]) {
        run.compact->load(run.compact_key + static_cast<index_t>(I), y, run.batch, out_voxels[I],
                          out_sizes[I] / out_voxels[I], run.sparse ? mask_of<out_masks[I]>(plan, run) : nullptr);
        return;
      }
    }
    if constexpr (recomputable[I]) {
      using L = layer<I>;
      const LayerContext ctx = context<I>(plan, run);
      if constexpr (requires(const float* a, float* b, const float* p, const LayerContext& c) { L::replay(a, b, p, c); })
        L::replay(x, y, run.params + param_offsets[I], ctx);
      else
        L::forward(x, y, run.params + param_offsets[I], run.state + state_offsets[I], ctx);
    }
  }
  /// Output i for the backward pass of layer i + 1: from the arena if kept there, else from a
  /// buffer in `usable` (recomputed from the nearest output at hand, or loaded if compacted).
  /// Along a run of recomputed outputs the buffers alternate when two are usable; with one, the
  /// per-voxel layers replay in place.
  static const float* ensure_output(index_t i, const float* input, const ArenaPlan& plan, const Run& run, Held& held,
                                    const std::array<bool, 3>& usable) {
    if (i < 0) return input;
    const auto k = static_cast<std::size_t>(i);
    if (!plan.recomputed[k]) return reinterpret_cast<const float*>(at(run, plan.output[k]));
    const auto holding = [&](index_t j) -> int {
      for (std::size_t b = 0; b < 3; ++b)
        if (usable[b] && held.output[b] == j) return static_cast<int>(b);
      return -1;
    };
    if (const int b = holding(i); b >= 0) return held_buffer(run, plan, static_cast<std::size_t>(b));
    // Walk down to an output at hand: kept, held, compacted, or the network's input (-1).
    index_t from = i;
    while (from >= 0 && plan.recomputed[static_cast<std::size_t>(from)] && !plan.compacted[static_cast<std::size_t>(from)] &&
           holding(from) < 0)
      --from;
    int source = from >= 0 ? holding(from) : -1;  // the buffer holding output `from`, or -1
    // The buffer to write next: not the source, and preferably not one holding an output below
    // i, which later layers of this backward pass may still read.
    const auto target = [&]() -> int {
      int pick = -1;
      for (int b = 0; b < 3; ++b) {
        if (!usable[static_cast<std::size_t>(b)] || b == source) continue;
        const index_t h = held.output[static_cast<std::size_t>(b)];
        if (pick < 0 || (h < 0 || h > i)) pick = b;
        if (h < 0 || h > i) break;
      }
      return pick < 0 ? source : pick;  // one usable buffer: in place
    };
    static constexpr auto replayers = []<std::size_t... I>(std::index_sequence<I...>) {
      return std::array<Replayer, sizeof...(Specs)>{&replay_one<I>...};
    }(std::make_index_sequence<sizeof...(Specs)>{});
    const bool load_first = from >= 0 && plan.recomputed[static_cast<std::size_t>(from)] && source < 0;  // compacted
    for (index_t next = load_first ? from : from + 1; next <= i; ++next) {
      // The input of the replay (a load reads none): the buffer just written, the kept output, or the grids.
      const float* x = next == from ? nullptr
                       : source >= 0 ? held_buffer(run, plan, static_cast<std::size_t>(source))
                       : next == 0   ? input
                                     : reinterpret_cast<const float*>(at(run, plan.output[static_cast<std::size_t>(next - 1)]));
      const int b = target();
      replayers[static_cast<std::size_t>(next)](x, held_buffer(run, plan, static_cast<std::size_t>(b)), plan, run);
      held.output[static_cast<std::size_t>(b)] = next;
      source = b;
    }
    return held_buffer(run, plan, static_cast<std::size_t>(source));
  }
  static bool fuses(const Run& run) { return run.fuse && run.mode == Mode::eval; }
  /// The pass folds each SE of folded_scales into the Winograd convolution after it.
  static bool folds(const Run& run) { return has_folded_scales && fuses(run) && run.winograd; }
  static std::byte* gradient_at(const Run& run, const ArenaPlan& plan, std::size_t which) {
    return (plan.own_gradients ? run.arena : run.gradients) + plan.gradient[which];
  }

  template <std::size_t I>
  static LayerContext context(const ArenaPlan& plan, const Run& run) {
    LayerContext ctx;
    ctx.batch = run.batch;
    ctx.mode = run.mode;
    ctx.workspace = at(run, plan.workspace[I]);
    if constexpr (partners[I] >= 1) ctx.partner_workspace = at(run, plan.workspace[partners[I] - 1]);
    ctx.seed = run.seed ^ (0xD6E8FEB86659FD93ULL * (I + 1));
    ctx.winograd = run.winograd;
    ctx.across = run.across;
    ctx.global_batch = run.across != nullptr ? run.global_batch : run.batch;
    ctx.first_sample = run.across != nullptr ? run.first_sample : 0;
    if (run.sparse) {
      ctx.in_mask = mask_of<(I == 0 ? detail::input_mask : out_masks[I == 0 ? 0 : I - 1])>(plan, run);
      if constexpr (out_masks[I] == static_cast<index_t>(I)) ctx.out_mask = mask_of<static_cast<index_t>(I)>(plan, run);
    }
    return ctx;
  }

  template <class L>
  static constexpr bool can_overwrite() {
    if constexpr (requires { L::can_overwrite_dx; })
      return L::can_overwrite_dx;
    else
      return false;
  }

  template <index_t Source>
  static const kernels::mask_t* mask_of(const ArenaPlan& plan, const Run& run) {
    if constexpr (Source == detail::no_mask || !uses_masks)
      return nullptr;
    else if constexpr (Source == detail::input_mask)
      return reinterpret_cast<const kernels::mask_t*>(at(run, plan.input_mask));
    else
      return reinterpret_cast<const kernels::mask_t*>(at(run, plan.mask[static_cast<std::size_t>(Source)]));
  }

  /// Computes layer I's own output mask from its input's (conv and pool layers).
  template <std::size_t I>
  static void compute_mask(const ArenaPlan& plan, const Run& run, const LayerContext& ctx) {
    using L = layer<I>;
    using In = typename L::in_shape;
    using Out = typename L::out_shape;
    auto* out = reinterpret_cast<kernels::mask_t*>(at(run, plan.mask[I]));
    // Sample by sample over the pool: done on one thread, the masks took ~5 % of MS3 inference.
    parallel_for(run.batch, [&](index_t first, index_t last, int) {
      for (index_t n = first; n < last; ++n) {
        const kernels::mask_t* in = ctx.in_mask + n * In::voxels;
        kernels::mask_t* o = out + n * Out::voxels;
        if constexpr (L::activity == Activity::conv)
          kernels::conv_activity(in, In::depth, In::height, In::width, L::kernel, L::stride, L::pad, o, Out::depth,
                                 Out::height, Out::width);
        else
          kernels::pool_activity(in, In::depth, In::height, In::width, L::window, o, Out::depth, Out::height,
                                 Out::width);
      }
    });
  }

  /// Layer i follows one marked in `marks` (deferred_scales: it is the MaxPool after a deferred
  /// SE; folded_scales: the Conv after a folded one).
  static constexpr bool follows(const std::array<bool, sizeof...(Specs)>& marks, std::size_t i) {
    return i > 0 && marks[i - 1];
  }

  /// The channel factors of the SE at layer I for every sample, [batch][C], from its input x
  /// (the MaxPool or Conv after it applies them).
  template <std::size_t I>
  static const float* se_factors(const float* x, const ArenaPlan& plan, const Run& run) {
    using SE = layer<I>;
    thread_local std::vector<float> areas, factors;  // the calling thread's; the workers get their addresses
    areas.resize(static_cast<std::size_t>(run.batch * SE::floats_per_sample));
    factors.resize(static_cast<std::size_t>(run.batch * SE::C));
    float* const area = areas.data();
    float* const out = factors.data();
    LayerContext se = context<I>(plan, run);
    se.workspace = reinterpret_cast<std::byte*>(area);
    const float* se_params = run.params + param_offsets[I];
    parallel_for(run.batch, [&](index_t first, index_t last, int) {
      for (index_t n = first; n < last; ++n) {
        SE::sample_factors(x, area + n * SE::floats_per_sample, se_params, se, n);
        std::copy_n(area + n * SE::floats_per_sample + SE::factors_at, SE::C, out + n * SE::C);
      }
    });
    return out;
  }

  template <std::size_t I>
  static const float* forward_one(const float* x, const ArenaPlan& plan, const Run& run) {
    if constexpr (fused_away_at(I)) {
      if (fuses(run)) return x;  // x is already this layer's output
    }
    if constexpr (deferred_scales[I]) {
      if (fuses(run)) return x;  // the MaxPool after it applies the scaling
    }
    if constexpr (folded_scales[I]) {
      if (folds(run)) return x;  // the Conv after it applies the scaling
    }
    auto* y = reinterpret_cast<float*>(output_at(run, plan, I));
    const LayerContext ctx = context<I>(plan, run);
    if constexpr (out_masks[I] == static_cast<index_t>(I)) {
      if (run.sparse) compute_mask<I>(plan, run, ctx);
    }
    const float* in_scale = nullptr;  // x is the folded SE's input: its factors
    if constexpr (follows(folded_scales, I)) {
      if (folds(run)) in_scale = se_factors<I - 1>(x, plan, run);
    }
    if constexpr (fused_starts[I]) {
      if (fuses(run)) {
        using BN = layer<I + 1>;
        alignas(64) float scale[BN::C], shift[BN::C];
        BN::eval_affine(run.params + param_offsets[I + 1], run.state + state_offsets[I + 1], scale, shift);
        auto* activated = reinterpret_cast<float*>(output_at(run, plan, I + 2));
        layer<I>::forward_batch_norm_prelu(x, activated, run.params + param_offsets[I], scale, shift,
                                           run.params + param_offsets[I + 2], ctx, in_scale, pooled_fused_outputs[I]);
        return activated;
      }
    }
    if constexpr (follows(deferred_scales, I)) {
      if (fuses(run)) {
        // x is the SE's input: its factors, then the pool, then the factors on the pooled maps.
        using Out = typename layer<I>::out_shape;
        const float* factors = se_factors<I - 1>(x, plan, run);
        layer<I>::forward(x, y, run.params + param_offsets[I], run.state + state_offsets[I], ctx);
        parallel_for(run.batch, [&](index_t first, index_t last, int) {
          for (index_t n = first; n < last; ++n)
            kernels::sample_scale<Out::channels>(y + n * Out::size, y + n * Out::size, Out::voxels,
                                                 factors + n * Out::channels, nullptr, true);
        });
        return y;
      }
    }
    if constexpr (follows(folded_scales, I)) {
      using C = layer<I>;
      const float* w = run.params + param_offsets[I];
      C::convolve(x, w, w + C::weight_count, y, ctx, kernels::NoEpilogue{}, in_scale);
    } else {
      layer<I>::forward(x, y, run.params + param_offsets[I], run.state + state_offsets[I], ctx);
    }
    if constexpr (compactable[I]) {
      if (plan.compacted[I])
        run.compact->store(run.compact_key + static_cast<index_t>(I), y, run.batch, out_voxels[I],
                           out_sizes[I] / out_voxels[I], run.sparse ? ctx.out_mask : nullptr);
    }
    return y;
  }

  template <std::size_t I>
  static void backward_one(const float* input, const float* dout, float* din, float* grads, const ArenaPlan& plan,
                           const Run& run, std::array<std::vector<double>, 2>& inactive, Held& held) {
    constexpr index_t dy_buffer = gradient_of[I];
    constexpr index_t dx_buffer = I == 0 ? -1 : gradient_of[I == 0 ? 0 : I - 1];
    constexpr bool in_place = I > 0 && dx_buffer == dy_buffer;
    // The buffers this layer's gradients leave free may hold recomputed outputs.
    if constexpr (dy_buffer >= 0) held.output[static_cast<std::size_t>(1 + dy_buffer)] = -1;
    if constexpr (dx_buffer >= 0) held.output[static_cast<std::size_t>(1 + dx_buffer)] = -1;
    const std::array<bool, 3> usable{true, dy_buffer != 0 && dx_buffer != 0, dy_buffer != 1 && dx_buffer != 1};
    const float* x = nullptr;
    if constexpr (I == 0)
      x = input;
    else if constexpr (reads_input[I] != 0)
      x = ensure_output(static_cast<index_t>(I) - 1, input, plan, run, held, usable);
    // A recomputed or compacted layer's backward pass does not read its output.
    const auto* y = plan.recomputed[I] ? nullptr : reinterpret_cast<const float*>(at(run, plan.output[I]));
    const float* dy = dy_buffer < 0 ? dout : reinterpret_cast<const float*>(gradient_at(run, plan, static_cast<std::size_t>(dy_buffer)));
    float* dx = nullptr;
    LayerContext ctx = context<I>(plan, run);
    const bool sparse_pass = static_cast<index_t>(I) <= sparse_top_layer && !inactive[0].empty();
    if (sparse_pass) {
      if (static_cast<index_t>(I) < sparse_top_layer) ctx.dy_inactive = inactive[(I + 1) % 2].data();
      if (I > 0) ctx.dx_inactive = inactive[I % 2].data();
    }
    if constexpr (I == 0) {
      dx = din;
    } else {
      dx = reinterpret_cast<float*>(gradient_at(run, plan, static_cast<std::size_t>(dx_buffer)));
      if constexpr (in_place || can_overwrite<layer<I>>())
        ctx.overwrite_dx = true;  // the layer writes every element: no zeroing pass (in place: over dy)
      else
        std::fill(dx, dx + run.batch * in_sizes[I], 0.0f);
    }
    layer<I>::backward(x, y, dy, dx, run.params + param_offsets[I], grads + param_offsets[I], ctx);
  }

  template <std::size_t I>
  static void describe_one(const std::string& prefix, TensorList& list, int& block, index_t param_base,
                           index_t state_base) {
    using L = layer<I>;
    if constexpr (L::opens_block) ++block;
    TensorList own;
    L::describe(own);
    for (auto& t : own) {
      t.name = prefix + "block" + std::to_string(block) + "." + std::string(L::name) + "." + t.name;
      t.offset += t.is_state ? state_base + state_offsets[I] : param_base + param_offsets[I];
      list.push_back(std::move(t));
    }
  }
};

}  // namespace dvs

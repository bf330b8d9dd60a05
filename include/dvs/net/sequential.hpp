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
/// output, every layer's workspace, and two ping-pong buffers for the backward pass.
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

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/assert.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/shape.hpp"
#include "dvs/layers/layer.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/max_unpool.hpp"

namespace dvs {

template <class... Ts>
struct TypeList {};

/// The parts of a forward or backward call that are the same for every layer.
struct Run {
  index_t batch = 1;
  Mode mode = Mode::eval;
  const float* params = nullptr;
  float* state = nullptr;
  std::byte* arena = nullptr;
  std::uint64_t seed = 0;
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

template <class L>
constexpr index_t partner_of() {
  if constexpr (requires { L::partner_position; })
    return L::partner_position;
  else
    return -1;
}


/// One value per bound layer of a tuple, computed by f.template operator()<Layer>().
template <class Layers, class F>
constexpr auto per_layer(F f) {
  return [&]<std::size_t... I>(std::index_sequence<I...>) {
    return std::array<index_t, sizeof...(I)>{f.template operator()<std::tuple_element_t<I, Layers>>()...};
  }(std::make_index_sequence<std::tuple_size_v<Layers>>{});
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
  static constexpr index_t num_params = param_offsets.back();
  static constexpr index_t num_state = state_offsets.back();
  static constexpr index_t max_size = std::max(*std::max_element(out_sizes.begin(), out_sizes.end()), in_shape::size);

  /// Byte offsets inside the arena for a given batch size.
  struct ArenaPlan {
    std::array<index_t, sizeof...(Specs)> output{};
    std::array<index_t, sizeof...(Specs)> workspace{};
    std::array<index_t, 2> gradient{};
    index_t total = 0;
  };
  static constexpr ArenaPlan arena_plan(index_t batch) {
    ArenaPlan plan;
    index_t at = 0;
    for (std::size_t i = 0; i < out_sizes.size(); ++i) {
      plan.output[i] = at;
      at += detail::align_bytes(batch * out_sizes[i] * static_cast<index_t>(sizeof(float)));
    }
    for (std::size_t i = 0; i < out_sizes.size(); ++i) {
      plan.workspace[i] = at;
      at += detail::align_bytes(batch * workspace_per_sample[i] + workspace_fixed[i]);
    }
    for (auto& g : plan.gradient) {
      g = at;
      at += detail::align_bytes(batch * max_size * static_cast<index_t>(sizeof(float)));
    }
    plan.total = at;
    return plan;
  }
  static constexpr index_t arena_bytes(index_t batch) { return arena_plan(batch).total; }

  static void init(float* params, float* state, Rng& rng) {
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (layer<I>::init(params + param_offsets[I], state + state_offsets[I], rng), ...);
    }(std::make_index_sequence<sizeof...(Specs)>{});
  }

  /// Runs every layer; returns the output, which lives in the arena.
  static const float* forward(const float* input, const Run& run) {
    const ArenaPlan plan = arena_plan(run.batch);
    const float* x = input;
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      ((x = forward_one<I>(x, plan, run)), ...);
    }(std::make_index_sequence<sizeof...(Specs)>{});
    return x;
  }

  /// Given dout (the gradient of the output), writes every parameter gradient into `grads` and
  /// adds the input gradient into `din` unless it is null. Needs the arena of the forward pass.
  static void backward(const float* input, const float* dout, float* din, float* grads, const Run& run) {
    const ArenaPlan plan = arena_plan(run.batch);
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (backward_one<sizeof...(Specs) - 1 - I>(input, dout, din, grads, plan, run), ...);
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
  static std::byte* at(const Run& run, index_t offset) { return run.arena + offset; }

  template <std::size_t I>
  static LayerContext context(const ArenaPlan& plan, const Run& run) {
    LayerContext ctx;
    ctx.batch = run.batch;
    ctx.mode = run.mode;
    ctx.workspace = at(run, plan.workspace[I]);
    if constexpr (partners[I] >= 1) ctx.partner_workspace = at(run, plan.workspace[partners[I] - 1]);
    ctx.seed = run.seed ^ (0xD6E8FEB86659FD93ULL * (I + 1));
    return ctx;
  }

  template <std::size_t I>
  static const float* forward_one(const float* x, const ArenaPlan& plan, const Run& run) {
    auto* y = reinterpret_cast<float*>(at(run, plan.output[I]));
    layer<I>::forward(x, y, run.params + param_offsets[I], run.state + state_offsets[I], context<I>(plan, run));
    return y;
  }

  template <std::size_t I>
  static void backward_one(const float* input, const float* dout, float* din, float* grads, const ArenaPlan& plan,
                           const Run& run) {
    const float* x = I == 0 ? input : reinterpret_cast<const float*>(at(run, plan.output[I - 1]));
    const auto* y = reinterpret_cast<const float*>(at(run, plan.output[I]));
    const float* dy =
        I + 1 == sizeof...(Specs) ? dout : reinterpret_cast<const float*>(at(run, plan.gradient[(I + 1) % 2]));
    float* dx = nullptr;
    if constexpr (I == 0) {
      dx = din;
    } else {
      dx = reinterpret_cast<float*>(at(run, plan.gradient[I % 2]));
      std::fill(dx, dx + run.batch * in_sizes[I], 0.0f);
    }
    layer<I>::backward(x, y, dy, dx, run.params + param_offsets[I], grads + param_offsets[I], context<I>(plan, run));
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

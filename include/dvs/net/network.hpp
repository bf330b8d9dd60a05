#pragma once
/// \file
/// Network<Arch>: an architecture (Sequential or MultiScale) with its memory: parameters,
/// gradients, non-trainable state and the activation arena, plus its ModelInfo.
///
/// Memory is taken as it is needed: the gradient buffer at the first backward pass (or
/// gradients() call), and the arena grows to the largest plan asked for. A fused evaluation
/// pass (the default in Mode::eval) lays its arena out for evaluation alone (Run::evaluation_plan),
/// so a network that only classifies never holds a training-sized arena. Training keeps only the
/// outputs its backward pass cannot cheaply compute again (Run::recompute, set_recompute).
///
/// Input: scale-major float grids `[num_scales][batch][in_shape::size]` (NDHWC per sample;
/// for occupancy grids the voxel (ix, iy, iz) of an n^3 grid is at (ix * n + iy) * n + iz).
/// forward() returns the logits `[batch][num_classes]`; predict() the class probabilities.
/// Runs are deterministic for a fixed seed: initialisation and dropout draw from dvs::Rng.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/error.hpp"
#include "dvs/layers/layer.hpp"
#include "dvs/net/model_info.hpp"
#include "dvs/net/sequential.hpp"

namespace dvs {

/// A network whose classifier width is a run-time value (MultiScale and the ready-made models).
template <class A>
concept RuntimeClassArchitecture = requires(index_t n) {
  typename A::in_shape;
  { A::num_scales } -> std::convertible_to<index_t>;
  { A::num_state } -> std::convertible_to<index_t>;
  { A::param_count(n) } -> std::convertible_to<index_t>;
  { A::arena_bytes(n, n) } -> std::convertible_to<index_t>;
};

/// A network whose every shape is compile-time (a Sequential ending in its own FC<Nc>).
template <class A>
concept StaticArchitecture = requires {
  typename A::in_shape;
  typename A::out_shape;
  { A::num_scales } -> std::convertible_to<index_t>;
  { A::num_params } -> std::convertible_to<index_t>;
  { A::num_state } -> std::convertible_to<index_t>;
};

template <class A>
concept Architecture = RuntimeClassArchitecture<A> || StaticArchitecture<A>;

/// An architecture's forward and backward passes behind one non-inline door. Where nothing says
/// otherwise they are instantiated in each translation unit that uses them, as any template; a
/// program whose many files share a few models can compile them once instead
/// (dvs/net/prebuilt_models.hpp declares the ready-made ones so, for the dvs_prebuilt
/// library), which is most of those files' build time.
template <Architecture Arch>
struct ArchitecturePasses {
  static const float* forward(const float* grids, const Run& run);
  static void backward(const float* grids, const float* dlogits, float* grads, const Run& run);
};

// Defined outside the class, so not inline: an explicit instantiation declaration then keeps
// every translation unit that sees it from instantiating the passes again.
template <Architecture Arch>
const float* ArchitecturePasses<Arch>::forward(const float* grids, const Run& run) {
  return Arch::forward(grids, run);
}
template <Architecture Arch>
void ArchitecturePasses<Arch>::backward(const float* grids, const float* dlogits, float* grads, const Run& run) {
  Arch::backward(grids, dlogits, nullptr, grads, run);
}

template <Architecture Arch>
class Network {
 public:
  using arch = Arch;
  /// True for the ready-made models: the class count is given to the constructor.
  static constexpr bool runtime_classes = RuntimeClassArchitecture<Arch>;
  static constexpr index_t num_scales = Arch::num_scales;
  static constexpr index_t sample_size = Arch::in_shape::size;  ///< floats per sample and scale
  static constexpr index_t num_state = Arch::num_state;

  /// A network for `classes` classes (the models with a run-time classifier width).
  Network(index_t classes, std::uint64_t seed)
    requires runtime_classes
      : Network(checked_classes(classes), seed, 0) {}
  /// A network whose class count is part of its type.
  explicit Network(std::uint64_t seed = 1)
    requires(!runtime_classes)
      : Network(Arch::out_shape::size, seed, 0) {}

  index_t num_classes() const { return classes_; }
  index_t num_params() const { return static_cast<index_t>(params_.size()); }

  /// Draws every parameter anew (PyTorch's default schemes) and resets the state.
  void initialize(std::uint64_t seed) {
    seed_ = seed;
    step_ = 0;
    Rng rng(seed);
    if constexpr (runtime_classes)
      Arch::init(params_.data(), state_.data(), rng, classes_);
    else
      Arch::init(params_.data(), state_.data(), rng);
    grads_.zero();
  }

  /// Runs the network on the samples of `grids`, scale-major `[num_scales][batch][sample]`: the
  /// batch is grids.size() / (num_scales * sample_size), which must divide it. The logits
  /// (`[batch][num_classes]`) stay valid until the next forward. backward() reads `grids` again:
  /// they must stay alive and unchanged until then.
  std::span<const float> forward(std::span<const float> grids, Mode mode) {
    const index_t batch = batch_of(grids.size(), "Network::forward");
    return {forward(grids.data(), batch, mode), static_cast<std::size_t>(batch * classes_)};
  }

  /// As above, for `batch` samples at `grids` (num_scales * batch * sample_size floats; not
  /// checked: prefer the span overload). In training mode BatchNorm uses batch statistics and
  /// updates its running statistics.
  const float* forward(const float* grids, index_t batch, Mode mode) {
    if (batch < 1) fail("Network::forward", "batch size must be at least 1, got " + std::to_string(batch));
    // Data-parallel training: BatchNorm normalises over the whole batch of every worker.
    const bool distributed = mode == Mode::train && across_ != nullptr;
    index_t whole_batch = batch, first_sample = 0;
    if (distributed) {
      // Every worker's share, so each knows the whole batch and where its own samples start in it
      // (DropOut's masks follow the sample's place in the whole batch).
      std::vector<double> shares(static_cast<std::size_t>(across_->workers()), 0.0);
      shares[static_cast<std::size_t>(across_->rank())] = static_cast<double>(batch);
      across_->sum(std::span<double>(shares));
      whole_batch = 0;
      for (int w = 0; w < across_->workers(); ++w) {
        if (w == across_->rank()) first_sample = whole_batch;
        whole_batch += static_cast<index_t>(shares[static_cast<std::size_t>(w)]);
      }
    }
    if (mode == Mode::train && whole_batch < 2 && has_batch_norm())
      fail("Network::forward", "training with BatchNorm needs a batch of at least 2 samples");
    reserve(arena_bytes(batch, mode));
    run_.across = distributed ? across_ : nullptr;
    run_.global_batch = whole_batch;
    run_.first_sample = first_sample;
    run_.batch = batch;
    run_.classes = classes_;
    run_.mode = mode;
    run_.params = params_.data();
    run_.state = state_.data();
    run_.arena = arena_.data();
    run_.seed = seed_ ^ (0x9E3779B97F4A7C15ULL * ++step_);
    run_.sparse = sparse_;
    run_.fuse = fuse_;
    run_.winograd = winograd_;
    run_.evaluation_plan = evaluation_plan(mode);
    run_.recompute = recompute_;
    run_.compact = &compact_;
    last_input_ = grids;
    return ArchitecturePasses<Arch>::forward(grids, run_);
  }

  /// Gradients of every parameter for the last forward pass, given d loss / d logits
  /// (`[batch][num_classes]` of that pass), into gradients(). Reads the grids that forward was
  /// given, which must still be alive and unchanged.
  void backward(std::span<const float> dlogits) {
    if (last_input_ == nullptr) fail("Network::backward", "call forward before backward");
    const auto expected = static_cast<std::size_t>(run_.batch * classes_);
    if (dlogits.size() != expected)
      fail("Network::backward", std::to_string(dlogits.size()) + " logit gradients for the last forward's " +
                                    std::to_string(run_.batch) + " x " + std::to_string(classes_) + " logits");
    backward(dlogits.data());
  }

  /// As above, `dlogits` pointing at batch * num_classes floats (not checked).
  void backward(const float* dlogits) {
    if (last_input_ == nullptr) fail("Network::backward", "call forward before backward");
    if (run_.evaluation_plan)
      fail("Network::backward",
           "the last forward pass was a fused evaluation, which keeps no activations for backward; "
           "set_fuse(false) runs evaluation layer by layer and keeps them");
    ArchitecturePasses<Arch>::backward(last_input_, dlogits, gradients().data(), run_);
  }

  /// Class probabilities `[batch][num_classes]` in evaluation mode; the batch as forward()'s.
  std::vector<float> predict(std::span<const float> grids) {
    return predict(grids.data(), batch_of(grids.size(), "Network::predict"));
  }

  /// As above, for `batch` samples at `grids` (not checked: prefer the span overload).
  std::vector<float> predict(const float* grids, index_t batch) {
    const float* logits = forward(grids, batch, Mode::eval);
    const index_t num_classes = classes_;
    std::vector<float> probabilities(static_cast<std::size_t>(batch * num_classes));
    for (index_t n = 0; n < batch; ++n) {
      const float* z = logits + n * num_classes;
      float top = z[0];
      for (index_t c = 1; c < num_classes; ++c) top = std::max(top, z[c]);
      double sum = 0.0;
      for (index_t c = 0; c < num_classes; ++c) sum += std::exp(static_cast<double>(z[c] - top));
      for (index_t c = 0; c < num_classes; ++c)
        probabilities[static_cast<std::size_t>(n * num_classes + c)] =
            static_cast<float>(std::exp(static_cast<double>(z[c] - top)) / sum);
    }
    return probabilities;
  }

  std::span<float> parameters() { return params_.span(); }
  std::span<const float> parameters() const { return params_.span(); }
  /// Data-parallel training (core/batch_reduction.hpp): training passes sum BatchNorm's batch
  /// statistics over these workers, each of which passes its share of the batch to forward()
  /// (at least one sample each: a worker that throws leaves the others waiting in a collective).
  /// The reduction must outlive its use; null (the default): this process alone. Trainer sums
  /// the gradients and the loss's sample count over the same workers.
  void set_batch_reduction(const BatchReduction* across) { across_ = across; }
  const BatchReduction* batch_reduction() const { return across_; }

  /// The gradient buffer (num_params() floats, zero until a backward pass), allocated at the
  /// first call: a network that only classifies never holds it.
  std::span<float> gradients() {
    if (grads_.size() == 0) grads_.resize(num_params());
    return grads_.span();
  }
  /// Empty until the first backward pass or non-const gradients() call.
  std::span<const float> gradients() const { return grads_.span(); }
  std::span<float> state() { return state_.span(); }
  std::span<const float> state() const { return state_.span(); }

  /// Every tensor with its PyTorch name, shape and place in parameters() or state().
  TensorList tensors() const {
    TensorList list;
    if constexpr (runtime_classes)
      Arch::describe("", list, classes_);
    else
      Arch::describe("", list);
    return list;
  }

  ModelInfo& info() { return info_; }
  const ModelInfo& info() const { return info_; }
  std::uint64_t seed() const { return seed_; }
  /// Forward passes so far; with the seed it fixes the next dropout masks (saved for resuming).
  std::uint64_t step() const { return step_; }
  void set_step(std::uint64_t step) { step_ = step; }
  void set_seed(std::uint64_t seed) { seed_ = seed; }
  /// Skip the empty parts of sparse grids (on by default; off runs every layer densely, for
  /// comparison: both give the same numbers to float rounding).
  void set_sparse(bool on) { sparse_ = on; }
  bool sparse() const { return sparse_; }
  /// Run Conv -> BatchNorm -> PReLU as one pass in evaluation (on by default; see Sequential),
  /// in an arena laid out for evaluation alone. Off computes layer by layer, for comparison,
  /// keeping every output: backward may then follow an evaluation forward.
  void set_fuse(bool on) { fuse_ = on; }
  bool fuse() const { return fuse_; }
  /// Let 3x3x3 stride-1 convolutions use Winograd F(2x2x2, 3x3x3) (on by default; off: the
  /// direct kernels, for comparison: both give the same numbers to float rounding).
  void set_winograd(bool on) { winograd_ = on; }
  bool winograd() const { return winograd_; }
  /// Keep only the activations the backward pass cannot cheaply compute again (on by default:
  /// BatchNorm, PReLU and SE outputs are recomputed from the convolution outputs; see Sequential);
  /// off keeps every layer's output, for comparison. Both give the same gradients bit for bit.
  void set_recompute(bool on) { recompute_ = on; }
  bool recompute() const { return recompute_; }
  /// Bytes of activation memory a batch needs: for a training pass, or for an evaluation pass
  /// as this network runs it (laid out for evaluation alone unless set_fuse(false)).
  /// Bytes of the compact outputs kept for backward beside the arena (Run::recompute): as large
  /// as the sparsest batches seen so far needed, since they depend on the grids' activity.
  index_t compact_bytes() const { return compact_.bytes(); }
  index_t arena_bytes(index_t batch, Mode mode = Mode::train) const {
    const bool evaluation = evaluation_plan(mode);
    const bool recompute = recompute_ && !evaluation;
    if constexpr (runtime_classes)
      return Arch::arena_bytes(batch, classes_, evaluation, recompute);
    else
      return Arch::arena_bytes(batch, true, evaluation, recompute);
  }

 private:
  Network(index_t classes, std::uint64_t seed, int)
      : classes_(classes), params_(param_count(classes)), state_(num_state) {
    initialize(seed);
    info_.grid_size = Arch::in_shape::depth;
    info_.input_channels = Arch::in_shape::channels;
    if constexpr (requires { Arch::model_type; }) info_.model_type = std::string(Arch::model_type);
    if constexpr (requires { Arch::default_voxel_sizes; })
      info_.voxel_sizes.assign(Arch::default_voxel_sizes.begin(), Arch::default_voxel_sizes.end());
  }
  static index_t checked_classes(index_t classes) {
    if (classes < 1) fail("Network", "a classifier needs at least 1 class, got " + std::to_string(classes));
    return classes;
  }
  static index_t param_count(index_t classes) {
    if constexpr (runtime_classes)
      return Arch::param_count(classes);
    else
      return Arch::num_params;
  }
  bool has_batch_norm() const { return num_state > 0; }
  /// A pass in `mode` runs in the arena laid out for evaluation alone (fused evaluation).
  bool evaluation_plan(Mode mode) const { return mode == Mode::eval && fuse_; }
  /// Grows the arena to `bytes`; a smaller plan runs in the larger arena already there.
  void reserve(index_t bytes) {
    if (bytes > arena_.size()) arena_.resize(bytes);
  }

  index_t classes_;

  AlignedBuffer<float> params_, grads_, state_;
  AlignedBuffer<std::byte> arena_;
  CompactActivations compact_;
  Run run_;
  const BatchReduction* across_ = nullptr;
  const float* last_input_ = nullptr;

  /// The batch that `floats` input values make; an error naming `where` unless whole and >= 1.
  index_t batch_of(std::size_t floats, const char* where) const {
    const auto per_sample = static_cast<std::size_t>(num_scales * sample_size);
    if (floats == 0 || floats % per_sample != 0)
      fail(where, std::to_string(floats) + " input values are not a whole number of samples of " + std::to_string(num_scales) +
                      " x " + std::to_string(sample_size) + " voxels");
    return static_cast<index_t>(floats / per_sample);
  }
  std::uint64_t seed_ = 1, step_ = 0;
  bool sparse_ = true;
  bool fuse_ = true;
  bool winograd_ = true;
  bool recompute_ = true;
  ModelInfo info_;
};

/// A Network<Arch> for `classes` classes whatever its kind: the class count is passed on to a
/// run-time classifier, and checked against a compile-time one.
template <Architecture Arch>
Network<Arch> make_network(index_t classes, std::uint64_t seed) {
  if constexpr (Network<Arch>::runtime_classes) {
    return Network<Arch>(classes, seed);
  } else {
    if (classes != Arch::out_shape::size)
      fail("make_network", std::to_string(classes) + " classes for a network of " +
                               std::to_string(Arch::out_shape::size) + " outputs");
    return Network<Arch>(seed);
  }
}

}  // namespace dvs

// Evaluation-mode fusion (Sequential, Run::fuse): Conv -> BatchNorm -> PReLU in one pass gives
// the layer-by-layer numbers to float rounding, SE scaled after the MaxPool or folded into the
// Winograd Conv after it gives them bit for bit, dense and with activity masks, on small networks
// with non-trivial BatchNorm statistics and slopes and on the full MS1_DVS and MS3_DVS.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <vector>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/error.hpp"
#include "dvs/core/random.hpp"
#include "dvs/net/models.hpp"
#include "dvs/net/network.hpp"
#include "occupancy_grids.hpp"

using namespace dvs;

namespace {

using Small = Sequential<Input<1, 12, 12, 12>,                    //
                         Conv<16, 3>, BatchNorm, PReLU, SE<4>,    // 12 -> 10
                         Conv<32, 3>, BatchNorm, PReLU>;          // 10 -> 8, ends on a fused PReLU
static_assert(Small::fused_starts[0] && Small::fused_starts[4]);
static_assert(std::count(Small::fused_starts.begin(), Small::fused_starts.end(), true) == 2);
// FC -> BatchNorm -> PReLU and convolutions off the fast kernels stay layer by layer.
static_assert(std::count(DVSExtractor<>::fused_starts.begin(), DVSExtractor<>::fused_starts.end(), true) == 4);
static_assert(!Sequential<Input<1, 6, 6, 6>, Conv<3, 3>, BatchNorm, PReLU>::has_fusions);
// The extractor's two SE -> MaxPool pairs scale after the pool; not before a pool a MaxUnPool reads.
static_assert(std::count(DVSExtractor<>::deferred_scales.begin(), DVSExtractor<>::deferred_scales.end(), true) == 2);
static_assert(!Sequential<Input<2, 8, 8, 8>, SE<1>, MaxPool<2>, MaxUnPool<2>>::deferred_scales[0]);
static_assert(Sequential<Input<2, 8, 8, 8>, SE<1>, MaxPool<2>, MaxPool<2>>::deferred_scales[0]);

/// Convolutions off the fast kernels (3 and 5 channels): no Conv fusion, so the SE -> MaxPool
/// deferral is the only difference between the fused and the layer-by-layer pass.
using Deferring = Sequential<Input<1, 10, 10, 10>,                  //
                             Conv<3, 3>, BatchNorm, PReLU, SE<1>,   // 10 -> 8
                             MaxPool<2>,                            // 8 -> 4
                             Conv<5, 3>, BatchNorm, PReLU, SE<1>,   // 4 -> 2
                             MaxPool<2>>;                           // 2 -> 1, a pool last
static_assert(std::count(Deferring::fused_starts.begin(), Deferring::fused_starts.end(), true) == 0);
static_assert(Deferring::deferred_scales[3] && Deferring::deferred_scales[8] && Deferring::has_fusions);

/// Winograd-sized convolutions (16 channels) after each SE and no BatchNorm: folding the SEs
/// into the convolutions after them is the only difference between the fused and the
/// layer-by-layer pass.
using Folding = Sequential<Input<1, 12, 12, 12>,            //
                           Conv<16, 3>, PReLU, SE<4>,       // 12 -> 10 (direct: one input channel)
                           Conv<16, 3>, ReLU, SE<4>,        // 10 -> 8
                           Conv<16, 3>>;                    // 8 -> 6, a convolution last
static_assert(Folding::folded_scales[2] && Folding::folded_scales[5] && Folding::has_fusions);
static_assert(std::count(Folding::fused_starts.begin(), Folding::fused_starts.end(), true) == 0);
static_assert(std::count(Folding::deferred_scales.begin(), Folding::deferred_scales.end(), true) == 0);
// The extractor's two SEs before a convolution (32 and 64 channels) are folded into it.
static_assert(std::count(DVSExtractor<>::folded_scales.begin(), DVSExtractor<>::folded_scales.end(), true) == 2);
// Its second and fourth convolutions feed an SE and a MaxPool<2> only: their idle tiles get one voxel.
static_assert(DVSExtractor<>::pooled_fused_outputs[4] && DVSExtractor<>::pooled_fused_outputs[13]);
static_assert(std::count(DVSExtractor<>::pooled_fused_outputs.begin(), DVSExtractor<>::pooled_fused_outputs.end(), true) == 2);
static_assert(!Sequential<Input<1, 6, 6, 6>, Conv<3, 3>, SE<1>, Conv<3, 3>>::has_fusions);

/// A fused Winograd run (the second convolution) whose output only a deferred SE and a MaxPool<2>
/// read: its idle tiles get their first voxel alone.
using Pooling = Sequential<Input<1, 12, 12, 12>,                    //
                           Conv<16, 3>, PReLU,                      // 12 -> 10 (direct)
                           Conv<16, 3>, BatchNorm, PReLU, SE<4>,    // 10 -> 8 (Winograd, fused)
                           MaxPool<2>>;                             // 8 -> 4
static_assert(Pooling::fused_starts[2] && Pooling::deferred_scales[5] && Pooling::pooled_fused_outputs[2]);
static_assert(!Small::pooled_fused_outputs[0] && !Small::pooled_fused_outputs[4]);  // a Conv and the output read them

/// An evaluation pass of `batch` samples over these buffers (Sequential's own arena plan).
Run evaluation_run(index_t batch, AlignedBuffer<float>& params, AlignedBuffer<float>& state, AlignedBuffer<std::byte>& arena) {
  Run run;
  run.batch = batch;
  run.mode = Mode::eval;
  run.params = params.data();
  run.state = state.data();
  run.arena = arena.data();
  return run;
}

/// max |a - b| / max(1, |b|).
double worst_scaled_error(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i)
    worst = std::max(worst, std::fabs(double{a[i]} - b[i]) / std::max(1.0, std::fabs(double{b[i]})));
  return worst;
}

/// BatchNorm statistics and affine, and PReLU slopes, away from their initial values (running
/// mean 0, variance 1, gamma 1, beta 0, slope 0.25), so a fold that drops any of them shows.
void randomize_norms_and_slopes(const TensorList& tensors, float* params, float* state, Rng& rng) {
  for (const auto& t : tensors) {
    float* values = (t.is_state ? state : params) + t.offset;
    const bool bn = t.name.find(".bn.") != std::string::npos, prelu = t.name.find(".prelu.") != std::string::npos;
    for (index_t i = 0; i < t.count; ++i) {
      if (bn && t.name.ends_with("running_mean"))
        values[i] = static_cast<float>(0.3 * rng.normal());
      else if (bn && t.name.ends_with("running_var"))
        values[i] = static_cast<float>(rng.uniform(0.3, 2.0));
      else if (bn && t.name.ends_with("weight"))
        values[i] = static_cast<float>(rng.uniform(0.5, 1.5) * (rng.bernoulli(0.2) ? -1.0 : 1.0));
      else if (bn && t.name.ends_with("bias"))
        values[i] = static_cast<float>(0.3 * rng.normal());
      else if (prelu)
        values[i] = static_cast<float>(rng.uniform(-0.3, 1.2));
    }
  }
}

/// A network's parameters (BatchNorm and PReLU away from their initial values), state and arena
/// (Sequential's own plan), with an evaluation Run over them.
template <class Net>
struct RandomizedEvaluation {
  AlignedBuffer<float> params{Net::num_params}, state{Net::num_state};
  AlignedBuffer<std::byte> arena;
  typename Net::ArenaPlan plan;
  Run run;
  RandomizedEvaluation(index_t batch, Rng& rng) : arena(Net::arena_bytes(batch)), plan(Net::arena_plan(batch)) {
    Net::init(params.data(), state.data(), rng);
    TensorList tensors;
    Net::describe("", tensors);
    randomize_norms_and_slopes(tensors, params.data(), state.data(), rng);
    run = evaluation_run(batch, params, state, arena);
  }
};

}  // namespace

TEST_CASE("fused Conv, BatchNorm, PReLU equals the layer-by-layer evaluation: dense and sparse") {
  constexpr index_t batch = 3;
  Rng rng(5);
  RandomizedEvaluation<Small> net(batch, rng);
  auto& arena = net.arena;
  const auto& plan = net.plan;
  Run& run = net.run;

  // Both convolution paths take the epilogue: the direct kernels and Winograd.
  for (const bool winograd : {false, true}) {
    for (const bool sparse : {false, true}) {
      CAPTURE(winograd);
      CAPTURE(sparse);
      run.winograd = winograd;
      run.sparse = sparse;
      std::vector<float> input;
      if (sparse) {
        input = test::occupancy_grids(1, batch, 12, 11, 2);  // sample 1 empty
      } else {
        input.resize(static_cast<std::size_t>(batch * Small::in_shape::size));
        for (auto& v : input) v = static_cast<float>(rng.normal());
      }
      run.fuse = false;
      const float* y = Small::forward(input.data(), run);
      const std::vector<float> unfused(y, y + batch * Small::out_shape::size);

      // NaN everywhere, so the outputs the fused pass must not need (Conv's, BatchNorm's) show.
      std::memset(arena.data(), 0xFF, static_cast<std::size_t>(arena.size()));
      run.fuse = true;
      y = Small::forward(input.data(), run);
      CHECK(reinterpret_cast<const std::byte*>(y) == arena.data() + plan.output[6]);  // PReLU's buffer
      const std::vector<float> fused(y, y + batch * Small::out_shape::size);
      CHECK(worst_scaled_error(fused, unfused) <= 1e-4);
      for (const std::size_t skipped : {0, 1, 4, 5}) {
        CAPTURE(skipped);
        CHECK(std::isnan(*reinterpret_cast<const float*>(arena.data() + plan.output[skipped])));
      }
    }
  }
}

namespace {

/// The evaluation of `batch` samples (sides `side`; sparse: occupancy grids, sample 1 empty)
/// through Network's fused pass and its evaluation plan equals the layer-by-layer one bit for bit.
template <class Net>
void check_fused_network_bit_for_bit(Network<Net>& net, index_t batch, index_t side, std::uint64_t grid_seed, bool sparse,
                                     Rng& rng) {
  net.set_sparse(sparse);
  std::vector<float> input;
  if (sparse) {
    input = test::occupancy_grids(1, batch, side, grid_seed, 2);
  } else {
    input.resize(static_cast<std::size_t>(batch * Net::in_shape::size));
    for (auto& v : input) v = static_cast<float>(rng.normal());
  }
  net.set_fuse(false);
  const float* y = net.forward(input.data(), batch, Mode::eval);
  const std::vector<float> layer_by_layer(y, y + batch * Net::out_shape::size);
  net.set_fuse(true);
  y = net.forward(input.data(), batch, Mode::eval);
  const std::vector<float> fused(y, y + batch * Net::out_shape::size);
  CHECK(fused == layer_by_layer);
  // The outputs are not all zero and differ from voxel to voxel: the check has something to see.
  constexpr auto channels = static_cast<std::ptrdiff_t>(Net::out_shape::channels);
  CHECK(std::any_of(fused.begin(), fused.end(), [](float v) { return v != 0.0f; }));
  CHECK_FALSE(std::equal(fused.begin(), fused.begin() + channels, fused.begin() + 2 * channels));
}

/// The same in Sequential's own arena (no evaluation plan), filled with NaN before the fused
/// pass: the outputs listed in `unwritten` stay NaN.
template <class Net>
void check_fused_sequential_leaves_unwritten(index_t batch, index_t side, Rng& rng,
                                             std::initializer_list<std::size_t> unwritten) {
  AlignedBuffer<float> params(Net::num_params), state(Net::num_state);
  Net::init(params.data(), state.data(), rng);
  AlignedBuffer<std::byte> arena(Net::arena_bytes(batch));
  const auto plan = Net::arena_plan(batch);
  Run run = evaluation_run(batch, params, state, arena);
  const auto input = test::occupancy_grids(1, batch, side, 4, 2);
  run.fuse = false;
  const float* y = Net::forward(input.data(), run);
  const std::vector<float> layer_by_layer(y, y + batch * Net::out_shape::size);
  std::memset(arena.data(), 0xFF, static_cast<std::size_t>(arena.size()));
  run.fuse = true;
  y = Net::forward(input.data(), run);
  CHECK(std::vector<float>(y, y + batch * Net::out_shape::size) == layer_by_layer);
  for (const std::size_t i : unwritten) {
    CAPTURE(i);
    CHECK(std::isnan(*reinterpret_cast<const float*>(arena.data() + plan.output[i])));
  }
}

}  // namespace

TEST_CASE("SE before MaxPool, scaled after it in evaluation: the layer-by-layer outputs bit for bit, dense and sparse") {
  constexpr index_t batch = 3;
  Network<Deferring> net(7);
  Rng rng(8);
  randomize_norms_and_slopes(net.tensors(), net.parameters().data(), net.state().data(), rng);
  for (const bool sparse : {false, true}) {
    CAPTURE(sparse);
    check_fused_network_bit_for_bit(net, batch, 10, 9, sparse, rng);
  }
  check_fused_sequential_leaves_unwritten<Deferring>(batch, 10, rng, {3, 8});  // the SEs' outputs
}

TEST_CASE("SE before a Winograd Conv, folded into it in evaluation: the layer-by-layer outputs bit for bit, dense and sparse") {
  constexpr index_t batch = 3;
  Network<Folding> net(11);
  Rng rng(12);
  randomize_norms_and_slopes(net.tensors(), net.parameters().data(), net.state().data(), rng);
  for (const bool winograd : {true, false}) {  // without Winograd nothing is folded
    for (const bool sparse : {false, true}) {
      CAPTURE(winograd);
      CAPTURE(sparse);
      net.set_winograd(winograd);
      check_fused_network_bit_for_bit(net, batch, 12, 13, sparse, rng);
    }
  }

  // The evaluation plan of a folding pass moves the second convolution's output out of the
  // buffer of its input (the PReLU's, output 1), where output 3's parity would put it.
  const auto layer_by_layer_plan = Folding::arena_plan(batch, false, true, false, false);
  const auto folding_plan = Folding::arena_plan(batch, false, true, false, true);
  CHECK(layer_by_layer_plan.output[3] == layer_by_layer_plan.output[1]);
  CHECK(folding_plan.output[3] != folding_plan.output[1]);
  CHECK(folding_plan.output[6] != folding_plan.output[4]);
  CHECK(folding_plan.total == layer_by_layer_plan.total);

  check_fused_sequential_leaves_unwritten<Folding>(batch, 12, rng, {2, 5});  // the SEs' outputs
}

TEST_CASE("a fused convolution read only by MaxPool<2> writes one voxel of each idle tile, and the pool's outputs do not change") {
  constexpr index_t batch = 3;
  Rng rng(21);
  RandomizedEvaluation<Pooling> net(batch, rng);
  auto& arena = net.arena;
  const auto& plan = net.plan;
  Run& run = net.run;
  const auto input = test::occupancy_grids(1, batch, 12, 6, 2);  // sample 1 empty
  run.fuse = false;
  const float* y = Pooling::forward(input.data(), run);
  const std::vector<float> layer_by_layer(y, y + batch * Pooling::out_shape::size);

  // The arena full of NaN, then full of zeros: what the pool reads was written by the pass.
  run.fuse = true;
  std::vector<float> fused[2];
  for (const int fill : {0xFF, 0x00}) {
    std::memset(arena.data(), fill, static_cast<std::size_t>(arena.size()));
    y = Pooling::forward(input.data(), run);
    fused[fill == 0 ? 1 : 0].assign(y, y + batch * Pooling::out_shape::size);
  }
  CHECK(fused[0] == fused[1]);
  CHECK(std::none_of(fused[0].begin(), fused[0].end(), [](float v) { return std::isnan(v); }));
  CHECK(worst_scaled_error(fused[0], layer_by_layer) <= 1e-4);  // BatchNorm folded: to rounding

  // After the NaN-filled pass the convolution's map (the PReLU's output, 8^3 x 16 per sample)
  // holds NaN at the other voxels of idle tiles: the empty sample's voxel (1, 1, 1) is one.
  std::memset(arena.data(), 0xFF, static_cast<std::size_t>(arena.size()));
  Pooling::forward(input.data(), run);
  const auto* map = reinterpret_cast<const float*>(arena.data() + plan.output[4]);
  const index_t sample = 8 * 8 * 8 * 16;
  CHECK_FALSE(std::isnan(map[1 * sample]));                                   // (0, 0, 0): written
  CHECK(std::isnan(map[1 * sample + ((1 * 8 + 1) * 8 + 1) * 16]));             // (1, 1, 1): left
}

TEST_CASE("backward after a fused evaluation pass is refused; unfused it runs") {
  Network<Small> net(3);
  const auto input = test::occupancy_grids(1, 2, 12, 4);
  std::vector<float> dy(static_cast<std::size_t>(2 * Small::out_shape::size), 0.1f);
  net.forward(input.data(), 2, Mode::eval);
  CHECK_THROWS_AS(net.backward(dy.data()), dvs::error);
  net.set_fuse(false);
  net.forward(input.data(), 2, Mode::eval);
  CHECK_NOTHROW(net.backward(dy.data()));
  net.set_fuse(true);
  net.forward(input.data(), 2, Mode::train);  // training never fuses
  CHECK_NOTHROW(net.backward(dy.data()));
}

namespace {
template <class Model>
void check_model_fusion(bool dense_too) {
  constexpr index_t batch = 2;
  Network<Model> net(9, 9);
  Rng rng(21);
  randomize_norms_and_slopes(net.tensors(), net.parameters().data(), net.state().data(), rng);
  const auto grids = test::occupancy_grids(Model::num_scales, batch, 32, 13);
  for (const bool sparse : {true, false}) {
    if (!sparse && !dense_too) continue;
    CAPTURE(sparse);
    net.set_sparse(sparse);
    net.set_fuse(false);
    const float* logits = net.forward(grids.data(), batch, Mode::eval);
    const std::vector<float> unfused(logits, logits + batch * net.num_classes());
    net.set_fuse(true);
    logits = net.forward(grids.data(), batch, Mode::eval);
    const std::vector<float> fused(logits, logits + batch * net.num_classes());
    CHECK(worst_scaled_error(fused, unfused) <= 1e-4);
    // The logits of two different samples differ (they carry the input, not only biases), and
    // the fused pass gets that difference right, not only the common part, which dominates.
    const auto classes = static_cast<std::size_t>(net.num_classes());
    std::vector<float> fused_change(classes), unfused_change(classes);
    for (std::size_t c = 0; c < classes; ++c) {
      fused_change[c] = fused[classes + c] - fused[c];
      unfused_change[c] = unfused[classes + c] - unfused[c];
    }
    double change = 0.0, scale = 0.0, error = 0.0;
    for (const float v : unfused) scale = std::max(scale, std::fabs(static_cast<double>(v)));
    for (std::size_t c = 0; c < classes; ++c) {
      change = std::max(change, std::fabs(static_cast<double>(unfused_change[c])));
      error = std::max(error, std::fabs(static_cast<double>(fused_change[c]) - unfused_change[c]));
    }
    MESSAGE("logits up to " << scale << ", change between the samples " << change << ", fused error of the change " << error);
    CHECK(change > 1e-5 * scale);
    CHECK(error <= 1e-2 * change);
  }
}
}  // namespace

TEST_CASE("MS1_DVS and MS3_DVS: fused evaluation equals the layer-by-layer one") {
  SUBCASE("MS1_DVS") { check_model_fusion<MS1_DVS>(true); }
  SUBCASE("MS3_DVS") { check_model_fusion<MS3_DVS>(false); }
}

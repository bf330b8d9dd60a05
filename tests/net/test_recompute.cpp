// Training with Run::recompute: the per-voxel outputs (BatchNorm, PReLU, SE, ReLU, LeakyReLU) are
// not kept but computed again in the backward pass. The gradients, the input gradient and the
// BatchNorm running statistics must be those of the pass that keeps every output, bit for bit,
// and the arena must be smaller by the outputs left out.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/random.hpp"
#include "dvs/net/models.hpp"
#include "dvs/net/network.hpp"
#include "occupancy_grids.hpp"

using namespace dvs;

namespace {

// Two blocks around a MaxPool (whose backward reads no input), ending on a kept SE output.
using Blocks = Sequential<Input<1, 10, 10, 10>,                         //
                          Conv<8, 3>, BatchNorm, PReLU, SE<4>,           // 10 -> 8
                          MaxPool<2>, Conv<8, 3, 1, 1>, BatchNorm, ReLU,  // 8 -> 4
                          Conv<4, 3>, LeakyReLU<0.1f>, BatchNorm, PReLU, SE<2>>;  // 4 -> 2
static_assert(Blocks::recomputable[1] && Blocks::recomputable[2] && Blocks::recomputable[3]);
static_assert(Blocks::recomputable[0]);  // the first convolution, from the network input
static_assert(!Blocks::recomputable[4] && !Blocks::recomputable[5] && !Blocks::recomputable[12]);
static_assert(Blocks::recompute_slot[1] != Blocks::recompute_slot[2] && Blocks::recompute_slot[2] != Blocks::recompute_slot[3]);
static_assert(Blocks::recompute_pays && MS1_DVS::extractor::recompute_pays && VoxNet::extractor::recompute_pays);
// Where the replayable outputs left out weigh no more than the recomputation buffer, nothing is
// left out (the compactable convolution outputs neither).
using SmallLast = Sequential<Input<2, 6, 6, 6>, Conv<8, 3>, ReLU, Conv<2, 1>>;
static_assert(!SmallLast::recompute_pays && SmallLast::compactable[0]);
static_assert(SmallLast::arena_bytes(4, true, false, true) == SmallLast::arena_bytes(4));

/// Counts the floats that differ in their bits.
index_t bits_differ(const float* a, const float* b, index_t n) {
  index_t differ = 0;
  for (index_t i = 0; i < n; ++i) differ += std::memcmp(a + i, b + i, sizeof(float)) != 0 ? 1 : 0;
  return differ;
}

struct Step {
  std::vector<float> output, grads, din, state;
  index_t compact_bytes = 0;
};
static_assert(Blocks::compactable[4] && Blocks::compactable[5] && Blocks::compactable[8] && !Blocks::compactable[0]);
// In-place backward passes (BatchNorm, PReLU, SE) keep a block's gradients in one buffer.
static_assert(Blocks::gradient_of[12] == -1 && Blocks::gradient_of[11] == 0 && Blocks::gradient_of[9] == 0 &&
              Blocks::gradient_of[8] == 1 && Blocks::gradient_of[7] == 0 && Blocks::gradient_of[6] == 1 &&
              Blocks::gradient_of[5] == 1 && Blocks::gradient_of[4] == 0 && Blocks::gradient_of[0] == 1);

/// One training forward and backward pass of Blocks, in an arena filled with NaN beforehand.
Step blocks_step(bool recompute, bool sparse, const std::vector<float>& params, const std::vector<float>& input,
                 const std::vector<float>& dout, index_t batch) {
  Step step;
  step.state.assign(Blocks::num_state, 0.0f);
  for (index_t c = 0; c < Blocks::num_state; ++c) step.state[static_cast<std::size_t>(c)] = c % 2 == 0 ? 0.1f : 1.2f;
  AlignedBuffer<std::byte> arena(Blocks::arena_bytes(batch, true, false, recompute));
  std::memset(arena.data(), 0xFF, static_cast<std::size_t>(arena.size()));
  Run run;
  run.batch = batch;
  run.mode = Mode::train;
  run.params = params.data();
  run.state = step.state.data();
  run.arena = arena.data();
  run.sparse = sparse;
  run.recompute = recompute;
  CompactActivations compact;
  run.compact = &compact;
  const float* y = Blocks::forward(input.data(), run);
  step.output.assign(y, y + batch * Blocks::out_shape::size);
  step.grads.assign(Blocks::num_params, 0.0f);
  step.din.assign(input.size(), 0.0f);
  Blocks::backward(input.data(), dout.data(), sparse ? nullptr : step.din.data(), step.grads.data(), run);
  step.compact_bytes = compact.bytes();
  return step;
}

template <class Model>
void check_model(index_t batch) {
  const auto grids = test::occupancy_grids(Model::num_scales, batch, 32, 41, 3);
  std::vector<std::vector<float>> grads, states, logits;
  for (const bool recompute : {false, true}) {
    Network<Model> net(9, 13);
    net.set_recompute(recompute);
    const float* z = net.forward(grids.data(), batch, Mode::train);
    logits.emplace_back(z, z + batch * net.num_classes());
    std::vector<float> dlogits(static_cast<std::size_t>(batch * net.num_classes()));
    for (std::size_t i = 0; i < dlogits.size(); ++i) dlogits[i] = 0.01f * static_cast<float>(static_cast<int>(i % 7) - 3);
    net.backward(dlogits);
    grads.emplace_back(net.gradients().begin(), net.gradients().end());
    states.emplace_back(net.state().begin(), net.state().end());
    if (recompute) {
      const index_t smaller = net.arena_bytes(64);
      net.set_recompute(false);
      const index_t kept = net.arena_bytes(64);
      MESSAGE("training arena at batch 64: " << smaller / 1000000 << " MB with recomputation, " << kept / 1000000
                                             << " MB keeping every output");
      CHECK(smaller < kept);
      if constexpr (Model::num_scales == 3) CHECK(static_cast<double>(smaller) < 0.5 * static_cast<double>(kept));
    }
  }
  CHECK(bits_differ(logits[0].data(), logits[1].data(), static_cast<index_t>(logits[0].size())) == 0);
  CHECK(bits_differ(grads[0].data(), grads[1].data(), static_cast<index_t>(grads[0].size())) == 0);
  CHECK(bits_differ(states[0].data(), states[1].data(), static_cast<index_t>(states[0].size())) == 0);
  double norm = 0.0;
  for (const float g : grads[1]) norm += static_cast<double>(g) * g;
  CHECK(norm > 0.0);
}

}  // namespace

TEST_CASE("recompute: a small network's gradients, input gradient and statistics are those that keep every output") {
  constexpr index_t batch = 3;
  std::vector<float> params(Blocks::num_params);
  std::vector<float> state(Blocks::num_state);
  Rng rng(23);
  Blocks::init(params.data(), state.data(), rng);
  for (float& p : params) p += static_cast<float>(0.05 * rng.normal());  // BatchNorm and PReLU off their initial values
  CHECK(Blocks::arena_bytes(batch, true, false, true) < Blocks::arena_bytes(batch));
  for (const bool sparse : {false, true}) {
    CAPTURE(sparse);
    std::vector<float> input;
    if (sparse) {
      input = test::occupancy_grids(1, batch, 10, 5, 2);
    } else {
      input.resize(static_cast<std::size_t>(batch * Blocks::in_shape::size));
      for (float& v : input) v = static_cast<float>(rng.normal());
    }
    std::vector<float> dout(static_cast<std::size_t>(batch * Blocks::out_shape::size));
    for (float& v : dout) v = static_cast<float>(rng.normal());
    const Step kept = blocks_step(false, sparse, params, input, dout, batch);
    const Step recomputed = blocks_step(true, sparse, params, input, dout, batch);
    CHECK(bits_differ(kept.output.data(), recomputed.output.data(), static_cast<index_t>(kept.output.size())) == 0);
    CHECK(bits_differ(kept.grads.data(), recomputed.grads.data(), Blocks::num_params) == 0);
    CHECK(bits_differ(kept.din.data(), recomputed.din.data(), static_cast<index_t>(kept.din.size())) == 0);
    CHECK(bits_differ(kept.state.data(), recomputed.state.data(), Blocks::num_state) == 0);
    bool finite = true;
    for (const float g : recomputed.grads) finite = finite && std::isfinite(g);
    CHECK(finite);  // nothing read from the NaN-filled arena
    // The compacted outputs (the pool's and two convolutions'): all their rows when dense, fewer
    // under the masks, plus one background row per sample.
    const index_t dense = batch * (Blocks::out_sizes[4] + Blocks::out_sizes[5] + Blocks::out_sizes[8]) * 4;
    CHECK(kept.compact_bytes == 0);
    if (sparse)
      CHECK(recomputed.compact_bytes < dense);
    else
      CHECK(recomputed.compact_bytes >= dense);
  }
}

TEST_CASE("recompute: MS1_DVS, MS3_DVS and VoxNet train to the same gradients in a smaller arena") {
  SUBCASE("MS1_DVS") { check_model<MS1_DVS>(3); }
  SUBCASE("MS3_DVS") { check_model<MS3_DVS>(2); }
  SUBCASE("VoxNet") { check_model<VoxNet>(3); }
}

// The arena of an evaluation pass alone (Run::evaluation_plan): outputs alternating between two
// buffers, one shared scratch, nothing for backward. It must give the numbers of the pass that
// keeps every output bit for bit (the same kernels on the same values), need nothing from the
// arena's earlier contents, fit in the bytes its plan names, and refuse a backward pass.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <utility>
#include <vector>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/error.hpp"
#include "dvs/core/random.hpp"
#include "dvs/net/models.hpp"
#include "dvs/net/network.hpp"
#include "occupancy_grids.hpp"

using namespace dvs;

namespace {

// A fused run, SE, and a MaxPool whose indices a MaxUnPool reads three layers later: the one
// workspace that must outlive its layer in an evaluation pass.
using Partnered = Sequential<Input<1, 8, 8, 8>,                           //
                             Conv<16, 3, 1, 1>, BatchNorm, PReLU, SE<4>,  // 8 -> 8
                             MaxPool<2>, Conv<16, 3, 1, 1>, ReLU,         // 8 -> 4
                             MaxUnPool<2>, Conv<3, 3>>;                   // 4 -> 8 -> 6
static_assert(Partnered::fused_starts[0]);
static_assert(Partnered::partners[7] == 5);  // MaxUnPool (index 7) reads MaxPool (position 5)

/// Runs Arch::forward in an arena of exactly the plan's bytes, filled with NaN beforehand, and
/// returns the `count` outputs.
template <class Arch, class... PlanArgs>
std::vector<float> forward_in_fresh_arena(Run run, const std::vector<float>& input, index_t count, bool evaluation_plan,
                                          PlanArgs... plan_args) {
  AlignedBuffer<std::byte> arena(Arch::arena_bytes(run.batch, plan_args..., evaluation_plan));
  std::memset(arena.data(), 0xFF, static_cast<std::size_t>(arena.size()));
  run.arena = arena.data();
  run.evaluation_plan = evaluation_plan;
  const float* y = Arch::forward(input.data(), run);
  return {y, y + count};
}

/// The outputs agree bit for bit, and are finite (no NaN from the arena's fill was read).
void check_identical(const std::vector<float>& evaluation, const std::vector<float>& kept) {
  REQUIRE(evaluation.size() == kept.size());
  index_t differ = 0, non_finite = 0;
  for (std::size_t i = 0; i < kept.size(); ++i) {
    if (std::memcmp(&evaluation[i], &kept[i], sizeof(float)) != 0) ++differ;
    if (!std::isfinite(evaluation[i])) ++non_finite;
  }
  CHECK(differ == 0);
  CHECK(non_finite == 0);
}

}  // namespace

TEST_CASE("evaluation plan: a small network with a pool/unpool pair gives the kept pass's outputs") {
  constexpr index_t batch = 3;
  AlignedBuffer<float> params(Partnered::num_params), state(Partnered::num_state);
  Rng rng(17);
  Partnered::init(params.data(), state.data(), rng);
  const auto plan = Partnered::arena_plan(batch, true, true);
  // Outputs alternate; the MaxPool's workspace is its own, apart from the shared scratch.
  CHECK(plan.output[0] == plan.output[2]);
  CHECK(plan.output[0] != plan.output[1]);
  CHECK(plan.workspace[4] != plan.workspace[3]);
  CHECK(plan.workspace[0] == plan.workspace[3]);
  CHECK(Partnered::arena_bytes(batch, true, true) < Partnered::arena_bytes(batch));

  Run run;
  run.batch = batch;
  run.mode = Mode::eval;
  run.params = params.data();
  run.state = state.data();
  for (const bool sparse : {true, false}) {
    for (const bool fuse : {true, false}) {
      CAPTURE(sparse);
      CAPTURE(fuse);
      run.sparse = sparse;
      run.fuse = fuse;
      const auto input = test::occupancy_grids(1, batch, 8, 3, 2);  // sample 1 empty
      const index_t count = batch * Partnered::out_shape::size;
      check_identical(forward_in_fresh_arena<Partnered>(run, input, count, true, true),
                      forward_in_fresh_arena<Partnered>(run, input, count, false, true));
    }
  }
  // Sequential itself refuses a backward pass after such a forward (Network refuses first).
  AlignedBuffer<std::byte> arena(Partnered::arena_bytes(batch));
  run.arena = arena.data();
  run.evaluation_plan = true;
  const auto input = test::occupancy_grids(1, batch, 8, 3);
  Partnered::forward(input.data(), run);
  std::vector<float> dy(static_cast<std::size_t>(batch * Partnered::out_shape::size), 0.5f);
  AlignedBuffer<float> grads(Partnered::num_params);
  CHECK_THROWS_AS(Partnered::backward(input.data(), dy.data(), nullptr, grads.data(), run), dvs::error);
}

TEST_CASE("evaluation plan: MS1_DVS and MS3_DVS give the kept pass's logits in a fraction of the arena") {
  constexpr index_t batch = 2, classes = 9;
  const auto check_model = [&]<class Model>(Model*) {
    Network<Model> net(classes, 3);
    const auto grids = test::occupancy_grids(Model::num_scales, batch, 32, 29);
    Run run;
    run.batch = batch;
    run.classes = classes;
    run.mode = Mode::eval;
    run.params = net.parameters().data();
    run.state = net.state().data();
    check_identical(forward_in_fresh_arena<Model>(run, grids, batch * classes, true, classes),
                    forward_in_fresh_arena<Model>(run, grids, batch * classes, false, classes));
    // Network runs its fused evaluation in that plan: the same logits again.
    const float* logits = net.forward(grids.data(), batch, Mode::eval);
    check_identical({logits, logits + batch * classes},
                    forward_in_fresh_arena<Model>(run, grids, batch * classes, false, classes));
    net.set_recompute(false);  // against the training arena that keeps every layer's output
    const double ratio = static_cast<double>(net.arena_bytes(16, Mode::eval)) / static_cast<double>(net.arena_bytes(16));
    MESSAGE("evaluation arena at batch 16: " << net.arena_bytes(16, Mode::eval) / 1000000 << " MB, "
                                             << ratio << " of the training arena keeping every output");
    // MS_K runs its scales one after the other in one extractor arena: 1/K of MS1's share.
    CHECK(ratio < 0.25 / static_cast<double>(Model::num_scales));
  };
  SUBCASE("MS1_DVS") { check_model(static_cast<MS1_DVS*>(nullptr)); }
  SUBCASE("MS3_DVS") { check_model(static_cast<MS3_DVS*>(nullptr)); }
}

TEST_CASE("evaluation plan: backward is refused after it, and gradients are allocated when first needed") {
  constexpr index_t batch = 2;
  Network<VoxNet> net(4, 5);  // no fused run: the refusal is the evaluation plan's own
  CHECK(std::as_const(net).gradients().empty());
  const auto grids = test::occupancy_grids(1, batch, 32, 7);
  std::vector<float> dlogits(static_cast<std::size_t>(batch * net.num_classes()), 0.25f);
  net.forward(grids.data(), batch, Mode::eval);
  CHECK_THROWS_AS(net.backward(dlogits), dvs::error);
  CHECK(std::as_const(net).gradients().empty());
  net.set_fuse(false);  // every output kept: backward may follow an evaluation pass
  net.forward(grids.data(), batch, Mode::eval);
  net.backward(dlogits);
  const auto grads = std::as_const(net).gradients();
  REQUIRE(grads.size() == static_cast<std::size_t>(net.num_params()));
  double norm = 0.0;
  for (const float g : grads) norm += static_cast<double>(g) * g;
  CHECK(norm > 0.0);
}

// Finite-difference gradient checks of every layer, alone (a Sequential of one layer), in both
// modes where the layer has two, with input and parameter gradients and the `dx +=` rule.
#include <doctest/doctest.h>

#include <string>

#include "dvs/layers/batch_norm.hpp"
#include "dvs/layers/conv.hpp"
#include "dvs/layers/deconv.hpp"
#include "dvs/layers/dropout.hpp"
#include "dvs/layers/fc.hpp"
#include "dvs/layers/leaky_relu.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/max_unpool.hpp"
#include "dvs/layers/prelu.hpp"
#include "dvs/layers/relu.hpp"
#include "dvs/layers/se.hpp"
#include "dvs/layers/softmax.hpp"
#include "dvs/net/sequential.hpp"
#include "support/gradient_check.hpp"

using namespace dvs;
using test::check_gradients;
using test::GradientCheckOptions;

namespace {
template <class Arch>
void check_both_modes(GradientCheckOptions opt = {}) {
  for (Mode mode : {Mode::train, Mode::eval}) {
    const std::string mode_name = mode == Mode::train ? "train" : "eval";
    CAPTURE(mode_name);
    opt.mode = mode;
    const auto r = check_gradients<Arch>(opt);
    CHECK(r.checked_inputs + r.checked_params > 0);
  }
}
GradientCheckOptions piecewise_linear() {
  GradientCheckOptions opt;
  opt.step = 1e-3;
  return opt;
}
}  // namespace

TEST_CASE("Conv: gradients, plain, strided and padded") {
  check_both_modes<Sequential<Input<2, 5, 5, 5>, Conv<3, 3>>>();
  check_both_modes<Sequential<Input<2, 6, 6, 6>, Conv<3, 3, 2, 1>>>();
  check_both_modes<Sequential<Input<1, 9, 7, 8>, Conv<4, 5, 2>>>();
}

TEST_CASE("Conv: gradients on a sparse binary input (zero inputs are skipped)") {
  GradientCheckOptions opt;
  opt.input = [](Rng& rng) { return rng.bernoulli(0.1) ? 1.0f : 0.0f; };
  check_both_modes<Sequential<Input<1, 6, 6, 6>, Conv<4, 3>>>(opt);
}

TEST_CASE("DeConv: gradients") {
  check_both_modes<Sequential<Input<3, 3, 3, 3>, DeConv<2, 3, 2, 1>>>();
  check_both_modes<Sequential<Input<2, 3, 2, 3>, DeConv<3, 2, 2>>>();
}

TEST_CASE("FC: gradients on a map and on a vector") {
  check_both_modes<Sequential<Input<2, 3, 3, 3>, FC<5>>>();
  check_both_modes<Sequential<Input<6, 1, 1, 1>, FC<4>>>();
}

TEST_CASE("MaxPool and MaxUnPool: gradients") {
  check_both_modes<Sequential<Input<3, 5, 5, 5>, MaxPool<2>>>(piecewise_linear());
  check_both_modes<Sequential<Input<3, 4, 4, 4>, MaxPool<2>, MaxUnPool<2>>>(piecewise_linear());
  // Nested pairs match like brackets, and odd sizes come back exactly.
  check_both_modes<Sequential<Input<2, 9, 9, 9>, MaxPool<2>, MaxPool<2>, MaxUnPool<2>, MaxUnPool<2>>>(piecewise_linear());
}

TEST_CASE("ReLU, LeakyReLU, PReLU: gradients") {
  check_both_modes<Sequential<Input<3, 3, 3, 3>, ReLU>>(piecewise_linear());
  check_both_modes<Sequential<Input<3, 3, 3, 3>, LeakyReLU<0.1f>>>(piecewise_linear());
  check_both_modes<Sequential<Input<3, 3, 3, 3>, PReLU>>(piecewise_linear());
  check_both_modes<Sequential<Input<16, 2, 2, 2>, PReLU>>(piecewise_linear());  // the SIMD path
}

TEST_CASE("SoftMax: gradients") { check_both_modes<Sequential<Input<5, 2, 1, 1>, SoftMax>>(); }

TEST_CASE("BatchNorm: gradients with batch statistics (train) and running statistics (eval)") {
  GradientCheckOptions opt;
  opt.batch = 3;
  check_both_modes<Sequential<Input<3, 3, 3, 3>, BatchNorm>>(opt);
  check_both_modes<Sequential<Input<6, 1, 1, 1>, BatchNorm>>(opt);
  check_both_modes<Sequential<Input<16, 2, 2, 2>, BatchNorm>>(opt);  // the SIMD path
}

TEST_CASE("DropOut: gradients with a fixed mask (train) and as identity (eval)") {
  check_both_modes<Sequential<Input<3, 3, 3, 3>, DropOut<0.3f>>>(piecewise_linear());
}

TEST_CASE("SE: gradients on a map and on a vector") {
  check_both_modes<Sequential<Input<4, 3, 3, 3>, SE<2>>>();
  check_both_modes<Sequential<Input<8, 1, 1, 1>, SE<4>>>();
  check_both_modes<Sequential<Input<3, 2, 2, 2>, SE<16>>>();  // hidden width clamps to 1
  // The widest SIMD path; its hidden ReLU sits near its kink for this draw: the small step.
  check_both_modes<Sequential<Input<32, 2, 2, 2>, SE<16>>>(piecewise_linear());
}

TEST_CASE("A paper block (Conv, BatchNorm, PReLU, SE, MaxPool, FC) end to end") {
  GradientCheckOptions opt;
  opt.batch = 3;
  opt.max_checks = 40;
  opt.step = 1e-3;
  // Five layers deep in float (BatchNorm over 3 samples amplifies), the loss carries ~1e-7 x 20 of
  // rounding noise, so these finite differences scatter by ~1e-3 absolute (measured: ~4e-3 at a
  // step of 3e-4, the same before and after the SIMD per-voxel passes, with identical backward
  // values). Judge small gradients absolutely at 5e-3 (0.05 x floor 0.1), larger ones at 5 %.
  opt.floor = 0.1;
  opt.tolerance = 0.05;
  check_both_modes<Sequential<Input<1, 8, 8, 8>, Conv<4, 3>, BatchNorm, PReLU, SE<2>, MaxPool<2>, FC<6>, BatchNorm,
                              PReLU, SE<2>>>(opt);
}

TEST_CASE("DropOut: drops about p of the elements, scales the rest, is reproducible") {
  using Net = Sequential<Input<4, 8, 8, 8>, DropOut<0.25f>>;
  std::vector<float> x(static_cast<std::size_t>(4 * Net::in_shape::size), 1.0f);
  AlignedBuffer<std::byte> arena(Net::arena_bytes(4));
  float dummy = 0.0f;
  Run run;
  run.batch = 4;
  run.mode = Mode::train;
  run.params = &dummy;
  run.state = &dummy;
  run.arena = arena.data();
  run.seed = 99;
  const float* y = Net::forward(x.data(), run);
  std::vector<float> first(y, y + x.size());
  index_t dropped = 0;
  for (float v : first) {
    CHECK((v == 0.0f || std::fabs(v - 1.0f / 0.75f) < 1e-6f));
    dropped += v == 0.0f;
  }
  const double fraction = static_cast<double>(dropped) / static_cast<double>(first.size());
  CHECK(fraction == doctest::Approx(0.25).epsilon(0.1));
  y = Net::forward(x.data(), run);
  CHECK(std::equal(first.begin(), first.end(), y));
  run.seed = 100;
  y = Net::forward(x.data(), run);
  CHECK_FALSE(std::equal(first.begin(), first.end(), y));
  run.mode = Mode::eval;
  y = Net::forward(x.data(), run);
  CHECK(std::all_of(y, y + x.size(), [](float v) { return v == 1.0f; }));
}

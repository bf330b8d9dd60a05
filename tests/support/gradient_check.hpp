#pragma once
// A generic finite-difference gradient checker for any architecture (a Sequential of one layer
// checks that layer alone). The loss is sum(output * upstream) for a fixed random upstream,
// so d loss / d output = upstream; the analytic gradients come from backward().
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <doctest/doctest.h>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/random.hpp"
#include "dvs/net/sequential.hpp"

namespace dvs::test {

struct GradientCheckOptions {
  index_t batch = 2;
  Mode mode = Mode::train;
  double step = 1e-2;          ///< central-difference step
  double tolerance = 2e-2;     ///< on |num - ana| / max(|num|, |ana|, floor)
  double floor = 1e-2;         ///< absolute scale below which differences are judged absolutely
  index_t max_checks = 60;     ///< per tensor (inputs, parameters), picked at random
  double param_noise = 0.3;    ///< added to the initial parameters so that no symmetry hides a bug
  std::uint64_t seed = 7;
  /// Draws the inputs; the default keeps them away from the kinks of ReLU-like layers and
  /// distinct enough for max pooling.
  std::function<float(Rng&)> input = [](Rng& rng) {
    const double v = rng.uniform(0.1, 1.0);
    return static_cast<float>(rng.bernoulli(0.5) ? v : -v);
  };
};

struct GradientCheckResult {
  double worst_input = 0.0, worst_param = 0.0;
  index_t checked_inputs = 0, checked_params = 0;
};

/// What the checker needs of an architecture, behind function objects: the checker's body is
/// then compiled once per test file, not once per architecture (it was a large share of the
/// layer tests' compile time).
struct GradientCheckSubject {
  index_t in_count = 0, out_count = 0, num_params = 0, num_state = 0;
  std::size_t arena_bytes = 0;
  bool has_input_grad = false;
  std::function<void(float* params, float* state, Rng& rng)> init;
  std::function<const float*(const float* x, Run& run)> forward;
  std::function<void(const float* x, const float* dy, float* dx, float* grads, Run& run)> backward;
  /// For a single layer that may overwrite dx: its own backward with overwrite_dx set, right
  /// after a forward (empty otherwise).
  std::function<void(const float* x, const float* dy, float* dx, float* grads, Run& run)> backward_overwriting;
};

inline GradientCheckResult check_gradients(const GradientCheckSubject& arch, const GradientCheckOptions& opt) {
  const bool has_input_grad = arch.has_input_grad;
  const index_t in_count = arch.in_count, out_count = arch.out_count;
  Rng rng(opt.seed);
  std::vector<float> x(static_cast<std::size_t>(in_count));
  for (auto& v : x) v = opt.input(rng);
  AlignedBuffer<float> params(std::max<index_t>(arch.num_params, 1)), grads(std::max<index_t>(arch.num_params, 1));
  AlignedBuffer<float> state(std::max<index_t>(arch.num_state, 1));
  arch.init(params.data(), state.data(), rng);
  for (index_t i = 0; i < arch.num_params; ++i) params[i] += static_cast<float>(opt.param_noise * rng.normal());
  std::vector<float> upstream(static_cast<std::size_t>(out_count));
  for (auto& v : upstream) v = static_cast<float>(rng.normal());
  AlignedBuffer<std::byte> arena(arch.arena_bytes);
  AlignedBuffer<float> state_copy = state;

  Run run;
  run.batch = opt.batch;
  run.mode = opt.mode;
  run.params = params.data();
  run.state = state.data();
  run.arena = arena.data();
  run.seed = 12345;
  run.fuse = false;  // backward needs every layer's own output, which a fused evaluation pass skips
  const auto loss = [&]() {
    std::copy(state_copy.begin(), state_copy.end(), state.begin());  // BN running stats must not drift
    const float* y = arch.forward(x.data(), run);
    double sum = 0.0;
    for (index_t i = 0; i < out_count; ++i) sum += static_cast<double>(y[i]) * upstream[static_cast<std::size_t>(i)];
    return sum;
  };

  loss();
  std::vector<float> dx(static_cast<std::size_t>(in_count), 0.0f);
  arch.backward(x.data(), upstream.data(), has_input_grad ? dx.data() : nullptr, grads.data(), run);
  std::vector<float> analytic_params(grads.begin(), grads.end());

  // The `dx +=` rule: backward adds into whatever dx holds.
  if (has_input_grad) {
    std::vector<float> prefilled(dx.size());
    for (std::size_t i = 0; i < prefilled.size(); ++i) prefilled[i] = static_cast<float>(0.5 + i % 7);
    std::vector<float> added = prefilled;
    loss();
    arch.backward(x.data(), upstream.data(), added.data(), grads.data(), run);
    for (std::size_t i = 0; i < dx.size(); ++i)
      REQUIRE_MESSAGE(std::fabs((added[i] - prefilled[i]) - dx[i]) <= 1e-4 * (1.0 + std::fabs(dx[i])),
                      "backward must add its input gradient into dx (element " << i << ")");
  }

  // A layer that may overwrite dx (LayerContext::overwrite_dx, used by Sequential instead of a
  // zeroing pass) must write every element: start from NaN, expect the added gradient exactly.
  if (has_input_grad && arch.backward_overwriting) {
    std::vector<float> written(dx.size(), std::numeric_limits<float>::quiet_NaN());
    loss();
    arch.backward_overwriting(x.data(), upstream.data(), written.data(), grads.data(), run);
    for (std::size_t i = 0; i < dx.size(); ++i)
      REQUIRE_MESSAGE(std::fabs(written[i] - dx[i]) <= 1e-4 * (1.0 + std::fabs(dx[i])),
                      "backward with overwrite_dx must write its input gradient into every element (element " << i
                                                                                                              << ")");
  }

  GradientCheckResult result;
  const auto judge = [&](double numeric, double analytic) {
    return std::fabs(numeric - analytic) / std::max({std::fabs(numeric), std::fabs(analytic), opt.floor});
  };
  const auto check = [&](float* values, index_t count, const float* analytic, double& worst, index_t& checked,
                         const char* what) {
    const index_t n = std::min(count, opt.max_checks);
    for (index_t j = 0; j < n; ++j) {
      const index_t i = count <= opt.max_checks ? j : static_cast<index_t>(rng.below(static_cast<std::uint64_t>(count)));
      const float saved = values[i];
      values[i] = static_cast<float>(saved + opt.step);
      const double up = loss();
      values[i] = static_cast<float>(saved - opt.step);
      const double down = loss();
      values[i] = saved;
      const double numeric = (up - down) / (2.0 * opt.step);
      const double err = judge(numeric, analytic[i]);
      if (err > opt.tolerance)
        FAIL_CHECK(what << " " << i << ": finite difference " << numeric << " vs backward " << analytic[i]);
      worst = std::max(worst, err);
      ++checked;
    }
  };
  if (has_input_grad) check(x.data(), in_count, dx.data(), result.worst_input, result.checked_inputs, "input");
  check(params.data(), arch.num_params, analytic_params.data(), result.worst_param, result.checked_params, "parameter");
  return result;
}

/// The subject for architecture Arch (a Sequential, or a MultiScale: no input gradient there).
template <class Arch>
GradientCheckSubject gradient_check_subject(index_t batch) {
  GradientCheckSubject s;
  s.has_input_grad = Arch::num_scales == 1 && requires { Arch::num_layers; };
  s.in_count = Arch::num_scales * batch * Arch::in_shape::size;
  s.out_count = batch * Arch::out_shape::size;
  s.num_params = Arch::num_params;
  s.num_state = Arch::num_state;
  s.arena_bytes = Arch::arena_bytes(batch);
  s.init = [](float* params, float* state, Rng& rng) { Arch::init(params, state, rng); };
  s.forward = [](const float* x, Run& run) { return Arch::forward(x, run); };
  s.backward = [](const float* x, const float* dy, float* dx, float* grads, Run& run) { Arch::backward(x, dy, dx, grads, run); };
  if constexpr (requires { Arch::num_layers; }) {
    if constexpr (Arch::num_scales == 1 && Arch::num_layers == 1) {
      using L = typename Arch::template layer<0>;
      if constexpr (requires { L::can_overwrite_dx; })
        s.backward_overwriting = [](const float* x, const float* dy, float* dx, float* grads, Run& run) {
          const auto plan = Arch::arena_plan(run.batch);
          LayerContext ctx;
          ctx.batch = run.batch;
          ctx.mode = run.mode;
          ctx.workspace = run.arena + plan.workspace[0];
          ctx.seed = run.seed ^ 0xD6E8FEB86659FD93ULL;  // as Sequential seeds its first layer
          ctx.overwrite_dx = true;
          const auto* y = reinterpret_cast<const float*>(run.arena + plan.output[0]);
          L::backward(x, y, dy, dx, run.params, grads, ctx);
        };
    }
  }
  return s;
}

template <class Arch>
GradientCheckResult check_gradients(const GradientCheckOptions& opt = {}) {
  return check_gradients(gradient_check_subject<Arch>(opt.batch), opt);
}

}  // namespace dvs::test

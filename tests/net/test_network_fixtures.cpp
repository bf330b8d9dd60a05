// Whole networks against PyTorch: eval and train logits, loss, every parameter gradient,
// BatchNorm running statistics, and the parameters after one and two Adam steps. Everything to
// 1e-4 relative: element by element for eval logits, losses, statistics and Adam results; in norm
// for train-mode logits and gradients, where float32 rounding alone exceeds 1e-4 on single
// elements (tools/README.md measures PyTorch's own float32 run against the same fixtures).
#include <doctest/doctest.h>

#include <cmath>
#include <set>

#include <nlohmann/json.hpp>

#include "dvs/net/network.hpp"
#include "dvs/train/adam.hpp"
#include "dvs/train/cross_entropy.hpp"
#include "support/fixture.hpp"
#include "tiny_models.hpp"

using namespace dvs;
using namespace dvs::test;

namespace {

/// (N, K, G, G, G) in PyTorch -> scale-major [K][N][G^3].
std::vector<float> scale_major(const SafetensorsFile& f) {
  const auto values = f.floats("input");
  const auto& s = f.entry("input").shape;
  const index_t n = s[0], k = s[1], v = s[2] * s[3] * s[4];
  std::vector<float> out(values.size());
  for (index_t a = 0; a < n; ++a)
    for (index_t b = 0; b < k; ++b)
      std::copy_n(values.begin() + (a * k + b) * v, v, out.begin() + (b * n + a) * v);
  return out;
}

template <class Arch>
void check_network_fixture(const std::string& name) {
  CAPTURE(name);
  const SafetensorsFile f = load_fixture(name);
  Network<Arch> net(tiny_classes, 1);
  const TensorList tensors = net.tensors();
  for (const auto& t : tensors) {
    REQUIRE_MESSAGE(f.contains("param." + t.name), "fixture lacks param." << t.name);
    load_tensor(t, f.floats("param." + t.name), t.is_state ? net.state().data() : net.parameters().data());
  }
  std::set<std::string> zero_grad;  // biases right before a train-mode BatchNorm: true gradient 0
  for (const auto& n : nlohmann::json::parse(f.meta("zero_grad_params", "[]"))) zero_grad.insert(n.get<std::string>());
  const index_t batch = f.entry("input").shape[0];
  const std::vector<float> grids = scale_major(f);
  const std::vector<std::int32_t> labels = f.int32s("labels");
  const index_t classes = net.num_classes();

  const float* logits = net.forward(grids.data(), batch, Mode::eval);
  CHECK(max_relative_error(logits, f.floats("logits_eval")) <= torch_tolerance);

  Adam adam(net.num_params());
  std::vector<float> dlogits(static_cast<std::size_t>(batch * classes));
  const std::vector<float> initial(net.parameters().begin(), net.parameters().end());
  std::vector<float> after_first_step;
  for (int step = 1; step <= 2; ++step) {
    CAPTURE(step);
    const std::string suffix = step == 1 ? "" : "2";
    logits = net.forward(grids.data(), batch, Mode::train);
    CHECK(norm_relative_error(logits, f.floats("logits_train" + suffix)) <= torch_tolerance);
    const float loss = cross_entropy(logits, labels.data(), batch, classes, dlogits.data());
    CHECK(max_relative_error(&loss, f.floats("loss" + suffix)) <= torch_tolerance);
    for (const auto& t : tensors) {
      if (!t.is_state) continue;
      const std::string key = "state_after" + suffix + "." + t.name;
      REQUIRE_MESSAGE(f.contains(key), "fixture lacks " << key);  // every state tensor is compared
      std::vector<float> ours = torch_tensor(t, net.state().data());
      std::vector<float> theirs = f.floats(key);
      // running_mean after step 2 carries momentum * (the Adam step of the bias before it), a
      // step that float noise decides; compare with that contribution taken out on both sides.
      const std::string block = t.name.substr(0, t.name.rfind(".bn."));
      for (const std::string& bias : {block + ".conv.bias", block + ".fc.bias"}) {
        if (step != 2 || t.name.find("running_mean") == std::string::npos || zero_grad.count(bias) == 0) continue;
        const TensorInfo* b = nullptr;
        for (const auto& u : tensors)
          if (u.name == bias) b = &u;
        REQUIRE(b != nullptr);
        const auto ours_step = torch_tensor(*b, after_first_step.data());
        const auto p0 = f.floats("param." + bias), p1 = f.floats("adam1." + bias);
        for (std::size_t c = 0; c < ours.size(); ++c) {
          ours[c] -= 0.1f * (ours_step[c] - p0[c]);
          theirs[c] -= 0.1f * (p1[c] - p0[c]);
        }
      }
      CHECK_MESSAGE(max_relative_error(ours, theirs) <= torch_tolerance, key);
    }
    net.backward(dlogits.data());
    if (step == 1)
      for (const auto& t : tensors) {
        if (t.is_state) continue;
        const auto ours = torch_tensor(t, net.gradients().data());
        const auto theirs = f.floats("grad." + t.name);
        if (zero_grad.count(t.name) != 0) {
          double largest = 0.0;
          for (float g : ours) largest = std::max(largest, static_cast<double>(std::fabs(g)));
          CHECK_MESSAGE(largest <= 1e-5, t.name << " should have a zero gradient");
        } else {
          CHECK_MESSAGE(norm_relative_error(ours, theirs) <= torch_tolerance, "grad." << t.name);
        }
      }
    adam.step(net.parameters(), net.gradients());
    if (step == 1) after_first_step.assign(net.parameters().begin(), net.parameters().end());
    for (const auto& t : tensors) {
      if (t.is_state) continue;
      const auto ours = torch_tensor(t, net.parameters().data());
      const auto theirs = f.floats("adam" + std::to_string(step) + "." + t.name);
      if (zero_grad.count(t.name) != 0) {
        const auto start = torch_tensor(t, initial.data());
        for (std::size_t i = 0; i < ours.size(); ++i)
          CHECK(std::fabs(ours[i] - start[i]) <= step * 1e-3 * 1.001 + 1e-7);
      } else {
        CHECK_MESSAGE(max_relative_error(ours, theirs) <= torch_tolerance, "adam" << step << "." << t.name);
      }
    }
  }
}

}  // namespace

TEST_CASE("tiny MS2 network equals PyTorch through two Adam steps") { check_network_fixture<TinyMS2>("net_tiny_ms2"); }
TEST_CASE("tiny MS1 network equals PyTorch through two Adam steps") { check_network_fixture<TinyMS1>("net_tiny_ms1"); }
TEST_CASE("tiny VoxNet equals PyTorch through two Adam steps") { check_network_fixture<TinyVoxNet>("net_tiny_voxnet"); }

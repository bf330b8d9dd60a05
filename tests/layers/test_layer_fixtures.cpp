// Every layer against PyTorch (fixtures from tools/torch_reference.py): outputs in both modes,
// input and parameter gradients, BatchNorm's running statistics, to 1e-4 relative.
#include <doctest/doctest.h>

#include "dvs/layers/batch_norm.hpp"
#include "dvs/layers/conv.hpp"
#include "dvs/layers/deconv.hpp"
#include "dvs/layers/fc.hpp"
#include "dvs/layers/leaky_relu.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/max_unpool.hpp"
#include "dvs/layers/prelu.hpp"
#include "dvs/layers/relu.hpp"
#include "dvs/layers/se.hpp"
#include "dvs/layers/softmax.hpp"
#include "dvs/net/sequential.hpp"
#include "dvs/train/cross_entropy.hpp"
#include "support/fixture.hpp"

using namespace dvs;
using namespace dvs::test;

namespace {

template <class Net>
void check_against_fixture(const std::string& name) {
  CAPTURE(name);
  const SafetensorsFile f = load_fixture(name);
  const auto& in_entry = f.entry("input");
  const index_t batch = in_entry.shape[0];
  REQUIRE(in_entry.elements() == batch * Net::in_shape::size);
  const std::vector<float> x = fixture_ndhwc(f, "input");

  AlignedBuffer<float> params(std::max<index_t>(Net::num_params, 1)), grads(std::max<index_t>(Net::num_params, 1));
  AlignedBuffer<float> state(std::max<index_t>(Net::num_state, 1));
  TensorList tensors;
  Net::describe("", tensors);
  const auto load_parameters = [&] {
    for (const auto& t : tensors) {
      const std::string fixture_name = fixture_name_for(f, "param.", t.name);
      REQUIRE_MESSAGE(!fixture_name.empty(), "fixture lacks a parameter for " << t.name);
      load_tensor(t, f.floats(fixture_name), t.is_state ? state.data() : params.data());
    }
  };
  load_parameters();
  AlignedBuffer<std::byte> arena(Net::arena_bytes(batch));
  Run run;
  run.batch = batch;
  run.params = params.data();
  run.state = state.data();
  run.arena = arena.data();

  run.mode = Mode::eval;
  const float* y = Net::forward(x.data(), run);
  CHECK(max_relative_error(y, fixture_ndhwc(f, "output_eval")) <= torch_tolerance);

  run.mode = Mode::train;
  y = Net::forward(x.data(), run);
  CHECK(max_relative_error(y, fixture_ndhwc(f, "output_train")) <= torch_tolerance);
  for (const auto& t : tensors) {
    if (!t.is_state) continue;
    const std::string after = fixture_name_for(f, "state_after.", t.name);
    REQUIRE_MESSAGE(!after.empty(), "fixture lacks the updated " << t.name);
    CHECK_MESSAGE(max_relative_error(torch_tensor(t, state.data()), f.floats(after)) <= torch_tolerance, t.name);
  }

  const std::vector<float> upstream = fixture_ndhwc(f, "upstream");
  std::vector<float> dx(x.size(), 0.0f);
  Net::backward(x.data(), upstream.data(), dx.data(), grads.data(), run);
  CHECK(max_relative_error(dx, fixture_ndhwc(f, "grad_input")) <= torch_tolerance);
  for (const auto& t : tensors) {
    if (t.is_state) continue;
    const std::string g = fixture_name_for(f, "grad.", t.name);
    REQUIRE_MESSAGE(!g.empty(), "fixture lacks the gradient of " << t.name);
    CHECK_MESSAGE(max_relative_error(torch_tensor(t, grads.data()), f.floats(g)) <= torch_tolerance, t.name);
  }
}

}  // namespace

TEST_CASE("Conv3d fixtures") {
  check_against_fixture<Sequential<Input<2, 5, 5, 5>, Conv<3, 3>>>("layer_conv_k3");
  check_against_fixture<Sequential<Input<2, 6, 6, 6>, Conv<3, 3, 2, 1>>>("layer_conv_k3_s2_p1");
  check_against_fixture<Sequential<Input<1, 9, 9, 9>, Conv<4, 5, 2>>>("layer_conv_k5_s2");
}

TEST_CASE("ConvTranspose3d fixtures") {
  check_against_fixture<Sequential<Input<3, 3, 3, 3>, DeConv<2, 3, 2, 1>>>("layer_deconv_k3_s2_p1");
  check_against_fixture<Sequential<Input<2, 3, 3, 3>, DeConv<3, 2, 2>>>("layer_deconv_k2_s2");
}

TEST_CASE("Linear fixtures (flatten order of a map, and a vector)") {
  check_against_fixture<Sequential<Input<2, 3, 3, 3>, FC<5>>>("layer_fc_map");
  check_against_fixture<Sequential<Input<6, 1, 1, 1>, FC<4>>>("layer_fc_vec");
}

TEST_CASE("MaxPool3d and MaxUnpool3d fixtures") {
  check_against_fixture<Sequential<Input<3, 5, 5, 5>, MaxPool<2>>>("layer_maxpool2_odd");
  check_against_fixture<Sequential<Input<3, 4, 4, 4>, MaxPool<2>, MaxUnPool<2>>>("layer_maxpool_unpool");
}

TEST_CASE("Activation fixtures") {
  check_against_fixture<Sequential<Input<3, 3, 3, 3>, ReLU>>("layer_relu");
  check_against_fixture<Sequential<Input<3, 3, 3, 3>, LeakyReLU<0.1f>>>("layer_leaky_relu");
  check_against_fixture<Sequential<Input<3, 3, 3, 3>, PReLU>>("layer_prelu");
  check_against_fixture<Sequential<Input<5, 1, 1, 1>, SoftMax>>("layer_softmax");
}

TEST_CASE("BatchNorm fixtures (3d and 1d)") {
  check_against_fixture<Sequential<Input<3, 3, 3, 3>, BatchNorm>>("layer_batchnorm3d");
  check_against_fixture<Sequential<Input<6, 1, 1, 1>, BatchNorm>>("layer_batchnorm1d");
}

TEST_CASE("Squeeze-and-Excitation fixtures (map and vector)") {
  check_against_fixture<Sequential<Input<4, 3, 3, 3>, SE<2>>>("layer_se_map");
  check_against_fixture<Sequential<Input<8, 1, 1, 1>, SE<4>>>("layer_se_vec");
}

TEST_CASE("Cross-entropy fixture (with an ignored label)") {
  const SafetensorsFile f = load_fixture("layer_cross_entropy");
  const auto logits = f.floats("input");
  const auto& shape = f.entry("input").shape;
  const auto labels = f.int32s("labels");
  std::vector<float> grad(logits.size());
  const float loss = cross_entropy(logits.data(), labels.data(), shape[0], shape[1], grad.data());
  CHECK(max_relative_error(&loss, f.floats("loss")) <= torch_tolerance);
  CHECK(max_relative_error(grad, f.floats("grad_input")) <= torch_tolerance);
}

TEST_CASE("Cross-entropy: a label out of range is an error, an all-ignored batch has zero loss") {
  const std::vector<float> logits{1, 2, 3, 4};
  std::vector<float> grad(4, 7.0f);
  const std::vector<std::int32_t> bad{0, 5};
  CHECK_THROWS_AS(cross_entropy(logits.data(), bad.data(), 2, 2, grad.data()), dvs::error);
  const std::vector<std::int32_t> ignored{ignore_label, ignore_label};
  CHECK(cross_entropy(logits.data(), ignored.data(), 2, 2, grad.data()) == 0.0f);
  CHECK(std::all_of(grad.begin(), grad.end(), [](float g) { return g == 0.0f; }));
}

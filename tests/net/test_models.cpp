// The full-size ready-made models: exact layer shapes, parameter counts and PyTorch names
// (DESIGN.md section 2), one evaluation pass of each, and one full-size training step that the
// fast paths (sparse, Winograd) and the plain dense path must take alike.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "dvs/core/random.hpp"
#include "dvs/net/models.hpp"
#include "dvs/net/network.hpp"
#include "dvs/net/trainer.hpp"
#include "occupancy_grids.hpp"
#include "support/fixture.hpp"

using namespace dvs;

namespace {
// Per scale: 4 conv blocks + the FC(1024) block, each with BN (2C), PReLU (C), SE (2*C*C/16 + C/16 + C).
constexpr index_t se_params(index_t c) { return 2 * c * (c / 16) + c / 16 + c; }
constexpr index_t block(index_t weights, index_t c) { return weights + c + 2 * c + c + se_params(c); }
constexpr index_t scale_params = block(27 * 1 * 32, 32) + block(27 * 32 * 32, 32) + block(27 * 32 * 64, 64) +
                                 block(27 * 64 * 64, 64) + block(8000 * 1024, 1024);
}  // namespace

TEST_CASE("MS3_DVS has the paper's shapes, parameter count and PyTorch names") {
  using Extractor = DVSExtractor<>;
  static_assert(std::is_same_v<Extractor::layer<0>::out_shape, Shape<32, 30, 30, 30>>);
  static_assert(std::is_same_v<Extractor::layer<4>::out_shape, Shape<32, 28, 28, 28>>);
  static_assert(std::is_same_v<Extractor::layer<8>::out_shape, Shape<32, 14, 14, 14>>);
  static_assert(std::is_same_v<Extractor::layer<13>::out_shape, Shape<64, 10, 10, 10>>);
  static_assert(std::is_same_v<Extractor::layer<17>::out_shape, Shape<64, 5, 5, 5>>);
  static_assert(std::is_same_v<Extractor::out_shape, Shape<1024, 1, 1, 1>>);
  static_assert(MS3_DVS::param_count(9) == 3 * scale_params + 3 * 1024 * 9 + 9);
  static_assert(MS1_DVS::param_count(9) == scale_params + 1024 * 9 + 9);

  Network<MS3_DVS> net(9, 1);
  // The checkpoint's tensor list (built layer by layer, not from param_count) covers exactly the
  // independently counted parameters.
  index_t listed = 0;
  for (const auto& t : net.tensors())
    if (!t.is_state) listed += t.count;
  CHECK(listed == 3 * scale_params + 3 * 1024 * 9 + 9);
  CHECK(net.info().model_type == "MS3_DVS");
  CHECK(net.info().voxel_sizes == std::vector<double>{0.05, 0.10, 0.15});
  const auto tensors = net.tensors();
  const auto find = [&](const std::string& name) {
    for (const auto& t : tensors)
      if (t.name == name) return t.torch_shape;
    return std::vector<index_t>{};
  };
  CHECK(find("scale2.block5.fc.weight") == std::vector<index_t>{1024, 8000});
  CHECK(find("scale0.block2.conv.weight") == std::vector<index_t>{32, 32, 3, 3, 3});
  CHECK(find("scale1.block4.se.fc1.weight") == std::vector<index_t>{4, 64});
  CHECK(find("scale1.block5.se.fc2.weight") == std::vector<index_t>{1024, 64});
  CHECK(find("scale0.block3.prelu.weight") == std::vector<index_t>{64});
  CHECK(find("classifier.weight") == std::vector<index_t>{9, 3072});
  CHECK(tensors.size() == 3 * 5 * 11 + 2);

  // One sample with a plane of occupied voxels per scale: probabilities sum to one.
  std::vector<float> grids(3 * 32 * 32 * 32, 0.0f);
  for (index_t k = 0; k < 3; ++k)
    for (index_t i = 0; i < 32 * 32; ++i) grids[static_cast<std::size_t>(k * 32768 + i * 32 + 10 + k)] = 1.0f;
  const auto p = net.predict(grids.data(), 1);
  double sum = 0.0;
  for (float v : p) sum += v;
  CHECK(sum == doctest::Approx(1.0).epsilon(1e-5));
}

TEST_CASE("VoxNet has Maturana and Scherer's shapes") {
  using Body = VoxNet::extractor;
  static_assert(std::is_same_v<Body::layer<0>::out_shape, Shape<32, 14, 14, 14>>);
  static_assert(std::is_same_v<Body::layer<4>::out_shape, Shape<32, 6, 6, 6>>);
  static_assert(VoxNet::param_count(9) == (125 * 32 + 32) + (27 * 32 * 32 + 32) + (6912 * 128 + 128) + (128 * 9 + 9));
  Network<VoxNet> net(9, 1);
  std::vector<float> grids(32 * 32 * 32, 0.0f);
  grids[100] = 1.0f;
  const auto p = net.predict(grids.data(), 1);
  CHECK(p.size() == 9);
  const auto tensors = net.tensors();
  REQUIRE(tensors.size() == 8);
  // One chain's names, the classifier as its fourth block (as the PyTorch module names it).
  CHECK(tensors[6].name == "block4.fc.weight");
  CHECK(tensors[6].torch_shape == std::vector<index_t>{9, 128});
  CHECK(tensors[7].name == "block4.fc.bias");
}

TEST_CASE("one compiled model takes any class count") {
  // NYU40 (ScanNet's full label set) and a two-class map, with the same type.
  for (const index_t classes : {2, 40}) {
    Network<VoxNet> net(classes, 3);
    CHECK(net.num_classes() == classes);
    CHECK(net.num_params() == VoxNet::param_count(classes));
    std::vector<float> grids(2 * 32 * 32 * 32, 0.0f);
    grids[100] = grids[32768 + 5000] = 1.0f;
    const auto p = net.predict(grids.data(), 2);
    REQUIRE(p.size() == static_cast<std::size_t>(2 * classes));
    for (index_t n = 0; n < 2; ++n) {
      double sum = 0.0;
      for (index_t c = 0; c < classes; ++c) sum += p[static_cast<std::size_t>(n * classes + c)];
      CHECK(sum == doctest::Approx(1.0).epsilon(1e-5));
    }
  }
  CHECK_THROWS_WITH_AS(Network<VoxNet>(0, 1), doctest::Contains("at least 1 class"), error);
}

namespace {

/// One training step (train-mode forward, cross-entropy, backward, Adam) of the full-size model
/// on the default fast paths and on the dense direct path from the same start: same loss,
/// gradients and update.
template <class Model>
void check_full_size_step() {
  constexpr index_t batch = 2, classes = 5;
  Network<Model> fast(classes, 11), plain(classes, 11);
  plain.set_sparse(false);
  plain.set_winograd(false);
  const std::vector<float> grids = test::occupancy_grids(Model::num_scales, batch, 32, 3);
  const std::vector<std::int32_t> labels{1, 4};
  Trainer<Model> fast_trainer(fast), plain_trainer(plain);
  const float fast_loss = fast_trainer.train_step(grids, labels);
  const float plain_loss = plain_trainer.train_step(grids, labels);
  CHECK(std::isfinite(fast_loss));
  CHECK(std::fabs(fast_loss - plain_loss) <= 1e-4 * std::max(1.0f, std::fabs(plain_loss)));
  const std::vector<float> plain_grads(plain.gradients().begin(), plain.gradients().end());
  CHECK(norm_relative_error(fast.gradients().data(), plain_grads) <= 1e-3);  // float rounding of 25 M-term sums
  // Adam's first step moves each parameter by about lr * sign(gradient): where a gradient is
  // significant the two updates must agree; near-zero gradients may round to either sign.
  double largest = 0.0;
  for (const float g : plain_grads) largest = std::max(largest, static_cast<double>(std::fabs(g)));
  REQUIRE(largest > 0.0);
  index_t compared = 0, differing = 0;
  for (std::size_t i = 0; i < plain_grads.size(); ++i) {
    if (std::fabs(plain_grads[i]) < 1e-3 * largest) continue;
    ++compared;
    differing += std::fabs(fast.parameters()[static_cast<index_t>(i)] - plain.parameters()[static_cast<index_t>(i)]) > 1e-6f;
  }
  CHECK(compared > static_cast<index_t>(plain_grads.size()) / 20);  // most FC weights see empty voxels
  CHECK(differing == 0);
}
}  // namespace

TEST_CASE("MS1_DVS: a full-size training step on the fast paths equals the dense direct path") {
  check_full_size_step<MS1_DVS>();
}

TEST_CASE("MS3_DVS: a full-size training step on the fast paths equals the dense direct path") {
  check_full_size_step<MS3_DVS>();
}

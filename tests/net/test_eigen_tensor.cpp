// The Eigen Tensor overloads (eigen_tensor.hpp) give the pointer API's numbers on the same grids,
// in chunks of any size, for one and two scales, float and uint8 grids; wrong shapes are errors.
#include <doctest/doctest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "dvs/core/random.hpp"
#include "dvs/net/eigen_tensor.hpp"
#include "support/error_message.hpp"
#include "tiny_models.hpp"

namespace {

using dvs::index_t;
constexpr index_t n = dvs::test::TinyExtractor::in_shape::depth;  // 20
using Grids = Eigen::Tensor<float, 5, Eigen::RowMajor>;

/// N random sparse occupancy grids of K scales.
Grids random_grids(index_t samples, index_t k, std::uint64_t seed) {
  Grids g(samples, k, n, n, n);
  dvs::Rng rng(seed);
  for (index_t i = 0; i < g.size(); ++i) g.data()[i] = rng.uniform() < 0.05 ? 1.0f : 0.0f;
  return g;
}

/// Samples [first, first + count) in the network's scale-major order, element by element through
/// the tensor's own (n, s, x, y, z) indexing.
std::vector<float> scale_major_by_index(const Grids& g, index_t first, index_t count) {
  const index_t k = g.dimension(1);
  std::vector<float> out;
  for (index_t s = 0; s < k; ++s)
    for (index_t i = first; i < first + count; ++i)
      for (index_t x = 0; x < n; ++x)
        for (index_t y = 0; y < n; ++y)
          for (index_t z = 0; z < n; ++z) out.push_back(g(i, s, x, y, z));
  return out;
}

/// The pointer API's logits and probabilities of `g`, chunk by chunk.
template <class Arch>
void check_against_pointer_api(dvs::Network<Arch>& net, const Grids& g, index_t batch) {
  const index_t samples = g.dimension(0), classes = net.num_classes();
  const dvs::ClassTensor logits = dvs::logits(net, g, batch);
  const dvs::ClassTensor probabilities = dvs::predict(net, dvs::GridTensorMap<float>(g.data(), g.dimensions()), batch);
  const Eigen::Tensor<std::uint8_t, 5, Eigen::RowMajor> bytes = g.cast<std::uint8_t>();
  const dvs::ClassTensor byte_logits = dvs::logits(net, bytes, batch);
  REQUIRE(logits.dimension(0) == samples);
  REQUIRE(logits.dimension(1) == classes);
  REQUIRE(probabilities.dimension(0) == samples);
  for (index_t first = 0; first < samples; first += batch) {
    const index_t count = std::min(batch, samples - first);
    const std::vector<float> chunk = scale_major_by_index(g, first, count);
    const std::vector<float> expected_p = net.predict(chunk.data(), count);
    const float* expected_z = net.forward(chunk.data(), count, dvs::Mode::eval);
    for (index_t i = 0; i < count; ++i)
      for (index_t c = 0; c < classes; ++c) {
        CHECK(logits(first + i, c) == expected_z[i * classes + c]);
        CHECK(byte_logits(first + i, c) == expected_z[i * classes + c]);
        CHECK(probabilities(first + i, c) == expected_p[static_cast<std::size_t>(i * classes + c)]);
      }
  }
}

template <class Arch>
void check_train_step(std::uint64_t seed) {
  const index_t samples = 5;
  const Grids g = random_grids(samples, Arch::num_scales, seed);
  Eigen::Tensor<std::int32_t, 1> labels(samples);
  for (index_t i = 0; i < samples; ++i) labels(i) = static_cast<std::int32_t>(i % dvs::test::tiny_classes);
  labels(1) = dvs::ignore_label;
  dvs::Network<Arch> by_tensor(dvs::test::tiny_classes, 3), by_pointer(dvs::test::tiny_classes, 3);
  dvs::Trainer<Arch> tensor_trainer(by_tensor), pointer_trainer(by_pointer);
  const std::vector<float> chunk = scale_major_by_index(g, 0, samples);
  for (int step = 0; step < 2; ++step) {
    const float tensor_loss = dvs::train_step(tensor_trainer, g, labels);
    const float pointer_loss = pointer_trainer.train_step(chunk.data(), labels.data(), samples);
    CHECK(tensor_loss == pointer_loss);
  }
  const auto a = by_tensor.parameters(), b = by_pointer.parameters();
  REQUIRE(a.size() == b.size());
  index_t differing = 0;
  for (std::size_t i = 0; i < a.size(); ++i) differing += a[i] != b[i];
  CHECK(differing == 0);
  CHECK(std::vector<float>(by_tensor.state().begin(), by_tensor.state().end()) ==
        std::vector<float>(by_pointer.state().begin(), by_pointer.state().end()));
}

}  // namespace

TEST_CASE("Eigen tensors give the pointer API's numbers with one scale (no reordering)") {
  dvs::Network<dvs::test::TinyMS1> net(dvs::test::tiny_classes, 11);
  check_against_pointer_api(net, random_grids(7, 1, 1), 3);   // chunks 3, 3, 1
  check_against_pointer_api(net, random_grids(2, 1, 2), 16);  // one chunk smaller than the batch
}

TEST_CASE("Eigen tensors give the pointer API's numbers with two scales (reordered to scale-major)") {
  dvs::Network<dvs::test::TinyMS2> net(dvs::test::tiny_classes, 12);
  check_against_pointer_api(net, random_grids(7, 2, 3), 3);
  check_against_pointer_api(net, random_grids(5, 2, 4), 5);
}

TEST_CASE("train_step on Eigen tensors is the pointer API's step") {
  check_train_step<dvs::test::TinyMS1>(5);
  check_train_step<dvs::test::TinyMS2>(6);
}

TEST_CASE("Eigen tensor shapes that do not fit the network are errors naming both shapes") {
  dvs::Network<dvs::test::TinyMS2> net(dvs::test::tiny_classes, 1);
  const Grids one_scale = random_grids(4, 1, 7);
  CHECK(dvs::test::error_message([&] { dvs::predict(net, one_scale); }) ==
        "dvs::predict: grids of shape (N, K, x, y, z) = (N >= 1, 2, 20, 20, 20) expected, got (4, 1, 20, 20, 20)");
  const Grids wrong_grid(3, 2, n, n, n - 4);
  CHECK(dvs::test::error_message([&] { dvs::logits(net, wrong_grid); }) ==
        "dvs::logits: grids of shape (N, K, x, y, z) = (N >= 1, 2, 20, 20, 20) expected, got (3, 2, 20, 20, 16)");
  const Grids empty(0, 2, n, n, n);
  CHECK(dvs::test::error_message([&] { dvs::logits(net, empty); }).find("got (0, 2, 20, 20, 20)") != std::string::npos);
  const Grids good = random_grids(4, 2, 8);
  CHECK(dvs::test::error_message([&] { dvs::logits(net, good, 0); }) == "dvs::logits: batch must be at least 1, got 0");
  dvs::Trainer<dvs::test::TinyMS2> trainer(net);
  Eigen::Tensor<std::int32_t, 1> labels(3);
  labels.setZero();
  CHECK(dvs::test::error_message([&] { dvs::train_step(trainer, good, labels); }) == "dvs::train_step: 3 labels for 4 samples");
  CHECK(dvs::test::error_message([&] { dvs::train_step(trainer, one_scale, labels); }).find("dvs::train_step: grids of shape") == 0);
}

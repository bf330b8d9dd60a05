// The activity-mask (sparse) path gives the dense path's numbers to float rounding: forward in
// both modes, BatchNorm statistics, every parameter gradient. Channel counts are multiples of the
// SIMD width so the fast kernels run.
#include <doctest/doctest.h>

#include "dvs/net/models.hpp"
#include "dvs/net/network.hpp"
#include "dvs/train/cross_entropy.hpp"
#include "support/fixture.hpp"

using namespace dvs;

namespace {
using SimdExtractor = DVSExtractor<20, 16, 16, 32, 32, 32, 4>;
using SimdMS2 = MSK_DVS<2, SimdExtractor>;
// The gradients below the second convolution go through the sparse backward pass.
static_assert(SimdExtractor::sparse_top_layer == 4);

std::vector<float> sparse_grids(index_t batch, double occupied, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<float> g(static_cast<std::size_t>(2 * batch * SimdMS2::in_shape::size), 0.0f);
  // Clustered occupancy (a few surfaces), not uniform noise: that is what leaves empty regions.
  for (index_t s = 0; s < 2 * batch; ++s) {
    float* grid = g.data() + s * 8000;
    const auto z0 = static_cast<index_t>(rng.below(20));
    for (index_t x = 0; x < 20; ++x)
      for (index_t y = 0; y < 20; ++y)
        if (rng.bernoulli(occupied * 20)) grid[(x * 20 + y) * 20 + z0] = 1.0f;
  }
  return g;
}
}  // namespace

TEST_CASE("sparse and dense paths agree: forward, statistics, gradients") {
  constexpr index_t batch = 4;
  const auto grids = sparse_grids(batch, 0.03, 3);
  const std::vector<std::int32_t> labels{0, 2, 1, 2};
  Network<SimdMS2> dense(3, 8), sparse(3, 8);
  dense.set_sparse(false);
  REQUIRE(sparse.sparse());

  const float* a = dense.forward(grids.data(), batch, Mode::eval);
  const std::vector<float> dense_eval(a, a + batch * 3);
  const float* b = sparse.forward(grids.data(), batch, Mode::eval);
  CHECK(test::max_relative_error(b, dense_eval) <= 1e-4);

  std::vector<float> d1(batch * 3), d2(batch * 3);
  a = dense.forward(grids.data(), batch, Mode::train);
  const std::vector<float> dense_train(a, a + batch * 3);
  cross_entropy(a, labels.data(), batch, 3, d1.data());
  dense.backward(d1.data());
  b = sparse.forward(grids.data(), batch, Mode::train);
  CHECK(test::max_relative_error(b, dense_train) <= 1e-4);
  cross_entropy(b, labels.data(), batch, 3, d2.data());
  sparse.backward(d2.data());
  const std::vector<float> state(dense.state().begin(), dense.state().end());
  CHECK(test::max_relative_error(std::vector<float>(sparse.state().begin(), sparse.state().end()), state) <= 1e-4);
  for (const auto& t : dense.tensors()) {
    if (t.is_state) continue;
    CAPTURE(t.name);
    const auto ours = test::torch_tensor(t, sparse.gradients().data());
    const auto reference = test::torch_tensor(t, dense.gradients().data());
    const bool before_batch_norm = t.name.find("scale") == 0 && t.name.find(".bias") != std::string::npos &&
                                   (t.name.find(".conv.") != std::string::npos || t.name.find(".fc.") != std::string::npos);
    if (before_batch_norm) {
      // A bias that feeds a train-mode BatchNorm has a true gradient of 0: both paths give rounding noise.
      for (std::size_t i = 0; i < ours.size(); ++i) CHECK(std::fabs(ours[i] - reference[i]) <= 1e-5);
    } else {
      CHECK(test::norm_relative_error(ours, reference) <= 1e-4);
    }
  }
}

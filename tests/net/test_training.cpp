// Training behaviour: determinism, learning on a separable toy problem, argument errors.
#include <doctest/doctest.h>

#include "dvs/net/trainer.hpp"
#include "tiny_models.hpp"

using namespace dvs;
using namespace dvs::test;

namespace {
// Class 0: a filled slab low in the grid; class 1: a vertical pole; class 2: empty but for a
// few random voxels. Easy to tell apart, so a handful of steps must lower the loss.
void make_toy_batch(index_t batch, Rng& rng, std::vector<float>& grids, std::vector<std::int32_t>& labels) {
  constexpr index_t g = 20, v = g * g * g;
  grids.assign(static_cast<std::size_t>(2 * batch * v), 0.0f);
  labels.resize(static_cast<std::size_t>(batch));
  for (index_t n = 0; n < batch; ++n) {
    const auto label = static_cast<std::int32_t>(n % 3);
    labels[static_cast<std::size_t>(n)] = label;
    for (index_t k = 0; k < 2; ++k) {
      float* grid = grids.data() + (k * batch + n) * v;
      const index_t shift = static_cast<index_t>(rng.below(4));
      for (index_t x = 0; x < g; ++x)
        for (index_t y = 0; y < g; ++y)
          for (index_t z = 0; z < g; ++z) {
            bool on = false;
            if (label == 0) on = z == 4 + shift;
            if (label == 1) on = (x == 9 + shift / 2 && y == 10);
            if (label == 2) on = rng.bernoulli(0.01);
            if (on) grid[(x * g + y) * g + z] = 1.0f;
          }
    }
  }
}
}  // namespace

TEST_CASE("same seed, same run; another seed, another run") {
  Rng data_rng(1);
  std::vector<float> grids;
  std::vector<std::int32_t> labels;
  make_toy_batch(6, data_rng, grids, labels);
  const auto run = [&](std::uint64_t seed) {
    Network<TinyMS2> net(tiny_classes, seed);
    Trainer<TinyMS2> trainer(net);
    std::vector<float> losses;
    for (int s = 0; s < 3; ++s) losses.push_back(trainer.train_step(grids.data(), labels.data(), 6));
    return std::make_pair(losses, std::vector<float>(net.parameters().begin(), net.parameters().end()));
  };
  const auto a = run(42), b = run(42), c = run(43);
  CHECK(a.first == b.first);
  CHECK(a.second == b.second);
  CHECK(a.second != c.second);
}

TEST_CASE("training lowers the loss and learns a separable toy problem") {
  Network<TinyMS2> net(tiny_classes, 9);
  Trainer<TinyMS2> trainer(net, AdamConfig{.learning_rate = 3e-3});
  Rng rng(4);
  std::vector<float> grids;
  std::vector<std::int32_t> labels;
  float first_loss = 0.0f, last_loss = 0.0f;
  for (int step = 0; step < 40; ++step) {
    make_toy_batch(12, rng, grids, labels);
    const float loss = trainer.train_step(grids.data(), labels.data(), 12);
    if (step == 0) first_loss = loss;
    last_loss = loss;
  }
  CHECK(last_loss < 0.5f * first_loss);
  make_toy_batch(30, rng, grids, labels);
  const auto probabilities = net.predict(grids.data(), 30);
  index_t correct = 0;
  for (index_t n = 0; n < 30; ++n) {
    const float* p = probabilities.data() + n * 3;
    CHECK(std::fabs(p[0] + p[1] + p[2] - 1.0f) < 1e-5f);
    const index_t best = std::max_element(p, p + 3) - p;
    correct += best == labels[static_cast<std::size_t>(n)];
  }
  CHECK(correct >= 27);
}

TEST_CASE("exponential learning-rate decay") {
  Adam adam(4, AdamConfig{.learning_rate = 1e-3, .decay = 0.5});
  adam.decay_learning_rate();
  adam.decay_learning_rate();
  CHECK(adam.learning_rate() == doctest::Approx(2.5e-4));
}

TEST_CASE("bad arguments are errors, not crashes") {
  Network<TinyMS2> net(tiny_classes, 1);
  std::vector<float> grids(2 * 2 * TinyMS2::in_shape::size, 0.0f);
  CHECK_THROWS_AS(net.forward(grids.data(), 0, Mode::eval), dvs::error);
  CHECK_THROWS_AS(net.forward(grids.data(), 1, Mode::train), dvs::error);  // BatchNorm needs 2 samples
  CHECK_NOTHROW(net.forward(grids.data(), 1, Mode::eval));
  Network<TinyMS2> fresh(tiny_classes, 1);
  CHECK_THROWS_AS(fresh.backward(grids.data()), dvs::error);
  Trainer<TinyMS2> trainer(net);
  const std::vector<std::int32_t> bad_labels{0, 3};
  CHECK_THROWS_AS(trainer.train_step(grids.data(), bad_labels.data(), 2), dvs::error);
}

TEST_CASE("the span overloads take the batch from the sizes and refuse sizes that do not fit") {
  constexpr index_t per_sample = 2 * TinyMS2::in_shape::size;  // two scales
  Network<TinyMS2> net(tiny_classes, 1), twin(tiny_classes, 1);
  Rng rng(3);
  std::vector<float> grids;
  std::vector<std::int32_t> labels;
  make_toy_batch(4, rng, grids, labels);
  const auto logits = net.forward(grids, Mode::eval);
  REQUIRE(logits.size() == static_cast<std::size_t>(4 * tiny_classes));
  const float* direct = twin.forward(grids.data(), 4, Mode::eval);
  CHECK(std::equal(logits.begin(), logits.end(), direct));
  CHECK(net.predict(grids) == twin.predict(grids.data(), 4));
  const std::span<const float> short_by_one(grids.data(), grids.size() - 1);
  CHECK_THROWS_WITH_AS(net.forward(short_by_one, Mode::eval), doctest::Contains("not a whole number of samples"), dvs::error);
  CHECK_THROWS_AS(net.predict(std::span<const float>{}), dvs::error);
  // backward checks the logit gradients against the last forward's batch.
  net.forward(grids, Mode::train);
  CHECK_THROWS_WITH_AS(net.backward(std::vector<float>(3 * tiny_classes, 0.1f)), doctest::Contains("logit gradients"),
                       dvs::error);
  CHECK_NOTHROW(net.backward(std::vector<float>(4 * tiny_classes, 0.1f)));
  // train_step takes the batch from the labels.
  Trainer<TinyMS2> a(net), b(twin);
  CHECK(a.train_step(grids, labels) == b.train_step(grids.data(), labels.data(), 4));
  CHECK_THROWS_WITH_AS(a.train_step(std::span<const float>(grids.data(), 3 * per_sample), labels),
                       doctest::Contains("for 4 labels"), dvs::error);
}

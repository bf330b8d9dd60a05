#pragma once
/// \file
/// Adam (Kingma & Ba) over one flat parameter buffer, with PyTorch's defaults and update order:
///   m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
///   p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
/// and an optional exponential learning-rate decay applied by decay_learning_rate() (per epoch).
/// The step is a pure function of (parameters, gradients, state), so data-parallel training
/// only has to reduce the gradients first.
#include <cmath>
#include <span>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"

namespace dvs {

struct AdamConfig {
  double learning_rate = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  /// Multiplies the learning rate at each decay_learning_rate() call (1 = no decay).
  double decay = 1.0;
};

class Adam {
 public:
  explicit Adam(index_t num_params = 0, AdamConfig config = {})
      : config_(config), learning_rate_(config.learning_rate), m_(num_params), v_(num_params) {}

  void step(std::span<float> params, std::span<const float> grads) {
    if (static_cast<index_t>(params.size()) != m_.size() || grads.size() != params.size())
      fail("Adam::step", "parameter and gradient sizes differ from the optimizer's state");
    ++steps_;
    const double correction1 = 1.0 - std::pow(config_.beta1, static_cast<double>(steps_));
    const double correction2 = 1.0 - std::pow(config_.beta2, static_cast<double>(steps_));
    const auto b1 = static_cast<float>(config_.beta1), b2 = static_cast<float>(config_.beta2);
    const auto step_size = static_cast<float>(learning_rate_ / correction1);
    const auto inv_sqrt_c2 = static_cast<float>(1.0 / std::sqrt(correction2));
    const auto eps = static_cast<float>(config_.eps);
    float* m = m_.data();
    float* v = v_.data();
    const index_t n = m_.size();
    for (index_t i = 0; i < n; ++i) {
      const float g = grads[static_cast<std::size_t>(i)];
      m[i] = b1 * m[i] + (1.0f - b1) * g;
      v[i] = b2 * v[i] + (1.0f - b2) * g * g;
      params[static_cast<std::size_t>(i)] -= step_size * m[i] / (std::sqrt(v[i]) * inv_sqrt_c2 + eps);
    }
  }

  void decay_learning_rate() { learning_rate_ *= config_.decay; }

  const AdamConfig& config() const { return config_; }
  double learning_rate() const { return learning_rate_; }
  void set_learning_rate(double lr) { learning_rate_ = lr; }
  index_t steps() const { return steps_; }
  void set_steps(index_t steps) { steps_ = steps; }
  /// First and second moment estimates, in the parameters' layout (saved with checkpoints).
  AlignedBuffer<float>& first_moment() { return m_; }
  AlignedBuffer<float>& second_moment() { return v_; }
  const AlignedBuffer<float>& first_moment() const { return m_; }
  const AlignedBuffer<float>& second_moment() const { return v_; }

 private:
  AdamConfig config_;
  double learning_rate_;
  index_t steps_ = 0;
  AlignedBuffer<float> m_, v_;
};

}  // namespace dvs

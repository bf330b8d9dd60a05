#pragma once
/// \file
/// ClassifierHead<InFeatures>: the final fully connected layer of a classifier, whose width (the
/// class count) is a run-time value. The extractors before it keep their compile-time shapes;
/// only this layer depends on the label set, so a program compiles each model once and takes any
/// number of classes.
///
/// Parameters: weight [InFeatures][classes] (dvs's FC layout, so the numbers are FCLayer's), then
/// bias [classes]; in PyTorch `weight` [classes, InFeatures] and `bias` [classes].
/// Cost: 2 * InFeatures * classes multiply-adds per sample (Eigen GEMM).
#include <string>

#include "dvs/kernels/matmul.hpp"
#include "dvs/layers/layer.hpp"

namespace dvs {

template <index_t InFeatures>
struct ClassifierHead {
  static_assert(InFeatures >= 1, "ClassifierHead<InFeatures> needs InFeatures >= 1");
  static constexpr index_t in_features = InFeatures;

  static constexpr index_t num_params(index_t classes) { return InFeatures * classes + classes; }

  static void init(float* params, index_t classes, Rng& rng) {
    init_uniform_fan_in(params, InFeatures * classes, InFeatures, rng);
    init_uniform_fan_in(params + InFeatures * classes, classes, InFeatures, rng);
  }

  static void forward(const float* x, float* logits, const float* params, index_t batch, index_t classes) {
    kernels::matmul_forward(x, params, params + InFeatures * classes, logits, batch, InFeatures, classes);
  }

  /// Writes the parameter gradients; adds the input gradient into dx (the backward rule).
  static void backward(const float* x, const float* dlogits, float* dx, const float* params, float* dparams,
                       index_t batch, index_t classes) {
    kernels::matmul_backward_weights(x, dlogits, dparams, dparams + InFeatures * classes, batch, InFeatures, classes);
    kernels::matmul_backward_data(dlogits, params, dx, batch, InFeatures, classes);
  }

  /// `name` prefixes both tensors ("classifier" -> classifier.weight, classifier.bias).
  static void describe(const std::string& name, index_t classes, index_t offset, TensorList& list) {
    const index_t weights = InFeatures * classes;
    // PyTorch [o][f] -> dvs [f][o].
    auto transpose = [classes](index_t t) { return (t % InFeatures) * classes + t / InFeatures; };
    list.push_back({name + ".weight", {classes, InFeatures}, false, offset, weights, transpose});
    list.push_back({name + ".bias", {classes}, false, offset + weights, classes, {}});
  }
};

}  // namespace dvs

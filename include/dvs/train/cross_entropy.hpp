#pragma once
/// \file
/// Cross-entropy fused with log-softmax, on logits (PyTorch's CrossEntropyLoss with ignore_index):
/// loss = mean over the non-ignored samples of -log softmax(logits)[label].
/// Fusing is exact where a separate softmax would saturate to 0 and make the log infinite.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"

namespace dvs {

inline constexpr std::int32_t ignore_label = -1;

/// Returns the mean loss and, when dlogits is not null, writes its gradient with respect to the
/// logits ([batch x classes], zero rows for ignored samples). A batch with every sample ignored
/// has loss 0 and zero gradients. Labels outside [0, classes) other than `ignore` are an error.
/// `divide_by` > 0 replaces the count of non-ignored samples as the mean's divisor: data-parallel
/// workers divide their share by the whole batch's count, and their losses then sum to its mean.
inline float cross_entropy(const float* logits, const std::int32_t* labels, index_t batch, index_t classes,
                           float* dlogits = nullptr, std::int32_t ignore = ignore_label, index_t divide_by = 0) {
  index_t counted = 0;
  for (index_t n = 0; n < batch; ++n) {
    if (labels[n] == ignore) continue;
    if (labels[n] < 0 || labels[n] >= classes)
      fail("cross_entropy", "label " + std::to_string(labels[n]) + " of sample " + std::to_string(n) +
                                " is outside [0, " + std::to_string(classes) + ")");
    ++counted;
  }
  const double divisor = static_cast<double>(divide_by > 0 ? divide_by : counted);
  double total = 0.0;
  for (index_t n = 0; n < batch; ++n) {
    const float* z = logits + n * classes;
    float* dz = dlogits != nullptr ? dlogits + n * classes : nullptr;
    if (labels[n] == ignore) {
      if (dz != nullptr) std::fill(dz, dz + classes, 0.0f);
      continue;
    }
    const double top = *std::max_element(z, z + classes);
    double sum = 0.0;
    for (index_t c = 0; c < classes; ++c) sum += std::exp(z[c] - top);
    const double log_sum = top + std::log(sum);
    total += log_sum - z[labels[n]];
    if (dz != nullptr)
      for (index_t c = 0; c < classes; ++c) {
        const double p = std::exp(z[c] - log_sum);
        dz[c] = static_cast<float>((p - (c == labels[n] ? 1.0 : 0.0)) / divisor);
      }
  }
  return counted > 0 ? static_cast<float>(total / divisor) : 0.0f;
}

}  // namespace dvs

#pragma once
// Helpers for tests that compare against the PyTorch fixtures in tests/data/fixtures
// (written by tools/torch_reference.py).
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include <doctest/doctest.h>

#include "dvs/io/safetensors.hpp"
#include "dvs/layers/layer.hpp"

namespace dvs::test {

inline SafetensorsFile load_fixture(const std::string& name) {
  return SafetensorsFile::read(std::string(DVS_TEST_DATA) + "/fixtures/" + name + ".safetensors");
}

/// PyTorch N,C,D,H,W (or N,F) -> dvs N,D,H,W,C (or N,F).
inline std::vector<float> to_ndhwc(const std::vector<float>& values, const std::vector<index_t>& shape) {
  if (shape.size() != 5) return values;
  const index_t n = shape[0], c = shape[1], d = shape[2], h = shape[3], w = shape[4];
  std::vector<float> out(values.size());
  for (index_t a = 0; a < n; ++a)
    for (index_t ch = 0; ch < c; ++ch)
      for (index_t z = 0; z < d * h * w; ++z)
        out[static_cast<std::size_t>((a * d * h * w + z) * c + ch)] =
            values[static_cast<std::size_t>((a * c + ch) * d * h * w + z)];
  return out;
}

inline std::vector<float> fixture_ndhwc(const SafetensorsFile& f, const std::string& name) {
  return to_ndhwc(f.floats(name), f.entry(name).shape);
}

/// max_i |a_i - b_i| / max(|b_i|, 1e-3 * max_j |b_j|): relative error with a floor, so values
/// that cancel to almost nothing are judged against the tensor's scale.
inline double max_relative_error(const float* a, const std::vector<float>& b) {
  double scale = 0.0;
  for (float v : b) scale = std::max(scale, static_cast<double>(std::fabs(v)));
  const double floor = std::max(1e-3 * scale, 1e-30);
  double worst = 0.0;
  for (std::size_t i = 0; i < b.size(); ++i) {
    const double err = std::fabs(static_cast<double>(a[i]) - b[i]) / std::max(static_cast<double>(std::fabs(b[i])), floor);
    worst = std::max(worst, err);
  }
  return worst;
}
inline double max_relative_error(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  return max_relative_error(a.data(), b);
}

/// ||a - b|| / ||b||: the relative error of a whole tensor. Used where float32 rounding through a
/// deep network (BatchNorm over 4 samples cancels most of a gradient) makes single elements
/// differ by more: PyTorch's own float32 run scores ~2e-3 max-relative there, ~5e-5 in norm.
inline double norm_relative_error(const float* a, const std::vector<float>& b) {
  double diff = 0.0, ref = 0.0;
  for (std::size_t i = 0; i < b.size(); ++i) {
    diff += (static_cast<double>(a[i]) - b[i]) * (static_cast<double>(a[i]) - b[i]);
    ref += static_cast<double>(b[i]) * b[i];
  }
  return std::sqrt(diff / std::max(ref, 1e-300));
}
inline double norm_relative_error(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  return norm_relative_error(a.data(), b);
}

/// Reference tolerance for comparisons with PyTorch.
inline constexpr double torch_tolerance = 1e-4;

/// Finds the fixture tensor `<prefix><...>` whose name ends with the tensor's own name (the part
/// after `block{j}.<layer>.`); returns "" when there is none.
inline std::string fixture_name_for(const SafetensorsFile& f, const std::string& prefix, const std::string& full_name) {
  // full_name = block{j}.<layer>.<local>
  const auto first = full_name.find('.');
  const auto second = full_name.find('.', first + 1);
  const std::string local = full_name.substr(second + 1);
  std::string found;
  for (const auto& [name, e] : f.entries()) {
    if (name.rfind(prefix, 0) != 0) continue;
    const std::string rest = name.substr(prefix.size());
    if (rest == local || (rest.size() > local.size() && rest.compare(rest.size() - local.size(), local.size(), local) == 0 &&
                          rest[rest.size() - local.size() - 1] == '.')) {
      REQUIRE_MESSAGE(found.empty(), "two fixture tensors match " << full_name);
      found = name;
    }
  }
  return found;
}

/// Copies a PyTorch-layout tensor into dvs layout.
inline void load_tensor(const TensorInfo& t, const std::vector<float>& torch_values, float* base) {
  REQUIRE(static_cast<index_t>(torch_values.size()) == t.count);
  for (index_t i = 0; i < t.count; ++i)
    base[t.offset + (t.internal_index ? t.internal_index(i) : i)] = torch_values[static_cast<std::size_t>(i)];
}
inline std::vector<float> torch_tensor(const TensorInfo& t, const float* base) {
  std::vector<float> out(static_cast<std::size_t>(t.count));
  for (index_t i = 0; i < t.count; ++i) out[static_cast<std::size_t>(i)] = base[t.offset + (t.internal_index ? t.internal_index(i) : i)];
  return out;
}

}  // namespace dvs::test

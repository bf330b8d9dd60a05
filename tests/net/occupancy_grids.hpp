#pragma once
// Street-like occupancy grids for the network tests (scale-major, as the networks take them).
#include <cstdint>
#include <vector>

#include "dvs/core/index.hpp"
#include "dvs/core/random.hpp"

namespace dvs::test {

/// Occupancy grids of `side`^3 per sample and scale: a ground plane with holes and a pole, at a
/// height that varies; every `empty_every`-th sample is empty (all background).
inline std::vector<float> occupancy_grids(index_t scales, index_t batch, index_t side, std::uint64_t seed,
                                   index_t empty_every = 0) {
  Rng rng(seed);
  std::vector<float> g(static_cast<std::size_t>(scales * batch * side * side * side), 0.0f);
  for (index_t s = 0; s < scales * batch; ++s) {
    if (empty_every > 0 && (s % batch) % empty_every == empty_every - 1) continue;
    float* grid = g.data() + s * side * side * side;
    const auto z0 = static_cast<index_t>(rng.below(static_cast<std::uint64_t>(side / 2)));
    const auto px = static_cast<index_t>(rng.below(static_cast<std::uint64_t>(side)));
    const auto py = static_cast<index_t>(rng.below(static_cast<std::uint64_t>(side)));
    for (index_t x = 0; x < side; ++x)
      for (index_t y = 0; y < side; ++y)
        if (rng.bernoulli(0.6)) grid[(x * side + y) * side + z0] = 1.0f;
    for (index_t z = z0; z < side; ++z) grid[(px * side + py) * side + z] = 1.0f;
  }
  return g;
}

}  // namespace dvs::test

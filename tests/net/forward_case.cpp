// Helper for the `dvs forward` tests: `make DIR` writes a VoxNet checkpoint, grids (N,1,32,32,32)
// uint8, wrongly shaped grids and the logits the library computes; `check DIR` compares the
// logits `dvs forward` wrote with those.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "dvs/io/npy.hpp"
#include "dvs/net/checkpoint.hpp"
#include "dvs/net/models.hpp"

int main(int argc, char** argv) {
  if (argc != 3) return 2;
  const std::string mode = argv[1], dir = argv[2];
  using Arch = dvs::VoxNet;
  constexpr dvs::index_t n = 3, voxels = 32 * 32 * 32;
  if (mode == "make") {
    dvs::Network<Arch> net(3, 3);
    net.info().class_names = {"ground", "facade", "pole"};
    dvs::save_checkpoint(net, dir + "/voxnet.safetensors");
    dvs::Rng rng(4);
    std::vector<std::uint8_t> grids(n * voxels);
    for (auto& g : grids) g = rng.bernoulli(0.03) ? 1 : 0;
    dvs::write_npy<std::uint8_t>(dir + "/grids.npy", grids, {n, 1, 32, 32, 32});
    dvs::write_npy<std::uint8_t>(dir + "/bad_grids.npy", grids, {n, 32, 32, 32, 1});
    std::vector<float> input(grids.begin(), grids.end());
    const float* logits = net.forward(input.data(), n, dvs::Mode::eval);
    dvs::write_npy<float>(dir + "/expected.npy", std::vector<float>(logits, logits + n * 3), {n, 3});
    return 0;
  }
  const auto got = dvs::read_npy(dir + "/logits.npy"), want = dvs::read_npy(dir + "/expected.npy");
  if (got.shape != want.shape) {
    std::fprintf(stderr, "logits shape differs\n");
    return 1;
  }
  const auto a = got.to_float(), b = want.to_float();
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::fabs(a[i] - b[i]) > 1e-6f * (1.0f + std::fabs(b[i]))) {
      std::fprintf(stderr, "logit %zu: %g vs %g\n", i, a[i], b[i]);
      return 1;
    }
  return 0;
}

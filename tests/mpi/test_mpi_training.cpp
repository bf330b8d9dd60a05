// Data-parallel training over MPI ranks takes the step one process takes on the whole batch.
// Run under mpirun with any rank count: every rank trains a tiny two-scale network on its share
// of each step's batch (shares uneven where the ranks do not divide it) with MpiReduction, and
// also trains a reference copy alone on the whole batch. Exit 0 when every check holds, 1
// otherwise; rank 0 prints one line per check.
//
// What must agree to 1e-5 relative: each step's loss, the first step's summed gradients, and,
// with Adam in its linear regime (eps 1e-2, so a step is about lr * g / eps), the weights and
// BatchNorm's running statistics after three steps. With Adam's usual eps (1e-8) a first step is
// lr * sign(g) for every weight: where a gradient is zero up to rounding (the biases a BatchNorm
// follows, whose gradient the normalisation removes, and others that cancel), the summation order
// picks the sign, so the weights differ by up to 2 lr there; that difference is printed, not
// checked. Every rank must hold the same weights bit for bit in both settings.
#include <mpi.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <span>
#include <string_view>
#include <vector>

#include "dvs/core/random.hpp"
#include "dvs/layers/dropout.hpp"
#include "dvs/mpi/mpi_reduction.hpp"
#include "dvs/net/trainer.hpp"
#include "net/tiny_models.hpp"

namespace {

/// A one-scale network with DropOut: its masks must follow each sample's place in the whole batch.
struct TinyDropOutNet
    : dvs::MultiScale<1, dvs::Sequential<dvs::Input<1, 8, 8, 8>, dvs::FC<24>, dvs::BatchNorm, dvs::ReLU, dvs::DropOut<0.5f>>,
                      dvs::SequentialNames> {
  static constexpr std::string_view model_type = "TinyDropOutNet";
  static constexpr std::array<double, 1> default_voxel_sizes{0.10};
};

constexpr dvs::index_t classes = 4;
constexpr dvs::index_t batch = 10;  // 5 + 5, 4 + 3 + 3, ...: uneven shares from 3 ranks on
constexpr int steps = 3;

/// Step s's whole batch: sparse occupancy grids (scale-major) and labels, one of them ignored.
template <class Net>
void make_batch(int s, std::vector<float>& grids, std::vector<std::int32_t>& labels) {
  constexpr dvs::index_t scales = Net::num_scales, sample = Net::sample_size;
  dvs::Rng rng(1000 + static_cast<std::uint64_t>(s));
  grids.assign(static_cast<std::size_t>(scales * batch * sample), 0.0f);
  for (float& v : grids) v = rng.bernoulli(0.08) ? 1.0f : 0.0f;
  labels.resize(static_cast<std::size_t>(batch));
  for (auto& l : labels) l = static_cast<std::int32_t>(rng.below(classes));
  labels[3] = dvs::ignore_label;
}

/// max |a - b| / max |b|.
double relative_difference(std::span<const float> a, std::span<const float> b) {
  double diff = 0.0, scale = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    diff = std::max(diff, std::abs(static_cast<double>(a[i]) - b[i]));
    scale = std::max(scale, std::abs(static_cast<double>(b[i])));
  }
  return scale > 0.0 ? diff / scale : diff;
}

struct Outcome {
  double weights = 0.0, state = 0.0, loss = 0.0, gradients = 0.0, moved = 0.0;
  int ranks_differing = 0;
  bool counts_agree = true;
};

/// Trains `steps` steps both ways; the differences are the maxima over the ranks.
template <class Arch>
Outcome train_both(const dvs::MpiReduction& mpi, const dvs::AdamConfig& adam) {
  using Net = dvs::Network<Arch>;
  constexpr dvs::index_t scales = Net::num_scales, sample = Net::sample_size;
  const int rank = mpi.rank(), ranks = mpi.workers();
  const dvs::index_t lo = batch * rank / ranks, hi = batch * (rank + 1) / ranks;
  Net alone(classes, 7), shared(classes, 7);
  const Net initial(classes, 7);
  shared.set_batch_reduction(&mpi);
  dvs::Trainer<Arch> reference(alone, adam), distributed(shared, adam);
  std::vector<float> grids, share;
  std::vector<std::int32_t> labels;
  Outcome out;
  for (int s = 0; s < steps; ++s) {
    make_batch<Net>(s, grids, labels);
    const float want = reference.train_step(grids, labels);
    share.clear();
    for (dvs::index_t k = 0; k < scales; ++k)
      share.insert(share.end(), grids.begin() + (k * batch + lo) * sample, grids.begin() + (k * batch + hi) * sample);
    const auto own = std::span<const std::int32_t>(labels).subspan(static_cast<std::size_t>(lo), static_cast<std::size_t>(hi - lo));
    const float got = distributed.train_step(share, own);
    out.loss = std::max(out.loss, std::abs(static_cast<double>(got) - want) / std::abs(static_cast<double>(want)));
    if (s == 0) out.gradients = relative_difference(shared.gradients(), alone.gradients());
    out.counts_agree = out.counts_agree && distributed.last_counted() == reference.last_counted() &&
                       distributed.last_correct() == reference.last_correct();
  }
  out.weights = relative_difference(shared.parameters(), alone.parameters());
  out.state = relative_difference(shared.state(), alone.state());
  out.moved = relative_difference(alone.parameters(), initial.parameters());
  double worst[5] = {out.weights, out.state, out.loss, out.gradients, out.counts_agree ? 0.0 : 1.0};
  MPI_Allreduce(MPI_IN_PLACE, worst, 5, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  out.weights = worst[0], out.state = worst[1], out.loss = worst[2], out.gradients = worst[3];
  out.counts_agree = worst[4] == 0.0;
  // Every rank must hold rank 0's weights, bit for bit.
  std::vector<float> first(shared.parameters().begin(), shared.parameters().end());
  MPI_Bcast(first.data(), static_cast<int>(first.size()), MPI_FLOAT, 0, MPI_COMM_WORLD);
  out.ranks_differing = std::memcmp(first.data(), shared.parameters().data(), first.size() * sizeof(float)) != 0 ? 1 : 0;
  MPI_Allreduce(MPI_IN_PLACE, &out.ranks_differing, 1, MPI_INT, MPI_SUM, MPI_COMM_WORLD);
  return out;
}

int run() {
  const dvs::MpiReduction mpi;
  const int rank = mpi.rank();
  bool ok = true;
  const auto check = [&](bool holds, const char* what, double value) {
    if (rank == 0) std::printf("%s %s: %.3g\n", holds ? "ok    " : "FAILED", what, value);
    ok = ok && holds;
  };
  if (rank == 0)
    std::printf("%d rank(s), batch %td in shares of %td..%td, %d steps of a two-scale network (%td parameters)\n",
                mpi.workers(), batch, batch / mpi.workers(), (batch + mpi.workers() - 1) / mpi.workers(), steps,
                dvs::Network<dvs::test::TinyMS2>(classes, 7).num_params());

  dvs::AdamConfig linear;
  linear.eps = 1e-2;
  const Outcome a = train_both<dvs::test::TinyMS2>(mpi, linear);
  if (rank == 0) std::printf("Adam, eps 1e-2 (linear regime):\n");
  check(a.loss <= 1e-5, "  losses against one process on the whole batch, max relative difference", a.loss);
  check(a.gradients <= 1e-5, "  first step's summed gradients, max relative difference", a.gradients);
  check(a.weights <= 1e-5, "  weights after the steps, max relative difference", a.weights);
  check(a.state <= 1e-5, "  BatchNorm running statistics, max relative difference", a.state);
  check(a.counts_agree, "  labelled and right samples per step equal (1: yes)", a.counts_agree ? 1.0 : 0.0);
  check(a.ranks_differing == 0, "  ranks whose weights differ from rank 0's in any bit", a.ranks_differing);
  check(a.moved > 1e-4, "  the steps moved the weights (relative change)", a.moved);

  const Outcome b = train_both<dvs::test::TinyMS2>(mpi, dvs::AdamConfig{});
  if (rank == 0) std::printf("Adam, eps 1e-8 (training's):\n");
  check(b.loss <= 1e-5, "  losses, max relative difference", b.loss);
  check(b.gradients <= 1e-5, "  first step's summed gradients, max relative difference", b.gradients);
  check(b.ranks_differing == 0, "  ranks whose weights differ from rank 0's in any bit", b.ranks_differing);
  if (rank == 0)
    std::printf("       weights after the steps, max relative difference (not checked, see the file comment): %.3g\n",
                b.weights);

  // DropOut (p = 0.5 after a BatchNorm): a rank that numbered its samples from 0 would drop
  // other units than one process does, and the weights would part at the first step.
  const Outcome d = train_both<TinyDropOutNet>(mpi, linear);
  if (rank == 0) std::printf("DropOut network, Adam eps 1e-2:\n");
  check(d.loss <= 1e-5, "  losses, max relative difference", d.loss);
  check(d.weights <= 1e-5, "  weights after the steps, max relative difference", d.weights);
  check(d.ranks_differing == 0, "  ranks whose weights differ from rank 0's in any bit", d.ranks_differing);
  check(d.moved > 1e-4, "  the steps moved the weights (relative change)", d.moved);
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int code = 1;
  try {
    code = run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "test_mpi_training: %s\n", e.what());
  }
  MPI_Finalize();
  return code;
}

// Whole networks, batch 16 and 64: evaluation forward (`*_infer`) and a training step
// (`*_train`: forward, cross-entropy, backward, Adam), in samples per second, on grids voxelized
// from the synthetic street (the `occupancy` counter says how full they are).
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include "dvs/net/models.hpp"
#include "dvs/net/trainer.hpp"
#include "machine_context.hpp"
#include "net_grids.hpp"

namespace {

// Activation memory of the batch as the pass measured plans it (exact: evaluation's own plan for
// the fused passes), the compact outputs training keeps beside it, and the process's peak resident set so far (run one benchmark alone, e.g.
// --benchmark_filter=MS3_train/64, for its own peak).
template <class Arch>
void memory_counters(benchmark::State& state, const dvs::Network<Arch>& net, dvs::index_t batch, dvs::Mode mode) {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  state.counters["arena_MB"] = static_cast<double>(net.arena_bytes(batch, mode)) / 1e6;
  state.counters["compact_MB"] = static_cast<double>(net.compact_bytes()) / 1e6;  // beside the arena
  state.counters["peak_rss_MB"] = static_cast<double>(usage.ru_maxrss) * 1024.0 / 1e6;  // ru_maxrss is in KiB
}

template <class Arch>
std::vector<float> voxel_sizes() {
  if constexpr (Arch::num_scales == 3)
    return {0.05f, 0.10f, 0.15f};
  else
    return {0.10f};
}

template <class Arch, bool Sparse = true, bool Fuse = true, bool Winograd = true>
void infer(benchmark::State& state) {
  const dvs::index_t batch = state.range(0);
  const auto input = dvs::bench::street_grids(voxel_sizes<Arch>(), batch);
  dvs::Network<Arch> net(9, 1);  // 9 classes, as Paris-Lille-3D
  net.set_sparse(Sparse);
  net.set_fuse(Fuse);
  net.set_winograd(Winograd);
  net.forward(input.grids.data(), batch, dvs::Mode::eval);  // first touch of the arena is not the kernels' cost
  for (auto _ : state) benchmark::DoNotOptimize(net.forward(input.grids.data(), batch, dvs::Mode::eval));
  state.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(batch), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["occupancy"] = input.occupancy;
  memory_counters<Arch>(state, net, batch, dvs::Mode::eval);
}

template <class Arch, bool Sparse = true, bool Winograd = true, bool Recompute = true>
void train(benchmark::State& state) {
  const dvs::index_t batch = state.range(0);
  const auto input = dvs::bench::street_grids(voxel_sizes<Arch>(), batch);
  std::vector<std::int32_t> labels(static_cast<std::size_t>(batch));
  for (dvs::index_t n = 0; n < batch; ++n) labels[static_cast<std::size_t>(n)] = static_cast<std::int32_t>(n % 9);
  dvs::Network<Arch> net(9, 1);
  net.set_sparse(Sparse);
  net.set_winograd(Winograd);
  net.set_recompute(Recompute);
  dvs::Trainer<Arch> trainer(net);
  trainer.train_step(input.grids.data(), labels.data(), batch);
  for (auto _ : state) benchmark::DoNotOptimize(trainer.train_step(input.grids.data(), labels.data(), batch));
  state.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(batch), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["occupancy"] = input.occupancy;
  memory_counters<Arch>(state, net, batch, dvs::Mode::train);
}

void MS1_infer(benchmark::State& s) { infer<dvs::MS1_DVS>(s); }
void MS1_train(benchmark::State& s) { train<dvs::MS1_DVS>(s); }
void MS3_infer(benchmark::State& s) { infer<dvs::MS3_DVS>(s); }
void MS3_train(benchmark::State& s) { train<dvs::MS3_DVS>(s); }
// The same without activity masks: every layer computed densely (the sparse path's baseline).
void MS1_infer_dense(benchmark::State& s) { infer<dvs::MS1_DVS, false>(s); }
void MS1_train_dense(benchmark::State& s) { train<dvs::MS1_DVS, false>(s); }
void MS3_infer_dense(benchmark::State& s) { infer<dvs::MS3_DVS, false>(s); }
void MS3_train_dense(benchmark::State& s) { train<dvs::MS3_DVS, false>(s); }
// Evaluation layer by layer (Run::fuse off): the baseline of the Conv -> BatchNorm -> PReLU fusion.
void MS1_infer_unfused(benchmark::State& s) { infer<dvs::MS1_DVS, true, false>(s); }
void MS3_infer_unfused(benchmark::State& s) { infer<dvs::MS3_DVS, true, false>(s); }

// Every layer's output kept for the backward pass (Network::set_recompute(false)): the baseline
// of recomputing the per-voxel outputs.
void MS1_train_kept(benchmark::State& s) { train<dvs::MS1_DVS, true, true, false>(s); }
void MS3_train_kept(benchmark::State& s) { train<dvs::MS3_DVS, true, true, false>(s); }

// The direct convolution kernels only (Run::winograd off): the Winograd path's baseline.
void MS1_infer_direct(benchmark::State& s) { infer<dvs::MS1_DVS, true, true, false>(s); }
void MS1_train_direct(benchmark::State& s) { train<dvs::MS1_DVS, true, false>(s); }
void MS3_infer_direct(benchmark::State& s) { infer<dvs::MS3_DVS, true, true, false>(s); }
void MS3_train_direct(benchmark::State& s) { train<dvs::MS3_DVS, true, false>(s); }

}  // namespace

BENCHMARK(MS1_infer)->Arg(16)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS1_train)->Arg(16)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS3_infer)->Arg(16)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS3_train)->Arg(16)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS1_train_kept)->Arg(16)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS3_train_kept)->Arg(16)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS1_infer_direct)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS1_train_direct)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS3_infer_direct)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS3_train_direct)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS1_infer_dense)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS1_train_dense)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS3_infer_dense)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS3_train_dense)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS1_infer_unfused)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(MS3_infer_unfused)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
DVS_BENCHMARK_MAIN();

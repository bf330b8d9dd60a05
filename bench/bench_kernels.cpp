// Convolution kernels alone, on the paper's layer shapes (batch 16): GFLOP/s of the reference
// loops and of the fast kernels, and the fraction of this machine's measured FMA peak.
#include <benchmark/benchmark.h>

#include <chrono>
#include <thread>
#include <vector>

#include <xsimd/xsimd.hpp>

#include "dvs/core/random.hpp"
#include "dvs/kernels/conv3d.hpp"
#include "dvs/kernels/winograd.hpp"
#include "machine_context.hpp"

namespace {

using V = xsimd::batch<float, dvs::kernels::simd_arch>;

// Peak: independent FMA chains in registers on every pool thread at once.
double fma_peak_gflops() {
  static const double peak = [] {
    constexpr long iterations = 20000000;
    const auto chain = [] {
      V a[12];
      const V x(1.0000001f), y(0.9999999f);
      for (int i = 0; i < 12; ++i) a[i] = V(static_cast<float>(i));
      for (long it = 0; it < iterations; ++it)
        for (auto& v : a) v = xsimd::fma(v, x, y);
      V s = a[0];
      for (int i = 1; i < 12; ++i) s += a[i];
      benchmark::DoNotOptimize(s);
    };
    const int threads = dvs::ThreadPool::global().size();
    const auto start = std::chrono::steady_clock::now();
    std::vector<std::thread> workers;
    for (int t = 0; t < threads; ++t) workers.emplace_back(chain);
    for (auto& w : workers) w.join();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return threads * iterations * 12.0 * V::size * 2.0 / seconds / 1e9;
  }();
  return peak;
}

struct Layer {
  dvs::kernels::ConvGeometry g;
  std::vector<float> x, w, b, y, dy, dx, dw, db;
  double flops = 0;  // per batch, one direction
  Layer(dvs::index_t in_c, dvs::index_t out_c, dvs::index_t side, dvs::index_t batch, double zeros)
      : g{in_c, out_c, side, side, side, side - 2, side - 2, side - 2, 3, 1, 0} {
    dvs::Rng rng(1);
    const auto fill = [&](std::vector<float>& v, dvs::index_t n, double zero_fraction) {
      v.resize(static_cast<std::size_t>(n));
      for (auto& e : v) e = rng.bernoulli(zero_fraction) ? 0.0f : static_cast<float>(rng.normal());
    };
    fill(x, batch * g.in_size(), zeros);
    fill(w, 27 * in_c * out_c, 0);
    fill(b, out_c, 0);
    fill(dy, batch * g.out_size(), 0);
    y.resize(dy.size());
    dx.resize(x.size());
    dw.resize(w.size());
    db.resize(b.size());
    flops = 2.0 * 27 * in_c * out_c * g.out_d * g.out_h * g.out_w * batch;
  }
};

// GFLOP/s: the direct convolution's multiply-adds per second (dense-equivalent); executed: the
// multiply-adds the kernel really performs (Winograd: 64 per 2x2x2 tile and channel pair instead
// of 216; its transforms are additions and not counted).
void report(benchmark::State& state, double flops, double executed_fraction = 1.0) {
  state.counters["GFLOP/s"] = benchmark::Counter(flops / 1e9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["executed_GFLOP/s"] =
      benchmark::Counter(flops * executed_fraction / 1e9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["peak_GFLOP/s"] = fma_peak_gflops();
}

template <dvs::index_t In, dvs::index_t Out, dvs::index_t Side, int Direction, bool Reference>
void conv(benchmark::State& state) {
  Layer l(In, Out, Side, 16, In == 1 ? 0.975 : 0.0);
  for (auto _ : state) {
    if constexpr (Direction == 0) {
      if constexpr (Reference) dvs::kernels::conv3d_forward_ref(l.g, l.x.data(), l.w.data(), l.b.data(), l.y.data(), 16);
      else dvs::kernels::conv3d_forward<Out>(l.g, l.x.data(), l.w.data(), l.b.data(), l.y.data(), 16);
    } else if constexpr (Direction == 3) {
      dvs::kernels::winograd::forward<In, Out>(l.g, l.x.data(), l.w.data(), l.b.data(), l.y.data(), 16);
    } else if constexpr (Direction == 4) {
      dvs::kernels::winograd::backward_data<In, Out>(l.g, l.dy.data(), l.w.data(), l.dx.data(), 16);
    } else if constexpr (Direction == 5) {
      dvs::kernels::winograd::backward_weights<In, Out>(l.g, l.x.data(), l.dy.data(), l.dw.data(), l.db.data(), 16);
    } else if constexpr (Direction == 1) {
      if constexpr (Reference) dvs::kernels::conv3d_backward_data_ref(l.g, l.dy.data(), l.w.data(), l.dx.data(), 16);
      else dvs::kernels::conv3d_backward_data<In, Out>(l.g, l.dy.data(), l.w.data(), l.dx.data(), 16);
    } else {
      if constexpr (Reference)
        dvs::kernels::conv3d_backward_weights_ref(l.g, l.x.data(), l.dy.data(), l.dw.data(), l.db.data(), 16);
      else
        dvs::kernels::conv3d_backward_weights<In, Out>(l.g, l.x.data(), l.dy.data(), l.dw.data(), l.db.data(), 16);
    }
    benchmark::ClobberMemory();
  }
  report(state, l.flops, Direction >= 3 ? 64.0 / 216.0 : 1.0);
}

}  // namespace

// conv1 (binary input, 2.5 % occupied), conv2 (72 % of the network's work), conv3, conv4.
BENCHMARK(conv<1, 32, 32, 0, false>)->Name("conv1_forward")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<32, 32, 30, 0, false>)->Name("conv2_forward")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<32, 32, 30, 0, true>)->Name("conv2_forward_ref")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(conv<32, 64, 14, 0, false>)->Name("conv3_forward")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<64, 64, 12, 0, false>)->Name("conv4_forward")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<32, 32, 30, 1, false>)->Name("conv2_backward_data")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<32, 32, 30, 2, false>)->Name("conv2_backward_weights")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<1, 32, 32, 2, false>)->Name("conv1_backward_weights")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<64, 64, 12, 1, false>)->Name("conv4_backward_data")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<64, 64, 12, 2, false>)->Name("conv4_backward_weights")->Unit(benchmark::kMillisecond)->UseRealTime();
// Winograd F(2x2x2, 3x3x3) on the same shapes (GFLOP/s counts the direct multiply-adds, so it
// reads as the dense-equivalent rate; kernel transforms included).
BENCHMARK(conv<32, 32, 30, 3, false>)->Name("conv2_forward_winograd")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<32, 64, 14, 3, false>)->Name("conv3_forward_winograd")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<64, 64, 12, 3, false>)->Name("conv4_forward_winograd")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<32, 32, 30, 4, false>)->Name("conv2_backward_data_winograd")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<64, 64, 12, 4, false>)->Name("conv4_backward_data_winograd")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<32, 32, 30, 5, false>)->Name("conv2_backward_weights_winograd")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(conv<64, 64, 12, 5, false>)->Name("conv4_backward_weights_winograd")->Unit(benchmark::kMillisecond)->UseRealTime();
DVS_BENCHMARK_MAIN();

// Synthetic street: scene layout, and scanning throughput (points/s) for the default street on
// 1 and 2 threads.
#include <benchmark/benchmark.h>

#include "dvs/synth/synthesize_street.hpp"

namespace {

void BM_build_street_scene(benchmark::State& state) {
  const dvs::StreetConfig config;
  for (auto _ : state) benchmark::DoNotOptimize(dvs::build_street_scene(config));
}
BENCHMARK(BM_build_street_scene)->Unit(benchmark::kMillisecond);

void BM_scan_default_street(benchmark::State& state) {
  dvs::StreetConfig config;
  config.threads = static_cast<int>(state.range(0));
  const auto scene = dvs::build_street_scene(config);
  const dvs::MlsScanner scanner(config.scanner);
  const double rays = static_cast<double>(scanner.rays_per_line() * scanner.line_count(scene));
  double points = 0;
  for (auto _ : state) {
    const auto cloud = scanner.scan(scene, config.seed, config.threads);
    points += static_cast<double>(cloud.size());
  }
  state.counters["points/s"] = benchmark::Counter(points, benchmark::Counter::kIsRate);
  state.counters["rays/s"] = benchmark::Counter(rays * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["points"] = points / static_cast<double>(state.iterations());
}
BENCHMARK(BM_scan_default_street)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_synthesize_small_street(benchmark::State& state) {
  auto config = dvs::StreetConfig::small();
  config.threads = 1;
  double points = 0;
  for (auto _ : state) points += static_cast<double>(dvs::synthesize_street(config).size());
  state.counters["points/s"] = benchmark::Counter(points, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_synthesize_small_street)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

#pragma once
// The machine and instruction set a benchmark ran on, printed in its header (and in
// --benchmark_format=json's "context"): figures from an AVX2-only and an AVX-512 machine are not
// comparable, so every run says which it was.
#include <benchmark/benchmark.h>

#include <fstream>
#include <string>
#include <thread>

#include "dvs/core/thread_pool.hpp"
#include "dvs/kernels/simd_arch.hpp"

namespace dvs::bench {

/// The first "model name" line of /proc/cpuinfo; "unknown" where there is none.
inline std::string cpu_model_name() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) != 0) continue;
    const auto colon = line.find(':');
    if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
  }
  return "unknown";
}

inline void add_machine_context() {
  using arch = dvs::kernels::simd_arch;
  benchmark::AddCustomContext("dvs_simd_arch", std::string(arch::name()) + " (" +
                                                   std::to_string(xsimd::batch<float, arch>::size) +
                                                   " floats per vector)");
  benchmark::AddCustomContext("dvs_cpu_model", cpu_model_name());
  benchmark::AddCustomContext("dvs_threads", std::to_string(dvs::ThreadPool::global().size()));
}

}  // namespace dvs::bench

/// BENCHMARK_MAIN with the machine context added first.
#define DVS_BENCHMARK_MAIN()                                                \
  int main(int argc, char** argv) {                                         \
    dvs::bench::add_machine_context();                                      \
    benchmark::Initialize(&argc, argv);                                     \
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;      \
    benchmark::RunSpecifiedBenchmarks();                                    \
    benchmark::Shutdown();                                                  \
    return 0;                                                               \
  }                                                                         \
  static_assert(true, "")

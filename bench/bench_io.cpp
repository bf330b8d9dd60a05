// Read and write speed of the point-file formats on one synthetic cloud (10 million points by
// default; DVS_BENCH_IO_POINTS overrides). The cloud is UTM-sized (x about 512 km, y about
// 5400 km) on a millimetre grid, with an intensity attribute and a label: binary PLY stores the
// coordinates as double (they do not survive float), LAS at scale 0.001. Files go to $TMPDIR
// (default /tmp); reads come from the page cache, so they measure decoding, not the disk.
// Bytes/s is the file size over the time of one read or write.
// Run: dvs_bench_io --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "dvs/core/random.hpp"
#include "dvs/io/csv.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/ply.hpp"

namespace {

const dvs::PointCloud& cloud() {
  static const dvs::PointCloud c = [] {
    const char* env = std::getenv("DVS_BENCH_IO_POINTS");
    const std::size_t n = env != nullptr ? std::strtoull(env, nullptr, 10) : 10'000'000;
    dvs::Rng rng(42);
    dvs::PointCloud p;
    p.reserve(static_cast<dvs::index_t>(n));
    std::vector<float> intensity(n);
    p.labels.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      p.push_back(512000.0 + static_cast<double>(rng.below(1'000'000)) * 0.001,
                  5400000.0 + static_cast<double>(rng.below(1'000'000)) * 0.001,
                  200.0 + static_cast<double>(rng.below(50'000)) * 0.001);
      intensity[i] = static_cast<float>(rng.below(4096));
      p.labels[i] = static_cast<std::int32_t>(rng.below(10));
    }
    p.attributes.push_back({"intensity", std::move(intensity)});
    return p;
  }();
  return c;
}

std::string scratch(const char* name) {
  const char* base = std::getenv("TMPDIR");
  return std::string(base != nullptr && *base != '\0' ? base : "/tmp") + "/dvs_bench_io_" + std::to_string(::getpid()) + name;
}

std::int64_t file_size(const std::string& path) { return static_cast<std::int64_t>(dvs::MappedFile(path).size()); }

template <class Write>
void run_write(benchmark::State& state, const char* name, Write write) {
  const std::string path = scratch(name);
  const auto& c = cloud();
  for (auto _ : state) write(path, c);
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * file_size(path));
  state.counters["points"] = static_cast<double>(c.size());
  std::remove(path.c_str());
}

template <class Write, class Read>
void run_read(benchmark::State& state, const char* name, Write write, Read read) {
  const std::string path = scratch(name);
  write(path, cloud());
  for (auto _ : state) {
    auto back = read(path);
    benchmark::DoNotOptimize(back.x.data());
    if (back.size() != cloud().size()) state.SkipWithError("read back a different point count");
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * file_size(path));
  std::remove(path.c_str());
}

void write_ply_binary(const std::string& p, const dvs::PointCloud& c) { dvs::write_ply(p, c); }
void write_ply_ascii(const std::string& p, const dvs::PointCloud& c) {
  dvs::PlyWriteOptions o;
  o.encoding = dvs::PlyEncoding::ascii;
  dvs::write_ply(p, c, o);
}
void write_las(const std::string& p, const dvs::PointCloud& c) { dvs::write_las(p, c); }
void write_csv(const std::string& p, const dvs::PointCloud& c) { dvs::write_csv(p, c); }
dvs::PointCloud read_ply(const std::string& p) { return dvs::read_ply(p); }
dvs::PointCloud read_las(const std::string& p) { return dvs::read_las(p); }
dvs::PointCloud read_csv(const std::string& p) { return dvs::read_csv(p); }

void BM_write_ply_binary(benchmark::State& s) { run_write(s, ".ply", write_ply_binary); }
void BM_read_ply_binary(benchmark::State& s) { run_read(s, ".ply", write_ply_binary, read_ply); }
void BM_write_las(benchmark::State& s) { run_write(s, ".las", write_las); }
void BM_read_las(benchmark::State& s) { run_read(s, ".las", write_las, read_las); }
void BM_write_ply_ascii(benchmark::State& s) { run_write(s, "_ascii.ply", write_ply_ascii); }
void BM_read_ply_ascii(benchmark::State& s) { run_read(s, "_ascii.ply", write_ply_ascii, read_ply); }
void BM_write_csv(benchmark::State& s) { run_write(s, ".csv", write_csv); }
void BM_read_csv(benchmark::State& s) { run_read(s, ".csv", write_csv, read_csv); }

}  // namespace

// One operation per repetition: each moves hundreds of megabytes.
BENCHMARK(BM_write_ply_binary)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_read_ply_binary)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_write_las)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_read_las)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_write_ply_ascii)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_read_ply_ascii)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_write_csv)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_read_csv)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

BENCHMARK_MAIN();

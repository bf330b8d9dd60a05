// Data pipeline benchmarks. With DVS_DATA_DIR set they run on the ten Oakland 3-D part2 segments
// (999,998 points; the 2 cm subsample of them for queries and voxelization); otherwise on a
// synthetic street of planes (ground, two facades) with scattered clutter.
// Run with --benchmark_repetitions=5 --benchmark_report_aggregates_only=true for medians.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <memory>

#include "data/helpers.hpp"
#include "dvs/data/class_balanced_sampler.hpp"
#include "dvs/data/class_map.hpp"
#include "dvs/data/label_transfer.hpp"
#include "dvs/data/spatial_index.hpp"
#include "dvs/data/subsample.hpp"
#include "dvs/data/voxelizer.hpp"

namespace {

dvs::PointCloud synthetic_street(dvs::index_t n) {
  dvs::Rng rng(1);
  dvs::PointCloud cloud;
  for (dvs::index_t i = 0; i < n; ++i) {
    const double u = rng.uniform(0.0, 60.0), v = rng.uniform(0.0, 12.0);
    switch (rng.below(4)) {
      case 0:
      case 1: cloud.push_back(u, v + 4.0, rng.normal(0.0, 0.01)); cloud.labels.push_back(1); break;  // ground
      case 2: cloud.push_back(u, rng.below(2) != 0 ? 4.0 : 20.0, v); cloud.labels.push_back(2); break;  // facades
      default: cloud.push_back(u, rng.uniform(4.0, 20.0), rng.uniform(0.0, 3.0)); cloud.labels.push_back(9); break;
    }
  }
  cloud.choose_offset();
  return cloud;
}

struct Data {
  std::string source;
  dvs::PointCloud full;
  dvs::Subsample sub;
  dvs::PointCloud cloud;  // the 2 cm subsample
  std::vector<float> xyz;
  std::unique_ptr<dvs::SpatialIndex> index;
  std::vector<std::int32_t> classes;  // of the subsample
  dvs::index_t num_classes = 0;
  std::vector<dvs::index_t> centres;  // class-balanced training centres
};

const Data& data() {
  static const Data d = [] {
    Data d;
    const char* env = std::getenv("DVS_DATA_DIR");
    const std::string dir = env != nullptr ? env : "";
    if (!dir.empty()) {
      d.source = "oakland3d part2 (10 segments)";
      for (const char* seg : {"ac", "ad", "ae", "ag", "ah", "ai", "aj", "ak", "al", "ao"}) {
        const auto part = dvs_test::read_oakland_ascii(dvs_test::oakland_file(seg));
        for (dvs::index_t i = 0; i < part.size(); ++i) {
          const auto k = static_cast<std::size_t>(i);
          d.full.push_back(part.x[k], part.y[k], part.z[k]);
          d.full.labels.push_back(part.labels[k]);
        }
      }
      d.full.choose_offset();
    } else {
      d.source = "synthetic street (DVS_DATA_DIR unset)";
      d.full = synthetic_street(1000000);
    }
    const auto map = dir.empty() ? dvs::ClassMap::builtin("synthetic_street") : dvs::ClassMap::builtin("oakland3d-5");
    d.sub = dvs::subsample(d.full, 0.02);
    d.cloud = dvs::select_points(d.full, d.sub.kept);
    d.xyz = d.cloud.local_positions();
    d.index = std::make_unique<dvs::SpatialIndex>(d.xyz, 0.4f);
    d.classes = map.apply(d.cloud.labels);
    d.num_classes = map.num_classes();
    const dvs::ClassBalancedSampler sampler(d.classes, map.num_classes(), 200, 3);
    d.centres = sampler.epoch(0);
    std::fprintf(stderr, "data: %s, %td points, %td after the 2 cm subsample, %zu centres\n", d.source.c_str(),
                 d.full.size(), d.cloud.size(), d.centres.size());
    return d;
  }();
  return d;
}

void BM_Subsample(benchmark::State& state) {
  const auto& d = data();
  const double s = static_cast<double>(state.range(0)) / 100.0;
  dvs::index_t kept = 0;
  for (auto _ : state) {
    auto r = dvs::subsample(d.full, s);
    kept = r.size();
    benchmark::DoNotOptimize(r.kept.data());
  }
  state.SetItemsProcessed(state.iterations() * d.full.size());
  state.counters["kept"] = static_cast<double>(kept);
}
BENCHMARK(BM_Subsample)->Arg(2)->Arg(10)->Unit(benchmark::kMillisecond);

void BM_IndexBuild(benchmark::State& state) {
  const auto& d = data();
  for (auto _ : state) {
    dvs::SpatialIndex index(d.xyz, static_cast<float>(state.range(0)) / 100.0f);
    benchmark::DoNotOptimize(&index);
  }
  state.SetItemsProcessed(state.iterations() * d.cloud.size());
}
BENCHMARK(BM_IndexBuild)->Arg(40)->Unit(benchmark::kMillisecond);

// Cube queries of half-size 0.8 m around training centres, grid cell size range(0) cm.
void BM_CubeQueryGrid(benchmark::State& state) {
  const auto& d = data();
  const dvs::SpatialIndex index(d.xyz, static_cast<float>(state.range(0)) / 100.0f);
  std::vector<dvs::index_t> out;
  std::size_t q = 0, found = 0;
  for (auto _ : state) {
    index.cube(index.point(d.centres[q++ % d.centres.size()]), 0.8f, out);
    found += out.size();
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["points_per_query"] = static_cast<double>(found) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_CubeQueryGrid)->Arg(20)->Arg(40)->Arg(80)->Arg(160);

struct Adaptor {
  const std::vector<float>* xyz;
  std::size_t kdtree_get_point_count() const { return xyz->size() / 3; }
  float kdtree_get_pt(std::size_t i, std::size_t a) const { return (*xyz)[3 * i + a]; }
  template <class B>
  bool kdtree_get_bbox(B&) const { return false; }
};

// The same cubes through nanoflann: a ball of radius h*sqrt(3), then the cube test.
void BM_CubeQueryKdTree(benchmark::State& state) {
  const auto& d = data();
  const Adaptor adaptor{&d.xyz};
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3, std::uint32_t>;
  const Tree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  const float h = 0.8f;
  std::vector<std::pair<std::uint32_t, float>> ball;
  std::vector<dvs::index_t> out;
  std::size_t q = 0, found = 0;
  nanoflann::SearchParams params;
  params.sorted = false;
  for (auto _ : state) {
    const auto c = d.index->point(d.centres[q++ % d.centres.size()]);
    ball.clear();
    tree.radiusSearch(c.data(), 3.0f * h * h, ball, params);
    out.clear();
    for (const auto& [i, d2] : ball) {
      const float* p = &d.xyz[3 * i];
      if (std::abs(p[0] - c[0]) <= h && std::abs(p[1] - c[1]) <= h && std::abs(p[2] - c[2]) <= h) out.push_back(i);
    }
    found += out.size();
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["points_per_query"] = static_cast<double>(found) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_CubeQueryKdTree);

void BM_Knn(benchmark::State& state) {
  const auto& d = data();
  d.index->prepare_knn();
  const auto k = static_cast<dvs::index_t>(state.range(0));
  std::vector<dvs::index_t> idx;
  std::vector<float> d2;
  std::size_t q = 0;
  for (auto _ : state) {
    const auto c = d.index->point(d.centres[q++ % d.centres.size()]);
    d.index->knn({c[0] + 0.013f, c[1] - 0.007f, c[2] + 0.005f}, k, idx, d2);
    benchmark::DoNotOptimize(idx.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Knn)->Arg(1)->Arg(16);

// MS3 (5, 10, 15 cm, 32^3) for batches of 32 centres; args: threads, augmentation on/off.
void BM_VoxelizeMS3(benchmark::State& state) {
  const auto& d = data();
  dvs::VoxelizerConfig config;
  config.threads = static_cast<int>(state.range(0));
  config.augment = state.range(1) != 0;
  const dvs::Voxelizer vox(*d.index, config);
  const dvs::index_t batch = 32;
  std::vector<float> out(static_cast<std::size_t>(vox.output_size(batch)));
  std::size_t first = 0;
  double ones = 0.0, voxels = 0.0;
  for (auto _ : state) {
    std::vector<dvs::index_t> centres(static_cast<std::size_t>(batch));
    for (auto& c : centres) c = d.centres[first++ % d.centres.size()];
    vox.voxelize(std::span<const dvs::index_t>(centres), out, first);
    state.PauseTiming();
    for (const float v : out) ones += v;
    voxels += static_cast<double>(out.size());
    state.ResumeTiming();
  }
  state.SetItemsProcessed(state.iterations() * batch * vox.num_scales());  // grids
  state.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(state.iterations() * batch), benchmark::Counter::kIsRate);
  state.counters["occupancy_pct"] = 100.0 * ones / voxels;
}
BENCHMARK(BM_VoxelizeMS3)->Args({1, 0})->Args({2, 0})->Args({1, 1})->Args({2, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_TransferFromSubsample(benchmark::State& state) {
  const auto& d = data();
  std::vector<std::int32_t> predicted(d.sub.kept.size());
  for (std::size_t j = 0; j < predicted.size(); ++j) predicted[j] = static_cast<std::int32_t>(j % 5);
  for (auto _ : state) {
    auto labels = dvs::transfer_labels(d.sub, predicted);
    benchmark::DoNotOptimize(labels.data());
  }
  state.SetItemsProcessed(state.iterations() * d.full.size());
}
BENCHMARK(BM_TransferFromSubsample)->Unit(benchmark::kMillisecond);

void BM_TransferProbabilitiesFromSubsample(benchmark::State& state) {
  const auto& d = data();
  std::vector<float> probs(d.sub.kept.size() * 5, 0.2f);
  for (auto _ : state) {
    auto p = dvs::transfer_probabilities(d.sub, probs, 5);
    benchmark::DoNotOptimize(p.data());
  }
  state.SetItemsProcessed(state.iterations() * d.full.size());
}
BENCHMARK(BM_TransferProbabilitiesFromSubsample)->Unit(benchmark::kMillisecond);

// The general path: nearest classified point by k-d tree (the 10 cm subsample onto all points).
void BM_TransferNearest(benchmark::State& state) {
  const auto& d = data();
  const auto coarse = dvs::subsample_cloud(d.full, 0.10);
  const dvs::SpatialIndex source(coarse.local_positions());
  source.prepare_knn();
  std::vector<std::int32_t> predicted(static_cast<std::size_t>(coarse.size()), 1);
  std::vector<float> target = d.full.local_positions();
  for (auto _ : state) {
    auto labels = dvs::transfer_labels(source, predicted, target);
    benchmark::DoNotOptimize(labels.data());
  }
  state.SetItemsProcessed(state.iterations() * d.full.size());
}
BENCHMARK(BM_TransferNearest)->Unit(benchmark::kMillisecond);

void BM_SamplerEpoch(benchmark::State& state) {
  const auto& d = data();
  const dvs::ClassBalancedSampler sampler(d.classes, d.num_classes, 1000, 1);
  std::uint64_t e = 0;
  for (auto _ : state) {
    auto epoch = sampler.epoch(e++);
    benchmark::DoNotOptimize(epoch.data());
  }
  state.SetItemsProcessed(state.iterations() * sampler.epoch_size());
}
BENCHMARK(BM_SamplerEpoch)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

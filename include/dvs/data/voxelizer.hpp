#pragma once
/// \file
/// Voxelizer: the network's input, K binary occupancy grids of n^3 voxels per centre.
///
/// Convention (DESIGN.md): for centre c and voxel size d, point p falls in voxel
/// floor((p - c) / d) + n/2 on each axis (float arithmetic); points outside [0, n) are dropped;
/// a voxel holds 1 when any point falls in it.
///
/// Output layout, scale-major: float32 [K][B][x][y][z], i.e. the n^3 block of scale k and sample b
/// starts at (k*B + b)*n^3 and voxel (ix, iy, iz) sits at (ix*n + iy)*n + iz within it.
/// occupied() gives the same grids as sorted lists of occupied voxel indices (for sparse kernels).
///
/// Each sample gathers the points of the cube of half-size n/2 * max(d) around its centre through
/// the SpatialIndex. With augmentation on, the gathered cube is widened (sqrt 2 for the rotation,
/// 1/scale_min for the scale) so the grid's corners still see real points after the transform;
/// the sample's Rng is Rng(seed).split(first_sample + b), so the output does not depend on the
/// thread count. With AugmentConfig::mix_probability, a drawn share of the samples also gets
/// another point's surroundings (mix_in). Cost per sample ~ the gathered points times K.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <exception>
#include <mutex>
#include <numbers>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/core/random.hpp"
#include "dvs/core/thread_pool.hpp"
#include "dvs/data/augment.hpp"
#include "dvs/data/spatial_index.hpp"

namespace dvs {

/// Settings of a Voxelizer; the defaults are MS3 (5, 10, 15 cm) on 32^3 grids, no augmentation.
struct VoxelizerConfig {
  std::vector<float> voxel_sizes{0.05f, 0.10f, 0.15f};  ///< d_k in metres, one grid per entry
  index_t grid = 32;                                    ///< n, even
  bool augment = false;                                 ///< apply `augmentation` per sample (training)
  AugmentConfig augmentation{};
  std::uint64_t seed = 0;
  int threads = 0;  ///< worker threads; 0: DVS_THREADS when set, else every hardware thread
};

/// Voxel coordinate of one relative coordinate r along one axis, or -1 when outside [0, n).
inline int voxel_coordinate(float r, float d, index_t n) {
  const float v = std::floor(r / d) + static_cast<float>(n / 2);
  return (v >= 0.0f && v < static_cast<float>(n)) ? static_cast<int>(v) : -1;
}

class Voxelizer {
 public:
  /// The index must outlive the Voxelizer. Throws dvs::error for an odd or non-positive grid,
  /// no voxel size, or a non-positive one.
  Voxelizer(const SpatialIndex& index, VoxelizerConfig config) : index_(&index), config_(std::move(config)) {
    if (config_.grid <= 0 || config_.grid % 2 != 0 || config_.grid > 1024)
      fail("Voxelizer", "grid must be even and in 2..1024, got " + std::to_string(config_.grid));
    if (config_.voxel_sizes.empty()) fail("Voxelizer", "needs at least one voxel size");
    for (const float d : config_.voxel_sizes)
      if (!(d > 0.0f) || !std::isfinite(d)) fail("Voxelizer", "voxel sizes must be positive, got " + std::to_string(d));
    if (config_.augment) config_.augmentation.check();
    const float d_max = *std::max_element(config_.voxel_sizes.begin(), config_.voxel_sizes.end());
    half_size_ = static_cast<float>(config_.grid / 2) * d_max;
    double widen = 1.0;
    if (config_.augment && config_.augmentation.rotate) widen *= std::numbers::sqrt2;
    if (config_.augment && config_.augmentation.scale) widen /= config_.augmentation.scale_min;
    // The relative 1e-5 keeps points whose voxel index rounds into the grid inside the gathered cube.
    gather_half_size_ = static_cast<float>(static_cast<double>(half_size_) * widen * (1.0 + 1e-5));
  }

  index_t num_scales() const { return static_cast<index_t>(config_.voxel_sizes.size()); }
  index_t grid() const { return config_.grid; }
  /// n^3, the floats of one grid.
  index_t grid_voxels() const { return config_.grid * config_.grid * config_.grid; }
  /// Half-size of the largest grid, n/2 * max(d).
  float half_size() const { return half_size_; }
  /// Half-size of the cube gathered per sample (larger than half_size() when augmenting).
  float gather_half_size() const { return gather_half_size_; }
  const VoxelizerConfig& config() const { return config_; }
  /// Floats voxelize() writes for B centres: K * B * n^3.
  index_t output_size(index_t batch) const { return num_scales() * batch * grid_voxels(); }

  /// Writes the K grids of every centre (local coordinates) into `out` (output_size(B) floats,
  /// scale-major). `first_sample` numbers the first centre for the per-sample random streams.
  void voxelize(std::span<const std::array<float, 3>> centres, std::span<float> out,
                std::uint64_t first_sample = 0) const {
    const auto batch = static_cast<index_t>(centres.size());
    if (static_cast<index_t>(out.size()) != output_size(batch))
      fail("Voxelizer::voxelize", "output holds " + std::to_string(out.size()) + " floats, " +
                                      std::to_string(output_size(batch)) + " needed for " + std::to_string(batch) +
                                      " centres");
    const index_t n3 = grid_voxels();
    run(batch, [&](index_t b, std::vector<float>& rel) {
      gather(centres[static_cast<std::size_t>(b)], first_sample + static_cast<std::uint64_t>(b), rel);
      for (index_t k = 0; k < num_scales(); ++k) {
        float* grid = out.data() + (k * batch + b) * n3;
        std::fill(grid, grid + n3, 0.0f);
        for_each_voxel(rel, k, [&](index_t v) { grid[v] = 1.0f; });
      }
    });
  }

  /// voxelize() for centres given as point indices into the index.
  void voxelize(std::span<const index_t> centre_points, std::span<float> out, std::uint64_t first_sample = 0) const {
    const auto centres = centres_of(centre_points);
    voxelize(std::span<const std::array<float, 3>>(centres), out, first_sample);
  }

  /// The same grids as sorted occupied voxel indices: element k*B + b lists grid (k, b).
  std::vector<std::vector<std::int32_t>> occupied(std::span<const std::array<float, 3>> centres,
                                                  std::uint64_t first_sample = 0) const {
    const auto batch = static_cast<index_t>(centres.size());
    std::vector<std::vector<std::int32_t>> out(static_cast<std::size_t>(num_scales() * batch));
    run(batch, [&](index_t b, std::vector<float>& rel) {
      gather(centres[static_cast<std::size_t>(b)], first_sample + static_cast<std::uint64_t>(b), rel);
      for (index_t k = 0; k < num_scales(); ++k) {
        auto& list = out[static_cast<std::size_t>(k * batch + b)];
        for_each_voxel(rel, k, [&](index_t v) { list.push_back(static_cast<std::int32_t>(v)); });
        std::sort(list.begin(), list.end());
        list.erase(std::unique(list.begin(), list.end()), list.end());
      }
    });
    return out;
  }
  std::vector<std::vector<std::int32_t>> occupied(std::span<const index_t> centre_points,
                                                  std::uint64_t first_sample = 0) const {
    const auto centres = centres_of(centre_points);
    return occupied(std::span<const std::array<float, 3>>(centres), first_sample);
  }

  /// Positions of the given points (throws for an index outside the cloud).
  std::vector<std::array<float, 3>> centres_of(std::span<const index_t> points) const {
    std::vector<std::array<float, 3>> centres;
    centres.reserve(points.size());
    for (const index_t i : points) {
      if (i < 0 || i >= index_->size())
        fail("Voxelizer", "centre point " + std::to_string(i) + " outside a cloud of " + std::to_string(index_->size()));
      centres.push_back(index_->point(i));
    }
    return centres;
  }

 private:
  /// Positions relative to c of the points around c, augmented when configured.
  void gather(const std::array<float, 3>& c, std::uint64_t sample, std::vector<float>& rel) const {
    rel.clear();
    index_->for_each_in_cube(c, gather_half_size_, [&](index_t, const float* p) {
      rel.push_back(p[0] - c[0]);
      rel.push_back(p[1] - c[1]);
      rel.push_back(p[2] - c[2]);
    });
    if (config_.augment) {
      Rng rng = Rng(config_.seed).split(sample);
      // Drawn only when enabled, so that without mixing the augmentation's draws are as before.
      if (config_.augmentation.mix_probability > 0.0 && rng.bernoulli(config_.augmentation.mix_probability))
        mix_in(rng, rel);
      augment(rel, half_size_, config_.augmentation, rng);
    }
  }

  /// Appends to rel the points around a uniformly drawn point of the cloud, relative to it and
  /// turned about z by a uniform angle, less those within mix_clear_radius of the origin. The cube
  /// gathered is sqrt 2 wider than a sample's so that, turned, it still covers the sample's cube.
  void mix_in(Rng& rng, std::vector<float>& rel) const {
    if (index_->size() == 0) return;
    const auto other = index_->point(static_cast<index_t>(rng.below(static_cast<std::uint64_t>(index_->size()))));
    const double angle = rng.uniform(0.0, 2.0 * std::numbers::pi);
    const auto c = static_cast<float>(std::cos(angle)), s = static_cast<float>(std::sin(angle));
    const auto clear = static_cast<float>(config_.augmentation.mix_clear_radius);
    index_->for_each_in_cube(other, gather_half_size_ * std::numbers::sqrt2_v<float>, [&](index_t, const float* p) {
      const float dx = p[0] - other[0], dy = p[1] - other[1], dz = p[2] - other[2];
      const float x = c * dx - s * dy, y = s * dx + c * dy;
      if (x * x + y * y + dz * dz < clear * clear) return;
      rel.push_back(x);
      rel.push_back(y);
      rel.push_back(dz);
    });
  }

  template <class Mark>
  void for_each_voxel(const std::vector<float>& rel, index_t k, Mark&& mark) const {
    const float d = config_.voxel_sizes[static_cast<std::size_t>(k)];
    const index_t n = config_.grid;
    for (std::size_t i = 0; i + 2 < rel.size(); i += 3) {
      const int ix = voxel_coordinate(rel[i], d, n);
      const int iy = voxel_coordinate(rel[i + 1], d, n);
      const int iz = voxel_coordinate(rel[i + 2], d, n);
      if (ix >= 0 && iy >= 0 && iz >= 0) mark((ix * n + iy) * n + iz);
    }
  }

  /// Calls work(b, scratch) for every sample b, spread over the worker threads.
  template <class Work>
  void run(index_t batch, Work&& work) const {
    int threads = config_.threads > 0 ? config_.threads : ThreadPool::default_threads();
    threads = static_cast<int>(std::clamp<index_t>(threads, 1, std::max<index_t>(batch, 1)));
    if (threads == 1) {
      std::vector<float> scratch;
      for (index_t b = 0; b < batch; ++b) work(b, scratch);
      return;
    }
    std::atomic<index_t> next{0};
    std::exception_ptr failure;
    std::mutex failure_mutex;
    const auto worker = [&] {
      std::vector<float> scratch;
      try {
        for (index_t b = next++; b < batch; b = next++) work(b, scratch);
      } catch (...) {
        const std::lock_guard lock(failure_mutex);
        if (!failure) failure = std::current_exception();
        next = batch;
      }
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
    worker();
    for (auto& t : pool) t.join();
    if (failure) std::rethrow_exception(failure);
  }

  const SpatialIndex* index_;
  VoxelizerConfig config_;
  float half_size_ = 0.0f;
  float gather_half_size_ = 0.0f;
};

/// Reference for Voxelizer::voxelize without augmentation: every point of `xyz` tested against
/// every centre and scale; same layout.
DVS_INLINE void voxelize_ref(std::span<const float> xyz, std::span<const std::array<float, 3>> centres,
                             std::span<const float> voxel_sizes, index_t n, std::span<float> out);
#if DVS_BODIES
DVS_INLINE void voxelize_ref(std::span<const float> xyz, std::span<const std::array<float, 3>> centres,
                             std::span<const float> voxel_sizes, index_t n, std::span<float> out) {
  const auto batch = static_cast<index_t>(centres.size());
  const index_t n3 = n * n * n;
  std::fill(out.begin(), out.end(), 0.0f);
  for (std::size_t k = 0; k < voxel_sizes.size(); ++k)
    for (index_t b = 0; b < batch; ++b) {
      const auto& c = centres[static_cast<std::size_t>(b)];
      for (std::size_t i = 0; 3 * i + 2 < xyz.size(); ++i) {
        const int ix = voxel_coordinate(xyz[3 * i] - c[0], voxel_sizes[k], n);
        const int iy = voxel_coordinate(xyz[3 * i + 1] - c[1], voxel_sizes[k], n);
        const int iz = voxel_coordinate(xyz[3 * i + 2] - c[2], voxel_sizes[k], n);
        if (ix >= 0 && iy >= 0 && iz >= 0)
          out[static_cast<std::size_t>((static_cast<index_t>(k) * batch + b) * n3 + (ix * n + iy) * n + iz)] = 1.0f;
      }
    }
}
#endif  // DVS_BODIES

}  // namespace dvs

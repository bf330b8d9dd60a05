#pragma once
/// \file
/// classify_cloud(): labels every point of a cloud with a trained Network.
///
/// Steps: the cloud is voxel-subsampled at `cell` (default: the finest voxel size), and each kept
/// point is a *centre*; the network sees the cloud subsampled at `input_cell` (the training
/// subsampling, 2 cm), through a SpatialIndex and a Voxelizer; centres go through predict() in
/// batches; every original point then takes the class and confidence (top probability) of its
/// cell's centre (transfer_labels). Optional class weights correct the posteriors of a
/// class-balanced network for the scene's priors before the argmax (prior_correction.hpp), and the
/// network's probability rows can be kept per point, for such a correction later. With `views` > 1
/// (test-time augmentation) each centre's probabilities are the mean over that many symmetric views
/// of its grids (quarter turns about z and mirror images, grid_view.hpp), at that many times the
/// network's cost.
///
/// Tiles bound the memory: centres are grouped by square xy tiles of `tile_size`, and for each
/// tile only the points within `margin()` of it are subsampled and indexed. The margin is the
/// network's reach, n/2 * d_max (the half-size of the largest grid), plus one input cell: an input
/// cell cut by the tile region's edge lies within one cell of that edge, so every cell a centre's
/// grids can see is whole in the region, has the same representative as in a single pass, and the
/// labels equal those of an untiled run (tested). Memory per tile ~ the points in tile + margin,
/// plus one batch of grids; the result vectors hold one class and one float per point.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/data/spatial_index.hpp"
#include "dvs/data/subsample.hpp"
#include "dvs/data/grid_view.hpp"
#include "dvs/data/label_transfer.hpp"
#include "dvs/data/prior_correction.hpp"
#include "dvs/data/voxelizer.hpp"
#include "dvs/net/network.hpp"

namespace dvs {

/// Settings of classify_cloud().
struct ClassifyConfig {
  /// One classified centre per cell of this size (metres); 0: the finest voxel size.
  double cell = 0.0;
  /// The network's input is the cloud subsampled at this cell, as in training (0: every point).
  double input_cell = 0.02;
  /// Edge of the square xy tiles (metres); 0: the whole cloud in one tile.
  double tile_size = 40.0;
  index_t batch_size = 16;
  int threads = 0;  ///< voxelizer worker threads; 0: all hardware threads
  /// One weight per class multiplying the network's probabilities before the argmax (empty: none).
  std::vector<double> class_weights;
  /// Keep every point's probability row (the network's, before class_weights).
  bool keep_probabilities = false;
  /// Test-time augmentation: average the probabilities over 1, 2, 4 or 8 views (test_time_views).
  index_t views = 1;
};

/// Per-point result of classify_cloud().
struct Classification {
  std::vector<std::int32_t> classes;  ///< class index of every original point
  std::vector<float> confidence;      ///< top class probability of every original point (after class_weights)
  /// With keep_probabilities: the network's probabilities, row-major [point][class]; else empty.
  std::vector<float> probabilities;
  index_t centres = 0;                ///< points the network classified
  index_t tiles = 0;                  ///< tiles processed
};

/// Called after each batch with the centres classified so far and their total.
using ClassifyProgress = std::function<void(index_t done, index_t total)>;

/// Half-width of the context a tile needs around it: n/2 * d_max plus one input cell, with a
/// little slack for the float rounding of the voxelizer's cube query.
inline double classify_margin(const std::vector<double>& voxel_sizes, index_t grid, double input_cell) {
  const double d_max = *std::max_element(voxel_sizes.begin(), voxel_sizes.end());
  return static_cast<double>(grid / 2) * d_max * (1.0 + 1e-4) + input_cell + 1e-3;
}

namespace detail {

/// A PointCloud of only the given points' coordinates (same offset, so the same subsample cells).
inline PointCloud coordinates_of(const PointCloud& cloud, std::span<const index_t> points) {
  PointCloud out;
  out.offset = cloud.offset;
  out.reserve(static_cast<index_t>(points.size()));
  for (const index_t i : points) {
    const auto k = static_cast<std::size_t>(i);
    out.push_back(cloud.x[k], cloud.y[k], cloud.z[k]);
  }
  return out;
}

inline std::vector<float> local_positions_of(const PointCloud& cloud, std::span<const index_t> points) {
  std::vector<float> out;
  out.reserve(3 * points.size());
  for (const index_t i : points) {
    const auto p = cloud.local(i);
    out.insert(out.end(), p.begin(), p.end());
  }
  return out;
}

}  // namespace detail

/// Classifies every point of `cloud` (see the file comment). The network's info() gives the voxel
/// sizes and grid; throws dvs::error for an empty cloud or inconsistent settings.
template <class Arch>
Classification classify_cloud(Network<Arch>& net, const PointCloud& cloud, const ClassifyConfig& config = {},
                              const ClassifyProgress& progress = {}) {
  constexpr index_t num_classes = Network<Arch>::num_classes;
  const ModelInfo& info = net.info();
  if (static_cast<index_t>(info.voxel_sizes.size()) != Network<Arch>::num_scales)
    fail("classify_cloud", "the network lists " + std::to_string(info.voxel_sizes.size()) + " voxel sizes for " +
                               std::to_string(Network<Arch>::num_scales) + " scales");
  if (cloud.empty()) fail("classify_cloud", "the cloud has no point");
  if (config.batch_size < 1) fail("classify_cloud", "batch_size must be at least 1");
  if (!(config.cell >= 0.0) || !(config.input_cell >= 0.0) || !(config.tile_size >= 0.0))
    fail("classify_cloud", "cell, input_cell and tile_size must be non-negative");
  const bool weighted = !config.class_weights.empty();
  if (weighted) check_class_weights(config.class_weights, num_classes);
  const std::vector<GridView> views = test_time_views(config.views);
  const double cell =
      config.cell > 0.0 ? config.cell : *std::min_element(info.voxel_sizes.begin(), info.voxel_sizes.end());
  const double margin = classify_margin(info.voxel_sizes, info.grid_size, config.input_cell);

  const Subsample centres = subsample(cloud, cell);
  const index_t total = centres.size();

  // Tile of each point (and so of each centre), in the cloud's local frame.
  const bool tiled = config.tile_size > 0.0;
  const double t = config.tile_size;
  using TileKey = std::pair<std::int64_t, std::int64_t>;
  const auto tile_of = [&](double lx, double ly) -> TileKey {
    if (!tiled) return {0, 0};
    return {static_cast<std::int64_t>(std::floor(lx / t)), static_cast<std::int64_t>(std::floor(ly / t))};
  };
  std::map<TileKey, std::vector<index_t>> tile_points, tile_centres;
  for (index_t i = 0; i < cloud.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    tile_points[tile_of(cloud.x[k] - cloud.offset[0], cloud.y[k] - cloud.offset[1])].push_back(i);
  }
  for (index_t j = 0; j < total; ++j) {
    const auto k = static_cast<std::size_t>(centres.kept[static_cast<std::size_t>(j)]);
    tile_centres[tile_of(cloud.x[k] - cloud.offset[0], cloud.y[k] - cloud.offset[1])].push_back(j);
  }
  const std::int64_t reach = tiled ? static_cast<std::int64_t>(std::ceil(margin / t)) : 0;

  VoxelizerConfig vc;
  vc.voxel_sizes.assign(info.voxel_sizes.begin(), info.voxel_sizes.end());
  vc.grid = info.grid_size;
  vc.threads = config.threads;

  std::vector<std::int32_t> centre_class(static_cast<std::size_t>(total), 0);
  std::vector<float> centre_confidence(static_cast<std::size_t>(total), 0.0f);
  std::vector<float> centre_probabilities;
  if (config.keep_probabilities) centre_probabilities.resize(static_cast<std::size_t>(total * num_classes));
  Classification result;
  index_t done = 0;
  std::vector<float> grids, view_grids;
  std::vector<std::array<float, 3>> batch_centres;
  for (const auto& [key, members] : tile_centres) {
    // Every point within the margin of this tile, in increasing index (so the subsample below
    // breaks ties as a single pass over the whole cloud would).
    std::vector<index_t> region;
    if (!tiled) {
      region.resize(static_cast<std::size_t>(cloud.size()));
      for (index_t i = 0; i < cloud.size(); ++i) region[static_cast<std::size_t>(i)] = i;
    } else {
      const double x0 = static_cast<double>(key.first) * t - margin, x1 = static_cast<double>(key.first + 1) * t + margin;
      const double y0 = static_cast<double>(key.second) * t - margin, y1 = static_cast<double>(key.second + 1) * t + margin;
      for (std::int64_t ix = key.first - reach; ix <= key.first + reach; ++ix)
        for (std::int64_t iy = key.second - reach; iy <= key.second + reach; ++iy) {
          const auto it = tile_points.find({ix, iy});
          if (it == tile_points.end()) continue;
          for (const index_t i : it->second) {
            const auto k = static_cast<std::size_t>(i);
            const double lx = cloud.x[k] - cloud.offset[0], ly = cloud.y[k] - cloud.offset[1];
            if (lx >= x0 && lx < x1 && ly >= y0 && ly < y1) region.push_back(i);
          }
        }
      std::sort(region.begin(), region.end());
    }
    std::vector<index_t> input_points;
    if (config.input_cell > 0.0) {
      const Subsample s = subsample(detail::coordinates_of(cloud, region), config.input_cell);
      input_points.reserve(s.kept.size());
      for (const index_t k : s.kept) input_points.push_back(region[static_cast<std::size_t>(k)]);
    } else {
      input_points = std::move(region);
    }
    const SpatialIndex index(detail::local_positions_of(cloud, input_points),
                             static_cast<float>(classify_margin(info.voxel_sizes, info.grid_size, 0.0) / 2.0));
    const Voxelizer voxelizer(index, vc);
    for (std::size_t b = 0; b < members.size(); b += static_cast<std::size_t>(config.batch_size)) {
      const std::size_t e = std::min(members.size(), b + static_cast<std::size_t>(config.batch_size));
      batch_centres.clear();
      for (std::size_t m = b; m < e; ++m) batch_centres.push_back(cloud.local(centres.kept[static_cast<std::size_t>(members[m])]));
      const auto batch = static_cast<index_t>(batch_centres.size());
      grids.resize(static_cast<std::size_t>(voxelizer.output_size(batch)));
      voxelizer.voxelize(std::span<const std::array<float, 3>>(batch_centres), std::span<float>(grids));
      std::vector<float> p = net.predict(grids.data(), batch);
      if (views.size() > 1) {
        view_grids.resize(grids.size());
        for (std::size_t v = 1; v < views.size(); ++v) {
          apply_grid_view(grids, view_grids, info.grid_size, views[v]);
          const std::vector<float> q = net.predict(view_grids.data(), batch);
          for (std::size_t i = 0; i < p.size(); ++i) p[i] += q[i];
        }
        const float share = 1.0f / static_cast<float>(views.size());
        for (float& x : p) x *= share;
      }
      for (index_t n = 0; n < batch; ++n) {
        const float* row = p.data() + n * num_classes;
        const auto j = static_cast<std::size_t>(members[b + static_cast<std::size_t>(n)]);
        if (config.keep_probabilities)
          std::copy(row, row + num_classes, centre_probabilities.data() + j * static_cast<std::size_t>(num_classes));
        if (weighted) {
          const WeightedChoice choice = apply_class_weights(row, config.class_weights);
          centre_class[j] = choice.best;
          centre_confidence[j] = choice.confidence;
          continue;
        }
        index_t best = 0;
        for (index_t c = 1; c < num_classes; ++c)
          if (row[c] > row[best]) best = c;
        centre_class[j] = static_cast<std::int32_t>(best);
        centre_confidence[j] = row[best];
      }
      done += batch;
      if (progress) progress(done, total);
    }
    ++result.tiles;
  }

  result.centres = total;
  result.classes = transfer_labels(centres, centre_class);
  result.confidence.resize(centres.representative.size());
  for (std::size_t i = 0; i < centres.representative.size(); ++i)
    result.confidence[i] = centre_confidence[static_cast<std::size_t>(centres.representative[i])];
  if (config.keep_probabilities) result.probabilities = transfer_probabilities(centres, centre_probabilities, num_classes);
  return result;
}

}  // namespace dvs

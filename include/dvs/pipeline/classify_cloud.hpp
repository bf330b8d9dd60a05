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
/// network's cost. With `refine_cells` the labels are made finer only where they change: after the
/// pass at `cell`, the points whose refine cell or a neighbouring one holds another class are
/// classified again from one centre per refine cell (class_boundary.hpp); these are the same centres
/// and results a pass at that cell over the whole cloud gives them (tested), at the cost of the
/// boundary zones only.
///
/// Tiles bound the memory: centres are grouped by square xy tiles of `tile_size`, and for each
/// tile only the points within `margin()` of it are subsampled and indexed. The margin is the
/// network's reach, n/2 * d_max (the half-size of the largest grid), plus one input cell: an input
/// cell cut by the tile region's edge lies within one cell of that edge, so every cell a centre's
/// grids can see is whole in the region, has the same representative as in a single pass, and the
/// labels equal those of an untiled run (tested). Memory per tile ~ the points in tile + margin,
/// plus one batch of grids; the result vectors hold one class and one float per point.
///
/// Coordinates anywhere: cells are exact micrometres relative to the cloud's offset (subsample()),
/// and each tile's float positions are taken in its own frame (TileFrame), so a scan gets the same
/// labels wherever it lies: moved into UTM, repeated side by side, or hundreds of kilometres from
/// the rest of the cloud (tested).
///
/// Over several workers (`across`, e.g. MPI ranks through MpiReduction): every worker holds the
/// cloud and makes the same call; each pass's tiles are dealt out by their centre counts, each
/// worker classifies its own tiles, and one sum per pass gives every worker every centre's result.
/// A tile's results do not depend on who classifies it, so the labels equal one process's bit for
/// bit (tested under mpirun).
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "dvs/core/batch_reduction.hpp"
#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/core/scoped_seconds.hpp"
#include "dvs/data/class_boundary.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/data/spatial_index.hpp"
#include "dvs/data/subsample.hpp"
#include "dvs/data/grid_view.hpp"
#include "dvs/data/label_transfer.hpp"
#include "dvs/data/prior_adaptation.hpp"
#include "dvs/data/prior_correction.hpp"
#include "dvs/data/voxelizer.hpp"
#include "dvs/net/network.hpp"

namespace dvs {

/// Settings of classify_cloud().
struct ClassifyConfig {
  /// One classified centre per cell of this size (metres); 0: the finest voxel size. The default,
  /// a coarse cell refined at class boundaries (refine_cells), is the protocol docs/results.md
  /// found best on Oakland 3-D, at a small fraction of the cost of one centre per finest voxel.
  double cell = 1.0;
  /// The network's input is the cloud subsampled at this cell, as in training (0: every point).
  double input_cell = 0.02;
  /// Edge of the square xy tiles (metres); 0: the whole cloud in one tile.
  double tile_size = 40.0;
  index_t batch_size = 16;
  int threads = 0;  ///< voxelizer worker threads; 0: DVS_THREADS when set, else all hardware threads
  /// One weight per class multiplying the network's probabilities before the argmax (empty: none).
  std::vector<double> class_weights;
  /// >= 0: instead of class_weights, weights pi^adapt_prior_exponent from the cloud's own class
  /// priors pi, estimated after the coarse pass by EM on its centres' probabilities, each centre
  /// counted for the points it labels (data/prior_adaptation.hpp); the refine passes use them.
  /// For a network trained on class-balanced samples. -1: off.
  double adapt_prior_exponent = -1.0;
  /// Keep every point's probability row (the network's, before class_weights).
  bool keep_probabilities = false;
  /// Test-time augmentation: average the probabilities over 1, 2, 4 or 8 views (test_time_views).
  index_t views = 1;
  /// Finer cells, each finer than the one before (metres; empty: none): after the pass at `cell`,
  /// the points near a class boundary at each of these cells (class_boundary_points) are
  /// classified again from one centre per such cell.
  std::vector<double> refine_cells{0.5, 0.25};
  /// The workers sharing the classification (see the file comment); null: this process alone.
  /// Each makes the call with the same cloud and settings; the progress each reports is its own.
  const BatchReduction* across = nullptr;
};

/// Where classify_cloud()'s wall time went, in seconds.
struct ClassifyTimings {
  double subsampling = 0.0;   ///< choosing the centres, and each tile's network input (input_cell)
  double gathering = 0.0;     ///< each tile's points within the margin, and their spatial index
  double voxelization = 0.0;  ///< the batches' occupancy grids (and their test-time views)
  double network = 0.0;       ///< predict(), every view
  double boundaries = 0.0;    ///< the refine passes' search for points near a class boundary
  double transfer = 0.0;      ///< the centres' results onto every point
  double total = 0.0;         ///< the whole call (the rest: choosing classes, bookkeeping)
};

/// Per-point result of classify_cloud().
struct Classification {
  std::vector<std::int32_t> classes;  ///< class index of every original point
  std::vector<float> confidence;      ///< top class probability of every original point (after class_weights)
  /// With keep_probabilities: the network's probabilities, row-major [point][class]; else empty.
  std::vector<float> probabilities;
  index_t centres = 0;                ///< points the network classified (every pass)
  index_t refined_centres = 0;        ///< of `centres`, those of the refine passes
  index_t refined_points = 0;         ///< points labelled again by the refine passes (counted per pass)
  index_t tiles = 0;                  ///< tiles processed (every pass)
  /// With adapt_prior_exponent: the cloud's estimated class priors, and the weights they gave.
  std::vector<double> adapted_priors, adapted_weights;
  ClassifyTimings timings;
};

/// Called after each batch with the centres classified so far and their total (which grows when a
/// refine pass starts).
using ClassifyProgress = std::function<void(index_t done, index_t total)>;

/// Half-width of the context a tile needs around it: n/2 * d_max plus one input cell, with a
/// little slack for the float rounding of the voxelizer's cube query.
inline double classify_margin(const std::vector<double>& voxel_sizes, index_t grid, double input_cell) {
  const double d_max = *std::max_element(voxel_sizes.begin(), voxel_sizes.end());
  return static_cast<double>(grid / 2) * d_max * (1.0 + 1e-4) + input_cell + 1e-3;
}

namespace detail {

/// The cell of the first pass: config.cell, or the finest voxel size when it is 0.
inline double centre_cell(const ModelInfo& info, const ClassifyConfig& config) {
  return config.cell > 0.0 ? config.cell : *std::min_element(info.voxel_sizes.begin(), info.voxel_sizes.end());
}

/// A PointCloud of only the given points' coordinates (same offset, so the same subsample cells).
DVS_INLINE PointCloud coordinates_of(const PointCloud& cloud, std::span<const index_t> points);
#if DVS_BODIES
DVS_INLINE PointCloud coordinates_of(const PointCloud& cloud, std::span<const index_t> points) {
  PointCloud out;
  out.offset = cloud.offset;
  out.reserve(static_cast<index_t>(points.size()));
  for (const index_t i : points) {
    const auto k = static_cast<std::size_t>(i);
    out.push_back(cloud.x[k], cloud.y[k], cloud.z[k]);
  }
  return out;
}
#endif  // DVS_BODIES

/// The frame of one tile's float maths: an origin of whole metres at the low corner of the tile's
/// region, and positions rounded to a lattice of 2^-16 m (15 um) while the region spans less than
/// 256 m (a coarser power of two beyond). Lattice positions that close to the origin are floats
/// exactly, and so are their differences: the voxelizer's p - c is then exact and the same in any
/// frame whose origin is whole metres, so the voxel a point falls in depends on the scan alone, not
/// on where it lies (local, UTM, or hundreds of kilometres from the cloud's offset) nor on how the
/// tiles cut it. The rounding decides nothing for data of millimetre or centimetre resolution: no
/// such value lies half-way between two lattice points.
struct TileFrame {
  std::array<double, 3> origin{0.0, 0.0, 0.0};
  double per_metre = 65536.0;  ///< lattice points per metre

  float on_lattice(double relative) const { return static_cast<float>(std::nearbyint(relative * per_metre) / per_metre); }
  std::array<float, 3> local(const PointCloud& cloud, index_t i) const {
    const auto k = static_cast<std::size_t>(i);
    return {on_lattice(cloud.x[k] - origin[0]), on_lattice(cloud.y[k] - origin[1]), on_lattice(cloud.z[k] - origin[2])};
  }
  std::vector<float> local_positions(const PointCloud& cloud, std::span<const index_t> points) const {
    std::vector<float> out;
    out.reserve(3 * points.size());
    for (const index_t i : points) {
      const auto p = local(cloud, i);
      out.insert(out.end(), p.begin(), p.end());
    }
    return out;
  }
};

/// The frame of a region (a non-empty list of points): its origin, the floor of its lowest
/// coordinates, and the finest lattice that holds its extent.
DVS_INLINE TileFrame tile_frame(const PointCloud& cloud, std::span<const index_t> region);
#if DVS_BODIES
DVS_INLINE TileFrame tile_frame(const PointCloud& cloud, std::span<const index_t> region) {
  const std::vector<double>* axes[3] = {&cloud.x, &cloud.y, &cloud.z};
  TileFrame frame;
  double extent = 0.0;
  for (int a = 0; a < 3; ++a) {
    const auto& v = *axes[a];
    double low = v[static_cast<std::size_t>(region[0])], high = low;
    for (const index_t i : region) {
      low = std::min(low, v[static_cast<std::size_t>(i)]);
      high = std::max(high, v[static_cast<std::size_t>(i)]);
    }
    frame.origin[static_cast<std::size_t>(a)] = std::floor(low);
    extent = std::max(extent, high - std::floor(low));
  }
  // The coordinates are finite (the centres' subsample checked every point), so this ends.
  for (double span = 256.0; extent >= span; span *= 2.0) frame.per_metre /= 2.0;
  return frame;
}
#endif  // DVS_BODIES

}  // namespace detail

namespace detail {

/// Points of the cloud by square xy tile of `tile_size` (one tile when it is 0), local frame.
using TileKey = std::pair<std::int64_t, std::int64_t>;

struct Tiling {
  double size = 0.0;
  std::map<TileKey, std::vector<index_t>> points;

  Tiling() = default;  ///< one tile: the whole cloud it is used with
  Tiling(const PointCloud& cloud, double tile_size) : size(tile_size) {
    for (index_t i = 0; i < cloud.size(); ++i) points[tile_of(cloud, i)].push_back(i);
  }
  TileKey tile_of(const PointCloud& cloud, index_t i) const {
    if (size <= 0.0) return {0, 0};
    const auto k = static_cast<std::size_t>(i);
    return {static_cast<std::int64_t>(std::floor((cloud.x[k] - cloud.offset[0]) / size)),
            static_cast<std::int64_t>(std::floor((cloud.y[k] - cloud.offset[1]) / size))};
  }
};

/// The network's results for some centres (indices into the cloud), in their order.
struct CentreResults {
  std::vector<std::int32_t> classes;
  std::vector<float> confidence;
  std::vector<float> probabilities;  ///< with keep_probabilities: [centre][class]
  index_t tiles = 0;
};

/// The tiles worker `rank` of `workers` classifies, in key order: the tiles, largest first (by
/// their sizes; ties in key order), go one by one to the worker with the least so far (the lowest
/// rank on a tie). Every worker computes the same deal without talking.
DVS_INLINE std::vector<TileKey> deal_tiles(std::vector<std::pair<index_t, TileKey>> by_size, int rank, int workers);
#if DVS_BODIES
DVS_INLINE std::vector<TileKey> deal_tiles(std::vector<std::pair<index_t, TileKey>> by_size, int rank, int workers) {
  std::sort(by_size.begin(), by_size.end(), [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
  std::vector<index_t> load(static_cast<std::size_t>(workers), 0);
  std::vector<TileKey> mine;
  for (const auto& [size, key] : by_size) {
    const auto least = static_cast<int>(std::min_element(load.begin(), load.end()) - load.begin());
    load[static_cast<std::size_t>(least)] += size;
    if (least == rank) mine.push_back(key);
  }
  std::sort(mine.begin(), mine.end());
  return mine;
}
#endif  // DVS_BODIES

/// deal_tiles() by each tile's number of centres.
inline std::vector<TileKey> tiles_of_worker(const std::map<TileKey, std::vector<index_t>>& tile_centres, int rank, int workers) {
  std::vector<std::pair<index_t, TileKey>> by_size;
  for (const auto& [key, members] : tile_centres) by_size.emplace_back(static_cast<index_t>(members.size()), key);
  return deal_tiles(std::move(by_size), rank, workers);
}

/// After each worker classified its tiles: every worker gets every centre's results. Each centre
/// was classified by exactly one worker and is zero elsewhere, so the sum is exact (classes travel
/// as floats, exact below 2^24); the tile count becomes the whole pass's.
DVS_INLINE void share_results(CentreResults& out, const BatchReduction& across);
#if DVS_BODIES
DVS_INLINE void share_results(CentreResults& out, const BatchReduction& across) {
  const std::size_t n = out.classes.size(), p = out.probabilities.size();
  std::vector<float> packed;
  packed.reserve(2 * n + p);
  for (const std::int32_t c : out.classes) packed.push_back(static_cast<float>(c));
  packed.insert(packed.end(), out.confidence.begin(), out.confidence.end());
  packed.insert(packed.end(), out.probabilities.begin(), out.probabilities.end());
  across.sum(std::span<float>(packed));
  for (std::size_t i = 0; i < n; ++i) out.classes[i] = static_cast<std::int32_t>(packed[i]);
  std::copy_n(packed.begin() + static_cast<std::ptrdiff_t>(n), n, out.confidence.begin());
  std::copy_n(packed.begin() + static_cast<std::ptrdiff_t>(2 * n), p, out.probabilities.begin());
  double tiles = static_cast<double>(out.tiles);
  across.sum(std::span<double>(&tiles, 1));
  out.tiles = static_cast<index_t>(tiles);
}
#endif  // DVS_BODIES

/// The views of config.views, after every check classify_cloud() makes of the network and the
/// settings (dvs::error naming what is wrong).
template <class Arch>
std::vector<GridView> check_classify_config(const Network<Arch>& net, const ClassifyConfig& config) {
  const ModelInfo& info = net.info();
  if (static_cast<index_t>(info.voxel_sizes.size()) != Network<Arch>::num_scales)
    fail("classify_cloud", "the network lists " + std::to_string(info.voxel_sizes.size()) + " voxel sizes for " +
                               std::to_string(Network<Arch>::num_scales) + " scales");
  if (config.batch_size < 1) fail("classify_cloud", "batch_size must be at least 1");
  if (!(config.cell >= 0.0) || !(config.input_cell >= 0.0) || !(config.tile_size >= 0.0))
    fail("classify_cloud", "cell, input_cell and tile_size must be non-negative");
  if (!config.class_weights.empty()) check_class_weights(config.class_weights, net.num_classes());
  if (config.adapt_prior_exponent >= 0.0 && !config.class_weights.empty())
    fail("classify_cloud", "give class weights or adapt the priors, not both");
  if (!(config.adapt_prior_exponent >= 0.0 || config.adapt_prior_exponent == -1.0) ||
      !std::isfinite(config.adapt_prior_exponent))
    fail("classify_cloud", "adapt_prior_exponent must be a number >= 0, or -1 (off)");
  double coarser = centre_cell(info, config);
  for (const double r : config.refine_cells) {
    if (!(r > 0.0) || !(r < coarser))
      fail("classify_cloud", "each refine cell must be positive and finer than the cell before it: " +
                                 std::to_string(r) + " m after " + std::to_string(coarser) + " m");
    coarser = r;
  }
  return test_time_views(config.views);
}

/// Classifies the given centres tile by tile (see the file comment); `on_share` gets the number of
/// centres this worker classifies, before the first batch; `on_batch` gets the number of centres
/// each batch classified; the time of each step is added to `timings`.
template <class Arch>
CentreResults classify_centres(Network<Arch>& net, const PointCloud& cloud, const Tiling& tiling,
                               std::span<const index_t> centre_points, const ClassifyConfig& config,
                               const std::vector<GridView>& views, const std::function<void(index_t)>& on_share,
                               const std::function<void(index_t)>& on_batch, ClassifyTimings& timings) {
  const index_t num_classes = net.num_classes();
  const ModelInfo& info = net.info();
  const bool weighted = !config.class_weights.empty();
  const double margin = classify_margin(info.voxel_sizes, info.grid_size, config.input_cell);
  const bool tiled = tiling.size > 0.0;
  const double t = tiling.size;
  std::map<TileKey, std::vector<index_t>> tile_centres;  // positions in centre_points
  for (std::size_t j = 0; j < centre_points.size(); ++j)
    tile_centres[tiling.tile_of(cloud, centre_points[j])].push_back(static_cast<index_t>(j));
  const BatchReduction* across = config.across != nullptr && config.across->workers() > 1 ? config.across : nullptr;
  if (across != nullptr) {
    const std::vector<TileKey> mine = tiles_of_worker(tile_centres, across->rank(), across->workers());
    std::erase_if(tile_centres, [&](const auto& tile) { return !std::binary_search(mine.begin(), mine.end(), tile.first); });
  }
  if (on_share) {
    index_t share = 0;
    for (const auto& tile : tile_centres) share += static_cast<index_t>(tile.second.size());
    on_share(share);
  }
  const std::int64_t reach = tiled ? static_cast<std::int64_t>(std::ceil(margin / t)) : 0;

  VoxelizerConfig vc;
  vc.voxel_sizes.assign(info.voxel_sizes.begin(), info.voxel_sizes.end());
  vc.grid = info.grid_size;
  vc.threads = config.threads;

  const std::size_t total = centre_points.size();
  CentreResults out;
  out.classes.assign(total, 0);
  out.confidence.assign(total, 0.0f);
  if (config.keep_probabilities) out.probabilities.resize(total * static_cast<std::size_t>(num_classes));
  std::vector<float> grids, view_grids;
  std::vector<std::array<float, 3>> batch_centres;
  for (const auto& [key, members] : tile_centres) {
    // Every point within the margin of this tile, in increasing index (so the subsample below
    // breaks ties as a single pass over the whole cloud would).
    std::vector<index_t> region;
    std::optional<ScopedSeconds> timer(std::in_place, timings.gathering);
    if (!tiled) {
      region.resize(static_cast<std::size_t>(cloud.size()));
      for (index_t i = 0; i < cloud.size(); ++i) region[static_cast<std::size_t>(i)] = i;
    } else {
      const double x0 = static_cast<double>(key.first) * t - margin, x1 = static_cast<double>(key.first + 1) * t + margin;
      const double y0 = static_cast<double>(key.second) * t - margin, y1 = static_cast<double>(key.second + 1) * t + margin;
      for (std::int64_t ix = key.first - reach; ix <= key.first + reach; ++ix)
        for (std::int64_t iy = key.second - reach; iy <= key.second + reach; ++iy) {
          const auto it = tiling.points.find({ix, iy});
          if (it == tiling.points.end()) continue;
          for (const index_t i : it->second) {
            const auto k = static_cast<std::size_t>(i);
            const double lx = cloud.x[k] - cloud.offset[0], ly = cloud.y[k] - cloud.offset[1];
            if (lx >= x0 && lx < x1 && ly >= y0 && ly < y1) region.push_back(i);
          }
        }
      std::sort(region.begin(), region.end());
    }
    timer.reset();
    std::vector<index_t> input_points;
    if (config.input_cell > 0.0) {
      const ScopedSeconds subsampling(timings.subsampling);
      const Subsample s = subsample(coordinates_of(cloud, region), config.input_cell);
      input_points.reserve(s.kept.size());
      for (const index_t k : s.kept) input_points.push_back(region[static_cast<std::size_t>(k)]);
    } else {
      input_points = std::move(region);
    }
    timer.emplace(timings.gathering);
    const TileFrame frame = tile_frame(cloud, input_points);
    const SpatialIndex index(frame.local_positions(cloud, input_points),
                             static_cast<float>(classify_margin(info.voxel_sizes, info.grid_size, 0.0) / 2.0));
    timer.reset();
    const Voxelizer voxelizer(index, vc);
    for (std::size_t b = 0; b < members.size(); b += static_cast<std::size_t>(config.batch_size)) {
      const std::size_t e = std::min(members.size(), b + static_cast<std::size_t>(config.batch_size));
      batch_centres.clear();
      for (std::size_t m = b; m < e; ++m)
        batch_centres.push_back(frame.local(cloud, centre_points[static_cast<std::size_t>(members[m])]));
      const auto batch = static_cast<index_t>(batch_centres.size());
      grids.resize(static_cast<std::size_t>(voxelizer.output_size(batch)));
      timer.emplace(timings.voxelization);
      voxelizer.voxelize(std::span<const std::array<float, 3>>(batch_centres), std::span<float>(grids));
      timer.emplace(timings.network);
      std::vector<float> p = net.predict(grids.data(), batch);
      timer.reset();
      if (views.size() > 1) {
        view_grids.resize(grids.size());
        for (std::size_t v = 1; v < views.size(); ++v) {
          timer.emplace(timings.voxelization);
          apply_grid_view(grids, view_grids, info.grid_size, views[v]);
          timer.emplace(timings.network);
          const std::vector<float> q = net.predict(view_grids.data(), batch);
          timer.reset();
          for (std::size_t i = 0; i < p.size(); ++i) p[i] += q[i];
        }
        const float share = 1.0f / static_cast<float>(views.size());
        for (float& x : p) x *= share;
      }
      for (index_t n = 0; n < batch; ++n) {
        const float* row = p.data() + n * num_classes;
        const auto j = static_cast<std::size_t>(members[b + static_cast<std::size_t>(n)]);
        if (config.keep_probabilities)
          std::copy(row, row + num_classes, out.probabilities.data() + j * static_cast<std::size_t>(num_classes));
        if (weighted) {
          const WeightedChoice choice = apply_class_weights(row, config.class_weights);
          out.classes[j] = choice.best;
          out.confidence[j] = choice.confidence;
          continue;
        }
        index_t best = 0;
        for (index_t c = 1; c < num_classes; ++c)
          if (row[c] > row[best]) best = c;
        out.classes[j] = static_cast<std::int32_t>(best);
        out.confidence[j] = row[best];
      }
      if (on_batch) on_batch(batch);
    }
    ++out.tiles;
  }
  if (across != nullptr) share_results(out, *across);
  return out;
}

}  // namespace detail

/// Classifies every point of `cloud` (see the file comment). The network's info() gives the voxel
/// sizes and grid; throws dvs::error for an empty cloud or inconsistent settings.
template <class Arch>
Classification classify_cloud(Network<Arch>& net, const PointCloud& cloud, const ClassifyConfig& config = {},
                              const ClassifyProgress& progress = {}) {
  const auto started = std::chrono::steady_clock::now();
  Classification result;
  ClassifyTimings& timings = result.timings;
  const index_t num_classes = net.num_classes();
  if (cloud.empty()) fail("classify_cloud", "the cloud has no point");
  const std::vector<GridView> views = detail::check_classify_config(net, config);
  const double cell = detail::centre_cell(net.info(), config);
  std::optional<ScopedSeconds> timer(std::in_place, timings.gathering);
  const detail::Tiling tiling(cloud, config.tile_size);
  const auto c = static_cast<std::size_t>(num_classes);

  timer.emplace(timings.subsampling);
  const Subsample centres = subsample(cloud, cell);
  timer.reset();
  index_t done = 0, total = 0;  // of this worker's share
  const auto on_share = [&](index_t share) { total += share; };
  const auto on_batch = [&](index_t batch) {
    done += batch;
    if (progress) progress(done, total);
  };
  const bool adapt = config.adapt_prior_exponent >= 0.0;
  ClassifyConfig coarse_config = config;
  if (adapt) coarse_config.keep_probabilities = true;
  detail::CentreResults coarse =
      detail::classify_centres(net, cloud, tiling, centres.kept, coarse_config, views, on_share, on_batch, timings);
  ClassifyConfig refine_config = config;
  if (adapt) {
    // The scene's priors from the coarse centres, each weighing as the points it labels; then the
    // coarse classes again under the weights they give, which the refine passes use too.
    std::vector<double> points_of(centres.kept.size(), 0.0);
    for (const index_t r : centres.representative) points_of[static_cast<std::size_t>(r)] += 1.0;
    result.adapted_priors = adapt_priors(coarse.probabilities, num_classes, {}, points_of).priors;
    result.adapted_weights = prior_weights(result.adapted_priors, config.adapt_prior_exponent);
    refine_config.class_weights = result.adapted_weights;
    refine_config.adapt_prior_exponent = -1.0;
    for (std::size_t j = 0; j < centres.kept.size(); ++j) {
      const WeightedChoice choice = apply_class_weights(coarse.probabilities.data() + j * c, result.adapted_weights);
      coarse.classes[j] = choice.best;
      coarse.confidence[j] = choice.confidence;
    }
  }

  result.centres = centres.size();
  result.tiles = coarse.tiles;
  timer.emplace(timings.transfer);
  result.classes = transfer_labels(centres, coarse.classes);
  result.confidence.resize(centres.representative.size());
  for (std::size_t i = 0; i < centres.representative.size(); ++i)
    result.confidence[i] = coarse.confidence[static_cast<std::size_t>(centres.representative[i])];
  if (config.keep_probabilities) result.probabilities = transfer_probabilities(centres, coarse.probabilities, num_classes);
  timer.reset();

  // Each refinement classifies again, from one centre per finer cell, the points near a boundary
  // of the classes so far; they take the finer centre's result.
  for (const double r : config.refine_cells) {
    timer.emplace(timings.boundaries);
    const std::vector<std::uint8_t> near = class_boundary_points(cloud, result.classes, r);
    std::vector<index_t> marked;
    for (std::size_t i = 0; i < near.size(); ++i)
      if (near[i] != 0) marked.push_back(static_cast<index_t>(i));
    timer.reset();
    if (marked.empty()) continue;
    timer.emplace(timings.subsampling);
    const Subsample fine = subsample(detail::coordinates_of(cloud, marked), r);
    timer.reset();
    std::vector<index_t> fine_points(fine.kept.size());
    for (std::size_t j = 0; j < fine.kept.size(); ++j)
      fine_points[j] = marked[static_cast<std::size_t>(fine.kept[j])];
    const detail::CentreResults refined =
        detail::classify_centres(net, cloud, tiling, fine_points, refine_config, views, on_share, on_batch, timings);
    const ScopedSeconds transferring(timings.transfer);
    for (std::size_t q = 0; q < marked.size(); ++q) {
      const auto i = static_cast<std::size_t>(marked[q]);
      const auto j = static_cast<std::size_t>(fine.representative[q]);
      result.classes[i] = refined.classes[j];
      result.confidence[i] = refined.confidence[j];
      if (config.keep_probabilities)
        std::copy_n(refined.probabilities.data() + j * c, c, result.probabilities.data() + i * c);
    }
    result.centres += fine.size();
    result.refined_centres += fine.size();
    result.refined_points += static_cast<index_t>(marked.size());
    result.tiles += refined.tiles;
  }
  timings.total = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

}  // namespace dvs

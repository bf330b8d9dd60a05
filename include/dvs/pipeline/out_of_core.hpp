#pragma once
/// \file
/// classify_out_of_core(): classify_cloud() for a point file larger than memory, with the same
/// labels point for point.
///
/// Steps, each leaving its result in a work folder:
/// 1. *Summary*: one streamed pass (CloudChunkReader) counts the points and finds the offset
///    PointCloud::choose_offset() would (the bounding-box minimum in whole metres): the exact
///    micrometre cells of subsample() hang on it.
/// 2. *Spill*: a second pass appends each point (index, x, y, z in double) to the file of its
///    square xy tile. The tile edge is a whole multiple of every cell (`cell` and the refine
///    cells, in micrometres), so no cell straddles two tiles: each tile's centres, and the class
///    of each of its points, are decided by its own points.
/// 3. *Passes*: the coarse pass, then one per refine cell, each a sweep over the tiles. A tile
///    loads its points and those of its neighbours within the classification margin
///    (classify_margin(), or the coarse cell when larger), in increasing index as one cloud, and
///    classifies its centres in it exactly as classify_cloud() does (detail::classify_centres);
///    a refine pass first marks the tile's points near a class boundary
///    (class_boundary_points) from the previous pass's classes of its points and of the
///    neighbours' points within one refine cell of it, the 26 cells around each of its cells.
///    Each tile's classes and confidences are written per pass, atomically: a killed run that is
///    started again skips the tiles already done.
/// 4. *Merge*: the last pass's results go to `results.bin` by point index (int32 class, float
///    confidence per point, in input order), from which a writer streams the output
///    (write_classified_las with a block filler, OutOfCoreResults).
/// Memory is set by the largest tile with its margin, one chunk and the spill buffer, not by the
/// cloud; the files take about 32 bytes a point for the tiles and 8 per pass and for the results.
///
/// Over several workers (`ClassifyConfig::across`, e.g. MPI ranks sharing the work folder): worker
/// 0 summarises and spills; each pass's tiles are dealt out by their point counts, each worker
/// sweeps its own, and all wait for the pass to end before the next (the boundaries of a refine
/// pass read the neighbours' previous results); worker 0 merges.
///
/// With adapt_prior_exponent, the coarse pass writes each tile's centre probabilities instead of
/// its classes; once every tile is done, worker 0 runs the EM of classify_cloud() over all the
/// coarse centres (each weighing as the points it labels; held in memory, 4 bytes a class and
/// 8 more a centre: one centre per coarse cell, not per point) and records the priors and weights in
/// `adapted.txt`; then every tile's coarse classes are made from its probabilities under those
/// weights, and the refine passes use them as class weights.
///
/// Not supported here (a clear error): keep_probabilities, and inputs CloudChunkReader cannot
/// read in chunks (ascii PLY, Semantic3D text with its .labels, KITTI, NPY).
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <numeric>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include <fcntl.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <sys/mman.h>
#include <unistd.h>

#include "dvs/core/batch_reduction.hpp"
#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/core/scoped_seconds.hpp"
#include "dvs/data/class_boundary.hpp"
#include "dvs/data/prior_adaptation.hpp"
#include "dvs/data/prior_correction.hpp"
#include "dvs/data/micrometre_grid.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/data/subsample.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/cloud_chunk_reader.hpp"
#include "dvs/io/read_cloud.hpp"
#include "dvs/pipeline/classify_cloud.hpp"

namespace dvs {

/// Settings of classify_out_of_core() beside the ClassifyConfig.
struct OutOfCoreConfig {
  /// The work folder (created; a folder dvs did not make must be empty). Kept afterwards: the
  /// caller removes it (remove_out_of_core_work) once the output is written.
  std::string work_dir;
  index_t chunk_points = index_t{1} << 20;              ///< points per read
  std::size_t spill_buffer_bytes = std::size_t{64} << 20;  ///< tile records held before they are appended
  /// The most points a tile may hold (0: any): a tile and its margin are classified in memory, so
  /// this is what bounds memory beside the spill buffer. A fuller tile stops the run after the
  /// spill with an error that asks for a smaller tile.
  index_t max_tile_points = 0;
  /// Whatever else the work depends on (e.g. the checkpoint's name, size and time): a folder left
  /// by a run with other settings or another key is cleared, not resumed.
  std::string job_key;
  ReadOptions read;
};

/// Where classify_out_of_core()'s wall time went, in seconds.
struct OutOfCoreTimings {
  double reading = 0.0;   ///< the summary pass over the input
  double spilling = 0.0;  ///< the second pass, points appended to their tiles' files
  double loading = 0.0;   ///< tiles and their neighbours read back, previous results with them
  double merging = 0.0;   ///< the last results put in point order
  double total = 0.0;
  ClassifyTimings classify;  ///< inside the passes, as classify_cloud() counts them
};

/// What classify_out_of_core() did.
struct OutOfCoreResult {
  index_t points = 0;
  index_t centres = 0;          ///< classified in this run (tiles resumed from the folder not counted)
  index_t refined_centres = 0;  ///< of `centres`, those of the refine passes
  index_t refined_points = 0;   ///< labelled again by the refine passes in this run
  index_t tiles = 0;            ///< tiles holding points
  index_t largest_tile = 0;     ///< points of the fullest tile (its margin not counted): what sets memory
  index_t tile_passes = 0;      ///< tile-passes run by this worker in this run
  index_t resumed = 0;          ///< tile-passes found done in the work folder
  double tile_size = 0.0;       ///< the tile edge used (metres, a multiple of every cell)
  std::array<double, 3> offset{0.0, 0.0, 0.0};
  std::string results_path;     ///< per point in input order: int32 class, float confidence
  /// With adapt_prior_exponent: the cloud's estimated class priors, and the weights they gave.
  std::vector<double> adapted_priors, adapted_weights;
  OutOfCoreTimings timings;
};

/// Progress of classify_out_of_core(): a stage ("summary", "spill", "pass 1 of 3", with adapted
/// priors "priors" after the first pass, "merge") and its units done of total (bytes of the input
/// read; this worker's tiles in a pass or relabelled under the adapted priors; points merged).
using OutOfCoreProgress = std::function<void(const std::string& stage, index_t done, index_t total)>;

/// The classes and confidences of results.bin, read a range at a time.
class OutOfCoreResults {
 public:
  explicit OutOfCoreResults(const std::string& path) : in_(path, std::ios::binary), path_(path) {
    if (!in_) fail(path, "cannot open the results of an out-of-core classification");
  }
  /// Reads the results of points [first, first + classes.size()).
  void read(index_t first, std::span<std::int32_t> classes, std::span<float> confidence) {
    record_.resize(classes.size());
    in_.seekg(static_cast<std::streamoff>(first) * 8);
    in_.read(reinterpret_cast<char*>(record_.data()), static_cast<std::streamsize>(8 * record_.size()));
    if (!in_) fail(path_, "ends before point " + std::to_string(first + static_cast<index_t>(classes.size())));
    for (std::size_t i = 0; i < record_.size(); ++i) {
      classes[i] = record_[i].cls;
      confidence[i] = record_[i].confidence;
    }
  }

 private:
  struct Record {
    std::int32_t cls;
    float confidence;
  };
  std::ifstream in_;
  std::string path_;
  std::vector<Record> record_;
};

/// Removes a work folder classify_out_of_core() made (refuses one it did not: no `job.txt`).
DVS_INLINE void remove_out_of_core_work(const std::string& work_dir);

namespace detail {

/// One point in a tile's spill file.
struct SpillPoint {
  std::int64_t index;
  double x, y, z;
};
/// One point's result in a tile's pass file, in the order of the tile's spill file.
struct TileResult {
  std::int32_t cls;
  float confidence;
};

/// Which tiles exist, and the frame of their cells (the work folder's `tiles.txt`).
struct SpillIndex {
  index_t points = 0;
  std::array<double, 3> offset{0.0, 0.0, 0.0};
  double tile_um = 0.0;
  std::map<TileKey, index_t> counts;
};

DVS_INLINE std::string tile_name(const TileKey& key);
DVS_INLINE std::vector<SpillPoint> read_spill(const std::string& work, const TileKey& key);
template <class T>
std::vector<T> read_records(const std::string& path, std::size_t expected) {
  std::vector<T> out(expected);
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open a file of the out-of-core work folder");
  in.read(reinterpret_cast<char*>(out.data()), static_cast<std::streamsize>(sizeof(T) * expected));
  if (!in || in.peek() != std::char_traits<char>::eof())
    fail(path, "does not hold the " + std::to_string(expected) + " records expected (the work folder is damaged; remove it)");
  return out;
}
DVS_INLINE void write_spill_index(const std::string& work, const SpillIndex& index);
DVS_INLINE SpillIndex read_spill_index(const std::string& work);
/// The smallest multiple of every cell (micrometres) at least `tile_size`; throws beyond 1000 m.
DVS_INLINE double aligned_tile_micrometres(double tile_size, const std::vector<double>& cells);
/// Prepares the work folder for `job`: resumes one with the same job.txt, clears one of another
/// job, refuses a non-empty folder without job.txt.
DVS_INLINE bool prepare_work_dir(const std::string& work, const std::string& job);
DVS_INLINE SpillIndex spill_points(const std::string& input, const OutOfCoreConfig& ooc, double tile_um,
                                   const OutOfCoreProgress& progress, OutOfCoreTimings& timings);
/// Tiles of `counts` worker `rank` of `workers` sweeps (tiles_of_worker's deal, by points).
DVS_INLINE std::vector<TileKey> tiles_by_points(const std::map<TileKey, index_t>& counts, int rank, int workers);
DVS_INLINE void merge_results(const std::string& work, const SpillIndex& index, int last_pass, const OutOfCoreProgress& progress);

/// A tile's coarse centres under adaptation (pass0/TILE.prob): for each of the tile's own points
/// (spill order) the centre that labels it, then each centre's class probabilities.
struct TileProbabilities {
  std::vector<std::int32_t> centre_of_point;
  std::vector<float> probabilities;  ///< centres x classes
};
DVS_INLINE void write_tile_probabilities(const std::string& path, std::span<const index_t> centre_of_point,
                                         std::span<const float> probabilities);
DVS_INLINE TileProbabilities read_tile_probabilities(const std::string& path, std::size_t points, index_t classes);
/// The EM over every tile's coarse centres (as classify_cloud() runs it over the cloud's), written
/// to WORK/adapted.txt: the priors, then the weights pi^exponent.
DVS_INLINE void adapt_tile_priors(const std::string& work, const SpillIndex& index, index_t classes, double exponent);
DVS_INLINE void read_adapted_priors(const std::string& work, index_t classes, std::vector<double>& priors,
                                    std::vector<double>& weights);

inline void wait_for_all(const BatchReduction* across) {
  if (across == nullptr) return;
  double token = 0.0;
  across->sum(std::span<double>(&token, 1));
}

/// A tile's xy square grown by `band` micrometres on every side, in exact micrometres from the offset.
struct TileBox {
  double low_x, high_x, low_y, high_y;
  TileBox(const TileKey& key, const SpillIndex& index, double band)
      : low_x(static_cast<double>(key.first) * index.tile_um - band), high_x(low_x + index.tile_um + 2 * band),
        low_y(static_cast<double>(key.second) * index.tile_um - band), high_y(low_y + index.tile_um + 2 * band) {}
  bool holds(const SpillPoint& p, const SpillIndex& index) const {
    const double ux = MicrometreGrid::micrometres(p.x - index.offset[0], p.index, "classify_out_of_core");
    const double uy = MicrometreGrid::micrometres(p.y - index.offset[1], p.index, "classify_out_of_core");
    return ux >= low_x && ux < high_x && uy >= low_y && uy < high_y;
  }
};

/// A tile's region: its own points (first, `own` of them, in index order) and the neighbours'
/// points within `band` micrometres of it; for each, the previous pass's result when asked.
struct TileRegion {
  std::vector<SpillPoint> points;
  std::vector<TileResult> previous;
  std::size_t own = 0;
};

DVS_INLINE TileRegion load_tile_region(const std::string& work, const SpillIndex& index, const TileKey& key, double band_um,
                                       int previous_pass);

}  // namespace detail

/// Classifies every point of the file `input` through the work folder (see the file comment):
/// the labels equal classify_cloud()'s on the whole cloud with the same settings and the tile size
/// returned (tested). `config.tile_size` 0 is taken as 40 m. Throws dvs::error for settings
/// classify_cloud() refuses, for keep_probabilities, and for a file that cannot be read in chunks.
template <class Arch>
OutOfCoreResult classify_out_of_core(Network<Arch>& net, const std::string& input, const ClassifyConfig& config,
                                     const OutOfCoreConfig& ooc, const OutOfCoreProgress& progress = {}) {
  namespace fs = std::filesystem;
  const auto started = std::chrono::steady_clock::now();
  OutOfCoreResult result;
  OutOfCoreTimings& timings = result.timings;
  if (config.keep_probabilities) fail("classify_out_of_core", "keep_probabilities is not supported out of core");
  if (ooc.work_dir.empty()) fail("classify_out_of_core", "no work folder given");
  std::string why;
  if (!CloudChunkReader::supports(input, &why, ooc.read))
    fail(input, "cannot be classified out of core: " + why + " (classify it in memory, or convert it to LAS or binary PLY)");
  const std::vector<GridView> views = detail::check_classify_config(net, config);
  const ModelInfo& info = net.info();
  const double cell = detail::centre_cell(info, config);
  std::vector<double> cells{cell};
  cells.insert(cells.end(), config.refine_cells.begin(), config.refine_cells.end());
  const double tile_um = detail::aligned_tile_micrometres(config.tile_size > 0.0 ? config.tile_size : 40.0, cells);
  result.tile_size = tile_um / MicrometreGrid::micrometres_per_metre;
  const double margin = std::max(classify_margin(info.voxel_sizes, info.grid_size, config.input_cell), cell);
  const double margin_um = std::ceil(margin * MicrometreGrid::micrometres_per_metre);

  // The job: whatever changes the results.
  std::ostringstream job;
  job.precision(17);
  std::error_code ec;
  job << "dvs out-of-core classification\ninput " << fs::absolute(input).string() << "\nbytes " << fs::file_size(input, ec)
      << "\nmodified " << static_cast<long long>(fs::last_write_time(input, ec).time_since_epoch().count()) << "\nmodel "
      << info.model_type << " " << ooc.job_key << "\ntile_um " << tile_um << "\ncells";
  for (const double c : cells) job << " " << c;
  job << "\ninput_cell " << config.input_cell << "\nviews " << config.views << "\nlabel_field " << ooc.read.label_field << "\ncolumns " << ooc.read.columns
      << "\ndelimiter " << static_cast<int>(ooc.read.delimiter)
      << "\nclass_weights";
  for (const double w : config.class_weights) job << " " << w;
  job << "\nadapt " << config.adapt_prior_exponent << "\n";

  const BatchReduction* across = config.across != nullptr && config.across->workers() > 1 ? config.across : nullptr;
  const bool leader = across == nullptr || across->rank() == 0;
  const std::string work = ooc.work_dir;
  if (leader) detail::prepare_work_dir(work, job.str());
  detail::wait_for_all(across);
  if (leader && !fs::exists(fs::path(work) / "tiles.txt"))
    detail::spill_points(input, ooc, tile_um, progress, timings);
  detail::wait_for_all(across);
  const detail::SpillIndex index = detail::read_spill_index(work);
  result.points = index.points;
  result.offset = index.offset;
  result.tiles = static_cast<index_t>(index.counts.size());
  for (const auto& tile : index.counts) result.largest_tile = std::max(result.largest_tile, tile.second);
  if (ooc.max_tile_points > 0 && result.largest_tile > ooc.max_tile_points)
    fail(input, "its fullest tile of " + std::to_string(result.tile_size) + " m holds " + std::to_string(result.largest_tile) +
                    " points, more than the " + std::to_string(ooc.max_tile_points) +
                    " the memory limit allows; classify it with a smaller tile size");

  ClassifyConfig local = config;  // each tile is one region: no tiling, no dealing inside it
  local.across = nullptr;
  const bool adapt = config.adapt_prior_exponent >= 0.0;
  local.adapt_prior_exponent = -1.0;
  local.keep_probabilities = adapt;  // the coarse pass's, for the EM; the refine passes take its weights
  const index_t num_classes = net.num_classes();
  const detail::Tiling one_tile;
  const int passes = 1 + static_cast<int>(config.refine_cells.size());
  const std::vector<detail::TileKey> mine =
      detail::tiles_by_points(index.counts, across != nullptr ? across->rank() : 0, across != nullptr ? across->workers() : 1);
  for (int pass = 0; pass < passes; ++pass) {
    const fs::path pass_dir = fs::path(work) / ("pass" + std::to_string(pass));
    if (leader) fs::create_directories(pass_dir);
    detail::wait_for_all(across);
    const double r = pass == 0 ? cell : config.refine_cells[static_cast<std::size_t>(pass - 1)];
    const double r_um = MicrometreGrid(r, "classify_out_of_core").cell();
    const std::string stage = "pass " + std::to_string(pass + 1) + " of " + std::to_string(passes);
    index_t done = 0;
    for (const detail::TileKey& key : mine) {
      if (progress) progress(stage, done, static_cast<index_t>(mine.size()));
      ++done;
      const std::string out_path = (pass_dir / (detail::tile_name(key) + ".res")).string();
      const bool probabilities_out = adapt && pass == 0;
      const std::string prob_path = (pass_dir / (detail::tile_name(key) + ".prob")).string();
      if (fs::exists(out_path) || (probabilities_out && fs::exists(prob_path))) {
        ++result.resumed;
        continue;
      }
      std::optional<ScopedSeconds> timer(std::in_place, timings.loading);
      const detail::TileRegion region = detail::load_tile_region(work, index, key, margin_um, pass - 1);
      // The region as one cloud in increasing index (ties of every subsample as in one pass).
      std::vector<std::size_t> order(region.points.size());
      std::iota(order.begin(), order.end(), std::size_t{0});
      std::sort(order.begin(), order.end(),
                [&](std::size_t a, std::size_t b) { return region.points[a].index < region.points[b].index; });
      PointCloud cloud;
      cloud.offset = index.offset;
      cloud.reserve(static_cast<index_t>(order.size()));
      std::vector<index_t> at(region.points.size());  // region position -> cloud position
      for (std::size_t k = 0; k < order.size(); ++k) {
        const detail::SpillPoint& p = region.points[order[k]];
        cloud.push_back(p.x, p.y, p.z);
        at[order[k]] = static_cast<index_t>(k);
      }
      PointCloud own;  // the tile's points, in index order (as spilled)
      own.offset = index.offset;
      own.reserve(static_cast<index_t>(region.own));
      for (std::size_t j = 0; j < region.own; ++j) own.push_back(region.points[j].x, region.points[j].y, region.points[j].z);
      timer.reset();

      std::vector<detail::TileResult> results(region.own);
      std::vector<index_t> targets;  // own positions relabelled this pass
      std::vector<index_t> centre_of_target;
      std::vector<index_t> centres;  // cloud positions
      if (pass == 0) {
        const ScopedSeconds subsampling(timings.classify.subsampling);
        const Subsample s = subsample(own, cell);
        for (const index_t k : s.kept) centres.push_back(at[static_cast<std::size_t>(k)]);
        targets.resize(region.own);
        std::iota(targets.begin(), targets.end(), index_t{0});
        centre_of_target = s.representative;
      } else {
        std::copy_n(region.previous.begin(), region.own, results.begin());
        // The tile's points and the neighbours' within one refine cell: every cell around a cell of the tile.
        std::optional<ScopedSeconds> marking(std::in_place, timings.classify.boundaries);
        const detail::TileBox box(key, index, r_um);
        PointCloud band = own;
        std::vector<std::int32_t> band_classes;
        for (std::size_t j = 0; j < region.own; ++j) band_classes.push_back(region.previous[j].cls);
        for (std::size_t j = region.own; j < region.points.size(); ++j) {
          const detail::SpillPoint& p = region.points[j];
          if (!box.holds(p, index)) continue;
          band.push_back(p.x, p.y, p.z);
          band_classes.push_back(region.previous[j].cls);
        }
        const std::vector<std::uint8_t> near = class_boundary_points(band, band_classes, r);
        for (std::size_t j = 0; j < region.own; ++j)
          if (near[j] != 0) targets.push_back(static_cast<index_t>(j));
        marking.reset();
        if (!targets.empty()) {
          const ScopedSeconds subsampling(timings.classify.subsampling);
          const Subsample fine = subsample(detail::coordinates_of(own, targets), r);
          for (const index_t k : fine.kept) centres.push_back(at[static_cast<std::size_t>(targets[static_cast<std::size_t>(k)])]);
          centre_of_target = fine.representative;
        }
      }
      std::vector<float> found_probabilities;
      if (!centres.empty()) {
        detail::CentreResults found =
            detail::classify_centres(net, cloud, one_tile, centres, local, views, {}, {}, timings.classify);
        found_probabilities = std::move(found.probabilities);
        const ScopedSeconds transferring(timings.classify.transfer);
        // Under adaptation the coarse classes wait for the weights (below): nothing to transfer yet.
        for (std::size_t q = 0; q < (probabilities_out ? 0 : targets.size()); ++q) {
          const auto c = static_cast<std::size_t>(centre_of_target[q]);
          results[static_cast<std::size_t>(targets[q])] = {found.classes[c], found.confidence[c]};
        }
      }
      result.centres += static_cast<index_t>(centres.size());
      if (pass > 0) {
        result.refined_centres += static_cast<index_t>(centres.size());
        result.refined_points += static_cast<index_t>(targets.size());
      }
      ++result.tile_passes;
      if (probabilities_out) {
        detail::write_tile_probabilities(prob_path, centre_of_target,
                                         centres.empty() ? std::span<const float>{} : std::span<const float>(found_probabilities));
        continue;
      }
      AtomicFile file(out_path);
      file.write(results.data(), results.size() * sizeof(detail::TileResult));
      file.commit();
    }
    if (progress) progress(stage, done, static_cast<index_t>(mine.size()));
    detail::wait_for_all(across);
    if (adapt && pass == 0) {
      if (leader && !fs::exists(fs::path(work) / "adapted.txt"))
        detail::adapt_tile_priors(work, index, num_classes, config.adapt_prior_exponent);
      detail::wait_for_all(across);
      detail::read_adapted_priors(work, num_classes, result.adapted_priors, result.adapted_weights);
      local.class_weights = result.adapted_weights;
      local.keep_probabilities = false;
      // Each tile's coarse classes under the weights, as classify_cloud() relabels its coarse centres.
      index_t relabelled = 0;
      for (const detail::TileKey& key : mine) {
        if (progress) progress("priors", relabelled, static_cast<index_t>(mine.size()));
        ++relabelled;
        const std::string out_path = (pass_dir / (detail::tile_name(key) + ".res")).string();
        if (fs::exists(out_path)) continue;
        const auto own = static_cast<std::size_t>(index.counts.at(key));
        const detail::TileProbabilities tile =
            detail::read_tile_probabilities((pass_dir / (detail::tile_name(key) + ".prob")).string(), own, num_classes);
        // One choice per centre, then each point takes its centre's (as transfer_labels does).
        const std::size_t row = static_cast<std::size_t>(num_classes);
        std::vector<detail::TileResult> of_centre(tile.probabilities.size() / row);
        for (std::size_t k = 0; k < of_centre.size(); ++k) {
          const WeightedChoice choice = apply_class_weights(tile.probabilities.data() + k * row, result.adapted_weights);
          of_centre[k] = {choice.best, choice.confidence};
        }
        std::vector<detail::TileResult> results(own);
        for (std::size_t j = 0; j < own; ++j) results[j] = of_centre[static_cast<std::size_t>(tile.centre_of_point[j])];
        AtomicFile file(out_path);
        file.write(results.data(), results.size() * sizeof(detail::TileResult));
        file.commit();
      }
      if (progress) progress("priors", relabelled, static_cast<index_t>(mine.size()));
      detail::wait_for_all(across);
    }
  }
  const std::string results_path = (fs::path(work) / "results.bin").string();
  if (leader && !fs::exists(results_path)) {
    const ScopedSeconds merging(timings.merging);
    detail::merge_results(work, index, passes - 1, progress);
  }
  detail::wait_for_all(across);
  result.results_path = results_path;
  timings.total = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

#if DVS_BODIES
DVS_INLINE void remove_out_of_core_work(const std::string& work_dir) {
  namespace fs = std::filesystem;
  if (!fs::exists(work_dir)) return;
  if (!fs::exists(fs::path(work_dir) / "job.txt"))
    fail(work_dir, "is not an out-of-core work folder of dvs (no job.txt); not removed");
  fs::remove_all(work_dir);
}

namespace detail {

DVS_INLINE std::string tile_name(const TileKey& key) {
  return "tile_" + std::to_string(key.first) + "_" + std::to_string(key.second);
}

DVS_INLINE std::vector<SpillPoint> read_spill(const std::string& work, const TileKey& key) {
  const std::string path = (std::filesystem::path(work) / "tiles" / (tile_name(key) + ".pts")).string();
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(path, ec);
  if (ec || bytes % sizeof(SpillPoint) != 0) fail(path, "is missing or damaged (the work folder is damaged; remove it)");
  return read_records<SpillPoint>(path, bytes / sizeof(SpillPoint));
}

DVS_INLINE void write_spill_index(const std::string& work, const SpillIndex& index) {
  std::ostringstream text;
  text.precision(17);
  text << index.points << " " << index.offset[0] << " " << index.offset[1] << " " << index.offset[2] << " " << index.tile_um
       << "\n";
  for (const auto& [key, count] : index.counts) text << key.first << " " << key.second << " " << count << "\n";
  AtomicFile file((std::filesystem::path(work) / "tiles.txt").string());
  file.write(text.str());
  file.commit();
}

DVS_INLINE SpillIndex read_spill_index(const std::string& work) {
  const std::string path = (std::filesystem::path(work) / "tiles.txt").string();
  std::ifstream in(path);
  SpillIndex index;
  if (!(in >> index.points >> index.offset[0] >> index.offset[1] >> index.offset[2] >> index.tile_um))
    fail(path, "cannot be read (the work folder is damaged; remove it)");
  TileKey key;
  index_t count = 0, total = 0;
  while (in >> key.first >> key.second >> count) {
    index.counts[key] = count;
    total += count;
  }
  if (total != index.points) fail(path, "lists " + std::to_string(total) + " points in its tiles for " + std::to_string(index.points));
  return index;
}

DVS_INLINE double aligned_tile_micrometres(double tile_size, const std::vector<double>& cells) {
  std::int64_t lcm = 1;
  for (const double c : cells) {
    lcm = std::lcm(lcm, static_cast<std::int64_t>(MicrometreGrid(c, "classify_out_of_core").cell()));
    if (lcm > 1'000'000'000) fail("classify_out_of_core", "no tile edge up to 1000 m is a multiple of every cell; choose rounder cells");
  }
  const double wanted = std::nearbyint(tile_size * MicrometreGrid::micrometres_per_metre);
  const double tile = std::max(1.0, std::ceil(wanted / static_cast<double>(lcm))) * static_cast<double>(lcm);
  if (tile > 1e9) fail("classify_out_of_core", "the tile edge " + std::to_string(tile / 1e6) + " m exceeds 1000 m");
  return tile;
}

DVS_INLINE bool prepare_work_dir(const std::string& work, const std::string& job) {
  namespace fs = std::filesystem;
  const fs::path marker = fs::path(work) / "job.txt";
  if (fs::exists(marker)) {
    std::ifstream in(marker);
    const std::string old((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (old == job) return true;
    fs::remove_all(work);
  } else if (fs::exists(work) && !fs::is_empty(work)) {
    fail(work, "is not empty and is not an out-of-core work folder of dvs (no job.txt); choose another work folder");
  }
  fs::create_directories(fs::path(work) / "tiles");
  AtomicFile file(marker.string());
  file.write(job);
  file.commit();
  return false;
}

DVS_INLINE SpillIndex spill_points(const std::string& input, const OutOfCoreConfig& ooc, double tile_um,
                                   const OutOfCoreProgress& progress, OutOfCoreTimings& timings) {
  namespace fs = std::filesystem;
  SpillIndex index;
  index.tile_um = tile_um;
  PointCloud chunk;
  const index_t chunk_points = std::max<index_t>(ooc.chunk_points, 1);
  {
    const ScopedSeconds reading(timings.reading);
    CloudChunkReader reader = CloudChunkReader::open(input, ooc.read);
    std::array<double, 3> low{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                              std::numeric_limits<double>::infinity()};
    while (reader.read(chunk, chunk_points) > 0) {
      for (std::size_t i = 0; i < chunk.x.size(); ++i) {
        low[0] = std::min(low[0], chunk.x[i]);
        low[1] = std::min(low[1], chunk.y[i]);
        low[2] = std::min(low[2], chunk.z[i]);
      }
      if (progress) progress("summary", static_cast<index_t>(reader.bytes_read()), static_cast<index_t>(reader.bytes()));
    }
    index.points = reader.position();
    if (index.points == 0) fail(input, "has no point");
    for (int a = 0; a < 3; ++a) index.offset[static_cast<std::size_t>(a)] = std::floor(low[static_cast<std::size_t>(a)]);
  }
  const ScopedSeconds spilling(timings.spilling);
  const MicrometreGrid tiles(tile_um / MicrometreGrid::micrometres_per_metre, "classify_out_of_core");
  const fs::path folder = fs::path(ooc.work_dir) / "tiles";
  std::map<TileKey, std::vector<SpillPoint>> pending;
  std::size_t held = 0;
  const auto flush = [&] {
    for (auto& [key, records] : pending) {
      if (records.empty()) continue;
      const std::string path = (folder / (tile_name(key) + ".pts")).string();
      std::FILE* f = std::fopen(path.c_str(), "ab");
      if (f == nullptr) fail(path, std::string("cannot append: ") + std::strerror(errno));
      const std::size_t wrote = std::fwrite(records.data(), sizeof(SpillPoint), records.size(), f);
      if (std::fclose(f) != 0 || wrote != records.size()) fail(path, "cannot append (is the disk full?)");
      records.clear();
      records.shrink_to_fit();
    }
    held = 0;
  };
  // A spill started before (and killed) left partial tile files: start them again.
  fs::remove_all(folder);
  fs::create_directories(folder);
  CloudChunkReader reader = CloudChunkReader::open(input, ooc.read);
  index_t first = 0;
  while (const index_t n = reader.read(chunk, chunk_points)) {
    for (index_t i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      const index_t point = first + i;
      const double ux = MicrometreGrid::micrometres(chunk.x[k] - index.offset[0], point, "classify_out_of_core");
      const double uy = MicrometreGrid::micrometres(chunk.y[k] - index.offset[1], point, "classify_out_of_core");
      MicrometreGrid::micrometres(chunk.z[k] - index.offset[2], point, "classify_out_of_core");
      const TileKey key{tiles.cell_of(ux, point, "classify_out_of_core"), tiles.cell_of(uy, point, "classify_out_of_core")};
      pending[key].push_back({point, chunk.x[k], chunk.y[k], chunk.z[k]});
      ++index.counts[key];
    }
    first += n;
    held += static_cast<std::size_t>(n) * sizeof(SpillPoint);
    if (held >= ooc.spill_buffer_bytes) flush();
    if (progress) progress("spill", static_cast<index_t>(reader.bytes_read()), static_cast<index_t>(reader.bytes()));
  }
  flush();
  pending.clear();
#if defined(__GLIBC__)
  ::malloc_trim(0);  // the spill buffer's pages back to the system: the passes need none of them
#endif
  write_spill_index(ooc.work_dir, index);
  return index;
}

DVS_INLINE std::vector<TileKey> tiles_by_points(const std::map<TileKey, index_t>& counts, int rank, int workers) {
  std::vector<std::pair<index_t, TileKey>> by_size;
  for (const auto& [key, count] : counts) by_size.emplace_back(count, key);
  return deal_tiles(by_size, rank, workers);
}

DVS_INLINE TileRegion load_tile_region(const std::string& work, const SpillIndex& index, const TileKey& key, double band_um,
                                       int previous_pass) {
  namespace fs = std::filesystem;
  TileRegion region;
  const auto previous_of = [&](const TileKey& k, std::size_t count) {
    return read_records<TileResult>(
        (fs::path(work) / ("pass" + std::to_string(previous_pass)) / (tile_name(k) + ".res")).string(), count);
  };
  region.points = read_spill(work, key);
  region.own = region.points.size();
  if (previous_pass >= 0) region.previous = previous_of(key, region.own);
  const auto reach = static_cast<std::int64_t>(std::ceil(band_um / index.tile_um));
  const TileBox box(key, index, band_um);
  for (std::int64_t ix = key.first - reach; ix <= key.first + reach; ++ix)
    for (std::int64_t iy = key.second - reach; iy <= key.second + reach; ++iy) {
      const TileKey other{ix, iy};
      if (other == key || !index.counts.contains(other)) continue;
      const std::vector<SpillPoint> points = read_spill(work, other);
      std::vector<TileResult> previous;
      if (previous_pass >= 0) previous = previous_of(other, points.size());
      for (std::size_t j = 0; j < points.size(); ++j) {
        const SpillPoint& p = points[j];
        if (!box.holds(p, index)) continue;
        region.points.push_back(p);
        if (previous_pass >= 0) region.previous.push_back(previous[j]);
      }
    }
  return region;
}

DVS_INLINE void merge_results(const std::string& work, const SpillIndex& index, int last_pass, const OutOfCoreProgress& progress) {
  namespace fs = std::filesystem;
  const std::string path = (fs::path(work) / "results.bin").string();
  const std::string temp = path + ".part";
  const int fd = ::open(temp.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail(temp, std::string("cannot create: ") + std::strerror(errno));
  const auto bytes = static_cast<std::size_t>(index.points) * sizeof(TileResult);
  if (::ftruncate(fd, static_cast<off_t>(bytes)) != 0) {
    ::close(fd);
    fail(temp, "cannot be sized (is the disk full?)");
  }
  void* map = ::mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ::close(fd);
  if (map == MAP_FAILED) fail(temp, std::string("cannot be mapped: ") + std::strerror(errno));
  auto* out = static_cast<TileResult*>(map);
  // Written pages stay in the page cache; giving them back now and then keeps them out of the
  // resident set.
  std::size_t since_release = 0;
  index_t done = 0;
  try {
    for (const auto& [key, count] : index.counts) {
      const std::vector<SpillPoint> points = read_spill(work, key);
      const std::vector<TileResult> results = read_records<TileResult>(
          (fs::path(work) / ("pass" + std::to_string(last_pass)) / (tile_name(key) + ".res")).string(), points.size());
      for (std::size_t j = 0; j < points.size(); ++j) out[points[j].index] = results[j];
      since_release += points.size();
      done += static_cast<index_t>(points.size());
      if (since_release > (std::size_t{1} << 23)) {
        ::msync(map, bytes, MS_ASYNC);
        ::madvise(map, bytes, MADV_DONTNEED);
        since_release = 0;
      }
      if (progress) progress("merge", done, index.points);
    }
  } catch (...) {
    ::munmap(map, bytes);
    throw;
  }
  const bool synced = ::msync(map, bytes, MS_SYNC) == 0;
  ::munmap(map, bytes);
  if (!synced) fail(temp, "cannot be written (is the disk full?)");
  fs::rename(temp, path);
}

DVS_INLINE void write_tile_probabilities(const std::string& path, std::span<const index_t> centre_of_point,
                                         std::span<const float> probabilities) {
  std::vector<std::int32_t> centres(centre_of_point.begin(), centre_of_point.end());
  AtomicFile file(path);
  file.write(centres.data(), centres.size() * sizeof(std::int32_t));
  file.write(probabilities.data(), probabilities.size() * sizeof(float));
  file.commit();
}

DVS_INLINE TileProbabilities read_tile_probabilities(const std::string& path, std::size_t points, index_t classes) {
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(path, ec);
  const std::size_t row = sizeof(float) * static_cast<std::size_t>(classes);
  const std::size_t head = sizeof(std::int32_t) * points;
  if (ec || bytes < head || (bytes - head) % row != 0)
    fail(path, "is missing or damaged (the work folder is damaged; remove it)");
  TileProbabilities tile;
  tile.centre_of_point.resize(points);
  tile.probabilities.resize((bytes - head) / sizeof(float));
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(tile.centre_of_point.data()), static_cast<std::streamsize>(head));
  in.read(reinterpret_cast<char*>(tile.probabilities.data()), static_cast<std::streamsize>(bytes - head));
  if (!in) fail(path, "cannot be read (the work folder is damaged; remove it)");
  const auto centres = static_cast<std::int32_t>(tile.probabilities.size() / static_cast<std::size_t>(classes));
  for (const std::int32_t c : tile.centre_of_point)
    if (c < 0 || c >= centres) fail(path, "names a centre it does not hold (the work folder is damaged; remove it)");
  return tile;
}

DVS_INLINE void adapt_tile_priors(const std::string& work, const SpillIndex& index, index_t classes, double exponent) {
  namespace fs = std::filesystem;
  std::vector<float> probabilities;
  std::vector<double> points_of;
  for (const auto& [key, count] : index.counts) {
    const TileProbabilities tile =
        read_tile_probabilities((fs::path(work) / "pass0" / (tile_name(key) + ".prob")).string(), static_cast<std::size_t>(count), classes);
    const std::size_t first = points_of.size();
    points_of.resize(first + tile.probabilities.size() / static_cast<std::size_t>(classes), 0.0);
    for (const std::int32_t c : tile.centre_of_point) points_of[first + static_cast<std::size_t>(c)] += 1.0;
    probabilities.insert(probabilities.end(), tile.probabilities.begin(), tile.probabilities.end());
  }
  const std::vector<double> priors = adapt_priors(probabilities, classes, {}, points_of).priors;
  const std::vector<double> weights = prior_weights(priors, exponent);
  std::ostringstream text;
  text.precision(17);
  for (const std::vector<double>* row : {&priors, &weights}) {
    for (std::size_t c = 0; c < row->size(); ++c) text << (c == 0 ? "" : " ") << (*row)[c];
    text << "\n";
  }
  AtomicFile file((fs::path(work) / "adapted.txt").string());
  file.write(text.str());
  file.commit();
}

DVS_INLINE void read_adapted_priors(const std::string& work, index_t classes, std::vector<double>& priors,
                                    std::vector<double>& weights) {
  const std::string path = (std::filesystem::path(work) / "adapted.txt").string();
  std::ifstream in(path);
  priors.assign(static_cast<std::size_t>(classes), 0.0);
  weights.assign(static_cast<std::size_t>(classes), 0.0);
  for (double& p : priors) in >> p;
  for (double& w : weights) in >> w;
  if (!in) fail(path, "cannot be read (the work folder is damaged; remove it)");
}

}  // namespace detail
#endif  // DVS_BODIES

}  // namespace dvs

#pragma once
// Benchmark input: occupancy grids voxelized from the built-in synthetic street (2 cm subsampled),
// centred on random points, so the benchmarks see the sparsity of real street scans.
#include <vector>

#include "dvs/core/random.hpp"
#include "dvs/data/spatial_index.hpp"
#include "dvs/data/subsample.hpp"
#include "dvs/data/voxelizer.hpp"
#include "dvs/synth/synthesize_street.hpp"

namespace dvs::bench {

struct StreetGrids {
  std::vector<float> grids;  ///< scale-major [K][batch][32^3]
  double occupancy = 0.0;    ///< fraction of occupied voxels
};

inline StreetGrids street_grids(std::vector<float> voxel_sizes, index_t batch, std::uint64_t seed = 1) {
  static const PointCloud street = [] {
    PointCloud c = subsample_cloud(synthesize_street(StreetConfig::small()), 0.02);
    c.choose_offset();
    return c;
  }();
  static const SpatialIndex index(street.local_positions());
  VoxelizerConfig config;
  config.voxel_sizes = std::move(voxel_sizes);
  config.threads = 1;
  const Voxelizer voxelizer(index, config);
  Rng rng(seed);
  std::vector<index_t> centres(static_cast<std::size_t>(batch));
  for (auto& c : centres) c = static_cast<index_t>(rng.below(static_cast<std::uint64_t>(street.size())));
  StreetGrids out;
  out.grids.resize(static_cast<std::size_t>(voxelizer.output_size(batch)));
  voxelizer.voxelize(centres, out.grids);
  double occupied = 0.0;
  for (float v : out.grids) occupied += v;
  out.occupancy = occupied / static_cast<double>(out.grids.size());
  return out;
}

}  // namespace dvs::bench

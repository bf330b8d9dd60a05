#pragma once
/// \file
/// CompactActivations: layer outputs kept for the backward pass as their active voxels only.
///
/// Under an activity mask (kernels/activity.hpp) every inactive voxel of a sample holds the same
/// row of channel values, its background. A map is then stored as one background row per sample
/// plus the rows of its active voxels, and loaded back into the dense layout bit for bit. Below
/// the first pooling of an occupancy-grid network a fifth to a half of the voxels are active, so
/// this keeps a fraction of the map (Sequential, Run::recompute). Without a mask every row is
/// stored. The buffers grow to the largest batch seen and are reused: a training step allocates
/// nothing once the first steps have run.
#include <algorithm>
#include <cstring>
#include <vector>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/assert.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/thread_pool.hpp"
#include "dvs/kernels/activity.hpp"

namespace dvs {

class CompactActivations {
 public:
  /// Keeps `batch` samples of `voxels` x `channels` (per-sample NDHWC) under `key`: each
  /// sample's active rows (mask set) and its background (the row of its first inactive voxel).
  /// mask null: every row, as it is.
  void store(index_t key, const float* y, index_t batch, index_t voxels, index_t channels,
             const kernels::mask_t* mask) {
    Entry& e = entry(key);
    e.first_row.assign(static_cast<std::size_t>(batch + 1), 0);
    e.background.assign(static_cast<std::size_t>(batch), -1);
    for (index_t n = 0; n < batch; ++n) {
      index_t active = voxels;
      if (mask != nullptr) {
        const kernels::mask_t* m = mask + n * voxels;
        active = static_cast<index_t>(std::count_if(m, m + voxels, [](kernels::mask_t b) { return b != 0; }));
        if (active < voxels) e.background[static_cast<std::size_t>(n)] = kernels::first_inactive(m, voxels);
      }
      // One row for the background, then the active rows.
      e.first_row[static_cast<std::size_t>(n + 1)] = e.first_row[static_cast<std::size_t>(n)] + 1 + active;
    }
    const index_t floats = e.first_row.back() * channels;
    if (floats > e.values.size()) e.values.resize(floats);
    float* out = e.values.data();
    parallel_for(batch, [&](index_t first, index_t last, int) {
      for (index_t n = first; n < last; ++n) {
        const float* yn = y + n * voxels * channels;
        float* row = out + e.first_row[static_cast<std::size_t>(n)] * channels;
        const index_t bg = e.background[static_cast<std::size_t>(n)];
        if (bg >= 0) std::memcpy(row, yn + bg * channels, static_cast<std::size_t>(channels) * sizeof(float));
        row += channels;
        if (mask == nullptr) {
          std::memcpy(row, yn, static_cast<std::size_t>(voxels * channels) * sizeof(float));
          continue;
        }
        const kernels::mask_t* m = mask + n * voxels;
        for (index_t v = 0; v < voxels; ++v)
          if (m[v] != 0) {
            std::memcpy(row, yn + v * channels, static_cast<std::size_t>(channels) * sizeof(float));
            row += channels;
          }
      }
    });
  }

  /// Writes the dense map kept under `key` into y; `mask` is the one given to store().
  void load(index_t key, float* y, index_t batch, index_t voxels, index_t channels, const kernels::mask_t* mask) const {
    const Entry& e = entries_[static_cast<std::size_t>(key)];
    DVS_ASSERT(static_cast<index_t>(e.first_row.size()) == batch + 1);
    const float* in = e.values.data();
    parallel_for(batch, [&](index_t first, index_t last, int) {
      for (index_t n = first; n < last; ++n) {
        float* yn = y + n * voxels * channels;
        const float* background = in + e.first_row[static_cast<std::size_t>(n)] * channels;
        const float* row = background + channels;
        if (mask == nullptr) {
          std::memcpy(yn, row, static_cast<std::size_t>(voxels * channels) * sizeof(float));
          continue;
        }
        const kernels::mask_t* m = mask + n * voxels;
        for (index_t v = 0; v < voxels; ++v) {
          const bool active = m[v] != 0;
          std::memcpy(yn + v * channels, active ? row : background, static_cast<std::size_t>(channels) * sizeof(float));
          if (active) row += channels;
        }
      }
    });
  }

  /// Bytes held (the buffers' sizes, which only grow).
  index_t bytes() const {
    index_t total = 0;
    for (const Entry& e : entries_) total += e.values.size() * static_cast<index_t>(sizeof(float));
    return total;
  }

 private:
  struct Entry {
    AlignedBuffer<float> values;
    std::vector<index_t> first_row;   ///< [batch + 1]: where each sample's rows start
    std::vector<index_t> background;  ///< each sample's first inactive voxel, -1 if none
  };
  Entry& entry(index_t key) {
    if (key >= static_cast<index_t>(entries_.size())) entries_.resize(static_cast<std::size_t>(key + 1));
    return entries_[static_cast<std::size_t>(key)];
  }
  std::vector<Entry> entries_;
};

}  // namespace dvs

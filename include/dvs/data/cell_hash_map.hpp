#pragma once
/// \file
/// CellHashMap: integer 3-D cell coordinates -> a dense slot number 0, 1, 2, ... in order of first
/// insertion. Open addressing with linear probing on a power-of-two table kept at most half full.
///
/// Subsampling and the spatial index both bucket millions of points by cell; std::unordered_map
/// allocates a node per cell and is several times slower for this.
#include <array>
#include <cstdint>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"

namespace dvs {

/// Cell coordinates are signed 32-bit per axis (|c| < 2^31 - 1): at 5 cm cells that spans far more
/// than the Earth, so clouds with sites hundreds of kilometres apart hash like any other.
inline constexpr std::int64_t cell_coordinate_limit = (std::int64_t{1} << 31) - 1;

class CellHashMap {
 public:
  /// `expected_cells` only sizes the first table; it grows as needed.
  explicit CellHashMap(index_t expected_cells = 16) { rehash(capacity_for(expected_cells)); }

  /// Slot of the cell, inserting it (with the next slot number) when new.
  /// Coordinates must satisfy |c| < cell_coordinate_limit (callers check; see in_range()).
  index_t insert(std::int64_t ix, std::int64_t iy, std::int64_t iz) {
    if (2 * (size_ + 1) > static_cast<index_t>(entries_.size())) rehash(2 * entries_.size());
    const Entry key = pack(ix, iy, iz);
    std::size_t pos = hash(key) & mask_;
    while (true) {
      Entry& e = entries_[pos];
      if (e.slot < 0) {
        if (size_ >= max_cells) fail("CellHashMap", "more than 2^31 - 1 cells");
        e = key;
        e.slot = static_cast<std::int32_t>(size_);
        return size_++;
      }
      if (e.high == key.high && e.low == key.low) return e.slot;
      pos = (pos + 1) & mask_;
    }
  }

  /// Slot of the cell, or -1 when it holds no point.
  index_t find(std::int64_t ix, std::int64_t iy, std::int64_t iz) const {
    if (!in_range(ix) || !in_range(iy) || !in_range(iz)) return -1;
    const Entry key = pack(ix, iy, iz);
    std::size_t pos = hash(key) & mask_;
    while (true) {
      const Entry& e = entries_[pos];
      if (e.slot < 0) return -1;
      if (e.high == key.high && e.low == key.low) return e.slot;
      pos = (pos + 1) & mask_;
    }
  }

  /// Number of distinct cells inserted.
  index_t size() const { return size_; }

  static bool in_range(std::int64_t c) { return c > -cell_coordinate_limit && c < cell_coordinate_limit; }

 private:
  static constexpr index_t max_cells = 0x7FFFFFFF;

  /// One table entry, key and slot together (16 bytes: a probe touches one cache line): x and y
  /// in `high`, z in `low`, each biased to unsigned 32 bits; slot -1 marks an empty entry.
  struct Entry {
    std::uint64_t high = 0;
    std::uint32_t low = 0;
    std::int32_t slot = -1;
  };

  static Entry pack(std::int64_t ix, std::int64_t iy, std::int64_t iz) {
    constexpr std::uint64_t bias = std::uint64_t{1} << 31;
    constexpr std::uint64_t bits = 0xFFFFFFFFu;
    return {((static_cast<std::uint64_t>(ix) + bias) & bits) << 32 | ((static_cast<std::uint64_t>(iy) + bias) & bits),
            static_cast<std::uint32_t>((static_cast<std::uint64_t>(iz) + bias) & bits), -1};
  }
  static std::uint64_t hash(const Entry& k) {
    std::uint64_t key = k.high ^ (static_cast<std::uint64_t>(k.low) * 0x9E3779B97F4A7C15ULL);
    key ^= key >> 31;
    key *= 0x7FB5D329728EA185ULL;
    key ^= key >> 27;
    key *= 0x81DADEF4BC2DD44DULL;
    return key ^ (key >> 33);
  }
  static std::size_t capacity_for(index_t cells) {
    std::size_t capacity = 16;
    while (capacity < 2 * static_cast<std::size_t>(cells > 0 ? cells : 1)) capacity *= 2;
    return capacity;
  }
  void rehash(std::size_t capacity) {
    std::vector<Entry> old(capacity);
    old.swap(entries_);
    mask_ = capacity - 1;
    for (const Entry& e : old) {
      if (e.slot < 0) continue;
      std::size_t pos = hash(e) & mask_;
      while (entries_[pos].slot >= 0) pos = (pos + 1) & mask_;
      entries_[pos] = e;
    }
  }

  std::vector<Entry> entries_;
  std::size_t mask_ = 0;
  index_t size_ = 0;
};

}  // namespace dvs

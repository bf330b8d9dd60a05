#pragma once
/// \file
/// SpatialIndex: neighbourhood queries over the float local positions of a cloud.
///
/// - Cube queries ("every point p with |p - c|_inf <= h", bounds inclusive) run on a hashed uniform
///   grid: points are stored grouped by cell; a cell whose bounding box lies inside the cube is
///   copied without a test, only the others are tested point by point. Cost ~ (cells touched + points returned).
/// - k nearest neighbours and the nearest point run on a nanoflann k-d tree (built on first use,
///   thread-safe), which beats a grid ring search when the distance to the neighbours is unknown.
/// Positions are interleaved x0 y0 z0 x1 ... (PointCloud::local_positions()). Returned indices are
/// positions in that array. Every query is const and may run from many threads at once.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <nanoflann.hpp>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/cell_hash_map.hpp"

namespace dvs {

class SpatialIndex {
 public:
  using Point = std::array<float, 3>;

  /// Indexes `xyz` (3 floats per point, copied). `cell_size` is the grid's cell edge in metres:
  /// about half the usual cube half-size is a good choice (see docs/data.md for measurements).
  explicit SpatialIndex(std::vector<float> xyz, float cell_size = 0.4f)
      : xyz_(std::move(xyz)), cell_size_(cell_size) {
    if (!(cell_size > 0.0f) || !std::isfinite(cell_size))
      fail("SpatialIndex", "cell size must be positive and finite, got " + std::to_string(cell_size));
    if (xyz_.size() % 3 != 0)
      fail("SpatialIndex", "positions must hold 3 floats per point, got " + std::to_string(xyz_.size()));
    if (xyz_.size() / 3 >= std::numeric_limits<std::uint32_t>::max())
      fail("SpatialIndex", "more than 2^32 - 1 points");
    build_grid();
  }

  index_t size() const { return static_cast<index_t>(xyz_.size() / 3); }
  float cell_size() const { return cell_size_; }
  /// The indexed positions, in the caller's order.
  std::span<const float> positions() const { return xyz_; }
  Point point(index_t i) const {
    const auto k = static_cast<std::size_t>(3 * i);
    return {xyz_[k], xyz_[k + 1], xyz_[k + 2]};
  }

  /// Calls visit(index, const float* position) for every point in the cube of half-size h around c
  /// (inclusive bounds), in the grid's storage order (grouped by cell, not by index).
  template <class Visit>
  void for_each_in_cube(const Point& c, float h, Visit&& visit) const {
    if (!(h >= 0.0f)) return;
    std::array<std::int64_t, 3> lo{}, hi{};
    double touched = 1.0;
    for (int a = 0; a < 3; ++a) {
      // The widening covers float rounding in the test |p - c| <= h near the cube's faces.
      const double margin = 1e-6 * (std::abs(static_cast<double>(c[a])) + static_cast<double>(h)) + 1e-30;
      lo[a] = cell_coordinate(static_cast<double>(c[a]) - h - margin);
      hi[a] = cell_coordinate(static_cast<double>(c[a]) + h + margin);
      touched *= static_cast<double>(hi[a] - lo[a] + 1);
    }
    const auto visit_cell = [&](index_t slot) {
      const index_t begin = cell_begin_[static_cast<std::size_t>(slot)];
      const index_t end = cell_begin_[static_cast<std::size_t>(slot) + 1];
      // fl(p - c) is monotone in p, so when both corners of the cell's bounding box pass the
      // test every point between them does: the whole run is copied untested.
      const auto& box = cell_box_[static_cast<std::size_t>(slot)];
      const bool inside = std::abs(box[0] - c[0]) <= h && std::abs(box[3] - c[0]) <= h &&
                          std::abs(box[1] - c[1]) <= h && std::abs(box[4] - c[1]) <= h &&
                          std::abs(box[2] - c[2]) <= h && std::abs(box[5] - c[2]) <= h;
      for (index_t j = begin; j < end; ++j) {
        const float* p = &sorted_xyz_[static_cast<std::size_t>(3 * j)];
        if (inside || (std::abs(p[0] - c[0]) <= h && std::abs(p[1] - c[1]) <= h && std::abs(p[2] - c[2]) <= h))
          visit(order_[static_cast<std::size_t>(j)], p);
      }
    };
    if (touched > static_cast<double>(cell_coords_.size())) {
      // A cube larger than the occupied region: walk the occupied cells instead of empty ones.
      for (std::size_t slot = 0; slot < cell_coords_.size(); ++slot) {
        const auto& cc = cell_coords_[slot];
        if (cc[0] >= lo[0] && cc[0] <= hi[0] && cc[1] >= lo[1] && cc[1] <= hi[1] && cc[2] >= lo[2] && cc[2] <= hi[2])
          visit_cell(static_cast<index_t>(slot));
      }
      return;
    }
    for (std::int64_t ix = lo[0]; ix <= hi[0]; ++ix)
      for (std::int64_t iy = lo[1]; iy <= hi[1]; ++iy)
        for (std::int64_t iz = lo[2]; iz <= hi[2]; ++iz) {
          const index_t slot = cells_.find(ix, iy, iz);
          if (slot >= 0) visit_cell(slot);
        }
  }

  /// Indices of the points in the cube of half-size h around c (inclusive bounds), in storage
  /// order; `out` is cleared first.
  void cube(const Point& c, float h, std::vector<index_t>& out) const {
    out.clear();
    for_each_in_cube(c, h, [&](index_t i, const float*) { out.push_back(i); });
  }
  std::vector<index_t> cube(const Point& c, float h) const {
    std::vector<index_t> out;
    cube(c, h, out);
    return out;
  }

  /// The k nearest points to c (fewer when the index holds fewer), nearest first, with their
  /// squared distances. Equal distances come in an unspecified order.
  void knn(const Point& c, index_t k, std::vector<index_t>& indices, std::vector<float>& distances2) const {
    indices.clear();
    distances2.clear();
    if (k <= 0 || size() == 0) return;
    const auto& tree = kd_tree();
    const auto want = static_cast<std::size_t>(std::min(k, size()));
    std::vector<std::uint32_t> found(want);
    distances2.resize(want);
    const std::size_t got = tree.knnSearch(c.data(), want, found.data(), distances2.data());
    distances2.resize(got);
    indices.assign(found.begin(), found.begin() + static_cast<std::ptrdiff_t>(got));
  }

  /// The nearest point to c (-1 for an empty index); its squared distance in *distance2 if given.
  index_t nearest(const Point& c, float* distance2 = nullptr) const {
    if (size() == 0) return -1;
    std::uint32_t index = 0;
    float d2 = 0.0f;
    kd_tree().knnSearch(c.data(), 1, &index, &d2);
    if (distance2 != nullptr) *distance2 = d2;
    return static_cast<index_t>(index);
  }

  /// Builds the k-d tree now (otherwise the first knn()/nearest() does).
  void prepare_knn() const { kd_tree(); }

 private:
  struct Adaptor {
    const std::vector<float>* xyz;
    std::size_t kdtree_get_point_count() const { return xyz->size() / 3; }
    float kdtree_get_pt(std::size_t i, std::size_t dim) const { return (*xyz)[3 * i + dim]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const { return false; }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3,
                                                   std::uint32_t>;

  std::int64_t cell_coordinate(double v) const {
    // Clamped so that far-away queries stay in the hashable range (they simply find nothing).
    const double c = std::floor(v / static_cast<double>(cell_size_));
    const double limit = static_cast<double>(cell_coordinate_limit - 1);
    return static_cast<std::int64_t>(std::clamp(std::isnan(c) ? 0.0 : c, -limit, limit));
  }

  void build_grid() {
    const index_t n = size();
    std::vector<index_t> slot_of(static_cast<std::size_t>(n));
    for (index_t i = 0; i < n; ++i) {
      std::array<std::int64_t, 3> cc{};
      for (int a = 0; a < 3; ++a) {
        const float v = xyz_[static_cast<std::size_t>(3 * i + a)];
        const double c = std::floor(static_cast<double>(v) / static_cast<double>(cell_size_));
        if (!(std::abs(c) < static_cast<double>(cell_coordinate_limit - 1)))
          fail("SpatialIndex", "point " + std::to_string(i) +
                                   " is not finite or lies more than 2^31 cells from the origin; "
                                   "index local coordinates or use larger cells");
        cc[a] = static_cast<std::int64_t>(c);
      }
      const index_t slot = cells_.insert(cc[0], cc[1], cc[2]);
      if (slot == static_cast<index_t>(cell_coords_.size())) cell_coords_.push_back(cc);
      slot_of[static_cast<std::size_t>(i)] = slot;
    }
    // Counting sort by cell: each cell's points become one contiguous run.
    cell_begin_.assign(cell_coords_.size() + 1, 0);
    for (const index_t s : slot_of) ++cell_begin_[static_cast<std::size_t>(s) + 1];
    for (std::size_t s = 0; s < cell_coords_.size(); ++s) cell_begin_[s + 1] += cell_begin_[s];
    std::vector<index_t> fill(cell_begin_.begin(), cell_begin_.end() - 1);
    constexpr float inf = std::numeric_limits<float>::infinity();
    cell_box_.assign(cell_coords_.size(), {inf, inf, inf, -inf, -inf, -inf});
    order_.resize(static_cast<std::size_t>(n));
    sorted_xyz_.resize(xyz_.size());
    for (index_t i = 0; i < n; ++i) {
      const index_t j = fill[static_cast<std::size_t>(slot_of[static_cast<std::size_t>(i)])]++;
      order_[static_cast<std::size_t>(j)] = i;
      auto& box = cell_box_[static_cast<std::size_t>(slot_of[static_cast<std::size_t>(i)])];
      for (int a = 0; a < 3; ++a) {
        const float v = xyz_[static_cast<std::size_t>(3 * i + a)];
        sorted_xyz_[static_cast<std::size_t>(3 * j + a)] = v;
        box[a] = std::min(box[a], v);
        box[a + 3] = std::max(box[a + 3], v);
      }
    }
  }

  const Tree& kd_tree() const {
    std::call_once(tree_once_->flag, [this] {
      tree_once_->adaptor.xyz = &xyz_;
      tree_once_->tree = std::make_unique<Tree>(3, tree_once_->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    });
    return *tree_once_->tree;
  }

  struct LazyTree {
    std::once_flag flag;
    Adaptor adaptor{nullptr};
    std::unique_ptr<Tree> tree;
  };

  std::vector<float> xyz_;
  float cell_size_;
  CellHashMap cells_;
  std::vector<std::array<std::int64_t, 3>> cell_coords_;  // per slot
  std::vector<std::array<float, 6>> cell_box_;             // per slot: min xyz, max xyz
  std::vector<index_t> cell_begin_;                        // per slot, + 1 sentinel
  std::vector<index_t> order_;                             // storage position -> point index
  std::vector<float> sorted_xyz_;                          // positions in storage order
  // Behind a pointer so that the index stays movable; the adaptor points at xyz_, so the tree is
  // dropped and rebuilt lazily after a move (see the move operations below).
  std::unique_ptr<LazyTree> tree_once_ = std::make_unique<LazyTree>();

 public:
  SpatialIndex(SpatialIndex&& other) noexcept
      : xyz_(std::move(other.xyz_)),
        cell_size_(other.cell_size_),
        cells_(std::move(other.cells_)),
        cell_coords_(std::move(other.cell_coords_)),
        cell_box_(std::move(other.cell_box_)),
        cell_begin_(std::move(other.cell_begin_)),
        order_(std::move(other.order_)),
        sorted_xyz_(std::move(other.sorted_xyz_)) {}
  SpatialIndex& operator=(SpatialIndex&& other) noexcept {
    xyz_ = std::move(other.xyz_);
    cell_size_ = other.cell_size_;
    cells_ = std::move(other.cells_);
    cell_coords_ = std::move(other.cell_coords_);
    cell_box_ = std::move(other.cell_box_);
    cell_begin_ = std::move(other.cell_begin_);
    order_ = std::move(other.order_);
    sorted_xyz_ = std::move(other.sorted_xyz_);
    tree_once_ = std::make_unique<LazyTree>();
    return *this;
  }
  SpatialIndex(const SpatialIndex&) = delete;
  SpatialIndex& operator=(const SpatialIndex&) = delete;
};

/// Reference for cube(): a scan over all points, indices ascending.
inline std::vector<index_t> cube_query_ref(std::span<const float> xyz, const std::array<float, 3>& c, float h) {
  std::vector<index_t> out;
  for (std::size_t i = 0; 3 * i + 2 < xyz.size(); ++i)
    if (std::abs(xyz[3 * i] - c[0]) <= h && std::abs(xyz[3 * i + 1] - c[1]) <= h && std::abs(xyz[3 * i + 2] - c[2]) <= h)
      out.push_back(static_cast<index_t>(i));
  return out;
}

/// Reference for knn(): the k smallest squared distances by a full sort, as (distance2, index).
DVS_INLINE std::vector<std::pair<float, index_t>> knn_ref(std::span<const float> xyz, const std::array<float, 3>& c,
                                                          index_t k);
#if DVS_BODIES
DVS_INLINE std::vector<std::pair<float, index_t>> knn_ref(std::span<const float> xyz, const std::array<float, 3>& c,
                                                          index_t k) {
  std::vector<std::pair<float, index_t>> all;
  for (std::size_t i = 0; 3 * i + 2 < xyz.size(); ++i) {
    const float dx = xyz[3 * i] - c[0], dy = xyz[3 * i + 1] - c[1], dz = xyz[3 * i + 2] - c[2];
    all.emplace_back(dx * dx + dy * dy + dz * dz, static_cast<index_t>(i));
  }
  std::sort(all.begin(), all.end());
  all.resize(static_cast<std::size_t>(std::min<index_t>(k, static_cast<index_t>(all.size()))));
  return all;
}
#endif  // DVS_BODIES

}  // namespace dvs

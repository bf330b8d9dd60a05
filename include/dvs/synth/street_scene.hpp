#pragma once
/// \file
/// StreetScene: the primitives of a synthetic street and a uniform 2D grid over their footprints
/// that finds the nearest hit of a ray.
///
/// Streets are long and flat, so a grid of xy columns (1 m by default) is enough: a ray walks the
/// columns it crosses (2D DDA, clipped to the scene's bounds, z included) and stops as soon as
/// its best hit lies before the exit of the current column. A primitive spanning several columns
/// is tested once per ray (a per-query stamp, see RayQuery). Building is O(primitives x columns
/// covered); a query costs a handful of primitive tests for a ray that hits something nearby.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "dvs/core/assert.hpp"
#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/synth/scene_primitive.hpp"
#include "dvs/synth/street_profile.hpp"

namespace dvs {

class StreetScene {
 public:
  /// Per-thread scratch for queries: which primitives the current ray has tested already.
  class RayQuery {
   public:
    explicit RayQuery(const StreetScene& scene) : stamp_(scene.primitives().size(), 0) {}

   private:
    friend class StreetScene;
    std::vector<std::uint32_t> stamp_;
    std::uint32_t current_ = 0;
  };

  StreetScene() = default;
  explicit StreetScene(StreetProfile profile, double length) : profile_(profile), length_(length) {}

  /// Adds a primitive; call build_index() once all are in. Returns its index.
  index_t add(const ScenePrimitive& p) {
    primitives_.push_back(p);
    indexed_ = false;
    return static_cast<index_t>(primitives_.size()) - 1;
  }

  /// A fresh object id for add()ed primitives that belong together.
  std::int32_t new_instance() { return next_instance_++; }

  /// Builds the column grid; `cell_size` in metres.
  void build_index(double cell_size = 1.0) {
    if (!(cell_size > 0)) fail("StreetScene::build_index", "cell size must be positive");
    cell_ = cell_size;
    if (primitives_.empty()) {
      nx_ = ny_ = 0;
      cell_start_.assign(1, 0);
      cell_items_.clear();
      indexed_ = true;
      return;
    }
    lo_ = primitives_[0].lo;
    hi_ = primitives_[0].hi;
    for (const auto& p : primitives_)
      for (int a = 0; a < 3; ++a) {
        lo_[a] = std::min(lo_[a], p.lo[a]);
        hi_[a] = std::max(hi_[a], p.hi[a]);
      }
    nx_ = std::max<index_t>(1, static_cast<index_t>(std::ceil((hi_[0] - lo_[0]) / cell_)));
    ny_ = std::max<index_t>(1, static_cast<index_t>(std::ceil((hi_[1] - lo_[1]) / cell_)));
    std::vector<index_t> count(static_cast<std::size_t>(nx_ * ny_) + 1, 0);
    auto for_cells = [&](const ScenePrimitive& p, auto&& f) {
      const index_t x0 = cell_x(p.lo[0]), x1 = cell_x(p.hi[0]), y0 = cell_y(p.lo[1]), y1 = cell_y(p.hi[1]);
      for (index_t j = y0; j <= y1; ++j)
        for (index_t i = x0; i <= x1; ++i) f(j * nx_ + i);
    };
    for (const auto& p : primitives_) for_cells(p, [&](index_t c) { ++count[static_cast<std::size_t>(c) + 1]; });
    for (std::size_t c = 1; c < count.size(); ++c) count[c] += count[c - 1];
    cell_start_ = count;
    cell_items_.assign(static_cast<std::size_t>(count.back()), 0);
    for (index_t k = 0; k < static_cast<index_t>(primitives_.size()); ++k)
      for_cells(primitives_[static_cast<std::size_t>(k)],
                [&](index_t c) { cell_items_[static_cast<std::size_t>(count[static_cast<std::size_t>(c)]++)] = k; });
    indexed_ = true;
  }

  /// Nearest hit with t in (t_min, t_max); `index` receives the primitive's index.
  bool intersect(const SceneRay& ray, double t_min, double t_max, SceneHit& hit, index_t& index,
                 RayQuery& query) const {
    DVS_ASSERT(indexed_);
    DVS_ASSERT(query.stamp_.size() == primitives_.size());
    if (nx_ == 0) return false;
    if (++query.current_ == 0) {  // stamp wrapped: forget old stamps
      std::fill(query.stamp_.begin(), query.stamp_.end(), 0);
      query.current_ = 1;
    }
    // Clip to the scene's box.
    double t0 = t_min, t1 = t_max;
    for (int a = 0; a < 3; ++a) {
      if (ray.dir[a] == 0.0) {
        if (ray.origin[a] < lo_[a] || ray.origin[a] > hi_[a]) return false;
        continue;
      }
      double ta = (lo_[a] - ray.origin[a]) * ray.inv[a], tb = (hi_[a] - ray.origin[a]) * ray.inv[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (t0 > t1) return false;
    hit.t = t_max;
    index = -1;
    const double px = ray.origin.x + t0 * ray.dir.x, py = ray.origin.y + t0 * ray.dir.y;
    index_t ix = cell_x(px), iy = cell_y(py);
    const index_t sx = ray.dir.x > 0 ? 1 : -1, sy = ray.dir.y > 0 ? 1 : -1;
    double tx = synth_detail::infinity, ty = synth_detail::infinity, dtx = synth_detail::infinity,
           dty = synth_detail::infinity;
    if (ray.dir.x != 0.0) {
      const double edge = lo_[0] + static_cast<double>(ix + (sx > 0 ? 1 : 0)) * cell_;
      tx = (edge - ray.origin.x) * ray.inv[0];
      dtx = cell_ * std::abs(ray.inv[0]);
    }
    if (ray.dir.y != 0.0) {
      const double edge = lo_[1] + static_cast<double>(iy + (sy > 0 ? 1 : 0)) * cell_;
      ty = (edge - ray.origin.y) * ray.inv[1];
      dty = cell_ * std::abs(ray.inv[1]);
    }
    for (;;) {
      const index_t c = iy * nx_ + ix;
      for (index_t k = cell_start_[static_cast<std::size_t>(c)]; k < cell_start_[static_cast<std::size_t>(c) + 1]; ++k) {
        const index_t p = cell_items_[static_cast<std::size_t>(k)];
        auto& s = query.stamp_[static_cast<std::size_t>(p)];
        if (s == query.current_) continue;
        s = query.current_;
        if (primitives_[static_cast<std::size_t>(p)].intersect(ray, t_min, hit)) index = p;
      }
      const double t_exit = std::min({tx, ty, t1});
      if (hit.t <= t_exit || t_exit >= t1) break;
      if (tx < ty) {
        ix += sx;
        tx += dtx;
        if (ix < 0 || ix >= nx_) break;
      } else {
        iy += sy;
        ty += dty;
        if (iy < 0 || iy >= ny_) break;
      }
    }
    return index >= 0;
  }

  /// Indices of the primitives whose footprint touches the grid column holding (x, y); empty
  /// outside the grid. For checking points against the geometry.
  std::span<const index_t> primitives_near(double x, double y) const {
    DVS_ASSERT(indexed_);
    if (nx_ == 0 || x < lo_[0] || x > hi_[0] || y < lo_[1] || y > hi_[1]) return {};
    const auto c = static_cast<std::size_t>(cell_y(y) * nx_ + cell_x(x));
    return {cell_items_.data() + cell_start_[c], static_cast<std::size_t>(cell_start_[c + 1] - cell_start_[c])};
  }

  const std::vector<ScenePrimitive>& primitives() const { return primitives_; }
  const StreetProfile& profile() const { return profile_; }
  /// Length of the street along x, from x = 0.
  double length() const { return length_; }
  std::array<double, 3> bounds_lo() const { return lo_; }
  std::array<double, 3> bounds_hi() const { return hi_; }

 private:
  index_t cell_x(double x) const {
    return std::clamp<index_t>(static_cast<index_t>(std::floor((x - lo_[0]) / cell_)), 0, nx_ - 1);
  }
  index_t cell_y(double y) const {
    return std::clamp<index_t>(static_cast<index_t>(std::floor((y - lo_[1]) / cell_)), 0, ny_ - 1);
  }

  std::vector<ScenePrimitive> primitives_;
  StreetProfile profile_;
  double length_ = 0.0;
  std::int32_t next_instance_ = 0;
  bool indexed_ = false;
  double cell_ = 1.0;
  std::array<double, 3> lo_{}, hi_{};
  index_t nx_ = 0, ny_ = 0;
  std::vector<index_t> cell_start_, cell_items_;
};

}  // namespace dvs

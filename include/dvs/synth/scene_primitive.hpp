#pragma once
/// \file
/// ScenePrimitive: one analytic solid of the synthetic street (axis-aligned box, cylinder along
/// an axis, axis-aligned ellipsoid, or a sloped rectangle for the road), with its label, object
/// instance and reflectance, and an exact ray intersection.
///
/// Every primitive is defined by its axis-aligned bounds (plus the axis of a cylinder and the
/// plane of a sloped rectangle), so the acceleration grid and the intersection share one source
/// of truth. A primitive with leaf_density > 0 is a foliage volume: instead of its surface it
/// holds small spherical leaves, one per occupied cell of a global leaf grid; which cells are
/// occupied is a hash of (instance, cell), so rays pass through the gaps deterministically and
/// overlapping volumes of one plant share the same leaves. Cost: a few dozen flops per test;
/// foliage walks its leaf cells along the ray (about 10 per metre).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

namespace dvs {

namespace synth_detail {

struct V3 {
  double x = 0, y = 0, z = 0;
  double operator[](int a) const { return a == 0 ? x : (a == 1 ? y : z); }
  double& operator[](int a) { return a == 0 ? x : (a == 1 ? y : z); }
};
inline V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(double s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 normalized(V3 a) {
  const double n = std::sqrt(dot(a, a));
  return n > 0 ? (1.0 / n) * a : a;
}

/// splitmix64 finaliser: a well-mixed hash of one word.
inline std::uint64_t mix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
inline double hash_unit(std::uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }

inline constexpr double infinity = std::numeric_limits<double>::infinity();

}  // namespace synth_detail

/// A ray with unit direction; inv holds 1/dir per axis (infinite for zero components).
struct SceneRay {
  synth_detail::V3 origin, dir, inv;
  SceneRay(synth_detail::V3 o, synth_detail::V3 d) : origin(o), dir(synth_detail::normalized(d)) {
    for (int a = 0; a < 3; ++a) inv[a] = 1.0 / dir[a];
  }
};

/// The nearest hit of a ray: parameter t (metres along the ray) and the unit surface normal.
struct SceneHit {
  double t = synth_detail::infinity;
  synth_detail::V3 normal;
};

enum class PrimitiveKind : std::uint8_t { box, cylinder, ellipsoid, sloped_rect };

struct ScenePrimitive {
  /// Edge of the global leaf grid of foliage volumes (metres).
  static constexpr double leaf_cell = 0.12;
  /// Leaf radius as a fraction of leaf_cell; with centres in [r, 1-r] a leaf stays in its cell,
  /// so walking cells in ray order finds the nearest leaf first.
  static constexpr double leaf_radius = 0.3;

  PrimitiveKind kind = PrimitiveKind::box;
  /// Cylinder axis (0 = x, 1 = y, 2 = z); the cross-section is the bounds' other two extents,
  /// which must be equal (the diameter).
  std::int8_t axis = 2;
  std::int32_t label = 0;
  /// Object id: every primitive of one car, tree or building shares it.
  std::int32_t instance = -1;
  /// Diffuse reflectance in [0, 1] for the intensity model.
  float reflectance = 0.5f;
  /// Probability that a leaf cell inside the volume holds a leaf; 0 = solid.
  float leaf_density = 0.0f;
  std::array<double, 3> lo{}, hi{};
  /// sloped_rect: the surface z = slope_a + slope_b * y over [lo.x, hi.x] x [lo.y, hi.y].
  double slope_a = 0.0, slope_b = 0.0;

  /// An axis-aligned box.
  static ScenePrimitive box(std::array<double, 3> lo, std::array<double, 3> hi, std::int32_t label) {
    ScenePrimitive p;
    p.kind = PrimitiveKind::box;
    p.lo = lo;
    p.hi = hi;
    p.label = label;
    return p;
  }
  /// A capped cylinder along `axis` (0, 1, 2) through (c0, c1), the centre in the other two axes
  /// in increasing axis order, spanning [from, to] along the axis.
  static ScenePrimitive cylinder(int axis, double c0, double c1, double radius, double from, double to,
                                 std::int32_t label) {
    ScenePrimitive p;
    p.kind = PrimitiveKind::cylinder;
    p.axis = static_cast<std::int8_t>(axis);
    const int u = axis == 0 ? 1 : 0, v = axis == 2 ? 1 : 2;
    p.lo[axis] = from;
    p.hi[axis] = to;
    p.lo[u] = c0 - radius;
    p.hi[u] = c0 + radius;
    p.lo[v] = c1 - radius;
    p.hi[v] = c1 + radius;
    p.label = label;
    return p;
  }
  /// A vertical cylinder standing on z = from.
  static ScenePrimitive pole(double x, double y, double radius, double from, double to, std::int32_t label) {
    return cylinder(2, x, y, radius, from, to, label);
  }
  /// An axis-aligned ellipsoid.
  static ScenePrimitive ellipsoid(std::array<double, 3> centre, std::array<double, 3> radii, std::int32_t label) {
    ScenePrimitive p;
    p.kind = PrimitiveKind::ellipsoid;
    for (int a = 0; a < 3; ++a) {
      p.lo[a] = centre[a] - radii[a];
      p.hi[a] = centre[a] + radii[a];
    }
    p.label = label;
    return p;
  }
  /// The surface z = a + b * y over x in [x0, x1], y in [y0, y1] (one-sided thickness zero).
  static ScenePrimitive sloped_rect(double x0, double x1, double y0, double y1, double a, double b, std::int32_t label) {
    ScenePrimitive p;
    p.kind = PrimitiveKind::sloped_rect;
    p.lo = {x0, y0, std::min(a + b * y0, a + b * y1)};
    p.hi = {x1, y1, std::max(a + b * y0, a + b * y1)};
    p.slope_a = a;
    p.slope_b = b;
    p.label = label;
    return p;
  }

  ScenePrimitive& with(std::int32_t instance_id, float reflect) {
    instance = instance_id;
    reflectance = reflect;
    return *this;
  }
  ScenePrimitive& foliage(float density) {
    leaf_density = density;
    return *this;
  }

  double centre(int a) const { return 0.5 * (lo[a] + hi[a]); }
  double radius(int a) const { return 0.5 * (hi[a] - lo[a]); }

  /// Nearest hit with t in (t_min, hit.t); updates `hit` and returns true when found.
  bool intersect(const SceneRay& ray, double t_min, SceneHit& hit) const {
    if (leaf_density > 0.0f) return intersect_foliage(ray, t_min, hit);
    double t0, t1;
    synth_detail::V3 n;
    if (kind == PrimitiveKind::sloped_rect) {
      const double denom = ray.dir.z - slope_b * ray.dir.y;
      if (std::abs(denom) < 1e-12) return false;
      const double t = (slope_a - ray.origin.z + slope_b * ray.origin.y) / denom;
      if (!(t > t_min && t < hit.t)) return false;
      const double px = ray.origin.x + t * ray.dir.x, py = ray.origin.y + t * ray.dir.y;
      if (px < lo[0] || px > hi[0] || py < lo[1] || py > hi[1]) return false;
      hit.t = t;
      hit.normal = synth_detail::normalized({0.0, -slope_b, 1.0});
      return true;
    }
    if (!interval(ray, t0, t1, n)) return false;
    // A ray starting inside a solid sees nothing of it (the sensor never sits inside one).
    if (!(t0 > t_min && t0 < hit.t)) return false;
    hit.t = t0;
    hit.normal = n;
    return true;
  }

  /// The ray's entry and exit parameters through the solid, and the normal at entry.
  bool interval(const SceneRay& ray, double& t0, double& t1, synth_detail::V3& normal) const {
    using synth_detail::V3;
    if (kind == PrimitiveKind::box) {
      t0 = -synth_detail::infinity;
      t1 = synth_detail::infinity;
      int entry_axis = 0;
      for (int a = 0; a < 3; ++a) {
        if (ray.dir[a] == 0.0) {
          if (ray.origin[a] < lo[a] || ray.origin[a] > hi[a]) return false;
          continue;
        }
        double ta = (lo[a] - ray.origin[a]) * ray.inv[a], tb = (hi[a] - ray.origin[a]) * ray.inv[a];
        if (ta > tb) std::swap(ta, tb);
        if (ta > t0) {
          t0 = ta;
          entry_axis = a;
        }
        t1 = std::min(t1, tb);
      }
      if (t0 > t1) return false;
      normal = V3{};
      normal[entry_axis] = ray.dir[entry_axis] > 0 ? -1.0 : 1.0;
      return true;
    }
    if (kind == PrimitiveKind::cylinder) {
      const int a = axis, u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;
      const double r = radius(u), cu = centre(u), cv = centre(v);
      const double ou = ray.origin[u] - cu, ov = ray.origin[v] - cv;
      const double du = ray.dir[u], dv = ray.dir[v];
      const double qa = du * du + dv * dv;
      double s0 = -synth_detail::infinity, s1 = synth_detail::infinity;
      if (qa < 1e-18) {
        if (ou * ou + ov * ov > r * r) return false;
      } else {
        const double qb = ou * du + ov * dv, qc = ou * ou + ov * ov - r * r;
        const double disc = qb * qb - qa * qc;
        if (disc < 0) return false;
        const double sq = std::sqrt(disc);
        s0 = (-qb - sq) / qa;
        s1 = (-qb + sq) / qa;
      }
      double c0 = -synth_detail::infinity, c1 = synth_detail::infinity;
      if (ray.dir[a] == 0.0) {
        if (ray.origin[a] < lo[a] || ray.origin[a] > hi[a]) return false;
      } else {
        c0 = (lo[a] - ray.origin[a]) * ray.inv[a];
        c1 = (hi[a] - ray.origin[a]) * ray.inv[a];
        if (c0 > c1) std::swap(c0, c1);
      }
      t0 = std::max(s0, c0);
      t1 = std::min(s1, c1);
      if (t0 > t1) return false;
      normal = V3{};
      if (s0 >= c0) {
        normal[u] = (ou + t0 * du) / r;
        normal[v] = (ov + t0 * dv) / r;
      } else {
        normal[a] = ray.dir[a] > 0 ? -1.0 : 1.0;
      }
      return true;
    }
    // Ellipsoid: a unit sphere after scaling each axis by its radius.
    const V3 c{centre(0), centre(1), centre(2)}, r{radius(0), radius(1), radius(2)};
    const V3 o{(ray.origin.x - c.x) / r.x, (ray.origin.y - c.y) / r.y, (ray.origin.z - c.z) / r.z};
    const V3 d{ray.dir.x / r.x, ray.dir.y / r.y, ray.dir.z / r.z};
    const double qa = synth_detail::dot(d, d), qb = synth_detail::dot(o, d), qc = synth_detail::dot(o, o) - 1.0;
    const double disc = qb * qb - qa * qc;
    if (disc < 0) return false;
    const double sq = std::sqrt(disc);
    t0 = (-qb - sq) / qa;
    t1 = (-qb + sq) / qa;
    const V3 p = o + t0 * d;
    normal = synth_detail::normalized({p.x / r.x, p.y / r.y, p.z / r.z});
    return true;
  }

  /// True when p lies within `margin` of the solid (foliage: of its leaf cells, which may
  /// straddle the volume's boundary by up to one cell). Used to check labels against geometry.
  bool contains(std::array<double, 3> p, double margin) const {
    if (leaf_density > 0.0f) margin += leaf_cell * 1.75;
    switch (kind) {
      case PrimitiveKind::box:
        for (int a = 0; a < 3; ++a)
          if (p[a] < lo[a] - margin || p[a] > hi[a] + margin) return false;
        return true;
      case PrimitiveKind::cylinder: {
        const int a = axis, u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;
        if (p[a] < lo[a] - margin || p[a] > hi[a] + margin) return false;
        const double du = p[u] - centre(u), dv = p[v] - centre(v), r = radius(u) + margin;
        return du * du + dv * dv <= r * r;
      }
      case PrimitiveKind::ellipsoid: {
        double s = 0.0;
        for (int a = 0; a < 3; ++a) {
          const double d = (p[a] - centre(a)) / (radius(a) + margin);
          s += d * d;
        }
        return s <= 1.0;
      }
      case PrimitiveKind::sloped_rect:
        if (p[0] < lo[0] - margin || p[0] > hi[0] + margin || p[1] < lo[1] - margin || p[1] > hi[1] + margin)
          return false;
        return std::abs(p[2] - (slope_a + slope_b * p[1])) <= margin * std::sqrt(1.0 + slope_b * slope_b);
    }
    return false;
  }

 private:
  bool intersect_foliage(const SceneRay& ray, double t_min, SceneHit& hit) const {
    using synth_detail::V3;
    double t0, t1;
    V3 n;
    if (!interval(ray, t0, t1, n)) return false;
    t0 = std::max(t0, t_min);
    t1 = std::min(t1, hit.t);
    if (t0 >= t1) return false;
    // Walk the leaf cells the ray crosses inside the volume, nearest first (3D DDA).
    const double s = leaf_cell;
    const V3 p0 = ray.origin + t0 * ray.dir;
    std::int64_t cell[3];
    double t_next[3], t_step[3];
    int step[3];
    for (int a = 0; a < 3; ++a) {
      cell[a] = static_cast<std::int64_t>(std::floor(p0[a] / s));
      if (ray.dir[a] > 0) {
        step[a] = 1;
        t_next[a] = t0 + ((static_cast<double>(cell[a] + 1) * s) - p0[a]) * ray.inv[a];
        t_step[a] = s * ray.inv[a];
      } else if (ray.dir[a] < 0) {
        step[a] = -1;
        t_next[a] = t0 + ((static_cast<double>(cell[a]) * s) - p0[a]) * ray.inv[a];
        t_step[a] = -s * ray.inv[a];
      } else {
        step[a] = 0;
        t_next[a] = synth_detail::infinity;
        t_step[a] = synth_detail::infinity;
      }
    }
    const auto key = synth_detail::mix64(static_cast<std::uint64_t>(instance) * 0x9E3779B97F4A7C15ULL + 0x5851F42D4C957F2DULL);
    double t_cell = t0;
    while (t_cell < t1) {
      std::uint64_t h = key;
      for (int a = 0; a < 3; ++a) h = synth_detail::mix64(h ^ static_cast<std::uint64_t>(cell[a]));
      if (synth_detail::hash_unit(h) < leaf_density) {
        // The leaf: a sphere of radius leaf_radius * s at a hashed place inside the cell.
        const double r = leaf_radius * s;
        V3 c;
        for (int a = 0; a < 3; ++a) {
          h = synth_detail::mix64(h + static_cast<std::uint64_t>(a));
          c[a] = (static_cast<double>(cell[a]) + leaf_radius + (1.0 - 2.0 * leaf_radius) * synth_detail::hash_unit(h)) * s;
        }
        const V3 o = ray.origin - c;
        const double qb = synth_detail::dot(o, ray.dir), qc = synth_detail::dot(o, o) - r * r;
        const double disc = qb * qb - qc;
        if (disc >= 0) {
          const double t = -qb - std::sqrt(disc);
          if (t > t_min && t < hit.t) {
            hit.t = t;
            hit.normal = (1.0 / r) * (o + t * ray.dir);
            return true;
          }
        }
      }
      const int a = (t_next[0] < t_next[1]) ? (t_next[0] < t_next[2] ? 0 : 2) : (t_next[1] < t_next[2] ? 1 : 2);
      t_cell = t_next[a];
      cell[a] += step[a];
      t_next[a] += t_step[a];
    }
    return false;
  }
};

}  // namespace dvs

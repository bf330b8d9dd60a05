#pragma once
/// \file
/// build_street_scene(): lays out the procedural street of a StreetConfig as analytic primitives.
///
/// Layout, across the street (u = |y|, both sides mirrored, see StreetProfile): two lanes, a
/// parking strip on each side (parked cars), the curb, a furniture zone on the pavement
/// (street lights and sign poles at u = W + 0.6, trees and trash cans at W + 0.8-0.9, bollards
/// and barriers along the curb at W + 0.35; W = road half width), a walking zone for
/// pedestrians from W + 1.7 to 0.5 m before the building line, then the facades (setback 0-3 m,
/// front gardens behind hedges). Along the street, each zone is filled by a cursor that places
/// one object, skips its footprint and a random gap, so objects of one zone never overlap and
/// zones are laterally apart. Each zone draws from its own random stream (a function of the
/// seed), so switching one kind of object off leaves the others in place.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/core/random.hpp"
#include "dvs/synth/scene_primitive.hpp"
#include "dvs/synth/street_class.hpp"
#include "dvs/synth/street_config.hpp"
#include "dvs/synth/street_scene.hpp"

namespace dvs {

namespace synth_detail {

/// Builds one street; s = -1 is the left side (y < 0), +1 the right side.
class StreetBuilder {
 public:
  StreetBuilder(const StreetConfig& config, StreetProfile profile)
      : cfg_(config), pr_(profile), scene_(profile, config.length), W_(profile.road_half_width()),
        zp_(profile.pavement_height()) {}

  StreetScene build() {
    ground();
    for (int side : {-1, 1}) {
      if (cfg_.include.buildings) buildings(side, stream(10 + side));
      furniture(side, stream(20 + side));
      if (cfg_.include.pedestrians) pedestrians(side, stream(30 + side));
      if (cfg_.include.cars) parked_cars(side, stream(40 + side));
    }
    if (cfg_.include.cars) moving_cars(stream(50));
    scene_.build_index(1.0);
    return std::move(scene_);
  }

 private:
  enum class Item { light, sign, tree, bollards, trash, barrier, bush };

  Rng stream(std::uint64_t k) const { return Rng(mix64(cfg_.seed * 0x2545F4914F6CDD1DULL + k)); }
  static constexpr std::int32_t id(StreetClass c) { return street_label(c); }

  /// A box given in street coordinates: x range, u range (distance from the crown), z range.
  void box(double s, double x0, double x1, double u0, double u1, double z0, double z1, StreetClass c,
           std::int32_t inst, float refl, float foliage = 0.0f) {
    const double y0 = std::min(s * u0, s * u1), y1 = std::max(s * u0, s * u1);
    scene_.add(ScenePrimitive::box({x0, y0, z0}, {x1, y1, z1}, id(c)).with(inst, refl).foliage(foliage));
  }
  void vertical(double s, double x, double u, double r, double z0, double z1, StreetClass c, std::int32_t inst,
                float refl) {
    scene_.add(ScenePrimitive::pole(x, s * u, r, z0, z1, id(c)).with(inst, refl));
  }
  void blob(double s, double x, double u, double z, double rx, double ru, double rz, StreetClass c,
            std::int32_t inst, float refl, float foliage = 0.0f) {
    scene_.add(ScenePrimitive::ellipsoid({x, s * u, z}, {rx, ru, rz}, id(c)).with(inst, refl).foliage(foliage));
  }

  void ground() {
    const double L = cfg_.length, cf = pr_.crossfall;
    const auto g = scene_.new_instance();
    scene_.add(ScenePrimitive::sloped_rect(0, L, -W_, 0, 0, cf, id(StreetClass::ground)).with(g, 0.18f));
    scene_.add(ScenePrimitive::sloped_rect(0, L, 0, W_, 0, -cf, id(StreetClass::ground)).with(g, 0.18f));
    // The pavement slabs: their faces towards the road are the curbs; they run under the buildings.
    for (int side : {-1, 1})
      box(side, 0, L, W_, W_ + pr_.pavement_width(side) + 20.0, zp_ - 0.6, zp_, StreetClass::ground, g, 0.3f);
  }

  // ---- buildings ----------------------------------------------------------------------------

  void buildings(double s, Rng rng) {
    const double L = cfg_.length, facade = W_ + pr_.pavement_width(s);
    double x = 0.0;
    while (x < L - 0.5) {
      if (x > 0 && rng.bernoulli(0.15)) x += rng.uniform(2.0, 5.0);  // a passage between houses
      double w = rng.uniform(8.0, 22.0);
      if (L - (x + w) < 5.0) w = L - x;  // no sliver of a building at the end
      if (w < 2.0) break;
      const double pick = rng.uniform();
      const double setback = pick < 0.5 ? 0.0 : pick < 0.7 ? 0.4 : pick < 0.85 ? 1.0 : 3.0;
      building(s, x, x + w, facade + setback, rng);
      if (setback >= 3.0 && cfg_.include.vegetation) {
        const double h = rng.uniform(0.9, 1.6);
        box(s, x + 0.5, x + w - 0.5, facade + 0.2, facade + 0.8, zp_, zp_ + h, StreetClass::vegetation,
            scene_.new_instance(), static_cast<float>(rng.uniform(0.45, 0.6)), 0.7f);
      }
      x += w;
    }
  }

  void building(double s, double x0, double x1, double uf, Rng& rng) {
    const auto inst = scene_.new_instance();
    const auto refl = static_cast<float>(rng.uniform(0.35, 0.65));
    const int floors = 2 + static_cast<int>(rng.below(5));
    const double gh = rng.uniform(3.6, 4.4), fh = rng.uniform(2.9, 3.3);
    const double top = zp_ + gh + (floors - 1) * fh + rng.uniform(0.6, 1.2);
    const double depth = rng.uniform(9.0, 14.0), inset = 0.25, w = x1 - x0;
    constexpr auto B = StreetClass::building;
    box(s, x0, x1, uf + inset, uf + depth, zp_ - 0.3, top, B, inst, refl);
    box(s, x0, x1, uf - 0.25, uf + inset, top - 0.4, top, B, inst, refl);  // cornice
    const double sp = rng.uniform(2.6, 3.6), ww = sp * rng.uniform(0.4, 0.55);
    const int columns = static_cast<int>(std::floor((w - 1.0) / sp));
    if (columns < 1 || rng.bernoulli(0.1)) {  // a blind wall
      box(s, x0, x1, uf, uf + inset, zp_, top - 0.4, B, inst, refl);
      return;
    }
    const double margin = 0.5 * (w - columns * sp);
    const bool balconies = rng.bernoulli(0.35);
    double pier_from = x0;
    for (int j = 0; j < columns; ++j) {
      const double a = x0 + margin + j * sp + 0.5 * (sp - ww), b = a + ww;
      box(s, pier_from, a, uf, uf + inset, zp_, top - 0.4, B, inst, refl);
      pier_from = b;
      // Openings of this column, bottom up; the wall between them is filled in.
      std::vector<std::array<double, 2>> openings;
      if (rng.bernoulli(0.25)) openings.push_back({zp_, zp_ + 2.3});  // a door
      else openings.push_back({zp_ + 0.5, zp_ + gh - 0.7});  // a shop window
      for (int k = 1; k < floors; ++k) {
        const double floor_z = zp_ + gh + (k - 1) * fh;
        openings.push_back({floor_z + 0.9, floor_z + fh - 0.6});
        if (balconies && rng.bernoulli(0.7)) {
          box(s, a - 0.25, b + 0.25, uf - 0.9, uf, floor_z - 0.05, floor_z + 0.1, B, inst, refl);
          box(s, a - 0.25, b + 0.25, uf - 0.9, uf - 0.85, floor_z + 0.1, floor_z + 1.0, B, inst, refl);
        }
      }
      double z = zp_;
      for (const auto& o : openings) {
        if (o[0] > z) box(s, a, b, uf, uf + inset, z, o[0], B, inst, refl);
        z = o[1];
      }
      box(s, a, b, uf, uf + inset, z, top - 0.4, B, inst, refl);
    }
    box(s, pier_from, x1, uf, uf + inset, zp_, top - 0.4, B, inst, refl);
  }

  // ---- street furniture and trees -----------------------------------------------------------

  bool included(Item t) const {
    const auto& in = cfg_.include;
    switch (t) {
      case Item::light:
      case Item::sign: return in.poles;
      case Item::tree:
      case Item::bush: return in.vegetation;
      case Item::bollards: return in.bollards;
      case Item::trash: return in.trash_cans;
      case Item::barrier: return in.barriers;
    }
    return false;
  }

  void furniture(double s, Rng rng) {
    static constexpr std::array<Item, 7> kinds{Item::light, Item::sign, Item::tree, Item::bollards,
                                               Item::trash, Item::barrier, Item::bush};
    static constexpr std::array<double, 7> weights{2.5, 2.5, 5.0, 1.5, 2.5, 1.0, 2.0};
    // On the scanner's side the street opens with one of each kind, in random order, so that
    // even a short street holds every class.
    std::vector<Item> first;
    if ((s < 0) == (cfg_.scanner.track_y < 0))
      for (auto k : kinds)
        if (included(k)) first.push_back(k);
    for (std::size_t i = first.size(); i > 1; --i) std::swap(first[i - 1], first[rng.below(i)]);
    double total = 0.0;
    for (std::size_t i = 0; i < kinds.size(); ++i)
      if (included(kinds[i])) total += weights[i];
    if (total == 0.0) return;
    double x = rng.uniform(1.0, 3.0);
    std::size_t placed = 0;
    while (x < cfg_.length - 1.5) {
      Item item = kinds[0];
      if (placed < first.size()) {
        item = first[placed];
      } else {
        double r = rng.uniform(0.0, total);
        for (std::size_t i = 0; i < kinds.size(); ++i) {
          if (!included(kinds[i])) continue;
          item = kinds[i];
          if ((r -= weights[i]) < 0) break;
        }
      }
      ++placed;
      const double length = place(item, s, x, rng);
      // Bollards, bins and barriers stand where parking is forbidden (crossings, driveways),
      // which also keeps these rare classes visible from the road.
      if (item == Item::bollards || item == Item::trash || item == Item::barrier) no_parking_[s < 0 ? 0 : 1].push_back({x - 0.5, x + length + 0.5});
      x += length + rng.uniform(0.8, 3.5);
    }
  }

  /// Places one item whose footprint starts at x; returns its length along x.
  double place(Item item, double s, double x, Rng& rng) {
    const double room = cfg_.length - 0.5 - x;
    const auto inst = scene_.new_instance();
    constexpr auto P = StreetClass::pole;
    switch (item) {
      case Item::light: {
        const double c = x + 0.5, u = W_ + 0.6, h = rng.uniform(7.0, 9.5), r = rng.uniform(0.07, 0.10);
        const auto refl = static_cast<float>(rng.uniform(0.5, 0.7));
        vertical(s, c, u, r, zp_, zp_ + h, P, inst, refl);
        const double arm_z = zp_ + h - 0.4, reach = rng.uniform(1.4, 2.2);
        const double y0 = std::min(s * u, s * (u - reach)), y1 = std::max(s * u, s * (u - reach));
        scene_.add(ScenePrimitive::cylinder(1, c, arm_z, 0.045, y0, y1, id(P)).with(inst, refl));
        box(s, c - 0.25, c + 0.25, u - reach - 0.3, u - reach + 0.3, arm_z - 0.25, arm_z + 0.02, P, inst, refl);
        return 1.0;
      }
      case Item::sign: {
        const double c = x + 0.4, u = W_ + 0.6, h = rng.uniform(2.6, 3.4);
        const auto refl = static_cast<float>(rng.uniform(0.5, 0.7));
        vertical(s, c, u, 0.06, zp_, zp_ + h, P, inst, refl);
        const double pick = rng.uniform();
        if (pick < 0.4) {  // a square plate facing the traffic
          box(s, c - 0.08, c - 0.06, u - 0.35, u + 0.35, zp_ + h - 0.7, zp_ + h, P, inst, 0.9f);
        } else if (pick < 0.75) {  // a round plate
          scene_.add(ScenePrimitive::cylinder(0, s * u, zp_ + h - 0.35, 0.35, c - 0.09, c - 0.06, id(P)).with(inst, 0.9f));
        } else {  // a traffic light
          box(s, c - 0.2, c + 0.2, u - 0.18, u + 0.18, zp_ + h - 1.0, zp_ + h, P, inst, 0.3f);
        }
        return 0.8;
      }
      case Item::tree: {
        const double pave = pr_.pavement_width(s);
        const double rc = rng.uniform(1.6, 3.0), ru = std::min(0.9 * rc, pave - 2.2);
        const double rz = rc * rng.uniform(0.8, 1.2), base = zp_ + rng.uniform(2.6, 3.5);
        const double c = x + 1.15 * rc, u = W_ + 0.9;
        const auto refl = static_cast<float>(rng.uniform(0.45, 0.65));
        const auto density = static_cast<float>(rng.uniform(0.25, 0.45));
        constexpr auto V = StreetClass::vegetation;
        vertical(s, c, u, rng.uniform(0.12, 0.2), zp_, base + rz, V, inst, refl);
        blob(s, c, u, base + rz, rc, ru, rz, V, inst, refl, density);
        const int extra = 2 + static_cast<int>(rng.below(3));
        for (int k = 0; k < extra; ++k) {
          const double f = rng.uniform(0.45, 0.65);
          blob(s, c + rng.uniform(-1.0, 1.0) * (1.15 - f) * rc, u + rng.uniform(-0.3, 0.3) * ru,
               base + rz + rng.uniform(-0.2, 0.6) * rz, f * rc, std::min(f * rc, 0.7 * ru), f * rz, V, inst, refl,
               density);
        }
        return 2.3 * rc;
      }
      case Item::bollards: {
        const int n = 3 + static_cast<int>(rng.below(6));
        const double gap = rng.uniform(1.2, 1.8), r = rng.uniform(0.08, 0.11), h = rng.uniform(0.8, 1.05);
        const auto refl = static_cast<float>(rng.uniform(0.4, 0.6));
        int k = 0;
        for (; k < n && k * gap + 0.4 <= room; ++k) {
          const double c = x + 0.2 + k * gap;
          const auto one = k == 0 ? inst : scene_.new_instance();
          vertical(s, c, W_ + 0.35, r, zp_, zp_ + h - 0.04, StreetClass::bollard, one, refl);
          blob(s, c, W_ + 0.35, zp_ + h - 0.04, r, r, 0.04, StreetClass::bollard, one, refl);
        }
        return std::max(0, k - 1) * gap + 0.4;
      }
      case Item::trash: {
        const bool pair = rng.bernoulli(0.3) && room > 1.8;
        const bool wheelie = rng.bernoulli(0.5);
        const auto refl = static_cast<float>(rng.uniform(0.3, 0.5));
        constexpr auto T = StreetClass::trash_can;
        for (int k = 0; k < (pair ? 2 : 1); ++k) {
          const double c = x + 0.4 + 0.8 * k, u = W_ + 0.85;
          const auto one = k == 0 ? inst : scene_.new_instance();
          if (wheelie) {
            box(s, c - 0.3, c + 0.3, u - 0.35, u + 0.35, zp_, zp_ + 1.0, T, one, refl);
            box(s, c - 0.32, c + 0.32, u - 0.38, u + 0.38, zp_ + 1.0, zp_ + 1.05, T, one, refl);
          } else {
            const double r = rng.uniform(0.25, 0.32), h = rng.uniform(0.85, 1.0);
            vertical(s, c, u, r, zp_, zp_ + h, T, one, refl);
            blob(s, c, u, zp_ + h, r, r, 0.06, T, one, refl);
          }
        }
        return pair ? 1.6 : 0.8;
      }
      case Item::barrier: {
        const double len = std::min(rng.uniform(4.0, 12.0), room);
        const auto refl = static_cast<float>(rng.uniform(0.5, 0.8));
        constexpr auto R = StreetClass::barrier;
        if (len < 1.0) return len;
        if (rng.bernoulli(0.5)) {  // posts and two rails
          const int posts = 1 + static_cast<int>(std::ceil(len / 1.8));
          for (int k = 0; k < posts; ++k)
            vertical(s, x + k * (len / (posts - 1)), W_ + 0.35, 0.035, zp_, zp_ + 1.0, R, inst, refl);
          for (double z : {zp_ + 0.5, zp_ + 0.98})
            scene_.add(ScenePrimitive::cylinder(0, s * (W_ + 0.35), z, 0.03, x, x + len, id(R)).with(inst, refl));
        } else {  // construction panels on feet
          for (double a = x; a + 1.0 <= x + len; a += 2.0) {
            const double b = std::min(a + 1.95, x + len);
            box(s, a, b, W_ + 0.33, W_ + 0.37, zp_ + 0.15, zp_ + 1.1, R, inst, refl);
            box(s, a + 0.05, a + 0.45, W_ + 0.2, W_ + 0.5, zp_, zp_ + 0.12, R, inst, refl);
            box(s, b - 0.45, b - 0.05, W_ + 0.2, W_ + 0.5, zp_, zp_ + 0.12, R, inst, refl);
          }
        }
        return len;
      }
      case Item::bush: {
        if (rng.bernoulli(0.5) && room > 3.0) {  // a planted hedge row
          const double len = std::min(rng.uniform(3.0, 8.0), room), h = rng.uniform(0.7, 1.3);
          box(s, x, x + len, W_ + 0.55, W_ + 1.35, zp_, zp_ + h, StreetClass::vegetation, inst,
              static_cast<float>(rng.uniform(0.45, 0.6)), 0.6f);
          return len;
        }
        const double rb = rng.uniform(0.5, 1.0), h = rng.uniform(0.7, 1.3);
        blob(s, x + rb, W_ + 0.9, zp_ + 0.5 * h, rb, std::min(rb, 0.55), 0.5 * h, StreetClass::vegetation, inst,
             static_cast<float>(rng.uniform(0.45, 0.6)), 0.6f);
        return 2.0 * rb;
      }
    }
    return 1.0;
  }

  // ---- people and cars ----------------------------------------------------------------------

  void pedestrians(double s, Rng rng) {
    const double u0 = W_ + 1.7, u1 = W_ + pr_.pavement_width(s) - 0.5;
    double x = rng.uniform(0.5, 6.0);
    while (x < cfg_.length - 0.5) {
      const double u = rng.uniform(u0, u1);
      pedestrian(s, x, u, rng);
      if (rng.bernoulli(0.25)) {
        const double other = u + 0.7 <= u1 ? u + 0.7 : u - 0.7;
        if (other >= u0) pedestrian(s, x + rng.uniform(-0.2, 0.2), other, rng);
      }
      x += rng.uniform(3.0, 14.0);
    }
  }

  /// Legs, arms (vertical cylinders), torso and head (ellipsoids), scaled to a height of 1.55-1.9 m.
  void pedestrian(double s, double x, double u, Rng& rng) {
    const auto inst = scene_.new_instance();
    const auto refl = static_cast<float>(rng.uniform(0.25, 0.5));
    const double k = rng.uniform(1.55, 1.9) / 1.75;
    const bool along = rng.bernoulli(0.7);  // walking along the street, else facing it
    const double stride = along ? rng.uniform(0.0, 0.18) * k : 0.0;
    // Offsets (dx, du) in the body frame: "side" is across the walking direction.
    auto at = [&](double fwd, double side) {
      return along ? std::array<double, 2>{x + fwd, u + side} : std::array<double, 2>{x + side, u + fwd};
    };
    constexpr auto H = StreetClass::pedestrian;
    for (double side : {-1.0, 1.0}) {
      const auto leg = at(side * stride, side * 0.1 * k);
      vertical(s, leg[0], leg[1], 0.07 * k, zp_, zp_ + 0.88 * k, H, inst, refl);
      const auto arm = at(-side * stride * 0.5, side * 0.25 * k);
      vertical(s, arm[0], arm[1], 0.045 * k, zp_ + 0.8 * k, zp_ + 1.42 * k, H, inst, refl);
    }
    const double fx = (along ? 0.12 : 0.2) * k, fu = (along ? 0.2 : 0.12) * k;
    blob(s, x, u, zp_ + 1.15 * k, fx, fu, 0.33 * k, H, inst, refl);
    blob(s, x, u, zp_ + 1.63 * k, 0.09 * k, 0.09 * k, 0.115 * k, H, inst, refl);
  }

  void parked_cars(double s, Rng rng) {
    const double u = W_ - 0.5 * pr_.parking_width;
    double x = rng.uniform(0.0, 3.0);
    for (;;) {
      if (rng.bernoulli(0.12)) x += rng.uniform(4.0, 9.0);  // a free parking place
      const double pick = rng.uniform();
      const int type = pick < 0.7 ? 0 : pick < 0.85 ? 1 : 2;
      const double len = type == 0 ? rng.uniform(4.0, 4.8) : type == 1 ? rng.uniform(4.9, 5.6) : rng.uniform(3.5, 3.9);
      for (const auto& gap : no_parking_[s < 0 ? 0 : 1])
        if (x < gap[1] && x + len > gap[0]) x = gap[1];
      if (x + len > cfg_.length - 0.3) break;
      car(x + 0.5 * len, s * u, len, type, rng);
      x += len + rng.uniform(0.6, 2.0);
    }
  }

  /// A few cars stopped in the lane opposite the scanner's.
  void moving_cars(Rng rng) {
    const double y = (cfg_.scanner.track_y < 0 ? 1.0 : -1.0) * 0.5 * pr_.lane_width;
    double x = rng.uniform(5.0, 30.0);
    for (;;) {
      const double len = rng.uniform(4.0, 4.8);
      if (x + len > cfg_.length - 0.3) break;
      car(x + 0.5 * len, y, len, rng.bernoulli(0.2) ? 1 : 0, rng);
      x += len + rng.uniform(20.0, 60.0);
    }
  }

  /// Body box, cabin box and four wheels. type 0 = saloon, 1 = van, 2 = small car.
  void car(double xc, double yc, double len, int type, Rng& rng) {
    const auto inst = scene_.new_instance();
    const auto refl = static_cast<float>(rng.uniform(0.2, 0.8));
    const double width = type == 1 ? rng.uniform(1.9, 2.0) : rng.uniform(1.65, 1.85);
    const double zr = pr_.ground_height(yc), front = rng.bernoulli(0.5) ? 1.0 : -1.0;
    const double body_top = zr + (type == 1 ? 1.15 : 0.95), cabin_top = zr + (type == 1 ? 2.05 : rng.uniform(1.4, 1.5));
    const double cabin_from = type == 1 ? -0.5 : -0.35, cabin_to = type == 1 ? 0.32 : 0.15;
    const double y0 = yc - 0.5 * width, y1 = yc + 0.5 * width;
    constexpr auto C = StreetClass::car;
    auto add_box = [&](double x0, double x1, double ya, double yb, double z0, double z1) {
      scene_.add(ScenePrimitive::box({x0, ya, z0}, {x1, yb, z1}, id(C)).with(inst, refl));
    };
    add_box(xc - 0.5 * len, xc + 0.5 * len, y0, y1, zr + 0.3, body_top);
    const double ca = xc + front * cabin_from * len, cb = xc + front * cabin_to * len;
    add_box(std::min(ca, cb), std::max(ca, cb), y0 + 0.07, y1 - 0.07, body_top, cabin_top);
    const double rw = type == 1 ? 0.34 : 0.31;
    for (double wx : {xc - 0.5 * len + 0.8, xc + 0.5 * len - 0.8})
      for (auto wy : {std::array<double, 2>{y0 + 0.02, y0 + 0.24}, std::array<double, 2>{y1 - 0.24, y1 - 0.02}})
        scene_.add(ScenePrimitive::cylinder(1, wx, zr + rw, rw, wy[0], wy[1], id(C)).with(inst, 0.1f));
  }

  const StreetConfig& cfg_;
  StreetProfile pr_;
  /// Per side (left, right): x intervals kept free of parked cars, in increasing x.
  std::array<std::vector<std::array<double, 2>>, 2> no_parking_;
  StreetScene scene_;
  double W_, zp_;
};

}  // namespace synth_detail

/// The street's cross-section for a config: its profile, with both pavement widths drawn in
/// [3.5, 5.5] m from the seed when config.random_pavements is set.
DVS_INLINE StreetProfile street_profile(const StreetConfig& config);
#if DVS_BODIES
DVS_INLINE StreetProfile street_profile(const StreetConfig& config) {
  StreetProfile p = config.profile;
  if (config.random_pavements) {
    Rng rng(synth_detail::mix64(config.seed * 0x2545F4914F6CDD1DULL + 1));
    p.pavement_width_left = rng.uniform(3.5, 5.5);
    p.pavement_width_right = rng.uniform(3.5, 5.5);
  }
  return p;
}
#endif  // DVS_BODIES

/// Lays out the street of `config` (the scanner settings only decide which side the scanner
/// drives on) and indexes it for ray casting. Deterministic for a seed.
DVS_INLINE StreetScene build_street_scene(const StreetConfig& config);
#if DVS_BODIES
DVS_INLINE StreetScene build_street_scene(const StreetConfig& config) {
  if (!(config.length >= 10.0)) fail("build_street_scene", "street length must be at least 10 m");
  const StreetProfile p = street_profile(config);
  if (p.pavement_width_left < 3.0 || p.pavement_width_right < 3.0)
    fail("build_street_scene", "pavements must be at least 3 m wide (furniture and walking zones)");
  if (!(p.lane_width > 0 && p.parking_width >= 2.0 && p.curb_height >= 0))
    fail("build_street_scene", "lanes need a positive width, parking strips at least 2 m");
  return synth_detail::StreetBuilder(config, p).build();
}
#endif  // DVS_BODIES

}  // namespace dvs

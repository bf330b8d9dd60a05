#pragma once
/// \file
/// StreetConfig: everything synthesize_street() needs; the defaults give a 120 m street and
/// about 2.5 million points, small() about a quarter of a million for tests and demos.
#include <array>
#include <cstdint>

#include "dvs/synth/scanner_config.hpp"
#include "dvs/synth/street_profile.hpp"

namespace dvs {

/// Which kinds of object the street holds (ground is always there).
struct StreetObjects {
  bool buildings = true;
  bool poles = true;
  bool bollards = true;
  bool trash_cans = true;
  bool barriers = true;
  bool pedestrians = true;
  bool cars = true;
  bool vegetation = true;
};

struct StreetConfig {
  std::uint64_t seed = 1;
  /// Street length along x (m).
  double length = 120.0;
  /// Cross-section; synthesize_street() draws both pavement widths in [3.5, 5.5] m unless
  /// `random_pavements` is false.
  StreetProfile profile;
  bool random_pavements = true;
  StreetObjects include;
  ScannerConfig scanner;
  /// Worker threads for the scan; 0 = one per hardware thread. The cloud does not depend on it.
  int threads = 0;
  /// When true, the points are shifted by `utm_origin` (and PointCloud::offset set to it), so
  /// coordinates look like UTM eastings/northings and exercise the double-precision path.
  bool utm_offset = false;
  std::array<double, 3> utm_origin{650000.0, 6860000.0, 40.0};

  /// A 60 m street, coarser scanner: about 250 k points.
  static StreetConfig small() {
    StreetConfig c;
    c.length = 60.0;
    c.scanner.line_rate = 40.0;
    c.scanner.angular_step_deg = 0.4;
    c.scanner.speed = 6.0;
    return c;
  }
};

}  // namespace dvs

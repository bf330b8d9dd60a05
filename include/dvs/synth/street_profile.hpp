#pragma once
/// \file
/// StreetProfile: the cross-section of the synthetic street, the same at every x.
///
/// y = 0 is the road's crown. The road (|y| <= road_half_width) falls away from the crown with a
/// constant crossfall (the camber); at its edge a curb rises by curb_height to the flat
/// pavements, which run to the building line and under the buildings.
#include <cmath>

namespace dvs {

struct StreetProfile {
  /// Width of one driving lane; the road holds two lanes and a parking strip on each side.
  double lane_width = 3.25;
  double parking_width = 2.0;
  /// Fall of the road surface per metre away from the crown (2% is a common camber).
  double crossfall = 0.02;
  double curb_height = 0.14;
  /// Pavement width of the left (y < 0) and right (y > 0) side, curb to building line.
  double pavement_width_left = 4.5;
  double pavement_width_right = 4.5;

  double road_half_width() const { return lane_width + parking_width; }
  /// Height of the road edge, at the foot of the curbs.
  double road_edge_height() const { return -crossfall * road_half_width(); }
  double pavement_height() const { return road_edge_height() + curb_height; }
  double pavement_width(double side) const { return side < 0 ? pavement_width_left : pavement_width_right; }

  /// Height of the ground surface at lateral position y (the curb face itself is vertical, at
  /// |y| == road_half_width; this returns the road side there).
  double ground_height(double y) const {
    const double u = std::abs(y);
    return u <= road_half_width() ? -crossfall * u : pavement_height();
  }
};

}  // namespace dvs

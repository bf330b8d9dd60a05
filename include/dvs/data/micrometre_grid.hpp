#pragma once
/// \file
/// MicrometreGrid: cubic cells of a whole number of micrometres, with exact integer arithmetic.
///
/// Scans store coordinates at millimetre or centimetre resolution, so a point very often lies
/// exactly on a cell face (at 2 cm cells and centimetre data, half the points along each axis).
/// floor((x - offset) / s) in floating point then decides such a point by the rounding of x and the
/// offset, which changes when the scan is shifted: the same scan in local and in UTM coordinates
/// got different subsamples. Here a coordinate relative to the offset is first rounded to whole
/// micrometres (exact for any data of micrometre resolution or coarser, while |x| < 10^9 m: the
/// double's error there stays far below half a micrometre) and cells are exact floor divisions of
/// those integers, so a shift by whole cells changes no cell membership and no tie-break.
#include <cmath>
#include <cstdint>
#include <string>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/data/cell_hash_map.hpp"

namespace dvs {

class MicrometreGrid {
 public:
  static constexpr double micrometres_per_metre = 1e6;
  /// The largest cell: beyond it the squared distances point_cell() sums could overflow an int64.
  static constexpr double max_cell_metres = 1000.0;
  /// Coordinates relative to the offset must stay below this (metres) to round exactly.
  static constexpr double max_coordinate_metres = 1e9;

  /// Cells of `cell_metres`, rounded to whole micrometres. Throws dvs::error (naming `where`) for
  /// a cell that is not finite or not within [1 um, 1000 m].
  MicrometreGrid(double cell_metres, const char* where) {
    if (!std::isfinite(cell_metres) || !(cell_metres >= 1.0 / micrometres_per_metre) ||
        !(cell_metres <= max_cell_metres))
      fail(where, "cell size must be finite and between 1 micrometre and 1000 m, got " + std::to_string(cell_metres));
    cell_ = std::nearbyint(cell_metres * micrometres_per_metre);
  }

  /// The cell edge in micrometres (a whole number).
  double cell() const { return cell_; }

  /// A coordinate (metres, relative to the cloud's offset) in whole micrometres, held exactly in a
  /// double (the integer arithmetic below runs in doubles, below 2^53, where it is exact and costs
  /// no integer division). Throws naming the point when it is not finite or too far from the offset.
  static double micrometres(double relative_metres, index_t point, const char* where) {
    if (!(std::abs(relative_metres) < max_coordinate_metres))
      fail(where, "point " + std::to_string(point) + " is not finite or lies more than 10^9 m from the cloud's offset");
    return std::nearbyint(relative_metres * micrometres_per_metre);
  }

  /// The cell holding a coordinate in micrometres: floor(m / cell) in double is the exact floor
  /// division, as a quotient of integers below 2^53 never rounds onto the next integer. Throws
  /// naming the point when the cell is beyond the hashable range (CellHashMap).
  std::int64_t cell_of(double micrometres, index_t point, const char* where) const {
    const double c = std::floor(micrometres / cell_);
    if (!(std::abs(c) < static_cast<double>(cell_coordinate_limit)))
      fail(where, "point " + std::to_string(point) + " lies more than 2^31 cells from the cloud's offset; use a larger cell");
    return static_cast<std::int64_t>(c);
  }

  /// Twice the offset of a coordinate from the centre of its cell c, in micrometres: exact, and in
  /// [-cell, cell), so its square fits an int64.
  std::int64_t twice_from_centre(double micrometres, std::int64_t c) const {
    return static_cast<std::int64_t>(2.0 * micrometres - (2.0 * static_cast<double>(c) + 1.0) * cell_);
  }

 private:
  double cell_ = 1.0;
};

}  // namespace dvs

#pragma once
/// \file
/// ScannerConfig: the simulated mobile laser scanner (a 2D profile scanner on a car).
///
/// The sensor drives along x at constant speed, `height` above the road, in the lane at
/// lateral position `track_y`. It sweeps a full circle `line_rate` times per second, one ray
/// every `angular_step_deg`, in the plane perpendicular to the trajectory, turned about the
/// vertical axis by `yaw_tilt_deg` (0 = a plain cross-section profile). Ray count per second is
/// line_rate * 360 / angular_step_deg; about half the rays return (the other half see sky).
namespace dvs {

struct ScannerConfig {
  double line_rate = 100.0;  ///< profiles per second (Hz)
  double angular_step_deg = 0.2;
  double speed = 5.0;  ///< m/s along x
  double height = 2.3;  ///< sensor height above the road surface below it (m)
  double track_y = -1.625;  ///< lateral position; the default is the centre of the right lane
  double yaw_tilt_deg = 0.0;
  double min_range = 0.5;  ///< returns nearer than this are discarded (the vehicle itself)
  double max_range = 60.0;
  double range_noise = 0.015;  ///< Gaussian sigma along the ray (m)
  double dropout = 0.0;  ///< probability that a return is lost
  /// Trajectory along x; a negative end means "to the end of the street".
  double start_x = 0.0;
  double end_x = -1.0;
};

}  // namespace dvs

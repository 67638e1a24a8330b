// Profile edge extraction: the lap-joint seam from one laser profile (the
// points of a fan of rays across the seam), without Bullet. LaserSensor
// (laser_sensor.hpp) casts the fan and the refinement rays; this finds the
// two plates and the seam corner in them.
//
// Sensor frame: y across the seam along the laser line, z along the view
// direction. Ray `ray_param` leaves the emitter (0, 0) toward
// (ray_param, standoff_m): ray_param is its lateral position at the standoff.
#pragma once

#include "rectify_control/cell_params.hpp"

#include <cstdint>
#include <functional>
#include <vector>

namespace rectify::sim {

using control::LaserSensorParams;

// Why a frame is invalid (kOk for a valid one).
enum class SeamFrameStatus : std::uint8_t {
  kOk = 0,
  kTooFewPoints,     // not enough plate surface in range
  kNoStep,           // no step of min_step_height_m in view (no seam in view)
  kStepAtFieldEdge,  // the step lies at the end of the laser line
  kInconsistent,     // surfaces do not form one lap-joint step
  kDropout,          // random invalid frame (invalid_rate; LaserSensor only)
};

const char* seam_frame_status_name(SeamFrameStatus status);

// One ray of a profile, in the sensor frame.
struct ProfilePoint {
  double ray_param = 0.0;  // lateral position of the ray at z = standoff, m
  double y = 0.0, z = 0.0;
  bool hit = false;                       // a workpiece point within the range window
  double normal_y = 0.0, normal_z = 0.0;  // surface normal projected into the laser plane, unit
  bool plate_like = false;                // surface facing the sensor (not the edge face)
  std::int8_t label = 0;                  // +1 upper plate, -1 lower plate, 0 neither (after fitting)
};

// A hit of ray `ray_param` at (y, z) on a surface whose normal has the
// components (normal_y, normal_z) in the laser plane (any length; 0: none):
// the normal made unit, plate_like when it faces the sensor.
ProfilePoint profile_hit(double ray_param, double y, double z, double normal_y, double normal_z);

// The seam corner found in a profile.
struct ProfileEdge {
  double y = 0.0;        // m, corner across the seam
  double z = 0.0;        // m, corner minus the standoff along the view direction
  double rx = 0.0;       // rad, plate tilt in the laser plane: atan(slope) of the fitted plates
  double quality = 0.0;  // 0..1: share of rays on the fitted plates, lowered by the fit residual
};

// Casts one more ray (edge refinement) and fills `out` as the profile's
// points are filled; false: no point (out.hit false).
using RayCaster = std::function<bool(double ray_param, ProfilePoint& out)>;

class ProfileEdgeFinder {
 public:
  // Reads standoff_m, min_side_points, min_side_span_m, min_step_height_m and
  // edge_refine_rays.
  explicit ProfileEdgeFinder(const LaserSensorParams& params);

  // Method: (1) the candidate points are the hits that are plate_like, in
  // ray order. (2) Split them where two parallel lines (common slope, two
  // intercepts) fit best, by least squares over every split point (prefix
  // sums, O(N)); relabel points by distance to the lines and refit twice.
  // The nearer line is the upper plate; the step is their distance. (3)
  // Bisect (edge_refine_rays rays from `cast`) between the last upper-plate
  // ray and its neighbour to find the ray through the upper plate's top
  // edge. (4) If the emitter sees the edge face, bisect likewise the ray
  // through the bottom corner and intersect it with the lower line: that is
  // the seam. Otherwise the corner is in shadow: drop the top edge point
  // onto the lower line along the plate normal (the edge face is square to
  // the plates). rx = atan(slope) of the common line.
  //
  // `profile` holds the fan, one point per ray in ray order; find() writes
  // the labels. `edge` is written on kOk only.
  SeamFrameStatus find(std::vector<ProfilePoint>& profile, const RayCaster& cast, ProfileEdge& edge);

 private:
  struct Line {  // z = intercept + slope * y, sensor frame
    double slope = 0.0, upper = 0.0, lower = 0.0;
  };
  double bisect(const RayCaster& cast, double not_on, double on, const Line& line, int plate) const;
  bool on_plate(const ProfilePoint& p, const Line& line, int plate) const;
  bool fit(const std::vector<ProfilePoint>& profile, Line& line) const;

  double standoff_m_;
  int min_side_points_;
  double min_side_span_m_;
  double min_step_height_m_;
  int edge_refine_rays_;

  // Per-profile scratch, reused.
  double step_tolerance_ = 0.0;
  std::vector<int> candidates_;
  std::vector<double> prefix_;  // 6 running sums per candidate
};

}  // namespace rectify::sim

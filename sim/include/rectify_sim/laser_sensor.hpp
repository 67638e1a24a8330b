// Laser line (profile) seam sensor, simulated with Bullet ray casts.
//
// Sensor frame: x along travel, y across the seam along the laser line, z
// along the view direction toward the workpiece. The virtual emitter sits at
// (lookahead, 0, 0) and fans ray_count rays in the laser plane x = lookahead,
// spread evenly across field_of_view at z = standoff. The nominal tool point
// is (0, 0, standoff); with lookahead > 0 the sensor sees the seam that far
// ahead of the tool.
//
// Each frame: cast the fan, segment the profile into the two plate surfaces
// (see measure()), locate the lap-joint corner, and report
//   offset = x_E = x_R - x_M = seam corner - tool point, in the sensor frame,
// on y, z and rx (plate tilt about x). x, ry and rz are not observable from
// one profile and are reported as 0 with their valid bits clear.
// Noise, quantisation and random invalid frames are applied to the result;
// latency is applied by SeamMeasurementQueue.
#pragma once

#include "rectify_control/seam.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

class btCollisionWorld;

namespace rectify::sim {

using namespace rectify::control;


// valid_mask bits, the same as RECTIFY_AXIS_* in rectify.h.
constexpr std::uint32_t kAxisX = 0x01u;
constexpr std::uint32_t kAxisY = 0x02u;
constexpr std::uint32_t kAxisZ = 0x04u;
constexpr std::uint32_t kAxisRx = 0x08u;
constexpr std::uint32_t kAxisRy = 0x10u;
constexpr std::uint32_t kAxisRz = 0x20u;

struct LaserSensorParams {
  int ray_count = 161;
  double field_of_view = 0.050;  // m, laser line width at the standoff
  double standoff = 0.120;       // m, emitter to the nominal tool point along z
  double range_min = 0.070;      // m, along z: hits nearer or ...
  double range_max = 0.170;      // m, ... further than this give no profile point
  double lookahead = 0.0;        // m, laser plane ahead of the tool point along +x

  double rate_hz = 25.0;
  std::int64_t latency_utime = 120000;  // capture to delivery, used by SeamMeasurementQueue

  double noise_sigma = 0.05e-3;     // m, Gaussian, on y and z
  double noise_sigma_rx = 0.5e-3;   // rad, Gaussian, on rx
  double quantum = 0.01e-3;         // m, y and z rounded to multiples (0: off)
  double angle_quantum = 1e-5;      // rad, rx rounded to multiples (0: off)
  double invalid_frame_rate = 0.015;  // probability a frame is flagged invalid (0..1)
  std::uint64_t seed = 1;           // one std::mt19937_64 stream for noise and dropouts

  // Profile processing.
  double min_step_height = 1.0e-3;  // m: a smaller step is "no seam in view"
  int min_side_points = 8;          // plate points needed on each side of the step
  double min_side_span = 2.0e-3;    // m: lateral extent needed on each side
  int edge_refine_rays = 10;        // bisection rays per corner (edge resolution fov/(n-1)/2^k)
  bool report_rx = true;            // report the plate tilt as rx
};

// Why a frame is invalid (kOk for a valid one).
enum class SeamFrameStatus : std::uint8_t {
  kOk = 0,
  kTooFewPoints,    // not enough plate surface in range
  kNoStep,          // no step of min_step_height in view (no seam in view)
  kStepAtFieldEdge, // the step lies at the end of the laser line
  kInconsistent,    // surfaces do not form one lap-joint step
  kDropout,         // random invalid frame (invalid_frame_rate)
};

const char* seam_frame_status_name(SeamFrameStatus status);

struct SeamMeasurement {
  std::int64_t capture_utime = 0;  // us, when the profile was taken
  std::int64_t seq = 0;            // +1 per captured frame, invalid ones included; starts at 0
  std::uint32_t valid_mask = 0;    // kAxis* bits; 0 = invalid frame
  double offset[6] = {0, 0, 0, 0, 0, 0};  // x_E (x, y, z m; rx, ry, rz rad), sensor frame
  double quality = 0.0;            // 0..1: share of rays on the fitted plates, lowered by fit residual
  int rays_cast = 0;               // fan plus edge refinement
  SeamFrameStatus status = SeamFrameStatus::kOk;
};

// One ray of the last profile, in the sensor frame.
struct ProfilePoint {
  double ray_param = 0.0;  // lateral position of the ray at z = standoff, m
  double y = 0.0, z = 0.0;
  bool hit = false;        // a workpiece point within the range window
  double normal_y = 0.0, normal_z = 0.0;  // surface normal projected into the laser plane, unit
  bool plate_like = false; // surface facing the sensor (not the edge face)
  std::int8_t label = 0;   // +1 upper plate, -1 lower plate, 0 neither (after fitting)
};

// What a perfect sensor at this pose would see (ground truth, reads the Seam).
struct SeamTruth {
  bool found = false;      // the laser plane crosses the seam
  double s = 0.0;          // path distance of the crossing, m
  // (x, y, z): crossing point minus the point (lookahead, 0, standoff), sensor
  // frame (x is 0 by construction); (rx, ry, rz): rotation vector of
  // R_sensor^T * R_seam(s), the true orientation error.
  double offset[6] = {0, 0, 0, 0, 0, 0};
  double profile_rx = 0.0;  // rad, plate tilt in the laser plane: what measure() reports as rx
};

class LaserSensor {
 public:
  // Throws std::invalid_argument on inconsistent parameters.
  explicit LaserSensor(const LaserSensorParams& params = {});

  // Takes one profile of the workpiece (objects in kWorkpieceCollisionGroup
  // only) and extracts the seam from it. Never reads the Seam.
  //
  // Method: (1) cast the fan; keep hits whose surface normal faces the sensor
  // (the plate tops, not the edge face). (2) Split that ordered point list
  // where two parallel lines (common slope, two intercepts) fit best, by
  // least squares over every split point (prefix sums, O(N)); relabel points
  // by distance to the lines and refit twice. The nearer line is the upper
  // plate; the step is their distance. (3) Bisect between the last upper-plate
  // ray and its neighbour with extra rays to find the ray through the upper
  // plate's top edge. (4) If the emitter sees the edge face, bisect likewise
  // the ray through the bottom corner and intersect it with the lower line:
  // that is the seam. Otherwise the corner is in shadow: drop the top edge
  // point onto the lower line along the plate normal (the edge face is square
  // to the plates). rx = atan(slope) of the common line.
  SeamMeasurement measure(const btCollisionWorld& world, const Eigen::Isometry3d& sensor_pose,
                          std::int64_t capture_utime);

  // True once per sensor period: on the first call, then whenever now_utime
  // reaches the next instant of the grid first_call + k / rate_hz (missed
  // instants are skipped).
  bool capture_due(std::int64_t now_utime);
  // Restart seq, the random stream (from params().seed) and the capture grid.
  void reset();

  Eigen::Isometry3d sensor_pose_from_tool_point(const Eigen::Isometry3d& tool_point_pose) const;
  Eigen::Isometry3d tool_point_from_sensor_pose(const Eigen::Isometry3d& sensor_pose) const;
  SeamTruth true_offset(const Seam& seam, const Eigen::Isometry3d& sensor_pose) const;

  const std::vector<ProfilePoint>& last_profile() const { return profile_; }
  const LaserSensorParams& params() const { return params_; }
  std::int64_t nominal_period_utime() const;

 private:
  struct Line {  // z = intercept + slope * y, sensor frame
    double slope = 0.0, upper = 0.0, lower = 0.0;
  };
  bool cast(const btCollisionWorld& world, double ray_param, ProfilePoint& out);
  double bisect(const btCollisionWorld& world, double not_on, double on, const Line& line, int plate);
  bool on_plate(const ProfilePoint& p, const Line& line, int plate) const;
  bool fit(Line& line);
  SeamFrameStatus extract(const btCollisionWorld& world, double& y, double& z, double& rx, double& quality);

  LaserSensorParams params_;
  std::mt19937_64 rng_;
  std::int64_t next_seq_ = 0;
  bool schedule_started_ = false;
  std::int64_t schedule_origin_utime_ = 0;
  std::int64_t captures_scheduled_ = 0;

  // Per-frame scratch, reused.
  Eigen::Isometry3d world_from_sensor_ = Eigen::Isometry3d::Identity();
  int rays_cast_ = 0;
  double step_tolerance_ = 0.0;
  std::vector<ProfilePoint> profile_;
  std::vector<int> candidates_;
  std::vector<double> prefix_;  // 6 running sums per candidate
};

// Delivers measurements latency after capture: push at capture, pop when
// now >= capture_utime + latency. FIFO over a ring buffer that grows only if
// more than `capacity` are in flight.
class SeamMeasurementQueue {
 public:
  explicit SeamMeasurementQueue(std::int64_t latency_utime, std::size_t capacity = 16);
  // Measurements must arrive in capture order (throws std::invalid_argument otherwise).
  void push(const SeamMeasurement& m);
  // Oldest measurement due at now_utime, if any.
  bool pop(std::int64_t now_utime, SeamMeasurement& out);
  std::int64_t next_delivery_utime() const;  // INT64_MAX when empty
  std::size_t size() const { return count_; }
  bool empty() const { return count_ == 0; }
  std::int64_t latency_utime() const { return latency_utime_; }
  void clear() { head_ = count_ = 0; }

 private:
  std::int64_t latency_utime_;
  std::vector<SeamMeasurement> ring_;
  std::size_t head_ = 0, count_ = 0;
  std::int64_t last_capture_utime_;
};

}  // namespace rectify::sim

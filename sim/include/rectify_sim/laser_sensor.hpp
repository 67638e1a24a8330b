// Laser line (profile) seam sensor, simulated on Bullet's collision geometry.
//
// Sensor frame: x along travel, y across the seam along the laser line, z
// along the view direction toward the workpiece. The virtual emitter sits at
// (look_ahead_m, 0, 0) and fans `rays` rays in the laser plane x = look_ahead_m,
// spread evenly across field_of_view_m at z = standoff_m. The nominal tool
// point is (0, 0, standoff_m); with look_ahead_m > 0 the sensor sees the seam
// that far ahead of the tool.
//
// Each frame: cast the fan, segment the profile into the two plate surfaces
// and locate the lap-joint corner (ProfileEdgeFinder, profile_edge.hpp), and
// report
//   offset = x_E = x_R - x_M = seam corner - tool point, in the sensor frame,
// on y, z and rx (plate tilt about x). x, ry and rz are not observable from
// one profile and are reported as 0 with their valid bits clear.
// Noise, quantisation and random invalid frames are applied to the result;
// latency is applied by SeamMeasurementQueue.
#pragma once

#include "rectify_control/cell_params.hpp"
#include "rectify_control/seam.hpp"
#include "rectify_sim/profile_edge.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

class btCollisionObject;
class btCollisionWorld;
class btVector3;

namespace rectify::sim {

using namespace rectify::control;

// valid_mask bits, the same as RECTIFY_AXIS_* in rectify.h.
constexpr std::uint32_t kAxisX = 0x01u;
constexpr std::uint32_t kAxisY = 0x02u;
constexpr std::uint32_t kAxisZ = 0x04u;
constexpr std::uint32_t kAxisRx = 0x08u;
constexpr std::uint32_t kAxisRy = 0x10u;
constexpr std::uint32_t kAxisRz = 0x20u;

// The sensor's parameters are control::LaserSensorParams
// (rectify_control/cell_params.hpp): Bullet-free, so that a scenario holds
// them as they are. Hits nearer than standoff_m - range_window_m or further
// than standoff_m + range_window_m give no profile point; rx noise is
// noise_sigma_m * noise_rx_per_m; rx is quantised (angle_quantisation_rad)
// only while quantisation_m > 0.
using control::LaserSensorParams;

struct SeamMeasurement {
  std::int64_t capture_utime = 0;         // us, when the profile was taken
  std::int64_t seq = 0;                   // +1 per captured frame, invalid ones included; starts at 0
  std::uint32_t valid_mask = 0;           // kAxis* bits; 0 = invalid frame
  double offset[6] = {0, 0, 0, 0, 0, 0};  // x_E (x, y, z m; rx, ry, rz rad), sensor frame
  double quality = 0.0;                   // 0..1: share of rays on the fitted plates, lowered by fit residual
  int rays_cast = 0;                      // fan plus edge refinement
  SeamFrameStatus status = SeamFrameStatus::kOk;
};

// What a perfect sensor at this pose would see (ground truth, reads the Seam).
struct SeamTruth {
  bool found = false;  // the laser plane crosses the seam
  double s = 0.0;      // path distance of the crossing, m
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
  // only) and extracts the seam from it (ProfileEdgeFinder,
  // profile_edge.hpp: the fan cast here, the edge refinement rays too).
  // Never reads the Seam.
  SeamMeasurement measure(const btCollisionWorld& world, const Eigen::Isometry3d& sensor_pose,
                          std::int64_t capture_utime);

  // How a ray finds its hit. kPlaneCut (the default): once a frame, the
  // laser plane cuts the triangles of every concave shape the rays can hit
  // (btConcaveShape::processAllTriangles over the fan's bounding box), and
  // each ray meets that polyline in the plane, in double; other shapes the
  // rays can hit get Bullet's ray test against that object alone.
  // kWorldRayTest: btCollisionWorld::rayTest for every ray, the reference
  // the tests compare against. Both follow the same collision filter.
  enum class RayTrace : std::uint8_t { kPlaneCut, kWorldRayTest };
  void set_ray_trace(RayTrace trace) { ray_trace_ = trace; }
  RayTrace ray_trace() const { return ray_trace_; }

  // True once per sensor period: on the first call, then whenever now_utime
  // reaches the next instant of the grid first_call + k / rate_hz (missed
  // instants are skipped).
  bool capture_due(std::int64_t now_utime);
  // Restart seq, the random stream (from params().seed) and the capture grid.
  void reset();

  Eigen::Isometry3d sensor_pose_from_tool_point(const Eigen::Isometry3d& tool_point_pose) const;
  Eigen::Isometry3d tool_point_from_sensor_pose(const Eigen::Isometry3d& sensor_pose) const;
  // Ground truth in the laser plane (x = look_ahead_m, sensor frame): what a
  // perfect sensor at this pose reports. A diagnostic of the sensor, not of
  // the weld: with look-ahead it describes a point ahead of the torch.
  SeamTruth true_offset(const Seam& seam, const Eigen::Isometry3d& sensor_pose) const;
  // Ground truth at the torch: the seam where it crosses the plane through
  // the tool point normal to the sensor's x axis (the direction of travel),
  // against the tool point (0, 0, standoff); s is the tool's own position
  // along the seam. The same as true_offset when look_ahead_m is 0.
  SeamTruth true_offset_at_tool(const Seam& seam, const Eigen::Isometry3d& sensor_pose) const;

  const std::vector<ProfilePoint>& last_profile() const { return profile_; }
  const LaserSensorParams& params() const { return params_; }
  std::int64_t nominal_period_utime() const;

 private:
  // One segment of the laser plane's cut: from p to p + e in (y, z), sensor
  // frame; pe = p x e; (ny, nz) the triangle's normal in the plane.
  struct CutSegment {
    double py, pz, ey, ez, pe, ny, nz;
  };
  void cut_plane(const btCollisionWorld& world);
  struct NearTriangles;
  const NearTriangles& near_triangles(const btCollisionObject* object, const btVector3& lo, const btVector3& hi);
  void index_cut();
  int cut_bin(double ray_param) const;
  bool cast(const btCollisionWorld& world, double ray_param, ProfilePoint& out);
  // The reference: the nearest hit of btCollisionWorld::rayTest, or of
  // btCollisionWorld::rayTestSingle over `objects` when given.
  bool ray_test(const btCollisionWorld& world, const std::vector<btCollisionObject*>* objects, double ray_param,
                double& fraction, Eigen::Vector3d& normal) const;
  // The seam against the point (plane_x, 0, standoff) in the plane x = plane_x of the sensor frame.
  SeamTruth truth_in_plane(const Seam& seam, const Eigen::Isometry3d& sensor_pose, double plane_x) const;

  LaserSensorParams params_;
  std::mt19937_64 rng_;
  std::int64_t next_seq_ = 0;
  bool schedule_started_ = false;
  std::int64_t schedule_origin_utime_ = 0;
  std::int64_t captures_scheduled_ = 0;

  RayTrace ray_trace_ = RayTrace::kPlaneCut;

  // Per-frame scratch, reused.
  Eigen::Isometry3d world_from_sensor_ = Eigen::Isometry3d::Identity();
  int rays_cast_ = 0;
  std::vector<CutSegment> cut_;  // kPlaneCut: the concave shapes' cut
  // The segments each ray can meet: bins of equal width in ray_param across
  // the fan; bin b holds cut_index_[cut_bin_start_[b] .. cut_bin_start_[b + 1]).
  double cut_half_width_ = 0.0, cut_bin_scale_ = 0.0;
  std::vector<int> cut_bin_start_, cut_index_, cut_bin_lo_, cut_bin_hi_, cut_cursor_;
  std::vector<btCollisionObject*> cast_objects_;  // kPlaneCut: the other shapes the rays can hit
  // kPlaneCut: a concave shape's triangles near the fan (its own frame), kept from one BVH
  // query to the next while the fan's box stays inside the box they were
  // found with (the query was most of a cut's cost). Filtered by their
  // bounds and cut in the query's order, they give the query's own cut.
  struct NearTriangle {
    double vertex[3][3], lo[3], hi[3];
    int part, index;
  };
  struct NearTriangles {
    const btCollisionObject* object = nullptr;
    const void* shape = nullptr;
    double shape_lo[3] = {0, 0, 0}, shape_hi[3] = {0, 0, 0};  // the shape's own bounds when found
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    std::vector<NearTriangle> triangles;
  };
  std::vector<NearTriangles> near_triangles_;
  std::vector<ProfilePoint> profile_;
  ProfileEdgeFinder edge_finder_;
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

// The programmed (taught) path and its playback at the servo rate, as a robot
// controller does it: a Cartesian path at constant speed, interpolated every
// servo tick and turned into joints by inverse kinematics seeded from the
// previous tick.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>

#include "rectify_control/kinematics.hpp"
#include "rectify_control/settings.hpp"
#include "rectify_control/seam.hpp"

namespace rectify::control {

// The real seam of a scenario, with its waviness (what the workpiece is built from).
Seam build_seam(const SeamSettings& settings);
// The taught path: the nominal seam (no waviness) moved laterally by -D(s),
// D going linearly from d1 at the start to d2 at the end, so that an
// uncorrected run sees x_RC = x_R - x_C = +D(s) on the sensor's y axis.
Seam build_taught_path(const SeamSettings& seam, const ProgramSettings& program);

// Tool (measurement) frame on a path at distance s: x along travel, y lateral,
// z into the plates. This is the sensor frame of LaserSensor and the frame
// the librectify Jacobian is expressed in.
Eigen::Isometry3d path_pose(const Seam& path, double s);

class ProgramPlayer {
 public:
  // Plans the taught path built from `seam` and `program` for `chain` (base ->
  // tool point), played at `servo_rate_hz`. Throws std::runtime_error if the
  // start pose is unreachable or the program too long.
  ProgramPlayer(const Chain& chain, const SeamSettings& seam, const ProgramSettings& program, double servo_rate_hz);

  // Path distance at time t (s): lead-in at 0, then speed v, then lead-out at L.
  double path_distance(double t_s) const;
  double duration_s() const { return duration_s_; }
  int64_t ticks() const { return ticks_; }
  double servo_period_s() const { return servo_period_s_; }
  const Seam& taught() const { return taught_; }
  const Eigen::VectorXd& start_joints() const { return start_q_; }

  // Programmed joints at servo tick k. Ticks must be asked for in
  // increasing order (each IK is seeded from the last); asking again for the
  // same tick returns the same joints.
  const Eigen::VectorXd& joints_at_tick(int64_t tick);
  // Programmed pose at servo tick k (no IK).
  Eigen::Isometry3d pose_at_tick(int64_t tick) const;
  // Worst IK residual seen so far (m), for reports.
  double worst_ik_error_m() const { return worst_ik_error_m_; }

 private:
  const Chain& chain_;
  Seam taught_;
  double speed_, lead_in_, duration_s_, servo_period_s_;
  int64_t ticks_;
  Eigen::VectorXd start_q_, q_;
  int64_t tick_ = -1;
  double worst_ik_error_m_ = 0.0;
};

// A seed configuration for the ER10L-style arms: elbow up, wrist pointing the
// tool down at a point in front of the robot.
Eigen::VectorXd weld_seed(const Chain& chain, const Eigen::Vector3d& target);

}  // namespace rectify::control

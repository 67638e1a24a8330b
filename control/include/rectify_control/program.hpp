// The programmed (taught) path and its playback at the servo rate, as a robot
// controller does it: a Cartesian path at constant speed, interpolated every
// servo tick and turned into joints by inverse kinematics seeded from the
// previous tick.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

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

// The start configuration (start_joints()) is the IK of the path's first
// pose, found by choose_start: the IK (500 iterations, within the joint
// limits) is run from each of start_seeds() in turn. If the first seed, the
// ER10L-style weld_seed, converges, its solution is taken as it is (so the
// ER10L's runs are what they were before there were other seeds); otherwise
// every seed is tried and, of the solutions that converged, the one farthest
// from the joint limits (the largest limit_margin) is taken, the earliest
// seed on a tie. Every later tick is seeded from the tick before, so the
// whole program stays on the elbow and wrist branch chosen here; a 7-joint
// arm's self-motion (elbow) angle starts where it is chosen here and then
// goes wherever the tick-to-tick IK steps take it (nothing holds or steers it).
class ProgramPlayer {
 public:
  // Plans the taught path built from `seam` and `program` for `chain` (base ->
  // tool point), played at `servo_rate_hz`. Throws std::runtime_error if the
  // start pose is unreachable from every seed (the message names the arm, the
  // pose, the seeds tried and the best residual; see choose_start) or the
  // program too long.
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
// tool down at a point in front of the robot (for fewer than 6 joints: zeros).
Eigen::VectorXd weld_seed(const Chain& chain, const Eigen::Vector3d& target);

// At most this many seeds in start_seeds().
inline constexpr std::size_t kMaxStartSeeds = 16;

// The IK seeds for a start pose at `target` (base frame), for any serial arm,
// the same list on every run and platform, duplicates dropped, at most
// kMaxStartSeeds: weld_seed first; weld_seed with the wrist flipped (the last
// three joints (a, b, c) -> (a + pi, -b, c + pi)); zeros; the middle of the
// joint limits, as it is and with J1 facing the target; J1 facing the target
// with the bending joints (those whose axis at q = 0 is not J1's) at 0.8 rad,
// all one way or alternating, each both ways (elbow up and down); then
// uniform draws within the limits ([-pi, pi] where a joint has none) from a
// fixed-seed splitmix64, J1 facing the target on every other one. Values
// outside a joint's limits are moved by whole turns where that lands inside,
// else clamped.
std::vector<Eigen::VectorXd> start_seeds(const Chain& chain, const Eigen::Vector3d& target);

// How far q is from the joint limits: the smallest over the joints of
// min(q - lower, upper - q) / (upper - lower), 0.5 at the middle of every
// range, 0 on a limit, < 0 outside; joints without finite limits, or with
// lower == upper, do not count (0.5 if none counts).
double limit_margin(const Chain& chain, const Eigen::VectorXd& q);

struct StartConfiguration {
  Eigen::VectorXd q;          // the start joints
  int seed = -1;              // index into start_seeds() of the seed that gave q
  int seeds_tried = 0;        // IK runs made (1 when weld_seed converged)
  double limit_margin = 0.0;  // limit_margin(chain, q)
};

// The start configuration for the pose `target` (base frame), as ProgramPlayer
// chooses it (see there), with `options` for each IK. Throws
// std::runtime_error when no seed converges within the limits: "program: start
// pose at (x, y, z) m, orientation quaternion (w, x, y, z) (...) in '<root>',
// is not reachable by arm '<URDF robot name>' (<root> -> <tip>, <n> joints):
// none of <k> IK seeds converged; best residual <e> m, <a> rad (seed <i>)",
// the residual the one of the seed that came closest (the smallest
// |position error|^2 + |orientation error|^2).
StartConfiguration choose_start(const Chain& chain, const Eigen::Isometry3d& target, const IkOptions& options);

}  // namespace rectify::control

// The settings of the controller side of a cell: the robot description the
// controller needs, the seam geometry and program the taught path is built
// from, the sensor, and the control law. Plain data with the paper's
// defaults; the scenario loader (rectify_scenario/scenario.hpp) and the
// controller-config loader fill them from TOML and name the key of every
// value they refuse.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "rectify_control/cell_params.hpp"

namespace rectify::control {

// Controller gains: kp in (kKpMin, kKpMax], ki_per_sample in
// [kKiPerSampleMin, kKiPerSampleMax]. kp > -1 keeps Theorem 1's
// tau = (1 + kp) / ki positive; kKpMax is librectify's RECTIFY_KP_MAX; a
// per-sample integral gain above 2 is unstable even without loop delay.
constexpr double kKpMin = -1.0;  // exclusive
constexpr double kKpMax = 10.0;
constexpr double kKiPerSampleMin = 0.0;
constexpr double kKiPerSampleMax = 2.0;
// "" when both gains are in range, else "kp: must be in (-1, 10] (got nan)"
// or the same for ki_per_sample: the scenario check and the controller
// process's check of runtime PARAMS use the same ranges.
std::string check_gains(double kp, double ki_per_sample);

// Size limits, so that no scenario sizes a huge allocation or a mesh Bullet
// cannot index (see also kMaxSeamPoints in seam.hpp).
constexpr double kMaxSeamLength_m = 3.0;  // any shape
constexpr std::size_t kMaxPolylinePoints = 1000;
constexpr double kMinSegmentLength_m = 0.001;       // polyline
constexpr double kSeamClearance_m = 0.01;           // parts of a polyline (and an arc's ends) at least this far apart
constexpr double kMaxCoordinate_m = 10.0;           // |x|, |y|, |z| of seam points, robot base at 0
constexpr std::int64_t kMaxProgramTicks = 1000000;  // lead-in, seam and lead-out, in servo ticks

// The robot: its arm (the chain, the rates, the command lag and the
// simulated arm's model: cell_params.hpp) and what a scenario adds to it.
struct RobotSettings : ArmParams {
  std::string urdf = "urdf/er10l_c10.urdf";  // relative paths: to the source tree
  // The robot's own bound on a command's move at the tool per servo tick
  // (what it follows of an external command, as RSI and EGM limit a
  // correction), m and rad; commands beyond it, or beyond the URDF joint
  // velocity limits, are followed at the limit and reported.
  double max_command_step_m = 1e-4;
  double max_command_step_rad = 1e-3;
};

struct SeamSettings {
  // "line" (start -> start + length along direction), "polyline" (points), "arc".
  std::string shape = "line";
  std::array<double, 3> start{1.0, -0.25, 0.25};   // world, m
  std::array<double, 3> direction{0.0, 1.0, 0.0};  // unit, world
  double length_m = 0.5;
  std::vector<std::array<double, 3>> points;  // polyline only
  double arc_radius_m = 0.4;                  // arc only: signed curvature radius
  // arc only: "plate" turns in the plate plane (r > 0 turns left); "vertical"
  // bends out of it, about the lateral axis (r > 0 bends up), the plates with it.
  std::string arc_plane = "plate";
  double waviness_amplitude_m = 0.0;
  double waviness_wavelength_m = 0.05;
  uint64_t waviness_seed = 1;
  double plate_thickness_m = 0.003;
  double plate_width_m = 0.06;
  // The plates' roll about the seam (right-handed about the direction of
  // travel), linear from the start to the end: the tool tilt the seam needs
  // drifts by their difference. rad.
  double plate_tilt_start_rad = 0.0;
  double plate_tilt_end_rad = 0.0;
};

// The sensor: LaserSensorParams (cell_params.hpp), as the simulator reads it.

struct ProgramSettings {
  // "seam": the nominal seam shape moved laterally by D(s);
  // "chord": a straight line from the seam's start to its end (plus D1, D2),
  // as a path taught by two points would be.
  std::string path = "seam";
  double d1_m = 0.0;     // taught-path offset from the seam at the start (lateral, m)
  double d2_m = -0.008;  // ... and at the end
  double speed_m_s = 0.005;
  double lead_in_s = 0.5;  // time at the start point before moving
  double lead_out_s = 0.5;
};

struct ControllerSettings {
  bool enabled = true;
  double kp = 0.0;
  double ki_per_sample = 0.1;  // the paper's per-sample gain; ki (1/s) = this x sensor rate
  // When kp * x_E acts between samples: "hold" (until the next sample, Theorem 1's
  // continuous PI) or "pulse" (on the first servo step after each sample only;
  // rectify_proportional in rectify.h).
  std::string proportional = "hold";
  // Control law: "pi" (the paper's), "predictive" or "seam" (the seam model in
  // the base frame; RECTIFY_MODE_SEAM_MODEL); rectify_mode in rectify.h.
  std::string mode = "pi";
  double predict_alpha = 0.1;
  double predict_beta = 0.5 * 0.1 * 0.1 / (2.0 - 0.1);
  // "seam": the fit's bandwidth, the merge spacing, the extrapolation bound and
  // the gap that is reported, all m of path (rectify_config's seam_*).
  double seam_fit_length_m = 0.01;
  double seam_point_spacing_m = 1e-4;
  double seam_extrapolation_max_m = 0.005;
  double seam_gap_m = 0.003;
  // "seam": ry and/or rz (bits 0x10, 0x20) set from the model's fitted seam
  // direction (rectify_config's seam_direction_axes), whatever `axes` says.
  uint32_t seam_direction_axes = 0;
  // Command to effect at the tool, s; < 0: the robot's command_lag_s plus one servo period.
  double actuator_delay_s = -1.0;
  uint32_t axes = 0x06;  // corrected task axes (y, z)
  double task_limit_m = 0.02;
  double joint_bound_rad = 0.35;
  double joint_rate_rad_s = 0.5;
  double stale_timeout_s = 0.3;
  double ramp_out_after_s = 1.0;
  double ramp_out_duration_s = 1.0;
  // Motion safety (rectify.h): the most the command moves in one servo tick,
  // at the measurement frame's origin and per joint; the takeover bound; and
  // the step interval that counts as a servo gap.
  double max_step_linear_m = 1e-4;
  double max_step_angular_rad = 1e-3;
  double max_step_joint_rad = 0.005;
  double takeover_linear_m = 0.03;
  double takeover_angular_rad = 0.2;
  double max_servo_gap_s = 0.02;
  // The controller process's watchdog on the robot (not librectify's): a
  // robot whose tool is further than this from the last command it was sent
  // is not following (its commands lost on the way, its external guidance
  // left) and is taken over again from its measured joints, so the commands
  // never get further than this from where it stands (if it stood still for
  // the actuator delay: FollowingWatchdog in robot_link.hpp). m at the tool point; 0: off; -1:
  // automatic (following_error_bound_m in controller_core.hpp: 3.3 mm for
  // the simulated cell's 44 ms delay).
  double max_following_error_m = -1.0;
};

}  // namespace rectify::control

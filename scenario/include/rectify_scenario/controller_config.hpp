// The controller configuration of bridge mode: what rectify-controller needs
// to correct a real robot that plays its own program, read from TOML. No
// seam, speed or taught path: the robot streams its programmed joints every
// servo tick (rectify::robot_state_t), and the controller answers with the
// corrected ones. Unknown keys and out-of-range values are errors that name
// the key (the [controller] table is the scenario's, key for key).
//
//   [robot]       urdf, base_link, tool_link, servo_rate_hz, command_lag_s
//   [sensor]      rate_hz, fov_m, look_ahead_m (the laser plane ahead of the tool point along
//                 the measurement frame's x: the seam model's seam_sensor_point_m), mount_xyz_m, mount_rpy_rad
//   [controller]  as in a scenario (gains, law, limits, timing, motion safety)
//   [channels]    prefix, robot_state, seam_offset, joint_command, status, params
#pragma once

#include <array>
#include <string>

#include "rectify_control/settings.hpp"
#include "rectify_scenario/scenario.hpp"

namespace rectify {

struct ControllerChannels {
  std::string prefix;  // applied to the names left at their defaults (RECTIFY_ -> <prefix>...)
  std::string robot_state = "RECTIFY_ROBOT_STATE";
  std::string seam_offset = "RECTIFY_SEAM_OFFSET";
  std::string joint_command = "RECTIFY_JOINT_COMMAND";
  std::string status = "RECTIFY_STATUS";
  std::string params = "RECTIFY_PARAMS";
};

struct ControllerConfig {
  // Only the URDF, the links, the servo rate and the command lag are used.
  control::RobotSettings robot;
  // Only the rate (the paper's per-sample gains) and the field of view (the
  // plausibility bound) are used.
  control::LaserSensorParams sensor;
  // The measurement frame relative to the tool link: translation (m) and
  // roll-pitch-yaw about x, y, z (rad, applied z * y * x). Zero: the sensor
  // reports in the tool frame.
  std::array<double, 3> mount_xyz_m{0.0, 0.0, 0.0};
  std::array<double, 3> mount_rpy_rad{0.0, 0.0, 0.0};
  // The seam_offset_t.sensor_id to follow, and no other (rectify-controller
  // --seam-sensor-id); empty: the first sensor with an accepted sample.
  std::string sensor_id;
  control::ControllerSettings controller;
  ControllerChannels channels;
};

// Reads a TOML file over the defaults; throws ScenarioError naming the key,
// or the path when it is not a readable regular file.
ControllerConfig load_controller_config(const std::string& path);
// Same, from TOML text; `origin` names it in messages.
ControllerConfig parse_controller_config(const std::string& toml_text, const std::string& origin = "<string>");
// The range checks (also applied after flags override values).
void validate(const ControllerConfig& c);
// The [robot], [sensor] and [controller] parts of a scenario, for running its
// cell in bridge mode (what a controller config for that cell would hold),
// with sensor.id the simulated laser's (kSimulatedSensorId).
ControllerConfig controller_config_of(const Scenario& s);
// As TOML text that parse_controller_config reads back to the same values.
std::string to_toml(const ControllerConfig& c);

}  // namespace rectify

// The rectify-controller process without its command line: librectify over
// LCM, in one of two modes.
//
//   scenario mode: the controller plays the taught program of a scenario
//     itself and answers JOINT_STATE (the simulated cell's way);
//   bridge mode: the robot plays its own program and streams, every servo
//     tick, its measured and programmed joints (ROBOT_STATE, robot_state_t);
//     the controller knows nothing of the seam or the path.
//
// Either way it answers each state of the robot stream it has locked onto
// (RobotLink) with a JOINT_COMMAND (programmed + correction) and a STATUS,
// and takes SEAM_OFFSET and runtime PARAMS. The control math uses the
// messages' timestamps and ticks only, never this process's clock. Kept
// apart from main() so tests and fuzzers can drive it over an in-process
// LCM (memq://).
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>

#include "common/lcm_app.hpp"
#include "common/realtime.hpp"
#include "rectify_control/settings.hpp"

namespace rectify::apps {

struct ControllerOptions {
  std::string url;
  // Scenario mode: exit after answering the program's last tick. Bridge mode
  // (the end of a robot's program is its own): exit once the locked robot has
  // been silent for exit_when_idle_s (0: never).
  bool exit_at_end = false;
  double exit_when_idle_s = 0.0;
  bool quiet = false;
  // An answer (JOINT_COMMAND) later than this after its state was due is a
  // deadline miss (STATUS deadline_misses); <= 0: half a servo period.
  int64_t response_budget_us = 0;
  RealtimeOptions rt;
  std::string realtime_in_effect = "normal scheduling";  // what apply_realtime() gave
  // Non-empty: the servo loop's channels also over this Unix socket, which
  // rectify-sim listens on (common/message_bus.hpp).
  std::string loop_socket;
  // Non-empty: follow only the seam sensor of this seam_offset_t.sensor_id;
  // empty: the first one with an accepted sample (SensorLock).
  std::string seam_sensor_id;
  // The random share of a stand-by's wait (CommandArbiter) from this seed;
  // 0: one of its own per process (two controllers must not draw alike).
  uint64_t standby_wait_seed = 0;
};

// What the controller is made of: settings only, no files.
struct ControllerSetup {
  control::RobotSettings robot;       // urdf (resolved path), links, servo rate, command lag
  control::LaserSensorParams sensor;  // rate and field of view
  control::ControllerSettings controller;
  Eigen::Isometry3d mount = Eigen::Isometry3d::Identity();  // measurement frame relative to the tool link
  // Scenario mode: the taught path the controller plays itself. Unset: bridge mode.
  struct Program {
    control::SeamSettings seam;
    control::ProgramSettings program;
  };
  std::optional<Program> program;
};

class ControllerNode {
 public:
  // Keeps copies of o, setup and ch; lcm must outlive the node.
  ControllerNode(const ControllerOptions& o, const ControllerSetup& setup, const Channels& ch, lcm::LCM& lcm);
  ~ControllerNode();
  ControllerNode(const ControllerNode&) = delete;
  ControllerNode& operator=(const ControllerNode&) = delete;

  // Handles LCM until a stop is requested (or the end above); prints the summary.
  int run();

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rectify::apps

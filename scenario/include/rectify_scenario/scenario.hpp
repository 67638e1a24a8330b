// Scenario: everything one simulated seam-tracking run needs (robot, seam,
// sensor, program, controller), read from a TOML file. Defaults are the
// paper's set-up (docs/method.md §11; every key in docs/reference.md).
// Unknown keys and out-of-range values are errors that name the key.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

#include "rectify_control/settings.hpp"

namespace rectify {

using control::ControllerSettings;
using control::LaserSensorParams;
using control::ProgramSettings;
using control::RobotSettings;
using control::SeamSettings;

struct ScenarioError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The seam_offset_t.sensor_id of rectify-sim's laser sensor; the bridge
// configuration of a simulated cell (controller_config_of) follows it only.
inline constexpr const char* kSimulatedSensorId = "rectify-sim laser";

struct RunSettings {
  uint64_t seed = 1;
  std::string csv;  // empty: no CSV
};

struct Scenario {
  RobotSettings robot;
  SeamSettings seam;
  LaserSensorParams sensor;
  ProgramSettings program;
  ControllerSettings controller;
  RunSettings run;

  // Continuous integral gain, 1/s.
  double ki() const { return controller.ki_per_sample * sensor.rate_hz; }
  // A data path from a scenario or a program's default (robot.urdf,
  // "scenarios/paper.toml"): rectify::data_path (data_path.hpp), which tries
  // $RECTIFY_DATA_DIR, the install tree beside the executable, the source tree.
  static std::string resolve(const std::string& path);
};

// Reads a TOML file over the defaults; throws ScenarioError naming the key,
// or the path when it is not a readable regular file.
Scenario load_scenario(const std::string& path);
// Same, from TOML text (for tests); `origin` names it in messages.
Scenario parse_scenario(const std::string& toml_text, const std::string& origin = "<string>");
// The scenario as TOML text that parse_scenario reads back to the same values
// (doubles with 17 significant digits), e.g. to hand one run to the processes.
std::string to_toml(const Scenario& s);
// Range checks of a whole scenario (also applied after flags override values):
// every number finite and within a physical range, the seam geometry one the
// workpiece and sensor can be built on, the program a bounded number of
// servo ticks. Throws ScenarioError "key: must be <rule> (got <value>)".
void validate(const Scenario& s);

}  // namespace rectify

// The rectify-controller process without its command line: program playback
// plus librectify over LCM. Subscribes JOINT_STATE, SEAM_OFFSET and PARAMS;
// answers every joint state with a JOINT_COMMAND and a STATUS. The control
// math uses the messages' timestamps and ticks only, never this process's
// clock. Kept apart from main() so tests and fuzzers can drive it over an
// in-process LCM (memq://).
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <cmath>
#include <memory>
#include <string>

#include "common/lcm_app.hpp"
#include "rectify_sim/scenario.hpp"

namespace rectify::apps {

struct ControllerOptions {
  std::string scenario = rectify::sim::Scenario::resolve("scenarios/paper.toml");
  std::string url;
  bool exit_at_end = false;
  bool quiet = false;
  double kp = NAN, ki = NAN;
  std::string proportional, mode;
  bool uncorrected = false;
};


class ControllerNode {
 public:
  ControllerNode(const ControllerOptions& o, const rectify::sim::Scenario& s, const Channels& ch, lcm::LCM& lcm);
  ~ControllerNode();
  ControllerNode(const ControllerNode&) = delete;
  ControllerNode& operator=(const ControllerNode&) = delete;

  // Handles LCM until a stop is requested (or, with exit_at_end, the program ends); prints the summary.
  int run();

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rectify::apps

// The rectify-sim process without its command line: the simulated robot cell over LCM. Publishes joint
// state (every servo tick), seam offsets (when the sensor delivers them,
// after its latency) and ground truth; applies joint commands.
//
// Each tick, in this order (the in-process loop's order, so a lockstep run
// gives the same numbers): seam offsets due now, SIM_TRUTH, JOINT_STATE; then
// the command for this tick is applied and the physics advances.
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <cstdint>
#include <memory>
#include <string>

#include "common/lcm_app.hpp"
#include "common/realtime.hpp"
#include "rectify_scenario/scenario.hpp"

namespace rectify::apps {

struct SimOptions {
  std::string scenario = rectify::Scenario::resolve("scenarios/paper.toml");
  std::string url;
  std::string mode = "lockstep";
  double command_timeout_ms = -1;  // default: 100 ms real-time, 2000 ms lockstep
  double wait_controller_s = 10.0;
  double duration_s = -1;  // default: the program's duration
  double max_rtf = 0;      // lockstep: at most this many simulated seconds per wall second (0: no limit)
  int64_t seed = -1;
  double sensor_stop_s = -1;
  double drop_seam = 0, duplicate_seam = 0, reorder_seam = 0;
  // The cell's clock stepped (an NTP step, an operator): every time stamp
  // taken at or after clock_step_at_s (simulated) is published this much off.
  double clock_step_ms = 0, clock_step_at_s = 0;
  // The cell's clock runs at this many times the simulated time (every time
  // stamp scaled by it): a robot ticking at another rate than configured.
  double clock_rate = 1.0, clock_rate_until_s = 1e300;  // (until then, right after it)
  // ROBOT_STATE's path distance off by this much (m) from path_jump_at_s on,
  // for path_jump_ticks ticks (0: from then on): a robot's glitch or reset.
  double path_jump_m = 0, path_jump_at_s = 0;
  int64_t path_jump_ticks = 0;
  uint64_t fault_seed = 1;
  std::string csv, summary;
  bool quiet = false;
  bool robot_state = true;  // also publish ROBOT_STATE (measured + programmed joints) for a bridge-mode controller
  RealtimeOptions rt;
  std::string realtime_in_effect = "normal scheduling";  // what apply_realtime() gave
  // Non-empty: the servo loop's channels also over this Unix socket, listened
  // on here for one rectify-controller (common/message_bus.hpp).
  std::string loop_socket;
};

class SimNode {
 public:
  // Keeps copies of o and ch (and what it needs of s); lcm must outlive the node.
  SimNode(const SimOptions& o, const rectify::Scenario& s, const Channels& ch, lcm::LCM& lcm);
  ~SimNode();
  SimNode(const SimNode&) = delete;
  SimNode& operator=(const SimNode&) = delete;

  // Runs the cell to the end (or a stop request); 3 when no controller showed up in lockstep mode.
  int run();
  // Prints the summary and writes the CSV and JSON files asked for.
  void report();

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rectify::apps

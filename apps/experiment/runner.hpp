// rectify-experiment's runner: one scenario run, in this process (the
// closed loop of rectify_sim) or over LCM (rectify-controller + rectify-sim
// as two processes in lockstep).
#pragma once

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>

#include "rectify_scenario/scenario.hpp"
#include "rectify_sim/closed_loop.hpp"

namespace rectify::experiment {

struct LcmOptions {
  bool enabled = false;
  std::string url;                      // empty: LCM's default (udpm, ttl=0: stays on this host)
  bool bridge = false;                  // controllers in bridge mode (controller configuration only)
  bool loop_socket = false;             // the servo loop also over a Unix socket (--loop-socket of both)
  std::filesystem::path work_dir;       // per-run scenario, CSV and logs
  std::string sim_exe, controller_exe;  // the programs run (lcm_programs)
};

// Sets o.sim_exe and o.controller_exe: the programs beside the running
// executable if they are there (an installed bin/), else the build tree's
// (compiled in); left empty when this build has none.
void lcm_programs(LcmOptions& o);

// The run as two processes over LCM (lockstep: the same numbers as in
// process for the same seed). Each run has its own channel prefix and work
// directory (o.work_dir / run<index>), so parallel runs do not hear each other.
sim::RunResult run_over_lcm(const Scenario& s, std::size_t index, const LcmOptions& o);

// One run: over LCM when o.enabled (its summary's wall_s is then the wall
// time of the two processes), else in process with `progress` (0..1).
sim::RunResult run_one(const Scenario& s, std::size_t index, const LcmOptions& o,
                       const std::function<void(double)>& progress);

}  // namespace rectify::experiment

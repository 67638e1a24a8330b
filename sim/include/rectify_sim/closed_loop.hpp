// One simulated seam-tracking run, sim and controller in one process (no
// LCM). The loop body is `LoopStep`: the multi-process run drives the same
// Plant and ControllerCore calls in the same order over LCM.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "rectify_control/controller_core.hpp"
#include "rectify_control/program.hpp"
#include "rectify_records/records.hpp"
#include "rectify_sim/plant.hpp"
#include "rectify_scenario/scenario.hpp"

namespace rectify::sim {

using namespace rectify::control;

struct RunResult {
  RunSummary summary;
  std::vector<TickRecord> ticks;
};

// Plant + controller core, advanced one tick at a time in the canonical order:
// deliver due seam samples, hand the joint state to the controller, apply
// its command, advance the physics.
class LoopStep {
 public:
  explicit LoopStep(const Scenario& scenario);
  bool done() const { return plant_->tick() >= program_->ticks(); }
  TickRecord step();
  Plant& plant() { return *plant_; }
  ControllerCore& core() { return *core_; }
  ProgramPlayer& program() { return *program_; }
  const Chain& chain() const { return chain_; }

 private:
  Chain chain_;
  std::unique_ptr<ProgramPlayer> program_;
  std::unique_ptr<ControllerCore> core_;
  std::unique_ptr<Plant> plant_;
  Eigen::VectorXd last_command_;
  Eigen::VectorXd last_programmed_;
};

// Runs the whole program. `progress` (optional) is called with the fraction done.
RunResult run_in_process(const Scenario& scenario, const std::function<void(double)>& progress = {});

}  // namespace rectify::sim

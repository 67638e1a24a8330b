#include "rectify_sim/closed_loop.hpp"

#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace rectify::sim {

LoopStep::LoopStep(const Scenario& scenario)
    : chain_(Chain::from_urdf_file(Scenario::resolve(scenario.robot.urdf), scenario.robot.base_link,
                                   scenario.robot.tool_link)) {
  program_ = std::make_unique<ProgramPlayer>(chain_, scenario.seam, scenario.program, scenario.robot.servo_rate_hz);
  core_ = std::make_unique<ControllerCore>(scenario.controller, scenario.sensor, scenario.robot, chain_);
  plant_ = std::make_unique<Plant>(scenario, chain_, program_->start_joints());
  last_command_ = program_->start_joints();
}

TickRecord LoopStep::step() {
  TickRecord r;
  const JointStateSample js = plant_->joint_state();
  r.tick = js.tick;
  r.t_s = static_cast<double>(js.utime) * 1e-6;
  SeamMeasurement m;
  while (plant_->pop_delivered(m)) {
    core_->on_seam(m.capture_utime, m.seq, m.valid_mask, m.offset);
    r.measured = true;
    r.measured_valid = (m.valid_mask & (kAxisY | kAxisZ)) != 0;
    r.measured_y_m = m.offset[1];
    r.measured_z_m = m.offset[2];
    r.measured_capture_utime = m.capture_utime;
  }
  const CommandSample& cmd =
      core_->step(js.tick, js.utime, program_->joints_at_tick(js.tick), js.position,
                  program_->path_distance(static_cast<double>(js.tick) * program_->servo_period_s()));
  const TruthSample truth = plant_->truth();
  r.path_distance_m = truth.path_distance;
  r.true_y_m = truth.error[1];
  r.true_z_m = truth.error[2];
  r.true_rx_rad = truth.error[3];
  r.true_ry_rad = truth.error[4];
  if (truth.sensor_plane_found) r.sensor_plane_true_y_m = truth.sensor_plane_error[1];
  r.correction_y_m = cmd.out.task_correction[1];
  r.correction_z_m = cmd.out.task_correction[2];
  r.state = cmd.out.state;
  r.limits = cmd.out.limits;
  r.joint_lag_rad = (last_command_ - js.position).cwiseAbs().maxCoeff();
  // Moving = the programmed joints changed since the last tick: the same
  // rule a log report applies to JOINT_COMMAND messages.
  r.moving = last_programmed_.size() == cmd.programmed.size() && last_programmed_ != cmd.programmed;
  last_programmed_ = cmd.programmed;
  plant_->command(cmd.commanded);
  last_command_ = cmd.commanded;
  plant_->advance();
  return r;
}

RunResult run_in_process(const Scenario& scenario, const std::function<void(double)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  LoopStep loop(scenario);
  RunResult result;
  const int64_t total = loop.program().ticks();
  result.ticks.reserve(static_cast<size_t>(total));
  int64_t next_report = 0;
  while (!loop.done()) {
    result.ticks.push_back(loop.step());
    if (progress && result.ticks.size() >= static_cast<size_t>(next_report)) {
      progress(static_cast<double>(result.ticks.size()) / static_cast<double>(total));
      next_report += total / 100 + 1;
    }
  }
  result.summary = summarise(result.ticks);
  const auto* stats = rectify_get_stats(&loop.core().controller());
  for (uint32_t n : stats->rejected) result.summary.rejected += n;
  result.summary.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (loop.plant().captures())
    result.summary.rays_per_measurement =
        static_cast<double>(loop.plant().rays_cast()) / static_cast<double>(loop.plant().captures());
  result.summary.worst_ik_error_m = loop.program().worst_ik_error_m();
  if (progress) progress(1.0);
  return result;
}

}  // namespace rectify::sim

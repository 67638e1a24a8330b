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
  core_ = std::make_unique<ControllerCore>(scenario, chain_);
  plant_ = std::make_unique<Plant>(scenario, core_->program().start_joints());
  last_command_ = core_->program().start_joints();
}

TickRecord LoopStep::step() {
  TickRecord r;
  const JointStateSample js = plant_->joint_state();
  r.tick = js.tick;
  r.t_s = static_cast<double>(js.utime) * 1e-6;
  SeamMeasurement m;
  while (plant_->pop_delivered(m)) {
    core_->on_seam(m);
    r.measured = true;
    r.measured_valid = (m.valid_mask & (kAxisY | kAxisZ)) != 0;
    r.measured_y_m = m.offset[1];
    r.measured_z_m = m.offset[2];
    r.measured_capture_utime = m.capture_utime;
  }
  const CommandSample& cmd = core_->on_joint_state(js.tick, js.utime, js.position);
  const TruthSample truth = plant_->truth();
  r.path_distance_m = truth.path_distance;
  r.true_y_m = truth.error[1];
  r.true_z_m = truth.error[2];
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

RunSummary summarise(const std::vector<TickRecord>& ticks) {
  RunSummary s;
  double sum_m = 0, sum_t = 0, sum_tz = 0;
  for (const auto& r : ticks) {
    if (!r.moving) continue;
    ++s.ticks_moving;
    sum_t += r.true_y_m * r.true_y_m;
    sum_tz += r.true_z_m * r.true_z_m;
    s.max_true_mm = std::max(s.max_true_mm, std::fabs(r.true_y_m) * 1e3);
    s.max_joint_lag_rad = std::max(s.max_joint_lag_rad, r.joint_lag_rad);
    if (r.measured) {
      if (!r.measured_valid) {
        ++s.samples_invalid;
        continue;
      }
      ++s.samples_measured;
      sum_m += r.measured_y_m * r.measured_y_m;
      s.max_measured_mm = std::max(s.max_measured_mm, std::fabs(r.measured_y_m) * 1e3);
    }
  }
  if (s.samples_measured) s.rms_measured_mm = std::sqrt(sum_m / static_cast<double>(s.samples_measured)) * 1e3;
  if (s.ticks_moving) {
    s.rms_true_mm = std::sqrt(sum_t / static_cast<double>(s.ticks_moving)) * 1e3;
    s.rms_true_z_mm = std::sqrt(sum_tz / static_cast<double>(s.ticks_moving)) * 1e3;
  }
  if (!ticks.empty()) s.simulated_s = ticks.back().t_s;
  return s;
}

RunResult run_in_process(const Scenario& scenario, const std::function<void(double)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  LoopStep loop(scenario);
  RunResult result;
  const int64_t total = loop.core().program().ticks();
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
  result.summary.worst_ik_error_m = loop.core().program().worst_ik_error_m();
  if (progress) progress(1.0);
  return result;
}

std::string summary_json(const RunSummary& s, const std::string& extra) {
  std::ostringstream f;
  f.precision(17);
  f << "{\"rms_measured_mm\": " << s.rms_measured_mm << ", \"max_measured_mm\": " << s.max_measured_mm
    << ", \"rms_true_mm\": " << s.rms_true_mm << ", \"max_true_mm\": " << s.max_true_mm
    << ", \"rms_true_z_mm\": " << s.rms_true_z_mm << ", \"samples_measured\": " << s.samples_measured
    << ", \"samples_invalid\": " << s.samples_invalid << ", \"ticks_moving\": " << s.ticks_moving
    << ", \"simulated_s\": " << s.simulated_s << ", \"wall_s\": " << s.wall_s
    << ", \"rays_per_measurement\": " << s.rays_per_measurement;
  if (!extra.empty()) f << ", " << extra;
  f << "}\n";
  return f.str();
}

void write_csv(const std::string& path, const std::vector<TickRecord>& ticks) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write CSV " + path);
  f << "tick,t_s,path_distance_m,moving,measured,measured_valid,measured_y_m,measured_z_m,"
       "true_y_m,true_z_m,correction_y_m,correction_z_m,joint_lag_rad,state,limits\n";
  f.precision(17);
  for (const auto& r : ticks) {
    f << r.tick << ',' << r.t_s << ',' << r.path_distance_m << ',' << r.moving << ',' << r.measured << ','
      << r.measured_valid << ',' << r.measured_y_m << ',' << r.measured_z_m << ',' << r.true_y_m << ','
      << r.true_z_m << ',' << r.correction_y_m << ',' << r.correction_z_m << ',' << r.joint_lag_rad << ','
      << r.state << ',' << r.limits << '\n';
  }
  // A full disk shows only here: the stream fails on flush or close.
  f.close();
  if (f.fail()) throw std::runtime_error("writing CSV " + path + " failed");
}

}  // namespace rectify::sim

namespace rectify::sim {

std::vector<TickRecord> read_csv(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot read CSV " + path);
  std::string line;
  std::getline(f, line);  // header
  std::vector<TickRecord> ticks;
  long number = 1;
  while (std::getline(f, line)) {
    ++number;
    if (line.empty()) continue;
    std::istringstream in(line);
    TickRecord r;
    char c = 0;
    int moving = 0, measured = 0, valid = 0;
    in >> r.tick >> c >> r.t_s >> c >> r.path_distance_m >> c >> moving >> c >> measured >> c >> valid >> c >>
        r.measured_y_m >> c >> r.measured_z_m >> c >> r.true_y_m >> c >> r.true_z_m >> c >> r.correction_y_m >> c >>
        r.correction_z_m >> c >> r.joint_lag_rad >> c >> r.state >> c >> r.limits;
    if (!in) throw std::runtime_error(path + ":" + std::to_string(number) + ": not a rectify tick row");
    r.moving = moving != 0;
    r.measured = measured != 0;
    r.measured_valid = valid != 0;
    ticks.push_back(r);
  }
  return ticks;
}

}  // namespace rectify::sim

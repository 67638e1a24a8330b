// rectify-report: the summary and plots of a run from an lcm-logger log,
// simulated or a real robot's, using the project's message types. The
// numbers come from the same summarise() as the live run, so a log of a
// lockstep run reports exactly what rectify-sim printed.
#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>
#include <rectify/joint_command_t.hpp>
#include <rectify/joint_state_t.hpp>
#include <rectify/rectify_status_t.hpp>
#include <rectify/seam_offset_t.hpp>
#include <rectify/sim_truth_t.hpp>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <vector>

#include "common/lcm_app.hpp"
#include "rectify_sim/closed_loop.hpp"

using rectify::apps::Channels;
using rectify::sim::TickRecord;

namespace {

struct TickData {
  TickRecord rec;
  bool have_state = false, have_truth = false, have_command = false;
  std::vector<double> programmed;
};

template <typename T>
bool decode(const lcm::LogEvent* ev, T& msg) {
  return msg.decode(ev->data, 0, ev->datalen) == ev->datalen;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"rectify-report: summary (RMS and max of the lateral x_E, measured and true) and plots of a run\n"
               "recorded with lcm-logger. Works on a real robot's log too (no SIM_TRUTH: measured only)."};
  std::string log_path, csv, plot, json;
  Channels ch;
  bool no_plot = false;
  app.add_option("log", log_path, "lcm-logger log file")->required()->check(CLI::ExistingFile);
  app.add_option("--csv", csv, "write the reconstructed ticks to this CSV (as rectify-run --csv)");
  app.add_option("--plot", plot, "PNG to write (default: <log>.png)");
  app.add_option("--summary-json", json, "write the summary as JSON to this file");
  app.add_flag("--no-plot", no_plot, "do not make the PNG");
  ch.add_flags(app);
  CLI11_PARSE(app, argc, argv);
  ch.finish();

  lcm::LogFile log(log_path, "r");
  if (!log.good()) {
    std::fprintf(stderr, "error: cannot read LCM log %s\n", log_path.c_str());
    return 2;
  }
  std::map<int64_t, TickData> ticks;
  std::vector<rectify::seam_offset_t> pending;  // seam offsets wait for the next joint state
  std::map<std::string, long> counts, undecodable;
  int64_t first_utime = -1;
  const rectify::apps::Channels& c = ch;
  while (const lcm::LogEvent* ev = log.readNextEvent()) {
    ++counts[ev->channel];
    if (ev->channel == c.seam_offset) {
      rectify::seam_offset_t m{};
      if (!decode(ev, m)) { ++undecodable[ev->channel]; continue; }
      pending.push_back(m);
    } else if (ev->channel == c.joint_state) {
      rectify::joint_state_t m{};
      if (!decode(ev, m)) { ++undecodable[ev->channel]; continue; }
      TickData& t = ticks[m.tick];
      if (t.have_state) continue;  // re-published (lockstep) state
      t.have_state = true;
      t.rec.tick = m.tick;
      if (first_utime < 0) first_utime = m.utime;
      t.rec.t_s = static_cast<double>(m.utime) * 1e-6;
      for (const auto& s : pending) {
        t.rec.measured = true;
        t.rec.measured_valid = (s.valid_mask & (rectify::seam_offset_t::AXIS_Y | rectify::seam_offset_t::AXIS_Z)) != 0;
        t.rec.measured_y_m = s.offset[1];
        t.rec.measured_z_m = s.offset[2];
        t.rec.measured_capture_utime = s.utime;
      }
      pending.clear();
    } else if (ev->channel == c.sim_truth) {
      rectify::sim_truth_t m{};
      if (!decode(ev, m)) { ++undecodable[ev->channel]; continue; }
      TickData& t = ticks[m.tick];
      t.have_truth = true;
      t.rec.path_distance_m = m.path_distance;
      t.rec.true_y_m = m.true_error[1];
      t.rec.true_z_m = m.true_error[2];
    } else if (ev->channel == c.joint_command) {
      rectify::joint_command_t m{};
      if (!decode(ev, m)) { ++undecodable[ev->channel]; continue; }
      TickData& t = ticks[m.tick];
      if (t.have_command) continue;
      t.have_command = true;
      t.programmed = m.programmed;
    } else if (ev->channel == c.status) {
      rectify::rectify_status_t m{};
      if (!decode(ev, m)) { ++undecodable[ev->channel]; continue; }
      if (!ticks.count(m.tick)) continue;  // hello messages before the run
      TickData& t = ticks[m.tick];
      t.rec.correction_y_m = m.task_correction[1];
      t.rec.correction_z_m = m.task_correction[2];
      t.rec.state = m.state;
      t.rec.limits = static_cast<uint32_t>(m.limits);
    }
  }

  // Moving = the programmed joints changed since the previous tick (as in the live loop).
  std::vector<TickRecord> records;
  const std::vector<double>* prev = nullptr;
  bool have_truth = false;
  for (auto& [tick, t] : ticks) {
    if (!t.have_state) continue;
    t.rec.moving = prev && t.have_command && !prev->empty() && *prev != t.programmed;
    if (t.have_command) prev = &t.programmed;
    have_truth = have_truth || t.have_truth;
    records.push_back(t.rec);
  }
  if (records.empty()) {
    std::fprintf(stderr, "error: no %s messages in %s (wrong channel names? see --ch-joint-state)\n",
                 c.joint_state.c_str(), log_path.c_str());
    return 1;
  }
  const rectify::sim::RunSummary m = rectify::sim::summarise(records);
  std::printf("rectify-report %s: %zu ticks, %.1f s\n", log_path.c_str(), records.size(), m.simulated_s - records.front().t_s);
  for (const auto& [name, n] : counts)
    std::printf("  %-24s %8ld messages%s\n", name.c_str(), n,
                undecodable.count(name) ? (" (" + std::to_string(undecodable[name]) + " undecodable)").c_str() : "");
  std::printf("  lateral x_E over the seam    RMS (mm)   max |x_E| (mm)\n");
  std::printf("    measured (sensor, %5lld)  %9.4f   %9.4f\n", static_cast<long long>(m.samples_measured),
              m.rms_measured_mm, m.max_measured_mm);
  if (have_truth)
    std::printf("    true (every tick)         %9.4f   %9.4f\n", m.rms_true_mm, m.max_true_mm);
  else
    std::printf("    true error: no %s in this log (a real robot's): measured only\n", c.sim_truth.c_str());
  std::printf("  invalid frames %lld\n", static_cast<long long>(m.samples_invalid));
  if (!json.empty()) {
    std::ofstream f(json);
    f << rectify::sim::summary_json(m, "\"ticks\": " + std::to_string(records.size()) +
                                           ", \"have_truth\": " + (have_truth ? "true" : "false"));
  }
  const std::string csv_path = !csv.empty() ? csv : (no_plot ? "" : log_path + ".csv");
  if (!csv_path.empty()) rectify::sim::write_csv(csv_path, records);
  if (!no_plot) {
    const std::string png = plot.empty() ? log_path + ".png" : plot;
    const char* py = std::getenv("RECTIFY_PYTHON");
    const std::string python = py ? py : RECTIFY_VENV_PYTHON;
    const std::string cmd = "'" + python + "' '" + RECTIFY_REPORT_PLOT + "' '" + csv_path + "' '" + png + "'" +
                            (have_truth ? "" : " --no-truth");
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "error: plotting failed (%s)\n", cmd.c_str());
      return 1;
    }
    std::printf("  plot: %s\n  ticks CSV: %s\n", png.c_str(), csv_path.c_str());
  }
  return 0;
}

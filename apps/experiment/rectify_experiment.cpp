// rectify-experiment: the paper's experiment (docs/method.md §11) in one process.
// Runs the grid (speeds x ki x kp x repeats), the Fig. 5 case and the
// uncorrected runs on a pool of worker threads, each run with its own Plant
// and Bullet world; prints Tables 1-4 beside the paper's values (measured
// x_E, and separately the true error), the Fig. 5 numbers and the issue's
// acceptance checks; writes runs.csv, tables.md, the Fig. 5 tick CSVs and
// PNG plots (apps/experiment/plot_experiment.py).
#include <CLI/CLI.hpp>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <numeric>
#include <optional>
#include <sstream>
#include <thread>

#include "common/cli.hpp"
#include "experiment.hpp"
#include "rectify_sim/closed_loop.hpp"
#include "rectify_control/kinematics.hpp"
#include "common/plots.hpp"
#include "rectify_scenario/controller_config.hpp"
#include "rectify_scenario/data_path.hpp"
#include "rectify_scenario/scenario.hpp"

extern char** environ;

using namespace rectify;
using namespace rectify::experiment;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

struct RunOutcome {
  rectify::RunSummary summary;
  std::vector<rectify::TickRecord> ticks;  // kept for the Fig. 5 pair only
  std::string error;
};

// ---- a run over LCM: rectify-controller + rectify-sim in lockstep ----------

struct LcmOptions {
  bool enabled = false;
  std::string url;      // empty: LCM's default (udpm, ttl=0: stays on this host)
  bool bridge = false;  // controllers in bridge mode (controller configuration only)
  fs::path work_dir;    // per-run scenario, CSV and logs
  std::string sim_exe, controller_exe;  // the programs run (beside_this_program)
};

// `name` beside the running executable if it is there (an installed bin/),
// else `fallback` (the build tree's, compiled in).
std::string beside_this_program(const std::string& name, const std::string& fallback) {
  const std::string exe = rectify::executable_path();
  if (!exe.empty()) {
    const fs::path sibling = fs::path(exe).parent_path() / name;
    if (access(sibling.c_str(), X_OK) == 0) return sibling.string();
  }
  return fallback;
}

pid_t spawn(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error("cannot start " + args[0] + ": " + std::strerror(rc));
  return pid;
}

int wait_exit(pid_t pid) {
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// The run as two processes over LCM (lockstep: the same numbers as in
// process for the same seed). Each run has its own channel prefix, so
// parallel runs do not hear each other.
sim::RunResult run_over_lcm(const rectify::Scenario& s, size_t index, const LcmOptions& o) {
#if defined(RECTIFY_SIM_EXE) && defined(RECTIFY_CONTROLLER_EXE)
  const fs::path dir = o.work_dir / ("run" + std::to_string(index));
  fs::create_directories(dir);
  const fs::path toml = dir / "scenario.toml", csv = dir / "ticks.csv";
  {
    std::ofstream f(toml);
    f << rectify::to_toml(s);
    apps::cli::close_output(f, toml.string());
  }
  const std::string prefix = "RX" + std::to_string(getpid()) + "_" + std::to_string(index) + "_";
  std::vector<std::string> common{"--prefix", prefix};
  if (!o.url.empty()) common.insert(common.end(), {"--lcm-url", o.url});
  std::vector<std::string> ctl{o.controller_exe, "-q"};
  if (o.bridge) {
    // The controller knows the robot, the sensor and its gains, nothing of the seam or the path.
    const fs::path config = dir / "controller.toml";
    std::ofstream f(config);
    f << rectify::to_toml(rectify::controller_config_of(s));
    apps::cli::close_output(f, config.string());
    ctl.insert(ctl.end(), {"--config", config.string()});
  } else {
    ctl.insert(ctl.end(), {"-s", toml.string(), "--exit-at-end"});
  }
  std::vector<std::string> simp{o.sim_exe, "-s", toml.string(), "--mode", "lockstep", "-q", "--csv",
                                csv.string(), "--wait-controller-s", "30"};
  ctl.insert(ctl.end(), common.begin(), common.end());
  simp.insert(simp.end(), common.begin(), common.end());
  const pid_t c = spawn(ctl, dir / "controller.log");
  const pid_t p = spawn(simp, dir / "sim.log");
  const int sim_rc = wait_exit(p);
  // A bridge-mode controller does not know where the robot's program ends: the run is over when the sim is.
  if (sim_rc != 0 || o.bridge) kill(c, SIGTERM);
  const int ctl_rc = wait_exit(c);
  if (sim_rc != 0 || ctl_rc != 0)
    throw std::runtime_error("over LCM: rectify-sim exit " + std::to_string(sim_rc) + ", rectify-controller exit " +
                             std::to_string(ctl_rc) + " (logs in " + dir.string() + ")");
  sim::RunResult r;
  r.ticks = rectify::read_csv(csv.string());
  r.summary = rectify::summarise(r.ticks);
  return r;
#else
  (void)s, (void)index, (void)o;
  throw std::runtime_error("--lcm: this build has no rectify-sim / rectify-controller (configure with RECTIFY_BUILD_LCM=ON)");
#endif
}

std::string clock_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const long s = std::lround(seconds);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
  return buf;
}

// ---- the worker pool with its progress bar ----------------------------------

class Batch {
 public:
  Batch(const rectify::Scenario& base, const Plan& plan, int jobs, bool show_progress, const LcmOptions& lcm)
      : base_(base), plan_(plan), jobs_(jobs), show_(show_progress), lcm_(lcm), outcomes_(plan.runs.size()),
        fraction_(new std::atomic<double>[plan.runs.size()]) {
    for (size_t i = 0; i < plan.runs.size(); ++i) fraction_[i] = 0.0;
    // Longest runs first: the pool ends with short runs and little idle time.
    order_.resize(plan.runs.size());
    std::iota(order_.begin(), order_.end(), size_t{0});
    std::stable_sort(order_.begin(), order_.end(), [&](size_t a, size_t b) {
      return plan.runs[a].expected_sim_s() > plan.runs[b].expected_sim_s();
    });
    for (const RunSpec& r : plan.runs) total_work_ += r.expected_sim_s();
  }

  // Runs everything; returns the wall time (s).
  double run() {
    const auto t0 = Clock::now();
    std::vector<std::thread> workers;
    for (int w = 0; w < jobs_; ++w) workers.emplace_back([this] { work(); });
    is_tty_ = isatty(STDERR_FILENO) != 0;
    size_t last_reported_decile = 0;
    for (;;) {
      std::unique_lock<std::mutex> lock(mutex_);
      const bool finished =
          done_cv_.wait_for(lock, std::chrono::milliseconds(250), [&] { return done_ == plan_.runs.size(); });
      const size_t done = done_;
      lock.unlock();
      const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
      if (show_) {
        const size_t decile = done * 10 / plan_.runs.size();
        if (is_tty_ || decile > last_reported_decile || finished) draw(done, elapsed, finished);
        last_reported_decile = decile;
      }
      if (finished) break;
    }
    for (auto& w : workers) w.join();
    return std::chrono::duration<double>(Clock::now() - t0).count();
  }

  std::vector<RunOutcome>& outcomes() { return outcomes_; }

 private:
  void work() {
    for (;;) {
      const size_t k = next_.fetch_add(1);
      if (k >= order_.size()) return;
      const size_t i = order_[k];
      const RunSpec& spec = plan_.runs[i];
      RunOutcome& out = outcomes_[i];
      try {
        const rectify::Scenario s = scenario_for(base_, spec);
        const auto t_run = Clock::now();
        sim::RunResult r = lcm_.enabled ? run_over_lcm(s, i, lcm_)
                                        : sim::run_in_process(s, [&](double f) { fraction_[i] = f; });
        if (lcm_.enabled) r.summary.wall_s = std::chrono::duration<double>(Clock::now() - t_run).count();
        out.summary = r.summary;
        if (spec.keep_ticks) out.ticks = std::move(r.ticks);
      } catch (const std::exception& e) {
        out.error = e.what();
      }
      fraction_[i] = 1.0;
      std::lock_guard<std::mutex> lock(mutex_);
      ++done_;
      done_cv_.notify_all();
    }
  }

  void draw(size_t done, double elapsed, bool finished) const {
    double work = 0;
    for (size_t i = 0; i < plan_.runs.size(); ++i) work += fraction_[i] * plan_.runs[i].expected_sim_s();
    const double fraction = std::min(1.0, work / total_work_);
    const double eta = fraction > 0.01 ? elapsed * (1.0 - fraction) / fraction : NAN;
    const int width = 30, filled = static_cast<int>(fraction * width);
    std::fprintf(stderr, "%s  [%.*s%*s] %zu/%zu runs  elapsed %s  ETA %s   ", is_tty_ ? "\r" : "", filled,
                 "##############################", width - filled, "", done, plan_.runs.size(),
                 clock_text(elapsed).c_str(), finished ? "0:00" : clock_text(eta).c_str());
    if (!is_tty_ || finished) std::fputc('\n', stderr);
    std::fflush(stderr);
  }

  const rectify::Scenario& base_;
  const Plan& plan_;
  const int jobs_;
  const bool show_;
  const LcmOptions& lcm_;
  bool is_tty_ = false;
  std::vector<RunOutcome> outcomes_;
  std::unique_ptr<std::atomic<double>[]> fraction_;
  std::vector<size_t> order_;
  double total_work_ = 0;
  std::atomic<size_t> next_{0};
  std::mutex mutex_;
  std::condition_variable done_cv_;
  size_t done_ = 0;
};

// ---- tables -----------------------------------------------------------------

enum class Metric { rms, max };

struct Table {
  std::string title;
  std::vector<std::vector<std::string>> rows;  // first row: header
};

// Paper table number of (metric, speed): RMS at 5 and 10 mm/s are Tables 1-2, max 3-4.
int paper_table_number(Metric metric, double speed_m_s) {
  const int base = metric == Metric::rms ? 1 : 3;
  if (std::fabs(speed_m_s - 0.005) < 1e-12) return base;
  if (std::fabs(speed_m_s - 0.010) < 1e-12) return base + 1;
  return 0;
}

Table make_table(const Plan& plan, const std::vector<CellStats>& cells, Metric metric, double speed, bool truth) {
  Table t;
  const int number = paper_table_number(metric, speed);
  const char* what = truth ? (metric == Metric::rms ? "RMS of the TRUE lateral error" : "max |TRUE lateral error|")
                           : (metric == Metric::rms ? "RMS of the measured x_E" : "max |measured x_E|");
  char title[256];
  std::snprintf(title, sizeof title, "%s%s (mm), v = %g mm/s: %s",
                number ? ("Table " + std::to_string(number) + (truth ? "T" : "") + ". ").c_str() : "", what,
                speed * 1e3, truth ? "sim only (the paper could not measure it)" : "sim (paper)");
  t.title = title;
  std::vector<std::string> header{"ki \\ kp"};
  for (double kp : plan.options.kps) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", kp + 0.0);
    header.push_back(b);
  }
  t.rows.push_back(header);
  for (double ki : plan.options.kis_per_sample) {
    char b[64];
    std::snprintf(b, sizeof b, "%g", ki);
    std::vector<std::string> row{b};
    for (double kp : plan.options.kps) {
      const CellStats* c = find_cell(cells, speed, kp, ki);
      if (!c || c->runs == 0) {
        row.push_back("-");
        continue;
      }
      const double sim_mm = truth ? (metric == Metric::rms ? c->rms_true_mm : c->max_true_mm)
                                  : (metric == Metric::rms ? c->rms_measured_mm : c->max_measured_mm);
      if (truth) {
        std::snprintf(b, sizeof b, "%.4f", sim_mm);
      } else if (c->paper) {
        const double paper_mm = metric == Metric::rms ? c->paper->rms_mm : c->paper->max_mm;
        std::snprintf(b, sizeof b, "%.4f (%.4f)", sim_mm, paper_mm);
      } else {
        std::snprintf(b, sizeof b, "%.4f (-)", sim_mm);
      }
      row.push_back(b);
    }
    t.rows.push_back(row);
  }
  return t;
}

std::vector<Table> all_tables(const Plan& plan, const std::vector<CellStats>& cells, bool truth) {
  std::vector<Table> tables;
  for (Metric m : {Metric::rms, Metric::max})
    for (double v : plan.options.speeds_m_s) tables.push_back(make_table(plan, cells, m, v, truth));
  return tables;
}

void print_table(std::ostream& os, const Table& t) {
  os << "  " << t.title << "\n";
  std::vector<size_t> width(t.rows.front().size(), 0);
  for (const auto& row : t.rows)
    for (size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
  for (const auto& row : t.rows) {
    os << "   ";
    for (size_t c = 0; c < row.size(); ++c)
      os << "  " << std::string(width[c] - row[c].size(), ' ') << row[c];
    os << "\n";
  }
  os << "\n";
}

void markdown_table(std::ostream& os, const Table& t) {
  os << "**" << t.title << "**\n\n";
  for (size_t r = 0; r < t.rows.size(); ++r) {
    os << "|";
    for (const auto& cell : t.rows[r]) os << " " << cell << " |";
    os << "\n";
    if (r == 0) {
      os << "|";
      for (size_t c = 0; c < t.rows[r].size(); ++c) os << (c ? " ---: |" : " --- |");
      os << "\n";
    }
  }
  os << "\n";
}

// ---- files ------------------------------------------------------------------

void write_runs_csv(const fs::path& path, const Plan& plan, const std::vector<RunOutcome>& outcomes,
                    double sensor_rate_hz) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path.string());
  f << "kind,cell,speed_m_s,kp,ki_per_sample,ki_per_s,length_m,d1_m,d2_m,corrected,repeat,seed,"
       "paper_rms_mm,paper_max_mm,rms_measured_mm,max_measured_mm,rms_true_mm,max_true_mm,rms_true_z_mm,"
       "samples_measured,samples_invalid,ticks_moving,rejected,max_joint_lag_rad,simulated_s,wall_s,"
       "rays_per_measurement,worst_ik_error_m\n";
  f.precision(17);
  for (size_t i = 0; i < plan.runs.size(); ++i) {
    const RunSpec& r = plan.runs[i];
    const rectify::RunSummary& s = outcomes[i].summary;
    const auto paper = r.kind == RunKind::grid ? paper_cell(r.speed_m_s, r.kp, r.ki_per_sample) : std::nullopt;
    f << to_string(r.kind) << ',' << r.cell << ',' << r.speed_m_s << ',' << r.kp + 0.0 << ',' << r.ki_per_sample
      << ',' << r.ki_per_sample * sensor_rate_hz << ',' << r.length_m << ',' << r.d1_m << ',' << r.d2_m << ','
      << (r.corrected ? 1 : 0) << ',' << r.repeat << ',' << r.seed << ',';
    if (paper)
      f << paper->rms_mm << ',' << paper->max_mm << ',';
    else
      f << ",,";
    f << s.rms_measured_mm << ',' << s.max_measured_mm << ',' << s.rms_true_mm << ',' << s.max_true_mm << ','
      << s.rms_true_z_mm << ',' << s.samples_measured << ',' << s.samples_invalid << ',' << s.ticks_moving << ','
      << s.rejected << ',' << s.max_joint_lag_rad << ',' << s.simulated_s << ',' << s.wall_s << ','
      << s.rays_per_measurement << ',' << s.worst_ik_error_m << '\n';
  }
  apps::cli::close_output(f, path.string());
}

void write_fig5_fit(const fs::path& path, const Fig5Stats& f, double sensor_latency_s) {
  std::ofstream o(path);
  if (!o) throw std::runtime_error("cannot write " + path.string());
  o.precision(12);
  o << "key,value\n"
    << "d1_m," << f.d1_mm * 1e-3 << "\n"
    << "onset_s," << f.fit.onset_s << "\n"
    << "window_s," << f.fit.window_s << "\n"
    << "tau_fit_s," << f.fit.tau_s << "\n"
    << "settled_m," << f.fit.settled_m << "\n"
    << "amplitude_m," << f.fit.amplitude_m << "\n"
    << "tau_theorem_s," << f.tau_theorem_s << "\n"
    << "efold_s," << f.efold_s << "\n"
    << "efold2_s," << f.efold2_s << "\n"
    << "sensor_latency_s," << sensor_latency_s << "\n";
  apps::cli::close_output(o, path.string());
}

// Where the plot script is, relative to the source tree and to <prefix>/share/rectify.
constexpr const char* kPlotScript = "apps/experiment/plot_experiment.py";

std::vector<double> mm_to_m(const std::vector<double>& mm) {
  std::vector<double> m;
  for (double x : mm) m.push_back(x * 1e-3);
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"rectify-experiment: the paper's experiment (docs/method.md section 11) on the simulated ER10L-C10, in one\n"
               "process on a pool of worker threads. Prints Tables 1-4 beside the paper's values (measured x_E, and\n"
               "separately the true error), the Fig. 5 case and the acceptance checks; writes CSVs and PNG plots.\n"
               "A shorter seam (--length-mm) keeps the paper's deviation slope: D2 = -8 mm x L / 500 mm."};
  namespace cli = apps::cli;
  app.footer(std::string(cli::data_files_text()) + "\n\n" + apps::plots::help_text(kPlotScript) +
             " A plot script that fails is exit 1.\n\n"
             "--lcm runs the rectify-sim and rectify-controller beside this program if they are there (an install's\n"
             "bin/), else those of its build tree.");
  cli::setup(app, "rectify-experiment");
  std::string scenario_path = rectify::Scenario::resolve("scenarios/paper.toml");
  std::string out_dir = "out/experiment";
  GridOptions grid;
  double length_mm = grid.length_m * 1e3;
  std::vector<double> speeds_mm_s{5, 10};
  std::optional<uint64_t> seed;
  int jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool no_plots = false, quiet = false;
  std::string proportional;
  app.add_option("-s,--scenario", scenario_path, "scenario TOML file")
      ->capture_default_str()
      ->check(cli::ExistingRegularFile);
  app.add_option("-o,--out", out_dir, "output directory (created)")->capture_default_str()->check(cli::WritableDirectory);
  app.add_option("--repeats", grid.repeats, "runs per cell, seeds base + 0, 1, ...")
      ->capture_default_str()
      ->check(cli::InRange(1, 1000));
  app.add_option("--seed", seed, "base seed, >= 0 (default: the scenario's [run] seed)")->check(cli::NonNegativeSeed);
  app.add_option("--length-mm", length_mm, "seam length L, mm")
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(10.0, 2000.0, "mm"));
  app.add_option("--speeds", speeds_mm_s, "travel speeds v, mm/s, comma-separated")
      ->delimiter(',')
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(0.1, 500.0, "mm/s"));
  app.add_option("--kps", grid.kps, "proportional gains, comma-separated")
      ->delimiter(',')
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(-0.9, sim::kKpMax));
  app.add_option("--kis", grid.kis_per_sample, "integral gains per sensor sample (the paper's), comma-separated")
      ->delimiter(',')
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(0.001, sim::kKiPerSampleMax));
  app.add_option("--proportional", proportional,
                 "how kp * x_E acts between samples: hold (Theorem 1's continuous PI, the library default) or "
                 "pulse (one servo tick per sample, the paper's rig); default: the scenario's")
      ->check(CLI::IsMember({"hold", "pulse"}));
  app.add_option("-j,--jobs", jobs, "worker threads")->capture_default_str()->check(cli::InRange(1, 256));
  app.add_flag("--no-plots", no_plots, "do not run the plot script");
  bool no_predictive = false;
  app.add_flag("--no-predictive", no_predictive,
               "skip the runs of the predictive mode (docs/method.md section 8) beside the paper's PI law");
  app.add_flag("-q,--quiet", quiet, "no progress bar");
  LcmOptions lcm;
  app.add_flag("--lcm", lcm.enabled,
               "run every run as two processes over LCM (rectify-controller + rectify-sim in lockstep); "
               "same numbers as in process for the same seeds");
  app.add_option("--lcm-url", lcm.url, "with --lcm: LCM URL (default: LCM's own, udpm with ttl=0, this host only)");
  app.add_flag("--bridge", lcm.bridge,
               "with --lcm: the controllers in bridge mode (the sim streams the robot's programmed joints; the "
               "controller has a controller configuration only, nothing of the seam or the path)");
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;

  rectify::Scenario base;
  Plan plan;
  try {
    base = rectify::load_scenario(scenario_path);
    if (!proportional.empty()) base.controller.proportional = proportional;
    rectify::validate(base);
    grid.length_m = length_mm * 1e-3;
    grid.speeds_m_s = mm_to_m(speeds_mm_s);
    grid.seed = seed ? *seed : base.run.seed;
    grid.predictive = !no_predictive;
    plan = make_plan(grid);
    for (const RunSpec& r : plan.runs) scenario_for(base, r);  // every run's scenario is valid before any starts
    rectify::control::Chain::from_urdf_file(rectify::Scenario::resolve(base.robot.urdf), base.robot.base_link, base.robot.tool_link);
    fs::create_directories(out_dir);
    // Every file the end of the grid writes, checked now rather than after the grid.
    for (const char* name : {"runs.csv", "tables.md", "fig5_ticks.csv", "fig5_uncorrected_ticks.csv", "fig5_fit.csv"})
      if (const std::string problem = cli::output_file_problem((fs::path(out_dir) / name).string()); !problem.empty())
        throw std::runtime_error("--out: " + problem);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cli::kExitUsage;
  }
  const fs::path out(out_dir);
  const size_t grid_runs = plan.cells.size() * static_cast<size_t>(grid.repeats);

  std::printf("rectify-experiment: %s\n", scenario_path.c_str());
  std::printf("  L = %.0f mm, grid D1 = %.2f mm, D2 = %.2f mm; Fig. 5 D1 = %.2f mm, D2 = %.2f mm\n",
              grid.length_m * 1e3, kPaperGridD1_m * 1e3, plan.grid_d2_m * 1e3, kFig5D1_m * 1e3,
              plan.fig5_d2_m * 1e3);
  std::printf("  sensor %.0f Hz, noise %.3f mm, quantisation %.3f mm, latency %.0f ms, invalid %.1f %%; "
              "command lag %.0f ms; kp term: %s\n",
              base.sensor.rate_hz, base.sensor.noise_sigma_m * 1e3, base.sensor.quantisation_m * 1e3,
              base.sensor.latency_s * 1e3, base.sensor.invalid_rate * 100, base.robot.command_lag_s * 1e3,
              base.controller.proportional == "pulse" ? "pulse (one servo tick per sample, the paper's rig)"
                                                      : "hold (until the next sample, Theorem 1)");
  std::printf("  %zu cells x %d repeats (seeds %llu..%llu) = %zu grid runs + %zu extra (uncorrected grid, Fig. 5, "
              "uncorrected Fig. 5%s) on %d jobs\n",
              plan.cells.size(), grid.repeats, static_cast<unsigned long long>(grid.seed),
              static_cast<unsigned long long>(grid.seed + grid.repeats - 1), grid_runs, plan.runs.size() - grid_runs,
              grid.predictive ? ", predictive mode per speed and seed" : "", jobs);
  std::fflush(stdout);

  lcm.work_dir = fs::path(out_dir) / "lcm";
#if defined(RECTIFY_SIM_EXE) && defined(RECTIFY_CONTROLLER_EXE)
  lcm.sim_exe = beside_this_program("rectify-sim", RECTIFY_SIM_EXE);
  lcm.controller_exe = beside_this_program("rectify-controller", RECTIFY_CONTROLLER_EXE);
#endif
  if (lcm.enabled)
    std::printf("  over LCM: each run is %s + %s in lockstep (work files in %s)\n", lcm.controller_exe.c_str(),
                lcm.sim_exe.c_str(), lcm.work_dir.c_str());
  Batch batch(base, plan, jobs, !quiet, lcm);
  const double wall_s = batch.run();
  std::vector<RunOutcome>& outcomes = batch.outcomes();

  int failed = 0;
  for (size_t i = 0; i < plan.runs.size(); ++i)
    if (!outcomes[i].error.empty()) {
      ++failed;
      const RunSpec& r = plan.runs[i];
      std::fprintf(stderr, "error: run %zu (%s, v = %g mm/s, kp = %g, ki = %g, seed %llu): %s\n", i,
                   to_string(r.kind), r.speed_m_s * 1e3, r.kp, r.ki_per_sample,
                   static_cast<unsigned long long>(r.seed), outcomes[i].error.c_str());
    }
  if (failed) return cli::kExitFailure;

  std::vector<rectify::RunSummary> summaries;
  double run_wall_sum = 0;
  for (const auto& o : outcomes) summaries.push_back(o.summary), run_wall_sum += o.summary.wall_s;
  const std::vector<CellStats> cells = aggregate(plan, summaries);

  const auto find_run = [&](RunKind kind) {
    for (size_t i = 0; i < plan.runs.size(); ++i)
      if (plan.runs[i].kind == kind) return i;
    return plan.runs.size();
  };
  const size_t fig5_i = find_run(RunKind::fig5), fig5u_i = find_run(RunKind::fig5_uncorrected),
               gridu_i = find_run(RunKind::grid_uncorrected);
  const Fig5Stats fig5 = fig5_stats(outcomes[fig5_i].ticks, summaries[fig5_i], summaries[fig5u_i], base);
  const std::vector<Check> checks = acceptance_checks(plan, cells, fig5, wall_s);

  // ---- report ----
  std::ostringstream text;
  text << "\nMeasured x_E (what the sensor reports, as in the paper), mean of " << grid.repeats
       << " run(s) per cell, sim (paper), mm:\n\n";
  for (const Table& t : all_tables(plan, cells, false)) print_table(text, t);
  text << "True lateral error (simulator truth at every servo tick; the paper has no such value), mm:\n\n";
  for (const Table& t : all_tables(plan, cells, true)) print_table(text, t);

  char buf[512];
  std::snprintf(buf, sizeof buf,
                "Fig. 5 case (D1 = %.2f mm, D2 = %.2f mm, v = 5 mm/s, kp = 0, ki = 0.1), sim (paper):\n"
                "  measured x_E while moving:          max %.4f mm, RMS %.4f mm\n"
                "  measured x_E, whole record (lead-in at the start point included): max %.4f (0.39, at the start) mm,"
                " RMS %.4f (0.047) mm\n"
                "  true error while moving:            max %.4f mm, RMS %.4f mm\n"
                "  true error at t = 0: %.4f mm (D1 %.2f mm, seam waviness added); first sample %.4f mm\n",
                kFig5D1_m * 1e3, plan.fig5_d2_m * 1e3, fig5.corrected.max_measured_mm, fig5.corrected.rms_measured_mm,
                fig5.record_max_measured_mm, fig5.record_rms_measured_mm, fig5.corrected.max_true_mm,
                fig5.corrected.rms_true_mm, fig5.true_at_start_mm, fig5.d1_mm, fig5.first_measured_mm);
  text << buf;
  std::snprintf(buf, sizeof buf,
                "  settling (Theorem 1: tau = (1 + kp)/ki_cont = %.3f s, from t = 0 when rectification starts):\n"
                "    true error down to 1/e of its start at %.3f s (%+.0f %%), to 1/e^2 at %.3f s (2 tau %.3f s, %+.0f %%)\n",
                fig5.tau_theorem_s, fig5.efold_s, (fig5.efold_s / fig5.tau_theorem_s - 1.0) * 100.0, fig5.efold2_s,
                2 * fig5.tau_theorem_s, (fig5.efold2_s / (2 * fig5.tau_theorem_s) - 1.0) * 100.0);
  text << buf;
  std::snprintf(buf, sizeof buf,
                "  exponential tail: fit of e(t) = a + b exp(-(t - t0)/tau) to the true error at every servo tick over\n"
                "    t0 = %.3f s (first non-zero correction) to t0 + %.2f s: tau = %.3f s (a = %.4f mm, b = %.4f mm,"
                " residual RMS %.4f mm)\n"
                "    Theorem 1: tau = (1 + kp)/ki_cont = %.3f s; ratio %.2f\n",
                fig5.fit.onset_s, fig5.fit.window_s, fig5.fit.tau_s, fig5.fit.settled_m * 1e3,
                fig5.fit.amplitude_m * 1e3, fig5.fit.rms_residual_m * 1e3, fig5.tau_theorem_s,
                fig5.fit.tau_s / fig5.tau_theorem_s);
  text << buf;
  std::snprintf(buf, sizeof buf,
                "    (Theorem 1 has no loop delay. With the %.0f ms latency nothing moves until the first sample\n"
                "    arrives; after that the integral keeps summing older, larger errors, so the error falls\n"
                "    faster than exp(-t/tau). The two roughly cancel at tau; by 2 tau the\n"
                "    delayed loop is ahead of Theorem 1.)\n",
                base.sensor.latency_s * 1e3);
  text << buf;
  std::snprintf(buf, sizeof buf,
                "  uncorrected Fig. 5 geometry (x_RC): measured RMS %.4f mm, max %.4f mm\n"
                "Uncorrected grid geometry (x_RC), v = %g mm/s: measured RMS %.4f mm, max %.4f mm\n\n",
                fig5.uncorrected.rms_measured_mm, fig5.uncorrected.max_measured_mm,
                plan.runs[gridu_i].speed_m_s * 1e3, summaries[gridu_i].rms_measured_mm,
                summaries[gridu_i].max_measured_mm);
  text << buf;

  text << "Acceptance checks (issue 5):\n";
  int n_fail = 0;
  for (const Check& c : checks) {
    const char* verdict = !c.applicable ? " n/a" : c.pass ? "PASS" : "FAIL";
    if (c.applicable && !c.pass) ++n_fail;
    text << "  [" << verdict << "] " << c.criterion << "\n         "
         << (c.applicable ? c.detail : "not in this grid" + (c.detail.empty() ? "" : ": " + c.detail)) << "\n";
  }
  const std::vector<PredictiveStats> predictive = predictive_stats(plan, summaries);
  std::string beyond_md;
  if (!predictive.empty()) {
    text << "\nBeyond the paper: the predictive mode (docs/method.md section 8) on the grid's seam, speeds and seeds,\n"
            "beside the grid's best PI cell at each speed (lowest true RMS), mm:\n"
            "     v   PI cell           measured RMS  true RMS  true max   predictive: measured RMS  true RMS  true max"
            "   true RMS ratio\n";
    beyond_md = "### Beyond the paper: the predictive mode\n\n| v (mm/s) | best PI cell | PI measured RMS | PI true RMS | "
                "predictive measured RMS | predictive true RMS | predictive / PI (true) |\n"
                "| --- | --- | ---: | ---: | ---: | ---: | ---: |\n";
    for (const PredictiveStats& p : predictive) {
      const CellStats* best = nullptr;
      for (const CellStats& c : cells)
        if (c.runs > 0 && std::fabs(c.cell.speed_m_s - p.speed_m_s) < 1e-12 &&
            (!best || c.rms_true_mm < best->rms_true_mm))
          best = &c;
      if (!best) continue;
      std::snprintf(buf, sizeof buf,
                    "  %4g   ki %.1f, kp %+.1f     %.4f      %.4f    %.4f                  %.4f      %.4f    %.4f"
                    "        %.2f\n",
                    p.speed_m_s * 1e3, best->cell.ki_per_sample, best->cell.kp, best->rms_measured_mm,
                    best->rms_true_mm, best->max_true_mm, p.rms_measured_mm, p.rms_true_mm, p.max_true_mm,
                    p.rms_true_mm / best->rms_true_mm);
      text << buf;
      std::snprintf(buf, sizeof buf, "| %g | ki %.1f, kp %.1f | %.4f | %.4f | %.4f | %.4f | %.2f |\n",
                    p.speed_m_s * 1e3, best->cell.ki_per_sample, best->cell.kp, best->rms_measured_mm,
                    best->rms_true_mm, p.rms_measured_mm, p.rms_true_mm, p.rms_true_mm / best->rms_true_mm);
      beyond_md += buf;
    }
    text << "  (The measured x_E is mostly the sensor's own noise; the true error is what the weld sees.)\n";
    beyond_md += "\n";
  }
  std::snprintf(buf, sizeof buf,
                "\n%zu runs (%zu grid + %zu extra) in %.1f s wall on %d jobs (%.1f s of run time, %.1f s per run)\n",
                plan.runs.size(), grid_runs, plan.runs.size() - grid_runs, wall_s, jobs, run_wall_sum,
                run_wall_sum / static_cast<double>(plan.runs.size()));
  text << buf;
  std::cout << text.str();

  // ---- files ----
  int status = 0;
  try {
    write_runs_csv(out / "runs.csv", plan, outcomes, base.sensor.rate_hz);
    rectify::write_csv((out / "fig5_ticks.csv").string(), outcomes[fig5_i].ticks);
    rectify::write_csv((out / "fig5_uncorrected_ticks.csv").string(), outcomes[fig5u_i].ticks);
    write_fig5_fit(out / "fig5_fit.csv", fig5, base.sensor.latency_s);
    std::ofstream md(out / "tables.md");
    md << "Simulated reproduction of the paper's Tables 1-4 (`rectify-experiment`, scenario `"
       << fs::path(scenario_path).filename().string() << "`, L = " << grid.length_m * 1e3 << " mm, " << grid.repeats
       << " run(s) per cell). Cells: sim (paper), mm.\n\n### Measured x_E (sensor)\n\n";
    for (const Table& t : all_tables(plan, cells, false)) markdown_table(md, t);
    md << "### True lateral error (simulator only)\n\n";
    for (const Table& t : all_tables(plan, cells, true)) markdown_table(md, t);
    md << "### Fig. 5 case\n\n| | sim | paper |\n| --- | ---: | ---: |\n";
    std::snprintf(buf, sizeof buf,
                  "| max \\|x_E\\| over the record (mm) | %.4f | 0.39 |\n"
                  "| RMS x_E over the record (mm) | %.4f | 0.047 |\n"
                  "| true error down to 1/e of its start (s) | %.3f | %.3f (Theorem 1's tau) |\n"
                  "| true error down to 1/e^2 (s) | %.3f | %.3f (2 tau) |\n"
                  "| exponential tail after the dead time, tau (s) | %.3f (fit) | %.3f (Theorem 1, no delay) |\n\n",
                  fig5.record_max_measured_mm, fig5.record_rms_measured_mm, fig5.efold_s, fig5.tau_theorem_s,
                  fig5.efold2_s, 2 * fig5.tau_theorem_s, fig5.fit.tau_s, fig5.tau_theorem_s);
    md << buf << "### Acceptance checks\n\n";
    for (const Check& c : checks)
      md << "- **" << (!c.applicable ? "n/a" : c.pass ? "PASS" : "FAIL") << "** " << c.criterion << ": "
         << (c.applicable ? c.detail : "not in this grid") << "\n";
    md << "\n" << beyond_md;
    std::snprintf(buf, sizeof buf, "\n%zu runs in %.1f s wall on %d jobs.\n", plan.runs.size(), wall_s, jobs);
    md << buf;
    apps::cli::close_output(md, (out / "tables.md").string());
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cli::kExitFailure;
  }

  std::vector<std::string> written{"runs.csv", "tables.md", "fig5_ticks.csv", "fig5_uncorrected_ticks.csv",
                                   "fig5_fit.csv"};
  if (!no_plots) {
    const std::string script = apps::plots::find_script(kPlotScript);
    const apps::plots::Python py = script.empty() ? apps::plots::Python{} : apps::plots::find_python(RECTIFY_VENV_DIR);
    if (script.empty() || py.interpreter.empty()) {
      // Plots are optional: say why there are none; the exit code stays the runs' and the checks'.
      const std::string why = script.empty() ? std::string(kPlotScript) + " not found ($RECTIFY_DATA_DIR, " +
                                                   "<exe>/../share/rectify, the source tree)"
                                             : "no Python with matplotlib (tried " + py.tried +
                                                   "; set RECTIFY_PYTHON to one that has it)";
      std::fprintf(stderr, "rectify-experiment: note: no plots: %s; every other file is written\n", why.c_str());
    } else {
      const std::vector<std::string> cmd{py.interpreter, script, out.string()};
      const int rc = apps::plots::run(cmd);
      if (rc != 0) {
        std::fprintf(stderr, "error: plot script failed (exit %d): %s\n", rc, apps::plots::command_text(cmd).c_str());
        status = cli::kExitFailure;
      } else {
        written.push_back("fig5.png");
        written.push_back("rms_vs_ki.png");
      }
    }
  }
  std::printf("Files in %s:", fs::absolute(out).lexically_normal().string().c_str());
  for (const auto& w : written) std::printf(" %s", w.c_str());
  std::printf("\n%d of %zu checks FAIL\n", n_fail, checks.size());
  return status;
}

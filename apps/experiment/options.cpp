#include "options.hpp"

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include "common/cli.hpp"
#include "common/plots.hpp"
#include "rectify_control/kinematics.hpp"
#include "rectify_scenario/scenario.hpp"

namespace rectify::experiment {
namespace {

namespace fs = std::filesystem;

std::vector<double> mm_to_m(const std::vector<double>& mm) {
  std::vector<double> m;
  for (double x : mm) m.push_back(x * 1e-3);
  return m;
}

}  // namespace

const char* const kDescription =
    "rectify-experiment: the paper's experiment (docs/method.md section 11) on the simulated ER10L-C10, in one\n"
    "process on a pool of worker threads. Prints Tables 1-4 beside the paper's values (measured x_E, and\n"
    "separately the true error), the Fig. 5 case and the acceptance checks; writes CSVs and PNG plots.\n"
    "A shorter seam (--length-mm) keeps the paper's deviation slope: D2 = -8 mm x L / 500 mm.";

Options::Options()
    : scenario_path(rectify::Scenario::resolve("scenarios/paper.toml")),
      jobs(static_cast<int>(std::max(1u, std::thread::hardware_concurrency()))) {}

void add_options(CLI::App& app, Options& o) {
  namespace cli = apps::cli;
  app.footer(std::string(cli::data_files_text()) + "\n\n" + apps::plots::help_text(kPlotScript) +
             " A plot script that fails is exit 1.\n\n"
             "--lcm runs the rectify-sim and rectify-controller beside this program if they are there (an install's\n"
             "bin/), else those of its build tree.");
  cli::setup(app, "rectify-experiment");
  app.add_option("-s,--scenario", o.scenario_path, "scenario TOML file")
      ->capture_default_str()
      ->check(cli::ExistingRegularFile);
  app.add_option("-o,--out", o.out_dir, "output directory (created)")
      ->capture_default_str()
      ->check(cli::WritableDirectory);
  app.add_option("--repeats", o.grid.repeats, "runs per cell, seeds base + 0, 1, ...")
      ->capture_default_str()
      ->check(cli::InRange(1, 1000));
  app.add_option("--seed", o.seed, "base seed, >= 0 (default: the scenario's [run] seed)")->check(cli::NonNegativeSeed);
  app.add_option("--length-mm", o.length_mm, "seam length L, mm")
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(10.0, 2000.0, "mm"));
  app.add_option("--speeds", o.speeds_mm_s, "travel speeds v, mm/s, comma-separated")
      ->delimiter(',')
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(0.1, 500.0, "mm/s"));
  app.add_option("--kps", o.grid.kps, "proportional gains, comma-separated")
      ->delimiter(',')
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(-0.9, sim::kKpMax));
  app.add_option("--kis", o.grid.kis_per_sample, "integral gains per sensor sample (the paper's), comma-separated")
      ->delimiter(',')
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(0.001, sim::kKiPerSampleMax));
  app.add_option("--proportional", o.proportional,
                 "how kp * x_E acts between samples: hold (Theorem 1's continuous PI, the library default) or "
                 "pulse (one servo tick per sample, the paper's rig); default: the scenario's")
      ->check(CLI::IsMember({"hold", "pulse"}));
  app.add_option("-j,--jobs", o.jobs, "worker threads")->capture_default_str()->check(cli::InRange(1, 256));
  app.add_flag("--no-plots", o.no_plots, "do not run the plot script");
  app.add_flag("--no-predictive", o.no_predictive,
               "skip the runs of the predictive mode (docs/method.md section 8) beside the paper's PI law");
  app.add_flag("-q,--quiet", o.quiet, "no progress bar");
  CLI::Option* lcm = app.add_flag("--lcm", o.lcm.enabled,
                                  "run every run as two processes over LCM (rectify-controller + rectify-sim in "
                                  "lockstep); same numbers as in process for the same seeds");
  app.add_option("--lcm-url", o.lcm.url, "with --lcm: LCM URL (default: LCM's own, udpm with ttl=0, this host only)")
      ->needs(lcm);
  app.add_flag("--bridge", o.lcm.bridge,
               "with --lcm: the controllers in bridge mode (the sim streams the robot's programmed joints; the "
               "controller has a controller configuration only, nothing of the seam or the path)")
      ->needs(lcm);
  app.add_flag("--loop-socket", o.lcm.loop_socket,
               "with --lcm: each run's servo loop also over a Unix socket between its two processes (their "
               "--loop-socket; LCM still carries every message): same numbers, faster")
      ->needs(lcm);
}

Setup prepare(Options& o) {
  namespace cli = apps::cli;
  Setup setup;
  setup.scenario_path = o.scenario_path;
  setup.jobs = o.jobs;
  rectify::Scenario& base = setup.base;
  GridOptions& grid = o.grid;
  base = rectify::load_scenario(o.scenario_path);
  if (!o.proportional.empty()) base.controller.proportional = o.proportional;
  rectify::validate(base);
  grid.length_m = o.length_mm * 1e-3;
  grid.speeds_m_s = mm_to_m(o.speeds_mm_s);
  grid.seed = o.seed ? *o.seed : base.run.seed;
  grid.predictive = !o.no_predictive;
  setup.grid = grid;
  setup.plan = make_plan(grid);
  for (const RunSpec& r : setup.plan.runs) scenario_for(base, r);  // every run's scenario is valid before any starts
  rectify::control::Chain::from_urdf_file(rectify::Scenario::resolve(base.robot.urdf), base.robot.base_link,
                                          base.robot.tool_link);
  fs::create_directories(o.out_dir);
  // Every file the end of the grid writes, checked now rather than after the grid.
  for (const std::string& name : report_files())
    if (const std::string problem = cli::output_file_problem((fs::path(o.out_dir) / name).string()); !problem.empty())
      throw std::runtime_error("--out: " + problem);
  return setup;
}

}  // namespace rectify::experiment

// rectify-experiment: the paper's experiment (docs/method.md §11) in one process.
// Runs the grid (speeds x ki x kp x repeats), the Fig. 5 case and the
// uncorrected runs on a pool of worker threads, each run with its own Plant
// and Bullet world; prints Tables 1-4 beside the paper's values (measured
// x_E, and separately the true error), the Fig. 5 numbers and the issue's
// acceptance checks; writes runs.csv, tables.md, the Fig. 5 tick CSVs and
// PNG plots (apps/experiment/plot_experiment.py).
//
// The parts: options.hpp (the command line and the plan), runner.hpp (one
// run, in process or over LCM), batch.hpp (the worker pool), report.hpp
// (the tables, the text and the files); the rules in experiment.hpp.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "batch.hpp"
#include "common/cli.hpp"
#include "common/plots.hpp"
#include "options.hpp"
#include "report.hpp"
#include "runner.hpp"

using namespace rectify::experiment;
namespace fs = std::filesystem;

int main(int argc, char** argv) {
  namespace cli = rectify::apps::cli;
  CLI::App app{kDescription};
  Options o;
  add_options(app, o);
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;

  Setup setup;
  try {
    setup = prepare(o);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cli::kExitUsage;
  }
  const fs::path out(o.out_dir);
  const Plan& plan = setup.plan;
  print_setup(setup);

  LcmOptions& lcm = o.lcm;
  lcm.work_dir = fs::path(o.out_dir) / "lcm";
  lcm_programs(lcm);
  if (lcm.enabled)
    std::printf("  over LCM: each run is %s + %s in lockstep%s (work files in %s)\n", lcm.controller_exe.c_str(),
                lcm.sim_exe.c_str(), lcm.loop_socket ? ", the servo loop over a Unix socket" : "",
                lcm.work_dir.c_str());
  Batch batch(setup.base, plan, o.jobs, !o.quiet, lcm);
  const double wall_s = batch.run();
  const std::vector<RunOutcome>& outcomes = batch.outcomes();

  int failed = 0;
  for (size_t i = 0; i < plan.runs.size(); ++i)
    if (!outcomes[i].error.empty()) {
      ++failed;
      const RunSpec& r = plan.runs[i];
      std::fprintf(stderr, "error: run %zu (%s, v = %g mm/s, kp = %g, ki = %g, seed %llu): %s\n", i, to_string(r.kind),
                   r.speed_m_s * 1e3, r.kp, r.ki_per_sample, static_cast<unsigned long long>(r.seed),
                   outcomes[i].error.c_str());
    }
  if (failed) return cli::kExitFailure;

  const Results results = evaluate(setup, outcomes, wall_s);
  std::cout << report_text(setup, results);
  int status = 0;
  try {
    write_files(out, setup, results);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cli::kExitFailure;
  }

  std::vector<std::string> written = report_files();
  if (!o.no_plots) status = make_plots(out, written);
  std::printf("Files in %s:", fs::absolute(out).lexically_normal().string().c_str());
  for (const auto& w : written) std::printf(" %s", w.c_str());
  std::printf("\n%d of %zu checks FAIL\n", results.failed_checks(), results.checks.size());
  return status;
}

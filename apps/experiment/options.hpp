// rectify-experiment's command line: the options, and what they make of
// the scenario (the grid's plan, every run's scenario checked).
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "experiment.hpp"
#include "report.hpp"
#include "runner.hpp"

namespace rectify::experiment {

extern const char* const kDescription;  // rectify-experiment's CLI::App description
// Where the plot script is, relative to the source tree and to <prefix>/share/rectify.
constexpr const char* kPlotScript = "apps/experiment/plot_experiment.py";

struct Options {
  std::string scenario_path;  // default: scenarios/paper.toml, resolved
  std::string out_dir = "out/experiment";
  GridOptions grid;
  double length_mm = GridOptions{}.length_m * 1e3;
  std::vector<double> speeds_mm_s{5, 10};
  std::optional<uint64_t> seed;
  int jobs = 1;  // default: the hardware's threads
  bool no_plots = false, quiet = false, no_predictive = false;
  std::string proportional;
  LcmOptions lcm;
  Options();
};

// The footer, the common flags and every option of rectify-experiment, into `o`.
void add_options(CLI::App& app, Options& o);

// The scenario loaded and overridden, the plan made, every run's scenario
// and the URDF checked, the output directory created and every output file
// checked writable. Throws std::exception with the message to print.
Setup prepare(Options& o);

}  // namespace rectify::experiment

// rectify-experiment's report: Tables 1-4 (measured x_E and the true error)
// beside the paper's values, the Fig. 5 numbers, the acceptance checks and
// the predictive mode, as text on stdout and as files (runs.csv, tables.md,
// the Fig. 5 tick CSVs and fit).
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "batch.hpp"
#include "experiment.hpp"

namespace rectify::experiment {

// What the experiment was asked for.
struct Setup {
  std::string scenario_path;
  rectify::Scenario base;
  GridOptions grid;
  Plan plan;
  int jobs = 1;
  std::size_t grid_runs() const { return plan.cells.size() * static_cast<std::size_t>(grid.repeats); }
};

// What came of it.
struct Results {
  const std::vector<RunOutcome>* outcomes = nullptr;
  std::vector<rectify::RunSummary> summaries;
  double wall_s = 0, run_wall_sum = 0;
  std::vector<CellStats> cells;
  std::size_t fig5_i = 0, fig5u_i = 0, gridu_i = 0;  // indices into the plan's runs
  Fig5Stats fig5;
  std::vector<Check> checks;
  std::vector<PredictiveStats> predictive;
  int failed_checks() const;
};

// Statistics, the Fig. 5 fit and the checks of a finished batch (no run failed).
Results evaluate(const Setup& setup, const std::vector<RunOutcome>& outcomes, double wall_s);

// The lines printed before the batch starts.
void print_setup(const Setup& setup);
// The report printed after it.
std::string report_text(const Setup& setup, const Results& results);
// The output files into `out`; throws std::runtime_error naming a file that cannot be written.
void write_files(const std::filesystem::path& out, const Setup& setup, const Results& results);

// Runs the plot script on `out` (plots are optional: a note on stderr when
// there is no script or no Python with matplotlib); the PNGs written are
// added to `written`. 0, or kExitFailure when the script fails.
int make_plots(const std::filesystem::path& out, std::vector<std::string>& written);

// The files write_files writes, in the order reported.
const std::vector<std::string>& report_files();

}  // namespace rectify::experiment

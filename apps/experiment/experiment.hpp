// The paper's experiment (docs/method.md §11) as data: the grid of runs, the
// paper's published values, per-cell statistics, the Fig. 5 decay fit and the
// issue's acceptance checks. No threads, files or printing here, so that the
// rules can be unit-tested; rectify_experiment.cpp runs and reports.
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rectify_sim/closed_loop.hpp"
#include "rectify_scenario/scenario.hpp"

namespace rectify::experiment {

// ---- the paper ------------------------------------------------------------

struct PaperCell {
  double rms_mm = 0, max_mm = 0;  // of the measured x_E, mean of 3 runs
};
// The paper's Tables 1-4 value of a cell, if the cell is in its grid.
std::optional<PaperCell> paper_cell(double speed_m_s, double kp, double ki_per_sample);

constexpr double kPaperLength_m = 0.5;
constexpr double kPaperGridD1_m = 0.0, kPaperGridD2_m = -0.008;
constexpr double kFig5D1_m = 0.00039, kFig5D2_m = -0.0045;
constexpr double kFig5Speed_m_s = 0.005, kFig5Kp = 0.0, kFig5KiPerSample = 0.1;
constexpr double kPaperFig5MaxMm = 0.39, kPaperFig5RmsMm = 0.047;

// ---- the plan -------------------------------------------------------------

struct GridOptions {
  double length_m = kPaperLength_m;
  std::vector<double> speeds_m_s{0.005, 0.010};
  std::vector<double> kps{-0.2, 0.0, 0.2};
  std::vector<double> kis_per_sample{0.1, 0.2, 0.4};
  int repeats = 3;
  uint64_t seed = 1;
  // Beyond the paper: the grid geometry at every speed and seed with the
  // predictive mode (docs/method.md section 8), beside the PI law.
  bool predictive = true;
};

struct Cell {
  double speed_m_s = 0, kp = 0, ki_per_sample = 0;
};

enum class RunKind { grid, grid_uncorrected, fig5, fig5_uncorrected, predictive };
const char* to_string(RunKind kind);

struct RunSpec {
  RunKind kind = RunKind::grid;
  int cell = -1;  // index into Plan::cells (grid runs only)
  double length_m = 0, d1_m = 0, d2_m = 0, speed_m_s = 0;
  double kp = 0, ki_per_sample = 0;
  bool corrected = true;
  int repeat = 0;
  uint64_t seed = 0;
  bool keep_ticks = false;  // the Fig. 5 pair: ticks are written and plotted
  // Simulated seconds (program duration), for scheduling and the ETA.
  double expected_sim_s() const;
};

struct Plan {
  GridOptions options;
  std::vector<Cell> cells;    // speed-major, then ki, then kp
  std::vector<RunSpec> runs;  // grid runs (cell-major, repeats inner), then the extras
  double grid_d2_m = 0, fig5_d2_m = 0;
  // The paper's full grid (all 18 cells, 3 repeats, L = 500 mm)?
  bool is_paper_grid() const;
};

// A shorter seam keeps the paper's deviation slope (D2 scaled by L / 500 mm),
// so the ramp rate r = dx_RC/dt, which sets the steady error r/ki, is the
// paper's at every speed. Seeds: base + repeat, the same in every cell
// (common random numbers make cell-to-cell differences less noisy).
Plan make_plan(const GridOptions& options);

// `base` with one run's seam length, offsets, speed, gains and seed. The
// paper's runs use the PI law whatever `base` says; predictive runs the
// predictive mode with `base`'s predictor settings.
rectify::Scenario scenario_for(const rectify::Scenario& base, const RunSpec& run);

// ---- results --------------------------------------------------------------

struct CellStats {
  Cell cell;
  int runs = 0;
  // Means over the repeats (the paper's cell is the mean of 3 runs), mm.
  double rms_measured_mm = 0, max_measured_mm = 0, rms_true_mm = 0, max_true_mm = 0;
  double worst_max_true_mm = 0;  // over the repeats: the divergence check
  std::optional<PaperCell> paper;
};

// Predictive runs per speed, beside the PI law's cell at the same speed.
struct PredictiveStats {
  double speed_m_s = 0;
  int runs = 0;
  double rms_measured_mm = 0, max_measured_mm = 0, rms_true_mm = 0, max_true_mm = 0;  // means
};
std::vector<PredictiveStats> predictive_stats(const Plan& plan, const std::vector<rectify::RunSummary>& summaries);

// `summaries[i]` belongs to `plan.runs[i]`.
std::vector<CellStats> aggregate(const Plan& plan, const std::vector<rectify::RunSummary>& summaries);
const CellStats* find_cell(const std::vector<CellStats>& cells, double speed_m_s, double kp, double ki_per_sample);

// Least-squares fit of e(t) = a + b exp(-(t - onset) / tau) to the true
// lateral error at every servo tick over [onset, onset + window_s], onset =
// the first tick with a non-zero correction (the first valid sample has
// been delivered). `a` is the settled error, a + b the error at the onset.
struct DecayFit {
  bool ok = false;
  double onset_s = 0, window_s = 0, tau_s = 0;
  double settled_m = 0, amplitude_m = 0;  // a, b
  double rms_residual_m = 0;
  int samples = 0;
};
DecayFit fit_decay(const std::vector<rectify::TickRecord>& ticks, double window_s);

struct Fig5Stats {
  bool available = false;
  rectify::RunSummary corrected, uncorrected;  // as every run: while moving
  // Over the whole record from the first delivered sample, lead-in at the
  // start point included: where the paper's "0.39 mm at the start" is.
  double record_max_measured_mm = 0, record_rms_measured_mm = 0;
  double first_measured_mm = 0;  // first valid sample delivered
  double true_at_start_mm = 0;   // true error at t = 0
  double d1_mm = 0;
  double tau_theorem_s = 0;  // (1 + kp) / ki_cont
  // Step-response reading of Theorem 1 (x_E = x0 exp(-t/tau) from t = 0, when
  // rectification starts; r = 0 while the robot waits at the start point):
  // the first times the true error is down to x0/e and x0/e^2. NAN if never.
  double efold_s = NAN, efold2_s = NAN;
  DecayFit fit;  // the exponential tail after the dead time
};
// The Fig. 5 case (kp = 0, ki = 0.1 per sample) run with `scenario`'s sensor and robot.
Fig5Stats fig5_stats(const std::vector<rectify::TickRecord>& corrected, const rectify::RunSummary& corrected_summary,
                     const rectify::RunSummary& uncorrected_summary, const rectify::Scenario& scenario);

// ---- the acceptance criteria --------------------------------------

struct Check {
  std::string criterion;
  bool applicable = false;  // the grid holds the cells the criterion needs
  bool pass = false;
  std::string detail;  // the numbers
};
// `grid_wall_s` is the wall time of the whole batch of runs.
std::vector<Check> acceptance_checks(const Plan& plan, const std::vector<CellStats>& cells, const Fig5Stats& fig5,
                                     double grid_wall_s);

}  // namespace rectify::experiment

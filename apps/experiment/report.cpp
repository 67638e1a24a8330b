#include "report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "common/cli.hpp"
#include "common/plots.hpp"
#include "options.hpp"  // kPlotScript

namespace rectify::experiment {
namespace {

namespace fs = std::filesystem;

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
    for (size_t c = 0; c < row.size(); ++c) os << "  " << std::string(width[c] - row[c].size(), ' ') << row[c];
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
    f << to_string(r.kind) << ',' << r.cell << ',' << r.speed_m_s << ',' << r.kp + 0.0 << ',' << r.ki_per_sample << ','
      << r.ki_per_sample * sensor_rate_hz << ',' << r.length_m << ',' << r.d1_m << ',' << r.d2_m << ','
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

// The report text, and the markdown of the predictive mode for tables.md.
std::string report(const Setup& setup, const Results& results, std::string& beyond_md) {
  const Plan& plan = setup.plan;
  const GridOptions& grid = setup.grid;
  const rectify::Scenario& base = setup.base;
  const int jobs = setup.jobs;
  const size_t grid_runs = setup.grid_runs();
  const std::vector<CellStats>& cells = results.cells;
  const Fig5Stats& fig5 = results.fig5;
  const std::vector<Check>& checks = results.checks;
  const std::vector<rectify::RunSummary>& summaries = results.summaries;
  const size_t gridu_i = results.gridu_i;
  const double wall_s = results.wall_s, run_wall_sum = results.run_wall_sum;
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
  std::snprintf(
      buf, sizeof buf,
      "  settling (Theorem 1: tau = (1 + kp)/ki_cont = %.3f s, from t = 0 when rectification starts):\n"
      "    true error down to 1/e of its start at %.3f s (%+.0f %%), to 1/e^2 at %.3f s (2 tau %.3f s, %+.0f %%)\n",
      fig5.tau_theorem_s, fig5.efold_s, (fig5.efold_s / fig5.tau_theorem_s - 1.0) * 100.0, fig5.efold2_s,
      2 * fig5.tau_theorem_s, (fig5.efold2_s / (2 * fig5.tau_theorem_s) - 1.0) * 100.0);
  text << buf;
  std::snprintf(
      buf, sizeof buf,
      "  exponential tail: fit of e(t) = a + b exp(-(t - t0)/tau) to the true error at every servo tick over\n"
      "    t0 = %.3f s (first non-zero correction) to t0 + %.2f s: tau = %.3f s (a = %.4f mm, b = %.4f mm,"
      " residual RMS %.4f mm)\n"
      "    Theorem 1: tau = (1 + kp)/ki_cont = %.3f s; ratio %.2f\n",
      fig5.fit.onset_s, fig5.fit.window_s, fig5.fit.tau_s, fig5.fit.settled_m * 1e3, fig5.fit.amplitude_m * 1e3,
      fig5.fit.rms_residual_m * 1e3, fig5.tau_theorem_s, fig5.fit.tau_s / fig5.tau_theorem_s);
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
                fig5.uncorrected.rms_measured_mm, fig5.uncorrected.max_measured_mm, plan.runs[gridu_i].speed_m_s * 1e3,
                summaries[gridu_i].rms_measured_mm, summaries[gridu_i].max_measured_mm);
  text << buf;

  text << "Acceptance checks (issue 5):\n";
  int n_fail = 0;
  for (const Check& c : checks) {
    const char* verdict = !c.applicable ? " n/a" : c.pass ? "PASS" : "FAIL";
    if (c.applicable && !c.pass) ++n_fail;
    text << "  [" << verdict << "] " << c.criterion << "\n         "
         << (c.applicable ? c.detail : "not in this grid" + (c.detail.empty() ? "" : ": " + c.detail)) << "\n";
  }
  const std::vector<PredictiveStats>& predictive = results.predictive;
  beyond_md.clear();
  if (!predictive.empty()) {
    text << "\nBeyond the paper: the predictive mode (docs/method.md section 8) on the grid's seam, speeds and seeds,\n"
            "beside the grid's best PI cell at each speed (lowest true RMS), mm:\n"
            "     v   PI cell           measured RMS  true RMS  true max   predictive: measured RMS  true RMS  true max"
            "   true RMS ratio\n";
    beyond_md =
        "### Beyond the paper: the predictive mode\n\n| v (mm/s) | best PI cell | PI measured RMS | PI true RMS | "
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
  (void)n_fail;
  return text.str();
}

}  // namespace

int Results::failed_checks() const {
  int n = 0;
  for (const Check& c : checks) n += c.applicable && !c.pass;
  return n;
}

Results evaluate(const Setup& setup, const std::vector<RunOutcome>& outcomes, double wall_s) {
  const Plan& plan = setup.plan;
  Results r;
  r.outcomes = &outcomes;
  r.wall_s = wall_s;
  for (const auto& o : outcomes) r.summaries.push_back(o.summary), r.run_wall_sum += o.summary.wall_s;
  r.cells = aggregate(plan, r.summaries);
  const auto find_run = [&](RunKind kind) {
    for (size_t i = 0; i < plan.runs.size(); ++i)
      if (plan.runs[i].kind == kind) return i;
    return plan.runs.size();
  };
  r.fig5_i = find_run(RunKind::fig5), r.fig5u_i = find_run(RunKind::fig5_uncorrected),
  r.gridu_i = find_run(RunKind::grid_uncorrected);
  r.fig5 = fig5_stats(outcomes[r.fig5_i].ticks, r.summaries[r.fig5_i], r.summaries[r.fig5u_i], setup.base);
  r.checks = acceptance_checks(plan, r.cells, r.fig5, wall_s);
  r.predictive = predictive_stats(plan, r.summaries);
  return r;
}

void print_setup(const Setup& setup) {
  const std::string& scenario_path = setup.scenario_path;
  const rectify::Scenario& base = setup.base;
  const GridOptions& grid = setup.grid;
  const Plan& plan = setup.plan;
  const int jobs = setup.jobs;
  const size_t grid_runs = setup.grid_runs();
  std::printf("rectify-experiment: %s\n", scenario_path.c_str());
  std::printf("  L = %.0f mm, grid D1 = %.2f mm, D2 = %.2f mm; Fig. 5 D1 = %.2f mm, D2 = %.2f mm\n",
              grid.length_m * 1e3, kPaperGridD1_m * 1e3, plan.grid_d2_m * 1e3, kFig5D1_m * 1e3, plan.fig5_d2_m * 1e3);
  std::printf(
      "  sensor %.0f Hz, noise %.3f mm, quantisation %.3f mm, latency %.0f ms, invalid %.1f %%; "
      "command lag %.0f ms; kp term: %s\n",
      base.sensor.rate_hz, base.sensor.noise_sigma_m * 1e3, base.sensor.quantisation_m * 1e3,
      base.sensor.latency_s * 1e3, base.sensor.invalid_rate * 100, base.robot.command_lag_s * 1e3,
      base.controller.proportional == "pulse" ? "pulse (one servo tick per sample, the paper's rig)"
                                              : "hold (until the next sample, Theorem 1)");
  std::printf(
      "  %zu cells x %d repeats (seeds %llu..%llu) = %zu grid runs + %zu extra (uncorrected grid, Fig. 5, "
      "uncorrected Fig. 5%s) on %d jobs\n",
      plan.cells.size(), grid.repeats, static_cast<unsigned long long>(grid.seed),
      static_cast<unsigned long long>(grid.seed + grid.repeats - 1), grid_runs, plan.runs.size() - grid_runs,
      grid.predictive ? ", predictive mode per speed and seed" : "", jobs);
  std::fflush(stdout);
}

std::string report_text(const Setup& setup, const Results& results) {
  std::string beyond_md;
  return report(setup, results, beyond_md);
}

void write_files(const fs::path& out, const Setup& setup, const Results& results) {
  const Plan& plan = setup.plan;
  const GridOptions& grid = setup.grid;
  const rectify::Scenario& base = setup.base;
  const std::string& scenario_path = setup.scenario_path;
  const int jobs = setup.jobs;
  const std::vector<RunOutcome>& outcomes = *results.outcomes;
  const std::vector<CellStats>& cells = results.cells;
  const Fig5Stats& fig5 = results.fig5;
  const std::vector<Check>& checks = results.checks;
  const size_t fig5_i = results.fig5_i, fig5u_i = results.fig5u_i;
  const double wall_s = results.wall_s;
  std::string beyond_md;
  report(setup, results, beyond_md);
  char buf[512];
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
    md << "- **"
       << (!c.applicable ? "n/a"
           : c.pass      ? "PASS"
                         : "FAIL")
       << "** " << c.criterion << ": " << (c.applicable ? c.detail : "not in this grid") << "\n";
  md << "\n" << beyond_md;
  std::snprintf(buf, sizeof buf, "\n%zu runs in %.1f s wall on %d jobs.\n", plan.runs.size(), wall_s, jobs);
  md << buf;
  apps::cli::close_output(md, (out / "tables.md").string());
}

int make_plots(const fs::path& out, std::vector<std::string>& written) {
  int status = 0;
  const std::string script = apps::plots::find_script(kPlotScript);
  const apps::plots::Python py = script.empty() ? apps::plots::Python{} : apps::plots::find_python(RECTIFY_VENV_DIR);
  if (script.empty() || py.interpreter.empty()) {
    // Plots are optional: say why there are none; the exit code stays the runs' and the checks'.
    const std::string why =
        script.empty()
            ? std::string(kPlotScript) + " not found ($RECTIFY_DATA_DIR, " + "<exe>/../share/rectify, the source tree)"
            : "no Python with matplotlib (tried " + py.tried + "; set RECTIFY_PYTHON to one that has it)";
    std::fprintf(stderr, "rectify-experiment: note: no plots: %s; every other file is written\n", why.c_str());
  } else {
    const std::vector<std::string> cmd{py.interpreter, script, out.string()};
    const int rc = apps::plots::run(cmd);
    if (rc != 0) {
      std::fprintf(stderr, "error: plot script failed (exit %d): %s\n", rc, apps::plots::command_text(cmd).c_str());
      status = apps::cli::kExitFailure;
    } else {
      written.push_back("fig5.png");
      written.push_back("rms_vs_ki.png");
    }
  }
  return status;
}

const std::vector<std::string>& report_files() {
  static const std::vector<std::string> files{"runs.csv", "tables.md", "fig5_ticks.csv", "fig5_uncorrected_ticks.csv",
                                              "fig5_fit.csv"};
  return files;
}

}  // namespace rectify::experiment

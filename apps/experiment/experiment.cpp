#include "experiment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace rectify::experiment {

namespace {

bool same(double a, double b) { return std::fabs(a - b) <= 1e-9 * std::max(1.0, std::fabs(a) + std::fabs(b)); }

// The paper's Tables 1-4 (docs/method.md §11), rows ki = 0.1, 0.2, 0.4;
// columns kp = -0.2, 0, 0.2.
constexpr double kPaperKps[3] = {-0.2, 0.0, 0.2};
constexpr double kPaperKis[3] = {0.1, 0.2, 0.4};
constexpr double kPaperSpeeds[2] = {0.005, 0.010};
constexpr double kPaperRmsMm[2][3][3] = {
    {{0.0568, 0.0565, 0.0564}, {0.0562, 0.0548, 0.0550}, {0.1546, 0.1480, 0.1523}},
    {{0.0889, 0.0889, 0.0886}, {0.0670, 0.0670, 0.0643}, {0.1389, 0.1326, 0.1340}}};
constexpr double kPaperMaxMm[2][3][3] = {
    {{0.3276, 0.3371, 0.3747}, {0.3701, 0.3830, 0.3951}, {0.4693, 0.4820, 0.4529}},
    {{0.3270, 0.3271, 0.3076}, {0.3075, 0.3076, 0.2979}, {0.4626, 0.5595, 0.4432}}};

template <size_t N>
int index_of(const double (&values)[N], double x) {
  for (size_t i = 0; i < N; ++i)
    if (same(values[i], x)) return static_cast<int>(i);
  return -1;
}

std::string cell_name(const Cell& c) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "v = %g mm/s, ki = %g, kp = %g", c.speed_m_s * 1e3, c.ki_per_sample, c.kp + 0.0);
  return buf;
}

template <typename... Values>
std::string format(const char* fmt, Values... values) {
  char buf[512];
  std::snprintf(buf, sizeof buf, fmt, static_cast<double>(values)...);
  return buf;
}

Check named(const char* criterion) {
  Check c;
  c.criterion = criterion;
  return c;
}

}  // namespace

std::optional<PaperCell> paper_cell(double speed_m_s, double kp, double ki_per_sample) {
  const int v = index_of(kPaperSpeeds, speed_m_s), i = index_of(kPaperKis, ki_per_sample), p = index_of(kPaperKps, kp);
  if (v < 0 || i < 0 || p < 0) return std::nullopt;
  return PaperCell{kPaperRmsMm[v][i][p], kPaperMaxMm[v][i][p]};
}

const char* to_string(RunKind kind) {
  switch (kind) {
    case RunKind::grid:
      return "grid";
    case RunKind::grid_uncorrected:
      return "grid_uncorrected";
    case RunKind::fig5:
      return "fig5";
    case RunKind::fig5_uncorrected:
      return "fig5_uncorrected";
    case RunKind::predictive:
      return "predictive";
  }
  return "?";
}

double RunSpec::expected_sim_s() const { return length_m / speed_m_s + 1.0; }

bool Plan::is_paper_grid() const {
  if (!same(options.length_m, kPaperLength_m) || options.repeats < 3) return false;
  for (double v : kPaperSpeeds)
    for (double ki : kPaperKis)
      for (double kp : kPaperKps) {
        const bool present = std::any_of(cells.begin(), cells.end(), [&](const Cell& c) {
          return same(c.speed_m_s, v) && same(c.ki_per_sample, ki) && same(c.kp, kp);
        });
        if (!present) return false;
      }
  return true;
}

Plan make_plan(const GridOptions& options) {
  if (options.speeds_m_s.empty() || options.kps.empty() || options.kis_per_sample.empty())
    throw std::invalid_argument("the grid needs at least one speed, one kp and one ki");
  if (options.repeats < 1) throw std::invalid_argument("repeats must be at least 1");
  if (!(options.length_m > 0)) throw std::invalid_argument("the seam length must be positive");
  for (double v : options.speeds_m_s)
    if (!(v > 0)) throw std::invalid_argument("speeds must be positive");

  Plan plan;
  plan.options = options;
  const double scale = options.length_m / kPaperLength_m;
  plan.grid_d2_m = kPaperGridD1_m + (kPaperGridD2_m - kPaperGridD1_m) * scale;
  plan.fig5_d2_m = kFig5D1_m + (kFig5D2_m - kFig5D1_m) * scale;

  for (double v : options.speeds_m_s)
    for (double ki : options.kis_per_sample)
      for (double kp : options.kps) plan.cells.push_back({v, kp, ki});

  RunSpec grid;
  grid.length_m = options.length_m;
  grid.d1_m = kPaperGridD1_m;
  grid.d2_m = plan.grid_d2_m;
  for (size_t c = 0; c < plan.cells.size(); ++c)
    for (int k = 0; k < options.repeats; ++k) {
      RunSpec r = grid;
      r.cell = static_cast<int>(c);
      r.speed_m_s = plan.cells[c].speed_m_s;
      r.kp = plan.cells[c].kp;
      r.ki_per_sample = plan.cells[c].ki_per_sample;
      r.repeat = k;
      r.seed = options.seed + static_cast<uint64_t>(k);
      plan.runs.push_back(r);
    }

  // Uncorrected runs keep the gains of the Fig. 5 case; they are switched off.
  RunSpec extra = grid;
  extra.speed_m_s = options.speeds_m_s.front();
  extra.kp = kFig5Kp;
  extra.ki_per_sample = kFig5KiPerSample;
  extra.seed = options.seed;
  extra.kind = RunKind::grid_uncorrected;
  extra.corrected = false;
  plan.runs.push_back(extra);

  RunSpec fig5 = extra;
  fig5.d1_m = kFig5D1_m;
  fig5.d2_m = plan.fig5_d2_m;
  fig5.speed_m_s = kFig5Speed_m_s;
  fig5.keep_ticks = true;
  fig5.kind = RunKind::fig5;
  fig5.corrected = true;
  plan.runs.push_back(fig5);
  fig5.kind = RunKind::fig5_uncorrected;
  fig5.corrected = false;
  plan.runs.push_back(fig5);

  if (options.predictive)
    for (double v : options.speeds_m_s)
      for (int k = 0; k < options.repeats; ++k) {
        RunSpec r = grid;
        r.kind = RunKind::predictive;
        r.speed_m_s = v;
        r.repeat = k;
        r.seed = options.seed + static_cast<uint64_t>(k);
        plan.runs.push_back(r);
      }
  return plan;
}

rectify::Scenario scenario_for(const rectify::Scenario& base, const RunSpec& run) {
  rectify::Scenario s = base;
  s.seam.length_m = run.length_m;
  s.program.d1_m = run.d1_m;
  s.program.d2_m = run.d2_m;
  s.program.speed_m_s = run.speed_m_s;
  s.controller.kp = run.kp;
  s.controller.ki_per_sample = run.ki_per_sample;
  s.controller.enabled = run.corrected;
  s.controller.mode = run.kind == RunKind::predictive ? "predictive" : "pi";
  s.run.seed = run.seed;
  s.run.csv.clear();  // the runner writes the CSVs it wants
  rectify::validate(s);
  return s;
}

std::vector<CellStats> aggregate(const Plan& plan, const std::vector<rectify::RunSummary>& summaries) {
  if (summaries.size() != plan.runs.size()) throw std::invalid_argument("aggregate: one summary per run");
  std::vector<CellStats> cells(plan.cells.size());
  for (size_t c = 0; c < cells.size(); ++c) {
    cells[c].cell = plan.cells[c];
    cells[c].paper = paper_cell(plan.cells[c].speed_m_s, plan.cells[c].kp, plan.cells[c].ki_per_sample);
  }
  for (size_t i = 0; i < plan.runs.size(); ++i) {
    const RunSpec& r = plan.runs[i];
    if (r.kind != RunKind::grid) continue;
    CellStats& c = cells[static_cast<size_t>(r.cell)];
    const rectify::RunSummary& s = summaries[i];
    ++c.runs;
    c.rms_measured_mm += s.rms_measured_mm;
    c.max_measured_mm += s.max_measured_mm;
    c.rms_true_mm += s.rms_true_mm;
    c.max_true_mm += s.max_true_mm;
    c.worst_max_true_mm = std::max(c.worst_max_true_mm, s.max_true_mm);
  }
  for (CellStats& c : cells) {
    if (c.runs == 0) continue;
    const double n = c.runs;
    c.rms_measured_mm /= n;
    c.max_measured_mm /= n;
    c.rms_true_mm /= n;
    c.max_true_mm /= n;
  }
  return cells;
}

std::vector<PredictiveStats> predictive_stats(const Plan& plan, const std::vector<rectify::RunSummary>& summaries) {
  if (summaries.size() != plan.runs.size()) throw std::invalid_argument("predictive_stats: one summary per run");
  std::vector<PredictiveStats> out;
  for (size_t i = 0; i < plan.runs.size(); ++i) {
    const RunSpec& r = plan.runs[i];
    if (r.kind != RunKind::predictive) continue;
    auto it =
        std::find_if(out.begin(), out.end(), [&](const PredictiveStats& p) { return same(p.speed_m_s, r.speed_m_s); });
    if (it == out.end()) {
      out.push_back({});
      it = out.end() - 1;
      it->speed_m_s = r.speed_m_s;
    }
    ++it->runs;
    it->rms_measured_mm += summaries[i].rms_measured_mm;
    it->max_measured_mm += summaries[i].max_measured_mm;
    it->rms_true_mm += summaries[i].rms_true_mm;
    it->max_true_mm += summaries[i].max_true_mm;
  }
  for (PredictiveStats& p : out) {
    p.rms_measured_mm /= p.runs;
    p.max_measured_mm /= p.runs;
    p.rms_true_mm /= p.runs;
    p.max_true_mm /= p.runs;
  }
  return out;
}

const CellStats* find_cell(const std::vector<CellStats>& cells, double speed_m_s, double kp, double ki_per_sample) {
  for (const CellStats& c : cells)
    if (same(c.cell.speed_m_s, speed_m_s) && same(c.cell.kp, kp) && same(c.cell.ki_per_sample, ki_per_sample))
      return &c;
  return nullptr;
}

DecayFit fit_decay(const std::vector<rectify::TickRecord>& ticks, double window_s) {
  DecayFit fit;
  fit.window_s = window_s;
  const auto onset =
      std::find_if(ticks.begin(), ticks.end(), [](const rectify::TickRecord& r) { return r.correction_y_m != 0.0; });
  if (onset == ticks.end()) return fit;
  fit.onset_s = onset->t_s;
  std::vector<double> t, e;
  for (auto it = onset; it != ticks.end() && it->t_s <= fit.onset_s + window_s; ++it) {
    t.push_back(it->t_s - fit.onset_s);
    e.push_back(it->true_y_m);
  }
  fit.samples = static_cast<int>(t.size());
  if (t.size() < 10) return fit;

  // For a given tau the model is linear in (a, b): solve the 2x2 normal equations.
  struct Linear {
    double a, b, sse;
  };
  const auto solve = [&](double tau) {
    double n = 0, sf = 0, sff = 0, se = 0, sfe = 0;
    for (size_t i = 0; i < t.size(); ++i) {
      const double f = std::exp(-t[i] / tau);
      n += 1;
      sf += f;
      sff += f * f;
      se += e[i];
      sfe += f * e[i];
    }
    const double det = n * sff - sf * sf;
    Linear l{se / n, 0.0, 0.0};
    if (std::fabs(det) > 1e-300) {
      l.a = (sff * se - sf * sfe) / det;
      l.b = (n * sfe - sf * se) / det;
    }
    for (size_t i = 0; i < t.size(); ++i) {
      const double r = e[i] - l.a - l.b * std::exp(-t[i] / tau);
      l.sse += r * r;
    }
    return l;
  };
  // Coarse log grid over tau, then golden-section search around the best point.
  const double tau_lo = 0.01, tau_hi = 20.0;
  const int grid = 400;
  std::vector<double> taus(grid);
  int best = 0;
  double best_sse = INFINITY;
  for (int k = 0; k < grid; ++k) {
    taus[k] = tau_lo * std::pow(tau_hi / tau_lo, static_cast<double>(k) / (grid - 1));
    const double sse = solve(taus[k]).sse;
    if (sse < best_sse) best_sse = sse, best = k;
  }
  double lo = std::log(taus[std::max(best - 1, 0)]), hi = std::log(taus[std::min(best + 1, grid - 1)]);
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int it = 0; it < 60; ++it) {
    const double m1 = hi - g * (hi - lo), m2 = lo + g * (hi - lo);
    if (solve(std::exp(m1)).sse < solve(std::exp(m2)).sse)
      hi = m2;
    else
      lo = m1;
  }
  fit.tau_s = std::exp(0.5 * (lo + hi));
  const Linear l = solve(fit.tau_s);
  fit.settled_m = l.a;
  fit.amplitude_m = l.b;
  fit.rms_residual_m = std::sqrt(l.sse / static_cast<double>(t.size()));
  fit.ok = fit.tau_s > tau_lo * 1.01 && fit.tau_s < tau_hi * 0.99 && std::isfinite(fit.tau_s);
  return fit;
}

Fig5Stats fig5_stats(const std::vector<rectify::TickRecord>& corrected, const rectify::RunSummary& corrected_summary,
                     const rectify::RunSummary& uncorrected_summary, const rectify::Scenario& scenario) {
  Fig5Stats f;
  f.corrected = corrected_summary;
  f.uncorrected = uncorrected_summary;
  f.d1_mm = kFig5D1_m * 1e3;
  const double period_s = 1.0 / scenario.sensor.rate_hz;
  f.tau_theorem_s = (1.0 + kFig5Kp) * period_s / kFig5KiPerSample;
  if (corrected.empty()) return f;
  f.available = true;
  f.true_at_start_mm = corrected.front().true_y_m * 1e3;
  double sum = 0;
  int64_t n = 0;
  for (const rectify::TickRecord& r : corrected) {
    if (!r.measured || !r.measured_valid) continue;
    if (n == 0) f.first_measured_mm = r.measured_y_m * 1e3;
    ++n;
    sum += r.measured_y_m * r.measured_y_m;
    f.record_max_measured_mm = std::max(f.record_max_measured_mm, std::fabs(r.measured_y_m) * 1e3);
  }
  if (n) f.record_rms_measured_mm = std::sqrt(sum / static_cast<double>(n)) * 1e3;
  const double x0 = corrected.front().true_y_m;
  for (const rectify::TickRecord& r : corrected) {
    const double fraction = x0 != 0.0 ? r.true_y_m / x0 : 0.0;
    if (std::isnan(f.efold_s) && fraction <= std::exp(-1.0)) f.efold_s = r.t_s;
    if (std::isnan(f.efold2_s) && fraction <= std::exp(-2.0)) f.efold2_s = r.t_s;
  }
  f.fit = fit_decay(corrected, std::max(1.0, 3.0 * f.tau_theorem_s));
  return f;
}

std::vector<Check> acceptance_checks(const Plan& plan, const std::vector<CellStats>& cells, const Fig5Stats& fig5,
                                     double grid_wall_s) {
  std::vector<Check> checks;
  const auto is_ki = [](const CellStats& c, double ki) { return same(c.cell.ki_per_sample, ki); };
  const auto paper_speed = [](const CellStats& c) {
    return same(c.cell.speed_m_s, kPaperSpeeds[0]) || same(c.cell.speed_m_s, kPaperSpeeds[1]);
  };

  {  // 1. RMS within +-25 % of the paper for ki in {0.1, 0.2}
    Check k = named("measured RMS within +-25 % of the paper's cell, every ki in {0.1, 0.2} cell");
    double worst = -1;
    std::string worst_detail, outside;
    int n = 0;
    for (const CellStats& c : cells) {
      if (!c.paper || !(is_ki(c, 0.1) || is_ki(c, 0.2)) || c.runs == 0) continue;
      ++n;
      const double dev = c.rms_measured_mm / c.paper->rms_mm - 1.0;
      if (std::fabs(dev) > worst) {
        worst = std::fabs(dev);
        worst_detail =
            cell_name(c.cell) + format(": %.4f vs %.4f (%+.1f %%)", c.rms_measured_mm, c.paper->rms_mm, dev * 100.0);
      }
      if (std::fabs(dev) > 0.25) outside += "; outside: " + cell_name(c.cell) + format(" %+.1f %%", dev * 100.0);
    }
    k.applicable = n > 0;
    k.pass = k.applicable && outside.empty();
    k.detail = format("%.0f of 12 cells; worst ", n) + worst_detail + outside;
    checks.push_back(k);
  }
  {  // 2. RMS below 0.07 mm at ki = 0.2
    Check k = named("measured RMS below 0.07 mm at ki = 0.2, both speeds");
    double highest = -1;
    std::string where;
    for (const CellStats& c : cells) {
      if (!is_ki(c, 0.2) || !paper_speed(c) || c.runs == 0) continue;
      k.applicable = true;
      if (c.rms_measured_mm > highest) highest = c.rms_measured_mm, where = cell_name(c.cell);
    }
    k.pass = k.applicable && highest < 0.07;
    k.detail = format("highest %.4f mm (", highest) + where + ")";
    checks.push_back(k);
  }
  {  // 3. max |x_E| below 0.4 mm for ki <= 0.2
    Check k = named("measured max |x_E| below 0.4 mm for ki <= 0.2");
    double highest = -1;
    std::string where;
    for (const CellStats& c : cells) {
      if (c.cell.ki_per_sample > 0.2 + 1e-9 || c.runs == 0) continue;
      k.applicable = true;
      if (c.max_measured_mm > highest) highest = c.max_measured_mm, where = cell_name(c.cell);
    }
    k.pass = k.applicable && highest < 0.4;
    k.detail = format("highest %.4f mm (", highest) + where + ")";
    checks.push_back(k);
  }
  {  // 4. RMS grows with speed at ki = 0.1
    Check k = named("measured RMS grows with speed at ki = 0.1");
    k.pass = true;
    for (double kp : plan.options.kps) {
      std::vector<const CellStats*> row;
      for (const CellStats& c : cells)
        if (is_ki(c, 0.1) && same(c.cell.kp, kp) && c.runs) row.push_back(&c);
      if (row.size() < 2) continue;
      std::sort(row.begin(), row.end(),
                [](const CellStats* a, const CellStats* b) { return a->cell.speed_m_s < b->cell.speed_m_s; });
      k.applicable = true;
      std::string line = format("kp %g:", kp + 0.0);
      for (size_t i = 0; i < row.size(); ++i) {
        line += format(i ? " -> %.4f" : " %.4f", row[i]->rms_measured_mm);
        if (i && !(row[i]->rms_measured_mm > row[i - 1]->rms_measured_mm)) k.pass = false;
      }
      k.detail += (k.detail.empty() ? "" : "; ") + line;
    }
    k.pass = k.pass && k.applicable;
    checks.push_back(k);
  }
  {  // 5. ki = 0.4 at least 2x ki = 0.2, but bounded. Per speed, on the
     // median over kp of the cell ratios: the paper's own cells go down to
     // 1.98x (v = 10, kp = 0), and a median is not carried by one cell.
    Check k = named(
        "ki = 0.4: measured RMS >= 2x that of ki = 0.2 (per speed, median over kp), "
        "and no divergence (max |true| < 1 mm)");
    double lowest_cell = INFINITY, highest_cell = 0, worst_true = 0;
    bool all_speeds = true;
    for (double v : plan.options.speeds_m_s) {
      std::vector<double> ratios;
      for (double kp : plan.options.kps) {
        const CellStats* c4 = find_cell(cells, v, kp, 0.4);
        const CellStats* c2 = find_cell(cells, v, kp, 0.2);
        if (!c4 || !c2 || !c4->runs || !c2->runs) continue;
        ratios.push_back(c4->rms_measured_mm / c2->rms_measured_mm);
        lowest_cell = std::min(lowest_cell, ratios.back());
        highest_cell = std::max(highest_cell, ratios.back());
        worst_true = std::max(worst_true, c4->worst_max_true_mm);
      }
      if (ratios.empty()) continue;
      k.applicable = true;
      std::sort(ratios.begin(), ratios.end());
      const size_t m = ratios.size() / 2;
      const double median = ratios.size() % 2 ? ratios[m] : 0.5 * (ratios[m - 1] + ratios[m]);
      if (median < 2.0) all_speeds = false;
      k.detail += format("v = %g mm/s: %.2fx; ", v * 1e3, median);
    }
    k.pass = k.applicable && all_speeds && worst_true < 1.0;
    k.detail += format("cells %.2fx to %.2fx; max |true| %.3f mm", lowest_cell, highest_cell, worst_true);
    checks.push_back(k);
  }
  {  // 6. kp changes RMS by under 10 % for ki <= 0.2
    Check k = named("kp in [-0.2, 0.2] changes measured RMS by under 10 % (vs kp = 0), ki <= 0.2");
    double worst = -1;
    std::string where;
    for (const CellStats& c : cells) {
      if (c.cell.ki_per_sample > 0.2 + 1e-9 || same(c.cell.kp, 0.0) || std::fabs(c.cell.kp) > 0.2 + 1e-9 || c.runs == 0)
        continue;
      const CellStats* zero = find_cell(cells, c.cell.speed_m_s, 0.0, c.cell.ki_per_sample);
      if (!zero || zero->runs == 0) continue;
      k.applicable = true;
      const double change = c.rms_measured_mm / zero->rms_measured_mm - 1.0;
      if (std::fabs(change) > worst)
        worst = std::fabs(change),
        where = cell_name(c.cell) + format(": %.4f vs %.4f at kp = 0", c.rms_measured_mm, zero->rms_measured_mm);
    }
    k.pass = k.applicable && worst < 0.10;
    k.detail = format("largest change %.1f %% (", worst * 100.0) + where + ")";
    checks.push_back(k);
  }
  {  // 7-8. Fig. 5
    Check start = named("Fig. 5: the error starts near D1 (true error at t = 0 within 0.05 mm of D1)");
    Check tau = named(
        "Fig. 5: settles with Theorem 1's time constant (1 + kp)/ki: the true error is down to 1/e of "
        "its start (63 % settled) within +-25 % of tau after rectification starts");
    start.applicable = tau.applicable = fig5.available;
    if (fig5.available) {
      start.pass = std::fabs(fig5.true_at_start_mm - fig5.d1_mm) <= 0.05;
      start.detail = format(
          "true %.3f mm at t = 0, D1 = %.2f mm; first sample %.3f mm; max |x_E| over the record "
          "%.3f mm (paper 0.39, at the start)",
          fig5.true_at_start_mm, fig5.d1_mm, fig5.first_measured_mm, fig5.record_max_measured_mm);
      const double e1 = fig5.efold_s / fig5.tau_theorem_s - 1.0, e2 = fig5.efold2_s / (2 * fig5.tau_theorem_s) - 1.0;
      tau.pass = std::fabs(e1) <= 0.25;  // false for NAN
      tau.detail = format(
          "1/e at %.3f s vs tau %.3f s (%+.0f %%). Not checked, the delay's signature: 1/e^2 at "
          "%.3f s vs 2 tau %.3f s (%+.0f %%); exponential tail after the dead time tau %.3f s (%+.0f %%)",
          fig5.efold_s, fig5.tau_theorem_s, e1 * 100.0, fig5.efold2_s, 2 * fig5.tau_theorem_s, e2 * 100.0,
          fig5.fit.tau_s, (fig5.fit.tau_s / fig5.tau_theorem_s - 1.0) * 100.0);
    }
    checks.push_back(start);
    checks.push_back(tau);
  }
  {  // 9. wall time
    Check k = named("the full grid finishes in under 5 minutes");
    k.applicable = plan.is_paper_grid();
    k.pass = k.applicable && grid_wall_s < 300.0;
    k.detail = format("%.1f s wall for %.0f runs", grid_wall_s, static_cast<double>(plan.runs.size()));
    checks.push_back(k);
  }
  for (size_t i = 0; i + 1 < checks.size(); ++i)
    if (!checks[i].applicable) checks[i].detail.clear();  // no numbers to show
  return checks;
}

}  // namespace rectify::experiment

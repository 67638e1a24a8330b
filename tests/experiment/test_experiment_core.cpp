// The experiment's rules, without running the simulator: the paper's values,
// the plan (cells, seeds, geometry), per-cell means, the Fig. 5 decay fit and
// the acceptance checks.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "experiment.hpp"

using namespace rectify;
using namespace rectify::experiment;

TEST(ExperimentPaper, TablesAreTheDesignValues) {
  const auto a = paper_cell(0.005, 0.0, 0.1);
  ASSERT_TRUE(a);
  EXPECT_DOUBLE_EQ(a->rms_mm, 0.0565);
  EXPECT_DOUBLE_EQ(a->max_mm, 0.3371);
  const auto b = paper_cell(0.010, 0.2, 0.4);
  ASSERT_TRUE(b);
  EXPECT_DOUBLE_EQ(b->rms_mm, 0.1340);
  EXPECT_DOUBLE_EQ(b->max_mm, 0.4432);
  const auto c = paper_cell(0.005, -0.2, 0.2);
  ASSERT_TRUE(c);
  EXPECT_DOUBLE_EQ(c->rms_mm, 0.0562);
  EXPECT_DOUBLE_EQ(c->max_mm, 0.3701);
  EXPECT_FALSE(paper_cell(0.007, 0.0, 0.1));
  EXPECT_FALSE(paper_cell(0.005, 0.1, 0.1));
  EXPECT_FALSE(paper_cell(0.005, 0.0, 0.3));
}

TEST(ExperimentPlan, FullGridHasTheSameSeedsInEveryCell) {
  const Plan plan = make_plan(GridOptions{});
  EXPECT_EQ(plan.cells.size(), 18u);
  EXPECT_EQ(plan.runs.size(), 54u + 3u + 6u);
  EXPECT_TRUE(plan.is_paper_grid());
  EXPECT_DOUBLE_EQ(plan.grid_d2_m, -0.008);
  EXPECT_DOUBLE_EQ(plan.fig5_d2_m, -0.0045);
  std::vector<std::set<uint64_t>> seeds(plan.cells.size());
  int extras = 0;
  for (const RunSpec& r : plan.runs) {
    if (r.kind == RunKind::predictive) {
      EXPECT_EQ(r.seed, 1u + static_cast<uint64_t>(r.repeat)) << "the grid's seeds";
      EXPECT_DOUBLE_EQ(r.d2_m, -0.008);
      continue;
    }
    if (r.kind != RunKind::grid) {
      ++extras;
      EXPECT_EQ(r.seed, 1u);
      continue;
    }
    EXPECT_EQ(r.seed, 1u + static_cast<uint64_t>(r.repeat));
    EXPECT_DOUBLE_EQ(r.d1_m, 0.0);
    EXPECT_DOUBLE_EQ(r.d2_m, -0.008);
    EXPECT_TRUE(r.corrected);
    EXPECT_FALSE(r.keep_ticks);
    seeds[static_cast<size_t>(r.cell)].insert(r.seed);
  }
  EXPECT_EQ(extras, 3);
  for (const auto& s : seeds) EXPECT_EQ(s, (std::set<uint64_t>{1, 2, 3}));
}

TEST(ExperimentPlan, ExtrasAreTheUncorrectedAndFig5Runs) {
  const Plan plan = make_plan(GridOptions{});
  const RunSpec& grid_off = plan.runs[54];
  const RunSpec& fig5 = plan.runs[55];
  const RunSpec& fig5_off = plan.runs[56];
  EXPECT_EQ(grid_off.kind, RunKind::grid_uncorrected);
  EXPECT_FALSE(grid_off.corrected);
  EXPECT_DOUBLE_EQ(grid_off.d2_m, -0.008);
  EXPECT_EQ(fig5.kind, RunKind::fig5);
  EXPECT_TRUE(fig5.corrected);
  EXPECT_TRUE(fig5.keep_ticks);
  EXPECT_DOUBLE_EQ(fig5.d1_m, 0.00039);
  EXPECT_DOUBLE_EQ(fig5.d2_m, -0.0045);
  EXPECT_DOUBLE_EQ(fig5.speed_m_s, 0.005);
  EXPECT_DOUBLE_EQ(fig5.kp, 0.0);
  EXPECT_DOUBLE_EQ(fig5.ki_per_sample, 0.1);
  EXPECT_EQ(fig5_off.kind, RunKind::fig5_uncorrected);
  EXPECT_FALSE(fig5_off.corrected);
  EXPECT_TRUE(fig5_off.keep_ticks);
  EXPECT_DOUBLE_EQ(fig5_off.d2_m, fig5.d2_m);
}

TEST(ExperimentPlan, ShortSeamKeepsThePaperSlope) {
  GridOptions o;
  o.length_m = 0.1;
  o.repeats = 1;
  o.seed = 7;
  o.speeds_m_s = {0.005};
  o.kps = {0.0};
  const Plan plan = make_plan(o);
  EXPECT_FALSE(plan.is_paper_grid());
  EXPECT_EQ(plan.cells.size(), 3u);
  EXPECT_EQ(plan.runs.size(), 3u + 3u + 1u);
  EXPECT_NEAR(plan.grid_d2_m, -0.0016, 1e-15);
  EXPECT_NEAR(plan.fig5_d2_m, 0.00039 + (-0.0045 - 0.00039) * 0.2, 1e-15);
  for (const RunSpec& r : plan.runs) {
    EXPECT_EQ(r.seed, 7u);
    EXPECT_DOUBLE_EQ(r.length_m, 0.1);
  }
  EXPECT_THROW(make_plan(GridOptions{0.5, {}, {0.0}, {0.1}, 1, 1}), std::invalid_argument);
  EXPECT_THROW(make_plan(GridOptions{0.5, {0.005}, {0.0}, {0.1}, 0, 1}), std::invalid_argument);
}

TEST(ExperimentPlan, ScenarioCarriesTheRun) {
  rectify::Scenario base;
  const Plan plan = make_plan(GridOptions{});
  const RunSpec& r = plan.runs[56];  // Fig. 5, uncorrected
  const rectify::Scenario s = scenario_for(base, r);
  EXPECT_DOUBLE_EQ(s.program.d1_m, 0.00039);
  EXPECT_DOUBLE_EQ(s.program.d2_m, -0.0045);
  EXPECT_FALSE(s.controller.enabled);
  EXPECT_EQ(s.run.seed, 1u);
  EXPECT_TRUE(s.run.csv.empty());
  const rectify::Scenario g = scenario_for(base, plan.runs[5]);  // cell 1, repeat 2
  EXPECT_DOUBLE_EQ(g.controller.kp, 0.0);
  EXPECT_DOUBLE_EQ(g.controller.ki_per_sample, 0.1);
  EXPECT_EQ(g.run.seed, 3u);
  EXPECT_EQ(g.controller.mode, "pi");
  // The paper's runs use its PI law even on a predictive scenario; the
  // predictive runs the predictive mode.
  base.controller.mode = "predictive";
  EXPECT_EQ(scenario_for(base, plan.runs[5]).controller.mode, "pi");
  EXPECT_EQ(scenario_for(base, plan.runs.back()).controller.mode, "predictive");
  base.controller.mode = "pi";
  EXPECT_EQ(plan.runs.back().kind, RunKind::predictive);
  EXPECT_EQ(scenario_for(base, plan.runs.back()).controller.mode, "predictive");
  GridOptions without;
  without.predictive = false;
  EXPECT_EQ(make_plan(without).runs.size(), 57u);
}

TEST(ExperimentAggregate, PredictiveRunsAreMeanedPerSpeed) {
  const Plan plan = make_plan(GridOptions{});
  std::vector<rectify::RunSummary> s(plan.runs.size());
  for (size_t i = 0; i < plan.runs.size(); ++i)
    if (plan.runs[i].kind == RunKind::predictive)
      s[i].rms_true_mm = plan.runs[i].speed_m_s * 1e3 + plan.runs[i].repeat;  // 5, 6, 7 and 10, 11, 12
  const auto p = predictive_stats(plan, s);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_DOUBLE_EQ(p[0].speed_m_s, 0.005);
  EXPECT_EQ(p[0].runs, 3);
  EXPECT_DOUBLE_EQ(p[0].rms_true_mm, 6.0);
  EXPECT_DOUBLE_EQ(p[1].rms_true_mm, 11.0);
}

TEST(ExperimentAggregate, CellIsTheMeanOfItsRepeats) {
  GridOptions o;
  o.speeds_m_s = {0.005};
  o.kps = {0.0};
  o.kis_per_sample = {0.1};
  o.repeats = 3;
  const Plan plan = make_plan(o);
  std::vector<rectify::RunSummary> s(plan.runs.size());
  for (int k = 0; k < 3; ++k) {
    s[static_cast<size_t>(k)].rms_measured_mm = 0.05 + 0.01 * k;
    s[static_cast<size_t>(k)].max_true_mm = 0.1 * (k + 1);
  }
  s[3].rms_measured_mm = 99;  // extras do not count
  const auto cells = aggregate(plan, s);
  ASSERT_EQ(cells.size(), 1u);
  EXPECT_EQ(cells[0].runs, 3);
  EXPECT_NEAR(cells[0].rms_measured_mm, 0.06, 1e-12);
  EXPECT_NEAR(cells[0].max_true_mm, 0.2, 1e-12);
  EXPECT_NEAR(cells[0].worst_max_true_mm, 0.3, 1e-12);
  ASSERT_TRUE(cells[0].paper);
  EXPECT_DOUBLE_EQ(cells[0].paper->rms_mm, 0.0565);
}

namespace {

// Ticks at 250 Hz: the error holds e0 until `onset`, then decays to `settled` with `tau`.
std::vector<rectify::TickRecord> decay_ticks(double e0, double settled, double tau, double onset, double wobble) {
  std::vector<rectify::TickRecord> ticks;
  for (int k = 0; k < 2500; ++k) {
    rectify::TickRecord r;
    r.t_s = k * 0.004;
    const bool on = r.t_s >= onset;
    r.correction_y_m = on ? 1e-6 : 0.0;
    r.true_y_m = on ? settled + (e0 - settled) * std::exp(-(r.t_s - onset) / tau) : e0;
    r.true_y_m += wobble * std::sin(2 * M_PI * 7.3 * r.t_s);
    ticks.push_back(r);
  }
  return ticks;
}

}  // namespace

TEST(ExperimentFit, RecoversAnExponential) {
  const auto ticks = decay_ticks(0.00039, -0.00002, 0.4, 0.12, 0.0);
  const DecayFit f = fit_decay(ticks, 1.2);
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.onset_s, 0.12, 1e-9);
  EXPECT_NEAR(f.tau_s, 0.4, 1e-4);
  EXPECT_NEAR(f.settled_m, -0.00002, 1e-8);
  EXPECT_NEAR(f.amplitude_m, 0.00041, 1e-8);
  EXPECT_LT(f.rms_residual_m, 1e-9);
  EXPECT_NEAR(f.samples, 301, 1);
}

TEST(ExperimentFit, ToleratesWobbleAndTellsTimeConstantsApart) {
  const auto fast = fit_decay(decay_ticks(0.00039, 0.0, 0.28, 0.12, 0.00001), 1.2);
  const auto slow = fit_decay(decay_ticks(0.00039, 0.0, 0.40, 0.12, 0.00001), 1.2);
  ASSERT_TRUE(fast.ok && slow.ok);
  EXPECT_NEAR(fast.tau_s, 0.28, 0.01);
  EXPECT_NEAR(slow.tau_s, 0.40, 0.01);
}

// The 1/e and 1/e^2 times count from t = 0 (rectification on), dead time included.
TEST(ExperimentFit, EfoldTimesFromTheStart) {
  rectify::Scenario scenario;
  const rectify::RunSummary none{};
  const auto plain = fig5_stats(decay_ticks(0.00039, 0.0, 0.4, 0.0, 0.0), none, none, scenario);
  EXPECT_NEAR(plain.efold_s, 0.4, 0.0041);  // one 4 ms tick
  EXPECT_NEAR(plain.efold2_s, 0.8, 0.0041);
  const auto delayed = fig5_stats(decay_ticks(0.00039, 0.0, 0.3, 0.12, 0.0), none, none, scenario);
  EXPECT_NEAR(delayed.efold_s, 0.42, 0.0041);
  EXPECT_NEAR(delayed.efold2_s, 0.72, 0.0041);
  EXPECT_NEAR(delayed.fit.tau_s, 0.3, 1e-3);
  const auto stuck = fig5_stats(decay_ticks(0.00039, 0.0003, 0.4, 0.0, 0.0), none, none, scenario);
  EXPECT_TRUE(std::isnan(stuck.efold_s)) << "never down to 1/e";
}

TEST(ExperimentFit, NoCorrectionNoFit) {
  auto ticks = decay_ticks(0.00039, 0.0, 0.4, 0.12, 0.0);
  for (auto& r : ticks) r.correction_y_m = 0.0;
  EXPECT_FALSE(fit_decay(ticks, 1.2).ok);
}

namespace {

// Cell statistics equal to the paper's values (measured), true = half of them.
std::vector<CellStats> paper_as_sim(const Plan& plan) {
  std::vector<CellStats> cells;
  for (const Cell& c : plan.cells) {
    CellStats s;
    s.cell = c;
    s.runs = 3;
    s.paper = paper_cell(c.speed_m_s, c.kp, c.ki_per_sample);
    s.rms_measured_mm = s.paper->rms_mm;
    s.max_measured_mm = s.paper->max_mm;
    s.rms_true_mm = 0.5 * s.paper->rms_mm;
    s.max_true_mm = s.worst_max_true_mm = 0.5 * s.paper->max_mm;
    cells.push_back(s);
  }
  return cells;
}

Fig5Stats ideal_fig5() {
  Fig5Stats f;
  f.available = true;
  f.d1_mm = 0.39;
  f.true_at_start_mm = 0.38;
  f.tau_theorem_s = 0.4;
  f.efold_s = 0.41;
  f.efold2_s = 0.8;
  f.fit.ok = true;
  f.fit.tau_s = 0.41;
  return f;
}

}  // namespace

// The criteria are fair: the paper's own numbers pass every one of them.
TEST(ExperimentChecks, ThePaperPassesItsOwnCriteria) {
  const Plan plan = make_plan(GridOptions{});
  const auto checks = acceptance_checks(plan, paper_as_sim(plan), ideal_fig5(), 120.0);
  ASSERT_EQ(checks.size(), 9u);
  for (const Check& c : checks) {
    EXPECT_TRUE(c.applicable) << c.criterion;
    EXPECT_TRUE(c.pass) << c.criterion << ": " << c.detail;
  }
}

TEST(ExperimentChecks, EachCriterionCanFail) {
  const Plan plan = make_plan(GridOptions{});
  const auto verdict = [&](const std::vector<CellStats>& cells, const Fig5Stats& f, double wall, size_t i) {
    return acceptance_checks(plan, cells, f, wall).at(i).pass;
  };
  const auto cells = paper_as_sim(plan);
  const auto scaled = [&](double v, double ki, double kp, double factor) {
    auto c = cells;
    for (auto& s : c)
      if (std::fabs(s.cell.speed_m_s - v) < 1e-12 && std::fabs(s.cell.ki_per_sample - ki) < 1e-12 &&
          std::fabs(s.cell.kp - kp) < 1e-12)
        s.rms_measured_mm *= factor;
    return c;
  };
  EXPECT_FALSE(verdict(scaled(0.005, 0.1, 0.0, 1.3), ideal_fig5(), 120, 0));  // +30 % off the paper
  EXPECT_FALSE(verdict(scaled(0.010, 0.2, 0.0, 1.1), ideal_fig5(), 120, 1));  // 0.0737 mm > 0.07
  auto high_max = cells;
  high_max[0].max_measured_mm = 0.41;
  EXPECT_FALSE(verdict(high_max, ideal_fig5(), 120, 2));
  EXPECT_FALSE(verdict(scaled(0.010, 0.1, 0.2, 0.6), ideal_fig5(), 120, 3));  // slower than at 5 mm/s
  auto flat = cells;
  for (auto& s : flat)
    if (std::fabs(s.cell.ki_per_sample - 0.4) < 1e-12) s.rms_measured_mm *= 0.6;
  EXPECT_FALSE(verdict(flat, ideal_fig5(), 120, 4));  // no degradation at 0.4
  auto diverged = cells;
  diverged.back().worst_max_true_mm = 5.0;
  EXPECT_FALSE(verdict(diverged, ideal_fig5(), 120, 4));
  EXPECT_FALSE(verdict(scaled(0.005, 0.2, 0.2, 1.15), ideal_fig5(), 120, 5));  // kp matters
  Fig5Stats off_start = ideal_fig5();
  off_start.true_at_start_mm = 0.2;
  EXPECT_FALSE(verdict(cells, off_start, 120, 6));
  Fig5Stats fast = ideal_fig5();
  fast.efold_s = 0.28;
  EXPECT_FALSE(verdict(cells, fast, 120, 7));
  Fig5Stats slow = ideal_fig5();
  slow.efold_s = 0.52;
  EXPECT_FALSE(verdict(cells, slow, 120, 7));
  Fig5Stats never = ideal_fig5();
  never.efold_s = NAN;
  EXPECT_FALSE(verdict(cells, never, 120, 7));
  EXPECT_FALSE(verdict(cells, ideal_fig5(), 301, 8));
}

TEST(ExperimentChecks, ReducedGridMarksWhatItCannotJudge) {
  GridOptions o;
  o.length_m = 0.15;
  o.repeats = 1;
  o.kps = {0.0};
  o.kis_per_sample = {0.1};
  o.speeds_m_s = {0.005};
  const Plan plan = make_plan(o);
  std::vector<CellStats> cells(1);
  cells[0].cell = plan.cells[0];
  cells[0].runs = 1;
  cells[0].rms_measured_mm = 0.06;
  const auto checks = acceptance_checks(plan, cells, ideal_fig5(), 5.0);
  EXPECT_FALSE(checks[3].applicable);  // one speed: no speed trend
  EXPECT_FALSE(checks[4].applicable);  // no ki = 0.4
  EXPECT_FALSE(checks[5].applicable);  // no kp != 0
  EXPECT_FALSE(checks[8].applicable);  // not the full grid
}

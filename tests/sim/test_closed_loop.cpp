// The in-process closed loop (Bullet arm + ray-cast sensor + librectify)
// against Theorem 1 of the paper, on a noise-free sensor with small latency.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "rectify_sim/closed_loop.hpp"

using namespace rectify;
using namespace rectify::control;
using namespace rectify::sim;

namespace {

// The paper's set-up without imperfections: no noise, quantisation, dropouts or waviness.
Scenario clean_scenario() {
  Scenario s = parse_scenario("");
  s.sensor.noise_sigma_m = 0.0;
  s.sensor.quantisation_m = 0.0;
  s.sensor.invalid_rate = 0.0;
  s.sensor.latency_s = 0.008;  // two servo ticks: "small latency"
  s.seam.waviness_amplitude_m = 0.0;
  return s;
}

struct Capture {
  double t, x;
};

// Lateral x_E of every delivered sample, stamped with its capture time.
std::vector<Capture> captures(const RunResult& r) {
  std::vector<Capture> out;
  for (const auto& t : r.ticks)
    if (t.measured && t.measured_valid)
      out.push_back({static_cast<double>(t.measured_capture_utime) * 1e-6, t.measured_y_m});
  return out;
}

class ConstantDeviation : public ::testing::TestWithParam<double> {};

}  // namespace

// Constant deviation C: x_E decays as C exp(-ki t / (1 + kp)) (Theorem 1, r = 0).
// Sampled at 25 Hz the loop is the recurrence x[k+1] - x[k] = -kp (x[k] - x[k-1]) - ki T x[k],
// which the simulation must follow to 1 % of C (what is left is the arm's one-tick lag and
// Bullet's float resolution); it differs from the continuous closed form by at most ~3 % of C
// (per sample (1 - ki T) against exp(-ki T), ki T = 0.1).
TEST_P(ConstantDeviation, DecaysAsTheorem1Predicts) {
  const double kp = GetParam();
  Scenario s = clean_scenario();
  const double c_m = 0.002;
  s.program.d1_m = s.program.d2_m = c_m;
  s.seam.length_m = 0.02;
  s.program.lead_in_s = 3.0;  // the decay happens at the start point
  s.controller.kp = kp;
  const RunResult r = run_in_process(s);
  const auto x = captures(r);
  ASSERT_GT(x.size(), 40u);
  const double ki = s.ki(), T = 1.0 / s.sensor.rate_hz;
  EXPECT_NEAR(x[0].x, c_m, 1e-5) << "the first sample sees the whole deviation";
  std::vector<double> rec{c_m};
  double worst_rec = 0, worst_cont = 0;
  for (size_t k = 1; k < 40; ++k) {
    const double prev2 = k >= 2 ? rec[k - 2] : 0.0;  // no correction before the first sample
    rec.push_back(rec[k - 1] - kp * (rec[k - 1] - prev2) - ki * T * rec[k - 1]);
    const double t = x[k].t - x[0].t;
    worst_rec = std::max(worst_rec, std::fabs(x[k].x - rec[k]));
    // Continuous form: the algebraic P loop makes x(0+) = C / (1 + kp); sampled, the P
    // term acts one sample late and rings with ratio -kp per sample, gone after ~4 samples.
    if (k >= 4)
      worst_cont = std::max(worst_cont, std::fabs(x[k].x - c_m / (1.0 + kp) * std::exp(-ki * t / (1.0 + kp))));
  }
  EXPECT_LT(worst_rec, 0.01 * c_m) << "kp = " << kp;
  EXPECT_LT(worst_cont, 0.035 * c_m) << "kp = " << kp;
  // after 40 samples (1.6 s, 4 time constants at kp = 0) little is left
  EXPECT_LT(std::fabs(x[39].x), 0.05 * c_m);
  RecordProperty("worst_vs_recurrence_um", std::to_string(worst_rec * 1e6));
  RecordProperty("worst_vs_closed_form_um", std::to_string(worst_cont * 1e6));
}

INSTANTIATE_TEST_SUITE_P(Kp, ConstantDeviation, ::testing::Values(-0.2, 0.0, 0.2));

// A deviation ramping at r: x_E settles at r / ki (Theorem 1). For a sampled
// integrator the balance ki T x = r T is exact, so 2 % covers what is left.
TEST(ClosedLoop, RampSettlesAtRateOverKi) {
  Scenario s = clean_scenario();
  s.seam.length_m = 0.1;
  s.program.speed_m_s = 0.01;
  s.program.d1_m = 0.0;
  s.program.d2_m = -0.008;
  s.program.lead_in_s = 0.5;
  const RunResult r = run_in_process(s);
  const double rate = (s.program.d2_m - s.program.d1_m) / s.seam.length_m * s.program.speed_m_s;  // m/s
  const double expected = rate / s.ki();
  double sum = 0;
  int n = 0;
  for (const auto& c : captures(r)) {
    if (c.t > s.program.lead_in_s + 3.0 && c.t < s.program.lead_in_s + 9.0) {
      sum += c.x;
      ++n;
    }
  }
  ASSERT_GT(n, 100);
  EXPECT_NEAR(sum / n, expected, 0.02 * std::fabs(expected)) << "r/ki = " << expected * 1e3 << " mm";
  RecordProperty("settled_mm", std::to_string(sum / n * 1e3));
}

// Truth at the torch: with the sensor 35 mm ahead of the tool, the true
// error is the tool point's, not the laser plane's. Uncorrected on a taught
// path that drifts from the seam by (D2 - D1) / L per metre, the laser plane
// sees the drift 35 mm further on: the two truths differ by that slope times
// the look-ahead, and the tool's own truth is the taught offset where the
// tool is. At zero look-ahead the two are the same number.
TEST(ClosedLoop, TrueErrorIsAtTheTorchNotInTheLaserPlane) {
  Scenario s = clean_scenario();
  s.seam.length_m = 0.1;
  s.program.speed_m_s = 0.02;
  s.program.d1_m = 0.0;
  s.program.d2_m = -0.004;
  s.program.lead_in_s = 0.2;
  s.sensor.look_ahead_m = 0.035;
  s.controller.enabled = false;
  const RunResult r = run_in_process(s);
  const double slope = (s.program.d2_m - s.program.d1_m) / s.seam.length_m;
  int checked = 0;
  for (const auto& t : r.ticks) {
    if (!t.moving || t.path_distance_m < 0.01 || t.path_distance_m > 0.06) continue;
    ASSERT_TRUE(std::isfinite(t.sensor_plane_true_y_m)) << "tick " << t.tick;
    // The taught path's offset where the tool is, d1 + slope * s (in the sensor's y as
    // scenarios mount it, x_E has the offset's sign), to the arm's sag and lag.
    EXPECT_NEAR(t.true_y_m, s.program.d1_m + slope * t.path_distance_m, 5e-5) << "tick " << t.tick;
    EXPECT_NEAR(t.sensor_plane_true_y_m - t.true_y_m, slope * s.sensor.look_ahead_m, 2e-6) << "tick " << t.tick;
    ++checked;
  }
  EXPECT_GT(checked, 500);
  EXPECT_TRUE(std::isfinite(r.summary.rms_true_sensor_plane_mm));
  EXPECT_GT(std::fabs(r.summary.rms_true_sensor_plane_mm - r.summary.rms_true_mm), 0.1);

  s.sensor.look_ahead_m = 0.0;
  const RunResult under = run_in_process(s);
  for (const auto& t : under.ticks) ASSERT_EQ(t.sensor_plane_true_y_m, t.true_y_m) << "tick " << t.tick;
  EXPECT_EQ(under.summary.rms_true_sensor_plane_mm, under.summary.rms_true_mm);
}

// Pure proportional control never converges: uncorrected, the error is the
// whole deviation; with ki = 0 the integral never removes it.
TEST(ClosedLoop, WithoutIntegralTheErrorStays) {
  Scenario s = clean_scenario();
  s.program.d1_m = s.program.d2_m = 0.002;
  s.seam.length_m = 0.02;
  s.program.lead_in_s = 2.0;
  s.controller.ki_per_sample = 0.0;
  s.controller.kp = 0.5;
  const auto x = captures(run_in_process(s));
  ASSERT_GT(x.size(), 40u);
  // x = C / (1 + kp) once settled (the 25 Hz P loop at kp = 0.5 is stable: pole at -0.5)
  EXPECT_NEAR(x[40].x, 0.002 / 1.5, 2e-5);
}

// A curved seam taught as a straight chord: without rectification the tool
// leaves the seam by the arc's sagitta; with it, the error stays a small
// fraction of the sensor's field of view and no frame loses the seam.
TEST(ClosedLoop, CurvedSeamIsTrackedWithinTheFieldOfView) {
  Scenario s = clean_scenario();
  s.seam.shape = "arc";
  s.seam.arc_radius_m = 0.6;
  s.seam.length_m = 0.3;
  s.program.path = "chord";
  s.program.d1_m = s.program.d2_m = 0.0;
  s.program.speed_m_s = 0.01;
  validate(s);
  const RunResult tracked = run_in_process(s);
  s.controller.enabled = false;
  const RunResult open = run_in_process(s);
  const double sagitta = 0.6 * (1.0 - std::cos(0.3 / 0.6 / 2.0));
  EXPECT_GT(open.summary.max_true_mm, 0.8 * sagitta * 1e3) << "the uncorrected chord must miss the arc";
  EXPECT_EQ(tracked.summary.samples_invalid, 0) << "the seam left the field of view";
  // At the ends the chord meets the arc at L / 2R: the deviation ramps at
  // r = v sin(L / 2R) there, so Theorem 1 bounds the error by about r / ki.
  const double ramp_bound_mm = s.program.speed_m_s * std::sin(0.3 / 0.6 / 2.0) / s.ki() * 1e3;
  EXPECT_LT(tracked.summary.max_true_mm, 1.15 * ramp_bound_mm) << "r/ki = " << ramp_bound_mm << " mm";
  EXPECT_LT(tracked.summary.max_true_mm, 0.1 * s.sensor.field_of_view_m / 2.0 * 1e3);
  EXPECT_LT(tracked.summary.max_true_mm, 0.1 * open.summary.max_true_mm);
  RecordProperty("uncorrected_max_mm", std::to_string(open.summary.max_true_mm));
  RecordProperty("tracked_max_mm", std::to_string(tracked.summary.max_true_mm));
}

// Same scenario and seed: bit-identical runs (what lockstep over LCM relies on).
TEST(ClosedLoop, DeterministicForASeed) {
  Scenario s = parse_scenario("");
  s.seam.length_m = 0.02;
  s.sensor.noise_sigma_m = 5e-5;
  s.sensor.invalid_rate = 0.05;
  const RunResult a = run_in_process(s), b = run_in_process(s);
  ASSERT_EQ(a.ticks.size(), b.ticks.size());
  for (size_t i = 0; i < a.ticks.size(); ++i) {
    ASSERT_EQ(a.ticks[i].measured_y_m, b.ticks[i].measured_y_m) << i;
    ASSERT_EQ(a.ticks[i].true_y_m, b.ticks[i].true_y_m) << i;
  }
  s.run.seed = 2;
  const RunResult c = run_in_process(s);
  EXPECT_NE(a.summary.rms_measured_mm, c.summary.rms_measured_mm) << "the seed must matter";
}

// The predictive mode (docs/method.md section 8) on the simulated arm and sensor.
// On the paper's ramp (8 mm over the seam) with the paper scenario's latency,
// lag, noise and waviness, its true error is well below the PI law's best;
// and at 300 ms latency, where ki = 0.4 per sample oscillates without bound,
// it tracks as well as at 120 ms.
TEST(ClosedLoopPredictive, BeatsThePiLawAndIgnoresLatency) {
  Scenario s = load_scenario(Scenario::resolve("scenarios/paper.toml"));
  s.seam.length_m = 0.15;
  s.program.d2_m = -0.008 * 0.15 / 0.5;  // the paper's slope
  s.program.speed_m_s = 0.01;
  const auto true_rms = [](Scenario sc) { return run_in_process(sc).summary.rms_true_mm; };
  Scenario pi = s;
  pi.controller.mode = "pi";
  pi.controller.ki_per_sample = 0.2;
  Scenario pred = s;
  pred.controller.mode = "predictive";
  const double pi_rms = true_rms(pi), pred_rms = true_rms(pred);
  Scenario slow = pred;
  slow.sensor.latency_s = 0.3;
  const double slow_rms = true_rms(slow);
  Scenario pi_slow = pi;
  pi_slow.sensor.latency_s = 0.3;
  pi_slow.controller.ki_per_sample = 0.4;
  const RunSummary pi_slow_summary = run_in_process(pi_slow).summary;
  std::printf("  true RMS, mm: PI ki 0.2 %.4f; predictive %.4f, at 300 ms %.4f; PI ki 0.4 at 300 ms %.4f (max %.3f)\n",
              pi_rms, pred_rms, slow_rms, pi_slow_summary.rms_true_mm, pi_slow_summary.max_true_mm);
  EXPECT_LT(pred_rms, 0.75 * pi_rms);
  EXPECT_LT(slow_rms, 1.5 * pred_rms) << "latency costs the predictor little (measured 1.28x)";
  EXPECT_LT(slow_rms, pi_rms) << "and it still beats the PI law at 120 ms";
  EXPECT_GT(pi_slow_summary.max_true_mm, 1.0) << "the PI law at ki = 0.4 and 300 ms is unstable";
}

// The seam model in the base frame (docs/method.md section 13) with the sensor
// 35 mm ahead of the torch, on the paper's cell physics (noise, latency, lag,
// waviness) and its drift, at reduced length. The PI law applies at the torch
// what the sensor sees 35 mm on, and loses the seam's last 35 mm; the seam
// model corrects the torch where the torch is, to the seam's end, and is no
// worse than the same mode with the sensor at the torch.
TEST(ClosedLoopSeamModel, LookAheadIsTrackedAtTheTorchToTheSeamsEnd) {
  Scenario s = load_scenario(Scenario::resolve("scenarios/paper.toml"));
  s.seam.length_m = 0.15;
  s.program.d2_m = -0.008 * 0.15 / 0.5;  // the paper's slope
  s.program.speed_m_s = 0.01;
  s.sensor.look_ahead_m = 0.035;
  Scenario seam = s;
  seam.controller.mode = "seam";
  Scenario pi = s;
  pi.controller.ki_per_sample = 0.2;
  Scenario at_tool = seam;
  at_tool.sensor.look_ahead_m = 0.0;
  const RunSummary m = run_in_process(seam).summary, p = run_in_process(pi).summary,
                   t = run_in_process(at_tool).summary;
  std::printf(
      "  35 mm ahead, true RMS / max, mm: seam model %.4f / %.4f; PI ki 0.2 %.4f / %.4f;"
      " seam model with the sensor at the tool %.4f / %.4f\n",
      m.rms_true_mm, m.max_true_mm, p.rms_true_mm, p.max_true_mm, t.rms_true_mm, t.max_true_mm);
  EXPECT_LT(m.max_true_mm, 0.15) << "the whole seam, its end included";
  EXPECT_LT(m.rms_true_mm, 0.03);
  EXPECT_GT(p.max_true_mm, 0.4) << "the PI law leaves the seam's end (slope x look-ahead = 0.56 mm)";
  EXPECT_LE(m.rms_true_mm, t.rms_true_mm);
}

// An arc of radius 2 m taught as its chord (a correction up to 5 mm), 20 mm/s,
// the sensor 35 mm ahead: no bias from the curvature, the lag or the arm's
// kinematics at second order.
TEST(ClosedLoopSeamModel, ArcTaughtAsChordWithLookAhead) {
  Scenario s = load_scenario(Scenario::resolve("scenarios/paper.toml"));
  s.seam.shape = "arc";
  s.seam.arc_radius_m = 2.0;
  s.seam.length_m = 0.3;
  s.program.path = "chord";
  s.program.d1_m = s.program.d2_m = 0.0;
  s.program.speed_m_s = 0.02;
  s.sensor.look_ahead_m = 0.035;
  validate(s);
  Scenario seam = s;
  seam.controller.mode = "seam";
  Scenario pi = s;
  pi.controller.ki_per_sample = 0.2;
  const RunSummary m = run_in_process(seam).summary, p = run_in_process(pi).summary;
  std::printf(
      "  arc R 2 m as a chord, 35 mm ahead, 20 mm/s, true RMS / max, mm: seam model %.4f / %.4f;"
      " PI ki 0.2 %.4f / %.4f\n",
      m.rms_true_mm, m.max_true_mm, p.rms_true_mm, p.max_true_mm);
  EXPECT_LT(m.rms_true_mm, 0.03);
  EXPECT_LT(m.max_true_mm, 0.15);
  EXPECT_GT(p.rms_true_mm, 10 * m.rms_true_mm);
}

// The paper's straight seam with the paper's sensor, at the torch: the seam
// model extrapolated over the loop delay (3.3 mm at 20 mm/s), a line unless
// the points show a curvature, with a 30 mm fit. The figures: true
// RMS at most 0.018 mm at 5 mm/s and 0.025 mm at 20 mm/s (the whole 500 mm
// seam at 20 mm/s, 250 mm of it at 5 mm/s; seed 1). The default 10 mm fit
// follows more of the noise.
TEST(ClosedLoopSeamModel, PaperSeamWithTheSensorAtTheTorch) {
  Scenario s = load_scenario(Scenario::resolve("scenarios/paper.toml"));
  s.controller.mode = "seam";
  s.controller.seam_fit_length_m = 0.03;
  Scenario slow = s;
  slow.seam.length_m = 0.25;
  slow.program.d2_m = -0.008 * 0.25 / 0.5;  // the paper's slope
  slow.program.speed_m_s = 0.005;
  Scenario fast = s;
  fast.program.speed_m_s = 0.02;
  Scenario fast_short_fit = fast;
  fast_short_fit.controller.seam_fit_length_m = 0.01;
  const RunSummary a = run_in_process(slow).summary, b = run_in_process(fast).summary,
                   c = run_in_process(fast_short_fit).summary;
  std::printf(
      "  the sensor at the torch, true RMS / max, mm: 5 mm/s %.4f / %.4f; 20 mm/s %.4f / %.4f;"
      " 20 mm/s with a 10 mm fit %.4f / %.4f\n",
      a.rms_true_mm, a.max_true_mm, b.rms_true_mm, b.max_true_mm, c.rms_true_mm, c.max_true_mm);
  EXPECT_LE(a.rms_true_mm, 0.018);
  EXPECT_LE(b.rms_true_mm, 0.025);
  EXPECT_LT(b.max_true_mm, 0.1) << "the start, before the points show the drift's slope";
  EXPECT_GT(c.rms_true_mm, b.rms_true_mm);
}

// A 7-joint arm (urdf/er10l_7dof.urdf: the ER10L with an upper-arm roll) on
// the same seam as the 6-joint one: the start pose is found (the seeds of
// program.cpp), the correction is minimum-norm through the same DLS, and the
// torch follows the seam as closely as the 6-joint arm's does.
TEST(ClosedLoopSeamModel, SevenJointArmTracksAsWellAsSix) {
  Scenario s = load_scenario(Scenario::resolve("scenarios/look_ahead.toml"));
  s.seam.length_m = 0.1;
  s.program.d2_m = -0.008 * 0.1 / 0.5;
  s.program.speed_m_s = 0.01;
  const RunSummary six = run_in_process(s).summary;
  s.robot.urdf = "urdf/er10l_7dof.urdf";
  const RunSummary seven = run_in_process(s).summary;
  std::printf("  true RMS / max, mm: 6 joints %.4f / %.4f; 7 joints %.4f / %.4f\n", six.rms_true_mm, six.max_true_mm,
              seven.rms_true_mm, seven.max_true_mm);
  EXPECT_LT(seven.max_true_mm, 0.15);
  EXPECT_LT(seven.rms_true_mm, 1.25 * six.rms_true_mm);
}

// A plate that tilts along the seam (the plates roll about it from 0 to 4
// degrees over 150 mm), the sensor 35 mm ahead, 10 mm/s: the sensor's rx
// goes into the seam model with the position, and the tool's roll follows
// the plate at the torch to the seam's end. Left uncorrected, the roll error
// at the torch is the tilt itself; the PI law on rx leaves the last look-ahead
// of the seam untracked; a controller that applied the tilt seen at the
// sensor plane would be slope x look-ahead = 0.93 degrees off.
TEST(ClosedLoopSeamModel, TiltedPlateIsTrackedInRxAtTheTorch) {
  constexpr double kDeg = M_PI / 180.0;
  Scenario s = load_scenario(Scenario::resolve("scenarios/tilted_plate.toml"));
  s.seam.length_m = 0.15;
  s.program.d2_m = -0.008 * 0.15 / 0.5;
  s.program.speed_m_s = 0.01;
  s.seam.plate_tilt_end_rad = 4.0 * kDeg;
  validate(s);
  Scenario pi = s;
  pi.controller.mode = "pi";
  pi.controller.ki_per_sample = 0.2;
  Scenario roll_free = s;
  roll_free.controller.axes = 0x06;  // y, z
  const RunSummary m = run_in_process(s).summary, p = run_in_process(pi).summary, u = run_in_process(roll_free).summary;
  std::printf(
      "  tilt 0-4 deg over 150 mm, 35 mm ahead, rx at the torch RMS / max, deg: seam model %.4f / %.4f;"
      " PI ki 0.2 %.4f / %.4f; rx uncorrected %.4f / %.4f; lateral RMS, mm: %.4f\n",
      m.rms_true_rx_deg, m.max_true_rx_deg, p.rms_true_rx_deg, p.max_true_rx_deg, u.rms_true_rx_deg, u.max_true_rx_deg,
      m.rms_true_mm);
  EXPECT_NEAR(u.max_true_rx_deg, 4.0, 0.05) << "truth at the torch: the tilt itself where nothing corrects it";
  EXPECT_LT(m.max_true_rx_deg, 0.1) << "the whole seam, its end included";
  EXPECT_LT(m.rms_true_rx_deg, 0.03);
  EXPECT_GT(p.max_true_rx_deg, 2.0) << "the PI law leaves the seam's end";
  EXPECT_LT(m.rms_true_mm, 0.03) << "the roll does not disturb the position";
  EXPECT_LT(m.max_true_mm, 0.15);
}

// A seam that bends out of the plate plane (scenarios/vertical_arc.toml: an
// arc of radius 2 m about the lateral axis over 300 mm, taught as its chord,
// the sensor 35 mm ahead): a line sensor sees no travel angle, but the seam
// model's fitted direction turns the torch about its y onto the seam
// (seam_direction_axes = ry), and the height follows too. Without it the
// pitch error at the torch runs from -4.3 to +4.3 degrees, the chord's.
TEST(ClosedLoopSeamModel, SeamBendingOutOfThePlatePlaneTurnsTheTorchInRy) {
  constexpr double kDeg = 180.0 / M_PI;
  const Scenario s = load_scenario(Scenario::resolve("scenarios/vertical_arc.toml"));
  ASSERT_EQ(s.controller.seam_direction_axes, 0x10u);
  Scenario fixed = s;
  fixed.controller.seam_direction_axes = 0;
  const RunResult turned = run_in_process(s), held = run_in_process(fixed);
  // Past the first 45 mm: the sensor never saw the seam under the torch's
  // start, so over the first look-ahead the model's direction is the taper's
  // (the chord from the start to the first seen point, up to 0.5 degrees off).
  const auto pitch = [&](const RunResult& r, double& rms, double& worst) {
    double sum = 0.0;
    int n = 0;
    worst = 0.0;
    for (const auto& t : r.ticks)
      if (t.moving && t.path_distance_m >= 0.045) {
        sum += t.true_ry_rad * t.true_ry_rad;
        worst = std::max(worst, std::fabs(t.true_ry_rad) * kDeg);
        ++n;
      }
    rms = std::sqrt(sum / n) * kDeg;
  };
  double rms_turned, max_turned, rms_held, max_held;
  pitch(turned, rms_turned, max_turned);
  pitch(held, rms_held, max_held);
  std::printf(
      "  vertical arc R 2 m, 35 mm ahead, ry at the torch past 45 mm, RMS / max, deg: turned %.4f / %.4f; "
      "held %.4f / %.4f; height RMS %.4f mm, lateral max %.4f mm\n",
      rms_turned, max_turned, rms_held, max_held, turned.summary.rms_true_z_mm, turned.summary.max_true_mm);
  EXPECT_GT(max_held, 3.5) << "truth at the torch: the chord's pitch against the seam's";
  EXPECT_LT(rms_turned, 0.12);
  EXPECT_LT(max_turned, 0.35);
  EXPECT_LT(turned.summary.rms_true_z_mm, 0.05) << "the height follows the bend";
  EXPECT_LT(turned.summary.max_true_mm, 0.15);
}

// rectify-demo: librectify closed around an ideal plant (docs/method.md §3):
// identity kinematics, x_E = x_RC - correction, sensor at 25 Hz, servo at
// 250 Hz. Prints the error settling beside Theorem 1's closed form.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "common/cli.hpp"
#include "rectify/rectify.h"

namespace {

int identity_jacobian(void*, const double*, int n, double* jac) {
  for (int j = 0; j < n; ++j)
    for (int r = 0; r < 6; ++r) jac[j * 6 + r] = (r == j) ? 1.0 : 0.0;
  return 0;
}

struct Settings {
  double kp = 0.0;
  double ki_per_sample = 0.1;
  double sensor_hz = 25.0;
  double servo_hz = 250.0;
  double deviation_mm = 1.0;
  double ramp_mm_s = 0.16;
  std::string csv;
};

struct Sample {
  double t, x_e;
};

// Runs one case on the lateral axis y; returns x_E sampled at every measurement.
// servo_lag_s > 0 adds a first-order actuator lag to the otherwise ideal plant.
std::vector<Sample> run_case(const Settings& s, double kp, double ki, double duration_s, double constant_m,
                             double ramp_m_s, double servo_lag_s) {
  rectify_config cfg;
  rectify_config_default(&cfg, 6);
  cfg.jacobian = identity_jacobian;
  for (int i = 0; i < 6; ++i) {
    cfg.kp[i] = kp;
    cfg.ki[i] = ki;
    cfg.task_limit[i] = INFINITY;
    cfg.joint_bound_rad[i] = INFINITY;
    cfg.joint_rate_rad_s[i] = INFINITY;
  }
  cfg.sensor_period_us = static_cast<int64_t>(std::llround(1e6 / s.sensor_hz));
  cfg.servo_period_us = static_cast<int64_t>(std::llround(1e6 / s.servo_hz));
  rectify_controller ctl;
  if (rectify_error e = rectify_init(&ctl, &cfg); e != RECTIFY_OK) {
    std::fprintf(stderr, "error: rectify_init: %s\n", rectify_strerror(e));
    std::exit(rectify::apps::cli::kExitUsage);
  }
  const int ticks_per_sample = static_cast<int>(std::lround(s.servo_hz / s.sensor_hz));
  const double servo_dt = 1.0 / s.servo_hz;
  double applied = 0.0;  // correction the plant has realised, m
  double commanded = 0.0;
  std::vector<Sample> out;
  rectify_step_input in{};
  rectify_step_output o{};
  rectify_measurement m{};
  m.valid_mask = RECTIFY_AXIS_Y;
  const long ticks = static_cast<long>(duration_s * s.servo_hz);
  for (long k = 0; k < ticks; ++k) {
    const double t = static_cast<double>(k) * servo_dt;
    const int64_t utime = static_cast<int64_t>(std::llround(t * 1e6));
    if (servo_lag_s > 0.0)
      applied += (commanded - applied) * (1.0 - std::exp(-servo_dt / servo_lag_s));
    else
      applied = commanded;
    if (k % ticks_per_sample == 0) {
      const double x_rc = constant_m + ramp_m_s * t;
      m.capture_utime = utime;
      m.x_error[1] = x_rc - applied;
      rectify_submit_measurement(&ctl, &m);
      ++m.seq;
      out.push_back({t, m.x_error[1]});
    }
    in.utime = utime;
    if (rectify_error e = rectify_step(&ctl, &in, &o); e != RECTIFY_OK) {
      std::fprintf(stderr, "error: rectify_step: %s\n", rectify_strerror(e));
      std::exit(rectify::apps::cli::kExitFailure);
    }
    commanded = o.correction[1];
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  Settings s;
  CLI::App app{
      "rectify-demo: librectify on an ideal plant (identity kinematics, x_E = x_RC - correction),\n"
      "printed beside Theorem 1 of the paper (docs/method.md section 3)."};
  namespace cli = rectify::apps::cli;
  cli::setup(app, "rectify-demo");
  app.add_option("--kp", s.kp, "proportional gain (dimensionless, > -1)")
      ->check(cli::Finite)
      ->check(cli::InRange(-0.99, RECTIFY_KP_MAX));
  app.add_option("--ki", s.ki_per_sample, "integral gain per sensor sample, as in the paper")
      ->check(cli::Finite)
      ->check(cli::InRange(0.001, 1.0));
  app.add_option("--sensor-hz", s.sensor_hz, "sensor rate")->check(cli::Finite)->check(cli::InRange(1.0, 250.0, "Hz"));
  app.add_option("--deviation-mm", s.deviation_mm, "constant deviation of case 1, mm")
      ->check(cli::Finite)
      ->check(cli::InRange(0.01, 20.0, "mm"));
  app.add_option("--ramp-mm-s", s.ramp_mm_s, "deviation rate of case 2, mm/s")
      ->check(cli::Finite)
      ->check(cli::InRange(0.001, 10.0, "mm/s"));
  app.add_option("--csv", s.csv, "write case 1 samples (t, x_E, Theorem 1) to this CSV file")
      ->check(cli::WritableOutput);
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;

  const double ki = rectify_ki_from_per_sample(s.ki_per_sample, s.sensor_hz);
  const double tau = (1.0 + s.kp) / ki;
  const double c_m = s.deviation_mm * 1e-3;
  std::printf("rectify %s demo: ideal plant, sensor %.0f Hz, servo %.0f Hz\n", rectify_version(), s.sensor_hz,
              s.servo_hz);
  std::printf("gains: kp = %.3g, ki = %.3g per sample = %.3g 1/s (ki_cont = ki_paper x f_sensor)\n\n", s.kp,
              s.ki_per_sample, ki);

  std::printf("1) constant deviation C = %.2f mm. Theorem 1: x_E(t) = C exp(-ki t / (1 + kp)), tau = %.3f s\n",
              s.deviation_mm, tau);
  std::printf("   %8s %12s %14s\n", "t (s)", "x_E (mm)", "Theorem 1 (mm)");
  const auto c1 = run_case(s, s.kp, ki, 6.0 * tau + 0.5, c_m, 0.0, 0.0);
  std::ofstream csv;
  if (!s.csv.empty()) {
    csv.open(s.csv);
    if (!csv) {
      std::fprintf(stderr, "error: cannot write --csv %s\n", s.csv.c_str());
      return cli::kExitFailure;
    }
    csv << "t_s,x_e_m,theorem1_m\n";
  }
  double settle_t = -1.0;
  const size_t every = std::max<size_t>(1, c1.size() / 12);
  for (size_t i = 0; i < c1.size(); ++i) {
    // The first sample sees no correction yet; the closed form starts from it.
    const double theory = c_m * std::exp(-c1[i].t / tau);
    if (csv) csv << c1[i].t << ',' << c1[i].x_e << ',' << theory << '\n';
    if (i % every == 0) std::printf("   %8.2f %12.4f %14.4f\n", c1[i].t, c1[i].x_e * 1e3, theory * 1e3);
    if (settle_t < 0.0 && std::fabs(c1[i].x_e) < 0.02 * c_m) settle_t = c1[i].t;
  }
  std::printf("   below 2 %% of C at t = %.2f s (Theorem 1: %.2f s = tau ln 50)\n\n", settle_t, tau * std::log(50.0));
  if (csv.is_open()) {
    try {
      cli::close_output(csv, s.csv);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "error: --csv: %s\n", e.what());
      return cli::kExitFailure;
    }
  }

  const double r = s.ramp_mm_s * 1e-3;
  const auto c2 = run_case(s, s.kp, ki, 10.0 * tau + 1.0, 0.0, r, 0.0);
  std::printf("2) ramp r = %.3f mm/s (8 mm over 500 mm at 10 mm/s is 0.16 mm/s). Theorem 1: x_E -> r/ki\n",
              s.ramp_mm_s);
  std::printf("   settled x_E = %.4f mm, r/ki = %.4f mm\n\n", c2.back().x_e * 1e3, r / ki * 1e3);

  const auto c3 = run_case(s, 1.0, 0.0, 3.0, c_m, 0.0, 0.040);
  std::printf(
      "3) kp = 1, ki = 0 (pure proportional), with a 40 ms servo lag. Theorem 1: never converges,\n"
      "   x_E -> C / (1 + kp): the error only halves\n");
  std::printf("   x_E after 3 s = %.4f mm of C = %.2f mm (ratio %.3f)\n", c3.back().x_e * 1e3, s.deviation_mm,
              c3.back().x_e / c_m);
  std::printf(
      "   (with no lag at all a 25 Hz P loop at kp = 1 sits on its stability edge and swings between\n"
      "    C and 0: the sampled-time face of the same limit)\n");
  return 0;
}

// rectify-run: one simulated seam-tracking run, simulator and controller in
// one process (no LCM). Scenario from a TOML file, overridden by flags;
// prints the summary and writes a CSV of every servo tick.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "common/cli.hpp"
#include "rectify_sim/closed_loop.hpp"
#include "rectify_control/kinematics.hpp"
#include "rectify_scenario/scenario.hpp"

using namespace rectify;
using namespace rectify::control;
using namespace rectify::sim;

namespace {

void progress_bar(double fraction) {
  const int width = 40;
  const int filled = static_cast<int>(fraction * width);
  std::fprintf(stderr, "\r  [%.*s%*s] %3.0f %%", filled, "########################################", width - filled, "",
               fraction * 100.0);
  if (fraction >= 1.0) std::fprintf(stderr, "\n");
}

}  // namespace

int main(int argc, char** argv) {
  namespace cli = rectify::apps::cli;
  CLI::App app{
      "rectify-run: one simulated seam-tracking run (ER10L-C10 in Bullet, laser sensor, librectify)\n"
      "in one process. Flags override the scenario file; lengths in mm, as on the shop floor."};
  app.footer(cli::data_files_text());
  cli::setup(app, "rectify-run");
  std::string scenario_path = Scenario::resolve("scenarios/paper.toml");
  std::string csv, summary, proportional, mode;
  bool quiet = false, uncorrected = false;
  // Not given: nullopt, never a sentinel value a user could also type.
  std::optional<double> d1_mm, d2_mm, length_mm, speed_mm_s, kp, ki, noise_mm, latency_ms, look_ahead_mm, arc_radius_mm,
      seam_fit_length_mm;
  std::optional<uint64_t> seed;
  std::vector<double> plate_tilt_deg;
  std::vector<std::string> axes, direction_axes;
  app.add_option("-s,--scenario", scenario_path, "scenario TOML file")
      ->capture_default_str()
      ->check(cli::ExistingRegularFile);
  app.add_option("--d1-mm", d1_mm, "taught-path offset from the seam at the start, mm")
      ->check(cli::Finite)
      ->check(cli::InRange(-20, 20, "mm"));
  app.add_option("--d2-mm", d2_mm, "taught-path offset from the seam at the end, mm")
      ->check(cli::Finite)
      ->check(cli::InRange(-20, 20, "mm"));
  app.add_option("--length-mm", length_mm, "seam length L, mm")
      ->check(cli::Finite)
      ->check(cli::InRange(1, kMaxSeamLength_m * 1e3, "mm"));
  app.add_option("--speed-mm-s", speed_mm_s, "travel speed v, mm/s")
      ->check(cli::Finite)
      ->check(cli::InRange(0.1, 500, "mm/s"));
  app.add_option("--kp", kp, "proportional gain (dimensionless)")
      ->check(cli::Finite)
      ->check(cli::InRange(kKpMin, kKpMax, "", true));
  app.add_option("--ki", ki, "integral gain per sensor sample, as in the paper (x rate = 1/s)")
      ->check(cli::Finite)
      ->check(cli::InRange(kKiPerSampleMin, kKiPerSampleMax));
  app.add_option("--proportional", proportional,
                 "kp term between samples: hold (until the next sample) or pulse (one servo tick per sample)")
      ->check(CLI::IsMember({"hold", "pulse"}));
  app.add_option("--mode", mode,
                 "control law: pi (the paper's), predictive (delay-compensated, docs/method.md section 8) or seam "
                 "(the seam model in the base frame, section 13)")
      ->check(CLI::IsMember({"pi", "predictive", "seam"}));
  app.add_option("--look-ahead-mm", look_ahead_mm, "the sensor's laser plane ahead of the tool point, mm")
      ->check(cli::Finite)
      ->check(cli::InRange(0, 200, "mm"));
  app.add_option("--arc-radius-mm", arc_radius_mm,
                 "make the seam an arc of this radius (negative: turning right), taught as its chord, mm")
      ->check(cli::Finite)
      ->check(cli::InRange(-1e6, 1e6, "mm"));
  app.add_option("--plate-tilt-deg", plate_tilt_deg,
                 "tilt the plates about the seam: START END in degrees, linear in between (what the sensor "
                 "measures as rx; correct it with --axes y,z,rx)")
      ->expected(2)
      ->check(cli::Finite)
      ->check(cli::InRange(-20, 20, "deg"));
  app.add_option("--axes", axes, "task axes the controller corrects, e.g. y,z or y,z,rx (x, y, z, rx, ry, rz)")
      ->delimiter(',')
      ->check(CLI::IsMember({"x", "y", "z", "rx", "ry", "rz"}));
  app.add_option("--seam-direction-axes", direction_axes,
                 "mode seam: turn the tool onto the seam model's direction about y (ry, travel angle) and/or z (rz), "
                 "e.g. ry or ry,rz; none: neither")
      ->delimiter(',')
      ->check(CLI::IsMember({"ry", "rz", "none"}));
  app.add_option("--seam-fit-length-mm", seam_fit_length_mm,
                 "mode seam: the fit's bandwidth, mm (10 by default; 30 with the sensor at the torch, where the "
                 "model is extrapolated over the loop delay)")
      ->check(cli::Finite)
      ->check(cli::InRange(1, 200, "mm"));
  app.add_option("--noise-mm", noise_mm, "sensor noise sigma, mm")->check(cli::Finite)->check(cli::InRange(0, 5, "mm"));
  app.add_option("--latency-ms", latency_ms, "sensor latency (capture to controller), ms")
      ->check(cli::Finite)
      ->check(cli::InRange(0, 2000, "ms"));
  app.add_option("--seed", seed, "random seed (sensor noise and dropouts), >= 0")->check(cli::NonNegativeSeed);
  app.add_flag("--uncorrected", uncorrected, "run the program with rectification off (x_E = x_RC)");
  app.add_option("--csv", csv, "write every servo tick to this CSV file")->check(cli::WritableOutput);
  app.add_option("--summary-json", summary, "write the run summary as JSON to this file")->check(cli::WritableOutput);
  app.add_flag("-q,--quiet", quiet, "no progress bar");
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;

  Scenario s;
  try {
    s = load_scenario(scenario_path);
    if (d1_mm) s.program.d1_m = *d1_mm * 1e-3;
    if (d2_mm) s.program.d2_m = *d2_mm * 1e-3;
    if (length_mm) s.seam.length_m = *length_mm * 1e-3;
    if (speed_mm_s) s.program.speed_m_s = *speed_mm_s * 1e-3;
    if (kp) s.controller.kp = *kp;
    if (ki) s.controller.ki_per_sample = *ki;
    if (!proportional.empty()) s.controller.proportional = proportional;
    if (!mode.empty()) s.controller.mode = mode;
    if (noise_mm) s.sensor.noise_sigma_m = *noise_mm * 1e-3;
    if (latency_ms) s.sensor.latency_s = *latency_ms * 1e-3;
    if (look_ahead_mm) s.sensor.look_ahead_m = *look_ahead_mm * 1e-3;
    if (arc_radius_mm) {
      s.seam.shape = "arc";
      s.seam.arc_radius_m = *arc_radius_mm * 1e-3;
      s.program.path = "chord";
    }
    if (!plate_tilt_deg.empty()) {
      s.seam.plate_tilt_start_rad = plate_tilt_deg[0] * M_PI / 180.0;
      s.seam.plate_tilt_end_rad = plate_tilt_deg[1] * M_PI / 180.0;
    }
    if (!axes.empty()) {
      const std::vector<std::string> names{"x", "y", "z", "rx", "ry", "rz"};
      s.controller.axes = 0;
      for (const auto& a : axes) s.controller.axes |= 1u << (std::find(names.begin(), names.end(), a) - names.begin());
    }
    if (!direction_axes.empty()) {
      s.controller.seam_direction_axes = 0;
      for (const auto& a : direction_axes)
        s.controller.seam_direction_axes |= a == "ry" ? 0x10u : a == "rz" ? 0x20u : 0u;
    }
    if (seam_fit_length_mm) s.controller.seam_fit_length_m = *seam_fit_length_mm * 1e-3;
    if (seed) s.run.seed = *seed;
    if (uncorrected) s.controller.enabled = false;
    if (!csv.empty()) s.run.csv = csv;
    validate(s);
    // The scenario's own run.csv was not a flag: check it here, before the run.
    if (!s.run.csv.empty())
      if (const std::string problem = cli::output_file_problem(s.run.csv); !problem.empty())
        throw std::runtime_error((csv.empty() ? "run.csv: " : "--csv: ") + problem);
    // The robot file is read at the run's start; a bad one is a configuration error.
    Chain::from_urdf_file(Scenario::resolve(s.robot.urdf), s.robot.base_link, s.robot.tool_link);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cli::kExitUsage;
  }

  std::printf(
      "rectify-run: L = %.0f mm, D1 = %.2f mm, D2 = %.2f mm, v = %.1f mm/s, kp = %.2f (%s), ki = %.2f per"
      " sample (%.2f 1/s), %s\n",
      s.seam.length_m * 1e3, s.program.d1_m * 1e3, s.program.d2_m * 1e3, s.program.speed_m_s * 1e3, s.controller.kp,
      s.controller.proportional.c_str(), s.controller.ki_per_sample, s.ki(),
      s.controller.enabled ? "rectification on" : "uncorrected");
  if (s.controller.mode == "predictive")
    std::printf("  predictive mode: alpha %.3f, beta %.4f (kp and ki unused)\n", s.controller.predict_alpha,
                s.controller.predict_beta);
  if (s.controller.mode == "seam")
    std::printf("  seam-model mode: fit over %.1f mm either side, extrapolation up to %.1f mm (kp and ki unused)\n",
                s.controller.seam_fit_length_m * 1e3, s.controller.seam_extrapolation_max_m * 1e3);
  if (s.sensor.look_ahead_m > 0.0) std::printf("  sensor %.1f mm ahead of the tool\n", s.sensor.look_ahead_m * 1e3);
  std::printf("  sensor %.0f Hz, noise %.3f mm, latency %.0f ms, invalid %.1f %%, seed %llu\n", s.sensor.rate_hz,
              s.sensor.noise_sigma_m * 1e3, s.sensor.latency_s * 1e3, s.sensor.invalid_rate * 100.0,
              static_cast<unsigned long long>(s.run.seed));
  RunResult r;
  try {
    r = run_in_process(s, quiet ? std::function<void(double)>() : progress_bar);
    if (!s.run.csv.empty()) write_csv(s.run.csv, r.ticks);
    if (!summary.empty()) {
      std::ofstream f(summary);
      if (!f) throw std::runtime_error("cannot write --summary-json " + summary);
      f << summary_json(r.summary, "\"ticks\": " + std::to_string(r.ticks.size()));
      cli::close_output(f, "--summary-json " + summary);
    }
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cli::kExitFailure;
  }
  const auto& m = r.summary;
  std::printf("  lateral x_E over the seam    RMS (mm)   max |x_E| (mm)\n");
  std::printf("    measured (sensor, %5lld)  %9.4f   %9.4f\n", static_cast<long long>(m.samples_measured),
              m.rms_measured_mm, m.max_measured_mm);
  std::printf("    true (every tick)         %9.4f   %9.4f\n", m.rms_true_mm, m.max_true_mm);
  std::printf("  height true RMS %.4f mm; invalid frames %lld; rejected samples %lld; max joint lag %.2e rad\n",
              m.rms_true_z_mm, static_cast<long long>(m.samples_invalid), static_cast<long long>(m.rejected),
              m.max_joint_lag_rad);
  if (s.seam.plate_tilt_start_rad != 0.0 || s.seam.plate_tilt_end_rad != 0.0 || m.max_true_rx_deg > 1e-3)
    std::printf("  roll about the seam (rx) at the tool: true RMS %.4f deg, max %.4f deg\n", m.rms_true_rx_deg,
                m.max_true_rx_deg);
  if (s.controller.seam_direction_axes != 0 || m.max_true_ry_deg > 0.05)
    std::printf("  pitch across the seam (ry) at the tool: true RMS %.4f deg, max %.4f deg\n", m.rms_true_ry_deg,
                m.max_true_ry_deg);
  std::printf("  %.1f s simulated in %.2f s wall: real-time factor %.1f; %.0f ray casts per measurement\n",
              m.simulated_s, m.wall_s, m.simulated_s / m.wall_s, m.rays_per_measurement);
  if (!s.run.csv.empty()) std::printf("  CSV: %s\n", s.run.csv.c_str());
  return 0;
}

// Benchmark of the Bullet arm: microseconds per 1 kHz physics step and the
// real-time factor, for the servo path (interpolation + motors + step) and
// for Bullet's bare stepSimulation on the same world.
//
//   rectify-bullet-bench [urdf] [tip_link] [seconds_simulated]
#include "rectify_sim/bullet_arm.hpp"

#include <CLI/CLI.hpp>

#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#include "common/cli.hpp"
#include "rectify_scenario/data_path.hpp"

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kPi = 3.14159265358979323846;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  namespace cli = rectify::apps::cli;
  CLI::App app{
      "rectify-bullet-bench: microseconds per 1 kHz physics step of the Bullet arm and the real-time\n"
      "factor, for the servo path and for bare stepSimulation."};
  app.footer(std::string("The default URDF is the data file urdf/er10l_c10.urdf.\n") + cli::data_files_text());
  cli::setup(app, "rectify-bullet-bench");
  std::string urdf = rectify::data_path("urdf/er10l_c10.urdf");
  rectify::sim::ArmParams config;
  config.tool_link = "tcp";
  double seconds = 2.0;
  app.add_option("urdf", urdf, "URDF file of the arm")->capture_default_str()->check(cli::ExistingRegularFile);
  app.add_option("tip_link", config.tool_link, "tip link of the simulated chain")->capture_default_str();
  app.add_option("seconds", seconds, "seconds simulated per batch")
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(0.01, 1000.0, "s"));
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;

  std::optional<rectify::sim::BulletArm> loaded;
  try {
    loaded.emplace(rectify::sim::BulletArm::from_urdf_file(urdf, config));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return cli::kExitUsage;
  }
  rectify::sim::BulletArm& arm = *loaded;
  const int n = arm.num_joints();
  Eigen::VectorXd q0 = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < n; ++i) q0[i] = std::clamp(0.2, arm.lower_limits()[i], arm.upper_limits()[i]);
  const int ticks_per_batch = static_cast<int>(std::lround(seconds / arm.servo_dt()));
  const int steps_per_tick = arm.physics_steps_per_servo_tick();
  const int batches = 7;

  // Batches alternate between the two so that load from other processes
  // hits both alike; the minimum is the least disturbed figure.
  std::vector<double> servo_us, bare_us;
  double sink = 0.0;
  for (int b = 0; b < batches; ++b) {
    // Servo path: a slow sinusoid on every joint, pose read every tick.
    arm.reset(q0);
    auto start = Clock::now();
    for (int k = 0; k < ticks_per_batch; ++k) {
      const double t = k * arm.servo_dt();
      arm.set_command(q0 + Eigen::VectorXd::Constant(n, 0.05 * std::sin(kPi * t)));
      arm.step_servo_tick();
      sink += arm.tip_pose().translation().x() + arm.joint_positions()[0];
    }
    double elapsed = std::chrono::duration<double, std::micro>(Clock::now() - start).count();
    servo_us.push_back(elapsed / (ticks_per_batch * steps_per_tick));

    // Bare Bullet: the same world stepped with the motors holding.
    arm.reset(q0);
    const int steps = ticks_per_batch * steps_per_tick;
    start = Clock::now();
    for (int s = 0; s < steps; ++s) arm.world().stepSimulation(btScalar(arm.physics_dt()), 0);
    elapsed = std::chrono::duration<double, std::micro>(Clock::now() - start).count();
    bare_us.push_back(elapsed / steps);
  }

  const double servo = median(servo_us), bare = median(bare_us);
  const double servo_min = *std::min_element(servo_us.begin(), servo_us.end());
  const double bare_min = *std::min_element(bare_us.begin(), bare_us.end());
  const double step_budget_us = arm.physics_dt() * 1e6;
  std::printf("bullet arm: %d joints, %s, physics %.0f Hz, servo %.0f Hz, %d solver iterations\n", n, urdf.c_str(),
              1.0 / arm.physics_dt(), 1.0 / arm.servo_dt(), config.solver_iterations);
  std::printf(
      "servo path (command, interpolation, motors, step, pose read): median %.2f us/step "
      "(min %.2f), real-time factor %.1f (best %.1f)\n",
      servo, servo_min, step_budget_us / servo, step_budget_us / servo_min);
  std::printf(
      "bare stepSimulation, motors holding:                         median %.2f us/step "
      "(min %.2f), real-time factor %.1f (best %.1f)\n",
      bare, bare_min, step_budget_us / bare, step_budget_us / bare_min);
  std::printf("(median of %d batches of %.1f s simulated; checksum %.3f)\n", batches, seconds, sink);
  return 0;
}

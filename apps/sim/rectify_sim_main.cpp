// rectify-sim: the simulated robot cell as an LCM process (sim/sim_node.hpp);
// this file is its command line.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <optional>
#include <sstream>

#include "common/cli.hpp"
#include "rectify_control/kinematics.hpp"
#include "sim/sim_node.hpp"

using rectify::Scenario;
using rectify::apps::Channels;
using rectify::apps::SimNode;
using rectify::apps::SimOptions;

namespace {

// --duration-s: at most a day and a bit of simulated time, and no more ticks
// than that at 250 Hz whatever the servo rate (the node keeps every tick).
constexpr double kMaxDurationS = 1e5;
constexpr double kMaxDurationTicks = 2.5e7;

}  // namespace

int main(int argc, char** argv) {
  namespace cli = rectify::apps::cli;
  CLI::App app{
      "rectify-sim: the simulated ER10L-C10 cell (Bullet arm, lap-joint seam, laser sensor) over LCM.\n"
      "Publishes JOINT_STATE at the servo rate, SEAM_OFFSET after the sensor latency and SIM_TRUTH;\n"
      "applies JOINT_COMMAND. Pair it with rectify-controller (same --lcm-url and channels)."};
  app.footer(cli::data_files_text());
  cli::setup(app, "rectify-sim");
  SimOptions o;
  Channels ch;
  std::optional<uint64_t> seed;
  // Options bound straight to SimOptions keep its "not given" defaults (-1),
  // which their ranges make impossible to type.
  app.add_option("-s,--scenario", o.scenario, "scenario TOML file")
      ->capture_default_str()
      ->check(cli::ExistingRegularFile);
  app.add_option("--lcm-url", o.url, "LCM URL (default: $LCM_DEFAULT_URL or LCM's udpm default)");
  cli::add_loop_socket_option(app, o.loop_socket);
  app.add_option("--mode", o.mode,
                 "realtime: paced by the wall clock; lockstep: a tick advances when its command arrives")
      ->check(CLI::IsMember({"realtime", "lockstep"}))
      ->capture_default_str();
  app.add_option(
         "--command-timeout-ms", o.command_timeout_ms,
         "hold the last command and report when none arrives for this long (default 100 real-time, 2000 lockstep)")
      ->check(cli::Finite)
      ->check(cli::InRange(1.0, 600000.0, "ms"));
  app.add_option("--wait-controller-s", o.wait_controller_s, "lockstep: wait this long for a controller's status")
      ->capture_default_str()
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, 3600.0, "s"));
  app.add_option("--duration-s", o.duration_s, "stop after this much simulated time (default: the program's duration)")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, kMaxDurationS, "s", true));
  app.add_option("--max-rtf", o.max_rtf,
                 "lockstep: at most this real-time factor (e.g. 5 while lcm-logger records: it drops messages it "
                 "cannot keep up with)")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, 1e6));
  app.add_option("--seed", seed, "random seed (overrides the scenario's run.seed), >= 0")->check(cli::NonNegativeSeed);
  app.add_option("--csv", o.csv, "write every tick (as rectify-run does) to this CSV")->check(cli::WritableOutput);
  app.add_option("--summary-json", o.summary, "write the run summary as JSON to this file")->check(cli::WritableOutput);
  auto* faults = app.add_option_group("faults", "fault injection (for tests and demonstrations)");
  faults
      ->add_option("--fault-sensor-stop-s", o.sensor_stop_s,
                   "stop publishing seam offsets captured after this time (s)")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, kMaxDurationS, "s"));
  faults->add_option("--fault-drop-seam", o.drop_seam, "drop this fraction of seam offsets at random")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, 1.0));
  faults->add_option("--fault-duplicate-seam", o.duplicate_seam, "publish this fraction of seam offsets twice")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, 1.0));
  faults->add_option("--fault-reorder-seam", o.reorder_seam, "delay this fraction behind the next one")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, 1.0));
  faults
      ->add_option("--fault-clock-step-ms", o.clock_step_ms,
                   "the cell's clock steps by this much (negative: back) at --fault-clock-step-at-s: every time "
                   "stamp published after it is off by it, as after an NTP step")
      ->check(cli::Finite)
      ->check(cli::InRange(-3.6e6, 3.6e6, "ms"));
  faults
      ->add_option("--fault-clock-step-at-s", o.clock_step_at_s,
                   "when the clock steps (s of simulated time; default 0)")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, kMaxDurationS, "s"));
  faults
      ->add_option("--fault-clock-rate", o.clock_rate,
                   "the cell's clock runs at this many times the simulated time: every time stamp published is "
                   "scaled by it (0.5: stamps as of a robot ticking at twice the configured servo rate)")
      ->check(cli::Finite)
      ->check(cli::InRange(0.1, 10.0));
  faults
      ->add_option("--fault-clock-rate-until-s", o.clock_rate_until_s,
                   "the clock runs at --fault-clock-rate until then (s of simulated time), at the right rate after "
                   "it (default: to the end)")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, kMaxDurationS, "s"));
  faults
      ->add_option("--fault-path-distance-m", o.path_jump_m,
                   "ROBOT_STATE's path distance off by this much (m; negative: back, as a robot that resets it) "
                   "from --fault-path-distance-at-s on, for --fault-path-distance-ticks ticks")
      ->check(cli::Finite)
      ->check(cli::InRange(-1e6, 1e6, "m"));
  faults->add_option("--fault-path-distance-at-s", o.path_jump_at_s, "when (s of simulated time; default 0)")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, kMaxDurationS, "s"));
  faults
      ->add_option("--fault-path-distance-ticks", o.path_jump_ticks,
                   "for this many ticks (0, the default: from then on)")
      ->check(CLI::Range(int64_t{0}, int64_t{1000000000}));
  faults->add_option("--fault-seed", o.fault_seed, "seed of the fault injection, >= 0")->check(cli::NonNegativeSeed);
  app.add_flag("-q,--quiet", o.quiet, "no summary on stdout");
  app.add_flag("!--no-robot-state", o.robot_state,
               "do not publish ROBOT_STATE (the robot's measured and programmed joints, for a bridge-mode controller)");
  rectify::apps::add_realtime_flags(app, o.rt);
  ch.add_flags(app);
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;
  if (const std::string why = ch.finish(); !why.empty()) {
    std::fprintf(stderr, "error: %s\n", why.c_str());
    return cli::kExitUsage;
  }

  Scenario s;
  try {
    s = rectify::load_scenario(o.scenario);
    if (seed) s.run.seed = *seed;
    // The node records every tick: bound what --duration-s asks for at this servo rate.
    if (o.duration_s > 0 && !(o.duration_s * s.robot.servo_rate_hz <= kMaxDurationTicks)) {
      std::ostringstream os;
      os << "--duration-s: must be at most " << kMaxDurationTicks / s.robot.servo_rate_hz << " s at "
         << s.robot.servo_rate_hz << " Hz (" << kMaxDurationTicks << " servo ticks) (got " << o.duration_s << ")";
      throw std::runtime_error(os.str());
    }
    rectify::control::Chain::from_urdf_file(Scenario::resolve(s.robot.urdf), s.robot.base_link, s.robot.tool_link);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return cli::kExitUsage;
  }
  o.realtime_in_effect = rectify::apps::apply_realtime(o.rt, "rectify-sim");
  return rectify::apps::run_node(o.url, [&](lcm::LCM& lcm) {
    SimNode node(o, s, ch, lcm);
    const int rc = node.run();
    node.report();  // throws when a file could not be written: exit 1
    return rc;
  });
}

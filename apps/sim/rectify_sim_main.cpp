// rectify-sim: the simulated robot cell as an LCM process (sim/sim_node.hpp);
// this file is its command line.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "sim/sim_node.hpp"

using rectify::apps::Channels;
using rectify::apps::SimNode;
using rectify::apps::SimOptions;
using rectify::sim::Scenario;

int main(int argc, char** argv) {
  CLI::App app{"rectify-sim: the simulated ER10L-C10 cell (Bullet arm, lap-joint seam, laser sensor) over LCM.\n"
               "Publishes JOINT_STATE at the servo rate, SEAM_OFFSET after the sensor latency and SIM_TRUTH;\n"
               "applies JOINT_COMMAND. Pair it with rectify-controller (same --lcm-url and channels)."};
  SimOptions o;
  Channels ch;
  app.add_option("-s,--scenario", o.scenario, "scenario TOML file")->capture_default_str();
  app.add_option("--lcm-url", o.url, "LCM URL (default: $LCM_DEFAULT_URL or LCM's udpm default)");
  app.add_option("--mode", o.mode, "realtime: paced by the wall clock; lockstep: a tick advances when its command arrives")
      ->check(CLI::IsMember({"realtime", "lockstep"}))->capture_default_str();
  app.add_option("--command-timeout-ms", o.command_timeout_ms,
                 "hold the last command and report when none arrives for this long (default 100 real-time, 2000 lockstep)")
      ->check(CLI::Range(1.0, 600000.0));
  app.add_option("--wait-controller-s", o.wait_controller_s, "lockstep: wait this long for a controller's status")
      ->capture_default_str();
  app.add_option("--duration-s", o.duration_s, "stop after this much simulated time (default: the program's duration)");
  app.add_option("--max-rtf", o.max_rtf,
                 "lockstep: at most this real-time factor (e.g. 5 while lcm-logger records: it drops messages it cannot keep up with)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--seed", o.seed, "random seed (overrides the scenario's run.seed)");
  app.add_option("--csv", o.csv, "write every tick (as rectify-run does) to this CSV");
  app.add_option("--summary-json", o.summary, "write the run summary as JSON to this file");
  auto* faults = app.add_option_group("faults", "fault injection (for tests and demonstrations)");
  faults->add_option("--fault-sensor-stop-s", o.sensor_stop_s, "stop publishing seam offsets captured after this time (s)");
  faults->add_option("--fault-drop-seam", o.drop_seam, "drop this fraction of seam offsets at random")->check(CLI::Range(0.0, 1.0));
  faults->add_option("--fault-duplicate-seam", o.duplicate_seam, "publish this fraction of seam offsets twice")->check(CLI::Range(0.0, 1.0));
  faults->add_option("--fault-reorder-seam", o.reorder_seam, "delay this fraction behind the next one")->check(CLI::Range(0.0, 1.0));
  faults->add_option("--fault-seed", o.fault_seed, "seed of the fault injection");
  app.add_flag("-q,--quiet", o.quiet, "no summary on stdout");
  ch.add_flags(app);
  CLI11_PARSE(app, argc, argv);
  ch.finish();

  Scenario s;
  try {
    s = rectify::sim::load_scenario(o.scenario);
    if (o.seed >= 0) s.run.seed = static_cast<uint64_t>(o.seed);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
  return rectify::apps::run_node(o.url, [&](lcm::LCM& lcm) {
    SimNode node(o, s, ch, lcm);
    const int rc = node.run();
    node.report();
    return rc;
  });
}

// rectify-controller: plays the programmed path and runs librectify over
// LCM (controller/controller_node.hpp); this file is its command line.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <optional>

#include "common/cli.hpp"
#include "controller/controller_node.hpp"
#include "rectify_sim/kinematics.hpp"

using rectify::apps::Channels;
using rectify::apps::ControllerNode;
using rectify::apps::ControllerOptions;
using rectify::sim::Scenario;

int main(int argc, char** argv) {
  namespace cli = rectify::apps::cli;
  CLI::App app{"rectify-controller: program playback + librectify over LCM. Answers each JOINT_STATE with a\n"
               "JOINT_COMMAND (programmed + correction) and a STATUS; takes SEAM_OFFSET and runtime PARAMS."};
  cli::setup(app, "rectify-controller");
  ControllerOptions o;
  Channels ch;
  // Not given: nullopt (ControllerOptions' NaN "not given" is also what a user could type).
  std::optional<double> kp, ki;
  app.add_option("-s,--scenario", o.scenario, "scenario TOML file (program, controller settings)")
      ->capture_default_str()
      ->check(cli::ExistingRegularFile);
  app.add_option("--lcm-url", o.url, "LCM URL (default: $LCM_DEFAULT_URL or LCM's udpm default)");
  app.add_option("--kp", kp, "proportional gain (overrides the scenario)")
      ->check(cli::Finite)
      ->check(cli::InRange(rectify::sim::kKpMin, rectify::sim::kKpMax, "", true));
  app.add_option("--ki", ki, "integral gain per sensor sample, as in the paper (overrides the scenario)")
      ->check(cli::Finite)
      ->check(cli::InRange(rectify::sim::kKiPerSampleMin, rectify::sim::kKiPerSampleMax));
  app.add_option("--proportional", o.proportional,
                 "kp term between samples: hold (until the next sample) or pulse (one servo tick per sample); "
                 "overrides the scenario")
      ->check(CLI::IsMember({"hold", "pulse"}));
  app.add_option("--mode", o.mode, "control law: pi or predictive (overrides the scenario)")
      ->check(CLI::IsMember({"pi", "predictive"}));
  app.add_flag("--uncorrected", o.uncorrected, "start with rectification disabled");
  app.add_flag("--exit-at-end", o.exit_at_end, "exit after answering the program's last tick");
  app.add_flag("-q,--quiet", o.quiet, "no summary at exit");
  ch.add_flags(app);
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;
  ch.finish();
  if (kp) o.kp = *kp;
  if (ki) o.ki = *ki;

  Scenario s;
  try {
    s = rectify::sim::load_scenario(o.scenario);
    if (kp) s.controller.kp = *kp;
    if (ki) s.controller.ki_per_sample = *ki;
    if (!o.proportional.empty()) s.controller.proportional = o.proportional;
    if (!o.mode.empty()) s.controller.mode = o.mode;
    if (o.uncorrected) s.controller.enabled = false;
    rectify::sim::validate(s);
    rectify::sim::Chain::from_urdf_file(Scenario::resolve(s.robot.urdf), s.robot.base_link, s.robot.tool_link);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return cli::kExitUsage;
  }
  return rectify::apps::run_node(o.url, [&](lcm::LCM& lcm) {
    ControllerNode node(o, s, ch, lcm);
    return node.run();
  });
}

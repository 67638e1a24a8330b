// rectify-controller: plays the programmed path and runs librectify over
// LCM (controller/controller_node.hpp); this file is its command line.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "controller/controller_node.hpp"

using rectify::apps::Channels;
using rectify::apps::ControllerNode;
using rectify::apps::ControllerOptions;
using rectify::sim::Scenario;

int main(int argc, char** argv) {
  CLI::App app{"rectify-controller: program playback + librectify over LCM. Answers each JOINT_STATE with a\n"
               "JOINT_COMMAND (programmed + correction) and a STATUS; takes SEAM_OFFSET and runtime PARAMS."};
  ControllerOptions o;
  Channels ch;
  app.add_option("-s,--scenario", o.scenario, "scenario TOML file (program, controller settings)")->capture_default_str();
  app.add_option("--lcm-url", o.url, "LCM URL (default: $LCM_DEFAULT_URL or LCM's udpm default)");
  app.add_option("--kp", o.kp, "proportional gain (overrides the scenario)");
  app.add_option("--ki", o.ki, "integral gain per sensor sample, as in the paper (overrides the scenario)");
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
  CLI11_PARSE(app, argc, argv);
  ch.finish();

  Scenario s;
  try {
    s = rectify::sim::load_scenario(o.scenario);
    if (!std::isnan(o.kp)) s.controller.kp = o.kp;
    if (!std::isnan(o.ki)) s.controller.ki_per_sample = o.ki;
    if (!o.proportional.empty()) s.controller.proportional = o.proportional;
    if (!o.mode.empty()) s.controller.mode = o.mode;
    if (o.uncorrected) s.controller.enabled = false;
    rectify::sim::validate(s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
  return rectify::apps::run_node(o.url, [&](lcm::LCM& lcm) {
    ControllerNode node(o, s, ch, lcm);
    return node.run();
  });
}

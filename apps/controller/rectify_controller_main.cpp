// rectify-controller: librectify over LCM (controller/controller_node.hpp);
// this file is its command line. Two ways to say what to control:
//   --config controller.toml   bridge mode: a robot that plays its own program
//   -s scenario.toml           scenario mode: the controller plays the program
#include <CLI/CLI.hpp>

#include <Eigen/Geometry>
#include <cstdio>
#include <optional>

#include "common/cli.hpp"
#include "controller/controller_node.hpp"
#include "rectify_control/kinematics.hpp"
#include "rectify_control/robot_link.hpp"
#include "rectify_scenario/controller_config.hpp"
#include "rectify_scenario/scenario.hpp"

using rectify::apps::Channels;
using rectify::apps::ControllerNode;
using rectify::apps::ControllerOptions;
using rectify::apps::ControllerSetup;

int main(int argc, char** argv) {
  namespace cli = rectify::apps::cli;
  CLI::App app{
      "rectify-controller: librectify over LCM. Answers each state of the robot with a JOINT_COMMAND\n"
      "(programmed + correction) and a STATUS; takes SEAM_OFFSET and runtime PARAMS.\n"
      "  bridge mode (--config): the robot plays its own program and streams ROBOT_STATE (measured and\n"
      "    programmed joints); the controller needs only the robot, the sensor and the gains;\n"
      "  scenario mode (-s, the default): the controller plays a scenario's taught program itself and\n"
      "    answers JOINT_STATE, as the simulated cell expects."};
  app.footer(cli::data_files_text());
  cli::setup(app, "rectify-controller");
  ControllerOptions o;
  Channels ch;
  std::string scenario_path = rectify::Scenario::resolve("scenarios/paper.toml"), config_path, proportional, mode;
  std::optional<double> kp, ki, max_following_error;
  bool uncorrected = false;
  auto* scenario_opt = app.add_option("-s,--scenario", scenario_path, "scenario TOML file (scenario mode)")
                           ->capture_default_str()
                           ->check(cli::ExistingRegularFile);
  app.add_option("-c,--config", config_path,
                 "controller configuration TOML (bridge mode): [robot], [sensor], [controller], [channels]")
      ->check(cli::ExistingRegularFile)
      ->excludes(scenario_opt);
  app.add_option("--lcm-url", o.url, "LCM URL (default: $LCM_DEFAULT_URL or LCM's udpm default)");
  cli::add_loop_socket_option(app, o.loop_socket);
  app.add_option("--kp", kp, "proportional gain (overrides the file)")
      ->check(cli::Finite)
      ->check(cli::InRange(rectify::control::kKpMin, rectify::control::kKpMax, "", true));
  app.add_option("--ki", ki, "integral gain per sensor sample, as in the paper (overrides the file)")
      ->check(cli::Finite)
      ->check(cli::InRange(rectify::control::kKiPerSampleMin, rectify::control::kKiPerSampleMax));
  app.add_option("--proportional", proportional,
                 "kp term between samples: hold (until the next sample) or pulse (one servo tick per sample); "
                 "overrides the file")
      ->check(CLI::IsMember({"hold", "pulse"}));
  app.add_option("--mode", mode, "control law: pi, predictive or seam (overrides the file)")
      ->check(CLI::IsMember({"pi", "predictive", "seam"}));
  app.add_option("--max-following-error-m", max_following_error,
                 "the watchdog: a robot that has stood still for the actuator delay with its tool further than this "
                 "from the last command it was sent is not following, and is taken over again from its measured "
                 "joints (m: -1 automatic, three times the per-step bound per servo period of the delay, at least "
                 "1 mm; 0 off; or 0.0001 to 1). Overrides the file's controller.max_following_error_m (default -1)")
      ->check(CLI::Validator(
          [](std::string& input) -> std::string {
            double v = 0.0;
            if (!cli::detail::to_double(input, v) || !(v == -1.0 || v == 0.0 || (v >= 1e-4 && v <= 1.0)))
              return "must be -1 (automatic), 0 (off) or in [0.0001, 1] m (got " + input + ")";
            return {};
          },
          "-1, 0 or in [0.0001, 1] m", "FollowingBound"));
  app.add_option("--seam-sensor-id", o.seam_sensor_id,
                 "follow only the seam sensor whose samples carry this sensor_id (1 to 255 printable ASCII "
                 "characters); samples of any other are refused and counted (STATUS rejected_other_sensor). "
                 "Overrides the file's sensor.id (bridge mode). Default: the sensor of the first sample "
                 "accepted with a measured axis, another one only after that one has had none for its ramp-out "
                 "and its correction faded out")
      ->check(CLI::Validator(
          [](std::string& input) -> std::string {
            if (input.empty() || input.size() > rectify::control::SensorLock::kMaxId)
              return "must be 1 to 255 characters (got " + std::to_string(input.size()) + ")";
            for (const char c : input)
              if (c < 0x20 || c > 0x7e)
                return "must be printable ASCII (got a byte " + std::to_string(static_cast<unsigned char>(c)) + ")";
            return {};
          },
          "TEXT", "SensorId"));
  app.add_flag("--uncorrected", uncorrected, "start with rectification disabled");
  app.add_flag("--exit-at-end", o.exit_at_end, "scenario mode: exit after answering the program's last tick");
  app.add_option(
         "--exit-when-idle-s", o.exit_when_idle_s,
         "exit once the robot, after being answered, has been silent this long, saying so on stderr (s; 0: never)")
      ->check(cli::Finite)
      ->check(cli::InRange(0.0, 3600.0, "s"));
  app.add_flag("-q,--quiet", o.quiet, "no summary at exit");
  bool print_config = false;
  app.add_flag("--print-config", print_config,
               "print the bridge-mode configuration of the scenario's cell (robot, sensor, controller) and exit");
  app.add_option("--response-budget-us", o.response_budget_us,
                 "an answer later than this after its state was due is a deadline miss (STATUS deadline_misses; "
                 "default half a servo period)")
      ->check(CLI::Range(int64_t{1}, int64_t{10000000}));
  rectify::apps::add_realtime_flags(app, o.rt);
  ch.add_flags(app);
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;

  ControllerSetup setup;
  try {
    auto override = [&](rectify::control::ControllerSettings& c) {
      if (kp) c.kp = *kp;
      if (ki) c.ki_per_sample = *ki;
      if (!proportional.empty()) c.proportional = proportional;
      if (!mode.empty()) c.mode = mode;
      if (uncorrected) c.enabled = false;
      if (max_following_error) c.max_following_error_m = *max_following_error;
    };
    if (!config_path.empty()) {
      rectify::ControllerConfig c = rectify::load_controller_config(config_path);
      override(c.controller);
      rectify::validate(c);
      setup.robot = c.robot;
      setup.sensor = c.sensor;
      setup.controller = c.controller;
      if (app.count("--seam-sensor-id") == 0) o.seam_sensor_id = c.sensor_id;
      const auto& t = c.mount_xyz_m;
      const auto& r = c.mount_rpy_rad;
      setup.mount = Eigen::Translation3d(t[0], t[1], t[2]) * Eigen::AngleAxisd(r[2], Eigen::Vector3d::UnitZ()) *
                    Eigen::AngleAxisd(r[1], Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(r[0], Eigen::Vector3d::UnitX());
      // The file's channel names, unless a flag said otherwise.
      const rectify::ControllerChannels& f = c.channels;
      auto pick = [&](std::string& flag, const std::string& from_file, const char* flag_name) {
        if (app.count(flag_name) == 0) flag = from_file;
      };
      pick(ch.robot_state, f.robot_state, "--ch-robot-state");
      pick(ch.seam_offset, f.seam_offset, "--ch-seam-offset");
      pick(ch.joint_command, f.joint_command, "--ch-joint-command");
      pick(ch.status, f.status, "--ch-status");
      pick(ch.params, f.params, "--ch-params");
      if (!f.prefix.empty() && app.count("--prefix") == 0) {
        for (std::string* name : {&ch.robot_state, &ch.seam_offset, &ch.joint_command, &ch.status, &ch.params})
          if (name->rfind("RECTIFY_", 0) == 0) *name = f.prefix + name->substr(8);
      }
    } else {
      rectify::Scenario s = rectify::load_scenario(scenario_path);
      override(s.controller);
      rectify::validate(s);
      setup.robot = s.robot;
      setup.sensor = s.sensor;
      setup.controller = s.controller;
      setup.program = ControllerSetup::Program{s.seam, s.program};
      if (print_config) {
        std::fputs(rectify::to_toml(rectify::controller_config_of(s)).c_str(), stdout);
        return cli::kExitOk;
      }
    }
    setup.robot.urdf = rectify::Scenario::resolve(setup.robot.urdf);
    rectify::control::Chain::from_urdf_file(setup.robot.urdf, setup.robot.base_link, setup.robot.tool_link);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return cli::kExitUsage;
  }
  if (const std::string why = ch.finish(); !why.empty()) {
    std::fprintf(stderr, "error: %s\n", why.c_str());
    return cli::kExitUsage;
  }
  o.realtime_in_effect = rectify::apps::apply_realtime(o.rt, "rectify-controller");
  return rectify::apps::run_node(o.url, [&](lcm::LCM& lcm) {
    ControllerNode node(o, setup, ch, lcm);
    return node.run();
  });
}

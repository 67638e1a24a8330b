#include "rectify_scenario/controller_config.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <toml++/toml.h>

#include "toml_keys.hpp"

namespace rectify {

using namespace rectify::toml_keys;

namespace {

void apply(ControllerConfig& c, const toml::table& root) {
  for (auto&& [k, v] : root) {
    static const char* sections[] = {"robot", "sensor", "controller", "channels"};
    bool known = false;
    for (const char* name : sections) known = known || k.str() == name;
    if (!known) fail(std::string(k.str()), "unknown section (known: robot, sensor, controller, channels)", v);
  }
  auto& r = c.robot;
  apply_section(root, "robot",
                {{"urdf", text(r.urdf)},
                 {"base_link", text(r.base_link)},
                 {"tool_link", text(r.tool_link)},
                 {"servo_rate_hz", num(r.servo_rate_hz)},
                 {"command_lag_s", num(r.command_lag_s)}});
  auto& e = c.sensor;
  apply_section(root, "sensor",
                {{"rate_hz", num(e.rate_hz)},
                 {"fov_m", num(e.field_of_view_m)},
                 {"look_ahead_m", num(e.look_ahead_m)},
                 {"mount_xyz_m", vec3(c.mount_xyz_m)},
                 {"mount_rpy_rad", vec3(c.mount_rpy_rad)},
                 {"id", text(c.sensor_id)}});
  apply_section(root, "controller", controller_keys(c.controller));
  auto& h = c.channels;
  apply_section(root, "channels",
                {{"prefix", text(h.prefix)},
                 {"robot_state", text(h.robot_state)},
                 {"seam_offset", text(h.seam_offset)},
                 {"joint_command", text(h.joint_command)},
                 {"status", text(h.status)},
                 {"params", text(h.params)}});
}

}  // namespace

void validate(const ControllerConfig& cfg) {
  const auto& r = cfg.robot;
  validate_robot_names(r);
  check(r.servo_rate_hz >= 10 && r.servo_rate_hz <= 20000, "robot.servo_rate_hz", "in [10, 20000] Hz", r.servo_rate_hz);
  check(r.command_lag_s >= 0.0 && r.command_lag_s <= 1.0, "robot.command_lag_s", "in [0, 1] s", r.command_lag_s);
  const auto& e = cfg.sensor;
  check(e.rate_hz >= 1.0 && e.rate_hz <= r.servo_rate_hz, "sensor.rate_hz", "in [1 Hz, servo_rate_hz]", e.rate_hz);
  check(e.field_of_view_m >= 0.005 && e.field_of_view_m <= 0.5, "sensor.fov_m", "in [5 mm, 0.5 m]", e.field_of_view_m);
  check(e.look_ahead_m >= 0.0 && e.look_ahead_m <= 0.2, "sensor.look_ahead_m", "in [0, 0.2] m", e.look_ahead_m);
  for (int k = 0; k < 3; ++k) {
    check(std::fabs(cfg.mount_xyz_m[k]) <= 1.0, "sensor.mount_xyz_m[" + std::to_string(k) + "]", "within +-1 m",
          cfg.mount_xyz_m[k]);
    check(std::fabs(cfg.mount_rpy_rad[k]) <= 2.0 * 3.14159265358979323846,
          "sensor.mount_rpy_rad[" + std::to_string(k) + "]", "within +-2 pi rad", cfg.mount_rpy_rad[k]);
  }
  check_int(cfg.sensor_id.size() <= 255, "sensor.id", "at most 255 characters long",
            static_cast<int64_t>(cfg.sensor_id.size()));
  for (const char ch : cfg.sensor_id)
    if (ch < 0x20 || ch > 0x7e)
      throw ScenarioError("sensor.id: must be printable ASCII (got a byte " +
                          std::to_string(static_cast<unsigned char>(ch)) + ")");
  validate_controller(cfg.controller, 1.0 / r.servo_rate_hz);
  const auto& h = cfg.channels;
  for (const auto& [key, value] : {std::pair<const char*, const std::string&>{"channels.robot_state", h.robot_state},
                                   {"channels.seam_offset", h.seam_offset},
                                   {"channels.joint_command", h.joint_command},
                                   {"channels.status", h.status},
                                   {"channels.params", h.params}})
    if (value.empty() || value.size() > 63)  // LCM's limit; the characters are checked with the flags'
      throw ScenarioError(std::string(key) + ": must be a channel name of 1 to 63 characters (got " +
                          std::to_string(value.size()) + ")");
}

ControllerConfig parse_controller_config(const std::string& toml_text, const std::string& origin) {
  ControllerConfig c;
  toml::table root;
  try {
    root = toml::parse(toml_text, origin);
  } catch (const toml::parse_error& err) {
    std::ostringstream os;
    os << origin << ": " << err.description() << " (line " << err.source().begin.line << ")";
    throw ScenarioError(os.str());
  }
  try {
    apply(c, root);
    validate(c);
  } catch (const ScenarioError& err) {
    throw ScenarioError(origin + ": " + err.what());
  }
  return c;
}

ControllerConfig load_controller_config(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (path.empty()) throw ScenarioError("controller config: empty path");
  if (!fs::exists(st)) throw ScenarioError(path + ": no such controller config file");
  if (!fs::is_regular_file(st)) throw ScenarioError(path + ": not a regular file");
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  if (in) text << in.rdbuf();
  if (!in || in.bad()) throw ScenarioError(path + ": cannot read the controller config file");
  return parse_controller_config(text.str(), path);
}

ControllerConfig controller_config_of(const Scenario& s) {
  ControllerConfig c;
  c.robot.urdf = s.robot.urdf;
  c.robot.base_link = s.robot.base_link;
  c.robot.tool_link = s.robot.tool_link;
  c.robot.servo_rate_hz = s.robot.servo_rate_hz;
  c.robot.command_lag_s = s.robot.command_lag_s;
  c.sensor.rate_hz = s.sensor.rate_hz;
  c.sensor.field_of_view_m = s.sensor.field_of_view_m;
  c.sensor.look_ahead_m = s.sensor.look_ahead_m;
  c.sensor_id = kSimulatedSensorId;  // a pinned sensor, as a real cell should have
  c.controller = s.controller;
  return c;
}

std::string to_toml(const ControllerConfig& c) {
  std::ostringstream o;
  o.precision(17);
  auto str = [&o](const std::string& v) { o << toml::value<std::string>(v); };
  auto vec = [&o](const std::array<double, 3>& v) { o << '[' << v[0] << ", " << v[1] << ", " << v[2] << ']'; };
  o << "[robot]\nurdf = ";
  str(c.robot.urdf);
  o << "\nbase_link = ";
  str(c.robot.base_link);
  o << "\ntool_link = ";
  str(c.robot.tool_link);
  o << "\nservo_rate_hz = " << c.robot.servo_rate_hz << "\ncommand_lag_s = " << c.robot.command_lag_s << "\n\n";
  o << "[sensor]\nrate_hz = " << c.sensor.rate_hz << "\nfov_m = " << c.sensor.field_of_view_m
    << "\nlook_ahead_m = " << c.sensor.look_ahead_m << "\nmount_xyz_m = ";
  vec(c.mount_xyz_m);
  o << "\nmount_rpy_rad = ";
  vec(c.mount_rpy_rad);
  o << "\nid = ";  // "": the first sensor heard with a seam (a real cell names its own)
  str(c.sensor_id);
  // [controller]: the scenario's writer, key for key.
  Scenario s;
  s.controller = c.controller;
  const std::string scenario_text = to_toml(s);
  const size_t from = scenario_text.find("[controller]");
  const size_t to = scenario_text.find("[run]");
  o << "\n\n" << scenario_text.substr(from, to - from);
  const auto& h = c.channels;
  o << "[channels]\nprefix = ";
  str(h.prefix);
  o << "\nrobot_state = ";
  str(h.robot_state);
  o << "\nseam_offset = ";
  str(h.seam_offset);
  o << "\njoint_command = ";
  str(h.joint_command);
  o << "\nstatus = ";
  str(h.status);
  o << "\nparams = ";
  str(h.params);
  o << "\n";
  return o.str();
}

}  // namespace rectify

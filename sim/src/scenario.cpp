#include "rectify_sim/scenario.hpp"

#include <cmath>
#include <functional>
#include <map>
#include <sstream>
#include <toml++/toml.h>

namespace rectify::sim {
namespace {

using Setter = std::function<void(const toml::node&, const std::string& key)>;

std::string where(const toml::node& node) {
  const auto& src = node.source();
  std::ostringstream os;
  if (src.begin.line) os << " (line " << src.begin.line << ")";
  return os.str();
}

[[noreturn]] void fail(const std::string& key, const std::string& what, const toml::node& node) {
  throw ScenarioError(key + ": " + what + where(node));
}

double as_double(const toml::node& n, const std::string& key) {
  if (auto v = n.value<double>()) return *v;  // integers convert too
  fail(key, "expected a number", n);
}
int64_t as_int(const toml::node& n, const std::string& key) {
  if (n.is_integer()) return *n.value<int64_t>();
  fail(key, "expected an integer", n);
}
bool as_bool(const toml::node& n, const std::string& key) {
  if (n.is_boolean()) return *n.value<bool>();
  fail(key, "expected true or false", n);
}
std::string as_string(const toml::node& n, const std::string& key) {
  if (n.is_string()) return *n.value<std::string>();
  fail(key, "expected a string", n);
}
std::array<double, 3> as_vec3(const toml::node& n, const std::string& key) {
  const auto* arr = n.as_array();
  if (!arr || arr->size() != 3) fail(key, "expected an array of 3 numbers", n);
  std::array<double, 3> v{};
  for (size_t i = 0; i < 3; ++i) v[i] = as_double((*arr)[i], key + "[" + std::to_string(i) + "]");
  return v;
}

Setter num(double& d) {
  return [&d](const toml::node& n, const std::string& k) { d = as_double(n, k); };
}
Setter integer(int& d) {
  return [&d](const toml::node& n, const std::string& k) { d = static_cast<int>(as_int(n, k)); };
}
Setter seed(uint64_t& d) {
  return [&d](const toml::node& n, const std::string& k) {
    const int64_t v = as_int(n, k);
    if (v < 0) fail(k, "must be >= 0", n);
    d = static_cast<uint64_t>(v);
  };
}
Setter flag(bool& d) {
  return [&d](const toml::node& n, const std::string& k) { d = as_bool(n, k); };
}
Setter text(std::string& d) {
  return [&d](const toml::node& n, const std::string& k) { d = as_string(n, k); };
}
Setter vec3(std::array<double, 3>& d) {
  return [&d](const toml::node& n, const std::string& k) { d = as_vec3(n, k); };
}

uint32_t parse_axes(const toml::node& n, const std::string& key) {
  const auto* arr = n.as_array();
  if (!arr) fail(key, "expected an array of axis names, e.g. [\"y\", \"z\"]", n);
  static const std::map<std::string, uint32_t> names{{"x", 1}, {"y", 2}, {"z", 4}, {"rx", 8}, {"ry", 16}, {"rz", 32}};
  uint32_t mask = 0;
  for (const auto& item : *arr) {
    const std::string name = as_string(item, key);
    auto it = names.find(name);
    if (it == names.end()) fail(key, "unknown axis \"" + name + "\" (use x, y, z, rx, ry, rz)", item);
    mask |= it->second;
  }
  return mask;
}

void apply_section(const toml::table& root, const std::string& section,
                   const std::map<std::string, Setter>& keys) {
  const toml::node* node = root.get(section);
  if (!node) return;
  const toml::table* table = node->as_table();
  if (!table) fail(section, "expected a table [" + section + "]", *node);
  for (auto&& [k, v] : *table) {
    const std::string key = section + "." + std::string(k.str());
    auto it = keys.find(std::string(k.str()));
    if (it == keys.end()) {
      std::string known;
      for (auto& [name, _] : keys) known += (known.empty() ? "" : ", ") + name;
      fail(key, "unknown key (known in [" + section + "]: " + known + ")", v);
    }
    it->second(v, key);
  }
}

void apply(Scenario& s, const toml::table& root) {
  for (auto&& [k, v] : root) {
    static const char* sections[] = {"robot", "seam", "sensor", "program", "controller", "run"};
    bool known = false;
    for (const char* name : sections) known = known || k.str() == name;
    if (!known)
      fail(std::string(k.str()), "unknown section (known: robot, seam, sensor, program, controller, run)", v);
  }
  auto& r = s.robot;
  apply_section(root, "robot",
                {{"urdf", text(r.urdf)}, {"base_link", text(r.base_link)}, {"tool_link", text(r.tool_link)},
                 {"physics_rate_hz", num(r.physics_rate_hz)}, {"servo_rate_hz", num(r.servo_rate_hz)},
                 {"gravity", flag(r.gravity)}, {"solver_iterations", integer(r.solver_iterations)},
                 {"command_lag_s", num(r.command_lag_s)}});
  auto& m = s.seam;
  apply_section(root, "seam",
                {{"shape", text(m.shape)},
                 {"start", vec3(m.start)},
                 {"direction", vec3(m.direction)},
                 {"length_m", num(m.length_m)},
                 {"points",
                  [&m](const toml::node& n, const std::string& k) {
                    const auto* arr = n.as_array();
                    if (!arr) fail(k, "expected an array of [x, y, z] points", n);
                    m.points.clear();
                    for (size_t i = 0; i < arr->size(); ++i)
                      m.points.push_back(as_vec3((*arr)[i], k + "[" + std::to_string(i) + "]"));
                  }},
                 {"arc_radius_m", num(m.arc_radius_m)},
                 {"waviness_amplitude_m", num(m.waviness_amplitude_m)},
                 {"waviness_wavelength_m", num(m.waviness_wavelength_m)},
                 {"waviness_seed", seed(m.waviness_seed)},
                 {"plate_thickness_m", num(m.plate_thickness_m)},
                 {"plate_width_m", num(m.plate_width_m)}});
  auto& e = s.sensor;
  apply_section(root, "sensor",
                {{"rate_hz", num(e.rate_hz)}, {"noise_sigma_m", num(e.noise_sigma_m)},
                 {"quantisation_m", num(e.quantisation_m)}, {"latency_s", num(e.latency_s)},
                 {"invalid_rate", num(e.invalid_rate)}, {"fov_m", num(e.fov_m)}, {"standoff_m", num(e.standoff_m)},
                 {"look_ahead_m", num(e.look_ahead_m)}, {"rays", integer(e.rays)}});
  auto& p = s.program;
  apply_section(root, "program",
                {{"path", text(p.path)}, {"d1_m", num(p.d1_m)}, {"d2_m", num(p.d2_m)}, {"speed_m_s", num(p.speed_m_s)},
                 {"lead_in_s", num(p.lead_in_s)}, {"lead_out_s", num(p.lead_out_s)}});
  auto& c = s.controller;
  apply_section(root, "controller",
                {{"enabled", flag(c.enabled)},
                 {"kp", num(c.kp)},
                 {"ki_per_sample", num(c.ki_per_sample)},
                 {"proportional", text(c.proportional)},
                 {"mode", text(c.mode)},
                 {"predict_alpha", num(c.predict_alpha)},
                 {"predict_beta", num(c.predict_beta)},
                 {"actuator_delay_s", num(c.actuator_delay_s)},
                 {"axes", [&c](const toml::node& n, const std::string& k) { c.axes = parse_axes(n, k); }},
                 {"task_limit_m", num(c.task_limit_m)},
                 {"joint_bound_rad", num(c.joint_bound_rad)},
                 {"joint_rate_rad_s", num(c.joint_rate_rad_s)},
                 {"stale_timeout_s", num(c.stale_timeout_s)},
                 {"ramp_out_after_s", num(c.ramp_out_after_s)},
                 {"ramp_out_duration_s", num(c.ramp_out_duration_s)}});
  auto& u = s.run;
  apply_section(root, "run", {{"seed", seed(u.seed)}, {"csv", text(u.csv)}});
}

void check(bool ok, const std::string& key, const std::string& rule, double value) {
  if (!ok) {
    std::ostringstream os;
    os << key << ": must be " << rule << " (got " << value << ")";
    throw ScenarioError(os.str());
  }
}

}  // namespace

std::string Scenario::resolve(const std::string& path) {
  if (path.empty() || path.front() == '/') return path;
#ifdef RECTIFY_SOURCE_DIR
  return std::string(RECTIFY_SOURCE_DIR) + "/" + path;
#else
  return path;
#endif
}

void validate(const Scenario& s) {
  auto finite = [](double v) { return std::isfinite(v); };
  const auto& r = s.robot;
  check(r.physics_rate_hz >= 100 && r.physics_rate_hz <= 20000, "robot.physics_rate_hz", "in [100, 20000]", r.physics_rate_hz);
  check(r.servo_rate_hz >= 10 && r.servo_rate_hz <= r.physics_rate_hz, "robot.servo_rate_hz",
        "in [10, physics_rate_hz]", r.servo_rate_hz);
  check(std::fabs(std::fmod(r.physics_rate_hz, r.servo_rate_hz)) < 1e-9, "robot.servo_rate_hz",
        "a divisor of physics_rate_hz", r.servo_rate_hz);
  check(r.solver_iterations >= 1 && r.solver_iterations <= 1000, "robot.solver_iterations", "in [1, 1000]",
        r.solver_iterations);
  check(r.command_lag_s >= 0.0 && r.command_lag_s <= 1.0, "robot.command_lag_s", "in [0, 1] s", r.command_lag_s);
  const auto& m = s.seam;
  if (m.shape != "line" && m.shape != "polyline" && m.shape != "arc")
    throw ScenarioError("seam.shape: must be \"line\", \"polyline\" or \"arc\" (got \"" + m.shape + "\")");
  check(m.length_m > 0.0 && m.length_m <= 3.0, "seam.length_m", "in (0, 3] m", m.length_m);
  const double dn = std::sqrt(m.direction[0] * m.direction[0] + m.direction[1] * m.direction[1] +
                              m.direction[2] * m.direction[2]);
  check(finite(dn) && dn > 1e-9, "seam.direction", "a non-zero vector (norm shown)", dn);
  if (m.shape == "polyline")
    check(m.points.size() >= 2, "seam.points", "at least 2 points for a polyline", static_cast<double>(m.points.size()));
  if (m.shape == "arc")
    check(std::fabs(m.arc_radius_m) >= 0.05, "seam.arc_radius_m", "|r| >= 0.05 m", m.arc_radius_m);
  check(m.waviness_amplitude_m >= 0.0 && m.waviness_amplitude_m <= 0.005, "seam.waviness_amplitude_m", "in [0, 5 mm]",
        m.waviness_amplitude_m);
  check(m.waviness_wavelength_m >= 0.001, "seam.waviness_wavelength_m", ">= 1 mm", m.waviness_wavelength_m);
  check(m.plate_thickness_m >= 0.0005 && m.plate_thickness_m <= 0.03, "seam.plate_thickness_m", "in [0.5, 30] mm",
        m.plate_thickness_m);
  check(m.plate_width_m >= 0.01 && m.plate_width_m <= 1.0, "seam.plate_width_m", "in [10 mm, 1 m]", m.plate_width_m);
  const auto& e = s.sensor;
  check(e.rate_hz > 0.0 && e.rate_hz <= r.servo_rate_hz, "sensor.rate_hz", "in (0, servo_rate_hz]", e.rate_hz);
  check(e.noise_sigma_m >= 0.0 && e.noise_sigma_m <= 0.005, "sensor.noise_sigma_m", "in [0, 5 mm]", e.noise_sigma_m);
  check(e.quantisation_m >= 0.0 && e.quantisation_m <= 0.001, "sensor.quantisation_m", "in [0, 1 mm]", e.quantisation_m);
  check(e.latency_s >= 0.0 && e.latency_s <= 2.0, "sensor.latency_s", "in [0, 2] s", e.latency_s);
  check(e.invalid_rate >= 0.0 && e.invalid_rate <= 0.9, "sensor.invalid_rate", "in [0, 0.9]", e.invalid_rate);
  check(e.fov_m >= 0.005 && e.fov_m <= 0.5, "sensor.fov_m", "in [5 mm, 0.5 m]", e.fov_m);
  check(e.standoff_m >= 0.01 && e.standoff_m <= 1.0, "sensor.standoff_m", "in [10 mm, 1 m]", e.standoff_m);
  check(e.look_ahead_m >= 0.0 && e.look_ahead_m <= 0.2, "sensor.look_ahead_m", "in [0, 0.2] m", e.look_ahead_m);
  check(e.rays >= 8 && e.rays <= 4096, "sensor.rays", "in [8, 4096]", e.rays);
  const auto& p = s.program;
  if (p.path != "seam" && p.path != "chord")
    throw ScenarioError("program.path: must be \"seam\" or \"chord\" (got \"" + p.path + "\")");
  check(std::fabs(p.d1_m) <= 0.02, "program.d1_m", "within +-20 mm", p.d1_m);
  check(std::fabs(p.d2_m) <= 0.02, "program.d2_m", "within +-20 mm", p.d2_m);
  check(p.speed_m_s > 0.0 && p.speed_m_s <= 0.5, "program.speed_m_s", "in (0, 0.5] m/s", p.speed_m_s);
  check(p.lead_in_s >= 0.0 && p.lead_in_s <= 60.0, "program.lead_in_s", "in [0, 60] s", p.lead_in_s);
  check(p.lead_out_s >= 0.0 && p.lead_out_s <= 60.0, "program.lead_out_s", "in [0, 60] s", p.lead_out_s);
  const auto& c = s.controller;
  check(finite(c.kp) && c.kp > -1.0 && c.kp <= 10.0, "controller.kp", "in (-1, 10]", c.kp);
  check(finite(c.ki_per_sample) && c.ki_per_sample >= 0.0 && c.ki_per_sample <= 2.0, "controller.ki_per_sample",
        "in [0, 2]", c.ki_per_sample);
  if (c.mode != "pi" && c.mode != "predictive")
    throw ScenarioError("controller.mode: must be \"pi\" or \"predictive\" (got \"" + c.mode + "\")");
  check(finite(c.predict_alpha) && c.predict_alpha > 0.0 && c.predict_alpha <= 1.0, "controller.predict_alpha",
        "in (0, 1]", c.predict_alpha);
  check(finite(c.predict_beta) && c.predict_beta >= 0.0 && c.predict_beta < 4.0 - 2.0 * c.predict_alpha,
        "controller.predict_beta", "in [0, 4 - 2 predict_alpha)", c.predict_beta);
  check(finite(c.actuator_delay_s) && c.actuator_delay_s <= c.stale_timeout_s, "controller.actuator_delay_s",
        "<= stale_timeout_s (< 0: automatic)", c.actuator_delay_s);
  if (c.proportional != "hold" && c.proportional != "pulse")
    throw ScenarioError("controller.proportional: must be \"hold\" or \"pulse\" (got \"" + c.proportional + "\")");
  check(c.axes != 0 && (c.axes & ~0x3Fu) == 0, "controller.axes", "a non-empty list of axes", c.axes);
  check(c.task_limit_m > 0.0, "controller.task_limit_m", "> 0", c.task_limit_m);
  check(c.joint_bound_rad > 0.0, "controller.joint_bound_rad", "> 0", c.joint_bound_rad);
  check(c.joint_rate_rad_s > 0.0, "controller.joint_rate_rad_s", "> 0", c.joint_rate_rad_s);
  check(c.stale_timeout_s > 0.0, "controller.stale_timeout_s", "> 0", c.stale_timeout_s);
  check(c.ramp_out_after_s >= c.stale_timeout_s, "controller.ramp_out_after_s", ">= stale_timeout_s", c.ramp_out_after_s);
  check(c.ramp_out_duration_s > 0.0, "controller.ramp_out_duration_s", "> 0", c.ramp_out_duration_s);
}

std::string to_toml(const Scenario& s) {
  std::ostringstream o;
  o.precision(17);
  auto vec = [&o](const std::array<double, 3>& v) { o << '[' << v[0] << ", " << v[1] << ", " << v[2] << ']'; };
  auto str = [&o](const std::string& v) { o << toml::value<std::string>(v); };
  auto flag = [](bool b) { return b ? "true" : "false"; };
  const auto& r = s.robot;
  o << "[robot]\nurdf = ";
  str(r.urdf);
  o << "\nbase_link = ";
  str(r.base_link);
  o << "\ntool_link = ";
  str(r.tool_link);
  o << "\nphysics_rate_hz = " << r.physics_rate_hz << "\nservo_rate_hz = " << r.servo_rate_hz
    << "\ngravity = " << flag(r.gravity) << "\nsolver_iterations = " << r.solver_iterations
    << "\ncommand_lag_s = " << r.command_lag_s << "\n\n";
  const auto& m = s.seam;
  o << "[seam]\nshape = ";
  str(m.shape);
  o << "\nstart = ";
  vec(m.start);
  o << "\ndirection = ";
  vec(m.direction);
  o << "\nlength_m = " << m.length_m << "\npoints = [";
  for (size_t i = 0; i < m.points.size(); ++i) {
    if (i) o << ", ";
    vec(m.points[i]);
  }
  o << "]\narc_radius_m = " << m.arc_radius_m << "\nwaviness_amplitude_m = " << m.waviness_amplitude_m
    << "\nwaviness_wavelength_m = " << m.waviness_wavelength_m << "\nwaviness_seed = " << m.waviness_seed
    << "\nplate_thickness_m = " << m.plate_thickness_m << "\nplate_width_m = " << m.plate_width_m << "\n\n";
  const auto& e = s.sensor;
  o << "[sensor]\nrate_hz = " << e.rate_hz << "\nnoise_sigma_m = " << e.noise_sigma_m
    << "\nquantisation_m = " << e.quantisation_m << "\nlatency_s = " << e.latency_s
    << "\ninvalid_rate = " << e.invalid_rate << "\nfov_m = " << e.fov_m << "\nstandoff_m = " << e.standoff_m
    << "\nlook_ahead_m = " << e.look_ahead_m << "\nrays = " << e.rays << "\n\n";
  const auto& p = s.program;
  o << "[program]\npath = ";
  str(p.path);
  o << "\nd1_m = " << p.d1_m << "\nd2_m = " << p.d2_m << "\nspeed_m_s = " << p.speed_m_s
    << "\nlead_in_s = " << p.lead_in_s << "\nlead_out_s = " << p.lead_out_s << "\n\n";
  const auto& c = s.controller;
  o << "[controller]\nenabled = " << flag(c.enabled) << "\nkp = " << c.kp << "\nki_per_sample = " << c.ki_per_sample
    << "\nproportional = ";
  str(c.proportional);
  o << "\nmode = ";
  str(c.mode);
  o << "\npredict_alpha = " << c.predict_alpha << "\npredict_beta = " << c.predict_beta
    << "\nactuator_delay_s = " << c.actuator_delay_s;
  o << "\naxes = [";
  static const char* names[] = {"x", "y", "z", "rx", "ry", "rz"};
  bool first = true;
  for (int i = 0; i < 6; ++i)
    if (c.axes & (1u << i)) {
      o << (first ? "" : ", ") << '"' << names[i] << '"';
      first = false;
    }
  o << "]\ntask_limit_m = " << c.task_limit_m << "\njoint_bound_rad = " << c.joint_bound_rad
    << "\njoint_rate_rad_s = " << c.joint_rate_rad_s << "\nstale_timeout_s = " << c.stale_timeout_s
    << "\nramp_out_after_s = " << c.ramp_out_after_s << "\nramp_out_duration_s = " << c.ramp_out_duration_s
    << "\n\n";
  o << "[run]\nseed = " << s.run.seed << "\ncsv = ";
  str(s.run.csv);
  o << "\n";
  return o.str();
}

Scenario parse_scenario(const std::string& toml_text, const std::string& origin) {
  Scenario s;
  toml::table root;
  try {
    root = toml::parse(toml_text, origin);
  } catch (const toml::parse_error& err) {
    std::ostringstream os;
    os << origin << ": " << err.description() << " (line " << err.source().begin.line << ")";
    throw ScenarioError(os.str());
  }
  try {
    apply(s, root);
    validate(s);
  } catch (const ScenarioError& err) {
    throw ScenarioError(origin + ": " + err.what());
  }
  return s;
}

Scenario load_scenario(const std::string& path) {
  toml::table root;
  Scenario s;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& err) {
    std::ostringstream os;
    os << path << ": " << err.description() << " (line " << err.source().begin.line << ")";
    throw ScenarioError(os.str());
  }
  try {
    apply(s, root);
    validate(s);
  } catch (const ScenarioError& err) {
    throw ScenarioError(path + ": " + err.what());
  }
  return s;
}

}  // namespace rectify::sim

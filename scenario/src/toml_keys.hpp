// The TOML reading shared by the scenario and controller-config loaders:
// typed setters that name the key and its line in every error, sections
// that refuse unknown keys, and the range checks. Internal to rectify_scenario.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <toml++/toml.h>

#include "rectify_scenario/scenario.hpp"

namespace rectify::toml_keys {

using namespace rectify::control;

constexpr int kSolverIterationsMin = 1, kSolverIterationsMax = 1000;
constexpr int kRaysMin = 8, kRaysMax = 4096;
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180.0 / kPi;

using Setter = std::function<void(const toml::node&, const std::string& key)>;

inline std::string where(const toml::node& node) {
  const auto& src = node.source();
  std::ostringstream os;
  if (src.begin.line) os << " (line " << src.begin.line << ")";
  return os.str();
}

[[noreturn]] inline void fail(const std::string& key, const std::string& what, const toml::node& node) {
  throw ScenarioError(key + ": " + what + where(node));
}

inline double as_double(const toml::node& n, const std::string& key) {
  if (auto v = n.value<double>()) return *v;  // integers convert too
  fail(key, "expected a number", n);
}
inline int64_t as_int(const toml::node& n, const std::string& key) {
  if (n.is_integer()) return *n.value<int64_t>();
  fail(key, "expected an integer", n);
}
inline bool as_bool(const toml::node& n, const std::string& key) {
  if (n.is_boolean()) return *n.value<bool>();
  fail(key, "expected true or false", n);
}
inline std::string as_string(const toml::node& n, const std::string& key) {
  if (n.is_string()) return *n.value<std::string>();
  fail(key, "expected a string", n);
}
inline std::array<double, 3> as_vec3(const toml::node& n, const std::string& key) {
  const auto* arr = n.as_array();
  if (!arr || arr->size() != 3) fail(key, "expected an array of 3 numbers", n);
  std::array<double, 3> v{};
  for (size_t i = 0; i < 3; ++i) v[i] = as_double((*arr)[i], key + "[" + std::to_string(i) + "]");
  return v;
}

inline Setter num(double& d) {
  return [&d](const toml::node& n, const std::string& k) { d = as_double(n, k); };
}
// Range-checked before narrowing: 4294967457 must not wrap to 161.
inline Setter integer(int& d, int lo, int hi) {
  return [&d, lo, hi](const toml::node& n, const std::string& k) {
    const int64_t v = as_int(n, k);
    if (v < lo || v > hi)
      fail(k, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " + std::to_string(v) + ")", n);
    d = static_cast<int>(v);
  };
}
inline Setter seed(uint64_t& d) {
  return [&d](const toml::node& n, const std::string& k) {
    const int64_t v = as_int(n, k);
    if (v < 0) fail(k, "must be >= 0 (got " + std::to_string(v) + ")", n);
    d = static_cast<uint64_t>(v);
  };
}
inline Setter flag(bool& d) {
  return [&d](const toml::node& n, const std::string& k) { d = as_bool(n, k); };
}
inline Setter text(std::string& d) {
  return [&d](const toml::node& n, const std::string& k) { d = as_string(n, k); };
}
inline Setter vec3(std::array<double, 3>& d) {
  return [&d](const toml::node& n, const std::string& k) { d = as_vec3(n, k); };
}

inline uint32_t parse_axes(const toml::node& n, const std::string& key) {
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

inline void apply_section(const toml::table& root, const std::string& section,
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

inline void check(bool ok, const std::string& key, const std::string& rule, double value) {
  if (!ok) {
    std::ostringstream os;
    os << key << ": must be " << rule << " (got " << value << ")";
    throw ScenarioError(os.str());
  }
}
inline void check_int(bool ok, const std::string& key, const std::string& rule, int64_t value) {
  if (!ok) throw ScenarioError(key + ": must be " + rule + " (got " + std::to_string(value) + ")");
}
inline std::string num_text(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// [controller]: the same keys in a scenario and in a controller configuration.
inline std::map<std::string, Setter> controller_keys(ControllerSettings& c) {
  return {{"enabled", flag(c.enabled)},
          {"kp", num(c.kp)},
          {"ki_per_sample", num(c.ki_per_sample)},
          {"proportional", text(c.proportional)},
          {"mode", text(c.mode)},
          {"predict_alpha", num(c.predict_alpha)},
          {"predict_beta", num(c.predict_beta)},
          {"seam_fit_length_m", num(c.seam_fit_length_m)},
          {"seam_point_spacing_m", num(c.seam_point_spacing_m)},
          {"seam_extrapolation_max_m", num(c.seam_extrapolation_max_m)},
          {"seam_gap_m", num(c.seam_gap_m)},
          {"seam_direction_axes",
           [&c](const toml::node& n, const std::string& k) { c.seam_direction_axes = parse_axes(n, k); }},
          {"actuator_delay_s", num(c.actuator_delay_s)},
          {"axes", [&c](const toml::node& n, const std::string& k) { c.axes = parse_axes(n, k); }},
          {"task_limit_m", num(c.task_limit_m)},
          {"joint_bound_rad", num(c.joint_bound_rad)},
          {"joint_rate_rad_s", num(c.joint_rate_rad_s)},
          {"stale_timeout_s", num(c.stale_timeout_s)},
          {"ramp_out_after_s", num(c.ramp_out_after_s)},
          {"ramp_out_duration_s", num(c.ramp_out_duration_s)},
          {"max_step_linear_m", num(c.max_step_linear_m)},
          {"max_step_angular_rad", num(c.max_step_angular_rad)},
          {"max_step_joint_rad", num(c.max_step_joint_rad)},
          {"takeover_linear_m", num(c.takeover_linear_m)},
          {"takeover_angular_rad", num(c.takeover_angular_rad)},
          {"max_servo_gap_s", num(c.max_servo_gap_s)},
          {"max_following_error_m", num(c.max_following_error_m)}};
}

inline void validate_robot_names(const RobotSettings& r) {
  for (const auto& [key, value] : {std::pair<const char*, const std::string&>{"robot.urdf", r.urdf},
                                   {"robot.base_link", r.base_link},
                                   {"robot.tool_link", r.tool_link}})
    if (value.empty()) throw ScenarioError(std::string(key) + ": must be a non-empty name (got \"\")");
}

// The [controller] rules (every one NaN-proof), given the servo period.
inline void validate_controller(const ControllerSettings& c, double servo_period_s) {
  const std::string servo_period = "one servo period (" + num_text(servo_period_s) + " s)";
  if (const std::string gains = check_gains(c.kp, c.ki_per_sample); !gains.empty())
    throw ScenarioError("controller." + gains);
  if (c.mode != "pi" && c.mode != "predictive" && c.mode != "seam")
    throw ScenarioError("controller.mode: must be \"pi\", \"predictive\" or \"seam\" (got \"" + c.mode + "\")");
  check(c.seam_fit_length_m >= 1e-3 && c.seam_fit_length_m <= 0.2, "controller.seam_fit_length_m", "in [1, 200] mm",
        c.seam_fit_length_m);
  check(c.seam_point_spacing_m >= 1e-6 && c.seam_point_spacing_m < c.seam_fit_length_m,
        "controller.seam_point_spacing_m", "in [1 um, seam_fit_length_m)", c.seam_point_spacing_m);
  check(c.seam_extrapolation_max_m >= 0.0 && c.seam_extrapolation_max_m <= 0.1, "controller.seam_extrapolation_max_m",
        "in [0, 100] mm", c.seam_extrapolation_max_m);
  check(c.seam_gap_m > 0.0 && c.seam_gap_m <= 0.1, "controller.seam_gap_m", "in (0, 100] mm", c.seam_gap_m);
  check(c.predict_alpha > 0.0 && c.predict_alpha <= 1.0, "controller.predict_alpha", "in (0, 1]", c.predict_alpha);
  check(c.predict_beta >= 0.0 && c.predict_beta < 4.0 - 2.0 * c.predict_alpha, "controller.predict_beta",
        "in [0, 4 - 2 predict_alpha)", c.predict_beta);
  check(c.stale_timeout_s >= servo_period_s && c.stale_timeout_s <= 60.0, "controller.stale_timeout_s",
        "in [" + servo_period + ", 60 s]", c.stale_timeout_s);
  check(std::isfinite(c.actuator_delay_s) && (c.actuator_delay_s < 0.0 || (c.actuator_delay_s >= servo_period_s &&
                                                                           c.actuator_delay_s <= c.stale_timeout_s)),
        "controller.actuator_delay_s", "< 0 (automatic) or in [" + servo_period + ", stale_timeout_s]",
        c.actuator_delay_s);
  if (c.proportional != "hold" && c.proportional != "pulse")
    throw ScenarioError("controller.proportional: must be \"hold\" or \"pulse\" (got \"" + c.proportional + "\")");
  check(c.axes != 0 && (c.axes & ~0x3Fu) == 0, "controller.axes", "a non-empty list of axes", c.axes);
  check((c.seam_direction_axes & ~0x30u) == 0, "controller.seam_direction_axes", "only \"ry\" and \"rz\" (mask shown)",
        c.seam_direction_axes);
  check(c.task_limit_m > 0.0 && c.task_limit_m <= 1.0, "controller.task_limit_m", "in (0, 1] m", c.task_limit_m);
  check(c.joint_bound_rad > 0.0 && c.joint_bound_rad <= kPi, "controller.joint_bound_rad", "in (0, pi] rad",
        c.joint_bound_rad);
  check(c.joint_rate_rad_s > 0.0 && c.joint_rate_rad_s <= 10.0, "controller.joint_rate_rad_s", "in (0, 10] rad/s",
        c.joint_rate_rad_s);
  check(c.ramp_out_after_s >= c.stale_timeout_s && c.ramp_out_after_s <= 60.0, "controller.ramp_out_after_s",
        "in [stale_timeout_s, 60 s]", c.ramp_out_after_s);
  check(c.ramp_out_duration_s >= servo_period_s && c.ramp_out_duration_s <= 60.0, "controller.ramp_out_duration_s",
        "in [" + servo_period + ", 60 s]", c.ramp_out_duration_s);
  check(c.max_step_linear_m >= 1e-7 && c.max_step_linear_m <= 0.01, "controller.max_step_linear_m",
        "in [0.1 um, 10 mm] per servo tick", c.max_step_linear_m);
  check(c.max_step_angular_rad >= 1e-6 && c.max_step_angular_rad <= 0.1, "controller.max_step_angular_rad",
        "in [1e-6, 0.1] rad per servo tick", c.max_step_angular_rad);
  check(c.max_step_joint_rad >= 1e-6 && c.max_step_joint_rad <= 0.1, "controller.max_step_joint_rad",
        "in [1e-6, 0.1] rad per servo tick", c.max_step_joint_rad);
  check(c.takeover_linear_m >= 1e-4 && c.takeover_linear_m <= 1.0, "controller.takeover_linear_m", "in [0.1 mm, 1 m]",
        c.takeover_linear_m);
  check(c.takeover_angular_rad >= 1e-4 && c.takeover_angular_rad <= kPi, "controller.takeover_angular_rad",
        "in [1e-4, pi] rad", c.takeover_angular_rad);
  check(c.max_servo_gap_s >= servo_period_s && c.max_servo_gap_s <= 10.0, "controller.max_servo_gap_s",
        "in [" + servo_period + ", 10 s]", c.max_servo_gap_s);
  check(c.max_following_error_m == -1.0 || c.max_following_error_m == 0.0 ||
            (c.max_following_error_m >= 1e-4 && c.max_following_error_m <= 1.0),
        "controller.max_following_error_m", "-1 (automatic), 0 (off) or in [0.1 mm, 1 m]", c.max_following_error_m);
}

}  // namespace rectify::toml_keys

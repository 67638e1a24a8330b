// Shared pieces of the LCM processes: channel names, signal handling,
// rate-limited logging of rejected messages (RejectLog, common/reject_log.hpp).
#pragma once

#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>
#include <atomic>
#include <cctype>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <map>
#include <set>
#include <string>

#include "common/reject_log.hpp"

namespace rectify::apps {

// Empty, or why `name` cannot be an LCM channel here: LCM takes at most 63
// characters, and reads a subscription as a regular expression, so a '.'
// would also match other channels and a '[' none (the process deaf).
inline std::string channel_name_problem(const std::string& name) {
  if (name.empty() || name.size() > 63)
    return "must be 1 to 63 characters long (got " + std::to_string(name.size()) + ")";
  for (size_t i = 0; i < name.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(name[i]);
    if (!std::isalnum(c) && c != '_' && c != '-' && c != '/')
      return "must hold only letters, digits, '_', '-' and '/' (got byte " + std::to_string(c) + " at position " +
             std::to_string(i) + ")";
  }
  return {};
}

struct Channels {
  std::string seam_offset = "RECTIFY_SEAM_OFFSET";
  std::string joint_state = "RECTIFY_JOINT_STATE";
  std::string joint_command = "RECTIFY_JOINT_COMMAND";
  std::string status = "RECTIFY_STATUS";
  std::string params = "RECTIFY_PARAMS";
  std::string sim_truth = "RECTIFY_SIM_TRUTH";
  std::string robot_state = "RECTIFY_ROBOT_STATE";

  void add_flags(CLI::App& app) {
    app.add_option("--prefix", prefix_,
                   "prefix of every default channel name (RECTIFY_ -> MY_RECTIFY_...; letters, digits, '_', '-', "
                   "'/'; a channel name is at most 63 characters)");
    app.add_option("--ch-seam-offset", seam_offset, "seam offset channel")->capture_default_str();
    app.add_option("--ch-joint-state", joint_state, "joint state channel")->capture_default_str();
    app.add_option("--ch-joint-command", joint_command, "joint command channel")->capture_default_str();
    app.add_option("--ch-status", status, "controller status channel")->capture_default_str();
    app.add_option("--ch-params", params, "runtime parameters channel")->capture_default_str();
    app.add_option("--ch-sim-truth", sim_truth, "simulator ground-truth channel")->capture_default_str();
    app.add_option("--ch-robot-state", robot_state, "robot state channel (bridge mode: measured and programmed joints)")
        ->capture_default_str();
  }
  // What --loop-socket carries: the servo loop between rectify-sim and rectify-controller.
  std::set<std::string> servo_loop() const { return {seam_offset, joint_state, robot_state, joint_command, status}; }
  // After parsing: apply --prefix to the names left at their defaults.
  // Empty, or why a name cannot be used (channel_name_problem), naming it.
  [[nodiscard]] std::string finish() {
    for (std::string* c : {&seam_offset, &joint_state, &joint_command, &status, &params, &sim_truth, &robot_state})
      if (!prefix_.empty() && c->rfind("RECTIFY_", 0) == 0) *c = prefix_ + c->substr(8);
    const std::pair<const char*, const std::string*> named[] = {
        {"seam offset", &seam_offset}, {"joint state", &joint_state}, {"joint command", &joint_command},
        {"status", &status},           {"params", &params},           {"sim truth", &sim_truth},
        {"robot state", &robot_state}};
    for (const auto& [what, name] : named)
      if (std::string why = channel_name_problem(*name); !why.empty())
        return "the " + std::string(what) + " channel '" + printable_channel(*name) + "': " + why;
    return {};
  }

 private:
  static std::string printable_channel(const std::string& name) {
    std::string out;
    for (const char c : name.substr(0, 80)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
    return name.size() > 80 ? out + "..." : out;
  }
  std::string prefix_;
};

inline std::atomic<bool>& stop_requested() {
  static std::atomic<bool> flag{false};
  return flag;
}

inline void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = [](int) { stop_requested() = true; };
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

// Opens LCM at `url`, installs the SIGINT/SIGTERM handlers, runs body(lcm).
// Exit codes: 2 when LCM cannot be opened, 1 when the body throws.
template <typename Body>
int run_node(const std::string& url, Body&& body) {
  lcm::LCM lcm(url);
  if (!lcm.good()) {
    std::fprintf(stderr, "error: cannot open LCM URL '%s'\n", url.c_str());
    return 2;
  }
  install_signal_handlers();
  try {
    return body(lcm);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}

inline bool finite_all(const double* v, size_t n) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}

}  // namespace rectify::apps

#include "runner.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <chrono>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "common/cli.hpp"
#include "rectify_scenario/controller_config.hpp"
#include "rectify_scenario/data_path.hpp"

extern char** environ;

namespace rectify::experiment {
namespace {

namespace fs = std::filesystem;

// `name` beside the running executable if it is there (an installed bin/),
// else `fallback` (the build tree's, compiled in).
[[maybe_unused]] std::string beside_this_program(const std::string& name, const std::string& fallback) {
  const std::string exe = rectify::executable_path();
  if (!exe.empty()) {
    const fs::path sibling = fs::path(exe).parent_path() / name;
    if (access(sibling.c_str(), X_OK) == 0) return sibling.string();
  }
  return fallback;
}

[[maybe_unused]] pid_t spawn(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error("cannot start " + args[0] + ": " + std::strerror(rc));
  return pid;
}

[[maybe_unused]] int wait_exit(pid_t pid) {
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace

void lcm_programs(LcmOptions& o) {
#if defined(RECTIFY_SIM_EXE) && defined(RECTIFY_CONTROLLER_EXE)
  o.sim_exe = beside_this_program("rectify-sim", RECTIFY_SIM_EXE);
  o.controller_exe = beside_this_program("rectify-controller", RECTIFY_CONTROLLER_EXE);
#else
  (void)o;
#endif
}

sim::RunResult run_over_lcm(const Scenario& s, std::size_t index, const LcmOptions& o) {
#if defined(RECTIFY_SIM_EXE) && defined(RECTIFY_CONTROLLER_EXE)
  const fs::path dir = o.work_dir / ("run" + std::to_string(index));
  fs::create_directories(dir);
  const fs::path toml = dir / "scenario.toml", csv = dir / "ticks.csv";
  {
    std::ofstream f(toml);
    f << rectify::to_toml(s);
    apps::cli::close_output(f, toml.string());
  }
  fs::path short_socket_dir;  // removed after the run
  const std::string prefix = "RX" + std::to_string(getpid()) + "_" + std::to_string(index) + "_";
  std::vector<std::string> common{"--prefix", prefix};
  if (!o.url.empty()) common.insert(common.end(), {"--lcm-url", o.url});
  std::vector<std::string> ctl{o.controller_exe, "-q"};
  if (o.bridge) {
    // The controller knows the robot, the sensor and its gains, nothing of the seam or the path.
    const fs::path config = dir / "controller.toml";
    std::ofstream f(config);
    f << rectify::to_toml(rectify::controller_config_of(s));
    apps::cli::close_output(f, config.string());
    ctl.insert(ctl.end(), {"--config", config.string()});
  } else {
    ctl.insert(ctl.end(), {"-s", toml.string(), "--exit-at-end"});
  }
  std::vector<std::string> simp{o.sim_exe, "-s",         toml.string(),         "--mode", "lockstep", "-q",
                                "--csv",   csv.string(), "--wait-controller-s", "30"};
  if (!o.bridge) simp.push_back("--no-robot-state");  // only a bridge-mode controller reads it
  if (o.loop_socket) {
    // A socket address holds 107 bytes: a deep work directory gets a short
    // path in a private temporary directory instead.
    fs::path sock = dir / "loop.sock";
    if (sock.string().size() > 100) {
      std::string tmpl = (fs::temp_directory_path() / "rectify-XXXXXX").string();
      if (!mkdtemp(tmpl.data()))
        throw std::runtime_error("--loop-socket: mkdtemp " + tmpl + ": " + std::strerror(errno));
      short_socket_dir = tmpl;
      sock = fs::path(tmpl) / "loop.sock";
    }
    common.insert(common.end(), {"--loop-socket", sock.string()});
  }
  ctl.insert(ctl.end(), common.begin(), common.end());
  simp.insert(simp.end(), common.begin(), common.end());
  const pid_t c = spawn(ctl, dir / "controller.log");
  const pid_t p = spawn(simp, dir / "sim.log");
  const int sim_rc = wait_exit(p);
  // A bridge-mode controller does not know where the robot's program ends: the run is over when the sim is.
  if (sim_rc != 0 || o.bridge) kill(c, SIGTERM);
  const int ctl_rc = wait_exit(c);
  if (!short_socket_dir.empty()) {
    std::error_code ec;
    fs::remove_all(short_socket_dir, ec);
  }
  if (sim_rc != 0 || ctl_rc != 0)
    throw std::runtime_error("over LCM: rectify-sim exit " + std::to_string(sim_rc) + ", rectify-controller exit " +
                             std::to_string(ctl_rc) + " (logs in " + dir.string() + ")");
  sim::RunResult r;
  r.ticks = rectify::read_csv(csv.string());
  r.summary = rectify::summarise(r.ticks);
  return r;
#else
  (void)s, (void)index, (void)o;
  throw std::runtime_error(
      "--lcm: this build has no rectify-sim / rectify-controller (configure with RECTIFY_BUILD_LCM=ON)");
#endif
}

sim::RunResult run_one(const Scenario& s, std::size_t index, const LcmOptions& o,
                       const std::function<void(double)>& progress) {
  if (!o.enabled) return sim::run_in_process(s, progress);
  const auto t_run = std::chrono::steady_clock::now();
  sim::RunResult r = run_over_lcm(s, index, o);
  r.summary.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_run).count();
  return r;
}

}  // namespace rectify::experiment

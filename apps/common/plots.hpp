// The plot scripts of rectify-report and rectify-experiment: where the
// script is and which Python runs it. Plots are optional: when no Python
// with matplotlib is found the tool says so and writes everything else,
// with its exit code unchanged (README.md, "Install").
//
//   script       rectify::data_path(<source-relative path>), e.g. apps/report/plot_report.py:
//                $RECTIFY_DATA_DIR, <exe>/../share/rectify, the source tree
//   interpreter  $RECTIFY_PYTHON if set (taken as given: if it fails, the tool fails);
//                else the first with matplotlib of <venv>/bin/python ($RECTIFY_VENV, else
//                the venv the build was configured with) and python3 on PATH
#pragma once

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <string>
#include <vector>

#include "rectify_scenario/data_path.hpp"

extern char** environ;

namespace rectify::apps::plots {

// Runs args (args[0] looked up on PATH) and waits: its exit status, 127 if it
// could not be started, 128 + the signal that ended it. quiet: output to /dev/null.
inline int run(const std::vector<std::string>& args, bool quiet = false) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (quiet) {
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  }
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) return 127;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return 127;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// The command as one line, for messages.
inline std::string command_text(const std::vector<std::string>& args) {
  std::string s;
  for (const auto& a : args) s += (s.empty() ? "" : " ") + (a.find(' ') == std::string::npos ? a : "'" + a + "'");
  return s;
}

struct Python {
  std::string interpreter;  // empty: none with matplotlib found
  bool from_env = false;    // $RECTIFY_PYTHON
  std::string tried;        // what was looked at and why it was not taken
};

// The interpreter for the plot scripts; build_venv: the venv the build was configured with ("" if none).
inline Python find_python(const std::string& build_venv) {
  Python p;
  if (const char* e = std::getenv("RECTIFY_PYTHON"); e && *e) {
    p.interpreter = e;
    p.from_env = true;
    return p;
  }
  const char* env_venv = std::getenv("RECTIFY_VENV");
  const std::string venv = env_venv && *env_venv ? env_venv : build_venv;
  std::vector<std::string> candidates;
  if (!venv.empty()) candidates.push_back(venv + "/bin/python");
  candidates.push_back("python3");
  const std::string probe = "import importlib.util, sys; sys.exit(importlib.util.find_spec('matplotlib') is None)";
  for (const std::string& c : candidates) {
    const bool on_path = c.find('/') == std::string::npos;
    if (!p.tried.empty()) p.tried += ", ";
    if (!on_path && access(c.c_str(), X_OK) != 0) {
      p.tried += c + " (not there)";
      continue;
    }
    const int rc = run({c, "-c", probe}, true);
    if (rc == 0) {
      p.interpreter = c;
      return p;
    }
    p.tried += (on_path ? c + " on PATH" : c) + (rc == 127 ? " (not found)" : " (no matplotlib)");
  }
  return p;
}

// Where a plot script is: data_path(relative), if there ("": not found).
inline std::string find_script(const std::string& relative) {
  const std::string path = rectify::data_path(relative);
  return access(path.c_str(), R_OK) == 0 ? path : std::string();
}

// For --help: how the script and its Python are found.
inline std::string help_text(const std::string& script) {
  return "Plots: " + script +
         " (found as data files are: $RECTIFY_DATA_DIR, <exe>/../share/rectify,\n"
         "the source tree), run with $RECTIFY_PYTHON if set, else the first Python with matplotlib of\n"
         "$RECTIFY_VENV/bin/python (default: the build's venv) and python3 on PATH. Without one the plots are\n"
         "skipped with a note and everything else is written; the exit code does not change.";
}

}  // namespace rectify::apps::plots

// Command-line conventions shared by every rectify binary: one set of exit
// codes, --version, and CLI11 validators that refuse a bad value at parse
// time, naming the flag and the value, before any run starts. The robot must
// never move on a silently defaulted value, nor fail after an hour's run
// because an output path was unusable.
//
//   namespace cli = rectify::apps::cli;
//   CLI::App app{"..."};
//   cli::setup(app, "rectify-run");                      // --version, exit codes in --help
//   std::optional<double> kp;                            // not given: nullopt, never a sentinel
//   app.add_option("--kp", kp, "...")->check(cli::Finite)->check(cli::InRange(-1, 10, "", true));
//   app.add_option("--csv", csv, "...")->check(cli::WritableOutput);
//   if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;
#pragma once

#include <CLI/CLI.hpp>
#include <rectify/rectify.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

namespace rectify::apps::cli {

// Exit codes of every binary (README.md, "Exit codes").
constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;  // failure while running: an exception, a write that failed
constexpr int kExitUsage = 2;    // usage or configuration error: bad flag or value, unreadable or invalid file
constexpr int kExitNoPeer = 3;   // a peer did not show up in time

inline const char* exit_codes_text() {
  return "Exit codes: 0 success; 1 failure while running (an exception, a write that failed); 2 usage or\n"
         "configuration error (bad flag or value, unreadable or invalid file); 3 a peer did not show up (timeout).";
}

// For the --help of the programs whose defaults are data files (rectify::data_path).
inline const char* data_files_text() {
  return "Data files (the default scenario scenarios/paper.toml; a scenario's or a controller configuration's\n"
         "robot.urdf): a relative path is looked up as $RECTIFY_DATA_DIR/<path> if that variable is set, else\n"
         "<exe>/../share/rectify/<path> if it exists (an installed program), else <source tree>/<path> if it\n"
         "exists (a build tree), else relative to the working directory. A path given with -s/--scenario or\n"
         "--config is taken as given.";
}

// "rectify-run 0.1.0": the library's version is the project's.
inline std::string version_text(const std::string& program) { return program + " " + rectify_version(); }

// --version and the exit codes in the --help footer (after any footer already set).
inline void setup(CLI::App& app, const std::string& program) {
  app.set_version_flag("--version", version_text(program), "print the version and exit");
  const std::string footer = app.get_footer();
  app.footer(footer.empty() ? exit_codes_text() : footer + "\n\n" + exit_codes_text());
}

// Parses the command line. nullopt: go on. Otherwise the exit code to return:
// 0 after --help or --version, kExitUsage for every parse or validation
// error (CLI11's own codes, 105-115, would each mean something else here).
inline std::optional<int> parse_cli(CLI::App& app, int argc, const char* const* argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  return std::nullopt;
}

namespace detail {

// The whole string as a double (strtod accepts "nan" and "inf", as CLI11 does).
inline bool to_double(const std::string& text, double& value) {
  if (text.empty()) return false;
  char* end = nullptr;
  errno = 0;
  value = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size();
}

inline std::string number_text(double v) {
  std::ostringstream os;
  os.precision(10);  // 100000000, not 1e+08
  os << v;
  return os.str();
}

}  // namespace detail

// A finite number. CLI::Range alone lets NaN through: every comparison with it is false.
inline const CLI::Validator Finite(
    [](std::string& input) -> std::string {
      double v = 0.0;
      if (!detail::to_double(input, v)) return "must be a number (got " + input + ")";
      if (!std::isfinite(v)) return "must be a finite number (got " + input + ")";
      return {};
    },
    "FINITE", "Finite");

// A number in [lo, hi] (in (lo, hi] with lo_open), NaN refused; `unit` for the message.
inline CLI::Validator InRange(double lo, double hi, const std::string& unit = "", bool lo_open = false) {
  const std::string rule = std::string(lo_open ? "(" : "[") + detail::number_text(lo) + ", " + detail::number_text(hi) +
                           "]" + (unit.empty() ? "" : " " + unit);
  return CLI::Validator(
      [lo, hi, lo_open, rule](std::string& input) -> std::string {
        double v = 0.0;
        if (!detail::to_double(input, v)) return "must be a number in " + rule + " (got " + input + ")";
        if (!((lo_open ? v > lo : v >= lo) && v <= hi)) return "must be in " + rule + " (got " + input + ")";
        return {};
      },
      "in " + rule, "InRange");
}

// A seed: an integer in [0, 2^64 - 1]. strtoull would take "-5" as 2^64 - 5.
inline const CLI::Validator NonNegativeSeed(
    [](std::string& input) -> std::string {
      const std::string rule = "must be an integer seed >= 0 (got " + input + ")";
      if (input.empty() || input.find_first_not_of("0123456789") != std::string::npos) return rule;
      errno = 0;
      (void)std::strtoull(input.c_str(), nullptr, 10);
      if (errno == ERANGE) return "must be an integer seed below 2^64 (got " + input + ")";
      return {};
    },
    "SEED>=0", "NonNegativeSeed");

// Why `path` cannot be written as an output file ("" if it can): its
// directory must exist and take new files; an existing file must be
// writable and not a directory. Checked before a run, so that the run's
// results are not lost at its end.
inline std::string output_file_problem(const std::string& path) {
  namespace fs = std::filesystem;
  if (path.empty()) return "must be a file path (got an empty one)";
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (fs::exists(st)) {
    if (fs::is_directory(st)) return "must be a file, not a directory (got " + path + ")";
    if (access(path.c_str(), W_OK) != 0) return "cannot write " + path + ": " + std::strerror(errno);
    return {};
  }
  fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) dir = ".";
  const fs::file_status ds = fs::status(dir, ec);
  if (!fs::exists(ds)) return "directory " + dir.string() + " does not exist (got " + path + ")";
  if (!fs::is_directory(ds)) return dir.string() + " is not a directory (got " + path + ")";
  if (access(dir.c_str(), W_OK | X_OK) != 0)
    return "cannot create files in " + dir.string() + ": " + std::strerror(errno) + " (got " + path + ")";
  return {};
}

// Why `path` cannot be used as an output directory that is created if
// missing ("" if it can): the nearest existing ancestor must be a writable
// directory.
inline std::string output_directory_problem(const std::string& path) {
  namespace fs = std::filesystem;
  if (path.empty()) return "must be a directory path (got an empty one)";
  std::error_code ec;
  fs::path p = fs::absolute(path, ec);
  if (ec) return "cannot resolve " + path + ": " + ec.message();
  const fs::file_status st = fs::status(p, ec);
  if (fs::exists(st)) {
    if (!fs::is_directory(st)) return "must be a directory (got " + path + ", which is a file)";
    if (access(p.c_str(), W_OK | X_OK) != 0) return "cannot write in " + path + ": " + std::strerror(errno);
    return {};
  }
  while (p.has_parent_path() && p != p.parent_path() && !fs::exists(fs::status(p, ec))) p = p.parent_path();
  if (!fs::is_directory(fs::status(p, ec))) return p.string() + " is not a directory (got " + path + ")";
  if (access(p.c_str(), W_OK | X_OK) != 0)
    return "cannot create " + path + " in " + p.string() + ": " + std::strerror(errno);
  return {};
}

// Why `path` cannot be read as an input file ("" if it can).
inline std::string input_file_problem(const std::string& path) {
  namespace fs = std::filesystem;
  if (path.empty()) return "must be a file path (got an empty one)";
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) return "no such file (got " + path + ")";
  if (fs::is_directory(st)) return "must be a file, not a directory (got " + path + ")";
  if (!fs::is_regular_file(st)) return "must be a regular file (got " + path + ")";
  if (access(path.c_str(), R_OK) != 0) return "cannot read " + path + ": " + std::strerror(errno);
  return {};
}

// Why `path` cannot name a Unix socket ("" if it can): a socket address holds
// at most 107 bytes, and its directory must exist.
inline std::string socket_path_problem(const std::string& path) {
  namespace fs = std::filesystem;
  constexpr size_t kMaxSocketPath = 107;  // sizeof(sockaddr_un::sun_path) - 1 on Linux
  if (path.empty()) return "must be a socket path (got an empty one)";
  if (path.size() > kMaxSocketPath)
    return "a Unix socket path holds at most " + std::to_string(kMaxSocketPath) + " bytes (got " +
           std::to_string(path.size()) + ": " + path + ")";
  std::error_code ec;
  const fs::path dir = fs::absolute(path, ec).parent_path();
  if (ec || !fs::is_directory(fs::status(dir, ec))) return "no directory " + dir.string() + " (got " + path + ")";
  return {};
}

inline const CLI::Validator SocketPath([](std::string& input) { return socket_path_problem(input); }, "PATH",
                                       "SocketPath");
// --loop-socket of rectify-sim and rectify-controller (common/message_bus.hpp).
inline CLI::Option* add_loop_socket_option(CLI::App& app, std::string& path) {
  return app
      .add_option("--loop-socket", path,
                  "carry the servo loop (joint or robot state, seam offsets, commands, status) over this Unix socket "
                  "as well as LCM, for rectify-sim and rectify-controller on one host: far less delay per message. "
                  "rectify-sim listens on it, rectify-controller connects; give both the same path. LCM still "
                  "carries every message (lcm-spy, lcm-logger); PARAMS stays on LCM")
      ->check(SocketPath);
}

inline const CLI::Validator WritableOutput([](std::string& input) { return output_file_problem(input); },
                                           "FILE(writable)", "WritableOutput");
inline const CLI::Validator WritableDirectory([](std::string& input) { return output_directory_problem(input); },
                                              "DIR(writable)", "WritableDirectory");
inline const CLI::Validator ExistingRegularFile([](std::string& input) { return input_file_problem(input); }, "FILE",
                                                "ExistingRegularFile");

// Closes an output stream and throws if anything written was lost: a full
// disk shows only on flush or close.
inline void close_output(std::ofstream& f, const std::string& path) {
  f.close();
  if (f.fail()) throw std::runtime_error("writing " + path + " failed");
}

}  // namespace rectify::apps::cli

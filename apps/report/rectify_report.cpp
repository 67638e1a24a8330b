// rectify-report: the summary and plots of a run from an lcm-logger log,
// simulated or a real robot's, using the project's message types. The
// numbers come from the same summarise() as the live run, so a log of a
// lockstep run reports exactly what rectify-sim printed. Reading, decoding
// and the summary are in log_report.cpp (also run by fuzz_log_reader).
//
// Exit codes (common/cli.hpp): 0 success; 1 a failure while running
// (writing an output, plotting); 2 usage, or an input that is unreadable or
// holds nothing to report (not an LCM log, no joint states on the channel).
// Malformed messages and a damaged or truncated log are reported, not fatal.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "common/cli.hpp"
#include "common/lcm_app.hpp"
#include "common/plots.hpp"
#include "report/log_report.hpp"

using rectify::apps::Channels;
namespace cli = rectify::apps::cli;

namespace {

// Where the plot script is, relative to the source tree and to <prefix>/share/rectify.
constexpr const char* kPlotScript = "apps/report/plot_report.py";

int run(int argc, char** argv) {
  CLI::App app{
      "rectify-report: summary (RMS and max of the lateral x_E, measured and true) and plots of a run\n"
      "recorded with lcm-logger. Works on a real robot's log too (no SIM_TRUTH: measured only; the\n"
      "robot's ticks from JOINT_STATE or, in bridge mode, ROBOT_STATE). One seam sensor's samples are\n"
      "taken, as rectify-controller follows one; a robot that restarted is summarised stream by stream.\n"
      "Malformed messages are counted per channel and kind, not decoded; a damaged or truncated\n"
      "log is read up to and around the damage."};
  app.footer(
      "A file with no LCM log event, or without joint states on the joint or robot state channel, is an\n"
      "invalid input (exit 2). Malformed messages and a damaged log are reported, not fatal.\n\n" +
      rectify::apps::plots::help_text(kPlotScript) + " A plot script that fails is exit 1.");
  cli::setup(app, "rectify-report");
  std::string log_path, csv, plot, json;
  Channels ch;
  bool no_plot = false;
  app.add_option("log", log_path, "lcm-logger log file")->required()->check(cli::ExistingRegularFile);
  app.add_option("--csv", csv, "write the reconstructed ticks to this CSV (as rectify-run --csv)")
      ->check(cli::WritableOutput);
  app.add_option("--plot", plot, "PNG to write (default: <log>.png)")->check(cli::WritableOutput);
  app.add_option("--summary-json", json, "write the summary as JSON to this file")->check(cli::WritableOutput);
  app.add_flag("--no-plot", no_plot, "do not make the PNG");
  std::string seam_sensor;
  app.add_option("--seam-sensor-id", seam_sensor,
                 "take the seam samples of this sensor_id only (default: the sensor of the first sample with a "
                 "measured axis; the others' are counted and left out)")
      ->check([](const std::string& v) {
        return v.empty() || v.size() > 255 ? "must be 1 to 255 characters (got " + std::to_string(v.size()) + ")"
                                           : std::string();
      });
  ch.add_flags(app);
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;
  if (const std::string why = ch.finish(); !why.empty()) {
    std::fprintf(stderr, "error: %s\n", why.c_str());
    return cli::kExitUsage;
  }

  // The defaults next to the log, checked before the log is read, as the flags were.
  const std::string csv_path = !csv.empty() ? csv : (no_plot ? "" : log_path + ".csv");
  const std::string png = no_plot ? "" : (plot.empty() ? log_path + ".png" : plot);
  for (const std::string& out : {csv_path, png}) {
    if (out.empty()) continue;
    if (const std::string why = cli::output_file_problem(out); !why.empty()) {
      std::fprintf(stderr, "error: %s\n", why.c_str());
      return cli::kExitUsage;
    }
  }

  std::ifstream in(log_path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "error: cannot read %s\n", log_path.c_str());
    return cli::kExitUsage;
  }
  const rectify::report::LogSummary s = rectify::report::analyse_log(in, ch, seam_sensor);
  std::fputs(rectify::report::format_summary(s, log_path, ch).c_str(), stdout);
  if (s.events == 0) {
    std::fprintf(stderr, "error: %s holds no LCM log event (not an lcm-logger log?)\n", log_path.c_str());
    return cli::kExitUsage;
  }
  if (s.records.empty()) {
    std::fprintf(stderr,
                 "error: no valid %s (or %s) messages in %s (wrong channel names? see --ch-joint-state,"
                 " --ch-robot-state)\n",
                 ch.joint_state.c_str(), ch.robot_state.c_str(), log_path.c_str());
    return cli::kExitUsage;
  }
  if (!json.empty()) {
    std::ofstream f(json);
    f << rectify::report::summary_json(s);
    f.close();
    if (f.fail()) {
      std::fprintf(stderr, "error: --summary-json: writing %s failed\n", json.c_str());
      return cli::kExitFailure;
    }
  }
  if (!csv_path.empty()) rectify::write_csv(csv_path, s.records);
  if (!no_plot) {
    namespace plots = rectify::apps::plots;
    const std::string script = plots::find_script(kPlotScript);
    const plots::Python py = script.empty() ? plots::Python{} : plots::find_python(RECTIFY_VENV_DIR);
    if (script.empty() || py.interpreter.empty()) {
      // Plots are optional: say why there is none, write the rest, keep the exit code.
      const std::string why =
          script.empty() ? std::string(kPlotScript) + " not found ($RECTIFY_DATA_DIR, " +
                               "<exe>/../share/rectify, the source tree)"
                         : "no Python with matplotlib (tried " + py.tried + "; set RECTIFY_PYTHON to one that has it)";
      std::printf("  plot: none (%s)\n  ticks CSV: %s\n", script.empty() ? "no plot script" : "no matplotlib",
                  csv_path.c_str());
      std::fprintf(stderr, "rectify-report: note: no plot: %s; the summary and the CSV are written\n", why.c_str());
      return cli::kExitOk;
    }
    std::vector<std::string> cmd{py.interpreter, script, csv_path, png};
    if (!s.have_truth) cmd.push_back("--no-truth");
    std::fflush(stdout);
    if (plots::run(cmd) != 0) {
      std::fprintf(stderr, "error: plotting failed (%s)\n", plots::command_text(cmd).c_str());
      return cli::kExitFailure;
    }
    std::printf("  plot: %s\n  ticks CSV: %s\n", png.c_str(), csv_path.c_str());
  }
  return cli::kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return cli::kExitFailure;
  }
}

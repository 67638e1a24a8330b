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

#include "common/cli.hpp"
#include "common/lcm_app.hpp"
#include "report/log_report.hpp"

using rectify::apps::Channels;
namespace cli = rectify::apps::cli;

namespace {

int run(int argc, char** argv) {
  CLI::App app{"rectify-report: summary (RMS and max of the lateral x_E, measured and true) and plots of a run\n"
               "recorded with lcm-logger. Works on a real robot's log too (no SIM_TRUTH: measured only).\n"
               "Malformed messages are counted per channel and kind, not decoded; a damaged or truncated\n"
               "log is read up to and around the damage."};
  app.footer("A file with no LCM log event, or without joint states on the joint state channel, is an\n"
             "invalid input (exit 2). Malformed messages and a damaged log are reported, not fatal.");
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
  ch.add_flags(app);
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;
  ch.finish();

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
  const rectify::report::LogSummary s = rectify::report::analyse_log(in, ch);
  std::fputs(rectify::report::format_summary(s, log_path, ch).c_str(), stdout);
  if (s.events == 0) {
    std::fprintf(stderr, "error: %s holds no LCM log event (not an lcm-logger log?)\n", log_path.c_str());
    return cli::kExitUsage;
  }
  if (s.records.empty()) {
    std::fprintf(stderr, "error: no valid %s messages in %s (wrong channel names? see --ch-joint-state)\n",
                 ch.joint_state.c_str(), log_path.c_str());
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
    const char* py = std::getenv("RECTIFY_PYTHON");
    const std::string python = py ? py : RECTIFY_VENV_PYTHON;
    const std::string cmd = "'" + python + "' '" + RECTIFY_REPORT_PLOT + "' '" + csv_path + "' '" + png + "'" +
                            (s.have_truth ? "" : " --no-truth");
    std::fflush(stdout);
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "error: plotting failed (%s)\n", cmd.c_str());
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

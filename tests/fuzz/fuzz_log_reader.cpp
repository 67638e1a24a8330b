// fuzz_log_reader: arbitrary bytes as an lcm-logger log through
// rectify-report's reading, checked decoding and summary
// (apps/report/log_report.cpp: analyse_log, format_summary, summary_json).
//
// Findings: a crash or sanitizer report, an out-of-memory (-rss_limit_mb,
// -malloc_limit_mb: nothing may be allocated from a length field in the
// file), and the accounting not adding up: every byte is an event, skipped
// or a truncated tail; refused events are events of the channel.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>

#include "report/log_report.hpp"

namespace {

[[noreturn]] void finding(const char* what) {
  std::fprintf(stderr, "fuzz_log_reader: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  const rectify::apps::Channels ch;
  const rectify::report::LogSummary s = rectify::report::analyse_log(in, ch);
  const std::string text = rectify::report::format_summary(s, "fuzz.lcm", ch);
  const std::string json = rectify::report::summary_json(s);
  if (text.empty() || json.empty()) finding("empty output");

  const int64_t n = static_cast<int64_t>(size);
  constexpr int64_t kSmallestEvent = static_cast<int64_t>(rectify::report::kLogHeaderBytes) + 1;
  if (s.events * kSmallestEvent + s.damage.skipped_bytes + s.damage.truncated_bytes > n)
    finding("events, skipped and truncated bytes add up to more than the file");
  if (s.damage.skipped_bytes < 0 || s.damage.truncated_bytes < 0 || s.damage.bad_headers < 0)
    finding("negative damage counts");
  int64_t events = 0;
  for (const auto& [name, c] : s.channels) {
    if (c.malformed_total() > c.events) finding("more refused than events on a channel");
    events += c.events;
  }
  if (events != s.events) finding("per-channel events do not add up");
  int64_t states = 0;  // accepted on either state channel
  for (const std::string* name : {&ch.joint_state, &ch.robot_state})
    if (const auto c = s.channels.find(*name); c != s.channels.end())
      states += c->second.events - c->second.malformed_total();
  if (static_cast<int64_t>(s.records.size()) > states) finding("more ticks than accepted joint and robot states");
  return 0;
}

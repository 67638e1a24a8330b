// The reading, decoding and summary of rectify-report, apart from its
// command line, so fuzz_log_reader (tests/fuzz) runs exactly this code on
// arbitrary bytes.
//
// The log is read with LogReader, not liblcm's lcm_eventlog_read_next_event:
// that one callocs whatever data length an event header claims (a header
// with 2^31 - 1 overflows `datalen + 1` and the process segfaults; 1.5e9
// reserves 1.5 GB), and stops at the first bad header. LogReader allocates
// only what the caller accepts for the channel, never more than the rest of
// the file, and resynchronises on the next sync word after damage.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <istream>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <rectify/rectify_status_t.hpp>

#include "common/lcm_app.hpp"
#include "common/lcm_wire.hpp"
#include "rectify_records/records.hpp"

namespace rectify::report {

// The LCM log file format: per event a 28-byte header (int32 sync word,
// int64 event number, int64 timestamp, int32 channel length, int32 data
// length, all big-endian), then the channel name, then the data.
inline constexpr uint32_t kLogSyncWord = 0xEDA1DA01u;
inline constexpr size_t kLogHeaderBytes = 28;
// Channel names as LCM allows them (lcm.h LCM_MAX_CHANNEL_NAME_LENGTH = 63).
inline constexpr int32_t kMaxChannelBytes = 63;

struct LogEvent {
  int64_t eventnum = 0;
  int64_t timestamp = 0;
  std::string channel;
  int64_t datalen = 0;        // as the header says
  bool data_read = false;     // false: larger than the caller's limit for the channel, skipped unread
  std::vector<uint8_t> data;  // the bytes when data_read
};

// What was wrong with the file itself (not with the messages in it).
struct LogDamage {
  int64_t bad_headers = 0;      // places where no valid event header was (bad sync word, channel or data length)
  int64_t skipped_bytes = 0;    // bytes skipped there, up to the next sync word
  int64_t truncated_bytes = 0;  // an incomplete last event (a logger stopped mid-write), bytes
  bool any() const { return bad_headers || skipped_bytes || truncated_bytes; }
};

class LogReader {
 public:
  // The most data bytes the caller reads for an event on `channel`; events
  // with more are skipped unread (LogEvent::data_read false).
  using DataLimit = std::function<size_t(const std::string& channel)>;

  LogReader(std::istream& in, DataLimit limit);
  // The next event, or false at the end of the file (damage is in damage()).
  bool next(LogEvent& ev);
  const LogDamage& damage() const { return damage_; }
  int64_t events() const { return events_; }

 private:
  bool read(void* dst, size_t n);
  bool skip(size_t n);
  // From absolute offset `from`: to the next sync word, counting what is skipped.
  // False (at the end of the file) if there is none.
  bool resync(int64_t from);

  std::istream& in_;
  DataLimit limit_;
  int64_t size_ = 0, pos_ = 0;
  int64_t events_ = 0;
  LogDamage damage_;
  std::vector<uint8_t> scan_;  // resync()'s window
};

struct ChannelCount {
  int64_t events = 0;
  rectify::apps::MalformedCounter::PerKind malformed{};  // by WireError
  int64_t malformed_total() const {
    int64_t n = 0;
    for (int64_t v : malformed) n += v;
    return n;
  }
};

struct LogSummary {
  std::map<std::string, ChannelCount> channels;
  LogDamage damage;
  int64_t events = 0;
  std::vector<rectify::TickRecord> records;  // stream by stream, each in tick order
  // Robot streams: the ticks started again (a restart) this many times, plus one.
  int64_t streams = 0;
  double duration_s = 0.0;  // the streams' spans of time, summed
  // The seam sensor whose samples were taken (seam_offset_t.sensor_id): the
  // one asked for, else the first with a measured axis; the other sensors'
  // samples are left out, as rectify-controller refuses them.
  std::string seam_sensor;
  bool seam_sensor_given = false;
  int64_t other_sensor_samples = 0;
  int64_t nonfinite_samples = 0;  // a measured axis not finite: counted invalid
  int64_t stray_states = 0;       // off the stream and not continued by the next state: left out
  bool have_truth = false;
  // What the controller said last: the last STATUS in the log, and when
  // that one stood by (ROBOT_STANDBY: another controller, or something,
  // commanded the robot), the last one of a controller that commanded.
  // Their counters count since that controller started.
  std::optional<rectify::rectify_status_t> controller, commanding_controller;
  int64_t statuses = 0;
  rectify::RunSummary summary;  // of `records` (valid when !records.empty())
  int64_t malformed_total() const {
    int64_t n = 0;
    for (const auto& [name, c] : channels) n += c.malformed_total();
    return n;
  }
};

// Consumes events one by one, as rectify-report and the live run see them.
class LogAnalysis {
 public:
  // `seam_sensor`: the sensor_id whose samples to take (empty: the first
  // with a measured axis).
  explicit LogAnalysis(const rectify::apps::Channels& ch, std::string seam_sensor = {})
      : ch_(ch), seam_sensor_(std::move(seam_sensor)), seam_sensor_given_(!seam_sensor_.empty()) {}
  // Bytes worth reading for an event on `channel`: the largest valid message
  // of its type plus some slack, 0 for channels the report does not use.
  size_t data_limit(const std::string& channel) const;
  void add(const LogEvent& ev);
  LogSummary finish(const LogDamage& damage);

 private:
  struct TickData {
    rectify::TickRecord rec;
    bool have_state = false, have_truth = false, have_command = false;
    std::vector<double> programmed;        // the command's
    std::vector<double> state_programmed;  // ROBOT_STATE's (a stream without commands: a robot's own log)
  };
  void add_seam(const rectify::seam_offset_t& m);
  // A robot state (JOINT_STATE, or ROBOT_STATE with its programmed joints).
  void add_state(int64_t tick, int64_t utime, const std::vector<double>* programmed);
  void record_state(TickData& t, int64_t tick, int64_t utime, const std::vector<double>* programmed);
  // Where the messages of `tick` go: the stream's ticks, or held with a
  // state off the stream until the next state continues it. `create` false:
  // nullptr when there is none yet.
  TickData* tick_data(int64_t tick, bool create = true);
  TickData& held(int64_t tick);
  void refuse(const std::string& channel, rectify::apps::WireError e) {
    ++counts_[channel].malformed[static_cast<size_t>(e)];
  }

  rectify::apps::Channels ch_;
  std::map<std::pair<int64_t, int64_t>, TickData> ticks_;  // by (stream, tick)
  int64_t stream_ = 0, last_state_tick_ = 0;
  bool any_state_ = false;
  // A state off the stream (a robot restarted, a gap, or a stray) and the
  // messages near its tick, until the next state says which.
  std::optional<int64_t> candidate_;
  std::map<int64_t, TickData> held_;
  int64_t stray_states_ = 0;
  // The last seam sample since the previous state (the one the loop uses), and whether its measured axes are finite.
  std::optional<rectify::seam_offset_t> pending_;
  bool pending_finite_ = true;
  std::string seam_sensor_;
  bool seam_sensor_given_ = false;
  int64_t other_sensor_samples_ = 0, nonfinite_samples_ = 0;
  std::map<std::string, ChannelCount> counts_;
  int64_t events_ = 0;
  std::optional<rectify::rectify_status_t> last_status_, last_commanding_;
  int64_t statuses_ = 0;
};

// Reads and analyses a whole log.
LogSummary analyse_log(std::istream& in, const rectify::apps::Channels& ch, const std::string& seam_sensor = {});

// The text rectify-report prints: ticks and duration, events per channel
// with the refused ones by kind, damage to the file, the lateral x_E table.
std::string format_summary(const LogSummary& s, const std::string& log_name, const rectify::apps::Channels& ch);

// The summary JSON of --summary-json.
std::string summary_json(const LogSummary& s);

}  // namespace rectify::report

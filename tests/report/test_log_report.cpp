// apps/report/log_report.cpp: the bounded log reader and the checked
// analysis rectify-report runs. Logs are built here event by event: valid
// runs, malformed messages among them, damaged headers, a truncated tail,
// data lengths liblcm's reader would allocate (or crash) for.
#include <gtest/gtest.h>

#include <climits>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "../lcm/alloc_counter.hpp"
#include "report/log_report.hpp"

namespace {

using rectify::apps::WireError;
using rectify::report::LogSummary;
using Bytes = std::string;  // a log in memory

void put_be(Bytes& b, uint64_t v, size_t w) {
  for (size_t i = 0; i < w; ++i) b += static_cast<char>(static_cast<uint8_t>(v >> (8 * (w - 1 - i))));
}

Bytes event(int64_t num, const std::string& channel, const Bytes& data, int64_t datalen = -1,
            uint32_t sync = rectify::report::kLogSyncWord) {
  Bytes b;
  put_be(b, sync, 4);
  put_be(b, static_cast<uint64_t>(num), 8);
  put_be(b, static_cast<uint64_t>(1700000000000000 + num), 8);
  put_be(b, channel.size(), 4);
  put_be(b, static_cast<uint64_t>(datalen < 0 ? static_cast<int64_t>(data.size()) : datalen), 4);
  return b + channel + data;
}

template <class T>
Bytes encode(const T& m) {
  Bytes b(static_cast<size_t>(m.getEncodedSize()), '\0');
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

// A small run: per tick a state, a command, the truth and a status; a seam
// sample every 5 ticks; the program moves from tick 2 on.
struct LogRun {
  std::vector<Bytes> events;
  Bytes log() const {
    Bytes all;
    for (const Bytes& e : events) all += e;
    return all;
  }
};

LogRun make_run(int ticks) {
  LogRun r;
  int64_t num = 0;
  for (int t = 0; t < ticks; ++t) {
    const int64_t utime = 1000000 + t * 4000;
    if (t % 5 == 0) {
      rectify::seam_offset_t s{};
      s.utime = utime - 120000;
      s.seq = t / 5;
      s.offset[1] = 0.0001 * (t % 3);
      s.valid_mask = rectify::seam_offset_t::AXIS_Y | rectify::seam_offset_t::AXIS_Z;
      s.sensor_id = "sim-laser0";
      r.events.push_back(event(num++, "RECTIFY_SEAM_OFFSET", encode(s)));
    }
    rectify::joint_state_t js{};
    js.utime = utime;
    js.tick = t;
    js.n = 6;
    for (int j = 0; j < 6; ++j) js.names.push_back("joint_" + std::to_string(j + 1));
    js.position.assign(6, 0.1 * t);
    js.velocity.assign(6, 0.0);
    js.seq = t;
    r.events.push_back(event(num++, "RECTIFY_JOINT_STATE", encode(js)));
    rectify::joint_command_t jc{};
    jc.utime = utime;
    jc.tick = t;
    jc.n = 6;
    jc.programmed.assign(6, t < 2 ? 0.0 : 0.01 * t);
    jc.commanded = jc.programmed;
    jc.correction.assign(6, 0.0);
    jc.seq = t;
    r.events.push_back(event(num++, "RECTIFY_JOINT_COMMAND", encode(jc)));
    rectify::sim_truth_t tr{};
    tr.utime = utime;
    tr.tick = t;
    tr.true_error[1] = 0.0002;
    tr.path_distance = 0.001 * t;
    r.events.push_back(event(num++, "RECTIFY_SIM_TRUTH", encode(tr)));
    rectify::rectify_status_t st{};
    st.utime = utime;
    st.tick = t;
    st.last_error = "";
    r.events.push_back(event(num++, "RECTIFY_STATUS", encode(st)));
  }
  return r;
}

LogSummary analyse(const Bytes& log) {
  std::istringstream in(log);
  return rectify::report::analyse_log(in, rectify::apps::Channels{});
}

TEST(LogReport, ReadsAValidRun) {
  const LogSummary s = analyse(make_run(50).log());
  EXPECT_EQ(s.records.size(), 50u);
  EXPECT_EQ(s.events, 50 * 4 + 10);
  EXPECT_EQ(s.malformed_total(), 0);
  EXPECT_FALSE(s.damage.any());
  EXPECT_TRUE(s.have_truth);
  EXPECT_EQ(s.summary.ticks_moving, 48);  // the programmed joints change at every tick from tick 2 on
  EXPECT_NEAR(s.summary.rms_true_mm, 0.2, 1e-12);
  const std::string text = rectify::report::format_summary(s, "run.lcm", rectify::apps::Channels{});
  EXPECT_NE(text.find("50 ticks"), std::string::npos) << text;
  EXPECT_EQ(text.find("refused"), std::string::npos) << text;
}

// Two controllers: the status of the one standing by (its last answered step, on the robot's current
// tick) is not the tick's.
TEST(LogReport, AStatusOfAControllerStandingByIsNotTheTicks) {
  LogRun r = make_run(20);
  rectify::rectify_status_t standby{};
  standby.tick = 10;
  standby.utime = 1000000 + 10 * 4000;
  standby.state = rectify::rectify_status_t::STATE_KINEMATICS_FAULT;
  standby.task_correction[1] = 0.005;
  standby.robot_link = rectify::rectify_status_t::ROBOT_STANDBY;
  standby.last_error = "another controller commands this robot";
  r.events.push_back(event(999, "RECTIFY_STATUS", encode(standby)));
  const LogSummary s = analyse(r.log());
  ASSERT_EQ(s.records.size(), 20u);
  EXPECT_EQ(s.records[10].state, 0);
  EXPECT_EQ(s.records[10].correction_y_m, 0.0);
}

// A joint_state_t that claims n joints in 28 bytes.
Bytes joint_state_claiming(int64_t n) {
  Bytes b;
  put_be(b, static_cast<uint64_t>(rectify::joint_state_t::getHash()), 8);
  put_be(b, 1, 8);
  put_be(b, 999, 8);
  put_be(b, static_cast<uint64_t>(n), 4);
  return b;
}

TEST(LogReport, CountsMalformedMessagesInsteadOfAborting) {
  LogRun r = make_run(30);
  // What used to end rectify-report: n <= 0, INT_MIN, 5e7, a status string length 0.
  r.events.insert(r.events.begin() + 10, event(900, "RECTIFY_JOINT_STATE", joint_state_claiming(-1)));
  r.events.insert(r.events.begin() + 20, event(901, "RECTIFY_JOINT_STATE", joint_state_claiming(INT_MIN)));
  r.events.insert(r.events.begin() + 30, event(902, "RECTIFY_JOINT_STATE", joint_state_claiming(50000000)));
  Bytes status = encode(rectify::rectify_status_t{});
  // last_error is followed by last_error_utime and six counters (8 + 6 * 8 bytes), robot_link (1),
  // five counters (the three real-time ones, foreign_commands, rejected_other_sensor: 5 * 8), the seam
  // model's flags and four counters (4 + 4 * 8) and the tick period and its count (8 + 8); its length
  // field is 4 before its 1 byte.
  const size_t len_at = status.size() - (8 + 6 * 8 + 1 + 5 * 8 + 4 + 4 * 8 + 8 + 8) - 1 - 4;
  status[len_at + 3] = 0;  // length 1 -> 0
  r.events.insert(r.events.begin() + 40, event(903, "RECTIFY_STATUS", status));
  Bytes cmd = encode(rectify::joint_command_t{});
  cmd[8 + 16 + 0] = '\xff', cmd[8 + 16 + 1] = '\xff', cmd[8 + 16 + 2] = '\xff', cmd[8 + 16 + 3] = '\xff';  // n = -1
  r.events.insert(r.events.begin() + 50, event(904, "RECTIFY_JOINT_COMMAND", cmd));
  r.events.insert(r.events.begin() + 60, event(905, "RECTIFY_SIM_TRUTH", encode(rectify::sim_truth_t{}) + "x"));
  r.events.insert(r.events.begin() + 70, event(906, "RECTIFY_SEAM_OFFSET", encode(rectify::joint_state_t{})));

  const size_t before = rectify::test::allocated_bytes();
  const LogSummary s = analyse(r.log());
  EXPECT_LT(rectify::test::allocated_bytes() - before, 4u << 20) << "allocated from a length field";
  EXPECT_EQ(s.records.size(), 30u);
  EXPECT_EQ(s.malformed_total(), 7);
  const auto& js = s.channels.at("RECTIFY_JOINT_STATE");
  EXPECT_EQ(js.events, 33);
  EXPECT_EQ(js.malformed[static_cast<size_t>(WireError::kLengthField)], 3);
  EXPECT_EQ(s.channels.at("RECTIFY_STATUS").malformed[static_cast<size_t>(WireError::kStringLength)], 1);
  EXPECT_EQ(s.channels.at("RECTIFY_JOINT_COMMAND").malformed[static_cast<size_t>(WireError::kLengthField)], 1);
  EXPECT_EQ(s.channels.at("RECTIFY_SIM_TRUTH").malformed[static_cast<size_t>(WireError::kTrailingBytes)], 1);
  EXPECT_EQ(s.channels.at("RECTIFY_SEAM_OFFSET").malformed[static_cast<size_t>(WireError::kFingerprint)], 1);
  const std::string text = rectify::report::format_summary(s, "run.lcm", rectify::apps::Channels{});
  EXPECT_NE(text.find("7 of 133 events refused as malformed"), std::string::npos) << text;
  EXPECT_NE(text.find("(3 refused: 3 length_field)"), std::string::npos) << text;
  EXPECT_NE(text.find("30 ticks"), std::string::npos) << text;
  // The refused ones change nothing: the same summary as the clean log.
  const LogSummary clean = analyse(make_run(30).log());
  EXPECT_EQ(rectify::summary_json(s.summary), rectify::summary_json(clean.summary));
}

TEST(LogReport, HugeDataLengthsAreNotAllocated) {
  for (int64_t len : {static_cast<int64_t>(INT_MAX), int64_t{1500000000}, int64_t{1} << 20}) {
    SCOPED_TRACE(len);
    LogRun r = make_run(10);
    // Valid events, then one whose header claims `len` bytes that are not there.
    const Bytes log = r.log() + event(77, "RECTIFY_JOINT_STATE", "abc", len);
    const size_t before = rectify::test::allocated_bytes();
    const LogSummary s = analyse(log);
    EXPECT_LT(rectify::test::allocated_bytes() - before, 2u << 20);
    EXPECT_EQ(s.records.size(), 10u);
    EXPECT_EQ(s.damage.truncated_bytes, static_cast<int64_t>(rectify::report::kLogHeaderBytes + 19 + 3));
  }
  // A complete event larger than any joint state is skipped unread and refused.
  LogRun r = make_run(10);
  const Bytes big(100000, 'x');
  const LogSummary s = analyse(r.log() + event(78, "RECTIFY_JOINT_STATE", big) + make_run(1).log());
  EXPECT_EQ(s.channels.at("RECTIFY_JOINT_STATE").malformed[static_cast<size_t>(WireError::kTooLarge)], 1);
  EXPECT_FALSE(s.damage.any());
  // Other channels may be as large as they like (a camera's, say): skipped, not refused.
  const LogSummary o = analyse(r.log() + event(79, "CAMERA", big));
  EXPECT_EQ(o.malformed_total(), 0);
  EXPECT_EQ(o.channels.at("CAMERA").events, 1);
}

TEST(LogReport, ResynchronisesAfterADamagedHeader) {
  LogRun r = make_run(20);
  Bytes log;
  for (size_t i = 0; i < r.events.size(); ++i) {
    Bytes e = r.events[i];
    if (i == 7) e[0] = 'X';       // sync word
    if (i == 15) e[20] = '\x7f';  // channel length 2^31-ish
    if (i == 25) e[24] = '\x80';  // negative data length
    if (i == 35) e[24] = '\x10';  // data length past the end... of a later event
    log += e;
  }
  const LogSummary s = analyse(log);
  EXPECT_EQ(s.damage.bad_headers, 4);
  EXPECT_GT(s.damage.skipped_bytes, 0);
  EXPECT_EQ(s.damage.truncated_bytes, 0);
  EXPECT_EQ(s.events, static_cast<int64_t>(r.events.size()) - 4);
  EXPECT_GE(s.records.size(), 16u);
  const std::string text = rectify::report::format_summary(s, "damaged.lcm", rectify::apps::Channels{});
  EXPECT_NE(text.find("log damaged: 4 bad event header(s)"), std::string::npos) << text;
}

TEST(LogReport, ReadsUpToATruncatedTail) {
  const Bytes full = make_run(20).log();
  for (size_t cut : {size_t{1}, size_t{10}, size_t{27}, size_t{28}, size_t{100}}) {
    SCOPED_TRACE(cut);
    const LogSummary s = analyse(full.substr(0, full.size() - cut));
    EXPECT_EQ(s.damage.bad_headers, 0);
    EXPECT_GT(s.damage.truncated_bytes, 0);
    EXPECT_GE(s.records.size(), 19u);
    EXPECT_NE(rectify::report::format_summary(s, "cut.lcm", rectify::apps::Channels{}).find("log truncated"),
              std::string::npos);
  }
}

TEST(LogReport, GarbageIsNoLog) {
  const LogSummary s = analyse(Bytes(5000, '\x5a'));
  EXPECT_EQ(s.events, 0);
  EXPECT_TRUE(s.records.empty());
  EXPECT_EQ(s.damage.bad_headers, 1);
  EXPECT_EQ(s.damage.skipped_bytes, 5000);
  EXPECT_EQ(analyse("").events, 0);
  // The summary of nothing still formats.
  EXPECT_NE(rectify::report::format_summary(s, "x", rectify::apps::Channels{}).find("0 ticks"), std::string::npos);
  EXPECT_NE(rectify::report::summary_json(s).find("\"ticks\": 0"), std::string::npos);
}

// What fuzz_log_reader checks, on its checked-in corpus (seeds and regression-* inputs).
TEST(LogReport, FuzzCorpusInputs) {
  const std::filesystem::path dir = std::filesystem::path(RECTIFY_FUZZ_CORPUS) / "fuzz_log_reader";
  size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    SCOPED_TRACE(entry.path().filename().string());
    std::ifstream f(entry.path(), std::ios::binary);
    const Bytes log((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const LogSummary s = analyse(log);
    EXPECT_LE(s.events * 29 + s.damage.skipped_bytes + s.damage.truncated_bytes, static_cast<int64_t>(log.size()));
    EXPECT_LE(s.malformed_total(), s.events);
    EXPECT_FALSE(rectify::report::format_summary(s, "corpus", rectify::apps::Channels{}).empty());
    ++files;
  }
  EXPECT_GE(files, 3u);
  // The run with malformed messages, a damaged header and a cut tail.
  std::ifstream f(dir / "run-malformed-damaged-truncated.lcm", std::ios::binary);
  const LogSummary s = analyse(Bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>()));
  EXPECT_EQ(s.malformed_total(), 2);
  EXPECT_EQ(s.damage.bad_headers, 1);
  EXPECT_GT(s.damage.truncated_bytes, 0);
  EXPECT_GT(s.records.size(), 20u);
}

TEST(LogReport, ChannelNamesArePrintedSafely) {
  LogRun r = make_run(3);
  const LogSummary s = analyse(r.log() + event(5, std::string("EVIL\n\x1b[2J"), "x"));
  const std::string text = rectify::report::format_summary(s, "x", rectify::apps::Channels{});
  EXPECT_NE(text.find("EVIL\\x0a\\x1b[2J"), std::string::npos) << text;
}

}  // namespace

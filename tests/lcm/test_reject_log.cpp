// RejectLog (apps/common/reject_log.hpp) with an injected clock and sink: at
// most one line per reason per second, the first at once, later ones with
// the count since the previous line; counts() exact throughout.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/reject_log.hpp"
#include "common/tracking_state_log.hpp"

namespace {

using rectify::apps::RejectLog;

struct Fixture {
  int64_t now = 0;
  std::vector<std::string> lines;
  RejectLog log{"node", [this] { return now; }, [this](const std::string& l) { lines.push_back(l); }};
};

TEST(RejectLog, FirstRejectionOfEachReasonIsLoggedAtOnce) {
  Fixture f;
  f.log.reject("stale", "tick 3 after tick 4");
  ASSERT_EQ(f.lines.size(), 1u);
  EXPECT_EQ(f.lines[0], "node: rejected message (stale, #1): tick 3 after tick 4\n");
  f.log.reject("wrong_length", "n = 5");
  ASSERT_EQ(f.lines.size(), 2u);
  EXPECT_EQ(f.lines[1], "node: rejected message (wrong_length, #1): n = 5\n");
}

TEST(RejectLog, AtMostOneLinePerReasonPerSecond) {
  Fixture f;
  for (int i = 0; i < 1000; ++i) {
    f.now = i * 999;  // ~1 ms apart: 1000 within 0.999 s
    f.log.reject("nonfinite", "x");
  }
  EXPECT_EQ(f.lines.size(), 1u);
  EXPECT_EQ(f.log.count("nonfinite"), 1000);
  f.now = 1000000;  // one second after the first line
  f.log.reject("nonfinite", "later");
  ASSERT_EQ(f.lines.size(), 2u);
  EXPECT_EQ(f.lines[1], "node: rejected message (nonfinite, #1001, 1000 since the last line): later\n");
}

TEST(RejectLog, AFloodPrintsAHandfulOfLines) {
  Fixture f;
  // 50 000 packets over 5 s, two reasons.
  for (int i = 0; i < 50000; ++i) {
    f.now = i * 100;
    f.log.reject(i % 2 ? "a" : "b", "detail");
  }
  EXPECT_EQ(f.log.count("a") + f.log.count("b"), 50000);
  EXPECT_EQ(f.lines.size(), 10u);  // per reason: at 0, 1, 2, 3, 4 s
  EXPECT_EQ(f.log.lines(), 10);
  // The tail since the last line comes out on flush (and in the destructor).
  f.log.flush();
  ASSERT_EQ(f.lines.size(), 12u);
  EXPECT_NE(f.lines.back().find("since the last line"), std::string::npos);
  f.log.flush();
  EXPECT_EQ(f.lines.size(), 12u) << "nothing new to report";
}

TEST(RejectLog, SinceTheLastLineCountsAreExact) {
  Fixture f;
  long reported = 0;
  for (int i = 0; i < 10000; ++i) {
    f.now = i * 1234;
    f.log.reject("r", "d");
  }
  f.log.flush();
  for (const std::string& l : f.lines) {
    const size_t comma = l.find(", ", l.find('#'));
    if (comma == std::string::npos || l.find("since the last line") == std::string::npos) {
      ++reported;  // the first line
      continue;
    }
    reported += std::stol(l.substr(comma + 2));
  }
  EXPECT_EQ(reported, 10000);
  EXPECT_EQ(f.log.count("r"), 10000);
}

TEST(RejectLog, DestructorFlushes) {
  std::vector<std::string> lines;
  {
    int64_t now = 0;
    RejectLog log(
        "node", [&now] { return now; }, [&lines](const std::string& l) { lines.push_back(l); });
    log.reject("r", "1");
    log.reject("r", "2");
    log.reject("r", "3");
  }
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[1], "node: rejected message (r, #3, 2 since the last line)\n");
}

TEST(RejectLog, DefaultsStillWork) {
  // The interface the nodes use: RejectLog(who), reject, count, counts.
  testing::internal::CaptureStderr();
  {
    RejectLog log("rectify-test");
    log.reject("params", "mode 1 is not the configured mode 0");
    log.reject("params", "again");
    EXPECT_EQ(log.count("params"), 2);
    EXPECT_EQ(log.count("other"), 0);
    EXPECT_EQ(log.counts().size(), 1u);
  }
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("rectify-test: rejected message (params, #1): mode 1 is not the configured mode 0\n"),
            std::string::npos);
  EXPECT_NE(err.find("(params, #2, 1 since the last line)"), std::string::npos);
}

}  // namespace

// TrackingStateLog (apps/common/tracking_state_log.hpp): each change of the
// tracking state a line, a burst of ten, then one a second with the changes
// in between counted and the state they led to written; flush() writes it at
// exit.
namespace {

using rectify::apps::TrackingStateLog;

struct StateFixture {
  int64_t now = 0;
  std::vector<std::string> lines;
  TrackingStateLog log{"ctl", [this] { return now; }, [this](const std::string& l) { lines.push_back(l); }};
};

TEST(TrackingStateLog, EachChangeIsALineAndTheFirstStateNone) {
  StateFixture f;
  f.log.note(0, "WAITING", 0, -1);
  f.log.note(0, "WAITING", 1, -1);
  EXPECT_TRUE(f.lines.empty());
  f.log.note(1, "TRACKING", 30, 120000);
  f.log.note(1, "TRACKING", 31, 124000);
  f.log.note(2, "STALE", 1066, 304000);
  ASSERT_EQ(f.lines.size(), 2u);
  EXPECT_EQ(f.lines[0], "ctl: tracking state WAITING -> TRACKING at tick 30 (sensor age 120 ms)\n");
  EXPECT_EQ(f.lines[1], "ctl: tracking state TRACKING -> STALE at tick 1066 (sensor age 304 ms)\n");
  f.log.note(0, "WAITING", 1502, -1);
  EXPECT_EQ(f.lines.back(), "ctl: tracking state STALE -> WAITING at tick 1502 (no sample yet)\n");
}

TEST(TrackingStateLog, AFlappingStateIsABurstThenALineASecond) {
  StateFixture f;
  f.log.note(1, "TRACKING", 0, 0);
  for (int k = 1; k <= 1000; ++k) {  // a change every tick, 4 ms apart: 4 s
    f.now = k * 4000;
    f.log.note(k % 2 ? 2 : 1, k % 2 ? "STALE" : "TRACKING", k, 300000);
  }
  // Ten at once, then about one a second over the 4 s.
  EXPECT_GE(f.lines.size(), 13u);
  EXPECT_LE(f.lines.size(), 15u);
  EXPECT_EQ(f.lines[9], "ctl: tracking state STALE -> TRACKING at tick 10 (sensor age 300 ms)\n");
  EXPECT_NE(f.lines[10].find("changes since the last line"), std::string::npos) << f.lines[10];
  // At exit, the state the last changes led to (tick 1000: TRACKING).
  f.log.flush();
  EXPECT_NE(f.lines.back().find("tracking state TRACKING at tick 1000"), std::string::npos) << f.lines.back();
  const size_t n = f.lines.size();
  f.log.flush();  // nothing more to say
  EXPECT_EQ(f.lines.size(), n);
}

TEST(TrackingStateLog, TheStateAChangeLedToIsWrittenWhenALineIsDue) {
  StateFixture f;
  f.log.note(1, "TRACKING", 0, 0);
  for (int k = 1; k <= 12; ++k) f.log.note(k % 2 ? 2 : 1, k % 2 ? "STALE" : "TRACKING", k, 0);  // at t = 0
  ASSERT_EQ(f.lines.size(), 10u);
  f.now = 2000000;  // no change, but the last two are owed a line
  f.log.note(1, "TRACKING", 500, 5000);
  ASSERT_EQ(f.lines.size(), 11u);
  EXPECT_EQ(f.lines.back(),
            "ctl: tracking state TRACKING at tick 500 (sensor age 5 ms; 2 changes since the last line)\n");
}

}  // namespace

// RejectLog (apps/common/reject_log.hpp) with an injected clock and sink: at
// most one line per reason per second, the first at once, later ones with
// the count since the previous line; counts() exact throughout.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/reject_log.hpp"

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

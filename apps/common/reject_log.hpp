// Counting and rate-limited logging of refused messages, for the LCM
// processes. A flood of bad packets must not turn into a flood of stderr
// lines (which costs more than the packets and buries everything else), yet
// the first one of each kind should show at once.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <string>
#include <utility>

namespace rectify::apps {

// Counts rejections per reason. Logs at most one line per reason per
// interval (1 s): the first rejection of a reason immediately, later ones as
// one line with the count since the previous line, written when a rejection
// arrives after the interval has passed (or by flush(), which the destructor
// calls, so the tail of a flood is not lost).
class RejectLog {
 public:
  // Monotonic time in microseconds.
  using Clock = std::function<int64_t()>;
  // Receives each complete line (with its newline).
  using Sink = std::function<void(const std::string&)>;

  explicit RejectLog(const char* who, Clock now_us = {}, Sink sink = {}, int64_t interval_us = 1000000)
      : who_(who ? who : ""),
        now_us_(now_us ? std::move(now_us) : Clock(&steady_now_us)),
        sink_(sink ? std::move(sink) : Sink(&to_stderr)),
        interval_us_(interval_us) {}
  ~RejectLog() { flush(); }
  RejectLog(const RejectLog&) = delete;
  RejectLog& operator=(const RejectLog&) = delete;

  void reject(const std::string& reason, const std::string& detail) {
    const long n = ++counts_[reason];
    Pending& p = pending_[reason];
    const int64_t now = now_us_();
    if (p.logged && now - p.last_line_us < interval_us_) {
      ++p.since_line;
      return;
    }
    if (!p.logged)
      emit("(" + reason + ", #" + std::to_string(n) + "): " + detail);
    else
      emit("(" + reason + ", #" + std::to_string(n) + ", " + std::to_string(p.since_line + 1) +
           " since the last line): " + detail);
    p.logged = true;
    p.last_line_us = now;
    p.since_line = 0;
  }

  // Writes a line for every reason with rejections not yet reported.
  void flush() {
    for (auto& [reason, p] : pending_) {
      if (p.since_line == 0) continue;
      emit("(" + reason + ", #" + std::to_string(counts_[reason]) + ", " + std::to_string(p.since_line) +
           " since the last line)");
      p.last_line_us = now_us_();
      p.since_line = 0;
    }
  }

  long count(const std::string& reason) const {
    auto it = counts_.find(reason);
    return it == counts_.end() ? 0 : it->second;
  }
  const std::map<std::string, long>& counts() const { return counts_; }
  // Lines written so far (for tests and for a process's own summary).
  long lines() const { return lines_; }

  static int64_t steady_now_us() {
    return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
  }

 private:
  struct Pending {
    bool logged = false;
    int64_t last_line_us = 0;
    long since_line = 0;  // rejections since the last line, not yet reported
  };

  void emit(const std::string& text) {
    ++lines_;
    sink_(who_ + ": rejected message " + text + "\n");
  }
  static void to_stderr(const std::string& line) { std::fputs(line.c_str(), stderr); }

  std::string who_;
  Clock now_us_;
  Sink sink_;
  int64_t interval_us_;
  std::map<std::string, long> counts_;
  std::map<std::string, Pending> pending_;
  long lines_ = 0;
};

}  // namespace rectify::apps

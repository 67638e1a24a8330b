// The controller's tracking state changes on stderr, where an operator
// watching the process sees tracking start, end or come back (STATUS carries
// every tick's state). A burst of up to `burst` lines, then one a second: the
// changes in between are counted, and the state they led to is written when
// a line is due again, or by flush() (at exit).
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <string>
#include <utility>

#include "common/reject_log.hpp"

namespace rectify::apps {

class TrackingStateLog {
 public:
  using Clock = RejectLog::Clock;
  using Sink = RejectLog::Sink;

  explicit TrackingStateLog(std::string who, Clock now_us = {}, Sink sink = {}, double burst = 10.0)
      : who_(std::move(who)),
        now_us_(now_us ? std::move(now_us) : Clock(&RejectLog::steady_now_us)),
        sink_(sink ? std::move(sink) : Sink([](const std::string& l) { std::fputs(l.c_str(), stderr); })),
        burst_(burst),
        due_(burst),
        last_us_(now_us_()) {}

  // The state of one step: `state` compared, `name` (a static string) written;
  // the sensor age in microseconds (< 0: no sample yet). The first call sets
  // the state without a line.
  void note(int state, const char* name, int64_t tick, int64_t sensor_age_us) {
    const bool changed = have_ && state != state_;
    const char* from = name_;
    have_ = true;
    state_ = state;
    name_ = name;
    tick_ = tick;
    age_us_ = sensor_age_us;
    if (!changed && unshown_ == 0) return;
    const int64_t now = now_us_();
    due_ = std::min(burst_, due_ + static_cast<double>(now - last_us_) * 1e-6);
    last_us_ = now;
    if (due_ < 1.0) {
      if (changed) ++unshown_;
      return;
    }
    due_ -= 1.0;
    if (changed && unshown_ == 0) {
      emit(std::string("tracking state ") + from + " -> " + name + " at tick " + std::to_string(tick) + " (" +
           age_text() + ")");
      return;
    }
    unshown_ += changed ? 1 : 0;
    flush();
  }

  // The state the changes not yet written led to, if any.
  void flush() {
    if (unshown_ == 0) return;
    emit(std::string("tracking state ") + name_ + " at tick " + std::to_string(tick_) + " (" + age_text() + "; " +
         std::to_string(unshown_) + " changes since the last line)");
    unshown_ = 0;
  }

  long lines() const { return lines_; }

 private:
  std::string age_text() const {
    if (age_us_ < 0) return "no sample yet";
    char text[48];
    std::snprintf(text, sizeof text, "sensor age %.0f ms", static_cast<double>(age_us_) * 1e-3);
    return text;
  }
  void emit(const std::string& text) {
    ++lines_;
    sink_(who_ + ": " + text + "\n");
  }

  std::string who_;
  Clock now_us_;
  Sink sink_;
  double burst_, due_;
  int64_t last_us_;
  bool have_ = false;
  int state_ = 0;
  const char* name_ = "";
  int64_t tick_ = 0, age_us_ = -1;
  long unshown_ = 0;
  long lines_ = 0;
};

}  // namespace rectify::apps

// Which joint states come from the robot. The controller answers joint
// states with commands, so a stray or forged state must never be answered as
// if it were the robot's: RobotLink locks onto one stream of states (ticks
// +1 per servo period, time stamps that agree with the ticks, joints that
// move no faster than the robot can) and judges every state against it.
//
// A state that does not continue the locked stream is rejected, but kept as
// a candidate: when `confirm_states` states in a row continue the candidate
// and none the locked stream (the robot restarted, or this process was
// paused and the stream moved on), the candidate becomes the stream and the
// caller is told to take the robot over afresh. A single stray state, or a
// forger interleaving its own states with the robot's, never wins: every
// state of the robot continues the lock and resets the candidate. The first
// lock needs the same confirmation, so the first state heard is not
// trusted on its own either.
//
// Pure logic: no clock, no I/O, no allocation after construction.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace rectify::control {

struct RobotLinkConfig {
  int64_t servo_period_us = 4000;
  // A state may skip this many ticks (lost packets) and still continue the stream.
  int64_t max_tick_skip = 25;
  // |(utime - last utime) - (tick - last tick) * period| allowed: this plus
  // 1 % of the elapsed ticks' time (clock jitter and drift).
  int64_t utime_tolerance_us = 2000;
  // Consecutive states that must continue a new stream before it is taken.
  int confirm_states = 2;
  // Per joint, rad/s (the robot's own limits); a state whose joints moved
  // faster since the last one is not the robot's. Empty: not checked.
  std::vector<double> max_joint_speed_rad_s;
  // Slack on the joint speed check, rad (encoder noise).
  double joint_slack_rad = 1e-4;
};

enum class LinkVerdict {
  kAccept,     // continues the locked stream: answer it
  kRepeat,     // the last accepted state again (a re-publish): answer it the same way again
  kNewStream,  // a new stream is locked and this is its latest state: take the robot over, then answer
  kWaiting,    // no stream yet; this state is a candidate
  kRejected,   // not the locked stream's, or a negative tick (why() says how); not answered
};

class RobotLink {
 public:
  static constexpr int kMaxJoints = 12;
  explicit RobotLink(RobotLinkConfig config);

  // Judges one joint state (joints already checked finite and of the right count).
  LinkVerdict offer(int64_t tick, int64_t utime, const double* q, int n);
  bool locked() const { return locked_; }
  // The latest accepted state's tick (-1 before a lock).
  int64_t tick() const { return locked_ ? last_.tick : -1; }
  // Forget the stream (e.g. its robot could not be taken over): the next
  // states must confirm a stream again.
  void unlock();
  // Why the last kRejected state was refused (a static string), for a log line.
  const char* why() const { return why_; }
  int64_t rejected() const { return rejected_; }

 private:
  struct Point {
    int64_t tick = 0, utime = 0;
    int n = 0;
    std::array<double, kMaxJoints> q{};
  };
  // Empty when `to` continues `from`, else the reason it does not.
  const char* discontinuity(const Point& from, int64_t tick, int64_t utime, const double* q, int n) const;
  static Point point(int64_t tick, int64_t utime, const double* q, int n);

  RobotLinkConfig cfg_;
  bool locked_ = false;
  Point last_;
  bool have_candidate_ = false;
  int candidate_count_ = 0;
  Point candidate_;
  const char* why_ = "";
  int64_t rejected_ = 0;
};

}  // namespace rectify::control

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

// Whether the locked robot follows the commands it is sent. A robot whose
// commands are lost on the way while its states still come, or that left its
// external guidance, stands still while the commands run on with the
// program, and would jump to them when it follows again. A robot that
// follows moves while it lags (a slow robot catching up may lag far behind),
// and stands still only within its delay after the commands start to move,
// while they get at most that delay's worth of per-step bounds ahead. So it
// is not following when its tool is further than `bound_m` from where the
// last command sent would put it and it has stood still (its tool moved less
// than `still_step_m` from each state to the next) for `still_ticks` states.
struct FollowingConfig {
  double bound_m = 0.0;  // 0: never judged
  double still_step_m = 1e-5;
  int still_ticks = 11;
};

class FollowingWatchdog {
 public:
  explicit FollowingWatchdog(FollowingConfig config) : cfg_(config) {}
  // One accepted state: the tool point of its measured joints and of the
  // last command sent (m, one frame). true: the robot is not following.
  bool offer(const double tool_measured[3], const double tool_commanded[3]);
  // A new stream or a new take-over: the robot's motion so far is forgotten.
  void reset() { have_last_ = false, still_ = 0; }
  double error_m() const { return error_m_; }          // of the last offer
  double max_error_m() const { return max_error_m_; }  // of every offer
  const FollowingConfig& config() const { return cfg_; }

 private:
  FollowingConfig cfg_;
  bool have_last_ = false;
  std::array<double, 3> last_{};
  int still_ = 0;
  double error_m_ = 0.0, max_error_m_ = 0.0;
};

}  // namespace rectify::control

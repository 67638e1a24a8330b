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
// trusted on its own either. A copy of a state (a datagram duplicated by the
// network or a relay) is not a second state: the same state again confirms
// only when received `repeat_confirm_gap_us` or more after it, as from a
// lockstep robot re-sending the state it waits on. (A forger that spaces its
// copies, or sends two ticks in a row, still is: LCM has no sender identity.)
//
// Pure logic: no clock, no I/O, no allocation after construction.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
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
  // The same state again counts towards `confirm_states` only when received
  // at least this long after it: a lockstep robot re-sends after 20 ms and
  // then every 200 ms; a duplicated datagram comes within microseconds, and
  // half the 20 ms leaves room for a receiver stalled between the two.
  int64_t repeat_confirm_gap_us = 10000;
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

  // Judges one joint state (joints already checked finite and of the right
  // count). `received_us`: when it was received, on any clock in µs (LCM's
  // recv_utime); only differences between two states are used.
  LinkVerdict offer(int64_t tick, int64_t utime, const double* q, int n, int64_t received_us);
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
  int64_t candidate_received_us_ = 0;  // when the candidate's state was first received
  const char* why_ = "";
  int64_t rejected_ = 0;
};

// Whether the robot ticks at the configured servo rate. RobotLink allows each
// state's time stamp 2 ms + 1 % off its tick, so state by state a robot
// whose stamps run 2 ms a tick at 250 Hz configured (a 500 Hz robot, or a
// configuration for another one) passes, and at higher servo rates far
// larger errors do. librectify and the program player count in configured
// servo periods: such a robot would play the program and ramp the correction
// at the wrong speed. The period is measured over a window of the locked
// stream: `window_ticks` states, or as many configured periods of its time
// stamps once a quarter of them have come, whichever is first (so a slow
// robot is judged as soon as a fast one; a bridge's receive jitter averages
// out). It is off when it differs from the configured one by more than
// `tolerance` (a crystal drifts by 1e-4 at most); once off, it is right again
// only within half of it, so a period near the bound does not flip every
// window.
//
// Pure logic: no clock, no I/O, no allocation.
struct TickRateConfig {
  int64_t servo_period_us = 4000;
  int64_t window_ticks = 250;
  double tolerance = 0.05;  // relative
};

enum class RateVerdict {
  kNone,   // no window complete with this state
  kRight,  // a window complete: the period is the configured one
  kOff,    // a window complete: the period is not (period_us() says what it is)
};

class TickRateWatch {
 public:
  explicit TickRateWatch(TickRateConfig config);
  // One state accepted from the locked stream (RobotLink kAccept or kNewStream; not a repeat).
  RateVerdict offer(int64_t tick, int64_t utime);
  // A new stream: its ticks and times start a new window (the last verdict stands until it is judged).
  void reset() { have_anchor_ = false; }
  bool off() const { return off_; }
  double period_us() const { return period_us_; }  // of the last complete window (0: none yet)
  int64_t last_window_ticks() const { return last_window_ticks_; }
  int64_t windows() const { return windows_; }
  int64_t off_windows() const { return off_windows_; }
  // The period furthest from the configured one over every window (0: none yet).
  double worst_period_us() const { return worst_period_us_; }
  const TickRateConfig& config() const { return cfg_; }

 private:
  TickRateConfig cfg_;
  bool have_anchor_ = false;
  int64_t anchor_tick_ = 0, anchor_utime_ = 0, last_tick_ = 0;
  double period_us_ = 0.0, worst_period_us_ = 0.0;
  int64_t last_window_ticks_ = 0, windows_ = 0, off_windows_ = 0;
  bool off_ = false;  // the last window's verdict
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

// Whether another controller commands the robot. Two controllers that answer
// one robot's states send it two command streams, and the robot follows
// whichever arrives first each tick: it jumps between them. Every controller
// hears every command on the channel, its own included, so it can tell a
// command it did not send (its own are remembered by seq, tick and a digest
// of the message). Another controller's command is live when the robot could
// follow it: for a tick from `live_ticks` behind the robot's latest to
// `ahead_ticks` past it (a controller answers the states it has heard).
// Before the robot is locked, every command heard is kept and judged at the
// first turn().
//
// A controller that commands stands by when it has heard live commands for
// `confirm_ticks` distinct ticks (one forged packet does not stop it); one
// that does not command yet (it is about to take the robot) stands back on
// one, so a controller started beside one that runs, which hears it while it
// locks onto the robot, never commands (rectify-controller listens 40 ms of
// robot ticks before such a take-over, so a late answer is heard too). Standing by, it sends no command and
// takes the robot over afresh once `quiet_states` robot states, plus a
// random share of `quiet_jitter_states`, have come with no live command
// heard. Two that command at once both stand back, and the shorter random
// wait decides which one takes the robot (the other hears it before its own
// wait ends). The wait is longer than RobotLink's max_tick_skip, so a
// controller that was paused (and stood by) finds the stream moved on and
// takes it over from the measured joints.
//
// Pure logic: no clock, no I/O, no allocation.
struct CommandArbiterConfig {
  int64_t live_ticks = 25;
  int64_t ahead_ticks = 2;
  int confirm_ticks = 2;
  int quiet_states = 50;
  int quiet_jitter_states = 50;
  uint64_t seed = 1;  // of the random share of the wait
};

enum class CommandTurn {
  kCommand,   // no other controller heard: answer the state
  kStandBy,   // another one commands (or did within the wait): do not answer
  kTakeOver,  // the wait is over: take the robot over afresh, then answer
};

class CommandArbiter {
 public:
  static constexpr int kOwnRing = 256;  // own commands remembered (about 1 s at 250 Hz)
  explicit CommandArbiter(CommandArbiterConfig config);

  // A command this controller sent.
  void sent(int64_t tick, int64_t seq, uint64_t digest);
  // A command heard on the channel (its joints already checked: the robot's
  // count, finite), with the robot's latest tick (-1: none locked yet).
  // true: another controller's, live (or not judged yet).
  bool heard(int64_t tick, int64_t seq, uint64_t digest, int64_t robot_tick);
  // Before answering a state of the robot at `robot_tick` (a re-published one
  // too); `commanding`: this controller commands the robot now.
  CommandTurn turn(int64_t robot_tick, bool commanding);

  bool standing_by() const { return standing_by_; }
  int64_t foreign_heard() const { return foreign_; }  // other controllers' live commands heard
  int64_t stood_by() const { return stood_by_; }      // times this controller stood back
  int wait_states() const { return wait_; }           // the current (or last) wait
  int quiet_states() const { return quiet_; }         // states with no other command, while standing by
  const CommandArbiterConfig& config() const { return cfg_; }

 private:
  struct Sent {
    int64_t tick = -1, seq = -1;
    uint64_t digest = 0;
  };
  bool live(int64_t tick, int64_t robot_tick) const;
  int live_ticks_heard(int64_t robot_tick) const;
  void stand_by();

  CommandArbiterConfig cfg_;
  std::array<Sent, kOwnRing> own_{};
  static constexpr int kHeldTicks = 4;  // distinct ticks of other controllers' commands kept
  std::array<int64_t, kHeldTicks> heard_ticks_{};
  int n_heard_ = 0;
  bool heard_since_turn_ = false;
  uint64_t rng_;
  bool standing_by_ = false;
  int quiet_ = 0, wait_ = 0;
  int64_t foreign_ = 0, stood_by_ = 0;
};

// Which seam sensor drives the correction. Samples carry no authentication,
// and librectify orders them by seq and capture time only, so two sensors on
// one channel whose seqs run close would be accepted in turns and the
// correction would follow a mix of both. SensorLock keeps to the sensor
// (seam_offset_t.sensor_id) of the first sample librectify accepted with a
// measured axis, and refuses every other. Empty frames (the sensor saw no
// seam) neither take the lock nor keep it: they drive no correction. Another
// sensor is let in only once the locked one has had no such sample for
// `lost_states` servo steps and the correction it drove has faded out
// (librectify's state says so), so a replaced or renamed sensor starts from
// nothing and nothing is mixed. Counting servo steps as well as asking the
// state keeps the rule clear of a stepped or forged clock.
//
// pin() makes it follow one named sensor from the start and never another:
// where the sensor's name is known, a peer that speaks first cannot take the
// lock, and a silent sensor is not replaced.
//
// Pure logic: no clock, no I/O, no allocation.
struct SensorLockConfig {
  int64_t lost_states = 500;  // 2 s at 250 Hz: the default ramp-out after plus its duration
};

class SensorLock {
 public:
  static constexpr size_t kMaxId = 255;  // seam_offset_t.sensor_id as receivers accept it (lcm_wire.hpp)
  explicit SensorLock(SensorLockConfig config) : cfg_(config) {}

  // Whether a sample of sensor `id` may reach librectify; `faded_out`: the
  // correction is faded out (librectify WAITING, LOST or DISABLED).
  bool admits(std::string_view id, bool faded_out) const {
    return !locked_ || follows(id) || (!pinned_ && faded_out && idle_ >= cfg_.lost_states);
  }
  // Follow `id` (at most kMaxId characters) and only it.
  void pin(std::string_view id);
  // librectify accepted a sample of `id` (an admitted one); `fresh`: with a
  // measured axis. A fresh one locks onto `id`. true: a different sensor than
  // before took the lock.
  bool accepted(std::string_view id, bool fresh);
  // One sample refused by admits().
  void refused() { ++refused_; }
  // One servo step done (a state answered, not one re-published).
  void stepped() { ++idle_; }

  // `id` as it came off the network, fit for a log line: quoted, whole to
  // `shown` characters (kMaxId: so two names this lock tells apart print
  // apart), "..." after them, any byte outside printable ASCII (and the
  // backslash) as \xNN. Not for the servo path (it builds a string).
  static std::string printable(std::string_view id, size_t shown = kMaxId);

  bool locked() const { return locked_; }
  bool pinned() const { return pinned_; }
  bool follows(std::string_view id) const { return locked_ && id.substr(0, kMaxId) == this->id(); }
  std::string_view id() const { return {id_.data(), id_len_}; }
  int64_t refused_count() const { return refused_; }
  int64_t switches() const { return switches_; }  // times another sensor took the lock
  int64_t idle_states() const { return idle_; }   // servo steps since the locked sensor's last fresh sample
  const SensorLockConfig& config() const { return cfg_; }

 private:
  SensorLockConfig cfg_;
  bool locked_ = false, pinned_ = false;
  std::array<char, kMaxId> id_{};
  size_t id_len_ = 0;
  int64_t idle_ = 0, refused_ = 0, switches_ = 0;
};

}  // namespace rectify::control

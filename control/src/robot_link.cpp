#include "rectify_control/robot_link.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

namespace rectify::control {

namespace {

// a - b without signed overflow (ticks and times come from the network).
int64_t sat_diff(int64_t a, int64_t b) {
  if (b < 0 && a > std::numeric_limits<int64_t>::max() + b) return std::numeric_limits<int64_t>::max();
  if (b > 0 && a < std::numeric_limits<int64_t>::min() + b) return std::numeric_limits<int64_t>::min();
  return a - b;
}

}  // namespace

RobotLink::RobotLink(RobotLinkConfig config) : cfg_(std::move(config)) {
  cfg_.confirm_states = std::max(1, cfg_.confirm_states);
  cfg_.max_tick_skip = std::max<int64_t>(1, cfg_.max_tick_skip);
}

RobotLink::Point RobotLink::point(int64_t tick, int64_t utime, const double* q, int n) {
  Point p;
  p.tick = tick;
  p.utime = utime;
  p.n = std::min(n, kMaxJoints);
  std::copy(q, q + p.n, p.q.begin());
  return p;
}

const char* RobotLink::discontinuity(const Point& from, int64_t tick, int64_t utime, const double* q, int n) const {
  if (n != from.n) return "joint count changed";
  const int64_t ticks = sat_diff(tick, from.tick);
  if (ticks == 0) {
    if (utime != from.utime) return "same tick, other time";
    for (int j = 0; j < n; ++j)
      if (q[j] != from.q[j]) return "same tick, other joints";
    return nullptr;  // a re-publish
  }
  if (ticks < 0) return "tick went back";
  if (ticks > cfg_.max_tick_skip) return "tick jumped ahead";
  const double expected_us = static_cast<double>(ticks) * static_cast<double>(cfg_.servo_period_us);
  const double elapsed_us = static_cast<double>(sat_diff(utime, from.utime));
  if (std::fabs(elapsed_us - expected_us) > static_cast<double>(cfg_.utime_tolerance_us) + 0.01 * expected_us)
    return "time stamp disagrees with the tick";
  // The tolerance may exceed a short servo period (1 kHz): time must still advance.
  if (elapsed_us <= 0) return "time stamp did not advance";
  if (!cfg_.max_joint_speed_rad_s.empty()) {
    const double dt_s = std::max(elapsed_us, expected_us) * 1e-6;
    for (int j = 0; j < n && j < static_cast<int>(cfg_.max_joint_speed_rad_s.size()); ++j)
      if (!(std::fabs(q[j] - from.q[j]) <= cfg_.max_joint_speed_rad_s[j] * dt_s + cfg_.joint_slack_rad))
        return "joints moved faster than the robot can";
  }
  return nullptr;
}

TickRateWatch::TickRateWatch(TickRateConfig config) : cfg_(config) {
  cfg_.servo_period_us = std::max<int64_t>(1, cfg_.servo_period_us);
  cfg_.window_ticks = std::max<int64_t>(1, cfg_.window_ticks);
  if (!(cfg_.tolerance > 0.0)) cfg_.tolerance = 0.05;
}

RateVerdict TickRateWatch::offer(int64_t tick, int64_t utime) {
  if (!have_anchor_ || tick <= last_tick_) {  // the first state, or not one after the last: a window starts here
    have_anchor_ = true;
    anchor_tick_ = last_tick_ = tick;
    anchor_utime_ = utime;
    return RateVerdict::kNone;
  }
  last_tick_ = tick;
  const int64_t ticks = sat_diff(tick, anchor_tick_);
  const int64_t elapsed_us = sat_diff(utime, anchor_utime_);
  const bool stamped_window = ticks >= std::max<int64_t>(1, cfg_.window_ticks / 4) &&
                              static_cast<double>(elapsed_us) >=
                                  static_cast<double>(cfg_.window_ticks) * static_cast<double>(cfg_.servo_period_us);
  if (ticks < cfg_.window_ticks && !stamped_window) return RateVerdict::kNone;
  const double period = static_cast<double>(elapsed_us) / static_cast<double>(ticks);
  anchor_tick_ = tick;
  anchor_utime_ = utime;
  period_us_ = period;
  last_window_ticks_ = ticks;
  ++windows_;
  const double configured = static_cast<double>(cfg_.servo_period_us);
  if (windows_ == 1 || std::fabs(period - configured) > std::fabs(worst_period_us_ - configured))
    worst_period_us_ = period;
  off_ = std::fabs(period - configured) > (off_ ? 0.5 : 1.0) * cfg_.tolerance * configured;
  if (!off_) return RateVerdict::kRight;
  ++off_windows_;
  return RateVerdict::kOff;
}

LinkVerdict RobotLink::offer(int64_t tick, int64_t utime, const double* q, int n, int64_t received_us) {
  if (tick < 0) {  // ticks count from 0: no robot sends a negative one
    why_ = "negative tick";
    ++rejected_;
    return LinkVerdict::kRejected;
  }
  if (locked_) {
    const char* off = discontinuity(last_, tick, utime, q, n);
    if (off == nullptr) {
      const bool repeat = tick == last_.tick;
      last_ = point(tick, utime, q, n);
      have_candidate_ = false;  // the robot is still there: whatever else spoke is not it
      return repeat ? LinkVerdict::kRepeat : LinkVerdict::kAccept;
    }
    why_ = off;
  }
  // Not (or no longer) the locked stream: does it continue the candidate?
  // (A re-publish of the candidate counts too: a lockstep robot sends its
  // first state again while it waits for the answer; a copy received at once
  // does not. A gap measured across two clocks is huge either way: counted.)
  if (have_candidate_ && discontinuity(candidate_, tick, utime, q, n) == nullptr) {
    const int64_t gap = sat_diff(received_us, candidate_received_us_);
    const bool copy = tick == candidate_.tick && gap < cfg_.repeat_confirm_gap_us && gap > -cfg_.repeat_confirm_gap_us;
    if (!copy) {
      ++candidate_count_;
      candidate_received_us_ = received_us;
    }
  } else {
    have_candidate_ = true;
    candidate_count_ = 1;
    candidate_received_us_ = received_us;
  }
  candidate_ = point(tick, utime, q, n);
  if (candidate_count_ >= cfg_.confirm_states) {
    locked_ = true;
    last_ = candidate_;
    have_candidate_ = false;
    return LinkVerdict::kNewStream;
  }
  if (!locked_) return LinkVerdict::kWaiting;
  ++rejected_;
  return LinkVerdict::kRejected;
}

void RobotLink::unlock() {
  locked_ = false;
  have_candidate_ = false;
  candidate_count_ = 0;
}

bool FollowingWatchdog::offer(const double tool_measured[3], const double tool_commanded[3]) {
  double moved2 = 0.0, error2 = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double m = tool_measured[i] - last_[i], e = tool_measured[i] - tool_commanded[i];
    moved2 += m * m;
    error2 += e * e;
    last_[i] = tool_measured[i];
  }
  still_ = have_last_ && std::sqrt(moved2) < cfg_.still_step_m ? std::min(still_ + 1, cfg_.still_ticks) : 0;
  have_last_ = true;
  error_m_ = std::sqrt(error2);
  if (error_m_ > max_error_m_) max_error_m_ = error_m_;
  return cfg_.bound_m > 0.0 && error_m_ > cfg_.bound_m && still_ >= cfg_.still_ticks;
}

CommandArbiter::CommandArbiter(CommandArbiterConfig config) : cfg_(config), rng_(config.seed) {
  cfg_.live_ticks = std::max<int64_t>(0, cfg_.live_ticks);
  cfg_.ahead_ticks = std::max<int64_t>(0, cfg_.ahead_ticks);
  cfg_.confirm_ticks = std::clamp(cfg_.confirm_ticks, 1, kHeldTicks);
  cfg_.quiet_states = std::max(1, cfg_.quiet_states);
  cfg_.quiet_jitter_states = std::max(0, cfg_.quiet_jitter_states);
}

void CommandArbiter::sent(int64_t tick, int64_t seq, uint64_t digest) {
  own_[static_cast<size_t>(static_cast<uint64_t>(seq) % kOwnRing)] = Sent{tick, seq, digest};
}

bool CommandArbiter::live(int64_t tick, int64_t robot_tick) const {
  const int64_t behind = sat_diff(robot_tick, tick);
  return behind <= cfg_.live_ticks && behind >= -cfg_.ahead_ticks;
}

int CommandArbiter::live_ticks_heard(int64_t robot_tick) const {
  int n = 0;
  for (int i = 0; i < n_heard_; ++i) n += live(heard_ticks_[i], robot_tick);
  return n;
}

bool CommandArbiter::heard(int64_t tick, int64_t seq, uint64_t digest, int64_t robot_tick) {
  const Sent& mine = own_[static_cast<size_t>(static_cast<uint64_t>(seq) % kOwnRing)];
  if (mine.seq == seq && mine.tick == tick && mine.digest == digest) return false;  // our own, heard back
  if (robot_tick >= 0 && !live(tick, robot_tick)) return false;                     // the robot would not follow it
  ++foreign_;
  heard_since_turn_ = true;
  for (int i = 0; i < n_heard_; ++i)
    if (heard_ticks_[i] == tick) return true;
  // Keep the latest distinct ticks (the oldest goes).
  if (n_heard_ < kHeldTicks) ++n_heard_;
  for (int i = n_heard_ - 1; i > 0; --i) heard_ticks_[i] = heard_ticks_[i - 1];
  heard_ticks_[0] = tick;
  return true;
}

void CommandArbiter::stand_by() {
  standing_by_ = true;
  ++stood_by_;
  quiet_ = 0;
  // splitmix64: a share of the jitter that two controllers are unlikely to draw alike.
  uint64_t z = (rng_ += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  wait_ = cfg_.quiet_states + static_cast<int>(z % static_cast<uint64_t>(cfg_.quiet_jitter_states + 1));
}

CommandTurn CommandArbiter::turn(int64_t robot_tick, bool commanding) {
  const bool heard_now = heard_since_turn_;
  heard_since_turn_ = false;
  const int live_heard = live_ticks_heard(robot_tick);
  if (!standing_by_) {
    if (live_heard < (commanding ? cfg_.confirm_ticks : 1)) return CommandTurn::kCommand;
    stand_by();
    return CommandTurn::kStandBy;
  }
  if (heard_now && live_heard > 0) {
    quiet_ = 0;
    return CommandTurn::kStandBy;
  }
  if (++quiet_ < wait_) return CommandTurn::kStandBy;
  standing_by_ = false;
  quiet_ = 0;
  n_heard_ = 0;
  return CommandTurn::kTakeOver;
}

std::string SensorLock::printable(std::string_view id, size_t shown) {
  static const char digits[] = "0123456789abcdef";
  std::string q = "'";
  for (const char c : id.substr(0, shown)) {
    const auto b = static_cast<unsigned char>(c);
    if (b >= 0x20 && b < 0x7f && b != '\\') {
      q += c;
    } else {
      q += "\\x";
      q += digits[b >> 4];
      q += digits[b & 0xf];
    }
  }
  return q + (id.size() > shown ? "...'" : "'");
}

void SensorLock::pin(std::string_view id) {
  id_len_ = std::min(id.size(), kMaxId);
  std::copy_n(id.data(), id_len_, id_.begin());
  locked_ = pinned_ = true;
}

bool SensorLock::accepted(std::string_view id, bool fresh) {
  if (!fresh) return false;
  const bool other = locked_ && !follows(id);
  if (!locked_ || other) {
    id_len_ = std::min(id.size(), kMaxId);
    std::copy_n(id.data(), id_len_, id_.begin());
    if (other) ++switches_;
    locked_ = true;
  }
  idle_ = 0;
  return other;
}

}  // namespace rectify::control

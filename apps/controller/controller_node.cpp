#include "controller/controller_node.hpp"

#include <rectify/joint_command_t.hpp>
#include <rectify/joint_state_t.hpp>
#include <rectify/rectify_params_t.hpp>
#include <rectify/rectify_status_t.hpp>
#include <rectify/robot_state_t.hpp>
#include <rectify/seam_offset_t.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <random>

#include <unistd.h>

#include "common/lcm_wire.hpp"
#include "common/message_bus.hpp"
#include "common/tracking_state_log.hpp"
#include "rectify_control/controller_core.hpp"
#include "rectify_control/program.hpp"
#include "rectify_control/robot_link.hpp"

namespace rectify::apps {

using namespace rectify;
using namespace rectify::control;
using rectify::control::CommandArbiter;
using rectify::control::CommandArbiterConfig;
using rectify::control::CommandTurn;
using rectify::control::LinkVerdict;
using rectify::control::RateVerdict;
using rectify::control::RobotLink;
using rectify::control::RobotLinkConfig;
using rectify::control::TickRateConfig;
using rectify::control::TickRateWatch;
using Status = rectify::rectify_status_t;

namespace {

RobotLinkConfig link_config(const RobotSettings& robot, const Chain& chain) {
  RobotLinkConfig c;
  c.servo_period_us = static_cast<int64_t>(std::llround(1e6 / robot.servo_rate_hz));
  for (int j = 0; j < chain.dof(); ++j) c.max_joint_speed_rad_s.push_back(chain.velocity_limit()[j]);
  return c;
}

// A window of about 1 s of ticks.
TickRateConfig rate_config(const RobotLinkConfig& link) {
  TickRateConfig c;
  c.servo_period_us = link.servo_period_us;
  c.window_ticks = std::max<int64_t>(25, 1000000 / std::max<int64_t>(1, link.servo_period_us));
  return c;
}

// FNV-1a over what makes a command this one: its tick, seq, time and joints.
uint64_t command_digest(const rectify::joint_command_t& c) {
  uint64_t h = 0xcbf29ce484222325ull;
  auto mix = [&h](const void* p, size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 0x100000001b3ull;
  };
  mix(&c.tick, sizeof c.tick);
  mix(&c.seq, sizeof c.seq);
  mix(&c.utime, sizeof c.utime);
  for (const std::vector<double>* v : {&c.commanded, &c.programmed, &c.correction})
    if (!v->empty()) mix(v->data(), v->size() * sizeof(double));
  return h;
}

// Another sensor is let in once the locked one's correction has faded out.
SensorLockConfig sensor_lock_config(const ControllerSettings& c, const RobotLinkConfig& link) {
  SensorLockConfig s;
  const double span_us = (c.ramp_out_after_s + c.ramp_out_duration_s) * 1e6;
  s.lost_states = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(span_us / link.servo_period_us)));
  return s;
}

// Each process draws its own share of the stand-by wait (CommandArbiter),
// unless a test fixes it.
CommandArbiterConfig arbiter_config(uint64_t seed) {
  CommandArbiterConfig c;
  c.seed = seed != 0 ? seed
                     : std::random_device{}() ^ (static_cast<uint64_t>(::getpid()) << 32) ^
                           static_cast<uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
  return c;
}

}  // namespace

class ControllerNode::Impl {
 public:
  Impl(const ControllerOptions& o, const ControllerSetup& setup, const Channels& ch, lcm::LCM& lcm)
      : o_(o),
        setup_(setup),
        ch_(ch),
        bus_(lcm, "rectify-controller"),
        chain_(Chain::from_urdf_file(setup.robot.urdf, setup.robot.base_link, setup.robot.tool_link)),
        link_(link_config(setup.robot, chain_)),
        rate_(rate_config(link_config(setup.robot, chain_))),
        following_(following_config(setup.controller, setup.robot)),
        arbiter_(arbiter_config(o.standby_wait_seed)),
        sensor_lock_(sensor_lock_config(setup.controller, link_config(setup.robot, chain_))),
        reject_("rectify-controller"),
        malformed_(&reject_) {
    n_ = chain_.dof();
    if (!o.seam_sensor_id.empty()) {
      sensor_lock_.pin(o.seam_sensor_id);
      std::fprintf(stderr, "rectify-controller: following seam sensor %s only (as configured)\n",
                   quoted(o.seam_sensor_id).c_str());
    }
    servo_period_us_ = link_config(setup.robot, chain_).servo_period_us;
    listen_ticks_ = std::max<int64_t>(2, (kListenUs + servo_period_us_ - 1) / std::max<int64_t>(1, servo_period_us_));
    lateness_ = LatenessRecord(o.response_budget_us > 0 ? o.response_budget_us : servo_period_us_ / 2);
    fresh_core();
    if (!o.loop_socket.empty()) bus_.open_loop_socket(o.loop_socket, MessageBus::Role::kConnect, ch_.servo_loop());
    if (setup_.program) {
      subscribe_checked<rectify::joint_state_t>(
          bus_, ch_.joint_state,
          [this](const rectify::joint_state_t& m, const lcm::ReceiveBuffer& rbuf, const std::string&) {
            guarded("joint state",
                    [&] { on_state(m.tick, m.utime, m.n, m.position, nullptr, nullptr, rbuf.recv_utime); });
          },
          malformed_);
    } else {
      subscribe_checked<rectify::robot_state_t>(
          bus_, ch_.robot_state,
          [this](const rectify::robot_state_t& m, const lcm::ReceiveBuffer& rbuf, const std::string&) {
            guarded("robot state", [&] {
              // Only the seam model reads the path distance; elsewhere it is not the robot's state.
              on_state(m.tick, m.utime, m.n, m.measured, &m.programmed,
                       m.has_path_distance && seam_mode_ ? &m.path_distance : nullptr, rbuf.recv_utime);
            });
          },
          malformed_);
    }
    // Every command on the channel, ours included: another controller's means
    // two command this robot (CommandArbiter). Over the loop socket the sim
    // takes one controller only and no command from LCM, so there is none to hear.
    // Our own latest command, heard back, is known by its bytes, without decoding.
    if (o.loop_socket.empty()) {
      auto checked = std::make_shared<wire::CheckedSubscription<rectify::joint_command_t, CommandHandler>>(
          wire::CheckedSubscription<rectify::joint_command_t, CommandHandler>{CommandHandler{this}, &malformed_});
      bus_.subscribe(ch_.joint_command, [this, checked](const lcm::ReceiveBuffer& rbuf, const std::string& channel) {
        if (rbuf.data_size == command_bytes_.size() && rbuf.data_size > 0 &&
            std::memcmp(rbuf.data, command_bytes_.data(), rbuf.data_size) == 0)
          return;
        wire::CheckedSubscription<rectify::joint_command_t, CommandHandler>::on_raw(&rbuf, channel, checked);
      });
    }
    subscribe_checked<rectify::seam_offset_t>(
        bus_, ch_.seam_offset, [this](const rectify::seam_offset_t& m) { guarded("seam offset", [&] { on_seam(m); }); },
        malformed_);
    subscribe_checked<rectify::rectify_params_t>(
        bus_, ch_.params, [this](const rectify::rectify_params_t& m) { guarded("params", [&] { on_params(m); }); },
        malformed_);
  }

  struct CommandHandler {
    Impl* self;
    void operator()(const rectify::joint_command_t& m) const {
      self->guarded("joint command", [&] { self->on_command_heard(m); });
    }
  };

  // No message may end the process: whatever a handler throws (a bug, not a
  // plan: every expected refusal is handled in place) is counted and logged,
  // and the controller goes on with the next message.
  template <class F>
  void guarded(const char* what, F&& handle) {
    try {
      handle();
    } catch (const std::exception& e) {
      ++step_errors_;
      event_error(std::string(what) + ": " + e.what(), last_utime_);
      reject_.reject("exception", last_error_);
    }
  }

  int run() {
    using Clock = std::chrono::steady_clock;
    auto next_hello = Clock::now();
    last_state_wall_ = Clock::now();
    while (!rectify::apps::stop_requested() && !finished_) {
      const auto now = Clock::now();
      // Until the robot talks, say we are here (a lockstep simulator waits for
      // this); a robot that went silent is reported as lost, not left unsaid;
      // locked, states refused since the last STATUS are told within 100 ms
      // (the robot's answered states alone may have stopped).
      if ((robot_link_ != Status::ROBOT_LOCKED && now >= next_hello) ||
          (robot_link_ == Status::ROBOT_LOCKED && state_refusals() != refusals_at_status_ &&
           now - last_status_wall_ >= std::chrono::milliseconds(100))) {
        publish_status(last_utime_, last_tick_);
        next_hello = now + std::chrono::milliseconds(100);
      }
      if (o_.exit_when_idle_s > 0.0 && (answered_ || listening_ || (arbiter_.stood_by() > 0 && link_.locked())) &&
          now - last_state_wall_ > std::chrono::duration<double>(o_.exit_when_idle_s)) {
        std::fprintf(stderr, "rectify-controller: no new robot state for %g s (--exit-when-idle-s): exiting\n",
                     o_.exit_when_idle_s);
        break;  // the robot's program is over
      }
      // Standing by too, one ready to take over says when there is no robot to take. It stays
      // ROBOT_STANDBY: its STATUS is of the last tick it answered, which others have answered since.
      if (robot_link_ == Status::ROBOT_STANDBY && !standby_robot_lost_ &&
          now - last_state_wall_ > std::chrono::milliseconds(500)) {
        standby_robot_lost_ = true;
        ++robot_timeouts_;
        event_error("robot lost while standing by: " + silence() + " after tick " + std::to_string(link_.tick()),
                    last_utime_);
        std::fprintf(stderr, "rectify-controller: %s\n", last_error_.c_str());
        publish_status(last_utime_, last_tick_);
      }
      if (robot_link_ == Status::ROBOT_LOCKED && now - last_state_wall_ > std::chrono::milliseconds(500)) {
        robot_link_ = Status::ROBOT_LOST;
        ++robot_timeouts_;
        event_error("robot lost: " + silence() + " after tick " + std::to_string(last_tick_), last_utime_);
        std::fprintf(stderr, "rectify-controller: %s\n", last_error_.c_str());
        publish_status(last_utime_, last_tick_);
      }
      bus_.handle_timeout(50);
    }
    state_log_.flush();
    if (!o_.quiet) {
      const StatsTotals& st = totals();
      std::printf("rectify-controller: %lld steps, %lld measurements accepted, %lld empty frames; rejected:",
                  static_cast<long long>(st.steps), static_cast<long long>(st.measurements_accepted),
                  static_cast<long long>(st.measurements_empty));
      for (int e = 1; e < RECTIFY_E_COUNT_; ++e)
        if (st.rejected[e])
          std::printf(" %s %lld;", rectify_strerror(static_cast<rectify_error>(e)),
                      static_cast<long long>(st.rejected[e]));
      reject_.flush();
      for (const auto& [reason, n] : reject_.counts()) std::printf(" %s %ld;", reason.c_str(), n);
      std::printf("\n");
      std::printf(
          "  %s; answer after its state was due p50 %lld us, p99 %lld us, max %lld us; later than %lld us"
          " (deadline misses): %lld of %lld; robot timeouts %lld; LCM sends lost %lld\n"
          "  following error (the robot's tool from the last command) max %.3f mm; not following %lld times"
          " (bound %.3f mm)\n"
          "  other controllers' commands heard %lld; stood by %lld times\n"
          "  seam sensor %s; samples of other sensors refused %lld; sensor changes %lld\n",
          o_.realtime_in_effect.c_str(), static_cast<long long>(lateness_.percentile_us(0.5)),
          static_cast<long long>(lateness_.percentile_us(0.99)), static_cast<long long>(lateness_.worst_us()),
          static_cast<long long>(lateness_.budget_us()), static_cast<long long>(lateness_.over_budget()),
          static_cast<long long>(lateness_.count()), static_cast<long long>(robot_timeouts_),
          static_cast<long long>(bus_.lcm_send_failures()), following_.max_error_m() * 1e3,
          static_cast<long long>(not_following_), following_.config().bound_m * 1e3,
          static_cast<long long>(arbiter_.foreign_heard()), static_cast<long long>(arbiter_.stood_by()),
          sensor_lock_.locked() ? quoted(sensor_lock_.id()).c_str() : "none accepted",
          static_cast<long long>(sensor_lock_.refused_count()), static_cast<long long>(sensor_lock_.switches()));
      std::printf(
          "  robot tick period over %lld windows: last %.3f ms, furthest %.3f ms from the configured %.3f ms;"
          " %lld judged off (more than %.0f %%, or half that after one)\n",
          static_cast<long long>(rate_.windows()), rate_.period_us() * 1e-3, rate_.worst_period_us() * 1e-3,
          static_cast<double>(servo_period_us_) * 1e-3, static_cast<long long>(rate_.off_windows()),
          rate_.config().tolerance * 100);
      if (seam_mode_)
        std::printf("  seam model: %lld points, %lld samples not placed, %lld dropped; path distance jumps %lld\n",
                    static_cast<long long>(st.seam_points), static_cast<long long>(st.seam_unplaced),
                    static_cast<long long>(st.seam_overflows), static_cast<long long>(path_jumps_));
      if (bus_.loop_socket_open()) std::printf("  %s\n", bus_.loop_summary().c_str());
    }
    return 0;
  }

 private:
  void on_seam(const rectify::seam_offset_t& m) {
    // Standing by, this core is not stepped (its clock stands): a take-over builds a fresh one anyway.
    if (arbiter_.standing_by()) return;
    const rectify_state now = core_->last().out.state;
    const bool faded_out = now == RECTIFY_STATE_WAITING || now == RECTIFY_STATE_LOST || now == RECTIFY_STATE_DISABLED;
    if (!sensor_lock_.admits(m.sensor_id, faded_out)) {
      sensor_lock_.refused();
      refusal_error("seam sample of sensor " + quoted(m.sensor_id, kShortId) + " (seq " + std::to_string(m.seq) +
                        ") refused: following sensor " + quoted(sensor_lock_.id(), kShortId),
                    m.utime);
      return reject_.reject("other_sensor", last_refusal_);
    }
    const uint32_t fresh_before = rectify_get_stats(&core_->controller())->measurements_accepted;
    const rectify_error e = core_->on_seam(m.utime, m.seq, static_cast<uint32_t>(m.valid_mask), m.offset);
    if (e != RECTIFY_OK) {
      refusal_error(rectify_strerror(e), m.utime);
      reject_.reject("seam", std::string(rectify_strerror(e)) + " (seq " + std::to_string(m.seq) + ")");
      return;
    }
    const bool fresh = rectify_get_stats(&core_->controller())->measurements_accepted != fresh_before;
    const bool first = !sensor_lock_.locked();                    // pinned: locked from the start
    if (fresh && !first && !sensor_lock_.follows(m.sensor_id)) {  // rare: built only then
      const std::string before = quoted(sensor_lock_.id());
      const int64_t idle = sensor_lock_.idle_states();
      sensor_lock_.accepted(m.sensor_id, fresh);
      std::fprintf(stderr,
                   "rectify-controller: seam sensor %s had no sample with a measured axis for %lld servo steps, its"
                   " correction faded out: following sensor %s from seq %lld on\n",
                   before.c_str(), static_cast<long long>(idle), quoted(m.sensor_id).c_str(),
                   static_cast<long long>(m.seq));
      return;
    }
    sensor_lock_.accepted(m.sensor_id, fresh);
    if (first && sensor_lock_.locked() && !o_.quiet)
      std::fprintf(stderr, "rectify-controller: following seam sensor %s\n", quoted(m.sensor_id).c_str());
  }

  // Whole in stderr lines; shortened in STATUS.last_error, which holds 255 characters.
  static std::string quoted(std::string_view id, size_t shown = SensorLock::kMaxId) {
    return SensorLock::printable(id, shown);
  }
  static constexpr size_t kShortId = 64;

  // A state of the robot: scenario mode (programmed = nullptr: the program
  // is ours) or bridge mode (the robot's programmed joints, and its path
  // distance where it reports one). received_us: LCM's recv_utime.
  void on_state(int64_t tick, int64_t utime, int32_t n, const std::vector<double>& position,
                const std::vector<double>* programmed, const double* path_distance, int64_t received_us) {
    state_arrived_wall_ = std::chrono::steady_clock::now();
    if (n != n_ || static_cast<int>(position.size()) != n_ ||
        (programmed && static_cast<int>(programmed->size()) != n_)) {
      ++wrong_length_;
      ++refused_since_accepted_;
      refusal_error("joint state with " + std::to_string(n) + " joints, robot has " + std::to_string(n_), utime);
      return reject_.reject("wrong_length", last_refusal_);
    }
    if (path_distance && !std::isfinite(*path_distance)) {
      ++nonfinite_states_;
      ++refused_since_accepted_;
      refusal_error("robot state with a non-finite path distance (tick " + std::to_string(tick) + ")", utime);
      return reject_.reject("nonfinite", last_refusal_);
    }
    if (!rectify::apps::finite_all(position.data(), position.size()) ||
        (programmed && !rectify::apps::finite_all(programmed->data(), programmed->size()))) {
      ++nonfinite_states_;
      ++refused_since_accepted_;
      refusal_error("joint state with non-finite joints", utime);
      return reject_.reject("nonfinite", last_refusal_ + " (tick " + std::to_string(tick) + ")");
    }
    State st{tick, utime, Eigen::Map<const Eigen::VectorXd>(position.data(), n_), Eigen::VectorXd(),
             path_distance ? *path_distance : kNoPathDistance};
    const LinkVerdict verdict = link_.offer(tick, utime, position.data(), n_, received_us);
    const bool tick_again = tick == last_offered_tick_;
    last_offered_tick_ = tick;
    switch (verdict) {
      case LinkVerdict::kWaiting:
        return;  // not trusted yet: a second state must confirm it
      case LinkVerdict::kRejected:
        ++rejected_jump_;
        ++refused_since_accepted_;
        refusal_error(std::string("joint state for tick ") + std::to_string(tick) + " refused: " + link_.why() +
                          " (robot at tick " + std::to_string(link_.tick()) + ")",
                      utime);
        return reject_.reject("jump", last_refusal_);
      default:
        break;
    }
    // Only a new state of the robot's stream says it is there: refused ones (a
    // faulty bridge, a forger) or the last one again (a bridge re-sending what
    // it last had) must not keep a silent robot from being lost.
    if (verdict == LinkVerdict::kRepeat) {
      ++repeated_since_accepted_;
    } else {
      last_state_wall_ = state_arrived_wall_;
      refused_since_accepted_ = repeated_since_accepted_ = 0;
    }
    if (verdict == LinkVerdict::kNewStream) {  // standing by too: its ticks are not the last stream's
      rate_.reset();
      if (rate_off_)
        std::fprintf(stderr,
                     "rectify-controller: a new robot stream at tick %lld: rectification stays off until its tick"
                     " period is measured as the configured one\n",
                     static_cast<long long>(tick));
    }
    if (verdict == LinkVerdict::kNewStream) {
      // Taking a robot over from its measured joints (a first lock, a restart of either side): listen
      // first. A controller that commands it answers late on a loaded machine, and one command of ours
      // sent before its late one is heard makes the robot's command jump from its to where the robot is.
      listening_ = !tick_again && same_robot_following(st) < 0;
      listen_until_tick_ = tick > std::numeric_limits<int64_t>::max() - listen_ticks_ ? tick : tick + listen_ticks_;
    }
    const bool was_standing_by = arbiter_.standing_by();
    switch (arbiter_.turn(tick, robot_link_ == Status::ROBOT_LOCKED && answered_ && !listening_)) {
      case CommandTurn::kStandBy:
        listening_ = false;  // the stand-by's wait listens longer
        if (!was_standing_by) stand_by_now(st);
        return stand_by(st);
      case CommandTurn::kTakeOver:
        listening_ = false;
        if (!take_over(st, programmed)) return;
        std::fprintf(stderr,
                     "rectify-controller: no other controller's command heard for %d robot states: took the robot"
                     " over at tick %lld\n",
                     arbiter_.wait_states(), static_cast<long long>(tick));
        robot_link_ = Status::ROBOT_LOCKED;
        return answer(st);
      case CommandTurn::kCommand:
        break;
    }
    if (listening_) {
      // Until listen_ticks_ ticks have passed, or the robot sends a state again (it waits on a command:
      // lockstep, or a bridge re-sending): then no other controller answers it.
      if (verdict == LinkVerdict::kNewStream) note_new_stream(tick);
      if (verdict != LinkVerdict::kRepeat && tick < listen_until_tick_) {
        if (o_.exit_at_end && program_ && tick >= program_->ticks() - 1) finished_ = true;
        return;
      }
      listening_ = false;
      if (!take_over(st, programmed)) return;
      robot_link_ = Status::ROBOT_LOCKED;
      watch_rate(st);
      return answer(st);
    }
    if (verdict == LinkVerdict::kRepeat) {  // a re-published state: answer it again, identically
      if (answered_) publish_command();
      return;
    }
    switch (verdict) {
      case LinkVerdict::kNewStream:
        note_new_stream(tick);
        if (!take_over(st, programmed)) return;
        break;
      case LinkVerdict::kAccept:
        if (robot_link_ == Status::ROBOT_REFUSED) {
          // Refused before: try again now and then (a fresh controller each time).
          if (tick < next_takeover_tick_ || !take_over(st, programmed)) return;
        } else if (answered_ && not_following(st)) {
          // Its commands run on from where it stands: start again from there.
          if (!take_over(st, programmed, Afresh::kNotFollowing)) return;
        } else if (!programmed_for(st, programmed)) {
          return;
        } else if (answered_ && programmed && path_jumped(st)) {  // bridge mode: the robot's path distance
          // The seam model places samples by path distance: start it again on the new path, from
          // the command in effect (the robot follows it; its measured joints lag it while it moves).
          if (!take_over(st, programmed, Afresh::kNewPath)) return;
        }
        robot_link_ = Status::ROBOT_LOCKED;  // also after ROBOT_LOST: the same stream is back
        break;
      default:
        return;
    }
    watch_rate(st);
    answer(st);
  }

  static constexpr double kNoPathDistance = std::numeric_limits<double>::quiet_NaN();

  void note_new_stream(int64_t tick) {
    last_path_distance_ = kNoPathDistance;
    if (robot_link_ != Status::ROBOT_NONE && robot_link_ != Status::ROBOT_STANDBY)
      std::fprintf(stderr, "rectify-controller: a new robot stream at tick %lld (the last one was at tick %lld)\n",
                   static_cast<long long>(tick), static_cast<long long>(last_tick_));
    next_takeover_tick_ = tick;
  }

  // librectify's counters since the process started, over take-overs (each builds a fresh core_).
  const StatsTotals& totals() {
    totals_.update(*rectify_get_stats(&core_->controller()));
    return totals_;
  }

  // Why the robot counts as lost: silence, or only refused or repeated states.
  std::string silence() const {
    if (refused_since_accepted_ == 0 && repeated_since_accepted_ == 0) return "no joint state for 500 ms";
    std::string why = "no new joint state accepted for 500 ms (";
    if (refused_since_accepted_) why += std::to_string(refused_since_accepted_) + " refused";
    if (refused_since_accepted_ && repeated_since_accepted_) why += ", ";
    if (repeated_since_accepted_) why += std::to_string(repeated_since_accepted_) + " the last one again";
    return why + ")";
  }

  struct State {
    int64_t tick, utime;
    Eigen::VectorXd measured, programmed;
    double path_distance = kNoPathDistance;  // m; NaN: not known
  };

  // Another controller commands the robot: this one sends nothing (its
  // hello STATUS, on the last tick it answered, says ROBOT_STANDBY) until the
  // channel has been quiet.
  void stand_by(const State& st) {
    robot_link_ = Status::ROBOT_STANDBY;
    standby_robot_lost_ = false;
    if (o_.exit_at_end && program_ && st.tick >= program_->ticks() - 1) finished_ = true;
  }

  void stand_by_now(const State& st) {
    char text[240];
    std::snprintf(text, sizeof text,
                  "another controller commands this robot on %s: a command for tick %lld (seq %lld) this one did not"
                  " send, at tick %lld",
                  ch_.joint_command.c_str(), static_cast<long long>(foreign_tick_),
                  static_cast<long long>(foreign_seq_), static_cast<long long>(st.tick));
    event_error(text, st.utime);
    answered_ = false;  // nothing of ours to re-publish until this one commands again
    std::fprintf(stderr,
                 "rectify-controller: %s; standing by (no command sent) until none has been heard for %d robot states"
                 " (stand-by #%lld)\n",
                 last_error_.c_str(), arbiter_.wait_states(), static_cast<long long>(arbiter_.stood_by()));
    robot_link_ = Status::ROBOT_STANDBY;
    publish_status(last_utime_, last_tick_);
  }

  // A command on our channel: ours heard back, or another controller's. One
  // the robot would refuse (other joint count, not finite) commands nothing.
  void on_command_heard(const rectify::joint_command_t& m) {
    if (m.n != n_ || static_cast<int>(m.commanded.size()) != n_ ||
        !rectify::apps::finite_all(m.commanded.data(), m.commanded.size()))
      return;
    if (!arbiter_.heard(m.tick, m.seq, command_digest(m), link_.tick())) return;
    foreign_tick_ = m.tick;
    foreign_seq_ = m.seq;
  }

  // The programmed joints of the state: the robot's (bridge mode) or our program's at its tick.
  bool programmed_for(State& st, const std::vector<double>* programmed) {
    if (programmed) {
      st.programmed = Eigen::Map<const Eigen::VectorXd>(programmed->data(), n_);
      return true;
    }
    try {
      st.programmed = program_->joints_at_tick(st.tick);
      st.path_distance = program_->path_distance(static_cast<double>(st.tick) * program_->servo_period_s());
      return true;
    } catch (const std::exception& e) {  // a tick the program cannot play (before one already played: a new stream)
      ++step_errors_;
      event_error(std::string("program: ") + e.what(), st.utime);
      reject_.reject("program", last_error_);
      return false;
    }
  }

  // A fresh librectify and, in scenario mode, a fresh program player (a new
  // stream may start from an earlier tick) unless `same_stream` (a robot
  // taken over again on its stream goes on with the same program).
  void fresh_core(bool same_stream = false) {
    if (core_) {
      totals_.update(*rectify_get_stats(&core_->controller()));
      totals_.restart();
    }
    core_ = std::make_unique<ControllerCore>(setup_.controller, setup_.sensor, setup_.robot, chain_, setup_.mount);
    if (setup_.program && (!same_stream || !program_))
      program_ = std::make_unique<ProgramPlayer>(chain_, setup_.program->seam, setup_.program->program,
                                                 setup_.robot.servo_rate_hz);
    core_used_ = false;
    answered_ = false;
    following_.reset();
    if (!same_stream) due_count_ = 0;  // a new stream keeps its own schedule
  }

  // The runtime PARAMS last applied, again on a fresh core: a take-over does
  // not undo what the operator set (gains, rectification off).
  void reapply_params() {
    if (have_params_seq_) core_->set_gains(applied_kp_.data(), applied_ki_.data());
    if (have_params_seq_ || rate_off_) core_->set_enabled(wanted_enabled());
  }

  // What the operator set (PARAMS, else the configuration), unless the robot ticks at another rate.
  bool operator_enabled() const { return have_params_seq_ ? applied_enable_ : setup_.controller.enabled; }
  bool wanted_enabled() const { return operator_enabled() && !rate_off_; }

  // The robot's tick period, measured over its time stamps (TickRateWatch).
  // librectify and the program count in configured servo periods: a robot
  // ticking at another rate would have the correction ramp and act (and the
  // program play) at the wrong speed. Off, the correction fades out (within
  // the per-step bound) until a window measures the configured period again.
  void watch_rate(const State& st) {
    const RateVerdict v = rate_.offer(st.tick, st.utime);
    if (v == RateVerdict::kNone) return;
    const bool off = v == RateVerdict::kOff;
    if (!off && !rate_off_) return;
    char text[240];
    std::snprintf(text, sizeof text,
                  "the robot ticks every %.3f ms (its time stamps over %lld ticks to tick %lld), not every %.3f ms"
                  " (servo_rate_hz %g)",
                  rate_.period_us() * 1e-3, static_cast<long long>(rate_.last_window_ticks()),
                  static_cast<long long>(st.tick), static_cast<double>(servo_period_us_) * 1e-3,
                  setup_.robot.servo_rate_hz);
    if (off) {
      event_error(std::string(text) + (operator_enabled() ? ": rectification faded out" : ": rectification stays off"),
                  st.utime);
    }
    if (off == rate_off_) return;
    rate_off_ = off;
    core_->set_enabled(wanted_enabled());
    if (off) {
      std::fprintf(stderr, "rectify-controller: %s until it ticks at the configured rate\n", last_error_.c_str());
    } else {
      std::fprintf(stderr, "rectify-controller: the robot ticks every %.3f ms again (servo_rate_hz %g)%s\n",
                   rate_.period_us() * 1e-3, setup_.robot.servo_rate_hz,
                   wanted_enabled() ? ": rectification resumes" : "");
    }
  }

  // The robot's path distance (bridge mode, the seam model) must go on as its
  // programmed tool does: a jump (a glitch, a reset per segment, a second
  // pass) would have the seam model place samples where the tool is not and
  // take stale points for fresh ones. One off by more than this is a new path.
  bool path_jumped(const State& st) {
    if (!std::isfinite(st.path_distance)) return false;
    const Eigen::Vector3d tool = chain_.forward_raw(st.programmed.data()).translation();
    const double before = last_path_distance_;
    const Eigen::Vector3d tool_before = last_programmed_tool_;
    last_path_distance_ = st.path_distance;
    last_programmed_tool_ = tool;
    if (!std::isfinite(before)) return false;
    const double travel = (tool - tool_before).norm();
    const double ds = st.path_distance - before;
    if (ds >= -kPathSlackM && ds <= 1.5 * travel + kPathSlackM) return false;
    ++path_jumps_;
    char text[240];
    std::snprintf(text, sizeof text,
                  "path distance went from %.6g m to %.6g m at tick %lld while the programmed tool moved %.3f mm:"
                  " a new path for the seam model, taken over afresh",
                  before, st.path_distance, static_cast<long long>(st.tick), travel * 1e3);
    event_error(text, st.utime);
    reject_.reject("path_distance", last_error_);
    return true;
  }
  static constexpr double kPathSlackM = 0.001;

  // The watchdog (FollowingWatchdog, ControllerSettings::max_following_error_m):
  // a robot that stands still far from the last command sent (its commands
  // lost on the way while its states still come, its external guidance
  // left) would otherwise be sent commands that run on with the program, and
  // jump to them when it follows again.
  bool not_following(const State& st) {
    const Eigen::Vector3d at = chain_.forward_raw(st.measured.data()).translation();
    const Eigen::Vector3d sent = chain_.forward_raw(last_command_.commanded.data()).translation();
    if (!following_.offer(at.data(), sent.data())) return false;
    ++not_following_;
    char text[200];
    std::snprintf(text, sizeof text,
                  "robot not following: at tick %lld its tool is %.3f mm from the command of tick %lld (bound %.3f mm)"
                  " and has stood still for %d ticks",
                  static_cast<long long>(st.tick), following_.error_m() * 1e3,
                  static_cast<long long>(last_command_.tick), following_.config().bound_m * 1e3,
                  following_.config().still_ticks);
    event_error(text, st.utime);
    const auto now = std::chrono::steady_clock::now();
    if (not_following_ == 1 || now - not_following_line_ >= std::chrono::seconds(1)) {
      std::fprintf(stderr, "rectify-controller: %s; taken over again from its measured joints (not following #%lld)\n",
                   last_error_.c_str(), static_cast<long long>(not_following_));
      not_following_line_ = now;
    }
    return true;
  }

  enum class Afresh { kNewStream, kNotFollowing, kNewPath };

  // When `st` continues our last command's ticks within RobotLink's skip: its
  // tool's distance from that command (m), else -1.
  double from_last_command(const State& st) const {
    if (!answered_ || st.tick <= 0 || last_command_.tick > st.tick || st.tick - last_command_.tick > kSameRobotTicks ||
        static_cast<int>(last_command_.commanded.size()) != n_)
      return -1;
    return (chain_.forward_raw(st.measured.data()).translation() -
            chain_.forward_raw(last_command_.commanded.data()).translation())
        .norm();
  }

  // A new stream that is the robot we command, following: it continues our
  // last command and its tool is within the following bound of it (its time
  // stamps stepped, a clock set). Its distance from that command (m), or -1.
  double same_robot_following(const State& st) const {
    const double d = from_last_command(st);
    return following_.config().bound_m > 0 && d >= 0 && d <= following_.config().bound_m ? d : -1;
  }

  // A new robot stream (the first, a restarted robot, or the same robot after
  // this process was paused), or a robot that stopped following: a fresh
  // controller that continues from the joints the robot holds, if they are
  // within the takeover bound. `why`: a new stream (a new robot, or ours
  // re-timed), ours not following its commands, or ours on a new path (the
  // seam model starts again).
  bool take_over(State& st, const std::vector<double>* programmed, Afresh why = Afresh::kNewStream) {
    // On a new path the stream goes on and the robot follows (not_following() is judged first): the
    // command in effect is our last one, whatever the following bound (0: off) or the robot's lag.
    const double following_m = why == Afresh::kNotFollowing ? -1.0
                               : why == Afresh::kNewPath    ? from_last_command(st)
                                                            : same_robot_following(st);
    if (why == Afresh::kNewStream) last_path_distance_ = kNoPathDistance;  // from before a stand-by or refusal
    if (core_used_) fresh_core(/*same_stream=*/why != Afresh::kNewStream);
    if (!programmed_for(st, programmed)) return false;
    core_used_ = true;  // the program has been asked for this tick: a later try needs a fresh one
    rectify_error e = RECTIFY_OK;
    if (st.tick > 0 && following_m >= 0) {
      // The command in effect at the robot is our last one; its measured joints lag it while it moves.
      const Eigen::VectorXd in_effect = Eigen::Map<const Eigen::VectorXd>(last_command_.commanded.data(), n_);
      e = core_->resume(st.programmed, in_effect);
      if (e == RECTIFY_OK && why == Afresh::kNewStream)
        std::fprintf(stderr,
                     "rectify-controller: joined at tick %lld, resuming from its last command (of tick %lld; the"
                     " robot %.3f mm from it, following): %s\n",
                     static_cast<long long>(st.tick), static_cast<long long>(last_command_.tick), following_m * 1e3,
                     rectify_strerror(e));
    } else if (st.tick > 0) {
      // Joining a robot mid-run (a restart of either side): continue from where it is.
      e = core_->resume(st.programmed, st.measured);
      if (e == RECTIFY_OK && why == Afresh::kNewStream)
        std::fprintf(stderr, "rectify-controller: joined at tick %lld, resuming from the measured joints: %s\n",
                     static_cast<long long>(st.tick), rectify_strerror(e));
    } else {
      // At the program start, the first step checks the takeover bound itself.
      e = core_->step(st.tick, st.utime, st.programmed, st.measured, st.path_distance).error;
      first_step_done_ = e == RECTIFY_OK;
    }
    if (e != RECTIFY_OK) {
      if (robot_link_ != Status::ROBOT_REFUSED)
        std::fprintf(stderr, "rectify-controller: not taking over the robot at tick %lld: %s\n",
                     static_cast<long long>(st.tick), rectify_strerror(e));
      robot_link_ = Status::ROBOT_REFUSED;
      event_error(std::string("robot at tick ") + std::to_string(st.tick) + " not taken over: " + rectify_strerror(e),
                  st.utime);
      ++refused_takeovers_;
      reject_.reject("takeover", last_error_);
      publish_status(st.utime, st.tick);
      next_takeover_tick_ = st.tick > std::numeric_limits<int64_t>::max() - kTakeoverRetryTicks
                                ? std::numeric_limits<int64_t>::max()
                                : st.tick + kTakeoverRetryTicks;
      return false;
    }
    reapply_params();
    if (robot_link_ == Status::ROBOT_REFUSED)
      std::fprintf(stderr, "rectify-controller: robot taken over at tick %lld\n", static_cast<long long>(st.tick));
    robot_link_ = Status::ROBOT_LOCKED;
    return true;
  }

  // How late this answer is: published minus when its state was due. A
  // state is due on the schedule of the least delayed of the stream's last
  // kDueWindow arrivals (one servo period a tick). So the states that waited
  // in the socket while this process did not run count as late, though each
  // was handled quickly; a shift of the robot's own schedule (the robot
  // paused) is absorbed after kDueWindow ticks.
  void record_lateness(int64_t tick) {
    using std::chrono::duration_cast;
    using std::chrono::microseconds;
    const auto now = duration_cast<microseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
    const auto arrived = duration_cast<microseconds>(state_arrived_wall_.time_since_epoch()).count();
    const double offset = static_cast<double>(arrived) - static_cast<double>(tick) * servo_period_us_;
    if (due_count_ == 0 || tick != due_tick_ + 1) due_count_ = 0;  // a new stream or a skip: a new schedule
    due_offsets_[due_count_++ % kDueWindow] = offset;
    due_tick_ = tick;
    const double due =
        *std::min_element(due_offsets_.begin(), due_offsets_.begin() + std::min<int64_t>(due_count_, kDueWindow)) +
        static_cast<double>(tick) * servo_period_us_;
    lateness_.add(static_cast<int64_t>(static_cast<double>(now) - due));
  }

  void answer(const State& st) {
    last_tick_ = st.tick;
    last_utime_ = st.utime;
    // take_over() already stepped the first state of a stream at tick 0.
    const CommandSample& cmd =
        first_step_done_ ? core_->last() : core_->step(st.tick, st.utime, st.programmed, st.measured, st.path_distance);
    first_step_done_ = false;
    core_used_ = true;
    sensor_lock_.stepped();
    if (cmd.error != RECTIFY_OK) {
      ++step_errors_;
      event_error(rectify_strerror(cmd.error), st.utime);
      reject_.reject("step", last_error_ + " (tick " + std::to_string(st.tick) + ")");
      // Without a good step there is no command to hold: say nothing rather than something unchecked.
      if (rectify_get_stats(&core_->controller())->steps == 0) return publish_status(st.utime, st.tick);
    }
    rectify::joint_command_t& c = last_command_;
    c.utime = st.utime;
    c.tick = st.tick;
    c.n = n_;
    c.commanded.assign(cmd.commanded.data(), cmd.commanded.data() + n_);
    c.programmed.assign(cmd.programmed.data(), cmd.programmed.data() + n_);
    c.correction.assign(cmd.correction.data(), cmd.correction.data() + n_);
    c.seq = command_seq_++;
    arbiter_.sent(c.tick, c.seq, command_digest(c));
    publish_command();
    record_lateness(st.tick);
    answered_ = true;
    state_log_.note(cmd.out.state, rectify_state_name(cmd.out.state), st.tick, cmd.out.sensor_age_us);
    publish_status(st.utime, st.tick);
    if (o_.exit_at_end && program_ && st.tick >= program_->ticks() - 1) finished_ = true;
  }

  // last_command_ on the command channel; its bytes are kept to know it when it is heard back.
  void publish_command() {
    const int size = last_command_.getEncodedSize();
    command_bytes_.resize(static_cast<size_t>(std::max(0, size)));
    if (size <= 0 || last_command_.encode(command_bytes_.data(), 0, size) != size) return command_bytes_.clear();
    bus_.publish_raw(ch_.joint_command, command_bytes_.data(), command_bytes_.size());
  }

  void on_params(const rectify::rectify_params_t& p) {
    auto refuse = [&](const std::string& why) {
      ++rejected_params_;
      refusal_error("params seq " + std::to_string(p.seq) + " refused: " + why, p.utime);
      reject_.reject("params", last_refusal_);
    };
    // In sequence order. A sender that restarted starts again at seq 0 (rectify_params_t): taken
    // as one when stamped later than what was applied, or after 5 s without PARAMS applied (its
    // clock may differ); from then on its sequence counts, even if this message is refused. A jump
    // far ahead (one message would otherwise lock every later one out) is refused.
    if (p.seq < 0) return refuse("negative seq (a sender counts from 0)");
    const auto now = std::chrono::steady_clock::now();
    if (params_seq_after_ >= 0 && p.seq == 0 &&
        (p.utime > last_params_utime_ || now - last_params_wall_ >= std::chrono::seconds(5))) {
      std::fprintf(stderr, "rectify-controller: params seq 0 after seq %lld: a restarted sender\n",
                   static_cast<long long>(params_seq_after_));
      params_seq_after_ = -1;
    }
    if (p.seq <= params_seq_after_)
      return refuse("not after seq " + std::to_string(params_seq_after_) +
                    " (applied in sequence order only; a restarted sender starts again at 0)");
    const uint64_t ahead = static_cast<uint64_t>(p.seq) - static_cast<uint64_t>(params_seq_after_);
    if (params_seq_after_ >= 0 && ahead > kMaxParamsSeqJump)
      return refuse("seq jumps " + std::to_string(ahead) + " ahead of seq " + std::to_string(params_seq_after_) +
                    " (at most " + std::to_string(kMaxParamsSeqJump) + ")");
    if (p.mode != configured_mode())
      return refuse("mode " + std::to_string(p.mode) + " is not the configured mode " +
                    std::to_string(configured_mode()) + " (the mode is fixed at start: --mode or the scenario)");
    // The scenario loader's ranges (which librectify enforces as well), named.
    const double sensor_rate_hz = setup_.sensor.rate_hz;
    static const char* axis[6] = {"x", "y", "z", "rx", "ry", "rz"};
    for (int i = 0; i < 6; ++i) {
      const std::string bad = check_gains(p.kp[i], p.ki[i] / sensor_rate_hz);
      if (!bad.empty()) return refuse(std::string("axis ") + axis[i] + ": " + bad);
    }
    const rectify_error e = core_->set_gains(p.kp, p.ki);
    if (e != RECTIFY_OK) return refuse(rectify_strerror(e));
    core_->set_enabled(p.enable && !rate_off_);
    std::copy(std::begin(p.kp), std::end(p.kp), applied_kp_.begin());
    std::copy(std::begin(p.ki), std::end(p.ki), applied_ki_.begin());
    applied_enable_ = p.enable;
    have_params_seq_ = true;
    params_seq_after_ = p.seq;
    last_params_utime_ = p.utime;
    last_params_wall_ = now;
    std::fprintf(stderr, "rectify-controller: params seq %lld applied (enable %d, kp_y %.3g, ki_y %.3g 1/s)%s\n",
                 static_cast<long long>(p.seq), p.enable ? 1 : 0, p.kp[1], p.ki[1],
                 p.enable && rate_off_ ? "; rectification stays off while the robot ticks at another rate" : "");
  }

  int8_t configured_mode() const {
    return rectify_get_config(&core_->controller())->mode == RECTIFY_MODE_PREDICTIVE
               ? rectify::rectify_params_t::MODE_PREDICTIVE
               : rectify::rectify_params_t::MODE_PI;
  }

  // STATUS.last_error. A refusal of one message (another sensor's sample,
  // a state or PARAMS refused, a sample librectify refused) may come at the
  // sender's rate: it does not hide an error of the controller's own (robot
  // lost, stood by, not following, a path jump, the tick rate, a refused
  // take-over, a step error) for 2 s of this process's clock; one refused
  // meanwhile is shown once they are over. The counters count both.
  void event_error(std::string text, int64_t utime) {
    last_error_ = std::move(text);
    last_error_utime_ = utime;
    last_event_wall_ = std::chrono::steady_clock::now();
    have_event_ = true;
    refusal_hidden_ = false;  // refusals before it are older news
  }
  const std::string& refusal_error(std::string text, int64_t utime) {
    last_refusal_ = std::move(text);
    last_refusal_utime_ = utime;
    refusal_hidden_ = true;
    show_refusal_after_event();
    return last_refusal_;
  }
  void show_refusal_after_event() {
    if (!refusal_hidden_ || (have_event_ && std::chrono::steady_clock::now() - last_event_wall_ < kEventShownFor))
      return;
    last_error_ = last_refusal_;
    last_error_utime_ = last_refusal_utime_;
    have_event_ = refusal_hidden_ = false;
  }
  static constexpr std::chrono::seconds kEventShownFor{2};

  int64_t state_refusals() const {
    return wrong_length_ + nonfinite_states_ + rejected_jump_ + step_errors_ + path_jumps_;
  }

  void publish_status(int64_t utime, int64_t tick) {
    last_status_wall_ = std::chrono::steady_clock::now();
    refusals_at_status_ = state_refusals();
    const rectify_step_output& o = core_->last().out;
    const StatsTotals& st = totals();
    rectify::rectify_status_t s{};
    s.utime = utime;
    s.seq = status_seq_++;
    s.tick = tick;
    s.state = static_cast<int8_t>(o.state);
    s.enabled = rectify_is_enabled(&core_->controller()) != 0;
    s.mode = configured_mode();
    for (int i = 0; i < 6; ++i) {
      s.x_error[i] = o.x_error[i];
      s.task_correction[i] = o.task_correction[i];
      s.integral[i] = o.integral[i];
    }
    s.limits = static_cast<int32_t>(o.limits);
    s.task_limited_axes = static_cast<int32_t>(o.task_limited_axes);
    s.position_limited_joints = static_cast<int32_t>(o.position_limited_joints);
    s.manipulability = o.manipulability;
    s.damping = o.damping;
    for (int i = 0; i < 3; ++i) s.tool_position[i] = o.tool_position[i];
    s.sensor_age_us = o.sensor_age_us;
    s.measurements_accepted = st.measurements_accepted;
    s.measurements_empty = st.measurements_empty;
    s.rejected_nonfinite = st.rejected[RECTIFY_E_MEAS_NONFINITE] + nonfinite_states_;
    s.rejected_implausible = st.rejected[RECTIFY_E_MEAS_IMPLAUSIBLE];
    s.rejected_duplicate = st.rejected[RECTIFY_E_MEAS_DUPLICATE];
    s.rejected_out_of_order = st.rejected[RECTIFY_E_MEAS_OUT_OF_ORDER];
    s.rejected_future = st.rejected[RECTIFY_E_MEAS_FUTURE];
    s.rejected_mask = st.rejected[RECTIFY_E_MEAS_MASK];
    s.rejected_wrong_length = wrong_length_;
    s.rejected_stale = 0;  // superseded by rejected_jump (states off the locked stream)
    s.steps = rectify_get_stats(&core_->controller())->steps;  // the live controller's: 0 again at a take-over
    s.step_errors = step_errors_;
    s.kinematics_faults = st.kinematics_faults;
    show_refusal_after_event();
    s.last_error = last_error_.substr(0, 255);  // receivers refuse longer strings (lcm_wire.hpp)
    s.last_error_utime = last_error_utime_;
    s.rejected_malformed = malformed_.total();
    s.rejected_jump = rejected_jump_;
    s.rejected_params = rejected_params_;
    s.rejected_seq_jump = st.rejected[RECTIFY_E_MEAS_SEQ_JUMP];
    s.servo_gaps = st.servo_gaps;
    s.command_step_limited = st.command_step_limited;
    s.robot_link = robot_link_;
    s.deadline_misses = lateness_.over_budget();
    s.worst_lateness_us = lateness_.worst_us();
    s.robot_timeouts = robot_timeouts_;
    s.foreign_commands = arbiter_.foreign_heard();
    s.rejected_other_sensor = sensor_lock_.refused_count();
    s.seam_flags = static_cast<int32_t>(o.seam_flags);
    s.seam_points = st.seam_points;
    s.seam_overflows = st.seam_overflows;
    s.seam_unplaced = st.seam_unplaced;
    s.path_jumps = path_jumps_;
    s.robot_period_us = rate_.period_us();
    s.tick_rate_off = rate_.off_windows();
    bus_.publish(ch_.status, &s);
  }

  // Copies: a caller's options and channels need not outlive the constructor.
  const ControllerOptions o_;
  const ControllerSetup setup_;
  const Channels ch_;
  MessageBus bus_;
  Chain chain_;
  std::unique_ptr<ControllerCore> core_;
  StatsTotals totals_;                                // librectify's counters over every core_ so far (totals())
  std::unique_ptr<ProgramPlayer> program_;            // scenario mode only
  bool core_used_ = false;                            // core_ has seen a state: a new stream needs a fresh one
  bool first_step_done_ = false;                      // take_over() stepped the state answer() is about to answer
  static constexpr int64_t kTakeoverRetryTicks = 25;  // a refused robot is tried again this often
  static constexpr int64_t kSameRobotTicks = 25;      // RobotLinkConfig::max_tick_skip
  // Listened for other controllers' commands before a take-over from the measured joints: an answer up
  // to this late is heard (a sanitized controller on a loaded 2-core machine: up to 14 ms measured).
  static constexpr int64_t kListenUs = 40000;
  int64_t listen_ticks_ = 10;
  bool listening_ = false;  // a new stream, not taken over yet (see on_state)
  int64_t listen_until_tick_ = 0;
  int64_t last_offered_tick_ = -1;  // the tick of the last state judged by link_
  int64_t next_takeover_tick_ = 0;
  RobotLink link_;
  int8_t robot_link_ = Status::ROBOT_NONE;
  int n_ = 0;
  int64_t last_tick_ = 0, last_utime_ = 0;
  std::chrono::steady_clock::time_point last_state_wall_;     // the last state of the robot's stream
  std::chrono::steady_clock::time_point state_arrived_wall_;  // the state being handled
  std::chrono::steady_clock::time_point last_status_wall_;
  int64_t refused_since_accepted_ = 0;   // joint states refused since last_state_wall_
  int64_t repeated_since_accepted_ = 0;  // and states that were the last one again
  int64_t refusals_at_status_ = 0;       // state_refusals() when the last STATUS went out
  const bool seam_mode_ = setup_.controller.mode == "seam";
  double last_path_distance_ = kNoPathDistance;  // bridge mode: of the last state answered (path_jumped)
  Eigen::Vector3d last_programmed_tool_ = Eigen::Vector3d::Zero();
  int64_t path_jumps_ = 0;
  TickRateWatch rate_;
  bool rate_off_ = false;  // the last complete window measured another tick period
  bool finished_ = false;
  bool answered_ = false;
  rectify::joint_command_t last_command_{};
  std::vector<uint8_t> command_bytes_;  // last_command_ as published
  int64_t command_seq_ = 0, status_seq_ = 0;
  int64_t wrong_length_ = 0, nonfinite_states_ = 0, step_errors_ = 0;
  int64_t rejected_jump_ = 0, rejected_params_ = 0, refused_takeovers_ = 0;
  LatenessRecord lateness_;  // JOINT_COMMAND published after its state was due (record_lateness)
  int64_t servo_period_us_ = 0;
  static constexpr int kDueWindow = 25;
  std::array<double, kDueWindow> due_offsets_{};  // arrival - tick x servo period (steady clock, us)
  int64_t due_count_ = 0, due_tick_ = 0;
  int64_t robot_timeouts_ = 0;
  int64_t not_following_ = 0;
  FollowingWatchdog following_;
  CommandArbiter arbiter_;
  bool standby_robot_lost_ = false;  // said once while standing by, until the robot is heard again
  SensorLock sensor_lock_;
  int64_t foreign_tick_ = 0, foreign_seq_ = 0;  // the last other controller's command heard
  TrackingStateLog state_log_{"rectify-controller"};
  std::chrono::steady_clock::time_point not_following_line_{};
  bool have_params_seq_ = false;
  std::array<double, 6> applied_kp_{}, applied_ki_{};  // the last PARAMS applied (if have_params_seq_)
  bool applied_enable_ = true;
  int64_t params_seq_after_ = -1;  // PARAMS apply only with a later seq (-1: any)
  int64_t last_params_utime_ = 0;
  std::chrono::steady_clock::time_point last_params_wall_;
  static constexpr uint64_t kMaxParamsSeqJump = 1000000;  // PARAMS lost in a row, at most
  std::string last_error_;
  int64_t last_error_utime_ = 0;
  std::string last_refusal_;  // the latest refusal's text, whether last_error shows it or not
  int64_t last_refusal_utime_ = 0;
  bool refusal_hidden_ = false;  // last_refusal_ came while an event was shown
  bool have_event_ = false;      // last_error is an error of the controller's own, since last_event_wall_
  std::chrono::steady_clock::time_point last_event_wall_;
  RejectLog reject_;
  MalformedCounter malformed_;
};

ControllerNode::ControllerNode(const ControllerOptions& o, const ControllerSetup& setup, const Channels& ch,
                               lcm::LCM& lcm)
    : impl_(std::make_unique<Impl>(o, setup, ch, lcm)) {}
ControllerNode::~ControllerNode() = default;
int ControllerNode::run() { return impl_->run(); }

}  // namespace rectify::apps

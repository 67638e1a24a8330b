#include "sim/sim_node.hpp"

#include <rectify/joint_command_t.hpp>
#include <rectify/joint_state_t.hpp>
#include <rectify/rectify_status_t.hpp>
#include <rectify/robot_state_t.hpp>
#include <rectify/seam_offset_t.hpp>
#include <rectify/sim_truth_t.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include "common/lcm_wire.hpp"
#include "common/message_bus.hpp"
#include "rectify_sim/closed_loop.hpp"
#include "rectify_sim/command_guard.hpp"
#include "rectify_sim/plant.hpp"
#include "rectify_control/program.hpp"

namespace rectify::apps {

using namespace rectify;
using namespace rectify::control;
using namespace rectify::sim;
using Clock = std::chrono::steady_clock;

class SimNode::Impl {
 public:
  Impl(const SimOptions& o, const Scenario& s, const Channels& ch, lcm::LCM& lcm)
      : o_(o),
        ch_(ch),
        bus_(lcm, "rectify-sim"),
        reject_("rectify-sim"),
        malformed_(&reject_),
        fault_rng_(o.fault_seed),
        chain_(Chain::from_urdf_file(Scenario::resolve(s.robot.urdf), s.robot.base_link, s.robot.tool_link)),
        guard_(chain_, guard_limits(s)) {
    // The robot's program: where the arm starts, and (bridge mode) what the
    // robot streams as its programmed joints every tick, as a real robot
    // controller plays its taught program. The same program a scenario-mode
    // controller plays.
    program_ = std::make_unique<ProgramPlayer>(chain_, s.seam, s.program, s.robot.servo_rate_hz);
    ticks_ = program_->ticks();
    if (o.duration_s > 0) ticks_ = static_cast<int64_t>(o.duration_s * s.robot.servo_rate_hz);
    plant_ = std::make_unique<Plant>(s, chain_, program_->start_joints());
    n_ = plant_->arm().num_joints();
    held_ = program_->start_joints();
    in_effect_ = held_;
    lockstep_ = o.mode == "lockstep";
    tick_late_ = LatenessRecord(plant_->servo_period_us() / 4);
    timeout_ = std::chrono::microseconds(
        static_cast<int64_t>((o.command_timeout_ms > 0 ? o.command_timeout_ms : (lockstep_ ? 2000.0 : 100.0)) * 1e3));
    if (!o.loop_socket.empty()) bus_.open_loop_socket(o.loop_socket, MessageBus::Role::kListen, ch_.servo_loop());
    subscribe_checked<rectify::joint_command_t>(
        bus_, ch_.joint_command, [this](const rectify::joint_command_t& c) { on_command(c); }, malformed_);
    subscribe_checked<rectify::rectify_status_t>(
        bus_, ch_.status, [this](const rectify::rectify_status_t&) { controller_seen_ = true; }, malformed_);
  }

  static std::string json_escaped(const std::string& text) {
    std::string out;
    for (const char ch : text) {
      if (ch == '"' || ch == '\\') out += '\\';
      if (static_cast<unsigned char>(ch) < 0x20) continue;  // control characters: dropped
      out += ch;
    }
    return out;
  }

  static CommandGuardLimits guard_limits(const Scenario& s) {
    CommandGuardLimits g;
    g.servo_period_s = 1.0 / s.robot.servo_rate_hz;
    g.max_step_m = s.robot.max_command_step_m;
    g.max_step_rad = s.robot.max_command_step_rad;
    return g;
  }

  // The loop, with any failure in it reported and the run's records kept:
  // report() still writes the summary and the CSV of what ran.
  int run() {
    try {
      return run_loop();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "error: rectify-sim stopped at tick %lld: %s\n", static_cast<long long>(plant_->tick()),
                   e.what());
      error_ = e.what();
      return 1;
    }
  }

  int run_loop() {
    if (lockstep_ && !wait_for_controller()) return 3;
    const auto period = std::chrono::microseconds(plant_->servo_period_us());
    const auto t_start = Clock::now();
    auto next = t_start;
    last_command_wall_ = t_start;
    for (int64_t k = 0; k < ticks_ && !rectify::apps::stop_requested(); ++k) {
      TickRecord rec = publish_tick();
      const auto t_pub = t_state_published_;
      got_command_ = false;
      if (lockstep_) {
        // Re-publish the state now and then: a lost packet must not stall the
        // run. The first state soon: a controller answers a robot only once a
        // second state has confirmed it (a stray packet is not a robot).
        auto give_up = t_pub + timeout_;
        auto republish = t_pub + std::chrono::milliseconds(k == 0 ? 20 : 200);
        while (!got_command_ && !rectify::apps::stop_requested()) {
          const auto now = Clock::now();
          if (now >= give_up) break;
          if (now >= republish) {
            publish_state();
            republish = now + std::chrono::milliseconds(200);
          }
          const auto wait = std::min(give_up, republish) - now;
          bus_.handle_timeout(
              std::max(1, static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(wait).count())));
        }
      } else {
        next += period;
        // Fallen far behind the wall clock (this process was stopped, or
        // starved): do not race through the missed ticks without commands,
        // go on from now. Simulated time pauses with the process.
        if (Clock::now() - next > 5 * period) {
          ++stalls_;
          reject_.reject(
              "stall",
              "fell " +
                  std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - next).count()) +
                  " ms behind the wall clock at tick " + std::to_string(k) +
                  " (was the process stopped?); going on from now, not catching up");
          next = Clock::now() + period;
          last_command_wall_ = Clock::now();  // our pause is not the controller's silence
        }
        while (!got_command_ && !rectify::apps::stop_requested()) {
          const auto now = Clock::now();
          if (now >= next) break;
          const int ms =
              static_cast<int>(std::chrono::duration_cast<std::chrono::microseconds>(next - now).count() / 1000);
          if (ms < 1) {
            while (bus_.handle_timeout(0) > 0 && !got_command_) {
            }
            if (!got_command_)
              std::this_thread::sleep_until(std::min(next, Clock::now() + std::chrono::microseconds(100)));
          } else {
            bus_.handle_timeout(ms);
          }
        }
      }
      const auto t_now = Clock::now();
      if (got_command_) {
        latencies_us_.push_back(std::chrono::duration<double, std::micro>(t_cmd_ - t_pub).count());
        if (timed_out_) {
          std::fprintf(stderr, "rectify-sim: commands resumed at tick %lld after %.0f ms\n", static_cast<long long>(k),
                       std::chrono::duration<double, std::milli>(t_now - last_command_wall_).count());
          timed_out_ = false;
        }
        last_command_wall_ = t_now;
        ever_commanded_ = true;
      } else {
        // Before the first command the controller has not taken the robot
        // over yet (it answers only once a second state confirmed it).
        ++(ever_commanded_ ? missed_ : before_first_command_);
        // Before the first command there is none to hold: those ticks are counted apart.
        if (ever_commanded_ && !timed_out_ && t_now - last_command_wall_ >= timeout_) {
          timed_out_ = true;
          ++timeouts_;
          std::fprintf(
              stderr, "rectify-sim: command timeout: no %s for %.0f ms at tick %lld, holding the last command\n",
              ch_.joint_command.c_str(), std::chrono::duration<double, std::milli>(t_now - last_command_wall_).count(),
              static_cast<long long>(k));
        }
      }
      rec.moving = have_programmed_ && programmed_ != last_programmed_;
      last_programmed_ = programmed_;
      records_.push_back(rec);
      plant_->command(held_);
      in_effect_ = held_;
      plant_->advance();
      if (!lockstep_) {
        sleep_until_deadline(next);
        tick_late_.add(std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - next).count());
      } else if (o_.max_rtf > 0) {
        std::this_thread::sleep_until(
            t_start + std::chrono::duration_cast<Clock::duration>(
                          std::chrono::duration<double>((k + 1) * plant_->servo_period_us() * 1e-6 / o_.max_rtf)));
      }
    }
    wall_s_ = std::chrono::duration<double>(Clock::now() - t_start).count();
    return 0;
  }

  void report() {
    RunSummary m = summarise(records_);
    m.wall_s = wall_s_;
    m.rays_per_measurement = plant_->captures() ? static_cast<double>(plant_->rays_cast()) / plant_->captures() : 0;
    std::sort(latencies_us_.begin(), latencies_us_.end());
    auto pct = [&](double p) {
      return latencies_us_.empty()
                 ? 0.0
                 : latencies_us_[std::min(latencies_us_.size() - 1, static_cast<size_t>(p * latencies_us_.size()))];
    };
    const long cmd_rejects = reject_.count("wrong_length") + reject_.count("nonfinite") + reject_.count("stale_tick");
    if (!o_.quiet) {
      std::printf("rectify-sim (%s): %lld ticks, %.1f s simulated in %.2f s wall (real-time factor %.1f)\n",
                  o_.mode.c_str(), static_cast<long long>(records_.size()), m.simulated_s, m.wall_s,
                  m.simulated_s / std::max(1e-9, m.wall_s));
      std::printf("  lateral x_E   measured RMS %.4f mm, max %.4f mm (%lld samples) | true RMS %.4f mm, max %.4f mm\n",
                  m.rms_measured_mm, m.max_measured_mm, static_cast<long long>(m.samples_measured), m.rms_true_mm,
                  m.max_true_mm);
      std::printf(
          "  state-to-command latency p50 %.0f us, p99 %.0f us, max %.0f us; missed servo deadlines %lld (and %lld"
          " ticks before the first command); command timeouts %lld; rejected commands %ld\n",
          pct(0.5), pct(0.99), latencies_us_.empty() ? 0.0 : latencies_us_.back(), static_cast<long long>(missed_),
          static_cast<long long>(before_first_command_), static_cast<long long>(timeouts_), cmd_rejects);
      std::printf(
          "  commands followed at the robot's limits %lld; refused packets %lld; stalls %lld; LCM sends lost %lld;"
          " conflicting commands (two controllers?) %lld\n",
          static_cast<long long>(limited_commands_), static_cast<long long>(malformed_.total()),
          static_cast<long long>(stalls_), static_cast<long long>(bus_.lcm_send_failures()),
          static_cast<long long>(conflicting_commands_));
      if (bus_.loop_socket_open()) std::printf("  %s\n", bus_.loop_summary().c_str());
      if (!lockstep_)
        std::printf("  %s; tick start after its deadline p99 %lld us, max %lld us; later than %lld us: %lld ticks\n",
                    o_.realtime_in_effect.c_str(), static_cast<long long>(tick_late_.percentile_us(0.99)),
                    static_cast<long long>(tick_late_.worst_us()), static_cast<long long>(tick_late_.budget_us()),
                    static_cast<long long>(tick_late_.over_budget()));
    }
    reject_.flush();
    if (!o_.csv.empty()) write_csv(o_.csv, records_);
    if (!o_.summary.empty()) {
      std::ostringstream extra;
      extra.precision(12);
      extra << "\"mode\": \"" << o_.mode << "\", \"ticks\": " << records_.size() << ", \"latency_p50_us\": " << pct(0.5)
            << ", \"latency_p99_us\": " << pct(0.99)
            << ", \"latency_max_us\": " << (latencies_us_.empty() ? 0.0 : latencies_us_.back())
            << ", \"missed_deadlines\": " << missed_ << ", \"ticks_before_first_command\": " << before_first_command_
            << ", \"command_timeouts\": " << timeouts_ << ", \"rejected_commands\": " << cmd_rejects
            << ", \"seam_published\": " << seam_seq_ << ", \"state_published\": " << state_seq_
            << ", \"truth_published\": " << truth_seq_ << ", \"robot_state_published\": " << robot_state_seq_
            << ", \"limited_commands\": " << limited_commands_ << ", \"rejected_malformed\": " << malformed_.total()
            << ", \"stalls\": " << stalls_ << ", \"lcm_send_failures\": " << bus_.lcm_send_failures()
            << ", \"conflicting_commands\": " << conflicting_commands_ << ", \"realtime\": \""
            << json_escaped(o_.realtime_in_effect) << "\", \"tick_lateness_p99_us\": " << tick_late_.percentile_us(0.99)
            << ", \"tick_lateness_max_us\": " << tick_late_.worst_us()
            << ", \"late_ticks\": " << tick_late_.over_budget();
      if (bus_.loop_socket_open()) {
        const LoopSocketStats& l = bus_.loop_stats();
        extra << ", \"loop_socket\": {\"frames_received\": " << l.frames_received
              << ", \"frames_sent\": " << l.frames_sent << ", \"refused_frames\": " << l.refused_frames
              << ", \"lost_frames\": " << l.lost_frames << ", \"connections\": " << l.connections
              << ", \"disconnects\": " << l.disconnects << ", \"refused_peers\": " << l.refused_peers << "}";
      }
      extra << ", \"error\": \"" << json_escaped(error_) << "\"";
      std::ofstream f(o_.summary);
      f << summary_json(m, extra.str());
      f.close();
      if (f.fail()) throw std::runtime_error("--summary-json: cannot write " + o_.summary);
    }
  }

 private:
  bool wait_for_controller() {
    const auto give_up = Clock::now() + std::chrono::duration<double>(o_.wait_controller_s);
    const std::string where = bus_.loop_socket_open() ? "the loop socket " + bus_.loop_socket_path() : ch_.status;
    if (!o_.quiet) std::fprintf(stderr, "rectify-sim: lockstep: waiting for a controller on %s ...\n", where.c_str());
    while (!controller_seen_ && Clock::now() < give_up && !rectify::apps::stop_requested()) bus_.handle_timeout(50);
    if (!controller_seen_) {
      std::fprintf(stderr,
                   "rectify-sim: no controller status on %s within %.0f s (start rectify-controller with the "
                   "same --lcm-url, channels%s)\n",
                   where.c_str(), o_.wait_controller_s, bus_.loop_socket_open() ? " and --loop-socket" : "");
      return false;
    }
    return true;
  }

  TickRecord publish_tick() {
    TickRecord rec;
    rec.tick = plant_->tick();
    rec.t_s = static_cast<double>(plant_->utime()) * 1e-6;
    SeamMeasurement m;
    while (plant_->pop_delivered(m)) {
      if (o_.sensor_stop_s >= 0 && static_cast<double>(m.capture_utime) * 1e-6 >= o_.sensor_stop_s) continue;
      if (o_.drop_seam > 0 && uniform_(fault_rng_) < o_.drop_seam) continue;
      const bool dup = o_.duplicate_seam > 0 && uniform_(fault_rng_) < o_.duplicate_seam;
      const bool hold_back = o_.reorder_seam > 0 && !held_back_ && uniform_(fault_rng_) < o_.reorder_seam;
      if (hold_back) {
        held_back_msg_ = m;
        held_back_ = true;
        continue;
      }
      publish_seam(m, rec);
      if (dup) publish_seam(m, rec);
      if (held_back_) {  // now older than what was just sent: arrives out of order
        publish_seam(held_back_msg_, rec);
        held_back_ = false;
      }
    }
    const TruthSample t = plant_->truth();
    rec.path_distance_m = t.path_distance;
    rec.true_y_m = t.error[1];
    rec.true_z_m = t.error[2];
    rec.true_rx_rad = t.error[3];
    rec.true_ry_rad = t.error[4];
    if (t.sensor_plane_found) rec.sensor_plane_true_y_m = t.sensor_plane_error[1];
    rectify::sim_truth_t truth{};
    truth.utime = stamp(t.utime);
    truth.seq = truth_seq_++;
    truth.tick = plant_->tick();
    for (int i = 0; i < 6; ++i) truth.true_error[i] = t.error[i];
    truth.path_distance = t.path_distance;
    for (int i = 0; i < 3; ++i) truth.tool_position[i] = t.tool_position[i];
    bus_.publish(ch_.sim_truth, &truth);
    publish_state();
    return rec;
  }

  // A time stamp as the cell's clock gives it (--fault-clock-rate, --fault-clock-step-ms).
  int64_t stamp(int64_t utime) const {
    const double t_us = static_cast<double>(utime), until_us = o_.clock_rate_until_s * 1e6;
    const int64_t on_clock =
        o_.clock_rate == 1.0
            ? utime
            : static_cast<int64_t>(
                  std::llround(t_us < until_us ? t_us * o_.clock_rate : until_us * o_.clock_rate + t_us - until_us));
    if (o_.clock_step_ms == 0 || static_cast<double>(utime) < o_.clock_step_at_s * 1e6) return on_clock;
    return on_clock + static_cast<int64_t>(std::llround(o_.clock_step_ms * 1e3));
  }

  void publish_seam(const SeamMeasurement& m, TickRecord& rec) {
    rectify::seam_offset_t msg{};
    msg.utime = stamp(m.capture_utime);
    msg.seq = m.seq;
    for (int i = 0; i < 6; ++i) msg.offset[i] = m.offset[i];
    msg.valid_mask = static_cast<int32_t>(m.valid_mask);
    msg.quality = m.quality;
    msg.sensor_id = rectify::kSimulatedSensorId;
    bus_.publish(ch_.seam_offset, &msg);
    ++seam_seq_;
    rec.measured = true;
    rec.measured_valid = (m.valid_mask & (kAxisY | kAxisZ)) != 0;
    rec.measured_y_m = m.offset[1];
    rec.measured_z_m = m.offset[2];
    rec.measured_capture_utime = m.capture_utime;
  }

  void publish_state() {
    const JointStateSample js = plant_->joint_state();
    t_state_published_ = Clock::now();  // before the sends: the answer may beat publish()'s return
    if (o_.robot_state) {
      const Eigen::VectorXd& q = program_->joints_at_tick(js.tick);
      rectify::robot_state_t rs{};
      rs.utime = stamp(js.utime);
      rs.tick = js.tick;
      rs.n = n_;
      rs.measured.assign(js.position.data(), js.position.data() + n_);
      rs.programmed.assign(q.data(), q.data() + n_);
      rs.path_distance = program_->path_distance(static_cast<double>(js.tick) * program_->servo_period_s());
      if (o_.path_jump_m != 0 && static_cast<double>(js.utime) >= o_.path_jump_at_s * 1e6 &&
          (o_.path_jump_ticks == 0 || path_jumped_ticks_++ < o_.path_jump_ticks))
        rs.path_distance += o_.path_jump_m;
      rs.has_path_distance = true;
      rs.seq = robot_state_seq_++;
      bus_.publish(ch_.robot_state, &rs);
    }
    rectify::joint_state_t msg{};
    msg.utime = stamp(js.utime);
    msg.tick = js.tick;
    msg.n = n_;
    msg.names = plant_->arm().joint_names();
    msg.position.assign(js.position.data(), js.position.data() + n_);
    msg.velocity.assign(js.velocity.data(), js.velocity.data() + n_);
    msg.seq = state_seq_++;
    bus_.publish(ch_.joint_state, &msg);
  }

  void on_command(const rectify::joint_command_t& cmd) {
    const rectify::joint_command_t* c = &cmd;
    if (c->n != n_ || static_cast<int>(c->commanded.size()) != n_ || static_cast<int>(c->programmed.size()) != n_)
      return reject_.reject("wrong_length", "n = " + std::to_string(c->n) + ", robot has " + std::to_string(n_));
    if (!rectify::apps::finite_all(c->commanded.data(), c->commanded.size()) ||
        !rectify::apps::finite_all(c->programmed.data(), c->programmed.size()))
      return reject_.reject("nonfinite", "tick " + std::to_string(c->tick));
    const int64_t now_tick = plant_->tick();
    if (c->tick == last_applied_tick_) {
      if (c->seq == applied_seq_ && c->commanded == applied_commanded_) return;  // a re-published answer
      // Another command for a tick already followed: two controllers answer this robot's states.
      ++conflicting_commands_;
      return reject_.reject("conflicting_command",
                            "a second command for tick " + std::to_string(c->tick) + " (seq " + std::to_string(c->seq) +
                                ", the one followed seq " + std::to_string(applied_seq_) +
                                ") that differs from it: is another controller commanding this robot?");
    }
    // A command is for this tick (lockstep) or at most kMaxCommandAgeTicks old
    // (real time: late is better than nothing, stale is not).
    if (c->tick > now_tick || c->tick <= last_applied_tick_ || (lockstep_ && c->tick != now_tick) ||
        c->tick < now_tick - kMaxCommandAgeTicks)
      return reject_.reject("stale_tick",
                            "command for tick " + std::to_string(c->tick) + " at tick " + std::to_string(now_tick));
    const Eigen::VectorXd wanted = Eigen::Map<const Eigen::VectorXd>(c->commanded.data(), n_);
    if (const uint32_t limited = guard_.limit(in_effect_, wanted, held_)) {
      ++limited_commands_;
      reject_.reject(limited & CommandGuard::kToolStep ? "command_step_limited" : "command_speed_limited",
                     "command for tick " + std::to_string(c->tick) + " moves " +
                         std::to_string((chain_.forward_raw(wanted.data()).translation() -
                                         chain_.forward_raw(in_effect_.data()).translation())
                                            .norm() *
                                        1e3) +
                         " mm at the tool; followed at the robot's limits");
    }
    programmed_ = Eigen::Map<const Eigen::VectorXd>(c->programmed.data(), n_);
    have_programmed_ = last_programmed_.size() == n_;
    if (last_programmed_.size() != n_) last_programmed_ = programmed_;
    last_applied_tick_ = c->tick;
    applied_seq_ = c->seq;
    applied_commanded_ = c->commanded;
    if (c->tick == now_tick) {
      got_command_ = true;
      t_cmd_ = Clock::now();
    }
  }

  // Copies: a caller's options and channels need not outlive the constructor.
  const SimOptions o_;
  const Channels ch_;
  MessageBus bus_;
  rectify::apps::RejectLog reject_;
  MalformedCounter malformed_;
  std::unique_ptr<Plant> plant_;
  int n_ = 0;
  int64_t ticks_ = 0;
  bool lockstep_ = true;
  std::chrono::microseconds timeout_{100000};
  Eigen::VectorXd held_, programmed_, last_programmed_;
  bool have_programmed_ = false;
  int64_t last_applied_tick_ = -1;
  int64_t applied_seq_ = -1;               // of the command followed for last_applied_tick_
  std::vector<double> applied_commanded_;  // its joints
  int64_t conflicting_commands_ = 0;       // other commands for a tick already followed
  bool got_command_ = false, timed_out_ = false, controller_seen_ = false;
  Clock::time_point t_cmd_, last_command_wall_, t_state_published_;
  std::vector<double> latencies_us_;
  std::vector<TickRecord> records_;
  int64_t missed_ = 0, timeouts_ = 0, before_first_command_ = 0;
  bool ever_commanded_ = false;
  // Real time: how late each tick started against its absolute deadline
  // (counted over a quarter period).
  LatenessRecord tick_late_;
  int64_t seam_seq_ = 0, state_seq_ = 0, truth_seq_ = 0, robot_state_seq_ = 0;
  int64_t path_jumped_ticks_ = 0;  // ROBOT_STATEs published with the path-distance fault so far
  std::unique_ptr<ProgramPlayer> program_;
  double wall_s_ = 0;
  std::mt19937_64 fault_rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  bool held_back_ = false;
  SeamMeasurement held_back_msg_;
  Chain chain_;
  CommandGuard guard_;
  static constexpr int64_t kMaxCommandAgeTicks = 25;
  Eigen::VectorXd in_effect_;  // the command the plant follows now (the guard measures from it)
  int64_t limited_commands_ = 0, stalls_ = 0;
  std::string error_;
};

SimNode::SimNode(const SimOptions& o, const Scenario& s, const Channels& ch, lcm::LCM& lcm)
    : impl_(std::make_unique<Impl>(o, s, ch, lcm)) {}
SimNode::~SimNode() = default;
int SimNode::run() { return impl_->run(); }
void SimNode::report() { impl_->report(); }

}  // namespace rectify::apps

#include "controller/controller_node.hpp"

#include <rectify/joint_command_t.hpp>
#include <rectify/joint_state_t.hpp>
#include <rectify/rectify_params_t.hpp>
#include <rectify/rectify_status_t.hpp>
#include <rectify/seam_offset_t.hpp>

#include <chrono>
#include <cstdio>

#include "rectify_sim/controller_core.hpp"

namespace rectify::apps {

using namespace rectify::sim;

class ControllerNode::Impl {
 public:
  Impl(const ControllerOptions& o, const Scenario& s, const Channels& ch, lcm::LCM& lcm)
      : o_(o),
        ch_(ch),
        lcm_(lcm),
        chain_(Chain::from_urdf_file(Scenario::resolve(s.robot.urdf), s.robot.base_link, s.robot.tool_link)),
        core_(s, chain_),
        axes_(s.controller.axes),
        reject_("rectify-controller") {
    n_ = chain_.dof();
    lcm_.subscribe(ch_.joint_state, &Impl::on_state, this);
    lcm_.subscribe(ch_.seam_offset, &Impl::on_seam, this);
    lcm_.subscribe(ch_.params, &Impl::on_params, this);
  }

  int run() {
    auto next_hello = std::chrono::steady_clock::now();
    while (!rectify::apps::stop_requested() && !finished_) {
      // Until the robot talks, say we are here (a lockstep simulator waits for this).
      if (last_tick_ < 0 && std::chrono::steady_clock::now() >= next_hello) {
        publish_status(0, 0);
        next_hello += std::chrono::milliseconds(100);
      }
      lcm_.handleTimeout(50);
    }
    if (!o_.quiet) {
      const rectify_stats* st = rectify_get_stats(&core_.controller());
      std::printf("rectify-controller: %u steps, %u measurements accepted, %u empty frames; rejected:", st->steps,
                  st->measurements_accepted, st->measurements_empty);
      for (int e = 1; e < RECTIFY_E_COUNT_; ++e)
        if (st->rejected[e]) std::printf(" %s %u;", rectify_strerror(static_cast<rectify_error>(e)), st->rejected[e]);
      for (const auto& [reason, n] : reject_.counts()) std::printf(" %s %ld;", reason.c_str(), n);
      std::printf("\n");
    }
    return 0;
  }

 private:
  void on_seam(const lcm::ReceiveBuffer*, const std::string&, const rectify::seam_offset_t* m) {
    const rectify_error e = core_.on_seam(m->utime, m->seq, static_cast<uint32_t>(m->valid_mask), m->offset);
    if (e != RECTIFY_OK) {
      last_error_ = rectify_strerror(e);
      last_error_utime_ = m->utime;
      reject_.reject("seam", std::string(rectify_strerror(e)) + " (seq " + std::to_string(m->seq) + ")");
    }
  }

  void on_state(const lcm::ReceiveBuffer*, const std::string&, const rectify::joint_state_t* js) {
    if (js->n != n_ || static_cast<int>(js->position.size()) != n_) {
      ++wrong_length_;
      last_error_ = "joint state with " + std::to_string(js->n) + " joints, robot has " + std::to_string(n_);
      return reject_.reject("wrong_length", last_error_);
    }
    if (!rectify::apps::finite_all(js->position.data(), js->position.size())) {
      ++nonfinite_states_;
      last_error_ = "joint state with non-finite positions";
      return reject_.reject("nonfinite", last_error_ + " (tick " + std::to_string(js->tick) + ")");
    }
    if (js->tick == last_tick_) {  // re-published state: answer it again, identically
      lcm_.publish(ch_.joint_command, &last_command_);
      return;
    }
    if (js->tick < last_tick_) {
      ++stale_states_;
      last_error_ = "joint state for tick " + std::to_string(js->tick) + " after tick " + std::to_string(last_tick_);
      return reject_.reject("stale", last_error_);
    }
    const Eigen::VectorXd measured = Eigen::Map<const Eigen::VectorXd>(js->position.data(), n_);
    if (last_tick_ < 0 && js->tick > 0) {
      // Joining a robot mid-run (e.g. after a restart): continue from where it is.
      const Eigen::VectorXd& q = core_.program().joints_at_tick(js->tick);
      const rectify_error e = core_.resume(q, measured);
      std::fprintf(stderr, "rectify-controller: joined at tick %lld, resuming from the measured joints: %s\n",
                   static_cast<long long>(js->tick), rectify_strerror(e));
    }
    last_tick_ = js->tick;
    const CommandSample& cmd = core_.on_joint_state(js->tick, js->utime, measured);
    if (cmd.error != RECTIFY_OK) {
      ++step_errors_;
      last_error_ = rectify_strerror(cmd.error);
    }
    rectify::joint_command_t& c = last_command_;
    c.utime = js->utime;
    c.tick = js->tick;
    c.n = n_;
    c.commanded.assign(cmd.commanded.data(), cmd.commanded.data() + n_);
    c.programmed.assign(cmd.programmed.data(), cmd.programmed.data() + n_);
    c.correction.assign(cmd.correction.data(), cmd.correction.data() + n_);
    c.seq = command_seq_++;
    lcm_.publish(ch_.joint_command, &c);
    publish_status(js->utime, js->tick);
    if (o_.exit_at_end && js->tick + 1 >= core_.program().ticks()) finished_ = true;
  }

  void on_params(const lcm::ReceiveBuffer*, const std::string&, const rectify::rectify_params_t* p) {
    if (p->mode != configured_mode()) {
      last_error_ = "params: mode " + std::to_string(p->mode) + " is not the configured mode " +
                    std::to_string(configured_mode()) + " (the mode is fixed at start: --mode or the scenario)";
      return reject_.reject("params", last_error_);
    }
    const rectify_error e = core_.set_gains(p->kp, p->ki);
    if (e != RECTIFY_OK) {
      last_error_ = std::string("params: ") + rectify_strerror(e);
      return reject_.reject("params", last_error_);
    }
    core_.set_enabled(p->enable);
    std::fprintf(stderr, "rectify-controller: params seq %lld applied (enable %d, kp_y %.3g, ki_y %.3g 1/s)\n",
                 static_cast<long long>(p->seq), p->enable ? 1 : 0, p->kp[1], p->ki[1]);
  }

  int8_t configured_mode() const {
    return core_.controller().cfg.mode == RECTIFY_MODE_PREDICTIVE ? rectify::rectify_params_t::MODE_PREDICTIVE
                                                                   : rectify::rectify_params_t::MODE_PI;
  }

  void publish_status(int64_t utime, int64_t tick) {
    const rectify_step_output& o = core_.last().out;
    const rectify_stats* st = rectify_get_stats(&core_.controller());
    rectify::rectify_status_t s{};
    s.utime = utime;
    s.seq = status_seq_++;
    s.tick = tick;
    s.state = static_cast<int8_t>(o.state);
    s.enabled = core_.controller().enabled != 0;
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
    s.measurements_accepted = st->measurements_accepted;
    s.measurements_empty = st->measurements_empty;
    s.rejected_nonfinite = st->rejected[RECTIFY_E_MEAS_NONFINITE] + nonfinite_states_;
    s.rejected_implausible = st->rejected[RECTIFY_E_MEAS_IMPLAUSIBLE];
    s.rejected_duplicate = st->rejected[RECTIFY_E_MEAS_DUPLICATE];
    s.rejected_out_of_order = st->rejected[RECTIFY_E_MEAS_OUT_OF_ORDER];
    s.rejected_future = st->rejected[RECTIFY_E_MEAS_FUTURE];
    s.rejected_mask = st->rejected[RECTIFY_E_MEAS_MASK];
    s.rejected_wrong_length = wrong_length_;
    s.rejected_stale = stale_states_;
    s.steps = st->steps;
    s.step_errors = step_errors_;
    s.kinematics_faults = st->kinematics_faults;
    s.last_error = last_error_;
    s.last_error_utime = last_error_utime_;
    lcm_.publish(ch_.status, &s);
  }

  const ControllerOptions& o_;
  const Channels& ch_;
  lcm::LCM& lcm_;
  Chain chain_;
  ControllerCore core_;
  uint32_t axes_;
  int n_ = 0;
  int64_t last_tick_ = -1;
  bool finished_ = false;
  rectify::joint_command_t last_command_{};
  int64_t command_seq_ = 0, status_seq_ = 0;
  int64_t wrong_length_ = 0, nonfinite_states_ = 0, stale_states_ = 0, step_errors_ = 0;
  std::string last_error_;
  int64_t last_error_utime_ = 0;
  rectify::apps::RejectLog reject_;
};


ControllerNode::ControllerNode(const ControllerOptions& o, const Scenario& s, const Channels& ch, lcm::LCM& lcm)
    : impl_(std::make_unique<Impl>(o, s, ch, lcm)) {}
ControllerNode::~ControllerNode() = default;
int ControllerNode::run() { return impl_->run(); }

}  // namespace rectify::apps

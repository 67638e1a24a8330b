#include "rectify_control/controller_core.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rectify::control {

double actuator_delay_s(const ControllerSettings& c, const RobotSettings& robot) {
  return c.actuator_delay_s >= 0.0 ? c.actuator_delay_s : robot.command_lag_s + 1.0 / robot.servo_rate_hz;
}

double following_error_bound_m(const ControllerSettings& c, const RobotSettings& robot) {
  if (c.max_following_error_m >= 0.0) return c.max_following_error_m;
  const double ticks = actuator_delay_s(c, robot) * robot.servo_rate_hz;
  return std::max(1e-3, 3.0 * c.max_step_linear_m * std::max(1.0, ticks));
}

FollowingConfig following_config(const ControllerSettings& c, const RobotSettings& robot) {
  FollowingConfig f;
  f.bound_m = following_error_bound_m(c, robot);
  f.still_step_m = 0.1 * c.max_step_linear_m;
  f.still_ticks = std::max(1, static_cast<int>(std::lround(actuator_delay_s(c, robot) * robot.servo_rate_hz)));
  return f;
}

rectify_config controller_config(const ControllerSettings& c, const LaserSensorParams& sensor,
                                 const RobotSettings& robot, const Chain& chain, const MountedSensor* mounted) {
  rectify_config cfg;
  rectify_config_default(&cfg, chain.dof());
  cfg.task_axes = RECTIFY_AXES_ALL;  // uncorrected axes are held, not freed
  cfg.proportional = c.proportional == "pulse" ? RECTIFY_PROPORTIONAL_PULSE : RECTIFY_PROPORTIONAL_HOLD;
  cfg.mode = c.mode == "predictive" ? RECTIFY_MODE_PREDICTIVE
             : c.mode == "seam"     ? RECTIFY_MODE_SEAM_MODEL
                                    : RECTIFY_MODE_PI;
  // The sensor reports the seam against the tool point; a look-ahead sensor's laser plane is that far along +x.
  cfg.seam_sensor_point_m[0] = sensor.look_ahead_m;
  cfg.seam_fit_length_m = c.seam_fit_length_m;
  cfg.seam_point_spacing_m = c.seam_point_spacing_m;
  cfg.seam_extrapolation_max_m = c.seam_extrapolation_max_m;
  cfg.seam_gap_m = c.seam_gap_m;
  cfg.seam_direction_axes = c.seam_direction_axes;
  cfg.predict_alpha = c.predict_alpha;
  cfg.predict_beta = c.predict_beta;
  const double delay_s = actuator_delay_s(c, robot);
  cfg.actuator_delay_us = static_cast<int64_t>(std::llround(delay_s * 1e6));
  for (int i = 0; i < RECTIFY_TASK_DIM; ++i) {
    cfg.kp[i] = c.kp;
    cfg.ki[i] = rectify_ki_from_per_sample(c.ki_per_sample, sensor.rate_hz);
    cfg.task_limit[i] = i < 3 ? c.task_limit_m : 0.1;
  }
  for (int j = 0; j < chain.dof(); ++j) {
    cfg.joint_bound_rad[j] = c.joint_bound_rad;
    cfg.joint_rate_rad_s[j] = c.joint_rate_rad_s;
    cfg.joint_lower_rad[j] = chain.lower()[j];
    cfg.joint_upper_rad[j] = chain.upper()[j];
  }
  cfg.sensor_period_us = static_cast<int64_t>(std::llround(1e6 / sensor.rate_hz));
  cfg.servo_period_us = static_cast<int64_t>(std::llround(1e6 / robot.servo_rate_hz));
  cfg.stale_timeout_us = static_cast<int64_t>(std::llround(c.stale_timeout_s * 1e6));
  cfg.ramp_out_after_us = static_cast<int64_t>(std::llround(c.ramp_out_after_s * 1e6));
  cfg.ramp_out_duration_us = static_cast<int64_t>(std::llround(c.ramp_out_duration_s * 1e6));
  // A capture is never after the step that follows its delivery.
  cfg.future_tolerance_us = cfg.servo_period_us;
  cfg.plausible_linear_m = std::max(sensor.field_of_view_m, 0.01);
  cfg.max_step_linear_m = c.max_step_linear_m;
  cfg.max_step_angular_rad = c.max_step_angular_rad;
  for (int j = 0; j < chain.dof(); ++j) cfg.max_step_rad[j] = c.max_step_joint_rad;
  cfg.takeover_linear_m = c.takeover_linear_m;
  cfg.takeover_angular_rad = c.takeover_angular_rad;
  cfg.max_servo_gap_us = static_cast<int64_t>(std::llround(c.max_servo_gap_s * 1e6));
  if (mounted != nullptr) {
    cfg.jacobian = &MountedSensor::rectify_jacobian;
    cfg.forward_kinematics = &MountedSensor::rectify_fk;
    cfg.user = const_cast<MountedSensor*>(mounted);
  } else {
    cfg.jacobian = &Chain::rectify_jacobian_tool;
    cfg.forward_kinematics = &Chain::rectify_fk;
    cfg.user = const_cast<Chain*>(&chain);
  }
  return cfg;
}

ControllerCore::ControllerCore(const ControllerSettings& controller, const LaserSensorParams& sensor,
                               const RobotSettings& robot, const Chain& chain, const Eigen::Isometry3d& mount)
    : chain_(chain), mounted_{&chain, mount}, axes_(controller.axes) {
  // The tip's own callbacks when the mount is the identity: the same numbers, bit for bit, as ever.
  const bool identity = mount.isApprox(Eigen::Isometry3d::Identity(), 0.0);
  const rectify_config cfg = controller_config(controller, sensor, robot, chain, identity ? nullptr : &mounted_);
  if (const rectify_error e = rectify_init(&ctl_, &cfg); e != RECTIFY_OK)
    throw std::runtime_error(std::string("controller: rectify_init: ") + rectify_strerror(e));
  if (!controller.enabled) rectify_set_enabled(&ctl_, 0);
  const int n = chain.dof();
  last_.commanded = Eigen::VectorXd::Zero(n);
  last_.programmed = Eigen::VectorXd::Zero(n);
  last_.correction = Eigen::VectorXd::Zero(n);
}

rectify_error ControllerCore::on_seam(int64_t capture_utime, int64_t seq, uint32_t valid_mask, const double offset[6]) {
  rectify_measurement m{};
  m.capture_utime = capture_utime;
  m.seq = static_cast<uint32_t>(seq);  // librectify compares modulo 2^32
  m.valid_mask = valid_mask & axes_;
  if (valid_mask & ~static_cast<uint32_t>(RECTIFY_AXES_ALL)) m.valid_mask = valid_mask;  // let it be rejected
  for (int i = 0; i < 6; ++i) m.x_error[i] = offset[i];
  return rectify_submit_measurement(&ctl_, &m);
}

const CommandSample& ControllerCore::step(int64_t tick, int64_t utime, const Eigen::VectorXd& programmed,
                                          const Eigen::VectorXd& measured, double path_distance_m) {
  const int n = chain_.dof();
  const Eigen::VectorXd& q = programmed;
  last_.tick = tick;
  last_.utime = utime;
  if (q.size() != n) {  // not a command for this robot: nothing is stepped
    last_.error = RECTIFY_E_STEP_NONFINITE;
    return last_;
  }
  rectify_step_input in{};
  in.utime = utime;
  for (int j = 0; j < n; ++j) in.programmed[j] = q[j];
  if (measured.size() == n) {
    in.has_measured = 1;
    for (int j = 0; j < n; ++j) in.measured[j] = measured[j];
  }
  if (!std::isnan(path_distance_m)) {  // +-inf is passed on, and refused as non-finite
    in.has_path_distance = 1;
    in.path_distance_m = path_distance_m;
  }
  last_.tick = tick;
  last_.utime = utime;
  last_.error = rectify_step(&ctl_, &in, &last_.out);
  last_.programmed = q;
  for (int j = 0; j < n; ++j) {
    last_.commanded[j] = last_.out.commanded[j];
    last_.correction[j] = last_.out.correction[j];
  }
  if (last_.error != RECTIFY_OK && !rectify_has_stepped(&ctl_)) {
    last_.commanded = q;  // no good command yet: the program itself
    last_.correction.setZero();
  }
  return last_;
}

rectify_error ControllerCore::set_gains(double kp, double ki_per_s) {
  double kps[6], kis[6];
  for (int i = 0; i < 6; ++i) {
    kps[i] = kp;
    kis[i] = ki_per_s;
  }
  return rectify_set_gains(&ctl_, kps, kis);
}

rectify_error ControllerCore::set_gains(const double kp[6], const double ki_per_s[6]) {
  return rectify_set_gains(&ctl_, kp, ki_per_s);
}

rectify_error ControllerCore::resume(const Eigen::VectorXd& programmed, const Eigen::VectorXd& measured) {
  if (programmed.size() != chain_.dof() || measured.size() != chain_.dof()) return RECTIFY_E_STEP_NONFINITE;
  return rectify_resume(&ctl_, programmed.data(), measured.data(), axes_);
}

rectify_error ControllerCore::set_enabled(bool enabled) { return rectify_set_enabled(&ctl_, enabled ? 1 : 0); }

void StatsTotals::update(const rectify_stats& now) {
  auto add = [](int64_t& total, uint32_t counter, uint32_t& last) {
    total += static_cast<uint32_t>(counter - last);  // unsigned: a wrap counts as the step it was
    last = counter;
  };
  add(measurements_accepted, now.measurements_accepted, last_.measurements_accepted);
  add(measurements_empty, now.measurements_empty, last_.measurements_empty);
  for (int e = 0; e < RECTIFY_E_COUNT_; ++e) add(rejected[e], now.rejected[e], last_.rejected[e]);
  add(steps, now.steps, last_.steps);
  add(kinematics_faults, now.kinematics_faults, last_.kinematics_faults);
  add(servo_gaps, now.servo_gaps, last_.servo_gaps);
  add(command_step_limited, now.command_step_limited, last_.command_step_limited);
  add(seq_resyncs, now.seq_resyncs, last_.seq_resyncs);
  add(seam_points, now.seam_points, last_.seam_points);
  add(seam_overflows, now.seam_overflows, last_.seam_overflows);
  add(seam_unplaced, now.seam_unplaced, last_.seam_unplaced);
}

}  // namespace rectify::control

#include "rectify_sim/plant.hpp"

#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

#include <cmath>

#include "rectify_control/program.hpp"

namespace rectify::sim {

LaserSensorParams sensor_params(const SensorSettings& s, uint64_t seed) {
  LaserSensorParams p;
  p.ray_count = s.rays;
  p.field_of_view = s.fov_m;
  p.standoff = s.standoff_m;
  p.range_min = s.standoff_m - 0.05;
  p.range_max = s.standoff_m + 0.05;
  p.lookahead = s.look_ahead_m;
  p.rate_hz = s.rate_hz;
  p.latency_utime = static_cast<int64_t>(std::llround(s.latency_s * 1e6));
  p.noise_sigma = s.noise_sigma_m;
  p.noise_sigma_rx = s.noise_sigma_m * 10.0;  // rad: 0.05 mm over a ~10 mm plate fit
  p.quantum = s.quantisation_m;
  p.angle_quantum = s.quantisation_m > 0.0 ? 1e-5 : 0.0;
  p.invalid_frame_rate = s.invalid_rate;
  p.seed = seed;
  return p;
}

BulletArmConfig arm_config(const RobotSettings& r) {
  BulletArmConfig c;
  c.root_link = r.base_link;
  c.tip_link = r.tool_link;
  c.physics_rate_hz = r.physics_rate_hz;
  c.servo_rate_hz = r.servo_rate_hz;
  c.solver_iterations = r.solver_iterations;
  c.gravity_enabled = r.gravity;
  c.command_lag_time_constant = r.command_lag_s;
  return c;
}

Plant::Plant(const Scenario& scenario, const Eigen::VectorXd& q0)
    : scenario_(scenario),
      seam_(build_seam(scenario.seam)),
      arm_(BulletArm::from_urdf_file(Scenario::resolve(scenario.robot.urdf), arm_config(scenario.robot))),
      sensor_(sensor_params(scenario.sensor, scenario.run.seed)),
      queue_(static_cast<int64_t>(std::llround(scenario.sensor.latency_s * 1e6)), 64),
      servo_period_us_(static_cast<int64_t>(std::llround(1e6 / scenario.robot.servo_rate_hz))) {
  WorkpieceParams wp;
  wp.plate_width = scenario.seam.plate_width_m;
  wp.upper_thickness = scenario.seam.plate_thickness_m;
  wp.lower_thickness = scenario.seam.plate_thickness_m;
  workpiece_ = std::make_unique<Workpiece>(seam_, wp);
  workpiece_->add_to(arm_.world());
  arm_.reset(q0);
  arm_.set_command(q0);
  if (sensor_.capture_due(utime_)) capture();
}

Eigen::Isometry3d Plant::sensor_pose() const {
  return sensor_.sensor_pose_from_tool_point(arm_.link_pose(scenario_.robot.tool_link));
}

JointStateSample Plant::joint_state() const {
  return {tick_, utime_, arm_.joint_positions(), arm_.joint_velocities()};
}

void Plant::command(const Eigen::VectorXd& q) { arm_.set_command(q); }

void Plant::advance() {
  arm_.step_servo_tick();
  ++tick_;
  utime_ = tick_ * servo_period_us_;
  if (sensor_.capture_due(utime_)) capture();
}

void Plant::capture() {
  const SeamMeasurement m = sensor_.measure(arm_.world(), sensor_pose(), utime_);
  ++captures_;
  rays_cast_ += m.rays_cast;
  queue_.push(m);
}

bool Plant::pop_delivered(SeamMeasurement& out) { return queue_.pop(utime_, out); }

TruthSample Plant::truth() const {
  TruthSample t;
  const Eigen::Isometry3d pose = sensor_pose();
  const SeamTruth st = sensor_.true_offset(seam_, pose);
  t.utime = utime_;
  t.found = st.found;
  t.path_distance = st.s;
  for (int i = 0; i < 6; ++i) t.error[i] = st.offset[i];
  t.tool_position = sensor_.tool_point_from_sensor_pose(pose).translation();
  return t;
}

}  // namespace rectify::sim

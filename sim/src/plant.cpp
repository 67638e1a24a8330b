#include "rectify_sim/plant.hpp"

#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

#include <cmath>

#include "rectify_control/program.hpp"

namespace rectify::sim {

namespace {

// The sensor of a run: the scenario's, on the run's random stream.
LaserSensorParams seeded(LaserSensorParams sensor, uint64_t seed) {
  sensor.seed = seed;
  return sensor;
}

}  // namespace

Plant::Plant(const Scenario& scenario, const Eigen::VectorXd& q0)
    : Plant(scenario,
            Chain::from_urdf_file(Scenario::resolve(scenario.robot.urdf), scenario.robot.base_link,
                                  scenario.robot.tool_link),
            q0) {}

Plant::Plant(const Scenario& scenario, const Chain& chain, const Eigen::VectorXd& q0)
    : scenario_(scenario),
      seam_(build_seam(scenario.seam)),
      arm_(chain, scenario.robot),
      sensor_(seeded(scenario.sensor, scenario.run.seed)),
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

JointStateSample Plant::joint_state() const { return {tick_, utime_, arm_.joint_positions(), arm_.joint_velocities()}; }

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
  const SeamTruth at_tool = sensor_.true_offset_at_tool(seam_, pose);
  const SeamTruth in_plane = sensor_.true_offset(seam_, pose);
  t.utime = utime_;
  t.found = at_tool.found;
  t.path_distance = at_tool.s;
  for (int i = 0; i < 6; ++i) t.error[i] = at_tool.offset[i];
  t.sensor_plane_found = in_plane.found;
  for (int i = 0; i < 6; ++i) t.sensor_plane_error[i] = in_plane.offset[i];
  t.tool_position = sensor_.tool_point_from_sensor_pose(pose).translation();
  return t;
}

}  // namespace rectify::sim

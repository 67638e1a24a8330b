// The simulated robot cell: Bullet arm, lap-joint workpiece and laser seam
// sensor, advanced one servo tick at a time. What a real robot would give
// the controller (encoders, seam offsets after the sensor latency) comes out
// of joint_state() and pop_delivered(); truth() is for evaluation only.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>

#include "rectify_sim/bullet_arm.hpp"
#include "rectify_sim/laser_sensor.hpp"
#include "rectify_scenario/scenario.hpp"
#include "rectify_control/seam.hpp"
#include "rectify_sim/workpiece.hpp"

namespace rectify::sim {

using namespace rectify::control;

struct JointStateSample {
  int64_t tick = 0;
  int64_t utime = 0;
  Eigen::VectorXd position;  // rad, encoders
  Eigen::VectorXd velocity;  // rad/s
};

struct TruthSample {
  int64_t utime = 0;
  bool found = false;                    // the plane through the tool point, across the travel, crosses the seam
  double path_distance = 0;              // m, along the real seam: the tool's own position
  double error[6] = {0, 0, 0, 0, 0, 0};  // true x_E at the tool point, sensor frame, m / rad
  Eigen::Vector3d tool_position = Eigen::Vector3d::Zero();  // world, m
  // Diagnostic: the true x_E in the laser plane, look_ahead_m ahead of the
  // tool (what a perfect sensor would report); equal to error at look-ahead 0.
  bool sensor_plane_found = false;
  double sensor_plane_error[6] = {0, 0, 0, 0, 0, 0};
};

class Plant {
 public:
  // Places the arm at rest at q0 and takes the first sensor frame at t = 0.
  // The arm is the multibody of `chain` (the scenario's robot, base_link to
  // tool_link, as read once for the controller side and the program).
  Plant(const Scenario& scenario, const Chain& chain, const Eigen::VectorXd& q0);
  // Same, reading the chain from the scenario's URDF.
  Plant(const Scenario& scenario, const Eigen::VectorXd& q0);

  int64_t tick() const { return tick_; }
  int64_t utime() const { return utime_; }
  int64_t servo_period_us() const { return servo_period_us_; }
  JointStateSample joint_state() const;
  // Joint target for the coming tick; without a new one the last is held.
  void command(const Eigen::VectorXd& q);
  // One servo tick of physics; then a sensor capture if one is due.
  void advance();
  // Next measurement whose delivery time (capture + latency) has come.
  bool pop_delivered(SeamMeasurement& out);
  TruthSample truth() const;

  const BulletArm& arm() const { return arm_; }
  const Seam& seam() const { return seam_; }
  int64_t captures() const { return captures_; }
  int64_t rays_cast() const { return rays_cast_; }

 private:
  void capture();
  Eigen::Isometry3d sensor_pose() const;

  Scenario scenario_;
  Seam seam_;
  BulletArm arm_;
  std::unique_ptr<Workpiece> workpiece_;  // after arm_: leaves the world before it goes
  LaserSensor sensor_;
  SeamMeasurementQueue queue_;
  int64_t tick_ = 0, utime_ = 0, servo_period_us_;
  int64_t captures_ = 0, rays_cast_ = 0;
};

}  // namespace rectify::sim

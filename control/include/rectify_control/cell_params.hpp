// The parameters of the simulated cell's robot arm and laser seam sensor:
// plain data, Bullet-free, so that the scenario (rectify_scenario) holds the
// simulator's own structs and the simulator (rectify_sim: BulletArm,
// LaserSensor) reads them as they are, with no second name per setting.
// The TOML keys of a scenario ([robot], [sensor]; docs/reference.md) name the
// ones a scenario sets; the others keep their defaults there.
// Units: SI (m, rad, s, Hz, kg); no timestamps here.
#pragma once

#include <Eigen/Geometry>

#include <cstdint>
#include <string>

namespace rectify::control {

// The robot arm: the chain simulated (and controlled), its rates, and the
// Bullet multibody's servo and mass model (rectify_sim/bullet_arm.hpp).
struct ArmParams {
  // The chain: from base_link (fixed to the world at base_pose) to
  // tool_link (the sensor frame / tool centre point). Links hanging off the
  // chain by fixed joints are folded into the moving link they are bolted
  // to (their mass counts, their frames stay available to link_pose()).
  std::string base_link = "base_link";
  std::string tool_link = "tcp";
  Eigen::Isometry3d base_pose = Eigen::Isometry3d::Identity();

  double physics_rate_hz = 1000.0;
  double servo_rate_hz = 250.0;  // must divide physics_rate_hz
  int solver_iterations = 10;

  bool gravity = true;
  double gravity_z_m_s2 = -9.81;  // along world z

  // Servo: each physics step the Bullet joint motor (a velocity constraint
  // with its impulse bounded by effort * dt, solved implicitly with the
  // dynamics) is asked for the joint velocity
  //   v = v_ff + feedback,  feedback = motor_position_gain * (q_target - q) / dt,
  // where q_target and v_ff come from the interpolated command. Gain 1
  // removes the position error in one step (a stiff industrial servo);
  // lower values give a first-order error decay with time constant
  // dt / motor_position_gain. The feedback speed is also capped at
  // sqrt(2 * braking_acceleration * |error|) so that a step in the command
  // is approached at a speed the torque-limited joint can still brake from
  // (without it, a large step makes the joint limit-cycle around the
  // target). 0 turns the cap off.
  double motor_position_gain = 1.0;
  bool velocity_feedforward = true;
  double braking_acceleration = 10.0;  // rad/s^2 (m/s^2 for prismatic joints)
  double effort_scale = 1.0;           // multiplies the URDF effort limits
  double default_effort_limit = 1000;  // N m (or N), when the URDF gives none
  bool limit_velocity = true;          // motor speed capped at the URDF velocity limit

  // Joint position limits from the URDF as Bullet limit constraints; the
  // targets are also clamped to them unless clamp_targets_to_limits is off.
  bool joint_limits = true;
  bool clamp_targets_to_limits = true;

  // First-order lag (s) of the robot controller's command smoothing ahead of
  // the joint servos, applied to the servo-rate command before the
  // interpolation; the Bullet motors add one servo tick of their own. 0 = none.
  double command_lag_s = 0.0;

  // Only for demonstrating the island trap: without link colliders Bullet
  // builds no simulation island, never solves the motors and the arm falls.
  bool link_colliders = true;

  // Bullet needs positive mass and inertia on every moving link.
  double min_link_mass = 1e-3;     // kg
  double min_link_inertia = 1e-6;  // kg m^2
};

// The laser line (profile) seam sensor (rectify_sim/laser_sensor.hpp).
// Defaults: an ideal sensor (no noise, quantisation, latency or dropouts).
struct LaserSensorParams {
  int rays = 161;                  // rays across the laser line
  double field_of_view_m = 0.050;  // laser line width at the standoff
  double standoff_m = 0.120;       // emitter to the nominal tool point along z
  double range_window_m =
      0.050;                  // along z: hits nearer than standoff - this or further than standoff + this give no point
  double look_ahead_m = 0.0;  // laser plane ahead of the tool point along +x

  double rate_hz = 25.0;
  double latency_s = 0.0;  // capture to delivery (SeamMeasurementQueue)

  double noise_sigma_m = 0.0;    // Gaussian, on y and z
  double noise_rx_per_m = 10.0;  // rad of Gaussian rx noise per m of noise_sigma_m (0.05 mm over a ~10 mm plate fit)
  double quantisation_m = 0.0;   // y and z rounded to multiples (0: off)
  double angle_quantisation_rad = 1e-5;  // rx rounded to multiples while quantisation_m > 0 (0: off)
  double invalid_rate = 0.0;             // probability a frame is flagged invalid (0..1)
  std::uint64_t seed = 1;                // one std::mt19937_64 stream for noise and dropouts

  // Profile processing (rectify_sim/profile_edge.hpp).
  double min_step_height_m = 1.0e-3;  // a smaller step is "no seam in view"
  int min_side_points = 8;            // plate points needed on each side of the step
  double min_side_span_m = 2.0e-3;    // lateral extent needed on each side
  int edge_refine_rays = 10;          // bisection rays per corner (edge resolution fov/(rays-1)/2^k)
  bool report_rx = true;              // report the plate tilt as rx
};

}  // namespace rectify::control

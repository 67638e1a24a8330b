// Bullet multibody model of a serial arm built from a URDF: the physically
// simulated robot whose tool carries the seam sensor.
//
// Physics runs at 1 kHz, commands and encoders at 250 Hz (one servo tick is
// four physics steps). Each joint is driven by a Bullet joint motor acting as
// a torque-limited position servo; see BulletArmConfig for the gains.
#pragma once

#include "rectify_control/kinematics.hpp"

#include <Eigen/Geometry>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

class btMultiBody;
class btMultiBodyDynamicsWorld;
namespace urdf {
class ModelInterface;
}

namespace rectify::sim {

using namespace rectify::control;

struct BulletArmConfig {
  // The chain simulated: from root_link (fixed to the world at base_pose)
  // to tip_link. Links hanging off the chain by fixed joints are folded into
  // the moving link they are bolted to (their mass counts, their frames stay
  // available to link_pose()).
  std::string root_link = "base_link";
  std::string tip_link = "tool0";
  Eigen::Isometry3d base_pose = Eigen::Isometry3d::Identity();

  double physics_rate_hz = 1000.0;
  double servo_rate_hz = 250.0;  // must divide physics_rate_hz
  int solver_iterations = 10;

  bool gravity_enabled = true;
  double gravity_z = -9.81;  // m/s^2, along world z

  // Servo: each physics step the Bullet joint motor (a velocity constraint
  // with its impulse bounded by effort * dt, solved implicitly with the
  // dynamics) is asked for the joint velocity
  //   v = v_ff + feedback,  feedback = position_gain * (q_target - q) / dt,
  // where q_target and v_ff come from the interpolated command. Gain 1
  // removes the position error in one step (a stiff industrial servo);
  // lower values give a first-order error decay with time constant
  // dt / position_gain. The feedback speed is also capped at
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

  // Optional first-order lag (s) applied to the 250 Hz command before the
  // interpolation, to mimic a controller's trajectory smoothing. 0 = none.
  double command_lag_time_constant = 0.0;

  // Only for demonstrating the island trap: without link colliders Bullet
  // builds no simulation island, never solves the motors and the arm falls.
  bool link_colliders = true;

  // Bullet needs positive mass and inertia on every moving link.
  double min_link_mass = 1e-3;      // kg
  double min_link_inertia = 1e-6;   // kg m^2
};

class BulletArm {
 public:
  BulletArm(const urdf::ModelInterface& model, const BulletArmConfig& config = {});
  static BulletArm from_urdf_file(const std::string& path, const BulletArmConfig& config = {});
  static BulletArm from_urdf_string(const std::string& xml, const BulletArmConfig& config = {});

  BulletArm(BulletArm&&) noexcept;
  BulletArm& operator=(BulletArm&&) noexcept;
  BulletArm(const BulletArm&) = delete;
  BulletArm& operator=(const BulletArm&) = delete;
  ~BulletArm();

  // --- description (chain order, root to tip) ---
  int num_joints() const;
  const std::vector<std::string>& joint_names() const;
  // URDF child link of each moving joint; index i is Bullet link i.
  const std::vector<std::string>& link_names() const;
  const Eigen::VectorXd& lower_limits() const;     // -inf when unlimited
  const Eigen::VectorXd& upper_limits() const;     // +inf when unlimited
  const Eigen::VectorXd& effort_limits() const;    // as used (after effort_scale)
  const Eigen::VectorXd& velocity_limits() const;  // +inf when none
  // Mass simulated for Bullet link i, fixed-joint children included.
  double link_mass(int link_index) const;
  const BulletArmConfig& config() const;

  // --- commanding and stepping ---
  // Places the arm at q, at rest, and makes q the held target.
  void reset(const Eigen::VectorXd& q);
  // Joint position target for the next servo tick. The servo moves the motor
  // target linearly from the previous command to this one over the tick, with
  // velocity feed-forward (command difference / tick). Without a new command
  // the last one is held.
  void set_command(const Eigen::VectorXd& q_cmd);
  // Advances one servo period (physics_rate / servo_rate physics steps); if
  // called mid-tick (after step_physics), it finishes the current tick.
  void step_servo_tick();
  // One physics step of the servo interpolation. The pending command is
  // taken at the first physics step of each tick.
  void step_physics();

  // --- state (from Bullet) ---
  Eigen::VectorXd joint_positions() const;
  Eigen::VectorXd joint_velocities() const;
  // Motor torque (N m, or N) applied in the last physics step, about the
  // joint axis, from the solver impulse.
  Eigen::VectorXd motor_torques() const;
  // The command (after clamping and the optional lag) the servo is heading to.
  const Eigen::VectorXd& servo_target() const;

  // World pose of a URDF link's frame from the simulated state. Any link of
  // the chain, the root, or a link fixed to one of them (tool0, tcp, ...).
  Eigen::Isometry3d link_pose(const std::string& urdf_link) const;
  // -1 is the base (root link frame), 0..n-1 the child link of joint i.
  Eigen::Isometry3d link_pose(int link_index) const;
  Eigen::Isometry3d tip_pose() const;  // config().tip_link
  bool has_link(const std::string& urdf_link) const;

  double physics_dt() const;
  double servo_dt() const;
  int physics_steps_per_servo_tick() const;
  double sim_time() const;               // s, physics steps taken x dt
  std::int64_t servo_ticks() const;
  std::int64_t physics_steps() const;

  // The world the arm lives in: add static workpiece geometry and ray-cast
  // here. Arm colliders are in collision group 0 with mask 0, so rays and
  // other objects never hit the arm. The world does not own what you add;
  // remove it, or keep it alive until the arm is destroyed.
  btMultiBodyDynamicsWorld& world();
  const btMultiBodyDynamicsWorld& world() const;
  btMultiBody& multibody();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rectify::sim

// Bullet multibody model of a serial arm built from a URDF: the physically
// simulated robot whose tool carries the seam sensor.
//
// Physics runs at 1 kHz, commands and encoders at 250 Hz (one servo tick is
// four physics steps). Each joint is driven by a Bullet joint motor acting as
// a torque-limited position servo; see ArmParams (rectify_control/cell_params.hpp) for the gains.
#pragma once

#include "rectify_control/cell_params.hpp"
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

// The arm's parameters (chain, rates, servo, mass model) are
// control::ArmParams (rectify_control/cell_params.hpp): Bullet-free, so that
// a scenario holds them as they are.
using control::ArmParams;

class BulletArm {
 public:
  // The multibody of `chain` (its bodies and movable joints: Chain::bodies(),
  // Chain::movable_joints()); config.base_link and config.tool_link must be
  // the chain's root and tip. The arm keeps no reference to the chain.
  explicit BulletArm(const Chain& chain, const ArmParams& config = {});
  // Same, the chain from config.base_link to config.tool_link of a model.
  BulletArm(const urdf::ModelInterface& model, const ArmParams& config = {});
  static BulletArm from_urdf_file(const std::string& path, const ArmParams& config = {});
  static BulletArm from_urdf_string(const std::string& xml, const ArmParams& config = {});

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
  const ArmParams& config() const;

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
  Eigen::Isometry3d tip_pose() const;  // config().tool_link
  bool has_link(const std::string& urdf_link) const;

  double physics_dt() const;
  double servo_dt() const;
  int physics_steps_per_servo_tick() const;
  double sim_time() const;  // s, physics steps taken x dt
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

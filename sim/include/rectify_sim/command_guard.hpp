// What the simulated robot does with a joint command, as a real robot
// controller would: it never follows a command faster than its joints can
// move, nor by more than its per-tick bound for externally guided motion at
// the tool (the limits RSI and EGM put on a correction). A command beyond
// them is not refused outright (that would stop a weld for one bad packet)
// but followed at the limits, and reported.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "rectify_control/kinematics.hpp"

namespace rectify::sim {

using namespace rectify::control;

struct CommandGuardLimits {
  double servo_period_s = 0.004;
  Eigen::VectorXd max_joint_speed_rad_s;  // per joint; empty: the chain's URDF velocity limits
  double max_step_m = 1e-4;               // tool point per servo tick
  double max_step_rad = 1e-3;             // tool rotation per servo tick
};

class CommandGuard {
 public:
  static constexpr uint32_t kJointSpeed = 1u;  // a joint would have moved faster than its limit
  static constexpr uint32_t kToolStep = 2u;    // the tool would have moved more than the per-tick bound

  // `chain` (base -> tool point) must outlive the guard.
  CommandGuard(const Chain& chain, CommandGuardLimits limits);

  // The command to apply this tick: `wanted`, or the point on the way from
  // `held` (the command in effect) to it that the limits allow. Returns the
  // kJointSpeed / kToolStep flags of what shortened it (0: applied as sent).
  uint32_t limit(const Eigen::VectorXd& held, const Eigen::VectorXd& wanted, Eigen::VectorXd& applied) const;

 private:
  const Chain& chain_;
  CommandGuardLimits limits_;
};

}  // namespace rectify::sim

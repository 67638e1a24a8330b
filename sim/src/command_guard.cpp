#include "rectify_sim/command_guard.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rectify::sim {

CommandGuard::CommandGuard(const Chain& chain, CommandGuardLimits limits) : chain_(chain), limits_(std::move(limits)) {
  if (limits_.max_joint_speed_rad_s.size() == 0) limits_.max_joint_speed_rad_s = chain_.velocity_limit();
  if (limits_.max_joint_speed_rad_s.size() != chain_.dof())
    throw std::invalid_argument("CommandGuard: one joint speed limit per joint");
}

uint32_t CommandGuard::limit(const Eigen::VectorXd& held, const Eigen::VectorXd& wanted,
                             Eigen::VectorXd& applied) const {
  const Eigen::VectorXd delta = wanted - held;
  uint32_t flags = 0;
  double s = 1.0;
  for (int j = 0; j < delta.size(); ++j) {
    const double allowed = limits_.max_joint_speed_rad_s[j] * limits_.servo_period_s;
    if (std::fabs(delta[j]) > allowed) {
      s = std::min(s, allowed / std::fabs(delta[j]));
      flags |= kJointSpeed;
    }
  }
  // The tool's move, measured exactly (forward kinematics), scaled back along
  // the joint-space line until it is inside the bound. A few rounds suffice:
  // each scales by the ratio, and the move is nearly linear once it is small.
  const Eigen::Isometry3d from = chain_.forward_raw(held.data());
  for (int round = 0; round < 6; ++round) {
    const Eigen::VectorXd q = held + s * delta;
    const Eigen::Isometry3d to = chain_.forward_raw(q.data());
    const double moved = (to.translation() - from.translation()).norm();
    const double turned = Eigen::AngleAxisd(from.rotation().transpose() * to.rotation()).angle();
    // A little slack: a sender bounding its step at another frame (librectify
    // bounds its measurement frame) or to first order must not be shortened
    // by the curvature of the arm's motion.
    const double ratio =
        std::max(moved / (limits_.max_step_m * (1.0 + 1e-3)), turned / (limits_.max_step_rad * (1.0 + 1e-3)));
    if (!std::isfinite(ratio)) break;
    if (ratio <= 1.0) {
      applied = held + s * delta;
      return flags;
    }
    flags |= kToolStep;
    s *= 0.999 / ratio;
  }
  applied = held;  // could not get inside the bound: stay
  return flags;
}

}  // namespace rectify::sim

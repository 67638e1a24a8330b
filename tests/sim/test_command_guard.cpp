// CommandGuard: the simulated robot follows a command only within its joint
// speed limits and its per-tick bound at the tool, measured exactly (forward
// kinematics), and says when it had to.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <string>

#include "rectify_sim/command_guard.hpp"
#include "rectify_control/kinematics.hpp"

using namespace rectify;
using namespace rectify::control;
using namespace rectify::sim;

namespace {

const std::string kUrdf = std::string(RECTIFY_SOURCE_DIR) + "/urdf/er10l_c10.urdf";

struct Guarded : ::testing::Test {
  Chain chain = Chain::from_urdf_file(kUrdf, "base_link", "tcp");
  Eigen::VectorXd held = (Eigen::VectorXd(6) << 0.1, -0.4, 0.5, 0.05, -0.6, 0.2).finished();

  double tool_move(const Eigen::VectorXd& a, const Eigen::VectorXd& b) const {
    return (chain.forward(a).translation() - chain.forward(b).translation()).norm();
  }
  double tool_turn(const Eigen::VectorXd& a, const Eigen::VectorXd& b) const {
    return Eigen::AngleAxisd(chain.forward(a).rotation().transpose() * chain.forward(b).rotation()).angle();
  }
};

}  // namespace

TEST_F(Guarded, ACommandWithinTheLimitsIsAppliedAsSent) {
  CommandGuard guard(chain, CommandGuardLimits{});
  Eigen::VectorXd wanted = held;
  wanted[1] += 2e-5;  // ~20 um at the tool
  Eigen::VectorXd applied;
  EXPECT_EQ(guard.limit(held, wanted, applied), 0u);
  EXPECT_EQ(applied, wanted);
}

TEST_F(Guarded, OneRadianAwayIsFollowedAtTheToolBound) {
  // The hostile JOINT_COMMAND: 1 rad on every joint. Before, the
  // tool moved 6.3 mm in one tick.
  CommandGuardLimits limits;
  CommandGuard guard(chain, limits);
  const Eigen::VectorXd wanted = held.array() + 1.0;
  Eigen::VectorXd applied;
  const uint32_t flags = guard.limit(held, wanted, applied);
  EXPECT_NE(flags & CommandGuard::kToolStep, 0u);
  EXPECT_NE(flags & CommandGuard::kJointSpeed, 0u);
  EXPECT_LE(tool_move(held, applied), limits.max_step_m * (1 + 1e-3));
  EXPECT_GT(tool_move(held, applied), 0.5 * limits.max_step_m) << "shortened, not refused";
  EXPECT_LE(tool_turn(held, applied), limits.max_step_rad * (1 + 1e-3));
  // ... along the way to the command: every joint moved in its direction.
  for (int j = 0; j < 6; ++j) EXPECT_GT(applied[j], held[j]) << j;
}

TEST_F(Guarded, JointSpeedLimitsAloneBoundAWristFlip) {
  // A wrist joint that barely moves the tool point (the last joint turns the
  // tool about its own axis): only the angular and joint-speed limits hold it.
  CommandGuardLimits limits;
  limits.max_step_rad = 10.0;  // out of the way
  CommandGuard guard(chain, limits);
  Eigen::VectorXd wanted = held;
  wanted[5] += 1.0;
  Eigen::VectorXd applied;
  EXPECT_NE(guard.limit(held, wanted, applied) & CommandGuard::kJointSpeed, 0u);
  EXPECT_NEAR(applied[5] - held[5], chain.velocity_limit()[5] * limits.servo_period_s, 1e-12);
}

TEST_F(Guarded, TheBoundIsExactNotFirstOrder) {
  // Scaled along the joint-space line until the real (forward-kinematics)
  // move is inside, for moves of every size.
  CommandGuardLimits limits;
  CommandGuard guard(chain, limits);
  for (double size : {1e-4, 1e-3, 1e-2, 0.1, 0.5, 3.0}) {
    const Eigen::VectorXd wanted = held + size * Eigen::VectorXd::LinSpaced(6, 1.0, -0.5);
    Eigen::VectorXd applied;
    guard.limit(held, wanted, applied);
    EXPECT_LE(tool_move(held, applied), limits.max_step_m * (1 + 1e-3)) << size;
    EXPECT_LE(tool_turn(held, applied), limits.max_step_rad * (1 + 1e-3)) << size;
  }
}

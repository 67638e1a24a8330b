// ProgramPlayer (rectify_control/program.hpp): the taught path played at the
// servo rate, its joints by IK. On the project's ER10L-C10 with the paper's
// seam (a 40 mm piece of it), checked against the path and the chain's FK.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "rectify_control/kinematics.hpp"
#include "rectify_control/program.hpp"
#include "rectify_control/settings.hpp"

namespace rc = rectify::control;

namespace {

const std::string kUrdf = std::string(RECTIFY_SOURCE_DIR) + "/urdf/er10l_c10.urdf";
constexpr double kServoHz = 250.0;

const rc::Chain& chain() {
  static const rc::Chain c = rc::Chain::from_urdf_file(kUrdf, "base_link", "tcp");
  return c;
}

rc::SeamSettings seam() {
  rc::SeamSettings s;  // the paper's line at (1, -0.25, 0.25) along +y
  s.length_m = 0.04;
  return s;
}

rc::ProgramSettings program(double speed_m_s = 0.01) {
  rc::ProgramSettings p;
  p.d1_m = 0.0;
  p.d2_m = -0.002;
  p.speed_m_s = speed_m_s;
  p.lead_in_s = 0.2;
  p.lead_out_s = 0.1;
  return p;
}

double rotation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return rc::rotation_log(a.linear().transpose() * b.linear()).norm();
}

}  // namespace

// Timing: lead-in at the start, constant speed, lead-out at the end.
TEST(ProgramPlayer, PathDistanceFollowsLeadInSpeedAndLeadOut) {
  const rc::ProgramPlayer player(chain(), seam(), program(0.01), kServoHz);
  const double length = player.taught().length();
  EXPECT_NEAR(length, std::hypot(0.04, 0.002), 1e-12);  // the line moved from 0 to -2 mm
  EXPECT_DOUBLE_EQ(player.duration_s(), 0.2 + length / 0.01 + 0.1);
  EXPECT_EQ(player.ticks(), static_cast<int64_t>(std::ceil(player.duration_s() * kServoHz)) + 1);
  EXPECT_DOUBLE_EQ(player.servo_period_s(), 1.0 / kServoHz);
  EXPECT_EQ(player.path_distance(0.0), 0.0);
  EXPECT_EQ(player.path_distance(0.2), 0.0);  // lead-in: at the start point
  EXPECT_NEAR(player.path_distance(0.2 + 1.0), 0.01, 1e-15);
  EXPECT_NEAR(player.path_distance(0.2 + 2.5), 0.025, 1e-15);
  EXPECT_EQ(player.path_distance(player.duration_s()), length);  // lead-out: at the end point
  EXPECT_EQ(player.path_distance(1e6), length);
}

// The programmed speed at the tool: consecutive poses 1 / rate apart in time
// are speed / rate apart along the path while moving, still before and after.
TEST(ProgramPlayer, PosesMoveAtTheProgrammedSpeed) {
  for (const double speed : {0.005, 0.02}) {
    const rc::ProgramPlayer player(chain(), seam(), program(speed), kServoHz);
    const int64_t first_moving = static_cast<int64_t>(std::ceil(0.2 * kServoHz)) + 1;
    const int64_t last_moving = static_cast<int64_t>((0.2 + player.taught().length() / speed) * kServoHz) - 1;
    for (int64_t k = first_moving; k < last_moving; k += 7) {
      const double step = (player.pose_at_tick(k + 1).translation() - player.pose_at_tick(k).translation()).norm();
      EXPECT_NEAR(step, speed / kServoHz, 1e-12) << "speed " << speed << " tick " << k;
    }
    EXPECT_EQ((player.pose_at_tick(1).translation() - player.pose_at_tick(0).translation()).norm(), 0.0);
    const int64_t end = player.ticks() - 1;
    EXPECT_EQ((player.pose_at_tick(end).translation() - player.pose_at_tick(end - 1).translation()).norm(), 0.0);
  }
  const rc::ProgramPlayer slow(chain(), seam(), program(0.005), kServoHz);
  const rc::ProgramPlayer fast(chain(), seam(), program(0.01), kServoHz);
  const double moving_slow = slow.duration_s() - 0.3, moving_fast = fast.duration_s() - 0.3;
  EXPECT_NEAR(moving_slow / moving_fast, 2.0, 1e-12);
}

// The programmed joints at tick k are the IK of the path at t = k / rate:
// their FK is the path pose; the start joints reach the path's start.
TEST(ProgramPlayer, JointsAtTickAreTheIkOfThePath) {
  rc::ProgramPlayer player(chain(), seam(), program(0.01), kServoHz);
  const Eigen::Isometry3d start = rc::path_pose(player.taught(), 0.0);
  EXPECT_LT((chain().forward(player.start_joints()).translation() - start.translation()).norm(), 1e-9);
  EXPECT_LT(rotation_error(chain().forward(player.start_joints()), start), 1e-9);
  Eigen::VectorXd previous = player.start_joints();
  for (int64_t k = 0; k < player.ticks(); k += 5) {
    const Eigen::VectorXd q = player.joints_at_tick(k);
    const Eigen::Isometry3d fk = chain().forward(q);
    const Eigen::Isometry3d want = player.pose_at_tick(k);
    ASSERT_LT((fk.translation() - want.translation()).norm(), 1e-8) << "tick " << k;
    ASSERT_LT(rotation_error(fk, want), 1e-8) << "tick " << k;
    // The path pose: on the taught line, x along travel (+y world), z into the plates.
    EXPECT_NEAR(want.linear().col(0).dot(Eigen::Vector3d::UnitY()), 0.04 / std::hypot(0.04, 0.002), 1e-12);
    // Seeded from the last tick: a smooth joint path, no branch flip.
    EXPECT_LT((q - previous).cwiseAbs().maxCoeff(), 0.01) << "tick " << k;
    previous = q;
  }
  EXPECT_LT(player.worst_ik_error_m(), 1e-8);
}

// The end of the program: the last tick's pose is the end of the taught path
// (D2 = -2 mm off the seam's end), the same joints when asked again, and
// ticks cannot go back.
TEST(ProgramPlayer, EndOfProgramAndTickOrder) {
  rc::ProgramPlayer player(chain(), seam(), program(0.02), kServoHz);
  const int64_t last = player.ticks() - 1;
  const Eigen::Isometry3d end = player.pose_at_tick(last);
  const Eigen::Vector3d seam_end(1.0, -0.25 + 0.04, 0.25);
  // The taught path runs -D(s) lateral of the seam: D2 = -2 mm puts its end 2 mm to the seam's left.
  EXPECT_NEAR((end.translation() - seam_end).norm(), 0.002, 1e-12);
  EXPECT_EQ(end.translation(), rc::path_pose(player.taught(), player.taught().length()).translation());
  const Eigen::VectorXd q_end = player.joints_at_tick(last);
  EXPECT_EQ(player.joints_at_tick(last), q_end);  // asked again: the same joints
  EXPECT_LT((chain().forward(q_end).translation() - end.translation()).norm(), 1e-8);
  EXPECT_THROW(player.joints_at_tick(last - 1), std::logic_error);
}

// A program too long to play, and a start the arm cannot reach, are refused.
TEST(ProgramPlayer, RefusesUnplayablePrograms) {
  rc::ProgramSettings crawl = program(1e-7);
  EXPECT_THROW(rc::ProgramPlayer(chain(), seam(), crawl, kServoHz), std::runtime_error);
  rc::SeamSettings far = seam();
  far.start = {5.0, 0.0, 0.25};  // 5 m away
  EXPECT_THROW(rc::ProgramPlayer(chain(), far, program(), kServoHz), std::runtime_error);
}

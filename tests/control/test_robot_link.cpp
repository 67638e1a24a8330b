// RobotLink: which joint states the controller answers. Each case is one of
// the ways a stray, forged or restarted peer used to steer the controller.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "rectify_control/robot_link.hpp"

using rectify::control::LinkVerdict;
using rectify::control::RobotLink;
using rectify::control::RobotLinkConfig;

namespace {

constexpr int64_t kT = 4000;
constexpr int kN = 6;

struct Robot {
  int64_t tick = 0;
  int64_t utime = 1700000000000000;
  std::array<double, kN> q{0.1, -0.2, 0.3, 0.0, 0.5, -0.6};
  // The next servo tick: joints move a little, as on a weld path.
  void advance(int64_t ticks = 1) {
    tick += ticks;
    utime += ticks * kT;
    for (double& v : q) v += 1e-5 * static_cast<double>(ticks);
  }
};

RobotLinkConfig config() {
  RobotLinkConfig c;
  c.servo_period_us = kT;
  c.max_joint_speed_rad_s.assign(kN, 3.0);
  return c;
}

LinkVerdict offer(RobotLink& link, const Robot& r) { return link.offer(r.tick, r.utime, r.q.data(), kN); }

// A link locked onto `robot` (two of its states).
RobotLink locked_on(Robot& robot) {
  RobotLink link(config());
  EXPECT_EQ(offer(link, robot), LinkVerdict::kWaiting);
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream);
  return link;
}

}  // namespace

TEST(RobotLink, TheFirstStateAloneIsNotTrusted) {
  Robot robot;
  RobotLink link(config());
  EXPECT_EQ(offer(link, robot), LinkVerdict::kWaiting);
  EXPECT_FALSE(link.locked());
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream);
  EXPECT_TRUE(link.locked());
  EXPECT_EQ(link.tick(), 1);
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kAccept);
}

TEST(RobotLink, ALockstepRobotConfirmsByRepublishing) {
  Robot robot;
  RobotLink link(config());
  EXPECT_EQ(offer(link, robot), LinkVerdict::kWaiting);
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream) << "the same state again confirms it";
  EXPECT_EQ(offer(link, robot), LinkVerdict::kRepeat);
}

TEST(RobotLink, AStrayStateBeforeTheRobotIsNeverLockedOnto) {
  // The stray JOINT_STATE, 0.3 rad off on every joint, heard first.
  Robot robot, stray = robot;
  for (double& v : stray.q) v += 0.3;
  RobotLink link(config());
  EXPECT_EQ(offer(link, stray), LinkVerdict::kWaiting);
  EXPECT_EQ(offer(link, robot), LinkVerdict::kWaiting) << "does not continue the stray state";
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream);
  EXPECT_EQ(link.tick(), 1);
}

TEST(RobotLink, JumpsAreRejectedAndTheRobotGoesOn) {
  Robot robot;
  RobotLink link = locked_on(robot);
  struct Forged {
    const char* what;
    int64_t tick, utime;
  };
  const int64_t i64max = std::numeric_limits<int64_t>::max(), i64min = std::numeric_limits<int64_t>::min();
  for (const Forged& f :
       {Forged{"tick + 500", robot.tick + 500, robot.utime + 500 * kT},
        Forged{"tick 2^62", int64_t{1} << 62, robot.utime + kT}, Forged{"utime 1e15", robot.tick + 1, 1000000000000000},
        Forged{"tick back", robot.tick - 3, robot.utime - 3 * kT}, Forged{"int64 max", i64max, i64max},
        Forged{"int64 min", i64min, i64min}}) {
    SCOPED_TRACE(f.what);
    EXPECT_EQ(link.offer(f.tick, f.utime, robot.q.data(), kN), LinkVerdict::kRejected);
    EXPECT_STRNE(link.why(), "");
    robot.advance();
    EXPECT_EQ(offer(link, robot), LinkVerdict::kAccept) << "the robot's next state is answered";
  }
  EXPECT_EQ(link.rejected(), 6);
}

TEST(RobotLink, LostStatesWithinTheSkipAreFine) {
  Robot robot;
  RobotLink link = locked_on(robot);
  robot.advance(config().max_tick_skip);
  EXPECT_EQ(offer(link, robot), LinkVerdict::kAccept);
}

TEST(RobotLink, JointsFasterThanTheRobotAreNotTheRobot) {
  Robot robot;
  RobotLink link = locked_on(robot);
  Robot fast = robot;
  fast.advance();
  fast.q[2] += 0.3;  // 0.3 rad in 4 ms = 75 rad/s
  EXPECT_EQ(offer(link, fast), LinkVerdict::kRejected);
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kAccept);
}

TEST(RobotLink, SameTickWithOtherContentIsRejected) {
  Robot robot;
  RobotLink link = locked_on(robot);
  Robot other = robot;
  other.q[0] += 1e-3;
  EXPECT_EQ(offer(link, other), LinkVerdict::kRejected);
  EXPECT_EQ(offer(link, robot), LinkVerdict::kRepeat);
}

TEST(RobotLink, ARestartedRobotIsTakenAsANewStream) {
  Robot robot;
  RobotLink link = locked_on(robot);
  for (int k = 0; k < 100; ++k) {
    robot.advance();
    ASSERT_EQ(offer(link, robot), LinkVerdict::kAccept);
  }
  Robot restarted;  // tick 0 again, at the start
  restarted.utime = robot.utime + 5000000;
  EXPECT_EQ(offer(link, restarted), LinkVerdict::kRejected);
  restarted.advance();
  EXPECT_EQ(offer(link, restarted), LinkVerdict::kNewStream);
  EXPECT_EQ(link.tick(), 1);
}

TEST(RobotLink, AStreamThatMovedOnWhileWeWerePausedIsTakenAsANewStream) {
  // This process was stopped for ~3 s: the robot's ticks jump by 714.
  Robot robot;
  RobotLink link = locked_on(robot);
  robot.advance(714);
  EXPECT_EQ(offer(link, robot), LinkVerdict::kRejected);
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream);
}

TEST(RobotLink, AnInterleavedForgerNeverWins) {
  Robot robot;
  RobotLink link = locked_on(robot);
  Robot forger = robot;
  forger.tick += 10000;
  forger.utime += 10000 * kT;
  for (int k = 0; k < 200; ++k) {
    forger.advance();
    ASSERT_EQ(offer(link, forger), LinkVerdict::kRejected) << k;
    robot.advance();
    ASSERT_EQ(offer(link, robot), LinkVerdict::kAccept) << k;
  }
}

TEST(RobotLink, UnlockNeedsAFreshConfirmation) {
  Robot robot;
  RobotLink link = locked_on(robot);
  link.unlock();
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kWaiting);
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream);
}

TEST(RobotLink, NegativeTicksAreNeverARobot) {
  // Found by fuzz_controller_node: a stream at negative ticks was locked and
  // taken over, and the program player threw out of the handler.
  Robot robot;
  robot.tick = -5;
  RobotLink link(config());
  EXPECT_EQ(offer(link, robot), LinkVerdict::kRejected);
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kRejected);
  EXPECT_FALSE(link.locked());
  EXPECT_STREQ(link.why(), "negative tick");
  Robot real;
  EXPECT_EQ(offer(link, real), LinkVerdict::kWaiting);
  real.advance();
  EXPECT_EQ(offer(link, real), LinkVerdict::kNewStream);
  Robot late = real;
  late.tick = std::numeric_limits<int64_t>::min();
  EXPECT_EQ(offer(link, late), LinkVerdict::kRejected);
}

// FollowingWatchdog: a robot that stands still far from its commands is not
// following; one that lags them while it moves (a slow robot catching up) is.
namespace {

using rectify::control::FollowingConfig;
using rectify::control::FollowingWatchdog;

FollowingConfig following(double bound_m = 0.003) {
  FollowingConfig c;
  c.bound_m = bound_m;
  c.still_step_m = 1e-5;
  c.still_ticks = 11;
  return c;
}

}  // namespace

TEST(FollowingWatchdog, AStillRobotFarFromItsCommandsIsNotFollowing) {
  FollowingWatchdog w(following());
  const double robot[3] = {1.0, 0.0, 0.25};
  double command[3] = {1.0, 0.0, 0.25};
  int first = -1;
  for (int k = 0; k < 100 && first < 0; ++k) {
    command[1] += 1e-4;  // the commands run on at 0.1 mm a tick; the robot holds
    if (w.offer(robot, command)) first = k;
  }
  // Beyond 3 mm after 30 ticks; still from the first state on.
  EXPECT_EQ(first, 30);
  EXPECT_NEAR(w.error_m(), 3.1e-3, 1e-12);
  w.reset();  // taken over again: it must stand still for 11 states once more
  for (int k = 0; k < 11; ++k) EXPECT_FALSE(w.offer(robot, command)) << k;
  EXPECT_TRUE(w.offer(robot, command));
  // It moves once (20 um, more than the 10 um of a still step), as far from the command as ever:
  // following again until it has stood still for 11 states more.
  double moved[3] = {robot[0], robot[1] + 2e-5, robot[2]};
  EXPECT_FALSE(w.offer(moved, command));
  for (int k = 0; k < 10; ++k) EXPECT_FALSE(w.offer(moved, command)) << k;
  EXPECT_TRUE(w.offer(moved, command));
  // A step just under the still step counts as still.
  for (int k = 0; k < 100; ++k) {
    moved[1] += 0.9e-5;
    command[1] += 0.9e-5;
    EXPECT_TRUE(w.offer(moved, command)) << k;
  }
}

TEST(FollowingWatchdog, ARobotThatMovesWhileItLagsIsFollowing) {
  FollowingWatchdog w(following());
  double robot[3] = {1.0, 0.0, 0.25}, command[3] = {1.0, 0.0, 0.25};
  for (int k = 0; k < 500; ++k) {
    command[1] += 1e-4;  // the commands at 0.1 mm a tick, the robot at half that: 25 mm behind at the end
    robot[1] += 5e-5;
    EXPECT_FALSE(w.offer(robot, command)) << k;
  }
  EXPECT_GT(w.max_error_m(), 0.02);
}

TEST(FollowingWatchdog, AStillRobotNearItsCommandsAndTheWatchdogOffAreNeverFlagged) {
  FollowingWatchdog near(following()), off(following(0.0));
  const double robot[3] = {1.0, 0.0, 0.25}, within[3] = {1.0, 0.0029, 0.25}, far[3] = {1.0, 0.5, 0.25};
  for (int k = 0; k < 100; ++k) {
    EXPECT_FALSE(near.offer(robot, within));
    EXPECT_FALSE(off.offer(robot, far));
  }
  // A non-finite command (never sent, but the check must not flag it).
  const double nan_command[3] = {NAN, 0.0, 0.0};
  EXPECT_FALSE(near.offer(robot, nan_command));
}

// RobotLink: which joint states the controller answers. Each case is one of
// the ways a stray, forged or restarted peer used to steer the controller.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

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
  int64_t received_us = 5000000;  // on the receiver's clock
  // The next servo tick: joints move a little, as on a weld path.
  void advance(int64_t ticks = 1) {
    tick += ticks;
    utime += ticks * kT;
    received_us += ticks * kT;
    for (double& v : q) v += 1e-5 * static_cast<double>(ticks);
  }
};

RobotLinkConfig config() {
  RobotLinkConfig c;
  c.servo_period_us = kT;
  c.max_joint_speed_rad_s.assign(kN, 3.0);
  return c;
}

LinkVerdict offer(RobotLink& link, const Robot& r) {
  return link.offer(r.tick, r.utime, r.q.data(), kN, r.received_us);
}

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
  robot.received_us += 20000;  // rectify-sim --mode lockstep re-sends after 20 ms, then every 200 ms
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream) << "the same state again confirms it";
  robot.received_us += 200000;
  EXPECT_EQ(offer(link, robot), LinkVerdict::kRepeat);
}

TEST(RobotLink, ACopyOfTheFirstStateIsNotASecondState) {
  // A stray state near the program, its datagram duplicated: before, the copy confirmed it and the
  // controller answered the stray state as the robot's.
  Robot robot, stray = robot;
  for (double& v : stray.q) v += 1e-3;
  RobotLink link(config());
  EXPECT_EQ(offer(link, stray), LinkVerdict::kWaiting);
  stray.received_us += 30;
  EXPECT_EQ(offer(link, stray), LinkVerdict::kWaiting) << "a copy received 30 us later";
  stray.received_us += 9000;
  EXPECT_EQ(offer(link, stray), LinkVerdict::kWaiting) << "and another, within 10 ms of the first";
  EXPECT_FALSE(link.locked());
  robot.received_us = stray.received_us + 100;
  EXPECT_EQ(offer(link, robot), LinkVerdict::kWaiting) << "does not continue the stray state";
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream);
  EXPECT_EQ(link.tick(), 1);
}

TEST(RobotLink, ADuplicatedForgedStateNeverTakesTheLock) {
  // The next tick with its time stamp 1 s off (refused) and joints 1 mRad off, sent twice back to back:
  // before, the copy confirmed the forged state as a new stream and the robot was taken over from its joints.
  Robot robot;
  RobotLink link = locked_on(robot);
  Robot forged = robot;
  forged.advance();
  forged.utime += 1000000;
  for (double& v : forged.q) v += 1e-3;
  forged.received_us = robot.received_us + 500;
  EXPECT_EQ(offer(link, forged), LinkVerdict::kRejected);
  forged.received_us += 20;
  EXPECT_EQ(offer(link, forged), LinkVerdict::kRejected) << "its copy";
  EXPECT_EQ(link.tick(), robot.tick);
  robot.advance();
  EXPECT_EQ(offer(link, robot), LinkVerdict::kAccept);
}

TEST(RobotLink, ARestartedLockstepRobotIsTakenOverWhenItResends) {
  Robot robot;
  RobotLink link = locked_on(robot);
  Robot restarted;  // tick 0 again; it waits on a command for it
  restarted.utime = robot.utime + 3000000;
  restarted.received_us = robot.received_us + 3000000;
  EXPECT_EQ(offer(link, restarted), LinkVerdict::kRejected);
  restarted.received_us += 20000;
  EXPECT_EQ(offer(link, restarted), LinkVerdict::kNewStream);
  EXPECT_EQ(link.tick(), 0);
}

TEST(RobotLink, AReceiveTimeOnAnotherClockStillConfirms) {
  // Each arrival on its own clock (an LCM state and a loop-socket frame): the gap is huge, not a copy's.
  Robot robot;
  RobotLink link(config());
  EXPECT_EQ(offer(link, robot), LinkVerdict::kWaiting);
  robot.received_us -= 1000000000;
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream);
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
    EXPECT_EQ(link.offer(f.tick, f.utime, robot.q.data(), kN, robot.received_us), LinkVerdict::kRejected);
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

// CommandArbiter: one controller commands a robot; one that hears another's
// live commands stands by until the channel has been quiet for its wait.
namespace {

using rectify::control::CommandArbiter;
using rectify::control::CommandArbiterConfig;
using rectify::control::CommandTurn;

CommandArbiterConfig arbiter(uint64_t seed = 7) {
  CommandArbiterConfig c;
  c.live_ticks = 25;
  c.ahead_ticks = 2;
  c.confirm_ticks = 2;
  c.quiet_states = 50;
  c.quiet_jitter_states = 50;
  c.seed = seed;
  return c;
}

}  // namespace

TEST(CommandArbiter, ItsOwnCommandsHeardBackAreNotAnotherController) {
  CommandArbiter a(arbiter());
  for (int64_t tick = 100; tick < 1000; ++tick) {
    const int64_t seq = tick - 100;
    const uint64_t digest = 0x1234 ^ static_cast<uint64_t>(tick) * 977u;
    EXPECT_EQ(a.turn(tick, true), CommandTurn::kCommand);
    a.sent(tick, seq, digest);
    EXPECT_FALSE(a.heard(tick, seq, digest, tick)) << tick;
    // Heard again later (a re-publish, a slow path): still ours.
    if (tick > 110) {
      EXPECT_FALSE(a.heard(tick - 10, seq - 10, 0x1234 ^ static_cast<uint64_t>(tick - 10) * 977u, tick));
    }
  }
  EXPECT_EQ(a.foreign_heard(), 0);
  EXPECT_FALSE(a.standing_by());
}

TEST(CommandArbiter, AnotherControllersCommandsMakeItStandByUntilTheChannelIsQuiet) {
  CommandArbiter a(arbiter());
  EXPECT_EQ(a.turn(500, true), CommandTurn::kCommand);
  a.sent(500, 400, 0xAAAA);
  // The same seq and tick with another digest: not ours. One tick heard: a commanding controller goes on.
  EXPECT_TRUE(a.heard(500, 400, 0xBBBB, 500));
  EXPECT_EQ(a.turn(501, true), CommandTurn::kCommand);
  a.sent(501, 401, 0xAAAB);
  EXPECT_TRUE(a.heard(501, 7, 0xCCCC, 501));  // a second tick: another controller commands
  EXPECT_EQ(a.turn(502, true), CommandTurn::kStandBy);
  EXPECT_TRUE(a.standing_by());
  EXPECT_EQ(a.stood_by(), 1);
  const int wait = a.wait_states();
  EXPECT_GE(wait, 50);
  EXPECT_LE(wait, 100);
  // While the other one commands (a command per state), the wait starts again each time.
  for (int k = 0; k < 300; ++k) {
    EXPECT_TRUE(a.heard(502 + k, 8 + k, 0xCCCC, 502 + k));
    EXPECT_EQ(a.turn(503 + k, false), CommandTurn::kStandBy) << k;
  }
  EXPECT_EQ(a.stood_by(), 1);  // one stand-by, however long
  EXPECT_EQ(a.foreign_heard(), 302);
  // It stops: after `wait` quiet states (re-published ones count), take over.
  int k = 0;
  for (; k < 200 && a.turn(803 + k / 2, false) == CommandTurn::kStandBy; ++k) {
  }
  EXPECT_EQ(k + 1, wait);
  EXPECT_FALSE(a.standing_by());
  EXPECT_EQ(a.turn(900, true), CommandTurn::kCommand);
}

TEST(CommandArbiter, OneForgedCommandDoesNotStopACommandingController) {
  CommandArbiter a(arbiter());
  for (int64_t tick = 0; tick < 1000; ++tick) {
    EXPECT_EQ(a.turn(tick, true), CommandTurn::kCommand) << tick;
    a.sent(tick, tick, 0xA0);
    if (tick % 100 == 50) a.heard(tick, 12345, 0xF0, tick);  // one forged packet every 0.4 s
  }
  EXPECT_EQ(a.foreign_heard(), 10);
  EXPECT_EQ(a.stood_by(), 0);
  // Ticks the robot would not follow are not heard at all: too old, or ahead of its states.
  EXPECT_FALSE(a.heard(974, 3, 0x1, 1000));  // 26 behind
  EXPECT_TRUE(a.heard(975, 3, 0x1, 1000));   // 25 behind
  EXPECT_FALSE(a.heard(1003, 3, 0x1, 1000));
  EXPECT_TRUE(a.heard(1002, 3, 0x1, 1000));
  EXPECT_FALSE(a.heard(std::numeric_limits<int64_t>::max(), 3, 0x1, 1000));
  EXPECT_FALSE(a.heard(std::numeric_limits<int64_t>::min(), 3, 0x1, 1000));
  EXPECT_EQ(a.turn(1000, true), CommandTurn::kStandBy);  // 975 and 1002: two ticks
}

TEST(CommandArbiter, OneAboutToTakeTheRobotStandsBackOnOneCommandHeardBeforeItsLock) {
  // Started beside a controller that runs: it hears its commands before any state is locked (robot tick -1).
  CommandArbiter b(arbiter());
  EXPECT_TRUE(b.heard(740, 739, 0xA0, -1));
  EXPECT_EQ(b.turn(741, false), CommandTurn::kStandBy);  // judged at the first turn: live
  // Heard before the lock but for a tick the robot has long passed: not live, nothing to stand back for.
  CommandArbiter c(arbiter());
  EXPECT_TRUE(c.heard(100, 99, 0xA0, -1));
  EXPECT_EQ(c.turn(741, false), CommandTurn::kCommand);
}

TEST(CommandArbiter, TwoThatCommandAtOnceBothStandBackAndOneTakesTheRobot) {
  // Two controllers on one channel, each hearing the other's commands one state later; the robot gives each
  // a state per tick. Over many seeds, both stand back after the clash, and the one with the shorter wait
  // commands alone after it (the other hears it first and waits again); equal waits clash again, and the
  // next draw decides.
  for (uint64_t seed = 1; seed <= 200; ++seed) {
    CommandArbiter a(arbiter(seed)), b(arbiter(seed * 7919 + 13));
    int64_t seq_a = 0, seq_b = 0;
    int both_commanded = 0, alone = 0;
    bool a_cmd = false, b_cmd = false;  // commanding (sent the last state's command)
    for (int64_t tick = 0; tick < 2000; ++tick) {
      const bool cmd_a = a.turn(tick, a_cmd) != CommandTurn::kStandBy;
      const bool cmd_b = b.turn(tick, b_cmd) != CommandTurn::kStandBy;
      const uint64_t da = 0xA0 + static_cast<uint64_t>(tick), db = 0xB0 + static_cast<uint64_t>(tick);
      if (cmd_a) a.sent(tick, seq_a, da);
      if (cmd_b) b.sent(tick, seq_b, db);
      both_commanded += cmd_a && cmd_b;
      alone += cmd_a != cmd_b;
      // Each hears both commands (its own too) before the next state.
      for (CommandArbiter* x : {&a, &b}) {
        if (cmd_a) x->heard(tick, seq_a, da, tick);
        if (cmd_b) x->heard(tick, seq_b, db, tick);
      }
      seq_a += cmd_a;
      seq_b += cmd_b;
      a_cmd = cmd_a;
      b_cmd = cmd_b;
    }
    EXPECT_GE(both_commanded, 2) << seed;  // they started together, and a commanding one needs two ticks
    EXPECT_LE(both_commanded, 6) << seed;  // and clashed a few times at most
    EXPECT_GT(alone, 1700) << seed;        // then one commanded, alone, to the end
    EXPECT_NE(a.standing_by(), b.standing_by()) << seed;
  }
}

using rectify::control::SensorLock;
using rectify::control::SensorLockConfig;

constexpr bool kFresh = true, kEmpty = false;        // a sample with a measured axis, or an empty frame
constexpr bool kFadedOut = true, kInEffect = false;  // the correction librectify holds

TEST(SensorLock, FollowsTheFirstSensorWhoseSampleWasAcceptedAndRefusesEveryOther) {
  SensorLock lock(SensorLockConfig{500});
  EXPECT_TRUE(lock.admits("laser-b", kFadedOut));  // nothing locked: any sensor may be the first
  EXPECT_FALSE(lock.accepted("laser-a", kFresh));
  EXPECT_TRUE(lock.locked());
  EXPECT_EQ(lock.id(), "laser-a");
  // The locked sensor every 10 steps (25 Hz at 250 Hz), another in between, for 40 s.
  for (int step = 1; step <= 10000; ++step) {
    lock.stepped();
    if (step % 10 == 0) {
      ASSERT_TRUE(lock.admits("laser-a", kInEffect)) << step;
      EXPECT_FALSE(lock.accepted("laser-a", kFresh));
    }
    if (step % 10 == 5) {
      ASSERT_FALSE(lock.admits("laser-b", kInEffect)) << step;
      ASSERT_FALSE(lock.admits("laser-b", kFadedOut)) << step;
      lock.refused();
    }
  }
  EXPECT_EQ(lock.refused_count(), 1000);
  EXPECT_EQ(lock.switches(), 0);
  EXPECT_FALSE(lock.admits("", kFadedOut));
  EXPECT_FALSE(lock.admits("laser-a ", kFadedOut));
  EXPECT_FALSE(lock.admits("laser-", kFadedOut));
}

TEST(SensorLock, EmptyFramesNeitherTakeTheLockNorKeepIt) {
  // An empty frame drives no correction: a sensor (or a forger) that sends
  // only those must not lock the real one out.
  SensorLock lock(SensorLockConfig{500});
  EXPECT_FALSE(lock.accepted("forger", kEmpty));
  EXPECT_FALSE(lock.locked());
  EXPECT_TRUE(lock.admits("laser-a", kFadedOut));
  lock.accepted("laser-a", kFresh);
  // laser-a then sees no seam for good; its correction fades out.
  for (int step = 1; step <= 500; ++step) {
    lock.stepped();
    if (step % 10 == 0) lock.accepted("laser-a", kEmpty);
  }
  EXPECT_EQ(lock.idle_states(), 500);
  EXPECT_TRUE(lock.admits("laser-b", kFadedOut));
}

TEST(SensorLock, AnotherSensorIsLetInOnlyOnceTheLockedOneHadNothingAcceptedForTheLostSpan) {
  SensorLock lock(SensorLockConfig{500});
  lock.accepted("laser-a", kFresh);
  for (int step = 1; step < 500; ++step) {
    lock.stepped();
    ASSERT_FALSE(lock.admits("laser-b", kFadedOut)) << step;  // its correction may still be in effect
  }
  lock.stepped();
  EXPECT_EQ(lock.idle_states(), 500);
  EXPECT_FALSE(lock.admits("laser-b", kInEffect));  // librectify still holds some of a's correction
  EXPECT_TRUE(lock.admits("laser-b", kFadedOut));
  EXPECT_TRUE(lock.admits("laser-a", kFadedOut));  // whichever comes first and is accepted
  EXPECT_FALSE(lock.accepted("laser-b", kEmpty));  // an empty frame of b: a is still the one followed
  EXPECT_EQ(lock.id(), "laser-a");
  EXPECT_TRUE(lock.accepted("laser-b", kFresh));
  EXPECT_EQ(lock.switches(), 1);
  EXPECT_EQ(lock.id(), "laser-b");
  EXPECT_FALSE(lock.admits("laser-a", kFadedOut));  // the old one back: refused until b has been silent as long
  for (int step = 0; step < 499; ++step) lock.stepped();
  EXPECT_FALSE(lock.admits("laser-a", kFadedOut));
  // A sample of the locked sensor restarts the span.
  EXPECT_FALSE(lock.accepted("laser-b", kFresh));
  for (int step = 0; step < 499; ++step) lock.stepped();
  EXPECT_FALSE(lock.admits("laser-a", kFadedOut));
}

TEST(SensorLock, NamesAreComparedWhole) {
  // Receivers refuse sensor_id longer than kMaxId (lcm_wire.hpp): the longest a
  // controller meets is compared to its last byte.
  SensorLock lock(SensorLockConfig{500});
  const std::string longest(SensorLock::kMaxId, 'x');
  lock.accepted(longest, kFresh);
  EXPECT_TRUE(lock.admits(longest, kInEffect));
  EXPECT_FALSE(lock.admits(longest.substr(0, SensorLock::kMaxId - 1), kFadedOut));
  EXPECT_FALSE(lock.admits(longest.substr(0, SensorLock::kMaxId - 1) + "y", kFadedOut));
  EXPECT_EQ(lock.id().size(), SensorLock::kMaxId);
}

TEST(SensorLock, APinnedSensorIsTheOnlyOneEverAdmitted) {
  SensorLock lock(SensorLockConfig{500});
  lock.pin("laser-a");
  EXPECT_TRUE(lock.pinned());
  EXPECT_FALSE(lock.admits("forger", kFadedOut));  // one that speaks first does not take the lock
  for (int step = 0; step < 5000; ++step) lock.stepped();
  EXPECT_FALSE(lock.admits("forger", kFadedOut));  // nor one that speaks while laser-a is silent
  EXPECT_TRUE(lock.admits("laser-a", kInEffect));
  EXPECT_FALSE(lock.accepted("laser-a", kFresh));
  EXPECT_EQ(lock.id(), "laser-a");
  EXPECT_EQ(lock.switches(), 0);
}

TEST(SensorLock, NamesItTellsApartPrintApart) {
  EXPECT_EQ(SensorLock::printable("rectify-sim laser"), "'rectify-sim laser'");
  // Bytes outside printable ASCII, and the backslash that introduces them, are escaped.
  EXPECT_EQ(SensorLock::printable(std::string("a\tb\x7f\xff\\x09", 9)), "'a\\x09b\\x7f\\xff\\x5cx09'");
  EXPECT_EQ(SensorLock::printable(std::string("a\0b", 3)), "'a\\x00b'");
  EXPECT_NE(SensorLock::printable("a?b"), SensorLock::printable("a\x01"
                                                                "b"));
  // Two names that differ only in their last compared byte print apart.
  const std::string longest(SensorLock::kMaxId, 'x');
  EXPECT_NE(SensorLock::printable(longest), SensorLock::printable(longest.substr(0, SensorLock::kMaxId - 1) + "y"));
  EXPECT_EQ(SensorLock::printable(longest), "'" + longest + "'");
  EXPECT_EQ(SensorLock::printable(longest + "z"), "'" + longest + "...'");
}

TEST(RobotLink, AtAFastServoRateTimeMustStillAdvance) {
  // At 1 kHz the time tolerance (2 ms + 1 %) is wider than the servo period:
  // a state stamped no later than the last one is refused all the same.
  RobotLinkConfig c = config();
  c.servo_period_us = 1000;
  RobotLink link(c);
  Robot robot;
  EXPECT_EQ(offer(link, robot), LinkVerdict::kWaiting);
  robot.tick += 1;
  robot.utime += 1000;
  EXPECT_EQ(offer(link, robot), LinkVerdict::kNewStream);
  EXPECT_EQ(link.offer(robot.tick + 1, robot.utime, robot.q.data(), kN, robot.received_us), LinkVerdict::kRejected);
  EXPECT_STREQ(link.why(), "time stamp did not advance");
  EXPECT_EQ(link.offer(robot.tick + 1, robot.utime - 900, robot.q.data(), kN, robot.received_us),
            LinkVerdict::kRejected);
  EXPECT_EQ(link.offer(robot.tick + 1, robot.utime + 1000, robot.q.data(), kN, robot.received_us),
            LinkVerdict::kAccept);
}

using rectify::control::RateVerdict;
using rectify::control::TickRateConfig;
using rectify::control::TickRateWatch;

TEST(TickRateWatch, ARobotAtTwiceTheRatePassesTheLinkStateByStateButNotTheWatch) {
  RobotLink link(config());
  TickRateWatch watch(TickRateConfig{kT, 250, 0.05});
  Robot robot;
  int off = 0, judged = 0;
  for (int i = 0; i < 1000; ++i) {
    const LinkVerdict v = offer(link, robot);
    ASSERT_NE(v, LinkVerdict::kRejected) << "state " << i << ": " << link.why();
    if (v == LinkVerdict::kAccept || v == LinkVerdict::kNewStream) {
      const RateVerdict r = watch.offer(robot.tick, robot.utime);
      judged += r != RateVerdict::kNone;
      off += r == RateVerdict::kOff;
    }
    robot.tick += 1;  // a 500 Hz robot, its clock right: 2 ms a tick
    robot.utime += kT / 2;
  }
  EXPECT_EQ(judged, 3);
  EXPECT_EQ(off, 3);
  EXPECT_DOUBLE_EQ(watch.period_us(), kT / 2.0);
  EXPECT_EQ(watch.off_windows(), 3);
}

TEST(TickRateWatch, JitterAndLostStatesAtTheConfiguredRateAreRight) {
  // A bridge that stamps states when they arrive: +-0.95 ms on each (as much
  // as the link lets two states differ by), and every seventh state lost
  // (fixed seed).
  RobotLink link(config());
  TickRateWatch watch(TickRateConfig{kT, 250, 0.05});
  uint64_t rng = 12345;
  auto jitter_us = [&rng] {
    rng = rng * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<int64_t>((rng >> 33) % 1901) - 950;
  };
  Robot robot;
  int right = 0;
  for (int i = 0; i < 5000; ++i) {
    robot.advance();
    if (i % 7 == 3) continue;
    const int64_t stamped = robot.utime + jitter_us();
    const LinkVerdict v = link.offer(robot.tick, stamped, robot.q.data(), kN, robot.received_us);
    ASSERT_NE(v, LinkVerdict::kRejected) << "state " << i << ": " << link.why();
    if (v != LinkVerdict::kAccept && v != LinkVerdict::kNewStream) continue;
    const RateVerdict r = watch.offer(robot.tick, stamped);
    ASSERT_NE(r, RateVerdict::kOff) << "window ending at tick " << robot.tick << ": " << watch.period_us() << " us";
    right += r == RateVerdict::kRight;
  }
  EXPECT_GE(right, 19);
  EXPECT_NEAR(watch.worst_period_us(), kT, 0.005 * kT);
}

TEST(TickRateWatch, TheToleranceIsRelativeToTheConfiguredPeriod) {
  for (const auto& [period, expected] : {std::pair<int64_t, RateVerdict>{4150, RateVerdict::kRight},
                                         {3800, RateVerdict::kRight},
                                         {4250, RateVerdict::kOff},
                                         {3700, RateVerdict::kOff}}) {
    TickRateWatch watch(TickRateConfig{kT, 100, 0.05});
    RateVerdict first = RateVerdict::kNone;
    for (int64_t t = 0; t <= 100 && first == RateVerdict::kNone; ++t) first = watch.offer(t, 5000 + t * period);
    EXPECT_EQ(first, expected) << period << " us a tick";
    EXPECT_DOUBLE_EQ(watch.period_us(), static_cast<double>(period));
  }
}

TEST(TickRateWatch, ANewStreamStartsANewWindow) {
  TickRateWatch watch(TickRateConfig{kT, 100, 0.05});
  for (int64_t t = 200; t < 260; ++t) EXPECT_EQ(watch.offer(t, t * 2000), RateVerdict::kNone);
  // A restarted robot (ticks from 0 again, at the right rate): nothing of the last stream counts.
  for (int64_t t = 0; t < 100; ++t) EXPECT_EQ(watch.offer(t, 7000000 + t * kT), RateVerdict::kNone);
  EXPECT_EQ(watch.offer(100, 7000000 + 100 * kT), RateVerdict::kRight);
  watch.reset();
  for (int64_t t = 500; t < 600; ++t) EXPECT_EQ(watch.offer(t, t * 2000), RateVerdict::kNone);
  EXPECT_EQ(watch.offer(600, 600 * 2000), RateVerdict::kOff);
  EXPECT_EQ(watch.windows(), 2);
  EXPECT_EQ(watch.off_windows(), 1);
  EXPECT_DOUBLE_EQ(watch.worst_period_us(), 2000.0);
}

TEST(TickRateWatch, ExtremeTicksAndTimesDoNotOverflow) {
  constexpr int64_t kMax = std::numeric_limits<int64_t>::max();
  TickRateWatch watch(TickRateConfig{kT, 1, 0.05});
  EXPECT_EQ(watch.offer(0, std::numeric_limits<int64_t>::min()), RateVerdict::kNone);
  EXPECT_EQ(watch.offer(kMax, kMax), RateVerdict::kOff);  // saturated: about 1 us a tick, judged, no UB
  EXPECT_EQ(watch.offer(1, 0), RateVerdict::kNone);       // back: a new window
  EXPECT_TRUE(std::isfinite(watch.period_us()));
}

TEST(TickRateWatch, ASlowRobotIsJudgedAfterAWindowOfItsTimeStamps) {
  // 8 ms a tick at 4 ms configured: judged after 1 s of its stamps (125 ticks), not after 250 ticks (2 s).
  TickRateWatch watch(TickRateConfig{kT, 250, 0.05});
  int64_t judged_at = -1;
  for (int64_t t = 0; t <= 250 && judged_at < 0; ++t)
    if (watch.offer(t, t * 2 * kT) == RateVerdict::kOff) judged_at = t;
  EXPECT_EQ(judged_at, 125);
  EXPECT_DOUBLE_EQ(watch.period_us(), 2.0 * kT);
  // A window never closes on a few stamps far apart: at least a quarter of window_ticks.
  TickRateWatch sparse(TickRateConfig{kT, 250, 0.05});
  EXPECT_EQ(sparse.offer(0, 0), RateVerdict::kNone);
  EXPECT_EQ(sparse.offer(25, 2000000), RateVerdict::kNone);  // RobotLink would refuse it; the watch waits all the same
  EXPECT_EQ(sparse.offer(62, 2100000), RateVerdict::kOff);
}

TEST(TickRateWatch, OnceOffItIsRightAgainOnlyWithinHalfTheTolerance) {
  TickRateWatch watch(TickRateConfig{kT, 100, 0.05});
  int64_t tick = 0, utime = 0;
  auto window = [&](int64_t period) {
    RateVerdict v = RateVerdict::kNone;
    for (int i = 0; i < 200 && v == RateVerdict::kNone; ++i) v = watch.offer(tick += 1, utime += period);
    return v;
  };
  watch.offer(tick, utime);
  EXPECT_EQ(window(4150), RateVerdict::kRight);  // 3.75 %: right while it has been right
  EXPECT_EQ(window(4300), RateVerdict::kOff);    // 7.5 %
  EXPECT_EQ(window(4150), RateVerdict::kOff);    // 3.75 %: not right again yet
  EXPECT_TRUE(watch.off());
  EXPECT_EQ(window(4080), RateVerdict::kRight);  // 2 %
  EXPECT_EQ(window(4150), RateVerdict::kRight);
  EXPECT_EQ(watch.off_windows(), 2);
}

// ControllerCore (rectify_control/controller_core.hpp): librectify configured
// from the settings and stepped per servo tick. On the project's ER10L-C10 at
// the start of the paper's program, with an ideal robot (it follows each
// command exactly) and a seam sample computed from the commanded tool pose.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "rectify_control/controller_core.hpp"
#include "rectify_control/kinematics.hpp"
#include "rectify_control/program.hpp"
#include "rectify_control/settings.hpp"

namespace rc = rectify::control;

namespace {

const std::string kUrdf = std::string(RECTIFY_SOURCE_DIR) + "/urdf/er10l_c10.urdf";
constexpr uint32_t kYZ = RECTIFY_AXIS_Y | RECTIFY_AXIS_Z;

const rc::Chain& chain() {
  static const rc::Chain c = rc::Chain::from_urdf_file(kUrdf, "base_link", "tcp");
  return c;
}

// The programmed joints: the start of the paper's program.
const Eigen::VectorXd& q0() {
  static const Eigen::VectorXd q = [] {
    rc::ProgramPlayer player(chain(), rc::SeamSettings{}, rc::ProgramSettings{}, 250.0);
    return player.start_joints();
  }();
  return q;
}

// A cell: the programmed joints held still, a seam point fixed in the world
// at `offset` from the programmed tool point (tool frame), the robot
// following every command, a sample every `period_ticks` servo ticks.
struct Cell {
  rc::ControllerSettings controller;
  rc::LaserSensorParams sensor;
  rc::RobotSettings robot;
  Eigen::Vector3d seam_world;
  Eigen::VectorXd q = q0();
  int64_t tick = 0, seq = 0;
  std::unique_ptr<rc::ControllerCore> core;

  explicit Cell(const Eigen::Vector3d& offset, const rc::ControllerSettings& c = {}) : controller(c) {
    const Eigen::Isometry3d tool = chain().forward(q0());
    seam_world = tool * offset;
    core = std::make_unique<rc::ControllerCore>(controller, sensor, robot, chain());
  }
  int64_t utime() const { return tick * static_cast<int64_t>(std::llround(1e6 / robot.servo_rate_hz)); }
  // x_E = seam - tool point in the tool frame of the joints the robot holds.
  Eigen::Vector3d x_error() const { return chain().forward(q).inverse() * seam_world; }
  rectify_error sample(uint32_t mask = kYZ) {
    const Eigen::Vector3d e = x_error();
    const double offset[6] = {e.x(), e.y(), e.z(), 0, 0, 0};
    return core->on_seam(utime(), seq++, mask, offset);
  }
  const rc::CommandSample& step() {
    const rc::CommandSample& s = core->step(tick, utime(), q0(), q);
    if (s.error == RECTIFY_OK) q = s.commanded;
    ++tick;
    return s;
  }
  // The tool's displacement from the programmed tool point, programmed tool frame.
  Eigen::Vector3d moved() const { return chain().forward(q0()).inverse() * chain().forward(q).translation(); }
};

}  // namespace

// The settings become librectify's configuration: periods from the rates,
// ki from the per-sample gain, the actuator delay from the command lag, the
// plausibility bound from the field of view.
TEST(ControllerCore, ConfigurationHonoursTheRateSettings) {
  rc::ControllerSettings c;
  c.ki_per_sample = 0.2;
  c.kp = 0.3;
  c.stale_timeout_s = 0.25;
  c.ramp_out_after_s = 0.8;
  c.ramp_out_duration_s = 0.4;
  c.max_servo_gap_s = 0.015;
  rc::LaserSensorParams sensor;
  sensor.rate_hz = 50.0;
  sensor.field_of_view_m = 0.08;
  rc::RobotSettings robot;
  robot.servo_rate_hz = 500.0;
  robot.command_lag_s = 0.04;
  const rectify_config cfg = rc::controller_config(c, sensor, robot, chain());
  EXPECT_EQ(cfg.n_joints, chain().dof());
  EXPECT_EQ(cfg.sensor_period_us, 20000);
  EXPECT_EQ(cfg.servo_period_us, 2000);
  EXPECT_EQ(cfg.future_tolerance_us, 2000);
  EXPECT_EQ(cfg.actuator_delay_us, 42000);  // command lag + one servo period
  EXPECT_EQ(cfg.stale_timeout_us, 250000);
  EXPECT_EQ(cfg.ramp_out_after_us, 800000);
  EXPECT_EQ(cfg.ramp_out_duration_us, 400000);
  EXPECT_EQ(cfg.max_servo_gap_us, 15000);
  EXPECT_DOUBLE_EQ(cfg.plausible_linear_m, 0.08);
  for (int i = 0; i < RECTIFY_TASK_DIM; ++i) {
    EXPECT_DOUBLE_EQ(cfg.kp[i], 0.3);
    EXPECT_DOUBLE_EQ(cfg.ki[i], 0.2 * 50.0);  // 1/s
  }
  for (int j = 0; j < chain().dof(); ++j) {
    EXPECT_EQ(cfg.joint_lower_rad[j], chain().lower()[j]);
    EXPECT_EQ(cfg.joint_upper_rad[j], chain().upper()[j]);
    EXPECT_EQ(cfg.joint_bound_rad[j], c.joint_bound_rad);
  }
  c.actuator_delay_s = 0.1;        // given: taken as it is
  sensor.field_of_view_m = 0.005;  // a narrow line: the bound stays 10 mm
  const rectify_config given = rc::controller_config(c, sensor, robot, chain());
  EXPECT_EQ(given.actuator_delay_us, 100000);
  EXPECT_DOUBLE_EQ(given.plausible_linear_m, 0.01);
}

// The controller process's following-error watchdog: automatic, three times
// what a robot that follows can lag (the per-step bound each servo period of
// the actuator delay), at least 1 mm; or as given; 0 is off.
TEST(ControllerCore, FollowingErrorBoundIsThreeDelaysOfTheStepBound) {
  rc::ControllerSettings c;
  rc::RobotSettings robot;
  robot.servo_rate_hz = 250.0;
  robot.command_lag_s = 0.04;
  EXPECT_EQ(c.max_following_error_m, -1.0);
  EXPECT_DOUBLE_EQ(rc::following_error_bound_m(c, robot), 3.0 * 1e-4 * 11.0);  // 40 ms + one 4 ms period
  c.actuator_delay_s = 0.1;
  EXPECT_DOUBLE_EQ(rc::following_error_bound_m(c, robot), 3.0 * 1e-4 * 25.0);
  c.max_step_linear_m = 1e-6;
  EXPECT_DOUBLE_EQ(rc::following_error_bound_m(c, robot), 1e-3);
  c.max_following_error_m = 0.002;
  EXPECT_DOUBLE_EQ(rc::following_error_bound_m(c, robot), 0.002);
  c.max_following_error_m = 0.0;
  EXPECT_DOUBLE_EQ(rc::following_error_bound_m(c, robot), 0.0);
  // Still: a tool step under a tenth of the per-step bound, for the delay's servo periods.
  const rc::FollowingConfig f = rc::following_config(rc::ControllerSettings{}, robot);
  EXPECT_DOUBLE_EQ(f.bound_m, 3.3e-3);
  EXPECT_DOUBLE_EQ(f.still_step_m, 1e-5);
  EXPECT_EQ(f.still_ticks, 11);
}

// A seam 1 mm to the side and 0.5 mm deeper: the correction moves the tool
// onto it (the PI law closes 10 % of the error per sample), never further
// than the offset, by at most the per-tick motion bound each tick, with the
// joints within their correction bound; the uncorrected axis x stays put.
TEST(ControllerCore, SeamSampleLeadsToABoundedCorrection) {
  Cell cell(Eigen::Vector3d(0.002, 0.001, 0.0005));
  Eigen::Vector3d last = cell.moved();
  double most_y = 0.0;
  for (int k = 0; k < 1250; ++k) {  // 5 s at 250 Hz, a sample every 40 ms
    if (k % 10 == 0) {
      ASSERT_EQ(cell.sample(kYZ | RECTIFY_AXIS_X), RECTIFY_OK) << k;
    }
    const rc::CommandSample& s = cell.step();
    ASSERT_EQ(s.error, RECTIFY_OK) << k;
    const Eigen::Vector3d now = cell.moved();
    EXPECT_LE((now - last).norm(), cell.controller.max_step_linear_m + 1e-9) << k;
    EXPECT_LE(s.correction.cwiseAbs().maxCoeff(), cell.controller.joint_bound_rad) << k;
    most_y = std::max(most_y, now.y());
    last = now;
  }
  const rc::CommandSample& end = cell.core->last();
  EXPECT_EQ(end.out.state, RECTIFY_STATE_TRACKING);
  EXPECT_NEAR(cell.moved().y(), 0.001, 1e-6);
  EXPECT_NEAR(cell.moved().z(), 0.0005, 1e-6);
  EXPECT_NEAR(cell.moved().x(), 0.0, 1e-6);  // x is not corrected (axes y, z)
  EXPECT_LE(most_y, 0.001 * 1.05);           // no overshoot worth the name
  EXPECT_EQ(end.programmed, q0());
  EXPECT_LT((end.commanded - (end.programmed + end.correction)).cwiseAbs().maxCoeff(), 1e-12);
}

// Without a sample the command is the program; a step for another robot is refused.
TEST(ControllerCore, NoSampleNoCorrectionAndWrongSizeRefused) {
  Cell cell(Eigen::Vector3d(0.0, 0.001, 0.0));
  for (int k = 0; k < 25; ++k) {
    const rc::CommandSample& s = cell.step();
    ASSERT_EQ(s.error, RECTIFY_OK);
    EXPECT_EQ(s.out.state, RECTIFY_STATE_WAITING);
    EXPECT_EQ(s.commanded, q0());
    EXPECT_EQ(s.correction.norm(), 0.0);
  }
  const rc::CommandSample& wrong = cell.core->step(cell.tick, cell.utime(), Eigen::VectorXd::Zero(3), {});
  EXPECT_EQ(wrong.error, RECTIFY_E_STEP_NONFINITE);
  EXPECT_EQ(cell.core->set_gains(-2.0, 1.0), RECTIFY_E_CONFIG_GAIN);
}

// Refused samples: bad mask, non-finite or implausible values, duplicate,
// out of order, from the future: the error the controller acts on stays the
// accepted sample's.
TEST(ControllerCore, RefusedSamplesLeaveTheCorrectionAlone) {
  Cell cell(Eigen::Vector3d(0.0, 0.001, 0.0));
  const double accepted_y = cell.x_error().y();
  ASSERT_EQ(cell.sample(), RECTIFY_OK);  // seq 0 at t = 0
  cell.step();
  const double ok[6] = {0, 0.001, 0, 0, 0, 0};
  const double nan[6] = {0, std::numeric_limits<double>::quiet_NaN(), 0, 0, 0, 0};
  const double huge[6] = {0, 0.06, 0, 0, 0, 0};  // beyond the 50 mm field of view
  EXPECT_EQ(cell.core->on_seam(cell.utime(), 5, 0x40u, ok), RECTIFY_E_MEAS_MASK);
  EXPECT_EQ(cell.core->on_seam(cell.utime(), 5, kYZ, nan), RECTIFY_E_MEAS_NONFINITE);
  EXPECT_EQ(cell.core->on_seam(cell.utime(), 5, kYZ, huge), RECTIFY_E_MEAS_IMPLAUSIBLE);
  EXPECT_EQ(cell.core->on_seam(0, 0, kYZ, ok), RECTIFY_E_MEAS_DUPLICATE);
  EXPECT_EQ(cell.core->on_seam(cell.utime() + 1000000, 1, kYZ, ok), RECTIFY_E_MEAS_FUTURE);
  const Eigen::Vector3d before = cell.moved();
  const rc::CommandSample& s = cell.step();
  EXPECT_EQ(s.error, RECTIFY_OK);
  EXPECT_EQ(s.out.x_error[1], accepted_y);  // still the accepted sample's
  EXPECT_LE((cell.moved() - before).norm(), cell.controller.max_step_linear_m + 1e-12);
  // An axis the settings do not correct is masked off, not refused.
  const double rx[6] = {0, 0, 0, 0.01, 0, 0};
  EXPECT_EQ(cell.core->on_seam(cell.utime(), 1, RECTIFY_AXIS_RX, rx), RECTIFY_OK);
  EXPECT_EQ(cell.core->on_seam(cell.utime() - 8000, 2, kYZ, ok), RECTIFY_E_MEAS_OUT_OF_ORDER);
}

// Stale input: the sensor falls silent. The correction is held past
// stale_timeout_s, faded out after ramp_out_after_s over ramp_out_duration_s,
// then gone; a fresh sample takes up tracking again.
TEST(ControllerCore, StaleInputIsHeldThenRampedOut) {
  Cell cell(Eigen::Vector3d(0.0, 0.001, 0.0));
  for (int k = 0; k < 500; ++k) {  // 2 s of tracking
    if (k % 10 == 0) cell.sample();
    cell.step();
  }
  const int64_t last_capture = (cell.tick - 10) * 4000;
  const double tracked_y = cell.moved().y();
  ASSERT_NEAR(tracked_y, 0.001, 2e-5);
  Eigen::VectorXd held;
  bool saw_stale = false, saw_ramp = false, saw_lost = false;
  for (int k = 0; k < 750; ++k) {  // 3 s silent
    const rc::CommandSample& s = cell.step();
    ASSERT_EQ(s.error, RECTIFY_OK);
    const int64_t age = s.utime - last_capture;
    EXPECT_EQ(s.out.sensor_age_us, age);
    if (age <= 300000) {
      EXPECT_EQ(s.out.state, RECTIFY_STATE_TRACKING) << age;
    } else if (age <= 1000000) {
      EXPECT_EQ(s.out.state, RECTIFY_STATE_STALE) << age;
      if (!saw_stale) held = s.commanded;
      saw_stale = true;
      EXPECT_EQ(s.commanded, held) << age;  // held, not integrated further
    } else if (age < 2000000) {
      EXPECT_EQ(s.out.state, RECTIFY_STATE_RAMP_OUT) << age;
      saw_ramp = true;
    } else if (age > 2000000 + 4000) {
      EXPECT_EQ(s.out.state, RECTIFY_STATE_LOST) << age;
      EXPECT_LT(s.correction.cwiseAbs().maxCoeff(), 1e-12) << age;
      saw_lost = true;
    }
  }
  EXPECT_TRUE(saw_stale && saw_ramp && saw_lost);
  EXPECT_NEAR(cell.moved().y(), 0.0, 1e-9);  // back on the program
  ASSERT_EQ(cell.sample(), RECTIFY_OK);
  EXPECT_EQ(cell.step().out.state, RECTIFY_STATE_TRACKING);
}

// Disabled: no correction however large the error; once the (empty)
// correction has faded out over ramp_out_duration_s the state is DISABLED.
TEST(ControllerCore, DisabledControllerCommandsTheProgram) {
  rc::ControllerSettings off;
  off.enabled = false;
  Cell cell(Eigen::Vector3d(0.0, 0.003, 0.0), off);
  for (int k = 0; k < 500; ++k) {  // 2 s
    if (k % 10 == 0) cell.sample();
    const rc::CommandSample& s = cell.step();
    ASSERT_EQ(s.error, RECTIFY_OK);
    EXPECT_EQ(s.commanded, q0()) << k;
    EXPECT_TRUE(s.out.state == RECTIFY_STATE_RAMP_OUT || s.out.state == RECTIFY_STATE_DISABLED) << k;
  }
  EXPECT_EQ(cell.core->last().out.state, RECTIFY_STATE_DISABLED);
  // Enabled again: tracking, toward the seam.
  ASSERT_EQ(cell.core->set_enabled(true), RECTIFY_OK);
  for (int k = 0; k < 100; ++k) {
    if (k % 10 == 0) cell.sample();
    cell.step();
  }
  EXPECT_EQ(cell.core->last().out.state, RECTIFY_STATE_TRACKING);
  EXPECT_GT(cell.moved().y(), 0.0005);
}

TEST(StatsTotals, CountOverFreshControllersAndPastTheWrap) {
  using rectify::control::StatsTotals;
  StatsTotals totals;
  rectify_stats now{};
  now.steps = 1000;
  now.measurements_accepted = 40;
  now.rejected[RECTIFY_E_MEAS_DUPLICATE] = 3;
  totals.update(now);
  totals.update(now);  // nothing moved: nothing added
  EXPECT_EQ(totals.steps, 1000);
  // A take-over: the old controller's last counters, then a fresh one from 0.
  now.steps = 1200;
  totals.update(now);
  totals.restart();
  rectify_stats fresh{};
  fresh.steps = 5;
  fresh.rejected[RECTIFY_E_MEAS_DUPLICATE] = 1;
  totals.update(fresh);
  EXPECT_EQ(totals.steps, 1205);
  EXPECT_EQ(totals.measurements_accepted, 40);
  EXPECT_EQ(totals.rejected[RECTIFY_E_MEAS_DUPLICATE], 4);
  // A uint32 counter wraps (a flood of refused samples): the total goes on.
  fresh.rejected[RECTIFY_E_MEAS_DUPLICATE] = 0xFFFFFFF0u;
  totals.update(fresh);
  fresh.rejected[RECTIFY_E_MEAS_DUPLICATE] = 0x10u;  // 0x20 later, past 2^32
  totals.update(fresh);
  EXPECT_EQ(totals.rejected[RECTIFY_E_MEAS_DUPLICATE], 4 + (int64_t{1} << 32) + 0x10 - 1);
}

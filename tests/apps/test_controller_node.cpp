// rectify::apps::ControllerNode in bridge mode on an in-process LCM
// (memq://), driven tick by tick by a robot model written here: states whose
// measured joints reach each command it follows 44 ms later (a pure delay;
// the simulated arm lags about as much, as a first-order response), the program's
// joints and path distance of tests/mp/short_look_ahead.toml (the seam model
// on: it places samples by path distance), seam samples, and another
// controller's commands when a case wants them. Deterministic (the stand-by
// wait's random share is seeded; no clock but the messages' own, no
// network), so what the real-time multi-process tests can only provoke is
// checked here exactly, and a failing seed runs again alike (RECTIFY_NODE_SEED,
// RECTIFY_NODE_RUNS=1, RECTIFY_NODE_DEBUG=1 to print each step over the bound).
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>
#include <rectify/joint_command_t.hpp>
#include <rectify/rectify_status_t.hpp>
#include <rectify/robot_state_t.hpp>
#include <rectify/seam_offset_t.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "controller/controller_node.hpp"
#include "rectify_control/controller_core.hpp"
#include "rectify_control/kinematics.hpp"
#include "rectify_control/program.hpp"
#include "rectify_scenario/scenario.hpp"

namespace {

constexpr int64_t kForeignSeq0 = int64_t{1} << 40;  // the other controller's first command seq
constexpr int kStandByStatus = rectify::rectify_status_t::ROBOT_STANDBY;
constexpr int kLockedStatus = rectify::rectify_status_t::ROBOT_LOCKED;

struct BridgeRobot {
  lcm::LCM lcm{"memq://"};
  rectify::apps::Channels ch;
  rectify::Scenario scenario;
  std::unique_ptr<rectify::control::Chain> chain;
  std::unique_ptr<rectify::control::ProgramPlayer> player;
  std::unique_ptr<rectify::apps::ControllerNode> node;
  int n = 0;

  // The robot: the command in effect (the last one it followed), and the
  // joints it measures, which reach that command kLagTicks later.
  static constexpr int kLagTicks = 11;  // 44 ms
  Eigen::VectorXd target;
  std::vector<Eigen::VectorXd> targets_by_tick;  // target at the end of each tick (index: tick)
  int64_t tick = -1;
  double path_offset_m = 0.0;     // added to the program's path distance (a reset, a second pass)
  bool foreign_commands = false;  // another controller answers every state
  int64_t foreign_seq = kForeignSeq0;
  std::vector<int64_t> own_command_ticks;  // the node's commands, by the tick they answer
  rectify::rectify_status_t last_status{};
  bool stood_by = false;

  // Faults a case may switch on, tick by tick.
  bool holds = false;                                            // the robot ignores commands (its own stop)
  int64_t resumed_at = std::numeric_limits<int64_t>::min() / 2;  // the tick it followed again
  Eigen::VectorXd programmed_glitch;                             // added to the programmed joints it reports
  Eigen::VectorXd measured_glitch;                               // added to the measured joints it reports
  int64_t seam_seq = 0;

  // The per-tick bound, judged twice on the node's commands, at the tool
  // point and in rotation (the measurement frame: the tool link here) and at
  // each joint, all three against the same reference:
  //  - the node's own: within the bound of its previous command, or of the
  //    measured joints of the state it answers (a take-over);
  //  - at the robot: each command it follows within the bound of the one
  //    in effect (from the node or from another controller), but those of
  //    its lag after it ignored commands for a while (the node's ran on
  //    with the program meanwhile: within the following bound) and those
  //    right after another controller's (both commanding at once: the node
  //    stands back on hearing the other's second tick).
  double bound_m = 0.0, angular_bound_rad = 0.0, joint_bound_rad = 0.0, following_bound_m = 0.0;
  bool have_own = false;
  Eigen::VectorXd last_own, answered_measured;
  double worst_step = 0.0, worst_robot_step = 0.0, worst_resume_m = 0.0;  // bounds; m
  int64_t worst_step_tick = -1, worst_robot_step_tick = -1, over_bound = 0, robot_over_bound = 0, resumes = 0,
          resume_steps = 0;
  int64_t last_foreign_tick = std::numeric_limits<int64_t>::min() / 2, after_foreign = 0;

  explicit BridgeRobot(uint64_t standby_wait_seed = 1) {
    scenario = rectify::load_scenario(std::string(RECTIFY_SOURCE_DIR) + "/tests/mp/short_look_ahead.toml");
    const std::string urdf = rectify::Scenario::resolve(scenario.robot.urdf);
    chain = std::make_unique<rectify::control::Chain>(
        rectify::control::Chain::from_urdf_file(urdf, scenario.robot.base_link, scenario.robot.tool_link));
    n = chain->dof();
    player = std::make_unique<rectify::control::ProgramPlayer>(*chain, scenario.seam, scenario.program,
                                                               scenario.robot.servo_rate_hz);
    target = player->joints_at_tick(0);
    programmed_glitch = measured_glitch = Eigen::VectorXd::Zero(n);
    bound_m = scenario.controller.max_step_linear_m;
    joint_bound_rad = scenario.controller.max_step_joint_rad;
    angular_bound_rad = scenario.controller.max_step_angular_rad;
    // What the watchdog lets commands run ahead of a robot that stands still: its bound, plus the steps
    // of its stand-still count (started again after each take-over) and the one it answers with.
    const rectify::control::FollowingConfig watchdog =
        rectify::control::following_config(scenario.controller, scenario.robot);
    following_bound_m = watchdog.bound_m + (watchdog.still_ticks + 1) * bound_m;
    lcm.subscribeFunction(ch.joint_command, &BridgeRobot::on_command, this);
    lcm.subscribeFunction(ch.status, &BridgeRobot::on_status, this);
    rectify::apps::ControllerOptions options;
    options.quiet = true;
    options.standby_wait_seed = standby_wait_seed;
    rectify::apps::ControllerSetup setup;  // no program: bridge mode
    setup.robot = scenario.robot;
    setup.robot.urdf = urdf;
    setup.sensor = scenario.sensor;
    setup.controller = scenario.controller;
    node = std::make_unique<rectify::apps::ControllerNode>(options, setup, ch, lcm);
    dispatch();
  }

  void dispatch() {
    for (int k = 0; k < 10000 && lcm.handleTimeout(0) > 0; ++k) {
    }
  }

  static void on_command(const lcm::ReceiveBuffer*, const std::string&, const rectify::joint_command_t* c,
                         BridgeRobot* r) {
    if (c->n != r->n || c->tick != r->tick) return;
    const Eigen::VectorXd cmd = Eigen::Map<const Eigen::VectorXd>(c->commanded.data(), r->n);
    const bool own = c->seq < kForeignSeq0;
    if (own) {
      r->own_command_ticks.push_back(c->tick);
      r->judge_step(cmd);
    }
    if (r->holds) return;
    if (own) r->judge_at_robot(cmd);
    if (!own) r->last_foreign_tick = r->tick;
    r->target = cmd;  // the robot follows it
  }

  // The move from joints `a` to `b`, in bounds: the largest of the tool point's (the measurement
  // frame's origin: the tool link here), its rotation's and each joint's against their bounds.
  double in_bounds(const Eigen::VectorXd& a, const Eigen::VectorXd& b) const {
    const Eigen::Isometry3d pa = chain->forward(a), pb = chain->forward(b);
    const double lin = (pb.translation() - pa.translation()).norm();
    const double ang = Eigen::AngleAxisd(pa.linear().transpose() * pb.linear()).angle();
    const double joint = (b - a).cwiseAbs().maxCoeff();
    return std::max({lin / bound_m, ang / angular_bound_rad, joint / joint_bound_rad});
  }

  void judge_at_robot(const Eigen::VectorXd& cmd) {
    if (tick - last_foreign_tick <= kLagTicks + 2) {
      // The other controller's command just before: two commanding at once (the node stands by on
      // hearing the second tick of it; one forged command does not stop it), not the node's step.
      ++after_foreign;
      return;
    }
    if (tick - resumed_at <= kLagTicks + 1) {
      // Following again: the robot took a command up to the following bound from where it stood
      // (the node's ran on meanwhile), and for its lag it stands still: the watchdog may take it
      // over again (once more up to that bound, back to where it is), as it cannot tell this from
      // a robot that still ignores its commands.
      const double step_m = (chain->forward(cmd).translation() - chain->forward(target).translation()).norm();
      ++resume_steps;
      worst_resume_m = std::max(worst_resume_m, step_m);
      if (step_m > following_bound_m) ++robot_over_bound;
      return;
    }
    const double step = in_bounds(target, cmd);
    if (step > worst_robot_step) {
      worst_robot_step = step;
      worst_robot_step_tick = tick;
    }
    if (step > 1 + 1e-9) ++robot_over_bound;
  }

  // Within the bound of the node's last command, or of the answered state's measured joints.
  void judge_step(const Eigen::VectorXd& cmd) {
    double step = in_bounds(answered_measured, cmd);
    if (have_own) step = std::min(step, in_bounds(last_own, cmd));
    if (step > worst_step) {
      worst_step = step;
      worst_step_tick = tick;
    }
    if (step > 1 + 1e-9) {
      ++over_bound;
      if (std::getenv("RECTIFY_NODE_DEBUG"))
        std::fprintf(stderr, "DEBUG node step %.6f bounds at tick %lld\n", step, static_cast<long long>(tick));
    }
    last_own = cmd;
    have_own = true;
  }
  static void on_status(const lcm::ReceiveBuffer*, const std::string&, const rectify::rectify_status_t* s,
                        BridgeRobot* r) {
    r->last_status = *s;
    if (s->robot_link == kStandByStatus) r->stood_by = true;
  }

  // One servo tick: the robot's state, the node's answer, and the other controller's when there is one.
  // `skip`: ticks the robot's states are lost for first; `again`: the last state re-sent instead.
  void step(int64_t skip = 0, bool again = false) {
    if (!again) tick += 1 + skip;
    rectify::robot_state_t st{};
    st.utime = 1'000'000 + tick * 4000;
    st.tick = tick;
    st.n = n;
    if (!again) {
      while (static_cast<int64_t>(targets_by_tick.size()) < tick) targets_by_tick.push_back(target);
    }
    const int64_t lagged = tick - kLagTicks;
    const Eigen::VectorXd& reached =
        lagged >= 0 && lagged < static_cast<int64_t>(targets_by_tick.size()) ? targets_by_tick[lagged] : target;
    const Eigen::VectorXd measured = again ? answered_measured : Eigen::VectorXd(reached + measured_glitch);
    answered_measured = measured;
    st.measured.assign(measured.data(), measured.data() + n);
    const Eigen::VectorXd p = player->joints_at_tick(tick) + programmed_glitch;
    st.programmed.assign(p.data(), p.data() + n);
    st.path_distance = player->path_distance(static_cast<double>(tick) * player->servo_period_s()) + path_offset_m;
    st.has_path_distance = true;
    st.seq = tick;
    lcm.publish(ch.robot_state, &st);
    dispatch();
    if (foreign_commands) {
      rectify::joint_command_t c{};
      c.utime = st.utime;
      c.tick = tick;
      c.n = n;
      c.programmed = st.programmed;
      c.commanded = st.programmed;
      c.commanded[0] += 1e-7;  // not bit-identical to the node's own: another controller's
      c.correction.assign(static_cast<size_t>(n), 0.0);
      c.correction[0] = 1e-7;
      c.seq = foreign_seq++;
      lcm.publish(ch.joint_command, &c);
      dispatch();
    }
  }
  // A seam sample taken now (its capture time the sensor's latency back), in the measurement frame.
  void seam(double y_m, double z_m) {
    rectify::seam_offset_t m{};
    m.utime = 1'000'000 + tick * 4000 - static_cast<int64_t>(std::llround(scenario.sensor.latency_s * 1e6));
    m.seq = ++seam_seq;
    m.offset[1] = y_m;
    m.offset[2] = z_m;
    m.valid_mask = rectify::seam_offset_t::AXIS_Y | rectify::seam_offset_t::AXIS_Z;
    m.quality = 0.9;
    m.sensor_id = "test laser";
    lcm.publish(ch.seam_offset, &m);
    dispatch();
  }
  void run_to(int64_t last_tick) {
    while (tick < last_tick) step();
  }
  bool commanded_after(int64_t t) const { return !own_command_ticks.empty() && own_command_ticks.back() > t; }
};

// A controller that stood by while another commanded the robot, and the
// robot's path distance jumped in the meantime (the other's business: a
// reset, a second pass), takes the robot over afresh when the other goes
// quiet: it judges the path distance from the take-over on, not against the
// last one it answered before standing by (that would name a jump that is
// not there and take the robot over a second time).
TEST(ControllerNodeBridge, TakeOverFromStandByForgetsThePathDistanceBeforeIt) {
  BridgeRobot r;
  r.run_to(199);
  ASSERT_TRUE(r.commanded_after(150)) << "the node did not command the robot";
  ASSERT_EQ(r.last_status.robot_link, kLockedStatus);
  r.foreign_commands = true;
  r.run_to(249);
  ASSERT_TRUE(r.stood_by) << "the node did not stand by: " << r.last_status.last_error;
  EXPECT_FALSE(r.commanded_after(205));
  r.path_offset_m = -0.05;  // while it stands by
  r.run_to(299);
  r.foreign_commands = false;
  r.run_to(599);  // its wait for quiet is 50-100 states
  ASSERT_TRUE(r.commanded_after(500)) << "the node did not take the robot over again: " << r.last_status.last_error;
  EXPECT_EQ(r.last_status.robot_link, kLockedStatus);
  EXPECT_EQ(r.last_status.path_jumps, 0) << r.last_status.last_error;
  EXPECT_EQ(r.last_status.last_error.find("path distance went from"), std::string::npos) << r.last_status.last_error;
}

// The same jump while the node commands is a new path: named and counted.
TEST(ControllerNodeBridge, PathDistanceJumpWhileCommandingIsNamed) {
  BridgeRobot r;
  r.run_to(249);
  r.path_offset_m = -0.05;
  r.run_to(400);
  EXPECT_TRUE(r.commanded_after(350));
  EXPECT_EQ(r.last_status.path_jumps, 1);
  EXPECT_NE(r.last_status.last_error.find("path distance went from"), std::string::npos) << r.last_status.last_error;
}

// Property (fixed seeds): whatever the robot, the network and other
// controllers do, every command the node sends moves the tool point, its
// rotation and each joint no more than the per-tick bound from its last
// command or from the joints of the state it answers, and each command the
// robot follows no more than that from the one in effect (see BridgeRobot
// for the two exceptions). Per tick, at random: the robot stops
// following for a while, states are lost (servo gaps) or re-sent, one
// measured state jumps (refused), the programmed joints glitch, the path
// distance jumps (for a few ticks or from then on), another controller
// commands for a while; seam samples every 10 ticks wander, step by up to
// 5 mm, and now and then are 50 mm off (beyond the task limit).
TEST(ControllerNodeBridge, EveryCommandWithinThePerTickBoundUnderRandomFaults) {
  // Runs: RECTIFY_NODE_RUNS (default 3), from seed RECTIFY_NODE_SEED (default 1) on.
  const char* runs_env = std::getenv("RECTIFY_NODE_RUNS");
  const char* seed_env = std::getenv("RECTIFY_NODE_SEED");
  const uint64_t runs = runs_env ? static_cast<uint64_t>(std::max(1L, std::atol(runs_env))) : 3;
  const uint64_t first = seed_env ? static_cast<uint64_t>(std::max(1L, std::atol(seed_env))) : 1;
  for (uint64_t seed = first; seed < first + runs; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    BridgeRobot r(seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const int64_t end = std::min<int64_t>(3000, r.player->ticks() - 20);
    int64_t hold_until = -1, glitch_until = -1, path_glitch_until = -1, foreign_until = -1;  // ticks
    double seam_y = 0.0, seam_z = 0.0, path_glitch_m = 0.0;
    int64_t states = 0;
    while (r.tick < end) {
      const bool held = r.holds;
      r.holds = r.tick < hold_until;
      if (held && !r.holds) {
        r.resumed_at = r.tick + 1;
        ++r.resumes;
      }
      if (r.tick >= glitch_until) r.programmed_glitch.setZero();
      r.foreign_commands = r.tick < foreign_until;
      r.measured_glitch.setZero();
      const double x = u(rng);
      if (x < 0.004) {
        hold_until = r.tick + 20 + static_cast<int64_t>(u(rng) * 200);
      } else if (x < 0.007) {
        glitch_until = r.tick + 1 + static_cast<int64_t>(u(rng) * 10);
        r.programmed_glitch[static_cast<int>(u(rng) * r.n)] = (u(rng) - 0.5) * 0.02;
      } else if (x < 0.009) {
        r.measured_glitch[static_cast<int>(u(rng) * r.n)] = 0.05;
      } else if (x < 0.010 && r.tick >= path_glitch_until) {  // not while a glitch lasts
        const bool glitch = u(rng) < 0.5;                     // 1 km ahead for 10 ticks, or 20 mm back from then on
        path_glitch_m = glitch ? 1000.0 : 0.0;
        path_glitch_until = glitch ? r.tick + 10 : -1;
        r.path_offset_m += glitch ? 1000.0 : -0.02;
      } else if (x < 0.011 && r.tick > 300) {
        foreign_until = r.tick + 5 + static_cast<int64_t>(u(rng) * 150);
      }
      if (r.tick == path_glitch_until) r.path_offset_m -= path_glitch_m;
      const double y = u(rng);
      if (y < 0.01)
        r.step(1 + static_cast<int64_t>(u(rng) * 8));  // states lost
      else if (y < 0.03 && r.tick >= 0)
        r.step(0, true);  // the last state again
      else
        r.step();
      ++states;
      if (r.tick % 10 == 0) {
        seam_y = std::clamp(seam_y + (u(rng) - 0.5) * 0.001, -0.005, 0.005);
        seam_z = std::clamp(seam_z + (u(rng) - 0.5) * 0.001, -0.005, 0.005);
        if (u(rng) < 0.05) seam_y += (u(rng) - 0.5) * 0.01;  // a step in the seam
        const double off = u(rng) < 0.02 ? 0.05 : 0.0;       // beyond the task limit
        r.seam(seam_y + off, seam_z);
      }
    }
    EXPECT_EQ(r.over_bound, 0) << "worst step " << r.worst_step << " bounds at tick " << r.worst_step_tick;
    EXPECT_EQ(r.robot_over_bound, 0) << "at the robot: worst step " << r.worst_robot_step << " bounds at tick "
                                     << r.worst_robot_step_tick << ", worst on resuming " << r.worst_resume_m * 1e3
                                     << " mm";
    // Not vacuous: it commanded most of the run, and was taken off the robot by another
    // controller, a path jump or a robot that stopped following.
    EXPECT_GT(static_cast<double>(r.own_command_ticks.size()), 0.5 * static_cast<double>(states));
    EXPECT_GT(r.last_status.path_jumps + r.last_status.foreign_commands + r.resumes, 0);
    std::printf(
        "seed %llu: at the robot, worst step %.6f bounds at tick %lld, worst of %lld resumes %.3f mm, %lld right"
        " after another controller's\n",
        static_cast<unsigned long long>(seed), r.worst_robot_step, static_cast<long long>(r.worst_robot_step_tick),
        static_cast<long long>(r.resumes), r.worst_resume_m * 1e3, static_cast<long long>(r.after_foreign));
    std::printf(
        "seed %llu: %zu commands for %lld states, worst step %.6f bounds at tick %lld; path_jumps %lld, "
        "rejected_jump %lld, foreign_commands %lld, command_step_limited %lld\n",
        static_cast<unsigned long long>(seed), r.own_command_ticks.size(), static_cast<long long>(states), r.worst_step,
        static_cast<long long>(r.worst_step_tick), static_cast<long long>(r.last_status.path_jumps),
        static_cast<long long>(r.last_status.rejected_jump), static_cast<long long>(r.last_status.foreign_commands),
        static_cast<long long>(r.last_status.command_step_limited));
  }
}

}  // namespace

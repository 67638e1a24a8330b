// rectify::apps::ControllerNode in bridge mode on an in-process LCM
// (memq://), driven tick by tick by a robot model written here: states that
// follow the commands, the program's joints and path distance of
// tests/mp/short_look_ahead.toml (the seam model on: it places samples by
// path distance), and another controller's commands when a case wants
// them. Deterministic but for a stand-by's random wait (50-100 states, allowed
// for), with no clock but the messages' own and no network, so what
// the real-time multi-process tests can only provoke is checked here exactly.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>
#include <rectify/joint_command_t.hpp>
#include <rectify/rectify_status_t.hpp>
#include <rectify/robot_state_t.hpp>

#include <memory>
#include <string>
#include <vector>

#include "controller/controller_node.hpp"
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

  Eigen::VectorXd q;                // where the robot is: the last command it followed
  int64_t tick = -1;
  double path_offset_m = 0.0;       // added to the program's path distance (a reset, a second pass)
  bool foreign_commands = false;    // another controller answers every state
  int64_t foreign_seq = kForeignSeq0;
  std::vector<int64_t> own_command_ticks;  // the node's commands, by the tick they answer
  rectify::rectify_status_t last_status{};
  bool stood_by = false;

  BridgeRobot() {
    scenario = rectify::load_scenario(std::string(RECTIFY_SOURCE_DIR) + "/tests/mp/short_look_ahead.toml");
    const std::string urdf = rectify::Scenario::resolve(scenario.robot.urdf);
    chain = std::make_unique<rectify::control::Chain>(
        rectify::control::Chain::from_urdf_file(urdf, scenario.robot.base_link, scenario.robot.tool_link));
    n = chain->dof();
    player = std::make_unique<rectify::control::ProgramPlayer>(*chain, scenario.seam, scenario.program,
                                                                scenario.robot.servo_rate_hz);
    q = player->joints_at_tick(0);
    lcm.subscribeFunction(ch.joint_command, &BridgeRobot::on_command, this);
    lcm.subscribeFunction(ch.status, &BridgeRobot::on_status, this);
    rectify::apps::ControllerOptions options;
    options.quiet = true;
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
    if (c->seq < kForeignSeq0) r->own_command_ticks.push_back(c->tick);
    r->q = Eigen::Map<const Eigen::VectorXd>(c->commanded.data(), r->n);  // the robot follows it
  }
  static void on_status(const lcm::ReceiveBuffer*, const std::string&, const rectify::rectify_status_t* s,
                        BridgeRobot* r) {
    r->last_status = *s;
    if (s->robot_link == kStandByStatus) r->stood_by = true;
  }

  // One servo tick: the robot's state, the node's answer, and the other controller's when there is one.
  void step() {
    ++tick;
    rectify::robot_state_t st{};
    st.utime = 1'000'000 + tick * 4000;
    st.tick = tick;
    st.n = n;
    st.measured.assign(q.data(), q.data() + n);
    const Eigen::VectorXd p = player->joints_at_tick(tick);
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
  void run_to(int64_t last_tick) {
    while (tick < last_tick) step();
  }
  bool commanded_after(int64_t t) const {
    return !own_command_ticks.empty() && own_command_ticks.back() > t;
  }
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

}  // namespace

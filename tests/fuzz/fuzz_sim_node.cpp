// fuzz_sim_node: the real rectify-sim node (rectify::apps::SimNode,
// apps/sim/sim_node.hpp) on an in-process LCM (memq://), built once per
// process with the multi-process tests' scenario (tests/mp/short.toml,
// lockstep). Each input is a sequence of messages on the channels the node
// subscribes to (JOINT_COMMAND, STATUS), each raw bytes, a valid message with
// bytes flipped, or a structurally valid message whose fields come from the
// input, published and dispatched with handleTimeout(0): the checked
// decoding, the joint count and finiteness checks, the tick checks and the
// command guard behind them.
//
// What the public API reaches: without SimNode::run() the cell stays at tick
// 0, so of all the commands only the first one for tick 0 in a process gets
// past the tick check into the node's CommandGuard (every later one is
// refused as stale or as already applied). So that every input reaches the
// guard's logic, each command the node would follow is also put through a
// CommandGuard built with the node's limits from the same scenario, from
// the pose the last one left (the cell following the guarded commands), and
// the guard's contract is checked: the followed command is finite, moves no
// joint faster than its limit and the tool no further than the per-tick bound.
// (A hook to step the node tick by tick would let the node's own guard see
// them all; see the report of the fuzzing work.)
//
// Findings: a crash, a sanitizer report, an exception out of a handler, the
// guard's contract broken. Record kinds (low 3 bits of a record's first byte):
//   0, 4 command   1 status   2 raw bytes   3 a valid message corrupted
//   5 the cell's pose moves (the command in effect elsewhere)   6, 7 command sequence
#include <rectify/joint_command_t.hpp>
#include <rectify/rectify_status_t.hpp>

#include <Eigen/Geometry>
#include <algorithm>
#include <exception>
#include <memory>

#include "node_fuzz.hpp"
#include "rectify_sim/command_guard.hpp"
#include "rectify_control/kinematics.hpp"
#include "rectify_control/program.hpp"
#include "rectify_scenario/scenario.hpp"
#include "sim/sim_node.hpp"

namespace {

using rectify::fuzz::Reader;
using rectify::fuzz::wrap_add;

[[noreturn]] void finding(const std::string& what) {
  std::fprintf(stderr, "fuzz_sim_node: %s\n", what.c_str());
  std::abort();
}

struct World {
  lcm::LCM lcm{"memq://"};
  rectify::apps::Channels ch;
  rectify::apps::SimOptions options;
  rectify::Scenario scenario;
  std::unique_ptr<rectify::control::Chain> chain;
  std::unique_ptr<rectify::sim::CommandGuard> guard;
  rectify::sim::CommandGuardLimits limits;
  Eigen::VectorXd start;
  int n = 0;
  std::unique_ptr<rectify::apps::SimNode> node;

  // The cell model for the guard: the command in effect.
  Eigen::VectorXd in_effect;
  int64_t tick = 0, seq = 0;
  int64_t guarded = 0;

  World() {
    if (!lcm.good()) finding("memq:// did not open");
    options.scenario = rectify::Scenario::resolve("tests/mp/short.toml");
    options.mode = "lockstep";
    options.quiet = true;
    scenario = rectify::load_scenario(options.scenario);
    chain = std::make_unique<rectify::control::Chain>(rectify::control::Chain::from_urdf_file(
        rectify::Scenario::resolve(scenario.robot.urdf), scenario.robot.base_link, scenario.robot.tool_link));
    n = chain->dof();
    // As sim_node.cpp's guard_limits().
    limits.servo_period_s = 1.0 / scenario.robot.servo_rate_hz;
    limits.max_step_m = scenario.robot.max_command_step_m;
    limits.max_step_rad = scenario.robot.max_command_step_rad;
    guard = std::make_unique<rectify::sim::CommandGuard>(*chain, limits);
    start = rectify::control::ProgramPlayer(*chain, scenario.seam, scenario.program, scenario.robot.servo_rate_hz)
                .start_joints();
    node = std::make_unique<rectify::apps::SimNode>(options, scenario, ch, lcm);
    rectify::fuzz::dispatch(lcm);
  }

  void publish(const std::string& channel, const std::vector<uint8_t>& bytes) {
    try {
      rectify::fuzz::publish(lcm, channel, bytes);
    } catch (const std::exception& e) {
      finding(std::string("exception out of a handler (the process would stop): ") + e.what());
    }
  }

  rectify::joint_command_t command() const {
    rectify::joint_command_t c{};
    c.utime = tick * 4000;
    c.tick = tick;
    c.n = n;
    c.commanded.assign(in_effect.data(), in_effect.data() + n);
    c.programmed.assign(in_effect.data(), in_effect.data() + n);
    c.correction.assign(static_cast<size_t>(n), 0.0);
    c.seq = seq;
    return c;
  }
  rectify::rectify_status_t status() const {
    rectify::rectify_status_t s{};
    s.utime = tick * 4000;
    s.seq = seq;
    s.tick = tick;
    s.robot_link = rectify::rectify_status_t::ROBOT_LOCKED;
    return s;
  }

  // What the node's on_command() would follow: the right joint count, finite.
  bool followable(const rectify::joint_command_t& c) const {
    if (c.n != n || static_cast<int>(c.commanded.size()) != n || static_cast<int>(c.programmed.size()) != n)
      return false;
    for (const auto* v : {&c.commanded, &c.programmed})
      for (double x : *v)
        if (!std::isfinite(x)) return false;
    return true;
  }

  void check_guard(const Eigen::VectorXd& wanted) {
    Eigen::VectorXd applied;
    const uint32_t flags = guard->limit(in_effect, wanted, applied);
    ++guarded;
    if (applied.size() != n || !applied.allFinite()) finding("the guard applied a command that is not finite");
    const Eigen::VectorXd& vmax = chain->velocity_limit();
    for (int j = 0; j < n; ++j) {
      const double allowed = vmax[j] * limits.servo_period_s;
      if (std::fabs(applied[j] - in_effect[j]) > allowed * (1 + 1e-9) + 1e-15)
        finding("the guard moved joint " + std::to_string(j) + " by " + std::to_string(applied[j] - in_effect[j]) +
                " rad in a tick (limit " + std::to_string(allowed) + ")");
    }
    const Eigen::Isometry3d from = chain->forward_raw(in_effect.data()), to = chain->forward_raw(applied.data());
    const double moved = (to.translation() - from.translation()).norm();
    const double turned = Eigen::AngleAxisd(from.rotation().transpose() * to.rotation()).angle();
    // The guard's own slack (1e-3, command_guard.cpp) plus rounding.
    if (moved > limits.max_step_m * (1 + 1.1e-3) || turned > limits.max_step_rad * (1 + 1.1e-3))
      finding("the guard let the tool move " + std::to_string(moved * 1e3) + " mm / " + std::to_string(turned) +
              " rad in a tick (bound " + std::to_string(limits.max_step_m * 1e3) + " mm / " +
              std::to_string(limits.max_step_rad) + " rad)");
    if (flags == 0 && !(applied - wanted).isZero(1e-12))
      finding("the guard changed a command it reported as followed unchanged");
    in_effect = applied;
  }

  void structured_command(Reader& in) {
    rectify::joint_command_t c = command();
    const uint8_t f = in.u8();
    if (f & 1) c.tick = wrap_add(c.tick, in.integral<int8_t>());
    if (f & 2) c.tick = in.integral<int64_t>();
    if (f & 4)
      for (double& x : c.commanded) x += in.value(0.01);
    if (f & 8)
      for (double& x : c.commanded) x = in.value(3.2);
    if (f & 16) {
      c.n = in.u8() % (RECTIFY_MAX_JOINTS + 1);
      for (auto* v : {&c.commanded, &c.programmed, &c.correction}) v->resize(static_cast<size_t>(c.n), 0.0);
    }
    if (f & 32) {
      for (double& x : c.programmed) x += in.value(0.01);
      for (double& x : c.correction) x = in.value(0.01);
    }
    if (f & 64) {
      c.utime = in.integral<int64_t>();
      c.seq = in.integral<int64_t>();
    }
    seq = wrap_add(seq, 1);
    publish(ch.joint_command, rectify::fuzz::encode(c));
    if (followable(c)) check_guard(Eigen::Map<const Eigen::VectorXd>(c.commanded.data(), n));
  }

  void structured_status(Reader& in) {
    rectify::rectify_status_t s = status();
    const uint8_t f = in.u8();
    if (f & 1) s.tick = in.integral<int64_t>();
    if (f & 2) s.state = in.integral<int8_t>();
    if (f & 4) s.robot_link = in.integral<int8_t>();
    if (f & 8)
      for (double& x : s.x_error) x = in.value(0.001);
    if (f & 16) s.last_error = in.text(300);
    if (f & 32) s.steps = in.integral<int64_t>();
    seq = wrap_add(seq, 1);
    publish(ch.status, rectify::fuzz::encode(s));
  }

  const std::string& channel(uint8_t which) const {
    switch (which % 3) {
      case 0:
        return ch.joint_command;
      case 1:
        return ch.status;
      default:
        return ch.joint_state;  // not subscribed by the sim: must be ignored
    }
  }

  void one_input(const uint8_t* data, size_t size) {
    Reader in(data, size);
    in_effect = start;
    tick = 0;
    while (!in.empty()) {
      const uint8_t op = in.u8();
      switch (op & 7) {
        case 1:
          structured_status(in);
          break;
        case 2: {
          const uint8_t which = in.u8();
          publish(channel(which), in.bytes(in.integral<uint16_t>() % 2048));
          break;
        }
        case 3: {
          const uint8_t which = in.u8();
          publish(channel(which), rectify::fuzz::corrupt(in, which % 3 == 1 ? rectify::fuzz::encode(status())
                                                                            : rectify::fuzz::encode(command())));
          break;
        }
        case 5: {  // the command in effect moves elsewhere (the guard measures from it)
          for (int j = 0; j < n; ++j) in_effect[j] += in.value(0.05);
          if (!in_effect.allFinite()) in_effect = start;
          break;
        }
        case 6:
        case 7: {  // a run of commands, each a small step on from the last (a controller tracking)
          const int k = 1 + in.u8() % 32;
          const double step = in.value(1e-4);
          for (int i = 0; i < k; ++i) {
            rectify::joint_command_t c = command();
            for (double& x : c.commanded) x += step;
            seq = wrap_add(seq, 1);
            publish(ch.joint_command, rectify::fuzz::encode(c));
            if (followable(c)) check_guard(Eigen::Map<const Eigen::VectorXd>(c.commanded.data(), n));
          }
          break;
        }
        default:
          structured_command(in);
          break;
      }
    }
  }
};

World* g_world = nullptr;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  try {
    g_world = new World();  // for the life of the process (LeakSanitizer sees it through g_world)
  } catch (const std::exception& e) {
    finding(std::string("set-up failed: ") + e.what());
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  g_world->one_input(data, size);
  return 0;
}

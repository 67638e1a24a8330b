// fuzz_controller_node: the real rectify-controller node
// (rectify::apps::ControllerNode, apps/controller/controller_node.hpp) on an
// in-process LCM (memq://), built once per process with the multi-process
// tests' scenario (tests/mp/short.toml). Each input is a sequence of messages
// on the channels the node subscribes to (JOINT_STATE, SEAM_OFFSET, PARAMS,
// and JOINT_COMMAND, where it listens for another controller's commands),
// each either raw bytes, a valid message with bytes flipped, or a
// structurally valid message whose fields come from the input, so the
// fuzzer gets past decoding into the robot-stream lock (RobotLink), the
// takeover, librectify's step and PARAMS. A small robot model plays the
// other side: it follows the node's commands and reports them back as its
// joints, so zeros in the input are a valid stream (see node_fuzz.hpp).
//
// The same stream goes, as robot_state_t with the program's joints, to a
// second node in bridge mode (channels B_*: the robot plays the program), so
// both modes of the node are fuzzed by every input.
//
// Findings: a crash, a sanitizer report, an exception out of a handler (the
// process would end: a forged packet must not stop the controller), a
// JOINT_COMMAND with a value that is not finite or with the wrong joint
// count, or a JOINT_COMMAND / STATUS a peer's checked decoder refuses.
//
// The node lives for the whole process, so an input may find the node in
// the state earlier inputs left (a locked stream, applied gains); every
// input starts a fresh robot stream at tick 0, which the node must take
// over again. Record kinds (first byte of each, low 4 bits; see the switch):
//   0, 10-15 run: the robot advances 1..100 ticks, a seam sample every 10th
//   1 state   2 seam   3 params   (fields from the input, flag bits)
//   4 raw bytes   5 a valid message corrupted   6 gap (ticks not sent)
//   7 restart the robot elsewhere   8 re-publish the last state   9 duplicate the last seam sample
#include <rectify/joint_command_t.hpp>
#include <rectify/joint_state_t.hpp>
#include <rectify/rectify_params_t.hpp>
#include <rectify/rectify_status_t.hpp>
#include <rectify/robot_state_t.hpp>
#include <rectify/seam_offset_t.hpp>

#include <algorithm>
#include <exception>
#include <memory>

#include "common/lcm_wire.hpp"
#include "controller/controller_node.hpp"
#include "node_fuzz.hpp"
#include "rectify_control/kinematics.hpp"
#include "rectify_control/program.hpp"
#include "rectify_scenario/scenario.hpp"

namespace {

using rectify::apps::decode_checked;
using rectify::apps::WireError;
using rectify::fuzz::Reader;
using rectify::fuzz::wrap_add;
using rectify::fuzz::wrap_mul;

[[noreturn]] void finding(const std::string& what) {
  std::fprintf(stderr, "fuzz_controller_node: %s\n", what.c_str());
  std::abort();
}

// Ticks per input: about a third of short.toml's program (2750 ticks; a
// restart record reaches its later parts), ~0.2 ms each under the sanitizers.
constexpr int64_t kMaxTicksPerInput = 1000;
constexpr int kMaxRun = 100;            // ticks per run record
constexpr int kSeamEveryTicks = 10;     // 25 Hz sensor, 250 Hz servo
constexpr int64_t kLatencyUs = 120000;  // short.toml's sensor latency

struct World {
  lcm::LCM lcm{"memq://"};
  rectify::apps::Channels ch;
  rectify::apps::Channels bridge_ch;
  rectify::apps::ControllerOptions options;
  rectify::Scenario scenario;
  std::unique_ptr<rectify::control::Chain> chain;
  std::vector<Eigen::VectorXd> program;  // the programmed joints at every tick (the robot's nominal pose)
  std::vector<std::string> names;
  int n = 0;
  int64_t period_us = 4000;
  std::unique_ptr<rectify::apps::ControllerNode> node, bridge_node;

  // The robot model: where it is and what it last sent.
  int64_t tick = -1, utime_base = 0, state_seq = 0, seam_seq = 0;
  Eigen::VectorXd q;
  rectify::joint_state_t last_state{};
  rectify::seam_offset_t last_seam{};
  bool have_state = false, have_seam = false;
  int64_t params_seq = 0;  // across inputs: the node applies PARAMS in sequence order only
  int64_t ticks_this_input = 0;
  int64_t commands = 0;
  std::vector<uint8_t> injected_command;  // the last forged JOINT_COMMAND the fuzzer sent

  World() {
    if (!lcm.good()) finding("memq:// did not open");
    options.quiet = true;
    options.exit_at_end = true;  // its end-of-program check runs on every answer
    scenario = rectify::load_scenario(rectify::Scenario::resolve("tests/mp/short.toml"));
    chain = std::make_unique<rectify::control::Chain>(rectify::control::Chain::from_urdf_file(
        rectify::Scenario::resolve(scenario.robot.urdf), scenario.robot.base_link, scenario.robot.tool_link));
    n = chain->dof();
    for (int j = 0; j < n; ++j) names.push_back("joint_" + std::to_string(j + 1));
    period_us = static_cast<int64_t>(std::llround(1e6 / scenario.robot.servo_rate_hz));
    rectify::control::ProgramPlayer player(*chain, scenario.seam, scenario.program, scenario.robot.servo_rate_hz);
    for (int64_t k = 0; k < player.ticks(); ++k) program.push_back(player.joints_at_tick(k));
    lcm.subscribeFunction(ch.joint_command, &World::on_command, this);
    lcm.subscribeFunction(ch.status, &World::on_status, this);
    rectify::apps::ControllerSetup setup;
    setup.robot = scenario.robot;
    setup.robot.urdf = rectify::Scenario::resolve(scenario.robot.urdf);
    setup.sensor = scenario.sensor;
    setup.controller = scenario.controller;
    rectify::apps::ControllerSetup bridge = setup;  // bridge mode: no program of its own
    setup.program = rectify::apps::ControllerSetup::Program{scenario.seam, scenario.program};
    node = std::make_unique<rectify::apps::ControllerNode>(options, setup, ch, lcm);
    for (std::string* c : {&bridge_ch.seam_offset, &bridge_ch.joint_state, &bridge_ch.joint_command, &bridge_ch.status,
                           &bridge_ch.params, &bridge_ch.sim_truth, &bridge_ch.robot_state})
      *c = "B_" + c->substr(8);
    lcm.subscribeFunction(bridge_ch.joint_command, &World::on_bridge_command, this);
    lcm.subscribeFunction(bridge_ch.status, &World::on_status, this);
    bridge_node = std::make_unique<rectify::apps::ControllerNode>(options, bridge, bridge_ch, lcm);
    rectify::fuzz::dispatch(lcm);
  }

  const Eigen::VectorXd& programmed(int64_t k) const {
    return program[static_cast<size_t>(std::clamp<int64_t>(k, 0, static_cast<int64_t>(program.size()) - 1))];
  }
  int64_t utime(int64_t k) const { return wrap_add(utime_base, wrap_mul(k, period_us)); }

  // A command the fuzzer itself sent (another controller's, forged): not the node's.
  bool injected(const lcm::ReceiveBuffer* rbuf) const {
    return rbuf->data_size == injected_command.size() &&
           std::equal(injected_command.begin(), injected_command.end(), static_cast<const uint8_t*>(rbuf->data));
  }

  static void on_command(const lcm::ReceiveBuffer* rbuf, const std::string&, World* w) {
    if (w->injected(rbuf)) return;
    rectify::joint_command_t c;
    if (const WireError e = decode_checked(rbuf->data, rbuf->data_size, c); e != WireError::kOk)
      finding(std::string("a JOINT_COMMAND the sim's checked decoder refuses: ") + rectify::apps::wire_error_name(e));
    if (c.n != w->n) finding("a JOINT_COMMAND with n = " + std::to_string(c.n));
    for (const auto* v : {&c.commanded, &c.programmed, &c.correction})
      for (double x : *v)
        if (!std::isfinite(x))
          finding("a JOINT_COMMAND with a value that is not finite (tick " + std::to_string(c.tick) + ")");
    ++w->commands;
    // The robot follows its command (perfectly: it is a model).
    if (c.tick == w->tick) w->q = Eigen::Map<const Eigen::VectorXd>(c.commanded.data(), w->n);
  }

  // The bridge node's commands: checked the same way; the robot model follows the scenario node's.
  static void on_bridge_command(const lcm::ReceiveBuffer* rbuf, const std::string&, World* w) {
    if (w->injected(rbuf)) return;
    rectify::joint_command_t c;
    if (const WireError e = decode_checked(rbuf->data, rbuf->data_size, c); e != WireError::kOk)
      finding(std::string("a bridge JOINT_COMMAND the sim's checked decoder refuses: ") +
              rectify::apps::wire_error_name(e));
    if (c.n != w->n) finding("a bridge JOINT_COMMAND with n = " + std::to_string(c.n));
    for (const auto* v : {&c.commanded, &c.programmed, &c.correction})
      for (double x : *v)
        if (!std::isfinite(x)) finding("a bridge JOINT_COMMAND with a value that is not finite");
  }

  static void on_status(const lcm::ReceiveBuffer* rbuf, const std::string&, World*) {
    rectify::rectify_status_t s;
    if (const WireError e = decode_checked(rbuf->data, rbuf->data_size, s); e != WireError::kOk)
      finding(std::string("a STATUS a peer's checked decoder refuses: ") + rectify::apps::wire_error_name(e));
  }

  // To the scenario node, and the same bytes to the bridge node (a joint
  // state's bytes go to its ROBOT_STATE channel: a type it must refuse).
  void publish(const std::string& channel, const std::vector<uint8_t>& bytes) {
    if (channel == ch.joint_command) injected_command = bytes;
    try {
      rectify::fuzz::publish(lcm, channel, bytes);
      if (channel.rfind("RECTIFY_", 0) == 0)
        rectify::fuzz::publish(lcm, channel == ch.joint_state ? bridge_ch.robot_state : "B_" + channel.substr(8),
                               bytes);
    } catch (const std::exception& e) {
      finding(std::string("exception out of a handler (the process would stop): ") + e.what());
    }
  }

  // ---- nominal messages ----
  rectify::joint_state_t state(int64_t k) const {
    rectify::joint_state_t m{};
    m.utime = utime(k);
    m.tick = k;
    m.n = n;
    m.names = names;
    m.position.assign(q.data(), q.data() + n);
    m.velocity.assign(static_cast<size_t>(n), 0.0);
    m.seq = state_seq;
    return m;
  }
  rectify::seam_offset_t seam() const {
    rectify::seam_offset_t m{};
    m.utime = wrap_add(utime(tick), -kLatencyUs);
    m.seq = seam_seq;
    m.offset[1] = 0.0004;  // a steady lateral error, as the taught path's D1
    m.offset[2] = -0.0001;
    m.valid_mask = rectify::seam_offset_t::AXIS_Y | rectify::seam_offset_t::AXIS_Z;
    m.quality = 0.9;
    m.sensor_id = "fuzz laser";
    return m;
  }
  rectify::rectify_params_t params() const {
    rectify::rectify_params_t p{};
    p.utime = utime(tick);
    p.seq = wrap_add(params_seq, 1);
    p.enable = true;
    p.mode = rectify::rectify_params_t::MODE_PI;
    for (int i = 0; i < 6; ++i) {
      p.kp[i] = 0.0;
      p.ki[i] = 2.5;
    }
    return p;
  }

  void send_state(const rectify::joint_state_t& m) {
    last_state = m;
    have_state = true;
    ++state_seq;
    try {
      rectify::fuzz::publish(lcm, ch.joint_state, rectify::fuzz::encode(m));
      // The bridge node's robot: the same state, with the program's joints for its tick.
      rectify::robot_state_t r{};
      r.utime = m.utime;
      r.tick = m.tick;
      r.n = m.n;
      r.measured = m.position;
      const Eigen::VectorXd& p = programmed(m.tick);
      r.programmed.assign(p.data(), p.data() + std::min<int>(n, static_cast<int>(p.size())));
      r.programmed.resize(r.measured.size(), 0.0);
      r.path_distance = 0.0;
      r.has_path_distance = false;
      r.seq = m.seq;
      rectify::fuzz::publish(lcm, bridge_ch.robot_state, rectify::fuzz::encode(r));
    } catch (const std::exception& e) {
      finding(std::string("exception out of a handler (the process would stop): ") + e.what());
    }
  }
  void send_seam(const rectify::seam_offset_t& m) {
    last_seam = m;
    have_seam = true;
    publish(ch.seam_offset, rectify::fuzz::encode(m));
  }

  // One servo tick of the robot: a seam sample when one is due, then the joint state.
  void advance() {
    tick = wrap_add(tick, 1);
    ++ticks_this_input;
    if (tick >= 3 * kSeamEveryTicks && tick % kSeamEveryTicks == 0) {
      send_seam(seam());
      ++seam_seq;
    }
    send_state(state(tick));
  }

  void restart(int64_t k, int64_t base) {
    tick = wrap_add(k, -1);
    utime_base = base;
    q = programmed(k);
  }

  // ---- records ----
  void structured_state(Reader& in) {
    tick = wrap_add(tick, 1);
    ++ticks_this_input;
    rectify::joint_state_t m = state(tick);
    const uint8_t f = in.u8();
    if (f & 1) m.tick = wrap_add(m.tick, in.integral<int8_t>());
    if (f & 2) m.tick = in.integral<int64_t>();
    if (f & 4) m.utime = wrap_add(m.utime, in.integral<int32_t>());
    if (f & 8) m.utime = in.integral<int64_t>();
    if (f & 16)
      for (double& x : m.position) x += in.value(0.01);
    if (f & 32) {
      m.n = in.u8() % (RECTIFY_MAX_JOINTS + 1);
      m.names.resize(static_cast<size_t>(m.n), "joint");
      m.position.resize(static_cast<size_t>(m.n), 0.0);
      m.velocity.resize(static_cast<size_t>(m.n), 0.0);
    }
    if (f & 64) {
      for (double& x : m.velocity) x = in.value(1.0);
      for (std::string& s : m.names) s = in.text(300);
      m.seq = in.integral<int64_t>();
    }
    if ((f & 128) && m.n == n) {  // the robot itself: it is now where this state says
      tick = m.tick;
      utime_base = wrap_add(m.utime, wrap_mul(m.tick, -period_us));
      q = Eigen::Map<const Eigen::VectorXd>(m.position.data(), n);
    }
    send_state(m);
  }

  void structured_seam(Reader& in) {
    rectify::seam_offset_t m = seam();
    const uint8_t f = in.u8();
    if (f & 1) m.utime = wrap_add(m.utime, in.integral<int32_t>());
    if (f & 2) m.utime = in.integral<int64_t>();
    if (f & 4) m.seq = wrap_add(m.seq, in.integral<int8_t>());
    if (f & 8) m.seq = in.integral<int64_t>();
    if (f & 16)
      for (double& x : m.offset) x += in.value(0.001);
    if (f & 32) m.valid_mask = in.integral<int32_t>();
    if (f & 64) {
      m.quality = in.value(1.0);
      m.sensor_id = in.text(300);
    }
    if (!(f & 128)) ++seam_seq;
    send_seam(m);
  }

  void structured_params(Reader& in) {
    rectify::rectify_params_t p = params();
    const uint8_t f = in.u8();
    if (f & 1) p.seq = in.integral<int64_t>();
    if (f & 2) p.enable = in.flag();
    if (f & 4) p.mode = in.integral<int8_t>();
    if (f & 8)
      for (double& x : p.kp) x = in.value(0.3);
    if (f & 16)
      for (double& x : p.ki) x = in.value(10.0);
    if (f & 32) {  // one value on every axis, as an operator tool would send
      const double kp = in.value(0.3), ki = in.value(10.0);
      std::fill(std::begin(p.kp), std::end(p.kp), kp);
      std::fill(std::begin(p.ki), std::end(p.ki), ki);
    }
    if (f & 64) p.utime = in.integral<int64_t>();
    params_seq = std::max(params_seq, p.seq);
    publish(ch.params, rectify::fuzz::encode(p));
  }

  const std::string& channel(uint8_t which) const {
    switch (which % 4) {
      case 0:
        return ch.joint_state;
      case 1:
        return ch.seam_offset;
      case 2:
        return ch.params;
      default:
        return ch.joint_command;
    }
  }

  std::vector<uint8_t> nominal_bytes(uint8_t which) {
    switch (which % 4) {
      case 0:
        return rectify::fuzz::encode(state(tick < 0 ? 0 : tick));
      case 1:
        return rectify::fuzz::encode(seam());
      case 2:
        return rectify::fuzz::encode(params());
      default:
        return rectify::fuzz::encode(other_controllers_command());
    }
  }

  // What a second controller would send for the robot's tick: the program, no correction.
  rectify::joint_command_t other_controllers_command() const {
    rectify::joint_command_t c{};
    const int64_t k = tick < 0 ? 0 : tick;
    c.utime = utime(k);
    c.tick = k;
    c.n = n;
    const Eigen::VectorXd& p = programmed(k);
    c.commanded.assign(p.data(), p.data() + n);
    c.programmed = c.commanded;
    c.correction.assign(static_cast<size_t>(n), 0.0);
    c.seq = k;
    return c;
  }

  void one_input(const uint8_t* data, size_t size) {
    Reader in(data, size);
    restart(0, 0);
    ticks_this_input = 0;
    have_state = have_seam = false;
    while (!in.empty() && ticks_this_input < kMaxTicksPerInput) {
      const uint8_t op = in.u8();
      const uint8_t arg = op >> 4;
      switch (op & 15) {
        case 1:
          structured_state(in);
          break;
        case 2:
          structured_seam(in);
          break;
        case 3:
          structured_params(in);
          break;
        case 4: {
          const uint8_t which = in.u8();
          publish(channel(which), in.bytes(in.integral<uint16_t>() % 2048));
          break;
        }
        case 5: {
          const uint8_t which = in.u8();
          publish(channel(which), rectify::fuzz::corrupt(in, nominal_bytes(which)));
          break;
        }
        case 6: {  // states lost: the robot moves on without being heard
          const int64_t skip = 1 + in.u8();
          tick = wrap_add(tick, skip);
          ticks_this_input += skip;
          break;
        }
        case 7:  // the robot restarts (or this process was paused): elsewhere in the program, or anywhere
          if (arg & 1)
            restart(in.integral<int64_t>(), in.integral<int64_t>());
          else
            restart(in.integral<uint16_t>(), static_cast<int64_t>(in.integral<int32_t>()) * 1000);
          break;
        case 8:
          if (have_state) publish(ch.joint_state, rectify::fuzz::encode(last_state));
          break;
        case 9:
          if (have_seam) publish(ch.seam_offset, rectify::fuzz::encode(last_seam));
          break;
        default: {  // run
          const int k = 1 + in.u8() % kMaxRun;
          for (int i = 0; i < k && ticks_this_input < kMaxTicksPerInput; ++i) advance();
          break;
        }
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

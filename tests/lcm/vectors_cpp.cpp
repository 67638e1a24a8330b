// Cross-language LCM test vectors, C++ side (generated C++11 bindings).
//
// * decodes the bytes the C encoder wrote (RECTIFY_LCM_C_VECTORS), checks
//   every field against the fixed instance restated here, and re-encodes to
//   the same bytes;
// * encodes the fixed instance and compares with the checked-in vectors
//   (RECTIFY_LCM_GOLDEN_VECTORS);
// * checks the C and C++ fingerprints against tests/lcm/fingerprints.txt
//   (RECTIFY_LCM_FINGERPRINTS);
// * publishes and receives over memq:// (in-process, no network), C++ to C++
//   and C to C++.
//
// The fixed values are restated independently in vectors_c.c, lcm_vectors.py
// and LcmVectors.java; keep the four in step.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include <lcmtypes/rectify_lcmtypes.h>
#include <rectify/lcmtypes.hpp>

#include <cctype>
#include <cinttypes>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

using Bytes = std::vector<uint8_t>;

const std::vector<double> kOffset = {0.00125, -0.0008, 3.5e-05, 0.0021, -0.0174533, -1e-12};
const std::vector<double> kPosition = {
    0.5, -1.5707963267948966, 1.2, -0.35, 3.141592653589793, -2.75, 0.001, -0.001, 6.25, -6.25, 1e-09, -123.456};
const std::vector<double> kVelocity = {0.5, -0.5, 0.25, -0.25, 0.125, -0.125, 1.0, -1.0, 2.0, -2.0, 1e-06, -3.75};
const std::vector<double> kCorrection = {0.0001, -0.0002, 0.0003, -0.0004, 0.0005, -0.0006,
                                         0.0007, -0.0008, 0.0009, -0.001,  0.0011, -0.0012};
const std::vector<double> kKp = {0.5, 0.5, 0.25, 0.125, -0.5, 0.75};
const std::vector<double> kKi = {2.5, 2.5, 1.25, 0.625, 0.3125, 5.0};
const std::vector<double> kTrueError = {-0.0011, 0.00045, -2.5e-05, 0.0012, -0.0007, 1e-06};
const std::vector<double> kToolPosition = {0.85, -0.125, 0.42};
const std::vector<double> kTaskCorrection = {0.000625, -0.0004, 1.75e-05, 0.00105, -0.00872665, -5e-13};
const std::vector<double> kIntegral = {-1e-05, 2e-05, -3e-05, 4e-05, -5e-05, 6e-05};
const std::vector<double> kMeasured = {0.25, -1.0471975511965976, 1.5707963267948966, -0.0625, 2.356194490192345, -3.0};
const std::vector<double> kProgrammed = {0.2505, -1.047, 1.5705, -0.063, 2.3565, -2.9995};
constexpr int kJoints = 12;
constexpr int kRobotJoints = 6;

template <size_t N>
void fill(double (&dst)[N], const std::vector<double>& src) {
  ASSERT_EQ(src.size(), N);
  for (size_t i = 0; i < N; ++i) dst[i] = src[i];
}

rectify::seam_offset_t expectedSeamOffset() {
  rectify::seam_offset_t m;
  m.utime = 1700000000123456LL;
  m.seq = 4294967301LL;
  fill(m.offset, kOffset);
  m.valid_mask = rectify::seam_offset_t::AXIS_X | rectify::seam_offset_t::AXIS_Y | rectify::seam_offset_t::AXIS_RX |
                 rectify::seam_offset_t::AXIS_RZ;  // 43
  m.quality = 0.875;
  m.sensor_id = "sim-laser0 (look-ahead 30 mm)";
  return m;
}

rectify::joint_state_t expectedJointState() {
  rectify::joint_state_t m;
  m.utime = 1700000000004000LL;
  m.tick = 123456789LL;
  m.n = kJoints;
  for (int i = 0; i < kJoints; ++i) m.names.push_back("joint_" + std::to_string(i + 1));
  m.position = kPosition;
  m.velocity = kVelocity;
  m.seq = 9876543210LL;
  return m;
}

rectify::joint_command_t expectedJointCommand() {
  rectify::joint_command_t m;
  m.utime = 1700000000008000LL;
  m.tick = 123456790LL;
  m.n = kJoints;
  for (int i = 0; i < kJoints; ++i) m.commanded.push_back(kPosition[i] + kCorrection[i]);
  m.programmed = kPosition;
  m.correction = kCorrection;
  m.seq = 42;
  return m;
}

rectify::robot_state_t expectedRobotState() {
  rectify::robot_state_t m;
  m.utime = 1700000000016000LL;
  m.tick = 123456792LL;
  m.n = kRobotJoints;
  m.measured = kMeasured;
  m.programmed = kProgrammed;
  m.path_distance = 0.6180339887498949;
  m.has_path_distance = 1;
  m.seq = 5000000001LL;
  return m;
}

rectify::rectify_params_t expectedParams() {
  rectify::rectify_params_t m;
  m.utime = 1700000000500000LL;
  m.seq = 7;
  m.enable = 1;
  m.mode = rectify::rectify_params_t::MODE_PREDICTIVE;
  fill(m.kp, kKp);
  fill(m.ki, kKi);
  return m;
}

rectify::sim_truth_t expectedSimTruth() {
  rectify::sim_truth_t m;
  m.utime = 1700000000012000LL;
  m.seq = 3000000000LL;
  m.tick = 123456791LL;
  fill(m.true_error, kTrueError);
  m.path_distance = 0.3375;
  fill(m.tool_position, kToolPosition);
  return m;
}

rectify::rectify_status_t expectedStatus() {
  using S = rectify::rectify_status_t;
  S m;
  m.utime = 1700000000008000LL;
  m.seq = std::numeric_limits<int64_t>::max();
  m.tick = 123456790LL;
  m.state = S::STATE_KINEMATICS_FAULT;
  m.enabled = 0;
  m.mode = rectify::rectify_params_t::MODE_PREDICTIVE;
  fill(m.x_error, kOffset);
  fill(m.task_correction, kTaskCorrection);
  fill(m.integral, kIntegral);
  m.limits =
      S::LIMIT_TASK_ENVELOPE | S::LIMIT_JOINT_BOUND | S::LIMIT_JOINT_RATE | S::LIMIT_JOINT_POSITION | S::LIMIT_DAMPING;
  m.task_limited_axes = 33;
  m.position_limited_joints = 2049;
  m.manipulability = 0.0123;
  m.damping = 0.045;
  fill(m.tool_position, kToolPosition);
  m.sensor_age_us = -1;
  m.measurements_accepted = 1001;
  m.measurements_empty = 3;
  m.rejected_nonfinite = 1;
  m.rejected_implausible = 2;
  m.rejected_duplicate = 4;
  m.rejected_out_of_order = 5;
  m.rejected_future = 6;
  m.rejected_mask = 7;
  m.rejected_wrong_length = 8;
  m.rejected_stale = 9;
  m.steps = 10000000000LL;
  m.step_errors = 11;
  m.kinematics_faults = 12;
  m.last_error = "measurement rejected: out of order (seq 17 < 18)";
  m.last_error_utime = std::numeric_limits<int64_t>::min();
  m.rejected_malformed = 1099511627776LL;
  m.rejected_jump = 14;
  m.rejected_params = 15;
  m.rejected_seq_jump = 16;
  m.servo_gaps = 17;
  m.command_step_limited = 18;
  m.robot_link = S::ROBOT_REFUSED;
  m.deadline_misses = 19;
  m.worst_lateness_us = 20000;
  m.robot_timeouts = 21;
  m.foreign_commands = 22;
  m.rejected_other_sensor = 23;
  m.seam_flags = 0x21;
  m.seam_points = 24;
  m.seam_overflows = 25;
  m.seam_unplaced = 26;
  m.path_jumps = 27;
  m.robot_period_us = 4000.25;
  m.tick_rate_off = 28;
  return m;
}

// ---- comparison (doubles bit-exact) ----

uint64_t bits(double v) {
  uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

#define EXPECT_F64(field) EXPECT_EQ(bits(got.field), bits(want.field)) << #field << " = " << got.field
#define EXPECT_F64S(field, n)      \
  for (int i_ = 0; i_ < (n); ++i_) \
  EXPECT_EQ(bits(got.field[i_]), bits(want.field[i_])) << #field "[" << i_ << "] = " << got.field[i_]
#define EXPECT_FIELD(field) EXPECT_EQ(got.field, want.field) << #field

void compare(const rectify::seam_offset_t& got, const rectify::seam_offset_t& want) {
  EXPECT_FIELD(utime);
  EXPECT_FIELD(seq);
  EXPECT_F64S(offset, 6);
  EXPECT_FIELD(valid_mask);
  EXPECT_F64(quality);
  EXPECT_FIELD(sensor_id);
}

void compare(const rectify::joint_state_t& got, const rectify::joint_state_t& want) {
  EXPECT_FIELD(utime);
  EXPECT_FIELD(tick);
  ASSERT_EQ(got.n, want.n);
  ASSERT_EQ(got.names.size(), size_t(want.n));
  EXPECT_EQ(got.names, want.names);
  EXPECT_F64S(position, want.n);
  EXPECT_F64S(velocity, want.n);
  EXPECT_FIELD(seq);
}

void compare(const rectify::joint_command_t& got, const rectify::joint_command_t& want) {
  EXPECT_FIELD(utime);
  EXPECT_FIELD(tick);
  ASSERT_EQ(got.n, want.n);
  EXPECT_F64S(commanded, want.n);
  EXPECT_F64S(programmed, want.n);
  EXPECT_F64S(correction, want.n);
  EXPECT_FIELD(seq);
}

void compare(const rectify::robot_state_t& got, const rectify::robot_state_t& want) {
  EXPECT_FIELD(utime);
  EXPECT_FIELD(tick);
  ASSERT_EQ(got.n, want.n);
  ASSERT_EQ(got.measured.size(), size_t(want.n));
  ASSERT_EQ(got.programmed.size(), size_t(want.n));
  EXPECT_F64S(measured, want.n);
  EXPECT_F64S(programmed, want.n);
  EXPECT_F64(path_distance);
  EXPECT_FIELD(has_path_distance);
  EXPECT_FIELD(seq);
}

void compare(const rectify::rectify_params_t& got, const rectify::rectify_params_t& want) {
  EXPECT_FIELD(utime);
  EXPECT_FIELD(seq);
  EXPECT_FIELD(enable);
  EXPECT_FIELD(mode);
  EXPECT_F64S(kp, 6);
  EXPECT_F64S(ki, 6);
}

void compare(const rectify::sim_truth_t& got, const rectify::sim_truth_t& want) {
  EXPECT_FIELD(utime);
  EXPECT_FIELD(seq);
  EXPECT_FIELD(tick);
  EXPECT_F64S(true_error, 6);
  EXPECT_F64(path_distance);
  EXPECT_F64S(tool_position, 3);
}

void compare(const rectify::rectify_status_t& got, const rectify::rectify_status_t& want) {
  EXPECT_FIELD(utime);
  EXPECT_FIELD(seq);
  EXPECT_FIELD(tick);
  EXPECT_FIELD(state);
  EXPECT_FIELD(enabled);
  EXPECT_FIELD(mode);
  EXPECT_F64S(x_error, 6);
  EXPECT_F64S(task_correction, 6);
  EXPECT_F64S(integral, 6);
  EXPECT_FIELD(limits);
  EXPECT_FIELD(task_limited_axes);
  EXPECT_FIELD(position_limited_joints);
  EXPECT_F64(manipulability);
  EXPECT_F64(damping);
  EXPECT_F64S(tool_position, 3);
  EXPECT_FIELD(sensor_age_us);
  EXPECT_FIELD(measurements_accepted);
  EXPECT_FIELD(measurements_empty);
  EXPECT_FIELD(rejected_nonfinite);
  EXPECT_FIELD(rejected_implausible);
  EXPECT_FIELD(rejected_duplicate);
  EXPECT_FIELD(rejected_out_of_order);
  EXPECT_FIELD(rejected_future);
  EXPECT_FIELD(rejected_mask);
  EXPECT_FIELD(rejected_wrong_length);
  EXPECT_FIELD(rejected_stale);
  EXPECT_FIELD(steps);
  EXPECT_FIELD(step_errors);
  EXPECT_FIELD(kinematics_faults);
  EXPECT_FIELD(last_error);
  EXPECT_FIELD(last_error_utime);
  EXPECT_FIELD(rejected_malformed);
  EXPECT_FIELD(rejected_jump);
  EXPECT_FIELD(rejected_params);
  EXPECT_FIELD(rejected_seq_jump);
  EXPECT_FIELD(servo_gaps);
  EXPECT_FIELD(command_step_limited);
  EXPECT_FIELD(robot_link);
  EXPECT_FIELD(deadline_misses);
  EXPECT_FIELD(worst_lateness_us);
  EXPECT_FIELD(robot_timeouts);
  EXPECT_FIELD(foreign_commands);
  EXPECT_FIELD(rejected_other_sensor);
  EXPECT_FIELD(seam_flags);
  EXPECT_FIELD(seam_points);
  EXPECT_FIELD(seam_overflows);
  EXPECT_FIELD(seam_unplaced);
  EXPECT_FIELD(path_jumps);
  EXPECT_FIELD(robot_period_us);
  EXPECT_FIELD(tick_rate_off);
}

// ---- files ----

// A path compiled in by tests/lcm/CMakeLists.txt, overridable by the environment.
std::string setting(const char* name, const char* compiled_in) {
  const char* v = std::getenv(name);
  return v && *v ? std::string(v) : std::string(compiled_in);
}
#define SETTING(name) setting(#name, name)

bool readHex(const std::string& path, Bytes* out) {
  std::ifstream f(path);
  if (!f) return false;
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::string hex;
  for (char c : text)
    if (!std::isspace(static_cast<unsigned char>(c))) hex += c;
  if (hex.size() % 2 != 0) return false;
  out->clear();
  for (size_t i = 0; i < hex.size(); i += 2) {
    char* end = nullptr;
    std::string pair = hex.substr(i, 2);
    unsigned long v = std::strtoul(pair.c_str(), &end, 16);
    if (end != pair.c_str() + 2) return false;
    out->push_back(static_cast<uint8_t>(v));
  }
  return true;
}

template <class T>
Bytes encode(const T& m) {
  Bytes b(static_cast<size_t>(m.getEncodedSize()));
  int n = m.encode(b.data(), 0, static_cast<int>(b.size()));
  EXPECT_EQ(n, static_cast<int>(b.size()));
  return b;
}

// getTypeName() is "seam_offset_t" (lcm-gen 1.5.3) or "rectify.seam_offset_t".
std::string stem(const char* type_name) {
  std::string s(type_name);
  size_t dot = s.rfind('.');
  return dot == std::string::npos ? s : s.substr(dot + 1);
}

std::string fullName(const char* type_name) { return "rectify." + stem(type_name); }

// Decode the C encoder's bytes, compare every field, re-encode to the same bytes.
template <class T>
void checkDecodesCVector(const T& want) {
  const std::string dir = SETTING(RECTIFY_LCM_C_VECTORS);
  const std::string path = dir + "/" + stem(T::getTypeName()) + ".hex";
  Bytes bytes;
  ASSERT_TRUE(readHex(path, &bytes)) << "cannot read " << path;
  T got{};
  ASSERT_EQ(got.decode(bytes.data(), 0, static_cast<int>(bytes.size())), static_cast<int>(bytes.size()))
      << "decode of " << path << " failed (wrong fingerprint or truncated)";
  compare(got, want);
  EXPECT_EQ(encode(got), bytes) << "re-encoding " << path << " gives different bytes";
}

template <class T>
void checkEncodesGolden(const T& m) {
  const std::string dir = SETTING(RECTIFY_LCM_GOLDEN_VECTORS);
  const std::string path = dir + "/" + stem(T::getTypeName()) + ".hex";
  Bytes golden;
  ASSERT_TRUE(readHex(path, &golden)) << "cannot read " << path;
  EXPECT_EQ(encode(m), golden) << "C++ encoding differs from the checked-in " << path;
}

std::map<std::string, uint64_t> readFingerprints() {
  std::map<std::string, uint64_t> fps;
  const std::string path = SETTING(RECTIFY_LCM_FINGERPRINTS);
  std::ifstream f(path);
  EXPECT_TRUE(f.good()) << "cannot read fingerprints file '" << path << "'";
  std::string line;
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string name, hex;
    ls >> name >> hex;
    fps[name] = std::stoull(hex, nullptr, 16);
  }
  return fps;
}

template <class T>
void checkFingerprint(const std::map<std::string, uint64_t>& fps, int64_t c_hash) {
  const std::string name = fullName(T::getTypeName());
  auto it = fps.find(name);
  ASSERT_TRUE(it != fps.end()) << name << " missing from tests/lcm/fingerprints.txt";
  EXPECT_EQ(static_cast<uint64_t>(T::getHash()), it->second)
      << "fingerprint of " << name << " changed: the wire format changed. If deliberate, update "
      << "tests/lcm/fingerprints.txt (lcm_vectors_c print-fingerprints) and every consumer.";
  EXPECT_EQ(static_cast<uint64_t>(T::getHash()), static_cast<uint64_t>(c_hash))
      << "C and C++ bindings of " << name << " disagree";
  // The fingerprint is what every encoded message starts with (big-endian).
  Bytes b = encode(T());
  uint64_t head = 0;
  for (int i = 0; i < 8; ++i) head = (head << 8) | b[static_cast<size_t>(i)];
  EXPECT_EQ(head, static_cast<uint64_t>(T::getHash()));
}

}  // namespace

TEST(CrossLanguage, SeamOffsetFromC) { checkDecodesCVector(expectedSeamOffset()); }
TEST(CrossLanguage, JointStateFromC) { checkDecodesCVector(expectedJointState()); }
TEST(CrossLanguage, JointCommandFromC) { checkDecodesCVector(expectedJointCommand()); }
TEST(CrossLanguage, RobotStateFromC) { checkDecodesCVector(expectedRobotState()); }
TEST(CrossLanguage, RectifyStatusFromC) { checkDecodesCVector(expectedStatus()); }
TEST(CrossLanguage, RectifyParamsFromC) { checkDecodesCVector(expectedParams()); }
TEST(CrossLanguage, SimTruthFromC) { checkDecodesCVector(expectedSimTruth()); }

TEST(CrossLanguage, CppEncodesCheckedInVectors) {
  checkEncodesGolden(expectedSeamOffset());
  checkEncodesGolden(expectedJointState());
  checkEncodesGolden(expectedJointCommand());
  checkEncodesGolden(expectedRobotState());
  checkEncodesGolden(expectedStatus());
  checkEncodesGolden(expectedParams());
  checkEncodesGolden(expectedSimTruth());
}

TEST(Fingerprints, MatchCheckedInFile) {
  const auto fps = readFingerprints();
  EXPECT_EQ(fps.size(), 7u) << "tests/lcm/fingerprints.txt should list exactly the 7 rectify types";
  checkFingerprint<rectify::seam_offset_t>(fps, __rectify_seam_offset_t_get_hash());
  checkFingerprint<rectify::joint_state_t>(fps, __rectify_joint_state_t_get_hash());
  checkFingerprint<rectify::joint_command_t>(fps, __rectify_joint_command_t_get_hash());
  checkFingerprint<rectify::robot_state_t>(fps, __rectify_robot_state_t_get_hash());
  checkFingerprint<rectify::rectify_status_t>(fps, __rectify_rectify_status_t_get_hash());
  checkFingerprint<rectify::rectify_params_t>(fps, __rectify_rectify_params_t_get_hash());
  checkFingerprint<rectify::sim_truth_t>(fps, __rectify_sim_truth_t_get_hash());
}

TEST(Decode, RejectsOtherTypeAndTruncation) {
  Bytes b = encode(expectedSeamOffset());
  rectify::sim_truth_t other;
  EXPECT_LT(other.decode(b.data(), 0, static_cast<int>(b.size())), 0) << "fingerprint not checked";
  rectify::seam_offset_t same;
  EXPECT_LT(same.decode(b.data(), 0, static_cast<int>(b.size()) - 1), 0) << "truncation not detected";
}

// ---- memq:// publish/subscribe (in-process, no sockets) ----

namespace {
struct StatusSink {
  int count = 0;
  rectify::rectify_status_t last;
  std::string channel;
  void onStatus(const lcm::ReceiveBuffer*, const std::string& ch, const rectify::rectify_status_t* msg) {
    ++count;
    last = *msg;
    channel = ch;
  }
};
}  // namespace

TEST(Memq, CppPublishCppSubscribe) {
  lcm::LCM lc("memq://");
  ASSERT_TRUE(lc.good());
  StatusSink sink;
  lc.subscribe("RECTIFY_STATUS", &StatusSink::onStatus, &sink);
  const auto sent = expectedStatus();
  ASSERT_EQ(lc.publish("RECTIFY_STATUS", &sent), 0);
  ASSERT_GT(lc.handleTimeout(1000), 0);
  EXPECT_EQ(sink.count, 1);
  EXPECT_EQ(sink.channel, "RECTIFY_STATUS");
  compare(sink.last, sent);
}

TEST(Memq, CPublishCppSubscribe) {
  lcm::LCM lc("memq://");
  ASSERT_TRUE(lc.good());
  std::vector<rectify::joint_state_t> got;
  lcm::LCM::HandlerFunction<rectify::joint_state_t> onState =
      [&got](const lcm::ReceiveBuffer*, const std::string&, const rectify::joint_state_t* m) { got.push_back(*m); };
  lc.subscribe("RECTIFY_JOINT_STATE", onState);
  // Build the C message from the C++ one so the two bindings meet on the wire.
  const auto want = expectedJointState();
  std::vector<char*> names;
  for (const auto& s : want.names) names.push_back(const_cast<char*>(s.c_str()));
  std::vector<double> pos = want.position, vel = want.velocity;
  rectify_joint_state_t c{};
  c.utime = want.utime;
  c.tick = want.tick;
  c.n = want.n;
  c.names = names.data();
  c.position = pos.data();
  c.velocity = vel.data();
  c.seq = want.seq;
  ASSERT_EQ(rectify_joint_state_t_publish(lc.getUnderlyingLCM(), "RECTIFY_JOINT_STATE", &c), 0);
  ASSERT_GT(lc.handleTimeout(1000), 0);
  ASSERT_EQ(got.size(), 1u);
  compare(got[0], want);
}

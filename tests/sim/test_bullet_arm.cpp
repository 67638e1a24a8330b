// Tests of the Bullet multibody arm: URDF conversion, holding under gravity,
// tracking lag, joint limits, the island trap and determinism. Measured
// figures are printed and recorded as test properties.
#include "rectify_sim/bullet_arm.hpp"

#include <BulletCollision/CollisionDispatch/btCollisionWorld.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <urdf_model/model.h>
#include <urdf_parser/urdf_parser.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

using rectify::sim::ArmParams;
using rectify::sim::BulletArm;

namespace {

constexpr double kPi = 3.14159265358979323846;

const std::string kProjectUrdf = std::string(RECTIFY_SOURCE_DIR) + "/urdf/er10l_c10.urdf";

// A small 3-joint arm that exercises the conversion: rotated joint origins,
// a non-normalised axis, rotated inertial frames with off-diagonal tensors,
// fixed links on and off the chain, and a moving side branch that is not
// part of the simulated chain.
const char* const kSmallArmUrdf = R"(<?xml version="1.0"?>
<robot name="small_arm">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.1"/><mass value="10"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <joint name="joint_a" type="revolute">
    <parent link="base_link"/><child link="link_a"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="300" velocity="2.0"/>
  </joint>
  <link name="link_a">
    <inertial><origin xyz="0.02 0.01 0.1" rpy="0.1 0.2 0.3"/><mass value="5"/>
      <inertia ixx="0.05" ixy="0.004" ixz="-0.003" iyy="0.04" iyz="0.002" izz="0.03"/></inertial>
  </link>
  <joint name="joint_b" type="revolute">
    <parent link="link_a"/><child link="link_b"/>
    <origin xyz="0.1 0 0.2" rpy="0.2 0 0.4"/><axis xyz="0 2 0"/>
    <limit lower="-1.8" upper="1.8" effort="300" velocity="2.0"/>
  </joint>
  <link name="link_b">
    <inertial><origin xyz="0.25 0 0" rpy="0 0.3 0"/><mass value="3"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.07" iyz="0" izz="0.07"/></inertial>
  </link>
  <joint name="link_b-cable_box" type="fixed">
    <parent link="link_b"/><child link="cable_box"/><origin xyz="0.2 0.05 0.03" rpy="0.5 0 0"/>
  </joint>
  <link name="cable_box">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.8"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="link_a-fan" type="continuous">
    <parent link="link_a"/><child link="fan"/><origin xyz="0 0.1 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="fan">
    <inertial><mass value="0.4"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="joint_c" type="revolute">
    <parent link="link_b"/><child link="link_c"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-2.0" upper="2.0" effort="100" velocity="3.0"/>
  </joint>
  <link name="link_c">
    <inertial><origin xyz="0.05 0 0"/><mass value="1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
  </link>
  <joint name="link_c-tool" type="fixed">
    <parent link="link_c"/><child link="tool"/><origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <link name="tool">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.5"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0002"/></inertial>
  </link>
  <joint name="tool-tcp" type="fixed">
    <parent link="tool"/><child link="tcp"/><origin xyz="0 0 0.1"/>
  </joint>
  <link name="tcp"/>
</robot>
)";

// --- a robot under test: the project ER10L-C10 URDF or the small arm ---

struct Robot {
  std::string label;
  std::string urdf_xml;
  std::string tip;  // the tool frame the sensor rides on
  // Joint configurations to hold, inside the limits.
  std::vector<Eigen::VectorXd> poses;
};

std::string read_file(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return {};
  std::string text;
  char buffer[4096];
  for (std::size_t n; (n = std::fread(buffer, 1, sizeof buffer, f)) > 0;) text.append(buffer, n);
  std::fclose(f);
  return text;
}

Eigen::VectorXd vec(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

Robot small_arm() {
  return {"small_arm", kSmallArmUrdf, "tcp", {vec({0, 0, 0}), vec({0.4, 1.2, -0.7}), vec({-1.0, -1.5, 1.9})}};
}

Robot project_arm() {
  return {"er10l_c10",
          read_file(kProjectUrdf),
          "tcp",
          {vec({0, 0, 0, 0, 0, 0}),                  // upright, forearm forward
           vec({0, -0.4, 0.2, 0, 1.2, 0}),           // reaching forward and down
           vec({0, -1.5, -1.4, 0, 0, 0}),            // nearly outstretched: worst gravity load
           vec({0.8, -0.7, 0.5, 1.2, -0.9, 2.0})}};  // everything turned
}

ArmParams config_for(const Robot& robot) {
  ArmParams config;
  config.tool_link = robot.tip;
  return config;
}

// Independent forward kinematics straight from the URDF tree.
Eigen::Isometry3d urdf_pose(const urdf::Pose& p) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() << p.position.x, p.position.y, p.position.z;
  t.linear() =
      Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).normalized().toRotationMatrix();
  return t;
}

Eigen::Isometry3d reference_fk(const urdf::ModelInterface& model, const std::string& link, const std::string& root,
                               const std::map<std::string, double>& q) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (auto l = model.getLink(link); l->name != root; l = model.getLink(l->parent_joint->parent_link_name)) {
    const auto& j = *l->parent_joint;
    Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
    const Eigen::Vector3d axis = Eigen::Vector3d(j.axis.x, j.axis.y, j.axis.z).normalized();
    const auto found = q.find(j.name);
    const double value = found == q.end() ? 0.0 : found->second;
    if (j.type == urdf::Joint::REVOLUTE || j.type == urdf::Joint::CONTINUOUS)
      motion.linear() = Eigen::AngleAxisd(value, axis).toRotationMatrix();
    if (j.type == urdf::Joint::PRISMATIC) motion.translation() = value * axis;
    t = urdf_pose(j.parent_to_joint_origin_transform) * motion * t;
  }
  return t;
}

double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

void report(const std::string& key, double value, const std::string& unit) {
  std::cout << "  [measured] " << key << " = " << std::setprecision(6) << value << " " << unit << "\n";
  ::testing::Test::RecordProperty(key, std::to_string(value) + " " + unit);
}

class ArmTest : public ::testing::TestWithParam<std::function<Robot()>> {
 protected:
  void SetUp() override {
    robot_ = GetParam()();
    if (robot_.urdf_xml.empty()) GTEST_SKIP() << kProjectUrdf << " does not exist yet; skipping the ER10L-C10 case";
  }
  BulletArm make(const ArmParams& config) const { return BulletArm::from_urdf_string(robot_.urdf_xml, config); }
  BulletArm make() const { return make(config_for(robot_)); }
  std::string key(const std::string& what) const { return robot_.label + "." + what; }
  Robot robot_;
};

// Holds q for `seconds` with the command repeated every tick; returns the
// largest tool displacement from the kinematic pose at q (m).
double hold_and_measure_sag(BulletArm& arm, const Eigen::VectorXd& q, double seconds) {
  arm.reset(q);
  const Eigen::Vector3d ideal = arm.tip_pose().translation();
  double worst = 0.0;
  const int ticks = static_cast<int>(std::lround(seconds / arm.servo_dt()));
  for (int k = 0; k < ticks; ++k) {
    arm.set_command(q);
    arm.step_servo_tick();
    worst = std::max(worst, (arm.tip_pose().translation() - ideal).norm());
  }
  return worst;
}

// --- description and conversion ---

TEST(BulletArmUrdf, ChainOrderLimitsAndFoldedMasses) {
  ArmParams config;
  config.tool_link = "tcp";
  const BulletArm arm = BulletArm::from_urdf_string(kSmallArmUrdf, config);
  EXPECT_EQ(arm.joint_names(), (std::vector<std::string>{"joint_a", "joint_b", "joint_c"}));
  EXPECT_EQ(arm.link_names(), (std::vector<std::string>{"link_a", "link_b", "link_c"}));
  EXPECT_DOUBLE_EQ(arm.lower_limits()[1], -1.8);
  EXPECT_DOUBLE_EQ(arm.upper_limits()[2], 2.0);
  EXPECT_DOUBLE_EQ(arm.effort_limits()[2], 100.0);
  EXPECT_DOUBLE_EQ(arm.velocity_limits()[0], 2.0);
  EXPECT_NEAR(arm.link_mass(0), 5.0, 1e-6);        // the moving side branch is not simulated
  EXPECT_NEAR(arm.link_mass(1), 3.0 + 0.8, 1e-6);  // cable box folded in
  EXPECT_NEAR(arm.link_mass(2), 1.0 + 0.5, 1e-6);  // tool folded in, tcp massless
  EXPECT_TRUE(arm.has_link("tcp"));
  EXPECT_TRUE(arm.has_link("cable_box"));
  EXPECT_FALSE(arm.has_link("fan"));
  EXPECT_THROW(arm.link_pose("fan"), std::invalid_argument);
  EXPECT_THROW(BulletArm::from_urdf_string(kSmallArmUrdf,
                                           [] {
                                             ArmParams c;
                                             c.tool_link = "no_such_link";
                                             return c;
                                           }()),
               std::invalid_argument);
}

// The arm is built from the kinematic Chain (the URDF walked once): the
// chain's bodies hold the links bolted together and their masses, and an arm
// from an already read Chain is the arm from the URDF, step for step.
TEST(BulletArmUrdf, BuiltFromTheKinematicChain) {
  const rectify::control::Chain chain = rectify::control::Chain::from_urdf_string(kSmallArmUrdf, "base_link", "tcp");
  ASSERT_EQ(chain.bodies().size(), 4u);
  ASSERT_EQ(chain.movable_joints().size(), 3u);
  EXPECT_EQ(chain.bodies()[0].link, "base_link");
  EXPECT_EQ(chain.bodies()[2].link, "link_b");
  EXPECT_EQ(chain.movable_joints()[2].child_link, "link_c");
  double body_b_mass = 0.0;
  std::vector<std::string> body_b_links;
  for (const auto& m : chain.bodies()[2].members) {
    body_b_links.push_back(m.link);
    if (m.has_inertial) body_b_mass += m.mass;
  }
  EXPECT_NEAR(body_b_mass, 3.0 + 0.8, 1e-12);  // the cable box is bolted to link_b
  EXPECT_EQ(body_b_links.front(), "link_b");
  EXPECT_NE(std::find(body_b_links.begin(), body_b_links.end(), "cable_box"), body_b_links.end());

  ArmParams config;
  config.tool_link = "tcp";
  BulletArm from_chain(chain, config);
  BulletArm from_urdf = BulletArm::from_urdf_string(kSmallArmUrdf, config);
  EXPECT_EQ(from_chain.joint_names(), from_urdf.joint_names());
  for (int i = 0; i < from_chain.num_joints(); ++i) EXPECT_EQ(from_chain.link_mass(i), from_urdf.link_mass(i));
  Eigen::VectorXd q(3);
  q << 0.3, -0.4, 0.5;
  from_chain.reset(q);
  from_urdf.reset(q);
  for (int k = 0; k < 50; ++k) {
    from_chain.set_command(q * (1.0 - 0.01 * k));
    from_urdf.set_command(q * (1.0 - 0.01 * k));
    from_chain.step_servo_tick();
    from_urdf.step_servo_tick();
  }
  EXPECT_EQ(from_chain.joint_positions(), from_urdf.joint_positions());
  EXPECT_EQ(from_chain.tip_pose().matrix(), from_urdf.tip_pose().matrix());
  EXPECT_EQ(from_chain.link_pose("cable_box").matrix(), from_urdf.link_pose("cable_box").matrix());
  // The parameters name the chain's ends.
  ArmParams other = config;
  other.tool_link = "link_c";
  EXPECT_THROW(BulletArm(chain, other), std::invalid_argument);
}

TEST(BulletArmUrdf, PrismaticJointHoldsAndMoves) {
  const std::string xml = R"(<robot name="slider"><link name="base_link"/>
    <joint name="lift" type="prismatic"><parent link="base_link"/><child link="carriage"/>
      <origin xyz="0.2 0 0.5" rpy="0 0 0.3"/><axis xyz="0 0 1"/>
      <limit lower="-0.3" upper="0.3" effort="200" velocity="0.5"/></joint>
    <link name="carriage"><inertial><origin xyz="0.1 0 0"/><mass value="5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  </robot>)";
  ArmParams config;
  config.tool_link = "carriage";
  BulletArm arm = BulletArm::from_urdf_string(xml, config);
  const double sag = hold_and_measure_sag(arm, vec({0.1}), 0.5);
  EXPECT_LT(sag, 1e-6);
  EXPECT_NEAR(arm.motor_torques()[0], 5.0 * 9.81, 0.05);  // a force, N
  for (int k = 0; k < 250; ++k) {
    arm.set_command(vec({0.25}));
    arm.step_servo_tick();
  }
  EXPECT_NEAR(arm.joint_positions()[0], 0.25, 1e-6);
  EXPECT_NEAR(arm.tip_pose().translation().z(), 0.75, 1e-6);
  EXPECT_NEAR(arm.tip_pose().translation().x(), 0.2, 1e-6);
}

TEST(BulletArmUrdf, ProjectUrdfDescription) {
  if (!std::filesystem::exists(kProjectUrdf)) GTEST_SKIP() << kProjectUrdf << " does not exist yet";
  ArmParams config;
  config.tool_link = "tcp";
  BulletArm arm = BulletArm::from_urdf_file(kProjectUrdf, config);
  ASSERT_EQ(arm.num_joints(), 6);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(arm.joint_names()[i], "joint_" + std::to_string(i + 1));
    EXPECT_EQ(arm.link_names()[i], "link_" + std::to_string(i + 1));
    EXPECT_LT(arm.lower_limits()[i], arm.upper_limits()[i]);
    EXPECT_GT(arm.effort_limits()[i], 0.0);
  }
  // The flange link carries the tool that is bolted to it.
  const auto model = urdf::parseURDFFile(kProjectUrdf);
  double flange_group_mass = 0.0;
  for (const char* name : {"link_6", "tool0", "sensor_tool", "tcp"}) {
    const auto link = model->getLink(name);
    if (link && link->inertial) flange_group_mass += link->inertial->mass;
  }
  EXPECT_NEAR(arm.link_mass(5), flange_group_mass, 1e-5);
  std::cout << "  flange link with tool: " << arm.link_mass(5) << " kg; tcp at zero pose "
            << arm.link_pose("tcp").translation().transpose() << " m\n";
}

TEST_P(ArmTest, LinkPosesMatchUrdfKinematics) {
  const auto model = urdf::parseURDF(robot_.urdf_xml);
  ASSERT_TRUE(model);
  BulletArm arm = make();
  std::vector<std::string> links;
  std::vector<urdf::LinkSharedPtr> all;
  model->getLinks(all);
  for (const auto& l : all)
    if (arm.has_link(l->name)) links.push_back(l->name);
  ASSERT_GE(links.size(), static_cast<std::size_t>(arm.num_joints() + 1));

  std::vector<Eigen::VectorXd> configurations = robot_.poses;
  unsigned seed = 12345;
  auto uniform = [&seed] {
    seed = seed * 1103515245u + 12345u;
    return ((seed >> 8) & 0xFFFF) / 65535.0;
  };
  for (int r = 0; r < 5; ++r) {
    Eigen::VectorXd q(arm.num_joints());
    for (int i = 0; i < q.size(); ++i)
      q[i] = arm.lower_limits()[i] + uniform() * (arm.upper_limits()[i] - arm.lower_limits()[i]);
    configurations.push_back(q);
  }
  double worst_position = 0.0, worst_angle = 0.0;
  for (const Eigen::VectorXd& q : configurations) {
    arm.reset(q);
    std::map<std::string, double> by_name;
    const Eigen::VectorXd q_read = arm.joint_positions();
    for (int i = 0; i < arm.num_joints(); ++i) by_name[arm.joint_names()[i]] = q_read[i];
    for (const auto& name : links) {
      const Eigen::Isometry3d expected = reference_fk(*model, name, "base_link", by_name);
      const Eigen::Isometry3d actual = arm.link_pose(name);
      worst_position = std::max(worst_position, (expected.translation() - actual.translation()).norm());
      worst_angle = std::max(worst_angle, rotation_angle(expected.linear(), actual.linear()));
    }
  }
  report(key("fk_position_error_um"), worst_position * 1e6, "um");
  // Bullet is single precision: a few 1e-7 relative.
  EXPECT_LT(worst_position, 2e-6);
  EXPECT_LT(worst_angle, 2e-6);
}

// A passive compound pendulum (motors off): its small-swing period checks
// mass, centre of mass, the inertial frame's rotation and off-diagonal terms,
// a fixed child folded in, and a rotated joint frame.
struct PendulumCase {
  std::string axis;  // URDF axis
  std::string joint_rpy;
};

std::string pendulum_urdf(const PendulumCase& c) {
  std::ostringstream s;
  s << R"(<robot name="pendulum"><link name="base_link"/>
  <joint name="swing" type="continuous"><parent link="base_link"/><child link="arm"/>
    <origin xyz="0 0 1" rpy=")"
    << c.joint_rpy << R"("/><axis xyz=")" << c.axis << R"("/></joint>
  <link name="arm"><inertial><origin xyz="0.05 0.02 -0.4" rpy="0.6 0.9 0.4"/><mass value="2"/>
    <inertia ixx="0.30" ixy="0.05" ixz="0.03" iyy="0.10" iyz="-0.04" izz="0.20"/></inertial></link>
  <joint name="arm-bob" type="fixed"><parent link="arm"/><child link="bob"/>
    <origin xyz="0.1 0 -0.6" rpy="0 0.5 0"/></joint>
  <link name="bob"><inertial><origin xyz="0.05 0 0"/><mass value="1"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.015"/></inertial></link>
</robot>)";
  return s.str();
}

struct PendulumModel {
  double period = 0.0;  // small-swing period, s
  double q_rest = 0.0;  // equilibrium angle
};

// Period from the URDF numbers, with optional deliberate mistakes to show
// that the measurement can tell them apart.
PendulumModel predict_pendulum(const urdf::ModelInterface& model, bool ignore_inertial_rotation,
                               bool ignore_fixed_child) {
  const auto joint = model.getJoint("swing");
  const Eigen::Isometry3d world_T_joint = urdf_pose(joint->parent_to_joint_origin_transform);
  const Eigen::Vector3d axis = Eigen::Vector3d(joint->axis.x, joint->axis.y, joint->axis.z).normalized();
  double mass = 0.0;
  Eigen::Vector3d first_moment = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia_about_pivot = Eigen::Matrix3d::Zero();  // in the arm frame
  for (const char* name : {"arm", "bob"}) {
    if (ignore_fixed_child && std::string(name) == "bob") continue;
    const auto link = model.getLink(name);
    const auto& in = *link->inertial;
    Eigen::Isometry3d arm_T_link = Eigen::Isometry3d::Identity();
    if (std::string(name) == "bob") arm_T_link = urdf_pose(model.getJoint("arm-bob")->parent_to_joint_origin_transform);
    Eigen::Isometry3d arm_T_inertial = arm_T_link * urdf_pose(in.origin);
    if (ignore_inertial_rotation) arm_T_inertial.linear() = arm_T_link.linear();
    Eigen::Matrix3d tensor;
    tensor << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    const Eigen::Vector3d c = arm_T_inertial.translation();
    const Eigen::Matrix3d r = arm_T_inertial.linear();
    inertia_about_pivot +=
        r * tensor * r.transpose() + in.mass * (c.squaredNorm() * Eigen::Matrix3d::Identity() - c * c.transpose());
    mass += in.mass;
    first_moment += in.mass * c;
  }
  const Eigen::Vector3d com = first_moment / mass;
  const double g = 9.81;
  auto potential = [&](double q) { return mass * g * (world_T_joint.linear() * Eigen::AngleAxisd(q, axis) * com).z(); };
  // Equilibrium by golden-section search on the potential.
  double lo = -kPi, hi = kPi;
  const double ratio = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int i = 0; i < 200; ++i) {
    const double a = hi - ratio * (hi - lo), b = lo + ratio * (hi - lo);
    (potential(a) < potential(b) ? hi : lo) = (potential(a) < potential(b) ? b : a);
  }
  PendulumModel out;
  out.q_rest = 0.5 * (lo + hi);
  const double h = 1e-4;
  const double stiffness =
      (potential(out.q_rest + h) - 2.0 * potential(out.q_rest) + potential(out.q_rest - h)) / (h * h);
  out.period = 2.0 * kPi * std::sqrt(axis.dot(inertia_about_pivot * axis) / stiffness);
  return out;
}

class PendulumTest : public ::testing::TestWithParam<PendulumCase> {};

TEST_P(PendulumTest, PassiveSwingPeriodMatchesUrdfInertia) {
  const std::string xml = pendulum_urdf(GetParam());
  const auto model = urdf::parseURDF(xml);
  const PendulumModel expected = predict_pendulum(*model, false, false);
  const double wrong_rotation = predict_pendulum(*model, true, false).period;
  const double wrong_folding = predict_pendulum(*model, false, true).period;

  ArmParams config;
  config.tool_link = "bob";
  config.effort_scale = 0.0;  // motors off: a free pendulum
  BulletArm arm = BulletArm::from_urdf_string(xml, config);
  const double amplitude = 0.02;
  arm.reset(vec({expected.q_rest + amplitude}));
  // Period from upward zero crossings of q - q_rest, linearly interpolated.
  std::vector<double> crossings;
  double previous = amplitude, t_previous = 0.0;
  while (arm.sim_time() < 8.0) {
    arm.step_physics();
    const double now = arm.joint_positions()[0] - expected.q_rest;
    const double t = arm.sim_time();
    if (previous < 0.0 && now >= 0.0)
      crossings.push_back(t_previous + (t - t_previous) * (-previous) / (now - previous));
    previous = now;
    t_previous = t;
  }
  ASSERT_GE(crossings.size(), 3u);
  const double measured = (crossings.back() - crossings.front()) / (crossings.size() - 1);
  // Finite amplitude lengthens the period by about amplitude^2 / 16.
  const double predicted = expected.period * (1.0 + amplitude * amplitude / 16.0);
  const double tolerance = 5e-4 * predicted;
  std::cout << std::setprecision(7) << "  period measured " << measured << " s, predicted " << predicted
            << " s (ignoring inertial rotation " << wrong_rotation << " s, ignoring fixed child " << wrong_folding
            << " s)\n";
  EXPECT_NEAR(measured, predicted, tolerance);
  // The check can tell the mistakes apart.
  EXPECT_GT(std::abs(wrong_rotation - predicted), 3.0 * tolerance);
  EXPECT_GT(std::abs(wrong_folding - predicted), 3.0 * tolerance);
}

INSTANTIATE_TEST_SUITE_P(Axes, PendulumTest,
                         ::testing::Values(PendulumCase{"0 1 0", "0 0 0"}, PendulumCase{"1 0 0", "0 0 0"},
                                           PendulumCase{"0.6 0.8 0", "0.3 -0.2 0.5"}));

// --- holding, gravity ---

TEST_P(ArmTest, HoldsConfigurationsUnderGravity) {
  BulletArm arm = make();
  double worst = 0.0;
  for (std::size_t p = 0; p < robot_.poses.size(); ++p) {
    const double sag = hold_and_measure_sag(arm, robot_.poses[p], 1.0);
    const Eigen::VectorXd joint_error = arm.joint_positions() - robot_.poses[p];
    std::cout << "  pose " << p << ": tool sag " << sag * 1e3 << " mm, joint error "
              << joint_error.cwiseAbs().maxCoeff() << " rad, torques " << arm.motor_torques().transpose() << " N m\n";
    worst = std::max(worst, sag);
    EXPECT_LT(sag, 0.05e-3) << "pose " << p;
  }
  report(key("static_sag_mm"), worst * 1e3, "mm");
}

TEST_P(ArmTest, GravityOffHoldsPoseExactly) {
  ArmParams config = config_for(robot_);
  config.gravity = false;
  BulletArm arm = make(config);
  for (const Eigen::VectorXd& q : robot_.poses) {
    arm.reset(q);
    const Eigen::VectorXd q0 = arm.joint_positions();
    const Eigen::Isometry3d pose0 = arm.tip_pose();
    for (int k = 0; k < 500; ++k) {
      arm.set_command(q0);
      arm.step_servo_tick();
    }
    for (int i = 0; i < arm.num_joints(); ++i) EXPECT_EQ(arm.joint_positions()[i], q0[i]);
    EXPECT_EQ((arm.tip_pose().matrix() - pose0.matrix()).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ(arm.joint_velocities().cwiseAbs().maxCoeff(), 0.0);
  }
}

// Gravity torque readback and the effort limit, on a horizontal lever.
TEST(BulletArmMotor, TorqueMatchesGravityLoadAndEffortLimitBites) {
  const std::string xml = R"(<robot name="lever"><link name="base_link"/>
    <joint name="lift" type="revolute"><parent link="base_link"/><child link="lever"/>
      <origin xyz="0 0 1"/><axis xyz="0 -1 0"/>
      <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
    <link name="lever"><inertial><origin xyz="0.5 0 0"/><mass value="4"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
    <joint name="lever-end" type="fixed"><parent link="lever"/><child link="end"/>
      <origin xyz="1 0 0"/></joint>
    <link name="end"/>
  </robot>)";
  ArmParams config;
  config.tool_link = "end";
  const double gravity_torque = 4.0 * 9.81 * 0.5;  // horizontal lever
  {
    BulletArm arm = BulletArm::from_urdf_string(xml, config);
    const double sag = hold_and_measure_sag(arm, vec({0.0}), 1.0);
    report("lever.holding_torque_Nm", arm.motor_torques()[0], "N m");
    report("lever.sag_mm", sag * 1e3, "mm");
    // Gravity turns the lever about +y, i.e. negatively about the joint
    // axis -y: the motor pushes back positively.
    EXPECT_NEAR(arm.motor_torques()[0], gravity_torque, 0.01 * gravity_torque);
    EXPECT_LT(sag, 1e-6);
  }
  {
    config.effort_scale = 0.5 * gravity_torque / 50.0;  // half of what holding needs
    BulletArm arm = BulletArm::from_urdf_string(xml, config);
    const double sag = hold_and_measure_sag(arm, vec({0.0}), 0.3);
    EXPECT_NEAR(std::abs(arm.motor_torques()[0]), 0.5 * gravity_torque, 1e-3 * gravity_torque);
    EXPECT_GT(sag, 0.1);  // it drops
  }
}

// --- tracking ---

// Tool position at q from the URDF alone (the commanded pose).
Eigen::Vector3d commanded_tool(const urdf::ModelInterface& model, const BulletArm& arm, const Eigen::VectorXd& q) {
  std::map<std::string, double> by_name;
  for (int i = 0; i < arm.num_joints(); ++i) by_name[arm.joint_names()[i]] = q[i];
  return (arm.config().base_pose * reference_fk(model, arm.config().tool_link, "base_link", by_name)).translation();
}

struct TrackingResult {
  Eigen::VectorXd joint_lag_ms;  // per joint: mean (q_ref(t) - q(t)) / rate
  double tool_lag_ms = 0.0;      // mean tool distance to the pose at q_ref(t), over tool speed
  double tool_speed_mm_s = 0.0;
  double max_tool_error_mm = 0.0;
};

// Commands q_ref(t_k) at the start of every tick and compares the state
// after the tick with q_ref at that same instant.
TrackingResult track_ramp(BulletArm& arm, const urdf::ModelInterface& model, const Eigen::VectorXd& q0,
                          const Eigen::VectorXd& rate, double seconds) {
  arm.reset(q0);
  const double t0 = arm.sim_time();
  auto q_ref = [&](double t) -> Eigen::VectorXd { return q0 + rate * (t - t0); };
  const double settle = 0.2;
  Eigen::VectorXd lag_sum = Eigen::VectorXd::Zero(q0.size());
  double tool_error_sum = 0.0, tool_speed_sum = 0.0, max_error = 0.0;
  int samples = 0;
  Eigen::Vector3d previous_tool = arm.tip_pose().translation();
  while (arm.sim_time() - t0 < seconds) {
    arm.set_command(q_ref(arm.sim_time()));
    arm.step_servo_tick();
    const double t = arm.sim_time();
    const Eigen::Vector3d tool = arm.tip_pose().translation();
    const double tool_speed = (tool - previous_tool).norm() / arm.servo_dt();
    previous_tool = tool;
    if (t - t0 < settle) continue;
    lag_sum += (q_ref(t) - arm.joint_positions()).cwiseQuotient(rate);
    const double error = (commanded_tool(model, arm, q_ref(t)) - tool).norm();
    tool_error_sum += error;
    tool_speed_sum += tool_speed;
    max_error = std::max(max_error, error);
    ++samples;
  }
  TrackingResult r;
  r.joint_lag_ms = lag_sum / samples * 1e3;
  r.tool_speed_mm_s = tool_speed_sum / samples * 1e3;
  r.tool_lag_ms = tool_error_sum / tool_speed_sum * 1e3;
  r.max_tool_error_mm = max_error * 1e3;
  return r;
}

TEST_P(ArmTest, FollowsSlowAndFastJointRampsWithOneTickLag) {
  const auto model = urdf::parseURDF(robot_.urdf_xml);
  BulletArm arm = make();
  const int n = arm.num_joints();
  const Eigen::VectorXd q0 = robot_.poses[1];
  // Slow: about 5 mm/s at the tool, as in the paper's runs. Fast: 0.5 rad/s.
  for (const double rate : {4e-3, 0.5}) {
    Eigen::VectorXd rates(n);
    for (int i = 0; i < n; ++i) rates[i] = (i % 2 == 0 ? rate : -rate);
    const TrackingResult r = track_ramp(arm, *model, q0, rates, rate < 0.1 ? 4.0 : 1.0);
    const std::string name = rate < 0.1 ? "slow_ramp" : "fast_ramp";
    std::cout << "  " << name << ": tool speed " << r.tool_speed_mm_s << " mm/s, joint lag "
              << r.joint_lag_ms.transpose() << " ms\n";
    report(key(name + "_joint_lag_ms"), r.joint_lag_ms.mean(), "ms");
    report(key(name + "_tool_lag_ms"), r.tool_lag_ms, "ms");
    report(key(name + "_max_tool_error_mm"), r.max_tool_error_mm, "mm");
    // One servo tick (4 ms) is the controller's interpolation of the 250 Hz
    // command; the servo itself adds well under a millisecond.
    for (int i = 0; i < n; ++i) {
      EXPECT_GT(r.joint_lag_ms[i], 3.5) << name << " joint " << i;
      EXPECT_LT(r.joint_lag_ms[i], 4.5) << name << " joint " << i;
    }
    EXPECT_LT(r.tool_lag_ms, 5.0) << name;
  }
}

TEST_P(ArmTest, FollowsSinusoidWithSmallDelayAndNoAmplitudeLoss) {
  BulletArm arm = make();
  const int n = arm.num_joints();
  const Eigen::VectorXd q0 = robot_.poses[1];
  const double amplitude = 0.05, frequency = 1.0, w = 2.0 * kPi * frequency;
  arm.reset(q0);
  // Least-squares fit of q_i(t) - q0_i = a sin(wt) + b cos(wt) over whole periods.
  Eigen::VectorXd ss = Eigen::VectorXd::Zero(n), sc = Eigen::VectorXd::Zero(n);
  double sum_sin2 = 0.0, sum_cos2 = 0.0, sum_sincos = 0.0;
  const double t0 = arm.sim_time();
  while (arm.sim_time() - t0 < 3.0) {
    const double t = arm.sim_time() - t0;
    arm.set_command(q0 + Eigen::VectorXd::Constant(n, amplitude * std::sin(w * t)));
    arm.step_servo_tick();
    const double tm = arm.sim_time() - t0;
    if (tm <= 1.0) continue;
    const Eigen::VectorXd d = arm.joint_positions() - q0;
    ss += d * std::sin(w * tm);
    sc += d * std::cos(w * tm);
    sum_sin2 += std::sin(w * tm) * std::sin(w * tm);
    sum_cos2 += std::cos(w * tm) * std::cos(w * tm);
    sum_sincos += std::sin(w * tm) * std::cos(w * tm);
  }
  ASSERT_LT(std::abs(sum_sincos), 1e-6 * sum_sin2);  // whole periods: sin and cos orthogonal
  double worst_delay = 0.0, worst_gain_error = 0.0;
  for (int i = 0; i < n; ++i) {
    const double a = ss[i] / sum_sin2, b = sc[i] / sum_cos2;
    const double gain = std::hypot(a, b) / amplitude;
    const double delay_ms = -std::atan2(b, a) / w * 1e3;
    worst_delay = std::max(worst_delay, delay_ms);
    worst_gain_error = std::max(worst_gain_error, std::abs(gain - 1.0));
    EXPECT_GT(delay_ms, 3.5) << "joint " << i;
    EXPECT_LT(delay_ms, 4.5) << "joint " << i;
    EXPECT_LT(std::abs(gain - 1.0), 1e-3) << "joint " << i;
  }
  report(key("sine_1Hz_delay_ms"), worst_delay, "ms");
  report(key("sine_1Hz_amplitude_error"), worst_gain_error, "");
}

TEST_P(ArmTest, CommandLagOptionAddsFirstOrderLag) {
  const auto model = urdf::parseURDF(robot_.urdf_xml);
  ArmParams config = config_for(robot_);
  config.command_lag_s = 0.040;
  BulletArm arm = make(config);
  const Eigen::VectorXd rates = Eigen::VectorXd::Constant(arm.num_joints(), 0.05);
  const TrackingResult r = track_ramp(arm, *model, robot_.poses[1], rates, 1.5);
  // Discrete first-order filter: ramp lag exp(-T/tau)/(1 - exp(-T/tau)) ticks,
  // plus the interpolation tick.
  const double T = arm.servo_dt(), decay = std::exp(-T / config.command_lag_s);
  const double expected_ms = (decay / (1.0 - decay) + 1.0) * T * 1e3;
  report(key("lag40ms_ramp_lag_ms"), r.joint_lag_ms.mean(), "ms");
  for (int i = 0; i < arm.num_joints(); ++i) EXPECT_NEAR(r.joint_lag_ms[i], expected_ms, 0.5);
}

// --- limits ---

TEST_P(ArmTest, JointLimitsHoldWhenCommandedBeyond) {
  ArmParams config = config_for(robot_);
  config.clamp_targets_to_limits = false;  // let the limit constraints do the work
  BulletArm arm = make(config);
  const int n = arm.num_joints();
  const Eigen::VectorXd lo = arm.lower_limits(), hi = arm.upper_limits();
  // Start 0.1 rad inside alternate limits and command 0.5 rad beyond them:
  // the motors drive into the hard stops at full speed and keep pushing.
  Eigen::VectorXd start(n), beyond(n);
  for (int i = 0; i < n; ++i) {
    const bool upper = i % 2 == 0;
    start[i] = upper ? hi[i] - 0.1 : lo[i] + 0.1;
    beyond[i] = upper ? hi[i] + 0.5 : lo[i] - 0.5;
  }
  arm.reset(start);
  Eigen::VectorXd overshoot = Eigen::VectorXd::Zero(n);
  for (int k = 0; k < 250; ++k) {
    arm.set_command(beyond);
    arm.step_servo_tick();
    const Eigen::VectorXd q = arm.joint_positions();
    for (int i = 0; i < n; ++i) overshoot[i] = std::max({overshoot[i], q[i] - hi[i], lo[i] - q[i]});
  }
  const Eigen::VectorXd q = arm.joint_positions();
  report(key("hard_stop_overshoot_mrad"), overshoot.maxCoeff() * 1e3, "mrad");
  for (int i = 0; i < n; ++i) {
    // Bullet's limit acts once the joint is at the stop: at most about one
    // physics step of travel at the velocity limit gets past it...
    EXPECT_LT(overshoot[i], 1.5 * arm.velocity_limits()[i] * arm.physics_dt()) << "joint " << i;
    // ...and then it sits on the stop although the motor pushes on.
    const double limit = i % 2 == 0 ? hi[i] : lo[i];
    EXPECT_NEAR(q[i], limit, 1e-4) << "joint " << i;
  }

  // With clamping on (the default) the target itself stops at the limit.
  BulletArm clamped = make();
  clamped.reset(start);
  double clamped_overshoot = 0.0;
  for (int k = 0; k < 250; ++k) {
    clamped.set_command(beyond);
    clamped.step_servo_tick();
    const Eigen::VectorXd qc = clamped.joint_positions();
    clamped_overshoot = std::max({clamped_overshoot, (qc - hi).maxCoeff(), (lo - qc).maxCoeff()});
  }
  report(key("clamped_limit_overshoot_mrad"), clamped_overshoot * 1e3, "mrad");
  EXPECT_LT(clamped_overshoot, 1e-5);
  EXPECT_LT((clamped.joint_positions() - clamped.servo_target()).cwiseAbs().maxCoeff(), 1e-5);
}

TEST_P(ArmTest, MotorsRespectVelocityLimits) {
  BulletArm arm = make();
  const int n = arm.num_joints();
  const Eigen::VectorXd q0 = robot_.poses[1];
  const Eigen::VectorXd jump = q0 + Eigen::VectorXd::Constant(n, 0.5);  // far more than a tick allows
  arm.reset(q0);
  double worst_ratio = 0.0;
  for (int k = 0; k < 250; ++k) {
    arm.set_command(jump);
    arm.step_servo_tick();
    worst_ratio =
        std::max(worst_ratio, arm.joint_velocities().cwiseAbs().cwiseQuotient(arm.velocity_limits()).maxCoeff());
  }
  report(key("peak_speed_over_velocity_limit"), worst_ratio, "");
  EXPECT_GT(worst_ratio, 0.99);  // it did run at the limit
  EXPECT_LT(worst_ratio, 1.001);
  EXPECT_LT((arm.joint_positions() - jump).cwiseAbs().maxCoeff(), 1e-4);
}

// --- the island trap ---

TEST_P(ArmTest, LinksHaveCollidersAndIslandsSoTheArmDoesNotFall) {
  BulletArm arm = make();
  const Eigen::VectorXd q = robot_.poses[2];
  arm.reset(q);
  arm.step_servo_tick();
  btMultiBody& body = arm.multibody();
  for (int i = 0; i < arm.num_joints(); ++i) {
    const btMultiBodyLinkCollider* collider = body.getLinkCollider(i);
    ASSERT_NE(collider, nullptr) << "link " << i << " has no collider: no island, motors unsolved";
    EXPECT_GE(collider->getIslandTag(), 0) << "link " << i;
    // Nothing collides with the arm.
    EXPECT_EQ(collider->getBroadphaseHandle()->m_collisionFilterGroup, 0);
    EXPECT_EQ(collider->getBroadphaseHandle()->m_collisionFilterMask, 0);
  }
  // Rays pass through the arm: a ray straight down through the tool hits nothing.
  const btVector3 tool(btScalar(arm.tip_pose().translation().x()), btScalar(arm.tip_pose().translation().y()),
                       btScalar(arm.tip_pose().translation().z()));
  btCollisionWorld::ClosestRayResultCallback ray(tool + btVector3(0, 0, 2), tool - btVector3(0, 0, 2));
  arm.world().rayTest(ray.m_rayFromWorld, ray.m_rayToWorld, ray);
  EXPECT_FALSE(ray.hasHit());

  const double sag = hold_and_measure_sag(arm, q, 1.0);
  EXPECT_LT(sag, 0.05e-3);
  // The motors are solved: a commanded move is followed.
  const Eigen::VectorXd moved = q + Eigen::VectorXd::Constant(arm.num_joints(), 0.05);
  for (int k = 0; k < 100; ++k) {
    arm.set_command(moved);
    arm.step_servo_tick();
  }
  EXPECT_LT((arm.joint_positions() - moved).cwiseAbs().maxCoeff(), 1e-4);

  // Negative control: without colliders Bullet skips the motors and the arm falls.
  ArmParams trap = config_for(robot_);
  trap.link_colliders = false;
  BulletArm falling = make(trap);
  const double drop = hold_and_measure_sag(falling, q, 1.0);
  report(key("tool_drop_without_colliders_mm"), drop * 1e3, "mm");
  EXPECT_GT(drop, 0.05);
}

// --- determinism ---

TEST_P(ArmTest, IdenticalRunsAreBitIdentical) {
  auto run = [this] {
    BulletArm arm = make();
    arm.reset(robot_.poses[1]);
    std::vector<double> trace;
    const int n = arm.num_joints();
    for (int k = 0; k < 500; ++k) {
      const double t = k * arm.servo_dt();
      Eigen::VectorXd q = robot_.poses[1];
      for (int i = 0; i < n; ++i) q[i] += 0.3 * std::sin(2.0 * kPi * 0.7 * t + i) + 0.1 * t;
      arm.set_command(q);
      arm.step_servo_tick();
      const Eigen::VectorXd p = arm.joint_positions(), v = arm.joint_velocities();
      trace.insert(trace.end(), p.data(), p.data() + n);
      trace.insert(trace.end(), v.data(), v.data() + n);
      const Eigen::Vector3d tool = arm.tip_pose().translation();
      trace.insert(trace.end(), tool.data(), tool.data() + 3);
    }
    return trace;
  };
  const std::vector<double> a = run(), b = run();
  ASSERT_EQ(a.size(), b.size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::memcmp(&a[i], &b[i], sizeof(double)) != 0) ++differing;
  EXPECT_EQ(differing, 0u);
}

INSTANTIATE_TEST_SUITE_P(Robots, ArmTest, ::testing::Values(&small_arm, &project_arm),
                         [](const ::testing::TestParamInfo<std::function<Robot()>>& param_info) {
                           return std::string(param_info.index == 0 ? "SmallArm" : "Er10lC10");
                         });

}  // namespace

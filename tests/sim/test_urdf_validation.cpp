// Every number the simulator reads from a URDF is validated (validate_urdf),
// by the kinematic chain and by the Bullet arm alike, with the file, the link
// or joint and the value in the message. urdfdom itself refuses "nan" in
// most places but not in <inertial>: there it logs, zeroes the inertial and
// carries on, and a NaN mass used to run as Bullet's minimum link mass.
#include <gtest/gtest.h>
#include <urdf_model/model.h>
#include <urdf_parser/urdf_parser.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <string>
#include <unistd.h>
#include <vector>

#include "rectify_sim/bullet_arm.hpp"
#include "rectify_control/kinematics.hpp"

using rectify::control::Chain;
using rectify::sim::ArmParams;
using rectify::sim::BulletArm;

namespace {

// Two revolute joints; {MASS}, {IXX} ... are replaced per test.
const char* const kArm = R"(<?xml version="1.0"?>
<robot name="two">
  <link name="base">
    <inertial><mass value="5"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <link name="upper">
    <inertial><origin xyz="0 0 0.2" rpy="0 0 0"/><mass value="{MASS}"/>
      <inertia ixx="{IXX}" ixy="{IXY}" ixz="{IXZ}" iyy="{IYY}" iyz="{IYZ}" izz="{IZZ}"/></inertial>
  </link>
  <link name="tip">
    <inertial><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="{AXIS}"/>
    <limit lower="{LOWER}" upper="{UPPER}" effort="{EFFORT}" velocity="{VELOCITY}"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="tip"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/>
  </joint>
</robot>)";

std::string arm(std::vector<std::pair<std::string, std::string>> changes = {}) {
  const std::vector<std::pair<std::string, std::string>> defaults{
      {"MASS", "2"},   {"IXX", "0.03"},   {"IXY", "0"},      {"IXZ", "0"},     {"IYY", "0.03"},   {"IYZ", "0"},
      {"IZZ", "0.01"}, {"AXIS", "0 1 0"}, {"LOWER", "-1.5"}, {"UPPER", "1.5"}, {"EFFORT", "100"}, {"VELOCITY", "2"}};
  std::string xml = kArm;
  for (const auto& [key, value] : defaults) {
    std::string v = value;
    for (const auto& [k, changed] : changes)
      if (k == key) v = changed;
    const std::string tag = "{" + key + "}";
    for (auto at = xml.find(tag); at != std::string::npos; at = xml.find(tag)) xml.replace(at, tag.size(), v);
  }
  return xml;
}

ArmParams config() {
  ArmParams c;
  c.base_link = "base";
  c.tool_link = "tip";
  return c;
}

void expect_error_naming(const std::function<void()>& fn, const std::vector<std::string>& names) {
  try {
    fn();
    ADD_FAILURE() << "accepted";
  } catch (const std::runtime_error& e) {
    for (const auto& name : names)
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << "'" << e.what() << "' does not name " << name;
  }
}

// Both readers of a URDF refuse the text, naming each of `names`.
void expect_both_refuse(const std::string& xml, const std::vector<std::string>& names) {
  SCOPED_TRACE(names.empty() ? "" : names.front());
  expect_error_naming([&] { Chain::from_urdf_string(xml, "base", "tip"); }, names);
  expect_error_naming([&] { BulletArm::from_urdf_string(xml, config()); }, names);
}

std::string write_temp(const std::string& text) {
  char name[] = "/tmp/rectify_urdf_XXXXXX";
  const int fd = mkstemp(name);
  if (fd < 0) throw std::runtime_error("mkstemp failed");
  close(fd);
  std::ofstream(name) << text;
  return name;
}

}  // namespace

TEST(UrdfValidation, TheArmAndTheProjectUrdfPass) {
  EXPECT_NO_THROW(Chain::from_urdf_string(arm(), "base", "tip"));
  EXPECT_NO_THROW(BulletArm::from_urdf_string(arm(), config()));
  const std::string project = std::string(RECTIFY_SOURCE_DIR) + "/urdf/er10l_c10.urdf";
  EXPECT_NO_THROW(Chain::from_urdf_file(project, "base_link", "tcp"));
  ArmParams c;
  c.tool_link = "tcp";
  EXPECT_NO_THROW(BulletArm::from_urdf_file(project, c));
}

TEST(UrdfValidation, LinkMassesMustBeFiniteAndPositive) {
  // urdfdom reads mass="nan" (and "inf") as an all-zero inertial.
  expect_both_refuse(arm({{"MASS", "nan"}}), {"link 'upper'", "mass", "got 0"});
  expect_both_refuse(arm({{"MASS", "inf"}}), {"link 'upper'", "mass", "got 0"});
  expect_both_refuse(arm({{"MASS", "-2"}}), {"link 'upper'", "mass", "got -2"});
  expect_both_refuse(arm({{"MASS", "0"}}), {"link 'upper'", "mass", "got 0"});
}

TEST(UrdfValidation, InertiasMustBePhysical) {
  expect_both_refuse(arm({{"IXX", "nan"}}), {"link 'upper'", "ixx", "got 0"});
  expect_both_refuse(arm({{"IYY", "-0.03"}}), {"link 'upper'", "iyy", "got -0.03"});
  expect_both_refuse(arm({{"IZZ", "0"}}), {"link 'upper'", "izz", "got 0"});
  // Ixx > Iyy + Izz: no rigid body has these moments.
  expect_both_refuse(arm({{"IXX", "0.1"}}), {"link 'upper'", "ixx", "sum of the other two", "got 0.1"});
  // Each diagonal moment fine, the tensor indefinite.
  expect_both_refuse(
      arm({{"IXX", "0.03"}, {"IYY", "0.03"}, {"IZZ", "0.03"}, {"IXY", "0.028"}, {"IXZ", "0.028"}, {"IYZ", "-0.028"}}),
      {"link 'upper'", "positive definite"});
}

TEST(UrdfValidation, JointLimitsAndAxesMustBeUsable) {
  // The Bullet arm used to take lower > upper as "no limit at all".
  expect_both_refuse(arm({{"LOWER", "1"}, {"UPPER", "-1"}}), {"joint 'shoulder'", "lower limit", "got 1"});
  expect_both_refuse(arm({{"EFFORT", "-100"}}), {"joint 'shoulder'", "effort", "got -100"});
  expect_both_refuse(arm({{"VELOCITY", "-2"}}), {"joint 'shoulder'", "velocity", "got -2"});
  expect_both_refuse(arm({{"AXIS", "0 0 0"}}), {"joint 'shoulder'", "axis", "got 0"});
  // Zero still means "not given" for velocity and effort, as URDF exporters write it.
  EXPECT_NO_THROW(BulletArm::from_urdf_string(arm({{"VELOCITY", "0"}, {"EFFORT", "0"}}), config()));
}

// urdfdom refuses NaN origins in text; a model built or changed in code is checked all the same.
TEST(UrdfValidation, NonFiniteNumbersInAModelAreNamed) {
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(arm());
  ASSERT_TRUE(model);
  model->joints_.at("elbow")->parent_to_joint_origin_transform.position.y = NAN;
  expect_error_naming([&] { (void)Chain(*model, "base", "tip"); }, {"robot 'two'", "joint 'elbow'", "origin", "nan"});
  expect_error_naming([&] { (void)BulletArm(*model, config()); }, {"joint 'elbow'", "origin", "nan"});
  model->joints_.at("elbow")->parent_to_joint_origin_transform.position.y = 0.0;
  model->links_.at("tip")->inertial->origin.position.z = INFINITY;
  expect_error_naming([&] { (void)BulletArm(*model, config()); }, {"link 'tip'", "inertial origin", "inf"});
  model->links_.at("tip")->inertial->origin.position.z = 0.0;
  model->joints_.at("shoulder")->limits->upper = INFINITY;
  expect_error_naming([&] { (void)Chain(*model, "base", "tip"); }, {"joint 'shoulder'", "upper limit", "inf"});
  model->joints_.at("shoulder")->limits->upper = 1.5;
  model->joints_.at("shoulder")->axis.x = NAN;
  expect_error_naming([&] { (void)BulletArm(*model, config()); }, {"joint 'shoulder'", "axis", "nan"});
}

TEST(UrdfValidation, ErrorsFromAFileNameTheFile) {
  const std::string path = write_temp(arm({{"MASS", "nan"}}));
  expect_error_naming([&] { Chain::from_urdf_file(path, "base", "tip"); }, {path, "link 'upper'", "mass"});
  expect_error_naming([&] { BulletArm::from_urdf_file(path, config()); }, {path, "link 'upper'", "mass"});
  std::remove(path.c_str());
}

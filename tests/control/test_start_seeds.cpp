// The start configuration of a program (choose_start, start_seeds,
// limit_margin in rectify_control/program.hpp) on arms other than the
// project's ER10L-C10: two 7-joint arms written here as URDF text, a seam
// start they reach but the ER10L-style weld_seed alone does not, and a pose
// out of reach; and on the ER10L, the same start joints as weld_seed alone.
// Also, on a 7-joint arm, librectify's joint correction has no component in
// the Jacobian's null space (docs/method.md, section 7).
#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>
#include <string>

#include "rectify_control/controller_core.hpp"
#include "rectify_control/kinematics.hpp"
#include "rectify_control/program.hpp"
#include "rectify_control/settings.hpp"

namespace rc = rectify::control;

namespace {

// A Franka-Emika-Panda-like arm: 7 revolute joints with the published
// kinematics and limits (J4 and J6 have no zero inside their limits), no
// meshes or masses, and a tool point 0.2 m in front of the flange.
const char* const kPandaLike = R"(<?xml version="1.0"?>
<robot name="panda_like">
  <link name="base_link"/>
  <link name="link1"/> <link name="link2"/> <link name="link3"/> <link name="link4"/>
  <link name="link5"/> <link name="link6"/> <link name="link7"/> <link name="tcp"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/> <child link="link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/> <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/> <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/> <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/> <child link="link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/> <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/> <child link="link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/> <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/> <child link="link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/> <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/> <child link="link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/> <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <joint name="joint7" type="revolute">
    <parent link="link6"/> <child link="link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/> <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="link7-tcp" type="fixed">
    <parent link="link7"/> <child link="tcp"/>
    <origin xyz="0 0 0.307" rpy="0 0 -0.7853981633974483"/>
  </joint>
</robot>
)";

// A KUKA-LBR-iiwa-14-like arm: 7 revolute joints, axes z y z y z y z at
// q = 0 (standing straight up), the published link lengths and limits
// (+-170, +-120, +-170, +-120, +-170, +-120, +-175 deg), a tool point 0.2 m
// in front of the flange.
const char* const kIiwaLike = R"(<?xml version="1.0"?>
<robot name="iiwa_like">
  <link name="base_link"/>
  <link name="link1"/> <link name="link2"/> <link name="link3"/> <link name="link4"/>
  <link name="link5"/> <link name="link6"/> <link name="link7"/> <link name="tcp"/>
  <joint name="a1" type="revolute">
    <parent link="base_link"/> <child link="link1"/>
    <origin xyz="0 0 0.1575"/> <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="320" velocity="1.4835"/>
  </joint>
  <joint name="a2" type="revolute">
    <parent link="link1"/> <child link="link2"/>
    <origin xyz="0 0 0.2025"/> <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="320" velocity="1.4835"/>
  </joint>
  <joint name="a3" type="revolute">
    <parent link="link2"/> <child link="link3"/>
    <origin xyz="0 0 0.2045"/> <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="176" velocity="1.7453"/>
  </joint>
  <joint name="a4" type="revolute">
    <parent link="link3"/> <child link="link4"/>
    <origin xyz="0 0 0.2155"/> <axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="176" velocity="1.3090"/>
  </joint>
  <joint name="a5" type="revolute">
    <parent link="link4"/> <child link="link5"/>
    <origin xyz="0 0 0.1845"/> <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="110" velocity="2.2689"/>
  </joint>
  <joint name="a6" type="revolute">
    <parent link="link5"/> <child link="link6"/>
    <origin xyz="0 0 0.2155"/> <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="40" velocity="2.3562"/>
  </joint>
  <joint name="a7" type="revolute">
    <parent link="link6"/> <child link="link7"/>
    <origin xyz="0 0 0.081"/> <axis xyz="0 0 1"/>
    <limit lower="-3.0543" upper="3.0543" effort="40" velocity="2.3562"/>
  </joint>
  <joint name="link7-tcp" type="fixed">
    <parent link="link7"/> <child link="tcp"/>
    <origin xyz="0 0 0.245"/>
  </joint>
</robot>
)";

constexpr double kServoHz = 250.0;

const rc::Chain& panda() {
  static const rc::Chain c = rc::Chain::from_urdf_string(kPandaLike, "base_link", "tcp");
  return c;
}

const rc::Chain& iiwa() {
  static const rc::Chain c = rc::Chain::from_urdf_string(kIiwaLike, "base_link", "tcp");
  return c;
}

const rc::Chain& er10l() {
  static const rc::Chain c =
      rc::Chain::from_urdf_file(std::string(RECTIFY_SOURCE_DIR) + "/urdf/er10l_c10.urdf", "base_link", "tcp");
  return c;
}

// A 0.3 m line along +y on a plate at height z, in front of the arm.
rc::SeamSettings seam_at(double x, double y, double z) {
  rc::SeamSettings s;
  s.start = {x, y, z};
  s.length_m = 0.3;
  return s;
}

rc::ProgramSettings program() {
  rc::ProgramSettings p;  // D2 = -8 mm, 5 mm/s
  p.speed_m_s = 0.05;     // a short program: 6 s
  p.lead_in_s = 0.1;
  p.lead_out_s = 0.1;
  return p;
}

rc::IkOptions start_options() {
  rc::IkOptions opt;
  opt.max_iterations = 500;  // as ProgramPlayer
  return opt;
}

Eigen::Isometry3d start_pose(const rc::SeamSettings& seam) {
  return rc::path_pose(rc::build_taught_path(seam, program()), 0.0);
}

double rotation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return rc::rotation_log(a.linear().transpose() * b.linear()).norm();
}

bool within_limits(const rc::Chain& c, const Eigen::VectorXd& q) {
  return (q.array() >= c.lower().array()).all() && (q.array() <= c.upper().array()).all();
}

struct Case {
  const char* name;
  const rc::Chain& (*chain)();
  rc::SeamSettings seam;
};

// Seam starts a 7-joint arm reaches, where weld_seed's IK does not converge.
const Case kCases[] = {
    {"panda_like", panda, seam_at(0.5, -0.15, 0.1)},
    {"iiwa_like", iiwa, seam_at(0.6, -0.15, 0.1)},
};

}  // namespace

// The seeds: weld_seed first, the same list on every call, at most
// kMaxStartSeeds, no two alike, every one within the limits.
TEST(StartSeeds, DeterministicBoundedWithinLimits) {
  for (const rc::Chain* c : {&panda(), &iiwa(), &er10l()}) {
    const Eigen::Vector3d target(0.5, -0.15, 0.1);
    const auto seeds = rc::start_seeds(*c, target);
    EXPECT_EQ(seeds, rc::start_seeds(*c, target)) << c->robot_name();
    EXPECT_EQ(seeds.size(), rc::kMaxStartSeeds) << c->robot_name();
    EXPECT_EQ(seeds.front(), rc::weld_seed(*c, target)) << c->robot_name();
    for (size_t k = 0; k < seeds.size(); ++k) {
      ASSERT_EQ(seeds[k].size(), c->dof());
      EXPECT_TRUE(within_limits(*c, seeds[k]) || k == 0) << c->robot_name() << " seed " << k;
      for (size_t i = 0; i < k; ++i) EXPECT_NE(seeds[i], seeds[k]) << c->robot_name() << " seeds " << i << ", " << k;
    }
  }
}

// limit_margin: 0.5 in the middle of every range, 0 on a limit, < 0 outside.
TEST(StartSeeds, LimitMargin) {
  const rc::Chain& c = panda();
  const Eigen::VectorXd middle = 0.5 * (c.lower() + c.upper());
  EXPECT_DOUBLE_EQ(rc::limit_margin(c, middle), 0.5);
  Eigen::VectorXd q = middle;
  q[3] = c.upper()[3];
  EXPECT_EQ(rc::limit_margin(c, q), 0.0);
  q[3] = c.lower()[3] + 0.1 * (c.upper()[3] - c.lower()[3]);
  EXPECT_NEAR(rc::limit_margin(c, q), 0.1, 1e-12);
  q[3] = c.upper()[3] + 0.3;
  EXPECT_LT(rc::limit_margin(c, q), 0.0);
}

// A 7-joint arm at a reachable seam start that weld_seed's IK misses: a
// start is found, it reaches the pose within the limits, and of all the
// seeds' converged solutions it is the one farthest from the limits.
TEST(StartSeeds, SevenJointArmFindsAStartFarthestFromTheLimits) {
  for (const Case& k : kCases) {
    const rc::Chain& c = k.chain();
    ASSERT_EQ(c.dof(), 7);
    EXPECT_EQ(c.robot_name(), k.name);
    const Eigen::Isometry3d start = start_pose(k.seam);
    // What ProgramPlayer did before there were other seeds.
    EXPECT_FALSE(c.inverse(start, rc::weld_seed(c, start.translation()), start_options()).success) << k.name;

    const rc::StartConfiguration chosen = rc::choose_start(c, start, start_options());
    EXPECT_GT(chosen.seed, 0) << k.name;
    EXPECT_EQ(chosen.seeds_tried, static_cast<int>(rc::kMaxStartSeeds)) << k.name;
    ASSERT_EQ(chosen.q.size(), 7);
    EXPECT_LT((c.forward(chosen.q).translation() - start.translation()).norm(), 1e-9) << k.name;
    EXPECT_LT(rotation_error(c.forward(chosen.q), start), 1e-9) << k.name;
    EXPECT_TRUE(within_limits(c, chosen.q)) << k.name;
    EXPECT_EQ(chosen.limit_margin, rc::limit_margin(c, chosen.q));
    EXPECT_GT(chosen.limit_margin, 0.1) << k.name;  // well inside every range

    const auto seeds = rc::start_seeds(c, start.translation());
    int converged = 0;
    for (size_t s = 0; s < seeds.size(); ++s) {
      const rc::IkResult ik = c.inverse(start, seeds[s], start_options());
      if (!ik.success) continue;
      ++converged;
      EXPECT_LE(rc::limit_margin(c, ik.q), chosen.limit_margin) << k.name << " seed " << s;
    }
    EXPECT_GT(converged, 1) << k.name;  // a choice was made
    EXPECT_EQ(c.inverse(start, seeds[chosen.seed], start_options()).q, chosen.q) << k.name;
  }
}

// The whole program on a 7-joint arm: ProgramPlayer starts at the chosen
// joints and plays the path to its end, each tick's FK on the path, no jump.
TEST(StartSeeds, SevenJointArmPlaysTheProgram) {
  for (const Case& k : kCases) {
    const rc::Chain& c = k.chain();
    rc::ProgramPlayer player(c, k.seam, program(), kServoHz);
    EXPECT_EQ(player.start_joints(), rc::choose_start(c, start_pose(k.seam), start_options()).q) << k.name;
    Eigen::VectorXd previous = player.start_joints();
    for (int64_t t = 0; t < player.ticks(); t += 10) {
      const Eigen::VectorXd q = player.joints_at_tick(t);
      const Eigen::Isometry3d want = player.pose_at_tick(t);
      ASSERT_LT((c.forward(q).translation() - want.translation()).norm(), 1e-8) << k.name << " tick " << t;
      ASSERT_LT(rotation_error(c.forward(q), want), 1e-8) << k.name << " tick " << t;
      ASSERT_TRUE(within_limits(c, q)) << k.name << " tick " << t;
      EXPECT_LT((q - previous).cwiseAbs().maxCoeff(), 0.05) << k.name << " tick " << t;
      previous = q;
    }
    EXPECT_LT(player.worst_ik_error_m(), 1e-8) << k.name;
  }
}

// A start out of reach (5 m away): refused, and the message names the arm
// (URDF name, chain, joint count), the pose, the seeds tried and the residual.
TEST(StartSeeds, UnreachableStartNamesTheArmAndThePose) {
  const rc::SeamSettings far = seam_at(5.0, 0.0, 0.1);
  try {
    rc::ProgramPlayer player(panda(), far, program(), kServoHz);
    FAIL() << "a start 5 m away was accepted";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    for (const char* part : {"start pose at (5, 0, 0.1) m", "orientation quaternion (w, x, y, z) (", "arm 'panda_like'",
                             "(base_link -> tcp, 7 joints)", "none of 16 IK seeds converged", "best residual 4.0"}) {
      EXPECT_NE(what.find(part), std::string::npos) << "missing \"" << part << "\" in: " << what;
    }
  }
  // The orientation in the message is the pose's: tool z down, x along the seam (+y).
  const Eigen::Quaterniond r(start_pose(far).linear());
  EXPECT_NEAR(std::fabs(r.w()), 0.0, 1e-12);
  EXPECT_THROW(rc::choose_start(iiwa(), start_pose(far), start_options()), std::runtime_error);
}

// The ER10L-C10: weld_seed converges at the paper's seam start (and on this
// test's short seam), so the start joints are weld_seed's IK, bit for bit,
// from one IK run.
TEST(StartSeeds, Er10lKeepsTheWeldSeedStart) {
  rc::SeamSettings short_seam;  // the paper's line, 40 mm of it
  short_seam.length_m = 0.04;
  for (const rc::SeamSettings& seam : {rc::SeamSettings{}, short_seam}) {
    for (const rc::ProgramSettings& prog : {rc::ProgramSettings{}, program()}) {
      const Eigen::Isometry3d start = rc::path_pose(rc::build_taught_path(seam, prog), 0.0);
      const rc::IkResult old = er10l().inverse(start, rc::weld_seed(er10l(), start.translation()), start_options());
      ASSERT_TRUE(old.success);
      const rc::ProgramPlayer player(er10l(), seam, prog, kServoHz);
      EXPECT_EQ(player.start_joints(), old.q);
      const rc::StartConfiguration chosen = rc::choose_start(er10l(), start, start_options());
      EXPECT_EQ(chosen.seed, 0);
      EXPECT_EQ(chosen.seeds_tried, 1);
      EXPECT_EQ(chosen.q, old.q);
      EXPECT_GT(chosen.limit_margin, 0.0);
    }
  }
}

// A 7-joint arm tracking a seam 1 mm to the side and 0.5 mm deeper than its
// (still) programmed tool point, the robot following every command: the
// correction librectify makes is minimum-norm, so it has no component along
// the null space of the Jacobian it was computed with (J at the programmed
// joints), on every step no joint limit or motion bound reshaped it; the
// arm's self-motion is the program's alone. The tool reaches the seam.
TEST(StartSeeds, SevenJointCorrectionHasNoNullSpaceComponent) {
  const rc::Chain& c = panda();
  const Eigen::VectorXd q0 = rc::choose_start(c, start_pose(kCases[0].seam), start_options()).q;
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(c.jacobian(q0, rc::Frame::Tool), Eigen::ComputeFullV);
  ASSERT_GT(svd.singularValues()[5], 1e-3);  // rank 6: a one-dimensional null space
  const Eigen::VectorXd null = svd.matrixV().col(6);
  ASSERT_LT((c.jacobian(q0, rc::Frame::Tool) * null).norm(), 1e-12);

  const rc::ControllerSettings settings;
  const rc::LaserSensorParams sensor;
  const rc::RobotSettings robot;
  rc::ControllerCore core(settings, sensor, robot, c);
  const Eigen::Vector3d seam_world = c.forward(q0) * Eigen::Vector3d(0.002, 0.001, 0.0005);
  const int64_t period_us = std::llround(1e6 / robot.servo_rate_hz);
  constexpr uint32_t kReshaped =
      RECTIFY_LIMIT_JOINT_BOUND | RECTIFY_LIMIT_JOINT_RATE | RECTIFY_LIMIT_JOINT_POSITION | RECTIFY_LIMIT_COMMAND_STEP;
  Eigen::VectorXd q = q0;
  int checked = 0;
  for (int64_t tick = 0, seq = 0; tick < 1250; ++tick) {
    if (tick % 10 == 0) {
      const Eigen::Vector3d e = c.forward(q).inverse() * seam_world;
      const double offset[6] = {e.x(), e.y(), e.z(), 0, 0, 0};
      ASSERT_EQ(core.on_seam(tick * period_us, seq++, RECTIFY_AXIS_Y | RECTIFY_AXIS_Z, offset), RECTIFY_OK);
    }
    const rc::CommandSample& s = core.step(tick, tick * period_us, q0, q);
    ASSERT_EQ(s.error, RECTIFY_OK) << tick;
    q = s.commanded;
    const double size = s.correction.norm();
    if ((s.out.limits & kReshaped) != 0u || size == 0.0) continue;
    EXPECT_LE(std::fabs(null.dot(s.correction)), 1e-9 * size) << "tick " << tick;
    ++checked;
  }
  EXPECT_GT(checked, 1000);
  const Eigen::Vector3d moved = c.forward(q0).inverse() * c.forward(q).translation();
  EXPECT_NEAR(moved.y(), 0.001, 1e-6);
  EXPECT_NEAR(moved.z(), 0.0005, 1e-6);
}

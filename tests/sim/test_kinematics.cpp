// URDF kinematics (rectify::control::Chain) and the ER10L-C10 description.
#include "rectify_control/kinematics.hpp"

#include <gtest/gtest.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <sys/wait.h>

#if defined(__SANITIZE_ADDRESS__)
#define KIN_TEST_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(memory_sanitizer)
#define KIN_TEST_UNDER_ASAN 1
#endif
#endif

// Counting malloc for the allocation-free test. Eigen allocates with
// std::malloc, not operator new, so malloc itself is interposed; the
// sanitizers own malloc, so there their allocation hook counts instead
// (every allocation: malloc, calloc, realloc, operator new).
#ifdef KIN_TEST_UNDER_ASAN
#include <sanitizer/allocator_interface.h>
namespace {
long g_malloc_calls = 0;
void count_allocation(const volatile void*, std::size_t) { ++g_malloc_calls; }
void ignore_free(const volatile void*) {}
const int g_allocation_hook = __sanitizer_install_malloc_and_free_hooks(count_allocation, ignore_free);
}  // namespace
#else
namespace {
long g_malloc_calls = 0;
}
extern "C" void* __libc_malloc(std::size_t size) noexcept;
extern "C" void* malloc(std::size_t size) noexcept {
  ++g_malloc_calls;
  return __libc_malloc(size);
}
#endif

namespace {

using rectify::control::Chain;
using rectify::control::Frame;
using rectify::control::IkOptions;
using rectify::control::IkResult;
using rectify::control::Jacobian;
using rectify::control::MountedSensor;
using rectify::control::rotation_log;

const std::string kUrdfPath = std::string(RECTIFY_SOURCE_DIR) + "/urdf/er10l_c10.urdf";
constexpr double kPi = 3.14159265358979323846;
double deg(double degrees) { return degrees * kPi / 180.0; }

const Chain& er10l_tcp() {
  static const Chain chain = Chain::from_urdf_file(kUrdfPath, "base_link", "tcp");
  return chain;
}

Eigen::VectorXd random_within_limits(const Chain& chain, std::mt19937& rng, double margin = 0.0) {
  Eigen::VectorXd q(chain.dof());
  for (int i = 0; i < chain.dof(); ++i) {
    const double lo = std::isfinite(chain.lower()(i)) ? chain.lower()(i) + margin : -kPi;
    const double hi = std::isfinite(chain.upper()(i)) ? chain.upper()(i) - margin : kPi;
    q(i) = std::uniform_real_distribution<double>(lo, hi)(rng);
  }
  return q;
}

// Central finite differences of a pose function, in the base or in the
// (moving) tip frame; angular part from the log of the rotation difference.
Jacobian finite_difference_jacobian(const std::function<Eigen::Isometry3d(const Eigen::VectorXd&)>& pose_of,
                                    const Eigen::VectorXd& q, Frame frame, double step) {
  const Eigen::Isometry3d at = pose_of(q);
  Jacobian jac(6, q.size());
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    Eigen::VectorXd plus = q, minus = q;
    plus(j) += step;
    minus(j) -= step;
    const Eigen::Isometry3d a = pose_of(plus), b = pose_of(minus);
    const Eigen::Vector3d linear = (a.translation() - b.translation()) / (2.0 * step);
    if (frame == Frame::Base) {
      jac.col(j).head<3>() = linear;
      jac.col(j).tail<3>() = rotation_log(a.linear() * b.linear().transpose()) / (2.0 * step);
    } else {
      jac.col(j).head<3>() = at.linear().transpose() * linear;
      jac.col(j).tail<3>() = rotation_log(b.linear().transpose() * a.linear()) / (2.0 * step);
    }
  }
  return jac;
}

double smallest_singular_value(const Jacobian& jac) {
  return Eigen::JacobiSVD<Eigen::MatrixXd>(jac).singularValues().minCoeff();
}

template <typename Fn>
void expect_runtime_error_naming(Fn&& fn, const std::vector<std::string>& names) {
  try {
    fn();
    ADD_FAILURE() << "no exception thrown";
  } catch (const std::runtime_error& error) {
    for (const std::string& name : names) {
      EXPECT_NE(std::string(error.what()).find(name), std::string::npos)
          << "message '" << error.what() << "' does not name '" << name << "'";
    }
  }
}

// A small test robot: continuous, prismatic, fixed and revolute joints.
std::string mixed_urdf() {
  return R"(<?xml version="1.0"?>
<robot name="mixed">
  <link name="base"/>
  <link name="a"/>
  <link name="b"/>
  <link name="c"/>
  <link name="d"/>
  <link name="side"/>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="5" velocity="3"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="a"/><child link="b"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="2 0 0"/>
    <limit lower="-0.2" upper="0.3" effort="100" velocity="0.5"/>
  </joint>
  <joint name="bracket" type="fixed">
    <parent link="b"/><child link="c"/>
    <origin xyz="0 0.2 0" rpy="0.3 0 0"/>
  </joint>
  <joint name="bend" type="revolute">
    <parent link="c"/><child link="d"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="0"/>
  </joint>
  <joint name="side_joint" type="fixed">
    <parent link="a"/><child link="side"/>
  </joint>
</robot>)";
}

// ---------------------------------------------------------------------------
// The ER10L-C10 description

TEST(Er10lUrdf, PassesCheckUrdf) {
  if (std::system("command -v check_urdf > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "check_urdf (liburdfdom-tools) not installed";
  }
  FILE* pipe = popen(("check_urdf '" + kUrdfPath + "' 2>&1").c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  std::array<char, 256> buffer{};
  while (std::fgets(buffer.data(), static_cast<int>(buffer.size()), pipe)) output += buffer.data();
  const int status = pclose(pipe);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << output;
  EXPECT_NE(output.find("Successfully Parsed"), std::string::npos) << output;
  EXPECT_NE(output.find("root Link: base_link"), std::string::npos) << output;
}

TEST(Er10lUrdf, EveryLinkHasPhysicalInertiaAndSimpleCollision) {
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDFFile(kUrdfPath);
  ASSERT_TRUE(model);
  std::vector<urdf::LinkSharedPtr> links;
  model->getLinks(links);
  ASSERT_EQ(links.size(), 10u);  // base_link, link_1..6, tool0, sensor_tool, tcp
  for (const urdf::LinkSharedPtr& link : links) {
    SCOPED_TRACE(link->name);
    ASSERT_TRUE(link->inertial);
    EXPECT_GT(link->inertial->mass, 0.0);
    const urdf::Inertial& in = *link->inertial;
    Eigen::Matrix3d inertia;
    inertia << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    const Eigen::Vector3d principal = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(inertia).eigenvalues();
    EXPECT_GT(principal.minCoeff(), 0.0);                                // positive definite
    EXPECT_GE(principal(0) + principal(1), principal(2) * (1 - 1e-12));  // triangle inequality
    ASSERT_TRUE(link->collision);
    ASSERT_TRUE(link->collision->geometry);
    const int type = link->collision->geometry->type;
    EXPECT_TRUE(type == urdf::Geometry::BOX || type == urdf::Geometry::CYLINDER);
  }
  // Masses of the URDF's estimate (docs/method.md section 12); the tool
  // (torch + sensor) about 3 kg in all.
  const std::array<std::pair<const char*, double>, 6> table{
      {{"link_1", 54.5}, {"link_2", 11.1}, {"link_3", 25.0}, {"link_4", 10.8}, {"link_5", 4.5}, {"link_6", 0.3}}};
  for (const auto& [name, mass] : table) EXPECT_DOUBLE_EQ(model->getLink(name)->inertial->mass, mass) << name;
  const double tool_mass = model->getLink("tool0")->inertial->mass + model->getLink("sensor_tool")->inertial->mass +
                           model->getLink("tcp")->inertial->mass;
  EXPECT_NEAR(tool_mass, 3.0, 1e-12);
}

TEST(Er10lChain, JointsLimitsAndSpeedsFollowTheTable) {
  const Chain& chain = er10l_tcp();
  ASSERT_EQ(chain.dof(), 6);
  EXPECT_EQ(chain.joint_names(),
            (std::vector<std::string>{"joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6"}));
  const std::array<double, 6> lower{-170, -160, -85, -190, -130, -360};
  const std::array<double, 6> upper{170, 90, 175, 190, 130, 360};
  const std::array<double, 6> speed{195, 185, 205, 390, 355, 475};
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(chain.lower()(i), deg(lower[i]), 1e-6) << i;  // URDF holds 6 decimals
    EXPECT_NEAR(chain.upper()(i), deg(upper[i]), 1e-6) << i;
    EXPECT_NEAR(chain.velocity_limit()(i), deg(speed[i]), 1e-4) << i;
  }
}

TEST(Er10lChain, ZeroPoseToolPositionsAreSumsOfTableOffsets) {
  // tool0: x = 0.180 + 0.640 + 0.116, z = 0.430 + 0.580 + 0.160; tcp 0.150 further along
  // tool0 z, which the flange rotation (rpy 0 pi/2 0) points along base +x.
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(6);
  const Eigen::Isometry3d tcp = er10l_tcp().forward(zero);
  EXPECT_LT((tcp.translation() - Eigen::Vector3d(1.086, 0.0, 1.170)).norm(), 1e-12);
  const Eigen::Isometry3d tool0 = Chain::from_urdf_file(kUrdfPath, "base_link", "tool0").forward(zero);
  EXPECT_LT((tool0.translation() - Eigen::Vector3d(0.936, 0.0, 1.170)).norm(), 1e-12);
  Eigen::Matrix3d flange;  // R_y(pi/2)
  flange << 0, 0, 1, 0, 1, 0, -1, 0, 0;
  EXPECT_LT((tool0.linear() - flange).norm(), 1e-12);
  EXPECT_LT((tcp.linear() - flange).norm(), 1e-12);
}

TEST(Er10lChain, SubchainsComposeToTheFullChain) {
  const Chain arm = Chain::from_urdf_file(kUrdfPath, "base_link", "link_3");
  const Chain wrist = Chain::from_urdf_file(kUrdfPath, "link_3", "tool0");
  const Chain tool = Chain::from_urdf_file(kUrdfPath, "tool0", "tcp");  // no joints: a fixed transform
  ASSERT_EQ(arm.dof(), 3);
  ASSERT_EQ(wrist.dof(), 3);
  ASSERT_EQ(tool.dof(), 0);
  EXPECT_LT((tool.forward(Eigen::VectorXd(0)).translation() - Eigen::Vector3d(0, 0, 0.15)).norm(), 1e-15);
  std::mt19937 rng(7);
  for (int k = 0; k < 20; ++k) {
    const Eigen::VectorXd q = random_within_limits(er10l_tcp(), rng);
    const Eigen::Isometry3d composed =
        arm.forward(q.head(3)) * wrist.forward(q.tail(3)) * tool.forward(Eigen::VectorXd(0));
    EXPECT_LT((composed.matrix() - er10l_tcp().forward(q).matrix()).norm(), 1e-12);
  }
}

TEST(Er10lChain, JacobianMatchesCentralFiniteDifferencesInBothFrames) {
  // h = 1e-6: truncation error ~h^2, rounding ~1e-16/h, both far below the tolerance.
  constexpr double kStep = 1e-6;
  constexpr double kTolerance = 1e-7;
  const Chain& chain = er10l_tcp();
  const auto pose_of = [&](const Eigen::VectorXd& q) { return chain.forward(q); };
  std::mt19937 rng(20240611);
  double worst[2] = {0.0, 0.0};
  for (int sample = 0; sample < 250; ++sample) {
    const Eigen::VectorXd q = random_within_limits(chain, rng);
    for (const Frame frame : {Frame::Base, Frame::Tool}) {
      const Jacobian analytic = chain.jacobian(q, frame);
      const Jacobian numeric = finite_difference_jacobian(pose_of, q, frame, kStep);
      const double error = (analytic - numeric).cwiseAbs().maxCoeff();
      worst[frame == Frame::Tool] = std::max(worst[frame == Frame::Tool], error);
      ASSERT_LT(error, kTolerance) << "sample " << sample << " q = " << q.transpose();
    }
    // The two frames differ exactly by the tip rotation.
    const Eigen::Matrix3d rotation = chain.forward(q).linear();
    const Jacobian base = chain.jacobian(q, Frame::Base);
    const Jacobian tool = chain.jacobian(q, Frame::Tool);
    EXPECT_LT((rotation.transpose() * base.topRows<3>() - tool.topRows<3>()).norm(), 1e-13);
    EXPECT_LT((rotation.transpose() * base.bottomRows<3>() - tool.bottomRows<3>()).norm(), 1e-13);
  }
  RecordProperty("worst_base_error", std::to_string(worst[0]));
  RecordProperty("worst_tool_error", std::to_string(worst[1]));
  std::printf("worst |J - J_fd|: base %.3g, tool %.3g\n", worst[0], worst[1]);
}

TEST(Er10lChain, InverseKinematicsRoundTripFromNearbySeeds) {
  const Chain& chain = er10l_tcp();
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> offset(-0.2, 0.2);
  double worst_position = 0.0, worst_orientation = 0.0;
  int worst_iterations = 0;
  for (int sample = 0; sample < 200; ++sample) {
    // Well-conditioned targets (shoulder, elbow and wrist singularities
    // converge only linearly), 0.2 rad inside the limits so the seed is too.
    Eigen::VectorXd q_true = random_within_limits(chain, rng, 0.2);
    if (smallest_singular_value(chain.jacobian(q_true, Frame::Base)) < 0.02) {
      --sample;
      continue;
    }
    Eigen::VectorXd seed = q_true;
    for (int i = 0; i < seed.size(); ++i) seed(i) += offset(rng);
    const Eigen::Isometry3d target = chain.forward(q_true);

    const IkResult result = chain.inverse(target, seed, IkOptions());
    ASSERT_TRUE(result.success) << "sample " << sample << " pos err " << result.position_error << " rot err "
                                << result.orientation_error;
    // Check the answer independently of what the solver reports.
    const Eigen::Isometry3d reached = chain.forward(result.q);
    const double position_error = (reached.translation() - target.translation()).norm();
    const double orientation_error = rotation_log(target.linear() * reached.linear().transpose()).norm();
    EXPECT_LT(position_error, 1e-9);
    EXPECT_LT(orientation_error, 1e-9);
    EXPECT_NEAR(position_error, result.position_error, 1e-12);
    EXPECT_TRUE((result.q.array() >= chain.lower().array()).all());
    EXPECT_TRUE((result.q.array() <= chain.upper().array()).all());
    EXPECT_LE(result.iterations, 100);
    worst_position = std::max(worst_position, position_error);
    worst_orientation = std::max(worst_orientation, orientation_error);
    worst_iterations = std::max(worst_iterations, result.iterations);
  }
  std::printf("IK worst: position %.3g m, orientation %.3g rad, %d iterations\n", worst_position, worst_orientation,
              worst_iterations);
}

TEST(Er10lChain, InverseKinematicsReportsUnreachableAndStaysWithinLimits) {
  const Chain& chain = er10l_tcp();
  Eigen::Isometry3d far = chain.forward(Eigen::VectorXd::Zero(6));
  far.translation() = Eigen::Vector3d(3.0, 0.0, 1.0);  // reach is about 1.5 m
  const IkResult result = chain.inverse(far, Eigen::VectorXd::Zero(6), IkOptions());
  EXPECT_FALSE(result.success);
  EXPECT_GT(result.position_error, 1.0);
  EXPECT_TRUE((result.q.array() >= chain.lower().array()).all());
  EXPECT_TRUE((result.q.array() <= chain.upper().array()).all());

  // A seed outside the limits is projected back, not used as is.
  Eigen::VectorXd seed = Eigen::VectorXd::Zero(6);
  seed(1) = 2.5;  // joint_2 upper limit is 90 deg
  const IkResult projected = chain.inverse(chain.forward(Eigen::VectorXd::Constant(6, 0.3)), seed, IkOptions());
  EXPECT_TRUE(projected.success);
  EXPECT_LE(projected.q(1), chain.upper()(1));
}

TEST(Er10lChain, InverseKinematicsReachesPosesWithAJointOnItsLimit) {
  // Targets whose solution has joint_2 or joint_3 exactly on a limit, from
  // seeds beyond it: the iterate must stay inside and still converge.
  const Chain& chain = er10l_tcp();
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> offset(-0.1, 0.1);
  int reached = 0;
  for (int sample = 0; sample < 40; ++sample) {
    const int joint = 1 + sample % 2;
    const bool at_upper = (sample / 2) % 2 == 0;
    Eigen::VectorXd q_true = random_within_limits(chain, rng, 0.3);
    q_true(joint) = at_upper ? chain.upper()(joint) : chain.lower()(joint);
    if (smallest_singular_value(chain.jacobian(q_true, Frame::Base)) < 0.02) continue;
    Eigen::VectorXd seed = q_true;
    for (int i = 0; i < seed.size(); ++i) seed(i) += offset(rng);
    seed(joint) += at_upper ? 0.3 : -0.3;  // beyond the limit

    const IkResult result = chain.inverse(chain.forward(q_true), seed, IkOptions());
    EXPECT_TRUE(result.success) << "sample " << sample << " pos err " << result.position_error;
    EXPECT_TRUE((result.q.array() >= chain.lower().array()).all()) << result.q.transpose();
    EXPECT_TRUE((result.q.array() <= chain.upper().array()).all()) << result.q.transpose();
    reached += result.success;
  }
  EXPECT_GE(reached, 20);  // the conditioning filter must not have skipped most samples
}

// ---------------------------------------------------------------------------
// librectify callback adapters

TEST(RectifyCallbacks, MatchChainAndUseColumnMajorLinearFirstLayout) {
  const Chain& chain = er10l_tcp();
  const rectify_jacobian_fn tool_fn = &Chain::rectify_jacobian_tool;
  const rectify_jacobian_fn base_fn = &Chain::rectify_jacobian_base;
  const rectify_fk_fn fk_fn = &Chain::rectify_fk;
  void* user = const_cast<Chain*>(&chain);

  std::mt19937 rng(3);
  for (int sample = 0; sample < 20; ++sample) {
    const Eigen::VectorXd q = random_within_limits(chain, rng);
    for (const auto& [fn, frame] : {std::pair{tool_fn, Frame::Tool}, std::pair{base_fn, Frame::Base}}) {
      std::array<double, 36> raw{};
      ASSERT_EQ(fn(user, q.data(), 6, raw.data()), 0);
      const Jacobian expected = chain.jacobian(q, frame);
      for (int j = 0; j < 6; ++j)
        for (int r = 0; r < 6; ++r) EXPECT_EQ(raw[j * 6 + r], expected(r, j));
    }
    double position[3], rotation[9];
    ASSERT_EQ(fk_fn(user, q.data(), 6, position, rotation), 0);
    const Eigen::Isometry3d pose = chain.forward(q);
    for (int r = 0; r < 3; ++r) {
      EXPECT_EQ(position[r], pose.translation()(r));
      for (int c = 0; c < 3; ++c) EXPECT_EQ(rotation[r * 3 + c], pose.linear()(r, c));
    }
  }

  // Layout by hand at q = 0 (tcp at (1.086, 0, 1.170)): joint_1 turns about base z
  // through (0, 0, 0.43), so its column is v = z x (1.086, 0, 0.74) = (0, 1.086, 0), w = z.
  const std::array<double, 6> zero{};
  std::array<double, 36> raw{};
  ASSERT_EQ(base_fn(user, zero.data(), 6, raw.data()), 0);
  const std::array<double, 6> joint_1{0.0, 1.086, 0.0, 0.0, 0.0, 1.0};
  for (int r = 0; r < 6; ++r) EXPECT_NEAR(raw[0 * 6 + r], joint_1[r], 1e-12) << r;
  // joint_6 about base x through the flange, tcp on that axis: v = 0, w = x.
  const std::array<double, 6> joint_6{0.0, 0.0, 0.0, 1.0, 0.0, 0.0};
  for (int r = 0; r < 6; ++r) EXPECT_NEAR(raw[5 * 6 + r], joint_6[r], 1e-12) << r;
  // In the tool frame (z along base x, x along base -z) joint_6 turns about tool z.
  ASSERT_EQ(tool_fn(user, zero.data(), 6, raw.data()), 0);
  for (int r = 0; r < 6; ++r) EXPECT_NEAR(raw[5 * 6 + r], r == 5 ? 1.0 : 0.0, 1e-12) << r;
  // FK rotation row-major: R_y(pi/2) has R(0,2) = 1 and R(2,0) = -1.
  double position[3], rotation[9];
  ASSERT_EQ(fk_fn(user, zero.data(), 6, position, rotation), 0);
  EXPECT_NEAR(rotation[2], 1.0, 1e-12);
  EXPECT_NEAR(rotation[6], -1.0, 1e-12);
  EXPECT_NEAR(position[0], 1.086, 1e-12);
}

TEST(RectifyCallbacks, RejectWrongCountNonFiniteJointsAndNullPointers) {
  const Chain& chain = er10l_tcp();
  void* user = const_cast<Chain*>(&chain);
  const MountedSensor sensor{&chain, Eigen::Isometry3d::Identity()};
  void* sensor_user = const_cast<MountedSensor*>(&sensor);
  const std::array<double, 7> q{0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7};
  constexpr double kSentinel = -12345.0;
  std::array<double, 42> raw;
  raw.fill(kSentinel);
  double position[3], rotation[9];

  const std::array<rectify_jacobian_fn, 3> jacobians{&Chain::rectify_jacobian_tool, &Chain::rectify_jacobian_base,
                                                     &MountedSensor::rectify_jacobian};
  for (const rectify_jacobian_fn fn : jacobians) {
    void* u = fn == &MountedSensor::rectify_jacobian ? sensor_user : user;
    EXPECT_NE(fn(u, q.data(), 5, raw.data()), 0);
    EXPECT_NE(fn(u, q.data(), 7, raw.data()), 0);
    EXPECT_NE(fn(u, q.data(), 0, raw.data()), 0);
    EXPECT_NE(fn(u, q.data(), -6, raw.data()), 0);
    EXPECT_NE(fn(nullptr, q.data(), 6, raw.data()), 0);
    EXPECT_NE(fn(u, nullptr, 6, raw.data()), 0);
    EXPECT_NE(fn(u, q.data(), 6, nullptr), 0);
    for (const double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
      std::array<double, 6> nonfinite{0, 0, 0, 0, 0, 0};
      nonfinite[3] = bad;
      EXPECT_NE(fn(u, nonfinite.data(), 6, raw.data()), 0);
    }
    for (const double value : raw) ASSERT_EQ(value, kSentinel);  // nothing written on failure
    EXPECT_EQ(fn(u, q.data(), 6, raw.data()), 0);
    for (int i = 36; i < 42; ++i) EXPECT_EQ(raw[i], kSentinel);  // exactly 6 x 6 written
    raw.fill(kSentinel);
  }
  for (const rectify_fk_fn fn : {&Chain::rectify_fk, &MountedSensor::rectify_fk}) {
    void* u = fn == &MountedSensor::rectify_fk ? sensor_user : user;
    EXPECT_NE(fn(u, q.data(), 5, position, rotation), 0);
    EXPECT_NE(fn(u, q.data(), 7, position, rotation), 0);
    EXPECT_NE(fn(nullptr, q.data(), 6, position, rotation), 0);
    EXPECT_EQ(fn(u, q.data(), 6, position, rotation), 0);
  }
  const MountedSensor detached{};
  EXPECT_NE(MountedSensor::rectify_jacobian(const_cast<MountedSensor*>(&detached), q.data(), 6, raw.data()), 0);
}

TEST(RectifyCallbacks, MountedSensorJacobianMatchesFiniteDifferencesOfTheSensorFrame) {
  const Chain& chain = er10l_tcp();
  MountedSensor sensor{&chain, Eigen::Isometry3d::Identity()};
  // Identity mount: the measurement frame is the tip frame.
  std::mt19937 rng(11);
  {
    const Eigen::VectorXd q = random_within_limits(chain, rng);
    Jacobian jac(6, 6);
    sensor.jacobian_into(q.data(), jac);
    EXPECT_LT((jac - chain.jacobian(q, Frame::Tool)).cwiseAbs().maxCoeff(), 1e-14);
  }
  // A laser sensor 35 mm ahead of and 60 mm beside the torch, tilted.
  sensor.mount.translation() = Eigen::Vector3d(0.035, -0.06, -0.09);
  sensor.mount.linear() =
      (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(-0.25, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix();
  const auto pose_of = [&](const Eigen::VectorXd& q) { return chain.forward(q) * sensor.mount; };
  for (int sample = 0; sample < 200; ++sample) {
    const Eigen::VectorXd q = random_within_limits(chain, rng);
    std::array<double, 36> raw{};
    ASSERT_EQ(MountedSensor::rectify_jacobian(&sensor, q.data(), 6, raw.data()), 0);
    const Jacobian numeric = finite_difference_jacobian(pose_of, q, Frame::Tool, 1e-6);
    double error = 0.0;
    for (int j = 0; j < 6; ++j)
      for (int r = 0; r < 6; ++r) error = std::max(error, std::abs(raw[j * 6 + r] - numeric(r, j)));
    ASSERT_LT(error, 1e-7) << "sample " << sample;

    double position[3], rotation[9];
    ASSERT_EQ(MountedSensor::rectify_fk(&sensor, q.data(), 6, position, rotation), 0);
    const Eigen::Isometry3d expected = pose_of(q);
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(position[r], expected.translation()(r), 1e-14);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(rotation[r * 3 + c], expected.linear()(r, c), 1e-14);
    }
  }
}

TEST(RectifyCallbacks, ServoPathCallbacksDoNotAllocate) {
#ifdef KIN_TEST_UNDER_ASAN
  ASSERT_NE(g_allocation_hook, 0) << "the sanitizer's allocation hook is not installed";
#endif
  const Chain& chain = er10l_tcp();
  MountedSensor sensor{&chain, Eigen::Isometry3d::Identity()};
  sensor.mount.translation() = Eigen::Vector3d(0.03, 0.0, -0.1);
  std::array<double, 6> q{0.1, -0.2, 0.3, 0.4, -0.5, 0.6};
  std::array<double, 36> raw{};
  double position[3], rotation[9];
  {  // the counter itself must see an Eigen heap allocation
    const long before = g_malloc_calls;
    Eigen::VectorXd probe(100);
    probe.setZero();
    ASSERT_GT(g_malloc_calls, before);
  }
  const long before = g_malloc_calls;
  int failures = 0;
  for (int k = 0; k < 100; ++k) {
    q[0] = 0.01 * k;
    failures += Chain::rectify_jacobian_tool(const_cast<Chain*>(&chain), q.data(), 6, raw.data());
    failures += Chain::rectify_jacobian_base(const_cast<Chain*>(&chain), q.data(), 6, raw.data());
    failures += Chain::rectify_fk(const_cast<Chain*>(&chain), q.data(), 6, position, rotation);
    failures += MountedSensor::rectify_jacobian(&sensor, q.data(), 6, raw.data());
    failures += MountedSensor::rectify_fk(&sensor, q.data(), 6, position, rotation);
  }
  const long allocations = g_malloc_calls - before;
  EXPECT_EQ(failures, 0);
  EXPECT_EQ(allocations, 0);
}

// ---------------------------------------------------------------------------
// Joint types and error reporting

TEST(RotationLog, InvertsAngleAxisUpToPi) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> angle(0.0, kPi), component(-1.0, 1.0);
  for (int sample = 0; sample < 1000; ++sample) {
    const Eigen::Vector3d axis = Eigen::Vector3d(component(rng), component(rng), component(rng)).normalized();
    const double theta = sample < 10 ? 1e-9 * sample : angle(rng);  // include tiny angles and 0
    const Eigen::Matrix3d rotation = Eigen::AngleAxisd(theta, axis).toRotationMatrix();
    const Eigen::Vector3d log = rotation_log(rotation);
    EXPECT_NEAR(log.norm(), theta, 1e-9) << "theta " << theta;
    if (theta < kPi - 1e-6) {  // at pi the sign of the axis is arbitrary
      EXPECT_LT((log - theta * axis).norm(), 1e-9) << "theta " << theta;
    }
  }
}

TEST(ChainJointTypes, ContinuousPrismaticFixedAndRevoluteMatchTheirGeometry) {
  const Chain chain = Chain::from_urdf_string(mixed_urdf(), "base", "d");
  ASSERT_EQ(chain.dof(), 3);
  EXPECT_EQ(chain.joint_names(), (std::vector<std::string>{"spin", "slide", "bend"}));
  // continuous: unbounded although its <limit> element defaults lower = upper = 0
  EXPECT_TRUE(std::isinf(chain.lower()(0)) && chain.lower()(0) < 0);
  EXPECT_TRUE(std::isinf(chain.upper()(0)) && chain.upper()(0) > 0);
  EXPECT_DOUBLE_EQ(chain.velocity_limit()(0), 3.0);
  EXPECT_DOUBLE_EQ(chain.lower()(1), -0.2);
  EXPECT_DOUBLE_EQ(chain.upper()(1), 0.3);
  EXPECT_DOUBLE_EQ(chain.velocity_limit()(1), 0.5);
  EXPECT_TRUE(std::isinf(chain.velocity_limit()(2)));  // velocity="0" means "not given"

  // Hand computation: spin by a about z at height 0.5, slide s along x from
  // x = 0.1 (axis "2 0 0" normalised), bracket +0.2 y and roll 0.3, then
  // 0.25 up the rolled z; bend about y does not move the tip origin.
  const double a = 0.7, s = 0.15;
  Eigen::Vector3d q_vec(a, s, -0.4);
  const Eigen::Isometry3d tip = chain.forward(q_vec);
  const Eigen::Vector3d local(0.1 + s, 0.2 - 0.25 * std::sin(0.3), 0.25 * std::cos(0.3));
  const Eigen::Vector3d expected = Eigen::Vector3d(0, 0, 0.5) + Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()) * local;
  EXPECT_LT((tip.translation() - expected).norm(), 1e-14);

  // The prismatic column is its unit axis with no angular part.
  const Jacobian base = chain.jacobian(q_vec, Frame::Base);
  EXPECT_LT((base.col(1).head<3>() - Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()) * Eigen::Vector3d::UnitX()).norm(),
            1e-14);
  EXPECT_LT(base.col(1).tail<3>().norm(), 1e-15);

  const auto pose_of = [&](const Eigen::VectorXd& q) { return chain.forward(q); };
  std::mt19937 rng(5);
  for (int sample = 0; sample < 200; ++sample) {
    const Eigen::VectorXd q = random_within_limits(chain, rng);
    for (const Frame frame : {Frame::Base, Frame::Tool}) {
      EXPECT_LT((chain.jacobian(q, frame) - finite_difference_jacobian(pose_of, q, frame, 1e-6)).cwiseAbs().maxCoeff(),
                1e-7);
    }
  }
  // IK with a continuous and a prismatic joint, on a pose this 3-dof chain can reach.
  const Eigen::Vector3d q_goal(2.5, 0.1, 0.5);
  const IkResult result = chain.inverse(chain.forward(q_goal), Eigen::Vector3d(2.3, 0.0, 0.3), IkOptions());
  EXPECT_TRUE(result.success);
  EXPECT_LT(result.position_error, 1e-9);
}

TEST(ChainErrors, WrongJointCountThrowsInvalidArgument) {
  EXPECT_THROW(er10l_tcp().forward(Eigen::VectorXd::Zero(5)), std::invalid_argument);
  EXPECT_THROW(er10l_tcp().jacobian(Eigen::VectorXd::Zero(7), Frame::Base), std::invalid_argument);
  EXPECT_THROW(er10l_tcp().inverse(Eigen::Isometry3d::Identity(), Eigen::VectorXd::Zero(3), IkOptions()),
               std::invalid_argument);
}

TEST(ChainErrors, BadFilesAndLinksAreNamed) {
  expect_runtime_error_naming([] { Chain::from_urdf_file("/nonexistent/robot.urdf", "base_link", "tcp"); },
                              {"/nonexistent/robot.urdf"});
  expect_runtime_error_naming([] { Chain::from_urdf_string("<robot name='x'><link name='a'>", "a", "a"); }, {"URDF"});
  expect_runtime_error_naming([] { Chain::from_urdf_file(kUrdfPath, "base_lnk", "tcp"); },
                              {"'base_lnk'", "root", "er10l_c10"});
  expect_runtime_error_naming([] { Chain::from_urdf_file(kUrdfPath, "base_link", "torch_tip"); },
                              {"'torch_tip'", "tip"});
  // Upwards is not a serial chain from the root.
  expect_runtime_error_naming([] { Chain::from_urdf_file(kUrdfPath, "link_4", "link_2"); },
                              {"'link_2'", "'link_4'", "not below"});
  // Sibling branches: "side" hangs off "a", not off "d".
  expect_runtime_error_naming([] { Chain::from_urdf_string(mixed_urdf(), "d", "side"); }, {"'side'", "'d'"});
}

TEST(ChainErrors, UnsupportedJointsAreNamed) {
  std::string floating = mixed_urdf();
  floating.replace(floating.find("\"slide\" type=\"prismatic\""), 24, "\"slide\" type=\"floating\" ");
  expect_runtime_error_naming([&] { Chain::from_urdf_string(floating, "base", "d"); }, {"'slide'", "floating"});
  std::string planar = mixed_urdf();
  planar.replace(planar.find("\"spin\" type=\"continuous\""), 24, "\"spin\" type=\"planar\"    ");
  expect_runtime_error_naming([&] { Chain::from_urdf_string(planar, "base", "d"); }, {"'spin'", "planar"});
  std::string mimic = mixed_urdf();
  mimic.replace(mimic.find("<axis xyz=\"0 1 0\"/>"), 19, "<axis xyz=\"0 1 0\"/><mimic joint=\"spin\"/>");
  expect_runtime_error_naming([&] { Chain::from_urdf_string(mimic, "base", "d"); }, {"'bend'", "mimic", "'spin'"});
  // Fixed joints off the chain (side_joint) do not matter.
  EXPECT_NO_THROW(Chain::from_urdf_string(floating, "base", "a"));
}

}  // namespace

// The hand-written ER10L-C10 kinematics (apps/common/er10l_analytic.c), which
// the benchmark's step uses as its callback, against the URDF chain
// (rectify::control::Chain) of urdf/er10l_c10.urdf: they must be one arm.
#include "common/er10l_analytic.h"

#include <gtest/gtest.h>

#include <random>
#include <string>

#include "rectify_control/kinematics.hpp"

namespace {

using rectify::control::Chain;
using rectify::control::Frame;

const Chain& flange_chain() {
  static const Chain chain =
      Chain::from_urdf_file(std::string(RECTIFY_SOURCE_DIR) + "/urdf/er10l_c10.urdf", "base_link", "link_6");
  return chain;
}

Eigen::VectorXd random_pose(std::mt19937& rng) {
  const Chain& chain = flange_chain();
  Eigen::VectorXd q(6);
  for (int j = 0; j < 6; ++j) {
    std::uniform_real_distribution<double> u(chain.lower()[j], chain.upper()[j]);
    q[j] = u(rng);
  }
  return q;
}

TEST(Er10lAnalytic, JacobianInTheFlangeFrameIsTheUrdfChains) {
  std::mt19937 rng(20261218);
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::VectorXd q = random_pose(rng);
    double jacobian[36];
    ASSERT_EQ(er10l_jacobian_tool(nullptr, q.data(), 6, jacobian), 0);
    const Eigen::Matrix<double, 6, 6> ours = Eigen::Map<const Eigen::Matrix<double, 6, 6>>(jacobian);
    const Eigen::MatrixXd urdf = flange_chain().jacobian(q, Frame::Tool);
    EXPECT_LT((ours - urdf).cwiseAbs().maxCoeff(), 1e-12) << "q = " << q.transpose() << "\nours\n"
                                                          << ours << "\nURDF\n"
                                                          << urdf;
  }
}

TEST(Er10lAnalytic, ForwardKinematicsIsTheUrdfChains) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::VectorXd q = random_pose(rng);
    double position[3], rotation[9];
    er10l_forward(q.data(), position, rotation);
    const Eigen::Isometry3d pose = flange_chain().forward(q);
    const Eigen::Matrix3d ours = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rotation);
    EXPECT_LT((Eigen::Map<const Eigen::Vector3d>(position) - pose.translation()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((ours - pose.linear()).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Er10lAnalytic, RefusesAnotherJointCount) {
  const double q[7] = {0, 0, 0, 0, 0, 0, 0};
  double jacobian[42];
  EXPECT_EQ(er10l_jacobian_tool(nullptr, q, 7, jacobian), -1);
  EXPECT_EQ(er10l_jacobian_tool(nullptr, q, 5, jacobian), -1);
}

}  // namespace

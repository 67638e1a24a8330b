#include "rectify_control/kinematics.hpp"

#include <urdf_parser/urdf_parser.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <type_traits>

namespace rectify::control {

// The adapters must keep the exact librectify callback signatures.
static_assert(std::is_same_v<decltype(&Chain::rectify_jacobian_tool), rectify_jacobian_fn>);
static_assert(std::is_same_v<decltype(&Chain::rectify_jacobian_base), rectify_jacobian_fn>);
static_assert(std::is_same_v<decltype(&Chain::rectify_fk), rectify_fk_fn>);
static_assert(std::is_same_v<decltype(&MountedSensor::rectify_jacobian), rectify_jacobian_fn>);
static_assert(std::is_same_v<decltype(&MountedSensor::rectify_fk), rectify_fk_fn>);

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

Eigen::Isometry3d to_isometry(const urdf::Pose& pose) {
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  Eigen::Quaterniond rotation(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z);
  transform.linear() = rotation.normalized().toRotationMatrix();
  transform.translation() << pose.position.x, pose.position.y, pose.position.z;
  return transform;
}

const char* joint_type_name(int type) {
  switch (type) {
    case urdf::Joint::FLOATING:
      return "floating";
    case urdf::Joint::PLANAR:
      return "planar";
    case urdf::Joint::UNKNOWN:
      return "unknown";
    default:
      return "unsupported";
  }
}

bool all_finite(const double* values, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(values[i])) return false;
  }
  return true;
}

void require_size(const Eigen::VectorXd& q, int dof, const char* what) {
  if (q.size() != dof) {
    throw std::invalid_argument(std::string(what) + ": q has " + std::to_string(q.size()) + " values, the chain has " +
                                std::to_string(dof) + " joints");
  }
}

// Express the base-frame Jacobian in the axes of `rotation` (R^T on both halves).
// Column by column with fixed-size temporaries: no aliasing, no allocation.
void rotate_into(const Eigen::Matrix3d& rotation, Eigen::Ref<Jacobian> jac) {
  for (Eigen::Index i = 0; i < jac.cols(); ++i) {
    const Eigen::Vector3d linear = rotation.transpose() * jac.col(i).head<3>();
    const Eigen::Vector3d angular = rotation.transpose() * jac.col(i).tail<3>();
    jac.col(i).head<3>() = linear;
    jac.col(i).tail<3>() = angular;
  }
}

void write_pose(const Eigen::Isometry3d& pose, double position[3], double rotation[9]) {
  for (int r = 0; r < 3; ++r) {
    position[r] = pose.translation()(r);
    for (int c = 0; c < 3; ++c) rotation[r * 3 + c] = pose.linear()(r, c);
  }
}

std::string number_text(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

[[noreturn]] void urdf_fail(const std::string& origin, const std::string& what, const std::string& name,
                            const std::string& rule, double value) {
  throw std::runtime_error(origin + ": " + what + " '" + name + "': " + rule + " (got " + number_text(value) + ")");
}

void check_pose(const urdf::Pose& pose, const std::string& origin, const std::string& what, const std::string& name,
                const std::string& element) {
  const double values[] = {pose.position.x, pose.position.y, pose.position.z, pose.rotation.x,
                           pose.rotation.y, pose.rotation.z, pose.rotation.w};
  for (const double v : values) {
    if (!std::isfinite(v)) urdf_fail(origin, what, name, element + " must be finite", v);
  }
}

// The links bolted to `link` by fixed joints, depth first, into `body`
// (`body_T_link`: link's frame in the body's).
void collect_fixed_subtree(const urdf::ModelInterface& model, const urdf::Link& link,
                           const Eigen::Isometry3d& body_T_link, ChainBody& body) {
  ChainBody::Member member;
  member.link = link.name;
  member.body_T_link = body_T_link;
  if (link.inertial) {
    const urdf::Inertial& in = *link.inertial;
    member.has_inertial = true;
    member.mass = in.mass;
    member.link_T_inertial = to_isometry(in.origin);
    member.inertia << in.ixx, in.ixy, in.ixz,  //
        in.ixy, in.iyy, in.iyz,                //
        in.ixz, in.iyz, in.izz;
  }
  body.members.push_back(std::move(member));
  for (const auto& joint : link.child_joints) {
    if (joint->type != urdf::Joint::FIXED) continue;  // movable children start their own body
    collect_fixed_subtree(model, *model.getLink(joint->child_link_name),
                          body_T_link * to_isometry(joint->parent_to_joint_origin_transform), body);
  }
}

const ChainBody::Member* find_member(const ChainBody& body, const std::string& link) {
  for (const auto& m : body.members) {
    if (m.link == link) return &m;
  }
  return nullptr;
}

}  // namespace

void validate_urdf(const urdf::ModelInterface& model, const std::string& origin) {
  for (const auto& [name, link] : model.links_) {
    if (!link || !link->inertial) continue;
    const urdf::Inertial& in = *link->inertial;
    if (!(in.mass > 0.0 && std::isfinite(in.mass))) {
      urdf_fail(origin, "link", name,
                "mass must be finite and > 0 kg (urdfdom reads an <inertial> it cannot parse, "
                "e.g. mass=\"nan\", as 0)",
                in.mass);
    }
    check_pose(in.origin, origin, "link", name, "inertial origin");
    const double diagonal[3] = {in.ixx, in.iyy, in.izz};
    const char* names[3] = {"ixx", "iyy", "izz"};
    for (int i = 0; i < 3; ++i) {
      if (!(diagonal[i] > 0.0 && std::isfinite(diagonal[i]))) {
        urdf_fail(origin, "link", name, std::string("inertia ") + names[i] + " must be finite and > 0 kg m^2",
                  diagonal[i]);
      }
    }
    for (const double v : {in.ixy, in.ixz, in.iyz}) {
      if (!std::isfinite(v)) urdf_fail(origin, "link", name, "inertia products must be finite", v);
    }
    // A rigid body's moments satisfy the triangle inequality; the
    // tolerance lets a thin plate's Ixx + Iyy = Izz, written with a few
    // digits, through.
    for (int i = 0; i < 3; ++i) {
      const double others = diagonal[(i + 1) % 3] + diagonal[(i + 2) % 3];
      if (!(others >= diagonal[i] * (1.0 - 1e-6))) {
        urdf_fail(origin, "link", name,
                  std::string("inertia ") + names[i] + " must be <= the sum of the other two diagonal moments (" +
                      number_text(others) + " kg m^2)",
                  diagonal[i]);
      }
    }
    Eigen::Matrix3d tensor;
    tensor << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    const double smallest =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(tensor, Eigen::EigenvaluesOnly).eigenvalues().minCoeff();
    if (!(smallest > 0.0)) {
      urdf_fail(origin, "link", name, "inertia tensor must be positive definite (smallest principal moment shown)",
                smallest);
    }
  }
  for (const auto& [name, joint] : model.joints_) {
    if (!joint) continue;
    check_pose(joint->parent_to_joint_origin_transform, origin, "joint", name, "origin");
    if (joint->type != urdf::Joint::REVOLUTE && joint->type != urdf::Joint::CONTINUOUS &&
        joint->type != urdf::Joint::PRISMATIC) {
      continue;
    }
    const double axis[3] = {joint->axis.x, joint->axis.y, joint->axis.z};
    for (const double v : axis) {
      if (!std::isfinite(v)) urdf_fail(origin, "joint", name, "axis must be finite", v);
    }
    const double norm = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    if (!(norm >= 1e-12)) urdf_fail(origin, "joint", name, "axis must be non-zero (norm shown)", norm);
    if (!joint->limits) continue;
    const urdf::JointLimits& limits = *joint->limits;
    if (joint->type != urdf::Joint::CONTINUOUS) {
      if (!std::isfinite(limits.lower)) urdf_fail(origin, "joint", name, "lower limit must be finite", limits.lower);
      if (!std::isfinite(limits.upper)) urdf_fail(origin, "joint", name, "upper limit must be finite", limits.upper);
      if (!(limits.lower <= limits.upper)) {
        urdf_fail(origin, "joint", name, "lower limit must be <= upper limit " + number_text(limits.upper),
                  limits.lower);
      }
    }
    // URDF exporters write 0 for "not given"; the readers treat it so.
    if (!(limits.velocity >= 0.0 && std::isfinite(limits.velocity))) {
      urdf_fail(origin, "joint", name, "velocity limit must be finite and >= 0 (0: not given)", limits.velocity);
    }
    if (!(limits.effort >= 0.0 && std::isfinite(limits.effort))) {
      urdf_fail(origin, "joint", name, "effort limit must be finite and >= 0 (0: not given)", limits.effort);
    }
  }
}

Eigen::Vector3d rotation_log(const Eigen::Matrix3d& rotation) {
  Eigen::Quaterniond quat(rotation);
  if (quat.w() < 0.0) quat.coeffs() = -quat.coeffs();  // angle in [0, pi]
  const double sin_half = quat.vec().norm();
  if (sin_half == 0.0) return Eigen::Vector3d::Zero();
  // atan2 keeps full precision both near 0 and near pi.
  const double angle = 2.0 * std::atan2(sin_half, quat.w());
  return quat.vec() * (angle / sin_half);
}

Chain::Chain(const urdf::ModelInterface& model, const std::string& root_link, const std::string& tip_link)
    : robot_name_(model.getName()), root_link_(root_link), tip_link_(tip_link) {
  const std::string robot = "URDF robot '" + model.getName() + "'";
  validate_urdf(model, robot);
  if (!model.getLink(root_link)) {
    throw std::runtime_error(robot + " has no link '" + root_link + "' (chain root)");
  }
  urdf::LinkConstSharedPtr link = model.getLink(tip_link);
  if (!link) {
    throw std::runtime_error(robot + " has no link '" + tip_link + "' (chain tip)");
  }

  // Walk up from the tip: in a tree the path to the root is unique, and it
  // exists only if the tip lies below the root.
  std::vector<urdf::JointConstSharedPtr> path;
  while (link->name != root_link) {
    if (!link->parent_joint) {
      throw std::runtime_error(robot + ": link '" + tip_link + "' is not below link '" + root_link +
                               "' (walking up from it reaches the tree root '" + link->name +
                               "'), so there is no serial chain from '" + root_link + "' to '" + tip_link + "'");
    }
    path.push_back(link->parent_joint);
    const urdf::LinkConstSharedPtr parent = link->getParent();
    if (!parent) {
      throw std::runtime_error(robot + ": joint '" + link->parent_joint->name + "' has no parent link");
    }
    link = parent;
  }
  std::reverse(path.begin(), path.end());

  std::vector<double> lower, upper, velocity;
  Eigen::Isometry3d pending = Eigen::Isometry3d::Identity();  // fixed joints since the last movable one
  for (const urdf::JointConstSharedPtr& joint : path) {
    pending = pending * to_isometry(joint->parent_to_joint_origin_transform);
    if (joint->type == urdf::Joint::FIXED) continue;

    const std::string where = robot + ": joint '" + joint->name + "'";
    if (joint->type != urdf::Joint::REVOLUTE && joint->type != urdf::Joint::CONTINUOUS &&
        joint->type != urdf::Joint::PRISMATIC) {
      throw std::runtime_error(where + " has type " + joint_type_name(joint->type) +
                               "; only revolute, continuous, prismatic and fixed joints "
                               "are supported");
    }
    if (joint->mimic) {
      throw std::runtime_error(where + " mimics joint '" + joint->mimic->joint_name +
                               "'; mimic joints are not supported");
    }
    Eigen::Vector3d axis(joint->axis.x, joint->axis.y, joint->axis.z);
    if (!axis.allFinite() || axis.norm() < 1e-12) {
      throw std::runtime_error(where + " has a zero or non-finite axis");
    }
    axis.normalize();

    double joint_lower = -kInfinity, joint_upper = kInfinity, joint_velocity = kInfinity;
    if (joint->limits) {
      if (joint->type != urdf::Joint::CONTINUOUS) {
        joint_lower = joint->limits->lower;
        joint_upper = joint->limits->upper;
        if (!(joint_lower <= joint_upper)) {
          throw std::runtime_error(where + " has lower limit " + std::to_string(joint_lower) + " above upper limit " +
                                   std::to_string(joint_upper));
        }
      }
      // URDF exporters write velocity="0" for "unknown".
      if (joint->limits->velocity > 0.0) joint_velocity = joint->limits->velocity;
    }

    joints_.push_back(MovableJoint{pending, axis,
                                   joint->type == urdf::Joint::PRISMATIC ? JointType::Prismatic : JointType::Revolute});
    joint_names_.push_back(joint->name);
    lower.push_back(joint_lower);
    upper.push_back(joint_upper);
    velocity.push_back(joint_velocity);
    pending = Eigen::Isometry3d::Identity();
  }
  last_to_tip_ = pending;

  // The same chain as rigid bodies, for a dynamics model.
  bodies_.emplace_back();
  bodies_.back().link = root_link;
  collect_fixed_subtree(model, *model.getLink(root_link), Eigen::Isometry3d::Identity(), bodies_.back());
  for (const urdf::JointConstSharedPtr& joint : path) {
    if (joint->type == urdf::Joint::FIXED) continue;
    const ChainBody::Member* parent = find_member(bodies_.back(), joint->parent_link_name);
    if (!parent) {
      throw std::runtime_error(robot + ": joint '" + joint->name + "' hangs off link '" + joint->parent_link_name +
                               "', which is not bolted to link '" + bodies_.back().link + "'");
    }
    ChainJoint j;
    j.name = joint->name;
    j.child_link = joint->child_link_name;
    j.parent_body_T_joint = parent->body_T_link * to_isometry(joint->parent_to_joint_origin_transform);
    j.axis = Eigen::Vector3d(joint->axis.x, joint->axis.y, joint->axis.z);
    j.prismatic = joint->type == urdf::Joint::PRISMATIC;
    j.continuous = joint->type == urdf::Joint::CONTINUOUS;
    if (joint->limits) {
      j.has_limits = true;
      j.lower = joint->limits->lower;
      j.upper = joint->limits->upper;
      j.velocity = joint->limits->velocity;
      j.effort = joint->limits->effort;
    }
    movable_joints_.push_back(std::move(j));
    bodies_.emplace_back();
    bodies_.back().link = joint->child_link_name;
    collect_fixed_subtree(model, *model.getLink(joint->child_link_name), Eigen::Isometry3d::Identity(), bodies_.back());
  }
  lower_ = Eigen::Map<const Eigen::VectorXd>(lower.data(), static_cast<Eigen::Index>(lower.size()));
  upper_ = Eigen::Map<const Eigen::VectorXd>(upper.data(), static_cast<Eigen::Index>(upper.size()));
  velocity_limit_ = Eigen::Map<const Eigen::VectorXd>(velocity.data(), static_cast<Eigen::Index>(velocity.size()));
}

Chain Chain::from_urdf_file(const std::string& path, const std::string& root_link, const std::string& tip_link) {
  if (!std::ifstream(path).good()) {
    throw std::runtime_error("cannot read URDF file '" + path + "'");
  }
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDFFile(path);
  if (!model) {
    throw std::runtime_error("cannot parse URDF file '" + path + "' (urdfdom printed the reason)");
  }
  validate_urdf(*model, "URDF file '" + path + "'");
  return Chain(*model, root_link, tip_link);
}

Chain Chain::from_urdf_string(const std::string& xml, const std::string& root_link, const std::string& tip_link) {
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(xml);
  if (!model) {
    throw std::runtime_error("cannot parse URDF text (urdfdom printed the reason)");
  }
  return Chain(*model, root_link, tip_link);
}

Eigen::Isometry3d Chain::forward_raw(const double* q) const noexcept {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const MovableJoint& joint = joints_[i];
    pose = pose * joint.parent_to_joint;
    if (joint.type == JointType::Revolute) {
      pose.linear() = pose.linear() * Eigen::AngleAxisd(q[i], joint.axis).toRotationMatrix();
    } else {
      pose.translation() += pose.linear() * (joint.axis * q[i]);
    }
  }
  return pose * last_to_tip_;
}

Eigen::Isometry3d Chain::forward(const Eigen::VectorXd& q) const {
  require_size(q, dof(), "Chain::forward");
  return forward_raw(q.data());
}

void Chain::jacobian_into(const double* q, Frame frame, Eigen::Ref<Jacobian> out,
                          Eigen::Isometry3d* tip_pose) const noexcept {
  // First pass: joint axes and origins in the base frame, parked in the
  // output columns until the tip position is known.
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const MovableJoint& joint = joints_[i];
    pose = pose * joint.parent_to_joint;
    const Eigen::Index col = static_cast<Eigen::Index>(i);
    out.col(col).head<3>() = pose.translation();
    out.col(col).tail<3>() = pose.linear() * joint.axis;
    if (joint.type == JointType::Revolute) {
      pose.linear() = pose.linear() * Eigen::AngleAxisd(q[i], joint.axis).toRotationMatrix();
    } else {
      pose.translation() += pose.linear() * (joint.axis * q[i]);
    }
  }
  const Eigen::Isometry3d tip = pose * last_to_tip_;

  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const Eigen::Index col = static_cast<Eigen::Index>(i);
    const Eigen::Vector3d origin = out.col(col).head<3>();
    const Eigen::Vector3d axis = out.col(col).tail<3>();
    if (joints_[i].type == JointType::Revolute) {
      out.col(col).head<3>() = axis.cross(tip.translation() - origin);
    } else {
      out.col(col).head<3>() = axis;
      out.col(col).tail<3>().setZero();
    }
  }
  if (frame == Frame::Tool) rotate_into(tip.linear(), out);
  if (tip_pose) *tip_pose = tip;
}

Jacobian Chain::jacobian(const Eigen::VectorXd& q, Frame frame) const {
  require_size(q, dof(), "Chain::jacobian");
  Jacobian out(6, dof());
  jacobian_into(q.data(), frame, out);
  return out;
}

IkResult Chain::inverse(const Eigen::Isometry3d& target, const Eigen::VectorXd& seed, const IkOptions& options) const {
  require_size(seed, dof(), "Chain::inverse");
  if (!seed.allFinite()) throw std::invalid_argument("Chain::inverse: seed is not finite");

  const auto project = [&](Eigen::VectorXd& q) {
    if (options.respect_limits) q = q.cwiseMax(lower_).cwiseMin(upper_);
  };
  // Task error (position; rotation vector of R_target R^T), both in the base frame.
  const auto task_error = [&](const Eigen::Isometry3d& pose) {
    Eigen::Matrix<double, 6, 1> error;
    error.head<3>() = target.translation() - pose.translation();
    error.tail<3>() = rotation_log(target.linear() * pose.linear().transpose());
    return error;
  };

  IkResult result;
  result.q = seed;
  project(result.q);
  Jacobian jac(6, dof());
  Eigen::Isometry3d pose;
  jacobian_into(result.q.data(), Frame::Base, jac, &pose);
  Eigen::Matrix<double, 6, 1> error = task_error(pose);
  double cost = error.squaredNorm();
  double damping = options.initial_damping;

  const auto converged = [&]() {
    result.position_error = error.head<3>().norm();
    result.orientation_error = error.tail<3>().norm();
    return result.position_error <= options.position_tolerance &&
           result.orientation_error <= options.orientation_tolerance;
  };

  const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(dof(), dof());
  Jacobian trial_jac(6, dof());
  while (!converged() && result.iterations < options.max_iterations) {
    ++result.iterations;
    const Eigen::MatrixXd normal = jac.transpose() * jac + damping * identity;
    // A step clipped at a limit that does not lower the cost is rejected like any other.
    Eigen::VectorXd trial = result.q + normal.ldlt().solve(jac.transpose() * error);
    project(trial);

    Eigen::Isometry3d trial_pose;
    jacobian_into(trial.data(), Frame::Base, trial_jac, &trial_pose);
    const Eigen::Matrix<double, 6, 1> trial_error = task_error(trial_pose);
    const double trial_cost = trial_error.squaredNorm();
    if (trial_cost < cost) {  // accept: trust the linear model more
      result.q = trial;
      jac = trial_jac;
      error = trial_error;
      cost = trial_cost;
      damping = std::max(damping * 0.1, 1e-15);
    } else {  // reject: shorter, more gradient-like step
      damping *= 10.0;
      if (damping > 1e12) break;  // stuck at a limit or a local minimum
    }
  }
  result.success = converged();
  return result;
}

int Chain::rectify_jacobian_tool(void* user, const double* q, int n, double* jacobian) {
  const auto* chain = static_cast<const Chain*>(user);
  if (!chain || !q || !jacobian || n != chain->dof() || !all_finite(q, n)) return 1;
  chain->jacobian_into(q, Frame::Tool, Eigen::Map<Jacobian>(jacobian, 6, n));
  return 0;
}

int Chain::rectify_jacobian_base(void* user, const double* q, int n, double* jacobian) {
  const auto* chain = static_cast<const Chain*>(user);
  if (!chain || !q || !jacobian || n != chain->dof() || !all_finite(q, n)) return 1;
  chain->jacobian_into(q, Frame::Base, Eigen::Map<Jacobian>(jacobian, 6, n));
  return 0;
}

int Chain::rectify_fk(void* user, const double* q, int n, double position[3], double rotation[9]) {
  const auto* chain = static_cast<const Chain*>(user);
  if (!chain || !q || !position || !rotation || n != chain->dof() || !all_finite(q, n)) {
    return 1;
  }
  write_pose(chain->forward_raw(q), position, rotation);
  return 0;
}

void MountedSensor::jacobian_into(const double* q, Eigen::Ref<Jacobian> out) const noexcept {
  Eigen::Isometry3d tip;
  chain->jacobian_into(q, Frame::Base, out, &tip);
  // The sensor origin moves with v + w x r, r the tip-to-sensor lever arm in the base frame.
  const Eigen::Vector3d lever = tip.linear() * mount.translation();
  for (Eigen::Index i = 0; i < out.cols(); ++i) {
    const Eigen::Vector3d angular = out.col(i).tail<3>();
    out.col(i).head<3>() += angular.cross(lever);
  }
  rotate_into(tip.linear() * mount.linear(), out);
}

Eigen::Isometry3d MountedSensor::forward(const double* q) const noexcept { return chain->forward_raw(q) * mount; }

int MountedSensor::rectify_jacobian(void* user, const double* q, int n, double* jacobian) {
  const auto* sensor = static_cast<const MountedSensor*>(user);
  if (!sensor || !sensor->chain || !q || !jacobian || n != sensor->chain->dof() || !all_finite(q, n)) {
    return 1;
  }
  sensor->jacobian_into(q, Eigen::Map<Jacobian>(jacobian, 6, n));
  return 0;
}

int MountedSensor::rectify_fk(void* user, const double* q, int n, double position[3], double rotation[9]) {
  const auto* sensor = static_cast<const MountedSensor*>(user);
  if (!sensor || !sensor->chain || !q || !position || !rotation || n != sensor->chain->dof() || !all_finite(q, n)) {
    return 1;
  }
  write_pose(sensor->forward(q), position, rotation);
  return 0;
}

}  // namespace rectify::control

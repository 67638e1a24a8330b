// Serial-chain kinematics from a URDF: forward kinematics, geometric
// Jacobian, damped-Newton inverse kinematics, and adapters to the librectify
// kinematics callbacks.
//
// Units: m, rad. Jacobian rows are (vx, vy, vz, wx, wy, wz): linear first.
#pragma once

#include <rectify/rectify.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <string>
#include <vector>

namespace urdf {
class ModelInterface;
}

namespace rectify::control {

/// Frame a Jacobian is expressed in. The reference point is always the tip.
enum class Frame {
  Base,  ///< root-link axes
  Tool,  ///< tip-link axes (R^T applied to both halves of the base Jacobian)
};

using Jacobian = Eigen::Matrix<double, 6, Eigen::Dynamic>;

/// Checks every number the simulator reads from a URDF model (Chain and
/// BulletArm both call it): where a link has <inertial>, its mass finite and
/// > 0, its inertia diagonal finite and > 0 with Ixx + Iyy >= Izz (and the
/// other two), the tensor positive definite, its origin finite; every joint
/// origin finite; for movable joints a finite non-zero axis, finite limits
/// with lower <= upper (not continuous joints) and velocity and effort limits
/// finite and >= 0 (0: not given). urdfdom reads an <inertial> it cannot
/// parse (mass="nan") as all zeros and carries on, so a zero mass is an
/// error here. Throws std::runtime_error "<origin>: link 'x': mass must be
/// ... (got ...)"; `origin` names the file or text.
void validate_urdf(const urdf::ModelInterface& model, const std::string& origin);

struct IkOptions {
  double position_tolerance = 1e-9;     ///< m, |p_target - p|
  double orientation_tolerance = 1e-9;  ///< rad, angle of R_target R^T
  int max_iterations = 100;
  double initial_damping = 1e-3;  ///< Levenberg-Marquardt lambda (m^2, rad^2)
  bool respect_limits = true;     ///< project every iterate into [lower, upper]
};

struct IkResult {
  Eigen::VectorXd q;               ///< best joints found (within limits if respected)
  int iterations = 0;              ///< Newton steps taken
  double position_error = 0.0;     ///< m, at q
  double orientation_error = 0.0;  ///< rad, at q
  bool success = false;            ///< both errors within tolerance
};

/// One rigid body of a chain, for a dynamics model (the simulator's Bullet
/// multibody): the chain's root link, or the child link of a movable joint,
/// with every link bolted to it by fixed joints (side branches off the chain
/// too, so that their mass counts; links behind a movable joint off the chain
/// are not part of any body).
struct ChainBody {
  struct Member {
    std::string link;
    Eigen::Isometry3d body_T_link = Eigen::Isometry3d::Identity();      ///< link frame in the body frame
    bool has_inertial = false;                                          ///< the URDF gives the link an <inertial>
    double mass = 0.0;                                                  ///< kg
    Eigen::Isometry3d link_T_inertial = Eigen::Isometry3d::Identity();  ///< centre of mass and inertia axes
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();  ///< kg m^2, about the centre of mass, inertia axes
  };
  std::string link;             ///< the body frame is this link's
  std::vector<Member> members;  ///< depth first from `link` (itself first), in the URDF's child order
};

/// One movable joint of a chain as the URDF gives it, for a dynamics model.
struct ChainJoint {
  std::string name;
  std::string child_link;                 ///< body of this joint's child
  Eigen::Isometry3d parent_body_T_joint;  ///< joint frame (= child body frame at q = 0) in the parent body's
  Eigen::Vector3d axis;                   ///< as written (not normalised), joint frame
  bool prismatic = false;
  bool continuous = false;
  bool has_limits = false;  ///< a <limit> element: the four values below as written
  double lower = 0.0, upper = 0.0, velocity = 0.0, effort = 0.0;
};

class Chain {
 public:
  /// Chain from `root_link` down to `tip_link` of a parsed model. Throws
  /// std::runtime_error naming the link or joint when a link is missing,
  /// the tip is not below the root, or a joint is unsupported/malformed.
  Chain(const urdf::ModelInterface& model, const std::string& root_link, const std::string& tip_link);

  /// Same, parsing a URDF file; a parse failure or a bad number
  /// (validate_urdf) names the file.
  static Chain from_urdf_file(const std::string& path, const std::string& root_link, const std::string& tip_link);
  /// Same, parsing URDF XML text.
  static Chain from_urdf_string(const std::string& xml, const std::string& root_link, const std::string& tip_link);

  int dof() const { return static_cast<int>(joints_.size()); }
  /// The URDF's <robot name="...">, to name the arm in messages.
  const std::string& robot_name() const { return robot_name_; }
  const std::string& root_link() const { return root_link_; }
  const std::string& tip_link() const { return tip_link_; }
  /// Movable joints, root to tip; index i is q[i].
  const std::vector<std::string>& joint_names() const { return joint_names_; }
  /// Position limits (rad or m); +-infinity for continuous joints.
  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }
  /// Velocity limits (rad/s or m/s); infinity where the URDF gives none.
  const Eigen::VectorXd& velocity_limit() const { return velocity_limit_; }
  /// The chain as rigid bodies: [0] the root link's, [i + 1] the child of movable joint i.
  const std::vector<ChainBody>& bodies() const { return bodies_; }
  /// The movable joints as written in the URDF, root to tip (index i is q[i]).
  const std::vector<ChainJoint>& movable_joints() const { return movable_joints_; }

  /// Tip pose in the root frame. Throws std::invalid_argument if q.size() != dof().
  Eigen::Isometry3d forward(const Eigen::VectorXd& q) const;

  /// Geometric Jacobian of the tip. Throws std::invalid_argument on a size mismatch.
  Jacobian jacobian(const Eigen::VectorXd& q, Frame frame) const;

  /// Allocation-free variant for the servo path: `q` holds dof() values,
  /// `out` must be 6 x dof() (not checked here); optionally also returns the tip pose.
  void jacobian_into(const double* q, Frame frame, Eigen::Ref<Jacobian> out,
                     Eigen::Isometry3d* tip_pose = nullptr) const noexcept;
  /// Allocation-free forward kinematics, `q` holds dof() values.
  Eigen::Isometry3d forward_raw(const double* q) const noexcept;

  /// Damped Newton (Levenberg-Marquardt) on the base Jacobian from `seed`.
  IkResult inverse(const Eigen::Isometry3d& target, const Eigen::VectorXd& seed,
                   const IkOptions& options = IkOptions()) const;

  /// rectify_jacobian_fn with user = const Chain*: Jacobian in the tip
  /// frame / in the root frame. Nonzero return on null pointers, n != dof()
  /// or non-finite q.
  static int rectify_jacobian_tool(void* user, const double* q, int n, double* jacobian);
  static int rectify_jacobian_base(void* user, const double* q, int n, double* jacobian);
  /// rectify_fk_fn with user = const Chain*: tip pose in the root frame.
  static int rectify_fk(void* user, const double* q, int n, double position[3], double rotation[9]);

 private:
  enum class JointType { Revolute, Prismatic };
  struct MovableJoint {
    Eigen::Isometry3d parent_to_joint;  // previous movable joint frame (or root) -> this joint frame
    Eigen::Vector3d axis;               // unit, in this joint's frame
    JointType type;
  };

  std::string robot_name_;
  std::string root_link_;
  std::string tip_link_;
  std::vector<MovableJoint> joints_;
  Eigen::Isometry3d last_to_tip_ = Eigen::Isometry3d::Identity();  // fixed tail after the last joint
  std::vector<std::string> joint_names_;
  Eigen::VectorXd lower_, upper_, velocity_limit_;
  std::vector<ChainBody> bodies_;
  std::vector<ChainJoint> movable_joints_;
};

/// The measurement frame of a sensor rigidly mounted on the chain's tip:
/// measurement frame = tip * mount. Pass a `const MountedSensor*` as the
/// librectify callback user pointer.
struct MountedSensor {
  const Chain* chain = nullptr;
  Eigen::Isometry3d mount = Eigen::Isometry3d::Identity();

  /// Jacobian of the measurement-frame origin, expressed in the measurement frame.
  void jacobian_into(const double* q, Eigen::Ref<Jacobian> out) const noexcept;
  /// Measurement-frame pose in the chain's root frame.
  Eigen::Isometry3d forward(const double* q) const noexcept;

  /// rectify_jacobian_fn with user = const MountedSensor*.
  static int rectify_jacobian(void* user, const double* q, int n, double* jacobian);
  /// rectify_fk_fn with user = const MountedSensor*.
  static int rectify_fk(void* user, const double* q, int n, double position[3], double rotation[9]);
};

/// Rotation vector (axis * angle, angle in [0, pi]) of a rotation matrix.
Eigen::Vector3d rotation_log(const Eigen::Matrix3d& rotation);

}  // namespace rectify::control

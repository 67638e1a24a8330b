#include "rectify_sim/bullet_arm.hpp"

#include "rectify_control/kinematics.hpp"

#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/CollisionDispatch/btCollisionDispatcher.h>
#include <BulletCollision/CollisionDispatch/btDefaultCollisionConfiguration.h>
#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <Eigen/Eigenvalues>
#include <urdf_model/model.h>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

namespace rectify::sim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Arm colliders exist only so that Bullet gives the links a simulation
// island; group and mask 0 keep them out of every contact and ray test.
constexpr int kArmCollisionGroup = 0;
constexpr int kArmCollisionMask = 0;
constexpr double kColliderHalfExtent = 0.01;  // m

btVector3 to_bt(const Eigen::Vector3d& v) { return btVector3(btScalar(v.x()), btScalar(v.y()), btScalar(v.z())); }

btQuaternion to_bt_rotation(const Eigen::Matrix3d& rotation) {
  const Eigen::Quaterniond q(rotation);
  return btQuaternion(btScalar(q.x()), btScalar(q.y()), btScalar(q.z()), btScalar(q.w()));
}

Eigen::Vector3d to_eigen(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }

Eigen::Quaterniond to_eigen(const btQuaternion& q) {
  return Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized();
}

Eigen::Matrix3d parallel_axis_term(const Eigen::Vector3d& d) {
  return d.squaredNorm() * Eigen::Matrix3d::Identity() - d * d.transpose();
}

// Mass properties of a rigid group of URDF links, in the group's reference
// frame. Inertia is accumulated about the reference origin and shifted to
// the centre of mass at the end.
struct MassAccumulator {
  double mass = 0.0;
  Eigen::Vector3d first_moment = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia_about_origin = Eigen::Matrix3d::Zero();

  void add(const ChainBody::Member& link) {
    if (!link.has_inertial || link.mass <= 0.0) return;
    const Eigen::Isometry3d ref_T_inertial = link.body_T_link * link.link_T_inertial;
    const Eigen::Matrix3d& tensor = link.inertia;
    const Eigen::Matrix3d& r = ref_T_inertial.linear();
    const Eigen::Vector3d com = ref_T_inertial.translation();
    mass += link.mass;
    first_moment += link.mass * com;
    inertia_about_origin += r * tensor * r.transpose() + link.mass * parallel_axis_term(com);
  }
  Eigen::Vector3d com() const { return mass > 0.0 ? Eigen::Vector3d(first_moment / mass) : Eigen::Vector3d::Zero(); }
  Eigen::Matrix3d inertia_about_com() const { return inertia_about_origin - mass * parallel_axis_term(com()); }
};

// A Bullet body: one URDF link plus every link bolted to it by fixed joints.
struct Segment {
  std::string body_link;                             // its frame is the reference
  std::map<std::string, Eigen::Isometry3d> members;  // ref_T_link
  MassAccumulator mass;
  // Bullet link frame: principal axes at the centre of mass.
  Eigen::Isometry3d ref_T_com = Eigen::Isometry3d::Identity();
  Eigen::Vector3d principal_inertia = Eigen::Vector3d::Zero();
  double bullet_mass = 0.0;
};

// A body of the chain (its links bolted together) as a Bullet body.
Segment segment_of(const ChainBody& body) {
  Segment segment;
  segment.body_link = body.link;
  for (const ChainBody::Member& member : body.members) {
    segment.members[member.link] = member.body_T_link;
    segment.mass.add(member);
  }
  return segment;
}

void finish_mass_properties(Segment& segment, const ArmParams& config) {
  const MassAccumulator& acc = segment.mass;
  if (acc.mass < config.min_link_mass) {
    segment.bullet_mass = config.min_link_mass;
    segment.ref_T_com = Eigen::Isometry3d::Identity();
    if (acc.mass > 0.0) segment.ref_T_com.translation() = acc.com();
    segment.principal_inertia.setConstant(config.min_link_inertia);
    return;
  }
  segment.bullet_mass = acc.mass;
  const Eigen::Matrix3d inertia = acc.inertia_about_com();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Eigen::Vector3d moments = inertia.diagonal();
  const double off_diagonal = std::abs(inertia(0, 1)) + std::abs(inertia(0, 2)) + std::abs(inertia(1, 2));
  // Keep the link's own axes when already principal: no axis permutation.
  if (off_diagonal > 1e-12 * inertia.trace()) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(inertia);
    axes = solver.eigenvectors();
    moments = solver.eigenvalues();
    if (axes.determinant() < 0.0) axes.col(2) = -axes.col(2);
  }
  segment.ref_T_com = Eigen::Isometry3d::Identity();
  segment.ref_T_com.linear() = axes;
  segment.ref_T_com.translation() = acc.com();
  segment.principal_inertia = moments.cwiseMax(config.min_link_inertia);
}

}  // namespace

struct BulletArm::Impl {
  ArmParams config;

  struct JointGeometry {
    // Joint frame in the parent body's reference frame: the joint may hang
    // off a link that is fixed to the parent body.
    Eigen::Isometry3d parent_ref_T_joint = Eigen::Isometry3d::Identity();
    Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // in the child link frame
    bool prismatic = false;
  };
  std::vector<JointGeometry> joints;
  std::vector<std::string> joint_names;
  std::vector<std::string> link_names;
  std::vector<Segment> segments;  // [0] base, [i + 1] Bullet link i
  std::map<std::string, int> segment_of_link;
  Eigen::VectorXd lower, upper, effort, velocity_limit;

  double physics_dt = 0.0;
  double servo_dt = 0.0;
  int substeps_per_tick = 0;

  // Owned Bullet objects, destroyed in reverse order of creation.
  std::unique_ptr<btDefaultCollisionConfiguration> collision_config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btDbvtBroadphase> broadphase;
  std::unique_ptr<btMultiBodyConstraintSolver> solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> world;
  std::unique_ptr<btBoxShape> collider_shape;
  std::unique_ptr<btMultiBody> body;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders;
  std::vector<std::unique_ptr<btMultiBodyJointMotor>> motors;
  std::vector<std::unique_ptr<btMultiBodyJointLimitConstraint>> limit_constraints;
  btAlignedObjectArray<btQuaternion> scratch_rotations;
  btAlignedObjectArray<btVector3> scratch_origins;

  // Servo interpolation state.
  Eigen::VectorXd pending_command;  // last set_command (clamped)
  Eigen::VectorXd lagged_command;   // after the optional first-order lag
  Eigen::VectorXd tick_start;       // motor target at the start of the tick
  Eigen::VectorXd tick_end;         // motor target at the end of the tick
  Eigen::VectorXd last_torques;
  int substep = 0;
  std::int64_t ticks = 0;
  std::int64_t steps = 0;

  Impl(const Chain& chain, const ArmParams& cfg);
  ~Impl();
  void build_chain(const Chain& chain);
  void build_bullet();
  Eigen::VectorXd clamp_to_limits(const Eigen::VectorXd& q) const;
  void check_size(const Eigen::VectorXd& q, const char* what) const;
  void refresh_kinematics();
  std::vector<Eigen::Isometry3d> world_T_com() const;
  void step();
};

BulletArm::Impl::Impl(const Chain& chain, const ArmParams& cfg) : config(cfg) {
  // The chain's URDF was checked (validate_urdf) when it was read: a bad
  // number would not fail here, a zero mass would become min_link_mass, an
  // inverted limit no limit at all.
  if (chain.root_link() != config.base_link || chain.tip_link() != config.tool_link)
    throw std::invalid_argument("BulletArm: the chain runs from '" + chain.root_link() + "' to '" + chain.tip_link() +
                                "', the parameters ask for '" + config.base_link + "' to '" + config.tool_link + "'");
  if (!(config.physics_rate_hz > 0.0) || !(config.servo_rate_hz > 0.0))
    throw std::invalid_argument("BulletArm: rates must be positive");
  const double ratio = config.physics_rate_hz / config.servo_rate_hz;
  substeps_per_tick = static_cast<int>(std::lround(ratio));
  if (substeps_per_tick < 1 || std::abs(ratio - substeps_per_tick) > 1e-9)
    throw std::invalid_argument("BulletArm: servo rate must divide the physics rate");
  if (config.solver_iterations < 1) throw std::invalid_argument("BulletArm: solver_iterations must be >= 1");
  physics_dt = 1.0 / config.physics_rate_hz;
  servo_dt = substeps_per_tick * physics_dt;
  build_chain(chain);
  build_bullet();
}

BulletArm::Impl::~Impl() {
  if (!world) return;
  for (auto& motor : motors) world->removeMultiBodyConstraint(motor.get());
  for (auto& limit : limit_constraints) world->removeMultiBodyConstraint(limit.get());
  for (auto& collider : colliders) world->removeCollisionObject(collider.get());
  if (body) world->removeMultiBody(body.get());
}

// The Bullet bodies and joints from the chain's (Chain::bodies(),
// Chain::movable_joints()): the URDF is walked once, by Chain.
void BulletArm::Impl::build_chain(const Chain& chain) {
  const std::vector<ChainJoint>& moving = chain.movable_joints();
  const int n = static_cast<int>(moving.size());
  lower.setConstant(n, -kInf);
  upper.setConstant(n, kInf);
  effort.resize(n);
  velocity_limit.setConstant(n, kInf);

  for (const ChainBody& chain_body : chain.bodies()) segments.push_back(segment_of(chain_body));
  for (int i = 0; i < n; ++i) {
    const ChainJoint& joint = moving[i];
    joint_names.push_back(joint.name);
    link_names.push_back(joint.child_link);
    JointGeometry geometry;
    geometry.parent_ref_T_joint = joint.parent_body_T_joint;
    geometry.axis = joint.axis;
    if (!(geometry.axis.norm() > 0.0))
      throw std::invalid_argument("BulletArm: joint '" + joint.name + "' has a zero axis");
    geometry.prismatic = joint.prismatic;
    joints.push_back(geometry);
    double effort_limit = config.default_effort_limit;
    if (joint.has_limits) {
      if (!joint.continuous && joint.lower < joint.upper) {
        lower[i] = joint.lower;
        upper[i] = joint.upper;
      }
      if (joint.effort > 0.0) effort_limit = joint.effort;
      if (joint.velocity > 0.0) velocity_limit[i] = joint.velocity;
    }
    effort[i] = effort_limit * config.effort_scale;
  }
  for (int s = 0; s <= n; ++s) {
    for (const auto& member : segments[s].members) segment_of_link[member.first] = s;
    if (s > 0) finish_mass_properties(segments[s], config);
  }
  // The base is fixed: its frame is the root link frame and its mass is inert.
  segments[0].bullet_mass = std::max(segments[0].mass.mass, 1.0);
  segments[0].principal_inertia.setOnes();
}

void BulletArm::Impl::build_bullet() {
  collision_config = std::make_unique<btDefaultCollisionConfiguration>();
  dispatcher = std::make_unique<btCollisionDispatcher>(collision_config.get());
  broadphase = std::make_unique<btDbvtBroadphase>();
  solver = std::make_unique<btMultiBodyConstraintSolver>();
  world = std::make_unique<btMultiBodyDynamicsWorld>(dispatcher.get(), broadphase.get(), solver.get(),
                                                     collision_config.get());
  world->setGravity(btVector3(0, 0, btScalar(config.gravity ? config.gravity_z_m_s2 : 0.0)));
  world->getSolverInfo().m_numIterations = config.solver_iterations;

  const int n = static_cast<int>(joint_names.size());
  body = std::make_unique<btMultiBody>(n, btScalar(segments[0].bullet_mass), to_bt(segments[0].principal_inertia),
                                       /*fixedBase=*/true, /*canSleep=*/false);
  btTransform base;
  base.setOrigin(to_bt(Eigen::Vector3d(config.base_pose.translation())));
  base.setRotation(to_bt_rotation(config.base_pose.linear()));
  body->setBaseWorldTransform(base);

  for (int i = 0; i < n; ++i) {
    const Segment& parent = segments[i];
    const Segment& child = segments[i + 1];
    const Eigen::Isometry3d& parent_ref_T_joint = joints[i].parent_ref_T_joint;
    const Eigen::Isometry3d parent_com_T_ref = i == 0 ? Eigen::Isometry3d::Identity() : parent.ref_T_com.inverse();
    const Eigen::Isometry3d parent_com_T_joint = parent_com_T_ref * parent_ref_T_joint;
    const Eigen::Matrix3d com_R_ref = child.ref_T_com.linear().transpose();
    const Eigen::Matrix3d rot_parent_to_this = com_R_ref * parent_com_T_joint.linear().transpose();
    const Eigen::Vector3d axis = (com_R_ref * joints[i].axis).normalized();
    const Eigen::Vector3d parent_com_to_pivot = parent_com_T_joint.translation();
    const Eigen::Vector3d pivot_to_com = com_R_ref * child.ref_T_com.translation();
    if (joints[i].prismatic) {
      body->setupPrismatic(i, btScalar(child.bullet_mass), to_bt(child.principal_inertia), i - 1,
                           to_bt_rotation(rot_parent_to_this), to_bt(axis), to_bt(parent_com_to_pivot),
                           to_bt(pivot_to_com), true);
    } else {
      body->setupRevolute(i, btScalar(child.bullet_mass), to_bt(child.principal_inertia), i - 1,
                          to_bt_rotation(rot_parent_to_this), to_bt(axis), to_bt(parent_com_to_pivot),
                          to_bt(pivot_to_com), true);
    }
  }
  body->finalizeMultiDof();
  body->setLinearDamping(0);
  body->setAngularDamping(0);
  body->setUseGyroTerm(true);
  body->setHasSelfCollision(false);
  body->setCanSleep(false);
  world->addMultiBody(body.get());

  if (config.link_colliders) {
    collider_shape = std::make_unique<btBoxShape>(
        btVector3(btScalar(kColliderHalfExtent), btScalar(kColliderHalfExtent), btScalar(kColliderHalfExtent)));
    for (int i = -1; i < n; ++i) {
      auto collider = std::make_unique<btMultiBodyLinkCollider>(body.get(), i);
      collider->setCollisionShape(collider_shape.get());
      collider->setActivationState(DISABLE_DEACTIVATION);
      world->addCollisionObject(collider.get(), kArmCollisionGroup, kArmCollisionMask);
      if (i < 0)
        body->setBaseCollider(collider.get());
      else
        body->getLink(i).m_collider = collider.get();
      colliders.push_back(std::move(collider));
    }
  }

  for (int i = 0; i < n; ++i) {
    auto motor = std::make_unique<btMultiBodyJointMotor>(body.get(), i, btScalar(0), btScalar(effort[i] * physics_dt));
    motor->finalizeMultiDof();  // allocates the impulse read-back even if never solved
    motor->setPositionTarget(0, 0);
    motor->setVelocityTarget(0, 1);
    world->addMultiBodyConstraint(motor.get());
    motors.push_back(std::move(motor));
    if (config.joint_limits && std::isfinite(lower[i])) {
      auto limit =
          std::make_unique<btMultiBodyJointLimitConstraint>(body.get(), i, btScalar(lower[i]), btScalar(upper[i]));
      limit->finalizeMultiDof();
      world->addMultiBodyConstraint(limit.get());
      limit_constraints.push_back(std::move(limit));
    }
  }
  last_torques.setZero(n);
}

Eigen::VectorXd BulletArm::Impl::clamp_to_limits(const Eigen::VectorXd& q) const {
  if (!config.clamp_targets_to_limits) return q;
  return q.cwiseMax(lower).cwiseMin(upper);
}

void BulletArm::Impl::check_size(const Eigen::VectorXd& q, const char* what) const {
  if (q.size() != static_cast<Eigen::Index>(joint_names.size()))
    throw std::invalid_argument(std::string("BulletArm::") + what + ": expected " + std::to_string(joint_names.size()) +
                                " joints, got " + std::to_string(q.size()));
  if (!q.allFinite()) throw std::invalid_argument(std::string("BulletArm::") + what + ": non-finite value");
}

void BulletArm::Impl::refresh_kinematics() {
  body->forwardKinematics(scratch_rotations, scratch_origins);
  body->updateCollisionObjectWorldTransforms(scratch_rotations, scratch_origins);
}

// Centre-of-mass frames of the Bullet links in the world ([0] is the base
// frame), walked from the joint state in double precision.
std::vector<Eigen::Isometry3d> BulletArm::Impl::world_T_com() const {
  const int n = body->getNumLinks();
  std::vector<Eigen::Quaterniond> local_R_world(n + 1);
  std::vector<Eigen::Isometry3d> out(n + 1, Eigen::Isometry3d::Identity());
  local_R_world[0] = to_eigen(body->getWorldToBaseRot());
  out[0].linear() = local_R_world[0].conjugate().toRotationMatrix();
  out[0].translation() = to_eigen(body->getBasePos());
  for (int k = 0; k < n; ++k) {
    const int parent = body->getParent(k) + 1;
    local_R_world[k + 1] = (to_eigen(body->getParentToLocalRot(k)) * local_R_world[parent]).normalized();
    const Eigen::Matrix3d world_R_local = local_R_world[k + 1].conjugate().toRotationMatrix();
    out[k + 1].linear() = world_R_local;
    out[k + 1].translation() = out[parent].translation() + world_R_local * to_eigen(body->getRVector(k));
  }
  return out;
}

void BulletArm::Impl::step() {
  const int n = static_cast<int>(motors.size());
  if (substep == 0) {
    if (config.command_lag_s > 0.0) {
      const double alpha = 1.0 - std::exp(-servo_dt / config.command_lag_s);
      lagged_command += alpha * (pending_command - lagged_command);
    } else {
      lagged_command = pending_command;
    }
    tick_start = tick_end;
    tick_end = lagged_command;
  }
  // Linear interpolation across the tick with its slope as velocity
  // feed-forward: asking for the start-of-step target plus one step of
  // feed-forward lands on the interpolated target at the end of the step.
  const double fraction = static_cast<double>(substep) / substeps_per_tick;
  for (int i = 0; i < n; ++i) {
    const double delta = tick_end[i] - tick_start[i];
    const double target = tick_start[i] + fraction * delta;
    const double error = target - body->getJointPos(i);
    double feedback = config.motor_position_gain * error / physics_dt;
    if (config.braking_acceleration > 0.0) {
      const double brakeable = std::sqrt(2.0 * config.braking_acceleration * std::abs(error));
      feedback = std::copysign(std::min(std::abs(feedback), brakeable), feedback);
    }
    double velocity = feedback + (config.velocity_feedforward ? delta / servo_dt : 0.0);
    if (config.limit_velocity) velocity = std::clamp(velocity, -velocity_limit[i], velocity_limit[i]);
    // Position gain 0 in Bullet's motor: it then enforces exactly this velocity.
    motors[i]->setPositionTarget(btScalar(target), 0);
    motors[i]->setVelocityTarget(btScalar(velocity), 1);
  }
  world->stepSimulation(btScalar(physics_dt), 0);
  for (int i = 0; i < n; ++i) last_torques[i] = motors[i]->getAppliedImpulse(0) / physics_dt;
  ++steps;
  if (++substep == substeps_per_tick) {
    substep = 0;
    ++ticks;
  }
}

BulletArm::BulletArm(const Chain& chain, const ArmParams& config) : impl_(std::make_unique<Impl>(chain, config)) {
  reset(Eigen::VectorXd::Zero(num_joints()).cwiseMax(impl_->lower).cwiseMin(impl_->upper));
}

namespace {

// The chain of a model, the links named as BulletArm names them.
Chain chain_of(const urdf::ModelInterface& model, const ArmParams& config) {
  if (!model.getLink(config.base_link))
    throw std::invalid_argument("BulletArm: no root link '" + config.base_link + "'");
  if (!model.getLink(config.tool_link))
    throw std::invalid_argument("BulletArm: no tip link '" + config.tool_link + "'");
  return Chain(model, config.base_link, config.tool_link);
}

}  // namespace

BulletArm::BulletArm(const urdf::ModelInterface& model, const ArmParams& config)
    : BulletArm(chain_of(model, config), config) {}

BulletArm BulletArm::from_urdf_file(const std::string& path, const ArmParams& config) {
  const auto model = urdf::parseURDFFile(path);
  if (!model) throw std::runtime_error("BulletArm: cannot parse URDF file '" + path + "'");
  validate_urdf(*model, "URDF file '" + path + "'");
  return BulletArm(*model, config);
}

BulletArm BulletArm::from_urdf_string(const std::string& xml, const ArmParams& config) {
  const auto model = urdf::parseURDF(xml);
  if (!model) throw std::runtime_error("BulletArm: cannot parse URDF string");
  return BulletArm(*model, config);
}

BulletArm::BulletArm(BulletArm&&) noexcept = default;
BulletArm& BulletArm::operator=(BulletArm&&) noexcept = default;
BulletArm::~BulletArm() = default;

int BulletArm::num_joints() const { return static_cast<int>(impl_->joint_names.size()); }
const std::vector<std::string>& BulletArm::joint_names() const { return impl_->joint_names; }
const std::vector<std::string>& BulletArm::link_names() const { return impl_->link_names; }
const Eigen::VectorXd& BulletArm::lower_limits() const { return impl_->lower; }
const Eigen::VectorXd& BulletArm::upper_limits() const { return impl_->upper; }
const Eigen::VectorXd& BulletArm::effort_limits() const { return impl_->effort; }
const Eigen::VectorXd& BulletArm::velocity_limits() const { return impl_->velocity_limit; }
const ArmParams& BulletArm::config() const { return impl_->config; }

double BulletArm::link_mass(int link_index) const {
  if (link_index < 0 || link_index >= num_joints()) throw std::out_of_range("BulletArm::link_mass: bad link index");
  return impl_->body->getLinkMass(link_index);
}

void BulletArm::reset(const Eigen::VectorXd& q) {
  Impl& m = *impl_;
  m.check_size(q, "reset");
  for (int i = 0; i < num_joints(); ++i) {
    m.body->setJointPos(i, btScalar(q[i]));
    m.body->setJointVel(i, 0);
  }
  m.body->clearForcesAndTorques();
  m.body->clearVelocities();
  // Hold exactly what the encoders read (q rounded to Bullet's precision).
  const Eigen::VectorXd held = m.clamp_to_limits(joint_positions());
  m.pending_command = m.lagged_command = m.tick_start = m.tick_end = held;
  m.last_torques.setZero();
  m.substep = 0;
  m.refresh_kinematics();
}

void BulletArm::set_command(const Eigen::VectorXd& q_cmd) {
  impl_->check_size(q_cmd, "set_command");
  impl_->pending_command = impl_->clamp_to_limits(q_cmd);
}

void BulletArm::step_servo_tick() {
  do {
    impl_->step();
  } while (impl_->substep != 0);
}

void BulletArm::step_physics() { impl_->step(); }

Eigen::VectorXd BulletArm::joint_positions() const {
  Eigen::VectorXd q(num_joints());
  for (int i = 0; i < num_joints(); ++i) q[i] = impl_->body->getJointPos(i);
  return q;
}

Eigen::VectorXd BulletArm::joint_velocities() const {
  Eigen::VectorXd v(num_joints());
  for (int i = 0; i < num_joints(); ++i) v[i] = impl_->body->getJointVel(i);
  return v;
}

Eigen::VectorXd BulletArm::motor_torques() const { return impl_->last_torques; }
const Eigen::VectorXd& BulletArm::servo_target() const { return impl_->tick_end; }

bool BulletArm::has_link(const std::string& urdf_link) const { return impl_->segment_of_link.count(urdf_link) != 0; }

Eigen::Isometry3d BulletArm::link_pose(const std::string& urdf_link) const {
  const auto found = impl_->segment_of_link.find(urdf_link);
  if (found == impl_->segment_of_link.end())
    throw std::invalid_argument("BulletArm::link_pose: link '" + urdf_link + "' is not part of the simulated chain");
  const int s = found->second;
  const Segment& segment = impl_->segments[s];
  const Eigen::Isometry3d world_T_com = impl_->world_T_com()[s];
  // The base frame is the root link frame; link frames sit at the COM.
  const Eigen::Isometry3d world_T_ref = s == 0 ? world_T_com : world_T_com * segment.ref_T_com.inverse();
  return world_T_ref * segment.members.at(urdf_link);
}

Eigen::Isometry3d BulletArm::link_pose(int link_index) const {
  if (link_index < -1 || link_index >= num_joints()) throw std::out_of_range("BulletArm::link_pose: bad link index");
  return link_pose(impl_->segments[link_index + 1].body_link);
}

Eigen::Isometry3d BulletArm::tip_pose() const { return link_pose(impl_->config.tool_link); }

double BulletArm::physics_dt() const { return impl_->physics_dt; }
double BulletArm::servo_dt() const { return impl_->servo_dt; }
int BulletArm::physics_steps_per_servo_tick() const { return impl_->substeps_per_tick; }
double BulletArm::sim_time() const { return impl_->steps * impl_->physics_dt; }
std::int64_t BulletArm::servo_ticks() const { return impl_->ticks; }
std::int64_t BulletArm::physics_steps() const { return impl_->steps; }

btMultiBodyDynamicsWorld& BulletArm::world() { return *impl_->world; }
const btMultiBodyDynamicsWorld& BulletArm::world() const { return *impl_->world; }
btMultiBody& BulletArm::multibody() { return *impl_->body; }

}  // namespace rectify::sim

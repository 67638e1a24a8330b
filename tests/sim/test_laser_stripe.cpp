// The laser stripe by the plane cut (LaserSensor::RayTrace::kPlaneCut, the
// default) against Bullet's full-world ray test per ray (kWorldRayTest, the
// reference): the same profiles and measurements on straight, wavy, arc and
// tilted workpieces, and the same collision filter with other objects about.
#include "rectify_control/seam.hpp"
#include "rectify_sim/laser_sensor.hpp"
#include "rectify_sim/workpiece.hpp"

#include <btBulletCollisionCommon.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

namespace rs = rectify::sim;
using Eigen::Isometry3d;
using Eigen::Vector3d;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kMm = 1e-3;

// Bullet casts in float (its ray's ends rounded ~1 m from the origin), the
// plane cut in double on the same float vertices.
constexpr double kPointTolerance = 3e-6;  // m
// On the twisted plates a ray within Bullet's edge tolerance of a quad's
// diagonal takes the other triangle's normal (0.03 degrees apart).
constexpr double kNormalTolerance = 1e-3;
// An edge refinement ray within Bullet's edge tolerance of an edge (under
// 0.1 um, workpiece.cpp) may land on the other side: one bisection step.
constexpr double kEdgeTolerance = 1e-6;  // m
constexpr double kRxTolerance = 1e-5;    // rad

struct World {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btCollisionWorld world{&dispatcher, &broadphase, &config};
};

rs::LaserSensorParams exact_params() {
  rs::LaserSensorParams p;
  p.invalid_rate = 0.0;
  return p;
}

// Tool pose with the seam at (0, dy, dz) of the sensor, turned by yaw then roll from the seam frame.
Isometry3d tool_pose(const Isometry3d& frame, double dy, double dz, double yaw, double roll) {
  Isometry3d pose = Isometry3d::Identity();
  pose.linear() = frame.linear() * Eigen::AngleAxisd(yaw, Vector3d::UnitZ()).toRotationMatrix() *
                  Eigen::AngleAxisd(roll, Vector3d::UnitX()).toRotationMatrix();
  pose.translation() = frame.translation() - pose.linear() * Vector3d(0.0, dy, dz);
  return pose;
}

struct Worst {
  double point = 0.0, normal = 0.0, edge = 0.0, rx = 0.0;
  int frames = 0, valid = 0, hits = 0;
};

// One frame by both methods: the same status and rays, the fan's points
// alike point by point, the seam alike.
void expect_same_frame(const btCollisionWorld& world, const rs::LaserSensorParams& params, const Isometry3d& pose,
                       Worst& worst) {
  rs::LaserSensor fast(params), reference(params);
  reference.set_ray_trace(rs::LaserSensor::RayTrace::kWorldRayTest);
  ASSERT_EQ(fast.ray_trace(), rs::LaserSensor::RayTrace::kPlaneCut);
  const rs::SeamMeasurement a = fast.measure(world, pose, 0);
  const rs::SeamMeasurement b = reference.measure(world, pose, 0);
  ++worst.frames;
  ASSERT_EQ(a.status, b.status) << rs::seam_frame_status_name(a.status) << " vs "
                                << rs::seam_frame_status_name(b.status);
  EXPECT_EQ(a.valid_mask, b.valid_mask);
  EXPECT_EQ(a.rays_cast, b.rays_cast);
  const auto& pa = fast.last_profile();
  const auto& pb = reference.last_profile();
  ASSERT_EQ(pa.size(), pb.size());
  for (std::size_t i = 0; i < pa.size(); ++i) {
    SCOPED_TRACE(testing::Message() << "ray " << i);
    ASSERT_EQ(pa[i].hit, pb[i].hit);
    EXPECT_EQ(pa[i].ray_param, pb[i].ray_param);
    if (!pa[i].hit) continue;
    ++worst.hits;
    EXPECT_EQ(pa[i].plate_like, pb[i].plate_like);
    if (a.status == rs::SeamFrameStatus::kOk) {  // an invalid frame's labels are the finder's scratch
      EXPECT_EQ(pa[i].label, pb[i].label);
    }
    const double dp = std::max(std::abs(pa[i].y - pb[i].y), std::abs(pa[i].z - pb[i].z));
    const double dn = std::max(std::abs(pa[i].normal_y - pb[i].normal_y), std::abs(pa[i].normal_z - pb[i].normal_z));
    EXPECT_LE(dp, kPointTolerance);
    EXPECT_LE(dn, kNormalTolerance);
    worst.point = std::max(worst.point, dp);
    worst.normal = std::max(worst.normal, dn);
  }
  if (a.status != rs::SeamFrameStatus::kOk) return;
  ++worst.valid;
  const double de = std::max(std::abs(a.offset[1] - b.offset[1]), std::abs(a.offset[2] - b.offset[2]));
  EXPECT_LE(de, kEdgeTolerance);
  EXPECT_LE(std::abs(a.offset[3] - b.offset[3]), kRxTolerance);
  EXPECT_NEAR(a.quality, b.quality, 1e-3);
  worst.edge = std::max(worst.edge, de);
  worst.rx = std::max(worst.rx, std::abs(a.offset[3] - b.offset[3]));
}

void report(const char* name, const Worst& w) {
  std::printf(
      "[ info ] %s: %d frames (%d valid, %d fan hits): worst point %.3g um, normal %.3g, seam %.3g um, rx %.3g urad\n",
      name, w.frames, w.valid, w.hits, w.point / kMm * 1e3, w.normal, w.edge / kMm * 1e3, w.rx * 1e6);
}

// Poses about the seam point at s: lateral and height offsets, yaw up to the
// paper run's ~39 degrees (the laser line across the seam at a slant), roll.
// The offsets keep the fan's rays off the mesh's edges: a ray within float
// rounding of an edge may take either face in either method (with dy = 0
// and no roll the middle ray runs down the edge face, and Bullet's edge
// tolerance puts it on the upper plate, the cut on the lower: 3 mm apart).
// The refinement rays still probe the edges, to 0.3 um.
void compare_along(const rs::Seam& seam, const rs::WorkpieceParams& wp, const std::vector<double>& stations,
                   const char* name, double look_ahead = 0.0) {
  World w;
  rs::Workpiece workpiece(seam, wp);
  workpiece.add_to(w.world);
  rs::LaserSensorParams params = exact_params();
  params.look_ahead_m = look_ahead;
  const rs::LaserSensor helper(params);
  Worst worst;
  for (const double s : stations)
    for (const double dy : {-14.9, -2.43, 0.7, 9.13})
      for (const double dz : {-9.7, 0.3, 6.1})
        for (const double yaw : {-3.0, 0.0, 2.0, 39.0})
          for (const double roll : {0.0, 4.0}) {
            SCOPED_TRACE(testing::Message()
                         << name << ": s " << s << " dy " << dy << " dz " << dz << " yaw " << yaw << " roll " << roll);
            const Isometry3d tool = tool_pose(seam.frame(s), dy * kMm, dz * kMm, yaw * kDeg, roll * kDeg);
            expect_same_frame(w.world, params, helper.sensor_pose_from_tool_point(tool), worst);
          }
  report(name, worst);
  EXPECT_GT(worst.valid, worst.frames / 2) << "the comparison is mostly of valid frames";
}

// The paper's seam: 500 mm, wavy (a station every 0.26 mm).
rs::Seam paper_wavy_seam() {
  rs::Waviness wav;
  wav.amplitude = 0.03 * kMm;
  wav.wavelength = 0.02;
  wav.seed = 7;
  return rs::Seam::straight(Vector3d(1.0, -0.25, 0.25), Vector3d(1.0, 0.25, 0.25), Vector3d::UnitZ(), wav);
}

}  // namespace

// Straight seam at 25 degrees to the world axes, the upper plate on either
// side (edge face seen and in shadow).
TEST(LaserStripe, PlaneCutMatchesWorldRayTestOnStraightSeam) {
  const Vector3d start(0.9, -0.2, 0.15), dir(std::cos(25 * kDeg), std::sin(25 * kDeg), 0.0);
  const rs::Seam seam = rs::Seam::straight(start, start + 0.5 * dir);
  for (const int side : {+1, -1}) {
    rs::WorkpieceParams wp;
    wp.upper_side = side;
    compare_along(seam, wp, {0.03, 0.2, 0.47}, side > 0 ? "straight, upper +" : "straight, upper -");
  }
}

// The paper's seam: wavy (a station every 0.26 mm), and with look-ahead.
TEST(LaserStripe, PlaneCutMatchesWorldRayTestOnWavySeam) {
  const rs::Seam seam = paper_wavy_seam();
  compare_along(seam, {}, {0.1, 0.3}, "wavy");
  compare_along(seam, {}, {0.25}, "wavy, look-ahead 35 mm", 0.035);
}

// A 200 mm radius arc between two lines.
TEST(LaserStripe, PlaneCutMatchesWorldRayTestOnArc) {
  const rs::Seam seam = rs::SeamPathBuilder(Vector3d(0.6, -0.2, 0.05), Vector3d::UnitX())
                            .line(0.05)
                            .arc(0.2, 90 * kDeg)
                            .line(0.05)
                            .build();
  compare_along(seam, {}, {0.03, 0.12, 0.2, 0.3}, "arc");
}

// Plates rolled about the seam from -3 to +5 degrees along it.
TEST(LaserStripe, PlaneCutMatchesWorldRayTestOnTiltedPlates) {
  const Vector3d start(0.9, -0.2, 0.15), dir(std::cos(25 * kDeg), std::sin(25 * kDeg), 0.0);
  const rs::Seam seam =
      rs::Seam::straight(start, start + 0.5 * dir, Vector3d::UnitZ(), {}, rs::PlateTilt{-3.0 * kDeg, 5.0 * kDeg});
  compare_along(seam, {}, {0.05, 0.377}, "tilted");
}

// Objects outside the sensor's filter (the arm's links: group 0, mask 0; a
// default-group object that collides with everything; a mesh in another
// group) in the fan's path change nothing, bit for bit.
TEST(LaserStripe, OtherCollisionGroupsDoNotChangeTheProfile) {
  World w;
  const Vector3d start(0.9, -0.2, 0.15), dir(std::cos(25 * kDeg), std::sin(25 * kDeg), 0.0);
  const rs::Seam seam = rs::Seam::straight(start, start + 0.5 * dir);
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  const rs::LaserSensor helper(exact_params());
  const Isometry3d pose =
      helper.sensor_pose_from_tool_point(tool_pose(seam.frame(0.2), 3.0 * kMm, 1.0 * kMm, 5 * kDeg, 0.0));
  rs::LaserSensor alone(exact_params());
  const rs::SeamMeasurement before = alone.measure(w.world, pose, 0);
  ASSERT_EQ(before.status, rs::SeamFrameStatus::kOk);
  const std::vector<rs::ProfilePoint> profile_before = alone.last_profile();

  // Boxes across the fan at 60 and 100 mm from the emitter, and the other workpiece's mesh in the plates' place.
  btBoxShape box(btVector3(0.05, 0.05, 0.002));
  rs::Workpiece other(rs::Seam::straight(start + Vector3d(0, 0, 0.01), start + Vector3d(0, 0, 0.01) + 0.5 * dir));
  std::vector<std::unique_ptr<btCollisionObject>> blockers;
  for (const double z : {0.06, 0.10}) {
    auto obj = std::make_unique<btCollisionObject>();
    obj->setCollisionShape(&box);
    const Vector3d c = pose * Vector3d(0.0, 0.0, z);
    obj->setWorldTransform(btTransform(btQuaternion::getIdentity(), btVector3(c.x(), c.y(), c.z())));
    blockers.push_back(std::move(obj));
  }
  w.world.addCollisionObject(blockers[0].get(), 0, 0);  // as BulletArm's link colliders
  w.world.addCollisionObject(blockers[1].get(), btBroadphaseProxy::DefaultFilter, btBroadphaseProxy::AllFilter);
  auto other_object = std::make_unique<btCollisionObject>();
  other_object->setCollisionShape(const_cast<btCollisionShape*>(other.collision_object().getCollisionShape()));
  w.world.addCollisionObject(other_object.get(), btBroadphaseProxy::StaticFilter, btBroadphaseProxy::AllFilter);

  for (const auto trace : {rs::LaserSensor::RayTrace::kPlaneCut, rs::LaserSensor::RayTrace::kWorldRayTest}) {
    rs::LaserSensor sensor(exact_params());
    sensor.set_ray_trace(trace);
    const rs::SeamMeasurement m = sensor.measure(w.world, pose, 0);
    SCOPED_TRACE(trace == rs::LaserSensor::RayTrace::kPlaneCut ? "plane cut" : "world ray test");
    if (trace == rs::LaserSensor::RayTrace::kPlaneCut) {
      ASSERT_EQ(m.status, before.status);
      for (int k = 0; k < 6; ++k) EXPECT_EQ(m.offset[k], before.offset[k]);
      EXPECT_EQ(m.quality, before.quality);
      EXPECT_EQ(m.rays_cast, before.rays_cast);
      const auto& p = sensor.last_profile();
      for (std::size_t i = 0; i < p.size(); ++i) {
        EXPECT_EQ(p[i].hit, profile_before[i].hit) << i;
        EXPECT_EQ(p[i].y, profile_before[i].y) << i;
        EXPECT_EQ(p[i].z, profile_before[i].z) << i;
        EXPECT_EQ(p[i].normal_y, profile_before[i].normal_y) << i;
      }
    } else {
      ASSERT_EQ(m.status, rs::SeamFrameStatus::kOk);
      EXPECT_NEAR(m.offset[1], before.offset[1], kEdgeTolerance);
    }
  }
  // A plain ray test does see them.
  const Vector3d from = pose.translation(), to = pose * Vector3d(0.0, 0.0, 0.17);
  btCollisionWorld::ClosestRayResultCallback plain(btVector3(from.x(), from.y(), from.z()),
                                                   btVector3(to.x(), to.y(), to.z()));
  w.world.rayTest(plain.m_rayFromWorld, plain.m_rayToWorld, plain);
  ASSERT_TRUE(plain.hasHit());
  EXPECT_NE(plain.m_collisionObject, &workpiece.collision_object());
  for (auto& obj : blockers) w.world.removeCollisionObject(obj.get());
  w.world.removeCollisionObject(other_object.get());
}

// Objects in the sensor's group are seen as the reference sees them: a box
// (not concave: Bullet's ray test against it alone) across part of the fan,
// one nearer than the range window (its rays give no point), and a tilted,
// moved mesh quad (the plane cut in its own frame).
TEST(LaserStripe, ObjectsInTheSensorsGroupAreSeenAsByTheReference) {
  World w;
  const Vector3d start(0.9, -0.2, 0.15), dir(std::cos(25 * kDeg), std::sin(25 * kDeg), 0.0);
  const rs::Seam seam = rs::Seam::straight(start, start + 0.5 * dir);
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  const rs::LaserSensor helper(exact_params());
  const Isometry3d pose =
      helper.sensor_pose_from_tool_point(tool_pose(seam.frame(0.2), -6.0 * kMm, 0.0, 2 * kDeg, 0.0));
  rs::LaserSensor alone(exact_params());
  alone.measure(w.world, pose, 0);
  const std::vector<rs::ProfilePoint> profile_alone = alone.last_profile();

  btBoxShape box(btVector3(0.004, 0.004, 0.002)), small_box(btVector3(0.0015, 0.004, 0.002));
  box.setMargin(0.0005);  // Bullet's default 40 mm would round them into spheres
  small_box.setMargin(0.0005);
  btTriangleMesh quad_mesh;
  quad_mesh.addTriangle(btVector3(-0.01, -0.01, 0), btVector3(0.01, -0.01, 0), btVector3(0.01, 0.01, 0));
  quad_mesh.addTriangle(btVector3(-0.01, -0.01, 0), btVector3(0.01, 0.01, 0), btVector3(-0.01, 0.01, 0));
  btBvhTriangleMeshShape quad(&quad_mesh, true);
  struct Placed {
    btCollisionShape* shape;
    Vector3d at;  // sensor frame
    double tilt;  // about the sensor's x and y, rad
  };
  const Placed placed[] = {
      {&box, {0.0, 0.012, 0.110}, 0.3}, {&small_box, {0.0, -0.0085, 0.05}, 0.0}, {&quad, {0.002, -0.004, 0.105}, 0.5}};
  std::vector<std::unique_ptr<btCollisionObject>> objects;
  for (const Placed& p : placed) {
    auto obj = std::make_unique<btCollisionObject>();
    obj->setCollisionShape(p.shape);
    const Eigen::Matrix3d r =
        pose.linear() * Eigen::AngleAxisd(p.tilt, Vector3d(1, 1, 0).normalized()).toRotationMatrix();
    const Eigen::Quaterniond q(r);
    const Vector3d c = pose * p.at;
    obj->setWorldTransform(btTransform(btQuaternion(q.x(), q.y(), q.z(), q.w()), btVector3(c.x(), c.y(), c.z())));
    w.world.addCollisionObject(obj.get(), rs::kWorkpieceCollisionGroup, rs::kSensorRayCollisionGroup);
    objects.push_back(std::move(obj));
  }
  Worst worst;
  expect_same_frame(w.world, exact_params(), pose, worst);
  report("extra objects", worst);

  // They are in view: the profile differs from the workpiece's alone where they stand.
  rs::LaserSensor sensor(exact_params());
  sensor.measure(w.world, pose, 0);
  int changed = 0, lost = 0;
  for (std::size_t i = 0; i < profile_alone.size(); ++i) {
    const rs::ProfilePoint& a = sensor.last_profile()[i];
    if (a.hit != profile_alone[i].hit) ++lost;
    if (a.hit && profile_alone[i].hit && std::abs(a.z - profile_alone[i].z) > 1e-3) ++changed;
  }
  EXPECT_GT(changed, 10);  // the tilted box and the quad
  EXPECT_GT(lost, 5);      // the near box
  for (auto& obj : objects) w.world.removeCollisionObject(obj.get());
}

// The triangles a sensor keeps near its fan between frames (a BVH query
// every few millimetres, not every frame) cut as a fresh sensor's query
// does, bit for bit: walking along the seam, jumping back and forth, turning,
// and after the workpiece itself has moved. (The jumps fail if the kept
// triangles serve a fan outside the box they were found with.)
TEST(LaserStripe, KeptTrianglesCutAsAFreshQuery) {
  const rs::Seam seam = paper_wavy_seam();
  World w;
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  const rs::LaserSensorParams params = exact_params();
  rs::LaserSensor walker(params);
  int frames = 0, valid = 0;
  const auto same_as_fresh = [&](double s, double yaw_deg) {
    SCOPED_TRACE(testing::Message() << "s " << s << " yaw " << yaw_deg);
    const Isometry3d pose =
        walker.sensor_pose_from_tool_point(tool_pose(seam.frame(s), 0.7 * kMm, 0.3 * kMm, yaw_deg * kDeg, 0.0));
    rs::LaserSensor fresh(params);
    const rs::SeamMeasurement a = walker.measure(w.world, pose, 0);
    const rs::SeamMeasurement b = fresh.measure(w.world, pose, 0);
    ++frames;
    valid += a.status == rs::SeamFrameStatus::kOk;
    ASSERT_EQ(a.status, b.status);
    EXPECT_EQ(a.rays_cast, b.rays_cast);
    for (int k = 0; k < 6; ++k) EXPECT_EQ(a.offset[k], b.offset[k]) << "axis " << k;
    const auto& pa = walker.last_profile();
    const auto& pb = fresh.last_profile();
    ASSERT_EQ(pa.size(), pb.size());
    for (std::size_t i = 0; i < pa.size(); ++i) {
      ASSERT_EQ(pa[i].hit, pb[i].hit) << "ray " << i;
      EXPECT_EQ(pa[i].y, pb[i].y) << "ray " << i;
      EXPECT_EQ(pa[i].z, pb[i].z) << "ray " << i;
      EXPECT_EQ(pa[i].normal_y, pb[i].normal_y) << "ray " << i;
      EXPECT_EQ(pa[i].normal_z, pb[i].normal_z) << "ray " << i;
    }
  };
  for (double s = 0.10; s < 0.13; s += 0.0002) same_as_fresh(s, 0.0);  // a 5 mm/s run's frames
  for (const double s : {0.4, 0.1, 0.1004, 0.25}) same_as_fresh(s, 0.0);
  for (const double yaw : {10.0, 39.0, -3.0}) same_as_fresh(0.25, yaw);
  // The workpiece moves 2 mm: the kept triangles are in its own frame, so they still serve.
  btTransform moved = workpiece.collision_object().getWorldTransform();
  moved.setOrigin(moved.getOrigin() + btVector3(btScalar(0.002), 0, 0));
  const_cast<btCollisionObject&>(workpiece.collision_object()).setWorldTransform(moved);
  w.world.updateAabbs();
  same_as_fresh(0.25, -3.0);
  same_as_fresh(0.2502, -3.0);
  EXPECT_GT(valid, frames / 2);
}

// One sensor taken from world to world, each with its own workpiece: each
// cut is a fresh sensor's, bit for bit. (The kept triangles are keyed by the
// object, its shape and the shape's bounds, so that a workpiece the heap puts
// where a freed one was is not taken for it; this test cannot force that.)
TEST(LaserStripe, ASensorMovedToAnotherWorldCutsItsWorkpiece) {
  rs::LaserSensor walker(exact_params());
  for (int k = 0; k < 4; ++k) {
    SCOPED_TRACE(testing::Message() << "world " << k);
    const Vector3d start(1.0, -0.25 + 0.003 * k, 0.25 + 0.002 * k);
    const rs::Seam seam = rs::Seam::straight(start, start + Vector3d(0.0, 0.5, 0.0));
    World w;
    rs::Workpiece workpiece(seam);
    workpiece.add_to(w.world);
    const Isometry3d pose =
        walker.sensor_pose_from_tool_point(tool_pose(seam.frame(0.25), 0.7 * kMm, 0.3 * kMm, 0.0, 0.0));
    rs::LaserSensor fresh(exact_params());
    const rs::SeamMeasurement a = walker.measure(w.world, pose, 0), b = fresh.measure(w.world, pose, 0);
    ASSERT_EQ(a.status, b.status);
    ASSERT_EQ(a.status, rs::SeamFrameStatus::kOk);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(a.offset[i], b.offset[i]) << "axis " << i;
  }
}

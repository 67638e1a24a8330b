// The lap-joint workpiece as static Bullet collision geometry.
//
// Cross-section at every seam vertex (lateral along Seam::lateral, height
// along Seam::up, the seam at the origin; side = upper_side):
//
//          upper plate   ┌───────────────┐ height +upper_thickness
//               seam ──▶ │               │
//   ┌────────────────────┴───────────────┤ height 0
//   │            lower plate             │
//   └────────────────────────────────────┘ height -lower_thickness
//   lateral -side*W      0               +side*W
//
// The seam is the corner where the upper plate's edge face meets the lower
// plate's top face; the edge face follows the seam polyline exactly.
#pragma once

#include "rectify_control/seam.hpp"

#include <memory>

class btCollisionObject;
class btCollisionWorld;
class btBvhTriangleMeshShape;
class btTriangleMesh;

namespace rectify::sim {

using namespace rectify::control;

// Collision filter groups. Bullet reserves bits 0..5; the workpiece and the
// sensor rays use their own bits, so the sensor hits only the workpiece and
// the workpiece collides with nothing else (the arm's link colliders use a
// mask of 0 anyway).
constexpr int kWorkpieceCollisionGroup = 1 << 6;
constexpr int kSensorRayCollisionGroup = 1 << 7;

struct WorkpieceParams {
  double plate_width = 0.060;      // m, each side of the seam
  double upper_thickness = 0.003;  // m: the step the sensor sees
  double lower_thickness = 0.003;  // m
  double end_extension = 0.010;    // m, plates continue straight past both seam ends
  int upper_side = +1;             // +1: upper plate on the seam's +lateral side, -1: on the other
};

class Workpiece {
 public:
  // Builds the mesh from the seam (which need not outlive the workpiece).
  // Throws std::invalid_argument on bad parameters.
  explicit Workpiece(const Seam& seam, const WorkpieceParams& params = {});
  ~Workpiece();  // removes itself from the world it was added to
  Workpiece(const Workpiece&) = delete;
  Workpiece& operator=(const Workpiece&) = delete;

  // Adds the static object with group kWorkpieceCollisionGroup and mask
  // kSensorRayCollisionGroup. In at most one world at a time; the world must
  // outlive the workpiece or see remove_from_world() first.
  void add_to(btCollisionWorld& world);
  void remove_from_world();
  bool in_world() const { return world_ != nullptr; }

  const btCollisionObject& collision_object() const { return *object_; }
  int triangle_count() const { return triangle_count_; }
  const WorkpieceParams& params() const { return params_; }

 private:
  WorkpieceParams params_;
  int triangle_count_ = 0;
  // Declaration order matters: the object refers to the shape, the shape to the mesh.
  std::unique_ptr<btTriangleMesh> mesh_;
  std::unique_ptr<btBvhTriangleMeshShape> shape_;
  std::unique_ptr<btCollisionObject> object_;
  btCollisionWorld* world_ = nullptr;
};

}  // namespace rectify::sim

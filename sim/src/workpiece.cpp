#include "rectify_sim/workpiece.hpp"

#include "rectify_control/seam.hpp"

#include <BulletCollision/BroadphaseCollision/btQuantizedBvh.h>
#include <btBulletCollisionCommon.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace rectify::sim {
namespace {

// Cross-section vertices per station, (lateral, height) in units of the
// side-signed width W and the thicknesses.
enum Station : int {
  kLowerTopOuter = 0,  // (-W, 0)
  kLowerTopNear,       // (-narrow, 0)
  kSeamCorner,         // (0, 0)
  kLowerTopInner,      // (+W, 0)
  kLowerBottomOuter,   // (-W, -t_lower)
  kLowerBottomInner,   // (+W, -t_lower)
  kUpperTopEdge,       // (0, +t_upper)
  kUpperTopNear,       // (+narrow, +t_upper)
  kUpperTopOuter,      // (+W, +t_upper)
  kStationVertices
};

// Bullet's ray-triangle test accepts hits up to 1e-4 x the triangle's width
// beyond an edge (6 um for a 60 mm plate), which would move the upper
// plate's visible edge off the seam. Narrow strips along the seam keep that
// below 0.1 um. (The sensor's plane cut has no such tolerance; the strips
// keep its reference, the per-ray world ray test, as close.)
constexpr double kNarrowStrip = 0.5e-3;

// Quads swept between consecutive stations: each pair (a, b) is one strip.
constexpr std::array<std::array<int, 2>, 10> kStrips{{
    {kLowerTopOuter, kLowerTopNear},
    {kLowerTopNear, kSeamCorner},
    {kSeamCorner, kLowerTopInner},
    {kLowerBottomOuter, kLowerBottomInner},
    {kLowerBottomOuter, kLowerTopOuter},
    {kLowerBottomInner, kLowerTopInner},
    {kUpperTopEdge, kUpperTopNear},
    {kUpperTopNear, kUpperTopOuter},
    {kSeamCorner, kUpperTopEdge},  // the upper plate's edge face: on the seam
    {kLowerTopInner, kUpperTopOuter},
}};

// Bullet's quantised BVH keeps a leaf's triangle index in the bits its mesh
// part number leaves free; a larger index spills into the part number and
// the ray cast reads a mesh part that does not exist (a segfault, not an
// error).
constexpr long kMaxTriangles = 1L << (31 - MAX_NUM_PARTS_IN_BITS);

btVector3 to_bt(const Eigen::Vector3d& v) {
  return btVector3(static_cast<btScalar>(v.x()), static_cast<btScalar>(v.y()), static_cast<btScalar>(v.z()));
}

}  // namespace

Workpiece::Workpiece(const Seam& seam, const WorkpieceParams& params) : params_(params) {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(params_.plate_width) || !positive(params_.upper_thickness) || !positive(params_.lower_thickness) ||
      !std::isfinite(params_.end_extension) || params_.end_extension < 0.0 ||
      (params_.upper_side != 1 && params_.upper_side != -1))
    throw std::invalid_argument("Workpiece: bad parameters");

  // Stations: the seam vertices, plus one past each end when extended.
  std::vector<Eigen::Vector3d> centre;
  std::vector<Eigen::Vector3d> lateral;  // mitred, so the plates keep their width at bends
  std::vector<Eigen::Vector3d> up;
  const auto& pts = seam.points();
  const std::size_t segments = seam.segment_count();
  const bool extend = params_.end_extension > 0.0;
  if (extend) {
    centre.push_back(seam.point(-params_.end_extension));
    lateral.push_back(seam.segment_lateral(0));
    up.push_back(seam.segment_up(0));
  }
  for (std::size_t i = 0; i < pts.size(); ++i) {
    centre.push_back(pts[i]);
    if (i == 0 || i == segments) {
      const std::size_t seg = i == 0 ? 0 : segments - 1;
      lateral.push_back(seam.segment_lateral(seg));
      up.push_back(seam.segment_up(seg));
    } else {
      const Eigen::Vector3d& l0 = seam.segment_lateral(i - 1);
      const Eigen::Vector3d& l1 = seam.segment_lateral(i);
      const Eigen::Vector3d bisector = (l0 + l1).normalized();
      const double cos_half = std::max(bisector.dot(l1), 0.25);  // cap the mitre at 4x for sharp corners
      lateral.push_back(bisector / cos_half);
      up.push_back((seam.segment_up(i - 1) + seam.segment_up(i)).normalized());
    }
  }
  if (extend) {
    centre.push_back(seam.point(seam.length() + params_.end_extension));
    lateral.push_back(seam.segment_lateral(segments - 1));
    up.push_back(seam.segment_up(segments - 1));
  }
  // The plate tilt: each station's cross-section rolled about the seam there.
  if (seam.plate_tilt().start != 0.0 || seam.plate_tilt().end != 0.0) {
    const auto& cum = seam.cumulative_distances();
    for (std::size_t k = 0; k < centre.size(); ++k) {
      const std::size_t i = extend ? (k == 0 ? 0 : std::min(k - 1, pts.size() - 1)) : k;
      const double s = extend && k == 0                   ? -params_.end_extension
                       : extend && k + 1 == centre.size() ? seam.length() + params_.end_extension
                                                          : cum[i];
      const Eigen::Vector3d axis = up[k].cross(lateral[k]).normalized();  // the station's tangent
      const Eigen::AngleAxisd roll(seam.tilt(s), axis);
      lateral[k] = roll * lateral[k];
      up[k] = roll * up[k];
    }
  }

  const double side_width = params_.upper_side * params_.plate_width;
  const double narrow = params_.upper_side * std::min(kNarrowStrip, 0.25 * params_.plate_width);
  const std::array<std::array<double, 2>, kStationVertices> section{{
      {-side_width, 0.0},
      {-narrow, 0.0},
      {0.0, 0.0},
      {side_width, 0.0},
      {-side_width, -params_.lower_thickness},
      {side_width, -params_.lower_thickness},
      {0.0, params_.upper_thickness},
      {narrow, params_.upper_thickness},
      {side_width, params_.upper_thickness},
  }};

  const long triangles = 2L * static_cast<long>(kStrips.size()) * (static_cast<long>(centre.size()) - 1) + 8;
  if (triangles > kMaxTriangles)
    throw std::invalid_argument("Workpiece: a seam of " + std::to_string(pts.size()) + " points needs " +
                                std::to_string(triangles) + " triangles; Bullet's quantised BVH takes at most " +
                                std::to_string(kMaxTriangles));
  for (std::size_t i = 0; i < centre.size(); ++i)
    if (!centre[i].allFinite() || !lateral[i].allFinite() || !up[i].allFinite() || !(lateral[i].norm() > 0.5))
      throw std::invalid_argument("Workpiece: degenerate seam geometry at station " + std::to_string(i) +
                                  " (the seam folds back on itself there)");
  const int stations = static_cast<int>(centre.size());
  mesh_ = std::make_unique<btTriangleMesh>(/*use32bitIndices=*/true, /*use4componentVertices=*/false);
  mesh_->preallocateVertices(stations * kStationVertices);
  mesh_->preallocateIndices(3 * (2 * static_cast<int>(kStrips.size()) * (stations - 1) + 8));
  for (int i = 0; i < stations; ++i)
    for (const auto& [lat, height] : section)
      mesh_->findOrAddVertex(to_bt(centre[i] + lat * lateral[i] + height * up[i]), false);

  const auto vertex = [](int station, int k) { return station * kStationVertices + k; };
  const auto quad = [this](int a, int b, int c, int d) {  // a-b-c-d around the quad
    mesh_->addTriangleIndices(a, b, c);
    mesh_->addTriangleIndices(a, c, d);
    triangle_count_ += 2;
  };
  for (int i = 0; i + 1 < stations; ++i)
    for (const auto& [a, b] : kStrips) quad(vertex(i, a), vertex(i, b), vertex(i + 1, b), vertex(i + 1, a));
  for (const int i : {0, stations - 1}) {  // end caps
    quad(vertex(i, kLowerTopOuter), vertex(i, kLowerTopInner), vertex(i, kLowerBottomInner),
         vertex(i, kLowerBottomOuter));
    quad(vertex(i, kSeamCorner), vertex(i, kLowerTopInner), vertex(i, kUpperTopOuter), vertex(i, kUpperTopEdge));
  }

  shape_ = std::make_unique<btBvhTriangleMeshShape>(mesh_.get(), /*useQuantizedAabbCompression=*/true);
  object_ = std::make_unique<btCollisionObject>();
  object_->setCollisionShape(shape_.get());
  object_->setWorldTransform(btTransform::getIdentity());
  object_->setCollisionFlags(object_->getCollisionFlags() | btCollisionObject::CF_STATIC_OBJECT);
}

Workpiece::~Workpiece() { remove_from_world(); }

void Workpiece::add_to(btCollisionWorld& world) {
  if (world_ == &world) return;
  remove_from_world();
  world.addCollisionObject(object_.get(), kWorkpieceCollisionGroup, kSensorRayCollisionGroup);
  world_ = &world;
}

void Workpiece::remove_from_world() {
  if (world_ == nullptr) return;
  world_->removeCollisionObject(object_.get());
  world_ = nullptr;
}

}  // namespace rectify::sim

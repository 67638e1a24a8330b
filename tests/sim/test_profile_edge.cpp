// Profile edge extraction (rectify_sim/profile_edge.hpp) on synthetic
// lap-joint profiles, without Bullet: the rays are cast in closed form
// against two parallel plate lines and the square edge face between them.
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <vector>

#include "rectify_sim/profile_edge.hpp"

namespace rs = rectify::sim;

namespace {

constexpr double kMm = 1e-3;

// A lap joint in the laser plane (sensor frame: y across, z along the view):
// lower plate z = lower + slope * y everywhere; upper plate z = upper + slope * y
// on the side `side` (+1: y above, -1: below) of its top edge at y = edge_y;
// the edge face is square to the plates, from the top edge down to the lower plate.
struct LapJoint {
  double standoff = 0.12;
  double upper = 0.117, lower = 0.120;  // intercepts, m (upper: nearer)
  double slope = 0.0;
  double edge_y = 3 * kMm;
  int side = +1;
  std::set<double> missing;  // ray params that give no point

  Eigen::Vector2d top_edge() const { return {edge_y, upper + slope * edge_y}; }
  Eigen::Vector2d normal() const {  // unit plate normal, toward +z (into the workpiece)
    return Eigen::Vector2d(-slope, 1.0) / std::sqrt(1.0 + slope * slope);
  }
  double step() const { return (lower - upper) / std::sqrt(1.0 + slope * slope); }
  // The seam: the bottom corner of the edge face.
  Eigen::Vector2d corner() const { return top_edge() + step() * normal(); }

  // Ray (y, z) = t * (r, standoff), nearest surface.
  bool cast(double r, rs::ProfilePoint& out) const {
    out = rs::ProfilePoint{};
    out.ray_param = r;
    if (missing.count(r)) return false;
    double best_t = INFINITY;
    Eigen::Vector2d n_best(0, 0);
    const auto plate = [&](double c, bool is_upper) {
      const double t = c / (standoff - slope * r);
      if (!(t > 0.0)) return;
      if (is_upper && side * (t * r - edge_y) < 0.0) return;
      if (t < best_t) best_t = t, n_best = Eigen::Vector2d(slope, -1.0);
    };
    plate(upper, true);
    plate(lower, false);
    // Face: top_edge + u * normal, u in [0, step]; t * (r, s) = E + u * n.
    const Eigen::Vector2d e = top_edge(), n = normal();
    Eigen::Matrix2d a;
    a << r, -n.x(), standoff, -n.y();
    if (std::abs(a.determinant()) > 1e-15) {
      const Eigen::Vector2d tu = a.inverse() * e;
      if (tu[0] > 0.0 && tu[1] >= 0.0 && tu[1] <= step() && tu[0] < best_t)
        best_t = tu[0], n_best = -side * Eigen::Vector2d(1.0, slope);
    }
    if (!std::isfinite(best_t)) return false;
    out = rs::profile_hit(r, best_t * r, best_t * standoff, n_best.x(), n_best.y());
    return true;
  }
};

rs::LaserSensorParams params() {
  rs::LaserSensorParams p;  // 161 rays over 50 mm, 10 refinement rays per corner
  return p;
}

// Edge resolution of the bisection along y at the lower plate.
double resolution(const rs::LaserSensorParams& p, const LapJoint& j) {
  return p.field_of_view_m / (p.rays - 1) / std::pow(2.0, p.edge_refine_rays) * (j.lower / j.standoff);
}

struct Found {
  rs::SeamFrameStatus status;
  rs::ProfileEdge edge;
  int extra_rays = 0;
  std::vector<rs::ProfilePoint> profile;
};

Found find(const LapJoint& joint, const rs::LaserSensorParams& p) {
  Found f;
  f.profile.resize(static_cast<size_t>(p.rays));
  for (int i = 0; i < p.rays; ++i) {
    const double r = -0.5 * p.field_of_view_m + p.field_of_view_m * i / (p.rays - 1);
    joint.cast(r, f.profile[static_cast<size_t>(i)]);
  }
  rs::ProfileEdgeFinder finder(p);
  f.status = finder.find(
      f.profile,
      [&](double r, rs::ProfilePoint& out) {
        ++f.extra_rays;
        return joint.cast(r, out);
      },
      f.edge);
  return f;
}

}  // namespace

// The face seen by the emitter (edge at +3 mm, the upper plate beyond it,
// away from the middle of the line): the
// bottom corner is found by bisection, within the edge resolution; the plates
// are fitted exactly (z, rx).
TEST(ProfileEdge, StepAtKnownOffsetVisibleFace) {
  const rs::LaserSensorParams p = params();
  const LapJoint joint;
  const Found f = find(joint, p);
  ASSERT_EQ(f.status, rs::SeamFrameStatus::kOk) << rs::seam_frame_status_name(f.status);
  EXPECT_NEAR(f.edge.y, 3 * kMm, resolution(p, joint));
  EXPECT_NEAR(f.edge.z, 0.0, 1e-12);  // the lower plate is at the standoff
  EXPECT_NEAR(f.edge.rx, 0.0, 1e-12);
  EXPECT_EQ(f.extra_rays, 2 * p.edge_refine_rays);  // top edge and bottom corner
  // Noise-free, every plate point on its line: full quality but the rays on the face.
  int on_plates = 0;
  for (const auto& pt : f.profile) on_plates += pt.label != 0;
  EXPECT_GT(on_plates, p.rays - 5);
  EXPECT_NEAR(f.edge.quality, static_cast<double>(on_plates) / p.rays, 1e-9);
}

// The face in shadow (edge at -4 mm, the upper plate toward the middle of
// the line, the face turned away from the emitter): the top edge is dropped
// onto the lower plate along the normal.
TEST(ProfileEdge, StepAtKnownOffsetShadowedFace) {
  const rs::LaserSensorParams p = params();
  LapJoint joint;
  joint.edge_y = -4 * kMm;
  joint.side = +1;
  joint.upper = 0.118;
  joint.lower = 0.122;
  const Found f = find(joint, p);
  ASSERT_EQ(f.status, rs::SeamFrameStatus::kOk) << rs::seam_frame_status_name(f.status);
  EXPECT_NEAR(f.edge.y, -4 * kMm, resolution(p, joint));
  EXPECT_NEAR(f.edge.z, 0.002, 1e-12);  // lower plate 2 mm beyond the standoff
  EXPECT_NEAR(f.edge.rx, 0.0, 1e-12);
  EXPECT_EQ(f.extra_rays, p.edge_refine_rays);  // the top edge only
  // The mirror image, upper plate at the far end: the face is seen again.
  joint.side = -1;
  const Found seen = find(joint, p);
  ASSERT_EQ(seen.status, rs::SeamFrameStatus::kOk);
  EXPECT_NEAR(seen.edge.y, -4 * kMm, resolution(p, joint));
  EXPECT_EQ(seen.extra_rays, 2 * p.edge_refine_rays);
}

// Tilted plates: rx is the plate tilt, exactly; the corner within the resolution.
TEST(ProfileEdge, TiltedPlatesGiveTheirTiltAsRx) {
  const rs::LaserSensorParams p = params();
  for (const double tilt : {-0.1, 0.05, 0.15}) {
    LapJoint joint;
    joint.slope = std::tan(tilt);
    joint.edge_y = 1.5 * kMm;
    const Found f = find(joint, p);
    ASSERT_EQ(f.status, rs::SeamFrameStatus::kOk) << tilt << ": " << rs::seam_frame_status_name(f.status);
    EXPECT_NEAR(f.edge.rx, tilt, 1e-12) << tilt;
    EXPECT_NEAR(f.edge.y, joint.corner().x(), 2 * resolution(p, joint)) << tilt;
    EXPECT_NEAR(f.edge.z, joint.corner().y() - joint.standoff, 2 * resolution(p, joint)) << tilt;
  }
}

// Without refinement rays the corner is the midpoint between two fan rays:
// within half a ray spacing.
TEST(ProfileEdge, NoRefinementGivesTheFanResolution) {
  rs::LaserSensorParams p = params();
  p.edge_refine_rays = 0;
  const LapJoint joint;
  const Found f = find(joint, p);
  ASSERT_EQ(f.status, rs::SeamFrameStatus::kOk);
  EXPECT_EQ(f.extra_rays, 0);
  EXPECT_LE(std::abs(f.edge.y - joint.edge_y), 0.5 * p.field_of_view_m / (p.rays - 1) * joint.lower / joint.standoff);
  EXPECT_GT(std::abs(f.edge.y - joint.edge_y), resolution(params(), joint));  // coarser than with bisection
}

// Missing points on the plates (rays with no return) do not move the edge.
TEST(ProfileEdge, MissingPlatePointsKeepTheEdge) {
  const rs::LaserSensorParams p = params();
  LapJoint joint;
  const Found whole = find(joint, p);
  for (int i = 0; i < p.rays; i += 3) {  // every third ray lost, away from the edge
    const double r = -0.5 * p.field_of_view_m + p.field_of_view_m * i / (p.rays - 1);
    if (std::abs(r - joint.edge_y) > 2 * kMm) joint.missing.insert(r);
  }
  const Found f = find(joint, p);
  ASSERT_EQ(f.status, rs::SeamFrameStatus::kOk);
  EXPECT_EQ(f.edge.y, whole.edge.y);
  EXPECT_NEAR(f.edge.z, 0.0, 1e-12);
  EXPECT_LT(f.edge.quality, whole.edge.quality);  // fewer rays on the plates
}

// No edge reported: no returns at all, too few plate points, one flat plate,
// a step below min_step_height_m.
TEST(ProfileEdge, NoEdgeIsReportedWithItsReason) {
  const rs::LaserSensorParams p = params();
  std::vector<rs::ProfilePoint> nothing(static_cast<size_t>(p.rays));
  for (int i = 0; i < p.rays; ++i) nothing[static_cast<size_t>(i)].ray_param = i;
  rs::ProfileEdgeFinder finder(p);
  rs::ProfileEdge edge;
  edge.y = 42.0;
  int extra = 0;
  const rs::RayCaster count = [&](double, rs::ProfilePoint&) { return ++extra, false; };
  EXPECT_EQ(finder.find(nothing, count, edge), rs::SeamFrameStatus::kTooFewPoints);
  EXPECT_EQ(edge.y, 42.0);  // left alone
  EXPECT_EQ(extra, 0);

  LapJoint sparse;  // only a few rays come back
  for (int i = 0; i < p.rays; ++i)
    if (i % 12 != 0) sparse.missing.insert(-0.5 * p.field_of_view_m + p.field_of_view_m * i / (p.rays - 1));
  EXPECT_EQ(find(sparse, p).status, rs::SeamFrameStatus::kTooFewPoints);

  LapJoint flat;  // the upper plate out of view: one plane
  flat.edge_y = 1.0;
  EXPECT_EQ(find(flat, p).status, rs::SeamFrameStatus::kNoStep);

  LapJoint low;  // a 0.5 mm step, below the 1 mm minimum
  low.upper = low.lower - 0.5 * kMm;
  EXPECT_EQ(find(low, p).status, rs::SeamFrameStatus::kNoStep);
  rs::LaserSensorParams sensitive = p;
  sensitive.min_step_height_m = 0.2 * kMm;
  EXPECT_EQ(find(low, sensitive).status, rs::SeamFrameStatus::kOk);
}

// The hit of a surface: normal made unit, plate_like when it faces the sensor.
TEST(ProfileEdge, ProfileHitNormalisesAndClassifies) {
  const rs::ProfilePoint top = rs::profile_hit(0.01, 0.02, 0.12, 0.0, -2.0);
  EXPECT_TRUE(top.hit);
  EXPECT_EQ(top.ray_param, 0.01);
  EXPECT_EQ(top.normal_z, -1.0);
  EXPECT_TRUE(top.plate_like);
  const rs::ProfilePoint face = rs::profile_hit(0.0, 0.0, 0.12, -1.0, -0.1);
  EXPECT_NEAR(std::hypot(face.normal_y, face.normal_z), 1.0, 1e-15);
  EXPECT_FALSE(face.plate_like);
}

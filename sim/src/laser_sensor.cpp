#include "rectify_sim/laser_sensor.hpp"

#include "rectify_control/seam.hpp"
#include "rectify_sim/workpiece.hpp"

#include <btBulletCollisionCommon.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rectify::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
btVector3 to_bt(const Eigen::Vector3d& v) {
  return btVector3(static_cast<btScalar>(v.x()), static_cast<btScalar>(v.y()), static_cast<btScalar>(v.z()));
}

double unit_uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Box-Muller on raw draws, so the stream is the same on every standard library.
void gaussian_pair(std::mt19937_64& rng, double& a, double& b) {
  const double u1 = 1.0 - unit_uniform(rng);  // (0, 1]
  const double u2 = unit_uniform(rng);
  const double r = std::sqrt(-2.0 * std::log(u1));
  a = r * std::cos(2.0 * kPi * u2);
  b = r * std::sin(2.0 * kPi * u2);
}

double quantise(double v, double quantum) { return quantum > 0.0 ? std::round(v / quantum) * quantum : v; }

// The plane cut covers the fan and a little more, so that rounding in the
// fan's ray parameters never leaves a ray outside it; rays further out
// take the reference ray test.
constexpr double kCutFanMargin = 2e-6;   // relative, of the half field of view
constexpr double kFastFanMargin = 1e-6;  // relative: the rays the cut serves
constexpr double kCutBoxPad = 1e-4;      // m, on the fan's bounding box
constexpr double kPlaneSlack = 1e-9;     // m: a triangle's bounds this near the laser plane are cut
constexpr double kNearMargin = 5e-3;
constexpr std::size_t kMaxNearObjects = 8;  // concave objects whose near triangles are kept
constexpr double kBlockSlack = 1e-9;  // m: far above the rounding of a point's distance to the plane     // m, around
                                      // the fan's box: the triangles kept for the next cuts
// A ray through a vertex the cut's segments share meets one of them despite
// rounding (relative, of the segment: 1e-9 of a 0.5 mm strip is 0.5 pm;
// Bullet's own edge tolerance is 1e-4 of the triangle).
constexpr double kSegmentSlack = 1e-9;

Eigen::Isometry3d to_eigen(const btTransform& t) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.linear()(r, c) = static_cast<double>(t.getBasis()[r][c]);
  out.translation() = Eigen::Vector3d(t.getOrigin().x(), t.getOrigin().y(), t.getOrigin().z());
  return out;
}

// As btCollisionWorld::ClosestRayResultCallback::needsCollision with the sensor's filter.
bool ray_can_hit(const btBroadphaseProxy& proxy) {
  return (proxy.m_collisionFilterGroup & kWorkpieceCollisionGroup) != 0 &&
         (kSensorRayCollisionGroup & proxy.m_collisionFilterMask) != 0;
}

// The laser plane x = plane_x (sensor frame) through each triangle, as a
// segment in (y, z). Segments no ray of the fan can reach (behind the
// emitter, past the range, beside the fan) are left out.
template <typename Segment>
class PlaneCutter final : public btTriangleCallback {
 public:
  PlaneCutter(const Eigen::Isometry3d& sensor_from_local, double plane_x, double range_max, double fan_slope,
              std::vector<Segment>& out)
      : sensor_from_local_(sensor_from_local),
        plane_x_(plane_x),
        range_max_(range_max),
        fan_slope_(fan_slope),
        out_(out) {}

  void processTriangle(btVector3* triangle, int /*partId*/, int /*triangleIndex*/) override {
    Eigen::Vector3d v[3];
    double d[3];
    for (int k = 0; k < 3; ++k) {
      v[k] = sensor_from_local_ * Eigen::Vector3d(triangle[k].x(), triangle[k].y(), triangle[k].z());
      d[k] = v[k].x() - plane_x_;
    }
    double y[2], z[2];
    int n = 0;
    for (int k = 0; k < 3; ++k) {
      if (d[k] != 0.0) continue;
      if (n == 2) return;  // the triangle lies in the plane: the rays graze it, as in Bullet
      y[n] = v[k].y(), z[n] = v[k].z();
      ++n;
    }
    for (int a = 0; a < 3; ++a) {
      const int b = (a + 1) % 3;
      if (!((d[a] < 0.0 && d[b] > 0.0) || (d[a] > 0.0 && d[b] < 0.0))) continue;
      if (n == 2) return;
      // From the vertex behind the plane: the triangles sharing an edge cut it at the same point, bit for bit.
      const int lo = d[a] < 0.0 ? a : b, hi = lo == a ? b : a;
      const double s = d[lo] / (d[lo] - d[hi]);
      y[n] = v[lo].y() + s * (v[hi].y() - v[lo].y());
      z[n] = v[lo].z() + s * (v[hi].z() - v[lo].z());
      ++n;
    }
    if (n != 2) return;  // touches the plane at one vertex, or not at all
    if (std::max(z[0], z[1]) <= 0.0 || std::min(z[0], z[1]) >= range_max_) return;
    if ((y[0] > fan_slope_ * z[0] && y[1] > fan_slope_ * z[1]) ||
        (y[0] < -fan_slope_ * z[0] && y[1] < -fan_slope_ * z[1]))
      return;
    const Eigen::Vector3d normal = (v[1] - v[0]).cross(v[2] - v[0]);
    if (normal.y() == 0.0 && normal.z() == 0.0) return;
    Segment seg;
    seg.py = y[0], seg.pz = z[0];
    seg.ey = y[1] - y[0], seg.ez = z[1] - z[0];
    seg.pe = seg.py * seg.ez - seg.pz * seg.ey;
    seg.ny = normal.y(), seg.nz = normal.z();
    out_.push_back(seg);
  }

 private:
  Eigen::Isometry3d sensor_from_local_;
  double plane_x_, range_max_, fan_slope_;
  std::vector<Segment>& out_;
};

}  // namespace

LaserSensor::LaserSensor(const LaserSensorParams& params) : params_(params), edge_finder_(params) {
  const auto& p = params_;
  const auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (p.rays < 16 || !(p.field_of_view_m > 0.0) || !(p.standoff_m > 0.0) || !(p.range_window_m > 0.0) ||
      !(p.standoff_m - p.range_window_m >= 0.0) || !std::isfinite(p.standoff_m + p.range_window_m) ||
      !std::isfinite(p.look_ahead_m) || !(p.rate_hz > 0.0) || !std::isfinite(p.rate_hz) || !non_negative(p.latency_s) ||
      !non_negative(p.noise_sigma_m) || !non_negative(p.noise_rx_per_m) || !non_negative(p.quantisation_m) ||
      !non_negative(p.angle_quantisation_rad) || !(p.invalid_rate >= 0.0 && p.invalid_rate <= 1.0) ||
      !(p.min_step_height_m > 0.0) || p.min_side_points < 2 || !non_negative(p.min_side_span_m) ||
      p.edge_refine_rays < 0 || p.edge_refine_rays > 40)
    throw std::invalid_argument("LaserSensor: bad parameters");
  profile_.resize(static_cast<std::size_t>(p.rays));
  reset();
}

void LaserSensor::reset() {
  rng_.seed(params_.seed);
  next_seq_ = 0;
  schedule_started_ = false;
  captures_scheduled_ = 0;
}

std::int64_t LaserSensor::nominal_period_utime() const { return std::llround(1e6 / params_.rate_hz); }

bool LaserSensor::capture_due(std::int64_t now_utime) {
  if (!schedule_started_) {
    schedule_started_ = true;
    schedule_origin_utime_ = now_utime;
    captures_scheduled_ = 0;
  }
  const auto instant = [this](std::int64_t k) {
    return schedule_origin_utime_ + std::llround(static_cast<double>(k) * 1e6 / params_.rate_hz);
  };
  if (now_utime < instant(captures_scheduled_)) return false;
  do ++captures_scheduled_;
  while (instant(captures_scheduled_) <= now_utime);
  return true;
}

Eigen::Isometry3d LaserSensor::sensor_pose_from_tool_point(const Eigen::Isometry3d& tool_point_pose) const {
  return tool_point_pose * Eigen::Translation3d(0.0, 0.0, -params_.standoff_m);
}

Eigen::Isometry3d LaserSensor::tool_point_from_sensor_pose(const Eigen::Isometry3d& sensor_pose) const {
  return sensor_pose * Eigen::Translation3d(0.0, 0.0, params_.standoff_m);
}

void LaserSensor::cut_plane(const btCollisionWorld& world) {
  cut_.clear();
  cast_objects_.clear();
  const double range_max = params_.standoff_m + params_.range_window_m;
  const double fan_slope = 0.5 * params_.field_of_view_m * (1.0 + kCutFanMargin) / params_.standoff_m;
  const double la = params_.look_ahead_m;
  const Eigen::Vector3d fan[3] = {
      {la, 0.0, 0.0}, {la, -fan_slope * range_max, range_max}, {la, fan_slope * range_max, range_max}};
  const auto bounding_box = [&fan](const Eigen::Isometry3d& to_frame, btVector3& lo, btVector3& hi) {
    Eigen::Vector3d mn = to_frame * fan[0], mx = mn;
    for (int k = 1; k < 3; ++k) {
      const Eigen::Vector3d c = to_frame * fan[k];
      mn = mn.cwiseMin(c);
      mx = mx.cwiseMax(c);
    }
    lo = to_bt(mn - Eigen::Vector3d::Constant(kCutBoxPad));
    hi = to_bt(mx + Eigen::Vector3d::Constant(kCutBoxPad));
  };
  btVector3 world_lo, world_hi;
  bounding_box(world_from_sensor_, world_lo, world_hi);
  const Eigen::Isometry3d sensor_from_world = world_from_sensor_.inverse();
  const btCollisionObjectArray& objects = world.getCollisionObjectArray();
  for (int i = 0; i < objects.size(); ++i) {
    btCollisionObject* object = objects[i];
    const btBroadphaseProxy* proxy = object->getBroadphaseHandle();
    if (proxy == nullptr || !ray_can_hit(*proxy) ||
        !TestAabbAgainstAabb2(world_lo, world_hi, proxy->m_aabbMin, proxy->m_aabbMax))
      continue;
    const btCollisionShape* shape = object->getCollisionShape();
    if (!shape->isConcave()) {
      cast_objects_.push_back(object);
      continue;
    }
    const Eigen::Isometry3d world_from_local = to_eigen(object->getWorldTransform());
    btVector3 local_lo, local_hi;
    bounding_box(world_from_local.inverse() * world_from_sensor_, local_lo, local_hi);
    PlaneCutter<CutSegment> cutter(sensor_from_world * world_from_local, la, range_max, fan_slope, cut_);
    const NearTriangles& near = near_triangles(object, local_lo, local_hi);
    // The laser plane x = la of the sensor frame, in the local frame: n . p + offset = 0.
    const Eigen::Isometry3d sensor_from_local = sensor_from_world * world_from_local;
    const Eigen::Vector3d n = sensor_from_local.linear().row(0).transpose();
    const double offset = sensor_from_local.translation().x() - la;
    for (const NearTriangle& t : near.triangles) {
      bool overlaps = true;
      for (int k = 0; k < 3; ++k) overlaps = overlaps && t.lo[k] <= local_hi[k] && t.hi[k] >= local_lo[k];
      if (!overlaps) continue;
      // Bounds wholly on one side of the plane: no cut (the slack is far above the rounding of the cut's own test).
      double centre = offset, reach = kPlaneSlack;
      for (int k = 0; k < 3; ++k) {
        centre += n[k] * 0.5 * (t.lo[k] + t.hi[k]);
        reach += std::abs(n[k]) * 0.5 * (t.hi[k] - t.lo[k]);
      }
      if (std::abs(centre) > reach) continue;
      btVector3 vertex[3];
      for (int k = 0; k < 3; ++k)
        vertex[k] = btVector3(btScalar(t.vertex[k][0]), btScalar(t.vertex[k][1]), btScalar(t.vertex[k][2]));
      cutter.processTriangle(vertex, t.part, t.index);
    }
  }
  cut_half_width_ = fan_slope * params_.standoff_m;
  index_cut();
}

// The triangles of a concave object near the box [lo, hi] (its local
// frame): kept from an earlier query whose box holds this one, else queried
// over the box widened by kNearMargin. The query reports every triangle whose
// bounds meet its box, in the BVH's order, so the kept ones that meet a
// smaller box, in the same order, are all the smaller query would cut.
const LaserSensor::NearTriangles& LaserSensor::near_triangles(const btCollisionObject* object, const btVector3& lo,
                                                              const btVector3& hi) {
  const btCollisionShape* shape = object->getCollisionShape();
  NearTriangles* near = nullptr;
  for (NearTriangles& n : near_triangles_)
    if (n.object == object) near = &n;
  if (near == nullptr) {
    if (near_triangles_.size() >= kMaxNearObjects) near_triangles_.clear();  // a sensor moved between worlds
    near_triangles_.emplace_back();
    near = &near_triangles_.back();
    near->object = object;
  }
  // In the shape's own frame, so a moved object keeps them; the shape's bounds
  // as well as its address, so that a new shape where an old one was freed
  // is queried afresh.
  btVector3 shape_lo, shape_hi;
  shape->getAabb(btTransform::getIdentity(), shape_lo, shape_hi);
  bool inside = near->shape == shape;
  for (int k = 0; k < 3 && inside; ++k) inside = near->shape_lo[k] == shape_lo[k] && near->shape_hi[k] == shape_hi[k];
  for (int k = 0; k < 3 && inside; ++k) inside = near->lo[k] <= lo[k] && hi[k] <= near->hi[k];
  if (inside) return *near;

  struct Collector final : public btTriangleCallback {
    std::vector<NearTriangle>* out = nullptr;
    void processTriangle(btVector3* triangle, int part, int index) override {
      NearTriangle t;
      for (int k = 0; k < 3; ++k) {
        t.lo[k] = t.hi[k] = triangle[0][k];
        for (int v = 0; v < 3; ++v) {
          t.vertex[v][k] = triangle[v][k];
          t.lo[k] = std::min(t.lo[k], t.vertex[v][k]);
          t.hi[k] = std::max(t.hi[k], t.vertex[v][k]);
        }
      }
      t.part = part;
      t.index = index;
      out->push_back(t);
    }
  } collector;
  near->shape = shape;
  for (int k = 0; k < 3; ++k) {
    near->shape_lo[k] = shape_lo[k];
    near->shape_hi[k] = shape_hi[k];
  }
  near->triangles.clear();
  collector.out = &near->triangles;
  const btScalar m = static_cast<btScalar>(kNearMargin);
  const btVector3 margin(m, m, m);
  const btVector3 query_lo = lo - margin, query_hi = hi + margin;
  for (int k = 0; k < 3; ++k) {
    near->lo[k] = query_lo[k];
    near->hi[k] = query_hi[k];
  }
  static_cast<const btConcaveShape*>(shape)->processAllTriangles(&collector, query_lo, query_hi);
  return *near;
}

int LaserSensor::cut_bin(double ray_param) const {
  const int bins = static_cast<int>(cut_bin_start_.size()) - 1;
  const double f = std::floor((ray_param + cut_half_width_) * cut_bin_scale_);
  return f <= 0.0 ? 0 : f >= bins - 1 ? bins - 1 : static_cast<int>(f);
}

// Counting sort of the segments into the bins of the rays that can meet
// them: the rays through a segment's ends (z > 0 on it: the ray parameter
// is monotonic along it) bound them, widened by rounding's worth.
void LaserSensor::index_cut() {
  const int bins = params_.rays;
  cut_bin_scale_ = bins / (2.0 * cut_half_width_);
  cut_bin_start_.assign(static_cast<std::size_t>(bins) + 1, 0);
  cut_bin_lo_.resize(cut_.size());
  cut_bin_hi_.resize(cut_.size());
  const double s = params_.standoff_m, pad = 1e-9 * cut_half_width_;
  for (std::size_t i = 0; i < cut_.size(); ++i) {
    const CutSegment& seg = cut_[i];
    const double z1 = seg.pz + seg.ez;
    int lo = 0, hi = bins - 1;
    if (seg.pz > 0.0 && z1 > 0.0) {
      const double r0 = s * seg.py / seg.pz, r1 = s * (seg.py + seg.ey) / z1;
      lo = cut_bin(std::min(r0, r1) - pad);
      hi = cut_bin(std::max(r0, r1) + pad);
    }
    cut_bin_lo_[i] = lo;
    cut_bin_hi_[i] = hi;
    for (int b = lo; b <= hi; ++b) ++cut_bin_start_[static_cast<std::size_t>(b) + 1];
  }
  for (int b = 0; b < bins; ++b) cut_bin_start_[b + 1] += cut_bin_start_[b];
  cut_index_.resize(static_cast<std::size_t>(cut_bin_start_[bins]));
  cut_cursor_.assign(cut_bin_start_.begin(), cut_bin_start_.end() - 1);
  for (std::size_t i = 0; i < cut_.size(); ++i)
    for (int b = cut_bin_lo_[i]; b <= cut_bin_hi_[i]; ++b)
      cut_index_[static_cast<std::size_t>(cut_cursor_[static_cast<std::size_t>(b)]++)] = static_cast<int>(i);
}

bool LaserSensor::ray_test(const btCollisionWorld& world, const std::vector<btCollisionObject*>* objects,
                           double ray_param, double& fraction, Eigen::Vector3d& normal) const {
  const double range_max = params_.standoff_m + params_.range_window_m;
  const Eigen::Vector3d from(params_.look_ahead_m, 0.0, 0.0);
  const Eigen::Vector3d to =
      from + Eigen::Vector3d(0.0, ray_param, params_.standoff_m) * (range_max / params_.standoff_m);
  const btVector3 from_world = to_bt(world_from_sensor_ * from);
  const btVector3 to_world = to_bt(world_from_sensor_ * to);
  btCollisionWorld::ClosestRayResultCallback hit(from_world, to_world);
  hit.m_collisionFilterGroup = kSensorRayCollisionGroup;
  hit.m_collisionFilterMask = kWorkpieceCollisionGroup;
  if (objects == nullptr) {
    world.rayTest(from_world, to_world, hit);
  } else {
    const btTransform from_t(btMatrix3x3::getIdentity(), from_world), to_t(btMatrix3x3::getIdentity(), to_world);
    for (btCollisionObject* object : *objects) {
      // The broadphase's cull first, as in rayTest: a shape can reach past its bounding box (a margin larger than the
      // box).
      const btBroadphaseProxy* proxy = object->getBroadphaseHandle();
      btScalar lambda = hit.m_closestHitFraction;
      btVector3 box_normal;
      if (!btRayAabb(from_world, to_world, proxy->m_aabbMin, proxy->m_aabbMax, lambda, box_normal)) continue;
      btCollisionWorld::rayTestSingle(from_t, to_t, object, object->getCollisionShape(), object->getWorldTransform(),
                                      hit);
    }
  }
  if (!hit.hasHit()) return false;
  fraction = static_cast<double>(hit.m_closestHitFraction);
  const Eigen::Vector3d n_world(hit.m_hitNormalWorld.x(), hit.m_hitNormalWorld.y(), hit.m_hitNormalWorld.z());
  normal = world_from_sensor_.linear().transpose() * n_world;
  return true;
}

bool LaserSensor::cast(const btCollisionWorld& world, double ray_param, ProfilePoint& out) {
  ++rays_cast_;
  out = ProfilePoint{};
  out.ray_param = ray_param;
  const double range_max = params_.standoff_m + params_.range_window_m;
  // Ray (y, z) = fraction * (dy, dz) from the emitter, fraction in (0, 1), as Bullet's.
  const double dy = ray_param * (range_max / params_.standoff_m), dz = range_max;
  double fraction = 1.0;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  bool hit = false;
  if (ray_trace_ == RayTrace::kWorldRayTest ||
      !(std::abs(ray_param) <= 0.5 * params_.field_of_view_m * (1.0 + kFastFanMargin))) {
    hit = ray_test(world, nullptr, ray_param, fraction, normal);
  } else {
    const CutSegment* nearest = nullptr;
    const auto bin = static_cast<std::size_t>(cut_bin(ray_param));
    for (int k = cut_bin_start_[bin]; k < cut_bin_start_[bin + 1]; ++k) {
      const CutSegment& seg = cut_[static_cast<std::size_t>(cut_index_[static_cast<std::size_t>(k)])];
      double den = dy * seg.ez - dz * seg.ey;  // d x e
      double nu = seg.py * dz - seg.pz * dy;   // p x d: the segment's parameter times den
      double nt = seg.pe;                      // the ray's fraction times den
      if (den < 0.0) den = -den, nu = -nu, nt = -nt;
      const double slack = kSegmentSlack * den;
      if (!(den > 0.0) || nu < -slack || nu > den + slack || !(nt > 0.0) || !(nt < fraction * den)) continue;
      fraction = nt / den;
      nearest = &seg;
    }
    if (nearest != nullptr) {
      hit = true;
      const double facing = nearest->ny * dy + nearest->nz * dz > 0.0 ? -1.0 : 1.0;  // toward the emitter, as Bullet
      normal = Eigen::Vector3d(0.0, facing * nearest->ny, facing * nearest->nz);
    }
    double other_fraction = 1.0;
    Eigen::Vector3d other_normal;
    if (!cast_objects_.empty() && ray_test(world, &cast_objects_, ray_param, other_fraction, other_normal) &&
        other_fraction < fraction) {
      hit = true;
      fraction = other_fraction;
      normal = other_normal;
    }
  }
  if (!hit) return false;
  const double y = fraction * dy, z = fraction * dz;
  if (z < params_.standoff_m - params_.range_window_m) return false;
  out = profile_hit(ray_param, y, z, normal.y(), normal.z());
  return true;
}

SeamMeasurement LaserSensor::measure(const btCollisionWorld& world, const Eigen::Isometry3d& sensor_pose,
                                     std::int64_t capture_utime) {
  SeamMeasurement m;
  m.capture_utime = capture_utime;
  m.seq = next_seq_++;
  // The same number of draws every frame keeps the stream independent of the profile.
  const double dropout_draw = unit_uniform(rng_);
  double noise[4];
  gaussian_pair(rng_, noise[0], noise[1]);
  gaussian_pair(rng_, noise[2], noise[3]);

  world_from_sensor_ = sensor_pose;
  rays_cast_ = 0;
  if (ray_trace_ == RayTrace::kPlaneCut) cut_plane(world);
  const int n_rays = params_.rays;
  const double half_fov = 0.5 * params_.field_of_view_m;
  for (int i = 0; i < n_rays; ++i) {
    const double param = -half_fov + params_.field_of_view_m * static_cast<double>(i) / static_cast<double>(n_rays - 1);
    cast(world, param, profile_[static_cast<std::size_t>(i)]);
  }
  ProfileEdge edge;
  SeamFrameStatus status = edge_finder_.find(
      profile_, [&](double ray_param, ProfilePoint& out) { return cast(world, ray_param, out); }, edge);
  m.rays_cast = rays_cast_;
  if (status == SeamFrameStatus::kOk && dropout_draw < params_.invalid_rate) status = SeamFrameStatus::kDropout;
  m.status = status;
  if (status != SeamFrameStatus::kOk) return m;

  m.offset[1] = quantise(edge.y + params_.noise_sigma_m * noise[0], params_.quantisation_m);
  m.offset[2] = quantise(edge.z + params_.noise_sigma_m * noise[1], params_.quantisation_m);
  m.valid_mask = kAxisY | kAxisZ;
  if (params_.report_rx) {
    const double noise_sigma_rx = params_.noise_sigma_m * params_.noise_rx_per_m;
    const double angle_quantum = params_.quantisation_m > 0.0 ? params_.angle_quantisation_rad : 0.0;
    m.offset[3] = quantise(edge.rx + noise_sigma_rx * noise[2], angle_quantum);
    m.valid_mask |= kAxisRx;
  }
  m.quality = edge.quality;
  return m;
}

SeamTruth LaserSensor::true_offset(const Seam& seam, const Eigen::Isometry3d& sensor_pose) const {
  return truth_in_plane(seam, sensor_pose, params_.look_ahead_m);
}

SeamTruth LaserSensor::true_offset_at_tool(const Seam& seam, const Eigen::Isometry3d& sensor_pose) const {
  return truth_in_plane(seam, sensor_pose, 0.0);
}

SeamTruth LaserSensor::truth_in_plane(const Seam& seam, const Eigen::Isometry3d& sensor_pose, double plane_x) const {
  SeamTruth truth;
  const Eigen::Vector3d plane_point = sensor_pose * Eigen::Vector3d(plane_x, 0.0, 0.0);
  const Eigen::Vector3d plane_normal = sensor_pose.linear().col(0);
  const Eigen::Vector3d view_point = sensor_pose * Eigen::Vector3d(plane_x, 0.0, params_.standoff_m);
  const auto& pts = seam.points();
  const auto& cum = seam.cumulative_distances();
  const std::size_t last = seam.segment_count() - 1;
  double best = std::numeric_limits<double>::infinity();
  const auto& blocks = seam.segment_blocks();
  for (std::size_t i = 0; i <= last; ++i) {
    if (i % Seam::kSegmentsPerBlock == 0 && i > 0 && i + Seam::kSegmentsPerBlock <= last) {
      // A block wholly on one side of the plane holds no crossing (the first
      // and the last segment, which extend, are always tried).
      const Seam::SegmentBlock& block = blocks[i / Seam::kSegmentsPerBlock];
      if (std::abs((block.centre - plane_point).dot(plane_normal)) > block.radius + kBlockSlack) {
        i += Seam::kSegmentsPerBlock - 1;
        continue;
      }
    }
    const double d0 = (pts[i] - plane_point).dot(plane_normal);
    const double d1 = (pts[i + 1] - plane_point).dot(plane_normal);
    if (d0 == d1) continue;
    const double t = d0 / (d0 - d1);
    if ((i > 0 && t < 0.0) || (i < last && t > 1.0)) continue;  // the end segments extend
    const Eigen::Vector3d crossing = pts[i] + t * (pts[i + 1] - pts[i]);
    const double distance = (crossing - view_point).norm();
    if (distance < best) {
      best = distance;
      truth.found = true;
      truth.s = cum[i] + t * (cum[i + 1] - cum[i]);
    }
  }
  if (!truth.found) return truth;

  const Eigen::Vector3d in_sensor = sensor_pose.inverse() * seam.point(truth.s);
  truth.offset[0] = in_sensor.x() - plane_x;
  truth.offset[1] = in_sensor.y();
  truth.offset[2] = in_sensor.z() - params_.standoff_m;
  const Eigen::Matrix3d rotation_error = sensor_pose.linear().transpose() * seam.frame(truth.s).linear();
  const Eigen::AngleAxisd aa(rotation_error);
  const Eigen::Vector3d rotvec = aa.angle() * aa.axis();
  for (int k = 0; k < 3; ++k) truth.offset[3 + k] = rotvec[k];
  // Plate top cut by the laser plane, as the profile shows it.
  const Eigen::Vector3d up_in_sensor = sensor_pose.linear().transpose() * seam.up(truth.s);
  Eigen::Vector3d cut = up_in_sensor.cross(Eigen::Vector3d::UnitX());
  if (cut.y() < 0.0) cut = -cut;
  truth.profile_rx = std::atan2(cut.z(), cut.y());
  return truth;
}

SeamMeasurementQueue::SeamMeasurementQueue(std::int64_t latency_utime, std::size_t capacity)
    : latency_utime_(latency_utime),
      ring_(std::max<std::size_t>(capacity, 1)),
      last_capture_utime_(std::numeric_limits<std::int64_t>::min()) {
  if (latency_utime < 0) throw std::invalid_argument("SeamMeasurementQueue: negative latency");
}

void SeamMeasurementQueue::push(const SeamMeasurement& m) {
  if (m.capture_utime < last_capture_utime_)
    throw std::invalid_argument("SeamMeasurementQueue: measurements must be pushed in capture order");
  last_capture_utime_ = m.capture_utime;
  if (count_ == ring_.size()) {  // grow, keeping FIFO order
    std::vector<SeamMeasurement> bigger(2 * ring_.size());
    for (std::size_t i = 0; i < count_; ++i) bigger[i] = ring_[(head_ + i) % ring_.size()];
    ring_.swap(bigger);
    head_ = 0;
  }
  ring_[(head_ + count_) % ring_.size()] = m;
  ++count_;
}

bool SeamMeasurementQueue::pop(std::int64_t now_utime, SeamMeasurement& out) {
  if (count_ == 0 || now_utime < ring_[head_].capture_utime + latency_utime_) return false;
  out = ring_[head_];
  head_ = (head_ + 1) % ring_.size();
  --count_;
  return true;
}

std::int64_t SeamMeasurementQueue::next_delivery_utime() const {
  return count_ == 0 ? std::numeric_limits<std::int64_t>::max() : ring_[head_].capture_utime + latency_utime_;
}

}  // namespace rectify::sim

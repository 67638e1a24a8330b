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

bool LaserSensor::cast(const btCollisionWorld& world, double ray_param, ProfilePoint& out) {
  const double range_max = params_.standoff_m + params_.range_window_m;
  const Eigen::Vector3d from(params_.look_ahead_m, 0.0, 0.0);
  const Eigen::Vector3d to =
      from + Eigen::Vector3d(0.0, ray_param, params_.standoff_m) * (range_max / params_.standoff_m);
  const btVector3 from_world = to_bt(world_from_sensor_ * from);
  const btVector3 to_world = to_bt(world_from_sensor_ * to);
  btCollisionWorld::ClosestRayResultCallback hit(from_world, to_world);
  hit.m_collisionFilterGroup = kSensorRayCollisionGroup;
  hit.m_collisionFilterMask = kWorkpieceCollisionGroup;
  world.rayTest(from_world, to_world, hit);
  ++rays_cast_;

  out = ProfilePoint{};
  out.ray_param = ray_param;
  if (!hit.hasHit()) return false;
  // Interpolate in double in the sensor frame: only the fraction comes from Bullet.
  const Eigen::Vector3d p = from + static_cast<double>(hit.m_closestHitFraction) * (to - from);
  if (p.z() < params_.standoff_m - params_.range_window_m) return false;
  const Eigen::Vector3d n_world(hit.m_hitNormalWorld.x(), hit.m_hitNormalWorld.y(), hit.m_hitNormalWorld.z());
  const Eigen::Vector3d n = world_from_sensor_.linear().transpose() * n_world;
  out = profile_hit(ray_param, p.y(), p.z(), n.y(), n.z());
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
  for (std::size_t i = 0; i <= last; ++i) {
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

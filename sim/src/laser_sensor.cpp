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
// A plate top faces the sensor: its normal, in the laser plane, within
// ~37 degrees of the view axis before the fit, ~18 degrees of the fitted
// plate normal after it. The edge face is at ~90 degrees.
constexpr double kFacingBeforeFit = 0.8;
constexpr double kFacingAfterFit = 0.95;
// Residual that halves the reported quality.
constexpr double kQualityResidual = 0.05e-3;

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

// Least-squares sums of one group of points, relative to (0, standoff).
struct Sums {
  double n = 0, y = 0, z = 0, yy = 0, yz = 0, zz = 0;
  void add(double py, double pz) {
    n += 1;
    y += py;
    z += pz;
    yy += py * py;
    yz += py * pz;
    zz += pz * pz;
  }
  double cyy() const { return yy - y * y / n; }
  double cyz() const { return yz - y * z / n; }
  double czz() const { return zz - z * z / n; }
};

}  // namespace

const char* seam_frame_status_name(SeamFrameStatus status) {
  switch (status) {
    case SeamFrameStatus::kOk: return "ok";
    case SeamFrameStatus::kTooFewPoints: return "too few points";
    case SeamFrameStatus::kNoStep: return "no step in view";
    case SeamFrameStatus::kStepAtFieldEdge: return "step at field edge";
    case SeamFrameStatus::kInconsistent: return "inconsistent profile";
    case SeamFrameStatus::kDropout: return "dropout";
  }
  return "unknown";
}

LaserSensor::LaserSensor(const LaserSensorParams& params) : params_(params) {
  const auto& p = params_;
  const auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (p.ray_count < 16 || !(p.field_of_view > 0.0) || !(p.standoff > 0.0) || !(p.range_min >= 0.0) ||
      !(p.range_min < p.standoff) || !(p.range_max > p.standoff) || !std::isfinite(p.range_max) ||
      !std::isfinite(p.lookahead) || !(p.rate_hz > 0.0) || !std::isfinite(p.rate_hz) || p.latency_utime < 0 ||
      !non_negative(p.noise_sigma) || !non_negative(p.noise_sigma_rx) || !non_negative(p.quantum) ||
      !non_negative(p.angle_quantum) || !(p.invalid_frame_rate >= 0.0 && p.invalid_frame_rate <= 1.0) ||
      !(p.min_step_height > 0.0) || p.min_side_points < 2 || !non_negative(p.min_side_span) ||
      p.edge_refine_rays < 0 || p.edge_refine_rays > 40)
    throw std::invalid_argument("LaserSensor: bad parameters");
  profile_.resize(static_cast<std::size_t>(p.ray_count));
  candidates_.reserve(profile_.size());
  prefix_.reserve(6 * (profile_.size() + 1));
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
  return tool_point_pose * Eigen::Translation3d(0.0, 0.0, -params_.standoff);
}

Eigen::Isometry3d LaserSensor::tool_point_from_sensor_pose(const Eigen::Isometry3d& sensor_pose) const {
  return sensor_pose * Eigen::Translation3d(0.0, 0.0, params_.standoff);
}

bool LaserSensor::cast(const btCollisionWorld& world, double ray_param, ProfilePoint& out) {
  const Eigen::Vector3d from(params_.lookahead, 0.0, 0.0);
  const Eigen::Vector3d to = from + Eigen::Vector3d(0.0, ray_param, params_.standoff) *
                                        (params_.range_max / params_.standoff);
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
  if (p.z() < params_.range_min) return false;
  const Eigen::Vector3d n_world(hit.m_hitNormalWorld.x(), hit.m_hitNormalWorld.y(), hit.m_hitNormalWorld.z());
  const Eigen::Vector3d n = world_from_sensor_.linear().transpose() * n_world;
  const double n_in_plane = std::hypot(n.y(), n.z());
  out.y = p.y();
  out.z = p.z();
  out.hit = true;
  if (n_in_plane > 0.0) {
    out.normal_y = n.y() / n_in_plane;
    out.normal_z = n.z() / n_in_plane;
  }
  out.plate_like = std::abs(out.normal_z) >= kFacingBeforeFit;
  return true;
}

bool LaserSensor::on_plate(const ProfilePoint& p, const Line& line, int plate) const {
  if (!p.hit) return false;
  const double k = 1.0 / std::sqrt(1.0 + line.slope * line.slope);
  if (std::abs(-line.slope * k * p.normal_y + k * p.normal_z) < kFacingAfterFit) return false;
  const double d_upper = std::abs(p.z - line.upper - line.slope * p.y) * k;
  const double d_lower = std::abs(p.z - line.lower - line.slope * p.y) * k;
  return plate > 0 ? (d_upper < step_tolerance_ && d_upper <= d_lower)
                   : (d_lower < step_tolerance_ && d_lower < d_upper);
}

double LaserSensor::bisect(const btCollisionWorld& world, double not_on, double on, const Line& line, int plate) {
  ProfilePoint probe;
  for (int k = 0; k < params_.edge_refine_rays; ++k) {
    const double mid = 0.5 * (not_on + on);
    cast(world, mid, probe);
    (on_plate(probe, line, plate) ? on : not_on) = mid;
  }
  return 0.5 * (not_on + on);
}

// Common-slope fit of the points labelled +1 (upper) and -1 (lower).
bool LaserSensor::fit(Line& line) {
  Sums upper, lower;
  for (const auto& p : profile_) {
    if (p.label > 0) upper.add(p.y, p.z - params_.standoff);
    if (p.label < 0) lower.add(p.y, p.z - params_.standoff);
  }
  if (upper.n < 2 || lower.n < 2) return false;
  const double den = upper.cyy() + lower.cyy();
  if (!(den > 0.0)) return false;
  line.slope = (upper.cyz() + lower.cyz()) / den;
  line.upper = (upper.z - line.slope * upper.y) / upper.n + params_.standoff;
  line.lower = (lower.z - line.slope * lower.y) / lower.n + params_.standoff;
  return std::isfinite(line.slope) && std::isfinite(line.upper) && std::isfinite(line.lower);
}

SeamFrameStatus LaserSensor::extract(const btCollisionWorld& world, double& y, double& z, double& rx,
                                     double& quality) {
  const int n_rays = params_.ray_count;
  const double half_fov = 0.5 * params_.field_of_view;
  candidates_.clear();
  for (int i = 0; i < n_rays; ++i) {
    const double param = -half_fov + params_.field_of_view * static_cast<double>(i) / static_cast<double>(n_rays - 1);
    ProfilePoint& p = profile_[static_cast<std::size_t>(i)];
    if (cast(world, param, p) && p.plate_like) candidates_.push_back(i);
  }
  const int m = static_cast<int>(candidates_.size());
  const int min_side = params_.min_side_points;
  if (m < 2 * min_side) return SeamFrameStatus::kTooFewPoints;

  // Best split into two parallel lines, every split point in one pass.
  prefix_.assign(6 * static_cast<std::size_t>(m + 1), 0.0);
  for (int j = 0; j < m; ++j) {
    const ProfilePoint& p = profile_[static_cast<std::size_t>(candidates_[j])];
    const double pz = p.z - params_.standoff;
    const double v[6] = {1.0, p.y, pz, p.y * p.y, p.y * pz, pz * pz};
    for (int c = 0; c < 6; ++c) prefix_[6 * (j + 1) + c] = prefix_[6 * j + c] + v[c];
  }
  const auto sums = [this](int begin, int end) {
    Sums s;
    const double* a = &prefix_[6 * static_cast<std::size_t>(begin)];
    const double* b = &prefix_[6 * static_cast<std::size_t>(end)];
    s.n = b[0] - a[0], s.y = b[1] - a[1], s.z = b[2] - a[2];
    s.yy = b[3] - a[3], s.yz = b[4] - a[4], s.zz = b[5] - a[5];
    return s;
  };
  const auto y_of = [this](int j) { return profile_[static_cast<std::size_t>(candidates_[j])].y; };
  int best_split = -1;
  double best_sse = std::numeric_limits<double>::infinity();
  for (int k = min_side; k <= m - min_side; ++k) {
    if (std::abs(y_of(k - 1) - y_of(0)) < params_.min_side_span ||
        std::abs(y_of(m - 1) - y_of(k)) < params_.min_side_span)
      continue;
    const Sums left = sums(0, k), right = sums(k, m);
    const double den = left.cyy() + right.cyy();
    if (!(den > 0.0)) continue;
    const double cross = left.cyz() + right.cyz();
    const double sse = left.czz() + right.czz() - cross * cross / den;
    if (sse < best_sse) {
      best_sse = sse;
      best_split = k;
    }
  }
  if (best_split < 0) return SeamFrameStatus::kTooFewPoints;

  for (auto& p : profile_) p.label = 0;
  for (int j = 0; j < m; ++j) profile_[static_cast<std::size_t>(candidates_[j])].label = j < best_split ? 1 : -1;
  Line line;
  if (!fit(line)) return SeamFrameStatus::kTooFewPoints;
  if (line.upper > line.lower) {  // the nearer surface (smaller z) is the upper plate
    for (auto& p : profile_) p.label = static_cast<std::int8_t>(-p.label);
    std::swap(line.upper, line.lower);
  }
  const double k_norm = 1.0 / std::sqrt(1.0 + line.slope * line.slope);
  double step = (line.lower - line.upper) * k_norm;
  for (int pass = 0; pass < 2; ++pass) {
    if (!(step >= params_.min_step_height)) return SeamFrameStatus::kNoStep;
    step_tolerance_ = 0.25 * step;
    for (auto& p : profile_)
      p.label = static_cast<std::int8_t>(on_plate(p, line, 1) ? 1 : on_plate(p, line, -1) ? -1 : 0);
    if (!fit(line) || !(line.lower > line.upper)) return SeamFrameStatus::kInconsistent;
    step = (line.lower - line.upper) / std::sqrt(1.0 + line.slope * line.slope);
  }
  if (!(step >= params_.min_step_height)) return SeamFrameStatus::kNoStep;
  step_tolerance_ = 0.25 * step;

  // Where the two plates lie along the laser line.
  int n_upper = 0, n_lower = 0;
  int min_upper = n_rays, max_upper = -1, min_lower = n_rays, max_lower = -1;
  double residual2 = 0.0;
  for (int i = 0; i < n_rays; ++i) {
    const ProfilePoint& p = profile_[static_cast<std::size_t>(i)];
    if (p.label == 0) continue;
    const double r = p.z - (p.label > 0 ? line.upper : line.lower) - line.slope * p.y;
    residual2 += r * r;
    if (p.label > 0) {
      ++n_upper;
      min_upper = std::min(min_upper, i);
      max_upper = std::max(max_upper, i);
    } else {
      ++n_lower;
      min_lower = std::min(min_lower, i);
      max_lower = std::max(max_lower, i);
    }
  }
  if (n_upper < min_side || n_lower < min_side) return SeamFrameStatus::kNoStep;
  const int dir = max_upper > max_lower ? 1 : -1;  // ray order from the lower toward the upper plate
  if ((dir > 0 && max_lower >= min_upper) || (dir < 0 && max_upper >= min_lower))
    return SeamFrameStatus::kInconsistent;

  const auto param_of = [this](int i) { return profile_[static_cast<std::size_t>(i)].ray_param; };
  const int first_upper = dir > 0 ? min_upper : max_upper;
  const int beside_upper = first_upper - dir;
  if (beside_upper < 0 || beside_upper >= n_rays) return SeamFrameStatus::kStepAtFieldEdge;
  const double top_ray = bisect(world, param_of(beside_upper), param_of(first_upper), line, 1);
  const double s = params_.standoff;
  const double top_scale = line.upper / (s - line.slope * top_ray);  // ray (y, z) = scale * (param, standoff)
  Eigen::Vector2d corner(top_scale * top_ray, top_scale * s);

  const bool face_visible = dir * (top_ray + line.slope * s) > 0.0;  // ray heads toward the upper plate
  if (face_visible) {
    const int last_lower = dir > 0 ? max_lower : min_lower;
    const double bottom_ray = bisect(world, param_of(last_lower + dir), param_of(last_lower), line, -1);
    const double bottom_scale = line.lower / (s - line.slope * bottom_ray);
    corner = Eigen::Vector2d(bottom_scale * bottom_ray, bottom_scale * s);
  } else {
    const double k = 1.0 / std::sqrt(1.0 + line.slope * line.slope);
    corner += step * Eigen::Vector2d(-line.slope * k, k);
  }

  y = corner.x();
  z = corner.y() - s;
  rx = std::atan(line.slope);
  const int inliers = n_upper + n_lower;
  const double rms = std::sqrt(residual2 / inliers);
  quality = static_cast<double>(inliers) / n_rays / (1.0 + (rms / kQualityResidual) * (rms / kQualityResidual));
  return SeamFrameStatus::kOk;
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
  double y = 0.0, z = 0.0, rx = 0.0, quality = 0.0;
  SeamFrameStatus status = extract(world, y, z, rx, quality);
  m.rays_cast = rays_cast_;
  if (status == SeamFrameStatus::kOk && dropout_draw < params_.invalid_frame_rate)
    status = SeamFrameStatus::kDropout;
  m.status = status;
  if (status != SeamFrameStatus::kOk) return m;

  m.offset[1] = quantise(y + params_.noise_sigma * noise[0], params_.quantum);
  m.offset[2] = quantise(z + params_.noise_sigma * noise[1], params_.quantum);
  m.valid_mask = kAxisY | kAxisZ;
  if (params_.report_rx) {
    m.offset[3] = quantise(rx + params_.noise_sigma_rx * noise[2], params_.angle_quantum);
    m.valid_mask |= kAxisRx;
  }
  m.quality = quality;
  return m;
}

SeamTruth LaserSensor::true_offset(const Seam& seam, const Eigen::Isometry3d& sensor_pose) const {
  SeamTruth truth;
  const Eigen::Vector3d plane_point = sensor_pose * Eigen::Vector3d(params_.lookahead, 0.0, 0.0);
  const Eigen::Vector3d plane_normal = sensor_pose.linear().col(0);
  const Eigen::Vector3d view_point = sensor_pose * Eigen::Vector3d(params_.lookahead, 0.0, params_.standoff);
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
  truth.offset[0] = in_sensor.x() - params_.lookahead;
  truth.offset[1] = in_sensor.y();
  truth.offset[2] = in_sensor.z() - params_.standoff;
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

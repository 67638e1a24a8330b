#include "rectify_sim/profile_edge.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace rectify::sim {
namespace {

// A plate top faces the sensor: its normal, in the laser plane, within
// ~37 degrees of the view axis before the fit, ~18 degrees of the fitted
// plate normal after it. The edge face is at ~90 degrees.
constexpr double kFacingBeforeFit = 0.8;
constexpr double kFacingAfterFit = 0.95;
// Residual that halves the reported quality.
constexpr double kQualityResidual = 0.05e-3;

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
    case SeamFrameStatus::kOk:
      return "ok";
    case SeamFrameStatus::kTooFewPoints:
      return "too few points";
    case SeamFrameStatus::kNoStep:
      return "no step in view";
    case SeamFrameStatus::kStepAtFieldEdge:
      return "step at field edge";
    case SeamFrameStatus::kInconsistent:
      return "inconsistent profile";
    case SeamFrameStatus::kDropout:
      return "dropout";
  }
  return "unknown";
}

ProfilePoint profile_hit(double ray_param, double y, double z, double normal_y, double normal_z) {
  ProfilePoint out;
  out.ray_param = ray_param;
  const double n_in_plane = std::hypot(normal_y, normal_z);
  out.y = y;
  out.z = z;
  out.hit = true;
  if (n_in_plane > 0.0) {
    out.normal_y = normal_y / n_in_plane;
    out.normal_z = normal_z / n_in_plane;
  }
  out.plate_like = std::abs(out.normal_z) >= kFacingBeforeFit;
  return out;
}

ProfileEdgeFinder::ProfileEdgeFinder(const LaserSensorParams& params)
    : standoff_m_(params.standoff_m),
      min_side_points_(params.min_side_points),
      min_side_span_m_(params.min_side_span_m),
      min_step_height_m_(params.min_step_height_m),
      edge_refine_rays_(params.edge_refine_rays) {
  const std::size_t rays = params.rays > 0 ? static_cast<std::size_t>(params.rays) : 0;
  candidates_.reserve(rays);
  prefix_.reserve(6 * (rays + 1));
}

bool ProfileEdgeFinder::on_plate(const ProfilePoint& p, const Line& line, int plate) const {
  if (!p.hit) return false;
  const double k = 1.0 / std::sqrt(1.0 + line.slope * line.slope);
  if (std::abs(-line.slope * k * p.normal_y + k * p.normal_z) < kFacingAfterFit) return false;
  const double d_upper = std::abs(p.z - line.upper - line.slope * p.y) * k;
  const double d_lower = std::abs(p.z - line.lower - line.slope * p.y) * k;
  return plate > 0 ? (d_upper < step_tolerance_ && d_upper <= d_lower)
                   : (d_lower < step_tolerance_ && d_lower < d_upper);
}

double ProfileEdgeFinder::bisect(const RayCaster& cast, double not_on, double on, const Line& line, int plate) const {
  ProfilePoint probe;
  for (int k = 0; k < edge_refine_rays_; ++k) {
    const double mid = 0.5 * (not_on + on);
    cast(mid, probe);
    (on_plate(probe, line, plate) ? on : not_on) = mid;
  }
  return 0.5 * (not_on + on);
}

// Common-slope fit of the points labelled +1 (upper) and -1 (lower).
bool ProfileEdgeFinder::fit(const std::vector<ProfilePoint>& profile, Line& line) const {
  Sums upper, lower;
  for (const auto& p : profile) {
    if (p.label > 0) upper.add(p.y, p.z - standoff_m_);
    if (p.label < 0) lower.add(p.y, p.z - standoff_m_);
  }
  if (upper.n < 2 || lower.n < 2) return false;
  const double den = upper.cyy() + lower.cyy();
  if (!(den > 0.0)) return false;
  line.slope = (upper.cyz() + lower.cyz()) / den;
  line.upper = (upper.z - line.slope * upper.y) / upper.n + standoff_m_;
  line.lower = (lower.z - line.slope * lower.y) / lower.n + standoff_m_;
  return std::isfinite(line.slope) && std::isfinite(line.upper) && std::isfinite(line.lower);
}

SeamFrameStatus ProfileEdgeFinder::find(std::vector<ProfilePoint>& profile, const RayCaster& cast, ProfileEdge& edge) {
  const int n_rays = static_cast<int>(profile.size());
  candidates_.clear();
  for (int i = 0; i < n_rays; ++i) {
    const ProfilePoint& p = profile[static_cast<std::size_t>(i)];
    if (p.hit && p.plate_like) candidates_.push_back(i);
  }
  const int m = static_cast<int>(candidates_.size());
  const int min_side = min_side_points_;
  if (m < 2 * min_side) return SeamFrameStatus::kTooFewPoints;

  // Best split into two parallel lines, every split point in one pass.
  prefix_.assign(6 * static_cast<std::size_t>(m + 1), 0.0);
  for (int j = 0; j < m; ++j) {
    const ProfilePoint& p = profile[static_cast<std::size_t>(candidates_[j])];
    const double pz = p.z - standoff_m_;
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
  const auto y_of = [&](int j) { return profile[static_cast<std::size_t>(candidates_[j])].y; };
  int best_split = -1;
  double best_sse = std::numeric_limits<double>::infinity();
  for (int k = min_side; k <= m - min_side; ++k) {
    if (std::abs(y_of(k - 1) - y_of(0)) < min_side_span_m_ || std::abs(y_of(m - 1) - y_of(k)) < min_side_span_m_)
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

  for (auto& p : profile) p.label = 0;
  for (int j = 0; j < m; ++j) profile[static_cast<std::size_t>(candidates_[j])].label = j < best_split ? 1 : -1;
  Line line;
  if (!fit(profile, line)) return SeamFrameStatus::kTooFewPoints;
  if (line.upper > line.lower) {  // the nearer surface (smaller z) is the upper plate
    for (auto& p : profile) p.label = static_cast<std::int8_t>(-p.label);
    std::swap(line.upper, line.lower);
  }
  const double k_norm = 1.0 / std::sqrt(1.0 + line.slope * line.slope);
  double step = (line.lower - line.upper) * k_norm;
  for (int pass = 0; pass < 2; ++pass) {
    if (!(step >= min_step_height_m_)) return SeamFrameStatus::kNoStep;
    step_tolerance_ = 0.25 * step;
    for (auto& p : profile)
      p.label = static_cast<std::int8_t>(on_plate(p, line, 1) ? 1 : on_plate(p, line, -1) ? -1 : 0);
    if (!fit(profile, line) || !(line.lower > line.upper)) return SeamFrameStatus::kInconsistent;
    step = (line.lower - line.upper) / std::sqrt(1.0 + line.slope * line.slope);
  }
  if (!(step >= min_step_height_m_)) return SeamFrameStatus::kNoStep;
  step_tolerance_ = 0.25 * step;

  // Where the two plates lie along the laser line.
  int n_upper = 0, n_lower = 0;
  int min_upper = n_rays, max_upper = -1, min_lower = n_rays, max_lower = -1;
  double residual2 = 0.0;
  for (int i = 0; i < n_rays; ++i) {
    const ProfilePoint& p = profile[static_cast<std::size_t>(i)];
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
  if ((dir > 0 && max_lower >= min_upper) || (dir < 0 && max_upper >= min_lower)) return SeamFrameStatus::kInconsistent;

  const auto param_of = [&](int i) { return profile[static_cast<std::size_t>(i)].ray_param; };
  const int first_upper = dir > 0 ? min_upper : max_upper;
  const int beside_upper = first_upper - dir;
  if (beside_upper < 0 || beside_upper >= n_rays) return SeamFrameStatus::kStepAtFieldEdge;
  const double top_ray = bisect(cast, param_of(beside_upper), param_of(first_upper), line, 1);
  const double s = standoff_m_;
  const double top_scale = line.upper / (s - line.slope * top_ray);  // ray (y, z) = scale * (param, standoff)
  Eigen::Vector2d corner(top_scale * top_ray, top_scale * s);

  const bool face_visible = dir * (top_ray + line.slope * s) > 0.0;  // ray heads toward the upper plate
  if (face_visible) {
    const int last_lower = dir > 0 ? max_lower : min_lower;
    const double bottom_ray = bisect(cast, param_of(last_lower + dir), param_of(last_lower), line, -1);
    const double bottom_scale = line.lower / (s - line.slope * bottom_ray);
    corner = Eigen::Vector2d(bottom_scale * bottom_ray, bottom_scale * s);
  } else {
    const double k = 1.0 / std::sqrt(1.0 + line.slope * line.slope);
    corner += step * Eigen::Vector2d(-line.slope * k, k);
  }

  edge.y = corner.x();
  edge.z = corner.y() - s;
  edge.rx = std::atan(line.slope);
  const int inliers = n_upper + n_lower;
  const double rms = std::sqrt(residual2 / inliers);
  edge.quality = static_cast<double>(inliers) / n_rays / (1.0 + (rms / kQualityResidual) * (rms / kQualityResidual));
  return SeamFrameStatus::kOk;
}

}  // namespace rectify::sim

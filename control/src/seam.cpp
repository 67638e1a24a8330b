#include "rectify_control/seam.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

namespace rectify::control {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kWaveRatios[3] = {1.0, 0.57, 0.31};
constexpr double kWaveWeights[3] = {1.0, 0.6, 0.35};

// Uniform [0, 1) from the raw 64-bit output: the same on every standard
// library, unlike std::uniform_real_distribution.
double unit_uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

}  // namespace

std::size_t waviness_sample_count(double length, double wavelength) {
  const double samples = std::ceil(length / (wavelength * kWaveRatios[2] / 24.0));
  // Also catches NaN: a count that cannot be represented is as good as infinite.
  if (!(samples >= 0.0 && samples < 1e15)) return std::numeric_limits<std::size_t>::max();
  return static_cast<std::size_t>(samples) + 1;
}

Seam::Seam(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& up, const Waviness& waviness,
           const PlateTilt& tilt)
    : waviness_(waviness) {
  if (!std::isfinite(tilt.start) || !std::isfinite(tilt.end) || std::abs(tilt.start) > 0.25 * kPi ||
      std::abs(tilt.end) > 0.25 * kPi)
    throw std::invalid_argument("Seam: plate tilt must be finite and within +-pi/4 rad (got " +
                                std::to_string(tilt.start) + ", " + std::to_string(tilt.end) + ")");
  if (!(up.norm() > 0.0) || !up.allFinite()) throw std::invalid_argument("Seam: up must be a finite non-zero vector");
  up_ = up.normalized();
  for (const auto& p : points) {
    if (!p.allFinite()) throw std::invalid_argument("Seam: non-finite point");
    if (points_.empty() || (p - points_.back()).norm() > 1e-12) points_.push_back(p);
  }
  if (points_.size() < 2) throw std::invalid_argument("Seam: needs at least two distinct points");
  build_segments();
  apply_waviness();
  tilt_ = tilt;
  if (tilt_.start == tilt_.end) return;
  // Stations no further apart than kTiltStation_m, so the workpiece follows the twist.
  std::size_t stations = 1;
  for (std::size_t i = 0; i < segment_count(); ++i)
    stations += static_cast<std::size_t>(std::ceil((cumulative_[i + 1] - cumulative_[i]) / kTiltStation_m));
  if (stations > kMaxSeamPoints)
    throw std::invalid_argument("Seam: a varying plate tilt over " + std::to_string(length()) + " m needs " +
                                std::to_string(stations) + " points (at most " + std::to_string(kMaxSeamPoints) + ")");
  std::vector<Eigen::Vector3d> fine;
  fine.reserve(stations);
  fine.push_back(points_.front());
  for (std::size_t i = 0; i < segment_count(); ++i) {
    const auto pieces = static_cast<long>(std::ceil((cumulative_[i + 1] - cumulative_[i]) / kTiltStation_m));
    for (long j = 1; j <= pieces; ++j)
      fine.push_back(points_[i] + (points_[i + 1] - points_[i]) * (static_cast<double>(j) / pieces));
  }
  points_ = std::move(fine);
  build_segments();
}

void Seam::apply_waviness() {
  if (waviness_.amplitude == 0.0) return;
  if (!(waviness_.amplitude > 0.0) || !(waviness_.wavelength > 0.0) || !std::isfinite(waviness_.amplitude) ||
      !std::isfinite(waviness_.wavelength))
    throw std::invalid_argument("Seam: waviness amplitude must be >= 0 and wavelength > 0");

  // Checked before anything is sized by it: a long seam with a short
  // wavelength would otherwise allocate gigabytes.
  const double nominal_length = length();
  const std::size_t resampled = waviness_sample_count(nominal_length, waviness_.wavelength);
  if (resampled > kMaxSeamPoints)
    throw std::invalid_argument(
        "Seam: waviness of wavelength " + std::to_string(waviness_.wavelength) + " m over " +
        std::to_string(nominal_length) + " m needs " +
        (resampled == std::numeric_limits<std::size_t>::max() ? std::string("too many") : std::to_string(resampled)) +
        " points (at most " + std::to_string(kMaxSeamPoints) + ")");

  std::mt19937_64 rng(waviness_.seed);
  for (double& phase : wave_phase_) phase = 2.0 * kPi * unit_uniform(rng);

  // Peak normalisation over the nominal path, sampled much finer than the
  // shortest wavelength.
  const double shortest = waviness_.wavelength * kWaveRatios[2];
  wave_scale_ = 1.0;
  double peak = 0.0;
  const auto peak_samples = static_cast<long>(std::ceil(nominal_length / (shortest / 200.0)));
  for (long j = 0; j <= peak_samples; ++j)
    peak = std::max(peak,
                    std::abs(waviness_at(nominal_length * static_cast<double>(j) / static_cast<double>(peak_samples))));
  wave_scale_ = peak > 0.0 ? waviness_.amplitude / peak : 0.0;

  const auto samples = static_cast<long>(resampled - 1);
  std::vector<Eigen::Vector3d> wavy;
  wavy.reserve(static_cast<std::size_t>(samples) + 1);
  for (long j = 0; j <= samples; ++j) {
    const double s = nominal_length * static_cast<double>(j) / static_cast<double>(samples);
    wavy.push_back(point(s) + waviness_at(s) * lateral(s));
  }
  points_ = std::move(wavy);
  build_segments();
}

Seam Seam::straight(const Eigen::Vector3d& start, const Eigen::Vector3d& end, const Eigen::Vector3d& up,
                    const Waviness& waviness, const PlateTilt& tilt) {
  return Seam({start, end}, up, waviness, tilt);
}

void Seam::build_segments() {
  const std::size_t n = points_.size() - 1;
  cumulative_.assign(1, 0.0);
  tangents_.clear();
  laterals_.clear();
  ups_.clear();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d d = points_[i + 1] - points_[i];
    const double len = d.norm();
    const Eigen::Vector3d t = d / len;
    const Eigen::Vector3d u = up_ - up_.dot(t) * t;
    if (u.norm() < 1e-9) throw std::invalid_argument("Seam: segment parallel to the plate normal");
    tangents_.push_back(t);
    ups_.push_back(u.normalized());
    laterals_.push_back(t.cross(ups_.back()));
    cumulative_.push_back(cumulative_.back() + len);
  }
  blocks_.clear();
  for (std::size_t first = 0; first < n; first += kSegmentsPerBlock) {
    const std::size_t end = std::min(first + kSegmentsPerBlock, n);  // points first .. end
    Eigen::Vector3d lo = points_[first], hi = lo;
    for (std::size_t i = first + 1; i <= end; ++i) {
      lo = lo.cwiseMin(points_[i]);
      hi = hi.cwiseMax(points_[i]);
    }
    SegmentBlock block;
    block.centre = 0.5 * (lo + hi);
    for (std::size_t i = first; i <= end; ++i)
      block.radius = std::max(block.radius, (points_[i] - block.centre).norm());
    blocks_.push_back(block);
  }
}

std::size_t Seam::segment_at(double s) const {
  if (s <= 0.0) return 0;
  const std::size_t last = segment_count() - 1;
  if (s >= length()) return last;
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), s);
  return std::min(static_cast<std::size_t>(it - cumulative_.begin()) - 1, last);
}

Eigen::Vector3d Seam::point(double s) const {
  const std::size_t i = segment_at(s);
  return points_[i] + tangents_[i] * (s - cumulative_[i]);
}

double Seam::tilt(double s) const {
  if (tilt_.start == tilt_.end) return tilt_.start;
  return tilt_.start + (tilt_.end - tilt_.start) * std::clamp(s / length(), 0.0, 1.0);
}

Eigen::Vector3d Seam::tilted(const Eigen::Vector3d& v, std::size_t i, double s) const {
  const double a = tilt(s);
  if (a == 0.0) return v;
  return std::cos(a) * v + std::sin(a) * tangents_[i].cross(v);
}

Eigen::Vector3d Seam::tangent(double s) const { return tangents_[segment_at(s)]; }
Eigen::Vector3d Seam::lateral(double s) const {
  const std::size_t i = segment_at(s);
  return tilted(laterals_[i], i, s);
}
Eigen::Vector3d Seam::up(double s) const {
  const std::size_t i = segment_at(s);
  return tilted(ups_[i], i, s);
}

Eigen::Isometry3d Seam::frame(double s) const {
  const std::size_t i = segment_at(s);
  Eigen::Isometry3d f = Eigen::Isometry3d::Identity();
  f.linear().col(0) = tangents_[i];
  f.linear().col(1) = tilted(laterals_[i], i, s);
  f.linear().col(2) = -tilted(ups_[i], i, s);
  f.translation() = points_[i] + tangents_[i] * (s - cumulative_[i]);
  return f;
}

SeamProjection Seam::project(const Eigen::Vector3d& p) const {
  const std::size_t last = segment_count() - 1;
  double best = std::numeric_limits<double>::infinity();
  std::size_t best_i = 0;
  double best_u = 0.0;
  for (std::size_t i = 0; i <= last; ++i) {
    const double seg_len = cumulative_[i + 1] - cumulative_[i];
    double u = (p - points_[i]).dot(tangents_[i]);
    if (i > 0) u = std::max(u, 0.0);  // the first and last segments extend past the ends
    if (i < last) u = std::min(u, seg_len);
    const double d2 = (p - (points_[i] + u * tangents_[i])).squaredNorm();
    if (d2 < best) {
      best = d2;
      best_i = i;
      best_u = u;
    }
  }
  SeamProjection r;
  r.s = cumulative_[best_i] + best_u;
  r.closest = points_[best_i] + best_u * tangents_[best_i];
  const Eigen::Vector3d d = p - r.closest;
  r.lateral = d.dot(tilted(laterals_[best_i], best_i, r.s));
  r.height = d.dot(tilted(ups_[best_i], best_i, r.s));
  r.along = d.dot(tangents_[best_i]);
  return r;
}

double Seam::waviness_at(double s) const {
  if (wave_scale_ == 0.0) return 0.0;
  double w = 0.0;
  for (int k = 0; k < 3; ++k)
    w += kWaveWeights[k] * std::sin(2.0 * kPi * s / (waviness_.wavelength * kWaveRatios[k]) + wave_phase_[k]);
  return wave_scale_ * w;
}

std::vector<Eigen::Vector3d> arc_points(const Eigen::Vector3d& center, const Eigen::Vector3d& start, double sweep,
                                        const Eigen::Vector3d& axis, double max_sagitta) {
  if (!(axis.norm() > 0.0) || !(max_sagitta > 0.0) || !std::isfinite(sweep))
    throw std::invalid_argument("arc_points: bad axis, sweep or sagitta");
  const Eigen::Vector3d a = axis.normalized();
  const Eigen::Vector3d r = start - center;
  const Eigen::Vector3d r_axial = r.dot(a) * a;
  const Eigen::Vector3d r_radial = r - r_axial;
  const double radius = r_radial.norm();
  if (!(radius > 0.0)) throw std::invalid_argument("arc_points: start lies on the axis");
  // A chord spanning angle phi is radius * (1 - cos(phi / 2)) from the circle.
  const double max_step = std::min(2.0 * std::acos(std::max(-1.0, 1.0 - max_sagitta / radius)), 0.05);
  const auto n = std::max(1L, static_cast<long>(std::ceil(std::abs(sweep) / max_step)));
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(static_cast<std::size_t>(n) + 1);
  for (long j = 0; j <= n; ++j) {
    const double angle = sweep * static_cast<double>(j) / static_cast<double>(n);
    pts.push_back(center + r_axial + Eigen::AngleAxisd(angle, a) * r_radial);
  }
  return pts;
}

SeamPathBuilder::SeamPathBuilder(const Eigen::Vector3d& start, const Eigen::Vector3d& heading,
                                 const Eigen::Vector3d& up)
    : up_(up.normalized()), points_{start} {
  heading_ = heading - heading.dot(up_) * up_;
  if (!(heading_.norm() > 1e-12)) throw std::invalid_argument("SeamPathBuilder: heading parallel to up");
  heading_.normalize();
}

SeamPathBuilder& SeamPathBuilder::line(double length) {
  if (!(length > 0.0)) throw std::invalid_argument("SeamPathBuilder::line: length must be > 0");
  points_.push_back(points_.back() + length * heading_);
  return *this;
}

SeamPathBuilder& SeamPathBuilder::arc(double radius, double turn, double max_sagitta) {
  if (!(radius > 0.0) || !std::isfinite(turn)) throw std::invalid_argument("SeamPathBuilder::arc: bad radius/turn");
  if (turn == 0.0) return *this;
  const Eigen::Vector3d left = up_.cross(heading_);
  const Eigen::Vector3d center = points_.back() + (turn > 0.0 ? radius : -radius) * left;
  const auto pts = arc_points(center, points_.back(), turn, up_, max_sagitta);
  points_.insert(points_.end(), pts.begin() + 1, pts.end());
  heading_ = (Eigen::AngleAxisd(turn, up_) * heading_).normalized();
  return *this;
}

Seam SeamPathBuilder::build(const Waviness& waviness, const PlateTilt& tilt) const {
  return Seam(points_, up_, waviness, tilt);
}

}  // namespace rectify::control

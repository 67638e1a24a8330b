// Seam geometry: the real seam as a polyline in the world frame, with
// optional machining waviness. Ground truth only: the laser sensor never
// reads it, it sees the workpiece built from it.
//
// Frame along the seam at path distance s (right-handed, and the frame a
// tool-mounted sensor has when it is aligned with the seam):
//   tangent(s)  x: direction of travel
//   lateral(s)  y: in the plate plane, tangent x up
//   -up(s)      z: into the plates (up(s) is the plate normal, away from them)
// A plate tilt rolls lateral and up about the tangent by tilt(s).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rectify::control {

// Smooth lateral deviation along the path: a sum of three sinusoids with
// wavelengths wavelength x {1, 0.57, 0.31}, weights {1, 0.6, 0.35} and phases
// drawn from std::mt19937_64(seed), scaled so that the largest |deviation|
// over the seam equals amplitude. Deterministic for a seed.
struct Waviness {
  double amplitude = 0.0;    // peak lateral deviation, m (0: none)
  double wavelength = 0.05;  // longest component, m
  std::uint64_t seed = 1;
};

// The plates' roll about the direction of travel (right-handed), varying
// linearly with path distance from `start` at s = 0 to `end` at the seam's
// end and constant past them: a workpiece whose required tool tilt drifts
// along the seam. rad.
struct PlateTilt {
  double start = 0.0;
  double end = 0.0;
};

// Longest segment a seam with a varying plate tilt keeps (it is subdivided
// to this), m: the workpiece's flat strips then follow the twist to well
// under a micrometre.
constexpr double kTiltStation_m = 0.002;

// Most points a seam may be resampled to for its waviness: the workpiece
// mesh has 20 triangles per point, Bullet's quantised BVH indexes at most
// 2^21 of them, and every point costs the truth projection time on every
// servo tick.
constexpr std::size_t kMaxSeamPoints = 50000;

// Points Seam resamples a path of `length` (m) to for waviness of
// `wavelength` (m): both ends included, spaced <= 1/24 of the shortest
// component. Saturates instead of overflowing for absurd ratios.
std::size_t waviness_sample_count(double length, double wavelength);

struct SeamProjection {
  double s = 0.0;        // path distance of the closest seam point, m (< 0 or > length(): on the extended ends)
  double lateral = 0.0;  // (p - closest) . lateral(s), m
  double height = 0.0;   // (p - closest) . up(s), m (> 0: above the plates)
  double along = 0.0;    // (p - closest) . tangent(s), m (non-zero only past an end)
  Eigen::Vector3d closest = Eigen::Vector3d::Zero();
};

class Seam {
 public:
  // Polyline through `points` (at least 2; consecutive duplicates are
  // dropped). `up` is the plate normal; no segment may be parallel to it.
  // With waviness, the polyline is resampled at <= 1/24 of the shortest
  // waviness wavelength and each sample is displaced along the untilted
  // lateral. With a tilt that varies, segments are subdivided to at most
  // kTiltStation_m. Throws std::invalid_argument on bad input (a tilt must
  // be finite and within +-pi/4), and when the resampled seam would have
  // more than kMaxSeamPoints points.
  explicit Seam(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ(),
                const Waviness& waviness = {}, const PlateTilt& tilt = {});

  static Seam straight(const Eigen::Vector3d& start, const Eigen::Vector3d& end,
                       const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ(), const Waviness& waviness = {},
                       const PlateTilt& tilt = {});

  double length() const { return cumulative_.back(); }

  // Point on the seam at path distance s; beyond the ends the first/last
  // segment is extended straight (the workpiece continues the same way).
  Eigen::Vector3d point(double s) const;
  Eigen::Vector3d tangent(double s) const;  // unit, of the segment holding s
  Eigen::Vector3d lateral(double s) const;  // unit, tangent x up
  Eigen::Vector3d up(double s) const;       // unit plate normal, orthogonal to tangent
  double tilt(double s) const;              // the plate tilt at s, rad
  // Origin point(s), axes (tangent, lateral, -up): the seam pose x_R at s.
  Eigen::Isometry3d frame(double s) const;

  // Closest point of the (end-extended) polyline to p. Linear in the number
  // of segments.
  SeamProjection project(const Eigen::Vector3d& p) const;

  // Lateral deviation the waviness adds at nominal path distance s, m.
  double waviness_at(double s) const;

  const std::vector<Eigen::Vector3d>& points() const { return points_; }
  const std::vector<double>& cumulative_distances() const { return cumulative_; }
  std::size_t segment_count() const { return points_.size() - 1; }
  // Unit directions of segment i (i < segment_count()), before the plate tilt.
  const Eigen::Vector3d& segment_tangent(std::size_t i) const { return tangents_[i]; }
  const Eigen::Vector3d& segment_lateral(std::size_t i) const { return laterals_[i]; }
  const Eigen::Vector3d& segment_up(std::size_t i) const { return ups_[i]; }
  const Eigen::Vector3d& plate_normal() const { return up_; }
  const Waviness& waviness() const { return waviness_; }
  const PlateTilt& plate_tilt() const { return tilt_; }

  // The segments in blocks of kSegmentsPerBlock (block b: segments
  // b * kSegmentsPerBlock onwards), each with a sphere holding its points:
  // a search over the seam can pass over a block the sphere shows is away
  // from what it looks for.
  static constexpr std::size_t kSegmentsPerBlock = 32;
  struct SegmentBlock {
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    double radius = 0.0;
  };
  const std::vector<SegmentBlock>& segment_blocks() const { return blocks_; }

 private:
  // v (orthogonal to segment i's tangent) rolled by the tilt at s.
  Eigen::Vector3d tilted(const Eigen::Vector3d& v, std::size_t i, double s) const;
  std::size_t segment_at(double s) const;
  void build_segments();
  void apply_waviness();

  Eigen::Vector3d up_;
  Waviness waviness_;
  PlateTilt tilt_;
  double wave_scale_ = 0.0;  // normalises the peak deviation to the amplitude
  double wave_phase_[3] = {0.0, 0.0, 0.0};
  std::vector<Eigen::Vector3d> points_;
  std::vector<double> cumulative_;
  std::vector<Eigen::Vector3d> tangents_, laterals_, ups_;
  std::vector<SegmentBlock> blocks_;
};

// Points of a circular arc about the line through `center` along `axis`,
// starting at `start` and turning by `sweep` rad (right-handed about axis),
// both ends included, sampled so that no chord is further than max_sagitta
// from the circle.
std::vector<Eigen::Vector3d> arc_points(const Eigen::Vector3d& center, const Eigen::Vector3d& start, double sweep,
                                        const Eigen::Vector3d& axis = Eigen::Vector3d::UnitZ(),
                                        double max_sagitta = 1e-6);

// Builds a seam path from straight pieces and tangent arcs, like a turtle
// moving in the plate plane.
class SeamPathBuilder {
 public:
  SeamPathBuilder(const Eigen::Vector3d& start, const Eigen::Vector3d& heading,
                  const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());
  SeamPathBuilder& line(double length);
  // Tangent arc of `radius`; turn > 0 turns left (counter-clockwise about up).
  SeamPathBuilder& arc(double radius, double turn, double max_sagitta = 1e-6);

  const std::vector<Eigen::Vector3d>& points() const { return points_; }
  const Eigen::Vector3d& position() const { return points_.back(); }
  const Eigen::Vector3d& heading() const { return heading_; }
  Seam build(const Waviness& waviness = {}, const PlateTilt& tilt = {}) const;

 private:
  Eigen::Vector3d up_, heading_;
  std::vector<Eigen::Vector3d> points_;
};

}  // namespace rectify::control

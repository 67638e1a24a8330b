#include "rectify_control/program.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace rectify::control {

Seam build_seam(const SeamSettings& m) {
  const Eigen::Vector3d start(m.start[0], m.start[1], m.start[2]);
  Eigen::Vector3d dir(m.direction[0], m.direction[1], m.direction[2]);
  dir.normalize();
  const Waviness wav{m.waviness_amplitude_m, m.waviness_wavelength_m, m.waviness_seed};
  const PlateTilt tilt{m.plate_tilt_start_rad, m.plate_tilt_end_rad};
  if (m.shape == "polyline") {
    std::vector<Eigen::Vector3d> pts;
    for (const auto& p : m.points) pts.emplace_back(p[0], p[1], p[2]);
    return Seam(pts, Eigen::Vector3d::UnitZ(), wav, tilt);
  }
  if (m.shape == "arc" && m.arc_plane == "vertical") {
    const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d heading = (dir - dir.dot(up) * up).normalized();
    const Eigen::Vector3d lateral = heading.cross(up);  // turning about it by > 0 rises
    return Seam(arc_points(start + m.arc_radius_m * up, start, m.length_m / m.arc_radius_m, lateral), up, wav, tilt);
  }
  if (m.shape == "arc") {
    const double turn = m.length_m / m.arc_radius_m;  // signed: > 0 turns left
    SeamPathBuilder b(start, dir);
    b.arc(std::fabs(m.arc_radius_m), turn);
    return b.build(wav, tilt);
  }
  return Seam::straight(start, start + m.length_m * dir, Eigen::Vector3d::UnitZ(), wav, tilt);
}

Seam build_taught_path(const SeamSettings& seam, const ProgramSettings& program) {
  SeamSettings nominal = seam;  // taught on the nominal plates: no waviness, no tilt
  nominal.waviness_amplitude_m = 0.0;
  nominal.plate_tilt_start_rad = nominal.plate_tilt_end_rad = 0.0;
  const Seam real = build_seam(nominal);
  const double length = real.length();
  if (program.path == "chord") {
    const Eigen::Vector3d a = real.point(0.0), b = real.point(length);
    const Eigen::Vector3d lat = (b - a).normalized().cross(real.plate_normal()).normalized();
    return Seam({a - program.d1_m * lat, b - program.d2_m * lat}, real.plate_normal());
  }
  std::vector<Eigen::Vector3d> pts;
  const auto& cum = real.cumulative_distances();
  for (size_t i = 0; i < real.points().size(); ++i) {
    const double s = cum[i];
    const double d = program.d1_m + (program.d2_m - program.d1_m) * (s / length);
    // Lateral at a vertex: the mean of the segments meeting there.
    Eigen::Vector3d lat = real.segment_lateral(std::min(i, real.segment_count() - 1));
    if (i > 0 && i < real.segment_count()) lat = (lat + real.segment_lateral(i - 1)).normalized();
    pts.push_back(real.points()[i] - d * lat);
  }
  return Seam(pts, real.plate_normal());
}

Eigen::Isometry3d path_pose(const Seam& path, double s) { return path.frame(s); }

Eigen::VectorXd weld_seed(const Chain& chain, const Eigen::Vector3d& target) {
  Eigen::VectorXd q = Eigen::VectorXd::Zero(chain.dof());
  if (chain.dof() >= 6) {
    // J1 faces the target; shoulder forward, elbow up, wrist bent down.
    q[0] = std::atan2(target.y(), target.x());
    q[1] = 0.3;
    q[2] = 0.1;
    q[4] = -(M_PI / 2.0 - 0.4);
  }
  return q;
}

namespace {

// Joint j's range for seeding: its limits, [-pi, pi] where it has none.
std::pair<double, double> seed_range(const Chain& chain, int j) {
  const double lo = chain.lower()[j], hi = chain.upper()[j];
  return {std::isfinite(lo) ? lo : -M_PI, std::isfinite(hi) ? hi : M_PI};
}

// v put into joint j's limits: by whole turns where that lands inside (a
// revolute joint), else clamped.
double into_limits(const Chain& chain, int j, double v) {
  const double lo = chain.lower()[j], hi = chain.upper()[j];
  if (!chain.movable_joints()[j].prismatic) {
    while (v > hi && v - 2.0 * M_PI >= lo) v -= 2.0 * M_PI;
    while (v < lo && v + 2.0 * M_PI <= hi) v += 2.0 * M_PI;
  }
  return std::clamp(v, lo, hi);
}

// J1 turned to face the target (J1 about the base's vertical, as for any
// floor-mounted arm).
void face(const Chain& chain, const Eigen::Vector3d& target, Eigen::VectorXd& q) {
  if (chain.dof() > 0) q[0] = std::atan2(target.y(), target.x());
}

// The wrist flipped: the last three joints (a, b, c) -> (a + pi, -b, c + pi),
// the same tool pose for a spherical wrist.
Eigen::VectorXd wrist_flipped(const Chain& chain, Eigen::VectorXd q) {
  const int n = chain.dof();
  if (n < 6) return q;
  q[n - 3] += M_PI;
  q[n - 2] = -q[n - 2];
  q[n - 1] += M_PI;
  return q;
}

// splitmix64: the same numbers on every platform (std::uniform_real_distribution's are not).
struct SplitMix64 {
  uint64_t state;
  double uniform() {  // [0, 1)
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }
};

}  // namespace

std::vector<Eigen::VectorXd> start_seeds(const Chain& chain, const Eigen::Vector3d& target) {
  const int n = chain.dof();
  std::vector<Eigen::VectorXd> seeds;
  // Every seed but weld_seed (as it always was) put into the limits.
  const auto add = [&](Eigen::VectorXd q) {
    if (!seeds.empty()) {
      for (int j = 0; j < n; ++j) q[j] = into_limits(chain, j, q[j]);
    }
    for (const auto& s : seeds) {
      if (s == q) return;
    }
    seeds.push_back(q);
  };
  add(weld_seed(chain, target));
  add(wrist_flipped(chain, weld_seed(chain, target)));
  add(Eigen::VectorXd::Zero(n));
  Eigen::VectorXd middle(n);
  for (int j = 0; j < n; ++j) {
    const auto [lo, hi] = seed_range(chain, j);
    middle[j] = 0.5 * (lo + hi);
  }
  add(middle);
  face(chain, target, middle);
  add(middle);

  // The bending joints: those whose axis at q = 0 is not J1's (for an arm
  // standing upright, the shoulder, the elbow and the wrist's bend); the
  // others (J1's axis: the turns) stay at 0. Elbow up and down: the bends
  // all one way, or alternating, both signs.
  std::vector<int> bends;
  if (n > 1) {
    const Jacobian jac = chain.jacobian(Eigen::VectorXd::Zero(n), Frame::Base);
    const Eigen::Vector3d first = jac.block<3, 1>(3, 0);
    for (int j = 1; j < n; ++j) {
      if (chain.movable_joints()[j].prismatic) continue;
      const Eigen::Vector3d axis = jac.block<3, 1>(3, j);
      if (std::fabs(axis.dot(first)) < 0.9 * axis.norm() * first.norm()) bends.push_back(j);
    }
  }
  constexpr double kBend = 0.8;  // rad
  for (const double first_sign : {1.0, -1.0}) {
    for (const bool alternate : {false, true}) {
      Eigen::VectorXd q = Eigen::VectorXd::Zero(n);
      face(chain, target, q);
      double sign = first_sign;
      for (const int j : bends) {
        q[j] = sign * kBend;
        if (alternate) sign = -sign;
      }
      add(q);
    }
  }

  // The rest: uniform within the limits (J1 facing the target on every
  // other one), from a fixed PRNG seed. Bounded tries: a chain with nothing
  // to vary (no joints, or none with a range) gives only duplicates.
  SplitMix64 rng{0x5EED5EEDull};
  for (size_t k = 0; k < 4 * kMaxStartSeeds && seeds.size() < kMaxStartSeeds; ++k) {
    Eigen::VectorXd q(n);
    for (int j = 0; j < n; ++j) {
      const auto [lo, hi] = seed_range(chain, j);
      q[j] = lo + (hi - lo) * rng.uniform();
    }
    if (k % 2 == 0) face(chain, target, q);
    add(q);
  }
  return seeds;
}

double limit_margin(const Chain& chain, const Eigen::VectorXd& q) {
  double margin = 0.5;
  for (int j = 0; j < chain.dof(); ++j) {
    const double lo = chain.lower()[j], hi = chain.upper()[j];
    if (!std::isfinite(lo) || !std::isfinite(hi) || !(hi > lo)) continue;
    margin = std::min(margin, std::min(q[j] - lo, hi - q[j]) / (hi - lo));
  }
  return margin;
}

namespace {

bool within_limits(const Chain& chain, const Eigen::VectorXd& q) {
  return (q.array() >= chain.lower().array()).all() && (q.array() <= chain.upper().array()).all();
}

}  // namespace

StartConfiguration choose_start(const Chain& chain, const Eigen::Isometry3d& target, const IkOptions& options) {
  const std::vector<Eigen::VectorXd> seeds = start_seeds(chain, target.translation());
  StartConfiguration best;
  best.seeds_tried = static_cast<int>(seeds.size());
  IkResult closest;  // for the message: the smallest residual
  int closest_seed = -1;
  double closest_cost = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < seeds.size(); ++k) {
    const IkResult ik = chain.inverse(target, seeds[k], options);
    if (ik.success && within_limits(chain, ik.q)) {
      const double margin = limit_margin(chain, ik.q);
      // The first seed (weld_seed) is kept whenever it converges: the ER10L's
      // start joints stay what they always were.
      if (k == 0) return {ik.q, 0, 1, margin};
      if (best.seed < 0 || margin > best.limit_margin) {
        best.q = ik.q;
        best.seed = static_cast<int>(k);
        best.limit_margin = margin;
      }
      continue;
    }
    const double cost = ik.position_error * ik.position_error + ik.orientation_error * ik.orientation_error;
    if (!(cost >= closest_cost)) {
      closest = ik;
      closest_seed = static_cast<int>(k);
      closest_cost = cost;
    }
  }
  if (best.seed >= 0) return best;

  const Eigen::Vector3d p = target.translation();
  const Eigen::Quaterniond r(target.linear());
  std::ostringstream os;
  os << "program: start pose at (" << p.x() << ", " << p.y() << ", " << p.z()
     << ") m, orientation quaternion (w, x, y, z) (" << r.w() << ", " << r.x() << ", " << r.y() << ", " << r.z()
     << ") in '" << chain.root_link() << "', is not reachable by arm '" << chain.robot_name() << "' ("
     << chain.root_link() << " -> " << chain.tip_link() << ", " << chain.dof() << " joints): none of " << seeds.size()
     << " IK seeds converged; best residual " << closest.position_error << " m, " << closest.orientation_error
     << " rad (seed " << closest_seed << ")";
  throw std::runtime_error(os.str());
}

ProgramPlayer::ProgramPlayer(const Chain& chain, const SeamSettings& seam, const ProgramSettings& program,
                             double servo_rate_hz)
    : chain_(chain),
      taught_(build_taught_path(seam, program)),
      speed_(program.speed_m_s),
      lead_in_(program.lead_in_s),
      servo_period_s_(1.0 / servo_rate_hz) {
  duration_s_ = lead_in_ + taught_.length() / speed_ + program.lead_out_s;
  // Checked as a double: run records are sized by the tick count, and a
  // crawling speed would overflow the cast or ask for terabytes.
  const double ticks = std::ceil(duration_s_ / servo_period_s_) + 1.0;
  if (!(ticks >= 1.0 && ticks <= static_cast<double>(kMaxProgramTicks))) {
    std::ostringstream os;
    os << "program: " << duration_s_ << " s at " << servo_rate_hz << " Hz is " << ticks << " servo ticks (at most "
       << kMaxProgramTicks << ")";
    throw std::runtime_error(os.str());
  }
  ticks_ = static_cast<int64_t>(ticks);
  const Eigen::Isometry3d start = path_pose(taught_, 0.0);
  IkOptions opt;
  opt.max_iterations = 500;
  start_q_ = choose_start(chain_, start, opt).q;
  q_ = start_q_;
}

double ProgramPlayer::path_distance(double t_s) const {
  const double s = speed_ * (t_s - lead_in_);
  return std::clamp(s, 0.0, taught_.length());
}

Eigen::Isometry3d ProgramPlayer::pose_at_tick(int64_t tick) const {
  return path_pose(taught_, path_distance(static_cast<double>(tick) * servo_period_s_));
}

const Eigen::VectorXd& ProgramPlayer::joints_at_tick(int64_t tick) {
  if (tick == tick_) return q_;
  if (tick < tick_) throw std::logic_error("ProgramPlayer: ticks must increase");
  tick_ = tick;
  IkOptions opt;
  opt.max_iterations = 50;
  const IkResult ik = chain_.inverse(pose_at_tick(tick), q_, opt);
  worst_ik_error_m_ = std::max(worst_ik_error_m_, ik.position_error);
  if (!ik.success) {
    std::ostringstream os;
    os << "program: IK failed at tick " << tick << " (residual " << ik.position_error << " m)";
    throw std::runtime_error(os.str());
  }
  q_ = ik.q;
  return q_;
}

}  // namespace rectify::control

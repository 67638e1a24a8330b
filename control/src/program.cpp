#include "rectify_control/program.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace rectify::control {

Seam build_seam(const SeamSettings& m) {
  const Eigen::Vector3d start(m.start[0], m.start[1], m.start[2]);
  Eigen::Vector3d dir(m.direction[0], m.direction[1], m.direction[2]);
  dir.normalize();
  const Waviness wav{m.waviness_amplitude_m, m.waviness_wavelength_m, m.waviness_seed};
  if (m.shape == "polyline") {
    std::vector<Eigen::Vector3d> pts;
    for (const auto& p : m.points) pts.emplace_back(p[0], p[1], p[2]);
    return Seam(pts, Eigen::Vector3d::UnitZ(), wav);
  }
  if (m.shape == "arc") {
    const double turn = m.length_m / m.arc_radius_m;  // signed: > 0 turns left
    SeamPathBuilder b(start, dir);
    b.arc(std::fabs(m.arc_radius_m), turn);
    return b.build(wav);
  }
  return Seam::straight(start, start + m.length_m * dir, Eigen::Vector3d::UnitZ(), wav);
}

Seam build_taught_path(const SeamSettings& seam, const ProgramSettings& program) {
  SeamSettings nominal = seam;
  nominal.waviness_amplitude_m = 0.0;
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
  const IkResult ik = chain_.inverse(start, weld_seed(chain_, start.translation()), opt);
  if (!ik.success) {
    std::ostringstream os;
    os << "program: start pose (" << start.translation().transpose() << ") m is not reachable by " << chain_.tip_link()
       << " (IK residual " << ik.position_error << " m, " << ik.orientation_error << " rad)";
    throw std::runtime_error(os.str());
  }
  start_q_ = ik.q;
  q_ = ik.q;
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

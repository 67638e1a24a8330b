#include "rectify_scenario/scenario.hpp"

#include <rectify/rectify.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <toml++/toml.h>

#include "rectify_control/program.hpp"
#include "rectify_control/seam.hpp"
#include "rectify_scenario/data_path.hpp"
#include "toml_keys.hpp"

namespace rectify {

using namespace rectify::control;

static_assert(kKpMax == RECTIFY_KP_MAX, "the scenario's kp range is the library's");

namespace {

using namespace rectify::toml_keys;

void apply(Scenario& s, const toml::table& root) {
  for (auto&& [k, v] : root) {
    static const char* sections[] = {"robot", "seam", "sensor", "program", "controller", "run"};
    bool known = false;
    for (const char* name : sections) known = known || k.str() == name;
    if (!known) fail(std::string(k.str()), "unknown section (known: robot, seam, sensor, program, controller, run)", v);
  }
  auto& r = s.robot;
  apply_section(root, "robot",
                {{"urdf", text(r.urdf)},
                 {"base_link", text(r.base_link)},
                 {"tool_link", text(r.tool_link)},
                 {"physics_rate_hz", num(r.physics_rate_hz)},
                 {"servo_rate_hz", num(r.servo_rate_hz)},
                 {"gravity", flag(r.gravity)},
                 {"solver_iterations", integer(r.solver_iterations, kSolverIterationsMin, kSolverIterationsMax)},
                 {"command_lag_s", num(r.command_lag_s)},
                 {"max_command_step_m", num(r.max_command_step_m)},
                 {"max_command_step_rad", num(r.max_command_step_rad)}});
  auto& m = s.seam;
  apply_section(root, "seam",
                {{"shape", text(m.shape)},
                 {"start", vec3(m.start)},
                 {"direction", vec3(m.direction)},
                 {"length_m", num(m.length_m)},
                 {"points",
                  [&m](const toml::node& n, const std::string& k) {
                    const auto* arr = n.as_array();
                    if (!arr) fail(k, "expected an array of [x, y, z] points", n);
                    if (arr->size() > kMaxPolylinePoints)
                      fail(k,
                           "must be at most " + std::to_string(kMaxPolylinePoints) + " points (got " +
                               std::to_string(arr->size()) + ")",
                           n);
                    m.points.clear();
                    for (size_t i = 0; i < arr->size(); ++i)
                      m.points.push_back(as_vec3((*arr)[i], k + "[" + std::to_string(i) + "]"));
                  }},
                 {"arc_radius_m", num(m.arc_radius_m)},
                 {"arc_plane", text(m.arc_plane)},
                 {"waviness_amplitude_m", num(m.waviness_amplitude_m)},
                 {"waviness_wavelength_m", num(m.waviness_wavelength_m)},
                 {"waviness_seed", seed(m.waviness_seed)},
                 {"plate_thickness_m", num(m.plate_thickness_m)},
                 {"plate_width_m", num(m.plate_width_m)},
                 {"plate_tilt_start_rad", num(m.plate_tilt_start_rad)},
                 {"plate_tilt_end_rad", num(m.plate_tilt_end_rad)}});
  auto& e = s.sensor;
  apply_section(root, "sensor",
                {{"rate_hz", num(e.rate_hz)},
                 {"noise_sigma_m", num(e.noise_sigma_m)},
                 {"quantisation_m", num(e.quantisation_m)},
                 {"latency_s", num(e.latency_s)},
                 {"invalid_rate", num(e.invalid_rate)},
                 {"fov_m", num(e.field_of_view_m)},
                 {"standoff_m", num(e.standoff_m)},
                 {"look_ahead_m", num(e.look_ahead_m)},
                 {"rays", integer(e.rays, kRaysMin, kRaysMax)}});
  auto& p = s.program;
  apply_section(root, "program",
                {{"path", text(p.path)},
                 {"d1_m", num(p.d1_m)},
                 {"d2_m", num(p.d2_m)},
                 {"speed_m_s", num(p.speed_m_s)},
                 {"lead_in_s", num(p.lead_in_s)},
                 {"lead_out_s", num(p.lead_out_s)}});
  apply_section(root, "controller", controller_keys(s.controller));
  auto& u = s.run;
  apply_section(root, "run", {{"seed", seed(u.seed)}, {"csv", text(u.csv)}});
}

void check_vec3(const std::array<double, 3>& v, const std::string& key) {
  for (size_t k = 0; k < 3; ++k)
    check(std::fabs(v[k]) <= kMaxCoordinate_m, key + "[" + std::to_string(k) + "]",
          "a finite coordinate within +-" + num_text(kMaxCoordinate_m) + " m", v[k]);
}

// Polyline geometry the workpiece mesh and the sensor can be built on. A
// seam that folds back on itself makes plates that overlap and degenerate
// mitres at the fold; a segment along the plate normal has no lateral
// direction.
double check_polyline(const SeamSettings& m) {
  const auto& pts = m.points;
  const size_t n = pts.size();
  if (!(n >= 2 && n <= kMaxPolylinePoints))
    throw ScenarioError("seam.points: must be 2 to " + std::to_string(kMaxPolylinePoints) +
                        " points for a polyline (got " + std::to_string(n) + ")");
  for (size_t i = 0; i < n; ++i) check_vec3(pts[i], "seam.points[" + std::to_string(i) + "]");
  const auto pair = [](size_t i) { return "points " + std::to_string(i) + "-" + std::to_string(i + 1); };
  double total = 0.0;
  std::vector<std::array<double, 3>> dir(n - 1);
  std::vector<double> plan_length(n - 1);
  for (size_t i = 0; i + 1 < n; ++i) {
    const double dx = pts[i + 1][0] - pts[i][0], dy = pts[i + 1][1] - pts[i][1], dz = pts[i + 1][2] - pts[i][2];
    const double len = std::sqrt(dx * dx + dy * dy + dz * dz);
    plan_length[i] = std::hypot(dx, dy);
    check(len >= kMinSegmentLength_m, "seam.points",
          "a polyline whose segments are at least " + num_text(kMinSegmentLength_m * 1e3) + " mm long (" + pair(i) +
              ": m shown)",
          len);
    check(std::atan2(std::fabs(dz), plan_length[i]) * kDeg <= 45.0, "seam.points",
          "a polyline at most 45 deg out of the plate plane xy (" + pair(i) + ": deg shown)",
          std::atan2(std::fabs(dz), plan_length[i]) * kDeg);
    dir[i] = {dx / len, dy / len, dz / len};
    total += len;
  }
  check(total <= kMaxSeamLength_m, "seam.points",
        "a polyline at most " + num_text(kMaxSeamLength_m) + " m long (length shown)", total);
  for (size_t i = 1; i + 1 < n; ++i) {
    const double c = dir[i - 1][0] * dir[i][0] + dir[i - 1][1] * dir[i][1] + dir[i - 1][2] * dir[i][2];
    const double turn = std::acos(std::clamp(c, -1.0, 1.0)) * kDeg;
    check(turn <= 90.0, "seam.points",
          "a polyline that turns by at most 90 deg at a point (point " + std::to_string(i) +
              ": deg shown; a seam cannot fold back on itself)",
          turn);
  }
  // In the plate plane, samples a path distance ds apart must be at least
  // min(clearance, ds / sqrt 2) apart: straight runs and corners of up to 90
  // deg pass, hairpins, overlaps and crossings do not.
  struct Sample {
    double x, y, s;
    size_t segment;
  };
  std::vector<Sample> samples;
  const double step = kSeamClearance_m / 4.0;
  double s_plan = 0.0;
  for (size_t i = 0; i + 1 < n; ++i) {
    const auto k = static_cast<size_t>(std::ceil(plan_length[i] / step));
    for (size_t j = 0; j < k; ++j) {
      const double f = static_cast<double>(j) / static_cast<double>(k);
      samples.push_back({pts[i][0] + f * (pts[i + 1][0] - pts[i][0]), pts[i][1] + f * (pts[i + 1][1] - pts[i][1]),
                         s_plan + f * plan_length[i], i});
    }
    s_plan += plan_length[i];
  }
  samples.push_back({pts[n - 1][0], pts[n - 1][1], s_plan, n - 2});
  const double c2 = kSeamClearance_m * kSeamClearance_m;
  for (size_t a = 0; a < samples.size(); ++a)
    for (size_t b = a + 1; b < samples.size(); ++b) {
      const double dx = samples[b].x - samples[a].x, dy = samples[b].y - samples[a].y;
      const double ds = samples[b].s - samples[a].s;
      const double d2 = dx * dx + dy * dy;
      if (d2 < std::min(c2, 0.5 * ds * ds) * (1.0 - 1e-9)) {
        std::ostringstream os;
        os << "seam.points: must not fold back on or cross itself in the plate plane (its parts at least "
           << kSeamClearance_m * 1e3 << " mm apart) (got " << std::sqrt(d2) << " m between " << pair(samples[a].segment)
           << " and " << pair(samples[b].segment) << ")";
        throw ScenarioError(os.str());
      }
    }
  return total;
}

}  // namespace

std::string Scenario::resolve(const std::string& path) { return data_path(path); }

void validate(const Scenario& s) {
  // Every rule is written !(x >= lo && x <= hi)-style (through check), so NaN fails it.
  const auto& r = s.robot;
  validate_robot_names(r);
  check(r.physics_rate_hz >= 100 && r.physics_rate_hz <= 20000, "robot.physics_rate_hz", "in [100, 20000] Hz",
        r.physics_rate_hz);
  check(r.servo_rate_hz >= 10 && r.servo_rate_hz <= r.physics_rate_hz, "robot.servo_rate_hz",
        "in [10 Hz, physics_rate_hz]", r.servo_rate_hz);
  check(std::fabs(std::fmod(r.physics_rate_hz, r.servo_rate_hz)) < 1e-9, "robot.servo_rate_hz",
        "a divisor of physics_rate_hz", r.servo_rate_hz);
  check_int(r.solver_iterations >= kSolverIterationsMin && r.solver_iterations <= kSolverIterationsMax,
            "robot.solver_iterations", "in [1, 1000]", r.solver_iterations);
  check(r.command_lag_s >= 0.0 && r.command_lag_s <= 1.0, "robot.command_lag_s", "in [0, 1] s", r.command_lag_s);
  check(r.max_command_step_m >= 1e-6 && r.max_command_step_m <= 0.01, "robot.max_command_step_m", "in [1 um, 10 mm]",
        r.max_command_step_m);
  check(r.max_command_step_rad >= 1e-5 && r.max_command_step_rad <= 0.1, "robot.max_command_step_rad",
        "in [1e-5, 0.1] rad", r.max_command_step_rad);
  const double servo_period_s = 1.0 / r.servo_rate_hz;
  const std::string servo_period = "one servo period (" + num_text(servo_period_s) + " s)";

  const auto& m = s.seam;
  if (m.shape != "line" && m.shape != "polyline" && m.shape != "arc")
    throw ScenarioError("seam.shape: must be \"line\", \"polyline\" or \"arc\" (got \"" + m.shape + "\")");
  check(m.length_m >= 0.001 && m.length_m <= kMaxSeamLength_m, "seam.length_m", "in [1 mm, 3 m]", m.length_m);
  check_vec3(m.start, "seam.start");
  const double dn =
      std::sqrt(m.direction[0] * m.direction[0] + m.direction[1] * m.direction[1] + m.direction[2] * m.direction[2]);
  check(std::isfinite(dn) && dn > 1e-9, "seam.direction", "a finite non-zero vector (norm shown)", dn);
  // The plates lie in xy: a seam along their normal has no lateral direction.
  const double elevation_deg = std::atan2(std::fabs(m.direction[2]), std::hypot(m.direction[0], m.direction[1])) * kDeg;
  if (m.shape != "polyline")
    check(elevation_deg <= 45.0, "seam.direction", "at most 45 deg out of the plate plane xy (deg shown)",
          elevation_deg);
  // Checked whatever the shape: a NaN is never a value, even where it is not read.
  const double radius = std::fabs(m.arc_radius_m);
  check(radius >= 0.05 && radius <= 1000.0, "seam.arc_radius_m", "|r| in [0.05, 1000] m", m.arc_radius_m);
  for (size_t i = 0; i < m.points.size(); ++i) check_vec3(m.points[i], "seam.points[" + std::to_string(i) + "]");
  if (m.arc_plane != "plate" && m.arc_plane != "vertical")
    throw ScenarioError("seam.arc_plane: must be \"plate\" or \"vertical\" (got \"" + m.arc_plane + "\")");
  if (m.shape == "arc" && m.arc_plane == "vertical")
    check(elevation_deg + std::fabs(m.length_m / m.arc_radius_m) * kDeg <= 45.0, "seam.length_m",
          "short enough that a vertical arc ends at most 45 deg out of the plate plane xy (its end's elevation, deg, "
          "shown)",
          elevation_deg + std::fabs(m.length_m / m.arc_radius_m) * kDeg);
  double seam_length = m.length_m;
  if (m.shape == "polyline") seam_length = check_polyline(m);
  if (m.shape == "arc" && m.arc_plane == "plate") {
    // Past a full turn less the clearance, the arc's end comes back onto its start.
    const double longest = radius * (2.0 * kPi - 2.0 * std::asin(std::min(1.0, kSeamClearance_m / (2.0 * radius))));
    check(m.length_m <= longest, "seam.length_m",
          "at most " + num_text(longest) + " m for an arc of radius " + num_text(radius) +
              " m (longer, it comes back "
              "within " +
              num_text(kSeamClearance_m * 1e3) + " mm of its start)",
          m.length_m);
  }
  check(m.waviness_amplitude_m >= 0.0 && m.waviness_amplitude_m <= 0.005, "seam.waviness_amplitude_m", "in [0, 5 mm]",
        m.waviness_amplitude_m);
  check(m.waviness_wavelength_m >= 0.001 && m.waviness_wavelength_m <= 10.0, "seam.waviness_wavelength_m",
        "in [1 mm, 10 m]", m.waviness_wavelength_m);
  if (m.waviness_amplitude_m > 0.0) {
    const size_t points = waviness_sample_count(seam_length, m.waviness_wavelength_m);
    check(points <= kMaxSeamPoints, "seam.waviness_wavelength_m",
          "long enough for at most " + std::to_string(kMaxSeamPoints) + " resampled points over the " +
              num_text(seam_length) + " m seam (" + std::to_string(points) + " here)",
          m.waviness_wavelength_m);
  }
  check(m.plate_thickness_m >= 0.0005 && m.plate_thickness_m <= 0.03, "seam.plate_thickness_m", "in [0.5, 30] mm",
        m.plate_thickness_m);
  check(m.plate_width_m >= 0.01 && m.plate_width_m <= 1.0, "seam.plate_width_m", "in [10 mm, 1 m]", m.plate_width_m);
  check(std::fabs(m.plate_tilt_start_rad) <= 0.35, "seam.plate_tilt_start_rad", "in [-0.35, 0.35] rad (20 deg)",
        m.plate_tilt_start_rad);
  check(std::fabs(m.plate_tilt_end_rad) <= 0.35, "seam.plate_tilt_end_rad", "in [-0.35, 0.35] rad (20 deg)",
        m.plate_tilt_end_rad);

  const auto& e = s.sensor;
  check(e.rate_hz >= 1.0 && e.rate_hz <= r.servo_rate_hz, "sensor.rate_hz", "in [1 Hz, servo_rate_hz]", e.rate_hz);
  check(e.noise_sigma_m >= 0.0 && e.noise_sigma_m <= 0.005, "sensor.noise_sigma_m", "in [0, 5 mm]", e.noise_sigma_m);
  check(e.quantisation_m >= 0.0 && e.quantisation_m <= 0.001, "sensor.quantisation_m", "in [0, 1 mm]",
        e.quantisation_m);
  check(e.latency_s >= 0.0 && e.latency_s <= 2.0, "sensor.latency_s", "in [0, 2] s", e.latency_s);
  check(e.invalid_rate >= 0.0 && e.invalid_rate <= 0.9, "sensor.invalid_rate", "in [0, 0.9]", e.invalid_rate);
  check(e.field_of_view_m >= 0.005 && e.field_of_view_m <= 0.5, "sensor.fov_m", "in [5 mm, 0.5 m]", e.field_of_view_m);
  check(e.standoff_m >= 0.01 && e.standoff_m <= 1.0, "sensor.standoff_m", "in [10 mm, 1 m]", e.standoff_m);
  check(e.look_ahead_m >= 0.0 && e.look_ahead_m <= 0.2, "sensor.look_ahead_m", "in [0, 0.2] m", e.look_ahead_m);
  check_int(e.rays >= kRaysMin && e.rays <= kRaysMax, "sensor.rays", "in [8, 4096]", e.rays);

  const auto& p = s.program;
  if (p.path != "seam" && p.path != "chord")
    throw ScenarioError("program.path: must be \"seam\" or \"chord\" (got \"" + p.path + "\")");
  check(std::fabs(p.d1_m) <= 0.02, "program.d1_m", "within +-20 mm", p.d1_m);
  check(std::fabs(p.d2_m) <= 0.02, "program.d2_m", "within +-20 mm", p.d2_m);
  check(p.speed_m_s >= 1e-4 && p.speed_m_s <= 0.5, "program.speed_m_s", "in [0.1 mm/s, 0.5 m/s]", p.speed_m_s);
  check(p.lead_in_s >= 0.0 && p.lead_in_s <= 60.0, "program.lead_in_s", "in [0, 60] s", p.lead_in_s);
  check(p.lead_out_s >= 0.0 && p.lead_out_s <= 60.0, "program.lead_out_s", "in [0, 60] s", p.lead_out_s);

  validate_controller(s.controller, servo_period_s);

  // The program's length in servo ticks, as ProgramPlayer plans it: run
  // records are sized by it.
  double path_length = 0.0;  // set below, or the catch throws
  try {
    path_length = build_taught_path(m, p).length();
  } catch (const std::exception& err) {
    throw ScenarioError(std::string("seam: cannot build the taught path: ") + err.what());
  }
  const double longest_s = static_cast<double>(kMaxProgramTicks - 1) * servo_period_s;
  const double duration_s = p.lead_in_s + path_length / p.speed_m_s + p.lead_out_s;
  if (!(std::ceil(duration_s / servo_period_s) + 1.0 <= static_cast<double>(kMaxProgramTicks))) {
    std::ostringstream rule;
    rule << "at least " << path_length / std::max(1e-9, longest_s - p.lead_in_s - p.lead_out_s) << " m/s for a "
         << path_length << " m path (at most " << kMaxProgramTicks << " servo ticks: " << longest_s << " s at "
         << r.servo_rate_hz << " Hz, lead-in and lead-out included)";
    check(false, "program.speed_m_s", rule.str(), p.speed_m_s);
  }
}

std::string to_toml(const Scenario& s) {
  std::ostringstream o;
  o.precision(17);
  auto vec = [&o](const std::array<double, 3>& v) { o << '[' << v[0] << ", " << v[1] << ", " << v[2] << ']'; };
  auto str = [&o](const std::string& v) { o << toml::value<std::string>(v); };
  auto flag = [](bool b) { return b ? "true" : "false"; };
  const auto& r = s.robot;
  o << "[robot]\nurdf = ";
  str(r.urdf);
  o << "\nbase_link = ";
  str(r.base_link);
  o << "\ntool_link = ";
  str(r.tool_link);
  o << "\nphysics_rate_hz = " << r.physics_rate_hz << "\nservo_rate_hz = " << r.servo_rate_hz
    << "\ngravity = " << flag(r.gravity) << "\nsolver_iterations = " << r.solver_iterations
    << "\ncommand_lag_s = " << r.command_lag_s << "\nmax_command_step_m = " << r.max_command_step_m
    << "\nmax_command_step_rad = " << r.max_command_step_rad << "\n\n";
  const auto& m = s.seam;
  o << "[seam]\nshape = ";
  str(m.shape);
  o << "\nstart = ";
  vec(m.start);
  o << "\ndirection = ";
  vec(m.direction);
  o << "\nlength_m = " << m.length_m << "\npoints = [";
  for (size_t i = 0; i < m.points.size(); ++i) {
    if (i) o << ", ";
    vec(m.points[i]);
  }
  o << "]\narc_radius_m = " << m.arc_radius_m << "\narc_plane = \"" << m.arc_plane << "\""
    << "\nwaviness_amplitude_m = " << m.waviness_amplitude_m << "\nwaviness_wavelength_m = " << m.waviness_wavelength_m
    << "\nwaviness_seed = " << m.waviness_seed << "\nplate_thickness_m = " << m.plate_thickness_m
    << "\nplate_width_m = " << m.plate_width_m << "\nplate_tilt_start_rad = " << m.plate_tilt_start_rad
    << "\nplate_tilt_end_rad = " << m.plate_tilt_end_rad << "\n\n";
  const auto& e = s.sensor;
  o << "[sensor]\nrate_hz = " << e.rate_hz << "\nnoise_sigma_m = " << e.noise_sigma_m
    << "\nquantisation_m = " << e.quantisation_m << "\nlatency_s = " << e.latency_s
    << "\ninvalid_rate = " << e.invalid_rate << "\nfov_m = " << e.field_of_view_m << "\nstandoff_m = " << e.standoff_m
    << "\nlook_ahead_m = " << e.look_ahead_m << "\nrays = " << e.rays << "\n\n";
  const auto& p = s.program;
  o << "[program]\npath = ";
  str(p.path);
  o << "\nd1_m = " << p.d1_m << "\nd2_m = " << p.d2_m << "\nspeed_m_s = " << p.speed_m_s
    << "\nlead_in_s = " << p.lead_in_s << "\nlead_out_s = " << p.lead_out_s << "\n\n";
  const auto& c = s.controller;
  o << "[controller]\nenabled = " << flag(c.enabled) << "\nkp = " << c.kp << "\nki_per_sample = " << c.ki_per_sample
    << "\nproportional = ";
  str(c.proportional);
  o << "\nmode = ";
  str(c.mode);
  o << "\npredict_alpha = " << c.predict_alpha << "\npredict_beta = " << c.predict_beta
    << "\nseam_fit_length_m = " << c.seam_fit_length_m << "\nseam_point_spacing_m = " << c.seam_point_spacing_m
    << "\nseam_extrapolation_max_m = " << c.seam_extrapolation_max_m << "\nseam_gap_m = " << c.seam_gap_m
    << "\nactuator_delay_s = " << c.actuator_delay_s;
  static const char* names[] = {"x", "y", "z", "rx", "ry", "rz"};
  const auto axis_list = [&o](uint32_t mask) {
    bool first = true;
    for (int i = 0; i < 6; ++i)
      if (mask & (1u << i)) {
        o << (first ? "" : ", ") << '"' << names[i] << '"';
        first = false;
      }
  };
  o << "\nseam_direction_axes = [";
  axis_list(c.seam_direction_axes);
  o << "]\naxes = [";
  axis_list(c.axes);
  o << "]\ntask_limit_m = " << c.task_limit_m << "\njoint_bound_rad = " << c.joint_bound_rad
    << "\njoint_rate_rad_s = " << c.joint_rate_rad_s << "\nstale_timeout_s = " << c.stale_timeout_s
    << "\nramp_out_after_s = " << c.ramp_out_after_s << "\nramp_out_duration_s = " << c.ramp_out_duration_s
    << "\nmax_step_linear_m = " << c.max_step_linear_m << "\nmax_step_angular_rad = " << c.max_step_angular_rad
    << "\nmax_step_joint_rad = " << c.max_step_joint_rad << "\ntakeover_linear_m = " << c.takeover_linear_m
    << "\ntakeover_angular_rad = " << c.takeover_angular_rad << "\nmax_servo_gap_s = " << c.max_servo_gap_s
    << "\nmax_following_error_m = " << c.max_following_error_m << "\n\n";
  o << "[run]\nseed = " << s.run.seed << "\ncsv = ";
  str(s.run.csv);
  o << "\n";
  return o.str();
}

Scenario parse_scenario(const std::string& toml_text, const std::string& origin) {
  Scenario s;
  toml::table root;
  try {
    root = toml::parse(toml_text, origin);
  } catch (const toml::parse_error& err) {
    std::ostringstream os;
    os << origin << ": " << err.description() << " (line " << err.source().begin.line << ")";
    throw ScenarioError(os.str());
  }
  try {
    apply(s, root);
    validate(s);
  } catch (const ScenarioError& err) {
    throw ScenarioError(origin + ": " + err.what());
  }
  return s;
}

Scenario load_scenario(const std::string& path) {
  // A directory opens as an empty stream, and an empty TOML document is the
  // defaults: without these checks `-s some/dir` would run the paper's set-up.
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (path.empty()) throw ScenarioError("scenario file: empty path");
  if (!fs::exists(st)) throw ScenarioError(path + ": no such scenario file");
  if (fs::is_directory(st)) throw ScenarioError(path + ": is a directory, not a scenario file");
  if (!fs::is_regular_file(st)) throw ScenarioError(path + ": not a regular file");
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  if (in) text << in.rdbuf();
  if (!in || in.bad()) throw ScenarioError(path + ": cannot read the scenario file");
  return parse_scenario(text.str(), path);
}

}  // namespace rectify

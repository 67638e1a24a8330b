// Scenario files: defaults are the paper's; bad keys and values are errors naming the key.
#include <gtest/gtest.h>

#include <btBulletCollisionCommon.h>

#include <array>
#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include "rectify_control/program.hpp"
#include "rectify_scenario/scenario.hpp"
#include "rectify_control/seam.hpp"
#include "rectify_sim/workpiece.hpp"

using rectify::parse_scenario;
using rectify::Scenario;
using rectify::ScenarioError;

namespace {

std::string error_of(const std::string& text) {
  try {
    parse_scenario(text, "test.toml");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Scenario, DefaultsAreThePapersSetup) {
  const auto s = parse_scenario("");
  EXPECT_DOUBLE_EQ(s.seam.length_m, 0.5);
  EXPECT_DOUBLE_EQ(s.program.d1_m, 0.0);
  EXPECT_DOUBLE_EQ(s.program.d2_m, -0.008);
  EXPECT_DOUBLE_EQ(s.program.speed_m_s, 0.005);
  EXPECT_DOUBLE_EQ(s.sensor.rate_hz, 25.0);
  EXPECT_DOUBLE_EQ(s.robot.servo_rate_hz, 250.0);
  EXPECT_DOUBLE_EQ(s.ki(), 2.5);  // 0.1 per sample at 25 Hz
}

TEST(Scenario, ValuesOverrideDefaults) {
  const auto s = parse_scenario(R"(
[sensor]
rate_hz = 50
latency_s = 0.12
[controller]
kp = 0.2
ki_per_sample = 0.2
axes = ["y", "z", "rx"]
[seam]
shape = "polyline"
points = [[1.0, -0.2, 0.25], [1.0, 0.0, 0.25], [1.05, 0.2, 0.25]]
)");
  EXPECT_DOUBLE_EQ(s.sensor.rate_hz, 50.0);
  EXPECT_DOUBLE_EQ(s.sensor.latency_s, 0.12);
  EXPECT_DOUBLE_EQ(s.ki(), 10.0);
  EXPECT_EQ(s.controller.axes, 0x0Eu);
  ASSERT_EQ(s.seam.points.size(), 3u);
  EXPECT_DOUBLE_EQ(s.seam.points[2][0], 1.05);
}

TEST(Scenario, UnknownKeyIsNamed) {
  const std::string e = error_of("[sensor]\nnoise_sigma = 0.1\n");
  EXPECT_NE(e.find("sensor.noise_sigma"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  EXPECT_NE(e.find("noise_sigma_m"), std::string::npos) << "should list the known keys: " << e;
  EXPECT_NE(e.find("line 2"), std::string::npos) << e;
}

TEST(Scenario, UnknownSectionIsNamed) {
  const std::string e = error_of("[sensors]\nrate_hz = 25\n");
  EXPECT_NE(e.find("sensors: unknown section"), std::string::npos) << e;
}

TEST(Scenario, OutOfRangeValueIsNamedWithTheValue) {
  std::string e = error_of("[sensor]\nnoise_sigma_m = -0.001\n");
  EXPECT_NE(e.find("sensor.noise_sigma_m"), std::string::npos) << e;
  EXPECT_NE(e.find("-0.001"), std::string::npos) << e;
  e = error_of("[controller]\nkp = -1.0\n");
  EXPECT_NE(e.find("controller.kp"), std::string::npos) << e;
  e = error_of("[robot]\nservo_rate_hz = 300\n");
  EXPECT_NE(e.find("divisor of physics_rate_hz"), std::string::npos) << e;
  e = error_of("[controller]\nstale_timeout_s = 2.0\nramp_out_after_s = 1.0\n");
  EXPECT_NE(e.find("controller.ramp_out_after_s"), std::string::npos) << e;
}

TEST(Scenario, WrongTypeIsNamed) {
  std::string e = error_of("[sensor]\nrate_hz = \"fast\"\n");
  EXPECT_NE(e.find("sensor.rate_hz: expected a number"), std::string::npos) << e;
  e = error_of("[controller]\naxes = [\"y\", \"w\"]\n");
  EXPECT_NE(e.find("unknown axis \"w\""), std::string::npos) << e;
  e = error_of("[seam]\nstart = [1.0, 2.0]\n");
  EXPECT_NE(e.find("seam.start: expected an array of 3 numbers"), std::string::npos) << e;
  e = error_of("[seam]\nshape = \"spiral\"\n");
  EXPECT_NE(e.find("seam.shape"), std::string::npos) << e;
}

TEST(Scenario, SyntaxErrorAndMissingFileAreReported) {
  EXPECT_NE(error_of("[sensor\nrate_hz = 1\n").find("test.toml"), std::string::npos);
  try {
    rectify::load_scenario("/nonexistent/scenario.toml");
    FAIL() << "expected an error";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scenario.toml"), std::string::npos) << e.what();
  }
}

TEST(Scenario, ShippedScenarioFilesAreValid) {
  for (const char* name : {"scenarios/paper.toml"}) {
    const std::string path = rectify::Scenario::resolve(name);
    std::ifstream probe(path);
    ASSERT_TRUE(probe.good()) << path;
    EXPECT_NO_THROW(rectify::load_scenario(path)) << path;
  }
}

TEST(Scenario, ProgramPathIsSeamOrChord) {
  EXPECT_EQ(parse_scenario("[program]\npath = \"chord\"\n").program.path, "chord");
  EXPECT_NE(error_of("[program]\npath = \"spline\"\n").find("program.path"), std::string::npos);
}

TEST(Scenario, ProportionalIsHoldOrPulse) {
  EXPECT_EQ(parse_scenario("[controller]\nkp = 0.1\n").controller.proportional, "hold") << "the library default";
  EXPECT_EQ(parse_scenario("[controller]\nproportional = \"pulse\"\n").controller.proportional, "pulse");
  const std::string e = error_of("[controller]\nproportional = \"sometimes\"\n");
  EXPECT_NE(e.find("controller.proportional"), std::string::npos) << e;
  EXPECT_NE(e.find("sometimes"), std::string::npos) << e;
  EXPECT_EQ(rectify::load_scenario(Scenario::resolve("scenarios/paper.toml")).controller.proportional, "pulse");
}

TEST(Scenario, ModeAndPredictorKeysAreChecked) {
  EXPECT_EQ(parse_scenario("").controller.mode, "pi");
  EXPECT_EQ(parse_scenario("[controller]\nmode = \"predictive\"\n").controller.mode, "predictive");
  std::string e = error_of("[controller]\nmode = \"fuzzy\"\n");
  EXPECT_NE(e.find("controller.mode"), std::string::npos) << e;
  EXPECT_NE(e.find("fuzzy"), std::string::npos) << e;
  e = error_of("[controller]\npredict_alpha = 1.5\n");
  EXPECT_NE(e.find("controller.predict_alpha"), std::string::npos) << e;
  e = error_of("[controller]\npredict_alpha = 0.5\npredict_beta = 3.0\n");
  EXPECT_NE(e.find("controller.predict_beta"), std::string::npos) << e;
  e = error_of("[controller]\nactuator_delay_s = 0.5\n");
  EXPECT_NE(e.find("controller.actuator_delay_s"), std::string::npos) << e;
}

TEST(Scenario, ToTomlReadsBackToTheSameValues) {
  Scenario s = rectify::load_scenario(Scenario::resolve("scenarios/paper.toml"));
  s.seam.shape = "polyline";
  s.seam.points = {{1.0, -0.2, 0.25}, {1.0, 0.1, 0.25}, {1.0000000000000002, 0.3, 0.25}};
  s.program.d1_m = 0.00039;
  s.program.path = "chord";
  s.controller.kp = -0.2;
  s.controller.ki_per_sample = 0.1;  // not exactly representable: must survive
  s.controller.axes = 0x0E;
  s.run.seed = 123456789012345ULL;
  s.run.csv = "a \"quoted\" path.csv";
  const Scenario t = parse_scenario(rectify::to_toml(s), "round trip");
  EXPECT_EQ(rectify::to_toml(t), rectify::to_toml(s));
  EXPECT_EQ(t.program.d1_m, s.program.d1_m);
  EXPECT_EQ(t.controller.ki_per_sample, s.controller.ki_per_sample);
  EXPECT_EQ(t.seam.points[2][0], s.seam.points[2][0]);
  EXPECT_EQ(t.robot.command_lag_s, s.robot.command_lag_s);
  EXPECT_EQ(t.run.seed, s.run.seed);
  EXPECT_EQ(t.run.csv, s.run.csv);
  EXPECT_EQ(t.controller.axes, s.controller.axes);
  EXPECT_EQ(t.controller.proportional, s.controller.proportional);
  s.controller.proportional = "hold";
  s.controller.mode = "predictive";
  s.controller.predict_alpha = 0.15;
  s.controller.actuator_delay_s = 0.05;
  const Scenario u = parse_scenario(rectify::to_toml(s), "round trip");
  EXPECT_EQ(u.controller.proportional, "hold");
  EXPECT_EQ(u.controller.mode, "predictive");
  EXPECT_EQ(u.controller.predict_alpha, 0.15);
  EXPECT_EQ(u.controller.predict_beta, s.controller.predict_beta);
  EXPECT_EQ(u.controller.actuator_delay_s, 0.05);
}

// ---------------------------------------------------------------------------
// Every value validated: NaN, infinities, absurd magnitudes, integer wrap,
// and seam geometry the workpiece and the sensor cannot be built on.

namespace {

// `toml` must fail naming every one of `names`.
void expect_refused(const std::string& toml, const std::vector<std::string>& names) {
  const std::string e = error_of(toml);
  ASSERT_FALSE(e.empty()) << "accepted:\n" << toml;
  for (const auto& name : names) EXPECT_NE(e.find(name), std::string::npos) << "'" << e << "' does not name " << name;
}

std::string polyline(const std::vector<std::array<double, 2>>& xy, double z = 0.25) {
  std::ostringstream os;
  os.precision(17);
  os << "[seam]\nshape = \"polyline\"\npoints = [";
  for (size_t i = 0; i < xy.size(); ++i)
    os << (i ? ", " : "") << "[" << xy[i][0] << ", " << xy[i][1] << ", " << z << "]";
  os << "]\n";
  return os.str();
}

}  // namespace

TEST(ScenarioValidation, EveryNumberRefusesNanAndInfinityByKey) {
  const std::vector<std::string> keys{"robot.physics_rate_hz",
                                      "robot.servo_rate_hz",
                                      "robot.command_lag_s",
                                      "seam.length_m",
                                      "seam.arc_radius_m",
                                      "seam.waviness_amplitude_m",
                                      "seam.waviness_wavelength_m",
                                      "seam.plate_thickness_m",
                                      "seam.plate_width_m",
                                      "seam.plate_tilt_start_rad",
                                      "seam.plate_tilt_end_rad",
                                      "sensor.rate_hz",
                                      "sensor.noise_sigma_m",
                                      "sensor.quantisation_m",
                                      "sensor.latency_s",
                                      "sensor.invalid_rate",
                                      "sensor.fov_m",
                                      "sensor.standoff_m",
                                      "sensor.look_ahead_m",
                                      "program.d1_m",
                                      "program.d2_m",
                                      "program.speed_m_s",
                                      "program.lead_in_s",
                                      "program.lead_out_s",
                                      "controller.kp",
                                      "controller.ki_per_sample",
                                      "controller.predict_alpha",
                                      "controller.predict_beta",
                                      "controller.actuator_delay_s",
                                      "controller.task_limit_m",
                                      "controller.joint_bound_rad",
                                      "controller.joint_rate_rad_s",
                                      "controller.stale_timeout_s",
                                      "controller.ramp_out_after_s",
                                      "controller.ramp_out_duration_s"};
  for (const auto& key : keys) {
    const auto dot = key.find('.');
    const std::string section = key.substr(0, dot), name = key.substr(dot + 1);
    for (const std::string bad : {"nan", "inf", "-inf"})
      expect_refused("[" + section + "]\n" + name + " = " + bad + "\n", {key, bad == "nan" ? "nan" : "inf"});
  }
  expect_refused("[seam]\nplate_tilt_end_rad = 0.5\n", {"seam.plate_tilt_end_rad", "0.5", "20 deg"});
  expect_refused("[controller]\nseam_direction_axes = [\"ry\", \"y\"]\n", {"controller.seam_direction_axes"});
  expect_refused("[seam]\narc_plane = \"sideways\"\n", {"seam.arc_plane", "sideways"});
  expect_refused("[seam]\nshape = \"arc\"\narc_plane = \"vertical\"\narc_radius_m = 0.5\nlength_m = 0.5\n",
                 {"seam.length_m", "45 deg"});
  expect_refused("[seam]\nstart = [nan, -0.25, 0.25]\n", {"seam.start[0]", "nan"});
  expect_refused("[seam]\nstart = [1.0, inf, 0.25]\n", {"seam.start[1]", "inf"});
  expect_refused("[seam]\nstart = [1.0, 0.0, 1e6]\n", {"seam.start[2]", "1e+06"});
  expect_refused("[seam]\ndirection = [nan, 1, 0]\n", {"seam.direction", "nan"});
  expect_refused("[seam]\nshape = \"polyline\"\npoints = [[1.0, 0.0, 0.25], [1.0, nan, 0.25]]\n",
                 {"seam.points[1][1]", "nan"});
  expect_refused("[seam]\narc_radius_m = inf\n", {"seam.arc_radius_m", "inf"});  // even where not read
}

TEST(ScenarioValidation, AbsurdMagnitudesAreRefusedWithTheirUnit) {
  // program.speed_m_s = 1e-9 used to end in std::bad_alloc (the run records are sized by the tick count).
  expect_refused("[program]\nspeed_m_s = 1e-9\n", {"program.speed_m_s", "0.1 mm/s", "1e-09"});
  for (const char* key : {"stale_timeout_s", "ramp_out_duration_s"}) {
    expect_refused(std::string("[controller]\n") + key + " = 1e-9\n", {std::string("controller.") + key, "1e-09"});
    expect_refused(std::string("[controller]\n") + key + " = 100\n", {std::string("controller.") + key, "60 s"});
  }
  expect_refused("[controller]\nramp_out_after_s = 1e9\n", {"controller.ramp_out_after_s", "1e+09"});
  expect_refused("[controller]\nactuator_delay_s = 1e-9\n", {"controller.actuator_delay_s", "1e-09"});
  expect_refused("[sensor]\nrate_hz = 1e-300\n", {"sensor.rate_hz", "1e-300"});
  expect_refused("[seam]\nlength_m = 1e-9\n", {"seam.length_m", "1e-09"});
  expect_refused("[seam]\nwaviness_wavelength_m = 1e9\n", {"seam.waviness_wavelength_m"});
  expect_refused("[seam]\nshape = \"arc\"\narc_radius_m = 1e12\n", {"seam.arc_radius_m", "1e+12"});
  expect_refused("[controller]\ntask_limit_m = 1e6\n", {"controller.task_limit_m"});
  expect_refused("[controller]\njoint_bound_rad = 100\n", {"controller.joint_bound_rad"});
  expect_refused("[controller]\njoint_rate_rad_s = 1e6\n", {"controller.joint_rate_rad_s"});
  // A legal speed still cannot make a program of more than kMaxProgramTicks servo ticks.
  expect_refused("[seam]\nlength_m = 3.0\n[program]\nspeed_m_s = 0.0001\n",
                 {"program.speed_m_s", "servo ticks", "0.0001"});
  // Short waviness over a long seam: too many resampled points (and a mesh Bullet cannot index).
  expect_refused("[seam]\nlength_m = 3.0\nwaviness_amplitude_m = 3e-5\nwaviness_wavelength_m = 0.001\n",
                 {"seam.waviness_wavelength_m", "resampled points", "0.001"});
  expect_refused("[controller]\nmax_following_error_m = 5\n",
                 {"controller.max_following_error_m", "-1 (automatic), 0 (off) or in [0.1 mm, 1 m]", "5"});
  expect_refused("[controller]\nmax_following_error_m = -0.5\n", {"controller.max_following_error_m", "-0.5"});
  expect_refused("[controller]\nmax_following_error_m = 1e-6\n", {"controller.max_following_error_m", "1e-06"});
  EXPECT_EQ(parse_scenario("[controller]\nmax_following_error_m = 0\n").controller.max_following_error_m, 0.0);
  EXPECT_EQ(parse_scenario("[controller]\nmax_following_error_m = 0.004\n").controller.max_following_error_m, 0.004);
  EXPECT_EQ(parse_scenario("").controller.max_following_error_m, -1.0);
  // The values the shipped scenarios use stay valid.
  EXPECT_NO_THROW(parse_scenario("[controller]\nactuator_delay_s = 0.05\nstale_timeout_s = 0.3\n"));
  EXPECT_NO_THROW(parse_scenario("[program]\nspeed_m_s = 0.0001\n[seam]\nlength_m = 0.05\n"));
}

TEST(ScenarioValidation, IntegersAreRangeCheckedBeforeNarrowing) {
  // 4294967457 = 2^32 + 161 used to wrap to 161 rays.
  expect_refused("[sensor]\nrays = 4294967457\n", {"sensor.rays", "4294967457", "line 2"});
  expect_refused("[sensor]\nrays = -4294967135\n", {"sensor.rays", "-4294967135"});
  expect_refused("[robot]\nsolver_iterations = 4294967306\n", {"robot.solver_iterations", "4294967306"});
  expect_refused("[seam]\nwaviness_seed = -5\n", {"seam.waviness_seed", "-5"});
  expect_refused("[run]\nseed = -1\n", {"run.seed", "-1"});
  EXPECT_EQ(parse_scenario("[sensor]\nrays = 4096\n").sensor.rays, 4096);
  // Values set in code (after flags) are checked as well.
  Scenario s = parse_scenario("");
  s.sensor.rays = 5000;
  EXPECT_THROW(rectify::validate(s), ScenarioError);
}

TEST(ScenarioValidation, GainRangesAreNamedConstantsSharedWithTheController) {
  using rectify::control::check_gains;
  EXPECT_EQ(rectify::control::kKpMin, -1.0);
  EXPECT_EQ(rectify::control::kKpMax, 10.0);
  EXPECT_EQ(rectify::control::kKiPerSampleMin, 0.0);
  EXPECT_EQ(rectify::control::kKiPerSampleMax, 2.0);
  EXPECT_EQ(check_gains(0.0, 0.1), "");
  EXPECT_EQ(check_gains(10.0, 2.0), "");
  EXPECT_EQ(check_gains(-0.999, 0.0), "");
  EXPECT_EQ(check_gains(-1.0, 0.1), "kp: must be in (-1, 10] (got -1)");
  EXPECT_EQ(check_gains(10.5, 0.1), "kp: must be in (-1, 10] (got 10.5)");
  EXPECT_EQ(check_gains(NAN, 0.1), "kp: must be in (-1, 10] (got nan)");
  EXPECT_EQ(check_gains(0.0, 2.5), "ki_per_sample: must be in [0, 2] (got 2.5)");
  EXPECT_EQ(check_gains(0.0, -INFINITY), "ki_per_sample: must be in [0, 2] (got -inf)");
  EXPECT_NE(
      error_of("[controller]\nki_per_sample = 2.5\n").find("controller.ki_per_sample: must be in [0, 2] (got 2.5)"),
      std::string::npos);
}

TEST(ScenarioValidation, PolylinesAreBoundedInPointsAndLength) {
  std::vector<std::array<double, 2>> many;
  for (int i = 0; i < 1001; ++i) many.push_back({1.0, -0.25 + 0.002 * i});
  expect_refused(polyline(many), {"seam.points", "1000", "1001"});
  // 100 m of polyline took 627 MB.
  expect_refused(polyline({{1.0, -50.0}, {1.0, 0.0}}), {"seam.points"});
  expect_refused(polyline({{1.0, -2.0}, {1.0, 0.0}, {1.0, 1.5}}), {"seam.points", "3 m", "3.5"});
  expect_refused(polyline({{1.0, -0.2}, {1.0, -0.2}, {1.0, 0.2}}), {"seam.points", "points 0-1", "1 mm"});
  expect_refused(polyline({{1.0, -0.2}, {1.0, -0.1995}, {1.0, 0.2}}), {"seam.points", "points 0-1", "0.0005"});
  expect_refused(polyline({{1.0}}), {"seam.points", "got 1"});
  // Along the plate normal the seam has no lateral direction.
  expect_refused("[seam]\nshape = \"polyline\"\npoints = [[1.0, 0.0, 0.25], [1.0, 0.01, 0.45]]\n",
                 {"seam.points", "points 0-1", "plate plane"});
  expect_refused("[seam]\ndirection = [0, 0, 1]\n", {"seam.direction", "plate plane"});
}

TEST(ScenarioValidation, SelfOverlappingSeamsAreRefusedNamingThePoints) {
  // The 200-point polyline that went back and forth along one line: it
  // segfaulted inside Bullet's ray cast.
  std::vector<std::array<double, 2>> zigzag;
  for (int i = 0; i < 200; ++i) zigzag.push_back({1.0, -0.25 + (i % 2 ? 0.5 : 0.0)});
  expect_refused(polyline(zigzag), {"seam.points"});
  zigzag.resize(4);
  expect_refused(polyline(zigzag), {"seam.points", "point 1", "90 deg", "180"});
  // A loop of right-angle turns whose last segment crosses the first.
  expect_refused(polyline({{1.0, -0.1}, {1.0, 0.1}, {1.1, 0.1}, {1.1, 0.0}, {0.95, 0.0}}),
                 {"seam.points", "fold back on or cross", "points 0-1", "points 3-4"});
  // A hairpin with two right-angle turns 2 mm apart.
  expect_refused(polyline({{1.0, -0.1}, {1.0, 0.1}, {1.002, 0.1}, {1.002, -0.1}}),
                 {"seam.points", "fold back on or cross", "points 0-1", "points 2-3"});
  // An arc longer than a full turn overlaps itself.
  expect_refused("[seam]\nshape = \"arc\"\narc_radius_m = 0.05\nlength_m = 0.35\n", {"seam.length_m", "0.35"});
  // What does pass: a right-angle corner, a U with legs 50 mm apart, a fine curve, a near-full arc.
  EXPECT_NO_THROW(parse_scenario(polyline({{1.0, -0.1}, {1.0, 0.1}, {1.1, 0.1}})));
  EXPECT_NO_THROW(parse_scenario(polyline({{1.0, -0.1}, {1.0, 0.1}, {1.05, 0.1}, {1.05, -0.1}})));
  std::vector<std::array<double, 2>> curve;
  for (int i = 0; i <= 200; ++i) {
    const double a = 1.5 * static_cast<double>(i) / 200.0;
    curve.push_back({0.7 + 0.3 * std::cos(a), -0.2 + 0.3 * std::sin(a)});
  }
  EXPECT_NO_THROW(parse_scenario(polyline(curve)));
  EXPECT_NO_THROW(parse_scenario("[seam]\nshape = \"arc\"\narc_radius_m = 0.05\nlength_m = 0.3\n"));
}

// Why the 200-point seam crashed: 100 m of waviness-resampled seam made a mesh
// whose triangle indices overflow the 21 bits Bullet's quantised BVH keeps
// for them. Neither the seam nor the workpiece can be built that way now, and
// the largest seam validation allows builds and is hit at its far end.
TEST(ScenarioValidation, NoValidSeamMakesAMeshBulletCannotIndex) {
  using rectify::control::Seam;
  using rectify::control::Waviness;
  using rectify::sim::Workpiece;
  const Eigen::Vector3d a(1.0, -0.25, 0.25), b(1.0, 99.75, 0.25);  // the 200-point seam was 99.5 m
  EXPECT_THROW(Seam::straight(a, b, Eigen::Vector3d::UnitZ(), Waviness{3e-5, 0.02, 7}), std::invalid_argument);
  std::vector<Eigen::Vector3d> dense;
  for (int i = 0; i <= 110000; ++i) dense.emplace_back(1.0, -0.25 + 1e-5 * i, 0.25);
  EXPECT_THROW(Workpiece{Seam(dense)}, std::invalid_argument);

  // The worst case validation lets through: 3 m of waviness at the shortest wavelength it allows.
  Scenario s = parse_scenario("[seam]\nlength_m = 3.0\nwaviness_amplitude_m = 3e-5\nwaviness_wavelength_m = 0.005\n");
  const Seam seam = rectify::control::build_seam(s.seam);
  ASSERT_LE(seam.points().size(), rectify::control::kMaxSeamPoints);
  Workpiece piece(seam);
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher(&config);
  btDbvtBroadphase broadphase;
  btCollisionWorld world(&dispatcher, &broadphase, &config);
  piece.add_to(world);
  const Eigen::Vector3d end = seam.point(seam.length() - 0.01) + 0.01 * seam.lateral(seam.length() - 0.01);
  const btVector3 from(btScalar(end.x()), btScalar(end.y()), btScalar(end.z() + 0.1));
  const btVector3 to(btScalar(end.x()), btScalar(end.y()), btScalar(end.z() - 0.1));
  btCollisionWorld::ClosestRayResultCallback hit(from, to);
  hit.m_collisionFilterGroup = rectify::sim::kSensorRayCollisionGroup;
  hit.m_collisionFilterMask = rectify::sim::kWorkpieceCollisionGroup;
  world.rayTest(from, to, hit);
  ASSERT_TRUE(hit.hasHit());
  EXPECT_NEAR(hit.m_hitPointWorld.z(), end.z() + s.seam.plate_thickness_m, 1e-6);  // the upper plate's top
  piece.remove_from_world();
}

TEST(ScenarioValidation, LoadScenarioRefusesDirectoriesAndMissingFiles) {
  for (const char* path : {"/tmp", "/"}) {
    try {
      rectify::load_scenario(path);
      FAIL() << "a directory ran as the defaults: " << path;
    } catch (const ScenarioError& e) {
      EXPECT_NE(std::string(e.what()).find("directory"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(rectify::load_scenario(""), ScenarioError);
  EXPECT_NO_THROW(rectify::load_scenario(Scenario::resolve("tests/mp/short.toml")));
}

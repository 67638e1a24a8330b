// Scenario files: defaults are the paper's; bad keys and values are errors naming the key.
#include <gtest/gtest.h>

#include <fstream>

#include "rectify_sim/scenario.hpp"

using rectify::sim::parse_scenario;
using rectify::sim::ScenarioError;
using rectify::sim::Scenario;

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
    rectify::sim::load_scenario("/nonexistent/scenario.toml");
    FAIL() << "expected an error";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scenario.toml"), std::string::npos) << e.what();
  }
}

TEST(Scenario, ShippedScenarioFilesAreValid) {
  for (const char* name : {"scenarios/paper.toml"}) {
    const std::string path = rectify::sim::Scenario::resolve(name);
    std::ifstream probe(path);
    ASSERT_TRUE(probe.good()) << path;
    EXPECT_NO_THROW(rectify::sim::load_scenario(path)) << path;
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
  EXPECT_EQ(rectify::sim::load_scenario(Scenario::resolve("scenarios/paper.toml")).controller.proportional, "pulse");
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
  Scenario s = rectify::sim::load_scenario(Scenario::resolve("scenarios/paper.toml"));
  s.seam.shape = "polyline";
  s.seam.points = {{1.0, -0.2, 0.25}, {1.0, 0.1, 0.25}, {1.0000000000000002, 0.3, 0.25}};
  s.program.d1_m = 0.00039;
  s.program.path = "chord";
  s.controller.kp = -0.2;
  s.controller.ki_per_sample = 0.1;  // not exactly representable: must survive
  s.controller.axes = 0x0E;
  s.run.seed = 123456789012345ULL;
  s.run.csv = "a \"quoted\" path.csv";
  const Scenario t = parse_scenario(rectify::sim::to_toml(s), "round trip");
  EXPECT_EQ(rectify::sim::to_toml(t), rectify::sim::to_toml(s));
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
  const Scenario u = parse_scenario(rectify::sim::to_toml(s), "round trip");
  EXPECT_EQ(u.controller.proportional, "hold");
  EXPECT_EQ(u.controller.mode, "predictive");
  EXPECT_EQ(u.controller.predict_alpha, 0.15);
  EXPECT_EQ(u.controller.predict_beta, s.controller.predict_beta);
  EXPECT_EQ(u.controller.actuator_delay_s, 0.05);
}

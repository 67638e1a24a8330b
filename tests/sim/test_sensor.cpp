// Seam, lap-joint workpiece and ray-cast laser seam sensor.
#include "rectify_sim/laser_sensor.hpp"
#include "rectify_control/seam.hpp"
#include "rectify_sim/workpiece.hpp"

#include <btBulletCollisionCommon.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

namespace rs = rectify::sim;
using Eigen::Isometry3d;
using Eigen::Vector3d;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kMm = 1e-3;

// A bare collision world; the workpiece (declared after it) goes first.
struct World {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btCollisionWorld world{&dispatcher, &broadphase, &config};
};

// The sensor of scenarios/paper.toml: noise 0.05 mm (rx: 0.5 mrad),
// quantum 0.01 mm (rx: 1e-5 rad), latency 120 ms, 1.5 % invalid frames.
rs::LaserSensorParams paper_params() {
  rs::LaserSensorParams p;
  p.noise_sigma_m = 0.05e-3;
  p.quantisation_m = 0.01e-3;
  p.latency_s = 0.12;
  p.invalid_rate = 0.015;
  return p;
}

rs::LaserSensorParams exact_params() {
  rs::LaserSensorParams p = paper_params();
  p.noise_sigma_m = 0.0;
  p.quantisation_m = 0.0;
  p.invalid_rate = 0.0;
  return p;
}

// Tool-point pose whose seam error x_E is (0, dy, dz) in the sensor frame:
// the sensor is turned from the seam frame by yaw (about z) then roll (about
// x), and the seam point lies in its laser plane.
Isometry3d tool_pose(const Isometry3d& seam_frame, double dy, double dz, double yaw = 0.0, double roll = 0.0) {
  Isometry3d pose = Isometry3d::Identity();
  pose.linear() = seam_frame.linear() * Eigen::AngleAxisd(yaw, Vector3d::UnitZ()).toRotationMatrix() *
                  Eigen::AngleAxisd(roll, Vector3d::UnitX()).toRotationMatrix();
  pose.translation() = seam_frame.translation() - pose.linear() * Vector3d(0.0, dy, dz);
  return pose;
}

Isometry3d frame_from_axes(const Vector3d& origin, const Vector3d& x, const Vector3d& y) {
  Isometry3d f = Isometry3d::Identity();
  f.linear().col(0) = x.normalized();
  f.linear().col(1) = y.normalized();
  f.linear().col(2) = x.normalized().cross(y.normalized());
  f.translation() = origin;
  return f;
}

const Vector3d kSeamDirection(std::cos(25 * kDeg), std::sin(25 * kDeg), 0.0);
const Vector3d kSeamStart(0.9, -0.2, 0.15);

rs::Seam straight_seam() { return rs::Seam::straight(kSeamStart, kSeamStart + 0.5 * kSeamDirection); }

// The seam frame of straight_seam() at s, built independently of Seam.
Isometry3d straight_frame(double s) {
  const Vector3d lateral = kSeamDirection.cross(Vector3d::UnitZ());
  return frame_from_axes(kSeamStart + s * kSeamDirection, kSeamDirection, lateral);
}

double sample_std(const std::vector<double>& v) {
  double mean = 0.0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  double ss = 0.0;
  for (double x : v) ss += (x - mean) * (x - mean);
  return std::sqrt(ss / static_cast<double>(v.size() - 1));
}

double mean_of(const std::vector<double>& v) {
  double mean = 0.0;
  for (double x : v) mean += x;
  return mean / static_cast<double>(v.size());
}

}  // namespace

// Noise and quantisation off: offsets set by hand within +-15 mm lateral,
// +-10 mm height and small yaw come back to 0.01 mm, for the upper plate on
// either side of the seam (edge face seen and edge face in shadow).
TEST(LaserSensor, ReportsKnownOffsetsOnStraightSeam) {
  for (const int side : {+1, -1}) {
    World w;
    const rs::Seam seam = straight_seam();
    rs::WorkpieceParams wp;
    wp.upper_side = side;
    rs::Workpiece workpiece(seam, wp);
    workpiece.add_to(w.world);
    rs::LaserSensor sensor(exact_params());

    double worst = 0.0;
    int cases = 0;
    for (const double dy : {-15.0, -8.0, -2.5, 0.0, 3.3, 9.0, 15.0})
      for (const double dz : {-10.0, -4.0, 0.0, 6.0, 10.0})
        for (const double yaw : {-3.0, 0.0, 2.0}) {
          const Isometry3d tool = tool_pose(straight_frame(0.2), dy * kMm, dz * kMm, yaw * kDeg);
          const rs::SeamMeasurement m = sensor.measure(w.world, sensor.sensor_pose_from_tool_point(tool), 1000);
          SCOPED_TRACE(testing::Message() << "side " << side << " dy " << dy << " mm, dz " << dz << " mm, yaw " << yaw
                                          << " deg, status " << rs::seam_frame_status_name(m.status));
          ASSERT_EQ(m.valid_mask, rs::kAxisY | rs::kAxisZ | rs::kAxisRx);
          EXPECT_NEAR(m.offset[1], dy * kMm, 1e-5);
          EXPECT_NEAR(m.offset[2], dz * kMm, 1e-5);
          EXPECT_NEAR(m.offset[3], 0.0, 1e-5);
          EXPECT_EQ(m.offset[0], 0.0);
          EXPECT_TRUE(m.rays_cast == 171 || m.rays_cast == 181) << m.rays_cast;
          EXPECT_GT(m.quality, 0.8);
          worst = std::max({worst, std::abs(m.offset[1] - dy * kMm), std::abs(m.offset[2] - dz * kMm)});
          ++cases;
        }
    std::printf("[ info ] side %+d: %d poses, worst position error %.3g mm\n", side, cases, worst / kMm);
  }
}

// Sensor rolled about its x axis: rx reports the plate tilt (x_E = -roll),
// positions stay exact.
TEST(LaserSensor, ReportsPlateTiltAsRx) {
  World w;
  const rs::Seam seam = straight_seam();
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensor sensor(exact_params());
  for (const double roll : {-6.0, -2.0, 3.0, 5.0})
    for (const double dy : {-10.0, 4.0}) {
      const Isometry3d tool = tool_pose(straight_frame(0.3), dy * kMm, 2.0 * kMm, 0.0, roll * kDeg);
      const Isometry3d pose = sensor.sensor_pose_from_tool_point(tool);
      const rs::SeamMeasurement m = sensor.measure(w.world, pose, 0);
      SCOPED_TRACE(testing::Message() << "roll " << roll << " deg, dy " << dy << " mm");
      ASSERT_EQ(m.valid_mask, rs::kAxisY | rs::kAxisZ | rs::kAxisRx);
      EXPECT_NEAR(m.offset[3], -roll * kDeg, 1e-5);
      EXPECT_NEAR(m.offset[1], dy * kMm, 1e-5);
      EXPECT_NEAR(m.offset[2], 2.0 * kMm, 1e-5);
      const rs::SeamTruth truth = sensor.true_offset(seam, pose);
      ASSERT_TRUE(truth.found);
      EXPECT_NEAR(truth.profile_rx, -roll * kDeg, 1e-9);
      EXPECT_NEAR(truth.offset[3], -roll * kDeg, 1e-9);
    }
}

// A workpiece whose plates roll about the seam from -3 to +5 degrees over its
// 500 mm (stations every 2 mm): a sensor aligned with the untilted seam
// measures the tilt at its laser plane as rx, to the profile fit's accuracy,
// and the seam point where it was; the truth agrees.
TEST(LaserSensor, MeasuresATiltThatVariesAlongTheSeamAsRx) {
  World w;
  const rs::Seam seam = rs::Seam::straight(kSeamStart, kSeamStart + 0.5 * kSeamDirection, Vector3d::UnitZ(), {},
                                           rs::PlateTilt{-3.0 * kDeg, 5.0 * kDeg});
  ASSERT_GE(seam.points().size(), 251u) << "subdivided for the twist";
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensor sensor(exact_params());
  for (const double s : {0.0, 0.1, 0.251, 0.377, 0.5}) {
    const double tilt = (-3.0 + 8.0 * s / 0.5) * kDeg;
    ASSERT_NEAR(seam.tilt(s), tilt, 1e-12);
    const Isometry3d pose = sensor.sensor_pose_from_tool_point(tool_pose(straight_frame(s), 1.0 * kMm, 0.5 * kMm));
    const rs::SeamMeasurement m = sensor.measure(w.world, pose, 0);
    SCOPED_TRACE(testing::Message() << "s " << s << " m");
    ASSERT_EQ(m.valid_mask, rs::kAxisY | rs::kAxisZ | rs::kAxisRx);
    EXPECT_NEAR(m.offset[3], tilt, 1e-4);
    EXPECT_NEAR(m.offset[1], 1.0 * kMm, 1e-5);
    EXPECT_NEAR(m.offset[2], 0.5 * kMm, 1e-5);
    const rs::SeamTruth truth = sensor.true_offset(seam, pose);
    ASSERT_TRUE(truth.found);
    EXPECT_NEAR(truth.offset[3], tilt, 1e-9);
    EXPECT_NEAR(truth.profile_rx, tilt, 1e-9);
  }
  EXPECT_THROW(
      rs::Seam::straight(kSeamStart, kSeamStart + 0.5 * kSeamDirection, Vector3d::UnitZ(), {}, rs::PlateTilt{0.0, 1.0}),
      std::invalid_argument);
  EXPECT_THROW(rs::Seam::straight(kSeamStart, kSeamStart + 0.5 * kSeamDirection, Vector3d::UnitZ(), {},
                                  rs::PlateTilt{std::nan(""), 0.0}),
               std::invalid_argument);
}

// With quantisation on, y and z are whole multiples of 0.01 mm (and rx of
// its angle quantum); with it off, noisy values are not.
TEST(LaserSensor, QuantisationGivesMultiplesOfHundredthMillimetre) {
  World w;
  const rs::Seam seam = straight_seam();
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensorParams params = paper_params();  // noise 0.05 mm, quantum 0.01 mm
  params.invalid_rate = 0.0;
  rs::LaserSensor sensor(params);
  params.quantisation_m = 0.0;  // rx is not quantised either then
  rs::LaserSensor unquantised(params);
  const Isometry3d pose =
      sensor.sensor_pose_from_tool_point(tool_pose(straight_frame(0.25), 1.234 * kMm, -0.567 * kMm));
  const auto off_grid = [](double v, double q) { return std::abs(v / q - std::round(v / q)); };
  int unquantised_off_grid = 0;
  for (int i = 0; i < 100; ++i) {
    const rs::SeamMeasurement m = sensor.measure(w.world, pose, i * 40000);
    ASSERT_NE(m.valid_mask, 0u);
    EXPECT_LT(off_grid(m.offset[1], 0.01 * kMm), 1e-6) << m.offset[1];
    EXPECT_LT(off_grid(m.offset[2], 0.01 * kMm), 1e-6) << m.offset[2];
    EXPECT_LT(off_grid(m.offset[3], rs::LaserSensorParams{}.angle_quantisation_rad), 1e-6);
    const rs::SeamMeasurement u = unquantised.measure(w.world, pose, i * 40000);
    if (off_grid(u.offset[1], 0.01 * kMm) > 1e-3) ++unquantised_off_grid;
  }
  EXPECT_GT(unquantised_off_grid, 90);
}

// Sensor moved 40 mm sideways either way: no step edge in view, frame
// flagged invalid (and still counted). In place, the same sensor is valid.
TEST(LaserSensor, NoSeamInViewIsInvalid) {
  World w;
  const rs::Seam seam = straight_seam();
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensor sensor(exact_params());
  std::int64_t expected_seq = 0;
  for (const double dy : {0.0, 40.0, -40.0, 0.0}) {
    const Isometry3d tool = tool_pose(straight_frame(0.2), dy * kMm, 0.0);
    const rs::SeamMeasurement m = sensor.measure(w.world, sensor.sensor_pose_from_tool_point(tool), 0);
    SCOPED_TRACE(testing::Message() << "dy " << dy << " mm: " << rs::seam_frame_status_name(m.status));
    EXPECT_EQ(m.seq, expected_seq++);
    if (dy == 0.0) {
      EXPECT_EQ(m.valid_mask, rs::kAxisY | rs::kAxisZ | rs::kAxisRx);
      EXPECT_EQ(m.status, rs::SeamFrameStatus::kOk);
    } else {
      EXPECT_EQ(m.valid_mask, 0u);
      EXPECT_NE(m.status, rs::SeamFrameStatus::kOk);
      EXPECT_EQ(m.quality, 0.0);
      EXPECT_EQ(m.rays_cast, 161);
    }
  }
}

// Measured noise over many frames: sample sigma within 10 % of the
// configured 0.05 mm on y and z (and of the rx sigma), mean unbiased.
TEST(LaserSensor, NoiseSigmaMatchesConfigured) {
  World w;
  const rs::Seam seam = straight_seam();
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensorParams params = paper_params();
  params.invalid_rate = 0.0;
  params.seed = 42;
  rs::LaserSensor sensor(params);
  const double dy = 2.0 * kMm, dz = -3.0 * kMm;
  const Isometry3d pose = sensor.sensor_pose_from_tool_point(tool_pose(straight_frame(0.1), dy, dz, 1.0 * kDeg));
  std::vector<double> ys, zs, rxs;
  const int frames = 2000;
  for (int i = 0; i < frames; ++i) {
    const rs::SeamMeasurement m = sensor.measure(w.world, pose, i * 40000);
    ASSERT_NE(m.valid_mask, 0u);
    ys.push_back(m.offset[1]);
    zs.push_back(m.offset[2]);
    rxs.push_back(m.offset[3]);
  }
  const double sy = sample_std(ys), sz = sample_std(zs), srx = sample_std(rxs);
  std::printf("[ info ] sigma y %.4f mm, z %.4f mm, rx %.4f mrad (configured %.4f mm, %.4f mrad)\n", sy / kMm, sz / kMm,
              srx * 1e3, params.noise_sigma_m / kMm, (params.noise_sigma_m * params.noise_rx_per_m) * 1e3);
  EXPECT_NEAR(sy, params.noise_sigma_m, 0.1 * params.noise_sigma_m);
  EXPECT_NEAR(sz, params.noise_sigma_m, 0.1 * params.noise_sigma_m);
  EXPECT_NEAR(srx, (params.noise_sigma_m * params.noise_rx_per_m),
              0.1 * (params.noise_sigma_m * params.noise_rx_per_m));
  const double mean_tolerance = 4.0 * params.noise_sigma_m / std::sqrt(static_cast<double>(frames));
  EXPECT_NEAR(mean_of(ys), dy, mean_tolerance);
  EXPECT_NEAR(mean_of(zs), dz, mean_tolerance);
}

// Random invalid frames: over many frames with a fixed seed the rate is
// within 0.5 % of the configured 2 %; invalid frames are flagged, not dropped
// (seq has no gaps); the same seed gives the same frames, another seed not.
TEST(LaserSensor, InvalidFrameRateMatchesConfigured) {
  World w;
  const rs::Seam seam = straight_seam();
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensorParams params = paper_params();
  params.invalid_rate = 0.02;
  params.seed = 2024;
  rs::LaserSensor sensor(params), same_seed(params);
  params.seed = 2025;
  rs::LaserSensor other_seed(params);
  const Isometry3d pose = sensor.sensor_pose_from_tool_point(tool_pose(straight_frame(0.2), 0.0, 0.0));
  const int frames = 5000;
  int invalid = 0, pattern_differs = 0;
  for (int i = 0; i < frames; ++i) {
    const rs::SeamMeasurement m = sensor.measure(w.world, pose, i * 40000);
    ASSERT_EQ(m.seq, i);
    if (m.valid_mask == 0) {
      ++invalid;
      EXPECT_EQ(m.status, rs::SeamFrameStatus::kDropout);
    }
    if (i < 500) {
      const rs::SeamMeasurement again = same_seed.measure(w.world, pose, i * 40000);
      EXPECT_EQ(again.valid_mask, m.valid_mask);
      EXPECT_EQ(again.offset[1], m.offset[1]);
      EXPECT_EQ(again.offset[2], m.offset[2]);
      const rs::SeamMeasurement other = other_seed.measure(w.world, pose, i * 40000);
      if ((other.valid_mask == 0) != (m.valid_mask == 0) || other.offset[1] != m.offset[1]) ++pattern_differs;
    }
  }
  const double rate = static_cast<double>(invalid) / frames;
  std::printf("[ info ] invalid frames %d of %d = %.2f %% (configured %.2f %%)\n", invalid, frames, 100 * rate,
              100 * params.invalid_rate);
  EXPECT_NEAR(rate, params.invalid_rate, 0.005);
  EXPECT_GT(pattern_differs, 100);
}

// Latency queue: each frame delivered at the first servo tick at or after
// capture + 120 ms, in capture order, at the sensor rate.
TEST(LaserSensor, LatencyQueueDeliversAtCapturePlusLatencyInOrder) {
  World w;
  const rs::Seam seam = straight_seam();
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensor sensor(exact_params());
  rs::SeamMeasurementQueue queue(std::llround(sensor.params().latency_s * 1e6), 2);  // small: forces growth
  const Isometry3d pose = sensor.sensor_pose_from_tool_point(tool_pose(straight_frame(0.2), 0.0, 0.0));
  std::vector<std::int64_t> captures, delivered_at;
  std::vector<rs::SeamMeasurement> delivered;
  for (std::int64_t t = 0; t < 3000000; t += 4000) {  // 250 Hz servo ticks, 3 s
    if (sensor.capture_due(t)) {
      captures.push_back(t);
      queue.push(sensor.measure(w.world, pose, t));
    }
    rs::SeamMeasurement out;
    while (queue.pop(t, out)) {
      delivered.push_back(out);
      delivered_at.push_back(t);
    }
  }
  ASSERT_EQ(captures.size(), 75u);
  ASSERT_EQ(delivered.size(), 72u);  // the last three are still in flight at 2.996 s
  EXPECT_EQ(queue.size(), 3u);
  for (std::size_t i = 0; i < delivered.size(); ++i) {
    EXPECT_EQ(delivered[i].seq, static_cast<std::int64_t>(i));
    EXPECT_EQ(delivered[i].capture_utime, captures[i]);
    EXPECT_EQ(delivered_at[i], captures[i] + 120000);
    if (i > 0) {
      EXPECT_EQ(captures[i] - captures[i - 1], 40000);
      EXPECT_EQ(delivered_at[i] - delivered_at[i - 1], 40000);
    }
  }
  EXPECT_EQ(queue.next_delivery_utime(), captures[72] + 120000);
}

// Rate and latency on ticks that do not divide them: 30 Hz frames from a
// 3 ms tick keep the 30 Hz average, each delivered within one tick after
// capture + latency.
TEST(LaserSensor, CaptureScheduleKeepsRateOnUnalignedTicks) {
  rs::LaserSensorParams params = paper_params();
  params.rate_hz = 30.0;
  rs::LaserSensor sensor(params);
  const std::int64_t latency_utime = std::llround(params.latency_s * 1e6);
  rs::SeamMeasurementQueue queue(latency_utime);
  std::int64_t seq = 0, captured = 0, delivered = 0;
  for (std::int64_t t = 1000; t < 10001000; t += 3000) {
    if (sensor.capture_due(t)) {
      rs::SeamMeasurement m;
      m.capture_utime = t;
      m.seq = seq++;
      queue.push(m);
      ++captured;
    }
    rs::SeamMeasurement out;
    while (queue.pop(t, out)) {
      EXPECT_EQ(out.seq, delivered++);
      EXPECT_GE(t, out.capture_utime + latency_utime);
      EXPECT_LT(t, out.capture_utime + latency_utime + 3000);
    }
  }
  EXPECT_NEAR(static_cast<double>(captured), 300.0, 1.0);
  rs::SeamMeasurement old;
  old.capture_utime = 0;
  EXPECT_THROW(queue.push(old), std::invalid_argument);
}

// Curved seam: on a 200 mm radius arc, offsets set by hand at a point come
// back to 0.01 mm against the exact circle; Seam::project agrees.
TEST(LaserSensor, ArcSeamOffsetsCorrectAtAPoint) {
  World w;
  const double radius = 0.2, straight = 0.05;
  const Vector3d start(0.6, -0.2, 0.05);
  const rs::Seam seam =
      rs::SeamPathBuilder(start, Vector3d::UnitX()).line(straight).arc(radius, 90 * kDeg).line(straight).build();
  EXPECT_NEAR(seam.length(), 2 * straight + radius * kPi / 2, 1e-6);
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensor sensor(exact_params());

  const Vector3d centre = start + Vector3d(straight, radius, 0.0);
  for (const double theta_deg : {20.0, 55.0}) {
    const double theta = theta_deg * kDeg;
    const Vector3d on_circle = centre + radius * Vector3d(std::sin(theta), -std::cos(theta), 0.0);
    const Isometry3d frame = frame_from_axes(on_circle, Vector3d(std::cos(theta), std::sin(theta), 0.0),
                                             Vector3d(std::sin(theta), -std::cos(theta), 0.0));
    for (const double dy : {-12.0, 0.0, 8.0})
      for (const double dz : {-5.0, 7.0}) {
        SCOPED_TRACE(testing::Message() << "theta " << theta_deg << " deg, dy " << dy << " mm, dz " << dz << " mm");
        const Isometry3d tool = tool_pose(frame, dy * kMm, dz * kMm);
        const rs::SeamMeasurement m = sensor.measure(w.world, sensor.sensor_pose_from_tool_point(tool), 0);
        ASSERT_EQ(m.valid_mask, rs::kAxisY | rs::kAxisZ | rs::kAxisRx);
        EXPECT_NEAR(m.offset[1], dy * kMm, 1e-5);
        EXPECT_NEAR(m.offset[2], dz * kMm, 1e-5);
        // Projection onto the polyline: from 12 mm off, a chord (turned by
        // up to half its 0.36 deg span) moves the foot point by up to 40 um
        // along the path; it stays on the circle.
        const rs::SeamProjection pr = seam.project(tool.translation());
        EXPECT_NEAR(pr.s, straight + radius * theta, 5e-5);
        EXPECT_NEAR(pr.lateral, -dy * kMm, 1e-5);
        EXPECT_NEAR(pr.height, dz * kMm, 1e-5);
        EXPECT_NEAR((pr.closest - centre).norm(), radius, 1e-5);
        EXPECT_NEAR(pr.closest.z(), centre.z(), 1e-12);
      }
  }
}

// Waviness: the same seed gives the same seam, another seed another; the
// peak lateral deviation from the nominal line is the configured amplitude;
// the sensor sees it.
TEST(Seam, WavinessDeterministicForSeedAndOfConfiguredAmplitude) {
  const Vector3d a(0.9, -0.25, 0.1), b(0.9, 0.25, 0.1);  // along +y: lateral is +x
  rs::Waviness wav;
  wav.amplitude = 0.5 * kMm;
  wav.wavelength = 0.04;
  wav.seed = 7;
  const rs::Seam s1 = rs::Seam::straight(a, b, Vector3d::UnitZ(), wav);
  const rs::Seam s2 = rs::Seam::straight(a, b, Vector3d::UnitZ(), wav);
  wav.seed = 8;
  const rs::Seam s3 = rs::Seam::straight(a, b, Vector3d::UnitZ(), wav);
  wav.seed = 7;

  ASSERT_EQ(s1.points().size(), s2.points().size());
  ASSERT_EQ(s1.points().size(), s3.points().size());
  double max_diff_same = 0.0, max_diff_other = 0.0, peak = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < s1.points().size(); ++i) {
    max_diff_same = std::max(max_diff_same, (s1.points()[i] - s2.points()[i]).norm());
    max_diff_other = std::max(max_diff_other, (s1.points()[i] - s3.points()[i]).norm());
    const double deviation = s1.points()[i].x() - a.x();
    EXPECT_NEAR(s1.points()[i].z(), a.z(), 1e-15);
    peak = std::max(peak, std::abs(deviation));
    sum2 += deviation * deviation;
    EXPECT_NEAR(deviation, s1.waviness_at(0.5 * static_cast<double>(i) / static_cast<double>(s1.segment_count())),
                1e-12);
  }
  const double rms = std::sqrt(sum2 / static_cast<double>(s1.points().size()));
  std::printf("[ info ] waviness peak %.4f mm, rms %.4f mm (amplitude %.4f mm), %zu segments\n", peak / kMm, rms / kMm,
              wav.amplitude / kMm, s1.segment_count());
  EXPECT_EQ(max_diff_same, 0.0);
  EXPECT_GT(max_diff_other, 0.2 * wav.amplitude);
  EXPECT_GE(peak, 0.98 * wav.amplitude);
  EXPECT_LE(peak, wav.amplitude * (1 + 1e-9));
  EXPECT_GT(rms, 0.3 * wav.amplitude);

  // The laser sensor follows the waviness (noise off): at a crest the
  // lateral offset is the deviation there, as the ground truth says.
  World w;
  rs::Workpiece workpiece(s1);
  workpiece.add_to(w.world);
  rs::LaserSensor sensor(exact_params());
  // The largest deviation at a polyline vertex (between vertices the chord
  // differs from the sinusoids by up to 1 % of the amplitude).
  double crest = 0.0;
  Vector3d nominal = a;
  for (const Vector3d& p : s1.points())
    if (p.y() > a.y() + 0.05 && p.y() < b.y() - 0.05 && std::abs(p.x() - a.x()) > std::abs(crest))
      crest = p.x() - a.x(), nominal = Vector3d(a.x(), p.y(), a.z());
  const Isometry3d frame = frame_from_axes(nominal, Vector3d::UnitY(), Vector3d::UnitX());
  const Isometry3d pose = sensor.sensor_pose_from_tool_point(tool_pose(frame, 0.0, 0.0));
  const rs::SeamMeasurement m = sensor.measure(w.world, pose, 0);
  const rs::SeamTruth truth = sensor.true_offset(s1, pose);
  ASSERT_TRUE(truth.found);
  ASSERT_EQ(m.valid_mask, rs::kAxisY | rs::kAxisZ | rs::kAxisRx);
  EXPECT_GT(std::abs(crest), 0.8 * wav.amplitude);
  EXPECT_NEAR(truth.offset[1], crest, 1e-9);
  EXPECT_NEAR(m.offset[1], truth.offset[1], 1e-5);
  EXPECT_NEAR(m.offset[2], 0.0, 1e-5);
}

// Look-ahead: the laser plane is ahead of the tool point, so a yawed sensor
// reports the seam where the plane crosses it, not under the tool.
TEST(LaserSensor, LookAheadSeesTheSeamAhead) {
  World w;
  const rs::Seam seam = straight_seam();
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensorParams params = exact_params();
  params.look_ahead_m = 0.035;
  rs::LaserSensor ahead(params);
  rs::LaserSensor under(exact_params());
  const double yaw = 4 * kDeg;
  const Isometry3d tool = tool_pose(straight_frame(0.2), 1.0 * kMm, 0.0, yaw);
  const rs::SeamMeasurement m = ahead.measure(w.world, ahead.sensor_pose_from_tool_point(tool), 0);
  const rs::SeamMeasurement m0 = under.measure(w.world, under.sensor_pose_from_tool_point(tool), 0);
  ASSERT_NE(m.valid_mask, 0u);
  ASSERT_NE(m0.valid_mask, 0u);
  // Seam along sensor direction (cos yaw, -sin yaw): 35 mm ahead it is 35 tan(yaw) mm further to -y.
  EXPECT_NEAR(m0.offset[1], 1.0 * kMm, 1e-5);
  EXPECT_NEAR(m.offset[1], 1.0 * kMm - 0.035 * std::tan(yaw), 1e-5);
  const rs::SeamTruth truth = ahead.true_offset(seam, ahead.sensor_pose_from_tool_point(tool));
  EXPECT_NEAR(truth.offset[1], m.offset[1], 1e-5);
}

// The truth at the torch of the same yawed pose: the seam beside the tool
// point, 1 mm, while the laser plane's truth is 35 tan(yaw) mm further.
TEST(LaserSensor, TruthAtTheToolIsUnderTheTorch) {
  const rs::Seam seam = straight_seam();
  rs::LaserSensorParams params = exact_params();
  params.look_ahead_m = 0.035;
  const rs::LaserSensor ahead(params);
  const double yaw = 4 * kDeg;
  const Isometry3d tool = tool_pose(straight_frame(0.2), 1.0 * kMm, 0.0, yaw);
  const Isometry3d pose = ahead.sensor_pose_from_tool_point(tool);
  const rs::SeamTruth at_tool = ahead.true_offset_at_tool(seam, pose);
  const rs::SeamTruth in_plane = ahead.true_offset(seam, pose);
  ASSERT_TRUE(at_tool.found);
  ASSERT_TRUE(in_plane.found);
  // tool_pose puts the seam point 1 mm along the tool's y, in the plane x = 0 of the tool.
  EXPECT_NEAR(at_tool.offset[1], 1.0 * kMm, 1e-9);
  EXPECT_NEAR(at_tool.s, 0.2, 1e-9);
  EXPECT_NEAR(at_tool.offset[0], 0.0, 1e-12);
  EXPECT_NEAR(at_tool.offset[2], 0.0, 1e-9);
  EXPECT_NEAR(in_plane.offset[1] - at_tool.offset[1], -0.035 * std::tan(yaw), 1e-9);
  // The seam runs at yaw to the sensor's x: the laser plane crosses it 35 mm / cos(yaw) further along.
  EXPECT_NEAR(in_plane.s - at_tool.s, 0.035 / std::cos(yaw), 1e-9);
  // Zero look-ahead: one plane, one truth.
  const rs::LaserSensor under(exact_params());
  const Isometry3d pose0 = under.sensor_pose_from_tool_point(tool);
  const rs::SeamTruth a = under.true_offset_at_tool(seam, pose0), b = under.true_offset(seam, pose0);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(a.offset[i], b.offset[i]);
  EXPECT_EQ(a.s, b.s);
}

// The sensor's rays see only the workpiece: an arm-like collider with mask 0
// and an ordinary collider (default group, all mask) in the ray path are
// both ignored; a plain ray test shows the latter does block the path.
TEST(LaserSensor, RaysHitOnlyTheWorkpiece) {
  World w;
  const rs::Seam seam = straight_seam();
  rs::Workpiece workpiece(seam);
  workpiece.add_to(w.world);
  rs::LaserSensor sensor(exact_params());
  const Isometry3d tool = tool_pose(straight_frame(0.2), 3.0 * kMm, 1.0 * kMm);
  const Isometry3d pose = sensor.sensor_pose_from_tool_point(tool);
  const rs::SeamMeasurement reference = sensor.measure(w.world, pose, 0);
  ASSERT_NE(reference.valid_mask, 0u);

  btBoxShape plate_shape(btVector3(0.05, 0.05, 0.002));
  std::vector<std::unique_ptr<btCollisionObject>> blockers;
  for (const double z : {0.04, 0.08}) {
    auto obj = std::make_unique<btCollisionObject>();
    obj->setCollisionShape(&plate_shape);
    const Vector3d c = pose * Vector3d(0.0, 0.0, z);
    obj->setWorldTransform(btTransform(btQuaternion::getIdentity(), btVector3(c.x(), c.y(), c.z())));
    blockers.push_back(std::move(obj));
  }
  w.world.addCollisionObject(blockers[0].get(), btBroadphaseProxy::DefaultFilter, 0);  // like an arm link
  w.world.addCollisionObject(blockers[1].get(), btBroadphaseProxy::DefaultFilter, btBroadphaseProxy::AllFilter);

  const Vector3d from = pose.translation(), to = pose * Vector3d(0.0, 0.0, 0.17);
  btCollisionWorld::ClosestRayResultCallback plain(btVector3(from.x(), from.y(), from.z()),
                                                   btVector3(to.x(), to.y(), to.z()));
  w.world.rayTest(plain.m_rayFromWorld, plain.m_rayToWorld, plain);
  ASSERT_TRUE(plain.hasHit());
  EXPECT_EQ(plain.m_collisionObject, blockers[1].get());

  rs::LaserSensor fresh(exact_params());
  const rs::SeamMeasurement blocked = fresh.measure(w.world, pose, 0);
  ASSERT_EQ(blocked.valid_mask, reference.valid_mask);
  EXPECT_EQ(blocked.offset[1], reference.offset[1]);
  EXPECT_EQ(blocked.offset[2], reference.offset[2]);
  EXPECT_EQ(blocked.offset[3], reference.offset[3]);
  EXPECT_NEAR(blocked.offset[1], 3.0 * kMm, 1e-5);
  for (auto& obj : blockers) w.world.removeCollisionObject(obj.get());
}

// Workpiece geometry: upper plate top at +t on its side, lower plate top at
// 0 on the other, the edge on the seam, nothing past the plate width; it is
// in the workpiece filter group and leaves the world when destroyed.
TEST(Workpiece, GeometryFilterAndLifetime) {
  World w;
  const rs::Seam seam = straight_seam();
  rs::WorkpieceParams params;
  params.upper_thickness = 0.004;
  {
    rs::Workpiece workpiece(seam, params);
    workpiece.add_to(w.world);
    ASSERT_EQ(w.world.getNumCollisionObjects(), 1);
    const btBroadphaseProxy* proxy = workpiece.collision_object().getBroadphaseHandle();
    ASSERT_NE(proxy, nullptr);
    EXPECT_EQ(proxy->m_collisionFilterGroup, rs::kWorkpieceCollisionGroup);
    EXPECT_EQ(proxy->m_collisionFilterMask, rs::kSensorRayCollisionGroup);

    const Isometry3d frame = straight_frame(0.25);
    const Vector3d lateral = frame.linear().col(1), up = -frame.linear().col(2);
    const auto height_at = [&](double lat) {  // vertical ray down onto the plates
      const Vector3d from = frame.translation() + lat * lateral + 0.05 * up;
      const Vector3d to = frame.translation() + lat * lateral - 0.05 * up;
      btCollisionWorld::ClosestRayResultCallback cb(btVector3(from.x(), from.y(), from.z()),
                                                    btVector3(to.x(), to.y(), to.z()));
      cb.m_collisionFilterGroup = rs::kSensorRayCollisionGroup;
      cb.m_collisionFilterMask = rs::kWorkpieceCollisionGroup;
      w.world.rayTest(cb.m_rayFromWorld, cb.m_rayToWorld, cb);
      return cb.hasHit() ? 0.05 - 0.1 * static_cast<double>(cb.m_closestHitFraction) : -1.0;
    };
    EXPECT_NEAR(height_at(0.02), 0.004, 1e-6);
    EXPECT_NEAR(height_at(1e-5), 0.004, 1e-6);  // just inside the edge: upper plate
    EXPECT_NEAR(height_at(-1e-5), 0.0, 1e-6);   // just outside: lower plate
    EXPECT_NEAR(height_at(-0.05), 0.0, 1e-6);
    EXPECT_EQ(height_at(0.07), -1.0);  // past the plate width
    EXPECT_EQ(height_at(-0.07), -1.0);
    EXPECT_GT(workpiece.triangle_count(), 0);
  }
  EXPECT_EQ(w.world.getNumCollisionObjects(), 0);
}

// The truth passes over blocks of seam segments wholly on one side of the
// laser plane: the same crossing, bit for bit, as trying every segment, on a
// wavy seam of ~1900 segments and on an S-curve the plane crosses several
// times (where the crossing nearest the sensor's view point wins).
TEST(LaserSensor, TruthFindsTheCrossingEverySegmentWouldGive) {
  const auto brute_force_s = [](const rs::Seam& seam, const Isometry3d& pose, double standoff) {
    const Vector3d plane_point = pose.translation(), normal = pose.linear().col(0);
    const Vector3d view = pose * Vector3d(0.0, 0.0, standoff);
    const auto& pts = seam.points();
    const auto& cum = seam.cumulative_distances();
    const std::size_t last = seam.segment_count() - 1;
    double best = std::numeric_limits<double>::infinity(), s = std::nan("");
    for (std::size_t i = 0; i <= last; ++i) {
      const double d0 = (pts[i] - plane_point).dot(normal), d1 = (pts[i + 1] - plane_point).dot(normal);
      if (d0 == d1) continue;
      const double t = d0 / (d0 - d1);
      if ((i > 0 && t < 0.0) || (i < last && t > 1.0)) continue;
      const double distance = (pts[i] + t * (pts[i + 1] - pts[i]) - view).norm();
      if (distance < best) {
        best = distance;
        s = cum[i] + t * (cum[i + 1] - cum[i]);
      }
    }
    return s;
  };
  rs::Waviness wav;
  wav.amplitude = 0.03e-3;
  wav.wavelength = 0.02;
  wav.seed = 7;
  const rs::Seam wavy =
      rs::Seam::straight(Vector3d(1.0, -0.25, 0.25), Vector3d(1.0, 0.25, 0.25), Vector3d::UnitZ(), wav);
  ASSERT_GT(wavy.segment_count(), 1000u);
  const rs::Seam s_curve =
      rs::SeamPathBuilder(Vector3d(0.8, -0.2, 0.1), Vector3d::UnitY()).arc(0.05, 3.0).arc(0.05, -3.0).line(0.1).build();
  rs::LaserSensor sensor(rs::LaserSensorParams{});
  const double standoff = sensor.params().standoff_m;
  int checked = 0;
  for (const rs::Seam* seam : {&wavy, &s_curve}) {
    for (double s = -0.01; s < seam->length() + 0.01; s += seam->length() / 97.0) {
      for (const double yaw : {0.0, 0.4, 1.2}) {
        Isometry3d tool = seam->frame(s);
        tool.linear() = tool.linear() * Eigen::AngleAxisd(yaw, Vector3d::UnitZ()).toRotationMatrix();
        const Isometry3d pose = sensor.sensor_pose_from_tool_point(tool);
        const rs::SeamTruth truth = sensor.true_offset(*seam, pose);
        const double expected = brute_force_s(*seam, pose, standoff);
        ASSERT_EQ(truth.found, !std::isnan(expected)) << "s " << s << " yaw " << yaw;
        if (truth.found) {
          EXPECT_EQ(truth.s, expected) << "s " << s << " yaw " << yaw;
        }
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 500);
}

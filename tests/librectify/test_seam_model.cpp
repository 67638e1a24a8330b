// RECTIFY_MODE_SEAM_MODEL (docs/method.md section 9) on a Cartesian robot
// whose answers are known in closed form.
//
// The robot: joints 0..2 move the tool point along the axes of a frame yawed
// by `yaw` in the base frame (so the base frame's numbers are not the task's);
// joints 3..5 are wrist joints that FK ignores. The measurement frame is that
// yawed frame at the tool: J = I. The program moves along the frame's x at
// `speed` after a lead-in; the seam lies in the program's plane at lateral
// position seam_y(x). The tool reaches each command `delay_ticks` servo
// ticks later (a pure delay, actuator_delay_us to match). The sensor sees
// the seam `look_ahead` ahead of the tool, every tenth tick, and delivers
// its x_E `latency` later, stamped at capture; beyond `seam_end` it sees
// nothing. The true error is the seam's lateral position at the tool's own x
// minus the tool's. With `roll`, joint 3 rolls the measurement frame about
// its x (FK and Jacobian follow), and a seam with a `tilt` is measured in rx
// too: the plate's tilt about x where the sensor looks, minus the tool's roll.
// With `heading`, joint 5 turns the measurement frame about its z instead.
#include "rectify_test_support.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <functional>
#include <random>

using namespace rtest;

namespace
{

constexpr int64_t kServoUs = 4000;
constexpr int kTicksPerSample = 10;

struct Cartesian {
    double yaw = 0.0;
    bool roll = false;
    bool heading = false;
    int fk_calls = 0;
    int fail_fk = 0;
};

int cartesian_jacobian(void *user, const double *q, int n, double *jac)
{
    const Cartesian *c = static_cast<const Cartesian *>(user);
    std::memset(jac, 0, sizeof(double) * static_cast<size_t>(kDim * n));
    for (int j = 0; j < n && j < kDim; ++j) {
        jac[j * kDim + j] = 1.0;
    }
    if (c->roll) { // the linear joints seen from the rolled frame: Rx(q3)^T
        const double cr = std::cos(q[3]), sr = std::sin(q[3]);
        jac[1 * kDim + 1] = cr;
        jac[1 * kDim + 2] = -sr;
        jac[2 * kDim + 1] = sr;
        jac[2 * kDim + 2] = cr;
    }
    if (c->heading) { // Rz(q5)^T
        const double ch = std::cos(q[5]), sh = std::sin(q[5]);
        jac[0 * kDim + 0] = ch;
        jac[0 * kDim + 1] = -sh;
        jac[1 * kDim + 0] = sh;
        jac[1 * kDim + 1] = ch;
    }
    return 0;
}

int cartesian_fk(void *user, const double *q, int /*n*/, double position[3], double rotation[9])
{
    Cartesian *c = static_cast<Cartesian *>(user);
    ++c->fk_calls;
    if (c->fail_fk) {
        return -1;
    }
    const double cy = std::cos(c->yaw), sy = std::sin(c->yaw);
    position[0] = cy * q[0] - sy * q[1];
    position[1] = sy * q[0] + cy * q[1];
    position[2] = q[2];
    const double a = c->roll ? q[3] : 0.0, cr = std::cos(a), sr = std::sin(a);
    const double r[9] = {cy, -sy * cr, sy * sr, sy, cy * cr, -cy * sr, 0.0, sr, cr}; // Rz(yaw) Rx(a)
    std::memcpy(rotation, r, sizeof r);
    if (c->heading) { // Rz(yaw + q5)
        const double ch = std::cos(c->yaw + q[5]), sh = std::sin(c->yaw + q[5]);
        const double h[9] = {ch, -sh, 0.0, sh, ch, 0.0, 0.0, 0.0, 1.0};
        std::memcpy(rotation, h, sizeof h);
    }
    return 0;
}

struct Seam {
    std::function<double(double)> y = [](double) { return 0.0; };
    std::function<double(double)> tilt = nullptr; // plate tilt about x, rad (none: rx not measured)
    double end = 1e9;                             // the sensor sees nothing beyond
    std::function<bool(double)> seen = [](double) { return true; };
};

struct SeamRun {
    double look_ahead = 0.0;
    double speed = 0.01;
    double lead_in_s = 0.2;
    double latency_s = 0.12;
    int delay_ticks = 1;
    double noise_m = 0.0;
    bool give_path_distance = false;
    bool measured = true;
    std::function<void(rectify_config &)> tune = nullptr;
};

struct Tick {
    double t, tool_x, error, correction;
    rectify_state state;
    uint32_t flags;
    double path;
    double rx_error = 0.0; // plate tilt at the tool's x minus the tool's roll
    double heading = 0.0;  // the tool's turn about z (joint 5)
};

struct Result {
    std::vector<Tick> ticks;
    rectify_stats stats;
    uint32_t all_flags = 0;
};

rectify_config seam_config(Cartesian &kin, const SeamRun &r)
{
    rectify_config cfg = open_config(6, cartesian_jacobian, &kin);
    cfg.mode = RECTIFY_MODE_SEAM_MODEL;
    cfg.forward_kinematics = cartesian_fk;
    cfg.sensor_period_us = kServoUs * kTicksPerSample;
    cfg.servo_period_us = kServoUs;
    cfg.actuator_delay_us = kServoUs * r.delay_ticks;
    cfg.seam_sensor_point_m[0] = r.look_ahead;
    cfg.max_step_linear_m = 1e-4; // the default per-step bound
    cfg.max_step_angular_rad = 1e-3;
    if (r.tune) {
        r.tune(cfg);
    }
    return cfg;
}

// The same robot and sensor in PREDICTIVE (alpha 0.2, beta for critical damping).
rectify_config predictive_config(Cartesian &kin, const SeamRun &r)
{
    rectify_config cfg = seam_config(kin, r);
    cfg.mode = RECTIFY_MODE_PREDICTIVE;
    cfg.predict_alpha = 0.2;
    cfg.predict_beta = 0.5 * 0.2 * 0.2 / 1.8;
    return cfg;
}

Result simulate(const rectify_config &cfg, const SeamRun &r, const Seam &seam, double x_stop)
{
    const Cartesian &kin = *static_cast<Cartesian *>(cfg.user);
    rectify_controller ctl;
    EXPECT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    Result res;
    std::deque<std::array<double, 6>> in_flight; // commands on their way to the tool
    std::array<double, 6> tool{};
    struct Pending {
        int64_t due, capture;
        uint32_t mask;
        double y, z, rx;
    };
    std::deque<Pending> sensor;
    std::mt19937 rng(7);
    std::normal_distribution<double> noise(0.0, r.noise_m > 0 ? r.noise_m : 1.0);
    uint32_t seq = 0;
    const int64_t latency_us = static_cast<int64_t>(std::llround(r.latency_s * 1e6));
    for (int k = 0;; ++k) {
        const int64_t t = kT0 + static_cast<int64_t>(k) * kServoUs;
        const double ts = k * kServoUs * 1e-6;
        const double path = r.speed * std::max(0.0, ts - r.lead_in_s);
        if (path > x_stop) {
            break;
        }
        if (k % kTicksPerSample == 0) { // capture
            const double sx = tool[0] + r.look_ahead;
            Pending p{t + latency_us, t, 0u, 0.0, 0.0, 0.0};
            if (sx <= seam.end && seam.seen(sx)) {
                p.mask = RECTIFY_AXIS_Y | RECTIFY_AXIS_Z;
                const double dy = seam.y(sx) - tool[1] + (r.noise_m > 0 ? noise(rng) : 0.0), dz = -tool[2];
                const double a = kin.roll ? tool[3] : 0.0; // the offset seen from the rolled frame
                p.y = std::cos(a) * dy + std::sin(a) * dz;
                p.z = -std::sin(a) * dy + std::cos(a) * dz;
                if (kin.heading) { // the turned laser line's crossing, to first order in the seam's slope
                    const double slope = (seam.y(sx + 1e-6) - seam.y(sx - 1e-6)) / 2e-6;
                    p.y = dy / (std::cos(tool[5]) + slope * std::sin(tool[5]));
                }
                if (seam.tilt) {
                    p.mask |= RECTIFY_AXIS_RX;
                    p.rx = seam.tilt(sx) - a;
                }
            }
            sensor.push_back(p);
        }
        while (!sensor.empty() && sensor.front().due <= t) {
            rectify_measurement m{};
            m.capture_utime = sensor.front().capture;
            m.seq = ++seq;
            m.valid_mask = sensor.front().mask;
            m.x_error[1] = sensor.front().y;
            m.x_error[2] = sensor.front().z;
            m.x_error[3] = sensor.front().rx;
            EXPECT_EQ(rectify_submit_measurement(&ctl, &m), RECTIFY_OK);
            sensor.pop_front();
        }
        rectify_step_input in{};
        in.utime = t;
        in.programmed[0] = path;
        in.has_measured = r.measured ? 1 : 0;
        for (int j = 0; j < 6; ++j) {
            in.measured[j] = tool[j];
        }
        in.has_path_distance = r.give_path_distance ? 1 : 0;
        in.path_distance_m = path;
        rectify_step_output out{};
        EXPECT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK) << "tick " << k;
        std::array<double, 6> cmd{};
        for (int j = 0; j < 6; ++j) {
            cmd[j] = out.commanded[j];
        }
        in_flight.push_back(cmd);
        if (static_cast<int>(in_flight.size()) >= r.delay_ticks) {
            tool = in_flight.front();
            in_flight.pop_front();
        }
        res.ticks.push_back({ts, tool[0], seam.y(tool[0]) - tool[1], out.correction[1], out.state, out.seam_flags,
                             out.path_distance_m, seam.tilt ? seam.tilt(tool[0]) - tool[3] : 0.0, tool[5]});
        res.all_flags |= out.seam_flags;
    }
    res.stats = *rectify_get_stats(&ctl);
    return res;
}

// Largest |error| of the ticks whose tool x is in [from, to].
double max_error(const Result &r, double from, double to)
{
    double worst = 0.0;
    for (const Tick &t : r.ticks) {
        if (t.tool_x >= from && t.tool_x <= to) {
            worst = std::max(worst, std::fabs(t.error));
        }
    }
    return worst;
}

const Tick &last_tick(const Result &r)
{
    return r.ticks.back();
}

} // namespace

// A straight seam that drifts away from the program (2 mm plus 20 mm/m): no
// steady error at the tool at any look-ahead, to the seam's end, though the
// sensor leaves the seam one look-ahead before it. PREDICTIVE, which applies
// what the sensor sees ahead at the tool, keeps slope x look-ahead.
TEST(SeamModel, StraightSeamAtAnyLookAheadNoSteadyErrorToTheEnd)
{
    Seam seam;
    seam.y = [](double x) { return 0.002 + 0.02 * x; };
    seam.end = 0.15;
    for (double look_ahead : {0.0, 0.02, 0.035, 0.05}) {
        for (double yaw : {0.0, 0.6}) {
            Cartesian kin;
            kin.yaw = yaw;
            SeamRun r;
            r.look_ahead = look_ahead;
            const rectify_config cfg = seam_config(kin, r);
            const Result res = simulate(cfg, r, seam, seam.end);
            const double settled = look_ahead + 0.03;
            EXPECT_LT(max_error(res, settled, seam.end), 2e-6)
                << "look-ahead " << look_ahead << " yaw " << yaw << ": steady error at the tool";
            EXPECT_GE(last_tick(res).tool_x, seam.end - 2e-3) << "the run reaches the seam's end";
            EXPECT_EQ(last_tick(res).state, RECTIFY_STATE_TRACKING)
                << "look-ahead " << look_ahead << ": still tracking at the seam's end (on the points seen)";
            EXPECT_EQ(res.stats.seam_overflows, 0u);
        }
    }
    // The same seam in PREDICTIVE with the sensor 35 mm ahead: the error the sensor sees ahead, at the tool.
    Cartesian kin;
    SeamRun r;
    r.look_ahead = 0.035;
    const Result pred = simulate(predictive_config(kin, r), r, seam, 0.11);
    EXPECT_NEAR(max_error(pred, 0.09, 0.11), 0.02 * 0.035, 0.1e-3) << "PREDICTIVE leads by slope x look-ahead";
}

// A plate whose tilt about the seam drifts (2 degrees plus 20 degrees/m, a
// few degrees over the seam) on a robot that rolls: with the sensor 35 mm
// ahead the tool's roll follows the plate at the tool, to the seam's end,
// with no steady error, and the position stays on the seam. PREDICTIVE on
// rx rolls the tool to what the sensor sees ahead: slope x look-ahead.
TEST(SeamModel, PlateTiltIsTrackedInRxAtTheTool)
{
    constexpr double kDeg = M_PI / 180.0;
    Seam seam;
    seam.y = [](double x) { return 0.001 + 0.01 * x; };
    seam.tilt = [=](double x) { return 2.0 * kDeg + 20.0 * kDeg * x; };
    seam.end = 0.15;
    const auto worst_rx = [](const Result &res, double from, double to) {
        double worst = 0.0;
        for (const Tick &t : res.ticks) {
            if (t.tool_x >= from && t.tool_x <= to) {
                worst = std::max(worst, std::fabs(t.rx_error));
            }
        }
        return worst;
    };
    for (double look_ahead : {0.0, 0.035}) {
        for (double yaw : {0.0, 0.6}) {
            Cartesian kin;
            kin.yaw = yaw;
            kin.roll = true;
            SeamRun r;
            r.look_ahead = look_ahead;
            const Result res = simulate(seam_config(kin, r), r, seam, seam.end);
            const double settled = look_ahead + 0.03;
            EXPECT_LT(worst_rx(res, settled, seam.end), 1e-5)
                << "look-ahead " << look_ahead << " yaw " << yaw << ": steady rx error at the tool, rad";
            EXPECT_LT(max_error(res, settled, seam.end), 2e-6) << "look-ahead " << look_ahead << ": position";
            EXPECT_EQ(last_tick(res).state, RECTIFY_STATE_TRACKING);
        }
    }
    Cartesian kin;
    kin.roll = true;
    SeamRun r;
    r.look_ahead = 0.035;
    const Result pred = simulate(predictive_config(kin, r), r, seam, 0.11);
    EXPECT_NEAR(worst_rx(pred, 0.09, 0.11), 20.0 * kDeg * 0.035, 0.05 * kDeg)
        << "PREDICTIVE leads by slope x look-ahead";
}

// seam_direction_axes = RZ with the sensor at the tool: the tool turns onto
// the seam's heading at the tool (atan of its slope), with no steady error,
// on a straight seam that drifts and on an arc of radius 2 m, while the
// position stays on the seam. RY stays 0 on a level seam.
TEST(SeamModel, ToolTurnsOntoTheSeamsDirection)
{
    const double radius = 2.0, chord_mid = 0.1;
    struct Case {
        const char *name;
        std::function<double(double)> y, slope;
    } cases[] = {
        {"straight", [](double x) { return 0.002 + 0.02 * x; }, [](double) { return 0.02; }},
        {"arc R 2 m",
         [=](double x) {
             return std::sqrt(radius * radius - (x - chord_mid) * (x - chord_mid)) -
                    std::sqrt(radius * radius - chord_mid * chord_mid);
         },
         [=](double x) { return -(x - chord_mid) / std::sqrt(radius * radius - (x - chord_mid) * (x - chord_mid)); }},
    };
    for (const Case &c : cases) {
        Seam seam;
        seam.y = c.y;
        seam.end = 0.2;
        Cartesian kin;
        kin.heading = true;
        SeamRun r;
        r.tune = [](rectify_config &cfg) { cfg.seam_direction_axes = RECTIFY_AXIS_RZ | RECTIFY_AXIS_RY; };
        const rectify_config cfg = seam_config(kin, r);
        const Result res = simulate(cfg, r, seam, seam.end);
        double worst = 0.0;
        int n = 0;
        for (const Tick &t : res.ticks) {
            if (t.tool_x > 0.03 && t.tool_x < seam.end) {
                worst = std::max(worst, std::fabs(t.heading - std::atan(c.slope(t.tool_x))));
                ++n;
            }
        }
        ASSERT_GT(n, 100);
        EXPECT_LT(worst, 2e-5) << c.name << ": the tool's heading against the seam's, rad";
        EXPECT_LT(max_error(res, 0.03, seam.end), 1e-5) << c.name << ": position";
    }
    // Without seam_direction_axes the heading is not touched.
    Seam seam;
    seam.y = cases[0].y;
    Cartesian kin;
    kin.heading = true;
    SeamRun r;
    const Result res = simulate(seam_config(kin, r), r, seam, 0.1);
    EXPECT_EQ(last_tick(res).heading, 0.0);
}

// The path distance given by the caller gives the same run as the one the
// library takes from the programmed tool point's arc length.
TEST(SeamModel, CallerPathDistanceEqualsTheArcLength)
{
    Seam seam;
    seam.y = [](double x) { return 0.001 + 0.01 * x; };
    Cartesian kin;
    SeamRun r;
    r.look_ahead = 0.035;
    const Result own = simulate(seam_config(kin, r), r, seam, 0.1);
    r.give_path_distance = true;
    const Result given = simulate(seam_config(kin, r), r, seam, 0.1);
    ASSERT_EQ(own.ticks.size(), given.ticks.size());
    for (size_t k = 0; k < own.ticks.size(); ++k) {
        ASSERT_NEAR(own.ticks[k].path, given.ticks[k].path, 1e-12) << "tick " << k;
        ASSERT_NEAR(own.ticks[k].correction, given.ticks[k].correction, 1e-9) << "tick " << k;
    }
}

// A constant-curvature seam (radius 2 m, taught as the chord) at 20 mm/s with
// the sensor 35 mm ahead, and at the tool: no steady bias at the tool.
TEST(SeamModel, ArcHasNoSteadyBias)
{
    const double radius = 2.0, chord_mid = 0.1;
    Seam seam;
    seam.y = [=](double x) {
        return std::sqrt(radius * radius - (x - chord_mid) * (x - chord_mid)) -
               std::sqrt(radius * radius - chord_mid * chord_mid);
    };
    seam.end = 0.2;
    for (double look_ahead : {0.0, 0.035}) {
        Cartesian kin;
        SeamRun r;
        r.look_ahead = look_ahead;
        r.speed = 0.02;
        const Result res = simulate(seam_config(kin, r), r, seam, seam.end);
        double sum = 0.0;
        int n = 0;
        for (const Tick &t : res.ticks) {
            if (t.tool_x > look_ahead + 0.03 && t.tool_x < seam.end) {
                sum += t.error;
                ++n;
            }
        }
        ASSERT_GT(n, 100);
        EXPECT_LT(std::fabs(sum / n), 1e-6) << "look-ahead " << look_ahead << ": mean error at the tool";
        EXPECT_LT(max_error(res, look_ahead + 0.03, seam.end), 4e-6) << "look-ahead " << look_ahead;
    }
}

// A 0.5 mm step in the seam at x = 80 mm: the tool crosses it where the step
// is, not where the sensor (35 mm ahead) saw it.
TEST(SeamModel, ToolCrossesAStepAtTheStepsPlace)
{
    const double at = 0.08, height = 5e-4;
    Seam seam;
    seam.y = [=](double x) { return x < at ? 0.0 : height; };
    Cartesian kin;
    SeamRun r;
    r.look_ahead = 0.035;
    const Result res = simulate(seam_config(kin, r), r, seam, 0.12);
    double crossing = -1.0;
    for (const Tick &t : res.ticks) {
        if (t.correction >= 0.5 * height) {
            crossing = t.tool_x;
            break;
        }
    }
    ASSERT_GT(crossing, 0.0) << "the correction never crossed half the step";
    EXPECT_NEAR(crossing, at, 1e-3) << "the tool crosses the step's middle at the step";
    EXPECT_LT(max_error(res, at + 0.012, 0.12), 2e-6) << "on the step's far side the tool is on the seam";
    EXPECT_LT(max_error(res, 0.05, at - 0.012), 2e-6) << "before it, too";
}

// A buffer too short for the look-ahead (2.5 mm/s: one point per 0.1 mm; 512
// points are 51 mm, the sensor is 100 mm ahead): reported as overflow, then as
// underflow where the tool reaches the dropped points, and the correction is
// held there, not invented.
TEST(SeamModel, BufferTooShortForTheLookAheadIsReported)
{
    Seam seam;
    seam.y = [](double x) { return 0.001 + 0.01 * x; };
    Cartesian kin;
    SeamRun r;
    r.look_ahead = 0.1;
    r.speed = 0.0025;
    r.lead_in_s = 0.0;
    const Result res = simulate(seam_config(kin, r), r, seam, 0.06);
    EXPECT_GT(res.stats.seam_overflows, 0u);
    EXPECT_TRUE(res.all_flags & RECTIFY_SEAM_OVERFLOW);
    EXPECT_TRUE(res.all_flags & RECTIFY_SEAM_UNDERFLOW);
    double held = NAN;
    for (const Tick &t : res.ticks) {
        if ((t.flags & RECTIFY_SEAM_UNDERFLOW) && t.path > 1e-3) {
            if (std::isnan(held)) {
                held = t.correction;
            }
            ASSERT_EQ(t.correction, held) << "t " << t.t << ": held";
        }
    }
    EXPECT_FALSE(std::isnan(held)) << "the tool reached the dropped points";
}

// A stretch the sensor saw no seam on (10 mm) is a gap when the tool passes
// it; the fit spans it (the line goes on) and the tool stays on the seam.
TEST(SeamModel, GapIsReportedAndSpanned)
{
    Seam seam;
    seam.y = [](double x) { return 0.001 + 0.01 * x; };
    seam.seen = [](double x) { return x < 0.07 || x > 0.08; };
    Cartesian kin;
    SeamRun r;
    r.look_ahead = 0.035;
    const Result res = simulate(seam_config(kin, r), r, seam, 0.12);
    bool gap_at_the_tool = false;
    for (const Tick &t : res.ticks) {
        if ((t.flags & RECTIFY_SEAM_GAP) &&
            t.tool_x > r.look_ahead + 1e-3) { // (before: the taper onto the first point)
            gap_at_the_tool = true;
            EXPECT_GT(t.tool_x, 0.068);
            EXPECT_LT(t.tool_x, 0.082);
        }
    }
    EXPECT_TRUE(gap_at_the_tool);
    EXPECT_LT(max_error(res, 0.066, 0.1), 2e-6);
}

// A sensor at the tool that stops seeing the seam: the model is extrapolated
// up to its bound (flagged), then the state machine ages from the moment the
// model last reached the tool: STALE, then RAMP_OUT, never silently.
TEST(SeamModel, PastTheExtrapolationBoundTheStateMachineAges)
{
    Seam seam;
    seam.y = [](double) { return 0.001; };
    seam.end = 0.05;
    Cartesian kin;
    SeamRun r;
    r.speed = 0.01;
    const rectify_config cfg = seam_config(kin, r);
    const Result res = simulate(cfg, r, seam, 0.1);
    double beyond_x = -1.0, stale_x = -1.0, ramp_x = -1.0;
    for (const Tick &t : res.ticks) {
        if (beyond_x < 0 && (t.flags & RECTIFY_SEAM_BEYOND_BOUND)) {
            beyond_x = t.tool_x;
        }
        if (stale_x < 0 && t.state == RECTIFY_STATE_STALE) {
            stale_x = t.tool_x;
        }
        if (ramp_x < 0 && t.state == RECTIFY_STATE_RAMP_OUT) {
            ramp_x = t.tool_x;
        }
    }
    EXPECT_NEAR(beyond_x, seam.end + cfg.seam_extrapolation_max_m, 1e-3);
    EXPECT_NEAR(stale_x, beyond_x + 0.01 * cfg.stale_timeout_us * 1e-6, 1e-3);
    EXPECT_NEAR(ramp_x, beyond_x + 0.01 * cfg.ramp_out_after_us * 1e-6, 1e-3);
    EXPECT_LT(max_error(res, 0.02, seam.end + 0.004), 2e-6) << "on the seam to its end";
}

// A robot standing still while the sensor keeps sampling fills no buffer:
// the samples merge into one point.
TEST(SeamModel, StandingStillMergesSamples)
{
    Seam seam;
    seam.y = [](double) { return 0.001; };
    Cartesian kin;
    SeamRun r;
    r.speed = 1e-9; // moves (so the path has a direction) but stays within one point
    r.lead_in_s = 0.0;
    const Result res = simulate(seam_config(kin, r), r, seam, 40.0 * 1e-9);
    EXPECT_LE(res.stats.seam_points, 2u);
    EXPECT_EQ(res.stats.seam_overflows, 0u);
}

// Noise: the fit's bandwidth averages it; the error at the tool is well under
// the sensor's noise (0.05 mm sigma) at 5 mm/s, 35 mm ahead.
TEST(SeamModel, FitAveragesTheSensorNoise)
{
    Seam seam;
    seam.y = [](double x) { return 0.001 + 0.01 * x; };
    Cartesian kin;
    SeamRun r;
    r.look_ahead = 0.035;
    r.speed = 0.005;
    r.noise_m = 5e-5;
    const Result res = simulate(seam_config(kin, r), r, seam, 0.12);
    double sq = 0.0;
    int n = 0;
    for (const Tick &t : res.ticks) {
        if (t.tool_x > 0.07) {
            sq += t.error * t.error;
            ++n;
        }
    }
    ASSERT_GT(n, 100);
    EXPECT_LT(std::sqrt(sq / n), 0.35 * 5e-5);
}

// With the sensor at the tool the model is extrapolated over the loop delay
// (here 2.5 mm at 20 mm/s). On a noisy straight seam the extrapolation is a
// line: a quadratic would carry the noise's made-up curvature ahead (1.7x
// the error here). On an arc the curvature stands out of the noise and is
// kept: a line there would lag the turn by 0.19 mm.
TEST(SeamModel, ExtrapolatesALineUnlessThePointsShowACurvature)
{
    const auto rms_and_mean = [](const Result &res, double from) {
        double sq = 0.0, sum = 0.0;
        int n = 0;
        for (const Tick &t : res.ticks) {
            if (t.tool_x > from) {
                sq += t.error * t.error;
                sum += t.error;
                ++n;
            }
        }
        EXPECT_GT(n, 500);
        return std::pair<double, double>{std::sqrt(sq / n), sum / n};
    };
    SeamRun r;
    r.look_ahead = 0.0;
    r.speed = 0.02;
    r.noise_m = 5e-5;
    r.tune = [](rectify_config &cfg) { cfg.seam_fit_length_m = 0.03; };
    {
        Seam seam;
        seam.y = [](double x) { return 0.001 + 0.016 * x; };
        seam.end = 0.3;
        Cartesian kin;
        const Result res = simulate(seam_config(kin, r), r, seam, seam.end);
        const auto [rms, mean] = rms_and_mean(res, 0.05);
        EXPECT_LT(rms, 14e-6) << "straight seam, error at the tool (a quadratic: 19 um, a line: 11 um)";
        EXPECT_LT(std::fabs(mean), 5e-6);
    }
    {
        const double radius = 2.0, chord_mid = 0.15;
        Seam seam;
        seam.y = [=](double x) {
            return std::sqrt(radius * radius - (x - chord_mid) * (x - chord_mid)) -
                   std::sqrt(radius * radius - chord_mid * chord_mid);
        };
        seam.end = 0.3;
        Cartesian kin;
        const Result res = simulate(seam_config(kin, r), r, seam, seam.end);
        const auto [rms, mean] = rms_and_mean(res, 0.05);
        EXPECT_LT(std::fabs(mean), 2e-5) << "arc R 2 m, steady error at the tool (a line: 0.19 mm)";
        EXPECT_LT(rms, 3e-5);
    }
}

TEST(SeamModel, ConfigurationIsChecked)
{
    Cartesian kin;
    SeamRun r;
    rectify_config_error detail;
    rectify_config cfg = seam_config(kin, r);
    ASSERT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_OK);
    cfg.forward_kinematics = nullptr;
    EXPECT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_E_CONFIG_KINEMATICS);
    EXPECT_STREQ(detail.field, "forward_kinematics");
    cfg = seam_config(kin, r);
    cfg.output = RECTIFY_OUTPUT_TASK;
    EXPECT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_E_CONFIG_MODE);
    EXPECT_STREQ(detail.field, "output");
    cfg = seam_config(kin, r);
    cfg.seam_point_spacing_m = cfg.seam_fit_length_m;
    EXPECT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_E_CONFIG_PREDICT);
    EXPECT_STREQ(detail.field, "seam_point_spacing_m");
    cfg = seam_config(kin, r);
    cfg.seam_sensor_point_m[2] = NAN;
    EXPECT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_E_CONFIG_PREDICT);
    EXPECT_STREQ(detail.field, "seam_sensor_point_m");
    EXPECT_EQ(detail.index, 2);
    for (double bad : {0.0, -1.0, std::nan(""), 2.0}) {
        cfg = seam_config(kin, r);
        cfg.seam_fit_length_m = bad;
        EXPECT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_E_CONFIG_PREDICT) << bad;
        cfg = seam_config(kin, r);
        cfg.seam_gap_m = bad;
        EXPECT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_E_CONFIG_PREDICT) << bad;
    }
    cfg = seam_config(kin, r);
    cfg.seam_extrapolation_max_m = -1e-3;
    EXPECT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_E_CONFIG_PREDICT);
    for (uint32_t bad : {static_cast<uint32_t>(RECTIFY_AXIS_RX), static_cast<uint32_t>(RECTIFY_AXIS_Y), 0x40u}) {
        cfg = seam_config(kin, r);
        cfg.seam_direction_axes = RECTIFY_AXIS_RY | bad;
        EXPECT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_E_CONFIG_PREDICT) << bad;
        EXPECT_STREQ(detail.field, "seam_direction_axes");
    }
    cfg = seam_config(kin, r);
    cfg.seam_direction_axes = RECTIFY_AXIS_RY | RECTIFY_AXIS_RZ;
    EXPECT_EQ(rectify_config_check(&cfg, &detail), RECTIFY_OK);
}

// A step whose path distance is not finite is refused like any non-finite input.
TEST(SeamModel, NonFinitePathDistanceIsRefused)
{
    Cartesian kin;
    SeamRun r;
    const rectify_config cfg = seam_config(kin, r);
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    rectify_step_input in{};
    rectify_step_output out{};
    in.utime = kT0;
    in.has_path_distance = 1;
    in.path_distance_m = NAN;
    EXPECT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_E_STEP_NONFINITE);
    in.path_distance_m = 0.0;
    EXPECT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
}

// Forward kinematics failing at a step is a kinematics fault (the last good
// command held), never a silent jump; when it works again tracking goes on.
TEST(SeamModel, ForwardKinematicsFailureIsAFault)
{
    Cartesian kin;
    SeamRun r;
    const rectify_config cfg = seam_config(kin, r);
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    rectify_step_input in{};
    rectify_step_output out{};
    in.utime = kT0;
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    kin.fail_fk = 1;
    in.utime += kServoUs;
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    EXPECT_EQ(out.state, RECTIFY_STATE_KINEMATICS_FAULT);
    kin.fail_fk = 0;
    in.utime += kServoUs;
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    EXPECT_NE(out.state, RECTIFY_STATE_KINEMATICS_FAULT);
}

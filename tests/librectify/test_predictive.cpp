// RECTIFY_MODE_PREDICTIVE (docs/method.md section 8) on an ideal plant.
//
// Identity kinematics (J = I): the joint correction is the task correction.
// Servo 250 Hz, sensor 25 Hz. The tool follows the command through a
// first-order lag; the sensor captures D(t) - tool(t) every tenth tick and
// delivers it `latency` later, stamped at capture. Only the y axis (1) moves.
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
constexpr int kAxis = 1;

struct Plant {
    double lag_s = 0.04;     // first-order command smoothing
    double latency_s = 0.12; // capture to delivery
    bool measured = true;    // pass the tool's joints as in->measured
    double noise_m = 0.0;    // sensor noise sigma
    bool sensor_on = true;   // false: no more samples from `sensor_off_s`
    double sensor_off_s = 1e9;
    double sensor_back_s = 1e9;
};

struct Trace {
    std::vector<double> t, error, correction;
    std::vector<rectify_state> state;
};

rectify_config base_config(MatrixKin &kin, rectify_mode mode, double ki_per_sample = 0.2)
{
    set_identity(kin, 6);
    rectify_config cfg = open_config(6, matrix_jacobian, &kin);
    cfg.mode = mode;
    for (int i = 0; i < kDim; ++i) {
        cfg.kp[i] = 0.0;
        cfg.ki[i] = rectify_ki_from_per_sample(ki_per_sample, 25.0);
    }
    cfg.sensor_period_us = 40000;
    cfg.servo_period_us = kServoUs;
    cfg.actuator_delay_us = 40000;
    // Faster than the default (0.1): the noise-free tests settle in seconds.
    cfg.predict_alpha = 0.2;
    cfg.predict_beta = 0.5 * 0.2 * 0.2 / (2.0 - 0.2);
    return cfg;
}

// Runs `seconds` of the loop with seam deviation D(t) on the y axis.
Trace run(const rectify_config &, const Plant &p, const std::function<double(double)> &deviation, double seconds,
          Rig &rig, const std::function<void(Rig &, double)> &on_tick = nullptr)
{
    Trace tr;
    const double a = p.lag_s > 0 ? std::exp(-kServoUs * 1e-6 / p.lag_s) : 0.0;
    const int latency_ticks = static_cast<int>(std::lround(p.latency_s / (kServoUs * 1e-6)));
    std::mt19937 rng(12345);
    std::normal_distribution<double> gauss(0.0, 1.0);
    struct Pending {
        int deliver_tick;
        int64_t capture;
        double x;
    };
    std::deque<Pending> queue;
    double tool = 0.0;
    const int ticks = static_cast<int>(seconds / (kServoUs * 1e-6));
    for (int k = 0; k < ticks; ++k) {
        const double t = k * kServoUs * 1e-6;
        const int64_t now = kT0 + k * kServoUs;
        const double err = deviation(t) - tool;
        const bool sensing = t < p.sensor_off_s || t >= p.sensor_back_s;
        if (k % kTicksPerSample == 0 && sensing) {
            queue.push_back({k + latency_ticks, now, err + p.noise_m * gauss(rng)});
        }
        while (!queue.empty() && queue.front().deliver_tick <= k) {
            double x[kDim] = {0, 0, 0, 0, 0, 0};
            x[kAxis] = queue.front().x;
            EXPECT_EQ(rig.measure_at(queue.front().capture, x, 1u << kAxis), RECTIFY_OK);
            queue.pop_front();
        }
        if (on_tick) {
            on_tick(rig, t);
        }
        rectify_step_input in;
        std::memset(&in, 0, sizeof in);
        in.utime = now;
        in.has_measured = p.measured;
        in.measured[kAxis] = tool; // programmed joints are 0: measured - programmed = tool
        EXPECT_EQ(rectify_step(&rig.ctl, &in, &rig.out), RECTIFY_OK);
        rig.t = now;
        tr.t.push_back(t);
        tr.error.push_back(err);
        tr.correction.push_back(rig.out.correction[kAxis]);
        tr.state.push_back(rig.out.state);
        tool = a * tool + (1.0 - a) * rig.out.correction[kAxis];
    }
    return tr;
}

double max_abs_after(const Trace &tr, double from_s)
{
    double m = 0.0;
    for (size_t k = 0; k < tr.t.size(); ++k) {
        if (tr.t[k] >= from_s) {
            m = std::max(m, std::fabs(tr.error[k]));
        }
    }
    return m;
}

double rms_after(const Trace &tr, double from_s)
{
    double s = 0.0;
    int n = 0;
    for (size_t k = 0; k < tr.t.size(); ++k) {
        if (tr.t[k] >= from_s) {
            s += tr.error[k] * tr.error[k];
            ++n;
        }
    }
    return std::sqrt(s / std::max(n, 1));
}

double max_step_change(const Trace &tr, double from_s, double to_s)
{
    double m = 0.0;
    for (size_t k = 1; k < tr.t.size(); ++k) {
        if (tr.t[k] >= from_s && tr.t[k] < to_s) {
            m = std::max(m, std::fabs(tr.correction[k] - tr.correction[k - 1]));
        }
    }
    return m;
}

} // namespace

// A constant deviation is removed at latencies where the PI law cannot be
// stable with the same speed of response: ki = 0.4 per sample diverges at
// 300 ms (d = 8 samples, limit 2 sin(pi/34) = 0.18), the predictor does not
// care. It converges with no overshoot beyond the blend.
TEST(Predictive, ConstantDeviationRemovedAtAnyLatency)
{
    const double d0 = 0.004;
    for (const double latency : {0.0, 0.12, 0.3, 0.6}) {
        SCOPED_TRACE("latency " + std::to_string(latency));
        MatrixKin kin;
        Rig rig;
        ASSERT_TRUE(rig.init(base_config(kin, RECTIFY_MODE_PREDICTIVE)));
        Plant p;
        p.latency_s = latency;
        const Trace tr = run(
            *rectify_get_config(&rig.ctl), p, [&](double) { return d0; }, 6.0, rig);
        // Within 0.25 % of d0 after 3 s; what is left decays with the filter's slow mode.
        EXPECT_LT(max_abs_after(tr, 3.0 + latency), 1e-5) << "removed (noise-free)";
        double lowest = d0;
        for (double e : tr.error) {
            lowest = std::min(lowest, e);
        }
        EXPECT_GT(lowest, -0.02 * d0) << "no overshoot";
    }
    // The PI law with ki = 0.4 per sample at 300 ms for contrast: it diverges.
    MatrixKin kin;
    Rig rig;
    rectify_config cfg = base_config(kin, RECTIFY_MODE_PI, 0.4);
    cfg.task_limit[kAxis] = 1.0;
    cfg.plausible_linear_m = 10.0; // let the growing error through
    ASSERT_TRUE(rig.init(cfg));
    Plant p;
    p.latency_s = 0.3;
    const Trace pi = run(
        cfg, p, [&](double) { return d0; }, 6.0, rig);
    EXPECT_GT(max_abs_after(pi, 5.0), d0) << "the PI law at ki = 0.4, 300 ms grows instead";
}

// A ramp (the paper's taught line drifting off the seam) is tracked without
// the r/ki lag of the PI law: with the actuator delay set to the lag, the
// error settles near zero instead of r/ki.
TEST(Predictive, RampTrackedWithoutTheIntegralLag)
{
    const double r = 0.001; // 1 mm/s
    MatrixKin kin;
    Rig pred_rig, pi_rig;
    ASSERT_TRUE(pred_rig.init(base_config(kin, RECTIFY_MODE_PREDICTIVE)));
    ASSERT_TRUE(pi_rig.init(base_config(kin, RECTIFY_MODE_PI, 0.2)));
    Plant p;
    const Trace pred = run(
        *rectify_get_config(&pred_rig.ctl), p, [&](double t) { return r * t; }, 10.0, pred_rig);
    const Trace pi = run(
        *rectify_get_config(&pi_rig.ctl), p, [&](double t) { return r * t; }, 10.0, pi_rig);
    const double r_over_ki = r / 5.0; // 0.2 mm
    std::printf("  ramp 1 mm/s, 120 ms + 40 ms lag: steady |error| PI %.4f mm (r/ki %.4f), predictive %.5f mm\n",
                max_abs_after(pi, 8.0) * 1e3, r_over_ki * 1e3, max_abs_after(pred, 8.0) * 1e3);
    EXPECT_NEAR(max_abs_after(pi, 8.0), r_over_ki, 0.2 * r_over_ki) << "the PI law lags by about r/ki";
    EXPECT_LT(max_abs_after(pred, 5.0), 0.05 * r_over_ki) << "the predictor does not";
}

// Without measured joints the correction in effect comes from the commands,
// shifted by actuator_delay_us: on a plant that is a pure delay of that much
// it is exact, too.
TEST(Predictive, CommandedHistoryWhenNoMeasuredJoints)
{
    const double d0 = -0.003;
    MatrixKin kin;
    Rig rig;
    ASSERT_TRUE(rig.init(base_config(kin, RECTIFY_MODE_PREDICTIVE)));
    Plant p;
    p.measured = false;
    p.lag_s = 0.0;
    // lag 0: the plant follows the command at the next tick (one 4 ms delay).
    rectify_config cfg = *rectify_get_config(&rig.ctl);
    cfg.actuator_delay_us = kServoUs;
    Rig exact;
    ASSERT_TRUE(exact.init(cfg));
    const Trace tr = run(
        cfg, p, [&](double t) { return d0 + 0.0005 * t; }, 8.0, exact);
    // The ramp part converges with the filter's slow mode; 1 um is 0.2 % of
    // the PI law's r/ki = 0.1 mm here.
    EXPECT_LT(max_abs_after(tr, 5.0), 1e-6);
}

// Every change of regime is C1-smooth: the first estimate blends in from
// zero, fresh data after a ramp-out blends from the faded value, enabling
// mid-fade blends from the value in effect. No step moves the correction by
// more than the smoothstep's steepest slope allows (1.5 x size / duration).
TEST(Predictive, EveryTransitionBlendsSmoothly)
{
    const double d0 = 0.004;
    MatrixKin kin;
    Rig rig;
    rectify_config cfg = base_config(kin, RECTIFY_MODE_PREDICTIVE);
    ASSERT_TRUE(rig.init(cfg));
    Plant p;
    p.sensor_off_s = 4.0;  // silent for 2 s: stale at 4.3 s, ramp-out from 5.0 s
    p.sensor_back_s = 5.5; // back halfway through the ramp-out
    bool toggled_off = false, toggled_on = false;
    const Trace tr = run(
        cfg, p, [&](double t) { return d0 + 0.0005 * t; }, 12.0, rig,
        [&](Rig &r, double t) {
            if (t >= 8.0 && !toggled_off) {
                ASSERT_EQ(rectify_set_enabled(&r.ctl, 0), RECTIFY_OK);
                toggled_off = true;
            }
            if (t >= 8.5 && !toggled_on) {
                ASSERT_EQ(rectify_set_enabled(&r.ctl, 1), RECTIFY_OK);
                toggled_on = true;
            }
        });
    const double ramp_s = cfg.ramp_out_duration_us * 1e-6;
    // Blends span at most the 10 mm the seam reaches; tracking adds 2 um/step.
    const double bound = 1.5 * 0.010 * kServoUs * 1e-6 / ramp_s + 0.0005 * kServoUs * 1e-6 * 1.5;
    EXPECT_LE(max_step_change(tr, 0.0, 12.0), bound) << "a jump somewhere";
    // The correction came back after each interruption.
    EXPECT_LT(max_abs_after(tr, 11.5), 2e-6);
    bool saw_stale = false, saw_ramp_out = false;
    for (rectify_state s : tr.state) {
        saw_stale |= s == RECTIFY_STATE_STALE;
        saw_ramp_out |= s == RECTIFY_STATE_RAMP_OUT;
    }
    EXPECT_TRUE(saw_stale && saw_ramp_out) << "the test did pass through STALE and RAMP_OUT";
}

// With the sensor silent the estimate is extrapolated only up to the stale
// timeout, then held: a lost sensor does not drive the tool away on a slope.
TEST(Predictive, ExtrapolationStopsWhenTheDataGoesStale)
{
    MatrixKin kin;
    Rig rig;
    rectify_config cfg = base_config(kin, RECTIFY_MODE_PREDICTIVE);
    cfg.ramp_out_after_us = 3000000;
    ASSERT_TRUE(rig.init(cfg));
    Plant p;
    p.sensor_off_s = 6.0;
    const Trace tr = run(
        cfg, p, [&](double t) { return 0.001 * t; }, 8.0, rig);
    // Last capture at 5.96 s; from capture + stale timeout = 6.26 s the
    // command is frozen at the estimate for 6.26 s + the actuator delay.
    double first = NAN;
    for (size_t k = 0; k < tr.t.size(); ++k) {
        if (tr.t[k] >= 6.3) {
            if (std::isnan(first)) {
                first = tr.correction[k];
            }
            EXPECT_EQ(tr.correction[k], first) << "t = " << tr.t[k];
        }
    }
    EXPECT_NEAR(first, 0.001 * (5.96 + 0.3 + 0.04), 2e-5) << "extrapolated to the stale limit, no further";
}

// Sensor noise: on the paper's loop (120 ms latency, 40 ms lag, 0.05 mm noise,
// a drifting seam) the predictor's true error is below the best PI law's.
TEST(Predictive, BeatsThePiLawOnThePapersLoop)
{
    const auto seam = [](double t) {
        const double s = 0.005 * t;
        return -0.008 * s / 0.5 + 0.00003 * std::sin(2 * M_PI * s / 0.02);
    };
    Plant p;
    p.noise_m = 0.00005;
    double rms[3];
    int k = 0;
    for (const double ki : {0.1, 0.2}) {
        MatrixKin kin;
        Rig rig;
        ASSERT_TRUE(rig.init(base_config(kin, RECTIFY_MODE_PI, ki)));
        rms[k++] = rms_after(run(*rectify_get_config(&rig.ctl), p, seam, 60.0, rig), 3.0);
    }
    MatrixKin kin;
    Rig rig;
    rectify_config cfg = base_config(kin, RECTIFY_MODE_PREDICTIVE);
    rectify_config defaults;
    rectify_config_default(&defaults, 6);
    cfg.predict_alpha = defaults.predict_alpha; // the library's defaults, for noise
    cfg.predict_beta = defaults.predict_beta;
    ASSERT_TRUE(rig.init(cfg));
    rms[2] = rms_after(run(*rectify_get_config(&rig.ctl), p, seam, 60.0, rig), 3.0);
    std::printf("  true RMS, mm: PI ki 0.1 %.4f, ki 0.2 %.4f; predictive %.4f\n", rms[0] * 1e3, rms[1] * 1e3,
                rms[2] * 1e3);
    EXPECT_LT(rms[2], 0.85 * std::min(rms[0], rms[1]));
}

// A controller that takes over a robot holding a correction (rectify_resume)
// and gets a sample before its first step reads that sample against the
// correction it took over: the tool is not pulled back towards zero.
TEST(Predictive, ResumeThenSampleBeforeTheFirstStep)
{
    MatrixKin kin;
    Rig rig;
    rectify_config cfg = base_config(kin, RECTIFY_MODE_PREDICTIVE);
    ASSERT_TRUE(rig.init(cfg));
    const double seam = 0.005, held = 0.004;
    double programmed[6] = {0, 0, 0, 0, 0, 0}, measured[6] = {0, held, 0, 0, 0, 0};
    ASSERT_EQ(rectify_resume(&rig.ctl, programmed, measured, 1u << kAxis), RECTIFY_OK);
    double x[kDim] = {0, seam - held, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure_at(kT0 - 1000, x, 1u << kAxis), RECTIFY_OK);
    double tool = held, lowest = held;
    for (int k = 0; k < 500; ++k) {
        rectify_step_input in;
        std::memset(&in, 0, sizeof in);
        in.utime = kT0 + k * kServoUs;
        in.has_measured = 1;
        in.measured[kAxis] = tool;
        ASSERT_EQ(rectify_step(&rig.ctl, &in, &rig.out), RECTIFY_OK);
        tool = rig.out.correction[kAxis]; // a stiff robot
        lowest = std::min(lowest, tool);
        if (k % 10 == 9) {
            x[kAxis] = seam - tool;
            ASSERT_EQ(rig.measure_at(in.utime, x, 1u << kAxis), RECTIFY_OK);
        }
    }
    EXPECT_GE(lowest, held - 1e-9) << "pulled back from the taken-over correction";
    EXPECT_NEAR(tool, seam, 1e-6);
}

// Two captures 1 us apart (legal: distinct stamps) do not make the rate
// estimate explode: it is updated over at least one nominal sensor period.
TEST(Predictive, CloseCapturesDoNotBlowUpTheRate)
{
    MatrixKin kin;
    Rig rig;
    ASSERT_TRUE(rig.init(base_config(kin, RECTIFY_MODE_PREDICTIVE)));
    Plant p;
    bool injected = false;
    double worst = 0.0;
    const double d0 = 0.002;
    const Trace tr = run(
        *rectify_get_config(&rig.ctl), p, [&](double) { return d0; }, 4.0, rig,
        [&](Rig &r, double t) {
            if (t >= 2.0 && !injected) {
                double x[kDim] = {0, 0.0001, 0, 0, 0, 0}; // 0.1 mm residual, 1 us after the last capture
                ASSERT_EQ(r.measure_at(peek(r.ctl).last_frame_utime + 1, x, 1u << kAxis), RECTIFY_OK);
                injected = true;
            }
        });
    for (size_t k = 0; k < tr.t.size(); ++k) {
        if (tr.t[k] > 2.0) {
            worst = std::max(worst, std::fabs(tr.correction[k] - d0));
        }
    }
    EXPECT_TRUE(injected);
    EXPECT_LT(worst, 0.0003) << "one 0.1 mm outlier moved the correction by " << worst * 1e3 << " mm";
}

// Resume with x taken over but not measured (it fades out over the ramp
// duration) and y tracked; disable and enable while x is still fading: the
// resume fade and the disable fade are each applied once, so neither axis
// jumps.
TEST(Predictive, ReenableMidFadeAfterResumeHasNoJump)
{
    MatrixKin kin;
    Rig rig;
    rectify_config cfg = base_config(kin, RECTIFY_MODE_PREDICTIVE);
    cfg.ramp_out_duration_us = 2000000;
    ASSERT_TRUE(rig.init(cfg));
    double programmed[6] = {0, 0, 0, 0, 0, 0}, measured[6] = {0.003, 0.002, 0, 0, 0, 0};
    ASSERT_EQ(rectify_resume(&rig.ctl, programmed, measured, 1u << kAxis), RECTIFY_OK);
    Plant p;
    double x_prev = 0.003, x_worst = 0.0;
    const Trace tr = run(
        cfg, p, [&](double) { return 0.002; }, 8.0, rig,
        [&](Rig &r, double t) {
            if (t > 0.0) {
                x_worst = std::max(x_worst, std::fabs(r.out.correction[0] - x_prev));
                x_prev = r.out.correction[0];
            }
            if (std::fabs(t - 0.6) < 1e-9) {
                ASSERT_EQ(rectify_set_enabled(&r.ctl, 0), RECTIFY_OK);
            }
            if (std::fabs(t - 1.0) < 1e-9) {
                ASSERT_EQ(rectify_set_enabled(&r.ctl, 1), RECTIFY_OK);
            }
        });
    // Two overlapping smoothsteps over 2 s on 3 mm: at most 2 x 1.5 x 3 mm x 4 ms / 2 s per step.
    const double bound = 2 * 1.5 * 0.003 * kServoUs * 1e-6 / 2.0 * 1.05;
    EXPECT_LE(x_worst, bound) << "x jumped";
    EXPECT_LE(max_step_change(tr, 0.0, 8.0), bound) << "y jumped";
    EXPECT_LT(max_abs_after(tr, 7.5), 1e-6);
    EXPECT_EQ(rig.out.correction[0], 0.0) << "the uncorrected taken-over axis faded out";
}

// A kinematics fault with HOLD_COMMAND while the program moves: the
// correction in effect changes during the fault (the command is held, the
// program goes on); the history records it through the last good Jacobian,
// so no spurious excursion follows the fault.
TEST(Predictive, FaultWithHeldCommandKeepsTheHistoryTrue)
{
    MatrixKin kin;
    Rig rig;
    rectify_config cfg = base_config(kin, RECTIFY_MODE_PREDICTIVE);
    cfg.fault_policy = RECTIFY_FAULT_HOLD_COMMAND;
    ASSERT_TRUE(rig.init(cfg));
    // The program runs along y at 50 mm/s and swings 20 mm at 1 Hz (so a
    // history interpolated across the fault would be wrong); the seam is
    // 2 mm beside it.
    const double v = 0.05, d0 = 0.002;
    const int latency_ticks = 30;
    std::deque<std::pair<int, double>> queue; // delivery tick, x
    std::vector<int64_t> captures;
    double tool = 0.0, worst_after = 0.0;
    for (int k = 0; k < 1500; ++k) {
        const double t = k * kServoUs * 1e-6;
        const double prog = v * t + 0.02 * std::sin(2 * M_PI * t);
        if (k % 10 == 0) {
            queue.push_back({k + latency_ticks, prog + d0 - tool});
            captures.push_back(kT0 + k * kServoUs);
        }
        while (!queue.empty() && queue.front().first <= k) {
            double x[kDim] = {0, queue.front().second, 0, 0, 0, 0};
            const int64_t capture = captures.front();
            captures.erase(captures.begin());
            ASSERT_EQ(rig.measure_at(capture, x, 1u << kAxis), RECTIFY_OK);
            queue.pop_front();
        }
        kin.fail = (t >= 3.15 && t < 3.35) ? 1 : 0; // 200 ms around the swing's turn
        rectify_step_input in;
        std::memset(&in, 0, sizeof in);
        in.utime = kT0 + k * kServoUs;
        in.programmed[kAxis] = prog;
        in.has_measured = 1;
        in.measured[kAxis] = tool;
        ASSERT_EQ(rectify_step(&rig.ctl, &in, &rig.out), RECTIFY_OK);
        tool = rig.out.commanded[kAxis]; // a stiff robot
        if (t >= 3.6) {
            worst_after = std::max(worst_after, std::fabs(prog + d0 - tool));
        }
    }
    // After the fault the tool is back on the seam within the ramp's own
    // tracking error, with no excursion from a wrong history.
    std::printf("  after a 200 ms fault: worst |error| %.4f mm\n", worst_after * 1e3);
    EXPECT_LT(worst_after, 0.0003) << "excursion after the fault: " << worst_after * 1e3 << " mm";
}

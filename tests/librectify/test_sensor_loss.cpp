// Sensor silence (TRACKING -> STALE -> RAMP_OUT -> LOST and back). The
// kinematics callback failures are in test_kinematics_fault.cpp.
#include "rectify_test_support.h"

#include <algorithm>

using namespace rtest;

namespace
{

constexpr int64_t kServoUs = 4000;
constexpr int64_t kSensorUs = 40000;

struct SensorLoss : ::testing::Test {
    MatrixKin kin;
    rectify_config cfg;
    Rig rig;
    const double x[kDim] = {0.002, -0.001, 0.0015, 0.01, -0.02, 0.004};
    int64_t last_capture = 0;

    void SetUp() override
    {
        set_identity(kin, 6);
        cfg = open_config(6, matrix_jacobian, &kin);
        set_all(cfg.kp, 0.3);
        set_all(cfg.ki, 2.5);
        cfg.sensor_period_us = kSensorUs;
        cfg.servo_period_us = kServoUs;
        cfg.stale_timeout_us = 300000;
        cfg.ramp_out_after_us = 1000000;
        cfg.ramp_out_duration_us = 1000000;
    }

    // 1 s of tracking: a sample every 40 ms, a step every 4 ms; the last
    // sample is captured at the time of the next step, so that step sees age 0.
    void track()
    {
        ASSERT_TRUE(rig.init(cfg));
        for (int k = 0; k < 250; ++k) {
            if (k % 10 == 0) {
                ASSERT_EQ(rig.measure(x), RECTIFY_OK);
            }
            ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        }
        last_capture = rig.t + kServoUs;
        ASSERT_EQ(rig.measure_at(last_capture, x, RECTIFY_AXES_ALL), RECTIFY_OK);
        ASSERT_EQ(rig.step_at(last_capture), RECTIFY_OK);
        ASSERT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
        ASSERT_EQ(rig.out.sensor_age_us, 0);
    }
};

} // namespace

// After the last sample: TRACKING while age <= stale_timeout (the boundary
// itself included), then STALE with c and the integral exactly held, then
// RAMP_OUT with c following the C1 smoothstep fade - monotone, no step larger
// than 1.5 * dt / duration of c (the fade's steepest slope), no kink at either
// end - then LOST with c = 0. Catches: integrating without data, a linear
// (C0) or abrupt fade, wrong thresholds (< vs <=), a LOST that keeps c.
TEST_F(SensorLoss, StaleThenRampOutThenLost)
{
    track();
    const rectify_step_output at_last = rig.out;
    double c_prev[kDim], dc_prev[kDim];
    std::copy(at_last.task_correction, at_last.task_correction + kDim, c_prev);
    std::fill(dc_prev, dc_prev + kDim, 0.0);
    int seen[RECTIFY_STATE_COUNT_] = {};
    const double T = cfg.ramp_out_duration_us * 1e-6, dt = kServoUs * 1e-6;
    int lost_steps = 0;
    for (int64_t age = kServoUs; age <= 2200000; age += kServoUs) {
        ASSERT_EQ(rig.step_at(last_capture + age), RECTIFY_OK);
        const rectify_step_output &o = rig.out;
        ASSERT_EQ(o.sensor_age_us, age);
        ++seen[o.state];
        SCOPED_TRACE(::testing::Message() << "age " << age << " us, state " << rectify_state_name(o.state));
        if (age <= cfg.stale_timeout_us) {
            ASSERT_EQ(o.state, RECTIFY_STATE_TRACKING);
        } else if (age <= cfg.ramp_out_after_us) {
            ASSERT_EQ(o.state, RECTIFY_STATE_STALE);
        } else if (age < cfg.ramp_out_after_us + cfg.ramp_out_duration_us) {
            ASSERT_EQ(o.state, RECTIFY_STATE_RAMP_OUT);
        } else {
            ASSERT_EQ(o.state, RECTIFY_STATE_LOST);
        }
        for (int i = 0; i < kDim; ++i) {
            const double c0 = at_last.task_correction[i];
            const double c = o.task_correction[i];
            if (age <= cfg.ramp_out_after_us) {
                ASSERT_EQ(c, c0) << "axis " << i << ": c held exactly";
                ASSERT_EQ(o.integral[i], at_last.integral[i]) << "axis " << i << ": integral frozen";
                ASSERT_EQ(o.correction[i], at_last.correction[i]);
            } else if (o.state == RECTIFY_STATE_RAMP_OUT) {
                const double u = static_cast<double>(age - cfg.ramp_out_after_us) / cfg.ramp_out_duration_us;
                ASSERT_NEAR(c, c0 * smooth_fade(u), 1e-12 * std::fabs(c0)) << "axis " << i;
                ASSERT_LT(std::fabs(c), std::fabs(c_prev[i])) << "axis " << i << ": monotone";
                const double dc = c - c_prev[i];
                ASSERT_LE(std::fabs(dc), 1.5 * dt / T * std::fabs(c0) * (1 + 1e-9)) << "axis " << i;
                // C1: consecutive changes differ by at most 6 (dt/T)^2 |c0|.
                ASSERT_LE(std::fabs(dc - dc_prev[i]), 6.0 * (dt / T) * (dt / T) * std::fabs(c0) * (1 + 1e-9))
                    << "axis " << i << ": kink in the fade";
                dc_prev[i] = dc;
            } else {
                ASSERT_EQ(c, 0.0) << "axis " << i;
                ASSERT_EQ(o.correction[i], 0.0) << "axis " << i;
                if (lost_steps > 0) {
                    ASSERT_EQ(o.integral[i], 0.0) << "axis " << i << ": state reset after LOST";
                }
            }
            c_prev[i] = c;
        }
        if (o.state == RECTIFY_STATE_LOST) {
            ++lost_steps;
        }
    }
    EXPECT_EQ(seen[RECTIFY_STATE_TRACKING], 75); // ages 4 .. 300 ms
    EXPECT_EQ(seen[RECTIFY_STATE_STALE], 175);
    EXPECT_GT(seen[RECTIFY_STATE_RAMP_OUT], 240);
    EXPECT_GT(lost_steps, 40);
    // The last ramp step is within a hair of zero: the fade ends with zero
    // slope (from u = 1 - 2h to 1 - h the smoothstep moves 9h^2 - 14h^3).
    for (int i = 0; i < kDim; ++i) {
        EXPECT_LE(std::fabs(dc_prev[i]), 9.0 * (dt / T) * (dt / T) * std::fabs(at_last.task_correction[i]));
    }

    // Data again after LOST: the correction starts afresh, without a jump
    // beyond kp x + ki x dt, with dt = one sensor period (the gap is longer
    // than stale_timeout, so it must not be integrated as one huge interval).
    const double x2[kDim] = {0.001, 0.002, -0.001, 0.003, 0.004, -0.005};
    ASSERT_EQ(rig.measure(x2), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
    for (int i = 0; i < kDim; ++i) {
        const double expect = cfg.kp[i] * x2[i] + cfg.ki[i] * x2[i] * (kSensorUs * 1e-6);
        EXPECT_NEAR(rig.out.task_correction[i], expect, 1e-15) << "axis " << i;
    }
}

// New data during STALE: the integral resumes over one nominal sensor
// period, not over the 500 ms gap (which would add ki x 0.5 at once).
TEST_F(SensorLoss, DataDuringStaleIntegratesOneNominalPeriod)
{
    track();
    const rectify_step_output at_last = rig.out;
    ASSERT_EQ(rig.step_at(last_capture + 500000), RECTIFY_OK);
    ASSERT_EQ(rig.out.state, RECTIFY_STATE_STALE);
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
    for (int i = 0; i < kDim; ++i) {
        EXPECT_NEAR(rig.out.integral[i], at_last.integral[i] + cfg.ki[i] * x[i] * 0.040, 1e-15) << "axis " << i;
    }
}

// New data during RAMP_OUT: the faded correction is the new start. With the
// same error as before, the correction continues from the faded value plus
// one integration step; it neither snaps back to the unfaded value nor keeps
// fading.
TEST_F(SensorLoss, DataDuringRampOutResumesFromTheFadedValue)
{
    track();
    const rectify_step_output at_last = rig.out;
    ASSERT_EQ(rig.step_at(last_capture + 1500000), RECTIFY_OK);
    ASSERT_EQ(rig.out.state, RECTIFY_STATE_RAMP_OUT);
    const rectify_step_output faded = rig.out;
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    for (int k = 0; k < 5; ++k) {
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        EXPECT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
        for (int i = 0; i < kDim; ++i) {
            const double expect = faded.task_correction[i] + cfg.ki[i] * x[i] * 0.040;
            EXPECT_NEAR(rig.out.task_correction[i], expect, 1e-15) << "axis " << i << " k " << k;
            EXPECT_LT(std::fabs(rig.out.task_correction[i]), 0.6 * std::fabs(at_last.task_correction[i]));
        }
    }
}

// The same with a large kp on an axis with an envelope, where the P part of
// the correction alone exceeds the envelope (kp x = 0.008 > 0.005): the
// resumed correction must still be the faded one plus one integration step.
//
// LIBRARY BUG (reported): on resume absorb_scale() folds the fade into the
// integral (I' = s (kp x + I) - kp x, about 0.0016 - 0.008 = -0.0064 here),
// and the very next sample clamps the integral to the envelope (|I| <= 0.005),
// so c jumps to 0.0030 instead of 0.0016 + ki x dt = 0.0020.
TEST_F(SensorLoss, ResumeFromRampOutWithEnvelopeHasNoJump)
{
    set_all(cfg.kp, 2.0);
    cfg.task_limit[0] = 0.005;
    ASSERT_TRUE(rig.init(cfg));
    const double xs[kDim] = {0.004, 0, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(xs, RECTIFY_AXIS_X), RECTIFY_OK);
    last_capture = rig.t;
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    ASSERT_EQ(rig.out.task_correction[0], 0.005) << "kp x = 0.008 saturates the envelope";
    // Fade until c is at most 0.0016 (s <= 0.2) and use what the library reports.
    int64_t age = kServoUs;
    while (rig.out.task_correction[0] > 0.0016) {
        age += kServoUs;
        ASSERT_EQ(rig.step_at(last_capture + age), RECTIFY_OK);
        ASSERT_NE(rig.out.state, RECTIFY_STATE_LOST);
    }
    const double faded = rig.out.task_correction[0];
    ASSERT_EQ(rig.measure(xs, RECTIFY_AXIS_X), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const double expect = faded + cfg.ki[0] * xs[0] * 0.040;
    EXPECT_NEAR(rig.out.task_correction[0], expect, 1e-12)
        << "LIBRARY BUG: resuming from RAMP_OUT jumps by " << rig.out.task_correction[0] - expect
        << " beyond one integration step (integral clamped to the envelope after absorbing the fade)";
}

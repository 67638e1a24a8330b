// Gain changes and enable/disable without a jump in the correction.
#include "rectify_test_support.h"

#include <algorithm>

using namespace rtest;

namespace
{

constexpr int64_t kServoUs = 4000;
constexpr int64_t kSensorUs = 40000;

struct Bumpless : ::testing::Test {
    MatrixKin kin;
    rectify_config cfg;
    Rig rig;

    void SetUp() override
    {
        set_identity(kin, 6);
        cfg = open_config(6, matrix_jacobian, &kin);
        set_all(cfg.kp, 0.2);
        set_all(cfg.ki, 2.5);
        cfg.sensor_period_us = kSensorUs;
        cfg.servo_period_us = kServoUs;
    }

    // Tracks a varying error for `samples` sensor periods.
    void track(int samples, double phase = 0.0)
    {
        for (int k = 0; k < samples; ++k) {
            double x[kDim];
            for (int i = 0; i < kDim; ++i) {
                x[i] = 0.002 * std::sin(0.3 * k + i + phase) + 0.001 * (i - 2);
            }
            ASSERT_EQ(rig.measure(x), RECTIFY_OK);
            for (int s = 0; s < 10; ++s) {
                ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
            }
        }
    }
};

double max_abs_diff(const double *a, const double *b, int n)
{
    double m = 0.0;
    for (int i = 0; i < n; ++i) {
        m = std::max(m, std::fabs(a[i] - b[i]));
    }
    return m;
}

} // namespace

// set_gains while tracking: the correction right after equals the one right
// before (the integral absorbs the kp change), and the next sample continues
// with the new gains from there. Catches a set_gains that only swaps kp (a
// jump of dkp * x) or resets the integral.
TEST_F(Bumpless, GainChangeKeepsTheCorrection)
{
    ASSERT_TRUE(rig.init(cfg));
    track(20);
    const rectify_step_output before = rig.out;
    const double kp[kDim] = {0.9, -0.5, 0.0, 2.0, 0.3, -0.9};
    const double ki[kDim] = {5.0, 0.0, 10.0, 1.0, 2.5, 0.1};
    ASSERT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    for (int i = 0; i < kDim; ++i) {
        EXPECT_NEAR(rig.out.task_correction[i], before.task_correction[i], 1e-12 * 0.01) << "axis " << i;
        EXPECT_NEAR(rig.out.correction[i], before.correction[i], 1e-12 * 0.01) << "joint " << i;
    }
    // Next sample, 44 ms after the previous one:
    // c = c_before + kp' (x - x_old) + ki' x dt.
    const double x[kDim] = {0.001, -0.002, 0.003, 0.0005, -0.001, 0.002};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const double dt = (kSensorUs + kServoUs) * 1e-6;
    for (int i = 0; i < kDim; ++i) {
        const double expect = before.task_correction[i] + kp[i] * (x[i] - before.x_error[i]) + ki[i] * x[i] * dt;
        EXPECT_NEAR(rig.out.task_correction[i], expect, 1e-12 * 0.01) << "axis " << i;
    }
}

// Gain changes while the correction is held (STALE) or fading (RAMP_OUT) do
// not move it either.
TEST_F(Bumpless, GainChangeWhileStaleOrFading)
{
    ASSERT_TRUE(rig.init(cfg));
    track(20);
    const int64_t last_capture = rig.t - 10 * kServoUs;
    ASSERT_EQ(rig.step_at(last_capture + 500000), RECTIFY_OK);
    ASSERT_EQ(rig.out.state, RECTIFY_STATE_STALE);
    rectify_step_output before = rig.out;
    double kp[kDim] = {1.5, 1.5, 1.5, 1.5, 1.5, 1.5};
    double ki[kDim] = {7, 7, 7, 7, 7, 7};
    ASSERT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_LE(max_abs_diff(rig.out.task_correction, before.task_correction, kDim), 1e-14);

    ASSERT_EQ(rig.step_at(last_capture + 1400000), RECTIFY_OK);
    ASSERT_EQ(rig.out.state, RECTIFY_STATE_RAMP_OUT);
    before = rig.out;
    set_all(kp, -0.4);
    ASSERT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_OK);
    // Same step time is not allowed; compare with the fade one tick later.
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const double u0 = (1400000.0 - cfg.ramp_out_after_us) / cfg.ramp_out_duration_us;
    const double u1 = (1400000.0 + kServoUs - cfg.ramp_out_after_us) / cfg.ramp_out_duration_us;
    for (int i = 0; i < kDim; ++i) {
        EXPECT_NEAR(rig.out.task_correction[i], before.task_correction[i] * smooth_fade(u1) / smooth_fade(u0), 1e-14)
            << "axis " << i;
    }
}

// Bumpless through the next sample as well, when an envelope is configured:
// after set_gains raises kp so that kp' x exceeds the envelope, the next
// sample with the same error may change c only by ki' x dt.
//
// LIBRARY BUG (reported): set_gains makes the integral absorb the kp change
// (I' = I + (kp - kp') x = 0.004 - 0.01 = -0.006 here, beyond the 0.005
// envelope); the next sample clamps the integral to the envelope, so c jumps
// to 0.005 instead of 0.004 + ki' x dt = 0.00422.
TEST_F(Bumpless, GainChangeWithEnvelopeHasNoBumpAtTheNextSample)
{
    set_all(cfg.kp, 0.0);
    set_all(cfg.ki, 2.5);
    cfg.task_limit[0] = 0.005;
    ASSERT_TRUE(rig.init(cfg));
    const double x[kDim] = {0.01, 0, 0, 0, 0, 0};
    // Four samples of 0.01 at 2.5/s over 40 ms: I = 0.004 (below the envelope).
    for (int k = 0; k < 4; ++k) {
        ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_X), RECTIFY_OK);
        for (int s = 0; s < 10; ++s) {
            ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        }
    }
    ASSERT_NEAR(rig.out.task_correction[0], 0.004, 1e-15);
    const double before = rig.out.task_correction[0];
    double kp[kDim] = {1.0, 0, 0, 0, 0, 0};
    double ki[kDim] = {0.5, 2.5, 2.5, 2.5, 2.5, 2.5};
    ASSERT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_NEAR(rig.out.task_correction[0], before, 1e-15) << "bumpless at the switch";
    ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_X), RECTIFY_OK); // 44 ms after the previous sample
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const double expect = before + ki[0] * x[0] * 0.044;
    EXPECT_NEAR(rig.out.task_correction[0], expect, 1e-12)
        << "LIBRARY BUG: c jumps by " << rig.out.task_correction[0] - expect
        << " at the first sample after set_gains (integral clamped to the envelope after absorbing dkp x)";
}

// Disable: c fades out along the smoothstep over ramp_out_duration (state
// RAMP_OUT), then DISABLED with c = 0 and q_C = q; samples that arrive while
// disabled are accepted but do not move the correction. Catches: an abrupt
// disable, a fade that ignores the configured duration, integrating while
// disabled.
TEST_F(Bumpless, DisableFadesOutSmoothly)
{
    ASSERT_TRUE(rig.init(cfg));
    for (int j = 0; j < 6; ++j) {
        rig.q[j] = 0.2 * j;
    }
    track(20);
    const rectify_step_output c0 = rig.out;
    const int64_t t_off = rig.t;
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 0), RECTIFY_OK);
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 0), RECTIFY_OK) << "idempotent";
    const double T = cfg.ramp_out_duration_us * 1e-6, dt = kServoUs * 1e-6;
    double prev[kDim];
    std::copy(c0.task_correction, c0.task_correction + kDim, prev);
    bool disabled = false;
    for (int k = 1; k <= 300; ++k) {
        if (k % 10 == 0) {
            const double x[kDim] = {0.01, 0.01, 0.01, 0.01, 0.01, 0.01};
            ASSERT_EQ(rig.measure(x), RECTIFY_OK) << "samples are accepted while disabled";
        }
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        const double u = static_cast<double>(rig.t - t_off) / cfg.ramp_out_duration_us;
        if (u < 1.0) {
            ASSERT_EQ(rig.out.state, RECTIFY_STATE_RAMP_OUT) << "k=" << k;
        } else {
            ASSERT_EQ(rig.out.state, RECTIFY_STATE_DISABLED) << "k=" << k;
            disabled = true;
        }
        for (int i = 0; i < kDim; ++i) {
            ASSERT_NEAR(rig.out.task_correction[i], c0.task_correction[i] * smooth_fade(u),
                        1e-12 * std::fabs(c0.task_correction[i]))
                << "k=" << k << " axis " << i;
            ASSERT_LE(std::fabs(rig.out.task_correction[i] - prev[i]),
                      1.5 * dt / T * std::fabs(c0.task_correction[i]) * (1 + 1e-9));
            prev[i] = rig.out.task_correction[i];
            if (disabled) {
                ASSERT_EQ(rig.out.task_correction[i], 0.0);
                ASSERT_EQ(rig.out.commanded[i], rig.q[i]);
            }
        }
    }
    EXPECT_TRUE(disabled);
}

// Re-enable in the middle of the fade: the correction continues from the
// faded value (no jump back to the unfaded one, no further fading), and the
// next sample integrates from there.
TEST_F(Bumpless, ReenableMidFadeContinuesFromFadedValue)
{
    ASSERT_TRUE(rig.init(cfg));
    track(20);
    const rectify_step_output c0 = rig.out;
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 0), RECTIFY_OK);
    for (int k = 0; k < 100; ++k) { // 0.4 s of a 1 s fade
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    }
    ASSERT_EQ(rig.out.state, RECTIFY_STATE_RAMP_OUT);
    const rectify_step_output faded = rig.out;
    const double s = smooth_fade(0.4);
    for (int i = 0; i < kDim; ++i) {
        ASSERT_NEAR(faded.task_correction[i], s * c0.task_correction[i], 1e-12 * 0.01);
    }
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 1), RECTIFY_OK);
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 1), RECTIFY_OK) << "idempotent";
    for (int k = 0; k < 5; ++k) {
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        EXPECT_NE(rig.out.state, RECTIFY_STATE_RAMP_OUT);
        for (int i = 0; i < kDim; ++i) {
            EXPECT_NEAR(rig.out.task_correction[i], faded.task_correction[i], 1e-12 * 0.01) << "axis " << i;
        }
    }
    const double x[kDim] = {0.001, -0.002, 0.003, 0.0005, -0.001, 0.002};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
    // 40 + 400 + 20 ms = 460 ms since the last sample: past stale_timeout, so dt = one period.
    for (int i = 0; i < kDim; ++i) {
        const double expect =
            faded.task_correction[i] + cfg.kp[i] * (x[i] - c0.x_error[i]) + cfg.ki[i] * x[i] * (kSensorUs * 1e-6);
        EXPECT_NEAR(rig.out.task_correction[i], expect, 1e-12 * 0.01) << "axis " << i;
    }
}

// Disabled and faded out completely, then enabled: it starts from zero, and
// a disable/enable pair with no step in between changes nothing.
TEST_F(Bumpless, EnableAfterFullFadeStartsFromZero)
{
    ASSERT_TRUE(rig.init(cfg));
    track(10);
    const rectify_step_output c0 = rig.out;
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 0), RECTIFY_OK);
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 1), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_LE(max_abs_diff(rig.out.task_correction, c0.task_correction, kDim), 1e-15);

    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 0), RECTIFY_OK);
    for (int k = 0; k < 300; ++k) {
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    }
    ASSERT_EQ(rig.out.state, RECTIFY_STATE_DISABLED);
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 1), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    for (int i = 0; i < kDim; ++i) {
        EXPECT_EQ(rig.out.task_correction[i], 0.0);
    }
    const double x[kDim] = {0.001, -0.002, 0.003, 0.0005, -0.001, 0.002};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    for (int i = 0; i < kDim; ++i) {
        EXPECT_NEAR(rig.out.task_correction[i], cfg.kp[i] * x[i] + cfg.ki[i] * x[i] * 0.040, 1e-15);
    }
}

// RECTIFY_PROPORTIONAL_PULSE against HOLD: when the kp * x_E term acts.
//
// Identity kinematics (J = I), so the task correction is the joint
// correction. Sensor at 25 Hz, servo at 250 Hz: ten steps per sample.
#include "rectify_test_support.h"

#include <cmath>
#include <string>

using namespace rtest;

namespace
{

constexpr int64_t kServoUs = 4000;
constexpr int64_t kSensorUs = 40000;
constexpr double kKp = 0.2;
constexpr double kKi = 2.5; // 0.1 per sample at 25 Hz

rectify_config pulse_config(MatrixKin &kin, rectify_proportional mode, double kp = kKp)
{
    set_identity(kin, 6);
    rectify_config cfg = open_config(6, matrix_jacobian, &kin);
    cfg.proportional = mode;
    for (int i = 0; i < kDim; ++i) {
        cfg.kp[i] = kp;
        cfg.ki[i] = kKi;
    }
    cfg.sensor_period_us = kSensorUs;
    cfg.servo_period_us = kServoUs;
    return cfg;
}

} // namespace

TEST(Proportional, DefaultIsHold)
{
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    EXPECT_EQ(cfg.proportional, RECTIFY_PROPORTIONAL_HOLD);
}

// HOLD keeps kp * x in every step until the next sample; PULSE applies it on
// the first step after the sample only, then leaves the integral alone.
TEST(Proportional, PulseActsOnOneStepHoldOnAll)
{
    const double x[kDim] = {0.001, -0.002, 0.0005, 0.01, -0.004, 0.002};
    for (const rectify_proportional mode : {RECTIFY_PROPORTIONAL_HOLD, RECTIFY_PROPORTIONAL_PULSE}) {
        SCOPED_TRACE(mode == RECTIFY_PROPORTIONAL_HOLD ? "HOLD" : "PULSE");
        MatrixKin kin;
        Rig rig;
        ASSERT_TRUE(rig.init(pulse_config(kin, mode)));
        for (int sample = 0; sample < 3; ++sample) {
            ASSERT_EQ(rig.measure(x), RECTIFY_OK);
            for (int s = 0; s < 10; ++s) {
                ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
                for (int i = 0; i < kDim; ++i) {
                    // The integral over the first sample uses one nominal period.
                    const double integral = kKi * x[i] * (sample + 1) * kSensorUs * 1e-6;
                    const bool p_on = mode == RECTIFY_PROPORTIONAL_HOLD || s == 0;
                    EXPECT_NEAR(rig.out.integral[i], integral, 1e-15);
                    EXPECT_NEAR(rig.out.task_correction[i], integral + (p_on ? kKp * x[i] : 0.0), 1e-15)
                        << "sample " << sample << " step " << s << " axis " << i;
                    EXPECT_EQ(rig.out.x_error[i], x[i]) << "x_E is reported in both modes";
                }
            }
        }
    }
}

// A gain change between samples: in PULSE the kp term is not in effect then,
// so nothing moves, and the next sample's pulse uses the new kp.
TEST(Proportional, PulseGainChangeBetweenSamplesIsBumpless)
{
    MatrixKin kin;
    Rig rig;
    ASSERT_TRUE(rig.init(pulse_config(kin, RECTIFY_PROPORTIONAL_PULSE)));
    const double x[kDim] = {0.001, 0.001, 0.001, 0.001, 0.001, 0.001};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const double held = rig.out.task_correction[0];
    double kp[kDim], ki[kDim];
    for (int i = 0; i < kDim; ++i) {
        kp[i] = -0.5;
        ki[i] = kKi;
    }
    ASSERT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.task_correction[0], held) << "no bump from a gain change";
    rig.measure_at(rig.t + 28000, x, RECTIFY_AXES_ALL);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_NEAR(rig.out.task_correction[0], held + kKi * 0.001 * 0.040 - 0.5 * 0.001, 1e-15);
}

// A gain change while a pulse is due: the pulse uses the new kp (it is
// transient anyway), and the held correction after it is exactly what it
// would have been without the change: no lasting offset.
TEST(Proportional, PulseGainChangeWithPulseDueLeavesNoOffset)
{
    MatrixKin kin;
    Rig a, b;
    ASSERT_TRUE(a.init(pulse_config(kin, RECTIFY_PROPORTIONAL_PULSE)));
    ASSERT_TRUE(b.init(pulse_config(kin, RECTIFY_PROPORTIONAL_PULSE)));
    const double x[kDim] = {0.002, 0, 0, 0, 0, 0};
    ASSERT_EQ(a.measure(x), RECTIFY_OK);
    ASSERT_EQ(b.measure(x), RECTIFY_OK);
    double kp[kDim] = {0.6, 0, 0, 0, 0, 0}, ki[kDim];
    for (int i = 0; i < kDim; ++i)
        ki[i] = kKi;
    kp[1] = kp[2] = kp[3] = kp[4] = kp[5] = kKp;
    ASSERT_EQ(rectify_set_gains(&b.ctl, kp, ki), RECTIFY_OK);
    ASSERT_EQ(a.step(kServoUs), RECTIFY_OK);
    ASSERT_EQ(b.step(kServoUs), RECTIFY_OK);
    EXPECT_NEAR(a.out.task_correction[0], a.out.integral[0] + kKp * 0.002, 1e-18);
    EXPECT_NEAR(b.out.task_correction[0], b.out.integral[0] + 0.6 * 0.002, 1e-18) << "the pulse uses the new kp";
    ASSERT_EQ(a.step(kServoUs), RECTIFY_OK);
    ASSERT_EQ(b.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(a.out.task_correction[0], b.out.task_correction[0]) << "no lasting offset";
    EXPECT_EQ(a.out.integral[0], b.out.integral[0]);
}

// The decay on a plant that follows the command through a first-order lag
// (time constant lag_s; 0 = at once), sensed every tenth step. The slow
// mode's time constant comes from the sampled errors 10..40 (log-linear),
// past the fast modes. Per-sample loop without lag, HOLD:
//     x[k+1] = (1 - kp - ki T) x[k] + kp x[k-1],
// slow root 0.918 (tau 0.47 s) at kp = 0.2 and 0.870 (0.29 s) at kp = -0.2.
// PULSE: the kp step is over before the next sample, so without lag the
// samples do not see it at all, and with a lag only a tenth of it.
struct Decay {
    std::vector<double> samples;
    double tau_s;
};

Decay decay(rectify_proportional mode, double kp, double lag_s)
{
    const double c0 = 0.004;
    MatrixKin kin;
    Rig rig;
    EXPECT_TRUE(rig.init(pulse_config(kin, mode, kp)));
    const double a = lag_s > 0 ? std::exp(-kServoUs * 1e-6 / lag_s) : 0.0;
    double position = 0.0; // the correction the plant has reached
    Decay d;
    for (int k = 0; k < 410; ++k) {
        if (k % 10 == 0) {
            const double x[kDim] = {c0 - position, 0, 0, 0, 0, 0};
            d.samples.push_back(x[0]);
            EXPECT_EQ(rig.measure(x, RECTIFY_AXIS_X), RECTIFY_OK);
        }
        EXPECT_EQ(rig.step(kServoUs), RECTIFY_OK);
        position = a * position + (1.0 - a) * rig.out.correction[0];
    }
    d.tau_s = 30 * kSensorUs * 1e-6 / std::log(d.samples[10] / d.samples[40]);
    return d;
}

TEST(Proportional, PulseMakesKpNearlyIrrelevantToTheDecay)
{
    // Without lag: HOLD follows the per-sample recursion, PULSE ignores kp.
    EXPECT_NEAR(decay(RECTIFY_PROPORTIONAL_HOLD, 0.2, 0.0).tau_s, -0.04 / std::log((0.7 + std::sqrt(1.29)) / 2), 1e-3);
    EXPECT_NEAR(decay(RECTIFY_PROPORTIONAL_HOLD, -0.2, 0.0).tau_s, -0.04 / std::log((1.1 + std::sqrt(0.41)) / 2), 1e-3);
    const Decay zero = decay(RECTIFY_PROPORTIONAL_PULSE, 0.0, 0.0);
    EXPECT_EQ(zero.samples, decay(RECTIFY_PROPORTIONAL_HOLD, 0.0, 0.0).samples) << "kp = 0: the modes agree";
    for (const double kp : {-0.2, 0.2, 0.9}) {
        EXPECT_EQ(decay(RECTIFY_PROPORTIONAL_PULSE, kp, 0.0).samples, zero.samples)
            << "kp " << kp << ": a lag-free plant's samples never see the pulse";
    }
    // With a 40 ms lag (the paper's rig, docs/method.md section 6) PULSE moves tau
    // by a few per cent; HOLD by tens.
    const double lag = 0.04;
    const double hold_neg = decay(RECTIFY_PROPORTIONAL_HOLD, -0.2, lag).tau_s;
    const double hold_pos = decay(RECTIFY_PROPORTIONAL_HOLD, 0.2, lag).tau_s;
    const double pulse_neg = decay(RECTIFY_PROPORTIONAL_PULSE, -0.2, lag).tau_s;
    const double pulse_zero = decay(RECTIFY_PROPORTIONAL_PULSE, 0.0, lag).tau_s;
    const double pulse_pos = decay(RECTIFY_PROPORTIONAL_PULSE, 0.2, lag).tau_s;
    std::printf("  tau with a 40 ms lag, s: HOLD kp -0.2 %.3f, +0.2 %.3f; PULSE -0.2 %.3f, 0 %.3f, +0.2 %.3f\n",
                hold_neg, hold_pos, pulse_neg, pulse_zero, pulse_pos);
    EXPECT_LT(hold_neg / hold_pos, 0.75);
    EXPECT_NEAR(pulse_neg / pulse_zero, 1.0, 0.05);
    EXPECT_NEAR(pulse_pos / pulse_zero, 1.0, 0.05);
}

namespace
{

// Ten steps per sample with a constant x on axis 0; returns the output of the
// last (pulse-free) step of the last sample.
rectify_step_output hold_x(Rig &rig, double x0, int samples)
{
    const double x[kDim] = {x0, 0, 0, 0, 0, 0};
    for (int k = 0; k < samples; ++k) {
        EXPECT_EQ(rig.measure(x, RECTIFY_AXIS_X), RECTIFY_OK);
        for (int s = 0; s < 10; ++s) {
            EXPECT_EQ(rig.step(kServoUs), RECTIFY_OK);
        }
    }
    return rig.out;
}

} // namespace

// The envelope bounds the correction held between samples, in both modes and
// for either sign of kp: a persistent error drives it to the envelope, not
// short of it (kp > 0) nor the integral past it (kp < 0). The pulse on top is
// clamped by the step, so no step exceeds the envelope.
TEST(Proportional, PulseHeldCorrectionReachesTheEnvelopeExactly)
{
    for (const double kp : {0.2, -0.2}) {
        for (const rectify_proportional mode : {RECTIFY_PROPORTIONAL_HOLD, RECTIFY_PROPORTIONAL_PULSE}) {
            SCOPED_TRACE(std::string(mode == RECTIFY_PROPORTIONAL_HOLD ? "HOLD" : "PULSE") + " kp " +
                         std::to_string(kp));
            MatrixKin kin;
            rectify_config cfg = pulse_config(kin, mode, kp);
            cfg.task_limit[0] = 0.020;
            Rig rig;
            ASSERT_TRUE(rig.init(cfg));
            const double x0 = 0.010;
            const rectify_step_output out = hold_x(rig, x0, 100);
            EXPECT_NEAR(out.task_correction[0], 0.020, 1e-12) << "the held correction sits on the envelope";
            EXPECT_NE(out.limits & RECTIFY_LIMIT_TASK_ENVELOPE, 0u);
            const double held_p = mode == RECTIFY_PROPORTIONAL_HOLD ? kp * x0 : 0.0;
            EXPECT_LE(std::fabs(out.integral[0]), 0.020 + std::fabs(held_p) + 1e-12);
            EXPECT_NEAR(out.integral[0] + held_p, 0.020, 1e-12) << "no windup beyond the envelope";
        }
    }
}

// While a joint position limit holds the command back, the integral must not
// wind up in PULSE either, even when kp < 0 makes kp x + I smaller than I
// (the held correction is what counts, not the transient pulse).
TEST(Proportional, PulseIntegralDoesNotWindUpAtAJointLimit)
{
    double integral[2];
    int idx = 0;
    for (const rectify_proportional mode : {RECTIFY_PROPORTIONAL_HOLD, RECTIFY_PROPORTIONAL_PULSE}) {
        MatrixKin kin;
        rectify_config cfg = pulse_config(kin, mode, -0.2);
        cfg.joint_upper_rad[0] = 0.005;
        Rig rig;
        ASSERT_TRUE(rig.init(cfg));
        const rectify_step_output out = hold_x(rig, 0.010, 50);
        EXPECT_EQ(out.commanded[0], 0.005);
        integral[idx++] = out.integral[0];
    }
    // At most one increment (ki x dt = 0.001) past the limit, as in HOLD.
    EXPECT_LE(integral[1], 0.006 + 1e-12) << "PULSE integral wound up to " << integral[1];
    EXPECT_NEAR(integral[1], integral[0], 0.003) << "both modes stop near the limit";
}

// A kinematics fault holds the last pulse-free correction (HOLD_CORRECTION),
// and a pulse due on a faulted step is dropped (it was one tick's kick).
TEST(Proportional, PulseAndKinematicsFaults)
{
    MatrixKin kin;
    rectify_config cfg = pulse_config(kin, RECTIFY_PROPORTIONAL_PULSE, 0.5);
    cfg.fault_policy = RECTIFY_FAULT_HOLD_CORRECTION;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const rectify_step_output before = hold_x(rig, 0.002, 3);
    const double held = before.task_correction[0];

    // Fault on the step after a pulse: the pulse is not held.
    const double x[kDim] = {0.002, 0, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_X), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const double pulse_step = rig.out.correction[0];
    EXPECT_NEAR(pulse_step, held + kKi * 0.002 * 0.04 + 0.5 * 0.002, 1e-15);
    kin.fail = 1;
    for (int s = 0; s < 5; ++s) {
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        EXPECT_EQ(rig.out.state, RECTIFY_STATE_KINEMATICS_FAULT);
        EXPECT_EQ(rig.out.correction[0], held) << "the last pulse-free correction, not the pulse";
    }

    // A sample arrives during the fault: its pulse is dropped, its integral kept.
    ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_X), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_KINEMATICS_FAULT);
    EXPECT_EQ(rig.out.correction[0], held);
    kin.fail = 0;
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
    EXPECT_EQ(rig.out.task_correction[0], rig.out.integral[0]) << "no late pulse";
    // Integrated over 40 ms (since the sample before) and 24 ms (six steps).
    EXPECT_NEAR(rig.out.integral[0], held + kKi * 0.002 * (0.040 + 0.024), 1e-15);
}

// A sample accepted while disabled arms no pulse; two samples before one step
// give one pulse, of the latest.
TEST(Proportional, PulseWhileDisabledAndTwoSamplesPerStep)
{
    MatrixKin kin;
    rectify_config cfg = pulse_config(kin, RECTIFY_PROPORTIONAL_PULSE, 0.5);
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    hold_x(rig, 0.002, 2);
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 0), RECTIFY_OK);
    const double x[kDim] = {0.004, 0, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_X), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const double fading = rig.out.task_correction[0];
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_LE(rig.out.task_correction[0], fading) << "only the fade acts: no pulse while disabled";
    ASSERT_EQ(rectify_set_enabled(&rig.ctl, 1), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const double integral = rig.out.integral[0];

    const double x1[kDim] = {0.001, 0, 0, 0, 0, 0}, x2[kDim] = {0.003, 0, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure_at(rig.t + 1000, x1, RECTIFY_AXIS_X), RECTIFY_OK);
    ASSERT_EQ(rig.measure_at(rig.t + 2000, x2, RECTIFY_AXIS_X), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_GT(rig.out.integral[0], integral);
    EXPECT_NEAR(rig.out.task_correction[0], rig.out.integral[0] + 0.5 * 0.003, 1e-15);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.task_correction[0], rig.out.integral[0]);
}

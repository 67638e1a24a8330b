// Sensor silence (TRACKING -> STALE -> RAMP_OUT -> LOST and back) and
// kinematics callback failures.
#include "rectify_test_support.h"

#include <algorithm>

using namespace rtest;

namespace {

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
        << "LIBRARY BUG: resuming from RAMP_OUT jumps by "
        << rig.out.task_correction[0] - expect
        << " beyond one integration step (integral clamped to the envelope after absorbing the fade)";
}

// ------------------------------------------------------------ kinematics faults

namespace {

struct Fault : ::testing::TestWithParam<rectify_fault_policy> {
    MatrixKin kin;
    rectify_config cfg;
    Rig rig;
    const double x[kDim] = {0.002, -0.001, 0.0015, 0.01, -0.02, 0.004};

    void start()
    {
        set_identity(kin, 6);
        cfg = open_config(6, matrix_jacobian, &kin);
        set_all(cfg.kp, 0.3);
        set_all(cfg.ki, 2.5);
        cfg.fault_policy = GetParam();
        ASSERT_TRUE(rig.init(cfg));
        for (int j = 0; j < 6; ++j) {
            rig.q[j] = 0.1 * j;
        }
        for (int k = 0; k < 5; ++k) {
            ASSERT_EQ(rig.measure(x), RECTIFY_OK);
            ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        }
        ASSERT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
    }
};

} // namespace

// A failing Jacobian callback (returns non-zero, or "succeeds" with a NaN):
// state KINEMATICS_FAULT, counted, and the command is q + the last good dq
// (HOLD_CORRECTION: the path goes on) or the last command (HOLD_COMMAND: the
// arm stops) while the programmed joints move. When the callback works again
// the controller tracks again from where it was.
TEST_P(Fault, CallbackFailureHoldsAndRecovers)
{
    start();
    for (int variant = 0; variant < 2; ++variant) {
        SCOPED_TRACE(variant == 0 ? "callback returns failure" : "callback writes NaN");
        const rectify_step_output good = rig.out;
        kin.fail = variant == 0;
        kin.nan = variant == 1;
        const uint32_t faults = rectify_get_stats(&rig.ctl)->kinematics_faults;
        for (int k = 0; k < 3; ++k) {
            for (int j = 0; j < 6; ++j) {
                rig.q[j] += 0.01;
            }
            ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK) << "a kinematics fault is a state, not an error";
            EXPECT_EQ(rig.out.state, RECTIFY_STATE_KINEMATICS_FAULT);
            for (int j = 0; j < 6; ++j) {
                const double expect = GetParam() == RECTIFY_FAULT_HOLD_COMMAND
                                          ? good.commanded[j]
                                          : rig.q[j] + good.correction[j];
                EXPECT_DOUBLE_EQ(rig.out.commanded[j], expect) << "joint " << j;
                EXPECT_NEAR(rig.out.correction[j], rig.out.commanded[j] - rig.q[j], 1e-15);
                ASSERT_TRUE(std::isfinite(rig.out.commanded[j]));
            }
        }
        EXPECT_EQ(rectify_get_stats(&rig.ctl)->kinematics_faults, faults + 3);
        kin.fail = 0;
        kin.nan = 0;
        ASSERT_EQ(rig.measure(x), RECTIFY_OK);
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        EXPECT_EQ(rig.out.state, RECTIFY_STATE_TRACKING) << "recovers when the callback works";
        for (int j = 0; j < 6; ++j) {
            EXPECT_DOUBLE_EQ(rig.out.commanded[j], rig.q[j] + rig.out.task_correction[j]);
        }
    }
}

// A fault on the very first step has no good command to hold: q_C = q.
TEST_P(Fault, FaultOnFirstStepCommandsProgrammed)
{
    set_identity(kin, 6);
    cfg = open_config(6, matrix_jacobian, &kin);
    cfg.fault_policy = GetParam();
    ASSERT_TRUE(rig.init(cfg));
    kin.fail = 1;
    for (int j = 0; j < 6; ++j) {
        rig.q[j] = 0.3 - 0.1 * j;
    }
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_KINEMATICS_FAULT);
    for (int j = 0; j < 6; ++j) {
        EXPECT_EQ(rig.out.commanded[j], rig.q[j]);
        EXPECT_EQ(rig.out.correction[j], 0.0);
    }
}

INSTANTIATE_TEST_SUITE_P(Policies, Fault,
                         ::testing::Values(RECTIFY_FAULT_HOLD_CORRECTION, RECTIFY_FAULT_HOLD_COMMAND),
                         [](const ::testing::TestParamInfo<rectify_fault_policy> &p) {
                             return p.param == RECTIFY_FAULT_HOLD_COMMAND ? std::string("HoldCommand")
                                                                          : std::string("HoldCorrection");
                         });

// During a fault the command is still clipped to the joint position limits;
// a clip shapes the command, so it must be reported like any other step.
//
// LIBRARY BUG (reported, minor): the fault path clamps
// programmed + last dq into the limits but reports neither
// RECTIFY_LIMIT_JOINT_POSITION nor the clipped joint bit.
TEST(FaultFlags, PositionClipDuringFaultIsReported)
{
    MatrixKin kin;
    set_identity(kin, 6);
    rectify_config cfg = open_config(6, matrix_jacobian, &kin);
    set_all(cfg.kp, 1.0);
    set_all(cfg.ki, 0.0);
    cfg.fault_policy = RECTIFY_FAULT_HOLD_CORRECTION;
    cfg.joint_upper_rad[0] = 0.5;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double x[kDim] = {0.002, -0.001, 0.0015, 0.01, -0.02, 0.004};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    ASSERT_EQ(rig.out.limits & RECTIFY_LIMIT_JOINT_POSITION, 0u);
    kin.fail = 1;
    rig.q[0] = 0.499; // q + last dq = 0.501 > upper
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    ASSERT_EQ(rig.out.state, RECTIFY_STATE_KINEMATICS_FAULT);
    EXPECT_EQ(rig.out.commanded[0], 0.5) << "clipped into the position limit";
    EXPECT_NE(rig.out.position_limited_joints & 0x1u, 0u)
        << "LIBRARY BUG: clip during KINEMATICS_FAULT not reported in position_limited_joints";
    EXPECT_NE(rig.out.limits & RECTIFY_LIMIT_JOINT_POSITION, 0u)
        << "LIBRARY BUG: clip during KINEMATICS_FAULT not reported in limits";
}


// HOLD_COMMAND stops the arm while the program moves on. When the Jacobian
// works again the command does not jump back onto the program: it returns
// at the joint correction rate limit (from within the correction bound).
TEST(FaultRecovery, HeldCommandReturnsAtTheRateLimit)
{
    MatrixKin kin;
    set_identity(kin, 6);
    rectify_config cfg = open_config(6, matrix_jacobian, &kin);
    set_all(cfg.ki, 2.5);
    cfg.fault_policy = RECTIFY_FAULT_HOLD_COMMAND;
    for (int j = 0; j < 6; ++j) {
        cfg.joint_rate_rad_s[j] = 0.5;
        cfg.joint_bound_rad[j] = 0.35;
    }
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double x[kDim] = {0.001, 0, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const double held = rig.out.commanded[0];
    kin.fail = 1;
    for (int k = 0; k < 50; ++k) { // 200 ms while the program moves 0.05 rad
        rig.q[0] += 0.001;
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        ASSERT_EQ(rig.out.commanded[0], held) << "the arm stops";
    }
    kin.fail = 0;
    const double allowed = 0.5 * kServoUs * 1e-6;
    double previous = rig.out.correction[0];
    int steps_back = 0;
    for (int k = 0; k < 100; ++k) {
        rig.q[0] += 0.001;
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        EXPECT_LE(std::fabs(rig.out.correction[0] - previous), allowed * (1 + 1e-12)) << "step " << k;
        previous = rig.out.correction[0];
        if (std::fabs(rig.out.correction[0] - rig.out.task_correction[0]) > 1e-12) {
            ++steps_back;
        }
    }
    EXPECT_GT(steps_back, 20) << "the return took several steps (0.05 rad at 2 mrad per step)";
    EXPECT_NEAR(rig.out.correction[0], rig.out.task_correction[0], 1e-12) << "and it got back";
}

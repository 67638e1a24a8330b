// rectify_resume: a controller restarted mid-run takes over the correction
// the robot is holding, so its first commands do not jump.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "rectify/rectify.h"
#include "rectify_test_peek.h"

namespace
{

// J = diag(1, 2, 1, 1, 1, 1): dq = J^-1 c differs from c, so the mapping is checked.
int scaled_jacobian(void *, const double *, int n, double *jac)
{
    for (int j = 0; j < n; ++j)
        for (int r = 0; r < 6; ++r)
            jac[j * 6 + r] = r == j ? (r == 1 ? 2.0 : 1.0) : 0.0;
    return 0;
}
int failing_jacobian(void *, const double *, int, double *)
{
    return -1;
}

rectify_config config()
{
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    cfg.jacobian = scaled_jacobian;
    return cfg;
}

} // namespace

TEST(Resume, FirstCommandContinuesFromTheHeldJoints)
{
    rectify_config cfg = config();
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    const double programmed[6] = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6};
    double measured[6];
    std::memcpy(measured, programmed, sizeof measured);
    measured[1] += 0.002; // the old controller's correction: c_y = 2 * 0.002
    ASSERT_EQ(rectify_resume(&ctl, programmed, measured, RECTIFY_AXIS_Y | RECTIFY_AXIS_Z), RECTIFY_OK);
    rectify_step_input in{};
    rectify_step_output out{};
    in.utime = 1000000;
    std::memcpy(in.programmed, programmed, sizeof programmed);
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    for (int j = 0; j < 6; ++j)
        EXPECT_NEAR(out.commanded[j], measured[j], 1e-15) << j;
    EXPECT_NEAR(out.task_correction[1], 0.004, 1e-15);
    EXPECT_EQ(out.state, RECTIFY_STATE_WAITING);

    // New data integrates on top of the taken-over correction.
    rectify_measurement m{};
    m.capture_utime = in.utime;
    m.valid_mask = RECTIFY_AXIS_Y;
    m.x_error[1] = 0.001;
    ASSERT_EQ(rectify_submit_measurement(&ctl, &m), RECTIFY_OK);
    in.utime += 4000;
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    EXPECT_NEAR(out.task_correction[1], 0.004 + cfg.ki[1] * 0.001 * 0.04, 1e-12);
}

TEST(Resume, WithoutResumeTheSameTakeoverWouldJump)
{
    // The contrast that makes the test above meaningful: a fresh controller
    // commands the programmed joints, 0.002 rad away from where the robot is.
    rectify_config cfg = config();
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    rectify_step_input in{};
    rectify_step_output out{};
    in.utime = 1000000;
    in.programmed[1] = 0.2;
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    EXPECT_EQ(out.commanded[1], 0.2);
}

TEST(Resume, RefusedAfterTheFirstStepAndOnBadInput)
{
    rectify_config cfg = config();
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    const double q[6] = {0, 0, 0, 0, 0, 0};
    double bad[6] = {0, NAN, 0, 0, 0, 0};
    rectify_controller before = ctl;
    EXPECT_EQ(rectify_resume(&ctl, q, bad, RECTIFY_AXES_ALL), RECTIFY_E_STEP_NONFINITE);
    EXPECT_EQ(rectify_resume(&ctl, q, q, 0x40u), RECTIFY_E_MEAS_MASK);
    EXPECT_EQ(rectify_resume(nullptr, q, q, 0), RECTIFY_E_NULL_ARGUMENT);
    peek(before).stats = peek(ctl).stats;
    EXPECT_EQ(std::memcmp(&before, &ctl, sizeof ctl), 0) << "a refused resume changed the state";

    rectify_step_input in{};
    rectify_step_output out{};
    in.utime = 4000;
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    EXPECT_EQ(rectify_resume(&ctl, q, q, RECTIFY_AXES_ALL), RECTIFY_E_RESUME_AFTER_START);

    cfg.jacobian = failing_jacobian;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    EXPECT_EQ(rectify_resume(&ctl, q, q, RECTIFY_AXES_ALL), RECTIFY_E_RESUME_KINEMATICS);
}

TEST(Resume, TakenOverCorrectionRespectsTheEnvelope)
{
    rectify_config cfg = config();
    cfg.task_limit[1] = 0.001;
    // The rate limit is what this is about; the per-step motion bound (tighter
    // by default) has tests of its own (test_motion_safety.cpp).
    for (int j = 0; j < 6; ++j)
        cfg.max_step_rad[j] = INFINITY;
    cfg.max_step_linear_m = cfg.max_step_angular_rad = INFINITY;
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    const double q[6] = {0, 0, 0, 0, 0, 0};
    const double held[6] = {0, 0.01, 0, 0, 0, 0}; // c_y = 0.02, far past the envelope
    ASSERT_EQ(rectify_resume(&ctl, q, held, RECTIFY_AXIS_Y), RECTIFY_OK);
    rectify_step_input in{};
    rectify_step_output out{};
    in.utime = 4000;
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    EXPECT_EQ(out.task_correction[1], 0.001);
    EXPECT_NE(out.limits & RECTIFY_LIMIT_TASK_ENVELOPE, 0u);
    // ... and the command leaves the held joints toward it at the rate limit, not in a jump.
    EXPECT_NEAR(std::fabs(out.commanded[1] - held[1]), cfg.joint_rate_rad_s[1] * 0.004, 1e-12);
}

// The program moved on while no command was applied: the robot holds a
// correction along the path (x), which no measurement will correct. It must
// fade out smoothly over ramp_out_duration_us, not snap back at the joint
// rate limit; the measured axis (y) is held meanwhile.
TEST(Resume, UncorrectedAxesFadeOutSmoothly)
{
    rectify_config cfg = config();
    cfg.ramp_out_duration_us = 1000000;
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    const double q[6] = {0, 0, 0, 0, 0, 0};
    const double held[6] = {-0.007, 0.001, 0, 0, 0, 0}; // 7 mm behind along x; c_y = 2 mm
    ASSERT_EQ(rectify_resume(&ctl, q, held, RECTIFY_AXIS_Y | RECTIFY_AXIS_Z), RECTIFY_OK);
    rectify_step_input in{};
    rectify_step_output out{};
    double prev_x = -0.007, prev_step = 0.0, max_step = 0.0;
    for (int k = 0; k < 300; ++k) {
        in.utime = 4000 * (k + 1);
        ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
        const double x = out.correction[0];
        if (k == 0) {
            EXPECT_NEAR(x, -0.007, 1e-12) << "the first command continues from the held joints";
        }
        EXPECT_GE(x, prev_x - 1e-15) << "monotone fade, tick " << k;
        const double step = x - prev_x;
        if (k > 0) { // smoothstep: second difference at most 6 c0 / N^2, N = 250 ticks
            EXPECT_LE(std::fabs(step - prev_step), 6.0 * 0.007 * 1.6e-5 + 1e-15) << "C1, tick " << k;
        }
        max_step = std::max(max_step, std::fabs(step));
        prev_step = step;
        prev_x = x;
        EXPECT_NEAR(out.task_correction[1], 0.002, 1e-15) << "the measured axis is held";
    }
    EXPECT_EQ(out.correction[0], 0.0) << "faded out after ramp_out_duration_us";
    // Steepest slope of the smoothstep: 1.5 x 7 mm / 250 ticks, far below the rate limit (2 mrad a tick).
    EXPECT_LE(max_step, 1.5 * 0.007 / 250.0 * 1.001);
    EXPECT_EQ(peek(ctl).resume_axes, 0u);
}

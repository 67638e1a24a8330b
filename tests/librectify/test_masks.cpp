// Per-sample valid masks and the configured task axes.
#include "rectify_test_support.h"

using namespace rtest;

namespace
{

rectify_config pi_config(int n, rectify_jacobian_fn fn, void *user)
{
    rectify_config cfg = open_config(n, fn, user);
    set_all(cfg.kp, 0.3);
    set_all(cfg.ki, 2.5);
    return cfg;
}

} // namespace

// An axis that was never measured gets exactly zero correction, even when
// the sample carries garbage (NaN, Inf, 1e300) on it: invalid axes are
// ignored. Catches: integrating all axes, validating invalid axes.
TEST(Masks, NeverMeasuredAxisHasZeroCorrection)
{
    MatrixKin kin;
    set_identity(kin, 6);
    Rig rig;
    ASSERT_TRUE(rig.init(pi_config(6, matrix_jacobian, &kin)));
    const double x[kDim] = {0.002, std::nan(""), INFINITY, 1e300, -INFINITY, 0.01};
    const uint32_t mask = RECTIFY_AXIS_X | RECTIFY_AXIS_RZ;
    for (int k = 0; k < 10; ++k) {
        ASSERT_EQ(rig.measure(x, mask), RECTIFY_OK);
        ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    }
    for (int i = 1; i < 5; ++i) {
        EXPECT_EQ(rig.out.task_correction[i], 0.0) << "axis " << i;
        EXPECT_EQ(rig.out.correction[i], 0.0) << "joint " << i;
        EXPECT_EQ(rig.out.integral[i], 0.0) << "axis " << i;
        EXPECT_EQ(rig.out.x_error[i], 0.0) << "axis " << i;
    }
    EXPECT_GT(rig.out.task_correction[0], 0.0);
    EXPECT_GT(rig.out.task_correction[5], 0.0);
}

// "Held, not freed": an unmeasured task axis is solved for with c = 0, so the
// correction does not move the tool along it. With the planar arm and only x
// measured, J dq has zero y component. Dropping the unmeasured row instead
// would give the minimum-norm solution of the x row alone, which moves y.
TEST(Masks, UnmeasuredTaskAxisIsHeldNotFreed)
{
    Planar2 arm;
    rectify_config cfg = pi_config(2, planar2_callback, &arm);
    cfg.task_axes = RECTIFY_AXIS_X | RECTIFY_AXIS_Y;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    rig.q[0] = 0.3;
    rig.q[1] = 1.1;
    const double x[kDim] = {0.003, 0, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_X), RECTIFY_OK);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    double J[2][2];
    planar2_jacobian_2x2(arm, rig.q, J);
    const double *dq = rig.out.correction;
    const double tx = J[0][0] * dq[0] + J[0][1] * dq[1];
    const double ty = J[1][0] * dq[0] + J[1][1] * dq[1];
    EXPECT_NEAR(tx, rig.out.task_correction[0], 1e-12 * std::fabs(tx));
    EXPECT_NEAR(ty, 0.0, 1e-12 * std::fabs(tx)) << "the unmeasured y axis must be held";
    EXPECT_GT(std::fabs(tx), 0.0);
}

// An axis valid in one sample and invalid in the next holds its correction:
// no integration, no change of its error, bit for bit, while the valid axes
// move on. When it is measured again it integrates over the interval since
// the previous sample that had any valid axis (the contract's dt).
TEST(Masks, AxisInvalidInNextSampleHoldsItsCorrection)
{
    MatrixKin kin;
    set_identity(kin, 6);
    rectify_config cfg = pi_config(6, matrix_jacobian, &kin);
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double x1[kDim] = {0.002, -0.003, 0.001, 0.01, 0.02, -0.01};
    ASSERT_EQ(rig.measure(x1), RECTIFY_OK);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    ASSERT_EQ(rig.step(36000), RECTIFY_OK);
    const rectify_step_output before = rig.out;

    // Second sample, 40 ms later: only x valid; y holds NaN (ignored).
    const double x2[kDim] = {0.001, std::nan(""), 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x2, RECTIFY_AXIS_X), RECTIFY_OK);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    for (int i = 1; i < kDim; ++i) {
        EXPECT_EQ(rig.out.task_correction[i], before.task_correction[i]) << "axis " << i;
        EXPECT_EQ(rig.out.integral[i], before.integral[i]) << "axis " << i;
        EXPECT_EQ(rig.out.x_error[i], before.x_error[i]) << "axis " << i;
    }
    const double dt = 0.040;
    EXPECT_NEAR(rig.out.integral[0], before.integral[0] + cfg.ki[0] * x2[0] * dt, 1e-15);
    EXPECT_NEAR(rig.out.task_correction[0], cfg.kp[0] * x2[0] + before.integral[0] + cfg.ki[0] * x2[0] * dt, 1e-15);

    // y valid again 20 ms later: dt is since the previous valid sample (x2).
    const rectify_step_output mid = rig.out;
    ASSERT_EQ(rig.step(16000), RECTIFY_OK);
    const double x3[kDim] = {0, 0.004, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x3, RECTIFY_AXIS_Y), RECTIFY_OK);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    EXPECT_NEAR(rig.out.integral[1], mid.integral[1] + cfg.ki[1] * x3[1] * 0.020, 1e-15);
    EXPECT_EQ(rig.out.task_correction[0], mid.task_correction[0]);
}

// task_axes selects the Jacobian rows the inverse keeps; the others are free.
// The planar arm's callback fills z and the rotation rows with junk: with
// task_axes = X|Y the result is still the 2x2 inverse. A sample that measures
// only axes outside task_axes carries nothing the controller uses: it is
// counted as empty and gives no correction on those axes.
TEST(Masks, TaskAxesSelectJacobianRows)
{
    Planar2 arm;
    arm.junk_rows = true;
    rectify_config cfg = open_config(2, planar2_callback, &arm);
    set_all(cfg.kp, 1.0);
    set_all(cfg.ki, 0.0);
    cfg.task_axes = RECTIFY_AXIS_X | RECTIFY_AXIS_Y;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    rig.q[0] = -0.6;
    rig.q[1] = 0.9;

    const double zonly[kDim] = {0, 0, 0.004, 0.01, 0, 0};
    ASSERT_EQ(rig.measure(zonly, RECTIFY_AXIS_Z | RECTIFY_AXIS_RX), RECTIFY_OK);
    EXPECT_EQ(rectify_get_stats(&rig.ctl)->measurements_empty, 1u);
    EXPECT_EQ(rectify_get_stats(&rig.ctl)->measurements_accepted, 0u);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_WAITING);
    for (int i = 0; i < kDim; ++i) {
        EXPECT_EQ(rig.out.task_correction[i], 0.0);
    }

    const double x[kDim] = {0.0025, -0.0015, 0.004, 0.01, -0.02, 0.03};
    ASSERT_EQ(rig.measure(x, RECTIFY_AXES_ALL), RECTIFY_OK);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    for (int i = 2; i < kDim; ++i) {
        EXPECT_EQ(rig.out.task_correction[i], 0.0) << "axis " << i << " is outside task_axes";
    }
    double J[2][2];
    planar2_jacobian_2x2(arm, rig.q, J);
    const double det = J[0][0] * J[1][1] - J[0][1] * J[1][0];
    const double dq0 = (J[1][1] * x[0] - J[0][1] * x[1]) / det;
    const double dq1 = (-J[1][0] * x[0] + J[0][0] * x[1]) / det;
    const double scale = std::hypot(dq0, dq1);
    EXPECT_NEAR(rig.out.correction[0], dq0, 1e-12 * scale);
    EXPECT_NEAR(rig.out.correction[1], dq1, 1e-12 * scale);
    EXPECT_NEAR(rig.out.manipulability, std::fabs(det), 1e-12 * std::fabs(det))
        << "manipulability of the kept rows only";
}

// task_axes = X alone on the two-link arm: one row, two joints, so the
// minimum-norm solution dq = J_x^T c_x / |J_x|^2.
TEST(Masks, SingleTaskAxisOnTwoJointsIsMinimumNorm)
{
    Planar2 arm;
    arm.junk_rows = true;
    rectify_config cfg = open_config(2, planar2_callback, &arm);
    set_all(cfg.kp, 1.0);
    set_all(cfg.ki, 0.0);
    cfg.task_axes = RECTIFY_AXIS_X;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    rig.q[0] = 0.8;
    rig.q[1] = -1.3;
    const double x[kDim] = {0.002, 0.003, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    double J[2][2];
    planar2_jacobian_2x2(arm, rig.q, J);
    const double n2 = J[0][0] * J[0][0] + J[0][1] * J[0][1];
    EXPECT_NEAR(rig.out.correction[0], J[0][0] * x[0] / n2, 1e-12 * std::fabs(x[0] / std::sqrt(n2)));
    EXPECT_NEAR(rig.out.correction[1], J[0][1] * x[0] / n2, 1e-12 * std::fabs(x[0] / std::sqrt(n2)));
    EXPECT_EQ(rig.out.task_correction[1], 0.0);
}

// Timestamps are plain int64 microseconds with no documented range, so the
// interval between two captures must be computed without signed overflow:
// two samples 1e19 us apart (more than INT64_MAX) are a gap longer than
// stale_timeout, so the second integrates over one nominal sensor period.
//
// LIBRARY BUG (reported, low priority): rectify_submit_measurement computes
// m->capture_utime - ctl->last_capture_utime in int64_t, which overflows
// (undefined behaviour; UBSan reports it). In a Release build the second
// sample is integrated with a wrapped (negative) or no interval. The same
// pattern is in rectify_step (in->utime - ctl->last_step_utime, the age) and
// in the future check (last_step_utime + future_tolerance_us).
TEST(Timestamps, ExtremeCaptureTimesDoNotOverflow)
{
    MatrixKin kin;
    set_identity(kin, 6);
    rectify_config cfg = open_config(6, matrix_jacobian, &kin);
    set_all(cfg.kp, 0.0);
    set_all(cfg.ki, 2.5);
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double x[kDim] = {0.01, 0, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure_at(-5000000000000000000LL, x, RECTIFY_AXIS_X), RECTIFY_OK);
    const auto integral_x = [&rig] {
        double integral[kDim];
        EXPECT_EQ(rectify_get_integral(&rig.ctl, integral), RECTIFY_OK);
        return integral[0];
    };
    const double I1 = integral_x(); // read between samples: no step can span this interval
    ASSERT_EQ(rig.measure_at(5000000000000000000LL, x, RECTIFY_AXIS_X), RECTIFY_OK);
    const double expect = I1 + 2.5 * 0.01 * (cfg.sensor_period_us * 1e-6);
    EXPECT_NEAR(integral_x(), expect, 1e-15)
        << "LIBRARY BUG: int64 overflow in the capture interval (integral " << integral_x() << ")";
}

// The four limits, each with the flag it reports: task envelope with
// anti-windup, joint correction bound, joint correction rate, joint position.
#include "rectify_test_support.h"

#include <algorithm>

using namespace rtest;

namespace
{

constexpr int64_t kServoUs = 4000;   // 250 Hz
constexpr int64_t kSensorUs = 40000; // 25 Hz

rectify_config identity_config(MatrixKin &kin, double kp, double ki)
{
    set_identity(kin, 6);
    rectify_config cfg = open_config(6, matrix_jacobian, &kin);
    set_all(cfg.kp, kp);
    set_all(cfg.ki, ki);
    cfg.sensor_period_us = kSensorUs;
    cfg.servo_period_us = kServoUs;
    return cfg;
}

// A naive PI with the same per-sample law but no anti-windup (c clipped to the
// envelope only at the output): the comparison run "where windup makes it slow".
struct NaivePI {
    double kp, ki, limit, I = 0.0;
    double sample(double x, double dt)
    {
        I += ki * x * dt;
        return std::clamp(kp * x + I, -limit, limit);
    }
};

// Drives axis x with error x_of(t) sampled at 25 Hz, steps at 250 Hz, for
// `duration_us`; calls check(out) after every step. A sample is taken
// whenever rig.t - kT0 is a multiple of 40 ms, so callers start the rig at
// kT0 - 4 ms: the first step lands on kT0 and the first sample follows it.
template <class XFn, class Check> void drive_x(Rig &rig, int64_t duration_us, XFn x_of, Check check)
{
    const int64_t end = rig.t + duration_us;
    while (rig.t < end) {
        if ((rig.t - kT0) % kSensorUs == 0) {
            double x[kDim] = {x_of(rig.t), 0, 0, 0, 0, 0};
            ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_X), RECTIFY_OK);
        }
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        check(rig.out);
    }
}

} // namespace

// Envelope: c is clamped to the envelope and flagged; the integral never
// exceeds it and does not wind up while saturated (conditional integration),
// so when the error reverses after a long saturation c leaves the envelope at
// the next sample. The naive PI (integral wound up to ki x T = 0.05 over 2 s)
// needs more than 5 s for the same. Catches: no anti-windup, an integral
// clamped only at the output, a missing flag.
TEST(LimitsEnvelope, ClampsAndDoesNotWindUp)
{
    MatrixKin kin;
    rectify_config cfg = identity_config(kin, 0.5, 2.5);
    const double limit = 0.0025;
    cfg.task_limit[0] = limit;
    Rig rig;
    rig.t = kT0 - kServoUs;
    ASSERT_TRUE(rig.init(cfg));

    // 2 s of an error the envelope cannot correct: kp x alone is 2 limits.
    const double x_sat = 0.01, x_rev = -0.002;
    double I_max = 0.0;
    int saturated_steps = 0;
    drive_x(
        rig, 2000000, [&](int64_t) { return x_sat; },
        [&](const rectify_step_output &o) {
            EXPECT_LE(std::fabs(o.task_correction[0]), limit);
            EXPECT_LE(std::fabs(o.integral[0]), limit) << "the integral never exceeds the envelope";
            I_max = std::max(I_max, std::fabs(o.integral[0]));
            if (o.task_correction[0] == limit) {
                ++saturated_steps;
                EXPECT_NE(o.limits & RECTIFY_LIMIT_TASK_ENVELOPE, 0u);
                EXPECT_EQ(o.task_limited_axes, RECTIFY_AXIS_X);
                EXPECT_EQ(o.correction[0], limit) << "dq follows the clamped c";
            }
        });
    EXPECT_GE(saturated_steps, 490) << "c must sit at the envelope while saturated";
    // Conditional integration: while saturated the integral does not grow.
    EXPECT_LE(I_max, 2.5 * x_sat * 0.040 + 1e-15);

    // Error reverses: c leaves the envelope within two sensor samples.
    int64_t left_after = -1;
    const int64_t t_rev = rig.t;
    drive_x(
        rig, 1000000, [&](int64_t) { return x_rev; },
        [&](const rectify_step_output &o) {
            if (left_after < 0 && o.task_correction[0] < limit) {
                left_after = rig.t - t_rev;
            }
        });
    ASSERT_GE(left_after, 0) << "c never left the envelope after the error reversed";
    EXPECT_LE(left_after, 2 * kSensorUs);

    NaivePI naive{0.5, 2.5, limit};
    for (int k = 0; k < 50; ++k) {
        naive.sample(x_sat, 0.040);
    }
    int k_naive = 0;
    while (naive.sample(x_rev, 0.040) >= limit && k_naive < 10000) {
        ++k_naive;
    }
    EXPECT_GT(k_naive * 0.040, 5.0) << "the comparison run does wind up";
}

// The integral is bounded by the envelope plus the P part now in effect,
// |I| <= envelope + |kp x|. With kp < 0 (the paper uses kp = -0.2) the P part
// of a positive error is negative, so c = kp x + I reaches the envelope only
// with I past it by |kp x|; beyond that bound it must not wind up. (The
// |kp x| allowance is what lets a gain change stay bumpless.)
TEST(LimitsEnvelope, IntegralNeverExceedsTheEnvelope)
{
    MatrixKin kin;
    rectify_config cfg = identity_config(kin, -0.5, 2.5);
    const double limit = 0.0025;
    cfg.task_limit[0] = limit;
    Rig rig;
    rig.t = kT0 - kServoUs;
    ASSERT_TRUE(rig.init(cfg));
    double I_max = 0.0;
    drive_x(
        rig, 2000000, [](int64_t) { return 0.01; },
        [&](const rectify_step_output &o) {
            EXPECT_LE(std::fabs(o.task_correction[0]), limit);
            I_max = std::max(I_max, std::fabs(o.integral[0]));
        });
    EXPECT_LE(I_max, limit + 0.5 * 0.01 + 1e-15) << "the integral wound up past envelope + |kp x|";
    EXPECT_GT(I_max, 0.5 * limit) << "the scenario must drive the integral towards the envelope";
}

// Under a persistent error the correction must reach the envelope (and say
// so), not stop short of it. Here kp = 0, so the envelope is reached by the
// integral alone: 0.001 per sample towards a 0.0025 envelope.
//
// LIBRARY BUG (reported): conditional integration in
// rectify_submit_measurement discards the WHOLE increment that would carry
// c past the envelope, so the integral stalls at 0.002 (one increment short)
// and c never reaches 0.0025; with ki x dt > envelope it stays at 0 for ever.
TEST(LimitsEnvelope, PersistentErrorDrivesCorrectionToTheEnvelope)
{
    MatrixKin kin;
    rectify_config cfg = identity_config(kin, 0.0, 2.5);
    const double limit = 0.0025;
    cfg.task_limit[0] = limit;
    Rig rig;
    rig.t = kT0 - kServoUs;
    ASSERT_TRUE(rig.init(cfg));
    drive_x(
        rig, 1000000, [](int64_t) { return 0.01; }, [](const rectify_step_output &) {});
    EXPECT_DOUBLE_EQ(rig.out.task_correction[0], limit)
        << "LIBRARY BUG: integral stalls one increment below the envelope (c = " << rig.out.task_correction[0]
        << ", envelope " << limit << ")";
    EXPECT_NE(rig.out.limits & RECTIFY_LIMIT_TASK_ENVELOPE, 0u) << "an axis sitting at its envelope must be reported";
}

// Joint bound: the whole dq vector is scaled by one factor (the smallest
// bound_j / |dq_j|), so its direction - and the task-space direction of the
// correction - survives. Per-joint clipping would change the direction.
TEST(LimitsJointBound, ScalesTheWholeVectorUniformly)
{
    MatrixKin kin;
    rectify_config cfg = identity_config(kin, 1.0, 0.0);
    const double bound[6] = {0.004, 0.002, 0.01, INFINITY, 0.003, 0.02};
    for (int j = 0; j < 6; ++j) {
        cfg.joint_bound_rad[j] = bound[j];
    }
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double x[kDim] = {0.01, 0.003, -0.004, 0.05, 0.006, 0.001};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_NE(rig.out.limits & RECTIFY_LIMIT_JOINT_BOUND, 0u);
    const double s = 0.4; // = bound[0] / x[0], the binding joint
    for (int j = 0; j < 6; ++j) {
        EXPECT_NEAR(rig.out.correction[j], s * x[j], 1e-15) << "joint " << j;
        EXPECT_LE(std::fabs(rig.out.correction[j]), bound[j]);
        EXPECT_EQ(rig.out.task_correction[j], x[j]) << "the task correction itself is not limited";
    }
    EXPECT_DOUBLE_EQ(rig.out.correction[0], bound[0]);
}

// The same on the planar arm: the tool still moves along c, only less.
TEST(LimitsJointBound, TaskDirectionPreservedOnPlanarArm)
{
    Planar2 arm;
    rectify_config cfg = open_config(2, planar2_callback, &arm);
    set_all(cfg.kp, 1.0);
    set_all(cfg.ki, 0.0);
    cfg.task_axes = RECTIFY_AXIS_X | RECTIFY_AXIS_Y;
    cfg.joint_bound_rad[0] = 0.001;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    rig.q[0] = 0.2;
    rig.q[1] = 1.4;
    const double x[kDim] = {0.003, 0.004, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    ASSERT_NE(rig.out.limits & RECTIFY_LIMIT_JOINT_BOUND, 0u);
    EXPECT_NEAR(std::fabs(rig.out.correction[0]), 0.001, 1e-15);
    double J[2][2];
    planar2_jacobian_2x2(arm, rig.q, J);
    const double *dq = rig.out.correction;
    const double tx = J[0][0] * dq[0] + J[0][1] * dq[1];
    const double ty = J[1][0] * dq[0] + J[1][1] * dq[1];
    // parallel to c and pointing the same way, shorter
    EXPECT_NEAR(tx * x[1] - ty * x[0], 0.0, 1e-12 * std::hypot(tx, ty) * std::hypot(x[0], x[1]));
    EXPECT_GT(tx * x[0] + ty * x[1], 0.0);
    EXPECT_LT(std::hypot(tx, ty), std::hypot(x[0], x[1]));
}

// Joint rate: each step the change of dq is at most rate_j * dt, with dt the
// real step interval (the steps here alternate 4, 8 and 2 ms), the change is
// scaled uniformly (its direction is that of the requested change), the
// binding joint uses its whole allowance, the flag is set while limiting, and
// dq arrives at the unlimited value. Catches: the nominal servo period used
// instead of the real interval, per-joint clipping, a missing flag.
TEST(LimitsJointRate, ChangeOfCorrectionIsRateLimited)
{
    MatrixKin kin;
    rectify_config cfg = identity_config(kin, 1.0, 0.0);
    const double rate[6] = {0.1, 0.2, 0.1, 0.1, 0.05, 0.1};
    for (int j = 0; j < 6; ++j) {
        cfg.joint_rate_rad_s[j] = rate[j];
    }
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double target[kDim] = {0.001, -0.002, 0.0005, 0.0, 0.0001, 0.003};
    ASSERT_EQ(rig.measure(target), RECTIFY_OK);
    double prev[6] = {0, 0, 0, 0, 0, 0};
    const int64_t dts[3] = {4000, 8000, 2000};
    int limited_steps = 0;
    bool arrived = false;
    for (int k = 0; k < 200 && !arrived; ++k) {
        const int64_t dt_us = dts[k % 3];
        ASSERT_EQ(rig.step(dt_us), RECTIFY_OK);
        const double dt = (k == 0 ? cfg.servo_period_us : dt_us) * 1e-6; // first step: nominal
        double use = 0.0;
        for (int j = 0; j < 6; ++j) {
            const double change = rig.out.correction[j] - prev[j];
            EXPECT_LE(std::fabs(change), rate[j] * dt * (1 + 1e-12)) << "k=" << k << " joint " << j;
            use = std::max(use, std::fabs(change) / (rate[j] * dt));
        }
        if (rig.out.limits & RECTIFY_LIMIT_JOINT_RATE) {
            ++limited_steps;
            EXPECT_NEAR(use, 1.0, 1e-9) << "k=" << k << ": the binding joint uses its whole allowance";
            // Uniform scaling: change_j = s (target_j - prev_j), one s for all j.
            const double s = (rig.out.correction[5] - prev[5]) / (target[5] - prev[5]);
            for (int j = 0; j < 6; ++j) {
                EXPECT_NEAR(rig.out.correction[j] - prev[j], s * (target[j] - prev[j]), 1e-15);
            }
        } else {
            for (int j = 0; j < 6; ++j) {
                EXPECT_NEAR(rig.out.correction[j], target[j], 1e-15);
            }
            arrived = true;
        }
        std::copy(rig.out.correction, rig.out.correction + 6, prev);
    }
    EXPECT_TRUE(arrived);
    EXPECT_GE(limited_steps, 5);
}

// Position limits: q_C is clipped into [lower, upper], the clipped joints
// are reported bit by bit, and the correction is q_C - q. Position wins over
// the bound and the rate: when the programmed path itself runs past a limit,
// the command stays at the limit even though dq then changes faster than the
// rate limit and exceeds the bound.
TEST(LimitsJointPosition, ClipsCommandAndReportsJoints)
{
    MatrixKin kin;
    rectify_config cfg = identity_config(kin, 1.0, 0.0);
    cfg.joint_upper_rad[0] = 0.505;
    cfg.joint_lower_rad[1] = 0.497;
    cfg.joint_upper_rad[2] = 0.505;
    cfg.joint_lower_rad[4] = -1.0;
    cfg.joint_upper_rad[4] = 1.0;
    for (int j = 0; j < 6; ++j) {
        cfg.joint_rate_rad_s[j] = 0.5;
        cfg.joint_bound_rad[j] = 0.02;
    }
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    for (int j = 0; j < 6; ++j) {
        rig.q[j] = 0.5;
    }
    const double x[kDim] = {0.01, -0.01, 0.002, 0.003, 0.004, -0.001};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    for (int k = 0; k < 20; ++k) {
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    }
    EXPECT_NE(rig.out.limits & RECTIFY_LIMIT_JOINT_POSITION, 0u);
    EXPECT_EQ(rig.out.position_limited_joints, 0x3u);
    EXPECT_EQ(rig.out.commanded[0], 0.505);
    EXPECT_EQ(rig.out.commanded[1], 0.497);
    EXPECT_LT(rig.out.commanded[2], 0.505);
    for (int j = 0; j < 6; ++j) {
        EXPECT_EQ(rig.out.correction[j], rig.out.commanded[j] - rig.q[j]) << "joint " << j;
        EXPECT_GE(rig.out.commanded[j], cfg.joint_lower_rad[j]);
        EXPECT_LE(rig.out.commanded[j], cfg.joint_upper_rad[j]);
    }

    // The programmed path runs 0.1 rad past the upper limit of joint 0 in one
    // step: the command stays at the limit (dq = -0.095, |dq| >> bound,
    // |change| >> rate * dt).
    rig.q[0] = 0.6;
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.commanded[0], 0.505);
    EXPECT_NE(rig.out.position_limited_joints & 0x1u, 0u);
    EXPECT_NEAR(rig.out.correction[0], -0.095, 1e-15);
}

// Downstream saturation also stops the integral: with a joint bound active
// the integral does not wind up. It may end up to one increment past the
// bound (here I = 0.002 against a bound of 0.0015: the freeze starts at the
// sample after the bound first acts), so after 2 s of saturation a reversed
// error of -0.002 takes dq off the bound within four samples (three
// decrements of ki x dt = 0.0002 plus the sample phase); the naive PI would
// need more than 5 s.
TEST(LimitsJointBound, IntegralDoesNotWindUpWhileJointBoundActs)
{
    MatrixKin kin;
    rectify_config cfg = identity_config(kin, 0.0, 2.5);
    cfg.joint_bound_rad[0] = 0.0015;
    Rig rig;
    rig.t = kT0 - kServoUs;
    ASSERT_TRUE(rig.init(cfg));
    double I_max = 0.0;
    int bound_steps = 0;
    drive_x(
        rig, 2000000, [](int64_t) { return 0.01; },
        [&](const rectify_step_output &o) {
            I_max = std::max(I_max, std::fabs(o.integral[0]));
            EXPECT_LE(std::fabs(o.correction[0]), 0.0015);
            if (o.limits & RECTIFY_LIMIT_JOINT_BOUND) {
                ++bound_steps;
            }
        });
    EXPECT_GT(bound_steps, 400);
    EXPECT_LE(I_max, 0.0015 + 2 * 2.5 * 0.01 * 0.040) << "integral wound up behind the joint bound";

    int64_t left_after = -1;
    const int64_t t_rev = rig.t;
    drive_x(
        rig, 1000000, [](int64_t) { return -0.002; },
        [&](const rectify_step_output &o) {
            if (left_after < 0 && !(o.limits & RECTIFY_LIMIT_JOINT_BOUND)) {
                left_after = rig.t - t_rev;
            }
        });
    ASSERT_GE(left_after, 0);
    EXPECT_LE(left_after, 4 * kSensorUs);
}

// A joint that sits at its position limit must not throttle the correction
// of the other joints for ever. Joint 0 wants dq = 0.1 but is clipped at
// 0.004; joint 2 wants 0.01 and, with a rate of 0.5 rad/s (0.002 per 4 ms
// step), should get there in about 5 steps once joint 0 is parked (give it 20).
//
// SUSPECTED LIBRARY ISSUE (reported): the rate limit compares the wanted dq
// with the previous dq AFTER the position clip, so the parked joint shows the
// same large "change" (0.096) every step, the uniform rate scale stays at
// 0.002 / 0.096 = 0.02 for all joints, and joint 2 creeps towards its target
// at 2 % of the remaining distance per step (and RECTIFY_LIMIT_JOINT_RATE is
// reported for ever although nothing moves at the rate limit).
TEST(LimitsJointPosition, ClippedJointDoesNotThrottleTheOthers)
{
    MatrixKin kin;
    rectify_config cfg = identity_config(kin, 1.0, 0.0);
    for (int j = 0; j < 6; ++j) {
        cfg.joint_rate_rad_s[j] = 0.5;
    }
    cfg.joint_upper_rad[0] = 0.004;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double x[kDim] = {0.1, 0, 0.01, 0, 0, 0};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    for (int k = 0; k < 30; ++k) {
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        ASSERT_LE(rig.out.commanded[0], 0.004);
    }
    EXPECT_EQ(rig.out.commanded[0], 0.004);
    EXPECT_NEAR(rig.out.correction[2], 0.01, 1e-9)
        << "SUSPECTED LIBRARY ISSUE: a joint parked at its position limit throttles the rate of all joints "
           "(joint 2 at "
        << rig.out.correction[2] << " of 0.01 after 30 steps)";
    EXPECT_EQ(rig.out.limits & RECTIFY_LIMIT_JOINT_RATE, 0u)
        << "SUSPECTED LIBRARY ISSUE: JOINT_RATE still reported with nothing moving at the rate limit";
}

// The programmed path itself runs over a joint's position limit and back,
// faster than the correction rate limit (peak 0.79 rad/s against 0.5 rad/s).
// While it is over, the limit forces dq (q_C = limit, flagged). Once it is
// back inside, the command must again be q + a correction within the bound;
// a position-forced dq must not be carried on by the rate limiter.
//
// SUSPECTED LIBRARY BUG (reported): dq_prev stores dq AFTER the position
// clip, so on the way back the rate limiter drags the forced dq (up to
// -0.2 rad here) along at 0.5 rad/s: q_C stays far below the programmed path
// with |dq| >> joint_bound_rad and no position clip active (same root cause
// as ClippedJointDoesNotThrottleTheOthers).
TEST(LimitsJointPosition, ProgrammedPathReenteringTheLimitsIsNotDragged)
{
    MatrixKin kin;
    rectify_config cfg = identity_config(kin, 1.0, 0.0);
    for (int j = 0; j < 6; ++j) {
        cfg.joint_bound_rad[j] = 0.01;
        cfg.joint_rate_rad_s[j] = 0.5;
    }
    cfg.joint_upper_rad[0] = 1.0;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double x[kDim] = {0.001, 0, 0, 0, 0, 0};
    double worst = 0.0;
    int64_t worst_t = 0;
    for (int k = 0; k <= 375; ++k) { // 1.5 s
        const double ts = k * kServoUs * 1e-6;
        rig.q[0] = ts < 1.0 ? 0.95 + 0.25 * std::sin(3.141592653589793 * ts) : 0.95;
        if (k % 10 == 0) {
            ASSERT_EQ(rig.measure(x), RECTIFY_OK);
        }
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        ASSERT_LE(rig.out.commanded[0], 1.0);
        const bool clipped = rig.out.position_limited_joints & 1u;
        if (clipped) {
            ASSERT_EQ(rig.out.commanded[0], 1.0);
        } else if (std::fabs(rig.out.correction[0]) > worst) {
            worst = std::fabs(rig.out.correction[0]);
            worst_t = k * kServoUs;
        }
    }
    EXPECT_LE(worst, cfg.joint_bound_rad[0] * (1 + 1e-12))
        << "SUSPECTED LIBRARY BUG: after the programmed path re-entered the limits, |dq| reached " << worst
        << " rad at t = " << worst_t * 1e-3 << " ms (bound 0.01) with no position clip active";
}

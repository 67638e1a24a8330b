// RECTIFY_OUTPUT_TASK: the bounded task-space correction for a robot that
// does its own inverse kinematics (a Cartesian offset, as EGM and RSI take
// it). Tested like the joint law: Theorem 1 on a plant that applies the
// offset directly, then each limit, the sensor-loss states, servo gaps and
// the takeover, and against the joint law with J = I, which must give the
// same correction bit for bit wherever no joint-only stage acts.
#include "rectify_test_support.h"

#include <algorithm>
#include <cstdio>

using namespace rtest;

namespace
{

constexpr int64_t kPeriodUs = 1000;
constexpr double kKi = 2.5;
const double kC[kDim] = {0.004, -0.002, 0.0011, 0.01, -0.02, 0.005};
const double kRate[kDim] = {0.001, -0.0005, 0.0002, 0.002, -0.003, 0.0007};

rectify_config task_config(double kp, double ki)
{
    rectify_config cfg = open_config(6, nullptr, nullptr);
    cfg.output = RECTIFY_OUTPUT_TASK;
    for (int i = 0; i < kDim; ++i) {
        cfg.kp[i] = kp;
        cfg.ki[i] = ki;
        cfg.task_rate[i] = INFINITY;
    }
    cfg.sensor_period_us = kPeriodUs;
    cfg.servo_period_us = kPeriodUs;
    return cfg;
}

// The plant: x_E = x_RC - c applied, c applied = the task correction of the previous step.
std::vector<std::array<double, kDim>> run_offset_plant(double kp, double ki, bool ramp, int samples)
{
    const rectify_config cfg = task_config(kp, ki);
    Rig rig;
    EXPECT_TRUE(rig.init(cfg));
    std::vector<std::array<double, kDim>> xs;
    double c_applied[kDim] = {0, 0, 0, 0, 0, 0};
    for (int k = 0; k < samples; ++k) {
        const int64_t t = kT0 + k * kPeriodUs;
        const double ts = k * kPeriodUs * 1e-6;
        std::array<double, kDim> x;
        for (int i = 0; i < kDim; ++i) {
            x[i] = (ramp ? kRate[i] * ts : kC[i]) - c_applied[i];
        }
        xs.push_back(x);
        EXPECT_EQ(rig.measure_at(t, x.data(), RECTIFY_AXES_ALL), RECTIFY_OK);
        EXPECT_EQ(rig.step_at(t), RECTIFY_OK);
        EXPECT_EQ(rig.out.limits, 0u);
        for (int i = 0; i < kDim; ++i) {
            c_applied[i] = rig.out.task_correction[i];
        }
    }
    return xs;
}

} // namespace

class TaskOutputConstant : public ::testing::TestWithParam<double>
{
};

// Theorem 1 with the offset applied directly: the same sampled recursion and
// the same closed form as Theorem1Constant (see test_theorem1.cpp for the
// error budget of the 1 % tolerance).
TEST_P(TaskOutputConstant, DecaysWithTimeConstantOnePlusKpOverKi)
{
    const double kp = GetParam();
    const double tau = (1.0 + kp) / kKi;
    const int samples = static_cast<int>(std::ceil(3.0 * tau / (kPeriodUs * 1e-6))) + 1;
    const auto xs = run_offset_plant(kp, kKi, false, samples);
    const double dt = kPeriodUs * 1e-6;
    int k_fast = 0;
    while (std::fabs(kp) > 0.0 && std::pow(std::fabs(kp), k_fast) * std::fabs(kp) / (1.0 + kp) > 0.002) {
        ++k_fast;
    }
    for (int i = 0; i < kDim; ++i) {
        double I = 0.0, x = kC[i];
        for (int k = 0; k < samples; ++k) {
            const double scale = std::fabs(kC[i]);
            ASSERT_NEAR(xs[k][i], x, 1e-12 * scale) << "axis " << i << " sample " << k;
            I += kKi * x * dt;
            x = kC[i] - (kp * x + I);
            if (k >= k_fast) {
                const double closed = kC[i] / (1.0 + kp) * std::exp(-kKi * k * dt / (1.0 + kp));
                ASSERT_NEAR(xs[k][i], closed, 0.01 * scale) << "axis " << i << " sample " << k;
            }
        }
    }
}

INSTANTIATE_TEST_SUITE_P(PaperGains, TaskOutputConstant, ::testing::Values(-0.2, 0.0, 0.2));

TEST(TaskOutput, RampSettlesAtROverKi)
{
    const auto xs = run_offset_plant(0.2, kKi, true, 4001);
    for (int k = 3000; k < 4001; ++k) {
        for (int i = 0; i < kDim; ++i) {
            const double ss = kRate[i] / kKi;
            ASSERT_NEAR(xs[k][i], ss, 0.02 * std::fabs(ss)) << "axis " << i << " sample " << k;
        }
    }
}

TEST(TaskOutput, NeedsNoJacobianAndPassesTheProgramThrough)
{
    rectify_config cfg = task_config(0.0, kKi);
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK) << "no Jacobian callback needed";
    rectify_config joints = cfg;
    joints.output = RECTIFY_OUTPUT_JOINTS;
    EXPECT_EQ(rectify_init(&ctl, &joints), RECTIFY_E_CONFIG_KINEMATICS) << "the joint output does need one";
    rectify_config bad = cfg;
    bad.output = static_cast<rectify_output>(7);
    EXPECT_EQ(rectify_init(&ctl, &bad), RECTIFY_E_CONFIG_MODE);
    bad = cfg;
    bad.task_rate[2] = 0.0;
    EXPECT_EQ(rectify_init(&ctl, &bad), RECTIFY_E_CONFIG_TASK_LIMIT);

    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double x[kDim] = {0, 0.001, 0, 0, 0, 0};
    for (int j = 0; j < 6; ++j) {
        rig.q[j] = 0.1 * (j + 1);
    }
    for (int k = 0; k < 20; ++k) {
        ASSERT_EQ(rig.measure(x), RECTIFY_OK);
        ASSERT_EQ(rig.step(kPeriodUs), RECTIFY_OK);
        for (int j = 0; j < 6; ++j) {
            ASSERT_EQ(rig.out.commanded[j], rig.q[j]);
            ASSERT_EQ(rig.out.correction[j], 0.0);
        }
    }
    EXPECT_GT(rig.out.task_correction[1], 0.0);
}

TEST(TaskOutput, TheChangeIsRateLimitedAndBoundedPerStep)
{
    // A 5 mm deviation with a large gain: the raw correction would jump.
    rectify_config cfg = task_config(5.0, 40.0);
    cfg.servo_period_us = cfg.sensor_period_us = 4000;
    cfg.max_step_linear_m = 1e-4;
    cfg.task_rate[1] = 0.01; // m/s: 40 um per 4 ms step
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    double x[kDim] = {0.005, 0.005, 0, 0, 0, 0};
    double prev[kDim] = {};
    for (int k = 0; k < 30; ++k) {
        ASSERT_EQ(rig.measure(x), RECTIFY_OK);
        ASSERT_EQ(rig.step(4000), RECTIFY_OK);
        const double dx = rig.out.task_correction[0] - prev[0], dy = rig.out.task_correction[1] - prev[1];
        EXPECT_LE(std::fabs(dy), 0.01 * 0.004 * (1 + 1e-12)) << "rate limit on y, step " << k;
        EXPECT_LE(std::hypot(dx, dy), cfg.max_step_linear_m * (1 + 1e-12)) << "per-step bound, step " << k;
        EXPECT_NE(rig.out.limits & RECTIFY_LIMIT_COMMAND_STEP, 0u) << "x alone would move 0.2 mm per step";
        std::copy(rig.out.task_correction, rig.out.task_correction + kDim, prev);
    }
}

TEST(TaskOutput, SameCorrectionAsTheJointLawWithAnIdentityJacobian)
{
    // Through a sensor stop (stale, ramp-out, lost), a gain change and a
    // disable: the task output's correction is the joint law's, bit for bit,
    // when J = I and no joint-only stage acts.
    MatrixKin kin;
    set_identity(kin, 6);
    rectify_config joints = open_config(6, matrix_jacobian, &kin);
    rectify_config task = joints;
    task.output = RECTIFY_OUTPUT_TASK;
    for (int i = 0; i < kDim; ++i) {
        task.task_rate[i] = INFINITY;
    }
    Rig a, b;
    ASSERT_TRUE(a.init(joints));
    ASSERT_TRUE(b.init(task));
    double c_applied[kDim] = {};
    for (int k = 0; k < 2000; ++k) {
        double x[kDim];
        for (int i = 0; i < kDim; ++i) {
            x[i] = kC[i] - c_applied[i];
        }
        if (k % 10 == 0 && (k < 500 || k > 1200)) {
            ASSERT_EQ(a.measure(x), RECTIFY_OK);
            ASSERT_EQ(b.measure(x), RECTIFY_OK);
        }
        if (k == 1500) {
            double kp[kDim], ki[kDim];
            set_all(kp, 0.3);
            set_all(ki, 4.0);
            ASSERT_EQ(rectify_set_gains(&a.ctl, kp, ki), RECTIFY_OK);
            ASSERT_EQ(rectify_set_gains(&b.ctl, kp, ki), RECTIFY_OK);
        }
        if (k == 1800) {
            ASSERT_EQ(rectify_set_enabled(&a.ctl, 0), RECTIFY_OK);
            ASSERT_EQ(rectify_set_enabled(&b.ctl, 0), RECTIFY_OK);
        }
        ASSERT_EQ(a.step(4000), RECTIFY_OK);
        ASSERT_EQ(b.step(4000), RECTIFY_OK);
        ASSERT_EQ(a.out.state, b.out.state) << "step " << k;
        for (int i = 0; i < kDim; ++i) {
            ASSERT_EQ(a.out.correction[i], b.out.task_correction[i]) << "axis " << i << " step " << k;
            c_applied[i] = b.out.task_correction[i];
        }
    }
}

TEST(TaskOutput, ServoGapHoldsTheCorrection)
{
    rectify_config cfg = task_config(0.0, kKi);
    cfg.max_servo_gap_us = 20000;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double x[kDim] = {0, 0.002, 0, 0, 0, 0};
    for (int k = 0; k < 50; ++k) {
        ASSERT_EQ(rig.measure(x), RECTIFY_OK);
        ASSERT_EQ(rig.step(kPeriodUs), RECTIFY_OK);
    }
    const double held = rig.out.task_correction[1];
    rig.q[0] = 0.5;
    ASSERT_EQ(rig.step(2000000), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_SERVO_GAP);
    EXPECT_EQ(rig.out.task_correction[1], held);
    EXPECT_EQ(rig.out.commanded[0], 0.5) << "the program passes through";
}

TEST(TaskOutput, ResumeTakesOverTheHeldOffsetWithinTheBound)
{
    rectify_config cfg = task_config(0.0, kKi);
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    cfg.takeover_linear_m = 0.01;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    const double q[6] = {};
    EXPECT_EQ(rectify_resume(&ctl, q, q, RECTIFY_AXIS_Y), RECTIFY_E_OUTPUT_MODE) << "joints need the joint output";
    const double far[kDim] = {0, 0.02, 0, 0, 0, 0};
    EXPECT_EQ(rectify_resume_task(&ctl, far, RECTIFY_AXIS_Y), RECTIFY_E_RESUME_BOUND);
    const double held[kDim] = {0.003, 0.004, 0, 0, 0, 0}; // y measured; x (along the path) fades out
    ASSERT_EQ(rectify_resume_task(&ctl, held, RECTIFY_AXIS_Y), RECTIFY_OK);
    rectify_step_input in{};
    rectify_step_output out{};
    in.utime = kT0;
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    EXPECT_EQ(out.task_correction[1], 0.004);
    EXPECT_NEAR(out.task_correction[0], 0.003, 1e-6) << "x starts its fade from where it is";
    for (int k = 0; k < 400; ++k) {
        in.utime += 4000;
        ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    }
    EXPECT_EQ(out.task_correction[0], 0.0) << "faded out after ramp_out_duration";
    EXPECT_EQ(out.task_correction[1], 0.004) << "held until data";

    rectify_config joints = open_config(6, matrix_jacobian, nullptr);
    rectify_controller jc;
    ASSERT_EQ(rectify_init(&jc, &joints), RECTIFY_OK);
    EXPECT_EQ(rectify_resume_task(&jc, held, RECTIFY_AXIS_Y), RECTIFY_E_OUTPUT_MODE);
}

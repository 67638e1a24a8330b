// The motion-safety contract (rectify.h, top of the file): whatever the
// inputs, the elapsed time, a resume or a fault, an OK step moves the command
// at most the per-step bound from the command in effect; a servo gap holds,
// then the command moves on at the normal rates; a robot beyond the takeover
// bound is not taken over; out-of-range gains and absurd inputs are refused;
// one bad sensor sample does not end the stream. Each test names the case it
// guards; the property test at the end drives all of them at random.
#include "rectify_test_peek.h"
#include "rectify_test_support.h"

#include <algorithm>
#include <cfloat>
#include <random>

using namespace rtest;

namespace
{

constexpr int64_t kServoUs = 4000;

// The defaults (every bound on) with an identity Jacobian, so the frame's
// motion is the first three joints' (m per rad) and rotation the last three.
struct Safety : ::testing::Test {
    MatrixKin kin;
    rectify_config cfg;
    Rig rig;

    void SetUp() override
    {
        set_identity(kin, 6);
        rectify_config_default(&cfg, 6);
        cfg.jacobian = matrix_jacobian;
        cfg.user = &kin;
        cfg.ki[1] = rectify_ki_from_per_sample(0.2, 25.0);
    }

    double largest_joint_move(const double *a, const double *b, int n = 6) const
    {
        double m = 0.0;
        for (int j = 0; j < n; ++j) {
            m = std::max(m, std::fabs(a[j] - b[j]));
        }
        return m;
    }

    // |J_linear (a - b)| for the identity Jacobian.
    double frame_move(const double *a, const double *b) const
    {
        return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
    }
};

TEST_F(Safety, ProgramJumpIsFollowedAtThePerStepBound)
{
    // A caller whose programmed joints jump by 0.3 rad at once: the command
    // follows at max_step_linear_m per step (the tighter bound here), flagged
    // and counted, and arrives at the program after jump / bound steps.
    ASSERT_TRUE(rig.init(cfg));
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    double prev[kMaxJ];
    std::memcpy(prev, rig.out.commanded, sizeof prev);
    rig.q[1] = 0.3;
    const int expected_steps = static_cast<int>(std::ceil(0.3 / cfg.max_step_linear_m));
    int steps = 0;
    for (; steps < expected_steps + 10; ++steps) {
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        EXPECT_LE(frame_move(rig.out.commanded, prev), cfg.max_step_linear_m * (1 + 1e-12)) << "step " << steps;
        std::memcpy(prev, rig.out.commanded, sizeof prev);
        if (!(rig.out.limits & RECTIFY_LIMIT_COMMAND_STEP)) {
            break;
        }
    }
    EXPECT_NEAR(steps, expected_steps, 1) << "the command should close the jump at the bound, no slower";
    EXPECT_EQ(rig.out.commanded[1], 0.3);
    EXPECT_GE(rectify_get_stats(&rig.ctl)->command_step_limited, static_cast<uint32_t>(expected_steps - 1));
}

TEST_F(Safety, PerJointBoundHoldsWhereTheFrameDoesNotMove)
{
    // A joint the Jacobian does not see (a zero column) is still bounded.
    kin.at(3, 3) = 0.0;
    ASSERT_TRUE(rig.init(cfg));
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    rig.q[3] = 1.0;
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_DOUBLE_EQ(rig.out.commanded[3], cfg.max_step_rad[3]);
    EXPECT_NE(rig.out.limits & RECTIFY_LIMIT_COMMAND_STEP, 0u);
}

TEST_F(Safety, TheBoundKeepsTheDirectionOfTheMove)
{
    ASSERT_TRUE(rig.init(cfg));
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    rig.q[0] = 0.004;
    rig.q[1] = -0.003; // a 5 mm jump, 0.8 : -0.6
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_NEAR(rig.out.commanded[0], 0.8e-4, 1e-18);
    EXPECT_NEAR(rig.out.commanded[1], -0.6e-4, 1e-18);
}

TEST_F(Safety, BoundsOfTheFirstStepComeFromTheMeasuredJoints)
{
    // The robot stands 2 mm off the program start: the first command starts
    // from where it is, not from the program (which would be a 2 mm step).
    ASSERT_TRUE(rig.init(cfg));
    rectify_step_input in{};
    in.utime = kT0;
    in.has_measured = 1;
    in.measured[1] = 0.002;
    rectify_step_output out{};
    ASSERT_EQ(rectify_step(&rig.ctl, &in, &out), RECTIFY_OK);
    EXPECT_NEAR(out.commanded[1], 0.002 - cfg.max_step_linear_m, 1e-15);
    EXPECT_NE(out.limits & RECTIFY_LIMIT_COMMAND_STEP, 0u);
}

TEST_F(Safety, FirstStepFarFromTheProgramIsRefused)
{
    // The stray joint state: 0.3 rad off on every joint. The first
    // step refuses it, changes nothing, and a robot near the program is then
    // taken.
    ASSERT_TRUE(rig.init(cfg));
    rectify_step_input in{};
    in.utime = kT0;
    in.has_measured = 1;
    for (int j = 0; j < 6; ++j) {
        in.measured[j] = 0.3;
    }
    rectify_controller before;
    std::memcpy(&before, &rig.ctl, sizeof before);
    rectify_step_output out{};
    EXPECT_EQ(rectify_step(&rig.ctl, &in, &out), RECTIFY_E_STEP_TAKEOVER);
    EXPECT_TRUE(unchanged_but_rejected(before, rig.ctl));
    // Just inside the linear bound: taken.
    for (int j = 0; j < 6; ++j) {
        in.measured[j] = 0.0;
    }
    in.measured[2] = cfg.takeover_linear_m * 0.999;
    EXPECT_EQ(rectify_step(&rig.ctl, &in, &out), RECTIFY_OK);
}

TEST_F(Safety, FirstStepTakeoverBoundsEachPart)
{
    ASSERT_TRUE(rig.init(cfg));
    auto first = [&](int joint, double offset) {
        rectify_controller c;
        EXPECT_EQ(rectify_init(&c, &cfg), RECTIFY_OK);
        rectify_step_input in{};
        in.utime = kT0;
        in.has_measured = 1;
        in.measured[joint] = offset;
        rectify_step_output out{};
        return rectify_step(&c, &in, &out);
    };
    EXPECT_EQ(first(2, 0.99 * cfg.takeover_linear_m), RECTIFY_OK);
    EXPECT_EQ(first(2, 1.01 * cfg.takeover_linear_m), RECTIFY_E_STEP_TAKEOVER) << "linear";
    EXPECT_EQ(first(4, 0.99 * cfg.takeover_angular_rad), RECTIFY_OK);
    EXPECT_EQ(first(4, 1.01 * cfg.takeover_angular_rad), RECTIFY_E_STEP_TAKEOVER) << "angular";
    cfg.joint_bound_rad[5] = 0.01;
    EXPECT_EQ(first(5, 0.011), RECTIFY_E_STEP_TAKEOVER) << "joint correction bound";
    cfg.joint_bound_rad[5] = 0.35;
    cfg.joint_upper_rad[0] = 0.001;
    EXPECT_EQ(first(0, 0.001 + 0.5 * cfg.max_step_rad[0]), RECTIFY_OK) << "within a step of the limit";
    EXPECT_EQ(first(0, 0.001 + 2.0 * cfg.max_step_rad[0]), RECTIFY_E_STEP_TAKEOVER) << "outside the joint limit";
}

TEST_F(Safety, ResumeBeyondTheTakeoverBoundIsRefused)
{
    ASSERT_TRUE(rig.init(cfg));
    const double programmed[6] = {0, 0, 0, 0, 0, 0};
    double held[6] = {0.3, 0.3, 0.3, 0.3, 0.3, 0.3};
    rectify_controller before;
    std::memcpy(&before, &rig.ctl, sizeof before);
    EXPECT_EQ(rectify_resume(&rig.ctl, programmed, held, RECTIFY_AXIS_Y), RECTIFY_E_RESUME_BOUND);
    EXPECT_TRUE(unchanged_but_rejected(before, rig.ctl));
    std::fill(held, held + 6, 0.0);
    held[1] = 0.008; // the paper's D2 = -8 mm, held by the last controller: taken
    ASSERT_EQ(rectify_resume(&rig.ctl, programmed, held, RECTIFY_AXIS_Y), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_LE(largest_joint_move(rig.out.commanded, held), cfg.max_step_linear_m * (1 + 1e-12));
}

TEST_F(Safety, ServoGapHoldsThenMovesOnAtTheNormalRates)
{
    // Tracking with a 4 mm correction; then the steps stop for 3 s (a paused
    // process) while the sensor has gone silent. Before this contract the
    // sensor-loss fade had finished by the next step and the whole correction
    // dropped in one OK step; now the gap step holds the command, and the
    // correction then fades at the joint correction rate limit, within the
    // per-step bound.
    cfg.joint_rate_rad_s[1] = 0.01; // rad/s: 40 urad per step
    ASSERT_TRUE(rig.init(cfg));
    double x[kDim] = {0, 0.004, 0, 0, 0, 0};
    for (int k = 0; k < 2000; ++k) {
        if (k % 10 == 0) {
            ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_Y), RECTIFY_OK);
            x[1] *= 0.8;
        }
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    }
    const double held = rig.out.commanded[1];
    ASSERT_GT(held, 0.003);
    ASSERT_EQ(rig.step(3000000), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_SERVO_GAP);
    EXPECT_EQ(rig.out.commanded[1], held) << "a servo gap holds the command";
    EXPECT_EQ(rectify_get_stats(&rig.ctl)->servo_gaps, 1u);
    double prev = held;
    for (int k = 0; k < 20; ++k) {
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        EXPECT_NE(rig.out.state, RECTIFY_STATE_SERVO_GAP);
        EXPECT_LE(std::fabs(rig.out.commanded[1] - prev), cfg.joint_rate_rad_s[1] * 0.004 * (1 + 1e-9)) << k;
        prev = rig.out.commanded[1];
    }
    EXPECT_GT(prev, held - 21 * cfg.joint_rate_rad_s[1] * 0.004) << "the correction did not drop at once";
    EXPECT_LT(prev, held) << "... but it does fade (the sensor is lost)";
}

TEST_F(Safety, ServoGapWithoutRateLimitIsStillBoundedPerStep)
{
    // With the joint rate limit off, the per-step bound alone keeps the fade
    // after a gap from being one jump.
    for (int j = 0; j < kMaxJ; ++j) {
        cfg.joint_rate_rad_s[j] = INFINITY;
    }
    ASSERT_TRUE(rig.init(cfg));
    double x[kDim] = {0, 0.004, 0, 0, 0, 0};
    for (int k = 0; k < 3000; ++k) {
        if (k % 10 == 0) {
            ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_Y), RECTIFY_OK);
            x[1] *= 0.9;
        }
        ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    }
    const double held = rig.out.commanded[1];
    ASSERT_GT(held, 0.001);
    ASSERT_EQ(rig.step(2500000), RECTIFY_OK);
    ASSERT_EQ(rig.out.state, RECTIFY_STATE_SERVO_GAP);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_NEAR(held - rig.out.commanded[1], cfg.max_step_linear_m, 1e-15);
    EXPECT_NE(rig.out.limits & RECTIFY_LIMIT_COMMAND_STEP, 0u);
}

TEST_F(Safety, ShortStepsAreNotGaps)
{
    ASSERT_TRUE(rig.init(cfg));
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    ASSERT_EQ(rig.step(cfg.max_servo_gap_us), RECTIFY_OK);
    EXPECT_NE(rig.out.state, RECTIFY_STATE_SERVO_GAP) << "exactly max_servo_gap_us is still a step";
    ASSERT_EQ(rig.step(cfg.max_servo_gap_us + 1), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_SERVO_GAP);
}

TEST_F(Safety, GainsBeyondTheRangesAreRefused)
{
    // The runtime PARAMS: ki = 1e6, kp = 9 with ki = 1000 1/s, 1e300.
    ASSERT_TRUE(rig.init(cfg));
    double kp[kDim], ki[kDim];
    set_all(kp, 0.0);
    set_all(ki, 1e6);
    EXPECT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_E_CONFIG_GAIN);
    set_all(kp, 9.0);
    set_all(ki, 1000.0);
    EXPECT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_E_CONFIG_GAIN) << "1000 1/s = 40 per sample";
    set_all(kp, 1e300);
    set_all(ki, 1.0);
    EXPECT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_E_CONFIG_GAIN);
    // The edges: kp = RECTIFY_KP_MAX and 2 per sample are allowed.
    set_all(kp, RECTIFY_KP_MAX);
    set_all(ki, 2.0 / 0.04);
    EXPECT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_OK);
    rectify_config bad = cfg;
    bad.ki[3] = 2.0 / 0.04 * (1 + 1e-9);
    rectify_controller c;
    EXPECT_EQ(rectify_init(&c, &bad), RECTIFY_E_CONFIG_GAIN);
}

TEST_F(Safety, MotionBoundConfigurationIsChecked)
{
    rectify_controller c;
    rectify_config bad = cfg;
    bad.max_step_rad[5] = 0.0;
    EXPECT_EQ(rectify_init(&c, &bad), RECTIFY_E_CONFIG_MOTION_BOUND);
    bad = cfg;
    bad.max_step_linear_m = std::nan("");
    EXPECT_EQ(rectify_init(&c, &bad), RECTIFY_E_CONFIG_MOTION_BOUND);
    bad = cfg;
    bad.takeover_angular_rad = -1.0;
    EXPECT_EQ(rectify_init(&c, &bad), RECTIFY_E_CONFIG_MOTION_BOUND);
    bad = cfg;
    bad.max_servo_gap_us = bad.servo_period_us - 1;
    EXPECT_EQ(rectify_init(&c, &bad), RECTIFY_E_CONFIG_MOTION_BOUND);
    bad = cfg;
    bad.max_step_rad[7] = 0.0; // beyond n_joints: not used, not checked
    EXPECT_EQ(rectify_init(&c, &bad), RECTIFY_OK);
}

TEST_F(Safety, HugeJacobianIsAFaultWithFiniteOutputs)
{
    // Entries of 1e60 overflow J J^T: before, the step returned OK with an
    // infinite manipulability. Now it is a kinematics fault (the last good
    // correction held) and every output is finite.
    ASSERT_TRUE(rig.init(cfg));
    double x[kDim] = {0, 0.001, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_Y), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    for (int k = 0; k < kDim * 6; ++k) {
        kin.J[k] *= 1e60;
    }
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_KINEMATICS_FAULT);
    EXPECT_TRUE(std::isfinite(rig.out.manipulability));
    EXPECT_TRUE(std::isfinite(rig.out.damping));
    for (int j = 0; j < 6; ++j) {
        EXPECT_TRUE(std::isfinite(rig.out.commanded[j]));
    }
}

TEST_F(Safety, OverflowingResultIsRefusedNotReturned)
{
    // Finite inputs whose difference is not: the program jumps from -1e308
    // to +1e308. Before, such a step returned OK with an infinite or NaN
    // correction; now it is refused and the last good output handed back.
    ASSERT_TRUE(rig.init(cfg));
    rig.q[0] = -1e308;
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const rectify_step_output last_good = rig.out;
    rig.q[0] = 1e308;
    rectify_controller before;
    std::memcpy(&before, &rig.ctl, sizeof before);
    EXPECT_EQ(rig.step(kServoUs), RECTIFY_E_STEP_OVERFLOW);
    EXPECT_TRUE(unchanged_but_rejected(before, rig.ctl));
    EXPECT_EQ(std::memcmp(&rig.out, &last_good, sizeof last_good), 0) << "the last good output is handed back";
    // The same jump across a servo gap.
    EXPECT_EQ(rig.step(cfg.max_servo_gap_us + kServoUs), RECTIFY_E_STEP_OVERFLOW);
}

TEST(SafetyJacobian, FarFromTheProgramTheBoundIsMeasuredWhereTheCommandIs)
{
    // A planar 2-link arm whose command is far from the program (catching up
    // after a takeover): the step's Jacobian is taken at the program, where
    // the tip is much closer to joint 0 than it is at the command. The bound
    // must hold for the real move, so it is measured through a second
    // Jacobian at the command in effect: each exact move (forward
    // kinematics) is within the bound.
    Planar2 arm;
    rectify_config cfg = open_config(2, planar2_callback, &arm);
    cfg.task_axes = RECTIFY_AXIS_X | RECTIFY_AXIS_Y;
    cfg.max_step_linear_m = 1e-4;
    cfg.max_step_angular_rad = INFINITY; // the angular row of this callback is zero
    rectify_controller ctl;
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    rectify_step_input in{};
    rectify_step_output out{};
    in.utime = kT0;
    in.has_measured = 1;
    in.measured[0] = 0.0;
    in.measured[1] = 0.2; // arm nearly stretched: the tip 1.19 m from joint 0
    in.programmed[0] = 0.3;
    in.programmed[1] = 2.6; // folded: the tip 0.32 m from joint 0
    auto tip = [&](const double *q) {
        return std::array<double, 2>{arm.l1 * std::cos(q[0]) + arm.l2 * std::cos(q[0] + q[1]),
                                     arm.l1 * std::sin(q[0]) + arm.l2 * std::sin(q[0] + q[1])};
    };
    double prev[2] = {in.measured[0], in.measured[1]};
    for (int k = 0; k < 50; ++k) {
        arm.calls = 0;
        ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
        ASSERT_NE(out.limits & RECTIFY_LIMIT_COMMAND_STEP, 0u);
        EXPECT_EQ(arm.calls, 2) << "the second Jacobian, at the command in effect";
        const auto a = tip(prev), b = tip(out.commanded);
        EXPECT_LE(std::hypot(b[0] - a[0], b[1] - a[1]), cfg.max_step_linear_m * (1 + 1e-6)) << "step " << k;
        EXPECT_GT(std::hypot(b[0] - a[0], b[1] - a[1]), 0.99 * cfg.max_step_linear_m) << "and not much less";
        prev[0] = out.commanded[0];
        prev[1] = out.commanded[1];
        in.utime += kServoUs;
        in.has_measured = 0;
    }
}

TEST_F(Safety, TargetSoFarThatItsMeasureOverflowsDoesNotMove)
{
    // Found by fuzz_librectify: programmed joints of +-1.8e308 on two joints
    // whose Jacobian entries have opposite signs made J d = inf - inf = NaN,
    // which no comparison caught, and the command moved 0.1 rad (117 m at
    // that Jacobian's scale). A move the library cannot measure is no move.
    kin.at(0, 0) = 400.0;
    kin.at(0, 1) = 700.0;
    cfg.max_step_rad[0] = cfg.max_step_rad[1] = INFINITY;
    ASSERT_TRUE(rig.init(cfg));
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    const rectify_step_output before = rig.out;
    rig.q[0] = 1.79e308;
    rig.q[1] = -1.79e308;
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.commanded[0], before.commanded[0]);
    EXPECT_EQ(rig.out.commanded[1], before.commanded[1]);
    EXPECT_NE(rig.out.limits & RECTIFY_LIMIT_COMMAND_STEP, 0u);
}

// ------------------------------------------------- bound by forward kinematics

// A spatial 6R arm (axes z, y, y, x, y, x, offsets along x and z, as an
// industrial wrist arm) whose forward kinematics and geometric Jacobian agree
// exactly, so the true move of a step can be measured.
struct Spatial6 {
    int fk_calls = 0;
    bool fk_fails = false;
    int fk_fails_every = 0; // > 0: every this many-th call fails
    static constexpr int kAxis[6] = {2, 1, 1, 0, 1, 0};
    static constexpr double kOffset[6][3] = {{0, 0, 0.43}, {0.18, 0, 0}, {0, 0, 0.58},
                                             {0, 0, 0.16}, {0.64, 0, 0}, {0.12, 0, 0}};

    // Frames of the joints (origin, rotation row-major) and of the tip.
    void frames(const double *q, double origin[7][3], double rot[7][9]) const
    {
        double r[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, p[3] = {0, 0, 0};
        for (int j = 0; j < 6; ++j) {
            for (int k = 0; k < 3; ++k) {
                p[k] += r[k * 3 + 0] * kOffset[j][0] + r[k * 3 + 1] * kOffset[j][1] + r[k * 3 + 2] * kOffset[j][2];
            }
            std::memcpy(origin[j], p, sizeof p);
            const int a = (kAxis[j] + 1) % 3, b = (kAxis[j] + 2) % 3;
            const double c = std::cos(q[j]), s = std::sin(q[j]);
            for (int row = 0; row < 3; ++row) {
                const double ra = r[row * 3 + a], rb = r[row * 3 + b];
                r[row * 3 + a] = c * ra + s * rb;
                r[row * 3 + b] = c * rb - s * ra;
            }
            std::memcpy(rot[j], r, sizeof r);
        }
        const double tool[3] = {0.1, 0.0, -0.05};
        for (int k = 0; k < 3; ++k) {
            origin[6][k] = p[k] + r[k * 3 + 0] * tool[0] + r[k * 3 + 1] * tool[1] + r[k * 3 + 2] * tool[2];
        }
        std::memcpy(rot[6], r, sizeof r);
    }

    static int jacobian(void *user, const double *q, int n, double *jac)
    {
        if (n != 6) {
            return -1;
        }
        double origin[7][3], rot[7][9];
        static_cast<Spatial6 *>(user)->frames(q, origin, rot);
        for (int j = 0; j < 6; ++j) {
            double z[3], d[3];
            for (int k = 0; k < 3; ++k) {
                z[k] = rot[j][k * 3 + kAxis[j]];
                d[k] = origin[6][k] - origin[j][k];
            }
            jac[j * 6 + 0] = z[1] * d[2] - z[2] * d[1];
            jac[j * 6 + 1] = z[2] * d[0] - z[0] * d[2];
            jac[j * 6 + 2] = z[0] * d[1] - z[1] * d[0];
            jac[j * 6 + 3] = z[0];
            jac[j * 6 + 4] = z[1];
            jac[j * 6 + 5] = z[2];
        }
        return 0;
    }

    static int forward(void *user, const double *q, int n, double p[3], double r[9])
    {
        if (n != 6) {
            return -1;
        }
        auto *arm = static_cast<Spatial6 *>(user);
        ++arm->fk_calls;
        if (arm->fk_fails || (arm->fk_fails_every > 0 && arm->fk_calls % arm->fk_fails_every == 0)) {
            return 1;
        }
        arm->pose(q, p, r);
        return 0;
    }

    void pose(const double *q, double p[3], double r[9]) const
    {
        double origin[7][3], rot[7][9];
        frames(q, origin, rot);
        std::memcpy(p, origin[6], sizeof origin[6]);
        std::memcpy(r, rot[6], sizeof rot[6]);
    }
};

// The angle of the rotation from a to b (row-major), from the skew part of
// a^T b and its trace: exact enough for the small angles of one step.
double rotation_between(const double *a, const double *b)
{
    double m[3][3] = {};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            for (int k = 0; k < 3; ++k) {
                m[i][j] += a[k * 3 + i] * b[k * 3 + j];
            }
        }
    }
    const double sin_angle = 0.5 * std::hypot(m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]);
    return std::atan2(sin_angle, 0.5 * (m[0][0] + m[1][1] + m[2][2] - 1.0));
}

// The largest true moves (forward kinematics, as fractions of the linear and
// angular bounds) between consecutive commands while the command catches up
// with programs that jump or run ahead of the bound, over fixed seeds.
struct TrueMoves {
    double linear = 0.0, angular = 0.0;
    int limited_steps = 0;
    int tool_pose_wrong = 0; // steps whose out.tool_position is not the command's, bit for bit
    int tool_unknown = 0;    // steps without a tool position (its forward kinematics failed)
};

TrueMoves catch_up_moves(const bool with_fk, Spatial6 &arm)
{
    TrueMoves worst;
    std::mt19937_64 rng(20261222);
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    for (int trial = 0; trial < 40; ++trial) {
        rectify_config cfg;
        rectify_config_default(&cfg, 6);
        cfg.jacobian = Spatial6::jacobian;
        cfg.forward_kinematics = with_fk ? Spatial6::forward : nullptr;
        cfg.user = &arm;
        cfg.max_step_angular_rad = 2e-4; // both frame bounds act, on different trials
        rectify_controller ctl;
        EXPECT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
        rectify_step_input in{};
        rectify_step_output out{};
        double q0[6], v[6];
        for (int j = 0; j < 6; ++j) {
            q0[j] = 0.8 * uni(rng) + (j == 2 ? -0.6 : 0.0) + (j == 4 ? 0.8 : 0.0);
            v[j] = uni(rng);
        }
        // Even trials: a jump of up to 0.02 rad a joint; odd ones: a program
        // running 1.5 bounds a step for a while, so the step's Jacobian is
        // taken close to (within 1e-4 rad of) where the move starts.
        const bool jump = trial % 2 == 0;
        in.utime = kT0;
        double prev_p[3], prev_r[9];
        for (int k = 0; k < 120; ++k) {
            for (int j = 0; j < 6; ++j) {
                const double ramp = jump ? (k > 0 ? 0.02 : 0.0) : 2.5e-5 * std::min(k, 60);
                in.programmed[j] = q0[j] + ramp * v[j];
            }
            EXPECT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK) << "trial " << trial << " step " << k;
            double p[3], r[9];
            arm.pose(out.commanded, p, r);
            const bool tool_known = out.tool_position[0] != 0.0 || out.tool_position[1] != 0.0 ||
                                    out.tool_position[2] != 0.0; // 0 when its forward kinematics failed
            worst.tool_pose_wrong += with_fk && tool_known && std::memcmp(out.tool_position, p, sizeof p) != 0;
            worst.tool_unknown += with_fk && !tool_known;
            if (k > 0) {
                const double lin =
                    std::sqrt((p[0] - prev_p[0]) * (p[0] - prev_p[0]) + (p[1] - prev_p[1]) * (p[1] - prev_p[1]) +
                              (p[2] - prev_p[2]) * (p[2] - prev_p[2]));
                const double ang = rotation_between(prev_r, r);
                worst.linear = std::max(worst.linear, lin / cfg.max_step_linear_m);
                worst.angular = std::max(worst.angular, ang / cfg.max_step_angular_rad);
                worst.limited_steps += (out.limits & RECTIFY_LIMIT_COMMAND_STEP) != 0u;
            }
            std::memcpy(prev_p, p, sizeof p);
            std::memcpy(prev_r, r, sizeof r);
            in.utime += kServoUs;
        }
    }
    return worst;
}

TEST(SafetyForwardKinematics, WithItTheTrueMoveIsWithinTheBound)
{
    // Through the Jacobian alone the bound holds to first order: the true
    // move of a step at the bound comes out a few 1e-5 longer (this arm
    // shows it first). With the forward kinematics given, a step near the
    // bound is measured by it too and held to the bound exactly.
    Spatial6 arm;
    const TrueMoves first_order = catch_up_moves(false, arm);
    EXPECT_GT(std::max(first_order.linear, first_order.angular), 1.0 + 1e-7)
        << "the case no longer shows the first-order shortfall the check below guards";
    arm.fk_calls = 0;
    const TrueMoves exact = catch_up_moves(true, arm);
    EXPECT_LE(exact.linear, 1.0 + 1e-12);
    EXPECT_LE(exact.angular, 1.0 + 1e-12);
    EXPECT_GT(exact.linear, 0.999) << "and the command still moves at the bound";
    EXPECT_GT(exact.limited_steps, 1000);
    // A step: its tool position. A limited step adds the one at `from` and
    // two tries at most (not the four allowed), and its tool position is the
    // last try's, not taken again (10431 calls here when it was).
    EXPECT_LE(arm.fk_calls, 40 * 120 + 2 * exact.limited_steps);
    EXPECT_EQ(exact.tool_pose_wrong, 0) << "out.tool_position is the forward kinematics of out.commanded";
}

TEST(SafetyForwardKinematics, ATryThatFailsLeavesNoStalePoseForTheCommand)
{
    // The tool position of a limited step comes from the bound's last try
    // when that try measured the command itself. A forward kinematics failing
    // now and then (every 3rd call) makes tries fail after a first one that
    // scaled the move: the command is then at the scale before that, and its
    // pose must be taken again, not the first try's reused.
    Spatial6 arm;
    arm.fk_fails_every = 3;
    const TrueMoves moves = catch_up_moves(true, arm);
    EXPECT_GT(moves.limited_steps, 1000);
    EXPECT_GT(moves.tool_unknown, 100) << "the failures must reach the tool pose too";
    EXPECT_EQ(moves.tool_pose_wrong, 0);
}

TEST(SafetyForwardKinematics, WhenItFailsTheFirstOrderBoundStands)
{
    Spatial6 arm;
    const TrueMoves first_order = catch_up_moves(false, arm);
    arm.fk_fails = true;
    const TrueMoves failing = catch_up_moves(true, arm);
    EXPECT_EQ(failing.linear, first_order.linear);
    EXPECT_EQ(failing.angular, first_order.angular);
    EXPECT_EQ(failing.limited_steps, first_order.limited_steps);
}

// Where the per-step bound's Jacobian is taken, relative to where the move
// starts (`from`), and which way the move goes.
enum class FarCase {
    kFarAnyWay,          // at the programmed joints, 0.01-0.1 rad away; a random direction
    kFarTurning,         // the same, a move of large joint steps that mostly turns the frame
    kAtFromTurning,      // at `from` itself, the same move (second order only: its own curvature)
    kFaultStaleJacobian, // a kinematics fault: the last good Jacobian, taken 0.01-0.1 rad away
};

// The worst true move (forward kinematics), as a fraction of the linear or
// the angular bound, of steps the per-step bound let through, over 40
// configurations and moves of 0.9-1.0 bounds as measured by the Jacobian
// given to it (so the bound itself hardly acts, and what it does not
// measure again stands).
double worst_true_move(const FarCase which, const bool with_fk)
{
    Spatial6 arm;
    std::mt19937_64 rng(20261225 + static_cast<int>(which));
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    cfg.jacobian = Spatial6::jacobian;
    cfg.forward_kinematics = with_fk ? Spatial6::forward : nullptr;
    cfg.user = &arm;
    const bool turning = which == FarCase::kFarTurning || which == FarCase::kAtFromTurning;
    if (turning) {
        cfg.max_step_angular_rad = 0.05; // joint steps of 4 mrad pass it: the linear bound decides
    }
    double worst = 0.0;
    for (int trial = 0; trial < 40; ++trial) {
        double programmed[6], from[6], d[6], jac[36], at[6], d_lin[6] = {};
        const double away = which == FarCase::kAtFromTurning ? 0.0 : 0.01 + 0.09 * (trial % 10) / 9.0;
        for (int j = 0; j < 6; ++j) {
            programmed[j] = 0.8 * uni(rng) + (j == 2 ? -0.6 : 0.0) + (j == 4 ? 0.8 : 0.0);
            from[j] = programmed[j] + away * uni(rng);
            d[j] = uni(rng);
            at[j] = which == FarCase::kAtFromTurning ? from[j] : programmed[j];
        }
        EXPECT_EQ(Spatial6::jacobian(&arm, at, 6, jac), 0);
        if (turning) {
            // d less its part that moves the origin (d - J_lin^T (J_lin J_lin^T)^-1 J_lin d), 4 mrad at
            // its largest joint, plus d_lin = J_lin^T (J_lin J_lin^T)^-1 u for a unit linear move u.
            double g[3][3] = {}, v[3] = {}, inv[3][3];
            for (int r = 0; r < 3; ++r) {
                for (int j = 0; j < 6; ++j) {
                    v[r] += jac[j * 6 + r] * d[j];
                    for (int c = 0; c < 3; ++c) {
                        g[r][c] += jac[j * 6 + r] * jac[j * 6 + c];
                    }
                }
            }
            const double det = g[0][0] * (g[1][1] * g[2][2] - g[1][2] * g[2][1]) -
                               g[0][1] * (g[1][0] * g[2][2] - g[1][2] * g[2][0]) +
                               g[0][2] * (g[1][0] * g[2][1] - g[1][1] * g[2][0]);
            for (int r = 0; r < 3; ++r) {
                for (int c = 0; c < 3; ++c) {
                    const int r1 = (c + 1) % 3, r2 = (c + 2) % 3, c1 = (r + 1) % 3, c2 = (r + 2) % 3;
                    inv[r][c] = (g[r1][c1] * g[r2][c2] - g[r1][c2] * g[r2][c1]) / det;
                }
            }
            double u[3] = {uni(rng), uni(rng), uni(rng)}, largest = 0.0;
            const double un = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
            for (int j = 0; j < 6; ++j) {
                for (int r = 0; r < 3; ++r) {
                    for (int c = 0; c < 3; ++c) {
                        d[j] -= jac[j * 6 + r] * inv[r][c] * v[c];
                        d_lin[j] += jac[j * 6 + r] * inv[r][c] * u[c] / un;
                    }
                }
                largest = std::max(largest, std::fabs(d[j]));
            }
            for (int j = 0; j < 6; ++j) {
                d[j] *= 0.004 / largest;
            }
        }
        double lin = 0.0, ang = 0.0, row_norm2[2] = {0.0, 0.0};
        {
            double v[6] = {};
            for (int j = 0; j < 6; ++j) {
                for (int i = 0; i < 6; ++i) {
                    v[i] += jac[j * 6 + i] * d[j];
                    row_norm2[i < 3 ? 0 : 1] += jac[j * 6 + i] * jac[j * 6 + i];
                }
            }
            lin = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / cfg.max_step_linear_m;
            ang = std::sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5]) / cfg.max_step_angular_rad;
        }
        double p0[3], r0[9];
        arm.pose(from, p0, r0);
        for (double x = 0.9; x <= 1.0; x += 0.0025) {
            rectify_step_output o{};
            for (int j = 0; j < 6; ++j) {
                o.commanded[j] =
                    from[j] + (turning ? d[j] + d_lin[j] * x * cfg.max_step_linear_m : d[j] * x / std::max(lin, ang));
                o.correction[j] = o.commanded[j] - programmed[j];
            }
            rectify_fk_pose pose{};
            if (which == FarCase::kFaultStaleJacobian) {
                rectify_limit_command_step(&cfg, from, jac, nullptr, nullptr, programmed, &o, &pose);
            } else {
                rectify_limit_command_step(&cfg, from, jac, row_norm2, at, programmed, &o, &pose);
            }
            double p[3], r[9];
            arm.pose(o.commanded, p, r);
            const double moved = std::sqrt((p[0] - p0[0]) * (p[0] - p0[0]) + (p[1] - p0[1]) * (p[1] - p0[1]) +
                                           (p[2] - p0[2]) * (p[2] - p0[2]));
            worst =
                std::max({worst, moved / cfg.max_step_linear_m, rotation_between(r0, r) / cfg.max_step_angular_rad});
        }
    }
    return worst;
}

// The move of a step is measured through the step's Jacobian, taken at the
// programmed joints (RECTIFY_JACOBIAN_AT_PROGRAMMED), while it starts from the
// command in effect, which a large correction holds far from them. In 0.4.5
// a move the bound did not act on by that Jacobian was not measured again;
// with the forward kinematics given, the worst true moves here were 1.085
// bounds (and 0.100134 mm against 0.1 mm in rectify-controller catching up
// after a servo gap with a 0.038 rad correction); 2.02 for a move of large
// joint steps that mostly turns the frame (4 mrad, the angular bound opened
// to let it), its origin's move measured at 0.9-1.0 of the linear bound;
// 1.016 for that move measured where it starts (its own curvature); 1.038 on
// a kinematics fault (the last good Jacobian, taken elsewhere). Now what
// first order may miss is added before a move is judged clear of a bound,
// and the forward kinematics has the last word.
TEST(SafetyForwardKinematics, WhatFirstOrderMayMissIsMeasuredAgain)
{
    for (const FarCase which :
         {FarCase::kFarAnyWay, FarCase::kFarTurning, FarCase::kAtFromTurning, FarCase::kFaultStaleJacobian}) {
        SCOPED_TRACE("case " + std::to_string(static_cast<int>(which)));
        const double exact = worst_true_move(which, true);
        EXPECT_LE(exact, 1.0 + 1e-12) << "the worst true move, in bounds, with the forward kinematics";
        EXPECT_GT(exact, 0.9) << "and the moves still come near the bound";
    }
    // Through the Jacobian alone, a move far from where the step's Jacobian
    // was taken is measured again where it starts: first order there.
    EXPECT_LE(worst_true_move(FarCase::kFarAnyWay, false), 1.0 + 1e-3);
}

// The common step is judged clear of the bound without J (sd): by
// |J_lin sd| <= |J_lin|_F |sd| through the step's Jacobian, with what first
// order may miss from where that was taken. Here the move starts with the
// elbow up to 1.5 rad from where the Jacobian was taken (a large correction),
// along the one joint whose lever there is longest, at 0.95 of the bound by
// the Frobenius norm there; only poses where that lever is over 1.06 of it
// count (1.06 * 0.95 > 1), so the move is truly over the bound. Without the
// miss term, the cheap test lets them through.
TEST(SafetyForwardKinematics, TheCheapClearTestCountsWhatFirstOrderMayMiss)
{
    Spatial6 arm;
    std::mt19937_64 rng(20261226);
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    cfg.jacobian = Spatial6::jacobian;
    cfg.forward_kinematics = Spatial6::forward;
    cfg.user = &arm;
    cfg.max_step_angular_rad = 0.05; // the linear bound decides
    const auto moved = [&](const double *q0, const double *q1) {
        double p0[3], r0[9], p1[3], r1[9];
        arm.pose(q0, p0, r0);
        arm.pose(q1, p1, r1);
        return std::sqrt((p1[0] - p0[0]) * (p1[0] - p0[0]) + (p1[1] - p0[1]) * (p1[1] - p0[1]) +
                         (p1[2] - p0[2]) * (p1[2] - p0[2])) /
               cfg.max_step_linear_m;
    };
    int cases = 0;
    double worst_unbounded = 0.0, best_unbounded = INFINITY, worst_let_through = 0.0;
    for (int trial = 0; trial < 2000 && cases < 50; ++trial) {
        double at[6], from[6], jac[36], jac_from[36], row_norm2[2] = {0.0, 0.0};
        for (int j = 0; j < 6; ++j) {
            at[j] = 3.0 * uni(rng);
            from[j] = at[j];
        }
        from[2] += 1.5 * uni(rng);
        ASSERT_EQ(Spatial6::jacobian(&arm, at, 6, jac), 0);
        ASSERT_EQ(Spatial6::jacobian(&arm, from, 6, jac_from), 0);
        int k = 0;
        double lever = 0.0;
        for (int j = 0; j < 6; ++j) {
            double column2 = 0.0;
            for (int i = 0; i < 3; ++i) {
                row_norm2[0] += jac[j * 6 + i] * jac[j * 6 + i];
                row_norm2[1] += jac[j * 6 + 3 + i] * jac[j * 6 + 3 + i];
                column2 += jac_from[j * 6 + i] * jac_from[j * 6 + i];
            }
            if (std::sqrt(column2) > lever) {
                lever = std::sqrt(column2);
                k = j;
            }
        }
        if (lever < 1.06 * std::sqrt(row_norm2[0])) {
            continue;
        }
        ++cases;
        rectify_step_output o{};
        std::memcpy(o.commanded, from, sizeof from);
        o.commanded[k] += 0.95 * cfg.max_step_linear_m / std::sqrt(row_norm2[0]);
        for (int j = 0; j < 6; ++j) {
            o.correction[j] = o.commanded[j] - at[j];
        }
        double unbounded[6];
        std::memcpy(unbounded, o.commanded, sizeof unbounded);
        worst_unbounded = std::max(worst_unbounded, moved(from, unbounded));
        best_unbounded = std::min(best_unbounded, moved(from, unbounded));
        rectify_fk_pose pose{};
        rectify_limit_command_step(&cfg, from, jac, row_norm2, at, at, &o, &pose);
        worst_let_through = std::max(worst_let_through, moved(from, o.commanded));
    }
    EXPECT_EQ(cases, 50);
    EXPECT_GT(worst_unbounded, 1.0) << "the moves are truly over the bound";
    EXPECT_GT(best_unbounded, 1.0) << "every one of them";
    EXPECT_LE(worst_let_through, 1.0 + 1e-9) << "and none of them passes it";
}

// A Jacobian the same everywhere, its six linear columns parallel: the
// Frobenius bound is then exact, and what first order may miss decides alone.
struct ConstantArm {
    double jac[36] = {};
    int jacobian_calls = 0, fk_calls = 0;
    ConstantArm()
    {
        for (int j = 0; j < 6; ++j) {
            jac[j * 6 + 0] = 0.5;
            jac[j * 6 + 5] = 1.0;
        }
    }
    static int jacobian(void *user, const double * /*q*/, int n, double *jac)
    {
        auto *arm = static_cast<ConstantArm *>(user);
        ++arm->jacobian_calls;
        if (n != 6) {
            return -1;
        }
        std::memcpy(jac, arm->jac, sizeof arm->jac);
        return 0;
    }
    static int forward(void *user, const double *q, int n, double p[3], double r[9])
    {
        auto *arm = static_cast<ConstantArm *>(user);
        ++arm->fk_calls;
        p[0] = p[1] = p[2] = 0.0;
        for (int j = 0; j < n; ++j) {
            p[0] += arm->jac[j * 6 + 0] * q[j];
        }
        for (int k = 0; k < 9; ++k) {
            r[k] = k % 4 == 0 ? 1.0 : 0.0;
        }
        return 0;
    }
};

// The rule at its edge: a move that comes within 1 % of the bound counting
// C |d|_1 (|dq|_1 + |d|_1 / 2), dq from where the step's Jacobian was taken
// summed over the joints, is measured again (here: through a second Jacobian
// where it starts); one clear of it by that count is not. A miss term that
// took the largest joint's distance, not the sum, would pass "spread".
TEST(SafetyForwardKinematics, WhatFirstOrderMayMissCountsEveryJointsDistance)
{
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    cfg.jacobian = ConstantArm::jacobian;
    cfg.forward_kinematics = ConstantArm::forward;
    cfg.max_step_angular_rad = 0.05; // the linear bound decides
    const double bound = cfg.max_step_linear_m, c = std::sqrt(1.5), row_norm2[2] = {1.5, 6.0};
    const double delta = 0.95 * 0.99 * bound / 3.0; // each joint's move: |J_lin d| = 3 delta = c |d|_2
    const struct {
        const char *name;
        double offset; // of each joint from where the Jacobian was taken ...
        int joints;    // ... on this many of them
        bool measured_again;
    } cases[] = {
        {"none", 0.0, 0, false},
        {"spread: 0.01 rad on each joint", 0.01, 6, true},
        {"the same sum on one joint", 0.06, 1, true},
        {"spread, ten times less", 0.001, 6, false},
    };
    for (const auto &k : cases) {
        SCOPED_TRACE(k.name);
        ConstantArm arm;
        cfg.user = &arm;
        double from[6], at[6];
        rectify_step_output o{};
        for (int j = 0; j < 6; ++j) {
            from[j] = 0.1 * (j + 1);
            at[j] = from[j] - (j < k.joints ? k.offset : 0.0);
            o.commanded[j] = from[j] + delta;
            o.correction[j] = o.commanded[j] - at[j];
        }
        const double l1 = 6.0 * delta, away = k.offset * k.joints;
        const bool near = c * (std::sqrt(6.0) * delta + l1 * (away + 0.5 * l1)) > 0.99 * bound;
        ASSERT_EQ(near, k.measured_again) << "the case is on the side of the rule it names";
        rectify_fk_pose pose{};
        rectify_limit_command_step(&cfg, from, arm.jac, row_norm2, at, at, &o, &pose);
        EXPECT_EQ(arm.jacobian_calls, k.measured_again ? 1 : 0);
        for (int j = 0; j < 6; ++j) {
            EXPECT_EQ(o.commanded[j], from[j] + delta) << "a move within the bound is made whole";
        }
    }
}

// Row norms the solve did not know (-1, either of them) are not taken for a
// clear move: the bound measures it through the Jacobian.
TEST(SafetyForwardKinematics, UnknownRowNormsAreNotTakenForAClearMove)
{
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    double jac[36] = {}, from[6] = {}, programmed[6] = {};
    for (int j = 0; j < 6; ++j) {
        jac[j * 6 + j] = 0.5;
    }
    for (const double unknown : {-1.0, -1e-300}) {
        for (int which = 0; which < 2; ++which) {
            double row_norm2[2] = {0.0, 0.0};
            row_norm2[which] = unknown;
            rectify_step_output o{};
            o.commanded[3] = 0.004; // 2 mrad of rotation against 1 mrad
            o.correction[3] = 0.004;
            rectify_fk_pose pose{};
            rectify_limit_command_step(&cfg, from, jac, row_norm2, from, programmed, &o, &pose);
            EXPECT_NEAR(o.commanded[3], 0.002, 1e-12) << "row " << which << " norm " << unknown;
            EXPECT_NE(o.limits & RECTIFY_LIMIT_COMMAND_STEP, 0u);
        }
    }
}

// ------------------------------------------------------------ sensor stream

struct Stream : Safety {
    // `us` of servo steps at the servo rate (one long step would be a gap).
    void advance(int64_t us)
    {
        for (int64_t done = 0; done < us; done += kServoUs) {
            ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
        }
    }

    rectify_measurement sample(uint32_t seq, int64_t t, double y = 0.001) const
    {
        rectify_measurement m{};
        m.seq = seq;
        m.capture_utime = t;
        m.valid_mask = RECTIFY_AXIS_Y;
        m.x_error[1] = y;
        return m;
    }
};

TEST_F(Stream, JumpedSequenceNumberIsRejectedAndTheStreamGoesOn)
{
    // The seq 2^31 - 10: before, it was accepted as "newer" and every
    // later sample was rejected as older, for good.
    ASSERT_TRUE(rig.init(cfg));
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    rectify_measurement m = sample(100, rig.t);
    ASSERT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    advance(40000);
    m = sample(100 + 0x7FFFFFF6u, rig.t);
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_E_MEAS_SEQ_JUMP);
    advance(40000);
    m = sample(102, rig.t); // one sample lost meanwhile: fine
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    advance(40000);
    m = sample(103, rig.t);
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    EXPECT_EQ(rectify_get_stats(&rig.ctl)->seq_resyncs, 0u);
}

TEST_F(Stream, DropoutsWithinTheirTimeAreNotJumps)
{
    ASSERT_TRUE(rig.init(cfg));
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    rectify_measurement m = sample(1, rig.t);
    ASSERT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    advance(2000000); // 2 s of silence: 50 samples lost
    m = sample(52, rig.t);
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
}

TEST_F(Stream, RestartedSensorResynchronisesOnItsSecondSample)
{
    // A sensor restarted: its sequence starts again at 0 while time goes on.
    ASSERT_TRUE(rig.init(cfg));
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    rectify_measurement m = sample(5000, rig.t);
    ASSERT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    advance(40000);
    m = sample(0, rig.t);
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_E_MEAS_OUT_OF_ORDER);
    advance(40000);
    m = sample(1, rig.t, 0.002);
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK) << "continues the restarted stream";
    EXPECT_EQ(rectify_get_stats(&rig.ctl)->seq_resyncs, 1u);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_EQ(rig.out.x_error[1], 0.002);
    // ... and the old numbering is now the stranger.
    advance(40000);
    m = sample(5001, rig.t);
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_E_MEAS_SEQ_JUMP);
}

TEST_F(Stream, SampleFromTheFarFutureBeforeTheFirstStepDoesNotEndTheStream)
{
    // Before any step there is no clock to call a capture "future": a sample
    // stamped 1e15 us is taken. The real samples after it are older; the
    // second one re-synchronises, and integrates over a nominal period (never
    // a negative interval).
    ASSERT_TRUE(rig.init(cfg));
    rectify_measurement m = sample(7, 1000000000000000);
    ASSERT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    m = sample(1, rig.t);
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_E_MEAS_OUT_OF_ORDER);
    advance(40000);
    const double integral_before = rig.out.integral[1];
    m = sample(2, rig.t);
    ASSERT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    EXPECT_NEAR(rig.out.integral[1] - integral_before, cfg.ki[1] * 0.001 * 0.04, 1e-15);
    EXPECT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
}

TEST_F(Stream, InterleavedForgedSamplesNeverTakeOverTheStream)
{
    // A forger sending its own consistent numbering between the real
    // samples: each forged sample is the candidate, but every real one
    // continues the stream first, so the forged numbering never wins.
    ASSERT_TRUE(rig.init(cfg));
    ASSERT_EQ(rig.step(kServoUs), RECTIFY_OK);
    rectify_measurement m = sample(10, rig.t);
    ASSERT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    for (uint32_t k = 0; k < 20; ++k) {
        advance(20000);
        m = sample(1000000 + k, rig.t - 1, 0.03);
        EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_E_MEAS_SEQ_JUMP);
        advance(20000);
        m = sample(11 + k, rig.t);
        EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK) << k;
    }
    EXPECT_EQ(rectify_get_stats(&rig.ctl)->seq_resyncs, 0u);
}

// ------------------------------------------------------------ property

// Random arms (the identity scaled and rotated at random), programmed paths
// that jump, steps with gaps, resumes from random held joints, Jacobian
// faults, and every bound on: no OK step moves the command more than the
// per-step bound from the command in effect. Case count as the other
// property tests (RECTIFY_PROPERTY_CASES).
TEST(SafetyProperty, NoInputMovesTheCommandBeyondTheBound)
{
    const char *env = std::getenv("RECTIFY_PROPERTY_CASES");
    const long cases = env ? std::max(1L, std::atol(env)) : 200;
    long ok_steps = 0, limited = 0, gaps = 0, refused = 0;
    for (long k = 0; k < cases; ++k) {
        std::mt19937_64 r(90210 + static_cast<uint64_t>(k));
        auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(r); };
        MatrixKin kin;
        const int n = 6;
        for (int i = 0; i < kDim * n; ++i) {
            kin.J[i] = uni(-1.5, 1.5);
        }
        rectify_config cfg;
        rectify_config_default(&cfg, n);
        cfg.jacobian = matrix_jacobian;
        cfg.user = &kin;
        cfg.max_step_linear_m = std::pow(10.0, uni(-5, -3));
        cfg.max_step_angular_rad = std::pow(10.0, uni(-4, -2));
        for (int j = 0; j < n; ++j) {
            cfg.max_step_rad[j] = std::pow(10.0, uni(-4, -2));
            cfg.joint_rate_rad_s[j] = uni(0, 1) < 0.3 ? INFINITY : std::pow(10.0, uni(-2, 0.5));
        }
        set_all(cfg.kp, uni(-0.5, 2.0));
        set_all(cfg.ki, uni(0.0, 40.0));
        cfg.fault_policy = uni(0, 1) < 0.5 ? RECTIFY_FAULT_HOLD_CORRECTION : RECTIFY_FAULT_HOLD_COMMAND;
        cfg.mode = uni(0, 1) < 0.3 ? RECTIFY_MODE_PREDICTIVE : RECTIFY_MODE_PI;
        rectify_controller ctl;
        ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
        double q[kMaxJ] = {}, held[kMaxJ] = {};
        for (int j = 0; j < n; ++j) {
            q[j] = uni(-1, 1);
            held[j] = q[j] + uni(-0.02, 0.02);
        }
        const bool resumed =
            uni(0, 1) < 0.5 && rectify_resume(&ctl, q, held, RECTIFY_AXIS_Y | RECTIFY_AXIS_Z) == RECTIFY_OK;
        double in_effect[kMaxJ];
        bool have = resumed;
        if (resumed) {
            for (int j = 0; j < n; ++j) {
                in_effect[j] = held[j];
            }
        }
        int64_t t = kT0;
        uint32_t seq = 0;
        bool have_good_jacobian = false; // before one, a fault step is bounded per joint only
        for (int it = 0; it < 1500; ++it) {
            const double u = uni(0, 1);
            if (u < 0.1) {
                rectify_measurement m{};
                m.seq = ++seq;
                m.capture_utime = t - 120000;
                m.valid_mask = RECTIFY_AXIS_Y | RECTIFY_AXIS_Z;
                m.x_error[1] = uni(-0.02, 0.02);
                m.x_error[2] = uni(-0.02, 0.02);
                rectify_submit_measurement(&ctl, &m);
                continue;
            }
            // program: smooth, jumping, or wild
            for (int j = 0; j < n; ++j) {
                q[j] += u < 0.12 ? uni(-1, 1) : uni(-1e-3, 1e-3);
            }
            t += uni(0, 1) < 0.03 ? static_cast<int64_t>(uni(2e4, 3e6)) : 4000;
            kin.fail = uni(0, 1) < 0.03;
            rectify_step_input in{};
            in.utime = t;
            std::copy(q, q + n, in.programmed);
            in.has_measured = uni(0, 1) < 0.5;
            for (int j = 0; j < n; ++j) {
                in.measured[j] = (have ? in_effect[j] : q[j]) + uni(-1e-4, 1e-4);
            }
            rectify_step_output out{};
            const rectify_error e = rectify_step(&ctl, &in, &out);
            if (e != RECTIFY_OK) {
                refused++;
                continue;
            }
            ++ok_steps;
            limited += (out.limits & RECTIFY_LIMIT_COMMAND_STEP) != 0u;
            gaps += out.state == RECTIFY_STATE_SERVO_GAP;
            for (int j = 0; j < n; ++j) {
                ASSERT_TRUE(std::isfinite(out.commanded[j]));
            }
            have_good_jacobian = have_good_jacobian || out.state != RECTIFY_STATE_KINEMATICS_FAULT;
            if (have) {
                double lin2 = 0, ang2 = 0;
                for (int i = 0; i < kDim; ++i) {
                    double v = 0;
                    for (int j = 0; j < n; ++j) {
                        v += kin.J[j * kDim + i] * (out.commanded[j] - in_effect[j]);
                    }
                    (i < 3 ? lin2 : ang2) += v * v;
                }
                for (int j = 0; j < n; ++j) {
                    ASSERT_LE(std::fabs(out.commanded[j] - in_effect[j]), cfg.max_step_rad[j] * (1 + 1e-12) + 1e-15)
                        << "case " << k << " step " << it << " joint " << j;
                }
                if (have_good_jacobian) {
                    ASSERT_LE(std::sqrt(lin2), cfg.max_step_linear_m * (1 + 1e-9) + 1e-14)
                        << "case " << k << " step " << it;
                    ASSERT_LE(std::sqrt(ang2), cfg.max_step_angular_rad * (1 + 1e-9) + 1e-14)
                        << "case " << k << " step " << it;
                }
            }
            std::copy(out.commanded, out.commanded + n, in_effect);
            have = true;
        }
    }
    std::printf("%ld cases: %ld OK steps, %ld shortened by the bound, %ld servo gaps, %ld refused\n", cases, ok_steps,
                limited, gaps, refused);
    EXPECT_GT(limited, ok_steps / 10) << "the bound must be exercised";
    EXPECT_GT(gaps, 0);
}

} // namespace

TEST(SafetyProperty, TheCheapFrameBoundDecidesAsTheProductDoes)
{
    // The per-step bound skips J d when |J_lin|_F |d| and |J_ang|_F |d|
    // (Cauchy-Schwarz) are inside the linear and angular bounds. Held against
    // the product itself, output for output, on moves near the bounds and on
    // Jacobians whose linear rows are parallel to the move (where the
    // inequality is an equality, and only the rounding margin keeps a move
    // just past the bound from being let through).
    std::mt19937_64 rng(20261222);
    std::normal_distribution<double> g(0.0, 1.0);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    int cheap = 0, full = 0, limited = 0;
    for (int k = 0; k < 20000; ++k) {
        const bool parallel = k % 3 == 0;
        double jac[kDim * 6], d[6], from[6], row_norm2[2] = {0.0, 0.0};
        for (double &x : d) {
            x = g(rng);
        }
        for (int j = 0; j < 6; ++j) {
            for (int r = 0; r < kDim; ++r) {
                // parallel: row r of J_lin is a multiple of d, so |J_lin d| = |J_lin|_F |d|
                jac[j * kDim + r] = (parallel && r < 3 ? d[j] * (r + 1.0) : g(rng)) * 0.3;
            }
            from[j] = 0.5 * (unit(rng) - 0.5);
        }
        for (int j = 0; j < 6; ++j) {
            for (int r = 0; r < kDim; ++r) {
                row_norm2[r < 3 ? 0 : 1] += jac[j * kDim + r] * jac[j * kDim + r];
            }
        }
        // scale d so the cheap bound sits at the linear bound times (1 + e): e at the rounding's scale, within +-1e-6,
        // or +-50 %
        double d2 = 0.0;
        for (double x : d) {
            d2 += x * x;
        }
        const double spread = k % 4 == 0 ? 1e-15 : k % 4 == 1 ? 1e-6 : 0.5;
        const double e = spread * (2.0 * unit(rng) - 1.0);
        const double scale = cfg.max_step_linear_m * (1.0 + e) / std::sqrt(row_norm2[0] * d2);
        cfg.max_step_angular_rad = k % 5 == 0 ? INFINITY : 1e-3;
        rectify_step_output with{}, without{};
        for (int j = 0; j < 6; ++j) {
            d[j] *= scale;
            with.commanded[j] = without.commanded[j] = from[j] + d[j];
            with.correction[j] = without.correction[j] = from[j] + d[j];
        }
        rectify_fk_pose pose_with, pose_without;
        rectify_limit_command_step(&cfg, from, jac, row_norm2, from, from, &with, &pose_with);
        rectify_limit_command_step(&cfg, from, jac, nullptr, from, from, &without, &pose_without);
        ASSERT_EQ(std::memcmp(&with, &without, sizeof with), 0) << "case " << k << (parallel ? " (parallel)" : "");
        d2 = 0.0;
        for (double x : d) {
            d2 += x * x;
        }
        const bool skipped = row_norm2[0] * d2 * (1.0 + 1e-9) < cfg.max_step_linear_m * cfg.max_step_linear_m &&
                             row_norm2[1] * d2 * (1.0 + 1e-9) < cfg.max_step_angular_rad * cfg.max_step_angular_rad;
        (skipped ? cheap : full)++;
        limited += (without.limits & RECTIFY_LIMIT_COMMAND_STEP) != 0u;
    }
    // both ways taken, and the bound acting often
    EXPECT_GT(cheap, 2000);
    EXPECT_GT(full, 2000);
    EXPECT_GT(limited, 2000);
}

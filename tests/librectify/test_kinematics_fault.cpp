// Kinematics faults: a Jacobian callback that fails (or returns a NaN),
// KINEMATICS_FAULT with the last good correction or command held, per
// fault policy, and the recovery from it.
#include "rectify_test_support.h"

#include <algorithm>

using namespace rtest;

namespace
{

constexpr int64_t kServoUs = 4000;

} // namespace

namespace
{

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
                const double expect =
                    GetParam() == RECTIFY_FAULT_HOLD_COMMAND ? good.commanded[j] : rig.q[j] + good.correction[j];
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

INSTANTIATE_TEST_SUITE_P(Policies, Fault, ::testing::Values(RECTIFY_FAULT_HOLD_CORRECTION, RECTIFY_FAULT_HOLD_COMMAND),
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

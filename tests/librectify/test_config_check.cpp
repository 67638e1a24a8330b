// rectify_config_check: the code of the first error, as rectify_init returns
// it, and which field (and which axis or joint) it is about; and the groups
// of the error codes.
#include "rectify_test_support.h"

#include <cstring>
#include <string>

using namespace rtest;

namespace
{

rectify_config good_config(MatrixKin &kin)
{
    set_identity(kin, 6);
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    cfg.jacobian = matrix_jacobian;
    cfg.user = &kin;
    return cfg;
}

// rectify_config_check and rectify_init agree on the code; the detail names the field and index.
void expect_detail(const rectify_config &cfg, rectify_error code, const char *field, int index)
{
    rectify_config_error d;
    std::memset(&d, 0x5a, sizeof d);
    EXPECT_EQ(rectify_config_check(&cfg, &d), code);
    EXPECT_EQ(d.status, code);
    ASSERT_NE(d.field, nullptr);
    EXPECT_STREQ(d.field, field);
    EXPECT_EQ(d.index, index) << field;
    rectify_controller ctl;
    EXPECT_EQ(rectify_init(&ctl, &cfg), code) << field;
    EXPECT_EQ(rectify_error_group_of(code), RECTIFY_GROUP_CONFIG) << field;
}

} // namespace

TEST(ConfigCheck, GoodConfigurationHasNoDetail)
{
    MatrixKin kin;
    const rectify_config cfg = good_config(kin);
    rectify_config_error d;
    std::memset(&d, 0x5a, sizeof d);
    EXPECT_EQ(rectify_config_check(&cfg, &d), RECTIFY_OK);
    EXPECT_EQ(d.status, RECTIFY_OK);
    EXPECT_EQ(d.field, nullptr);
    EXPECT_EQ(d.index, -1);
    EXPECT_EQ(rectify_config_check(&cfg, nullptr), RECTIFY_OK) << "the detail is optional";
    EXPECT_EQ(rectify_config_check(nullptr, &d), RECTIFY_E_NULL_ARGUMENT);
    EXPECT_EQ(d.status, RECTIFY_E_NULL_ARGUMENT);
}

TEST(ConfigCheck, BadJointLimitNamesTheJoint)
{
    MatrixKin kin;
    rectify_config cfg = good_config(kin);
    cfg.joint_lower_rad[4] = 1.0;
    cfg.joint_upper_rad[4] = 0.5;
    expect_detail(cfg, RECTIFY_E_CONFIG_JOINT_LIMITS, "joint_upper_rad", 4);
    cfg = good_config(kin);
    cfg.joint_lower_rad[2] = std::nan("");
    expect_detail(cfg, RECTIFY_E_CONFIG_JOINT_LIMITS, "joint_lower_rad", 2);
    cfg = good_config(kin);
    cfg.joint_bound_rad[5] = 0.0;
    expect_detail(cfg, RECTIFY_E_CONFIG_JOINT_BOUND, "joint_bound_rad", 5);
    cfg = good_config(kin);
    cfg.joint_rate_rad_s[1] = -1.0;
    expect_detail(cfg, RECTIFY_E_CONFIG_JOINT_RATE, "joint_rate_rad_s", 1);
    cfg = good_config(kin);
    cfg.max_step_rad[3] = std::nan("");
    expect_detail(cfg, RECTIFY_E_CONFIG_MOTION_BOUND, "max_step_rad", 3);
}

TEST(ConfigCheck, BadPerAxisBoundNamesTheAxis)
{
    MatrixKin kin;
    rectify_config cfg = good_config(kin);
    cfg.task_limit[4] = std::nan("");
    expect_detail(cfg, RECTIFY_E_CONFIG_TASK_LIMIT, "task_limit", 4);
    cfg = good_config(kin);
    cfg.task_rate[1] = 0.0;
    expect_detail(cfg, RECTIFY_E_CONFIG_TASK_LIMIT, "task_rate", 1);
    cfg = good_config(kin);
    cfg.kp[3] = -1.0;
    expect_detail(cfg, RECTIFY_E_CONFIG_GAIN, "kp", 3);
    cfg = good_config(kin);
    cfg.ki[5] = INFINITY;
    expect_detail(cfg, RECTIFY_E_CONFIG_GAIN, "ki", 5);
}

TEST(ConfigCheck, ScalarFieldsHaveNoIndex)
{
    MatrixKin kin;
    rectify_config cfg = good_config(kin);
    cfg.n_joints = 13;
    expect_detail(cfg, RECTIFY_E_CONFIG_JOINT_COUNT, "n_joints", -1);
    cfg = good_config(kin);
    cfg.output = static_cast<rectify_output>(2);
    expect_detail(cfg, RECTIFY_E_CONFIG_MODE, "output", -1);
    cfg = good_config(kin);
    cfg.damping_max = -0.1;
    expect_detail(cfg, RECTIFY_E_CONFIG_DAMPING, "damping_max", -1);
    cfg = good_config(kin);
    cfg.plausible_angular_rad = 0.0;
    expect_detail(cfg, RECTIFY_E_CONFIG_PLAUSIBILITY, "plausible_angular_rad", -1);
    cfg = good_config(kin);
    cfg.ramp_out_duration_us = 0;
    expect_detail(cfg, RECTIFY_E_CONFIG_TIMING, "ramp_out_duration_us", -1);
    cfg = good_config(kin);
    cfg.max_servo_gap_us = cfg.servo_period_us - 1;
    expect_detail(cfg, RECTIFY_E_CONFIG_MOTION_BOUND, "max_servo_gap_us", -1);
    cfg = good_config(kin);
    cfg.jacobian = nullptr;
    expect_detail(cfg, RECTIFY_E_CONFIG_KINEMATICS, "jacobian", -1);
}

TEST(ConfigCheck, BadJacobianPointHasItsOwnCode)
{
    MatrixKin kin;
    rectify_config cfg = good_config(kin);
    cfg.jacobian_point = static_cast<rectify_jacobian_point>(2);
    expect_detail(cfg, RECTIFY_E_CONFIG_JACOBIAN_POINT, "jacobian_point", -1);
    EXPECT_NE(RECTIFY_E_CONFIG_JACOBIAN_POINT, RECTIFY_E_CONFIG_FAULT_POLICY);
    cfg = good_config(kin);
    cfg.fault_policy = static_cast<rectify_fault_policy>(2);
    expect_detail(cfg, RECTIFY_E_CONFIG_FAULT_POLICY, "fault_policy", -1);
}

TEST(ConfigCheck, PredictiveParametersAreConfigErrors)
{
    MatrixKin kin;
    rectify_config cfg = good_config(kin);
    cfg.mode = RECTIFY_MODE_PREDICTIVE;
    cfg.predict_alpha = 1.5;
    expect_detail(cfg, RECTIFY_E_CONFIG_PREDICT, "predict_alpha", -1);
    cfg.predict_alpha = 0.5;
    cfg.predict_beta = 3.0;
    expect_detail(cfg, RECTIFY_E_CONFIG_PREDICT, "predict_beta", -1);
    cfg.predict_beta = 0.01;
    cfg.actuator_delay_us = -1;
    expect_detail(cfg, RECTIFY_E_CONFIG_PREDICT, "actuator_delay_us", -1);
}

TEST(ConfigCheck, TheFirstErrorWins)
{
    MatrixKin kin;
    rectify_config cfg = good_config(kin);
    cfg.joint_bound_rad[2] = 0.0;
    cfg.joint_bound_rad[1] = 0.0;
    cfg.jacobian = nullptr;
    expect_detail(cfg, RECTIFY_E_CONFIG_JOINT_BOUND, "joint_bound_rad", 1);
}

// The codes come in groups by what failed, contiguous and in order.
TEST(ErrorGroups, EveryCodeHasItsGroup)
{
    EXPECT_EQ(rectify_error_group_of(RECTIFY_OK), RECTIFY_GROUP_API);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_NULL_ARGUMENT), RECTIFY_GROUP_API);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_NOT_INITIALISED), RECTIFY_GROUP_API);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_CONFIG_JOINT_COUNT), RECTIFY_GROUP_CONFIG);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_CONFIG_MOTION_BOUND), RECTIFY_GROUP_CONFIG);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_CONFIG_JACOBIAN_POINT), RECTIFY_GROUP_CONFIG);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_CONFIG_PREDICT), RECTIFY_GROUP_CONFIG);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_MEAS_MASK), RECTIFY_GROUP_MEASUREMENT);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_MEAS_SEQ_JUMP), RECTIFY_GROUP_MEASUREMENT);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_MEAS_FUTURE), RECTIFY_GROUP_MEASUREMENT);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_STEP_NONFINITE), RECTIFY_GROUP_STEP);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_STEP_TAKEOVER), RECTIFY_GROUP_STEP);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_STEP_OVERFLOW), RECTIFY_GROUP_STEP);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_RESUME_AFTER_START), RECTIFY_GROUP_RESUME);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_RESUME_BOUND), RECTIFY_GROUP_RESUME);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_OUTPUT_MODE), RECTIFY_GROUP_OUTPUT_MODE);
    EXPECT_EQ(rectify_error_group_of(RECTIFY_E_COUNT_), RECTIFY_GROUP_UNKNOWN);
    EXPECT_EQ(rectify_error_group_of(static_cast<rectify_error>(-1)), RECTIFY_GROUP_UNKNOWN);
    int previous = RECTIFY_GROUP_API;
    for (int e = 0; e < RECTIFY_E_COUNT_; ++e) {
        const int g = rectify_error_group_of(static_cast<rectify_error>(e));
        EXPECT_TRUE(g == previous || g == previous + 1) << "code " << e << " out of its group";
        previous = g;
    }
    EXPECT_EQ(previous, RECTIFY_GROUP_OUTPUT_MODE);
}

// Resume into the wrong output mode is an output-mode error, not a configuration one.
TEST(ErrorGroups, ResumeIntoTheOtherOutputIsAnOutputModeError)
{
    MatrixKin kin;
    rectify_config cfg = good_config(kin);
    rectify_controller joints;
    ASSERT_EQ(rectify_init(&joints, &cfg), RECTIFY_OK);
    const double c[kDim] = {0, 0.001, 0, 0, 0, 0};
    EXPECT_EQ(rectify_resume_task(&joints, c, RECTIFY_AXIS_Y), RECTIFY_E_OUTPUT_MODE);
    EXPECT_EQ(rectify_get_stats(&joints)->rejected[RECTIFY_E_OUTPUT_MODE], 1u);
    cfg.output = RECTIFY_OUTPUT_TASK;
    rectify_controller task;
    ASSERT_EQ(rectify_init(&task, &cfg), RECTIFY_OK);
    const double q[6] = {0, 0, 0, 0, 0, 0};
    EXPECT_EQ(rectify_resume(&task, q, q, RECTIFY_AXIS_Y), RECTIFY_E_OUTPUT_MODE);
}

// The accessors read what callers used to read from the fields.
TEST(Accessors, ReadTheStateWithoutTheFields)
{
    MatrixKin kin;
    rectify_config cfg = good_config(kin);
    cfg.kp[1] = 0.25;
    EXPECT_EQ(rectify_get_config(nullptr), nullptr);
    EXPECT_EQ(rectify_is_enabled(nullptr), 0);
    EXPECT_EQ(rectify_get_last_output(nullptr), nullptr);
    double integral[kDim];
    EXPECT_EQ(rectify_get_integral(nullptr, integral), RECTIFY_E_NULL_ARGUMENT);
    rectify_controller ctl;
    std::memset(&ctl, 0, sizeof ctl);
    EXPECT_EQ(rectify_get_config(&ctl), nullptr) << "not initialised";
    EXPECT_EQ(rectify_get_integral(&ctl, integral), RECTIFY_E_NOT_INITIALISED);
    ASSERT_EQ(rectify_init(&ctl, &cfg), RECTIFY_OK);
    ASSERT_NE(rectify_get_config(&ctl), nullptr);
    EXPECT_EQ(rectify_get_config(&ctl)->kp[1], 0.25);
    EXPECT_EQ(rectify_get_config(&ctl)->n_joints, 6);
    EXPECT_EQ(rectify_is_enabled(&ctl), 1);
    EXPECT_EQ(rectify_has_command(&ctl), 0);
    EXPECT_EQ(rectify_has_stepped(&ctl), 0);
    ASSERT_NE(rectify_get_last_output(&ctl), nullptr);
    EXPECT_EQ(rectify_get_last_output(&ctl)->state, RECTIFY_STATE_WAITING);
    EXPECT_EQ(rectify_get_last_output(&ctl)->sensor_age_us, -1);
    EXPECT_EQ(rectify_set_enabled(&ctl, 0), RECTIFY_OK);
    EXPECT_EQ(rectify_is_enabled(&ctl), 0);
    EXPECT_EQ(rectify_set_enabled(&ctl, 1), RECTIFY_OK);

    rectify_measurement m;
    std::memset(&m, 0, sizeof m);
    m.capture_utime = 1000;
    m.seq = 1;
    m.valid_mask = RECTIFY_AXIS_Y;
    m.x_error[1] = 0.001;
    ASSERT_EQ(rectify_submit_measurement(&ctl, &m), RECTIFY_OK);
    ASSERT_EQ(rectify_get_integral(&ctl, integral), RECTIFY_OK);
    EXPECT_EQ(integral[1], cfg.ki[1] * 0.001 * (static_cast<double>(cfg.sensor_period_us) * 1e-6));
    EXPECT_EQ(integral[0], 0.0);

    rectify_step_input in;
    std::memset(&in, 0, sizeof in);
    in.utime = 2000;
    rectify_step_output out;
    ASSERT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_OK);
    EXPECT_EQ(rectify_has_command(&ctl), 1);
    EXPECT_EQ(rectify_has_stepped(&ctl), 1);
    EXPECT_EQ(std::memcmp(rectify_get_last_output(&ctl), &out, sizeof out), 0);
    EXPECT_EQ(rectify_get_stats(&ctl)->steps, 1u);
}

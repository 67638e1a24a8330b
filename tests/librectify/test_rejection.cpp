// Input hygiene: every rejected input has its own code and leaves the
// controller bit for bit as it was (only stats.rejected[code] counts it);
// bad configurations are refused with their code and touch nothing.
#include "rectify_test_support.h"
#include "tracking_fixture.h"

#include <set>
#include <string>

using namespace rtest;

TEST_F(Tracking, NonFiniteOnValidAxisRejected)
{
    rectify_measurement m = next_measurement();
    m.x_error[2] = std::nan("");
    expect_rejected(m, RECTIFY_E_MEAS_NONFINITE, "NaN");
    m.x_error[2] = INFINITY;
    expect_rejected(m, RECTIFY_E_MEAS_NONFINITE, "+Inf");
    m.x_error[2] = x[2];
    m.x_error[5] = -INFINITY;
    expect_rejected(m, RECTIFY_E_MEAS_NONFINITE, "-Inf on an angular axis");
    // The same values on an invalid axis are ignored: accepted.
    m.valid_mask = RECTIFY_AXES_ALL & ~RECTIFY_AXIS_RZ;
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
}

TEST_F(Tracking, ImplausibleValueRejected)
{
    rectify_measurement m = next_measurement();
    m.x_error[0] = 1e300;
    expect_rejected(m, RECTIFY_E_MEAS_IMPLAUSIBLE, "1e300");
    m.x_error[0] = -0.0501; // just past the 50 mm linear bound
    expect_rejected(m, RECTIFY_E_MEAS_IMPLAUSIBLE, "just past the linear bound");
    m.x_error[0] = x[0];
    m.x_error[4] = 0.51; // past the 0.5 rad angular bound
    expect_rejected(m, RECTIFY_E_MEAS_IMPLAUSIBLE, "past the angular bound");
    m.x_error[4] = 0.3;  // fine for an angle, would be implausible as a length
    m.x_error[0] = -0.0; // negative zero is a plain zero
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
}

TEST_F(Tracking, DuplicatesRejected)
{
    rectify_measurement m = next_measurement();
    ASSERT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    rig.seq = m.seq;
    rectify_measurement dup = m;
    dup.capture_utime = m.capture_utime + 1000; // same seq, newer time
    expect_rejected(dup, RECTIFY_E_MEAS_DUPLICATE, "duplicate seq");
    dup = m;
    dup.seq = m.seq + 1; // newer seq, same time
    expect_rejected(dup, RECTIFY_E_MEAS_DUPLICATE, "duplicate time");
}

TEST_F(Tracking, OutOfOrderRejected)
{
    rectify_measurement m = next_measurement();
    m.seq = rig.seq - 1; // older seq, newer time
    expect_rejected(m, RECTIFY_E_MEAS_OUT_OF_ORDER, "older seq");
    m = next_measurement();
    m.capture_utime = rig.t - 40000 - 1; // 1 us older than the last accepted capture
    expect_rejected(m, RECTIFY_E_MEAS_OUT_OF_ORDER, "older time");
}

TEST_F(Tracking, SequenceWrapAroundIsNewer)
{
    // A fresh controller whose sensor counter is about to wrap.
    Rig w;
    ASSERT_TRUE(w.init(cfg));
    w.seq = 0xFFFFFFFDu;
    ASSERT_EQ(w.measure(x), RECTIFY_OK); // 0xFFFFFFFE
    ASSERT_EQ(w.step(4000), RECTIFY_OK);
    ASSERT_EQ(w.measure(x), RECTIFY_OK); // 0xFFFFFFFF
    ASSERT_EQ(w.seq, 0xFFFFFFFFu);
    ASSERT_EQ(w.step(4000), RECTIFY_OK);
    EXPECT_EQ(w.measure(x), RECTIFY_OK) << "0 follows 0xFFFFFFFF";
    ASSERT_EQ(w.seq, 0u);
    ASSERT_EQ(w.step(4000), RECTIFY_OK);
    EXPECT_EQ(w.measure(x), RECTIFY_OK) << "1 follows 0";
    ASSERT_EQ(w.step(4000), RECTIFY_OK);
    EXPECT_EQ(rectify_get_stats(&w.ctl)->measurements_accepted, 4u);

    // On the tracking controller: 0xFFFFFFFF after ~105 is older (modulo 2^32).
    rectify_measurement m = next_measurement();
    m.seq = 0xFFFFFFFFu;
    expect_rejected(m, RECTIFY_E_MEAS_OUT_OF_ORDER, "0xFFFFFFFF after a small seq is older");
    // Far ahead is newer in modular order, but no sensor skips 2^31 samples
    // in one period: a jump, rejected (RECTIFY_E_MEAS_SEQ_JUMP has its own tests).
    m.seq = rig.seq + 0x7FFFFFF0u;
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_E_MEAS_SEQ_JUMP);
}

TEST_F(Tracking, MaskBeyondSixAxesRejected)
{
    rectify_measurement m = next_measurement();
    m.valid_mask = RECTIFY_AXES_ALL | 0x40u;
    expect_rejected(m, RECTIFY_E_MEAS_MASK, "bit 6");
    m.valid_mask = 0x80000000u;
    expect_rejected(m, RECTIFY_E_MEAS_MASK, "bit 31");
}

TEST_F(Tracking, CaptureTooFarInTheFutureRejected)
{
    rectify_measurement m = next_measurement();
    m.capture_utime = rig.t + cfg.future_tolerance_us + 1;
    expect_rejected(m, RECTIFY_E_MEAS_FUTURE, "just past the tolerance");
    m.capture_utime = rig.t + cfg.future_tolerance_us;
    EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK) << "at the tolerance: accepted";
    // Captured after the step: the age is 0, not negative.
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    EXPECT_EQ(rig.out.sensor_age_us, 0);
}

TEST_F(Tracking, StepWithNonFiniteJointsRejected)
{
    rectify_step_input in = next_step();
    in.programmed[3] = std::nan("");
    expect_step_rejected(in, RECTIFY_E_STEP_NONFINITE, "NaN programmed");
    in = next_step();
    in.programmed[0] = -INFINITY;
    expect_step_rejected(in, RECTIFY_E_STEP_NONFINITE, "-Inf programmed");
    in = next_step();
    in.has_measured = 1;
    in.measured[5] = INFINITY;
    expect_step_rejected(in, RECTIFY_E_STEP_NONFINITE, "Inf measured");
    // Values the controller does not use are not checked.
    in = next_step();
    in.measured[5] = INFINITY;       // has_measured == 0
    in.programmed[6] = std::nan(""); // beyond n_joints
    EXPECT_EQ(rectify_step(&rig.ctl, &in, &rig.out), RECTIFY_OK);
}

TEST_F(Tracking, StepTimeNotIncreasingRejected)
{
    rectify_step_input in = next_step();
    in.utime = rig.t;
    expect_step_rejected(in, RECTIFY_E_STEP_TIME, "same time");
    in.utime = rig.t - 1;
    expect_step_rejected(in, RECTIFY_E_STEP_TIME, "older time");
}

TEST_F(Tracking, InvalidGainsRejectedBySetGains)
{
    double kp[kDim] = {0.1, 0.1, 0.1, 0.1, 0.1, 0.1};
    double ki[kDim] = {1, 1, 1, 1, 1, 1};
    const double bad[] = {-1.0, -1.5, std::nan(""), INFINITY};
    for (double b : bad) {
        kp[2] = b;
        rectify_controller before;
        std::memcpy(&before, &rig.ctl, sizeof before);
        EXPECT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_E_CONFIG_GAIN) << "kp = " << b;
        EXPECT_TRUE(unchanged_but_rejected(before, rig.ctl));
    }
    kp[2] = 0.1;
    ki[4] = -1e-9;
    rectify_controller before;
    std::memcpy(&before, &rig.ctl, sizeof before);
    EXPECT_EQ(rectify_set_gains(&rig.ctl, kp, ki), RECTIFY_E_CONFIG_GAIN);
    EXPECT_TRUE(unchanged_but_rejected(before, rig.ctl));
}

// An all-axes-invalid frame ("the sensor saw no seam") is accepted and
// counted as empty; it does not refresh the sensor age and does not change
// the correction, but it does take part in the ordering (its seq is used).
TEST_F(Tracking, EmptyFrameAcceptedButDoesNotRefreshAge)
{
    ASSERT_EQ(rig.step(100000), RECTIFY_OK);
    const int64_t age = rig.out.sensor_age_us;
    const rectify_step_output before = rig.out;
    const uint32_t empty = rectify_get_stats(&rig.ctl)->measurements_empty;
    const uint32_t accepted = rectify_get_stats(&rig.ctl)->measurements_accepted;
    rectify_measurement m = next_measurement();
    m.valid_mask = 0u;
    m.x_error[0] = std::nan("");
    ASSERT_EQ(rectify_submit_measurement(&rig.ctl, &m), RECTIFY_OK);
    EXPECT_EQ(rectify_get_stats(&rig.ctl)->measurements_empty, empty + 1);
    EXPECT_EQ(rectify_get_stats(&rig.ctl)->measurements_accepted, accepted);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    EXPECT_EQ(rig.out.sensor_age_us, age + 4000) << "an empty frame is not fresh data";
    for (int i = 0; i < kDim; ++i) {
        EXPECT_EQ(rig.out.task_correction[i], before.task_correction[i]);
        EXPECT_EQ(rig.out.integral[i], before.integral[i]);
    }
    rectify_measurement dup = next_measurement();
    dup.seq = m.seq;
    dup.capture_utime = rig.t;
    expect_rejected(dup, RECTIFY_E_MEAS_DUPLICATE, "seq of the empty frame reused");
}

TEST(Rejection, StrerrorAndStateNamesAreDistinctAndNonEmpty)
{
    std::set<std::string> messages;
    for (int e = 0; e < RECTIFY_E_COUNT_; ++e) {
        const char *s = rectify_strerror(static_cast<rectify_error>(e));
        ASSERT_NE(s, nullptr);
        EXPECT_GT(std::strlen(s), 5u) << "code " << e;
        EXPECT_TRUE(messages.insert(s).second) << "duplicate message for code " << e << ": " << s;
    }
    const char *unknown = rectify_strerror(static_cast<rectify_error>(RECTIFY_E_COUNT_ + 7));
    ASSERT_NE(unknown, nullptr);
    EXPECT_FALSE(messages.count(unknown)) << "an unknown code must not read like a real one";
    std::set<std::string> names;
    for (int s = 0; s < RECTIFY_STATE_COUNT_; ++s) {
        const char *n = rectify_state_name(static_cast<rectify_state>(s));
        ASSERT_NE(n, nullptr);
        EXPECT_GT(std::strlen(n), 0u);
        EXPECT_TRUE(names.insert(n).second) << "duplicate state name " << n;
    }
    EXPECT_STREQ(rectify_state_name(RECTIFY_STATE_TRACKING), "TRACKING");
    EXPECT_NE(rectify_state_name(static_cast<rectify_state>(99)), nullptr);
    EXPECT_STREQ(rectify_version(), RECTIFY_VERSION_STRING);
}

TEST(Rejection, NullAndUninitialised)
{
    rectify_controller ctl;
    std::memset(&ctl, 0, sizeof ctl);
    rectify_measurement m;
    std::memset(&m, 0, sizeof m);
    rectify_step_input in;
    std::memset(&in, 0, sizeof in);
    rectify_step_output out;
    const double g[kDim] = {0, 0, 0, 0, 0, 0};
    EXPECT_EQ(rectify_submit_measurement(&ctl, &m), RECTIFY_E_NOT_INITIALISED);
    EXPECT_EQ(rectify_step(&ctl, &in, &out), RECTIFY_E_NOT_INITIALISED);
    EXPECT_EQ(rectify_set_gains(&ctl, g, g), RECTIFY_E_NOT_INITIALISED);
    EXPECT_EQ(rectify_set_enabled(&ctl, 0), RECTIFY_E_NOT_INITIALISED);
    EXPECT_EQ(rectify_submit_measurement(nullptr, &m), RECTIFY_E_NULL_ARGUMENT);
    EXPECT_EQ(rectify_submit_measurement(&ctl, nullptr), RECTIFY_E_NULL_ARGUMENT);
    EXPECT_EQ(rectify_step(&ctl, nullptr, &out), RECTIFY_E_NULL_ARGUMENT);
    EXPECT_EQ(rectify_step(&ctl, &in, nullptr), RECTIFY_E_NULL_ARGUMENT);
    EXPECT_EQ(rectify_set_gains(&ctl, nullptr, g), RECTIFY_E_NULL_ARGUMENT);
    EXPECT_EQ(rectify_set_enabled(nullptr, 1), RECTIFY_E_NULL_ARGUMENT);
    EXPECT_EQ(rectify_init(nullptr, nullptr), RECTIFY_E_NULL_ARGUMENT);
    EXPECT_EQ(rectify_get_stats(nullptr), nullptr);
    rectify_config_default(nullptr, 6); // must not crash
}

// ------------------------------------------------------------ configuration

namespace
{

struct BadConfig {
    const char *what;
    rectify_error code;
    void (*mutate)(rectify_config &);
};

int dummy_jacobian(void *, const double *, int, double *jac)
{
    for (int k = 0; k < kDim * kMaxJ; ++k) {
        jac[k] = 0.0;
    }
    return 0;
}

const BadConfig kBadConfigs[] = {
    {"n_joints 0", RECTIFY_E_CONFIG_JOINT_COUNT, [](rectify_config &c) { c.n_joints = 0; }},
    {"n_joints 13", RECTIFY_E_CONFIG_JOINT_COUNT, [](rectify_config &c) { c.n_joints = 13; }},
    {"n_joints -1", RECTIFY_E_CONFIG_JOINT_COUNT, [](rectify_config &c) { c.n_joints = -1; }},
    {"predictive alpha 0", RECTIFY_E_CONFIG_PREDICT,
     [](rectify_config &c) {
         c.mode = RECTIFY_MODE_PREDICTIVE;
         c.predict_alpha = 0.0;
     }},
    {"predictive alpha 1.5", RECTIFY_E_CONFIG_PREDICT,
     [](rectify_config &c) {
         c.mode = RECTIFY_MODE_PREDICTIVE;
         c.predict_alpha = 1.5;
     }},
    {"predictive alpha NaN", RECTIFY_E_CONFIG_PREDICT,
     [](rectify_config &c) {
         c.mode = RECTIFY_MODE_PREDICTIVE;
         c.predict_alpha = std::nan("");
     }},
    {"predictive beta < 0", RECTIFY_E_CONFIG_PREDICT,
     [](rectify_config &c) {
         c.mode = RECTIFY_MODE_PREDICTIVE;
         c.predict_beta = -0.01;
     }},
    {"predictive beta = 4 - 2 alpha", RECTIFY_E_CONFIG_PREDICT,
     [](rectify_config &c) {
         c.mode = RECTIFY_MODE_PREDICTIVE;
         c.predict_alpha = 0.5;
         c.predict_beta = 3.0;
     }},
    {"predictive delay < 0", RECTIFY_E_CONFIG_PREDICT,
     [](rectify_config &c) {
         c.mode = RECTIFY_MODE_PREDICTIVE;
         c.actuator_delay_us = -1;
     }},
    {"predictive delay > stale", RECTIFY_E_CONFIG_PREDICT,
     [](rectify_config &c) {
         c.mode = RECTIFY_MODE_PREDICTIVE;
         c.actuator_delay_us = c.stale_timeout_us + 1;
     }},
    {"mode 7", RECTIFY_E_CONFIG_MODE, [](rectify_config &c) { c.mode = static_cast<rectify_mode>(7); }},
    {"proportional 2", RECTIFY_E_CONFIG_MODE,
     [](rectify_config &c) { c.proportional = static_cast<rectify_proportional>(2); }},
    {"task_axes 0", RECTIFY_E_CONFIG_AXES, [](rectify_config &c) { c.task_axes = 0u; }},
    {"task_axes bit 6", RECTIFY_E_CONFIG_AXES, [](rectify_config &c) { c.task_axes = 0x41u; }},
    {"kp = -1", RECTIFY_E_CONFIG_GAIN, [](rectify_config &c) { c.kp[3] = -1.0; }},
    {"ki < 0", RECTIFY_E_CONFIG_GAIN, [](rectify_config &c) { c.ki[1] = -0.1; }},
    {"NaN kp", RECTIFY_E_CONFIG_GAIN, [](rectify_config &c) { c.kp[0] = std::nan(""); }},
    {"NaN ki", RECTIFY_E_CONFIG_GAIN, [](rectify_config &c) { c.ki[5] = std::nan(""); }},
    {"Inf ki", RECTIFY_E_CONFIG_GAIN, [](rectify_config &c) { c.ki[5] = INFINITY; }},
    {"damping negative", RECTIFY_E_CONFIG_DAMPING, [](rectify_config &c) { c.damping_max = -0.1; }},
    {"threshold NaN", RECTIFY_E_CONFIG_DAMPING, [](rectify_config &c) { c.manipulability_threshold = std::nan(""); }},
    {"task_limit 0", RECTIFY_E_CONFIG_TASK_LIMIT, [](rectify_config &c) { c.task_limit[2] = 0.0; }},
    {"task_limit NaN", RECTIFY_E_CONFIG_TASK_LIMIT, [](rectify_config &c) { c.task_limit[4] = std::nan(""); }},
    {"joint bound 0", RECTIFY_E_CONFIG_JOINT_BOUND, [](rectify_config &c) { c.joint_bound_rad[5] = 0.0; }},
    {"joint bound NaN", RECTIFY_E_CONFIG_JOINT_BOUND, [](rectify_config &c) { c.joint_bound_rad[0] = std::nan(""); }},
    {"joint rate negative", RECTIFY_E_CONFIG_JOINT_RATE, [](rectify_config &c) { c.joint_rate_rad_s[1] = -1.0; }},
    {"joint lower > upper", RECTIFY_E_CONFIG_JOINT_LIMITS,
     [](rectify_config &c) {
         c.joint_lower_rad[2] = 1.0;
         c.joint_upper_rad[2] = 0.5;
     }},
    {"joint lower NaN", RECTIFY_E_CONFIG_JOINT_LIMITS, [](rectify_config &c) { c.joint_lower_rad[3] = std::nan(""); }},
    {"joint upper NaN", RECTIFY_E_CONFIG_JOINT_LIMITS, [](rectify_config &c) { c.joint_upper_rad[0] = std::nan(""); }},
    {"plausibility 0", RECTIFY_E_CONFIG_PLAUSIBILITY, [](rectify_config &c) { c.plausible_linear_m = 0.0; }},
    {"stale > ramp_out_after", RECTIFY_E_CONFIG_TIMING,
     [](rectify_config &c) {
         c.stale_timeout_us = 500000;
         c.ramp_out_after_us = 400000;
     }},
    {"sensor period 0", RECTIFY_E_CONFIG_TIMING, [](rectify_config &c) { c.sensor_period_us = 0; }},
    {"ramp duration 0", RECTIFY_E_CONFIG_TIMING, [](rectify_config &c) { c.ramp_out_duration_us = 0; }},
    {"fault policy 5", RECTIFY_E_CONFIG_FAULT_POLICY,
     [](rectify_config &c) { c.fault_policy = static_cast<rectify_fault_policy>(5); }},
    {"no Jacobian", RECTIFY_E_CONFIG_KINEMATICS, [](rectify_config &c) { c.jacobian = nullptr; }},
    {"jacobian point 3", RECTIFY_E_CONFIG_JACOBIAN_POINT,
     [](rectify_config &c) { c.jacobian_point = static_cast<rectify_jacobian_point>(3); }},
};

} // namespace

// Each bad configuration gets its own code, both on a fresh (garbage-filled)
// controller and on one that is running, which must keep running untouched.
TEST(Configuration, BadConfigurationsRefusedWithTheirCodeAndTouchNothing)
{
    MatrixKin kin;
    set_identity(kin, 6);
    rectify_config good;
    rectify_config_default(&good, 6);
    good.jacobian = matrix_jacobian;
    good.user = &kin;
    {
        rectify_controller c;
        ASSERT_EQ(rectify_init(&c, &good), RECTIFY_OK) << "the base configuration is valid";
    }
    for (const BadConfig &bc : kBadConfigs) {
        SCOPED_TRACE(bc.what);
        rectify_config cfg = good;
        bc.mutate(cfg);

        rectify_controller fresh;
        std::memset(&fresh, 0xA5, sizeof fresh);
        rectify_controller fresh_copy;
        std::memcpy(&fresh_copy, &fresh, sizeof fresh);
        EXPECT_EQ(rectify_init(&fresh, &cfg), bc.code) << rectify_strerror(bc.code);
        EXPECT_EQ(std::memcmp(&fresh, &fresh_copy, sizeof fresh), 0);

        Rig rig;
        ASSERT_TRUE(rig.init(good));
        const double x[kDim] = {0.001, 0, 0, 0, 0, 0};
        ASSERT_EQ(rig.measure(x), RECTIFY_OK);
        ASSERT_EQ(rig.step(4000), RECTIFY_OK);
        rectify_controller running;
        std::memcpy(&running, &rig.ctl, sizeof running);
        EXPECT_EQ(rectify_init(&rig.ctl, &cfg), bc.code);
        EXPECT_EQ(std::memcmp(&running, &rig.ctl, sizeof running), 0);
        EXPECT_EQ(rig.step(4000), RECTIFY_OK) << "the running controller keeps running";
    }
    // Edge values that are valid.
    rectify_config ok = good;
    ok.kp[0] = -0.999;
    ok.ki[0] = 0.0;
    ok.joint_lower_rad[0] = ok.joint_upper_rad[0] = 0.25;
    ok.stale_timeout_us = ok.ramp_out_after_us = 100000;
    ok.n_joints = 12;
    ok.jacobian = dummy_jacobian;
    rectify_controller c;
    EXPECT_EQ(rectify_init(&c, &ok), RECTIFY_OK);
    ok.n_joints = 1;
    EXPECT_EQ(rectify_init(&c, &ok), RECTIFY_OK);
}

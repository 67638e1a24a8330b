// The Tracking fixture: a controller in the middle of tracking, and checks
// that a rejected sample or step leaves it untouched (test_rejection.cpp;
// shared so that any test of the intake can start from the same state).
#pragma once

#include "rectify_test_support.h"

#include <cstring>

namespace rtest
{

// A controller in the middle of tracking: several samples and steps done,
// non-zero integral, correction and rate-limit history.
struct Tracking : ::testing::Test {
    MatrixKin kin;
    rectify_config cfg;
    Rig rig;
    double x[kDim] = {0.002, -0.001, 0.0005, 0.01, -0.004, 0.002};

    void SetUp() override
    {
        set_identity(kin, 6);
        rectify_config_default(&cfg, 6); // default plausibility: 50 mm, 0.5 rad
        cfg.jacobian = matrix_jacobian;
        cfg.user = &kin;
        cfg.kp[0] = 0.2;
        ASSERT_TRUE(rig.init(cfg));
        rig.q[0] = 0.1;
        for (int k = 0; k < 5; ++k) {
            ASSERT_EQ(rig.measure(x), RECTIFY_OK);
            for (int s = 0; s < 10; ++s) {
                ASSERT_EQ(rig.step(4000), RECTIFY_OK);
            }
        }
        ASSERT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
    }

    rectify_measurement next_measurement() const
    {
        rectify_measurement m;
        std::memset(&m, 0, sizeof m);
        m.capture_utime = rig.t;
        m.seq = rig.seq + 1;
        m.valid_mask = RECTIFY_AXES_ALL;
        for (int i = 0; i < kDim; ++i) {
            m.x_error[i] = x[i];
        }
        return m;
    }

    // Submits m, expects `code` and an otherwise untouched controller.
    void expect_rejected(const rectify_measurement &m, rectify_error code, const char *what)
    {
        SCOPED_TRACE(what);
        rectify_controller before;
        std::memcpy(&before, &rig.ctl, sizeof before);
        EXPECT_EQ(rectify_submit_measurement(&rig.ctl, &m), code) << rectify_strerror(code);
        EXPECT_EQ(rectify_get_stats(&rig.ctl)->rejected[code], rectify_get_stats(&before)->rejected[code] + 1u);
        EXPECT_TRUE(unchanged_but_rejected(before, rig.ctl)) << "state changed by a rejected input";
    }

    void expect_step_rejected(const rectify_step_input &in, rectify_error code, const char *what)
    {
        SCOPED_TRACE(what);
        rectify_controller before;
        std::memcpy(&before, &rig.ctl, sizeof before);
        const rectify_step_output last_good = rig.out;
        rectify_step_output out;
        std::memset(&out, 0x5A, sizeof out);
        EXPECT_EQ(rectify_step(&rig.ctl, &in, &out), code) << rectify_strerror(code);
        EXPECT_EQ(rectify_get_stats(&rig.ctl)->rejected[code], rectify_get_stats(&before)->rejected[code] + 1u);
        EXPECT_TRUE(unchanged_but_rejected(before, rig.ctl)) << "state changed by a rejected step";
        EXPECT_EQ(std::memcmp(&out, &last_good, sizeof out), 0)
            << "a rejected step must hand back the last good output";
    }

    rectify_step_input next_step() const
    {
        rectify_step_input in;
        std::memset(&in, 0, sizeof in);
        in.utime = rig.t + 4000;
        for (int j = 0; j < kMaxJ; ++j) {
            in.programmed[j] = rig.q[j];
        }
        return in;
    }
};

} // namespace rtest

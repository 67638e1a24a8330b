// Theorem 1 of the paper (docs/method.md section 3) on an ideal plant.
//
// Plant: identity kinematics (n = 6, J = I, so the joint correction IS the
// task correction) and x_E(t) = x_RC(t) - c_applied, where c_applied is the
// correction commanded at the previous servo step. Servo and sensor both run
// at 1 kHz and every step gets a measurement captured at the step time, so the
// only loop delay is one 1 ms sample. No limit acts (all INFINITY).
//
// Continuous theory: (1 + kp) dx_E/dt = r - ki x_E, so for a constant
// deviation C (r = 0) x_E decays as exp(-ki t / (1 + kp)) and on a ramp
// x_RC = r t it settles at r / ki.
#include "rectify_test_support.h"

#include <algorithm>
#include <cstdio>

using namespace rtest;

namespace
{

constexpr int64_t kPeriodUs = 1000; // 1 kHz servo and sensor
constexpr double kKi = 2.5;         // the paper's 0.1 per sample at 25 Hz, in 1/s

// Deviations per axis (m for x, y, z; rad for rx, ry, rz): every axis runs at
// once, each with its own sign and size, and is judged relative to itself.
const double kC[kDim] = {0.004, -0.002, 0.0011, 0.01, -0.02, 0.005};
const double kRate[kDim] = {0.001, -0.0005, 0.0002, 0.002, -0.003, 0.0007};

rectify_config theorem_config(MatrixKin &kin, double kp, double ki)
{
    set_identity(kin, 6);
    rectify_config cfg = open_config(6, matrix_jacobian, &kin);
    for (int i = 0; i < kDim; ++i) {
        cfg.kp[i] = kp;
        cfg.ki[i] = ki;
    }
    cfg.sensor_period_us = kPeriodUs;
    cfg.servo_period_us = kPeriodUs;
    return cfg;
}

// Runs the one-sample-delay plant for `samples` steps. x[k][i] is the error
// the sensor reported at sample k (t = k ms after the first sample).
std::vector<std::array<double, kDim>> run_delay_plant(double kp, double ki, bool ramp, int samples)
{
    MatrixKin kin;
    const rectify_config cfg = theorem_config(kin, kp, ki);
    Rig rig;
    EXPECT_TRUE(rig.init(cfg));
    std::vector<std::array<double, kDim>> xs;
    double c_applied[kDim] = {0, 0, 0, 0, 0, 0};
    for (int k = 0; k < samples; ++k) {
        const int64_t t = kT0 + k * kPeriodUs;
        const double ts = k * kPeriodUs * 1e-6;
        std::array<double, kDim> x;
        for (int i = 0; i < kDim; ++i) {
            const double x_rc = ramp ? kRate[i] * ts : kC[i];
            x[i] = x_rc - c_applied[i];
        }
        xs.push_back(x);
        EXPECT_EQ(rig.measure_at(t, x.data(), RECTIFY_AXES_ALL), RECTIFY_OK) << "k=" << k;
        EXPECT_EQ(rig.step_at(t), RECTIFY_OK) << "k=" << k;
        EXPECT_EQ(rig.out.state, RECTIFY_STATE_TRACKING);
        EXPECT_EQ(rig.out.limits, 0u) << "no limit may act in the ideal-plant test";
        for (int i = 0; i < kDim; ++i) {
            // J = I: the joint correction is the task correction, exactly.
            EXPECT_EQ(rig.out.correction[i], rig.out.task_correction[i]);
            c_applied[i] = rig.out.correction[i];
        }
    }
    return xs;
}

} // namespace

// The paper's gains are per sensor sample; the library's are 1/s.
TEST(Theorem1, KiFromPerSampleConversion)
{
    EXPECT_DOUBLE_EQ(rectify_ki_from_per_sample(0.1, 25.0), 2.5);
    EXPECT_DOUBLE_EQ(rectify_ki_from_per_sample(0.2, 25.0), 5.0);
    EXPECT_DOUBLE_EQ(rectify_ki_from_per_sample(0.4, 25.0), 10.0);
    EXPECT_DOUBLE_EQ(rectify_ki_from_per_sample(0.1, 250.0), 25.0);
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    for (int i = 0; i < kDim; ++i) {
        EXPECT_DOUBLE_EQ(cfg.ki[i], 2.5) << "default is the paper's ki = 0.1 per sample at 25 Hz";
        EXPECT_EQ(cfg.kp[i], 0.0);
    }
}

class Theorem1Constant : public ::testing::TestWithParam<double>
{
};

// Constant deviation: exponential decay with time constant (1 + kp) / ki.
//
// Closed form. With c = kp x + I applied instantly, at t = 0+ the loop gives
// x = C - kp x, so x(0+) = C / (1 + kp) and then
//     x(t) = C / (1 + kp) * exp(-ki t / (1 + kp)).
// In the sampled loop the P term acts one sample late, so that algebraic jump
// is not instant: sample 0 sees the whole C, and the loop
//     x[k+1] = (1 - kp - ki dt) x[k] + kp x[k-1]
// has, besides the slow root ~ exp(-ki dt / (1 + kp)), a fast root ~ -kp
// whose amplitude is |kp| / (1 + kp) C and shrinks by |kp| per sample. We
// compare with the closed form from the first sample where that fast mode is
// below 0.2 % of C (sample 3 or 4 for |kp| = 0.2; sample 0 for kp = 0), up
// to three time constants. What is left is that fast-mode remainder (<= 0.2 %
// of C at the first compared sample, then shrinking by 5x per sample) and the
// slow mode's O(ki dt) = 0.25 % errors in amplitude and rate (<= 0.1 % of C
// over the window). Measured: <= 0.19 % of C (printed by the test), so the
// 1 % tolerance has a 5x margin and still fails for any real change of law.
// A wrong integration interval, a missing or sign-flipped P term, or a P term
// on a stale error all change the time constant by >= 20 % and fail by far.
//
// The sampled loop is also checked against an independent re-implementation
// of the per-sample law (same recursion, written here) to 1e-12 of C.
TEST_P(Theorem1Constant, DecaysWithTimeConstantOnePlusKpOverKi)
{
    const double kp = GetParam();
    const double tau = (1.0 + kp) / kKi;
    const int samples = static_cast<int>(std::ceil(3.0 * tau / (kPeriodUs * 1e-6))) + 1;
    const auto xs = run_delay_plant(kp, kKi, false, samples);

    // Independent discrete model of the contract: I += ki x dt per sample
    // (first sample: dt = sensor_period), c = kp x + I, x' = C - c.
    const double dt = kPeriodUs * 1e-6;
    double worst_model = 0.0, worst_closed = 0.0;
    int k_fast = 0;
    while (std::fabs(kp) > 0.0 && std::pow(std::fabs(kp), k_fast) * std::fabs(kp) / (1.0 + kp) > 0.002) {
        ++k_fast;
    }
    for (int i = 0; i < kDim; ++i) {
        double I = 0.0, x = kC[i];
        for (int k = 0; k < samples; ++k) {
            const double scale = std::fabs(kC[i]);
            worst_model = std::max(worst_model, std::fabs(xs[k][i] - x) / scale);
            ASSERT_NEAR(xs[k][i], x, 1e-12 * scale) << "axis " << i << " sample " << k;
            I += kKi * x * dt;
            const double c = kp * x + I;
            x = kC[i] - c;

            if (k >= k_fast) {
                const double t = k * dt;
                const double closed = kC[i] / (1.0 + kp) * std::exp(-kKi * t / (1.0 + kp));
                worst_closed = std::max(worst_closed, std::fabs(xs[k][i] - closed) / scale);
                ASSERT_NEAR(xs[k][i], closed, 0.01 * scale) << "axis " << i << " t=" << t << " s, kp=" << kp;
            }
        }
        EXPECT_EQ(xs[0][i], kC[i]) << "nothing is applied before the first step";
        // After three time constants the error is at exp(-3) of x(0+) = C/(1+kp).
        EXPECT_LT(std::fabs(xs.back()[i]), 1.02 * std::exp(-3.0) / (1.0 + kp) * std::fabs(kC[i]));
    }
    std::printf("kp=%+.1f: max |x - closed form| = %.2e C (from sample %d), "
                "max |x - discrete model| = %.2e C\n",
                kp, worst_closed, k_fast, worst_model);
}

INSTANTIATE_TEST_SUITE_P(PaperGains, Theorem1Constant, ::testing::Values(-0.2, 0.0, 0.2));

class Theorem1Ramp : public ::testing::TestWithParam<double>
{
};

// Ramp x_RC = r t: the error settles at r / ki whatever kp is. The transient
// is (x(0+) - r/ki) exp(-t / tau) with tau <= 0.48 s, so from t = 3 s on it is
// below 0.2 % of r/ki and the 2 % tolerance is about the law, not the
// transient. Integrating over a wrong interval changes the steady state in
// proportion; no integral at all makes the error grow without bound.
TEST_P(Theorem1Ramp, SettlesAtROverKi)
{
    const double kp = GetParam();
    const int samples = 4001; // 4 s
    const auto xs = run_delay_plant(kp, kKi, true, samples);
    double worst = 0.0;
    for (int k = 3000; k < samples; ++k) {
        for (int i = 0; i < kDim; ++i) {
            const double ss = kRate[i] / kKi;
            worst = std::max(worst, std::fabs(xs[k][i] - ss) / std::fabs(ss));
            ASSERT_NEAR(xs[k][i], ss, 0.02 * std::fabs(ss)) << "axis " << i << " sample " << k;
        }
    }
    std::printf("kp=%+.1f: ramp steady state within %.2e of r/ki\n", kp, worst);
}

INSTANTIATE_TEST_SUITE_P(PaperGains, Theorem1Ramp, ::testing::Values(-0.2, 0.0, 0.2));

// Pure proportional control does not converge to zero.
//
// With the bare one-sample delay and kp = 1 the loop is x[k+1] = C - x[k]:
// marginally stable, it alternates C, 0, C, 0 for ever (checked exactly: it
// also shows the P term is exactly kp * x of the latest sample).
TEST(Theorem1ProportionalOnly, PureDelayKpOneOscillatesBetweenCAndZero)
{
    const auto xs = run_delay_plant(1.0, 0.0, false, 60);
    for (int k = 0; k < 60; ++k) {
        for (int i = 0; i < kDim; ++i) {
            ASSERT_EQ(xs[k][i], (k % 2 == 0) ? kC[i] : 0.0) << "axis " << i << " sample " << k;
        }
    }
}

// The continuous theory (no delay) says the error only halves:
// x = C - kp x  =>  x = C / (1 + kp) = C / 2. To see that limit in a sampled
// loop the plant needs the dynamics a real servo has: here a first-order
// actuator lag c_applied' = (c_cmd - c_applied) / tau, tau = 4 ms, integrated
// exactly over 50 us sub-steps with the command held between servo steps.
// Per servo period the applied correction then moves by (1 - e^{-T/tau}) of
// the way to the command, the loop pole is 2 e^{-1/4} - 1 = 0.56 (stable), and
// the error converges to C/2, not to 0.
TEST(Theorem1ProportionalOnly, WithActuatorLagKpOneErrorOnlyHalves)
{
    MatrixKin kin;
    const rectify_config cfg = theorem_config(kin, 1.0, 0.0);
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    const double tau_s = 0.004;
    const int sub = 20;
    const double h = kPeriodUs * 1e-6 / sub;
    double c_applied[kDim] = {0, 0, 0, 0, 0, 0};
    double c_cmd[kDim] = {0, 0, 0, 0, 0, 0};
    double x[kDim];
    for (int k = 0; k < 300; ++k) {
        const int64_t t = kT0 + k * kPeriodUs;
        for (int i = 0; i < kDim; ++i) {
            x[i] = kC[i] - c_applied[i];
        }
        ASSERT_EQ(rig.measure_at(t, x, RECTIFY_AXES_ALL), RECTIFY_OK);
        ASSERT_EQ(rig.step_at(t), RECTIFY_OK);
        for (int i = 0; i < kDim; ++i) {
            c_cmd[i] = rig.out.correction[i];
            ASSERT_EQ(rig.out.integral[i], 0.0) << "ki = 0: nothing integrates";
        }
        for (int s = 0; s < sub; ++s) {
            for (int i = 0; i < kDim; ++i) {
                c_applied[i] = c_cmd[i] + (c_applied[i] - c_cmd[i]) * std::exp(-h / tau_s);
            }
        }
        if (k >= 50) {
            for (int i = 0; i < kDim; ++i) {
                ASSERT_GT(std::fabs(x[i]), 0.4 * std::fabs(kC[i])) << "P-only must not converge to 0";
            }
        }
    }
    for (int i = 0; i < kDim; ++i) {
        EXPECT_NEAR(x[i], kC[i] / 2.0, 1e-9 * std::fabs(kC[i])) << "axis " << i;
    }
}

// The six-joint fast paths of rectify_step (the inverse for n = 6 with all
// rows, and the joint-limit and per-step-bound stages compiled for n = 6)
// against the general code, end to end: a six-joint arm, and the same arm
// with a seventh joint that does nothing (a zero Jacobian column, limits far
// away), which takes the general path of every stage. Step by step, the
// first six joints' commands, the flags and the diagnostics must agree within
// 1e-12 (issue 13), with every limit stage and the damping exercised.
#include "rectify_test_support.h"

#include <initializer_list>
#include <random>
#include <string>

using namespace rtest;

namespace
{

using Rng = std::mt19937_64;

// A smooth configuration-dependent 6 x 6 Jacobian: base + wiggle sin(q_j + r).
// The base's singular values are chosen by the test (well conditioned, or one
// small so the damping acts); column 7 (if asked for) is zero.
struct Arm {
    double base[kDim * 6] = {};
    double wiggle = 0.05; // of the configuration-dependent part
    int calls = 0;
};

int arm_jacobian(void *user, const double *q, int n, double *jac)
{
    Arm *a = static_cast<Arm *>(user);
    ++a->calls;
    for (int j = 0; j < n; ++j) {
        for (int r = 0; r < kDim; ++r) {
            jac[j * kDim + r] = j < 6 ? a->base[j * kDim + r] + a->wiggle * std::sin(q[j] + r) : 0.0;
        }
    }
    return 0;
}

// U diag(s) V^T with U, V from QR (Gram-Schmidt) of Gaussian matrices.
void make_base(Arm &a, uint64_t seed, const double *s)
{
    Rng rng(seed);
    std::normal_distribution<double> g(0.0, 1.0);
    double u[6][6], v[6][6];
    for (auto *m : {&u, &v}) {
        for (int k = 0; k < 6; ++k) {
            for (int i = 0; i < 6; ++i) {
                (*m)[k][i] = g(rng);
            }
            for (int pass = 0; pass < 2; ++pass) {
                for (int p = 0; p < k; ++p) {
                    double dot = 0.0;
                    for (int i = 0; i < 6; ++i) {
                        dot += (*m)[k][i] * (*m)[p][i];
                    }
                    for (int i = 0; i < 6; ++i) {
                        (*m)[k][i] -= dot * (*m)[p][i];
                    }
                }
            }
            double norm = 0.0;
            for (int i = 0; i < 6; ++i) {
                norm += (*m)[k][i] * (*m)[k][i];
            }
            for (int i = 0; i < 6; ++i) {
                (*m)[k][i] /= std::sqrt(norm);
            }
        }
    }
    for (int r = 0; r < 6; ++r) {
        for (int j = 0; j < 6; ++j) {
            double x = 0.0;
            for (int k = 0; k < 6; ++k) {
                x += u[k][r] * s[k] * v[k][j];
            }
            a.base[j * kDim + r] = x;
        }
    }
}

enum class Variant { open, tight_limits, near_singular, at_commanded };

const char *name(Variant v)
{
    switch (v) {
    case Variant::open:
        return "defaults";
    case Variant::tight_limits:
        return "tight limits";
    case Variant::near_singular:
        return "near singular";
    default:
        return "Jacobian at the command, program jumps";
    }
}

rectify_config config(int n, Arm *arm, Variant v)
{
    rectify_config c;
    rectify_config_default(&c, n);
    c.jacobian = arm_jacobian;
    c.user = arm;
    c.kp[1] = c.kp[2] = 0.2;
    if (v == Variant::tight_limits || v == Variant::at_commanded) {
        for (int j = 0; j < 6; ++j) {
            c.joint_bound_rad[j] = 2e-3;
            c.joint_rate_rad_s[j] = 0.05;
            c.max_step_rad[j] = 2e-4;
        }
        c.joint_upper_rad[2] = 0.30 + 4e-4; // joint 3 runs into its upper limit
        c.joint_lower_rad[4] = -0.20 - 2e-4;
        c.max_step_linear_m = 1e-4;
        c.max_step_angular_rad = 5e-4;
        c.task_limit[1] = 2e-3;
    }
    if (v == Variant::at_commanded) {
        c.jacobian_point = RECTIFY_JACOBIAN_AT_COMMANDED;
    }
    if (n == 7) { // the inert joint: never near a limit
        c.joint_lower_rad[6] = -3.0;
        c.joint_upper_rad[6] = 3.0;
        c.joint_bound_rad[6] = 1.0;
        c.joint_rate_rad_s[6] = 10.0;
        c.max_step_rad[6] = 1.0;
    }
    return c;
}

struct Run {
    Arm arm;
    rectify_controller ctl{};
    rectify_step_output out{};
};

void expect_same_step(const rectify_step_output &a6, const rectify_step_output &a7, const std::string &what)
{
    const double tol = 1e-12;
    EXPECT_EQ(a6.state, a7.state) << what;
    EXPECT_EQ(a6.limits, a7.limits) << what;
    EXPECT_EQ(a6.position_limited_joints, a7.position_limited_joints) << what;
    EXPECT_EQ(a6.task_limited_axes, a7.task_limited_axes) << what;
    for (int j = 0; j < 6; ++j) {
        EXPECT_NEAR(a6.commanded[j], a7.commanded[j], tol) << what << ", joint " << j;
        EXPECT_NEAR(a6.correction[j], a7.correction[j], tol) << what << ", joint " << j;
    }
    for (int i = 0; i < kDim; ++i) {
        EXPECT_NEAR(a6.task_correction[i], a7.task_correction[i], tol) << what << ", axis " << i;
        EXPECT_NEAR(a6.integral[i], a7.integral[i], tol) << what << ", axis " << i;
    }
    EXPECT_NEAR(a6.manipulability, a7.manipulability, tol) << what;
    EXPECT_NEAR(a6.damping, a7.damping, tol) << what;
}

// Drives both controllers through the same program and measurements; returns
// the union of the six-joint run's limit flags (and the Jacobian calls).
uint32_t drive(Variant v, const double *singular_values, uint64_t seed, int *jacobian_calls = nullptr)
{
    Run six, seven;
    make_base(six.arm, seed, singular_values);
    six.arm.wiggle = v == Variant::near_singular ? 1e-5 : 0.05; // (keeps the small singular value small)
    seven.arm = six.arm;
    const rectify_config c6 = config(6, &six.arm, v), c7 = config(7, &seven.arm, v);
    EXPECT_EQ(rectify_init(&six.ctl, &c6), RECTIFY_OK);
    EXPECT_EQ(rectify_init(&seven.ctl, &c7), RECTIFY_OK);
    const double home[6] = {0.1, -0.35, 0.30, 0.2, -0.20, 0.3};
    uint32_t flags = 0u;
    for (int k = 0; k < 2000; ++k) {
        const int64_t t = kT0 + 4000 * static_cast<int64_t>(k + 1);
        if (k % 10 == 0) {
            rectify_measurement m{};
            m.capture_utime = t - 1000;
            m.seq = static_cast<uint32_t>(k / 10 + 1);
            m.valid_mask = RECTIFY_AXIS_Y | RECTIFY_AXIS_Z | RECTIFY_AXIS_RX;
            m.x_error[1] = 2e-3 * std::sin(2e-3 * k);
            m.x_error[2] = -1e-3 + 5e-4 * std::cos(5e-3 * k);
            m.x_error[3] = 2e-3 * std::sin(7e-3 * k);
            EXPECT_EQ(rectify_submit_measurement(&six.ctl, &m), rectify_submit_measurement(&seven.ctl, &m));
        }
        rectify_step_input in{};
        in.utime = t;
        in.has_measured = 1;
        const double jump = (v == Variant::at_commanded && k >= 1000) ? 5e-3 : 0.0;
        for (int j = 0; j < 6; ++j) {
            in.programmed[j] = home[j] + 1e-4 * std::sin(3e-3 * k + j) + jump;
            in.measured[j] = in.programmed[j] + six.out.correction[j];
        }
        in.programmed[6] = 0.0;
        in.measured[6] = 0.0;
        const rectify_error e6 = rectify_step(&six.ctl, &in, &six.out);
        const rectify_error e7 = rectify_step(&seven.ctl, &in, &seven.out);
        const std::string what = std::string(name(v)) + ", step " + std::to_string(k);
        EXPECT_EQ(e6, RECTIFY_OK) << what;
        EXPECT_EQ(e7, RECTIFY_OK) << what;
        expect_same_step(six.out, seven.out, what);
        EXPECT_EQ(seven.out.commanded[6], 0.0) << what;
        flags |= six.out.limits;
        if (::testing::Test::HasFailure()) {
            break; // one step's story is enough
        }
    }
    EXPECT_EQ(six.arm.calls, seven.arm.calls) << name(v); // the same second Jacobians, too
    if (jacobian_calls != nullptr) {
        *jacobian_calls = six.arm.calls;
    }
    return flags;
}

} // namespace

TEST(StepFastPath, SixJointsMatchTheGeneralPathWithDefaults)
{
    const double s[6] = {1.2, 1.0, 0.9, 0.8, 0.7, 0.6};
    drive(Variant::open, s, 101);
}

TEST(StepFastPath, SixJointsMatchTheGeneralPathAtEveryLimit)
{
    const double s[6] = {1.2, 1.0, 0.9, 0.8, 0.7, 0.6};
    const uint32_t flags = drive(Variant::tight_limits, s, 102);
    // The stages the comparison is about all acted.
    EXPECT_TRUE(flags & RECTIFY_LIMIT_JOINT_BOUND);
    EXPECT_TRUE(flags & RECTIFY_LIMIT_JOINT_RATE);
    EXPECT_TRUE(flags & RECTIFY_LIMIT_JOINT_POSITION);
    EXPECT_TRUE(flags & RECTIFY_LIMIT_COMMAND_STEP);
    EXPECT_TRUE(flags & RECTIFY_LIMIT_TASK_ENVELOPE);
}

TEST(StepFastPath, SixJointsMatchTheGeneralPathWhenDamped)
{
    const double s[6] = {1.2, 1.0, 0.9, 0.8, 0.7, 2e-4};
    const uint32_t flags = drive(Variant::near_singular, s, 103);
    EXPECT_TRUE(flags & RECTIFY_LIMIT_DAMPING);
}

TEST(StepFastPath, SixJointsMatchTheGeneralPathAfterProgramJumps)
{
    const double s[6] = {1.2, 1.0, 0.9, 0.8, 0.7, 0.6};
    int calls = 0;
    const uint32_t flags = drive(Variant::at_commanded, s, 104, &calls);
    EXPECT_TRUE(flags & RECTIFY_LIMIT_COMMAND_STEP);
    EXPECT_GT(calls, 2000); // the bound measured the move through a second Jacobian, at the command
}

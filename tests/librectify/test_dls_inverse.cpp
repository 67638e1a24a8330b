// The inverse: dq = J+ c, checked against hand-computed and independent
// reference solutions (planar two-link arm, redundant n = 7, n = 3 < 6 rows).
#include "rectify_test_support.h"

#include <ostream>
#include <random>
#include <string>

using namespace rtest;

namespace
{

// c = kp x + I with kp = 1, ki = 0 is exactly the measured x: the tests below
// choose the task correction by choosing the measurement.
rectify_config unit_p_config(int n, rectify_jacobian_fn fn, void *user)
{
    rectify_config cfg = open_config(n, fn, user);
    set_all(cfg.kp, 1.0);
    set_all(cfg.ki, 0.0);
    return cfg;
}

double norm(const double *v, int n)
{
    double s = 0.0;
    for (int i = 0; i < n; ++i) {
        s += v[i] * v[i];
    }
    return std::sqrt(s);
}

// sqrt(det(A)) for a symmetric positive semi-definite d x d matrix (long double LU).
double sqrt_det(std::vector<long double> A, int d)
{
    long double det = 1.0L;
    for (int col = 0; col < d; ++col) {
        int piv = col;
        for (int r = col + 1; r < d; ++r) {
            if (std::fabs(A[r * d + col]) > std::fabs(A[piv * d + col])) {
                piv = r;
            }
        }
        if (A[piv * d + col] == 0.0L) {
            return 0.0;
        }
        if (piv != col) {
            for (int k = 0; k < d; ++k) {
                std::swap(A[col * d + k], A[piv * d + k]);
            }
            det = -det;
        }
        det *= A[col * d + col];
        for (int r = col + 1; r < d; ++r) {
            const long double f = A[r * d + col] / A[col * d + col];
            for (int k = col; k < d; ++k) {
                A[r * d + k] -= f * A[col * d + k];
            }
        }
    }
    return static_cast<double>(std::sqrt(std::fabs(det)));
}

struct PlanarCase {
    double q1, q2;
};

void PrintTo(const PlanarCase &pc, std::ostream *os)
{
    *os << "q = (" << pc.q1 << ", " << pc.q2 << ")";
}

} // namespace

class PlanarTwoLink : public ::testing::TestWithParam<PlanarCase>
{
};

// Away from the singularity dq is exactly the 2x2 inverse written by hand, no
// damping is applied (exactly 0, no flag) and the manipulability is
// |det J| = l1 l2 |sin q2|. Catches: a transposed or mis-indexed Jacobian
// (column-major contract), damping leaking into regular configurations, a
// wrong Gram matrix, a wrong manipulability measure.
TEST_P(PlanarTwoLink, CorrectionIsHandComputedInverse)
{
    const PlanarCase pc = GetParam();
    Planar2 arm;
    rectify_config cfg = unit_p_config(2, planar2_callback, &arm);
    cfg.task_axes = RECTIFY_AXIS_X | RECTIFY_AXIS_Y;
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    rig.q[0] = pc.q1;
    rig.q[1] = pc.q2;
    const double x[kDim] = {0.0031, -0.0017, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_X | RECTIFY_AXIS_Y), RECTIFY_OK);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);

    double J[2][2];
    planar2_jacobian_2x2(arm, rig.q, J);
    const double det = J[0][0] * J[1][1] - J[0][1] * J[1][0];
    const double c0 = rig.out.task_correction[0], c1 = rig.out.task_correction[1];
    ASSERT_EQ(c0, x[0]);
    ASSERT_EQ(c1, x[1]);
    const double dq0 = (J[1][1] * c0 - J[0][1] * c1) / det;
    const double dq1 = (-J[1][0] * c0 + J[0][0] * c1) / det;
    const double scale = std::hypot(dq0, dq1);
    EXPECT_NEAR(rig.out.correction[0], dq0, 1e-12 * scale);
    EXPECT_NEAR(rig.out.correction[1], dq1, 1e-12 * scale);
    EXPECT_NEAR(rig.out.commanded[0], pc.q1 + dq0, 1e-12 * (1.0 + std::fabs(pc.q1)));
    EXPECT_NEAR(rig.out.commanded[1], pc.q2 + dq1, 1e-12 * (1.0 + std::fabs(pc.q2)));
    EXPECT_EQ(rig.out.damping, 0.0);
    EXPECT_EQ(rig.out.limits, 0u);
    const double w = arm.l1 * arm.l2 * std::fabs(std::sin(pc.q2));
    EXPECT_NEAR(rig.out.manipulability, w, 1e-12 * w);
}

INSTANTIATE_TEST_SUITE_P(Configurations, PlanarTwoLink,
                         ::testing::Values(PlanarCase{0.3, 1.2}, PlanarCase{-1.0, 0.5}, PlanarCase{2.0, -2.5},
                                           PlanarCase{0.0, 1.5707963}, PlanarCase{3.0, 0.2}, PlanarCase{-2.7, -0.05}),
                         [](const ::testing::TestParamInfo<PlanarCase> &param_info) {
                             return "config" + std::to_string(param_info.index);
                         });

// Near the singularity (q2 = 1e-4, so w = 0.35 * 1e-4 < threshold 1e-3) the
// damping is on: flag, lambda = damping_max (1 - w / threshold) as the header
// promises, dq equal to the damped solution J^T (J J^T + lambda^2 I)^-1 c and
// bounded by |c| / (2 lambda). An undamped inverse here would give |dq| of
// order |c| / w = 100 |c|. Exactly at the singularity (q2 = 0) it stays finite.
TEST(PlanarTwoLinkSingular, DampingActsOnlyNearTheSingularity)
{
    Planar2 arm;
    rectify_config cfg = unit_p_config(2, planar2_callback, &arm);
    cfg.task_axes = RECTIFY_AXIS_X | RECTIFY_AXIS_Y;
    cfg.manipulability_threshold = 1e-3;
    cfg.damping_max = 0.05;
    const double x[kDim] = {0.0031, -0.0017, 0, 0, 0, 0};
    const double cnorm = std::hypot(x[0], x[1]);
    // q2 at which w crosses the threshold: sin(q2) = 1e-3 / 0.35.
    const double q2_edge = std::asin(1e-3 / (arm.l1 * arm.l2));
    struct {
        double q2;
        bool damped;
    } cases[] = {{0.3, false},           {q2_edge * 1.02, false},
                 {q2_edge * 0.98, true}, {1e-2, false},
                 {1e-3, true},           {1e-4, true},
                 {-1e-4, true},          {0.0, true}};
    for (const auto &cs : cases) {
        SCOPED_TRACE(::testing::Message() << "q2 = " << cs.q2);
        Rig rig;
        ASSERT_TRUE(rig.init(cfg));
        rig.q[0] = 0.4;
        rig.q[1] = cs.q2;
        ASSERT_EQ(rig.measure(x, RECTIFY_AXIS_X | RECTIFY_AXIS_Y), RECTIFY_OK);
        ASSERT_EQ(rig.step(4000), RECTIFY_OK);
        const double w = arm.l1 * arm.l2 * std::fabs(std::sin(cs.q2));
        EXPECT_NEAR(rig.out.manipulability, w, 1e-6 * w + 1e-15);
        ASSERT_TRUE(std::isfinite(rig.out.correction[0]) && std::isfinite(rig.out.correction[1]));
        if (!cs.damped) {
            EXPECT_EQ(rig.out.damping, 0.0);
            EXPECT_EQ(rig.out.limits & RECTIFY_LIMIT_DAMPING, 0u);
            continue;
        }
        EXPECT_NE(rig.out.limits & RECTIFY_LIMIT_DAMPING, 0u);
        const double lambda = cfg.damping_max * (1.0 - w / cfg.manipulability_threshold);
        EXPECT_GT(rig.out.damping, 0.0);
        // lambda follows w, so within what w is held to above (near the
        // singularity w's last pivot cancels: 1e-8 of w at q2 = 1e-4).
        EXPECT_NEAR(rig.out.damping, lambda,
                    1e-9 * cfg.damping_max + cfg.damping_max * (1e-6 * w + 1e-15) / cfg.manipulability_threshold);
        EXPECT_LE(norm(rig.out.correction, 2), cnorm / (2.0 * rig.out.damping) * (1 + 1e-9));

        MatrixKin snapshot; // the same Jacobian as the callback produced
        planar2_callback(&arm, rig.q, 2, snapshot.J);
        const double c[kDim] = {rig.out.task_correction[0], rig.out.task_correction[1], 0, 0, 0, 0};
        const auto ref = reference_dls(snapshot.J, 2, cfg.task_axes, c, rig.out.damping * rig.out.damping);
        const double scale = std::hypot(ref[0], ref[1]);
        EXPECT_NEAR(rig.out.correction[0], ref[0], 1e-9 * scale);
        EXPECT_NEAR(rig.out.correction[1], ref[1], 1e-9 * scale);
    }
}

// The Jacobian is evaluated at the programmed joints (the paper) or, when
// asked, at programmed + previous dq. Catches evaluating at the wrong point.
TEST(JacobianPoint, EvaluatedWhereConfigured)
{
    struct Recorder {
        double q[kMaxJ];
        static int cb(void *user, const double *q, int n, double *jac)
        {
            Recorder *r = static_cast<Recorder *>(user);
            for (int j = 0; j < n; ++j) {
                r->q[j] = q[j];
            }
            for (int k = 0; k < kDim * n; ++k) {
                jac[k] = 0.0;
            }
            for (int j = 0; j < n && j < kDim; ++j) {
                jac[j * kDim + j] = 1.0;
            }
            return 0;
        }
    };
    for (int point = 0; point < 2; ++point) {
        Recorder rec;
        rectify_config cfg = unit_p_config(6, &Recorder::cb, &rec);
        cfg.jacobian_point = static_cast<rectify_jacobian_point>(point);
        Rig rig;
        ASSERT_TRUE(rig.init(cfg));
        for (int j = 0; j < 6; ++j) {
            rig.q[j] = 0.1 * (j + 1);
        }
        const double x[kDim] = {0.001, 0.002, 0.003, 0.004, 0.005, 0.006};
        ASSERT_EQ(rig.measure(x), RECTIFY_OK);
        ASSERT_EQ(rig.step(4000), RECTIFY_OK);
        ASSERT_EQ(rig.step(4000), RECTIFY_OK);
        for (int j = 0; j < 6; ++j) {
            const double expect = rig.q[j] + (point == RECTIFY_JACOBIAN_AT_COMMANDED ? x[j] : 0.0);
            EXPECT_NEAR(rec.q[j], expect, 1e-15) << "point " << point << " joint " << j;
        }
    }
}

// Forward kinematics is diagnostics only: tool_position is FK(commanded).
TEST(ForwardKinematics, ToolPositionIsFkOfCommandedJoints)
{
    Planar2 arm;
    rectify_config cfg = unit_p_config(2, planar2_callback, &arm);
    cfg.task_axes = RECTIFY_AXIS_X | RECTIFY_AXIS_Y;
    cfg.forward_kinematics = [](void *user, const double *q, int, double p[3], double R[9]) {
        const Planar2 *a = static_cast<const Planar2 *>(user);
        p[0] = a->l1 * std::cos(q[0]) + a->l2 * std::cos(q[0] + q[1]);
        p[1] = a->l1 * std::sin(q[0]) + a->l2 * std::sin(q[0] + q[1]);
        p[2] = 0.25;
        for (int k = 0; k < 9; ++k) {
            R[k] = (k % 4 == 0) ? 1.0 : 0.0;
        }
        return 0;
    };
    Rig rig;
    ASSERT_TRUE(rig.init(cfg));
    rig.q[0] = 0.3;
    rig.q[1] = 1.1;
    const double x[kDim] = {0.002, 0.001, 0, 0, 0, 0};
    ASSERT_EQ(rig.measure(x), RECTIFY_OK);
    ASSERT_EQ(rig.step(4000), RECTIFY_OK);
    const double *qc = rig.out.commanded;
    EXPECT_DOUBLE_EQ(rig.out.tool_position[0], arm.l1 * std::cos(qc[0]) + arm.l2 * std::cos(qc[0] + qc[1]));
    EXPECT_DOUBLE_EQ(rig.out.tool_position[1], arm.l1 * std::sin(qc[0]) + arm.l2 * std::sin(qc[0] + qc[1]));
    EXPECT_DOUBLE_EQ(rig.out.tool_position[2], 0.25);
    // To first order the tool moved by c (the correction reached the tool);
    // the second-order term of a 3 mrad joint move is ~1e-5 m.
    const double p0x = arm.l1 * std::cos(0.3) + arm.l2 * std::cos(1.4);
    const double p0y = arm.l1 * std::sin(0.3) + arm.l2 * std::sin(1.4);
    EXPECT_NEAR(rig.out.tool_position[0] - p0x, x[0], 2e-5);
    EXPECT_NEAR(rig.out.tool_position[1] - p0y, x[1], 2e-5);
}

// Redundant arm (n = 7 > 6 rows): dq solves J dq = c exactly and is the
// minimum-norm solution J^T (J J^T)^-1 c. Catches solving in the wrong space
// (J^T J is singular for n > 6) and dropping or mixing columns.
TEST(Redundant, SevenJointsSolveExactlyWithMinimumNorm)
{
    std::mt19937_64 rng(20240607);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int trial = 0; trial < 20; ++trial) {
        SCOPED_TRACE(trial);
        MatrixKin kin;
        for (int k = 0; k < kDim * 7; ++k) {
            kin.J[k] = u(rng);
        }
        rectify_config cfg = unit_p_config(7, matrix_jacobian, &kin);
        cfg.manipulability_threshold = 1e-6;
        Rig rig;
        ASSERT_TRUE(rig.init(cfg));
        double x[kDim];
        for (int i = 0; i < kDim; ++i) {
            x[i] = 0.01 * u(rng);
        }
        ASSERT_EQ(rig.measure(x), RECTIFY_OK);
        ASSERT_EQ(rig.step(4000), RECTIFY_OK);
        ASSERT_EQ(rig.out.damping, 0.0);
        const double cn = norm(x, kDim);
        for (int r = 0; r < kDim; ++r) {
            double v = 0.0;
            for (int j = 0; j < 7; ++j) {
                v += kin.at(r, j) * rig.out.correction[j];
            }
            EXPECT_NEAR(v, x[r], 1e-9 * cn) << "row " << r;
        }
        const auto ref = reference_dls(kin.J, 7, RECTIFY_AXES_ALL, x);
        const double dn = norm(ref.data(), 7);
        for (int j = 0; j < 7; ++j) {
            EXPECT_NEAR(rig.out.correction[j], ref[j], 1e-9 * dn) << "joint " << j;
        }
        std::vector<long double> G(36);
        for (int a = 0; a < 6; ++a) {
            for (int b = 0; b < 6; ++b) {
                long double v = 0;
                for (int j = 0; j < 7; ++j) {
                    v += static_cast<long double>(kin.at(a, j)) * kin.at(b, j);
                }
                G[a * 6 + b] = v;
            }
        }
        const double w = sqrt_det(G, 6);
        EXPECT_NEAR(rig.out.manipulability, w, 1e-9 * w);
    }
}

// Fewer joints than rows (n = 3, six rows): the best the arm can do is the
// least-squares solution (J^T J)^-1 J^T c; its residual is orthogonal to
// every column of J. Catches solving J J^T (singular, rank 3) for n < 6.
TEST(Underactuated, ThreeJointsGiveLeastSquares)
{
    std::mt19937_64 rng(777);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int trial = 0; trial < 20; ++trial) {
        SCOPED_TRACE(trial);
        MatrixKin kin;
        for (int k = 0; k < kDim * 3; ++k) {
            kin.J[k] = u(rng);
        }
        rectify_config cfg = unit_p_config(3, matrix_jacobian, &kin);
        cfg.manipulability_threshold = 1e-6;
        Rig rig;
        ASSERT_TRUE(rig.init(cfg));
        double x[kDim];
        for (int i = 0; i < kDim; ++i) {
            x[i] = 0.01 * u(rng);
        }
        ASSERT_EQ(rig.measure(x), RECTIFY_OK);
        ASSERT_EQ(rig.step(4000), RECTIFY_OK);
        ASSERT_EQ(rig.out.damping, 0.0);
        const double cn = norm(x, kDim);
        double residual[kDim];
        for (int r = 0; r < kDim; ++r) {
            double v = 0.0;
            for (int j = 0; j < 3; ++j) {
                v += kin.at(r, j) * rig.out.correction[j];
            }
            residual[r] = x[r] - v;
        }
        EXPECT_GT(norm(residual, kDim), 1e-6 * cn) << "3 joints cannot reach a generic 6-vector";
        for (int j = 0; j < 3; ++j) {
            double v = 0.0;
            for (int r = 0; r < kDim; ++r) {
                v += kin.at(r, j) * residual[r];
            }
            EXPECT_NEAR(v, 0.0, 1e-12 * cn) << "residual not orthogonal to column " << j;
        }
        const auto ref = reference_dls(kin.J, 3, RECTIFY_AXES_ALL, x);
        const double dn = norm(ref.data(), 3);
        for (int j = 0; j < 3; ++j) {
            EXPECT_NEAR(rig.out.correction[j], ref[j], 1e-10 * dn);
        }
        std::vector<long double> G(9);
        for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b) {
                long double v = 0;
                for (int r = 0; r < 6; ++r) {
                    v += static_cast<long double>(kin.at(r, a)) * kin.at(r, b);
                }
                G[a * 3 + b] = v;
            }
        }
        const double w = sqrt_det(G, 3);
        EXPECT_NEAR(rig.out.manipulability, w, 1e-9 * w) << "manipulability uses J^T J for n < rows";
    }
}

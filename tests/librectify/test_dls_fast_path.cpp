// The damped least squares solve's fast path (6 joints, all six rows: the
// Jacobian read in place, every size a constant) against its general path
// (packed rows, any n and mask), and both against an independent long double
// solve. White-box: dls.h is internal; rectify_dls_solve_general is exposed
// for these tests only.
//
// The contract (issue 13): where both apply, the same outputs within 1e-12
// (in this build they are the same arithmetic, bit for bit); damping exactly
// when the manipulability is below the threshold, on either path.
#include "rectify_test_support.h"

#include <random>
#include <string>

extern "C" {
#include "../../librectify/src/dls.h"
}

using namespace rtest;

namespace
{

using Rng = std::mt19937_64;
constexpr uint32_t kAll = RECTIFY_AXES_ALL;
constexpr double kThreshold = 1e-3; // rectify_config_default's
constexpr double kDampingMax = 0.05;

// A random 6 x n Jacobian (column-major, as the callback's) with the given
// singular values: U diag(s) V^T, U and V orthonormal by Gram-Schmidt of
// Gaussian matrices. Rows beyond the singular values' count get none.
struct Jacobian {
    double J[kDim * kMaxJ] = {};
    double &at(int r, int j)
    {
        return J[j * kDim + r];
    }
};

std::vector<double> orthonormal(Rng &rng, int d)
{
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<double> q(static_cast<size_t>(d * d)); // column k at q[k * d]
    for (int k = 0; k < d; ++k) {
        for (;;) {
            double *col = &q[static_cast<size_t>(k * d)];
            for (int i = 0; i < d; ++i) {
                col[i] = g(rng);
            }
            for (int pass = 0; pass < 2; ++pass) { // twice: orthogonal to rounding
                for (int p = 0; p < k; ++p) {
                    const double *prev = &q[static_cast<size_t>(p * d)];
                    double dot = 0.0;
                    for (int i = 0; i < d; ++i) {
                        dot += col[i] * prev[i];
                    }
                    for (int i = 0; i < d; ++i) {
                        col[i] -= dot * prev[i];
                    }
                }
            }
            double norm2 = 0.0;
            for (int i = 0; i < d; ++i) {
                norm2 += col[i] * col[i];
            }
            if (norm2 > 1e-6) {
                for (int i = 0; i < d; ++i) {
                    col[i] /= std::sqrt(norm2);
                }
                break;
            }
        }
    }
    return q;
}

Jacobian with_singular_values(Rng &rng, int n, const std::vector<double> &s)
{
    const std::vector<double> u = orthonormal(rng, kDim), v = orthonormal(rng, n);
    Jacobian out;
    for (int r = 0; r < kDim; ++r) {
        for (int j = 0; j < n; ++j) {
            double x = 0.0;
            for (size_t k = 0; k < s.size(); ++k) {
                x += u[k * kDim + static_cast<size_t>(r)] * s[k] *
                     v[k * static_cast<size_t>(n) + static_cast<size_t>(j)];
            }
            out.at(r, j) = x;
        }
    }
    return out;
}

std::vector<double> random_c(Rng &rng)
{
    std::uniform_real_distribution<double> u(-2e-3, 2e-3);
    std::vector<double> c(kDim);
    for (double &x : c) {
        x = u(rng);
    }
    return c;
}

struct Solve {
    rectify_dls_result r;
    double dq[kMaxJ];
};

Solve fast(const Jacobian &jac, int n, uint32_t rows, const std::vector<double> &c, double threshold = kThreshold,
           double damping_max = kDampingMax)
{
    Solve s{};
    s.r = rectify_dls_solve(jac.J, n, rows, c.data(), threshold, damping_max, s.dq);
    return s;
}

Solve general(const Jacobian &jac, int n, uint32_t rows, const std::vector<double> &c, double threshold = kThreshold,
              double damping_max = kDampingMax)
{
    Solve s{};
    s.r = rectify_dls_solve_general(jac.J, n, rows, c.data(), threshold, damping_max, s.dq);
    return s;
}

double max_abs(const double *v, int n)
{
    double m = 0.0;
    for (int i = 0; i < n; ++i) {
        m = std::max(m, std::fabs(v[i]));
    }
    return m;
}

// Within 1e-12 of the reference's own scale (1 for a small result).
void expect_close(const Solve &a, const Solve &b, int n, const std::string &what)
{
    const double tol = 1e-12 * std::max(1.0, max_abs(b.dq, n));
    for (int j = 0; j < n; ++j) {
        EXPECT_NEAR(a.dq[j], b.dq[j], tol) << what << ", joint " << j;
    }
    EXPECT_NEAR(a.r.manipulability, b.r.manipulability, 1e-12 * std::max(1.0, b.r.manipulability)) << what;
    EXPECT_NEAR(a.r.damping, b.r.damping, 1e-12) << what;
    EXPECT_EQ(a.r.damped, b.r.damped) << what;
}

// dq = J_r^T (J_r J_r^T)^-1 c_r over the kept rows r, in long double (n >= rows).
std::vector<long double> reference(const Jacobian &jac, int n, uint32_t rows, const std::vector<double> &c)
{
    std::vector<int> r;
    for (int i = 0; i < kDim; ++i) {
        if (rows & (1u << i)) {
            r.push_back(i);
        }
    }
    const int m = static_cast<int>(r.size());
    std::vector<long double> a(static_cast<size_t>(m * (m + 1))); // [A | c], row-major
    for (int i = 0; i < m; ++i) {
        for (int k = 0; k < m; ++k) {
            long double v = 0.0L;
            for (int j = 0; j < n; ++j) {
                v += static_cast<long double>(jac.J[j * kDim + r[i]]) * jac.J[j * kDim + r[k]];
            }
            a[static_cast<size_t>(i * (m + 1) + k)] = v;
        }
        a[static_cast<size_t>(i * (m + 1) + m)] = c[static_cast<size_t>(r[i])];
    }
    for (int col = 0; col < m; ++col) { // A is positive definite: no pivoting needed
        for (int row = col + 1; row < m; ++row) {
            const long double f =
                a[static_cast<size_t>(row * (m + 1) + col)] / a[static_cast<size_t>(col * (m + 1) + col)];
            for (int k = col; k <= m; ++k) {
                a[static_cast<size_t>(row * (m + 1) + k)] -= f * a[static_cast<size_t>(col * (m + 1) + k)];
            }
        }
    }
    std::vector<long double> y(static_cast<size_t>(m));
    for (int i = m - 1; i >= 0; --i) {
        long double v = a[static_cast<size_t>(i * (m + 1) + m)];
        for (int k = i + 1; k < m; ++k) {
            v -= a[static_cast<size_t>(i * (m + 1) + k)] * y[static_cast<size_t>(k)];
        }
        y[static_cast<size_t>(i)] = v / a[static_cast<size_t>(i * (m + 1) + i)];
    }
    std::vector<long double> dq(static_cast<size_t>(n), 0.0L);
    for (int j = 0; j < n; ++j) {
        for (int i = 0; i < m; ++i) {
            dq[static_cast<size_t>(j)] += static_cast<long double>(jac.J[j * kDim + r[i]]) * y[static_cast<size_t>(i)];
        }
    }
    return dq;
}

void expect_reference(const Solve &s, const Jacobian &jac, int n, uint32_t rows, const std::vector<double> &c,
                      const std::string &what)
{
    const std::vector<long double> ref = reference(jac, n, rows, c);
    double scale = 1e-3; // |c|: dq is of its size for these singular values
    for (long double v : ref) {
        scale = std::max(scale, static_cast<double>(std::fabs(v)));
    }
    for (int j = 0; j < n; ++j) {
        EXPECT_NEAR(s.dq[j], static_cast<double>(ref[static_cast<size_t>(j)]), 1e-12 * scale)
            << what << ", joint " << j;
    }
}

std::vector<double> uniform_values(Rng &rng, int count, double lo, double hi)
{
    std::uniform_real_distribution<double> u(lo, hi);
    std::vector<double> s(static_cast<size_t>(count));
    for (double &x : s) {
        x = u(rng);
    }
    return s;
}

} // namespace

// Well conditioned (singular values 0.5 .. 1.5, so w >= 0.5^6 >> 1e-3): no
// damping on either path, the same dq, and that dq the exact inverse.
TEST(DlsFastPath, WellConditionedSixJointsMatchTheGeneralPath)
{
    Rng rng(20261218);
    for (int k = 0; k < 300; ++k) {
        const Jacobian jac = with_singular_values(rng, 6, uniform_values(rng, 6, 0.5, 1.5));
        const std::vector<double> c = random_c(rng);
        const std::string what = "case " + std::to_string(k);
        const Solve f = fast(jac, 6, kAll, c), g = general(jac, 6, kAll, c);
        EXPECT_EQ(f.r.damped, 0) << what;
        EXPECT_EQ(f.r.damping, 0.0) << what;
        EXPECT_GT(f.r.manipulability, kThreshold) << what;
        expect_close(f, g, 6, what);
        expect_reference(f, jac, 6, kAll, c, what);
    }
}

// Near and at the singularity (the smallest singular value 1e-3 .. 0): the
// damped solve, the second factorisation, on both paths alike.
TEST(DlsFastPath, NearSingularSixJointsMatchTheGeneralPath)
{
    Rng rng(20261219);
    const double smallest[] = {1e-2, 1e-3, 1e-5, 1e-8, 1e-12, 0.0};
    int damped = 0, cases = 0;
    for (double s_min : smallest) {
        for (int k = 0; k < 50; ++k) {
            std::vector<double> s = uniform_values(rng, 6, 0.5, 1.5);
            s[5] = s_min;
            if (k % 5 == 0) {
                s[4] = s_min; // two directions at once
            }
            const Jacobian jac = with_singular_values(rng, 6, s);
            const std::vector<double> c = random_c(rng);
            const std::string what = "s_min " + std::to_string(s_min) + ", case " + std::to_string(k);
            const Solve f = fast(jac, 6, kAll, c), g = general(jac, 6, kAll, c);
            expect_close(f, g, 6, what);
            EXPECT_EQ(f.r.damped, f.r.manipulability < kThreshold ? 1 : 0) << what;
            damped += f.r.damped;
            ++cases;
        }
    }
    EXPECT_GT(damped, cases / 2); // the damped branch was exercised, not skipped
}

// Damping switched off (threshold 0): a well-conditioned solve is undamped;
// an exactly singular one takes the trace regularisation; a zero Jacobian
// gives dq = 0. The same on both paths.
TEST(DlsFastPath, UndampedConfigurationAndDegenerateJacobiansMatch)
{
    Rng rng(20261220);
    for (int k = 0; k < 40; ++k) {
        std::vector<double> s = uniform_values(rng, 6, 0.5, 1.5);
        if (k % 2 == 1) {
            s[5] = 0.0;
            s[3] = 0.0;
        }
        const Jacobian jac = with_singular_values(rng, 6, s);
        const std::vector<double> c = random_c(rng);
        const std::string what = "case " + std::to_string(k);
        const Solve f = fast(jac, 6, kAll, c, 0.0, 0.0), g = general(jac, 6, kAll, c, 0.0, 0.0);
        expect_close(f, g, 6, what);
        EXPECT_TRUE(all_finite(f.dq, 6)) << what;
    }
    const Jacobian zero;
    const std::vector<double> c(kDim, 1e-3);
    for (double threshold : {0.0, kThreshold}) {
        const Solve f = fast(zero, 6, kAll, c, threshold, threshold > 0.0 ? kDampingMax : 0.0);
        const Solve g = general(zero, 6, kAll, c, threshold, threshold > 0.0 ? kDampingMax : 0.0);
        expect_close(f, g, 6, "zero Jacobian, threshold " + std::to_string(threshold));
        EXPECT_EQ(max_abs(f.dq, 6), 0.0);
        EXPECT_EQ(f.r.manipulability, 0.0);
    }
}

// Seven joints whose last column is zero are the six-joint arm: the general
// path (J J^T over 7 columns) gives the fast path's dq and a zero seventh
// joint, damped or not.
TEST(DlsFastPath, SevenJointsWithAZeroColumnMatchTheSixJointFastPath)
{
    Rng rng(20261221);
    for (int k = 0; k < 100; ++k) {
        std::vector<double> s = uniform_values(rng, 6, 0.5, 1.5);
        if (k % 2 == 1) {
            s[5] = 1e-4; // damped
        }
        Jacobian jac = with_singular_values(rng, 6, s);
        const std::vector<double> c = random_c(rng);
        const std::string what = "case " + std::to_string(k);
        const Solve f = fast(jac, 6, kAll, c), g7 = general(jac, 7, kAll, c), d7 = fast(jac, 7, kAll, c);
        expect_close(g7, f, 6, what);
        EXPECT_EQ(g7.dq[6], 0.0) << what;
        expect_close(d7, g7, 7, what + " (7 joints dispatched)");
        EXPECT_EQ(f.r.damped, k % 2) << what;
    }
    // A full-rank seven-joint arm: the minimum-norm exact inverse.
    for (int k = 0; k < 50; ++k) {
        const Jacobian jac = with_singular_values(rng, 7, uniform_values(rng, 6, 0.5, 1.5));
        const std::vector<double> c = random_c(rng);
        const Solve s = fast(jac, 7, kAll, c);
        EXPECT_EQ(s.r.damped, 0);
        expect_reference(s, jac, 7, kAll, c, "7 joints, case " + std::to_string(k));
    }
}

// Masked rows are not the fast path: with the rows that are kept the general
// path gives the exact inverse, and the full mask is the fast path's.
TEST(DlsFastPath, MaskedRowsTakeTheGeneralPathAndStayExact)
{
    Rng rng(20261222);
    const uint32_t masks[] = {RECTIFY_AXIS_X | RECTIFY_AXIS_Y | RECTIFY_AXIS_Z, RECTIFY_AXIS_Y | RECTIFY_AXIS_Z,
                              kAll & ~static_cast<uint32_t>(RECTIFY_AXIS_Z), RECTIFY_AXIS_Z};
    for (uint32_t rows : masks) {
        for (int k = 0; k < 50; ++k) {
            const Jacobian jac = with_singular_values(rng, 6, uniform_values(rng, 6, 0.5, 1.5));
            const std::vector<double> c = random_c(rng);
            const std::string what = "rows " + std::to_string(rows) + ", case " + std::to_string(k);
            const Solve f = fast(jac, 6, rows, c), g = general(jac, 6, rows, c);
            expect_close(f, g, 6, what);
            EXPECT_EQ(f.r.damped, 0) << what;
            expect_reference(f, jac, 6, rows, c, what);
        }
    }
}

// Shared helpers for the librectify unit and property tests.
//
// Everything here is deliberately independent of the library's internals:
// the Jacobians are written by hand and the reference solves use long
// double Gaussian elimination, so a test compares the library with a second,
// separate computation of the same contract (rectify/rectify.h).
#ifndef RECTIFY_TESTS_LIBRECTIFY_SUPPORT_H
#define RECTIFY_TESTS_LIBRECTIFY_SUPPORT_H

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "rectify/rectify.h"
#include "rectify_test_peek.h"

namespace rtest
{

constexpr int kDim = RECTIFY_TASK_DIM;
constexpr int kMaxJ = RECTIFY_MAX_JOINTS;
// A realistic LCM utime (2024) so no test accidentally relies on time 0.
constexpr int64_t kT0 = 1700000000000000;

// ------------------------------------------------------------ Jacobians

// A fixed 6 x n matrix (column-major, as the callback contract), optionally
// failing on demand. `calls` counts callback invocations.
struct MatrixKin {
    double J[kDim * kMaxJ] = {};
    int fail = 0; // non-zero: the callback returns failure
    int nan = 0;  // non-zero: the callback "succeeds" but writes a NaN
    int calls = 0;
    double &at(int r, int j)
    {
        return J[j * kDim + r];
    }
};

inline int matrix_jacobian(void *user, const double * /*q*/, int n, double *jac)
{
    MatrixKin *k = static_cast<MatrixKin *>(user);
    ++k->calls;
    if (k->fail) {
        return -1;
    }
    std::memcpy(jac, k->J, sizeof(double) * static_cast<size_t>(kDim * n));
    if (k->nan) {
        jac[0] = std::nan("");
    }
    return 0;
}

inline void set_identity(MatrixKin &k, int n)
{
    std::memset(k.J, 0, sizeof k.J);
    for (int j = 0; j < n && j < kDim; ++j) {
        k.at(j, j) = 1.0;
    }
}

// Planar two-link arm in the x-y plane: x = l1 c1 + l2 c12, y = l1 s1 + l2 s12.
struct Planar2 {
    double l1 = 0.7, l2 = 0.5;
    // Rows the task mask must ignore: fill z and rotation rows with junk.
    bool junk_rows = false;
    int calls = 0;
};

// Hand-derived 2x2 Jacobian d(x, y)/d(q1, q2).
inline void planar2_jacobian_2x2(const Planar2 &a, const double *q, double J[2][2])
{
    const double s1 = std::sin(q[0]), c1 = std::cos(q[0]);
    const double s12 = std::sin(q[0] + q[1]), c12 = std::cos(q[0] + q[1]);
    J[0][0] = -a.l1 * s1 - a.l2 * s12;
    J[0][1] = -a.l2 * s12;
    J[1][0] = a.l1 * c1 + a.l2 * c12;
    J[1][1] = a.l2 * c12;
}

inline int planar2_callback(void *user, const double *q, int n, double *jac)
{
    Planar2 *a = static_cast<Planar2 *>(user);
    ++a->calls;
    if (n != 2) {
        return -1;
    }
    double J[2][2];
    planar2_jacobian_2x2(*a, q, J);
    for (int j = 0; j < 2; ++j) {
        for (int r = 0; r < kDim; ++r) {
            jac[j * kDim + r] = 0.0;
        }
        jac[j * kDim + 0] = J[0][j];
        jac[j * kDim + 1] = J[1][j];
        if (a->junk_rows) {
            for (int r = 2; r < kDim; ++r) {
                jac[j * kDim + r] = 3.0 + r * 1.7 - j * 2.3; // anything: rows are free
            }
        }
    }
    return 0;
}

// ------------------------------------------------------------ config

// Defaults with every limit switched off, plausibility generous, so only the
// PI law and the inverse act. Callers switch on what a test is about.
inline rectify_config open_config(int n, rectify_jacobian_fn fn, void *user)
{
    rectify_config c;
    rectify_config_default(&c, n);
    for (int i = 0; i < kDim; ++i) {
        c.task_limit[i] = INFINITY;
    }
    for (int j = 0; j < kMaxJ; ++j) {
        c.joint_bound_rad[j] = INFINITY;
        c.joint_rate_rad_s[j] = INFINITY;
        c.joint_lower_rad[j] = -INFINITY;
        c.joint_upper_rad[j] = INFINITY;
        c.max_step_rad[j] = INFINITY;
    }
    c.max_step_linear_m = INFINITY;
    c.max_step_angular_rad = INFINITY;
    c.takeover_linear_m = INFINITY;
    c.takeover_angular_rad = INFINITY;
    c.max_servo_gap_us = INT64_MAX;
    c.plausible_linear_m = 1.0;
    c.plausible_angular_rad = 3.0;
    c.jacobian = fn;
    c.user = user;
    return c;
}

inline void set_all(double *v, double x)
{
    for (int i = 0; i < kDim; ++i) {
        v[i] = x;
    }
}

// ------------------------------------------------------------ driving

// Holds one controller and a clock; the helpers assert on the return code so
// a test body reads as the scenario it describes.
struct Rig {
    rectify_controller ctl;
    rectify_step_output out;
    int64_t t = kT0;      // time of the last step issued
    uint32_t seq = 100;   // last sequence number issued
    double q[kMaxJ] = {}; // programmed joints

    Rig()
    {
        std::memset(&ctl, 0, sizeof ctl);
        std::memset(&out, 0, sizeof out);
    }

    ::testing::AssertionResult init(const rectify_config &cfg)
    {
        const rectify_error e = rectify_init(&ctl, &cfg);
        if (e != RECTIFY_OK) {
            return ::testing::AssertionFailure() << "rectify_init: " << rectify_strerror(e);
        }
        return ::testing::AssertionSuccess();
    }

    rectify_error measure_at(int64_t capture, const double *x, uint32_t mask)
    {
        rectify_measurement m;
        std::memset(&m, 0, sizeof m);
        m.capture_utime = capture;
        m.seq = ++seq;
        m.valid_mask = mask;
        for (int i = 0; i < kDim; ++i) {
            m.x_error[i] = x[i];
        }
        return rectify_submit_measurement(&ctl, &m);
    }

    // Measurement captured "now" (at the time of the last step).
    rectify_error measure(const double *x, uint32_t mask = RECTIFY_AXES_ALL)
    {
        return measure_at(t, x, mask);
    }

    rectify_error step_at(int64_t when)
    {
        rectify_step_input in;
        std::memset(&in, 0, sizeof in);
        in.utime = when;
        for (int j = 0; j < kMaxJ; ++j) {
            in.programmed[j] = q[j];
        }
        const rectify_error e = rectify_step(&ctl, &in, &out);
        if (e == RECTIFY_OK) {
            t = when;
        }
        return e;
    }

    rectify_error step(int64_t dt_us)
    {
        return step_at(t + dt_us);
    }
};

// Copy of a controller with the rejection counters (and the sample a
// rejected-as-out-of-order one leaves for re-synchronising the stream) taken
// from `after`, so a memcmp with `after` shows whether anything else changed.
inline bool unchanged_but_rejected(const rectify_controller &before, const rectify_controller &after)
{
    rectify_controller b;
    std::memcpy(&b, &before, sizeof b);
    std::memcpy(peek(b).stats.rejected, peek(after).stats.rejected, sizeof peek(b).stats.rejected);
    peek(b).have_resync = peek(after).have_resync;
    peek(b).resync_seq = peek(after).resync_seq;
    peek(b).resync_utime = peek(after).resync_utime;
    return std::memcmp(&b, &after, sizeof b) == 0;
}

// ------------------------------------------------------------ linear algebra

// Solve A x = b (d x d, row-major) by Gaussian elimination with partial
// pivoting in long double. Returns false if singular.
inline bool solve_ld(std::vector<long double> A, std::vector<long double> &b, int d)
{
    for (int col = 0; col < d; ++col) {
        int piv = col;
        for (int r = col + 1; r < d; ++r) {
            if (std::fabs(A[r * d + col]) > std::fabs(A[piv * d + col])) {
                piv = r;
            }
        }
        if (A[piv * d + col] == 0.0L) {
            return false;
        }
        if (piv != col) {
            for (int k = 0; k < d; ++k) {
                std::swap(A[col * d + k], A[piv * d + k]);
            }
            std::swap(b[col], b[piv]);
        }
        for (int r = col + 1; r < d; ++r) {
            const long double f = A[r * d + col] / A[col * d + col];
            for (int k = col; k < d; ++k) {
                A[r * d + k] -= f * A[col * d + k];
            }
            b[r] -= f * b[col];
        }
    }
    for (int r = d - 1; r >= 0; --r) {
        long double v = b[r];
        for (int k = r + 1; k < d; ++k) {
            v -= A[r * d + k] * b[k];
        }
        b[r] = v / A[r * d + r];
    }
    return true;
}

// Reference minimum-norm / least-squares solution of J(rows) dq = c(rows),
// with optional damping lambda^2 (J column-major 6 x n, as the callback).
inline std::vector<double> reference_dls(const double *J, int n, uint32_t rows, const double *c, double lambda2 = 0.0)
{
    std::vector<int> ri;
    for (int i = 0; i < kDim; ++i) {
        if (rows & (1u << i)) {
            ri.push_back(i);
        }
    }
    const int m = static_cast<int>(ri.size());
    auto Jm = [&](int r, int j) { return static_cast<long double>(J[j * kDim + ri[r]]); };
    std::vector<double> dq(n, 0.0);
    if (n >= m) {
        // dq = J^T (J J^T + l2 I)^-1 c
        std::vector<long double> G(m * m), y(m);
        for (int a = 0; a < m; ++a) {
            for (int b = 0; b < m; ++b) {
                long double v = 0;
                for (int j = 0; j < n; ++j) {
                    v += Jm(a, j) * Jm(b, j);
                }
                G[a * m + b] = v + (a == b ? lambda2 : 0.0);
            }
            y[a] = c[ri[a]];
        }
        if (!solve_ld(G, y, m)) {
            return std::vector<double>(n, NAN);
        }
        for (int j = 0; j < n; ++j) {
            long double v = 0;
            for (int a = 0; a < m; ++a) {
                v += Jm(a, j) * y[a];
            }
            dq[j] = static_cast<double>(v);
        }
    } else {
        // dq = (J^T J + l2 I)^-1 J^T c
        std::vector<long double> G(n * n), y(n);
        for (int a = 0; a < n; ++a) {
            for (int b = 0; b < n; ++b) {
                long double v = 0;
                for (int r = 0; r < m; ++r) {
                    v += Jm(r, a) * Jm(r, b);
                }
                G[a * n + b] = v + (a == b ? lambda2 : 0.0);
            }
            long double v = 0;
            for (int r = 0; r < m; ++r) {
                v += Jm(r, a) * c[ri[r]];
            }
            y[a] = v;
        }
        if (!solve_ld(G, y, n)) {
            return std::vector<double>(n, NAN);
        }
        for (int j = 0; j < n; ++j) {
            dq[j] = static_cast<double>(y[j]);
        }
    }
    return dq;
}

// The C1 smoothstep fade the header promises (1 at u <= 0, 0 at u >= 1),
// written independently of the library.
inline double smooth_fade(double u)
{
    if (u <= 0.0) {
        return 1.0;
    }
    if (u >= 1.0) {
        return 0.0;
    }
    return 1.0 - (3.0 * u * u - 2.0 * u * u * u);
}

} // namespace rtest

#endif

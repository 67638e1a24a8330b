#include "dls.h"

#include <math.h>
#include <string.h>

#include "rectify/rectify.h"

#define DLS_MAX_DIM RECTIFY_TASK_DIM

/* Inlined wherever it is called, so a call with constant sizes compiles to
 * unrolled code (a hint elsewhere: the results are the same either way). */
#if defined(__GNUC__)
#define DLS_INLINE static inline __attribute__((always_inline))
#else
#define DLS_INLINE static inline
#endif
/* The factorisation's loops, whose bounds depend on the outer index, are
 * beyond gcc's own complete unrolling even at constant d; asked, it unrolls
 * them (the order of every sum stays). */
#if defined(__GNUC__) && !defined(__clang__)
#define DLS_UNROLL _Pragma("GCC unroll 6")
#else
#define DLS_UNROLL
#endif

/* LDL^T factor of (A + shift I), where A's strict upper triangle is in `a`
 * and its diagonal in `diag`: L's strict lower triangle goes into `a` (so A
 * stays available for a second, damped factorisation) and the reciprocals of
 * D's pivots into `inv_pivot`. Against a Cholesky factor it takes no square
 * root and divides once per column, not once per entry, on the chain from
 * one column to the next. *pivot_product is the product of the pivots'
 * square roots (the Cholesky factor's diagonal: sqrt(det)), taken aside.
 * Returns 0 if a pivot is not safely positive (numerically singular). */
DLS_INLINE int ldlt(double a[DLS_MAX_DIM][DLS_MAX_DIM], const double *diag, int d, double shift, double *inv_pivot,
                    double *pivot_product)
{
    double scaled[DLS_MAX_DIM][DLS_MAX_DIM] = {{0.0}}; /* L(i, j) * pivot j: the entries before their division */
    double scale = 0.0, product = 1.0, tiny;
    int i, j, k;
    DLS_UNROLL
    for (i = 0; i < d; ++i) {
        if (diag[i] > scale) {
            scale = diag[i];
        }
    }
    tiny = 1e-13 * (scale > 0.0 ? scale : 1.0);
    DLS_UNROLL
    for (j = 0; j < d; ++j) {
        double pivot = diag[j] + shift, inv;
        DLS_UNROLL
        for (k = 0; k < j; ++k) {
            pivot -= a[j][k] * scaled[j][k];
        }
        if (!(pivot > tiny)) {
            *pivot_product = 0.0;
            return 0;
        }
        inv = 1.0 / pivot;
        inv_pivot[j] = inv;
        product *= sqrt(pivot);
        DLS_UNROLL
        for (i = j + 1; i < d; ++i) {
            double v = a[j][i]; /* upper triangle holds A(j, i) = A(i, j) */
            DLS_UNROLL
            for (k = 0; k < j; ++k) {
                v -= a[i][k] * scaled[j][k];
            }
            scaled[i][j] = v;
            a[i][j] = v * inv;
        }
    }
    *pivot_product = product;
    return 1;
}

/* x <- (L D L^T)^-1 x: two unit-triangular substitutions and D's reciprocals
 * between them, so no division at all. */
DLS_INLINE void ldlt_solve(double l[DLS_MAX_DIM][DLS_MAX_DIM], const double *inv_pivot, int d, double *x)
{
    int i, k;
    DLS_UNROLL
    for (i = 0; i < d; ++i) {
        double v = x[i];
        DLS_UNROLL
        for (k = 0; k < i; ++k) {
            v -= l[i][k] * x[k];
        }
        x[i] = v;
    }
    DLS_UNROLL
    for (i = d - 1; i >= 0; --i) {
        double v = x[i] * inv_pivot[i];
        DLS_UNROLL
        for (k = i + 1; k < d; ++k) {
            v -= l[k][i] * x[k];
        }
        x[i] = v;
    }
}

/* The upper triangle of J J^T for a 6 x 6 J stored column-major, into a
 * (and its diagonal into diag). Each entry is the same sum, in the same
 * order over the columns, as the plain loop in dls_core; with the GNU vector
 * extension two entries of a row are summed side by side (one packed
 * multiply and add: the same two IEEE operations per entry), as J's
 * columns hold pairs of rows next to each other. */
#if defined(__GNUC__)
typedef double dls_pair __attribute__((vector_size(16)));

DLS_INLINE dls_pair pair_at(const double *p)
{
    dls_pair v;
    memcpy(&v, p, sizeof v); /* J is only 8-byte aligned */
    return v;
}

DLS_INLINE void gram6(const double *jacobian, double a[DLS_MAX_DIM][DLS_MAX_DIM], double *diag)
{
    /* row i sums the pairs of columns k = 2p, 2p + 1 from the one holding i on */
    dls_pair r0[3] = {{0.0, 0.0}, {0.0, 0.0}, {0.0, 0.0}}, r1[3] = {{0.0, 0.0}, {0.0, 0.0}, {0.0, 0.0}};
    dls_pair r2[2] = {{0.0, 0.0}, {0.0, 0.0}}, r3[2] = {{0.0, 0.0}, {0.0, 0.0}};
    dls_pair r4 = {0.0, 0.0}, r5 = {0.0, 0.0};
    int j, k;
    /* in two passes over J, rows 0-1 and rows 2-5: twelve sums at once would
     * not fit in the sixteen registers of x86-64 */
    DLS_UNROLL
    for (j = 0; j < 6; ++j) {
        const double *col = jacobian + (size_t)6 * (size_t)j;
        const dls_pair p0 = pair_at(col), p1 = pair_at(col + 2), p2 = pair_at(col + 4);
        const dls_pair x0 = {col[0], col[0]}, x1 = {col[1], col[1]};
        r0[0] += x0 * p0;
        r0[1] += x0 * p1;
        r0[2] += x0 * p2;
        r1[0] += x1 * p0;
        r1[1] += x1 * p1;
        r1[2] += x1 * p2;
    }
    DLS_UNROLL
    for (j = 0; j < 6; ++j) {
        const double *col = jacobian + (size_t)6 * (size_t)j;
        const dls_pair p1 = pair_at(col + 2), p2 = pair_at(col + 4);
        const dls_pair x2 = {col[2], col[2]}, x3 = {col[3], col[3]};
        const dls_pair x4 = {col[4], col[4]}, x5 = {col[5], col[5]};
        r2[0] += x2 * p1;
        r2[1] += x2 * p2;
        r3[0] += x3 * p1;
        r3[1] += x3 * p2;
        r4 += x4 * p2;
        r5 += x5 * p2;
    }
    for (k = 0; k < 6; ++k) {
        a[0][k] = r0[k / 2][k % 2];
    }
    for (k = 1; k < 6; ++k) {
        a[1][k] = r1[k / 2][k % 2];
    }
    for (k = 2; k < 6; ++k) {
        a[2][k] = r2[k / 2 - 1][k % 2];
    }
    for (k = 3; k < 6; ++k) {
        a[3][k] = r3[k / 2 - 1][k % 2];
    }
    a[4][4] = r4[0];
    a[4][5] = r4[1];
    a[5][5] = r5[1];
    for (k = 0; k < 6; ++k) {
        diag[k] = a[k][k];
    }
}
#define DLS_HAVE_GRAM6 1
#else
#define DLS_HAVE_GRAM6 0
#endif

/* The solve proper, over the kept rows of J: element (r, j) of those is
 * jr[r * rs + j * cs], and cr[r] their part of c. Inlined into both callers
 * below, so the arithmetic is the same expression in each, in the same order:
 * the 6 x 6 fast path differs from the general one only in its constant
 * sizes and strides, which let the compiler unroll every loop (and read J in
 * place instead of packing it), not in a result bit (in a build without FMA
 * contraction, as the default x86-64 one). */
DLS_INLINE rectify_dls_result dls_core(const double *jr, int rs, int cs, const double *cr, int m, int n,
                                       double threshold, double damping_max, double *dq)
{
    rectify_dls_result result = {0.0, 0.0, 0, {-1.0, -1.0}};
    double a[DLS_MAX_DIM][DLS_MAX_DIM];                       /* upper triangle: Gram matrix; lower: its factor */
    double diag[DLS_MAX_DIM], inv_pivot[DLS_MAX_DIM] = {0.0}; /* (all d set by ldlt; gcc cannot tell) */
    double rhs[DLS_MAX_DIM] = {0.0};                          /* (all d set below; gcc cannot tell once inlined) */
    double lambda2 = 0.0, w = 0.0;
    int d, i, j, k, task_space;

    /* Solve in the smaller space: m x m for n >= m (J J^T), else n x n (J^T J). */
    task_space = n >= m;
    d = task_space ? m : n;
    if (DLS_HAVE_GRAM6 && rs == 1 && cs == 6 && m == 6 && n == 6) {
#if DLS_HAVE_GRAM6
        gram6(jr, a, diag);
#endif
    } else {
        for (i = 0; i < d; ++i) {
            for (k = i; k < d; ++k) {
                double v = 0.0;
                if (task_space) {
                    for (j = 0; j < n; ++j) {
                        v += jr[i * rs + j * cs] * jr[k * rs + j * cs];
                    }
                } else {
                    for (j = 0; j < m; ++j) {
                        v += jr[j * rs + i * cs] * jr[j * rs + k * cs];
                    }
                }
                a[i][k] = v;
            }
            diag[i] = a[i][i];
        }
    }

    if (task_space && m == RECTIFY_TASK_DIM) {
        result.row_norm2[0] = diag[0] + diag[1] + diag[2];
        result.row_norm2[1] = diag[3] + diag[4] + diag[5];
    }

    if (!ldlt(a, diag, d, 0.0, inv_pivot, &w)) {
        w = 0.0;
    }
    result.manipulability = w;
    if (w < threshold) {
        const double u = 1.0 - w / threshold;
        lambda2 = damping_max * damping_max * u * u;
    }
    if (w <= 0.0 && !(lambda2 > 0.0)) {
        /* Exactly singular with damping switched off: the smallest
         * regularisation that keeps the command finite. */
        double trace = 0.0;
        for (i = 0; i < d; ++i) {
            trace += diag[i];
        }
        lambda2 = 1e-12 * (trace > 0.0 ? trace : 1.0);
    }
    if (lambda2 > 0.0) {
        double ignored;
        result.damping = sqrt(lambda2);
        result.damped = 1;
        if (!ldlt(a, diag, d, lambda2, inv_pivot, &ignored)) {
            /* Only for a zero Jacobian with damping too small to register. */
            for (j = 0; j < n; ++j) {
                dq[j] = 0.0;
            }
            return result;
        }
    }

    if (task_space) {
        for (i = 0; i < m; ++i) {
            rhs[i] = cr[i];
        }
        ldlt_solve(a, inv_pivot, d, rhs);
        for (j = 0; j < n; ++j) {
            double v = 0.0;
            for (i = 0; i < m; ++i) {
                v += jr[i * rs + j * cs] * rhs[i];
            }
            dq[j] = v;
        }
    } else {
        for (i = 0; i < n; ++i) {
            double v = 0.0;
            for (j = 0; j < m; ++j) {
                v += jr[j * rs + i * cs] * cr[j];
            }
            rhs[i] = v;
        }
        ldlt_solve(a, inv_pivot, d, rhs);
        for (j = 0; j < n; ++j) {
            dq[j] = rhs[j];
        }
    }
    return result;
}

rectify_dls_result rectify_dls_solve_general(const double *jacobian, int n, uint32_t rows, const double *c,
                                             double threshold, double damping_max, double *dq)
{
    double jr[RECTIFY_TASK_DIM][RECTIFY_MAX_JOINTS]; /* kept rows, packed row-major */
    double cr[RECTIFY_TASK_DIM];
    int m = 0, i, j;

    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (rows & (1u << i)) {
            for (j = 0; j < n; ++j) {
                jr[m][j] = jacobian[j * 6 + i];
            }
            cr[m] = c[i];
            ++m;
        }
    }
    return dls_core(&jr[0][0], RECTIFY_MAX_JOINTS, 1, cr, m, n, threshold, damping_max, dq);
}

rectify_dls_result rectify_dls_solve(const double *jacobian, int n, uint32_t rows, const double *c, double threshold,
                                     double damping_max, double *dq)
{
    if (n == RECTIFY_TASK_DIM && (rows & RECTIFY_AXES_ALL) == RECTIFY_AXES_ALL) {
        /* Six joints, every row kept (the common arm): J itself, column-major,
         * is the kept rows (rs = 1, cs = 6). Damped or not, the same steps. */
        return dls_core(jacobian, 1, 6, c, RECTIFY_TASK_DIM, RECTIFY_TASK_DIM, threshold, damping_max, dq);
    }
    return rectify_dls_solve_general(jacobian, n, rows, c, threshold, damping_max, dq);
}

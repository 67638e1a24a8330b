#include "dls.h"

#include <math.h>

#include "rectify/rectify.h"

#define DLS_MAX_DIM RECTIFY_TASK_DIM

/* Cholesky in place (lower triangle of a, dimension d). Returns 0 if a pivot
 * is not safely positive, leaving *pivot_product at 0. */
static int cholesky(double a[DLS_MAX_DIM][DLS_MAX_DIM], int d, double *pivot_product)
{
    double scale = 0.0, product = 1.0;
    int i, j, k;
    for (i = 0; i < d; ++i) {
        if (a[i][i] > scale) {
            scale = a[i][i];
        }
    }
    /* Relative tolerance: a pivot this small means numerically singular. */
    {
        const double tiny = 1e-13 * (scale > 0.0 ? scale : 1.0);
        for (j = 0; j < d; ++j) {
            double diag = a[j][j];
            for (k = 0; k < j; ++k) {
                diag -= a[j][k] * a[j][k];
            }
            if (!(diag > tiny)) {
                *pivot_product = 0.0;
                return 0;
            }
            a[j][j] = sqrt(diag);
            product *= a[j][j];
            for (i = j + 1; i < d; ++i) {
                double v = a[i][j];
                for (k = 0; k < j; ++k) {
                    v -= a[i][k] * a[j][k];
                }
                a[i][j] = v / a[j][j];
            }
        }
    }
    *pivot_product = product;
    return 1;
}

static void cholesky_solve(double l[DLS_MAX_DIM][DLS_MAX_DIM], int d, double *x)
{
    int i, k;
    for (i = 0; i < d; ++i) {
        double v = x[i];
        for (k = 0; k < i; ++k) {
            v -= l[i][k] * x[k];
        }
        x[i] = v / l[i][i];
    }
    for (i = d - 1; i >= 0; --i) {
        double v = x[i];
        for (k = i + 1; k < d; ++k) {
            v -= l[k][i] * x[k];
        }
        x[i] = v / l[i][i];
    }
}

rectify_dls_result rectify_dls_solve(const double *jacobian, int n, uint32_t rows,
                                     const double *c, double threshold, double damping_max,
                                     double *dq)
{
    rectify_dls_result result = {0.0, 0.0, 0};
    int row_index[RECTIFY_TASK_DIM];
    int m = 0, d, i, j, k;
    int task_space;
    double gram[DLS_MAX_DIM][DLS_MAX_DIM];
    double work[DLS_MAX_DIM][DLS_MAX_DIM];
    double rhs[DLS_MAX_DIM];
    double lambda2 = 0.0;
    double w = 0.0;

    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (rows & (1u << i)) {
            row_index[m++] = i;
        }
    }
    /* Solve in the smaller space: m x m for n >= m (J J^T), else n x n (J^T J). */
    task_space = n >= m;
    d = task_space ? m : n;

    if (task_space) {
        for (i = 0; i < m; ++i) {
            for (k = 0; k <= i; ++k) {
                double v = 0.0;
                for (j = 0; j < n; ++j) {
                    v += jacobian[j * 6 + row_index[i]] * jacobian[j * 6 + row_index[k]];
                }
                gram[i][k] = v;
                gram[k][i] = v;
            }
        }
    } else {
        for (i = 0; i < n; ++i) {
            for (k = 0; k <= i; ++k) {
                double v = 0.0;
                for (j = 0; j < m; ++j) {
                    v += jacobian[i * 6 + row_index[j]] * jacobian[k * 6 + row_index[j]];
                }
                gram[i][k] = v;
                gram[k][i] = v;
            }
        }
    }

    for (i = 0; i < d; ++i) {
        for (k = 0; k < d; ++k) {
            work[i][k] = gram[i][k];
        }
    }
    if (!cholesky(work, d, &w)) {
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
            trace += gram[i][i];
        }
        lambda2 = 1e-12 * (trace > 0.0 ? trace : 1.0);
    }
    if (lambda2 > 0.0) {
        double ignored;
        for (i = 0; i < d; ++i) {
            for (k = 0; k < d; ++k) {
                work[i][k] = gram[i][k];
            }
            work[i][i] += lambda2;
        }
        if (!cholesky(work, d, &ignored)) {
            /* Only possible for a zero Jacobian with damping too small to
             * register: command no motion. */
            for (j = 0; j < n; ++j) {
                dq[j] = 0.0;
            }
            result.damping = sqrt(lambda2);
            result.damped = 1;
            return result;
        }
        result.damping = sqrt(lambda2);
        result.damped = 1;
    }

    if (task_space) {
        for (i = 0; i < m; ++i) {
            rhs[i] = c[row_index[i]];
        }
        cholesky_solve(work, d, rhs);
        for (j = 0; j < n; ++j) {
            double v = 0.0;
            for (i = 0; i < m; ++i) {
                v += jacobian[j * 6 + row_index[i]] * rhs[i];
            }
            dq[j] = v;
        }
    } else {
        for (i = 0; i < n; ++i) {
            double v = 0.0;
            for (j = 0; j < m; ++j) {
                v += jacobian[i * 6 + row_index[j]] * c[row_index[j]];
            }
            rhs[i] = v;
        }
        cholesky_solve(work, d, rhs);
        for (j = 0; j < n; ++j) {
            dq[j] = rhs[j];
        }
    }
    return result;
}

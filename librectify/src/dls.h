/* Damped least squares solve for librectify (internal). */
#ifndef RECTIFY_DLS_H
#define RECTIFY_DLS_H

#include <stdint.h>

typedef struct rectify_dls_result {
    double manipulability; /* sqrt(det) of the undamped Gram matrix: the product of its LDL^T pivots' roots */
    double damping;        /* lambda actually used */
    int damped;            /* 1 if lambda > 0 */
    /* |J_lin|_F^2 and |J_ang|_F^2 (rows 0-2, 3-5: the Gram matrix's diagonal)
     * when the solve kept all six rows of J J^T, else -1: a cheap bound on
     * the frame's move J d for the per-step motion limit. */
    double row_norm2[2];
} rectify_dls_result;

/*
 * dq = J+ c over the task rows in `rows`. J is 6 x n column-major. With m kept
 * rows, the Gram matrix is J J^T (m x m) when n >= m, else J^T J (n x n).
 * Damping lambda^2 = damping_max^2 (1 - w / threshold)^2 applies only when the
 * manipulability w is below `threshold` (Nakamura-Hanafusa); elsewhere the
 * result equals the exact (pseudo-)inverse. At most two factorisations.
 */
rectify_dls_result rectify_dls_solve(const double *jacobian, int n, uint32_t rows, const double *c, double threshold,
                                     double damping_max, double *dq);

/*
 * The same solve for any n and rows, always through the packed rows: what
 * rectify_dls_solve does for every case but its fast path (n = 6, all six
 * rows). The two are the same arithmetic in the same order, so the same bits
 * (unless a build lets the compiler contract them into FMAs differently;
 * within 1e-12 is the contract). Exposed so the tests can hold the fast path
 * against it.
 */
rectify_dls_result rectify_dls_solve_general(const double *jacobian, int n, uint32_t rows, const double *c,
                                             double threshold, double damping_max, double *dq);

#endif

/* The limits a command passes after its correction: the joint limits
 * (position, correction bound, correction rate), the takeover bound, the
 * per-step motion bound, and for RECTIFY_OUTPUT_TASK the change of the task
 * correction. (The task envelope |c_i| <= task_limit is applied where c is
 * formed, in step.c, and by the anti-windup, in pi.c.) */
#include "rectify_internal.h"

#include <string.h>

/* Never inlined (gcc, clang): for a path the common step rarely takes. */
#if defined(__GNUC__)
#define RECTIFY_OUT_OF_LINE static __attribute__((noinline))
#else
#define RECTIFY_OUT_OF_LINE static
#endif

/*
 * Joint-space limits, in this order:
 *  1. position: each joint's correction is first projected into what its
 *     limits allow, [lower - q, upper - q] widened to contain 0 (a programmed
 *     joint already past a limit gets no correction further out, and the
 *     remaining push back is applied to the command alone, in 4);
 *  2. bound |dq_j| and 3. rate |dq_j - dq_prev_j| <= rate_j dt: both scale the
 *     whole vector, so the task-space direction of the correction survives;
 *  4. the command q + dq is clipped to the limits.
 * The result of 1-3 is what the next step's rate limit starts from, so a
 * joint parked at its limit neither throttles the others nor drags its
 * correction along when the path comes back inside.
 */
RECTIFY_INLINE uint32_t limit_joints(const rectify_impl *ctl, const int n, const double *programmed, double dt_s,
                                     double *dq, double *commanded, double *correction, uint32_t *clipped_joints)
{
    const rectify_config *cfg = &ctl->cfg;
    uint32_t limits = 0u, clipped = 0u, projected_low = 0u, projected_high = 0u;
    double s = 1.0;
    int j;

    for (j = 0; j < n; ++j) {
        const double room_low = cfg->joint_lower_rad[j] - programmed[j];
        const double room_high = cfg->joint_upper_rad[j] - programmed[j];
        const double low = room_low < 0.0 ? room_low : 0.0, high = room_high > 0.0 ? room_high : 0.0;
        if (dq[j] < low) {
            projected_low |= (low == room_low) ? 1u << j : 0u;
            dq[j] = low;
        } else if (dq[j] > high) {
            projected_high |= (high == room_high) ? 1u << j : 0u;
            dq[j] = high;
        }
    }

    for (j = 0; j < n; ++j) {
        const double a = fabs(dq[j]);
        if (a > cfg->joint_bound_rad[j] && cfg->joint_bound_rad[j] / a < s) {
            s = cfg->joint_bound_rad[j] / a;
        }
    }
    if (s < 1.0) {
        limits |= RECTIFY_LIMIT_JOINT_BOUND;
        for (j = 0; j < n; ++j) {
            dq[j] *= s;
        }
    }

    s = 1.0;
    for (j = 0; j < n; ++j) {
        const double change = fabs(dq[j] - ctl->dq_prev[j]);
        const double allowed = cfg->joint_rate_rad_s[j] * dt_s;
        if (change > allowed && allowed / change < s) {
            s = allowed / change;
        }
    }
    if (s < 1.0) {
        limits |= RECTIFY_LIMIT_JOINT_RATE;
        for (j = 0; j < n; ++j) {
            dq[j] = ctl->dq_prev[j] + s * (dq[j] - ctl->dq_prev[j]);
        }
    }

    for (j = 0; j < n; ++j) {
        const double q = programmed[j] + dq[j];
        double q_limited = clamp(q, cfg->joint_lower_rad[j], cfg->joint_upper_rad[j]);
        /* Projected onto a limit and not scaled back since: command the limit
         * itself (q + (limit - q) can miss it by a rounding). */
        if (!(limits & (RECTIFY_LIMIT_JOINT_BOUND | RECTIFY_LIMIT_JOINT_RATE))) {
            if ((projected_low >> j) & 1u) {
                q_limited = cfg->joint_lower_rad[j];
            } else if ((projected_high >> j) & 1u) {
                q_limited = cfg->joint_upper_rad[j];
            }
        }
        commanded[j] = q_limited;
        correction[j] = q_limited - programmed[j];
        /* Reported where the limit holds the command: clipped, or resting on it. */
        if (q_limited != q || q_limited == cfg->joint_lower_rad[j] || q_limited == cfg->joint_upper_rad[j]) {
            if (q_limited != q || ((projected_low | projected_high) >> j) & 1u) {
                clipped |= 1u << j;
            }
        }
    }
    if (clipped) {
        limits |= RECTIFY_LIMIT_JOINT_POSITION;
    }
    *clipped_joints = clipped;
    return limits;
}

uint32_t rectify_limit_joints(const rectify_impl *ctl, const double *programmed, double dt_s, double *dq,
                              double *commanded, double *correction, uint32_t *clipped_joints)
{
    if (ctl->cfg.n_joints == 6) { /* the same stage, for six joints (RECTIFY_INLINE) */
        return limit_joints(ctl, 6, programmed, dt_s, dq, commanded, correction, clipped_joints);
    }
    return limit_joints(ctl, ctl->cfg.n_joints, programmed, dt_s, dq, commanded, correction, clipped_joints);
}

/* Within the takeover bound: each joint within its correction bound and (to
 * one step) within its limits, and the frame's move J * (measured -
 * programmed) within the linear and angular bounds. */
int rectify_within_takeover(const rectify_config *cfg, const double *jacobian, const double *programmed,
                            const double *measured)
{
    double dq[RECTIFY_MAX_JOINTS], lin2 = 0.0, ang2 = 0.0;
    int i, j;
    for (j = 0; j < cfg->n_joints; ++j) {
        const double outside = measured[j] < cfg->joint_lower_rad[j]   ? cfg->joint_lower_rad[j] - measured[j]
                               : measured[j] > cfg->joint_upper_rad[j] ? measured[j] - cfg->joint_upper_rad[j]
                                                                       : 0.0;
        dq[j] = measured[j] - programmed[j];
        if (!(fabs(dq[j]) <= cfg->joint_bound_rad[j]) || !(outside <= cfg->max_step_rad[j])) {
            return 0;
        }
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        double v = 0.0;
        for (j = 0; j < cfg->n_joints; ++j) {
            v += jacobian[j * 6 + i] * dq[j];
        }
        if (i < 3) {
            lin2 += v * v;
        } else {
            ang2 += v * v;
        }
    }
    return sqrt(lin2) <= cfg->takeover_linear_m && sqrt(ang2) <= cfg->takeover_angular_rad;
}

/* A move through the Jacobian this close to a frame bound (this fraction of
 * it), beyond what first order may miss (below), is measured again by the
 * forward kinematics, when given. */
#define RECTIFY_STEP_FK_BAND 1e-2

/* Column k of a serial chain's Jacobian (revolute or prismatic joints, the
 * frame on the last link) turns, as joint j moves, by at most the largest
 * column per rad: its rate of change is an axis crossed with column k or
 * with column j. So the true move of the frame for joints moving by sd from
 * `from`, measured through a Jacobian taken `away` (rad, summed over the
 * joints) from there, differs from that measure by at most
 * C |sd|_1 (away + |sd|_1 / 2), to first order in `away` (the half: the move's
 * own curvature), C the largest column's norm, bounded here by the rows'
 * Frobenius norm: in metres at the origin, in rad in rotation. */
RECTIFY_INLINE double first_order_miss(const double c, const double l1, const double away)
{
    return c * l1 * (away + 0.5 * l1);
}

/* The largest fraction s <= 1 of the move d that keeps each joint within
 * max_step_rad and the frame's origin within the linear and angular bounds
 * through `jacobian` (NULL: joints only), taken `away` rad (summed over the
 * joints) from where the move starts (< 0: not known). The frame's move is
 * measured on the move already scaled to the joint bounds (a far target
 * would overflow J d); a move it cannot measure (not finite) is no move at
 * all. *near is set when the measured move, with what first order may miss
 * (first_order_miss), comes within `band` of a frame bound (always when
 * `away` is not known). */
RECTIFY_INLINE double step_scale(const rectify_config *cfg, const int n, const double *d, const double *jacobian,
                                 const double *row_norm2, const double band, const double away, int *near)
{
    double s = 1.0, l1 = 0.0, c_lin, c_ang;
    int i, j;
    *near = 0;
    for (j = 0; j < n; ++j) {
        const double a = fabs(d[j]);
        l1 += a;
        if (a > cfg->max_step_rad[j] && cfg->max_step_rad[j] / a < s) {
            s = cfg->max_step_rad[j] / a;
        }
    }
    if (jacobian == NULL) {
        return s;
    }
    l1 *= s;
    if (row_norm2 != NULL && row_norm2[0] >= 0.0) {
        c_lin = sqrt(row_norm2[0]);
        c_ang = sqrt(row_norm2[1]);
        if (away >= 0.0 && band > 0.0) {
            /* |J_lin sd| <= |J_lin|_F |sd| (Cauchy-Schwarz, row by row), so
             * a move this far inside both bounds, with what first order may
             * miss, needs no J (sd): the product below would leave s as it
             * is and find it far from the bounds. The margin covers the
             * rounding of either side; a non-finite bound fails the test. */
            double d2 = 0.0, sd;
            for (j = 0; j < n; ++j) {
                d2 += d[j] * d[j];
            }
            sd = s * sqrt(d2);
            if ((c_lin * sd + first_order_miss(c_lin, l1, away)) * (1.0 + 1e-9) < band * cfg->max_step_linear_m &&
                (c_ang * sd + first_order_miss(c_ang, l1, away)) * (1.0 + 1e-9) < band * cfg->max_step_angular_rad) {
                return s;
            }
        }
    } else {
        double lin2 = 0.0, ang2 = 0.0;
        for (j = 0; j < n; ++j) {
            for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
                const double x = jacobian[j * 6 + i];
                if (i < 3) {
                    lin2 += x * x;
                } else {
                    ang2 += x * x;
                }
            }
        }
        c_lin = sqrt(lin2);
        c_ang = sqrt(ang2);
    }
    {
        double v[RECTIFY_TASK_DIM] = {0.0}, lin2 = 0.0, ang2 = 0.0, lin, ang, s_frame = 1.0;
        /* v = J (s d), column by column: each v[i] still sums over j in
         * order, so the same bits as row by row, with an inner loop of
         * constant length along J's contiguous columns. */
        for (j = 0; j < n; ++j) {
            const double sd = s * d[j];
            for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
                v[i] += jacobian[j * 6 + i] * sd;
            }
        }
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            if (i < 3) {
                lin2 += v[i] * v[i];
            } else {
                ang2 += v[i] * v[i];
            }
        }
        lin = sqrt(lin2);
        ang = sqrt(ang2);
        if (!is_finite(lin) || !is_finite(ang)) {
            return 0.0;
        }
        *near = away < 0.0 ? l1 > 0.0
                           : lin + first_order_miss(c_lin, l1, away) > band * cfg->max_step_linear_m ||
                                 ang + first_order_miss(c_ang, l1, away) > band * cfg->max_step_angular_rad;
        if (lin > cfg->max_step_linear_m) {
            s_frame = cfg->max_step_linear_m / lin;
        }
        if (ang > cfg->max_step_angular_rad && cfg->max_step_angular_rad / ang < s_frame) {
            s_frame = cfg->max_step_angular_rad / ang;
        }
        s *= s_frame;
    }
    return s;
}

/* The angle (rad) of the rotation from a to b (row-major 3x3): of a^T b,
 * from its skew part and trace, accurate for small angles too. */
static double rotation_angle(const double *a, const double *b)
{
    double m[9];
    int i, j, k;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            m[i * 3 + j] = 0.0;
            for (k = 0; k < 3; ++k) {
                m[i * 3 + j] += a[k * 3 + i] * b[k * 3 + j];
            }
        }
    }
    {
        const double x = m[7] - m[5], y = m[2] - m[6], z = m[3] - m[1];
        return atan2(0.5 * sqrt(x * x + y * y + z * z), 0.5 * (m[0] + m[4] + m[8] - 1.0));
    }
}

/* Tries of the forward-kinematics measure: the move scales almost linearly
 * with s, so the second try is within the bounds in practice. */
#define RECTIFY_STEP_FK_TRIES 4

/* The command at fraction s of the move d from `from` (both ends inside the
 * joint limits, so the clamp only removes rounding). */
RECTIFY_INLINE double step_joint(const rectify_config *cfg, const double from, const double d, const double s,
                                 const int j)
{
    return clamp(s > 0.0 ? from + s * d : from, cfg->joint_lower_rad[j], cfg->joint_upper_rad[j]);
}

/* s, reduced until the forward kinematics' move of the frame from `from` is
 * within the linear and angular bounds too (a little inside: 1e-9 of them).
 * A forward kinematics that fails, or gives what is not finite, leaves the
 * first-order measure (s) to stand; a move still too long after the tries is
 * not made. At most 1 + RECTIFY_STEP_FK_TRIES callbacks. The pose of the
 * joints at the s returned is left in *pose when it was measured. */
static double fk_step_scale(const rectify_config *cfg, const int n, const double *from, const double *d, double s,
                            rectify_fk_pose *pose)
{
    double p0[3], r0[9];
    double *const q = pose->q, *const p = pose->position, *const r = pose->rotation;
    int j, t;
    if (!(s > 0.0) || cfg->forward_kinematics(cfg->user, from, n, p0, r0) != 0 || !all_finite(p0, 3) ||
        !all_finite(r0, 9)) {
        return s;
    }
    for (t = 0; t < RECTIFY_STEP_FK_TRIES; ++t) {
        double lin, ang, ratio = 1.0;
        for (j = 0; j < n; ++j) {
            q[j] = step_joint(cfg, from[j], d[j], s, j);
        }
        if (cfg->forward_kinematics(cfg->user, q, n, p, r) != 0 || !all_finite(p, 3) || !all_finite(r, 9)) {
            return s;
        }
        lin = sqrt((p[0] - p0[0]) * (p[0] - p0[0]) + (p[1] - p0[1]) * (p[1] - p0[1]) + (p[2] - p0[2]) * (p[2] - p0[2]));
        ang = rotation_angle(r0, r);
        if (lin > cfg->max_step_linear_m) {
            ratio = cfg->max_step_linear_m / lin;
        }
        if (ang > cfg->max_step_angular_rad && cfg->max_step_angular_rad / ang < ratio) {
            ratio = cfg->max_step_angular_rad / ang;
        }
        if (!(ratio < 1.0)) {
            pose->valid = 1;
            return s;
        }
        s *= ratio * (1.0 - 1e-9);
    }
    return 0.0;
}

/* Joints this far (rad, summed over them) from where the step's Jacobian was
 * taken make it too rough a measure of the move from there (about this
 * fraction of it). */
#define RECTIFY_STEP_JACOBIAN_REACH 1e-4

/* The move d = commanded - from, and how far `from` is from where the
 * Jacobian was taken, summed over the joints (-1 when not known). Returns
 * whether the whole move is clear of every bound: each joint within
 * max_step_rad (|d|_1 within the least of them) and, by
 * |J_lin d| <= |J_lin|_F |d| (Cauchy-Schwarz, row by row) with what first
 * order may miss, the frame's move inside `band` of both frame bounds, so
 * that it needs no J d. The common step, in one pass; the margin covers the
 * rounding. A NaN or infinite move or distance, or row norms not known (NULL,
 * negative), fail the test; an infinite bound passes it. */
RECTIFY_INLINE int move_clear(const rectify_config *cfg, const int n, const double *commanded, const double *from,
                              const double *jacobian_at, const double *row_norm2, const double band, double *d,
                              double *away)
{
    const double *const at = jacobian_at != NULL ? jacobian_at : from;
    double l1 = 0.0, d2 = 0.0, off = 0.0, least = cfg->max_step_rad[0], m;
    int j;
    for (j = 0; j < n; ++j) {
        d[j] = commanded[j] - from[j];
        l1 += fabs(d[j]);
        d2 += d[j] * d[j];
        off += fabs(from[j] - at[j]);
        least = cfg->max_step_rad[j] < least ? cfg->max_step_rad[j] : least;
    }
    *away = jacobian_at != NULL ? off : -1.0;
    if (!(l1 <= least) || jacobian_at == NULL || row_norm2 == NULL || !(row_norm2[0] >= 0.0) ||
        !(row_norm2[1] >= 0.0) || !(band > 0.0)) {
        return 0;
    }
    m = (sqrt(d2) + first_order_miss(1.0, l1, off)) * (1.0 + 1e-9);
    m *= m; /* compared squared: no square root of the row norms */
    return row_norm2[0] * m < (band * cfg->max_step_linear_m) * (band * cfg->max_step_linear_m) &&
           row_norm2[1] * m < (band * cfg->max_step_angular_rad) * (band * cfg->max_step_angular_rad);
}

/* The step that move_clear did not find clear: d measured and scaled. */
RECTIFY_INLINE void scale_command_step(const rectify_config *cfg, const int n, const double *from, const double *d,
                                       const double away, const double *jacobian, const double *row_norm2,
                                       const double band, const double *programmed, rectify_step_output *o,
                                       rectify_fk_pose *pose)
{
    double *commanded = o->commanded;
    double s;
    int j, near;
    s = step_scale(cfg, n, d, jacobian, row_norm2, band, away, &near);
    if (!(s < 1.0) && !near) {
        return;
    }
    if (away > RECTIFY_STEP_JACOBIAN_REACH) {
        double jacobian_from[RECTIFY_TASK_DIM * RECTIFY_MAX_JOINTS];
        memset(jacobian_from, 0, sizeof(double) * 6u * (size_t)n);
        s = cfg->jacobian(cfg->user, from, n, jacobian_from) == 0 && all_finite(jacobian_from, 6 * n)
                ? step_scale(cfg, n, d, jacobian_from, NULL, band, 0.0, &near)
                : 0.0;
    }
    if (near && cfg->forward_kinematics != NULL) {
        s = fk_step_scale(cfg, n, from, d, s, pose);
    }
    if (!(s < 1.0)) {
        return; /* the forward kinematics found the whole move within the bounds */
    }
    for (j = 0; j < n; ++j) {
        /* s = 0 when the move overflowed to inf: stay (0 * inf is NaN). */
        commanded[j] = step_joint(cfg, from[j], d[j], s, j);
        o->correction[j] = commanded[j] - programmed[j];
        if (commanded[j] != cfg->joint_lower_rad[j] && commanded[j] != cfg->joint_upper_rad[j]) {
            o->position_limited_joints &= ~(1u << j); /* held back short of the limit */
        }
    }
    if (o->position_limited_joints == 0u) {
        o->limits &= ~RECTIFY_LIMIT_JOINT_POSITION;
    }
    o->limits |= RECTIFY_LIMIT_COMMAND_STEP;
}

/* Out of line, so that the common step keeps its registers. */
RECTIFY_OUT_OF_LINE void scale_command_step_n(const rectify_config *cfg, const double *from, const double *d,
                                              const double away, const double *jacobian, const double *row_norm2,
                                              const double band, const double *programmed, rectify_step_output *o,
                                              rectify_fk_pose *pose)
{
    if (cfg->n_joints == 6) { /* the same stage, for six joints (RECTIFY_INLINE) */
        scale_command_step(cfg, 6, from, d, away, jacobian, row_norm2, band, programmed, o, pose);
    } else {
        scale_command_step(cfg, cfg->n_joints, from, d, away, jacobian, row_norm2, band, programmed, o, pose);
    }
}

/*
 * The motion-safety stage, after every other limit: the move from the
 * command in effect (`from`, inside the joint limits) is scaled down, its
 * direction kept, to the per-step bounds. The frame's move is measured
 * through the step's Jacobian; when the command in effect is not where that
 * was taken (catching up after a takeover or a program jump, or held off the
 * program by a large correction) and the bound acts or the move comes near
 * it (with what first order may miss from there), through a second Jacobian
 * at `from` (if that fails: no move). With forward kinematics given, a move
 * that comes near a frame bound (RECTIFY_STEP_FK_BAND, with what first order
 * may miss) is measured by the forward kinematics too and scaled until it is
 * within the bounds there as well; on a kinematics fault (the Jacobian is
 * the last good one, taken elsewhere) every move is. Scaling keeps the
 * command between two points inside the joint limits, so inside them too.
 */
RECTIFY_INLINE void limit_command_step(const rectify_config *cfg, const int n, const double *from,
                                       const double *jacobian, const double *row_norm2, const double *jacobian_at,
                                       const double *programmed, rectify_step_output *o, rectify_fk_pose *pose)
{
    double d[RECTIFY_MAX_JOINTS], away; /* move_clear sets the first n */
    const double band = cfg->forward_kinematics != NULL ? 1.0 - RECTIFY_STEP_FK_BAND : 1.0;
    if (!move_clear(cfg, n, o->commanded, from, jacobian_at, row_norm2, band, d, &away)) {
        scale_command_step_n(cfg, from, d, away, jacobian, row_norm2, band, programmed, o, pose);
    }
}

void rectify_limit_command_step(const rectify_config *cfg, const double *from, const double *jacobian,
                                const double *row_norm2, const double *jacobian_at, const double *programmed,
                                rectify_step_output *o, rectify_fk_pose *pose)
{
    pose->valid = 0;
    if (cfg->n_joints == 6) { /* the same stage, for six joints (RECTIFY_INLINE) */
        limit_command_step(cfg, 6, from, jacobian, row_norm2, jacobian_at, programmed, o, pose);
    } else {
        limit_command_step(cfg, cfg->n_joints, from, jacobian, row_norm2, jacobian_at, programmed, o, pose);
    }
}

/*
 * RECTIFY_OUTPUT_TASK: the change of the task correction from the one in
 * effect, limited per axis by task_rate * dt and as a whole (direction kept)
 * by the per-step motion bound: the same two stages as the joint output's
 * rate limit and motion bound, in task space.
 */
uint32_t rectify_limit_task_change(const rectify_impl *ctl, double dt_s, double *c)
{
    const rectify_config *cfg = &ctl->cfg;
    double d[RECTIFY_TASK_DIM], lin2 = 0.0, ang2 = 0.0, s = 1.0, lin, ang;
    uint32_t limits = 0u;
    int i;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        const double allowed = cfg->task_rate[i] * dt_s;
        d[i] = c[i] - ctl->task_prev[i];
        if (fabs(d[i]) > allowed) {
            d[i] = d[i] > 0.0 ? allowed : -allowed;
            limits |= RECTIFY_LIMIT_JOINT_RATE;
        }
        if (i < 3) {
            lin2 += d[i] * d[i];
        } else {
            ang2 += d[i] * d[i];
        }
    }
    lin = sqrt(lin2);
    ang = sqrt(ang2);
    if (lin > cfg->max_step_linear_m) {
        s = cfg->max_step_linear_m / lin;
    }
    if (ang > cfg->max_step_angular_rad && cfg->max_step_angular_rad / ang < s) {
        s = cfg->max_step_angular_rad / ang;
    }
    if (s < 1.0) {
        limits |= RECTIFY_LIMIT_COMMAND_STEP;
    }
    if (limits == 0u) {
        return 0u; /* c untouched: prev + (c - prev) need not round back to c */
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        c[i] = ctl->task_prev[i] + s * d[i];
    }
    return limits;
}

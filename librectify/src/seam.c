/* RECTIFY_MODE_SEAM_MODEL: the seam as points in the robot's base frame,
 * ordered by distance along the path, and a local quadratic fit of them at
 * the tool's own path distance (docs/method.md section 13; extrapolated, a
 * line unless the points show a curvature). With rx measured, each point also carries the plate's direction across the
 * seam, fitted the same way, for the tool's roll. */
#include "rectify_internal.h"

/* Samples merged into one point weigh at most this much (a robot standing
 * still follows a seam that moves under it with this memory, in samples). */
#define SEAM_WEIGHT_MAX 16.0
/* The most of the kinematics' second order the model adds back, m and rad. */
#define SEAM_KINEMATIC_BIAS_MAX     2e-3
#define SEAM_KINEMATIC_BIAS_MAX_RAD 0.05
/* A model within this of the correction in effect takes over without a blend, m and rad. */
#define SEAM_SEAMLESS_M   1e-4
#define SEAM_SEAMLESS_RAD 1e-3
/* A fit's curvature (extrapolated) or early slope counts where it stands out
 * of the points' scatter by this many standard errors, squared (3 sigma). */
#define SEAM_SIGNIFICANT_Z2 9.0

static const rectify_seam_point *point(const rectify_seam_model *m, int k)
{
    return &m->points[(m->oldest + k) % RECTIFY_SEAM_POINTS];
}

static double dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* out = R v and out = R^T v, R a row-major rotation (rectify_fk_fn). */
static void rotate(const double *rot, const double *v, double *out)
{
    out[0] = rot[0] * v[0] + rot[1] * v[1] + rot[2] * v[2];
    out[1] = rot[3] * v[0] + rot[4] * v[1] + rot[5] * v[2];
    out[2] = rot[6] * v[0] + rot[7] * v[1] + rot[8] * v[2];
}

static void rotate_back(const double *rot, const double *v, double *out)
{
    out[0] = rot[0] * v[0] + rot[3] * v[1] + rot[6] * v[2];
    out[1] = rot[1] * v[0] + rot[4] * v[1] + rot[7] * v[2];
    out[2] = rot[2] * v[0] + rot[5] * v[1] + rot[8] * v[2];
}

/* The angular axes the model sets: rx once measured, and the direction axes. */
static uint32_t angular_modelled(const rectify_impl *s)
{
    return (s->seam.has_rx ? (uint32_t)RECTIFY_AXIS_RX : 0u) | s->cfg.seam_direction_axes;
}

/* w = log(R), the rotation vector of a row-major rotation (angles well below pi). */
static void rotation_log(const double *r, double *w)
{
    const double c = clamp(0.5 * (r[0] + r[4] + r[8] - 1.0), -1.0, 1.0), angle = acos(c), sn = sin(angle);
    const double k = angle < 1e-6 ? 0.5 : 0.5 * angle / sn;
    w[0] = k * (r[7] - r[5]);
    w[1] = k * (r[2] - r[6]);
    w[2] = k * (r[3] - r[1]);
}

/* Values the fit carries: the point, and the plate's direction once a
 * sample of this model has measured rx (the points before carry the tool's). */
static int model_values(const rectify_impl *s)
{
    return s->seam.has_rx ? SEAM_VALUES : 3;
}

/* The first point with s >= at (count if none). */
static int lower_bound(const rectify_seam_model *m, double at)
{
    int lo = 0, hi = m->count;
    while (lo < hi) {
        const int mid = lo + (hi - lo) / 2;
        if (point(m, mid)->s < at) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    return lo;
}

/* ------------------------------------------------------------------ intake */

static void insert(rectify_impl *s, double at, const double v[SEAM_VALUES])
{
    rectify_seam_model *m = &s->seam;
    const double spacing = s->cfg.seam_point_spacing_m;
    int i;
    if (m->count > 0) {
        rectify_seam_point *last = &m->points[(m->oldest + m->count - 1) % RECTIFY_SEAM_POINTS];
        if (at < last->s - spacing) {
            m->pending_flags |= RECTIFY_SEAM_UNPLACED; /* behind the model: the path went back */
            s->stats.seam_unplaced++;
            return;
        }
        if (at < last->s + spacing) {
            const double w = last->weight, total = w + 1.0;
            last->s = (w * last->s + at) / total;
            for (i = 0; i < SEAM_VALUES; ++i) {
                last->v[i] = (w * last->v[i] + v[i]) / total;
            }
            last->weight = total < SEAM_WEIGHT_MAX ? total : SEAM_WEIGHT_MAX;
            return;
        }
    }
    if (m->count == RECTIFY_SEAM_POINTS) {
        if (m->points[m->oldest].s > m->path_s - s->cfg.seam_fit_length_m) {
            m->pending_flags |= RECTIFY_SEAM_OVERFLOW; /* the tool still needed it */
            s->stats.seam_overflows++;
        }
        m->oldest = (m->oldest + 1) % RECTIFY_SEAM_POINTS;
        m->count--;
    }
    {
        rectify_seam_point *np = &m->points[(m->oldest + m->count) % RECTIFY_SEAM_POINTS];
        np->s = at;
        for (i = 0; i < SEAM_VALUES; ++i) {
            np->v[i] = v[i];
        }
        np->weight = 1.0;
        m->count++;
        s->stats.seam_points++;
    }
}

void rectify_seam_intake(rectify_impl *s, const rectify_measurement *ms, uint32_t used)
{
    const rectify_config *cfg = &s->cfg;
    rectify_seam_model *m = &s->seam;
    double q[RECTIFY_MAX_JOINTS], position[3], rotation[9], x[3], v[SEAM_VALUES], from_path[3], along;
    int i;
    if (!m->have_tangent || !rectify_history_joints_at(s, ms->capture_utime, q) ||
        cfg->forward_kinematics(cfg->user, q, cfg->n_joints, position, rotation) != 0 || !all_finite(position, 3) ||
        !all_finite(rotation, 9)) {
        m->pending_flags |= RECTIFY_SEAM_UNPLACED;
        s->stats.seam_unplaced++;
        return;
    }
    for (i = 0; i < 3; ++i) {
        x[i] = cfg->seam_sensor_point_m[i] + ((used & (1u << i)) ? ms->x_error[i] : 0.0);
    }
    rotate(rotation, x, v);
    for (i = 0; i < 3; ++i) {
        v[i] += position[i];
        from_path[i] = v[i] - m->prog_position[i];
    }
    if (used & RECTIFY_AXIS_RX) { /* the plate line in the laser plane: (0, cos rx, sin rx) */
        x[0] = 0.0;
        x[1] = cos(ms->x_error[3]);
        x[2] = sin(ms->x_error[3]);
        rotate(rotation, x, v + 3);
        m->has_rx = 1;
    } else if (m->count > 0) { /* rx not measured this time: the last seen */
        const rectify_seam_point *last = point(m, m->count - 1);
        for (i = 3; i < SEAM_VALUES; ++i) {
            v[i] = last->v[i];
        }
    } else { /* nor ever: the tool's, as corrected now */
        x[0] = 0.0;
        x[1] = cos(s->predicted_u[3]);
        x[2] = sin(s->predicted_u[3]);
        rotate(m->prog_rotation, x, v + 3);
    }
    /* Its path distance: its projection on the programmed path (the line
     * through the last step's programmed point along the path's direction). */
    along = m->path_s + dot3(from_path, m->tangent);
    if (m->count == 0 && along > m->path_s + cfg->seam_point_spacing_m) {
        /* A new model, seen ahead of the tool: it starts where the tool is (the
         * correction in effect), so the stretch the sensor could not see is a
         * straight taper onto the first seen point, not a hold. */
        double tool[SEAM_VALUES];
        rotate(m->prog_rotation, s->predicted_u, tool);
        for (i = 0; i < 3; ++i) {
            tool[i] += m->prog_position[i];
        }
        x[0] = 0.0;
        x[1] = cos(s->predicted_u[3]);
        x[2] = sin(s->predicted_u[3]);
        rotate(m->prog_rotation, x, tool + 3);
        insert(s, m->path_s, tool);
    }
    insert(s, along, v);
}

/* ---------------------------------------------------------------- the fit */

/* rhs[i] += (w, w u, w u^2) (v[i] - ref[i]) for the first n values. */
static inline void add_moments(double rhs[][4], const double *v, const double *ref, int n, double w, double wu,
                               double wuu)
{
    int i;
    for (i = 0; i < n; ++i) {
        const double d = v[i] - ref[i];
        rhs[i][0] += w * d;
        rhs[i][1] += wu * d;
        rhs[i][2] += wuu * d;
    }
}

/* rhs[i][3] += w (v[i] - ref[i])^2: the scatter, for the significance tests. */
static void add_squares(double rhs[][4], const double *v, const double *ref, int n, double w)
{
    int i;
    for (i = 0; i < n; ++i) {
        const double d = v[i] - ref[i];
        rhs[i][3] += w * d * d;
    }
}

/* The fit's values, and the point's derivative along the path (0 where
 * the fit has no slope). */
static void put_fit(rectify_seam_now *now, const double *fit, const double *slope, int values)
{
    int i;
    for (i = 0; i < 3; ++i) {
        now->seam[i] = fit[i];
        now->plate[i] = values > 3 ? fit[3 + i] : 0.0;
        now->direction[i] = slope[i];
    }
}

/* The model at path distance `at` into now->seam (and now->plate) and its
 * flags; 0 if it has nothing there (underflow). */
static int evaluate(const rectify_impl *s, double at, rectify_seam_now *now)
{
    const rectify_config *cfg = &s->cfg;
    const rectify_seam_model *m = &s->seam;
    const double h = cfg->seam_fit_length_m, bound = cfg->seam_extrapolation_max_m;
    const int values = model_values(s);
    double s_min, s_max, at_eval, centre, ref[SEAM_VALUES], sum[5] = {0, 0, 0, 0, 0}, rhs[SEAM_VALUES][4] = {{0}};
    double coef[3], fit[SEAM_VALUES], slope[3], t, span;
    int lo, hi, k, i, extrapolated, scatter;
    if (m->count == 0) {
        now->flags |= RECTIFY_SEAM_UNDERFLOW;
        return 0;
    }
    s_min = point(m, 0)->s;
    s_max = point(m, m->count - 1)->s;
    if (at < s_min - bound) {
        now->flags |= RECTIFY_SEAM_UNDERFLOW;
        return 0;
    }
    now->covered = at <= s_max + bound;
    at_eval = now->covered ? at : s_max + bound;
    if (!now->covered) {
        now->flags |= RECTIFY_SEAM_BEYOND_BOUND;
    }
    if (at < s_min || at > s_max) {
        now->flags |= RECTIFY_SEAM_EXTRAPOLATED;
    }
    centre = clamp(at_eval, s_min, s_max);
    k = lower_bound(m, centre);
    if (k > 0 && k < m->count && point(m, k)->s - point(m, k - 1)->s > cfg->seam_gap_m) {
        now->flags |= RECTIFY_SEAM_GAP;
        if (centre < point(m, k)->s) {
            /* Inside the gap: the straight line across it (a fit would lean on
             * whichever side has more points). */
            const rectify_seam_point *a = point(m, k - 1), *b = point(m, k);
            const double u = (centre - a->s) / (b->s - a->s);
            for (i = 0; i < values; ++i) {
                fit[i] = a->v[i] + u * (b->v[i] - a->v[i]);
            }
            for (i = 0; i < 3; ++i) {
                slope[i] = (b->v[i] - a->v[i]) / (b->s - a->s);
            }
            put_fit(now, fit, slope, values);
            return 1;
        }
    }
    /* A centred window where the points surround the tool; where they do
     * not, one reaching twice as far back (as many points, for the larger
     * variance of a fit's end point). */
    {
        const double from = at_eval > s_max ? s_max - 2.0 * h : centre - h;
        const double to = at_eval < s_min ? s_min + 2.0 * h : centre + h;
        lo = lower_bound(m, from);
        hi = lower_bound(m, to);
        while (hi < m->count && point(m, hi)->s <= to) {
            hi++;
        }
    }
    if (hi - lo < 2) { /* a gap wider than the window: the two points either side */
        lo = k > 0 ? k - 1 : 0;
        hi = lo + 2 <= m->count ? lo + 2 : m->count;
    }
    for (i = 0; i < values; ++i) {
        ref[i] = point(m, lo)->v[i];
    }
    span = point(m, hi - 1)->s - point(m, lo)->s;
    extrapolated = at_eval < s_min || at_eval > s_max;
    scatter = extrapolated || span < 0.25 * h; /* only the significance tests below need it */
    /* Weighted least squares in t = (s - centre) / h, about ref: sums of w t^k and w t^k p. */
    for (k = lo; k < hi; ++k) {
        const rectify_seam_point *pt = point(m, k);
        const double u = (pt->s - centre) / h, w = pt->weight, wu = w * u, wuu = wu * u;
        sum[0] += w;
        sum[1] += wu;
        sum[2] += wuu;
        sum[3] += wuu * u;
        sum[4] += wuu * u * u;
        if (values == 3) { /* a constant count, so the common case unrolls */
            add_moments(rhs, pt->v, ref, 3, w, wu, wuu);
        } else {
            add_moments(rhs, pt->v, ref, SEAM_VALUES, w, wu, wuu);
        }
        if (scatter) {
            add_squares(rhs, pt->v, ref, values, w);
        }
    }
    t = (at_eval - centre) / h;
    {
        /* Quadratic where the points span enough of the window to determine
         * a curvature, else a line where they span a quarter of it or show a
         * slope beyond their scatter, else their mean (the first points of a
         * model are few and close). Extrapolated (the sensor at the torch,
         * over the loop delay), a curvature the scatter made up costs more
         * than a real one gains, so there the quadratic must show its
         * curvature beyond the scatter too (an arc does; the waviness and
         * noise of a straight seam do not). */
        const double det3 = sum[0] * (sum[2] * sum[4] - sum[3] * sum[3]) -
                            sum[1] * (sum[1] * sum[4] - sum[3] * sum[2]) + sum[2] * (sum[1] * sum[3] - sum[2] * sum[2]);
        const double det2 = sum[0] * sum[2] - sum[1] * sum[1];
        const double scale = sum[0] * sum[0];
        const int quadratic = hi - lo >= 4 && span >= h && det3 > 1e-9 * scale * sum[0];
        for (i = 0; i < values; ++i) {
            const double *b = rhs[i];
            int curved = quadratic;
            if (quadratic) {
                coef[0] = (b[0] * (sum[2] * sum[4] - sum[3] * sum[3]) - sum[1] * (b[1] * sum[4] - sum[3] * b[2]) +
                           sum[2] * (b[1] * sum[3] - sum[2] * b[2])) /
                          det3;
                coef[1] = (sum[0] * (b[1] * sum[4] - b[2] * sum[3]) - b[0] * (sum[1] * sum[4] - sum[3] * sum[2]) +
                           sum[2] * (sum[1] * b[2] - b[1] * sum[2])) /
                          det3;
                coef[2] = (sum[0] * (sum[2] * b[2] - sum[3] * b[1]) - sum[1] * (sum[1] * b[2] - b[1] * sum[2]) +
                           b[0] * (sum[1] * sum[3] - sum[2] * sum[2])) /
                          det3;
                if (extrapolated) {
                    /* coef[2]^2 / var(coef[2]) against z^2, var(coef[2]) = sigma^2 det2 / det3,
                     * sigma^2 the residual per point (a merged point weighs its samples). */
                    const double rss = b[3] - (coef[0] * b[0] + coef[1] * b[1] + coef[2] * b[2]);
                    const double sigma2 = rss > 0.0 ? rss / (double)(hi - lo - 3) : 0.0;
                    curved = coef[2] * coef[2] * det3 > SEAM_SIGNIFICANT_Z2 * sigma2 * det2;
                }
            }
            if (!curved) {
                int sloped = 0;
                if (hi - lo >= 2 && det2 > 1e-9 * scale) {
                    coef[0] = (b[0] * sum[2] - sum[1] * b[1]) / det2;
                    coef[1] = (sum[0] * b[1] - sum[1] * b[0]) / det2;
                    coef[2] = 0.0;
                    sloped = span >= 0.25 * h;
                    /* var(coef[1]) = sigma^2 sum[0] / det2; 5 points give the scatter 3 degrees of freedom. */
                    if (!sloped && hi - lo >= 5) {
                        const double rss = b[3] - (coef[0] * b[0] + coef[1] * b[1]);
                        const double sigma2 = rss > 0.0 ? rss / (double)(hi - lo - 2) : 0.0;
                        sloped = coef[1] * coef[1] * det2 > SEAM_SIGNIFICANT_Z2 * sigma2 * sum[0];
                    }
                }
                if (!sloped) {
                    coef[0] = b[0] / sum[0];
                    coef[1] = 0.0;
                    coef[2] = 0.0;
                }
            }
            fit[i] = ref[i] + coef[0] + t * (coef[1] + t * coef[2]);
            if (i < 3) {
                slope[i] = (coef[1] + 2.0 * t * coef[2]) / h;
            }
        }
    }
    put_fit(now, fit, slope, values);
    return 1;
}

/* ------------------------------------------------------------- per step */

void rectify_seam_locate(const rectify_impl *s, const rectify_step_input *in, rectify_seam_now *now, int *fault)
{
    const rectify_config *cfg = &s->cfg;
    const rectify_seam_model *m = &s->seam;
    double moved[3], ds = 0.0, d[3], along;
    int i;
    now->flags = m->pending_flags;
    now->usable = 0;
    now->covered = 0;
    now->have_pose = 0;
    now->have_tangent = m->have_tangent;
    now->path_s = m->path_s;
    for (i = 0; i < 3; ++i) {
        now->tangent[i] = m->tangent[i];
        now->seam[i] = 0.0;
        now->plate[i] = 0.0;
        now->direction[i] = 0.0;
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        now->c[i] = 0.0;
    }
    if (cfg->forward_kinematics(cfg->user, in->programmed, cfg->n_joints, now->position, now->rotation) != 0 ||
        !all_finite(now->position, 3) || !all_finite(now->rotation, 9)) {
        *fault = 1;
        return;
    }
    now->have_pose = 1;
    if (m->have_path) {
        for (i = 0; i < 3; ++i) {
            moved[i] = now->position[i] - m->prog_position[i];
        }
        ds = sqrt(dot3(moved, moved));
        if (ds > 1e-9) { /* the path's direction where the program moves */
            for (i = 0; i < 3; ++i) {
                now->tangent[i] = moved[i] / ds;
            }
            now->have_tangent = 1;
        }
    }
    now->path_s = in->has_path_distance ? in->path_distance_m : m->path_s + ds;
    /* Indexed by path distance, not time: the command for the programmed
     * point at s is the seam at s, whenever the robot gets there. */
    if (!evaluate(s, now->path_s, now)) {
        return;
    }
    /* The model's point against the programmed one, across the path, in the measurement frame. */
    for (i = 0; i < 3; ++i) {
        d[i] = now->seam[i] - now->position[i];
    }
    along = now->have_tangent ? dot3(d, now->tangent) : 0.0;
    for (i = 0; i < 3; ++i) {
        d[i] -= along * now->tangent[i];
    }
    rotate_back(now->rotation, d, now->c);
    for (i = 0; i < 3; ++i) {
        now->c[i] += m->kinematic_bias[i];
    }
    if (model_values(s) > 3) { /* the roll about x that turns the tool's y onto the plate's direction */
        double plate[3];
        rotate_back(now->rotation, now->plate, plate);
        now->c[3] = atan2(plate[2], plate[1]);
    }
    if (cfg->seam_direction_axes != 0u) {
        /* The turn from the programmed path's direction to the seam's, about
         * the measurement frame's y and z; held where the fit has no slope. */
        double seam_dir[3], path_dir[3];
        rotate_back(now->rotation, now->direction, seam_dir);
        rotate_back(now->rotation, now->tangent, path_dir);
        if (dot3(seam_dir, seam_dir) > 0.25 && now->have_tangent) {
            now->c[4] = atan2(-seam_dir[2], seam_dir[0]) - atan2(-path_dir[2], path_dir[0]);
            now->c[5] = atan2(seam_dir[1], seam_dir[0]) - atan2(path_dir[1], path_dir[0]);
        } else {
            now->c[4] = s->predicted_u[4];
            now->c[5] = s->predicted_u[5];
        }
    }
    for (i = 3; i < RECTIFY_TASK_DIM; ++i) {
        if (angular_modelled(s) & (1u << i)) {
            now->c[i] += m->kinematic_bias[i];
        }
    }
    now->usable = all_finite(now->c, RECTIFY_TASK_DIM);
}

/* q + J+ c moves the tool by c only to first order; a large correction (an
 * arc taught as a chord: 15 mm) misses it by ~|c|^2 / arm length. What this
 * step's command missed on the measured linear axes (measurement frame) is
 * added to the next step's c: a fixed-point iteration on the robot's own
 * kinematics (no sensor, no delay), held while a limit or the damping shaped
 * the command. */
static void update_kinematic_bias(const rectify_impl *s, rectify_seam_model *m, const rectify_seam_now *now,
                                  const rectify_step_output *o, const double *tool_rotation)
{
    const uint32_t angular = angular_modelled(s) & s->measured_axes;
    const uint32_t shaped = RECTIFY_LIMIT_TASK_ENVELOPE | RECTIFY_LIMIT_JOINT_BOUND | RECTIFY_LIMIT_JOINT_RATE |
                            RECTIFY_LIMIT_JOINT_POSITION | RECTIFY_LIMIT_DAMPING | RECTIFY_LIMIT_COMMAND_STEP;
    double miss[3], target[3];
    int i;
    if ((o->limits & shaped) != 0u || o->state != RECTIFY_STATE_TRACKING) {
        return;
    }
    for (i = 0; i < 3; ++i) {
        target[i] = o->task_correction[i] - ((s->measured_axes & (1u << i)) ? m->kinematic_bias[i] : 0.0);
    }
    rotate(now->rotation, target, miss); /* (programmed + R (c - bias)) - FK(command), base frame */
    for (i = 0; i < 3; ++i) {
        miss[i] += now->position[i] - o->tool_position[i];
    }
    rotate_back(now->rotation, miss, target); /* the same in the measurement frame */
    for (i = 0; i < 3; ++i) {
        if (s->measured_axes & (1u << i)) {
            m->kinematic_bias[i] =
                clamp(m->kinematic_bias[i] + target[i], -SEAM_KINEMATIC_BIAS_MAX, SEAM_KINEMATIC_BIAS_MAX);
        }
    }
    if (angular != 0u) { /* the same for the angles: log(R_programmed^T R_command) against c - bias */
        double rel[9], got[3];
        int j, k;
        for (i = 0; i < 3; ++i) {
            for (j = 0; j < 3; ++j) {
                double v = 0.0;
                for (k = 0; k < 3; ++k) {
                    v += now->rotation[k * 3 + i] * tool_rotation[k * 3 + j];
                }
                rel[i * 3 + j] = v;
            }
        }
        rotation_log(rel, got);
        for (i = 3; i < RECTIFY_TASK_DIM; ++i) {
            if (angular & (1u << i)) {
                const double missed = o->task_correction[i] - m->kinematic_bias[i] - got[i - 3];
                m->kinematic_bias[i] =
                    clamp(m->kinematic_bias[i] + missed, -SEAM_KINEMATIC_BIAS_MAX_RAD, SEAM_KINEMATIC_BIAS_MAX_RAD);
            }
        }
    }
}

void rectify_seam_commit(rectify_impl *s, const rectify_step_input *in, const rectify_seam_now *now,
                         const double *u_now, const rectify_step_output *o, const double *tool_rotation, int have_tool)
{
    rectify_seam_model *m = &s->seam;
    const uint32_t modelled = s->measured_axes & (RECTIFY_SEAM_AXES | s->cfg.seam_direction_axes);
    int i;
    m->pending_flags = 0u;
    if (!now->have_pose) {
        return; /* a kinematics fault: the path state and the hand-over stay as they were */
    }
    for (i = 0; i < 3; ++i) {
        m->prog_position[i] = now->position[i];
        m->tangent[i] = now->tangent[i];
    }
    for (i = 0; i < 9; ++i) {
        m->prog_rotation[i] = now->rotation[i];
    }
    m->have_tangent = now->have_tangent;
    m->path_s = now->path_s;
    m->have_path = 1;
    if (now->covered) {
        m->covered_utime = in->utime;
        m->have_covered = 1;
    }
    if (have_tool && now->usable && m->usable) {
        update_kinematic_bias(s, m, now, o, tool_rotation);
    }
    if (now->usable != m->usable) {
        /* A model that starts where the correction is (the taper from the
         * tool) needs no blend: within one step's bound it is continuous. */
        const double seamless = s->cfg.max_step_linear_m < SEAM_SEAMLESS_M ? s->cfg.max_step_linear_m : SEAM_SEAMLESS_M;
        const double angular_seamless =
            s->cfg.max_step_angular_rad < SEAM_SEAMLESS_RAD ? s->cfg.max_step_angular_rad : SEAM_SEAMLESS_RAD;
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            if (modelled & (1u << i)) {
                s->integral[i] = u_now[i]; /* hold what is in effect (and blend from it) */
                if (now->usable && fabs(now->c[i] - u_now[i]) > (i < 3 ? seamless : angular_seamless)) {
                    rectify_fades_start_blend(s, i);
                }
            }
        }
        m->usable = now->usable;
    }
}

int64_t rectify_seam_state_age(const rectify_impl *s, int64_t utime, const rectify_seam_now *now, int64_t sensor_age_us)
{
    int64_t age;
    if (now->covered) {
        return 0;
    }
    if (!s->seam.have_covered) {
        return sensor_age_us;
    }
    age = time_diff(utime, s->seam.covered_utime);
    return sensor_age_us >= 0 && sensor_age_us < age ? sensor_age_us : age;
}

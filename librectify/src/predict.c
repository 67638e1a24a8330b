/* RECTIFY_MODE_PREDICTIVE: the history of the task correction in effect, and
 * the per-axis alpha-beta estimate of the seam deviation d = x_E + a
 * (docs/method.md section 8). */
#include "rectify_internal.h"

/* Record the task correction in effect at time t (SEAM_MODEL: and the
 * joints q in effect). */
static void history_push(rectify_impl *s, int64_t t, const double applied[RECTIFY_TASK_DIM], const double *q)
{
    int i;
    if (s->hist_count > 0) {
        const int newest = (s->hist_next + RECTIFY_HISTORY_LEN - 1) % RECTIFY_HISTORY_LEN;
        if (t <= s->hist_utime[newest]) {
            return; /* keep the ring ordered in time */
        }
    }
    s->hist_utime[s->hist_next] = t;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        s->hist_applied[s->hist_next][i] = applied[i];
    }
    if (q != NULL) {
        for (i = 0; i < s->cfg.n_joints; ++i) {
            s->hist_q[s->hist_next][i] = q[i];
        }
    }
    s->hist_next = (s->hist_next + 1) % RECTIFY_HISTORY_LEN;
    if (s->hist_count < RECTIFY_HISTORY_LEN) {
        s->hist_count++;
    }
}

/* Where time t falls in the history: entries `older` and `newer` with weight
 * u on `newer` (older < 0: no history at all). Held beyond the newest and
 * the oldest entry. */
typedef struct history_point {
    int older, newer; /* -1, -1: before the first entry (hist_before) */
    double u;
} history_point;

static history_point history_find(const rectify_impl *s, int64_t t)
{
    history_point p = {-1, -1, 0.0};
    int k;
    for (k = 0; k < s->hist_count; ++k) {
        const int at = (s->hist_next + RECTIFY_HISTORY_LEN - 1 - k) % RECTIFY_HISTORY_LEN;
        if (s->hist_utime[at] <= t) {
            p.older = at;
            if (p.newer >= 0) {
                p.u = (double)time_diff(t, s->hist_utime[at]) /
                      (double)time_diff(s->hist_utime[p.newer], s->hist_utime[at]);
            } else {
                p.newer = at;
            }
            return p;
        }
        p.newer = at;
    }
    if (s->hist_count < RECTIFY_HISTORY_LEN) {
        p.newer = -1; /* before the first step: what rectify_resume took over, or nothing */
    }
    p.older = p.newer; /* older than the whole (wrapped) history: the oldest entry */
    return p;
}

static double history_at(const rectify_impl *s, history_point p, int i)
{
    if (p.older < 0) {
        return s->hist_before[i];
    }
    return s->hist_applied[p.older][i] + p.u * (s->hist_applied[p.newer][i] - s->hist_applied[p.older][i]);
}

int rectify_history_joints_at(const rectify_impl *s, int64_t t, double *q)
{
    const history_point p = history_find(s, t);
    int j;
    if (p.older < 0) {
        return 0; /* before the first entry */
    }
    if (p.older == p.newer &&
        (s->hist_utime[p.older] > t || time_diff(t, s->hist_utime[p.older]) > s->cfg.max_servo_gap_us)) {
        return 0; /* older than the ring, or too long after the newest entry */
    }
    for (j = 0; j < s->cfg.n_joints; ++j) {
        q[j] = s->hist_q[p.older][j] + p.u * (s->hist_q[p.newer][j] - s->hist_q[p.older][j]);
    }
    return 1;
}

/* One sample into axis i's alpha-beta filter. */
static void estimate_update(rectify_impl *s, int i, int64_t capture_utime, double x, history_point at)
{
    const rectify_config *cfg = &s->cfg;
    const uint32_t bit = 1u << i;
    const double d = x + history_at(s, at, i);
    const int64_t since = time_diff(capture_utime, s->est_utime[i]);
    if (!(s->est_axes & bit) || since > cfg->stale_timeout_us || since <= 0) {
        /* (Re)start from this sample; the output blends over from what is in
         * effect (unless a fade was just folded into integral[] for it). */
        if ((s->est_axes & bit) && !s->blend[i].pending) {
            s->integral[i] = s->predicted_u[i];
        }
        s->est_value[i] = d;
        s->est_rate[i] = 0.0;
        s->est_axes |= bit;
        rectify_fades_start_blend(s, i);
    } else {
        const double dt = (double)since * 1e-6;
        const double predicted = s->est_value[i] + s->est_rate[i] * dt;
        const double residual = d - predicted;
        s->est_value[i] = predicted + cfg->predict_alpha * residual;
        const double nominal_s = (double)cfg->sensor_period_us * 1e-6;
        s->est_rate[i] += cfg->predict_beta * residual / (dt > nominal_s ? dt : nominal_s);
    }
    s->est_utime[i] = capture_utime;
}

void rectify_predict_intake(rectify_impl *s, const rectify_measurement *m, uint32_t used)
{
    const history_point at = history_find(s, m->capture_utime);
    int i;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (used & (1u << i)) {
            estimate_update(s, i, m->capture_utime, m->x_error[i], at);
            s->x_last[i] = m->x_error[i];
        }
    }
    s->measured_axes |= used;
}

/* What the sensor will see of this step: the measured correction now, or the
 * commanded one once it has taken effect (on a fault step through the last
 * good Jacobian). */
void rectify_predict_commit(rectify_impl *s, const rectify_step_input *in, const double *jacobian, int fault,
                            const rectify_step_output *o, const double *u_now)
{
    const rectify_config *cfg = &s->cfg;
    const double *jac = fault ? s->jacobian_good : jacobian;
    const int n = cfg->n_joints;
    const int task = cfg->output == RECTIFY_OUTPUT_TASK;
    const int measured = in->has_measured && !task;
    double applied[RECTIFY_TASK_DIM];
    int i, j;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        double a = 0.0;
        s->predicted_u[i] = u_now[i];
        for (j = 0; j < n && !task; ++j) {
            const double dq_in_effect = measured ? in->measured[j] - in->programmed[j] : o->correction[j];
            a += jac[j * 6 + i] * dq_in_effect;
        }
        applied[i] = !(cfg->task_axes & (1u << i)) ? 0.0 : (task ? o->task_correction[i] : a);
    }
    if (task || s->have_jacobian || !fault) {
        const double *q = cfg->mode != RECTIFY_MODE_SEAM_MODEL ? NULL : (measured ? in->measured : o->commanded);
        history_push(s, measured ? in->utime : time_add(in->utime, cfg->actuator_delay_us), applied, q);
    }
}

#include "rectify/rectify.h"

#include <float.h>
#include <math.h>
#include <string.h>

#include "dls.h"

#define RECTIFY_MAGIC 0x52435446u /* "RCTF": set by a successful init */

/* ---------------------------------------------------------------- helpers */

static int is_finite(double v)
{
    return isfinite(v) != 0;
}

/* v * 0 is (+-)0 for every finite v and NaN for NaN and +-inf, so one sum
 * tells about the whole vector without a branch per element. */
static int all_finite(const double *v, int n)
{
    double z = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        z += v[i] * 0.0;
    }
    return z == 0.0;
}

static double clamp(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* 1 at u <= 0, 0 at u >= 1, C1-smooth in between (so the fade has no velocity step). */
static double fade_scale(double u)
{
    if (u <= 0.0) {
        return 1.0;
    }
    if (u >= 1.0) {
        return 0.0;
    }
    return 1.0 - u * u * (3.0 - 2.0 * u);
}

static int initialised(const rectify_controller *ctl)
{
    return ctl->magic == RECTIFY_MAGIC;
}

/* a - b without signed overflow, saturated to the int64 range (timestamps
 * come from outside and may be anything). */
static int64_t time_diff(int64_t a, int64_t b)
{
    if (b < 0 && a > INT64_MAX + b) {
        return INT64_MAX;
    }
    if (b > 0 && a < INT64_MIN + b) {
        return INT64_MIN;
    }
    return a - b;
}

/* a + d for d >= 0, saturated. */
static int64_t time_add(int64_t a, int64_t d)
{
    return a > INT64_MAX - d ? INT64_MAX : a + d;
}

/* Sequence numbers wrap: compare modulo 2^32 (RFC 1982 serial arithmetic). */
static int32_t seq_diff(uint32_t a, uint32_t b)
{
    uint32_t d = a - b;
    return d < 0x80000000u ? (int32_t)d : -(int32_t)(0xFFFFFFFFu - d) - 1;
}

/* The error the proportional term multiplies at the next step (see rectify_proportional). */
static double p_input(const rectify_controller *ctl, int i)
{
    if (ctl->cfg.proportional == RECTIFY_PROPORTIONAL_PULSE && !(ctl->pulse_axes & (1u << i))) {
        return 0.0;
    }
    return ctl->x_last[i];
}

/* The part of p_input that stays in the correction between samples: a PULSE
 * is transient, so scale folds and bumpless gain changes leave it alone. */
static double held_p_input(const rectify_controller *ctl, int i)
{
    return ctl->cfg.proportional == RECTIFY_PROPORTIONAL_PULSE ? 0.0 : ctl->x_last[i];
}

/* PREDICTIVE: record the task correction in effect at time t. */
static void history_push(rectify_controller *ctl, int64_t t, const double applied[RECTIFY_TASK_DIM])
{
    int i;
    if (ctl->hist_count > 0) {
        const int newest = (ctl->hist_next + RECTIFY_HISTORY_LEN - 1) % RECTIFY_HISTORY_LEN;
        if (t <= ctl->hist_utime[newest]) {
            return; /* keep the ring ordered in time */
        }
    }
    ctl->hist_utime[ctl->hist_next] = t;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        ctl->hist_applied[ctl->hist_next][i] = applied[i];
    }
    ctl->hist_next = (ctl->hist_next + 1) % RECTIFY_HISTORY_LEN;
    if (ctl->hist_count < RECTIFY_HISTORY_LEN) {
        ctl->hist_count++;
    }
}

/* PREDICTIVE: where time t falls in the history: entries `older` and
 * `newer` with weight u on `newer` (older < 0: no history at all). Held
 * beyond the newest and the oldest entry. */
typedef struct history_point {
    int older, newer; /* -1, -1: before the first entry (hist_before) */
    double u;
} history_point;

static history_point history_find(const rectify_controller *ctl, int64_t t)
{
    history_point p = {-1, -1, 0.0};
    int k;
    for (k = 0; k < ctl->hist_count; ++k) {
        const int at = (ctl->hist_next + RECTIFY_HISTORY_LEN - 1 - k) % RECTIFY_HISTORY_LEN;
        if (ctl->hist_utime[at] <= t) {
            p.older = at;
            if (p.newer >= 0) {
                p.u = (double)time_diff(t, ctl->hist_utime[at]) /
                      (double)time_diff(ctl->hist_utime[p.newer], ctl->hist_utime[at]);
            } else {
                p.newer = at;
            }
            return p;
        }
        p.newer = at;
    }
    if (ctl->hist_count < RECTIFY_HISTORY_LEN) {
        p.newer = -1; /* before the first step: what rectify_resume took over, or nothing */
    }
    p.older = p.newer; /* older than the whole (wrapped) history: the oldest entry */
    return p;
}

static double history_at(const rectify_controller *ctl, history_point p, int i)
{
    if (p.older < 0) {
        return ctl->hist_before[i];
    }
    return ctl->hist_applied[p.older][i] + p.u * (ctl->hist_applied[p.newer][i] - ctl->hist_applied[p.older][i]);
}

/* PREDICTIVE: one sample into axis i's alpha-beta filter. */
static void estimate_update(rectify_controller *ctl, int i, int64_t capture_utime, double x, history_point at)
{
    const rectify_config *cfg = &ctl->cfg;
    const uint32_t bit = 1u << i;
    const double d = x + history_at(ctl, at, i);
    const int64_t since = time_diff(capture_utime, ctl->est_utime[i]);
    if (!(ctl->est_axes & bit) || since > cfg->stale_timeout_us || since <= 0) {
        /* (Re)start from this sample; the output blends over from what is in
         * effect (unless a fade was just folded into integral[] for it). */
        if ((ctl->est_axes & bit) && !(ctl->blend_pending & bit)) {
            ctl->integral[i] = ctl->predicted_u[i];
        }
        ctl->est_value[i] = d;
        ctl->est_rate[i] = 0.0;
        ctl->est_axes |= bit;
        ctl->blend_axes |= bit;
        ctl->blend_pending |= bit;
    } else {
        const double dt = (double)since * 1e-6;
        const double predicted = ctl->est_value[i] + ctl->est_rate[i] * dt;
        const double residual = d - predicted;
        ctl->est_value[i] = predicted + cfg->predict_alpha * residual;
        const double nominal_s = (double)cfg->sensor_period_us * 1e-6;
        ctl->est_rate[i] += cfg->predict_beta * residual / (dt > nominal_s ? dt : nominal_s);
    }
    ctl->est_utime[i] = capture_utime;
}

/* PREDICTIVE: the correction for axis i at step time utime, before the
 * sensor-loss and disable fades; *estimate gets the bare prediction. */
static double predictive_correction(const rectify_controller *ctl, int i, int64_t utime, int64_t blend_start,
                                    double *estimate, uint32_t *blend_done)
{
    const rectify_config *cfg = &ctl->cfg;
    const uint32_t bit = 1u << i;
    double u, w;
    int64_t horizon;
    if (!(ctl->est_axes & bit)) {
        *estimate = 0.0;
        return ctl->integral[i]; /* held (taken over by rectify_resume) until data arrives */
    }
    /* Extrapolate to when the command takes effect, but not past staleness. */
    horizon = time_diff(time_add(utime, cfg->actuator_delay_us), ctl->est_utime[i]);
    horizon = horizon < 0 ? 0 : horizon;
    if (horizon > time_add(cfg->stale_timeout_us, cfg->actuator_delay_us)) {
        horizon = time_add(cfg->stale_timeout_us, cfg->actuator_delay_us);
    }
    u = ctl->est_value[i] + ctl->est_rate[i] * (double)horizon * 1e-6;
    *estimate = u;
    if (ctl->blend_axes & bit) {
        w = fade_scale((double)time_diff(utime, blend_start) / (double)cfg->ramp_out_duration_us);
        u = w * ctl->integral[i] + (1.0 - w) * u;
        if (w <= 0.0) {
            *blend_done |= bit;
        }
    }
    return u;
}

/*
 * Fold a scale s that is in effect on the correction into the integral, so
 * that after resetting the scale to 1 the correction c = kp*x + I is the same
 * value as s*(kp*x + I) before. s == 0 means nothing is left: start afresh.
 */
static void absorb_scale(rectify_controller *ctl, double s)
{
    int i;
    if (s >= 1.0) {
        return;
    }
    if (ctl->cfg.mode == RECTIFY_MODE_PREDICTIVE && s > 0.0) {
        /* No integral to fold: hold what this fade leaves (the other fades
         * still apply on top) and blend from it. */
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            ctl->integral[i] = s * ctl->predicted_u[i];
            ctl->predicted_u[i] = ctl->integral[i];
        }
        ctl->blend_axes |= ctl->est_axes;
        ctl->blend_pending |= ctl->est_axes;
        return;
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (s <= 0.0) {
            ctl->integral[i] = 0.0;
            ctl->x_last[i] = 0.0;
        } else {
            const double p = ctl->kp[i] * held_p_input(ctl, i);
            ctl->integral[i] = s * (p + ctl->integral[i]) - p;
        }
    }
    if (s <= 0.0) {
        ctl->measured_axes = 0u;
        ctl->pulse_axes = 0u;
        ctl->est_axes = 0u;
        ctl->blend_axes = 0u;
        ctl->blend_pending = 0u;
    }
}

/* ------------------------------------------------------------ public API */

const char *rectify_version(void)
{
    return RECTIFY_VERSION_STRING;
}

double rectify_ki_from_per_sample(double ki_per_sample, double sensor_rate_hz)
{
    return ki_per_sample * sensor_rate_hz;
}

void rectify_config_default(rectify_config *cfg, int n_joints)
{
    int i;
    if (cfg == NULL) {
        return;
    }
    memset(cfg, 0, sizeof *cfg);
    cfg->n_joints = n_joints;
    cfg->mode = RECTIFY_MODE_PI;
    cfg->proportional = RECTIFY_PROPORTIONAL_HOLD;
    cfg->output = RECTIFY_OUTPUT_JOINTS;
    cfg->predict_alpha = 0.1;
    cfg->predict_beta = 0.5 * 0.1 * 0.1 / (2.0 - 0.1);
    cfg->actuator_delay_us = 0;
    cfg->task_axes = RECTIFY_AXES_ALL;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        cfg->kp[i] = 0.0;
        /* The paper's ki = 0.1 per sample at 25 Hz. */
        cfg->ki[i] = rectify_ki_from_per_sample(0.1, 25.0);
        cfg->task_limit[i] = i < 3 ? 0.020 : 0.10;
        cfg->task_rate[i] = i < 3 ? 0.05 : 0.5;
    }
    for (i = 0; i < RECTIFY_MAX_JOINTS; ++i) {
        cfg->joint_bound_rad[i] = 0.35;
        cfg->joint_rate_rad_s[i] = 0.5;
        cfg->joint_lower_rad[i] = -INFINITY;
        cfg->joint_upper_rad[i] = INFINITY;
        cfg->max_step_rad[i] = 0.005;
    }
    cfg->max_step_linear_m = 1e-4;
    cfg->max_step_angular_rad = 1e-3;
    cfg->takeover_linear_m = 0.03;
    cfg->takeover_angular_rad = 0.2;
    cfg->max_servo_gap_us = 20000;
    cfg->manipulability_threshold = 1e-3;
    cfg->damping_max = 0.05;
    cfg->plausible_linear_m = 0.050;
    cfg->plausible_angular_rad = 0.5;
    cfg->sensor_period_us = 40000;
    cfg->servo_period_us = 4000;
    cfg->stale_timeout_us = 300000;
    cfg->ramp_out_after_us = 1000000;
    cfg->ramp_out_duration_us = 1000000;
    cfg->future_tolerance_us = 100000;
    cfg->fault_policy = RECTIFY_FAULT_HOLD_CORRECTION;
    cfg->jacobian_point = RECTIFY_JACOBIAN_AT_PROGRAMMED;
    cfg->jacobian = NULL;
    cfg->forward_kinematics = NULL;
    cfg->user = NULL;
}

static rectify_error validate_gains(const double *kp, const double *ki, int64_t sensor_period_us)
{
    const double period_s = (double)sensor_period_us * 1e-6;
    int i;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        /* kp <= -1 makes (1 + kp) in Theorem 1 non-positive: the loop diverges.
         * ki * period is the gain per sample; at 2 and above the integral
         * alone overshoots each sample by more than the error: unstable with
         * no delay at all. kp beyond RECTIFY_KP_MAX buys nothing (Theorem 1
         * only slows by 1 + kp) and amplifies the noise. */
        if (!(kp[i] > -1.0 && kp[i] <= RECTIFY_KP_MAX) || !(ki[i] >= 0.0 && ki[i] * period_s <= 2.0)) {
            return RECTIFY_E_CONFIG_GAIN;
        }
    }
    return RECTIFY_OK;
}

static rectify_error validate_config(const rectify_config *cfg)
{
    int i, n = cfg->n_joints;
    rectify_error err;
    if (n < 1 || n > RECTIFY_MAX_JOINTS) {
        return RECTIFY_E_CONFIG_JOINT_COUNT;
    }
    if ((cfg->mode != RECTIFY_MODE_PI && cfg->mode != RECTIFY_MODE_PREDICTIVE) ||
        (cfg->proportional != RECTIFY_PROPORTIONAL_HOLD && cfg->proportional != RECTIFY_PROPORTIONAL_PULSE) ||
        (cfg->output != RECTIFY_OUTPUT_JOINTS && cfg->output != RECTIFY_OUTPUT_TASK)) {
        return RECTIFY_E_CONFIG_MODE;
    }
    if (cfg->task_axes == 0u || (cfg->task_axes & ~RECTIFY_AXES_ALL) != 0u) {
        return RECTIFY_E_CONFIG_AXES;
    }
    if (cfg->sensor_period_us <= 0) {
        return RECTIFY_E_CONFIG_TIMING;
    }
    err = validate_gains(cfg->kp, cfg->ki, cfg->sensor_period_us);
    if (err != RECTIFY_OK) {
        return err;
    }
    if (!is_finite(cfg->manipulability_threshold) || !is_finite(cfg->damping_max) ||
        cfg->manipulability_threshold < 0.0 || cfg->damping_max < 0.0 ||
        (cfg->manipulability_threshold > 0.0 && !(cfg->damping_max > 0.0))) {
        return RECTIFY_E_CONFIG_DAMPING;
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (!(cfg->task_limit[i] > 0.0) || !(cfg->task_rate[i] > 0.0)) { /* also rejects NaN; +INFINITY allowed */
            return RECTIFY_E_CONFIG_TASK_LIMIT;
        }
    }
    for (i = 0; i < n; ++i) {
        if (!(cfg->joint_bound_rad[i] > 0.0)) {
            return RECTIFY_E_CONFIG_JOINT_BOUND;
        }
        if (!(cfg->joint_rate_rad_s[i] > 0.0)) {
            return RECTIFY_E_CONFIG_JOINT_RATE;
        }
        if (cfg->joint_lower_rad[i] != cfg->joint_lower_rad[i] ||
            cfg->joint_upper_rad[i] != cfg->joint_upper_rad[i] ||
            !(cfg->joint_lower_rad[i] <= cfg->joint_upper_rad[i]) ||
            cfg->joint_lower_rad[i] == INFINITY || cfg->joint_upper_rad[i] == -INFINITY) {
            return RECTIFY_E_CONFIG_JOINT_LIMITS;
        }
    }
    if (!(cfg->plausible_linear_m > 0.0) || !(cfg->plausible_angular_rad > 0.0)) {
        return RECTIFY_E_CONFIG_PLAUSIBILITY;
    }
    if (cfg->sensor_period_us <= 0 || cfg->servo_period_us <= 0 || cfg->stale_timeout_us <= 0 ||
        cfg->ramp_out_after_us < cfg->stale_timeout_us || cfg->ramp_out_duration_us <= 0 ||
        cfg->future_tolerance_us < 0) {
        return RECTIFY_E_CONFIG_TIMING;
    }
    for (i = 0; i < n; ++i) {
        if (!(cfg->max_step_rad[i] > 0.0)) {
            return RECTIFY_E_CONFIG_MOTION_BOUND;
        }
    }
    if (!(cfg->max_step_linear_m > 0.0) || !(cfg->max_step_angular_rad > 0.0) ||
        !(cfg->takeover_linear_m > 0.0) || !(cfg->takeover_angular_rad > 0.0) ||
        cfg->max_servo_gap_us < cfg->servo_period_us) {
        return RECTIFY_E_CONFIG_MOTION_BOUND;
    }
    if (cfg->fault_policy != RECTIFY_FAULT_HOLD_CORRECTION &&
        cfg->fault_policy != RECTIFY_FAULT_HOLD_COMMAND) {
        return RECTIFY_E_CONFIG_FAULT_POLICY;
    }
    if (cfg->jacobian_point != RECTIFY_JACOBIAN_AT_PROGRAMMED &&
        cfg->jacobian_point != RECTIFY_JACOBIAN_AT_COMMANDED) {
        return RECTIFY_E_CONFIG_FAULT_POLICY;
    }
    if (cfg->jacobian == NULL && cfg->output == RECTIFY_OUTPUT_JOINTS) {
        return RECTIFY_E_CONFIG_KINEMATICS;
    }
    if (cfg->mode == RECTIFY_MODE_PREDICTIVE &&
        (!(cfg->predict_alpha > 0.0 && cfg->predict_alpha <= 1.0) ||
         !(cfg->predict_beta >= 0.0 && cfg->predict_beta < 4.0 - 2.0 * cfg->predict_alpha) ||
         cfg->actuator_delay_us < 0 || cfg->actuator_delay_us > cfg->stale_timeout_us)) {
        return RECTIFY_E_CONFIG_PREDICT;
    }
    return RECTIFY_OK;
}

rectify_error rectify_init(rectify_controller *ctl, const rectify_config *cfg)
{
    rectify_error err;
    int i;
    if (ctl == NULL || cfg == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    err = validate_config(cfg);
    if (err != RECTIFY_OK) {
        return err; /* ctl untouched */
    }
    memset(ctl, 0, sizeof *ctl);
    ctl->cfg = *cfg;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        ctl->kp[i] = cfg->kp[i];
        ctl->ki[i] = cfg->ki[i];
    }
    ctl->enabled = 1;
    ctl->scale_age = 1.0;
    ctl->scale_disable = 1.0;
    ctl->last_output.state = RECTIFY_STATE_WAITING;
    ctl->last_output.sensor_age_us = -1;
    ctl->magic = RECTIFY_MAGIC;
    return RECTIFY_OK;
}

static rectify_error reject(rectify_controller *ctl, rectify_error err)
{
    ctl->stats.rejected[err]++;
    return err;
}

/* How far the sequence number may advance over `elapsed_us`: a sensor
 * counts about one sample per period, and may have dropped a few. */
static int64_t seq_advance_allowed(const rectify_config *cfg, int64_t elapsed_us)
{
    const int64_t periods = elapsed_us / cfg->sensor_period_us;
    return periods > (INT32_MAX - 16) / 4 ? INT32_MAX : 16 + 4 * periods;
}

/* A sample's order against a reference sample (seq, capture time). */
static rectify_error frame_order(const rectify_config *cfg, const rectify_measurement *m, uint32_t seq,
                                 int64_t utime)
{
    const int32_t d = seq_diff(m->seq, seq);
    if (d == 0 || m->capture_utime == utime) {
        return RECTIFY_E_MEAS_DUPLICATE;
    }
    if (d < 0 || m->capture_utime < utime) {
        return RECTIFY_E_MEAS_OUT_OF_ORDER;
    }
    if ((int64_t)d > seq_advance_allowed(cfg, time_diff(m->capture_utime, utime))) {
        return RECTIFY_E_MEAS_SEQ_JUMP;
    }
    return RECTIFY_OK;
}

rectify_error rectify_submit_measurement(rectify_controller *ctl, const rectify_measurement *m)
{
    const rectify_config *cfg;
    uint32_t used;
    double dt_s;
    int i;
    if (ctl == NULL || m == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    if (!initialised(ctl)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    cfg = &ctl->cfg;

    /* --- validate everything before touching any state --- */
    if ((m->valid_mask & ~RECTIFY_AXES_ALL) != 0u) {
        return reject(ctl, RECTIFY_E_MEAS_MASK);
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (m->valid_mask & (1u << i)) {
            const double bound = i < 3 ? cfg->plausible_linear_m : cfg->plausible_angular_rad;
            if (!is_finite(m->x_error[i])) {
                return reject(ctl, RECTIFY_E_MEAS_NONFINITE);
            }
            if (fabs(m->x_error[i]) > bound) {
                return reject(ctl, RECTIFY_E_MEAS_IMPLAUSIBLE);
            }
        }
    }
    if (ctl->have_step && time_diff(m->capture_utime, ctl->last_step_utime) > cfg->future_tolerance_us) {
        return reject(ctl, RECTIFY_E_MEAS_FUTURE);
    }
    if (ctl->have_frame) {
        const rectify_error order = frame_order(cfg, m, ctl->last_seq, ctl->last_frame_utime);
        if (order != RECTIFY_OK) {
            /* One bad sample must not end the stream (a jumped sequence
             * number or a clock restart would make every later sample look
             * old): the sample is kept as a candidate, and the next one that
             * continues it re-synchronises the stream. */
            if (!ctl->have_resync || frame_order(cfg, m, ctl->resync_seq, ctl->resync_utime) != RECTIFY_OK) {
                ctl->have_resync = 1;
                ctl->resync_seq = m->seq;
                ctl->resync_utime = m->capture_utime;
                return reject(ctl, order);
            }
            ctl->stats.seq_resyncs++;
        }
    }

    /* --- accepted --- */
    ctl->have_resync = 0;
    ctl->have_frame = 1;
    ctl->last_seq = m->seq;
    ctl->last_frame_utime = m->capture_utime;
    used = m->valid_mask & cfg->task_axes;
    if (used == 0u) {
        ctl->stats.measurements_empty++; /* the sensor saw no seam: not fresh data */
        return RECTIFY_OK;
    }
    ctl->stats.measurements_accepted++;

    /* Data is fresh again: whatever ramp-out was under way becomes the new start. */
    absorb_scale(ctl, ctl->scale_age);
    ctl->scale_age = 1.0;
    /* A taken-over axis that is measured now stops fading, from where it is. */
    if (ctl->resume_fade_axes & used) {
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            if (ctl->resume_fade_axes & used & (1u << i)) {
                ctl->integral[i] *= ctl->resume_fade_pending ? 1.0 : ctl->scale_resume;
            }
        }
        ctl->resume_fade_axes &= ~used;
    }

    /* Integrate over the real interval; after a gap use one nominal period,
     * so a long silence does not become one huge step. */
    if (ctl->have_measurement && m->capture_utime > ctl->last_capture_utime &&
        time_diff(m->capture_utime, ctl->last_capture_utime) <= cfg->stale_timeout_us) {
        dt_s = (double)(m->capture_utime - ctl->last_capture_utime) * 1e-6;
    } else {
        dt_s = (double)cfg->sensor_period_us * 1e-6;
    }
    ctl->have_measurement = 1;
    ctl->last_capture_utime = m->capture_utime;
    if (!ctl->enabled) {
        return RECTIFY_OK; /* keep time and order; the fade owns the correction */
    }
    if (cfg->mode == RECTIFY_MODE_PREDICTIVE) {
        const history_point at = history_find(ctl, m->capture_utime);
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            if (used & (1u << i)) {
                estimate_update(ctl, i, m->capture_utime, m->x_error[i], at);
                ctl->x_last[i] = m->x_error[i];
            }
        }
        ctl->measured_axes |= used;
        return RECTIFY_OK;
    }

    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        const double limit = cfg->task_limit[i];
        double x, p_new, proposed, c_old, c_new;
        if (!(used & (1u << i))) {
            continue; /* unmeasured this sample: the axis holds its correction */
        }
        x = m->x_error[i];
        /* The correction held between samples, before and after this one (in
         * PULSE the kp part is transient and the step's envelope clamps it). */
        p_new = cfg->proportional == RECTIFY_PROPORTIONAL_PULSE ? 0.0 : ctl->kp[i] * x;
        c_old = ctl->kp[i] * held_p_input(ctl, i) + ctl->integral[i];
        proposed = ctl->integral[i] + ctl->ki[i] * x * dt_s;
        c_new = p_new + proposed;
        /* Anti-windup by conditional integration: an increment that drives c
         * past the envelope is taken only up to the envelope; while a joint
         * bound or position limit holds the command back, the integral may
         * only move the way that reduces |c|. */
        if ((proposed - ctl->integral[i]) * c_new > 0.0) {
            if (fabs(c_new) > limit) {
                const double at_limit = (c_new > 0.0 ? limit : -limit) - p_new;
                proposed = (at_limit - ctl->integral[i]) * c_new > 0.0 ? at_limit : ctl->integral[i];
            } else if (ctl->joint_saturated && fabs(c_new) > fabs(c_old)) {
                proposed = ctl->integral[i];
            }
        }
        /* Bounded by the envelope plus the proportional part now in effect:
         * leaving saturation then takes no longer than the P part does, and a
         * bumpless gain change (which may move I by kp * x) is not undone. */
        {
            const double room = limit + fabs(p_new);
            ctl->integral[i] = clamp(proposed, -room, room);
        }
        ctl->x_last[i] = x;
    }
    ctl->measured_axes |= used;
    ctl->pulse_axes |= used;
    return RECTIFY_OK;
}

rectify_error rectify_set_gains(rectify_controller *ctl, const double kp[RECTIFY_TASK_DIM],
                                const double ki[RECTIFY_TASK_DIM])
{
    rectify_error err;
    int i;
    if (ctl == NULL || kp == NULL || ki == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    if (!initialised(ctl)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    err = validate_gains(kp, ki, ctl->cfg.sensor_period_us);
    if (err != RECTIFY_OK) {
        return reject(ctl, err);
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        /* Bumpless: c = kp*x + I stays the same value under the new kp
         * (PREDICTIVE uses neither). */
        if (ctl->cfg.mode == RECTIFY_MODE_PI) {
            ctl->integral[i] += (ctl->kp[i] - kp[i]) * held_p_input(ctl, i);
        }
        ctl->kp[i] = kp[i];
        ctl->ki[i] = ki[i];
    }
    return RECTIFY_OK;
}

rectify_error rectify_set_enabled(rectify_controller *ctl, int enabled)
{
    if (ctl == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    if (!initialised(ctl)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    enabled = enabled != 0;
    if (enabled == ctl->enabled) {
        return RECTIFY_OK;
    }
    if (enabled) {
        /* Resume from the correction in effect now, part-faded or not. */
        absorb_scale(ctl, ctl->scale_disable);
        ctl->scale_disable = 1.0;
    } else {
        ctl->fade_start_utime = ctl->last_step_utime;
        ctl->fade_pending = !ctl->have_step;
    }
    ctl->enabled = enabled;
    return RECTIFY_OK;
}

static int within_takeover(const rectify_config *cfg, const double *jacobian, const double *programmed,
                           const double *measured);

rectify_error rectify_resume(rectify_controller *ctl, const double *programmed,
                             const double *measured, uint32_t axes)
{
    const rectify_config *cfg;
    double jacobian[RECTIFY_TASK_DIM * RECTIFY_MAX_JOINTS];
    double dq[RECTIFY_MAX_JOINTS];
    int i, j, n;
    if (ctl == NULL || programmed == NULL || measured == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    if (!initialised(ctl)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    cfg = &ctl->cfg;
    n = cfg->n_joints;
    if (cfg->output != RECTIFY_OUTPUT_JOINTS) {
        return reject(ctl, RECTIFY_E_CONFIG_MODE); /* rectify_resume_task takes over a task correction */
    }
    if ((axes & ~RECTIFY_AXES_ALL) != 0u) {
        return reject(ctl, RECTIFY_E_MEAS_MASK);
    }
    if (ctl->have_step) {
        return reject(ctl, RECTIFY_E_RESUME_AFTER_START);
    }
    if (!all_finite(programmed, n) || !all_finite(measured, n)) {
        return reject(ctl, RECTIFY_E_STEP_NONFINITE);
    }
    memset(jacobian, 0, sizeof jacobian);
    if (cfg->jacobian(cfg->user, programmed, n, jacobian) != 0 || !all_finite(jacobian, 6 * n)) {
        return reject(ctl, RECTIFY_E_RESUME_KINEMATICS);
    }
    if (!within_takeover(cfg, jacobian, programmed, measured)) {
        return reject(ctl, RECTIFY_E_RESUME_BOUND);
    }
    for (j = 0; j < n; ++j) {
        dq[j] = measured[j] - programmed[j];
    }
    axes &= cfg->task_axes;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        double c = 0.0;
        if (!(cfg->task_axes & (1u << i))) {
            continue;
        }
        for (j = 0; j < n; ++j) {
            c += jacobian[j * 6 + i] * dq[j];
        }
        ctl->integral[i] = clamp(c, -cfg->task_limit[i], cfg->task_limit[i]);
        ctl->predicted_u[i] = ctl->integral[i];
        ctl->hist_before[i] = c; /* PREDICTIVE: in effect before the first step */
        ctl->x_last[i] = 0.0;
    }
    ctl->resume_fade_axes = cfg->task_axes & ~axes;
    ctl->resume_fade_pending = 1;
    axes = cfg->task_axes;
    ctl->measured_axes |= axes;
    for (j = 0; j < n; ++j) {
        ctl->dq_prev[j] = dq[j];
        ctl->good_correction[j] = dq[j];
        ctl->cmd_prev[j] = clamp(measured[j], cfg->joint_lower_rad[j], cfg->joint_upper_rad[j]);
    }
    ctl->have_command = 1;
    return RECTIFY_OK;
}

rectify_error rectify_resume_task(rectify_controller *ctl, const double *correction, uint32_t axes)
{
    const rectify_config *cfg;
    double lin2 = 0.0, ang2 = 0.0;
    int i;
    if (ctl == NULL || correction == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    if (!initialised(ctl)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    cfg = &ctl->cfg;
    if (cfg->output != RECTIFY_OUTPUT_TASK) {
        return reject(ctl, RECTIFY_E_CONFIG_MODE);
    }
    if ((axes & ~RECTIFY_AXES_ALL) != 0u) {
        return reject(ctl, RECTIFY_E_MEAS_MASK);
    }
    if (ctl->have_step) {
        return reject(ctl, RECTIFY_E_RESUME_AFTER_START);
    }
    if (!all_finite(correction, RECTIFY_TASK_DIM)) {
        return reject(ctl, RECTIFY_E_STEP_NONFINITE);
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        const double c = (cfg->task_axes & (1u << i)) ? correction[i] : 0.0;
        if (i < 3) {
            lin2 += c * c;
        } else {
            ang2 += c * c;
        }
    }
    if (!(sqrt(lin2) <= cfg->takeover_linear_m) || !(sqrt(ang2) <= cfg->takeover_angular_rad)) {
        return reject(ctl, RECTIFY_E_RESUME_BOUND);
    }
    axes &= cfg->task_axes;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        const double c = (cfg->task_axes & (1u << i)) ? correction[i] : 0.0;
        ctl->integral[i] = clamp(c, -cfg->task_limit[i], cfg->task_limit[i]);
        ctl->predicted_u[i] = ctl->integral[i];
        ctl->hist_before[i] = c;
        ctl->x_last[i] = 0.0;
        ctl->task_prev[i] = c; /* the robot holds it: the change limits start from here */
    }
    ctl->resume_fade_axes = cfg->task_axes & ~axes;
    ctl->resume_fade_pending = 1;
    ctl->measured_axes |= cfg->task_axes;
    ctl->have_command = 1;
    return RECTIFY_OK;
}

const rectify_stats *rectify_get_stats(const rectify_controller *ctl)
{
    return ctl == NULL ? NULL : &ctl->stats;
}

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
static uint32_t limit_joints(const rectify_controller *ctl, const double *programmed, double dt_s,
                             double *dq, double *commanded, double *correction,
                             uint32_t *clipped_joints)
{
    const rectify_config *cfg = &ctl->cfg;
    const int n = cfg->n_joints;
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

/* Within the takeover bound: each joint within its correction bound and (to
 * one step) within its limits, and the frame's move J * (measured -
 * programmed) within the linear and angular bounds. */
static int within_takeover(const rectify_config *cfg, const double *jacobian, const double *programmed,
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

/* The largest fraction s <= 1 of the move d that keeps each joint within
 * max_step_rad and the frame's origin within the linear and angular bounds
 * through `jacobian` (NULL: joints only). The frame's move is measured on
 * the move already scaled to the joint bounds (a far target would overflow
 * J d); a move it cannot measure (not finite) is no move at all. */
static double step_scale(const rectify_config *cfg, const double *d, const double *jacobian)
{
    const int n = cfg->n_joints;
    double s = 1.0;
    int i, j;
    for (j = 0; j < n; ++j) {
        const double a = fabs(d[j]);
        if (a > cfg->max_step_rad[j] && cfg->max_step_rad[j] / a < s) {
            s = cfg->max_step_rad[j] / a;
        }
    }
    if (jacobian != NULL) {
        double lin2 = 0.0, ang2 = 0.0, lin, ang, s_frame = 1.0;
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            double v = 0.0;
            for (j = 0; j < n; ++j) {
                v += jacobian[j * 6 + i] * (s * d[j]);
            }
            if (i < 3) {
                lin2 += v * v;
            } else {
                ang2 += v * v;
            }
        }
        lin = sqrt(lin2);
        ang = sqrt(ang2);
        if (!is_finite(lin) || !is_finite(ang)) {
            return 0.0;
        }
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

/* Joints this far (rad) from where the step's Jacobian was taken make it too
 * rough a measure of the move from there (about this fraction of it). */
#define RECTIFY_STEP_JACOBIAN_REACH 1e-4

/*
 * The motion-safety stage, after every other limit: the move from the
 * command in effect (`from`, inside the joint limits) is scaled down, its
 * direction kept, to the per-step bounds. The frame's move is measured
 * through the step's Jacobian; when the command in effect is not where that
 * was taken (catching up after a takeover or a program jump) and the bound
 * acts, through a second Jacobian at `from` (if that fails: no move). Scaling
 * keeps the command between two points inside the joint limits, so inside
 * them too.
 */
static void limit_command_step(const rectify_config *cfg, const double *from, const double *jacobian,
                               const double *jacobian_at, const double *programmed, rectify_step_output *o)
{
    double *commanded = o->commanded;
    const int n = cfg->n_joints;
    double d[RECTIFY_MAX_JOINTS] = {0.0}, s;
    int j, far = 0;
    for (j = 0; j < n; ++j) {
        d[j] = commanded[j] - from[j];
        far |= jacobian_at != NULL && fabs(from[j] - jacobian_at[j]) > RECTIFY_STEP_JACOBIAN_REACH;
    }
    s = step_scale(cfg, d, jacobian);
    if (!(s < 1.0)) {
        return;
    }
    if (far) {
        double jacobian_from[RECTIFY_TASK_DIM * RECTIFY_MAX_JOINTS];
        memset(jacobian_from, 0, sizeof jacobian_from);
        s = cfg->jacobian(cfg->user, from, n, jacobian_from) == 0 && all_finite(jacobian_from, 6 * n)
                ? step_scale(cfg, d, jacobian_from)
                : 0.0;
    }
    for (j = 0; j < n; ++j) {
        /* s = 0 when the move overflowed to inf: stay (0 * inf is NaN). */
        commanded[j] = clamp(s > 0.0 ? from[j] + s * d[j] : from[j], cfg->joint_lower_rad[j], cfg->joint_upper_rad[j]);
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

static int output_finite(const rectify_step_output *o, int n)
{
    return all_finite(o->commanded, n) && all_finite(o->correction, n) &&
           all_finite(o->task_correction, RECTIFY_TASK_DIM) && all_finite(o->x_error, RECTIFY_TASK_DIM) &&
           all_finite(o->integral, RECTIFY_TASK_DIM) && all_finite(o->estimate, RECTIFY_TASK_DIM) &&
           is_finite(o->manipulability) && is_finite(o->damping) && all_finite(o->tool_position, 3);
}

static int64_t sensor_age(const rectify_controller *ctl, int64_t utime)
{
    int64_t age;
    if (!ctl->have_measurement) {
        return -1;
    }
    age = time_diff(utime, ctl->last_capture_utime);
    return age < 0 ? 0 : age; /* captured slightly after this step (within future_tolerance_us) */
}

/*
 * RECTIFY_OUTPUT_TASK: the change of the task correction from the one in
 * effect, limited per axis by task_rate * dt and as a whole (direction kept)
 * by the per-step motion bound: the same two stages as the joint output's
 * rate limit and motion bound, in task space.
 */
static uint32_t limit_task_change(const rectify_controller *ctl, double dt_s, double *c)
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

/* A servo gap: the step came too late for its elapsed time to mean anything
 * (a paused process, a lost stream). Hold the command; only time moves on, so
 * the next steps continue from it at the normal rates. */
static rectify_error hold_for_servo_gap(rectify_controller *ctl, const rectify_step_input *in,
                                        rectify_step_output *out)
{
    rectify_step_output o = ctl->last_output;
    int j;
    for (j = 0; j < ctl->cfg.n_joints; ++j) {
        if (ctl->cfg.output == RECTIFY_OUTPUT_TASK) {
            o.commanded[j] = in->programmed[j]; /* the robot's program; the held part is task_correction */
        }
        o.correction[j] = o.commanded[j] - in->programmed[j];
    }
    if (!all_finite(o.correction, ctl->cfg.n_joints)) {
        *out = ctl->last_output;
        return reject(ctl, RECTIFY_E_STEP_OVERFLOW);
    }
    o.state = RECTIFY_STATE_SERVO_GAP;
    o.limits = 0u;
    o.task_limited_axes = 0u;
    o.position_limited_joints = 0u;
    o.sensor_age_us = sensor_age(ctl, in->utime);
    ctl->last_step_utime = in->utime;
    ctl->stats.steps++;
    ctl->stats.servo_gaps++;
    ctl->last_output = o;
    *out = o;
    return RECTIFY_OK;
}

rectify_error rectify_step(rectify_controller *ctl, const rectify_step_input *in,
                           rectify_step_output *out)
{
    const rectify_config *cfg;
    rectify_step_output o;
    double jacobian[RECTIFY_TASK_DIM * RECTIFY_MAX_JOINTS];
    double q_eval[RECTIFY_MAX_JOINTS] = {0.0};
    double c[RECTIFY_TASK_DIM];
    double dq[RECTIFY_MAX_JOINTS];
    double from[RECTIFY_MAX_JOINTS];
    double scale_age = 1.0, scale_disable = 1.0, scale_resume = 1.0, dt_s;
    int64_t age_us, fade_start, resume_fade_start, blend_start[RECTIFY_TASK_DIM];
    int n, i, j, fault = 0, pulsed, have_from;
    uint32_t blend_done = 0u;
    double u_now[RECTIFY_TASK_DIM] = {0.0};
    rectify_dls_result dls;

    if (ctl == NULL || in == NULL || out == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    if (!initialised(ctl)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    cfg = &ctl->cfg;
    n = cfg->n_joints;
    pulsed = cfg->proportional == RECTIFY_PROPORTIONAL_PULSE && (ctl->pulse_axes & ctl->measured_axes) != 0u;

    /* --- validate the input; on failure hold the last good output --- */
    if (!all_finite(in->programmed, n) || (in->has_measured && !all_finite(in->measured, n))) {
        *out = ctl->last_output;
        return reject(ctl, RECTIFY_E_STEP_NONFINITE);
    }
    if (ctl->have_step && in->utime <= ctl->last_step_utime) {
        *out = ctl->last_output;
        return reject(ctl, RECTIFY_E_STEP_TIME);
    }
    if (ctl->have_step && time_diff(in->utime, ctl->last_step_utime) > cfg->max_servo_gap_us) {
        return hold_for_servo_gap(ctl, in, out);
    }

    /* --- the Jacobian; the first step takes over only a robot near the program --- */
    for (j = 0; j < n; ++j) {
        q_eval[j] = in->programmed[j];
        if (cfg->jacobian_point == RECTIFY_JACOBIAN_AT_COMMANDED) {
            q_eval[j] += ctl->dq_prev[j];
        }
    }
    memset(jacobian, 0, sizeof jacobian);
    if (cfg->output == RECTIFY_OUTPUT_JOINTS &&
        (cfg->jacobian(cfg->user, q_eval, n, jacobian) != 0 || !all_finite(jacobian, 6 * n))) {
        fault = 1;
    }
    have_from = cfg->output == RECTIFY_OUTPUT_JOINTS && ctl->have_command;
    if (have_from) {
        memcpy(from, ctl->cmd_prev, sizeof(double) * (size_t)n);
    } else if (in->has_measured && cfg->output == RECTIFY_OUTPUT_JOINTS) {
        if (fault || !within_takeover(cfg, jacobian, in->programmed, in->measured)) {
            *out = ctl->last_output;
            return reject(ctl, RECTIFY_E_STEP_TAKEOVER);
        }
        for (j = 0; j < n; ++j) {
            from[j] = clamp(in->measured[j], cfg->joint_lower_rad[j], cfg->joint_upper_rad[j]);
        }
        have_from = 1;
    }

    /* Nothing below writes to ctl before the commit: a step that ends in an
     * error leaves the state as it was. */
    memset(&o, 0, sizeof o);
    dt_s = (double)(ctl->have_step ? time_diff(in->utime, ctl->last_step_utime) : cfg->servo_period_us) * 1e-6;
    fade_start = ctl->fade_pending ? in->utime : ctl->fade_start_utime;
    resume_fade_start = ctl->resume_fade_pending ? in->utime : ctl->resume_fade_start_utime;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        blend_start[i] = (ctl->blend_pending & (1u << i)) ? in->utime : ctl->blend_start_utime[i];
    }

    /* --- task-space correction and the state it implies --- */
    age_us = sensor_age(ctl, in->utime);
    o.state = RECTIFY_STATE_TRACKING;
    if (!ctl->have_measurement) {
        o.state = RECTIFY_STATE_WAITING;
    } else if (age_us > cfg->ramp_out_after_us) {
        scale_age = fade_scale((double)(age_us - cfg->ramp_out_after_us) /
                               (double)cfg->ramp_out_duration_us);
        o.state = scale_age > 0.0 ? RECTIFY_STATE_RAMP_OUT : RECTIFY_STATE_LOST;
    } else if (age_us > cfg->stale_timeout_us) {
        o.state = RECTIFY_STATE_STALE; /* integral frozen: nothing integrates without data */
    }
    if (!ctl->enabled) {
        scale_disable = fade_scale((double)time_diff(in->utime, fade_start) / (double)cfg->ramp_out_duration_us);
        o.state = scale_disable > 0.0 ? RECTIFY_STATE_RAMP_OUT : RECTIFY_STATE_DISABLED;
    }
    if (ctl->resume_fade_axes) {
        scale_resume = fade_scale((double)time_diff(in->utime, resume_fade_start) /
                                  (double)cfg->ramp_out_duration_us);
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        const double limit = cfg->task_limit[i];
        double v = 0.0;
        if (ctl->measured_axes & (1u << i)) {
            const double u = cfg->mode == RECTIFY_MODE_PREDICTIVE
                                 ? predictive_correction(ctl, i, in->utime, blend_start[i], &o.estimate[i],
                                                         &blend_done)
                                 : ctl->kp[i] * p_input(ctl, i) + ctl->integral[i];
            u_now[i] = u;
            v = scale_age * scale_disable * u;
            if (ctl->resume_fade_axes & (1u << i)) {
                v *= scale_resume;
            }
        }
        /* kp*x + (limit - kp*x) from the anti-windup may round a few ulps
         * short of the envelope: that is on it, too. */
        if (fabs(v) >= limit * (1.0 - 8.0 * DBL_EPSILON)) {
            v = v > 0.0 ? limit : -limit;
            o.task_limited_axes |= 1u << i;
            o.limits |= RECTIFY_LIMIT_TASK_ENVELOPE;
        }
        c[i] = v;
        o.task_correction[i] = v;
        o.x_error[i] = ctl->x_last[i];
        o.integral[i] = ctl->integral[i];
    }

    if (cfg->output == RECTIFY_OUTPUT_TASK) {
        /* The robot applies c itself: limit its change, hand it over, pass the program through. */
        o.limits |= limit_task_change(ctl, dt_s, c);
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            o.task_correction[i] = c[i];
        }
        for (j = 0; j < n; ++j) {
            o.commanded[j] = in->programmed[j];
            dq[j] = 0.0;
        }
    } else if (!fault) {
        /* --- joint correction through the damped inverse --- */
        dls = rectify_dls_solve(jacobian, n, cfg->task_axes, c, cfg->manipulability_threshold,
                                cfg->damping_max, dq);
        o.manipulability = dls.manipulability;
        o.damping = dls.damping;
        if (dls.damped) {
            o.limits |= RECTIFY_LIMIT_DAMPING;
        }
        /* A Jacobian of absurd scale overflows the Gram matrix: no usable inverse. */
        if (!all_finite(dq, n) || !is_finite(dls.manipulability) || !is_finite(dls.damping)) {
            fault = 1;
            o.limits &= ~RECTIFY_LIMIT_DAMPING;
            o.damping = 0.0;
        }
    }

    if (fault) {
        /* Hold what was last good; the state machine's time still moves on. */
        o.state = RECTIFY_STATE_KINEMATICS_FAULT;
        for (j = 0; j < n; ++j) {
            if (cfg->fault_policy == RECTIFY_FAULT_HOLD_COMMAND && ctl->have_step) {
                o.commanded[j] = ctl->cmd_prev[j];
            } else {
                const double q = in->programmed[j] + ctl->good_correction[j];
                o.commanded[j] = clamp(q, cfg->joint_lower_rad[j], cfg->joint_upper_rad[j]);
                if (o.commanded[j] != q) {
                    o.position_limited_joints |= 1u << j;
                    o.limits |= RECTIFY_LIMIT_JOINT_POSITION;
                }
            }
            o.correction[j] = o.commanded[j] - in->programmed[j];
            /* HOLD_COMMAND: the held command is the correction in effect, so
             * the rate limit brings the arm back to the program from there
             * (from the bound, if the program moved further away). */
            dq[j] = cfg->fault_policy == RECTIFY_FAULT_HOLD_COMMAND
                        ? clamp(o.correction[j], -cfg->joint_bound_rad[j], cfg->joint_bound_rad[j])
                        : ctl->dq_prev[j];
        }
        o.manipulability = ctl->last_output.manipulability;
    } else if (cfg->output == RECTIFY_OUTPUT_JOINTS) {
        o.limits |= limit_joints(ctl, in->programmed, dt_s, dq, o.commanded, o.correction,
                                 &o.position_limited_joints);
    }
    if (have_from) {
        /* On a fault step, the last good Jacobian (taken elsewhere, and not re-taken: the callback fails). */
        const double *bound_jacobian = !fault ? jacobian : (ctl->have_jacobian ? ctl->jacobian_good : NULL);
        limit_command_step(cfg, from, bound_jacobian, !fault ? q_eval : NULL, in->programmed, &o);
    }

    if (cfg->forward_kinematics != NULL) {
        double position[3], rotation[9];
        if (cfg->forward_kinematics(cfg->user, o.commanded, n, position, rotation) == 0 &&
            all_finite(position, 3)) {
            o.tool_position[0] = position[0];
            o.tool_position[1] = position[1];
            o.tool_position[2] = position[2];
        }
    }
    o.sensor_age_us = age_us;
    if (!output_finite(&o, n)) {
        *out = ctl->last_output;
        return reject(ctl, RECTIFY_E_STEP_OVERFLOW);
    }

    /* --- commit --- */
    ctl->fade_start_utime = fade_start;
    ctl->fade_pending = 0;
    ctl->resume_fade_start_utime = resume_fade_start;
    ctl->resume_fade_pending = 0;
    memcpy(ctl->blend_start_utime, blend_start, sizeof blend_start);
    ctl->blend_pending = 0u;
    if (fault) {
        ctl->stats.kinematics_faults++;
    }
    if (o.limits & RECTIFY_LIMIT_COMMAND_STEP) {
        ctl->stats.command_step_limited++;
    }
    ctl->joint_saturated = (o.limits & (RECTIFY_LIMIT_JOINT_BOUND | RECTIFY_LIMIT_JOINT_POSITION |
                                        RECTIFY_LIMIT_COMMAND_STEP)) != 0u;
    for (j = 0; j < n; ++j) {
        if (!fault || cfg->fault_policy == RECTIFY_FAULT_HOLD_COMMAND) {
            ctl->dq_prev[j] = dq[j];
        }
        if (!fault) {
            if (!pulsed) {
                ctl->good_correction[j] = o.correction[j]; /* a fault holds no pulse */
            }
        }
        ctl->cmd_prev[j] = o.commanded[j];
    }
    if (cfg->output == RECTIFY_OUTPUT_TASK) {
        memcpy(ctl->task_prev, o.task_correction, sizeof ctl->task_prev);
    }
    ctl->have_command = 1;
    ctl->pulse_axes = 0u; /* PULSE: each sample's kp * x is due on this one step (dropped in a fault) */
    ctl->blend_axes &= ~blend_done;
    if (cfg->mode == RECTIFY_MODE_PREDICTIVE) {
        /* What the sensor will see of this step: the measured correction now,
         * or the commanded one once it has taken effect (on a fault step
         * through the last good Jacobian). */
        const double *jac = fault ? ctl->jacobian_good : jacobian;
        const int task = cfg->output == RECTIFY_OUTPUT_TASK;
        const int measured = in->has_measured && !task;
        double applied[RECTIFY_TASK_DIM];
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            double a = 0.0;
            ctl->predicted_u[i] = u_now[i];
            for (j = 0; j < n && !task; ++j) {
                const double dq_in_effect = measured ? in->measured[j] - in->programmed[j] : o.correction[j];
                a += jac[j * 6 + i] * dq_in_effect;
            }
            applied[i] = !(cfg->task_axes & (1u << i)) ? 0.0 : (task ? o.task_correction[i] : a);
        }
        if (task || ctl->have_jacobian || !fault) {
            history_push(ctl, measured ? in->utime : time_add(in->utime, cfg->actuator_delay_us), applied);
        }
    }
    if (!fault && cfg->output == RECTIFY_OUTPUT_JOINTS) {
        memcpy(ctl->jacobian_good, jacobian, sizeof(double) * 6u * (size_t)n);
        ctl->have_jacobian = 1;
    }
    ctl->scale_age = scale_age;
    ctl->scale_disable = scale_disable;
    ctl->scale_resume = scale_resume;
    if (scale_age <= 0.0 || scale_disable <= 0.0) {
        absorb_scale(ctl, 0.0); /* faded out: the next data starts from zero */
        ctl->scale_age = 1.0;
    }
    if (ctl->resume_fade_axes && scale_resume <= 0.0) {
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            if (ctl->resume_fade_axes & (1u << i)) {
                ctl->integral[i] = 0.0;
                ctl->measured_axes &= ~(1u << i);
            }
        }
        ctl->resume_fade_axes = 0u;
    }
    ctl->have_step = 1;
    ctl->last_step_utime = in->utime;
    ctl->stats.steps++;
    ctl->last_output = o;
    *out = o;
    return RECTIFY_OK;
}

const char *rectify_strerror(rectify_error err)
{
    switch (err) {
    case RECTIFY_OK: return "success";
    case RECTIFY_E_NULL_ARGUMENT: return "a required pointer argument is NULL";
    case RECTIFY_E_NOT_INITIALISED: return "controller not initialised (call rectify_init first)";
    case RECTIFY_E_CONFIG_JOINT_COUNT: return "n_joints must be between 1 and RECTIFY_MAX_JOINTS";
    case RECTIFY_E_CONFIG_MODE: return "unknown mode or proportional mode";
    case RECTIFY_E_CONFIG_AXES: return "task_axes must be a non-empty subset of RECTIFY_AXES_ALL";
    case RECTIFY_E_CONFIG_GAIN:
        return "gains must be finite with -1 < kp <= RECTIFY_KP_MAX and 0 <= ki <= 2 / sensor period (2 per sample)";
    case RECTIFY_E_CONFIG_DAMPING: return "manipulability_threshold and damping_max must be finite and >= 0 (damping_max > 0 when a threshold is set)";
    case RECTIFY_E_CONFIG_TASK_LIMIT: return "task_limit must be positive (INFINITY for none)";
    case RECTIFY_E_CONFIG_JOINT_BOUND: return "joint_bound_rad must be positive (INFINITY for none)";
    case RECTIFY_E_CONFIG_JOINT_RATE: return "joint_rate_rad_s must be positive (INFINITY for none)";
    case RECTIFY_E_CONFIG_JOINT_LIMITS: return "joint position limits must not be NaN and need lower <= upper";
    case RECTIFY_E_CONFIG_PLAUSIBILITY: return "plausibility bounds must be positive";
    case RECTIFY_E_CONFIG_TIMING: return "periods and timeouts must be positive, with ramp_out_after_us >= stale_timeout_us";
    case RECTIFY_E_CONFIG_KINEMATICS: return "a Jacobian callback is required";
    case RECTIFY_E_CONFIG_FAULT_POLICY: return "unknown fault policy or Jacobian evaluation point";
    case RECTIFY_E_MEAS_MASK: return "measurement valid_mask has bits beyond the six task axes";
    case RECTIFY_E_MEAS_NONFINITE: return "measurement holds NaN or Inf on a valid axis";
    case RECTIFY_E_MEAS_IMPLAUSIBLE: return "measurement exceeds the plausibility bound on a valid axis";
    case RECTIFY_E_MEAS_DUPLICATE: return "measurement repeats the last sequence number or capture time";
    case RECTIFY_E_MEAS_OUT_OF_ORDER: return "measurement is older than the last accepted one";
    case RECTIFY_E_MEAS_FUTURE: return "measurement capture time is too far after the last servo step";
    case RECTIFY_E_STEP_NONFINITE: return "programmed or measured joints hold NaN or Inf";
    case RECTIFY_E_STEP_TIME: return "step time is not after the previous step";
    case RECTIFY_E_RESUME_AFTER_START: return "rectify_resume is only possible before the first step";
    case RECTIFY_E_RESUME_KINEMATICS: return "the Jacobian callback failed during rectify_resume";
    case RECTIFY_E_CONFIG_PREDICT:
        return "predictive mode needs 0 < alpha <= 1, 0 <= beta < 4 - 2 alpha and 0 <= actuator delay <= stale timeout";
    case RECTIFY_E_CONFIG_MOTION_BOUND:
        return "per-step and takeover bounds must be positive (INFINITY for none), max_servo_gap_us >= servo_period_us";
    case RECTIFY_E_MEAS_SEQ_JUMP: return "measurement sequence number jumped further ahead than its capture time allows";
    case RECTIFY_E_STEP_TAKEOVER:
        return "first step: the measured joints are beyond the takeover bound from the programmed ones (or outside the joint limits)";
    case RECTIFY_E_RESUME_BOUND:
        return "rectify_resume: the joints are beyond the takeover bound from the programmed ones (or outside the joint limits)";
    case RECTIFY_E_STEP_OVERFLOW: return "the step's result is not finite (inputs of absurd magnitude)";
    case RECTIFY_E_COUNT_: break;
    }
    return "unknown error code";
}

const char *rectify_state_name(rectify_state state)
{
    switch (state) {
    case RECTIFY_STATE_WAITING: return "WAITING";
    case RECTIFY_STATE_TRACKING: return "TRACKING";
    case RECTIFY_STATE_STALE: return "STALE";
    case RECTIFY_STATE_RAMP_OUT: return "RAMP_OUT";
    case RECTIFY_STATE_LOST: return "LOST";
    case RECTIFY_STATE_DISABLED: return "DISABLED";
    case RECTIFY_STATE_KINEMATICS_FAULT: return "KINEMATICS_FAULT";
    case RECTIFY_STATE_SERVO_GAP: return "SERVO_GAP";
    case RECTIFY_STATE_COUNT_: break;
    }
    return "UNKNOWN";
}

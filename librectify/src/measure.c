/* Measurement intake: every check before any state is touched, the order of
 * the stream (with re-synchronisation), then the sample into the law of the
 * mode (pi.c, predict.c). */
#include "rectify_internal.h"

/* Sequence numbers wrap: compare modulo 2^32 (RFC 1982 serial arithmetic). */
static int32_t seq_diff(uint32_t a, uint32_t b)
{
    uint32_t d = a - b;
    return d < 0x80000000u ? (int32_t)d : -(int32_t)(0xFFFFFFFFu - d) - 1;
}

/* How far the sequence number may advance over `elapsed_us`: a sensor
 * counts about one sample per period, and may have dropped a few. */
static int64_t seq_advance_allowed(const rectify_config *cfg, int64_t elapsed_us)
{
    const int64_t periods = elapsed_us / cfg->sensor_period_us;
    return periods > (INT32_MAX - 16) / 4 ? INT32_MAX : 16 + 4 * periods;
}

/* A sample's order against a reference sample (seq, capture time). */
static rectify_error frame_order(const rectify_config *cfg, const rectify_measurement *m, uint32_t seq, int64_t utime)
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

/* The sample's own content: mask, finite, plausible, not from the future. */
static rectify_error check_sample(const rectify_impl *s, const rectify_measurement *m)
{
    const rectify_config *cfg = &s->cfg;
    int i;
    if ((m->valid_mask & ~RECTIFY_AXES_ALL) != 0u) {
        return RECTIFY_E_MEAS_MASK;
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (m->valid_mask & (1u << i)) {
            const double bound = i < 3 ? cfg->plausible_linear_m : cfg->plausible_angular_rad;
            if (!is_finite(m->x_error[i])) {
                return RECTIFY_E_MEAS_NONFINITE;
            }
            if (fabs(m->x_error[i]) > bound) {
                return RECTIFY_E_MEAS_IMPLAUSIBLE;
            }
        }
    }
    if (s->have_step && time_diff(m->capture_utime, s->last_step_utime) > cfg->future_tolerance_us) {
        return RECTIFY_E_MEAS_FUTURE;
    }
    return RECTIFY_OK;
}

/* The sample's order in the stream. One bad sample must not end the stream
 * (a jumped sequence number or a clock restart would make every later sample
 * look old): a sample out of order is kept as a candidate, and the next one
 * that continues it re-synchronises the stream. */
static rectify_error check_order(rectify_impl *s, const rectify_measurement *m)
{
    if (s->have_frame) {
        const rectify_error order = frame_order(&s->cfg, m, s->last_seq, s->last_frame_utime);
        if (order != RECTIFY_OK) {
            if (!s->have_resync || frame_order(&s->cfg, m, s->resync_seq, s->resync_utime) != RECTIFY_OK) {
                s->have_resync = 1;
                s->resync_seq = m->seq;
                s->resync_utime = m->capture_utime;
                return order;
            }
            s->stats.seq_resyncs++;
        }
    }
    return RECTIFY_OK;
}

rectify_error rectify_submit_measurement(rectify_controller *ctl, const rectify_measurement *m)
{
    rectify_impl *s;
    const rectify_config *cfg;
    rectify_error err;
    uint32_t used;
    double dt_s;
    int i;
    if (ctl == NULL || m == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    s = rectify_impl_of(ctl);
    if (!initialised(s)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    cfg = &s->cfg;

    /* --- validate everything before touching any state --- */
    err = check_sample(s, m);
    if (err == RECTIFY_OK) {
        err = check_order(s, m);
    }
    if (err != RECTIFY_OK) {
        return reject(s, err);
    }

    /* --- accepted --- */
    s->have_resync = 0;
    s->have_frame = 1;
    s->last_seq = m->seq;
    s->last_frame_utime = m->capture_utime;
    used = m->valid_mask & cfg->task_axes;
    if (used == 0u) {
        s->stats.measurements_empty++; /* the sensor saw no seam: not fresh data */
        return RECTIFY_OK;
    }
    s->stats.measurements_accepted++;
    fades_fresh_data(s, used);

    /* Integrate over the real interval; after a gap use one nominal period,
     * so a long silence does not become one huge step. */
    if (s->have_measurement && m->capture_utime > s->last_capture_utime &&
        time_diff(m->capture_utime, s->last_capture_utime) <= cfg->stale_timeout_us) {
        dt_s = (double)(m->capture_utime - s->last_capture_utime) * 1e-6;
    } else {
        dt_s = (double)cfg->sensor_period_us * 1e-6;
    }
    s->have_measurement = 1;
    s->last_capture_utime = m->capture_utime;
    if (!s->enabled) {
        return RECTIFY_OK; /* keep time and order; the fade owns the correction */
    }
    if (cfg->mode == RECTIFY_MODE_PREDICTIVE) {
        rectify_predict_intake(s, m, used);
    } else if (cfg->mode == RECTIFY_MODE_SEAM_MODEL) {
        const uint32_t modelled = used & RECTIFY_SEAM_AXES, derived = cfg->seam_direction_axes & cfg->task_axes;
        rectify_predict_intake(s, m, used & ~(modelled | derived));
        if ((modelled & (RECTIFY_AXIS_X | RECTIFY_AXIS_Y | RECTIFY_AXIS_Z)) != 0u) {
            rectify_seam_intake(s, m, modelled);
            for (i = 0; i < 4; ++i) {
                if (modelled & (1u << i)) {
                    s->x_last[i] = m->x_error[i];
                }
            }
            s->measured_axes |= modelled | derived;
            s->est_axes |= modelled | derived;
        } else if (modelled != 0u) {
            /* rx alone cannot be placed on the path: a point needs its position */
            s->seam.pending_flags |= RECTIFY_SEAM_UNPLACED;
            s->stats.seam_unplaced++;
        }
    } else {
        rectify_pi_intake(s, m, used, dt_s);
    }
    return RECTIFY_OK;
}

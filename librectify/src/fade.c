/* The fades of the correction, each a rectify_fade:
 *   loss     sensor silent past ramp_out_after_us (RAMP_OUT, then LOST);
 *   disable  rectify_set_enabled(ctl, 0) (RAMP_OUT, then DISABLED);
 *   resume   the taken-over axes that no measurement corrects (rectify_resume);
 *   blend[i] PREDICTIVE, SEAM_MODEL: axis i from integral[] over to its
 *            estimate (or the seam model's correction).
 * All run over ramp_out_duration_us, C1-smoothly (fade_scale). A fade that
 * is folded into the integral (fresh data after a loss, enabling again)
 * leaves the correction where it was: absorb_scale. */
#include "rectify_internal.h"

/* The scale of fade `fd` at utime; *start gets its start (utime if pending). */
static double fade_at(const rectify_fade *fd, int64_t utime, int64_t duration, int64_t *start)
{
    *start = fd->pending ? utime : fd->start_utime;
    return fade_scale((double)time_diff(utime, *start) / (double)duration);
}

void rectify_fades_evaluate(const rectify_impl *s, int64_t utime, int64_t state_age_us, rectify_fades_now *f)
{
    const rectify_config *cfg = &s->cfg;
    f->scale_loss = 1.0;
    f->scale_disable = 1.0;
    f->scale_resume = 1.0;
    f->disable_start = s->disable.pending ? utime : s->disable.start_utime;
    f->resume_start = s->resume.pending ? utime : s->resume.start_utime;
    f->utime = utime;
    f->age_us = sensor_age(s, utime);
    f->state = RECTIFY_STATE_TRACKING;
    if (!s->have_measurement) {
        f->state = RECTIFY_STATE_WAITING;
    } else if (state_age_us > cfg->ramp_out_after_us) {
        f->scale_loss = fade_scale((double)(state_age_us - cfg->ramp_out_after_us) / (double)cfg->ramp_out_duration_us);
        f->state = f->scale_loss > 0.0 ? RECTIFY_STATE_RAMP_OUT : RECTIFY_STATE_LOST;
    } else if (state_age_us > cfg->stale_timeout_us) {
        f->state = RECTIFY_STATE_STALE; /* integral frozen: nothing integrates without data */
    }
    if (!s->enabled) {
        f->scale_disable = fade_at(&s->disable, utime, cfg->ramp_out_duration_us, &f->disable_start);
        f->state = f->scale_disable > 0.0 ? RECTIFY_STATE_RAMP_OUT : RECTIFY_STATE_DISABLED;
    }
    if (s->resume_axes) {
        f->scale_resume = fade_at(&s->resume, utime, cfg->ramp_out_duration_us, &f->resume_start);
    }
}

void rectify_fades_commit(rectify_impl *s, const rectify_fades_now *f)
{
    int i;
    s->disable.start_utime = f->disable_start;
    s->disable.pending = 0;
    s->resume.start_utime = f->resume_start;
    s->resume.pending = 0;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (s->blend[i].pending) {
            s->blend[i].start_utime = f->utime;
            s->blend[i].pending = 0;
        }
    }
    s->loss.scale = f->scale_loss;
    s->disable.scale = f->scale_disable;
    s->resume.scale = f->scale_resume;
    if (f->scale_loss <= 0.0 || f->scale_disable <= 0.0) {
        rectify_absorb_scale(s, 0.0); /* faded out: the next data starts from zero */
        s->loss.scale = 1.0;
    }
    if (s->resume_axes && f->scale_resume <= 0.0) {
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            if (s->resume_axes & (1u << i)) {
                s->integral[i] = 0.0;
                s->measured_axes &= ~(1u << i);
            }
        }
        s->resume_axes = 0u;
    }
}

/* Start blends of the axes `axes` at the next step. */
static void blend_from_now(rectify_impl *s, uint32_t axes)
{
    int i;
    s->blend_axes |= axes;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (axes & (1u << i)) {
            s->blend[i].pending = 1;
        }
    }
}

/*
 * Fold a scale s that is in effect on the correction into the integral, so
 * that after resetting the scale to 1 the correction c = kp*x + I is the same
 * value as s*(kp*x + I) before. s == 0 means nothing is left: start afresh.
 */
void rectify_absorb_scale(rectify_impl *s, double scale)
{
    int i;
    if (scale >= 1.0) {
        return;
    }
    if (s->cfg.mode != RECTIFY_MODE_PI && scale > 0.0) {
        /* No integral to fold: hold what this fade leaves (the other fades
         * still apply on top) and blend from it. */
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            s->integral[i] = scale * s->predicted_u[i];
            s->predicted_u[i] = s->integral[i];
        }
        blend_from_now(s, s->est_axes);
        return;
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        if (scale <= 0.0) {
            s->integral[i] = 0.0;
            s->x_last[i] = 0.0;
        } else {
            const double p = s->kp[i] * held_p_input(s, i);
            s->integral[i] = scale * (p + s->integral[i]) - p;
        }
    }
    if (scale <= 0.0) {
        s->measured_axes = 0u;
        s->pulse_axes = 0u;
        s->est_axes = 0u;
        s->blend_axes = 0u;
        s->seam.count = 0; /* faded out: the model starts afresh, too */
        s->seam.usable = 0;
        s->seam.have_covered = 0;
        s->seam.has_rx = 0;
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            s->seam.kinematic_bias[i] = 0.0;
        }
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            s->blend[i].pending = 0;
        }
    }
}

void rectify_fades_fresh_data(rectify_impl *s, uint32_t used)
{
    int i;
    /* Data is fresh again: whatever ramp-out was under way becomes the new start. */
    rectify_absorb_scale(s, s->loss.scale);
    s->loss.scale = 1.0;
    /* A taken-over axis that is measured now stops fading, from where it is. */
    if (s->resume_axes & used) {
        for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
            if (s->resume_axes & used & (1u << i)) {
                s->integral[i] *= s->resume.pending ? 1.0 : s->resume.scale;
            }
        }
        s->resume_axes &= ~used;
    }
}

void rectify_fades_set_enabled(rectify_impl *s, int enabled)
{
    if (enabled) {
        /* Resume from the correction in effect now, part-faded or not. */
        rectify_absorb_scale(s, s->disable.scale);
        s->disable.scale = 1.0;
    } else {
        s->disable.start_utime = s->last_step_utime;
        s->disable.pending = !s->have_step;
    }
}

/* Start the resume fade of `axes` at the first step. */
void rectify_fades_start_resume(rectify_impl *s, uint32_t axes)
{
    s->resume_axes = axes;
    s->resume.pending = 1;
}

/* PREDICTIVE: a (re)started estimate of axis i blends over from what is in effect. */
void rectify_fades_start_blend(rectify_impl *s, int i)
{
    blend_from_now(s, 1u << i);
}

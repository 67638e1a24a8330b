/* The paper's PI law, c = kp * x_E + ki * integral(x_E dt) per task axis:
 * the integral's intake of each sample with anti-windup, and bumpless gain
 * changes. The correction itself is pi_correction (rectify_internal.h). */
#include "rectify_internal.h"

void rectify_pi_intake(rectify_impl *s, const rectify_measurement *m, uint32_t used, double dt_s)
{
    const rectify_config *cfg = &s->cfg;
    int i;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        const double limit = cfg->task_limit[i];
        double x, p_new, proposed, c_old, c_new;
        if (!(used & (1u << i))) {
            continue; /* unmeasured this sample: the axis holds its correction */
        }
        x = m->x_error[i];
        /* The correction held between samples, before and after this one (in
         * PULSE the kp part is transient and the step's envelope clamps it). */
        p_new = cfg->proportional == RECTIFY_PROPORTIONAL_PULSE ? 0.0 : s->kp[i] * x;
        c_old = s->kp[i] * held_p_input(s, i) + s->integral[i];
        proposed = s->integral[i] + s->ki[i] * x * dt_s;
        c_new = p_new + proposed;
        /* Anti-windup by conditional integration: an increment that drives c
         * past the envelope is taken only up to the envelope; while a joint
         * bound or position limit holds the command back, the integral may
         * only move the way that reduces |c|. */
        if ((proposed - s->integral[i]) * c_new > 0.0) {
            if (fabs(c_new) > limit) {
                const double at_limit = (c_new > 0.0 ? limit : -limit) - p_new;
                proposed = (at_limit - s->integral[i]) * c_new > 0.0 ? at_limit : s->integral[i];
            } else if (s->joint_saturated && fabs(c_new) > fabs(c_old)) {
                proposed = s->integral[i];
            }
        }
        /* Bounded by the envelope plus the proportional part now in effect:
         * leaving saturation then takes no longer than the P part does, and a
         * bumpless gain change (which may move I by kp * x) is not undone. */
        {
            const double room = limit + fabs(p_new);
            s->integral[i] = clamp(proposed, -room, room);
        }
        s->x_last[i] = x;
    }
    s->measured_axes |= used;
    s->pulse_axes |= used;
}

void rectify_pi_set_gains(rectify_impl *s, const double *kp, const double *ki)
{
    int i;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        /* Bumpless: c = kp*x + I stays the same value under the new kp
         * (PREDICTIVE uses neither). */
        if (s->cfg.mode == RECTIFY_MODE_PI) {
            s->integral[i] += (s->kp[i] - kp[i]) * held_p_input(s, i);
        }
        s->kp[i] = kp[i];
        s->ki[i] = ki[i];
    }
}

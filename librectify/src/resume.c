/* Taking over a robot that already holds a corrected command (a controller
 * restarted mid-run), before the first step: the correction in effect is
 * loaded into the integral on the axes the measurements will correct and
 * fades out on the others (fade.c). */
#include "rectify_internal.h"

#include <string.h>

rectify_error rectify_resume(rectify_controller *ctl, const double *programmed, const double *measured, uint32_t axes)
{
    rectify_impl *s;
    const rectify_config *cfg;
    double jacobian[RECTIFY_TASK_DIM * RECTIFY_MAX_JOINTS];
    double dq[RECTIFY_MAX_JOINTS];
    int i, j, n;
    if (ctl == NULL || programmed == NULL || measured == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    s = rectify_impl_of(ctl);
    if (!initialised(s)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    cfg = &s->cfg;
    n = cfg->n_joints;
    if (cfg->output != RECTIFY_OUTPUT_JOINTS) {
        return reject(s, RECTIFY_E_OUTPUT_MODE); /* rectify_resume_task takes over a task correction */
    }
    if ((axes & ~RECTIFY_AXES_ALL) != 0u) {
        return reject(s, RECTIFY_E_MEAS_MASK);
    }
    if (s->have_step) {
        return reject(s, RECTIFY_E_RESUME_AFTER_START);
    }
    if (!all_finite(programmed, n) || !all_finite(measured, n)) {
        return reject(s, RECTIFY_E_STEP_NONFINITE);
    }
    memset(jacobian, 0, sizeof jacobian);
    if (cfg->jacobian(cfg->user, programmed, n, jacobian) != 0 || !all_finite(jacobian, 6 * n)) {
        return reject(s, RECTIFY_E_RESUME_KINEMATICS);
    }
    if (!rectify_within_takeover(cfg, jacobian, programmed, measured)) {
        return reject(s, RECTIFY_E_RESUME_BOUND);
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
        s->integral[i] = clamp(c, -cfg->task_limit[i], cfg->task_limit[i]);
        s->predicted_u[i] = s->integral[i];
        s->hist_before[i] = c; /* PREDICTIVE: in effect before the first step */
        s->x_last[i] = 0.0;
    }
    rectify_fades_start_resume(s, cfg->task_axes & ~axes);
    axes = cfg->task_axes;
    s->measured_axes |= axes;
    for (j = 0; j < n; ++j) {
        s->dq_prev[j] = dq[j];
        s->good_correction[j] = dq[j];
        s->cmd_prev[j] = clamp(measured[j], cfg->joint_lower_rad[j], cfg->joint_upper_rad[j]);
    }
    s->have_command = 1;
    return RECTIFY_OK;
}

rectify_error rectify_resume_task(rectify_controller *ctl, const double *correction, uint32_t axes)
{
    rectify_impl *s;
    const rectify_config *cfg;
    double lin2 = 0.0, ang2 = 0.0;
    int i;
    if (ctl == NULL || correction == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    s = rectify_impl_of(ctl);
    if (!initialised(s)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    cfg = &s->cfg;
    if (cfg->output != RECTIFY_OUTPUT_TASK) {
        return reject(s, RECTIFY_E_OUTPUT_MODE);
    }
    if ((axes & ~RECTIFY_AXES_ALL) != 0u) {
        return reject(s, RECTIFY_E_MEAS_MASK);
    }
    if (s->have_step) {
        return reject(s, RECTIFY_E_RESUME_AFTER_START);
    }
    if (!all_finite(correction, RECTIFY_TASK_DIM)) {
        return reject(s, RECTIFY_E_STEP_NONFINITE);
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
        return reject(s, RECTIFY_E_RESUME_BOUND);
    }
    axes &= cfg->task_axes;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        const double c = (cfg->task_axes & (1u << i)) ? correction[i] : 0.0;
        s->integral[i] = clamp(c, -cfg->task_limit[i], cfg->task_limit[i]);
        s->predicted_u[i] = s->integral[i];
        s->hist_before[i] = c;
        s->x_last[i] = 0.0;
        s->task_prev[i] = c; /* the robot holds it: the change limits start from here */
    }
    rectify_fades_start_resume(s, cfg->task_axes & ~axes);
    s->measured_axes |= cfg->task_axes;
    s->have_command = 1;
    return RECTIFY_OK;
}

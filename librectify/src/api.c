/* The public API around the stages: version, init, gains, enable, the
 * accessors, and the names of codes and states. */
#include "rectify_internal.h"

#include <string.h>

const char *rectify_version(void)
{
    return RECTIFY_VERSION_STRING;
}

double rectify_ki_from_per_sample(double ki_per_sample, double sensor_rate_hz)
{
    return ki_per_sample * sensor_rate_hz;
}

rectify_error rectify_init(rectify_controller *ctl, const rectify_config *cfg)
{
    rectify_impl *s;
    rectify_error err;
    int i;
    if (ctl == NULL || cfg == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    err = rectify_config_check(cfg, NULL);
    if (err != RECTIFY_OK) {
        return err; /* ctl untouched */
    }
    memset(ctl, 0, sizeof *ctl);
    s = rectify_impl_of(ctl);
    s->cfg = *cfg;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        s->kp[i] = cfg->kp[i];
        s->ki[i] = cfg->ki[i];
    }
    s->enabled = 1;
    s->loss.scale = 1.0;
    s->disable.scale = 1.0;
    s->last_output.state = RECTIFY_STATE_WAITING;
    s->last_output.sensor_age_us = -1;
    s->magic = RECTIFY_MAGIC;
    return RECTIFY_OK;
}

rectify_error rectify_set_gains(rectify_controller *ctl, const double kp[RECTIFY_TASK_DIM],
                                const double ki[RECTIFY_TASK_DIM])
{
    rectify_impl *s;
    rectify_error err;
    if (ctl == NULL || kp == NULL || ki == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    s = rectify_impl_of(ctl);
    if (!initialised(s)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    err = rectify_validate_gains(kp, ki, s->cfg.sensor_period_us, NULL);
    if (err != RECTIFY_OK) {
        return reject(s, err);
    }
    rectify_pi_set_gains(s, kp, ki);
    return RECTIFY_OK;
}

rectify_error rectify_set_enabled(rectify_controller *ctl, int enabled)
{
    rectify_impl *s;
    if (ctl == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    s = rectify_impl_of(ctl);
    if (!initialised(s)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    enabled = enabled != 0;
    if (enabled == s->enabled) {
        return RECTIFY_OK;
    }
    rectify_fades_set_enabled(s, enabled);
    s->enabled = enabled;
    return RECTIFY_OK;
}

/* ------------------------------------------------------------- accessors */

static const rectify_impl *readable(const rectify_controller *ctl)
{
    if (ctl == NULL || !initialised(rectify_impl_of_const(ctl))) {
        return NULL;
    }
    return rectify_impl_of_const(ctl);
}

const rectify_stats *rectify_get_stats(const rectify_controller *ctl)
{
    return ctl == NULL ? NULL : &rectify_impl_of_const(ctl)->stats;
}

const rectify_config *rectify_get_config(const rectify_controller *ctl)
{
    const rectify_impl *s = readable(ctl);
    return s == NULL ? NULL : &s->cfg;
}

int rectify_is_enabled(const rectify_controller *ctl)
{
    const rectify_impl *s = readable(ctl);
    return s != NULL && s->enabled;
}

int rectify_has_command(const rectify_controller *ctl)
{
    const rectify_impl *s = readable(ctl);
    return s != NULL && s->have_command;
}

int rectify_has_stepped(const rectify_controller *ctl)
{
    const rectify_impl *s = readable(ctl);
    return s != NULL && s->have_step;
}

const rectify_step_output *rectify_get_last_output(const rectify_controller *ctl)
{
    const rectify_impl *s = readable(ctl);
    return s == NULL ? NULL : &s->last_output;
}

rectify_error rectify_get_integral(const rectify_controller *ctl, double integral[RECTIFY_TASK_DIM])
{
    const rectify_impl *s;
    if (ctl == NULL || integral == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    s = readable(ctl);
    if (s == NULL) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    memcpy(integral, s->integral, sizeof s->integral);
    return RECTIFY_OK;
}

/* ------------------------------------------------------------------ names */

const char *rectify_strerror(rectify_error err)
{
    switch (err) {
    case RECTIFY_OK:
        return "success";
    case RECTIFY_E_NULL_ARGUMENT:
        return "a required pointer argument is NULL";
    case RECTIFY_E_NOT_INITIALISED:
        return "controller not initialised (call rectify_init first)";
    case RECTIFY_E_CONFIG_JOINT_COUNT:
        return "n_joints must be between 1 and RECTIFY_MAX_JOINTS";
    case RECTIFY_E_CONFIG_MODE:
        return "unknown mode, proportional mode or output";
    case RECTIFY_E_CONFIG_AXES:
        return "task_axes must be a non-empty subset of RECTIFY_AXES_ALL";
    case RECTIFY_E_CONFIG_GAIN:
        return "gains must be finite with -1 < kp <= RECTIFY_KP_MAX and 0 <= ki <= 2 / sensor period (2 per sample)";
    case RECTIFY_E_CONFIG_DAMPING:
        return "manipulability_threshold and damping_max must be finite and >= 0 (damping_max > 0 when a threshold is "
               "set)";
    case RECTIFY_E_CONFIG_TASK_LIMIT:
        return "task_limit must be positive (INFINITY for none)";
    case RECTIFY_E_CONFIG_JOINT_BOUND:
        return "joint_bound_rad must be positive (INFINITY for none)";
    case RECTIFY_E_CONFIG_JOINT_RATE:
        return "joint_rate_rad_s must be positive (INFINITY for none)";
    case RECTIFY_E_CONFIG_JOINT_LIMITS:
        return "joint position limits must not be NaN and need lower <= upper";
    case RECTIFY_E_CONFIG_PLAUSIBILITY:
        return "plausibility bounds must be positive";
    case RECTIFY_E_CONFIG_TIMING:
        return "periods and timeouts must be positive, with ramp_out_after_us >= stale_timeout_us";
    case RECTIFY_E_CONFIG_KINEMATICS:
        return "a Jacobian callback is required";
    case RECTIFY_E_CONFIG_FAULT_POLICY:
        return "unknown kinematics-fault policy";
    case RECTIFY_E_CONFIG_JACOBIAN_POINT:
        return "unknown Jacobian evaluation point";
    case RECTIFY_E_MEAS_MASK:
        return "measurement valid_mask has bits beyond the six task axes";
    case RECTIFY_E_MEAS_NONFINITE:
        return "measurement holds NaN or Inf on a valid axis";
    case RECTIFY_E_MEAS_IMPLAUSIBLE:
        return "measurement exceeds the plausibility bound on a valid axis";
    case RECTIFY_E_MEAS_DUPLICATE:
        return "measurement repeats the last sequence number or capture time";
    case RECTIFY_E_MEAS_OUT_OF_ORDER:
        return "measurement is older than the last accepted one";
    case RECTIFY_E_MEAS_FUTURE:
        return "measurement capture time is too far after the last servo step";
    case RECTIFY_E_STEP_NONFINITE:
        return "programmed or measured joints hold NaN or Inf";
    case RECTIFY_E_STEP_TIME:
        return "step time is not after the previous step";
    case RECTIFY_E_RESUME_AFTER_START:
        return "rectify_resume is only possible before the first step";
    case RECTIFY_E_RESUME_KINEMATICS:
        return "the Jacobian callback failed during rectify_resume";
    case RECTIFY_E_CONFIG_PREDICT:
        return "predictive or seam-model mode needs 0 < alpha <= 1, 0 <= beta < 4 - 2 alpha, 0 <= actuator delay <= "
               "stale timeout and seam_* parameters in range";
    case RECTIFY_E_CONFIG_MOTION_BOUND:
        return "per-step and takeover bounds must be positive (INFINITY for none), max_servo_gap_us >= servo_period_us";
    case RECTIFY_E_MEAS_SEQ_JUMP:
        return "measurement sequence number jumped further ahead than its capture time allows";
    case RECTIFY_E_STEP_TAKEOVER:
        return "first step: the measured joints are beyond the takeover bound from the programmed ones (or outside the "
               "joint limits)";
    case RECTIFY_E_RESUME_BOUND:
        return "rectify_resume: the joints (or task correction) are beyond the takeover bound from the programmed ones "
               "(or outside the joint limits)";
    case RECTIFY_E_STEP_OVERFLOW:
        return "the step's result is not finite (inputs of absurd magnitude)";
    case RECTIFY_E_OUTPUT_MODE:
        return "the call does not fit the output mode (rectify_resume needs joint output, rectify_resume_task task "
               "output)";
    case RECTIFY_E_COUNT_:
        break;
    }
    return "unknown error code";
}

rectify_error_group rectify_error_group_of(rectify_error err)
{
    const int e = (int)err;
    return e < 0 || e >= (int)RECTIFY_E_COUNT_   ? RECTIFY_GROUP_UNKNOWN
           : e <= (int)RECTIFY_E_NOT_INITIALISED ? RECTIFY_GROUP_API
           : e <= (int)RECTIFY_E_CONFIG_PREDICT  ? RECTIFY_GROUP_CONFIG
           : e <= (int)RECTIFY_E_MEAS_FUTURE     ? RECTIFY_GROUP_MEASUREMENT
           : e <= (int)RECTIFY_E_STEP_OVERFLOW   ? RECTIFY_GROUP_STEP
           : e <= (int)RECTIFY_E_RESUME_BOUND    ? RECTIFY_GROUP_RESUME
                                                 : RECTIFY_GROUP_OUTPUT_MODE;
}

const char *rectify_state_name(rectify_state state)
{
    switch (state) {
    case RECTIFY_STATE_WAITING:
        return "WAITING";
    case RECTIFY_STATE_TRACKING:
        return "TRACKING";
    case RECTIFY_STATE_STALE:
        return "STALE";
    case RECTIFY_STATE_RAMP_OUT:
        return "RAMP_OUT";
    case RECTIFY_STATE_LOST:
        return "LOST";
    case RECTIFY_STATE_DISABLED:
        return "DISABLED";
    case RECTIFY_STATE_KINEMATICS_FAULT:
        return "KINEMATICS_FAULT";
    case RECTIFY_STATE_SERVO_GAP:
        return "SERVO_GAP";
    case RECTIFY_STATE_COUNT_:
        break;
    }
    return "UNKNOWN";
}

/* Configuration: the defaults, and the validation rectify_init and
 * rectify_set_gains apply, reporting which field (and which axis or joint)
 * is wrong (rectify_config_check). */
#include "rectify_internal.h"

#include <string.h>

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
    cfg->seam_sensor_point_m[0] = 0.0;
    cfg->seam_sensor_point_m[1] = 0.0;
    cfg->seam_sensor_point_m[2] = 0.0;
    cfg->seam_fit_length_m = 0.01;
    cfg->seam_point_spacing_m = 1e-4;
    cfg->seam_extrapolation_max_m = 0.005;
    cfg->seam_gap_m = 0.003;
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

/* Record the first error: code, field, axis or joint index (-1: none). */
static rectify_error fail(rectify_config_error *detail, rectify_error status, const char *field, int index)
{
    if (detail != NULL) {
        detail->status = status;
        detail->field = field;
        detail->index = index;
    }
    return status;
}

rectify_error rectify_validate_gains(const double *kp, const double *ki, int64_t sensor_period_us,
                                     rectify_config_error *detail)
{
    const double period_s = (double)sensor_period_us * 1e-6;
    int i;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        /* kp <= -1 makes (1 + kp) in Theorem 1 non-positive: the loop diverges.
         * ki * period is the gain per sample; at 2 and above the integral
         * alone overshoots each sample by more than the error: unstable with
         * no delay at all. kp beyond RECTIFY_KP_MAX buys nothing (Theorem 1
         * only slows by 1 + kp) and amplifies the noise. */
        if (!(kp[i] > -1.0 && kp[i] <= RECTIFY_KP_MAX)) {
            return fail(detail, RECTIFY_E_CONFIG_GAIN, "kp", i);
        }
        if (!(ki[i] >= 0.0 && ki[i] * period_s <= 2.0)) {
            return fail(detail, RECTIFY_E_CONFIG_GAIN, "ki", i);
        }
    }
    return RECTIFY_OK;
}

static rectify_error check_modes(const rectify_config *cfg, rectify_config_error *detail)
{
    if (cfg->n_joints < 1 || cfg->n_joints > RECTIFY_MAX_JOINTS) {
        return fail(detail, RECTIFY_E_CONFIG_JOINT_COUNT, "n_joints", -1);
    }
    if (cfg->mode != RECTIFY_MODE_PI && cfg->mode != RECTIFY_MODE_PREDICTIVE && cfg->mode != RECTIFY_MODE_SEAM_MODEL) {
        return fail(detail, RECTIFY_E_CONFIG_MODE, "mode", -1);
    }
    if (cfg->proportional != RECTIFY_PROPORTIONAL_HOLD && cfg->proportional != RECTIFY_PROPORTIONAL_PULSE) {
        return fail(detail, RECTIFY_E_CONFIG_MODE, "proportional", -1);
    }
    if (cfg->output != RECTIFY_OUTPUT_JOINTS && cfg->output != RECTIFY_OUTPUT_TASK) {
        return fail(detail, RECTIFY_E_CONFIG_MODE, "output", -1);
    }
    if (cfg->task_axes == 0u || (cfg->task_axes & ~RECTIFY_AXES_ALL) != 0u) {
        return fail(detail, RECTIFY_E_CONFIG_AXES, "task_axes", -1);
    }
    if (cfg->sensor_period_us <= 0) {
        return fail(detail, RECTIFY_E_CONFIG_TIMING, "sensor_period_us", -1);
    }
    return RECTIFY_OK;
}

static rectify_error check_bounds(const rectify_config *cfg, rectify_config_error *detail)
{
    int i;
    if (!is_finite(cfg->manipulability_threshold) || cfg->manipulability_threshold < 0.0) {
        return fail(detail, RECTIFY_E_CONFIG_DAMPING, "manipulability_threshold", -1);
    }
    if (!is_finite(cfg->damping_max) || cfg->damping_max < 0.0 ||
        (cfg->manipulability_threshold > 0.0 && !(cfg->damping_max > 0.0))) {
        return fail(detail, RECTIFY_E_CONFIG_DAMPING, "damping_max", -1);
    }
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        /* > 0 also rejects NaN; +INFINITY allowed */
        if (!(cfg->task_limit[i] > 0.0)) {
            return fail(detail, RECTIFY_E_CONFIG_TASK_LIMIT, "task_limit", i);
        }
        if (!(cfg->task_rate[i] > 0.0)) {
            return fail(detail, RECTIFY_E_CONFIG_TASK_LIMIT, "task_rate", i);
        }
    }
    for (i = 0; i < cfg->n_joints; ++i) {
        if (!(cfg->joint_bound_rad[i] > 0.0)) {
            return fail(detail, RECTIFY_E_CONFIG_JOINT_BOUND, "joint_bound_rad", i);
        }
        if (!(cfg->joint_rate_rad_s[i] > 0.0)) {
            return fail(detail, RECTIFY_E_CONFIG_JOINT_RATE, "joint_rate_rad_s", i);
        }
        if (cfg->joint_lower_rad[i] != cfg->joint_lower_rad[i] || cfg->joint_lower_rad[i] == INFINITY) {
            return fail(detail, RECTIFY_E_CONFIG_JOINT_LIMITS, "joint_lower_rad", i);
        }
        if (cfg->joint_upper_rad[i] != cfg->joint_upper_rad[i] || cfg->joint_upper_rad[i] == -INFINITY ||
            !(cfg->joint_lower_rad[i] <= cfg->joint_upper_rad[i])) {
            return fail(detail, RECTIFY_E_CONFIG_JOINT_LIMITS, "joint_upper_rad", i);
        }
    }
    if (!(cfg->plausible_linear_m > 0.0)) {
        return fail(detail, RECTIFY_E_CONFIG_PLAUSIBILITY, "plausible_linear_m", -1);
    }
    if (!(cfg->plausible_angular_rad > 0.0)) {
        return fail(detail, RECTIFY_E_CONFIG_PLAUSIBILITY, "plausible_angular_rad", -1);
    }
    return RECTIFY_OK;
}

static rectify_error check_timing(const rectify_config *cfg, rectify_config_error *detail)
{
    int i;
    if (cfg->servo_period_us <= 0) {
        return fail(detail, RECTIFY_E_CONFIG_TIMING, "servo_period_us", -1);
    }
    if (cfg->stale_timeout_us <= 0) {
        return fail(detail, RECTIFY_E_CONFIG_TIMING, "stale_timeout_us", -1);
    }
    if (cfg->ramp_out_after_us < cfg->stale_timeout_us) {
        return fail(detail, RECTIFY_E_CONFIG_TIMING, "ramp_out_after_us", -1);
    }
    if (cfg->ramp_out_duration_us <= 0) {
        return fail(detail, RECTIFY_E_CONFIG_TIMING, "ramp_out_duration_us", -1);
    }
    if (cfg->future_tolerance_us < 0) {
        return fail(detail, RECTIFY_E_CONFIG_TIMING, "future_tolerance_us", -1);
    }
    for (i = 0; i < cfg->n_joints; ++i) {
        if (!(cfg->max_step_rad[i] > 0.0)) {
            return fail(detail, RECTIFY_E_CONFIG_MOTION_BOUND, "max_step_rad", i);
        }
    }
    if (!(cfg->max_step_linear_m > 0.0)) {
        return fail(detail, RECTIFY_E_CONFIG_MOTION_BOUND, "max_step_linear_m", -1);
    }
    if (!(cfg->max_step_angular_rad > 0.0)) {
        return fail(detail, RECTIFY_E_CONFIG_MOTION_BOUND, "max_step_angular_rad", -1);
    }
    if (!(cfg->takeover_linear_m > 0.0)) {
        return fail(detail, RECTIFY_E_CONFIG_MOTION_BOUND, "takeover_linear_m", -1);
    }
    if (!(cfg->takeover_angular_rad > 0.0)) {
        return fail(detail, RECTIFY_E_CONFIG_MOTION_BOUND, "takeover_angular_rad", -1);
    }
    if (cfg->max_servo_gap_us < cfg->servo_period_us) {
        return fail(detail, RECTIFY_E_CONFIG_MOTION_BOUND, "max_servo_gap_us", -1);
    }
    return RECTIFY_OK;
}

static rectify_error check_seam_model(const rectify_config *cfg, rectify_config_error *detail)
{
    int i;
    if (cfg->output != RECTIFY_OUTPUT_JOINTS) {
        return fail(detail, RECTIFY_E_CONFIG_MODE, "output", -1); /* the tool pose in effect needs the joints */
    }
    if (cfg->forward_kinematics == NULL) {
        return fail(detail, RECTIFY_E_CONFIG_KINEMATICS, "forward_kinematics", -1);
    }
    for (i = 0; i < 3; ++i) {
        if (!is_finite(cfg->seam_sensor_point_m[i]) || fabs(cfg->seam_sensor_point_m[i]) > 1.0) {
            return fail(detail, RECTIFY_E_CONFIG_PREDICT, "seam_sensor_point_m", i);
        }
    }
    if (!(cfg->seam_fit_length_m > 0.0 && cfg->seam_fit_length_m <= 1.0)) {
        return fail(detail, RECTIFY_E_CONFIG_PREDICT, "seam_fit_length_m", -1);
    }
    if (!(cfg->seam_point_spacing_m > 0.0 && cfg->seam_point_spacing_m < cfg->seam_fit_length_m)) {
        return fail(detail, RECTIFY_E_CONFIG_PREDICT, "seam_point_spacing_m", -1);
    }
    if (!(cfg->seam_extrapolation_max_m >= 0.0 && cfg->seam_extrapolation_max_m <= 1.0)) {
        return fail(detail, RECTIFY_E_CONFIG_PREDICT, "seam_extrapolation_max_m", -1);
    }
    if (!(cfg->seam_gap_m > 0.0 && cfg->seam_gap_m <= 1.0)) {
        return fail(detail, RECTIFY_E_CONFIG_PREDICT, "seam_gap_m", -1);
    }
    if ((cfg->seam_direction_axes & ~(uint32_t)(RECTIFY_AXIS_RY | RECTIFY_AXIS_RZ)) != 0u) {
        return fail(detail, RECTIFY_E_CONFIG_PREDICT, "seam_direction_axes", -1);
    }
    return RECTIFY_OK;
}

static rectify_error check_kinematics(const rectify_config *cfg, rectify_config_error *detail)
{
    if (cfg->fault_policy != RECTIFY_FAULT_HOLD_CORRECTION && cfg->fault_policy != RECTIFY_FAULT_HOLD_COMMAND) {
        return fail(detail, RECTIFY_E_CONFIG_FAULT_POLICY, "fault_policy", -1);
    }
    if (cfg->jacobian_point != RECTIFY_JACOBIAN_AT_PROGRAMMED && cfg->jacobian_point != RECTIFY_JACOBIAN_AT_COMMANDED) {
        return fail(detail, RECTIFY_E_CONFIG_JACOBIAN_POINT, "jacobian_point", -1);
    }
    if (cfg->jacobian == NULL && cfg->output == RECTIFY_OUTPUT_JOINTS) {
        return fail(detail, RECTIFY_E_CONFIG_KINEMATICS, "jacobian", -1);
    }
    if (cfg->mode != RECTIFY_MODE_PI) {
        if (!(cfg->predict_alpha > 0.0 && cfg->predict_alpha <= 1.0)) {
            return fail(detail, RECTIFY_E_CONFIG_PREDICT, "predict_alpha", -1);
        }
        if (!(cfg->predict_beta >= 0.0 && cfg->predict_beta < 4.0 - 2.0 * cfg->predict_alpha)) {
            return fail(detail, RECTIFY_E_CONFIG_PREDICT, "predict_beta", -1);
        }
        if (cfg->actuator_delay_us < 0 || cfg->actuator_delay_us > cfg->stale_timeout_us) {
            return fail(detail, RECTIFY_E_CONFIG_PREDICT, "actuator_delay_us", -1);
        }
    }
    return cfg->mode == RECTIFY_MODE_SEAM_MODEL ? check_seam_model(cfg, detail) : RECTIFY_OK;
}

/* The first error in the order of docs/reference.md's table. */
rectify_error rectify_config_check(const rectify_config *cfg, rectify_config_error *detail)
{
    rectify_error err;
    (void)fail(detail, RECTIFY_OK, NULL, -1);
    if (cfg == NULL) {
        return fail(detail, RECTIFY_E_NULL_ARGUMENT, NULL, -1);
    }
    err = check_modes(cfg, detail);
    if (err == RECTIFY_OK) {
        err = rectify_validate_gains(cfg->kp, cfg->ki, cfg->sensor_period_us, detail);
    }
    if (err == RECTIFY_OK) {
        err = check_bounds(cfg, detail);
    }
    if (err == RECTIFY_OK) {
        err = check_timing(cfg, detail);
    }
    if (err == RECTIFY_OK) {
        err = check_kinematics(cfg, detail);
    }
    return err;
}

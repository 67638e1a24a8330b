/* Compiled as strict C99 (-std=c99 -Wall -Wextra -pedantic -Werror, plus the
 * project's warnings): the public header must be clean C99, and the API must
 * be usable from C exactly as documented. */
#include "rectify/rectify.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "c99_api.h"

#if !defined(__STDC_VERSION__) || __STDC_VERSION__ != 199901L
#error "this translation unit must be compiled as C99"
#endif

static int identity_jacobian(void *user, const double *q, int n, double *jacobian)
{
    int j, r;
    (void)user;
    (void)q;
    for (j = 0; j < n; ++j) {
        for (r = 0; r < RECTIFY_TASK_DIM; ++r) {
            jacobian[j * RECTIFY_TASK_DIM + r] = (r == j) ? 1.0 : 0.0;
        }
    }
    return 0;
}

int rectify_c99_scenario(void)
{
    rectify_config cfg;
    rectify_controller ctl;
    rectify_measurement m;
    rectify_step_input in;
    rectify_step_output out;
    const rectify_stats *stats;
    int i, k;

    rectify_config_default(&cfg, 6);
    if (rectify_init(&ctl, &cfg) != RECTIFY_E_CONFIG_KINEMATICS) {
        return 1;
    }
    {
        rectify_config_error detail;
        if (rectify_config_check(&cfg, &detail) != RECTIFY_E_CONFIG_KINEMATICS ||
            detail.status != RECTIFY_E_CONFIG_KINEMATICS || detail.field == NULL ||
            strcmp(detail.field, "jacobian") != 0 || detail.index != -1 ||
            rectify_error_group_of(detail.status) != RECTIFY_GROUP_CONFIG) {
            return 1;
        }
    }
    cfg.jacobian = identity_jacobian;
    cfg.user = NULL;
    if (rectify_init(&ctl, &cfg) != RECTIFY_OK) {
        return 2;
    }
    memset(&m, 0, sizeof m);
    memset(&in, 0, sizeof in);
    m.capture_utime = 1000000;
    m.seq = 1u;
    m.valid_mask = RECTIFY_AXIS_X | RECTIFY_AXIS_RZ;
    m.x_error[0] = 0.001;
    m.x_error[5] = 0.002;
    if (rectify_submit_measurement(&ctl, &m) != RECTIFY_OK) {
        return 3;
    }
    for (k = 0; k < 10; ++k) {
        in.utime = 1000000 + 4000 * (int64_t)(k + 1);
        if (rectify_step(&ctl, &in, &out) != RECTIFY_OK) {
            return 4;
        }
    }
    if (out.state != RECTIFY_STATE_TRACKING) {
        return 5;
    }
    /* kp = 0, ki = 2.5: one sample (first: one nominal period, 40 ms) gives
     * c = 2.5 * x * 0.04 = 0.1 x on the measured axes, 0 elsewhere. */
    if (fabs(out.task_correction[0] - 0.1 * 0.001) > 1e-15 || fabs(out.task_correction[5] - 0.1 * 0.002) > 1e-15) {
        return 6;
    }
    for (i = 1; i < 5; ++i) {
        if (out.task_correction[i] != 0.0) {
            return 7;
        }
    }
    m.x_error[0] = NAN;
    m.seq = 2u;
    m.capture_utime = 1040000;
    if (rectify_submit_measurement(&ctl, &m) != RECTIFY_E_MEAS_NONFINITE) {
        return 8;
    }
    stats = rectify_get_stats(&ctl);
    if (stats == NULL || stats->rejected[RECTIFY_E_MEAS_NONFINITE] != 1u || stats->steps != 10u) {
        return 9;
    }
    if (rectify_strerror(RECTIFY_E_MEAS_NONFINITE) == NULL || rectify_state_name(out.state) == NULL ||
        strcmp(rectify_version(), RECTIFY_VERSION_STRING) != 0) {
        return 10;
    }
    if (rectify_ki_from_per_sample(0.1, 25.0) != 2.5) {
        return 11;
    }
    /* the accessors: the controller's contents are private */
    if (rectify_get_config(&ctl) == NULL || rectify_get_config(&ctl)->n_joints != 6 || !rectify_is_enabled(&ctl) ||
        !rectify_has_command(&ctl) || !rectify_has_stepped(&ctl) || rectify_get_last_output(&ctl) == NULL ||
        memcmp(rectify_get_last_output(&ctl), &out, sizeof out) != 0) {
        return 12;
    }
    return 0;
}

size_t rectify_c99_sizeof(int which)
{
    switch (which) {
    case 0:
        return sizeof(rectify_config);
    case 1:
        return sizeof(rectify_controller);
    case 2:
        return sizeof(rectify_measurement);
    case 3:
        return sizeof(rectify_step_input);
    case 4:
        return sizeof(rectify_step_output);
    case 5:
        return sizeof(rectify_stats);
    case 6:
        return sizeof(rectify_error);
    case 7:
        return sizeof(rectify_state);
    default:
        return 0;
    }
}

size_t rectify_c99_offsetof(int which)
{
    switch (which) {
    case 0:
        return offsetof(rectify_config, user);
    case 1:
        return offsetof(rectify_controller, opaque_);
    case 2:
        return offsetof(rectify_config_error, index);
    case 3:
        return offsetof(rectify_step_output, state);
    case 4:
        return offsetof(rectify_step_output, position_limited_joints);
    case 5:
        return offsetof(rectify_measurement, x_error);
    case 6:
        return offsetof(rectify_step_input, has_measured);
    default:
        return 0;
    }
}

/* rectify_step: one servo cycle as a pipeline of stages,
 *   state (fades) -> task correction -> joint correction or fault hold ->
 *   limits -> commit.
 * Nothing before the commit writes to the controller: a step that ends in an
 * error leaves the state as it was. */
#include "rectify_internal.h"

#include <float.h>
#include <string.h>

#include "dls.h"

/* What the stages of one step hand on to each other. */
typedef struct step_work {
    double jacobian[RECTIFY_TASK_DIM * RECTIFY_MAX_JOINTS];
    double q_eval[RECTIFY_MAX_JOINTS];
    double c[RECTIFY_TASK_DIM];
    double dq[RECTIFY_MAX_JOINTS];
    double from[RECTIFY_MAX_JOINTS];
    double u_now[RECTIFY_TASK_DIM];
    double dt_s;
    uint32_t blend_done;
    double tool_rotation[9]; /* FK of the command, when have_tool */
    double row_norm2[2];     /* of jacobian, from the solve (-1: not known) */
    int fault, pulsed, have_from, have_tool;
    rectify_seam_now seam; /* SEAM_MODEL */
} step_work;

RECTIFY_INLINE int output_finite(const rectify_step_output *o, const int n)
{
    return all_finite(o->commanded, n) && all_finite(o->correction, n) &&
           all_finite(o->task_correction, RECTIFY_TASK_DIM) && all_finite(o->x_error, RECTIFY_TASK_DIM) &&
           all_finite(o->integral, RECTIFY_TASK_DIM) && all_finite(o->estimate, RECTIFY_TASK_DIM) &&
           is_finite(o->manipulability) && is_finite(o->damping) && all_finite(o->tool_position, 3);
}

/* A servo gap: the step came too late for its elapsed time to mean anything
 * (a paused process, a lost stream). Hold the command; only time moves on, so
 * the next steps continue from it at the normal rates. */
static rectify_error hold_for_servo_gap(rectify_impl *s, const rectify_step_input *in, rectify_step_output *out)
{
    rectify_step_output o = s->last_output;
    int j;
    for (j = 0; j < s->cfg.n_joints; ++j) {
        if (s->cfg.output == RECTIFY_OUTPUT_TASK) {
            o.commanded[j] = in->programmed[j]; /* the robot's program; the held part is task_correction */
        }
        o.correction[j] = o.commanded[j] - in->programmed[j];
    }
    if (!all_finite(o.correction, s->cfg.n_joints)) {
        *out = s->last_output;
        return reject(s, RECTIFY_E_STEP_OVERFLOW);
    }
    o.state = RECTIFY_STATE_SERVO_GAP;
    o.limits = 0u;
    o.task_limited_axes = 0u;
    o.position_limited_joints = 0u;
    o.sensor_age_us = sensor_age(s, in->utime);
    s->last_step_utime = in->utime;
    s->stats.steps++;
    s->stats.servo_gaps++;
    s->last_output = o;
    *out = o;
    return RECTIFY_OK;
}

/* The Jacobian, and where the command moves from; the first step takes over
 * only a robot near the program. */
RECTIFY_INLINE rectify_error kinematics(const rectify_impl *s, const int n, const rectify_step_input *in, step_work *w)
{
    const rectify_config *cfg = &s->cfg;
    int j;
    for (j = 0; j < n; ++j) {
        w->q_eval[j] = in->programmed[j];
        if (cfg->jacobian_point == RECTIFY_JACOBIAN_AT_COMMANDED) {
            w->q_eval[j] += s->dq_prev[j];
        }
    }
    /* Zero what a callback that writes too little would leave undefined: the
     * 6 x n it is given, all the step ever reads of w->jacobian. */
    memset(w->jacobian, 0, sizeof(double) * 6u * (size_t)n);
    if (cfg->output == RECTIFY_OUTPUT_JOINTS &&
        (cfg->jacobian(cfg->user, w->q_eval, n, w->jacobian) != 0 || !all_finite(w->jacobian, 6 * n))) {
        w->fault = 1;
    }
    w->have_from = cfg->output == RECTIFY_OUTPUT_JOINTS && s->have_command;
    if (w->have_from) {
        memcpy(w->from, s->cmd_prev, sizeof(double) * (size_t)n);
    } else if (in->has_measured && cfg->output == RECTIFY_OUTPUT_JOINTS) {
        if (w->fault || !rectify_within_takeover(cfg, w->jacobian, in->programmed, in->measured)) {
            return RECTIFY_E_STEP_TAKEOVER;
        }
        for (j = 0; j < n; ++j) {
            w->from[j] = clamp(in->measured[j], cfg->joint_lower_rad[j], cfg->joint_upper_rad[j]);
        }
        w->have_from = 1;
    }
    return RECTIFY_OK;
}

/* SEAM_MODEL, axis i of RECTIFY_SEAM_AXES: the model's correction, blended in from what
 * was in effect when the model (re)starts; held while it has nothing. */
static double seam_axis_correction(const rectify_impl *s, const step_work *w, int i, int64_t utime,
                                   uint32_t *blend_done)
{
    const uint32_t bit = 1u << i;
    double u, wt;
    if (!w->seam.have_pose) {
        return s->predicted_u[i]; /* kinematics fault: the last in effect */
    }
    if (!w->seam.usable || !s->seam.usable) {
        return s->seam.usable ? s->predicted_u[i] : s->integral[i]; /* the hand-over is at the commit */
    }
    u = w->seam.c[i];
    if (s->blend_axes & bit) {
        const int64_t blend_start = s->blend[i].pending ? utime : s->blend[i].start_utime;
        wt = fade_scale((double)time_diff(utime, blend_start) / (double)s->cfg.ramp_out_duration_us);
        u = wt * s->integral[i] + (1.0 - wt) * u;
        if (wt <= 0.0) {
            *blend_done |= bit;
        }
    }
    return u;
}

/* The law of the mode for axis i, before the fades. */
static double mode_correction(const rectify_impl *s, const step_work *w, int i, int64_t utime, double *estimate,
                              uint32_t *blend_done)
{
    switch (s->cfg.mode) {
    case RECTIFY_MODE_PREDICTIVE:
        return rectify_predict_correction(s, i, utime, estimate, blend_done);
    case RECTIFY_MODE_SEAM_MODEL:
        if ((1u << i) & (RECTIFY_SEAM_AXES | s->cfg.seam_direction_axes)) {
            *estimate = w->seam.usable ? w->seam.c[i] : 0.0;
            return seam_axis_correction(s, w, i, utime, blend_done);
        }
        return rectify_predict_correction(s, i, utime, estimate, blend_done);
    default:
        return pi_correction(s, i);
    }
}

/* The task-space correction c: the law of the mode, the fades, the envelope. */
static void task_correction(const rectify_impl *s, const rectify_step_input *in, const rectify_fades_now *f,
                            step_work *w, rectify_step_output *o)
{
    const rectify_config *cfg = &s->cfg;
    /* read once: the stores to o below could alias them, as far as a compiler knows */
    const double scale = f->scale_loss * f->scale_disable, scale_resume = f->scale_resume;
    const uint32_t measured = s->measured_axes, resumed = s->resume_axes;
    int i;
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        const double limit = cfg->task_limit[i];
        double v = 0.0;
        if (measured & (1u << i)) {
            const double u = mode_correction(s, w, i, in->utime, &o->estimate[i], &w->blend_done);
            w->u_now[i] = u;
            v = scale * u;
            if (resumed & (1u << i)) {
                v *= scale_resume;
            }
        }
        /* kp*x + (limit - kp*x) from the anti-windup may round a few ulps
         * short of the envelope: that is on it, too. */
        if (fabs(v) >= limit * (1.0 - 8.0 * DBL_EPSILON)) {
            v = v > 0.0 ? limit : -limit;
            o->task_limited_axes |= 1u << i;
            o->limits |= RECTIFY_LIMIT_TASK_ENVELOPE;
        }
        w->c[i] = v;
        o->task_correction[i] = v;
        o->x_error[i] = s->x_last[i];
        o->integral[i] = s->integral[i];
    }
}

/* RECTIFY_OUTPUT_TASK: the robot applies c itself: limit its change, hand it
 * over, pass the program through. */
static void task_output(const rectify_impl *s, const rectify_step_input *in, step_work *w, rectify_step_output *o)
{
    int i, j;
    o->limits |= rectify_limit_task_change(s, w->dt_s, w->c);
    for (i = 0; i < RECTIFY_TASK_DIM; ++i) {
        o->task_correction[i] = w->c[i];
    }
    for (j = 0; j < s->cfg.n_joints; ++j) {
        o->commanded[j] = in->programmed[j];
        w->dq[j] = 0.0;
    }
}

/* The joint correction through the damped inverse. */
RECTIFY_INLINE void joint_correction(const rectify_impl *s, const int n, step_work *w, rectify_step_output *o)
{
    const rectify_config *cfg = &s->cfg;
    const rectify_dls_result dls =
        rectify_dls_solve(w->jacobian, n, cfg->task_axes, w->c, cfg->manipulability_threshold, cfg->damping_max, w->dq);
    o->manipulability = dls.manipulability;
    o->damping = dls.damping;
    w->row_norm2[0] = dls.row_norm2[0];
    w->row_norm2[1] = dls.row_norm2[1];
    if (dls.damped) {
        o->limits |= RECTIFY_LIMIT_DAMPING;
    }
    /* A Jacobian of absurd scale overflows the Gram matrix: no usable inverse. */
    if (!all_finite(w->dq, n) || !is_finite(dls.manipulability) || !is_finite(dls.damping)) {
        w->fault = 1;
        o->limits &= ~RECTIFY_LIMIT_DAMPING;
        o->damping = 0.0;
    }
}

/* A kinematics fault: hold what was last good; the state machine's time still moves on. */
static void fault_hold(const rectify_impl *s, const rectify_step_input *in, step_work *w, rectify_step_output *o)
{
    const rectify_config *cfg = &s->cfg;
    int j;
    o->state = RECTIFY_STATE_KINEMATICS_FAULT;
    for (j = 0; j < cfg->n_joints; ++j) {
        if (cfg->fault_policy == RECTIFY_FAULT_HOLD_COMMAND && s->have_step) {
            o->commanded[j] = s->cmd_prev[j];
        } else {
            const double q = in->programmed[j] + s->good_correction[j];
            o->commanded[j] = clamp(q, cfg->joint_lower_rad[j], cfg->joint_upper_rad[j]);
            if (o->commanded[j] != q) {
                o->position_limited_joints |= 1u << j;
                o->limits |= RECTIFY_LIMIT_JOINT_POSITION;
            }
        }
        o->correction[j] = o->commanded[j] - in->programmed[j];
        /* HOLD_COMMAND: the held command is the correction in effect, so
         * the rate limit brings the arm back to the program from there
         * (from the bound, if the program moved further away). */
        w->dq[j] = cfg->fault_policy == RECTIFY_FAULT_HOLD_COMMAND
                       ? clamp(o->correction[j], -cfg->joint_bound_rad[j], cfg->joint_bound_rad[j])
                       : s->dq_prev[j];
    }
    o->manipulability = s->last_output.manipulability;
}

/* The limits after the correction: joints (or nothing on a fault), the per-step bound, and diagnostics. */
static void limits(const rectify_impl *s, const rectify_step_input *in, step_work *w, rectify_step_output *o)
{
    const rectify_config *cfg = &s->cfg;
    rectify_fk_pose bound_pose;
    bound_pose.valid = 0;
    if (!w->fault && cfg->output == RECTIFY_OUTPUT_JOINTS) {
        o->limits |= rectify_limit_joints(s, in->programmed, w->dt_s, w->dq, o->commanded, o->correction,
                                          &o->position_limited_joints);
    }
    if (w->have_from) {
        /* On a fault step, the last good Jacobian (taken elsewhere, and not re-taken: the callback fails). */
        const double *bound_jacobian = !w->fault ? w->jacobian : (s->have_jacobian ? s->jacobian_good : NULL);
        rectify_limit_command_step(cfg, w->from, bound_jacobian, !w->fault ? w->row_norm2 : NULL,
                                   !w->fault ? w->q_eval : NULL, in->programmed, o, &bound_pose);
    }
    if (bound_pose.valid && same_finite_values(bound_pose.q, o->commanded, cfg->n_joints)) {
        /* the bound measured the command itself (bit for bit): its pose is known */
        memcpy(o->tool_position, bound_pose.position, sizeof o->tool_position);
        memcpy(w->tool_rotation, bound_pose.rotation, sizeof w->tool_rotation);
        w->have_tool = 1;
    } else if (cfg->forward_kinematics != NULL) {
        double position[3];
        if (cfg->forward_kinematics(cfg->user, o->commanded, cfg->n_joints, position, w->tool_rotation) == 0 &&
            all_finite(position, 3) && all_finite(w->tool_rotation, 9)) {
            o->tool_position[0] = position[0];
            o->tool_position[1] = position[1];
            o->tool_position[2] = position[2];
            w->have_tool = 1;
        }
    }
}

RECTIFY_INLINE void commit(rectify_impl *s, const int n, const rectify_step_input *in, const step_work *w,
                           const rectify_fades_now *f, const rectify_step_output *o)
{
    const rectify_config *cfg = &s->cfg;
    if (w->fault) {
        s->stats.kinematics_faults++;
    }
    if (o->limits & RECTIFY_LIMIT_COMMAND_STEP) {
        s->stats.command_step_limited++;
    }
    s->joint_saturated =
        (o->limits & (RECTIFY_LIMIT_JOINT_BOUND | RECTIFY_LIMIT_JOINT_POSITION | RECTIFY_LIMIT_COMMAND_STEP)) != 0u;
    if (!w->fault || cfg->fault_policy == RECTIFY_FAULT_HOLD_COMMAND) {
        memcpy(s->dq_prev, w->dq, sizeof(double) * (size_t)n);
    }
    if (!w->fault && !w->pulsed) {
        memcpy(s->good_correction, o->correction, sizeof(double) * (size_t)n); /* a fault holds no pulse */
    }
    memcpy(s->cmd_prev, o->commanded, sizeof(double) * (size_t)n);
    if (cfg->output == RECTIFY_OUTPUT_TASK) {
        memcpy(s->task_prev, o->task_correction, sizeof s->task_prev);
    }
    s->have_command = 1;
    s->pulse_axes = 0u; /* PULSE: each sample's kp * x is due on this one step (dropped in a fault) */
    s->blend_axes &= ~w->blend_done;
    if (cfg->mode != RECTIFY_MODE_PI) {
        rectify_predict_commit(s, in, w->jacobian, w->fault, o, w->u_now);
    }
    if (cfg->mode == RECTIFY_MODE_SEAM_MODEL) {
        rectify_seam_commit(s, in, &w->seam, w->u_now, o, w->tool_rotation, w->have_tool && !w->fault);
    }
    if (!w->fault && cfg->output == RECTIFY_OUTPUT_JOINTS) {
        memcpy(s->jacobian_good, w->jacobian, sizeof(double) * 6u * (size_t)n);
        s->have_jacobian = 1;
    }
    rectify_fades_commit(s, f);
    s->have_step = 1;
    s->last_step_utime = in->utime;
    s->stats.steps++;
    s->last_output = *o;
}

/* The step for n joints (n = s->cfg.n_joints; a constant in the six-joint instance). */
RECTIFY_INLINE rectify_error step(rectify_impl *s, const int n, const rectify_step_input *in, rectify_step_output *out)
{
    step_work w;
    rectify_fades_now f;
    rectify_step_output *const o = out; /* built in place: a rejection overwrites it with the last output */
    rectify_error err = RECTIFY_OK;
    int j;

    /* --- the input; on failure hold the last good output --- */
    if (!all_finite(in->programmed, n) || (in->has_measured && !all_finite(in->measured, n)) ||
        (s->cfg.mode == RECTIFY_MODE_SEAM_MODEL && in->has_path_distance && !is_finite(in->path_distance_m))) {
        err = RECTIFY_E_STEP_NONFINITE;
    } else if (s->have_step && in->utime <= s->last_step_utime) {
        err = RECTIFY_E_STEP_TIME;
    } else if (s->have_step && time_diff(in->utime, s->last_step_utime) > s->cfg.max_servo_gap_us) {
        return hold_for_servo_gap(s, in, out);
    }
    for (j = n; j < RECTIFY_MAX_JOINTS; ++j) {
        w.q_eval[j] = 0.0; /* kinematics sets the first n */
    }
    memset(w.u_now, 0, sizeof w.u_now);
    w.fault = 0;
    w.have_tool = 0;
    w.row_norm2[0] = -1.0;
    w.row_norm2[1] = -1.0;
    w.blend_done = 0u;
    w.pulsed = s->cfg.proportional == RECTIFY_PROPORTIONAL_PULSE && (s->pulse_axes & s->measured_axes) != 0u;
    if (err == RECTIFY_OK) {
        err = kinematics(s, n, in, &w);
    }
    if (err != RECTIFY_OK) {
        *out = s->last_output;
        return reject(s, err);
    }

    /* --- state, task correction, joint correction or fault hold, limits --- */
    memset(o, 0, sizeof *o);
    w.dt_s = (double)(s->have_step ? time_diff(in->utime, s->last_step_utime) : s->cfg.servo_period_us) * 1e-6;
    if (s->cfg.mode == RECTIFY_MODE_SEAM_MODEL) {
        rectify_seam_locate(s, in, &w.seam, &w.fault);
        rectify_fades_evaluate(s, in->utime, rectify_seam_state_age(s, in->utime, &w.seam, sensor_age(s, in->utime)),
                               &f);
        o->path_distance_m = w.seam.path_s;
        o->seam_flags = w.seam.flags;
        memcpy(o->seam_position, w.seam.seam, sizeof o->seam_position);
    } else {
        rectify_fades_evaluate(s, in->utime, sensor_age(s, in->utime), &f);
    }
    o->state = f.state;
    task_correction(s, in, &f, &w, o);
    if (s->cfg.output == RECTIFY_OUTPUT_TASK) {
        task_output(s, in, &w, o);
    } else if (!w.fault) {
        joint_correction(s, n, &w, o);
    }
    if (w.fault) {
        fault_hold(s, in, &w, o);
    }
    limits(s, in, &w, o);
    o->sensor_age_us = f.age_us;
    if (!output_finite(o, n) || (s->cfg.mode == RECTIFY_MODE_SEAM_MODEL &&
                                 !(is_finite(o->path_distance_m) && all_finite(o->seam_position, 3)))) {
        *out = s->last_output;
        return reject(s, RECTIFY_E_STEP_OVERFLOW);
    }

    /* --- commit --- */
    commit(s, n, in, &w, &f, o);
    return RECTIFY_OK;
}

rectify_error rectify_step(rectify_controller *ctl, const rectify_step_input *in, rectify_step_output *out)
{
    rectify_impl *s;
    if (ctl == NULL || in == NULL || out == NULL) {
        return RECTIFY_E_NULL_ARGUMENT;
    }
    s = rectify_impl_of(ctl);
    if (!initialised(s)) {
        return RECTIFY_E_NOT_INITIALISED;
    }
    if (s->cfg.n_joints == 6) { /* the same step, for six joints (RECTIFY_INLINE) */
        return step(s, 6, in, out);
    }
    return step(s, s->cfg.n_joints, in, out);
}

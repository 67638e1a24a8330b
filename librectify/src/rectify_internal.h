/*
 * librectify internals: the controller's real state (behind the opaque
 * storage of rectify_controller) and the stages the library is built from.
 *
 *   config.c    defaults, validation with detail (rectify_config_check)
 *   api.c       init, gains, enable, accessors, names of codes and states
 *   measure.c   measurement intake: checks, stream order, dispatch
 *   pi.c        the PI law: anti-windup intake, correction, bumpless gains
 *   predict.c   PREDICTIVE: history of applied corrections (and, for
 *               SEAM_MODEL, of the joints in effect), alpha-beta estimate
 *   seam.c      SEAM_MODEL: seam points in the base frame by path distance,
 *               the local fit, the path distance and direction per step
 *   fade.c      the fades (sensor loss, disable, resume, blends) and folding
 *               a fade into the integral
 *   limits.c    joint limits, takeover bound, per-step bound, task envelope change
 *   resume.c    taking over a running robot
 *   step.c      rectify_step: state -> task correction -> joint correction or
 *               fault hold -> limits -> commit
 *   dls.c       damped least squares
 *
 * Not installed; not part of the ABI.
 */
#ifndef RECTIFY_INTERNAL_H
#define RECTIFY_INTERNAL_H

#include "rectify/rectify.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" { /* the white-box tests (C++) call the stages */
#endif

#define RECTIFY_MAGIC 0x52435446u /* "RCTF": set by a successful init */

/* One fade of the correction: from 1 down to 0, C1-smoothly (fade_scale), over
 * ramp_out_duration_us from start_utime. `pending`: it starts at the next
 * step (its start is that step's time). `scale`: the value in effect at the
 * last step. */
typedef struct rectify_fade {
    int64_t start_utime;
    int pending;
    double scale;
} rectify_fade;

/* SEAM_MODEL: one point of the seam model. `weight`: samples merged into it
 * (capped, so a robot standing still keeps following the seam slowly). */
/* The model's values per point: the seam point (base frame, m), then the
 * plate's direction across the seam in the laser plane (base frame, unit as
 * measured, a mean of unit vectors once merged): what rx measures. */
#define SEAM_VALUES 6
/* The axes the model corrects; the others take PREDICTIVE's estimator. */
#define RECTIFY_SEAM_AXES (RECTIFY_AXIS_X | RECTIFY_AXIS_Y | RECTIFY_AXIS_Z | RECTIFY_AXIS_RX)
typedef struct rectify_seam_point {
    double s; /* path distance, m */
    double v[SEAM_VALUES];
    double weight;
} rectify_seam_point;

/* SEAM_MODEL: the points (a ring ordered by s, oldest first) and the path
 * state of the last step. */
typedef struct rectify_seam_model {
    rectify_seam_point points[RECTIFY_SEAM_POINTS];
    int count, oldest;
    double path_s;           /* the tool's path distance at the last step */
    double prog_position[3]; /* the programmed tool point at the last step, base frame */
    double prog_rotation[9]; /* and the measurement frame's rotation there */
    double tangent[3];       /* unit direction of the programmed path */
    int have_path, have_tangent;
    int usable; /* the last step's correction came from the model */
    int has_rx; /* a point of this model measured rx: the plate's direction is fitted */
    double
        kinematic_bias[RECTIFY_TASK_DIM]; /* measurement frame: what q + J+ c missed of c (second order), added back */
    uint32_t pending_flags;               /* OVERFLOW, UNPLACED since the last step */
    int64_t covered_utime;                /* last step the model reached the tool */
    int have_covered;
} rectify_seam_model;

/* The controller's state. Configuration fixed after init; the rest written
 * only by the library. */
typedef struct rectify_impl {
    rectify_config cfg;
    uint32_t magic;
    int enabled;
    double kp[RECTIFY_TASK_DIM];
    double ki[RECTIFY_TASK_DIM];
    double x_last[RECTIFY_TASK_DIM];   /* latest accepted x_E per axis */
    double integral[RECTIFY_TASK_DIM]; /* ki * int(x_E dt) per axis */
    double dq_prev[RECTIFY_MAX_JOINTS];
    double cmd_prev[RECTIFY_MAX_JOINTS];
    double good_correction[RECTIFY_MAX_JOINTS]; /* q_C - q of the last good step */
    uint32_t measured_axes;
    uint32_t pulse_axes; /* PULSE: axes whose kp * x is due at the next step */
    uint32_t last_seq;
    uint32_t resync_seq; /* last order-rejected sample, to re-synchronise on */
    int64_t resync_utime;
    int have_resync;
    int have_command;                   /* cmd_prev (task_prev for RECTIFY_OUTPUT_TASK) is in effect */
    double task_prev[RECTIFY_TASK_DIM]; /* RECTIFY_OUTPUT_TASK: the correction in effect */
    int have_frame;
    int have_measurement;
    int have_step;
    int joint_saturated;
    /* the fades: sensor loss (scale only: it starts ramp_out_after_us after
     * the last capture), disable, the taken-over axes after rectify_resume,
     * and PREDICTIVE's blend of each axis from integral[] to its estimate */
    rectify_fade loss;
    rectify_fade disable;
    rectify_fade resume;
    uint32_t resume_axes; /* taken-over axes fading out after rectify_resume */
    rectify_fade blend[RECTIFY_TASK_DIM];
    uint32_t blend_axes; /* axes blending from integral[] to the estimate */
    /* PREDICTIVE: per-axis alpha-beta estimate of the seam deviation */
    uint32_t est_axes; /* axes with an estimate */
    double est_value[RECTIFY_TASK_DIM];
    double est_rate[RECTIFY_TASK_DIM];
    int64_t est_utime[RECTIFY_TASK_DIM];
    double predicted_u[RECTIFY_TASK_DIM];                        /* correction before the fades at the last step */
    double hist_before[RECTIFY_TASK_DIM];                        /* in effect before the first entry (rectify_resume) */
    double jacobian_good[RECTIFY_TASK_DIM * RECTIFY_MAX_JOINTS]; /* last good J, for fault steps */
    int have_jacobian;
    int hist_count, hist_next; /* ring of applied task corrections */
    int64_t hist_utime[RECTIFY_HISTORY_LEN];
    double hist_applied[RECTIFY_HISTORY_LEN][RECTIFY_TASK_DIM];
    double hist_q[RECTIFY_HISTORY_LEN][RECTIFY_MAX_JOINTS]; /* SEAM_MODEL: joints in effect */
    rectify_seam_model seam;
    int64_t last_frame_utime;   /* any accepted frame, for ordering */
    int64_t last_capture_utime; /* last frame with a valid axis, for age */
    int64_t last_step_utime;
    rectify_step_output last_output;
    rectify_stats stats;
} rectify_impl;

/* C99 compile-time checks (a negative array size fails): the state fits the
 * public storage, and needs no stricter alignment than the storage has. */
#define RECTIFY_STATIC_CHECK(name, cond) typedef char rectify_static_check_##name[(cond) ? 1 : -1]
RECTIFY_STATIC_CHECK(state_fits, sizeof(rectify_impl) <= sizeof(((rectify_controller *)0)->opaque_));
typedef struct rectify_align_probe {
    char c;
    rectify_impl s;
} rectify_align_probe;
typedef struct rectify_align_storage {
    char c;
    rectify_controller s;
} rectify_align_storage;
RECTIFY_STATIC_CHECK(state_aligned, offsetof(rectify_align_probe, s) <= offsetof(rectify_align_storage, s));

/* The storage is aligned as a rectify_controller (a union with a double,
 * rectify.h asks for it); told so, gcc copies to and from the state without
 * an alignment prologue (8 instructions a step). Not clang: clang 14 with
 * -fsanitize=alignment crashes on it. */
static inline rectify_impl *rectify_impl_of(rectify_controller *ctl)
{
#if defined(__GNUC__) && !defined(__clang__)
    return (rectify_impl *)__builtin_assume_aligned(ctl->opaque_.bytes, __alignof__(rectify_controller));
#else
    return (rectify_impl *)(void *)ctl->opaque_.bytes;
#endif
}

static inline const rectify_impl *rectify_impl_of_const(const rectify_controller *ctl)
{
    return (const rectify_impl *)(const void *)ctl->opaque_.bytes;
}

/* ---------------------------------------------------------------- helpers */

/* Inlined at every call (gcc, clang; a hint elsewhere), so that a stage
 * called with n = 6, a constant, compiles to code for six joints with its
 * loops unrolled: the six-joint fast paths. The arithmetic is the same
 * source, in the same order, for every n. */
#if defined(__GNUC__)
#define RECTIFY_INLINE static inline __attribute__((always_inline))
#else
#define RECTIFY_INLINE static inline
#endif

static inline int is_finite(double v)
{
    return isfinite(v) != 0;
}

/* 0 * v is (+-)0 for every finite v and NaN for NaN and +-inf, and a NaN
 * stays NaN, so a running product from 0 tells about the whole vector: one
 * multiplication per element, no branch. Four independent chains, which
 * compilers pair into packed multiplies (exact: no product is reassociated). */
RECTIFY_INLINE int all_finite(const double *v, int n)
{
    double z0 = 0.0, z1 = 0.0, z2 = 0.0, z3 = 0.0;
    int i;
    for (i = 0; i + 3 < n; i += 4) {
        z0 *= v[i];
        z1 *= v[i + 1];
        z2 *= v[i + 2];
        z3 *= v[i + 3];
    }
    for (; i < n; ++i) {
        z0 *= v[i];
    }
    return (z0 * z1) * (z2 * z3) == 0.0;
}

/* a and b hold the same n finite values bit for bit: == tells all but the
 * sign of a zero. (No memcmp: the library calls nothing beyond libm and
 * memset, memcpy, memmove.) */
static inline int same_finite_values(const double *a, const double *b, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(a[i] == b[i]) || (signbit(a[i]) != 0) != (signbit(b[i]) != 0)) {
            return 0;
        }
    }
    return 1;
}

static inline double clamp(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* 1 at u <= 0, 0 at u >= 1, C1-smooth in between (so the fade has no velocity step). */
static inline double fade_scale(double u)
{
    if (u <= 0.0) {
        return 1.0;
    }
    if (u >= 1.0) {
        return 0.0;
    }
    return 1.0 - u * u * (3.0 - 2.0 * u);
}

/* a - b without signed overflow, saturated to the int64 range (timestamps
 * come from outside and may be anything). */
static inline int64_t time_diff(int64_t a, int64_t b)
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
static inline int64_t time_add(int64_t a, int64_t d)
{
    return a > INT64_MAX - d ? INT64_MAX : a + d;
}

static inline int initialised(const rectify_impl *s)
{
    return s->magic == RECTIFY_MAGIC;
}

static inline rectify_error reject(rectify_impl *s, rectify_error err)
{
    s->stats.rejected[err]++;
    return err;
}

/* utime - last capture, -1 before any, 0 for a capture slightly after utime
 * (within future_tolerance_us). */
static inline int64_t sensor_age(const rectify_impl *s, int64_t utime)
{
    int64_t age;
    if (!s->have_measurement) {
        return -1;
    }
    age = time_diff(utime, s->last_capture_utime);
    return age < 0 ? 0 : age;
}

/* --------------------------------------------------------------- the PI law (pi.c) */

/* The error the proportional term multiplies at the next step (see rectify_proportional). */
static inline double p_input(const rectify_impl *s, int i)
{
    if (s->cfg.proportional == RECTIFY_PROPORTIONAL_PULSE && !(s->pulse_axes & (1u << i))) {
        return 0.0;
    }
    return s->x_last[i];
}

/* The part of p_input that stays in the correction between samples: a PULSE
 * is transient, so scale folds and bumpless gain changes leave it alone. */
static inline double held_p_input(const rectify_impl *s, int i)
{
    return s->cfg.proportional == RECTIFY_PROPORTIONAL_PULSE ? 0.0 : s->x_last[i];
}

/* The PI correction of axis i before the fades. */
static inline double pi_correction(const rectify_impl *s, int i)
{
    return s->kp[i] * p_input(s, i) + s->integral[i];
}

/* An accepted sample's axes `used` into the integral over dt_s, with anti-windup. */
void rectify_pi_intake(rectify_impl *s, const rectify_measurement *m, uint32_t used, double dt_s);
/* Bumpless gain change (the gains are validated). */
void rectify_pi_set_gains(rectify_impl *s, const double *kp, const double *ki);

/* ------------------------------------------------------ PREDICTIVE (predict.c) */

/* An accepted sample's axes `used` into the estimates. */
void rectify_predict_intake(rectify_impl *s, const rectify_measurement *m, uint32_t used);
/* The correction for axis i at step time utime, before the sensor-loss and
 * disable fades; *estimate gets the bare prediction, *blend_done the bit of
 * a finished blend. */
static inline double rectify_predict_correction(const rectify_impl *s, int i, int64_t utime, double *estimate,
                                                uint32_t *blend_done)
{
    const rectify_config *cfg = &s->cfg;
    const uint32_t bit = 1u << i;
    double u, w;
    int64_t horizon;
    if (!(s->est_axes & bit)) {
        *estimate = 0.0;
        return s->integral[i]; /* held (taken over by rectify_resume) until data arrives */
    }
    /* Extrapolate to when the command takes effect, but not past staleness. */
    horizon = time_diff(time_add(utime, cfg->actuator_delay_us), s->est_utime[i]);
    horizon = horizon < 0 ? 0 : horizon;
    if (horizon > time_add(cfg->stale_timeout_us, cfg->actuator_delay_us)) {
        horizon = time_add(cfg->stale_timeout_us, cfg->actuator_delay_us);
    }
    u = s->est_value[i] + s->est_rate[i] * (double)horizon * 1e-6;
    *estimate = u;
    if (s->blend_axes & bit) {
        const int64_t blend_start = s->blend[i].pending ? utime : s->blend[i].start_utime;
        w = fade_scale((double)time_diff(utime, blend_start) / (double)cfg->ramp_out_duration_us);
        u = w * s->integral[i] + (1.0 - w) * u;
        if (w <= 0.0) {
            *blend_done |= bit;
        }
    }
    return u;
}

/* Commit: what the sensor will see of this step, into the history (with the
 * joints in effect, for SEAM_MODEL). */
void rectify_predict_commit(rectify_impl *s, const rectify_step_input *in, const double *jacobian, int fault,
                            const rectify_step_output *o, const double *u_now);
/* SEAM_MODEL: the joints in effect at time t, interpolated in the history;
 * 0 if t is outside it. */
int rectify_history_joints_at(const rectify_impl *s, int64_t t, double *q);

/* ------------------------------------------------------ SEAM_MODEL (seam.c) */

/* What the seam model says at one step, before the commit. */
typedef struct rectify_seam_now {
    double position[3], rotation[9]; /* programmed measurement frame, base frame */
    double tangent[3];
    double path_s;              /* the programmed point's path distance */
    double seam[3];             /* the model there */
    double plate[3];            /* and the plate's direction across the seam there (rx modelled) */
    double direction[3];        /* d(seam)/d(path distance) there, base frame (0: the fit has no slope) */
    double c[RECTIFY_TASK_DIM]; /* the correction it asks for, measurement frame */
    uint32_t flags;
    int have_pose, have_tangent;
    int usable;  /* c holds the model's correction */
    int covered; /* the model reaches the tool (fresh for the state machine) */
} rectify_seam_now;

/* An accepted sample's linear axes and rx, `used`, into the model. */
void rectify_seam_intake(rectify_impl *s, const rectify_measurement *m, uint32_t used);
/* The model at this step (no state written); *fault: forward kinematics failed. */
void rectify_seam_locate(const rectify_impl *s, const rectify_step_input *in, rectify_seam_now *now, int *fault);
/* Commit the step's path state, the model's hand-over to and from the held
 * correction, and what the command missed of c (o->tool_position: FK of the
 * command, valid if have_tool). */
void rectify_seam_commit(rectify_impl *s, const rectify_step_input *in, const rectify_seam_now *now,
                         const double *u_now, const rectify_step_output *o, const double *tool_rotation, int have_tool);
/* The age the state machine uses: since the model last reached the tool, or
 * the sensor's (whichever is younger). */
int64_t rectify_seam_state_age(const rectify_impl *s, int64_t utime, const rectify_seam_now *now,
                               int64_t sensor_age_us);

/* --------------------------------------------------------------- fades (fade.c) */

/* The fades and the state they imply at one step, before the commit. */
typedef struct rectify_fades_now {
    double scale_loss, scale_disable, scale_resume;
    int64_t utime, disable_start, resume_start; /* (a pending blend starts at utime) */
    int64_t age_us;
    rectify_state state;
} rectify_fades_now;

/* state_age_us: the age the state machine runs on (the sensor's, or
 * SEAM_MODEL's rectify_seam_state_age); f->age_us is the sensor's. */
void rectify_fades_evaluate(const rectify_impl *s, int64_t utime, int64_t state_age_us, rectify_fades_now *f);
void rectify_fades_commit(rectify_impl *s, const rectify_fades_now *f);
/* Fold a scale in effect on the correction into the integral (0: start afresh). */
void rectify_absorb_scale(rectify_impl *s, double scale);
/* Fresh data on `used`: the loss fade and the resume fade of those axes end. */
void rectify_fades_fresh_data(rectify_impl *s, uint32_t used);
/* The same, without the call when no fade is under way (loss.scale is 1 then). */
static inline void fades_fresh_data(rectify_impl *s, uint32_t used)
{
    if (s->loss.scale < 1.0 || (s->resume_axes & used) != 0u) {
        rectify_fades_fresh_data(s, used);
    }
}
void rectify_fades_set_enabled(rectify_impl *s, int enabled);
void rectify_fades_start_resume(rectify_impl *s, uint32_t axes);
void rectify_fades_start_blend(rectify_impl *s, int i);

/* ------------------------------------------------------------ limits (limits.c) */

uint32_t rectify_limit_joints(const rectify_impl *s, const double *programmed, double dt_s, double *dq,
                              double *commanded, double *correction, uint32_t *clipped_joints);
int rectify_within_takeover(const rectify_config *cfg, const double *jacobian, const double *programmed,
                            const double *measured);
/* The forward kinematics at joints q that the per-step bound took last and
 * found within the bounds (valid), so the step need not take it again when
 * q is its command. */
typedef struct rectify_fk_pose {
    int valid;
    double q[RECTIFY_MAX_JOINTS];
    double position[3];
    double rotation[9];
} rectify_fk_pose;

/* row_norm2: |J_lin|_F^2, |J_ang|_F^2 of `jacobian` (rectify_dls_result), or NULL (or -1) if not known */
void rectify_limit_command_step(const rectify_config *cfg, const double *from, const double *jacobian,
                                const double *row_norm2, const double *jacobian_at, const double *programmed,
                                rectify_step_output *o, rectify_fk_pose *pose);
uint32_t rectify_limit_task_change(const rectify_impl *s, double dt_s, double *c);

/* ----------------------------------------------------------- config (config.c) */

rectify_error rectify_validate_gains(const double *kp, const double *ki, int64_t sensor_period_us,
                                     rectify_config_error *detail);

#ifdef __cplusplus
}
#endif

#endif /* RECTIFY_INTERNAL_H */

/*
 * librectify: seam-tracking trajectory rectification (C99).
 *
 * Maps a task-space seam error x_E, reported by a sensor at ~25 Hz, into a
 * joint correction at the servo rate (~250 Hz):
 *
 *     c   = kp * x_E + ki * integral(x_E dt)        (task space, per axis)
 *     dq  = J+(q) * c                                 (damped least squares)
 *     q_C = q + dq                                    (commanded joints)
 *
 * Memory: nothing in this library allocates. All state lives in a
 * caller-owned rectify_controller; there is no global state, so separate
 * controllers may be used from separate threads. One controller must not be
 * used from two threads at once.
 *
 * Work per call is bounded and independent of the data (at most two
 * LDL^T factorisations of a matrix of size <= 6 and three kinematics
 * callbacks per step: the Jacobian, a second Jacobian only when the command
 * in effect is not where the step's Jacobian was taken (jacobian_point) and
 * the per-step bound holds back a move from there or the move comes near
 * it, and the optional forward kinematics, which also measures a step that
 * comes within 1 % of the frame bounds with what first order may miss (and
 * every moving step on a kinematics fault), at most five more calls and one or two in practice (the
 * last one is then also the command's pose, not taken again); in
 * PREDICTIVE mode a measurement also
 * scans at most RECTIFY_HISTORY_LEN history entries. RECTIFY_MODE_SEAM_MODEL
 * adds one forward kinematics of the programmed joints and a fit over at
 * most RECTIFY_SEAM_POINTS points per step, and one forward kinematics per
 * measurement).
 *
 * Motion safety: whatever the inputs, the elapsed time, a rectify_resume or
 * a fault, the command of an OK step moves at most the configured per-step
 * bound from the command last in effect (max_step_rad per joint, and
 * max_step_linear_m / max_step_angular_rad for the measurement frame's
 * origin and rotation: through the Jacobian, and also by the forward
 * kinematics when it is given, so that the true move is within them, for a
 * serial chain of revolute or prismatic joints; to first order only without
 * it, where a step at the bound may come out a few 1e-4 of it longer, or a
 * few % for large joint steps that mostly turn the frame): the last OK
 * command, the
 * joints taken over by rectify_resume, or the measured joints given with the
 * first step. A step later than max_servo_gap_us after the previous one is a
 * servo gap: it holds the last command (RECTIFY_STATE_SERVO_GAP), and the
 * steps after it move on from there at the normal rates. A robot whose
 * joints are further from the program than the takeover bound is not taken
 * over (RECTIFY_E_RESUME_BOUND, RECTIFY_E_STEP_TAKEOVER). Every output of an
 * OK step is finite. Setting a bound to INFINITY (or max_servo_gap_us to
 * INT64_MAX) switches that guarantee off. The bound is against the command
 * in effect, not against where the robot is: if the robot stops following
 * (its commands lost on the way), the caller must see it and take the robot
 * over again, with a fresh controller and rectify_resume from the measured
 * joints.
 *
 * Units: SI everywhere (m, rad, s). Timestamps are int64 microseconds
 * ("utime", as LCM uses), all on one clock shared by the sensor capture
 * stamps and the servo step calls. The library never reads a clock.
 *
 * Frames: the "measurement frame" is whatever frame the sensor reports x_E
 * in (for a tool-mounted seam sensor, the sensor/tool frame). The Jacobian
 * callback must return the Jacobian expressed in that same frame. Task
 * vectors are ordered (x, y, z, rx, ry, rz): linear (m) first, angular (rad,
 * small-angle rotation vector) last.
 *
 * Sign of x_E: x_E = x_R - x_M, where the seam is minus where the tool is,
 * in the measurement frame. A seam 1 mm to the tool's +y is x_E[1] = +0.001,
 * and the tool must move +y to reach it: the correction c moves the tool by
 * +c (q_C = q + J+ c), so with the paper's gains (kp > -1, ki > 0) c grows
 * towards the deviation and x_E towards zero. The angular part is the small
 * rotation vector that turns the tool's frame onto the seam's. A sensor that
 * reports tool minus seam must negate before rectify_submit_measurement.
 */
#ifndef RECTIFY_RECTIFY_H
#define RECTIFY_RECTIFY_H

#include <stdint.h>

#include "rectify/rectify_export.h"
#include "rectify/version.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Maximum joint count a controller can be configured for. */
#define RECTIFY_MAX_JOINTS 12
/** Task-space dimension: x, y, z, rx, ry, rz. */
#define RECTIFY_TASK_DIM 6
/** Steps of applied-correction history PREDICTIVE keeps (1.02 s at 250 Hz):
 *  a capture older than that is matched with the oldest entry. */
#define RECTIFY_HISTORY_LEN 256

/** Largest proportional gain rectify_init and rectify_set_gains accept. */
#define RECTIFY_KP_MAX 10.0

/** Task-axis bits for masks (valid masks, configured axes, limit reports). */
#define RECTIFY_AXIS_X   0x01u
#define RECTIFY_AXIS_Y   0x02u
#define RECTIFY_AXIS_Z   0x04u
#define RECTIFY_AXIS_RX  0x08u
#define RECTIFY_AXIS_RY  0x10u
#define RECTIFY_AXIS_RZ  0x20u
#define RECTIFY_AXES_ALL 0x3Fu

/**
 * Result of an API call. Every non-OK code leaves the controller's state
 * exactly as it was before the call, but for the counters and, for a sample
 * rejected as a duplicate, out of order or jumped, the note of it that lets
 * the next sample re-synchronise the stream (rectify_submit_measurement).
 */
typedef enum rectify_error {
    RECTIFY_OK = 0, /**< Success. */
    /* --- calling the API (any function) --- */
    RECTIFY_E_NULL_ARGUMENT = 1,   /**< A required pointer argument was NULL. */
    RECTIFY_E_NOT_INITIALISED = 2, /**< Controller was not set up by rectify_init. */
    /* --- configuration (rectify_init, rectify_config_check, rectify_set_gains).
     *     rectify_config_check names the field and the axis or joint index. --- */
    RECTIFY_E_CONFIG_JOINT_COUNT = 3,     /**< n_joints outside 1..RECTIFY_MAX_JOINTS. */
    RECTIFY_E_CONFIG_MODE = 4,            /**< Unknown mode, proportional mode or output. */
    RECTIFY_E_CONFIG_AXES = 5,            /**< task_axes empty or has bits beyond RECTIFY_AXES_ALL. */
    RECTIFY_E_CONFIG_GAIN = 6,            /**< A gain is not finite, kp outside (-1, RECTIFY_KP_MAX], or ki
                                                outside [0, 2 / sensor period] (2 per sample: unstable). */
    RECTIFY_E_CONFIG_DAMPING = 7,         /**< Damping threshold/maximum non-finite or negative. */
    RECTIFY_E_CONFIG_TASK_LIMIT = 8,      /**< A task envelope or task rate is NaN or not positive. */
    RECTIFY_E_CONFIG_JOINT_BOUND = 9,     /**< A joint correction bound is NaN or not positive. */
    RECTIFY_E_CONFIG_JOINT_RATE = 10,     /**< A joint correction rate is NaN or not positive. */
    RECTIFY_E_CONFIG_JOINT_LIMITS = 11,   /**< A joint position limit is NaN or lower > upper. */
    RECTIFY_E_CONFIG_PLAUSIBILITY = 12,   /**< A plausibility bound is NaN or not positive. */
    RECTIFY_E_CONFIG_TIMING = 13,         /**< A period or timeout is not positive or out of order. */
    RECTIFY_E_CONFIG_MOTION_BOUND = 14,   /**< A per-step bound or takeover bound is NaN or not positive,
                                             or max_servo_gap_us is below the servo period. */
    RECTIFY_E_CONFIG_FAULT_POLICY = 15,   /**< Unknown kinematics-fault policy. */
    RECTIFY_E_CONFIG_JACOBIAN_POINT = 16, /**< Unknown Jacobian evaluation point. */
    RECTIFY_E_CONFIG_KINEMATICS = 17,     /**< No Jacobian callback given (RECTIFY_OUTPUT_JOINTS). */
    RECTIFY_E_CONFIG_PREDICT = 18,        /**< PREDICTIVE or SEAM_MODEL: alpha not in (0, 1], beta not in
                                               [0, 4 - 2 alpha), actuator delay negative or beyond the stale
                                               timeout, or a seam_* parameter out of its range. */
    /* --- measurements (rectify_submit_measurement) --- */
    RECTIFY_E_MEAS_MASK = 19,         /**< valid_mask (or a resume's axes) has bits beyond RECTIFY_AXES_ALL. */
    RECTIFY_E_MEAS_NONFINITE = 20,    /**< A valid axis holds NaN or Inf. */
    RECTIFY_E_MEAS_IMPLAUSIBLE = 21,  /**< A valid axis exceeds the plausibility bound. */
    RECTIFY_E_MEAS_DUPLICATE = 22,    /**< Same sequence number or capture time as the last accepted. */
    RECTIFY_E_MEAS_OUT_OF_ORDER = 23, /**< Older sequence number or capture time than the last accepted. */
    RECTIFY_E_MEAS_SEQ_JUMP = 24,     /**< The sequence number jumped further ahead than the capture time
                                           allows; two consecutive consistent samples re-synchronise. */
    RECTIFY_E_MEAS_FUTURE = 25,       /**< Capture time too far after the last servo step. */
    /* --- servo step (rectify_step) --- */
    RECTIFY_E_STEP_NONFINITE = 26, /**< Programmed or measured joints (or a resume's inputs) hold NaN or Inf. */
    RECTIFY_E_STEP_TIME = 27,      /**< Step time not after the previous step. */
    RECTIFY_E_STEP_TAKEOVER = 28,  /**< First step: the measured joints are beyond the takeover bound
                                        from the programmed (or outside the joint limits). */
    RECTIFY_E_STEP_OVERFLOW = 29,  /**< The step's result would not be finite (inputs of absurd size). */
    /* --- taking over a running robot (rectify_resume, rectify_resume_task) --- */
    RECTIFY_E_RESUME_AFTER_START = 30, /**< A resume called after the first step. */
    RECTIFY_E_RESUME_KINEMATICS = 31,  /**< The Jacobian callback failed during rectify_resume. */
    RECTIFY_E_RESUME_BOUND = 32,       /**< The joints (or task correction) to take over are beyond the
                                            takeover bound from the programmed (or outside the joint limits). */
    /* --- the call does not fit the configured output mode --- */
    RECTIFY_E_OUTPUT_MODE = 33, /**< rectify_resume on a RECTIFY_OUTPUT_TASK controller, or
                                     rectify_resume_task on a RECTIFY_OUTPUT_JOINTS one. */
    RECTIFY_E_COUNT_            /**< One past the largest code (not a code); sizes per-code arrays. */
} rectify_error;

/** What a code is about: the groups of rectify_error above, in order. */
typedef enum rectify_error_group {
    RECTIFY_GROUP_API = 0,     /**< RECTIFY_OK, NULL argument, not initialised. */
    RECTIFY_GROUP_CONFIG,      /**< RECTIFY_E_CONFIG_*. */
    RECTIFY_GROUP_MEASUREMENT, /**< RECTIFY_E_MEAS_*. */
    RECTIFY_GROUP_STEP,        /**< RECTIFY_E_STEP_*. */
    RECTIFY_GROUP_RESUME,      /**< RECTIFY_E_RESUME_*. */
    RECTIFY_GROUP_OUTPUT_MODE, /**< RECTIFY_E_OUTPUT_MODE. */
    RECTIFY_GROUP_UNKNOWN      /**< Not a code. */
} rectify_error_group;

/** What the controller is doing, reported by every step. */
typedef enum rectify_state {
    RECTIFY_STATE_WAITING = 0,      /**< Enabled, no measurement yet: command = programmed. */
    RECTIFY_STATE_TRACKING,         /**< Fresh measurements drive the correction. */
    RECTIFY_STATE_STALE,            /**< Sensor silent past stale_timeout: integral frozen, correction held. */
    RECTIFY_STATE_RAMP_OUT,         /**< Sensor silent past ramp_out_after (or disabled): correction fading out. */
    RECTIFY_STATE_LOST,             /**< Correction faded out completely after sensor loss; waits for data. */
    RECTIFY_STATE_DISABLED,         /**< Disabled and faded out: command = programmed. */
    RECTIFY_STATE_KINEMATICS_FAULT, /**< Jacobian callback failed: last good correction/command held. */
    RECTIFY_STATE_SERVO_GAP,        /**< This step came more than max_servo_gap_us after the previous
                                         one: the last command is held; later steps move on from it
                                         at the normal rates. */
    RECTIFY_STATE_COUNT_            /**< Number of states (not a state). */
} rectify_state;

/** Limit flags: which limits shaped this step's command (bit set = active). */
#define RECTIFY_LIMIT_TASK_ENVELOPE  0x01u /**< A task axis hit its envelope (anti-windup engaged). */
#define RECTIFY_LIMIT_JOINT_BOUND    0x02u /**< |dq| bound scaled the correction. */
#define RECTIFY_LIMIT_JOINT_RATE     0x04u /**< Correction rate limit scaled this step's change. */
#define RECTIFY_LIMIT_JOINT_POSITION 0x08u /**< A commanded joint was clipped to its position limit. */
#define RECTIFY_LIMIT_DAMPING        0x10u /**< Near a singularity: damping was applied. */
#define RECTIFY_LIMIT_COMMAND_STEP   0x20u /**< The per-step motion bound shortened this step's move. */

typedef enum rectify_mode {
    RECTIFY_MODE_PI = 0, /**< The paper's PI law, exactly. */
    /**
     * Delay-compensated prediction (docs/method.md section 8). Each sample is
     * turned into the seam deviation at its capture instant, d = x_E + a,
     * where a is the task correction in effect then: J * (measured -
     * programmed) from the step inputs (has_measured), or else the
     * commanded correction shifted by actuator_delay_us. An alpha-beta
     * filter tracks d and its rate; each step commands the estimate
     * extrapolated to utime + actuator_delay_us. The estimator does not
     * feed back on itself, so no latency makes it unstable, and a ramp is
     * tracked without the r/ki lag of the PI law. The extrapolation stops
     * at capture + stale_timeout_us (a silent sensor does not drive the
     * tool on along a slope). The rate is updated over at least one
     * nominal sensor period (close captures do not blow it up). Gains kp,
     * ki and `proportional` are not used. A new or re-started estimate,
     * fresh data after a ramp-out and enabling blend from the correction in
     * effect over ramp_out_duration_us: without a jump, and with a
     * continuous slope when it starts from a held value.
     */
    RECTIFY_MODE_PREDICTIVE = 1,
    /**
     * A seam model in the robot's base frame, indexed by distance along the
     * path (docs/method.md section 13). Each accepted sample's linear axes
     * become a seam point: the measurement frame's pose at capture time
     * (forward kinematics of the joints then in effect: the measured joints
     * of the step inputs, or the commands shifted by actuator_delay_us)
     * applied to seam_sensor_point_m + x_E. Its path distance is its
     * projection on the programmed path (the line through the last step's
     * programmed tool point along the path's direction). The points are
     * kept in order of path distance, up to RECTIFY_SEAM_POINTS of them,
     * samples closer than seam_point_spacing_m merged into one. Each step
     * commands, on the linear axes, the part across the path of (seam model
     * at the programmed point's own path distance) - (programmed tool
     * point): a weighted least-squares quadratic (position, slope,
     * curvature) over the points within seam_fit_length_m of that distance,
     * interpolating where the sensor has passed and extrapolating (up to
     * seam_extrapolation_max_m) where it has not; extrapolated, a line
     * unless the curvature stands out of the points' scatter by three
     * standard errors. Being indexed by distance,
     * not time, a delay between command and motion needs no compensation. A
     * look-ahead sensor so corrects the tool where the tool is, to the
     * seam's end; a sensor at the tool (the paper's) is the same model
     * extrapolated over the distance the loop delay covers. Like PREDICTIVE
     * it does not feed back on itself. step_output.seam_flags reports
     * extrapolation, the bound, a gap, a model that does not reach back to
     * the tool, and samples that could not be placed or points the buffer
     * had to drop (RECTIFY_SEAM_*). The state machine's age is the time
     * since the model last covered the tool (not since the last sample):
     * tracking goes on, on the points already seen, after the sensor has
     * left the seam. A new model blends in from the correction in effect
     * over ramp_out_duration_us. Once a sample of the model has a valid rx,
     * each point also carries the plate's direction across the seam, the
     * measurement frame's (0, cos rx, sin rx) at capture in the base frame,
     * fitted like the point; rx commands the roll about the measurement
     * frame's x that turns its y onto that direction at the tool (a sample
     * without a valid rx repeats the last point's direction; one with rx and
     * no linear axis cannot be placed). ry and rz use PREDICTIVE's
     * estimator (predict_alpha, predict_beta), unless seam_direction_axes
     * sets them from the fitted seam direction. What q + J+ c misses of c at
     * second order on the modelled axes (linear, rx, the direction axes) is
     * fed back from the forward kinematics of the command. Needs the forward_kinematics
     * callback (a failure at a step is a kinematics fault) and
     * RECTIFY_OUTPUT_JOINTS. The path distance is in->path_distance_m when
     * has_path_distance is set, else the arc length of the programmed tool
     * point since the first step.
     */
    RECTIFY_MODE_SEAM_MODEL = 2
} rectify_mode;

/** Seam points RECTIFY_MODE_SEAM_MODEL keeps (at seam_point_spacing_m 0.1 mm
 *  at least 51 mm of path; one point per sample at 25 Hz above 2.5 mm/s). */
#define RECTIFY_SEAM_POINTS 512

/** step_output.seam_flags (RECTIFY_MODE_SEAM_MODEL). */
#define RECTIFY_SEAM_EXTRAPOLATED 0x01u /**< The tool is ahead of (or behind) every stored point. */
#define RECTIFY_SEAM_BEYOND_BOUND                                                                                      \
    0x02u /**< ... by more than seam_extrapolation_max_m: the model is                                                 \
               evaluated at the bound and is not fresh (the state                                                      \
               machine ages: STALE, RAMP_OUT, LOST). */
#define RECTIFY_SEAM_UNDERFLOW                                                                                         \
    0x04u /**< No point yet, or the tool is behind the oldest point by                                                 \
               more than the bound: the correction in effect is held. */
#define RECTIFY_SEAM_OVERFLOW                                                                                          \
    0x08u /**< Since the last step the buffer dropped a point the tool                                                 \
               had not yet passed: too short for this look-ahead at this                                               \
               speed and spacing. */
#define RECTIFY_SEAM_GAP                                                                                               \
    0x10u /**< The points either side of the tool are further apart than                                               \
               seam_gap_m (the sensor saw no seam there). */
#define RECTIFY_SEAM_UNPLACED                                                                                          \
    0x20u /**< Since the last step a sample could not be placed: no path                                               \
               direction yet, capture outside the history, forward                                                     \
               kinematics failed, or behind the model (path reversed). */

/**
 * How the proportional term acts between sensor samples. The sensor reports
 * x_E at ~25 Hz while the correction is commanded at ~250 Hz.
 */
typedef enum rectify_proportional {
    /** kp * x_E of the latest sample stays in the correction until the next
     *  sample: the continuous PI law of Theorem 1, tau = (1 + kp) / ki. */
    RECTIFY_PROPORTIONAL_HOLD = 0,
    /** kp * x_E acts only on the first step after a sample arrives, as if
     *  x_E were a train of samples that is zero between arrivals (whose
     *  integral is then the sum of samples: the paper's per-sample ki).
     *  Through a first-order actuator lag its effect is about kp * servo
     *  period / lag, so kp barely matters. The README infers this for the
     *  paper's rig, where kp in [-0.2, 0.2] changed nothing and kp = -0.2
     *  stayed stable at ki = 0.4.
     *  Only the integral is held between samples, so gain changes, fades
     *  and resume act on it alone; a pulse still due when kp changes uses
     *  the new kp; a kinematics fault holds the last correction without a
     *  pulse, and drops a pulse due on a faulted step. For reproducing the
     *  paper; HOLD is Theorem 1's law. */
    RECTIFY_PROPORTIONAL_PULSE = 1
} rectify_proportional;

/** What the step hands the robot. */
typedef enum rectify_output {
    /** Corrected joints q_C = q + J+ c (the paper's method; needs the Jacobian callback). */
    RECTIFY_OUTPUT_JOINTS = 0,
    /**
     * The task-space correction c alone, for a robot that does its own
     * inverse kinematics and takes a Cartesian offset (as ABB EGM path
     * correction and KUKA RSI do): the robot adds out.task_correction to its
     * programmed pose, in the measurement frame. No Jacobian callback is
     * needed (one given is not called); out.commanded is the programmed
     * joints and out.correction zero. The same law, envelope, sensor-loss
     * states, fades, gain changes and status as the joint output; the rate
     * limit is task_rate per axis, and the per-step motion bound
     * (max_step_linear_m, max_step_angular_rad) bounds the change of c from
     * one step to the next (the program's own motion is the robot's).
     * PREDICTIVE takes the correction in effect from the commanded c shifted
     * by actuator_delay_us (in->measured is not used). A robot holding an
     * offset is taken over with rectify_resume_task.
     */
    RECTIFY_OUTPUT_TASK = 1
} rectify_output;

/** What to command when the Jacobian callback fails. */
typedef enum rectify_fault_policy {
    RECTIFY_FAULT_HOLD_CORRECTION = 0, /**< q_C = q + the correction last in effect (the path goes on). */
    RECTIFY_FAULT_HOLD_COMMAND = 1     /**< q_C = last good q_C (the arm stops; on recovery the
                                            command returns to the program, which moved on
                                            meanwhile, at the joint correction rate limit, from
                                            within the joint correction bound). */
} rectify_fault_policy;

/** Where the Jacobian is evaluated. */
typedef enum rectify_jacobian_point {
    RECTIFY_JACOBIAN_AT_PROGRAMMED = 0, /**< J(q): the paper. */
    RECTIFY_JACOBIAN_AT_COMMANDED = 1   /**< J(q + previous dq): closer to the real pose. */
} rectify_jacobian_point;

/**
 * Jacobian callback. Called from rectify_step (and rectify_resume), on the
 * caller's thread, once per call, in every state (a step calls it a second
 * time, at the command in effect, while the per-step bound holds back a
 * command far from where the first was taken). It must fill `jacobian`, a 6 x n matrix stored column-major
 * (element (row r, joint j) at jacobian[j*6 + r]), linear rows (m/rad) first,
 * angular rows (rad/rad) last, expressed in the measurement frame, evaluated
 * at joints `q` (n values, rad). Return 0 on success, any other value on
 * failure; on failure the contents of `jacobian` are ignored and the step
 * reports RECTIFY_STATE_KINEMATICS_FAULT. It must not call back into the
 * same controller.
 */
typedef int (*rectify_jacobian_fn)(void *user, const double *q, int n, double *jacobian);

/**
 * Forward-kinematics callback (optional but for RECTIFY_MODE_SEAM_MODEL,
 * which needs it): fill `position` (3, m) and `rotation` (3x3 row-major) of
 * the measurement frame in the robot base frame at joints `q`. Return 0 on
 * success. Given, it also gives out.tool_position and measures the true move
 * of a step near the per-step bound. The step may call it several times;
 * the same `q` must give the same pose within a step.
 */
typedef int (*rectify_fk_fn)(void *user, const double *q, int n, double position[3], double rotation[9]);

/**
 * Configuration. Fill with rectify_config_default(), change what you need,
 * then pass to rectify_init(), which validates it once. Per-axis arrays are
 * ordered x, y, z, rx, ry, rz; per-joint arrays hold n_joints entries.
 */
typedef struct rectify_config {
    int n_joints;                      /**< 1..RECTIFY_MAX_JOINTS. */
    rectify_mode mode;                 /**< RECTIFY_MODE_PI. */
    rectify_proportional proportional; /**< RECTIFY_PROPORTIONAL_HOLD (default). */
    rectify_output output;             /**< RECTIFY_OUTPUT_JOINTS (default) or _TASK. */
    /** PREDICTIVE: alpha-beta filter gains per sample (smaller: smoother,
     *  slower). Default 0.1 and 0.00263 (half the Benedict-Bordner beta);
     *  in the simulated paper cell they cut the true error of its best PI
     *  gains by 37-45 %. */
    double predict_alpha;
    double predict_beta;
    /** PREDICTIVE: from a step to its command taking effect at the tool, us
     *  (servo lag; the horizon the estimate is extrapolated beyond utime). */
    int64_t actuator_delay_us;
    /** SEAM_MODEL: the point, in the measurement frame, the sensor's x_E is
     *  measured from (a look-ahead sensor: (look-ahead, 0, 0) if x is the
     *  direction of travel); unmeasured linear axes of x_E count as 0. m. */
    double seam_sensor_point_m[3];
    /** SEAM_MODEL: the fit uses the points within this path distance of where
     *  it is evaluated (the bandwidth: a longer one smooths more noise and
     *  follows less of the seam's waviness). Default 0.01 m, for a sensor
     *  ahead of the tool; with the sensor at the tool the model is
     *  extrapolated over the loop delay, and about 0.03 m does better. */
    double seam_fit_length_m;
    /** SEAM_MODEL: samples closer than this along the path merge into one
     *  point (bounds the buffer by distance, and a robot standing still).
     *  Default 1e-4 m; in (0, seam_fit_length_m). */
    double seam_point_spacing_m;
    /** SEAM_MODEL: how far ahead of the newest point (or behind the oldest)
     *  the model may be extrapolated. Default 0.005 m; >= 0. */
    double seam_extrapolation_max_m;
    /** SEAM_MODEL: points further apart than this around the tool are a gap
     *  (reported; the fit spans it). Default 0.003 m. */
    double seam_gap_m;
    /** SEAM_MODEL: RECTIFY_AXIS_RY and/or RECTIFY_AXIS_RZ, to be set from the
     *  model's fitted seam direction instead of the measurements (a line
     *  sensor cannot see them in one profile): the tool is turned by the
     *  angle, about the measurement frame's y (travel angle) or z (heading),
     *  from the programmed path's direction to the seam's at the tool. 0
     *  (default): none. Other bits: RECTIFY_E_CONFIG_PREDICT. */
    uint32_t seam_direction_axes;
    /** Task rows the inverse keeps (bit per axis). Rows outside are free;
     *  rows inside but never measured get zero correction (held). */
    uint32_t task_axes;
    double kp[RECTIFY_TASK_DIM]; /**< Proportional gain, dimensionless, in (-1, RECTIFY_KP_MAX]. */
    /** Integral gain, 1/s, in [0, 2 / sensor_period] (see rectify_ki_from_per_sample). */
    double ki[RECTIFY_TASK_DIM];
    /** Task-space correction envelope |c_i| (m or rad); INFINITY = none. */
    double task_limit[RECTIFY_TASK_DIM];
    /** RECTIFY_OUTPUT_TASK: max |dc_i/dt| per axis, m/s or rad/s; INFINITY = none.
     *  Defaults 0.05 m/s and 0.5 rad/s. */
    double task_rate[RECTIFY_TASK_DIM];
    double joint_bound_rad[RECTIFY_MAX_JOINTS];  /**< Max |dq_j|, rad; INFINITY = none. */
    double joint_rate_rad_s[RECTIFY_MAX_JOINTS]; /**< Max |d(dq_j)/dt|, rad/s; INFINITY = none. */
    double joint_lower_rad[RECTIFY_MAX_JOINTS];  /**< Commanded-joint lower limit, rad; -INFINITY = none. */
    double joint_upper_rad[RECTIFY_MAX_JOINTS];  /**< Commanded-joint upper limit, rad; INFINITY = none. */
    /** Motion safety (see the top of this file): the most the command may
     *  move in one step. Per joint, rad; default 0.005 (1.25 rad/s at 250 Hz). */
    double max_step_rad[RECTIFY_MAX_JOINTS];
    /** ... and for the measurement frame's origin, |J_linear * step| (m) and
     *  |J_angular * step| (rad); defaults 1e-4 m (0.1 mm, 25 mm/s at 250 Hz)
     *  and 1e-3 rad. The programmed path's own motion counts: keep them above
     *  the program's speed per step plus the correction's. */
    double max_step_linear_m;
    double max_step_angular_rad;
    /** Takeover bound (rectify_resume, and the first step's measured
     *  joints): |J_linear * (measured - programmed)| (m) and the angular
     *  part (rad), each joint also within joint_bound_rad and within the
     *  joint limits (to max_step_rad). Defaults 0.03 m and 0.2 rad. */
    double takeover_linear_m;
    double takeover_angular_rad;
    /** A step later than this after the previous one is a servo gap (us);
     *  default 20000 (5 servo periods of 4 ms); >= servo_period_us. */
    int64_t max_servo_gap_us;
    /** Damped least squares: no damping while manipulability >= threshold;
     *  below it lambda^2 = damping_max^2 * (1 - w/threshold)^2. */
    double manipulability_threshold;
    double damping_max;
    double plausible_linear_m;    /**< Reject |x_E| beyond this on x, y, z (m). */
    double plausible_angular_rad; /**< Reject |x_E| beyond this on rx, ry, rz (rad). */
    int64_t sensor_period_us;     /**< Nominal sensor period; first/after-gap integration interval. */
    int64_t servo_period_us;      /**< Nominal servo period; rate limit on the first step. */
    int64_t stale_timeout_us;     /**< Sensor age beyond which the integral freezes and c is held. */
    int64_t ramp_out_after_us;    /**< Sensor age beyond which c ramps out (>= stale_timeout_us). */
    int64_t ramp_out_duration_us; /**< Duration of the smooth ramp-out (and of disable). */
    int64_t future_tolerance_us;  /**< Accept capture times up to this far after the last step. */
    rectify_fault_policy fault_policy;
    rectify_jacobian_point jacobian_point;
    rectify_jacobian_fn jacobian;     /**< Required. */
    rectify_fk_fn forward_kinematics; /**< Optional (NULL); SEAM_MODEL needs it. */
    void *user;                       /**< Passed to both callbacks. */
} rectify_config;

/** One sensor sample. Axes outside valid_mask are ignored (may hold anything). */
typedef struct rectify_measurement {
    int64_t capture_utime;            /**< When the sensor captured the profile, us. */
    uint32_t seq;                     /**< Sensor sequence number (wraps; compared modulo 2^32). */
    uint32_t valid_mask;              /**< Bit per axis that this sample measured. */
    double x_error[RECTIFY_TASK_DIM]; /**< x_E = x_R - x_M in the measurement frame, m / rad. */
} rectify_measurement;

/** Servo-rate input. */
typedef struct rectify_step_input {
    int64_t utime;                         /**< Time this command takes effect, us. */
    double programmed[RECTIFY_MAX_JOINTS]; /**< Programmed joints q, rad. */
    double measured[RECTIFY_MAX_JOINTS];   /**< Measured joints, rad (used only if has_measured). */
    int has_measured;
    /** SEAM_MODEL: the tool's distance along the taught path, m (used, and
     *  checked finite, only in that mode and if has_path_distance; program
     *  playback knows it). Without it the arc length of the programmed tool
     *  point is used. */
    double path_distance_m;
    int has_path_distance;
} rectify_step_input;

/** Servo-rate output; every value is finite whenever a step returns RECTIFY_OK. */
typedef struct rectify_step_output {
    double commanded[RECTIFY_MAX_JOINTS];     /**< q_C = q + dq, rad. */
    double correction[RECTIFY_MAX_JOINTS];    /**< q_C - q, rad (dq after the position clip). */
    double task_correction[RECTIFY_TASK_DIM]; /**< c after the envelope, measurement frame. */
    double x_error[RECTIFY_TASK_DIM];         /**< Latest accepted x_E per axis. */
    double integral[RECTIFY_TASK_DIM];        /**< PI: ki*int(x_E dt). PREDICTIVE: the correction it blends from. */
    double estimate[RECTIFY_TASK_DIM];        /**< PREDICTIVE: seam deviation predicted for utime + delay (0 in PI). */
    double manipulability;                    /**< sqrt(det(J J^T)) of the kept rows (or J^T J if n < rows). */
    double damping;                           /**< lambda used this step (0 away from singularities). */
    double tool_position[3];                  /**< FK of commanded joints, base frame, m (0 without FK). */
    int64_t sensor_age_us;                    /**< utime - last accepted capture (-1 before any). */
    rectify_state state;
    uint32_t limits;                  /**< RECTIFY_LIMIT_* flags active this step. */
    uint32_t task_limited_axes;       /**< Axes at their envelope. */
    uint32_t position_limited_joints; /**< Joint bits clipped to position limits. */
    /* SEAM_MODEL (0 in the other modes): */
    double path_distance_m;  /**< The tool's path distance this step, m. */
    double seam_position[3]; /**< The seam model where the tool will be, base frame, m (0 without). */
    uint32_t seam_flags;     /**< RECTIFY_SEAM_* this step. */
} rectify_step_output;

/** Counters since init, by outcome. */
typedef struct rectify_stats {
    uint32_t measurements_accepted;
    uint32_t measurements_empty;         /**< Accepted frames with no valid axis (sensor said invalid). */
    uint32_t rejected[RECTIFY_E_COUNT_]; /**< Rejections per error code (measurement and step). */
    uint32_t steps;
    uint32_t kinematics_faults;
    uint32_t servo_gaps;           /**< Steps held as servo gaps (RECTIFY_STATE_SERVO_GAP). */
    uint32_t command_step_limited; /**< OK steps the per-step motion bound shortened. */
    uint32_t seq_resyncs;          /**< Sensor streams re-synchronised after a jump. */
    uint32_t seam_points;          /**< SEAM_MODEL: points stored (merged samples not counted). */
    uint32_t seam_overflows;       /**< SEAM_MODEL: points dropped before the tool passed them. */
    uint32_t seam_unplaced;        /**< SEAM_MODEL: samples that could not be placed in the model. */
} rectify_stats;

/** Bytes of storage a controller takes (its state, with room to grow). */
#define RECTIFY_CONTROLLER_SIZE 81920

/**
 * Controller. The caller owns the storage (the library allocates nothing):
 * declare one, or place it wherever suits (aligned as a rectify_controller:
 * not in a packed struct, nor at an arbitrary offset of a byte buffer), and
 * set it up with rectify_init.
 * Its contents are private to the library; read what a caller needs with
 * rectify_get_config(), rectify_is_enabled(), rectify_has_command(),
 * rectify_get_last_output(), rectify_get_integral() and rectify_get_stats().
 * A controller may be copied as a whole (memcpy or assignment): the copy is
 * an independent controller in the same state.
 */
typedef struct rectify_controller {
    union {
        unsigned char bytes[RECTIFY_CONTROLLER_SIZE];
        double align_double;
        int64_t align_int64;
        void *align_pointer;
        void (*align_function)(void);
    } opaque_; /**< Private. */
} rectify_controller;

/** Which field of a configuration is wrong (rectify_config_check). */
typedef struct rectify_config_error {
    rectify_error status; /**< RECTIFY_OK or the first error, as rectify_init returns it. */
    const char *field;    /**< Name of the rectify_config field, e.g. "joint_lower_rad" (NULL if OK). */
    int index;            /**< Axis (0..5, x..rz) or joint index into that field's array, or -1. */
} rectify_config_error;

/** Fill `cfg` with the paper's defaults for `n_joints` joints (no callback set). */
RECTIFY_EXPORT void rectify_config_default(rectify_config *cfg, int n_joints);

/**
 * Validate `cfg` as rectify_init does: the first error in the order of
 * docs/reference.md's table (RECTIFY_OK if none). If `detail` is not NULL it
 * receives that code, the name of the field at fault and, for a per-axis or
 * per-joint array, the index of the entry (else -1).
 */
RECTIFY_EXPORT rectify_error rectify_config_check(const rectify_config *cfg, rectify_config_error *detail);

/** Validate `cfg` and reset `ctl` to the WAITING state, enabled (on an error
 *  `ctl` is untouched; rectify_config_check says which field is wrong). */
RECTIFY_EXPORT rectify_error rectify_init(rectify_controller *ctl, const rectify_config *cfg);

/**
 * Offer one sensor sample. Accepted samples update the error and the
 * integral over the real interval since the previous sample (PI), or the
 * seam-deviation estimate (PREDICTIVE). Rejected
 * samples leave the state untouched and are counted per reason.
 *
 * Order: capture times must increase, and the sequence number must advance
 * by at least one and by no more than the capture time allows (16 + 4 per
 * sensor_period_us elapsed: dropouts are fine, a jump is
 * RECTIFY_E_MEAS_SEQ_JUMP). So that one bad sample cannot end the stream
 * (a jumped number, a restarted sensor, a clock stepped back would make every
 * later sample look old), a sample rejected for its order is remembered, and
 * the next sample that continues it in order is accepted and becomes the
 * stream (stats.seq_resyncs counts this). A forger interleaving its own
 * numbering with a live sensor never wins: each live sample continues the
 * stream first. But one whose numbers run just ahead of the live sensor's
 * would be taken for it: pass one sensor's samples only (rectify-controller
 * follows one seam_offset_t.sensor_id).
 */
RECTIFY_EXPORT rectify_error rectify_submit_measurement(rectify_controller *ctl, const rectify_measurement *m);

/**
 * One servo cycle: compute the correction and the commanded joints. On any
 * error the state is untouched and `out` receives the last good output
 * (commanded joints held); after one good step a caller may therefore always
 * send out->commanded. Before the first good step there is no good command:
 * check the return value.
 *
 * The first step bounds its command from in->measured when given (the robot
 * is there), and refuses measured joints beyond the takeover bound
 * (RECTIFY_E_STEP_TAKEOVER): a robot that is not where the program starts is
 * not one to correct. Without measured joints the first command is the
 * programmed one, unbounded: nothing says where the robot is.
 */
RECTIFY_EXPORT rectify_error rectify_step(rectify_controller *ctl, const rectify_step_input *in,
                                          rectify_step_output *out);

/** Change gains while running; the correction continues without a jump. */
RECTIFY_EXPORT rectify_error rectify_set_gains(rectify_controller *ctl, const double kp[RECTIFY_TASK_DIM],
                                               const double ki[RECTIFY_TASK_DIM]);

/**
 * Enable or disable. Disabling fades the correction out over
 * ramp_out_duration_us; enabling resumes from the correction then in effect.
 */
RECTIFY_EXPORT rectify_error rectify_set_enabled(rectify_controller *ctl, int enabled);

/**
 * Take over a robot that is already holding a corrected command (a
 * controller restarted mid-run), if it is within the takeover bound of the
 * program (else RECTIFY_E_RESUME_BOUND, nothing changed): before the first
 * step, seed the state so
 * that the first commands continue from `measured` instead of jumping back
 * to `programmed`. The joint correction in effect, measured - programmed, is
 * mapped to the task correction c = J(programmed) * dq of every kept task
 * axis. On `axes` (those the measurements will correct) it is loaded into the
 * integral and held; on the other axes (e.g. along the path, where the
 * program moved on while no command was applied) it fades out C1-smoothly
 * over ramp_out_duration_us from the first step, so the robot rejoins the
 * program without a lurch. Both arrays hold n_joints values in rad. The state
 * reports WAITING until the first measurement arrives. A task-output
 * controller refuses it (RECTIFY_E_OUTPUT_MODE: use rectify_resume_task).
 */
RECTIFY_EXPORT rectify_error rectify_resume(rectify_controller *ctl, const double *programmed, const double *measured,
                                            uint32_t axes);

/**
 * RECTIFY_OUTPUT_TASK: take over a robot that holds the task correction
 * `correction` (6 values, m / rad, measurement frame) from a previous
 * controller, before the first step, as rectify_resume does for joints: on
 * `axes` it is loaded into the integral and held, on the other kept axes it
 * fades out C1-smoothly. Refused beyond the takeover bound
 * (RECTIFY_E_RESUME_BOUND) or for a joint-output controller
 * (RECTIFY_E_OUTPUT_MODE); nothing changes then.
 */
RECTIFY_EXPORT rectify_error rectify_resume_task(rectify_controller *ctl, const double *correction, uint32_t axes);

/** Counters since init (NULL if ctl is NULL). */
RECTIFY_EXPORT const rectify_stats *rectify_get_stats(const rectify_controller *ctl);

/** The configuration as given to rectify_init (its kp and ki are the initial
 *  gains, whatever rectify_set_gains changed since); NULL if ctl is NULL or
 *  not initialised. */
RECTIFY_EXPORT const rectify_config *rectify_get_config(const rectify_controller *ctl);

/** 1 if enabled (rectify_set_enabled), 0 if disabled or not initialised. */
RECTIFY_EXPORT int rectify_is_enabled(const rectify_controller *ctl);

/** 1 once a command is in effect (after the first good step, or taken over
 *  by rectify_resume / rectify_resume_task), else 0. */
RECTIFY_EXPORT int rectify_has_command(const rectify_controller *ctl);

/** 1 once a step has succeeded (so out->commanded of a failing step is a
 *  good command held), else 0. */
RECTIFY_EXPORT int rectify_has_stepped(const rectify_controller *ctl);

/** The output of the last good step (what a failing step hands out again);
 *  before the first step its state is WAITING and sensor_age_us -1. NULL if
 *  ctl is NULL or not initialised. */
RECTIFY_EXPORT const rectify_step_output *rectify_get_last_output(const rectify_controller *ctl);

/** The integral term of each task axis now (PI: ki * int(x_E dt), updated by
 *  each accepted sample; PREDICTIVE: the correction it blends from) into
 *  `integral` (6 values). RECTIFY_E_NULL_ARGUMENT / _NOT_INITIALISED else. */
RECTIFY_EXPORT rectify_error rectify_get_integral(const rectify_controller *ctl, double integral[RECTIFY_TASK_DIM]);

/** Human-readable message for an error code (never NULL). */
RECTIFY_EXPORT const char *rectify_strerror(rectify_error err);

/** The group of a code (RECTIFY_GROUP_UNKNOWN for a value that is no code). */
RECTIFY_EXPORT rectify_error_group rectify_error_group_of(rectify_error err);

/** Short name of a state, e.g. "TRACKING" (never NULL). */
RECTIFY_EXPORT const char *rectify_state_name(rectify_state state);

/**
 * The paper's integral gains are per sensor sample (the integral is a sum of
 * samples). This converts one to the library's continuous gain in 1/s:
 * ki_cont = ki_per_sample * sensor_rate_hz (0.1 at 25 Hz -> 2.5 1/s).
 */
RECTIFY_EXPORT double rectify_ki_from_per_sample(double ki_per_sample, double sensor_rate_hz);

/** Library version string, e.g. "0.1.0". */
RECTIFY_EXPORT const char *rectify_version(void);

#ifdef __cplusplus
}
#endif

#endif /* RECTIFY_RECTIFY_H */

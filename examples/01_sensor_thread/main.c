/*
 * rectify example 1: librectify in a robot controller, as an integrator
 * writes it from rectify.h alone.
 *
 *   - a hand-written kinematics callback (a planar arm of three revolute
 *     joints carrying the sensor: x, y and the heading; replace it by your
 *     robot's Jacobian in the sensor frame);
 *   - a sensor thread that delivers seam offsets at 25 Hz, as a laser seam
 *     tracker's driver would;
 *   - the servo loop at 250 Hz on absolute deadlines, stepping librectify
 *     and "sending" the corrected joints to the robot.
 *
 * rectify.h: one controller must not be used from two threads at once, so
 * both threads take the same mutex around their calls. The step never
 * blocks on the sensor: the sample handoff is a mutex held for microseconds.
 *
 * The robot here is ideal (it is where it was commanded), and the real seam
 * runs 2 mm to the left of the taught path: the program exits 0 once the
 * correction has brought the tool onto the seam, 1 otherwise.
 *
 *   01_sensor_thread [seconds]       (default 2)
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <rectify/rectify.h>

#define N_JOINTS 3
static const double link_m[N_JOINTS] = {0.6, 0.5, 0.1}; /* the last link: flange to sensor */

/* Forward kinematics of the sensor frame: position (x, y) and heading. */
static void planar_fk(const double *q, double *x, double *y, double *heading)
{
    double a = 0.0;
    int j;
    *x = *y = 0.0;
    for (j = 0; j < N_JOINTS; ++j) {
        a += q[j];
        *x += link_m[j] * cos(a);
        *y += link_m[j] * sin(a);
    }
    *heading = a;
}

/*
 * The Jacobian callback (rectify_jacobian_fn): 6 x n, column-major, in the
 * sensor frame (x along the heading, y to its left, z up), linear rows first.
 * A planar arm moves only x, y and rz.
 */
static int planar_jacobian(void *user, const double *q, int n, double *jacobian)
{
    double x, y, heading, c, s;
    int j, k;
    (void)user;
    if (n != N_JOINTS) {
        return 1;
    }
    planar_fk(q, &x, &y, &heading);
    c = cos(heading);
    s = sin(heading);
    memset(jacobian, 0, sizeof(double) * 6u * (size_t)n);
    for (j = 0; j < n; ++j) {
        /* Base-frame velocity of the sensor point per joint j: z x (p - p_j). */
        double px = 0.0, py = 0.0, a = 0.0, vx, vy;
        for (k = 0; k < j; ++k) {
            a += q[k];
            px += link_m[k] * cos(a);
            py += link_m[k] * sin(a);
        }
        vx = -(y - py);
        vy = x - px;
        jacobian[j * 6 + 0] = c * vx + s * vy;  /* along the heading */
        jacobian[j * 6 + 1] = -s * vx + c * vy; /* to its left */
        jacobian[j * 6 + 5] = 1.0;              /* rz */
    }
    return 0;
}

/* ---------------------------------------------------------------- the cell */

struct cell {
    pthread_mutex_t lock; /* guards ctl and commanded[] */
    rectify_controller ctl;
    double commanded[N_JOINTS]; /* what the robot was last told (it is there: an ideal robot) */
    int64_t now_us;             /* the servo clock, shared with the sensor's capture stamps */
    int running;
    uint32_t seq;
};

static int64_t monotonic_us(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000 + t.tv_nsec / 1000;
}

/* The taught path: a straight line along +x at 10 mm/s, heading 0. */
static void programmed_joints(double t_s, double *q)
{
    const double px = 0.7 + 0.01 * t_s, py = 0.3;
    /* Inverse kinematics of the first two links for the flange point, sensor heading 0. */
    const double fx = px - link_m[2], fy = py;
    const double d2 = fx * fx + fy * fy;
    const double c2 = (d2 - link_m[0] * link_m[0] - link_m[1] * link_m[1]) / (2.0 * link_m[0] * link_m[1]);
    q[1] = acos(c2 < -1.0 ? -1.0 : (c2 > 1.0 ? 1.0 : c2));
    q[0] = atan2(fy, fx) - atan2(link_m[1] * sin(q[1]), link_m[0] + link_m[1] * cos(q[1]));
    q[2] = -q[0] - q[1];
}

/* The sensor thread: every 40 ms, the seam's offset from the sensor, y only. */
static void *sensor_thread(void *arg)
{
    struct cell *cell = arg;
    const double seam_y = 0.3 + 0.002; /* the real seam: 2 mm left of the taught line */
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    for (;;) {
        double x, y, heading;
        rectify_measurement m;
        rectify_error e;
        next.tv_nsec += 40 * 1000000;
        if (next.tv_nsec >= 1000000000) {
            next.tv_nsec -= 1000000000;
            next.tv_sec += 1;
        }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
        pthread_mutex_lock(&cell->lock);
        if (!cell->running) {
            pthread_mutex_unlock(&cell->lock);
            return NULL;
        }
        planar_fk(cell->commanded, &x, &y, &heading);
        memset(&m, 0, sizeof m);
        m.capture_utime = cell->now_us; /* captured now, on the servo's clock */
        m.seq = ++cell->seq;
        m.valid_mask = RECTIFY_AXIS_Y;
        m.x_error[1] = seam_y - y; /* x_E = seam minus tool, in the sensor frame (heading 0: y is y) */
        e = rectify_submit_measurement(&cell->ctl, &m);
        pthread_mutex_unlock(&cell->lock);
        if (e != RECTIFY_OK) {
            fprintf(stderr, "sensor sample %u refused: %s\n", m.seq, rectify_strerror(e));
        }
    }
}

int main(int argc, char **argv)
{
    const double seconds = argc > 1 ? atof(argv[1]) : 2.0;
    const int64_t period_us = 4000; /* 250 Hz */
    struct cell cell;
    rectify_config cfg;
    rectify_error e;
    pthread_t sensor;
    struct timespec next;
    int64_t start_us, k, steps;
    double final_error_m = 0.0;

    if (!(seconds > 0.0 && seconds <= 60.0)) {
        fprintf(stderr, "usage: %s [seconds in (0, 60]]\n", argv[0]);
        return 2;
    }
    rectify_config_default(&cfg, N_JOINTS);
    cfg.jacobian = planar_jacobian;
    cfg.task_axes = RECTIFY_AXIS_X | RECTIFY_AXIS_Y | RECTIFY_AXIS_RZ; /* what a planar arm can do */
    cfg.ki[1] = rectify_ki_from_per_sample(0.2, 25.0);                 /* 5 1/s on y */
    cfg.servo_period_us = period_us;
    e = rectify_init(&cell.ctl, &cfg);
    if (e != RECTIFY_OK) {
        fprintf(stderr, "rectify_init: %s\n", rectify_strerror(e));
        return 1;
    }
    pthread_mutex_init(&cell.lock, NULL);
    cell.running = 1;
    cell.seq = 0;
    start_us = monotonic_us();
    cell.now_us = start_us;
    programmed_joints(0.0, cell.commanded);
    if (pthread_create(&sensor, NULL, sensor_thread, &cell) != 0) {
        fprintf(stderr, "cannot start the sensor thread\n");
        return 1;
    }

    /* The servo loop: absolute deadlines, so a late cycle does not shift the next ones. */
    steps = (int64_t)(seconds * 1e6) / period_us;
    clock_gettime(CLOCK_MONOTONIC, &next);
    for (k = 0; k < steps; ++k) {
        rectify_step_input in;
        rectify_step_output out;
        memset(&in, 0, sizeof in);
        in.utime = start_us + k * period_us;
        programmed_joints((double)k * (double)period_us * 1e-6, in.programmed);
        pthread_mutex_lock(&cell.lock);
        cell.now_us = in.utime;
        e = rectify_step(&cell.ctl, &in, &out);
        if (e == RECTIFY_OK) {
            memcpy(cell.commanded, out.commanded, sizeof cell.commanded); /* to the robot */
        }
        pthread_mutex_unlock(&cell.lock);
        if (e != RECTIFY_OK) {
            fprintf(stderr, "step %lld: %s\n", (long long)k, rectify_strerror(e));
        }
        final_error_m = out.x_error[1];
        next.tv_nsec += period_us * 1000;
        while (next.tv_nsec >= 1000000000) {
            next.tv_nsec -= 1000000000;
            next.tv_sec += 1;
        }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
    }
    pthread_mutex_lock(&cell.lock);
    cell.running = 0;
    pthread_mutex_unlock(&cell.lock);
    pthread_join(sensor, NULL);
    {
        const rectify_stats *st = rectify_get_stats(&cell.ctl);
        printf("%lld steps at 250 Hz, %u samples at 25 Hz; last measured error %.3f mm (started at 2 mm)\n",
               (long long)st->steps, st->measurements_accepted, final_error_m * 1e3);
    }
    return fabs(final_error_m) < 1e-4 ? 0 : 1;
}

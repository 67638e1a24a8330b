// Randomised property tests with fixed seeds.
//
// Each case draws a random arm (n = 1..12 joints; dense, rank-deficient,
// zero-column, huge- or tiny-scale, all-zero and configuration-dependent
// Jacobians), random limits, gains, timing and fault policy, and then drives
// the controller with a random stream of calls: measurements with NaN, Inf,
// 1e300, -0.0, denormals and values just past the plausibility bound, times
// going backwards, duplicate, stale and wrapped sequence numbers, random
// masks (including bits beyond the six axes), captures in the future; steps
// with jitter, gaps of seconds, repeated or backwards times and NaN joints;
// random gain changes (some invalid), enable toggles and Jacobian callback
// failures. After every call it checks the contract:
//
//  * a call is rejected exactly when an independent model of the input rules
//    says so, with one of the codes that apply, and a rejected call leaves the
//    controller bit for bit unchanged except stats.rejected[code] (a rejected
//    step also hands back the last good output);
//  * every OK step's outputs are finite; q_C is inside the position limits;
//    |c_i| <= envelope_i and c_i = 0 outside task_axes; |dq_j| <= bound_j and
//    |dq_j - dq_j(prev)| <= rate_j * dt unless joint j was clipped to a
//    position limit (then q_C equals that limit); flags agree with the values
//    they describe; the state and sensor age agree with the model; a fault
//    step holds q + last good dq or the last command (by policy);
//    tool_position is FK(q_C); with no limit and no damping J dq = c; at
//    most one Jacobian callback per step (two while the per-step bound acts
//    far from where the first was taken) and none for a rejected step (but
//    the first step's takeover check);
//  * motion safety: every OK step moves the command at most max_step_rad
//    per joint and max_step_linear_m / max_step_angular_rad through the
//    Jacobian from the command in effect (the last one, or the measured
//    joints of the first step); a step later than max_servo_gap_us holds
//    the last command (SERVO_GAP); a first step whose measured joints are
//    beyond the takeover bound is refused; a sample rejected as out of
//    order, duplicate or jumped is the candidate the next one may
//    re-synchronise on;
//  * the counters agree with the model.
//
// Number of cases: environment variable RECTIFY_PROPERTY_CASES (default 200,
// which keeps the suite fast; CI can run e.g. 100000). Base seed:
// RECTIFY_PROPERTY_SEED (default 20240607). Case k uses seed base + k, and a
// failure message names it, so one case can be re-run alone:
//   RECTIFY_PROPERTY_SEED=<seed> RECTIFY_PROPERTY_CASES=1 librectify_property
//   (RECTIFY_PROPERTY_TRACE=1 prints every call of the stream and its outcome.)
#include "rectify_test_support.h"

#include <algorithm>
#include <cinttypes>
#include <cstdlib>
#include <random>
#include <set>
#include <sstream>

using namespace rtest;

namespace
{

long env_long(const char *name, long fallback)
{
    const char *s = std::getenv(name);
    if (s == nullptr || *s == '\0') {
        return fallback;
    }
    char *end = nullptr;
    const long v = std::strtol(s, &end, 0);
    return (end != nullptr && *end == '\0' && v >= 0) ? v : fallback;
}

using Rng = std::mt19937_64;

double uni(Rng &r, double a, double b)
{
    return std::uniform_real_distribution<double>(a, b)(r);
}
int uint_(Rng &r, int a, int b) // inclusive
{
    return std::uniform_int_distribution<int>(a, b)(r);
}
bool chance(Rng &r, double p)
{
    return uni(r, 0.0, 1.0) < p;
}

// ------------------------------------------------------------ random arm

enum JacType {
    DENSE,
    RANK_DEFICIENT,
    ZERO_COLUMNS,
    HUGE_SCALE,
    TINY_SCALE,
    ALL_ZERO,
    Q_DEPENDENT,
    MIXED_ROWS,
    N_TYPES
};

struct RandomArm {
    int n = 6;
    int type = DENSE;
    double J0[kDim * kMaxJ] = {};
    double phase[kDim * kMaxJ] = {};
    // per-step behaviour, set by the driver before each step
    int fail_next = 0;
    int nan_next = 0;
    int fk_fail_next = 0;
    // what happened in the last step
    int calls = 0;
    int failed = 0;
    double last_J[kDim * kMaxJ] = {};
    double first_J[kDim * kMaxJ] = {};                // the step's first Jacobian (what a fault step holds on to)
    double first_q[kMaxJ] = {}, second_q[kMaxJ] = {}; // where the step's first and second were taken
    double fk_a[kMaxJ] = {}, fk_b[kMaxJ] = {};
};

int arm_jacobian(void *user, const double *q, int n, double *jac)
{
    RandomArm *a = static_cast<RandomArm *>(user);
    ++a->calls;
    if (a->calls <= 2) {
        std::memcpy(a->calls == 1 ? a->first_q : a->second_q, q, sizeof(double) * static_cast<size_t>(n));
    }
    if (a->fail_next) {
        a->failed = 1;
        return 1;
    }
    for (int j = 0; j < n; ++j) {
        for (int r = 0; r < kDim; ++r) {
            const int k = j * kDim + r;
            jac[k] = a->type == Q_DEPENDENT ? a->J0[k] * std::cos(q[j] + a->phase[k]) : a->J0[k];
        }
    }
    if (a->nan_next) {
        jac[(n - 1) * kDim + 2] = std::nan("");
        a->failed = 1;
    }
    std::memcpy(a->last_J, jac, sizeof(double) * static_cast<size_t>(kDim * n));
    if (a->calls == 1) {
        std::memcpy(a->first_J, jac, sizeof(double) * static_cast<size_t>(kDim * n));
    }
    return 0;
}

void fk_eval(const RandomArm &a, const double *q, int n, double p[3])
{
    p[0] = p[1] = p[2] = 0.0;
    for (int j = 0; j < n; ++j) {
        p[0] += a.fk_a[j] * std::sin(q[j]);
        p[1] += a.fk_b[j] * std::cos(q[j]);
        p[2] += 0.1 * q[j];
    }
}

int arm_fk(void *user, const double *q, int n, double p[3], double R[9])
{
    RandomArm *a = static_cast<RandomArm *>(user);
    if (a->fk_fail_next) {
        return 1;
    }
    fk_eval(*a, q, n, p);
    for (int k = 0; k < 9; ++k) {
        R[k] = (k % 4 == 0) ? 1.0 : 0.0;
    }
    return 0;
}

void make_arm(Rng &rng, RandomArm &a, int n)
{
    a.n = n;
    a.type = uint_(rng, 0, N_TYPES - 1);
    for (int k = 0; k < kDim * n; ++k) {
        a.J0[k] = uni(rng, -1.0, 1.0);
        a.phase[k] = uni(rng, -3.0, 3.0);
    }
    switch (a.type) {
    case RANK_DEFICIENT: {
        const int rank = uint_(rng, 0, std::max(0, std::min(kDim, n) - 1));
        double A[kDim][kDim], B[kDim][kMaxJ];
        for (int r = 0; r < kDim; ++r) {
            for (int k = 0; k < rank; ++k) {
                A[r][k] = uni(rng, -1, 1);
            }
        }
        for (int k = 0; k < rank; ++k) {
            for (int j = 0; j < n; ++j) {
                B[k][j] = uni(rng, -1, 1);
            }
        }
        for (int j = 0; j < n; ++j) {
            for (int r = 0; r < kDim; ++r) {
                double v = 0;
                for (int k = 0; k < rank; ++k) {
                    v += A[r][k] * B[k][j];
                }
                a.J0[j * kDim + r] = v;
            }
        }
        break;
    }
    case ZERO_COLUMNS:
        for (int j = 0; j < n; ++j) {
            if (chance(rng, 0.4)) {
                for (int r = 0; r < kDim; ++r) {
                    a.J0[j * kDim + r] = 0.0;
                }
            }
        }
        break;
    case HUGE_SCALE: {
        const double s = std::pow(10.0, uni(rng, 3, 8));
        for (int k = 0; k < kDim * n; ++k) {
            a.J0[k] *= s;
        }
        break;
    }
    case TINY_SCALE: {
        const double s = std::pow(10.0, -uni(rng, 3, 8));
        for (int k = 0; k < kDim * n; ++k) {
            a.J0[k] *= s;
        }
        break;
    }
    case ALL_ZERO:
        std::fill(a.J0, a.J0 + kDim * n, 0.0);
        break;
    case MIXED_ROWS:
        for (int j = 0; j < n; ++j) {
            for (int r = 0; r < kDim; ++r) {
                a.J0[j * kDim + r] *= r < 3 ? 1.0 : 1e-3;
            }
        }
        break;
    default:
        break;
    }
    for (int j = 0; j < n; ++j) {
        a.fk_a[j] = uni(rng, 0.1, 1.0);
        a.fk_b[j] = uni(rng, 0.1, 1.0);
    }
}

// What the streams exercised, so the test fails if the generator stops
// reaching a state, a limit or a rejection code (a property that is never
// exercised proves nothing).
struct Coverage {
    long states[RECTIFY_STATE_COUNT_] = {};
    long limits[6] = {};
    long rejected[RECTIFY_E_COUNT_] = {};
    long exact_inverse_checks = 0;
    long ok_steps = 0;
};
Coverage g_cov;

// ------------------------------------------------------------ the model

int32_t serial_diff(uint32_t a, uint32_t b)
{
    const uint32_t d = a - b;
    return d < 0x80000000u ? static_cast<int32_t>(d) : -static_cast<int32_t>(~d) - 1;
}

struct Model {
    // input ordering
    bool have_frame = false, have_step = false, have_measurement = false;
    uint32_t last_seq = 0;
    bool have_resync = false; // the last order-rejected sample, to re-synchronise on
    uint32_t resync_seq = 0;
    int64_t resync_frame = 0;
    // The per-step bound shortened the command of the step good_dq comes from:
    // the correction the rate limit continues from is then not observable.
    bool good_dq_unknown = false;
    bool have_good_J = false; // the last Jacobian that did not fail
    double good_J[kDim * kMaxJ] = {};
    int64_t last_frame = 0, last_capture = 0, last_step = 0;
    bool enabled = true;
    // outputs to compare with
    bool have_good_dq = false;
    bool pulse_due = false;     // PULSE: a sample's kp * x acts on the next step
    double hold_dq[kMaxJ] = {}; // what a fault holds: the last good correction without a pulse
    uint32_t good_clipped = 0u; // joints the position limit held in the last good step
    double good_dq[kMaxJ] = {};
    double last_cmd[kMaxJ] = {};
    rectify_step_output last_out;
    // counters
    uint32_t accepted = 0, empty = 0, steps = 0, faults = 0, gaps = 0, step_limited = 0, resyncs = 0;
    uint32_t rejected[RECTIFY_E_COUNT_] = {};
};

struct Case {
    uint64_t seed;
    Rng rng;
    RandomArm arm;
    rectify_config cfg;
    rectify_controller ctl;
    Model m;
    int64_t t;    // driver clock (next step time is derived from it)
    uint32_t seq; // driver's sensor counter
    double center[kMaxJ], amp[kMaxJ], freq[kMaxJ], ph[kMaxJ];
    int64_t latency_us = 0; // sensor latency of this case
    bool overshoot = false; // programmed path runs past the position limits
    int iteration = 0;
    std::string last_action;

    uint64_t offset = 0; // the test's seed offset, for the re-run hint

    Case(uint64_t s, uint64_t off) : seed(s), rng(s), offset(off)
    {
    }

    std::string where() const
    {
        std::ostringstream o;
        o << "seed " << seed << " (re-run: RECTIFY_PROPERTY_SEED=" << seed - offset
          << " RECTIFY_PROPERTY_CASES=1), n=" << cfg.n_joints << ", jacobian type " << arm.type << ", iteration "
          << iteration << ", " << last_action;
        return o.str();
    }
};

void random_config(Case &c)
{
    Rng &r = c.rng;
    const int n = uint_(r, 1, kMaxJ);
    make_arm(r, c.arm, n);
    rectify_config &cfg = c.cfg;
    rectify_config_default(&cfg, n);
    cfg.jacobian = arm_jacobian;
    cfg.forward_kinematics = chance(r, 0.5) ? arm_fk : nullptr;
    cfg.user = &c.arm;
    cfg.task_axes = chance(r, 0.5) ? RECTIFY_AXES_ALL : static_cast<uint32_t>(uint_(r, 1, 63));
    for (int i = 0; i < kDim; ++i) {
        cfg.kp[i] = chance(r, 0.2) ? 0.0 : uni(r, -0.9, 2.0);
        cfg.ki[i] = chance(r, 0.1) ? 0.0 : uni(r, 0.0, 20.0);
        cfg.task_limit[i] = chance(r, 0.3) ? INFINITY : std::pow(10.0, uni(r, -4, -1));
    }
    for (int j = 0; j < kMaxJ; ++j) {
        cfg.joint_bound_rad[j] = chance(r, 0.3) ? INFINITY : std::pow(10.0, uni(r, -4, 0));
        cfg.joint_rate_rad_s[j] = chance(r, 0.3) ? INFINITY : std::pow(10.0, uni(r, -3, 1));
        c.center[j] = uni(r, -2, 2);
        c.amp[j] = chance(r, 0.1) ? 0.0 : uni(r, 0, 0.5);
        c.freq[j] = uni(r, 0, 0.5);
        c.ph[j] = uni(r, -3, 3);
        double lo = c.center[j] - c.amp[j], hi = c.center[j] + c.amp[j];
        if (c.overshoot) { // limits inside the programmed range
            lo = c.center[j] - c.amp[j] * uni(r, 0.3, 0.95);
            hi = c.center[j] + c.amp[j] * uni(r, 0.3, 0.95);
        }
        const int kind = c.overshoot ? 1 + uint_(r, 0, 3) : uint_(r, 0, 4);
        if (kind == 0) {
            cfg.joint_lower_rad[j] = -INFINITY;
            cfg.joint_upper_rad[j] = INFINITY;
        } else if (kind == 1) { // the programmed path touches both limits
            cfg.joint_lower_rad[j] = lo;
            cfg.joint_upper_rad[j] = hi;
        } else if (kind == 2) { // one-sided
            cfg.joint_lower_rad[j] = -INFINITY;
            cfg.joint_upper_rad[j] = hi + uni(r, 0, 0.005);
        } else {
            cfg.joint_lower_rad[j] = lo - uni(r, 0, 0.01);
            cfg.joint_upper_rad[j] = hi + uni(r, 0, 0.01);
        }
    }
    const int dk = uint_(r, 0, 3);
    cfg.manipulability_threshold = dk == 0 ? 0.0 : (dk == 1 ? 1e-3 : std::pow(10.0, uni(r, -8, 0)));
    cfg.damping_max = uni(r, 0.001, 0.2);
    cfg.plausible_linear_m = chance(r, 0.5) ? 0.05 : uni(r, 0.001, 0.2);
    cfg.plausible_angular_rad = chance(r, 0.5) ? 0.5 : uni(r, 0.01, 1.0);
    cfg.servo_period_us = chance(r, 0.5) ? 4000 : uint_(r, 500, 10000);
    cfg.sensor_period_us = chance(r, 0.5) ? 40000 : uint_(r, 1000, 100000);
    cfg.stale_timeout_us = uint_(r, 1000, 400000);
    cfg.ramp_out_after_us = cfg.stale_timeout_us + uint_(r, 0, 1000000);
    cfg.ramp_out_duration_us = uint_(r, 1, 1500000);
    cfg.future_tolerance_us = uint_(r, 0, 200000);
    cfg.fault_policy = chance(r, 0.5) ? RECTIFY_FAULT_HOLD_CORRECTION : RECTIFY_FAULT_HOLD_COMMAND;
    cfg.jacobian_point = chance(r, 0.5) ? RECTIFY_JACOBIAN_AT_PROGRAMMED : RECTIFY_JACOBIAN_AT_COMMANDED;
    cfg.proportional = chance(r, 0.5) ? RECTIFY_PROPORTIONAL_HOLD : RECTIFY_PROPORTIONAL_PULSE;
    if (chance(r, 0.3)) {
        cfg.mode = RECTIFY_MODE_PREDICTIVE;
        cfg.predict_alpha = uni(r, 0.01, 1.0);
        cfg.predict_beta = uni(r, 0.0, 1.0) * (4.0 - 2.0 * cfg.predict_alpha) * 0.99;
        cfg.actuator_delay_us = static_cast<int64_t>(uni(r, 0.0, 1.0) * static_cast<double>(cfg.stale_timeout_us));
    }
    // Motion bounds: the defaults, random ones, or off.
    const int mb = uint_(r, 0, 3);
    for (int j = 0; j < kMaxJ; ++j) {
        cfg.max_step_rad[j] = mb == 0 ? cfg.max_step_rad[j] : (mb == 1 ? INFINITY : std::pow(10.0, uni(r, -5, -1)));
    }
    cfg.max_step_linear_m = mb == 1 ? INFINITY : (mb == 0 ? cfg.max_step_linear_m : std::pow(10.0, uni(r, -6, -2)));
    cfg.max_step_angular_rad =
        mb == 1 ? INFINITY : (mb == 0 ? cfg.max_step_angular_rad : std::pow(10.0, uni(r, -5, -1)));
    cfg.takeover_linear_m = chance(r, 0.3) ? INFINITY : std::pow(10.0, uni(r, -4, -1));
    cfg.takeover_angular_rad = chance(r, 0.3) ? INFINITY : std::pow(10.0, uni(r, -3, 0));
    cfg.max_servo_gap_us = chance(r, 0.3) ? INT64_MAX : cfg.servo_period_us * uint_(r, 1, 500);
    c.latency_us = uint_(r, 0, 150000);
}

double programmed(const Case &c, int j, int64_t t)
{
    const double ts = static_cast<double>(t - kT0) * 1e-6;
    return c.center[j] + c.amp[j] * std::sin(6.283185307179586 * c.freq[j] * ts + c.ph[j]);
}

double odd_value(Rng &r, double bound)
{
    switch (uint_(r, 0, 7)) {
    case 0:
        return std::nan("");
    case 1:
        return INFINITY;
    case 2:
        return -INFINITY;
    case 3:
        return chance(r, 0.5) ? 1e300 : -1e300;
    case 4:
        return -0.0;
    case 5:
        return (chance(r, 0.5) ? 1 : -1) * bound * (1 + 1e-12) + (chance(r, 0.5) ? 1e-9 : 0.0);
    case 6:
        return 4.9e-320; // denormal
    default:
        return (chance(r, 0.5) ? 1 : -1) * bound; // exactly at the bound: plausible
    }
}

// ------------------------------------------------------------ checks

#define PROP_CHECK(cond, msg)                                                                                          \
    do {                                                                                                               \
        if (!(cond)) {                                                                                                 \
            ADD_FAILURE() << "property violated: " << #cond << "\n  " << msg << "\n  at " << c.where();                \
            return false;                                                                                              \
        }                                                                                                              \
    } while (0)

bool check_rejected(Case &c, const rectify_controller &before, rectify_error got,
                    const std::set<rectify_error> &allowed)
{
    PROP_CHECK(allowed.count(got) == 1, "rejected with " << rectify_strerror(got) << " (" << got
                                                         << ") which is not one of the codes that apply");
    PROP_CHECK(rectify_get_stats(&c.ctl)->rejected[got] == rectify_get_stats(&before)->rejected[got] + 1u,
               "rejection not counted once");
    g_cov.rejected[got]++;
    PROP_CHECK(unchanged_but_rejected(before, c.ctl), "a rejected call changed the controller state");
    c.m.rejected[got]++;
    return true;
}

bool do_measurement(Case &c)
{
    Rng &r = c.rng;
    const rectify_config &cfg = c.cfg;
    rectify_measurement meas;
    std::memset(&meas, 0, sizeof meas);
    // sequence number
    const int sk = uint_(r, 0, 99);
    if (c.m.have_frame && sk < 4) {
        meas.seq = c.m.last_seq; // duplicate
    } else if (c.m.have_frame && sk < 8) {
        meas.seq = c.m.last_seq - static_cast<uint32_t>(uint_(r, 1, 1000)); // older
    } else if (sk < 10) {
        meas.seq = c.seq + static_cast<uint32_t>(uint_(r, 2, 0x10000)); // skipped samples
    } else {
        meas.seq = c.seq + 1u;
    }
    // capture time
    const int tk = uint_(r, 0, 99);
    const int64_t now = c.m.have_step ? c.m.last_step : c.t;
    if (c.m.have_frame && tk < 4) {
        meas.capture_utime = c.m.last_frame; // duplicate time
    } else if (c.m.have_frame && tk < 8) {
        meas.capture_utime = c.m.last_frame - uint_(r, 1, 100000); // backwards
    } else if (tk < 12) {
        meas.capture_utime = now + uint_(r, 0, 2 * static_cast<int>(cfg.future_tolerance_us) + 2); // future
    } else {
        meas.capture_utime = now - c.latency_us - uint_(r, 0, 2000); // latency with jitter
    }
    // mask
    const int mk = uint_(r, 0, 99);
    if (mk < 8) {
        meas.valid_mask = 0u;
    } else if (mk < 12) {
        meas.valid_mask = static_cast<uint32_t>(uint_(r, 0, 63)) | (1u << uint_(r, 6, 31));
    } else if (mk < 50) {
        meas.valid_mask = RECTIFY_AXES_ALL;
    } else {
        meas.valid_mask = static_cast<uint32_t>(uint_(r, 1, 63));
    }
    // values (anything on invalid axes)
    for (int i = 0; i < kDim; ++i) {
        const double bound = i < 3 ? cfg.plausible_linear_m : cfg.plausible_angular_rad;
        if (chance(r, 0.03)) {
            meas.x_error[i] = odd_value(r, bound);
        } else if (!(meas.valid_mask & (1u << i)) && chance(r, 0.3)) {
            meas.x_error[i] = std::nan("");
        } else {
            meas.x_error[i] = uni(r, -0.5, 0.5) * bound;
        }
    }

    // The model of which codes apply.
    std::set<rectify_error> codes;
    if (meas.valid_mask & ~RECTIFY_AXES_ALL) {
        codes.insert(RECTIFY_E_MEAS_MASK);
    }
    for (int i = 0; i < kDim; ++i) {
        if (!(meas.valid_mask & (1u << i))) {
            continue;
        }
        const double bound = i < 3 ? cfg.plausible_linear_m : cfg.plausible_angular_rad;
        if (!std::isfinite(meas.x_error[i])) {
            codes.insert(RECTIFY_E_MEAS_NONFINITE);
        } else if (std::fabs(meas.x_error[i]) > bound) {
            codes.insert(RECTIFY_E_MEAS_IMPLAUSIBLE);
        }
    }
    if (c.m.have_step && meas.capture_utime > c.m.last_step + cfg.future_tolerance_us) {
        codes.insert(RECTIFY_E_MEAS_FUTURE);
    }
    // Ordering, against the stream and against the re-synchronisation candidate.
    auto order = [&](uint32_t ref_seq, int64_t ref_t) {
        const int32_t d = serial_diff(meas.seq, ref_seq);
        if (d == 0 || meas.capture_utime == ref_t) {
            return RECTIFY_E_MEAS_DUPLICATE;
        }
        if (d < 0 || meas.capture_utime < ref_t) {
            return RECTIFY_E_MEAS_OUT_OF_ORDER;
        }
        const int64_t periods = (meas.capture_utime - ref_t) / cfg.sensor_period_us;
        const int64_t allowed = periods > (INT32_MAX - 16) / 4 ? INT32_MAX : 16 + 4 * periods;
        return d > allowed ? RECTIFY_E_MEAS_SEQ_JUMP : RECTIFY_OK;
    };
    bool resync = false;
    rectify_error order_code = RECTIFY_OK;
    if (codes.empty() && c.m.have_frame) {
        order_code = order(c.m.last_seq, c.m.last_frame);
        if (order_code != RECTIFY_OK) {
            if (c.m.have_resync && order(c.m.resync_seq, c.m.resync_frame) == RECTIFY_OK) {
                resync = true;
            } else {
                codes.insert(order_code);
            }
        }
    }

    std::ostringstream act;
    act << "submit seq " << meas.seq << " capture " << meas.capture_utime - kT0 << " mask 0x" << std::hex
        << meas.valid_mask << std::dec << " x0 " << meas.x_error[0];
    c.last_action = act.str();

    rectify_controller before;
    std::memcpy(&before, &c.ctl, sizeof before);
    const rectify_error got = rectify_submit_measurement(&c.ctl, &meas);
    if (got != RECTIFY_OK) {
        PROP_CHECK(!codes.empty(), "a valid measurement was rejected: " << rectify_strerror(got));
        if (got == order_code) {
            c.m.have_resync = true;
            c.m.resync_seq = meas.seq;
            c.m.resync_frame = meas.capture_utime;
        }
        PROP_CHECK(peek(c.ctl).have_resync == (c.m.have_resync ? 1 : 0) &&
                       (!c.m.have_resync ||
                        (peek(c.ctl).resync_seq == c.m.resync_seq && peek(c.ctl).resync_utime == c.m.resync_frame)),
                   "re-synchronisation candidate");
        return check_rejected(c, before, got, codes);
    }
    PROP_CHECK(codes.empty(),
               "an invalid measurement was accepted (expected e.g. " << rectify_strerror(*codes.begin()) << ")");
    if (resync) {
        c.m.resyncs++;
    }
    PROP_CHECK(rectify_get_stats(&c.ctl)->seq_resyncs == c.m.resyncs, "re-synchronisation counter");
    c.m.have_resync = false;
    c.m.have_frame = true;
    c.m.last_seq = meas.seq;
    c.m.last_frame = meas.capture_utime;
    c.seq = meas.seq;
    if (meas.valid_mask & cfg.task_axes) {
        c.m.have_measurement = true;
        c.m.last_capture = meas.capture_utime;
        c.m.accepted++;
        c.m.pulse_due = c.m.pulse_due ||
                        (c.m.enabled && cfg.mode == RECTIFY_MODE_PI && cfg.proportional == RECTIFY_PROPORTIONAL_PULSE);
    } else {
        c.m.empty++;
    }
    PROP_CHECK(rectify_get_stats(&c.ctl)->measurements_accepted == c.m.accepted, "accepted counter");
    PROP_CHECK(rectify_get_stats(&c.ctl)->measurements_empty == c.m.empty, "empty counter");
    return true;
}

bool do_set_gains(Case &c)
{
    Rng &r = c.rng;
    double kp[kDim], ki[kDim];
    bool valid = true;
    for (int i = 0; i < kDim; ++i) {
        kp[i] = uni(r, -0.9, 3.0);
        ki[i] = uni(r, 0.0, 20.0);
    }
    if (chance(r, 0.25)) {
        const int i = uint_(r, 0, kDim - 1);
        const double bad[] = {-1.0, -2.0, std::nan(""), INFINITY, -INFINITY, RECTIFY_KP_MAX * (1 + 1e-12), 1e6};
        if (chance(r, 0.5)) {
            kp[i] = bad[uint_(r, 0, 6)];
        } else {
            const double per_sample_2 = 2.0 / (static_cast<double>(c.cfg.sensor_period_us) * 1e-6);
            const double badki[] = {-1e-6, std::nan(""), per_sample_2 * (1 + 1e-9), 1e300};
            ki[i] = badki[uint_(r, 0, 3)];
        }
        valid = false;
    }
    c.last_action = valid ? "set_gains (valid)" : "set_gains (invalid)";
    rectify_controller before;
    std::memcpy(&before, &c.ctl, sizeof before);
    const rectify_error got = rectify_set_gains(&c.ctl, kp, ki);
    if (!valid) {
        return check_rejected(c, before, got, {RECTIFY_E_CONFIG_GAIN});
    }
    PROP_CHECK(got == RECTIFY_OK, "valid gains refused: " << rectify_strerror(got));
    return true;
}

double clampd(double v, double lo, double hi)
{
    return std::min(std::max(v, lo), hi);
}

bool do_step(Case &c)
{
    Rng &r = c.rng;
    const rectify_config &cfg = c.cfg;
    const int n = cfg.n_joints;
    // time
    int64_t dt_us;
    const int k = uint_(r, 0, 99);
    if (k < 70) {
        dt_us = cfg.servo_period_us;
    } else if (k < 84) {
        dt_us = uint_(r, 1, 2 * static_cast<int>(cfg.servo_period_us));
    } else if (k < 88) {
        dt_us = uint_(r, 100000, 3000000); // gap: stale, ramp-out, lost
    } else if (k < 92) {
        dt_us = 0;
    } else if (k < 95) {
        dt_us = -uint_(r, 1, 10000);
    } else {
        dt_us = 1;
    }
    rectify_step_input in;
    std::memset(&in, 0, sizeof in);
    in.utime = (c.m.have_step ? c.m.last_step : c.t) + dt_us;
    bool nonfinite = false;
    for (int j = 0; j < kMaxJ; ++j) {
        in.programmed[j] = j < n ? programmed(c, j, in.utime) : (chance(r, 0.1) ? std::nan("") : 0.0);
    }
    in.has_measured = chance(r, 0.3);
    for (int j = 0; j < kMaxJ; ++j) {
        in.measured[j] = in.programmed[j] + uni(r, -1e-3, 1e-3);
    }
    if (chance(r, 0.02)) {
        in.programmed[uint_(r, 0, n - 1)] = chance(r, 0.5) ? std::nan("") : -INFINITY;
        nonfinite = true;
    }
    if (chance(r, 0.02)) {
        in.measured[uint_(r, 0, n - 1)] = INFINITY;
        nonfinite = nonfinite || in.has_measured;
    }
    std::set<rectify_error> codes;
    if (nonfinite) {
        codes.insert(RECTIFY_E_STEP_NONFINITE);
    }
    if (c.m.have_step && in.utime <= c.m.last_step) {
        codes.insert(RECTIFY_E_STEP_TIME);
    }
    c.arm.fail_next = chance(r, 0.04);
    c.arm.nan_next = !c.arm.fail_next && chance(r, 0.02);
    c.arm.fk_fail_next = chance(r, 0.1);
    c.arm.failed = 0;
    c.arm.calls = 0;

    std::ostringstream act;
    act << "step at " << in.utime - kT0 << " (dt " << dt_us << ")" << (c.arm.fail_next ? " jacobian fails" : "")
        << (c.arm.nan_next ? " jacobian NaN" : "") << (c.m.enabled ? "" : " disabled");
    c.last_action = act.str();

    const bool gap = codes.empty() && c.m.have_step && in.utime - c.m.last_step > cfg.max_servo_gap_us;
    rectify_controller before;
    std::memcpy(&before, &c.ctl, sizeof before);
    rectify_step_output out;
    std::memset(&out, 0xA5, sizeof out);
    const rectify_error got = rectify_step(&c.ctl, &in, &out);
    PROP_CHECK(c.arm.calls <= 2, "bounded work: " << c.arm.calls << " Jacobian callbacks in one step");
    // A second one only for the per-step bound, at a command in effect far (over 1e-4 rad, summed over
    // the joints) from the first: the bound acted, or the move came near it (measured through the first,
    // it may be short).
    double second_far = 0.0;
    for (int j = 0; j < c.arm.n; ++j) {
        second_far += std::fabs(c.arm.second_q[j] - c.arm.first_q[j]);
    }
    PROP_CHECK(c.arm.calls <= 1 || (got == RECTIFY_OK && second_far > 1e-4),
               "a second Jacobian callback, but not for the per-step bound far from the first ("
                   << second_far << " rad away; bound acted: " << ((out.limits & RECTIFY_LIMIT_COMMAND_STEP) != 0u)
                   << ")");
    // ... and taken at the command in effect, bit for bit: where the move starts.
    if (c.arm.calls == 2) {
        for (int j = 0; j < n; ++j) {
            const double from = c.m.steps > 0 ? c.m.last_cmd[j]
                                              : clampd(in.measured[j], cfg.joint_lower_rad[j], cfg.joint_upper_rad[j]);
            PROP_CHECK(c.arm.second_q[j] == from, "the second Jacobian taken at joint "
                                                      << j << " = " << c.arm.second_q[j]
                                                      << ", not where the move starts, " << from);
        }
    }
    // The first step takes over only measured joints within the takeover bound.
    const bool first_measured = codes.empty() && c.m.steps == 0 && in.has_measured;
    if (first_measured) {
        bool within = c.arm.failed == 0;
        double lin2 = 0.0, ang2 = 0.0;
        for (int j = 0; j < n && within; ++j) {
            const double dqj = in.measured[j] - in.programmed[j];
            const double lo = cfg.joint_lower_rad[j], hi = cfg.joint_upper_rad[j];
            const double outside =
                in.measured[j] < lo ? lo - in.measured[j] : (in.measured[j] > hi ? in.measured[j] - hi : 0.0);
            within = std::fabs(dqj) <= cfg.joint_bound_rad[j] && outside <= cfg.max_step_rad[j];
        }
        for (int i = 0; i < kDim && within; ++i) {
            double v = 0.0;
            for (int j = 0; j < n; ++j) {
                v += c.arm.first_J[j * kDim + i] * (in.measured[j] - in.programmed[j]);
            }
            (i < 3 ? lin2 : ang2) += v * v;
        }
        within = within && std::sqrt(lin2) <= cfg.takeover_linear_m && std::sqrt(ang2) <= cfg.takeover_angular_rad;
        if (!within) {
            codes.insert(RECTIFY_E_STEP_TAKEOVER);
        }
    }
    if (got != RECTIFY_OK) {
        PROP_CHECK(!codes.empty(), "a valid step was rejected: " << rectify_strerror(got));
        PROP_CHECK(c.arm.calls == (got == RECTIFY_E_STEP_TAKEOVER ? 1 : 0),
                   "a rejected step called the Jacobian callback (only the takeover check may)");
        if (!check_rejected(c, before, got, codes)) {
            return false;
        }
        if (c.m.steps > 0) {
            PROP_CHECK(std::memcmp(&out, &c.m.last_out, sizeof out) == 0,
                       "a rejected step must hand back the last good output");
        }
        return true;
    }
    PROP_CHECK(codes.empty(), "an invalid step was accepted (expected " << rectify_strerror(*codes.begin()) << ")");
    if (gap) {
        // A servo gap holds the last command and touches nothing else.
        PROP_CHECK(c.arm.calls == 0, "a servo gap step called the Jacobian callback");
        PROP_CHECK(out.state == RECTIFY_STATE_SERVO_GAP, "state " << rectify_state_name(out.state) << " after a gap of "
                                                                  << in.utime - c.m.last_step << " us");
        for (int j = 0; j < n; ++j) {
            PROP_CHECK(out.commanded[j] == c.m.last_cmd[j], "a servo gap moved joint " << j);
            PROP_CHECK(out.correction[j] == out.commanded[j] - in.programmed[j], "gap correction");
        }
        c.m.have_step = true;
        c.m.last_step = in.utime;
        c.m.steps++;
        c.m.gaps++;
        c.m.last_out = out;
        g_cov.states[out.state]++;
        PROP_CHECK(rectify_get_stats(&c.ctl)->servo_gaps == c.m.gaps, "servo gap counter");
        PROP_CHECK(rectify_get_stats(&c.ctl)->steps == c.m.steps, "step counter");
        return true;
    }

    // --- every value finite
    for (int j = 0; j < n; ++j) {
        PROP_CHECK(std::isfinite(out.commanded[j]) && std::isfinite(out.correction[j]),
                   "joint " << j << " q_C " << out.commanded[j] << " dq " << out.correction[j]);
    }
    for (int i = 0; i < kDim; ++i) {
        PROP_CHECK(std::isfinite(out.task_correction[i]) && std::isfinite(out.x_error[i]) &&
                       std::isfinite(out.integral[i]),
                   "axis " << i);
    }
    PROP_CHECK(std::isfinite(out.manipulability) && out.manipulability >= 0.0, out.manipulability);
    PROP_CHECK(std::isfinite(out.damping) && out.damping >= 0.0, out.damping);
    for (int k3 = 0; k3 < 3; ++k3) {
        PROP_CHECK(std::isfinite(out.tool_position[k3]), "tool position");
    }

    const bool fault = c.arm.failed != 0;
    const double dt = (c.m.steps > 0 ? static_cast<double>(in.utime - c.m.last_step) : cfg.servo_period_us) * 1e-6;

    // --- motion safety: the move from the command in effect is within the per-step bounds
    const bool limited = (out.limits & RECTIFY_LIMIT_COMMAND_STEP) != 0u;
    if (c.m.steps > 0 || in.has_measured) {
        double d[kMaxJ], err[kMaxJ];
        for (int j = 0; j < n; ++j) {
            const double from = c.m.steps > 0 ? c.m.last_cmd[j]
                                              : clampd(in.measured[j], cfg.joint_lower_rad[j], cfg.joint_upper_rad[j]);
            d[j] = out.commanded[j] - from;
            err[j] = 4.5e-16 * (std::fabs(from) + std::fabs(out.commanded[j]) + 1.0);
            PROP_CHECK(std::fabs(d[j]) <= cfg.max_step_rad[j] * (1 + 1e-12) + err[j],
                       "joint " << j << " moved " << d[j] << " in one step, bound " << cfg.max_step_rad[j]);
        }
        const double *J = !fault ? c.arm.last_J : (c.m.have_good_J ? c.m.good_J : nullptr);
        if (J != nullptr) {
            double lin2 = 0, ang2 = 0, rlin2 = 0, rang2 = 0;
            for (int i = 0; i < kDim; ++i) {
                double v = 0, e = 0;
                for (int j = 0; j < n; ++j) {
                    v += J[j * kDim + i] * d[j];
                    e += std::fabs(J[j * kDim + i]) * (err[j] + std::fabs(d[j]) * 1e-15);
                }
                (i < 3 ? lin2 : ang2) += v * v;
                (i < 3 ? rlin2 : rang2) += e * e;
            }
            PROP_CHECK(std::sqrt(lin2) <= cfg.max_step_linear_m * (1 + 1e-9) + std::sqrt(rlin2),
                       "the frame moved " << std::sqrt(lin2) << " m in one step, bound " << cfg.max_step_linear_m);
            PROP_CHECK(std::sqrt(ang2) <= cfg.max_step_angular_rad * (1 + 1e-9) + std::sqrt(rang2),
                       "the frame turned " << std::sqrt(ang2) << " rad in one step, bound "
                                           << cfg.max_step_angular_rad);
        }
    } else {
        PROP_CHECK(!limited, "the per-step bound acted with no command in effect");
    }

    // --- state and age
    int64_t age = -1;
    if (c.m.have_measurement) {
        age = std::max<int64_t>(0, in.utime - c.m.last_capture);
    }
    PROP_CHECK(out.sensor_age_us == age, "sensor age " << out.sensor_age_us << " expected " << age);
    if (fault) {
        PROP_CHECK(out.state == RECTIFY_STATE_KINEMATICS_FAULT, rectify_state_name(out.state));
    } else if (!c.m.enabled) {
        PROP_CHECK(out.state == RECTIFY_STATE_RAMP_OUT || out.state == RECTIFY_STATE_DISABLED,
                   rectify_state_name(out.state));
    } else if (!c.m.have_measurement) {
        PROP_CHECK(out.state == RECTIFY_STATE_WAITING, rectify_state_name(out.state));
    } else if (age <= cfg.stale_timeout_us) {
        PROP_CHECK(out.state == RECTIFY_STATE_TRACKING, rectify_state_name(out.state) << " age " << age);
    } else if (age <= cfg.ramp_out_after_us) {
        PROP_CHECK(out.state == RECTIFY_STATE_STALE, rectify_state_name(out.state) << " age " << age);
    } else {
        PROP_CHECK(out.state == RECTIFY_STATE_RAMP_OUT || out.state == RECTIFY_STATE_LOST, rectify_state_name(out.state)
                                                                                               << " age " << age);
    }
    if (out.state == RECTIFY_STATE_WAITING || out.state == RECTIFY_STATE_LOST || out.state == RECTIFY_STATE_DISABLED) {
        for (int i = 0; i < kDim; ++i) {
            PROP_CHECK(out.task_correction[i] == 0.0, rectify_state_name(out.state) << " with c != 0");
        }
    }

    // --- task correction and its envelope
    for (int i = 0; i < kDim; ++i) {
        const double v = out.task_correction[i];
        PROP_CHECK(std::fabs(v) <= cfg.task_limit[i],
                   "axis " << i << " c " << v << " beyond envelope " << cfg.task_limit[i]);
        if (!(cfg.task_axes & (1u << i))) {
            PROP_CHECK(v == 0.0, "axis " << i << " outside task_axes has c " << v);
        }
        if (out.task_limited_axes & (1u << i)) {
            PROP_CHECK(std::fabs(v) == cfg.task_limit[i], "axis " << i << " flagged but not at the envelope");
        }
    }
    PROP_CHECK((out.task_limited_axes & ~cfg.task_axes) == 0u, "limited axes outside task_axes");
    PROP_CHECK(((out.limits & RECTIFY_LIMIT_TASK_ENVELOPE) != 0) == (out.task_limited_axes != 0u),
               "envelope flag vs axes");
    PROP_CHECK((out.limits & ~0x3Fu) == 0u, "unknown limit flag");
    PROP_CHECK(((out.limits & RECTIFY_LIMIT_DAMPING) != 0) == (out.damping > 0.0) || fault,
               "damping flag " << out.limits << " vs damping " << out.damping);

    // --- joint side
    const uint32_t joint_bits = n >= 32 ? 0xFFFFFFFFu : ((1u << n) - 1u);
    PROP_CHECK((out.position_limited_joints & ~joint_bits) == 0u, "clipped bits beyond n");
    if (!fault) {
        PROP_CHECK(((out.limits & RECTIFY_LIMIT_JOINT_POSITION) != 0) == (out.position_limited_joints != 0u),
                   "position flag vs joint bits");
    }
    for (int j = 0; j < n; ++j) {
        const double lo = cfg.joint_lower_rad[j], hi = cfg.joint_upper_rad[j];
        const double qc = out.commanded[j], q = in.programmed[j], dq = out.correction[j];
        PROP_CHECK(qc >= lo && qc <= hi, "joint " << j << " q_C " << qc << " outside [" << lo << ", " << hi << "]");
        PROP_CHECK(std::fabs(qc - (q + dq)) <= 4e-16 * (std::fabs(qc) + std::fabs(q) + 1.0),
                   "joint " << j << ": q_C != q + dq");
        const bool clipped = (out.position_limited_joints >> j) & 1u;
        if (clipped) {
            PROP_CHECK(qc == lo || qc == hi, "joint " << j << " flagged as clipped but q_C is not at a limit");
        }
        if (limited) {
            continue; // the per-step bound holds the command back: checked above
        }
        if (fault) {
            const double expect = (cfg.fault_policy == RECTIFY_FAULT_HOLD_COMMAND && c.m.steps > 0)
                                      ? c.m.last_cmd[j]
                                      : clampd(q + c.m.hold_dq[j], lo, hi);
            PROP_CHECK(qc == expect, "fault step: joint " << j << " q_C " << qc << " expected " << expect);
            continue;
        }
        const double round = 4e-16 * (std::fabs(q) + std::fabs(qc) + 1.0);
        PROP_CHECK(clipped || std::fabs(dq) <= cfg.joint_bound_rad[j] * (1 + 1e-12) + round,
                   "joint " << j << " |dq| " << std::fabs(dq) << " beyond bound " << cfg.joint_bound_rad[j] << " (q "
                            << q << ", q_C " << qc << ", limits [" << lo << ", " << hi << "], previous dq "
                            << (c.m.have_good_dq ? c.m.good_dq[j] : 0.0) << ", flags 0x" << std::hex << out.limits
                            << std::dec << ")");
        const double prev = c.m.have_good_dq ? c.m.good_dq[j] : 0.0;
        const double allowed = cfg.joint_rate_rad_s[j] * dt;
        // The rate limit bounds the change of the correction between steps
        // where no position limit holds the joint: a forced push-back from a
        // limit is the limit's, and is not carried on (or ramped out) by the
        // rate limiter.
        const bool prev_clipped = (c.m.good_clipped >> j) & 1u;
        PROP_CHECK(clipped || prev_clipped || c.m.good_dq_unknown ||
                       std::fabs(dq - prev) <= allowed * (1 + 1e-9) + round,
                   "joint " << j << " |d dq| " << std::fabs(dq - prev) << " beyond rate*dt " << allowed);
    }

    // --- tool position is FK of the command
    if (cfg.forward_kinematics != nullptr && !c.arm.fk_fail_next) {
        double p[3];
        fk_eval(c.arm, out.commanded, n, p);
        for (int k3 = 0; k3 < 3; ++k3) {
            PROP_CHECK(out.tool_position[k3] == p[k3], "tool_position is not FK(q_C)");
        }
    } else {
        for (int k3 = 0; k3 < 3; ++k3) {
            PROP_CHECK(out.tool_position[k3] == 0.0, "tool_position without FK");
        }
    }

    // --- with no limit and no damping, the inverse is exact: J dq = c
    int m_rows = 0;
    for (int i = 0; i < kDim; ++i) {
        m_rows += (cfg.task_axes >> i) & 1u;
    }
    if (!fault && out.limits == 0u && n >= m_rows && out.manipulability > 0.0 &&
        out.manipulability >= cfg.manipulability_threshold) {
        // Of the step's Jacobian (the first: a second may measure the per-step bound). Hadamard
        // ratio w / prod |row|: 1 for orthogonal rows, -> 0 when ill-conditioned.
        double rows_prod = 1.0, cn = 0.0, rn = 0.0;
        for (int i = 0; i < kDim; ++i) {
            if (!(cfg.task_axes & (1u << i))) {
                continue;
            }
            double s = 0.0;
            for (int j = 0; j < n; ++j) {
                s += c.arm.first_J[j * kDim + i] * c.arm.first_J[j * kDim + i];
            }
            rows_prod *= std::sqrt(s);
        }
        const double ratio = out.manipulability / rows_prod;
        if (ratio > 1e-3) {
            // dq is reported as q_C - q, so it carries the rounding of q_C
            // (about eps |q| absolute); J maps that into the task space.
            double rounding = 0.0;
            for (int i = 0; i < kDim; ++i) {
                if (!(cfg.task_axes & (1u << i))) {
                    continue;
                }
                double v = 0.0, r_i = 0.0;
                for (int j = 0; j < n; ++j) {
                    const double Jij = c.arm.first_J[j * kDim + i];
                    v += Jij * out.correction[j];
                    r_i += std::fabs(Jij) * 2.3e-16 * (std::fabs(in.programmed[j]) + std::fabs(out.commanded[j]));
                }
                rn = std::max(rn, std::fabs(v - out.task_correction[i]));
                cn = std::max(cn, std::fabs(out.task_correction[i]));
                rounding = std::max(rounding, r_i);
            }
            g_cov.exact_inverse_checks++;
            PROP_CHECK(rn <= 1e-7 * cn + 2.0 * rounding, "J dq != c with no limit active: residual "
                                                             << rn << " |c| " << cn << " rounding " << rounding
                                                             << " hadamard " << ratio);
        }
    }

    // --- model update
    g_cov.ok_steps++;
    g_cov.states[out.state]++;
    for (int b = 0; b < 6; ++b) {
        g_cov.limits[b] += (out.limits >> b) & 1u;
    }
    c.m.step_limited += limited ? 1u : 0u;
    PROP_CHECK(rectify_get_stats(&c.ctl)->command_step_limited == c.m.step_limited, "per-step bound counter");
    if (!fault) {
        c.m.have_good_J = true;
        std::copy(c.arm.first_J, c.arm.first_J + kDim * n, c.m.good_J);
    }
    c.m.have_step = true;
    c.m.last_step = in.utime;
    c.m.steps++;
    if (fault) {
        c.m.faults++;
        if (cfg.fault_policy == RECTIFY_FAULT_HOLD_COMMAND) {
            // The held command, within the bound, is where the rate limit
            // after the fault starts from.
            c.m.have_good_dq = true;
            c.m.good_dq_unknown = limited;
            c.m.good_clipped = 0u;
            for (int j = 0; j < n; ++j) {
                c.m.good_dq[j] = clampd(out.correction[j], -cfg.joint_bound_rad[j], cfg.joint_bound_rad[j]);
            }
        }
    } else {
        c.m.have_good_dq = true;
        c.m.good_dq_unknown = limited;
        c.m.good_clipped = out.position_limited_joints;
        std::copy(out.correction, out.correction + n, c.m.good_dq);
        if (!c.m.pulse_due) {
            std::copy(out.correction, out.correction + n, c.m.hold_dq);
        }
    }
    c.m.pulse_due = false;
    std::copy(out.commanded, out.commanded + n, c.m.last_cmd);
    c.m.last_out = out;
    PROP_CHECK(rectify_get_stats(&c.ctl)->steps == c.m.steps, "step counter");
    PROP_CHECK(rectify_get_stats(&c.ctl)->kinematics_faults == c.m.faults, "fault counter");
    for (int e = 0; e < RECTIFY_E_COUNT_; ++e) {
        PROP_CHECK(rectify_get_stats(&c.ctl)->rejected[e] == c.m.rejected[e], "rejection counter " << e);
    }
    return true;
}

// A random stream of calls: 30 % measurements, 2 % gain changes, 1 % enable
// toggles, the rest servo steps. Stops at the first violated property.
bool run_stream(Case &c, int iterations)
{
    for (c.iteration = 0; c.iteration < iterations; ++c.iteration) {
        const int what = uint_(c.rng, 0, 99);
        bool ok = true;
        if (what < 30) {
            ok = do_measurement(c);
        } else if (what < 32) {
            ok = do_set_gains(c);
        } else if (what < 33) {
            c.m.enabled = !c.m.enabled;
            c.last_action = c.m.enabled ? "enable" : "disable";
            ok = rectify_set_enabled(&c.ctl, c.m.enabled ? 1 : 0) == RECTIFY_OK;
        } else {
            ok = do_step(c);
        }
        if (std::getenv("RECTIFY_PROPERTY_TRACE") != nullptr) {
            std::printf("%d: %s -> state %s limits 0x%x\n", c.iteration, c.last_action.c_str(),
                        rectify_state_name(rectify_get_last_output(&c.ctl)->state),
                        rectify_get_last_output(&c.ctl)->limits);
        }
        if (!ok) {
            return false;
        }
    }
    return true;
}

bool run_case(uint64_t seed, uint64_t offset, int iterations, bool overshoot = false)
{
    Case c(seed, offset);
    c.overshoot = overshoot;
    random_config(c);
    c.t = kT0 + uint_(c.rng, 0, 1000000);
    c.seq = chance(c.rng, 0.3) ? 0xFFFFFFFFu - static_cast<uint32_t>(uint_(c.rng, 0, 50))
                               : static_cast<uint32_t>(uint_(c.rng, 0, 1000));
    std::memset(&c.ctl, 0, sizeof c.ctl);
    const rectify_error e = rectify_init(&c.ctl, &c.cfg);
    if (e != RECTIFY_OK) {
        ADD_FAILURE() << "random configuration refused: " << rectify_strerror(e) << " at " << c.where();
        return false;
    }
    return run_stream(c, iterations);
}

} // namespace

// See the file comment for the properties and how to scale the case count.
TEST(Property, RandomArmsAndStreamsKeepTheContract)
{
    const long cases = env_long("RECTIFY_PROPERTY_CASES", 200);
    const uint64_t base = static_cast<uint64_t>(env_long("RECTIFY_PROPERTY_SEED", 20240607));
    int failures = 0;
    for (long k = 0; k < cases && failures < 5; ++k) {
        if (!run_case(base + static_cast<uint64_t>(k), 0, 1500)) {
            ++failures;
        }
    }
    std::printf("%ld cases from seed %" PRIu64 ", %d failing\n", cases, base, failures);
    EXPECT_EQ(failures, 0);
    std::printf("coverage: %ld OK steps, %ld exact-inverse checks\n  states:", g_cov.ok_steps,
                g_cov.exact_inverse_checks);
    for (int st = 0; st < RECTIFY_STATE_COUNT_; ++st) {
        std::printf(" %s=%ld", rectify_state_name(static_cast<rectify_state>(st)), g_cov.states[st]);
    }
    std::printf("\n  limits (envelope, bound, rate, position, damping, step):");
    for (int b = 0; b < 6; ++b) {
        std::printf(" %ld", g_cov.limits[b]);
    }
    std::printf("\n  rejections:");
    for (int e = 0; e < RECTIFY_E_COUNT_; ++e) {
        if (g_cov.rejected[e] > 0) {
            std::printf(" %d=%ld", e, g_cov.rejected[e]);
        }
    }
    std::printf("\n");
    if (cases >= 50) {
        for (int st = 0; st < RECTIFY_STATE_COUNT_; ++st) {
            EXPECT_GT(g_cov.states[st], 0) << "no step in state " << rectify_state_name(static_cast<rectify_state>(st));
        }
        for (int b = 0; b < 6; ++b) {
            EXPECT_GT(g_cov.limits[b], 0) << "limit flag bit " << b << " never active";
        }
        const rectify_error expected_codes[] = {
            RECTIFY_E_MEAS_MASK,         RECTIFY_E_MEAS_NONFINITE, RECTIFY_E_MEAS_IMPLAUSIBLE, RECTIFY_E_MEAS_DUPLICATE,
            RECTIFY_E_MEAS_OUT_OF_ORDER, RECTIFY_E_MEAS_FUTURE,    RECTIFY_E_STEP_NONFINITE,   RECTIFY_E_STEP_TIME,
            RECTIFY_E_CONFIG_GAIN,       RECTIFY_E_MEAS_SEQ_JUMP,  RECTIFY_E_STEP_TAKEOVER};
        for (rectify_error e : expected_codes) {
            EXPECT_GT(g_cov.rejected[e], 0) << "never rejected with " << rectify_strerror(e);
        }
        EXPECT_GT(g_cov.exact_inverse_checks, 1000);
    }
}

// The same streams on a well-behaved arm (n = 6, full rank) with every
// limit switched on, so the limit properties are exercised on every step
// rather than only where the random configuration happens to make them bind.
TEST(Property, TightLimitsNeverExceeded)
{
    const long cases = env_long("RECTIFY_PROPERTY_CASES", 200);
    const uint64_t offset = 1000003u;
    const uint64_t base = static_cast<uint64_t>(env_long("RECTIFY_PROPERTY_SEED", 20240607)) + offset;
    int failures = 0;
    for (long k = 0; k < cases / 2 + 1 && failures < 5; ++k) {
        Case c(base + static_cast<uint64_t>(k), offset);
        random_config(c);
        // override: dense arm and tight limits everywhere
        c.cfg.n_joints = 6;
        make_arm(c.rng, c.arm, 6);
        c.arm.type = DENSE;
        for (int kk = 0; kk < kDim * 6; ++kk) {
            c.arm.J0[kk] = uni(c.rng, -1, 1);
        }
        for (int i = 0; i < kDim; ++i) {
            c.cfg.task_limit[i] = std::pow(10.0, uni(c.rng, -4, -2.5));
        }
        for (int j = 0; j < 6; ++j) {
            c.cfg.joint_bound_rad[j] = std::pow(10.0, uni(c.rng, -4, -2.5));
            c.cfg.joint_rate_rad_s[j] = std::pow(10.0, uni(c.rng, -3, -1.5));
            c.cfg.joint_lower_rad[j] = c.center[j] - c.amp[j] - uni(c.rng, 0, 5e-4);
            c.cfg.joint_upper_rad[j] = c.center[j] + c.amp[j] + uni(c.rng, 0, 5e-4);
        }
        c.t = kT0;
        c.seq = 1;
        std::memset(&c.ctl, 0, sizeof c.ctl);
        ASSERT_EQ(rectify_init(&c.ctl, &c.cfg), RECTIFY_OK);
        failures += run_stream(c, 1500) ? 0 : 1;
    }
    EXPECT_EQ(failures, 0);
}

// The main property test keeps the programmed path inside the position
// limits. Here it runs past them (the limits cover 30..95 % of the path's
// swing): the same properties must hold, in particular |dq_j| <= bound_j
// wherever q_C is not at a limit.
//
// SUSPECTED LIBRARY BUG (reported; see
// LimitsJointPosition.ProgrammedPathReenteringTheLimitsIsNotDragged): after
// the path comes back inside the limits, the rate limiter carries the
// position-forced dq on, so |dq| exceeds the bound with no clip active.
TEST(Property, ProgrammedPathPastThePositionLimits)
{
    const long cases = env_long("RECTIFY_PROPERTY_CASES", 200);
    const uint64_t offset = 2000003u;
    const uint64_t base = static_cast<uint64_t>(env_long("RECTIFY_PROPERTY_SEED", 20240607)) + offset;
    int failures = 0;
    for (long k = 0; k < cases / 2 + 1 && failures < 3; ++k) {
        if (!run_case(base + static_cast<uint64_t>(k), offset, 1500, true)) {
            ++failures;
        }
    }
    EXPECT_EQ(failures, 0) << "SUSPECTED LIBRARY BUG: see the comment above this test";
}

// libFuzzer: arbitrary call sequences into librectify, checking the
// motion-safety contract of rectify.h on every call:
//  * no crash, no sanitizer report, whatever the values (NaN, inf, 1e308,
//    denormals, times going back or jumping, sequence numbers anywhere);
//  * every OK step's outputs are finite;
//  * every OK step moves the command at most max_step_rad per joint, and the
//    frame's origin at most the linear / angular bound through the Jacobian
//    the library measured it with, from the command in effect;
//  * a rejected step hands back the last good output.
// The input drives a small byte-code: a configuration, then operations.
#include <fuzzer/FuzzedDataProvider.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "rectify/rectify.h"

namespace {

constexpr int kDim = RECTIFY_TASK_DIM;
constexpr int kMaxJ = RECTIFY_MAX_JOINTS;

struct Arm {
  double J[kDim * kMaxJ] = {};
  bool q_dependent = false;
  bool fail = false;
  int calls = 0;
  double first_J[kDim * kMaxJ] = {};
  double last_J[kDim * kMaxJ] = {};
};

int jacobian(void* user, const double* q, int n, double* out) {
  Arm* a = static_cast<Arm*>(user);
  ++a->calls;
  if (a->fail) return 1;
  for (int j = 0; j < n; ++j)
    for (int r = 0; r < kDim; ++r) {
      const int k = j * kDim + r;
      out[k] = a->q_dependent ? a->J[k] * std::cos(q[j]) : a->J[k];
    }
  std::memcpy(a->last_J, out, sizeof(double) * kDim * n);
  if (a->calls == 1) std::memcpy(a->first_J, out, sizeof(double) * kDim * n);
  return 0;
}

// The seam model's forward kinematics: the tool point moves through the
// Jacobian's linear rows (so it is consistent with the Jacobian at q = 0), the
// frame turns about z with the first joint; fails with the Jacobian.
int forward(void* user, const double* q, int n, double position[3], double rotation[9]) {
  const Arm* a = static_cast<const Arm*>(user);  // (not counted in calls: those tell which Jacobian was used)
  if (a->fail) return 1;
  for (int r = 0; r < 3; ++r) {
    position[r] = 0.0;
    for (int j = 0; j < n; ++j) position[r] += a->J[j * kDim + r] * q[j];
  }
  const double c = std::cos(q[0]), s = std::sin(q[0]);
  const double rot[9] = {c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0};
  std::memcpy(rotation, rot, sizeof rot);
  return 0;
}

[[noreturn]] void violated(const char* what, double got, double bound) {
  std::fprintf(stderr, "motion-safety contract violated: %s: %.17g > %.17g\n", what, got, bound);
  std::abort();
}

// A double that is usually ordinary, sometimes anything at all.
double value(FuzzedDataProvider& in, double scale) {
  switch (in.ConsumeIntegralInRange<int>(0, 9)) {
    case 0:
      return in.ConsumeFloatingPoint<double>();  // any bit pattern's worth: NaN, inf, huge, denormal
    case 1:
      return NAN;
    case 2:
      return (in.ConsumeBool() ? 1 : -1) * INFINITY;
    default:
      return in.ConsumeFloatingPointInRange<double>(-scale, scale);
  }
}

double positive(FuzzedDataProvider& in, double lo, double hi) {
  if (in.ConsumeIntegralInRange<int>(0, 7) == 0) return INFINITY;  // "no bound": allowed, and then not checked
  return in.ConsumeFloatingPointInRange<double>(lo, hi);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzedDataProvider in(data, size);
  Arm arm;
  const int n = in.ConsumeIntegralInRange<int>(1, kMaxJ);
  rectify_config cfg;
  rectify_config_default(&cfg, n);
  cfg.jacobian = jacobian;
  cfg.user = &arm;
  arm.q_dependent = in.ConsumeBool();
  const double jscale = std::pow(10.0, in.ConsumeFloatingPointInRange<double>(-3, 3));
  for (int k = 0; k < kDim * n; ++k) arm.J[k] = in.ConsumeFloatingPointInRange<double>(-1, 1) * jscale;
  switch (in.ConsumeIntegralInRange<int>(0, 2)) {  // (one byte, as the ConsumeBool it replaced)
    case 1:
      cfg.mode = RECTIFY_MODE_PREDICTIVE;
      break;
    case 2:
      cfg.mode = RECTIFY_MODE_SEAM_MODEL;
      cfg.forward_kinematics = forward;
      cfg.seam_sensor_point_m[0] = 0.035;
      cfg.seam_direction_axes = in.ConsumeIntegralInRange<uint32_t>(0, 3) << 4;  // none, ry, rz or both
      break;
    default:
      cfg.mode = RECTIFY_MODE_PI;
  }
  cfg.proportional = in.ConsumeBool() ? RECTIFY_PROPORTIONAL_PULSE : RECTIFY_PROPORTIONAL_HOLD;
  cfg.fault_policy = in.ConsumeBool() ? RECTIFY_FAULT_HOLD_COMMAND : RECTIFY_FAULT_HOLD_CORRECTION;
  cfg.jacobian_point = in.ConsumeBool() ? RECTIFY_JACOBIAN_AT_COMMANDED : RECTIFY_JACOBIAN_AT_PROGRAMMED;
  const bool task_output = in.ConsumeIntegralInRange<int>(0, 3) == 0;
  if (task_output) {
    cfg.output = RECTIFY_OUTPUT_TASK;
    if (in.ConsumeBool()) cfg.jacobian = nullptr;  // not needed, not called
  }
  cfg.task_axes = in.ConsumeIntegralInRange<uint32_t>(1, RECTIFY_AXES_ALL);
  for (int i = 0; i < kDim; ++i) {
    cfg.kp[i] = in.ConsumeFloatingPointInRange<double>(-0.9, 10.0);
    cfg.ki[i] = in.ConsumeFloatingPointInRange<double>(0.0, 50.0);
    cfg.task_limit[i] = positive(in, 1e-5, 0.1);
    cfg.task_rate[i] = positive(in, 1e-4, 1.0);
  }
  for (int j = 0; j < n; ++j) {
    cfg.joint_bound_rad[j] = positive(in, 1e-5, 1.0);
    cfg.joint_rate_rad_s[j] = positive(in, 1e-4, 10.0);
    cfg.max_step_rad[j] = positive(in, 1e-6, 0.1);
  }
  cfg.max_step_linear_m = positive(in, 1e-7, 0.01);
  cfg.max_step_angular_rad = positive(in, 1e-6, 0.1);
  cfg.takeover_linear_m = positive(in, 1e-5, 1.0);
  cfg.max_servo_gap_us = in.ConsumeIntegralInRange<int64_t>(cfg.servo_period_us, 10 * 1000 * 1000);
  rectify_controller ctl;
  if (rectify_init(&ctl, &cfg) != RECTIFY_OK) return 0;  // a configuration the library refuses: fine

  double task_in_effect[kDim] = {};
  double in_effect[kMaxJ] = {};
  bool have_in_effect = false;
  int64_t t = in.ConsumeIntegral<int64_t>();
  uint32_t seq = in.ConsumeIntegral<uint32_t>();
  double q[kMaxJ];
  for (int j = 0; j < n; ++j) q[j] = in.ConsumeFloatingPointInRange<double>(-3, 3);
  rectify_step_output last_good{};
  bool have_good = false;
  int64_t last_ok_t = 0;  // the time of the last OK step: what the library's rate limit measures from

  while (in.remaining_bytes() > 0) {
    switch (in.ConsumeIntegralInRange<int>(0, 9)) {
      case 0:
      case 1: {  // a sensor sample
        rectify_measurement m{};
        int64_t capture = in.ConsumeIntegral<int64_t>();
        if (in.ConsumeBool() && __builtin_sub_overflow(t, in.ConsumeIntegralInRange<int64_t>(0, 500000), &capture))
          capture = INT64_MIN;
        m.capture_utime = capture;
        m.seq = in.ConsumeBool() ? ++seq : in.ConsumeIntegral<uint32_t>();
        m.valid_mask = in.ConsumeBool() ? RECTIFY_AXES_ALL : in.ConsumeIntegral<uint32_t>();
        for (int i = 0; i < kDim; ++i) m.x_error[i] = value(in, 0.05);
        rectify_submit_measurement(&ctl, &m);
        break;
      }
      case 2: {  // gains, possibly out of range
        double kp[kDim], ki[kDim];
        for (int i = 0; i < kDim; ++i) {
          kp[i] = value(in, 12.0);
          ki[i] = value(in, 80.0);
        }
        rectify_set_gains(&ctl, kp, ki);
        break;
      }
      case 3:
        rectify_set_enabled(&ctl, in.ConsumeBool());
        break;
      case 4: {  // a takeover, before the first step or not
        if (task_output) {
          double held_c[kDim];
          for (int i = 0; i < kDim; ++i) held_c[i] = value(in, 0.02);
          if (rectify_resume_task(&ctl, held_c, in.ConsumeIntegral<uint32_t>()) == RECTIFY_OK) {
            for (int i = 0; i < kDim; ++i) task_in_effect[i] = (cfg.task_axes >> i) & 1u ? held_c[i] : 0.0;
          }
          break;
        }
        double held[kMaxJ];
        for (int j = 0; j < n; ++j) held[j] = q[j] + value(in, 0.05);
        if (rectify_resume(&ctl, q, held, in.ConsumeIntegral<uint32_t>()) == RECTIFY_OK) {
          std::memcpy(in_effect, held, sizeof(double) * n);
          for (int j = 0; j < n; ++j)  // the library takes over the held joints, inside the limits
            in_effect[j] = std::fmin(std::fmax(held[j], cfg.joint_lower_rad[j]), cfg.joint_upper_rad[j]);
          have_in_effect = true;
        }
        break;
      }
      default: {  // a servo step
        const int kind = in.ConsumeIntegralInRange<int>(0, 9);
        const int64_t dt =
            kind < 6 ? cfg.servo_period_us
                     : (kind < 8 ? in.ConsumeIntegralInRange<int64_t>(-20000, 5000000) : in.ConsumeIntegral<int64_t>());
        if (__builtin_add_overflow(t, dt, &t)) t = dt < 0 ? INT64_MIN : INT64_MAX;
        for (int j = 0; j < n; ++j) {
          const int how = in.ConsumeIntegralInRange<int>(0, 19);
          q[j] += how < 16 ? in.ConsumeFloatingPointInRange<double>(-1e-3, 1e-3) : value(in, 2.0);
        }
        rectify_step_input s{};
        s.utime = t;
        std::memcpy(s.programmed, q, sizeof(double) * n);
        s.has_measured = in.ConsumeBool();
        for (int j = 0; j < n; ++j)
          s.measured[j] = (have_in_effect ? in_effect[j] : q[j]) + (in.ConsumeBool() ? 0.0 : value(in, 0.01));
        if (cfg.mode == RECTIFY_MODE_SEAM_MODEL) {  // the robot's path distance, or none
          s.has_path_distance = in.ConsumeBool();
          s.path_distance_m = value(in, 1.0);
        }
        arm.fail = in.ConsumeIntegralInRange<int>(0, 15) == 0;
        arm.calls = 0;
        rectify_step_output out;
        std::memset(&out, 0x5A, sizeof out);
        const rectify_error e = rectify_step(&ctl, &s, &out);
        for (int j = 0; j < n; ++j)
          if (!std::isfinite(q[j])) q[j] = 0.0;  // refused once (STEP_NONFINITE); the program goes on
        if (std::getenv("RECTIFY_FUZZ_TRACE")) {
          std::fprintf(stderr, "step t=%lld e=%d state=%d limits=0x%x calls=%d has_measured=%d fail=%d\n",
                       static_cast<long long>(t), e, out.state, out.limits, arm.calls, s.has_measured, arm.fail);
          for (int j = 0; j < n; ++j)
            std::fprintf(stderr, "  j%d q=%.6g meas=%.6g cmd=%.6g in_effect=%.6g\n", j, s.programmed[j], s.measured[j],
                         out.commanded[j], in_effect[j]);
        }
        if (e != RECTIFY_OK) {
          if (have_good && std::memcmp(&out, &last_good, sizeof out) != 0) violated("a rejected step's output", 1, 0);
          break;
        }
        for (int j = 0; j < n; ++j)
          if (!std::isfinite(out.commanded[j]) || !std::isfinite(out.correction[j])) violated("finite command", 1, 0);
        for (int i = 0; i < kDim; ++i)
          if (!std::isfinite(out.task_correction[i]) || !std::isfinite(out.integral[i]) ||
              !std::isfinite(out.estimate[i]))
            violated("finite task output", 1, 0);
        if (!std::isfinite(out.manipulability) || !std::isfinite(out.damping)) violated("finite manipulability", 1, 0);
        if (task_output) {
          // The robot applies the task correction: its change is what is bounded, per axis and per step.
          double lin2 = 0, ang2 = 0;
          int64_t elapsed = cfg.servo_period_us;
          if (have_good && __builtin_sub_overflow(t, last_ok_t, &elapsed)) elapsed = INT64_MAX;
          const double dt_s = static_cast<double>(elapsed) * 1e-6;
          for (int i = 0; i < kDim; ++i) {
            const double d = out.task_correction[i] - task_in_effect[i];
            (i < 3 ? lin2 : ang2) += d * d;
            if (out.state != RECTIFY_STATE_SERVO_GAP && std::fabs(d) > cfg.task_rate[i] * dt_s * (1 + 1e-9) + 1e-18)
              violated("task rate", std::fabs(d), cfg.task_rate[i] * dt_s);
          }
          if (std::sqrt(lin2) > cfg.max_step_linear_m * (1 + 1e-9) + 1e-18)
            violated("task linear step", std::sqrt(lin2), cfg.max_step_linear_m);
          if (std::sqrt(ang2) > cfg.max_step_angular_rad * (1 + 1e-9) + 1e-18)
            violated("task angular step", std::sqrt(ang2), cfg.max_step_angular_rad);
          for (int j = 0; j < n; ++j)
            if (out.commanded[j] != s.programmed[j]) violated("task output passes the program through", 1, 0);
          std::memcpy(task_in_effect, out.task_correction, sizeof task_in_effect);
          last_good = out;
          have_good = true;
          last_ok_t = t;
          break;
        }
        // Where the command came from: the command in effect, or the first step's measured joints.
        double from[kMaxJ];
        bool have_from = have_in_effect;
        if (have_from) {
          std::memcpy(from, in_effect, sizeof(double) * n);
        } else if (s.has_measured) {
          for (int j = 0; j < n; ++j)
            from[j] = std::fmin(std::fmax(s.measured[j], cfg.joint_lower_rad[j]), cfg.joint_upper_rad[j]);
          have_from = true;
        }
        if (have_from) {
          double d[kMaxJ];
          for (int j = 0; j < n; ++j) {
            d[j] = out.commanded[j] - from[j];
            const double slack = 4.5e-16 * (std::fabs(from[j]) + std::fabs(out.commanded[j]) + 1.0);
            if (std::fabs(d[j]) > cfg.max_step_rad[j] * (1 + 1e-12) + slack)
              violated("joint step", std::fabs(d[j]), cfg.max_step_rad[j]);
          }
          // The frame's move, through the Jacobian the library used: the second one if it took two,
          // and none on a fault step (the last good one then, which this harness does not track).
          if (out.state != RECTIFY_STATE_KINEMATICS_FAULT && out.state != RECTIFY_STATE_SERVO_GAP && arm.calls > 0) {
            const double* J = arm.calls >= 2 ? arm.last_J : arm.first_J;
            double lin2 = 0, ang2 = 0, e2l = 0, e2a = 0;
            for (int i = 0; i < kDim; ++i) {
              double v = 0, err = 0;
              for (int j = 0; j < n; ++j) {
                v += J[j * kDim + i] * d[j];
                err += std::fabs(J[j * kDim + i]) *
                       (4.5e-16 * (std::fabs(from[j]) + std::fabs(out.commanded[j]) + 1.0) + 1e-15 * std::fabs(d[j]));
              }
              (i < 3 ? lin2 : ang2) += v * v;
              (i < 3 ? e2l : e2a) += err * err;
            }
            if (std::sqrt(lin2) > cfg.max_step_linear_m * (1 + 1e-9) + std::sqrt(e2l))
              violated("linear step", std::sqrt(lin2), cfg.max_step_linear_m);
            if (std::sqrt(ang2) > cfg.max_step_angular_rad * (1 + 1e-9) + std::sqrt(e2a))
              violated("angular step", std::sqrt(ang2), cfg.max_step_angular_rad);
          }
        }
        std::memcpy(in_effect, out.commanded, sizeof(double) * n);
        have_in_effect = true;
        last_good = out;
        have_good = true;
        break;
      }
    }
  }
  return 0;
}

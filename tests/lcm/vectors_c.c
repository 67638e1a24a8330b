/*
 * Cross-language LCM test vectors, C side.
 *
 *   lcm_vectors_c encode <outdir>
 *       Encode the fixed instance of every rectify type to <outdir>/<type>.hex,
 *       decode each back and check every field.
 *   lcm_vectors_c decode <indir> [--checked-in]
 *       Decode <indir>/<type>.hex (written by another language, or the
 *       checked-in tests/lcm/vectors), check every field equals the fixed
 *       instance and that re-encoding gives the same bytes. --checked-in only
 *       adds the how-to-regenerate hint to a failure.
 *   lcm_vectors_c fingerprints <fingerprints.txt>
 *       Check the generated C fingerprints equal the checked-in file.
 *   lcm_vectors_c print-fingerprints
 *       Print the fingerprints in the format of fingerprints.txt.
 *
 * The fixed values are restated independently in vectors_cpp.cpp,
 * lcm_vectors.py and LcmVectors.java; keep the four in step.
 */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lcmtypes/rectify_lcmtypes.h>

#define N_JOINTS 12
#define N_ROBOT_JOINTS 6
#define MAX_BYTES 8192

static int g_failures = 0;

static void fail(const char* type, const char* what) {
  fprintf(stderr, "FAIL %s: %s\n", type, what);
  ++g_failures;
}

/* ---- the fixed instance of every type ---- */

static const double OFFSET[6] = {0.00125, -0.0008, 3.5e-05, 0.0021, -0.0174533, -1e-12};
static const double POSITION[N_JOINTS] = {
    0.5, -1.5707963267948966, 1.2, -0.35, 3.141592653589793, -2.75, 0.001, -0.001, 6.25, -6.25, 1e-09, -123.456};
static const double VELOCITY[N_JOINTS] = {0.5, -0.5, 0.25, -0.25, 0.125, -0.125, 1.0, -1.0, 2.0, -2.0, 1e-06, -3.75};
static const double CORRECTION[N_JOINTS] = {0.0001, -0.0002, 0.0003, -0.0004, 0.0005, -0.0006,
                                            0.0007, -0.0008, 0.0009, -0.001,  0.0011, -0.0012};
static const double KP[6] = {0.5, 0.5, 0.25, 0.125, -0.5, 0.75};
static const double KI[6] = {2.5, 2.5, 1.25, 0.625, 0.3125, 5.0};
static const double TRUE_ERROR[6] = {-0.0011, 0.00045, -2.5e-05, 0.0012, -0.0007, 1e-06};
static const double TOOL_POSITION[3] = {0.85, -0.125, 0.42};
static const double TASK_CORRECTION[6] = {0.000625, -0.0004, 1.75e-05, 0.00105, -0.00872665, -5e-13};
static const double INTEGRAL[6] = {-1e-05, 2e-05, -3e-05, 4e-05, -5e-05, 6e-05};
static const double MEASURED[N_ROBOT_JOINTS] = {0.25,    -1.0471975511965976, 1.5707963267948966,
                                                -0.0625, 2.356194490192345,   -3.0};
static const double PROGRAMMED[N_ROBOT_JOINTS] = {0.2505, -1.047, 1.5705, -0.063, 2.3565, -2.9995};

static char g_sensor_id[] = "sim-laser0 (look-ahead 30 mm)";
static char g_last_error[] = "measurement rejected: out of order (seq 17 < 18)";
static char g_names_storage[N_JOINTS][16];
static char* g_names[N_JOINTS];
static double g_position[N_JOINTS], g_velocity[N_JOINTS];
static double g_commanded[N_JOINTS], g_programmed[N_JOINTS], g_correction[N_JOINTS];
static double g_robot_measured[N_ROBOT_JOINTS], g_robot_programmed[N_ROBOT_JOINTS];

static void expected_seam_offset(rectify_seam_offset_t* m) {
  memset(m, 0, sizeof *m);
  m->utime = INT64_C(1700000000123456);
  m->seq = INT64_C(4294967301);
  memcpy(m->offset, OFFSET, sizeof OFFSET);
  m->valid_mask = 43;
  m->quality = 0.875;
  m->sensor_id = g_sensor_id;
}

static void expected_joint_state(rectify_joint_state_t* m) {
  int i;
  memset(m, 0, sizeof *m);
  for (i = 0; i < N_JOINTS; ++i) {
    snprintf(g_names_storage[i], sizeof g_names_storage[i], "joint_%d", i + 1);
    g_names[i] = g_names_storage[i];
  }
  memcpy(g_position, POSITION, sizeof POSITION);
  memcpy(g_velocity, VELOCITY, sizeof VELOCITY);
  m->utime = INT64_C(1700000000004000);
  m->tick = INT64_C(123456789);
  m->n = N_JOINTS;
  m->names = g_names;
  m->position = g_position;
  m->velocity = g_velocity;
  m->seq = INT64_C(9876543210);
}

static void expected_joint_command(rectify_joint_command_t* m) {
  int i;
  memset(m, 0, sizeof *m);
  for (i = 0; i < N_JOINTS; ++i) {
    g_programmed[i] = POSITION[i];
    g_correction[i] = CORRECTION[i];
    g_commanded[i] = POSITION[i] + CORRECTION[i];
  }
  m->utime = INT64_C(1700000000008000);
  m->tick = INT64_C(123456790);
  m->n = N_JOINTS;
  m->commanded = g_commanded;
  m->programmed = g_programmed;
  m->correction = g_correction;
  m->seq = 42;
}

static void expected_robot_state(rectify_robot_state_t* m) {
  memset(m, 0, sizeof *m);
  memcpy(g_robot_measured, MEASURED, sizeof MEASURED);
  memcpy(g_robot_programmed, PROGRAMMED, sizeof PROGRAMMED);
  m->utime = INT64_C(1700000000016000);
  m->tick = INT64_C(123456792);
  m->n = N_ROBOT_JOINTS;
  m->measured = g_robot_measured;
  m->programmed = g_robot_programmed;
  m->path_distance = 0.6180339887498949;
  m->has_path_distance = 1;
  m->seq = INT64_C(5000000001);
}

static void expected_params(rectify_rectify_params_t* m) {
  memset(m, 0, sizeof *m);
  m->utime = INT64_C(1700000000500000);
  m->seq = 7;
  m->enable = 1;
  m->mode = RECTIFY_RECTIFY_PARAMS_T_MODE_PREDICTIVE;
  memcpy(m->kp, KP, sizeof KP);
  memcpy(m->ki, KI, sizeof KI);
}

static void expected_sim_truth(rectify_sim_truth_t* m) {
  memset(m, 0, sizeof *m);
  m->utime = INT64_C(1700000000012000);
  m->seq = INT64_C(3000000000);
  m->tick = INT64_C(123456791);
  memcpy(m->true_error, TRUE_ERROR, sizeof TRUE_ERROR);
  m->path_distance = 0.3375;
  memcpy(m->tool_position, TOOL_POSITION, sizeof TOOL_POSITION);
}

static void expected_status(rectify_rectify_status_t* m) {
  memset(m, 0, sizeof *m);
  m->utime = INT64_C(1700000000008000);
  m->seq = INT64_MAX;
  m->tick = INT64_C(123456790);
  m->state = RECTIFY_RECTIFY_STATUS_T_STATE_KINEMATICS_FAULT;
  m->enabled = 0;
  m->mode = RECTIFY_RECTIFY_PARAMS_T_MODE_PREDICTIVE;
  memcpy(m->x_error, OFFSET, sizeof OFFSET);
  memcpy(m->task_correction, TASK_CORRECTION, sizeof TASK_CORRECTION);
  memcpy(m->integral, INTEGRAL, sizeof INTEGRAL);
  m->limits = RECTIFY_RECTIFY_STATUS_T_LIMIT_TASK_ENVELOPE | RECTIFY_RECTIFY_STATUS_T_LIMIT_JOINT_BOUND |
              RECTIFY_RECTIFY_STATUS_T_LIMIT_JOINT_RATE | RECTIFY_RECTIFY_STATUS_T_LIMIT_JOINT_POSITION |
              RECTIFY_RECTIFY_STATUS_T_LIMIT_DAMPING;
  m->task_limited_axes = 33;
  m->position_limited_joints = 2049;
  m->manipulability = 0.0123;
  m->damping = 0.045;
  memcpy(m->tool_position, TOOL_POSITION, sizeof TOOL_POSITION);
  m->sensor_age_us = -1;
  m->measurements_accepted = 1001;
  m->measurements_empty = 3;
  m->rejected_nonfinite = 1;
  m->rejected_implausible = 2;
  m->rejected_duplicate = 4;
  m->rejected_out_of_order = 5;
  m->rejected_future = 6;
  m->rejected_mask = 7;
  m->rejected_wrong_length = 8;
  m->rejected_stale = 9;
  m->steps = INT64_C(10000000000);
  m->step_errors = 11;
  m->kinematics_faults = 12;
  m->last_error = g_last_error;
  m->last_error_utime = INT64_MIN;
  m->rejected_malformed = INT64_C(1099511627776);
  m->rejected_jump = 14;
  m->rejected_params = 15;
  m->rejected_seq_jump = 16;
  m->servo_gaps = 17;
  m->command_step_limited = 18;
  m->robot_link = RECTIFY_RECTIFY_STATUS_T_ROBOT_REFUSED;
  m->deadline_misses = 19;
  m->worst_lateness_us = 20000;
  m->robot_timeouts = 21;
  m->foreign_commands = 22;
  m->rejected_other_sensor = 23;
  m->seam_flags = 0x21;
  m->seam_points = 24;
  m->seam_overflows = 25;
  m->seam_unplaced = 26;
  m->path_jumps = 27;
  m->robot_period_us = 4000.25;
  m->tick_rate_off = 28;
}

/* ---- field comparison (doubles bit-exact) ---- */

static const char* g_type = "";

static void check_i64(const char* field, int64_t got, int64_t want) {
  if (got != want) {
    char buf[256];
    snprintf(buf, sizeof buf, "%s = %" PRId64 ", expected %" PRId64, field, got, want);
    fail(g_type, buf);
  }
}

static void check_f64s(const char* field, const double* got, const double* want, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (memcmp(&got[i], &want[i], sizeof(double)) != 0) {
      char buf[256];
      if (n == 1)
        snprintf(buf, sizeof buf, "%s = %.17g, expected %.17g", field, got[i], want[i]);
      else
        snprintf(buf, sizeof buf, "%s[%d] = %.17g, expected %.17g", field, i, got[i], want[i]);
      fail(g_type, buf);
    }
  }
}

static void check_str(const char* field, const char* got, const char* want) {
  if (got == NULL || strcmp(got, want) != 0) {
    char buf[512];
    snprintf(buf, sizeof buf, "%s = \"%s\", expected \"%s\"", field, got ? got : "(null)", want);
    fail(g_type, buf);
  }
}

#define CHECK_I(f) check_i64(#f, (int64_t)got->f, (int64_t)want->f)
#define CHECK_A(f, n) check_f64s(#f, got->f, want->f, (n))

static void compare_seam_offset(const rectify_seam_offset_t* got, const rectify_seam_offset_t* want) {
  CHECK_I(utime);
  CHECK_I(seq);
  CHECK_A(offset, 6);
  CHECK_I(valid_mask);
  check_f64s("quality", &got->quality, &want->quality, 1);
  check_str("sensor_id", got->sensor_id, want->sensor_id);
}

static void compare_joint_state(const rectify_joint_state_t* got, const rectify_joint_state_t* want) {
  int i;
  CHECK_I(utime);
  CHECK_I(tick);
  CHECK_I(n);
  if (got->n != want->n) return;
  for (i = 0; i < want->n; ++i) {
    char field[32];
    snprintf(field, sizeof field, "names[%d]", i);
    check_str(field, got->names[i], want->names[i]);
  }
  CHECK_A(position, want->n);
  CHECK_A(velocity, want->n);
  CHECK_I(seq);
}

static void compare_joint_command(const rectify_joint_command_t* got, const rectify_joint_command_t* want) {
  CHECK_I(utime);
  CHECK_I(tick);
  CHECK_I(n);
  if (got->n != want->n) return;
  CHECK_A(commanded, want->n);
  CHECK_A(programmed, want->n);
  CHECK_A(correction, want->n);
  CHECK_I(seq);
}

static void compare_robot_state(const rectify_robot_state_t* got, const rectify_robot_state_t* want) {
  CHECK_I(utime);
  CHECK_I(tick);
  CHECK_I(n);
  if (got->n != want->n) return;
  CHECK_A(measured, want->n);
  CHECK_A(programmed, want->n);
  check_f64s("path_distance", &got->path_distance, &want->path_distance, 1);
  CHECK_I(has_path_distance);
  CHECK_I(seq);
}

static void compare_params(const rectify_rectify_params_t* got, const rectify_rectify_params_t* want) {
  CHECK_I(utime);
  CHECK_I(seq);
  CHECK_I(enable);
  CHECK_I(mode);
  CHECK_A(kp, 6);
  CHECK_A(ki, 6);
}

static void compare_sim_truth(const rectify_sim_truth_t* got, const rectify_sim_truth_t* want) {
  CHECK_I(utime);
  CHECK_I(seq);
  CHECK_I(tick);
  CHECK_A(true_error, 6);
  check_f64s("path_distance", &got->path_distance, &want->path_distance, 1);
  CHECK_A(tool_position, 3);
}

static void compare_status(const rectify_rectify_status_t* got, const rectify_rectify_status_t* want) {
  CHECK_I(utime);
  CHECK_I(seq);
  CHECK_I(tick);
  CHECK_I(state);
  CHECK_I(enabled);
  CHECK_I(mode);
  CHECK_A(x_error, 6);
  CHECK_A(task_correction, 6);
  CHECK_A(integral, 6);
  CHECK_I(limits);
  CHECK_I(task_limited_axes);
  CHECK_I(position_limited_joints);
  check_f64s("manipulability", &got->manipulability, &want->manipulability, 1);
  check_f64s("damping", &got->damping, &want->damping, 1);
  CHECK_A(tool_position, 3);
  CHECK_I(sensor_age_us);
  CHECK_I(measurements_accepted);
  CHECK_I(measurements_empty);
  CHECK_I(rejected_nonfinite);
  CHECK_I(rejected_implausible);
  CHECK_I(rejected_duplicate);
  CHECK_I(rejected_out_of_order);
  CHECK_I(rejected_future);
  CHECK_I(rejected_mask);
  CHECK_I(rejected_wrong_length);
  CHECK_I(rejected_stale);
  CHECK_I(steps);
  CHECK_I(step_errors);
  CHECK_I(kinematics_faults);
  check_str("last_error", got->last_error, want->last_error);
  CHECK_I(last_error_utime);
  CHECK_I(rejected_malformed);
  CHECK_I(rejected_jump);
  CHECK_I(rejected_params);
  CHECK_I(rejected_seq_jump);
  CHECK_I(servo_gaps);
  CHECK_I(command_step_limited);
  CHECK_I(robot_link);
  CHECK_I(deadline_misses);
  CHECK_I(worst_lateness_us);
  CHECK_I(robot_timeouts);
  CHECK_I(foreign_commands);
  CHECK_I(rejected_other_sensor);
  CHECK_I(seam_flags);
  CHECK_I(seam_points);
  CHECK_I(seam_overflows);
  CHECK_I(seam_unplaced);
  CHECK_I(path_jumps);
  check_f64s("robot_period_us", &got->robot_period_us, &want->robot_period_us, 1);
  CHECK_I(tick_rate_off);
}

/* ---- hex files ---- */

static int write_hex(const char* path, const unsigned char* buf, int len) {
  int i;
  FILE* f;
  remove(path); /* never leave an old vector behind if writing fails */
  f = fopen(path, "w");
  if (!f) {
    perror(path);
    return -1;
  }
  for (i = 0; i < len; ++i) fprintf(f, "%02x", buf[i]);
  fputc('\n', f);
  return fclose(f) == 0 ? 0 : -1;
}

/* Returns the byte count, or -1 (missing file, bad hex). */
static int read_hex(const char* path, unsigned char* buf, int maxlen) {
  int len = 0, hi = -1, c;
  FILE* f = fopen(path, "r");
  if (!f) {
    perror(path);
    return -1;
  }
  while ((c = fgetc(f)) != EOF) {
    int v;
    if (c == '\n' || c == '\r' || c == ' ') continue;
    if (c >= '0' && c <= '9')
      v = c - '0';
    else if (c >= 'a' && c <= 'f')
      v = c - 'a' + 10;
    else if (c >= 'A' && c <= 'F')
      v = c - 'A' + 10;
    else {
      fprintf(stderr, "%s: not a hex digit: '%c'\n", path, c);
      fclose(f);
      return -1;
    }
    if (hi < 0) {
      hi = v;
    } else {
      if (len >= maxlen) {
        fprintf(stderr, "%s: longer than %d bytes\n", path, maxlen);
        fclose(f);
        return -1;
      }
      buf[len++] = (unsigned char)(hi * 16 + v);
      hi = -1;
    }
  }
  fclose(f);
  if (hi >= 0) {
    fprintf(stderr, "%s: odd number of hex digits\n", path);
    return -1;
  }
  return len;
}

/* ---- per-type driver ---- */

typedef struct type_ops {
  const char* name; /* file stem and LCM type name without the package */
  int64_t (*hash)(void);
  void (*expected)(void* msg);
  int (*encode)(void* buf, int offset, int maxlen, const void* msg);
  int (*decode)(const void* buf, int offset, int maxlen, void* msg);
  int (*cleanup)(void* msg);
  void (*compare)(const void* got, const void* want);
  size_t size;
} type_ops;

/* Thin wrappers so that each type fits one table row. */
#define OPS(T, stem, exp_fn, cmp_fn)                                                                       \
  static void exp_##stem(void* m) { exp_fn((T*)m); }                                                       \
  static int enc_##stem(void* b, int o, int n, const void* m) { return T##_encode(b, o, n, (const T*)m); } \
  static int dec_##stem(const void* b, int o, int n, void* m) { return T##_decode(b, o, n, (T*)m); }       \
  static int cln_##stem(void* m) { return T##_decode_cleanup((T*)m); }                                     \
  static void cmp_##stem(const void* g, const void* w) { cmp_fn((const T*)g, (const T*)w); }

OPS(rectify_seam_offset_t, seam_offset_t, expected_seam_offset, compare_seam_offset)
OPS(rectify_joint_state_t, joint_state_t, expected_joint_state, compare_joint_state)
OPS(rectify_joint_command_t, joint_command_t, expected_joint_command, compare_joint_command)
OPS(rectify_robot_state_t, robot_state_t, expected_robot_state, compare_robot_state)
OPS(rectify_rectify_status_t, rectify_status_t, expected_status, compare_status)
OPS(rectify_rectify_params_t, rectify_params_t, expected_params, compare_params)
OPS(rectify_sim_truth_t, sim_truth_t, expected_sim_truth, compare_sim_truth)

#define ROW(T, stem) \
  { #stem, __##T##_get_hash, exp_##stem, enc_##stem, dec_##stem, cln_##stem, cmp_##stem, sizeof(T) }

static const type_ops TYPES[] = {
    ROW(rectify_joint_command_t, joint_command_t),   ROW(rectify_joint_state_t, joint_state_t),
    ROW(rectify_rectify_params_t, rectify_params_t), ROW(rectify_rectify_status_t, rectify_status_t),
    ROW(rectify_robot_state_t, robot_state_t),       ROW(rectify_seam_offset_t, seam_offset_t),
    ROW(rectify_sim_truth_t, sim_truth_t),
};
#define N_TYPES ((int)(sizeof TYPES / sizeof TYPES[0]))

/* Union big enough for any message struct. */
typedef union any_msg {
  rectify_seam_offset_t a;
  rectify_joint_state_t b;
  rectify_joint_command_t c;
  rectify_rectify_status_t d;
  rectify_rectify_params_t e;
  rectify_sim_truth_t f;
  rectify_robot_state_t g;
} any_msg;

/* Decode `bytes`, compare with the fixed instance, re-encode and compare bytes. */
static void check_bytes(const type_ops* t, const unsigned char* bytes, int len, const char* origin) {
  any_msg want, got;
  unsigned char again[MAX_BYTES];
  int n, m;
  char buf[512];

  g_type = t->name;
  t->expected(&want);
  memset(&got, 0, sizeof got);
  n = t->decode(bytes, 0, len, &got);
  if (n < 0) {
    snprintf(buf, sizeof buf, "%s: decode failed (%d; wrong fingerprint or truncated)", origin, n);
    fail(t->name, buf);
    return;
  }
  if (n != len) {
    snprintf(buf, sizeof buf, "%s: decode used %d of %d bytes", origin, n, len);
    fail(t->name, buf);
  }
  t->compare(&got, &want);
  m = t->encode(again, 0, MAX_BYTES, &got);
  if (m != len || memcmp(again, bytes, (size_t)len) != 0) {
    snprintf(buf, sizeof buf, "%s: re-encoding the decoded message gives different bytes", origin);
    fail(t->name, buf);
  }
  t->cleanup(&got);
}

static int cmd_encode(const char* outdir) {
  int i;
  for (i = 0; i < N_TYPES; ++i) {
    const type_ops* t = &TYPES[i];
    any_msg msg;
    unsigned char bytes[MAX_BYTES];
    char path[4096];
    int len;

    g_type = t->name;
    t->expected(&msg);
    len = t->encode(bytes, 0, MAX_BYTES, &msg);
    if (len <= 0) {
      fail(t->name, "encode failed");
      continue;
    }
    snprintf(path, sizeof path, "%s/%s.hex", outdir, t->name);
    if (write_hex(path, bytes, len) != 0) {
      fail(t->name, "cannot write the hex file");
      continue;
    }
    check_bytes(t, bytes, len, "C self-round-trip");
    printf("%-18s %5d bytes -> %s\n", t->name, len, path);
  }
  return g_failures ? 1 : 0;
}

static int cmd_decode(const char* indir, int checked_in) {
  int i;
  for (i = 0; i < N_TYPES; ++i) {
    const type_ops* t = &TYPES[i];
    unsigned char bytes[MAX_BYTES];
    char path[4096];
    int len;
    snprintf(path, sizeof path, "%s/%s.hex", indir, t->name);
    len = read_hex(path, bytes, MAX_BYTES);
    if (len < 0) {
      fail(t->name, "cannot read the hex file");
      continue;
    }
    check_bytes(t, bytes, len, path);
    if (g_failures && checked_in && i == N_TYPES - 1)
      fprintf(stderr,
              "The checked-in vectors no longer match the C encoding. If the type or the test\n"
              "values changed on purpose, update the fixed values in all four languages\n"
              "(vectors_c.c, vectors_cpp.cpp, lcm_vectors.py, LcmVectors.java), then regenerate:\n"
              "  <build>/tests/lcm/lcm_vectors_c encode %s\n",
              indir);
    if (!g_failures)
      printf("%-18s %5d bytes from %s: every field as expected, re-encodes identically\n", t->name, len, path);
  }
  return g_failures ? 1 : 0;
}

static void print_fingerprints(FILE* f) {
  int i;
  fputs(
      "# 64-bit LCM fingerprints of the rectify types: the 8 bytes (big-endian) that\n"
      "# start every encoded message, the LCM_FINGERPRINT lcm-spy looks classes up by.\n"
      "# Checked by the lcm tests in C, C++, Python and Java. A difference means the\n"
      "# wire format changed: if deliberate, regenerate this file with\n"
      "#   <build>/tests/lcm/lcm_vectors_c print-fingerprints > tests/lcm/fingerprints.txt\n"
      "# and update every consumer of the type.\n",
      f);
  for (i = 0; i < N_TYPES; ++i) fprintf(f, "rectify.%s 0x%016" PRIx64 "\n", TYPES[i].name, (uint64_t)TYPES[i].hash());
}

static int cmd_fingerprints(const char* file) {
  char line[512];
  int seen[N_TYPES] = {0};
  int i;
  FILE* f = fopen(file, "r");
  if (!f) {
    perror(file);
    return 1;
  }
  while (fgets(line, sizeof line, f)) {
    char name[256];
    unsigned long long fp;
    if (line[0] == '#' || line[0] == '\n') continue;
    if (sscanf(line, "%255s %llx", name, &fp) != 2) {
      fprintf(stderr, "%s: cannot parse line: %s", file, line);
      ++g_failures;
      continue;
    }
    for (i = 0; i < N_TYPES; ++i) {
      char full[256];
      snprintf(full, sizeof full, "rectify.%s", TYPES[i].name);
      if (strcmp(full, name) == 0) break;
    }
    if (i == N_TYPES) {
      fprintf(stderr, "FAIL %s: listed in %s but not generated\n", name, file);
      ++g_failures;
      continue;
    }
    seen[i] = 1;
    if ((uint64_t)TYPES[i].hash() != (uint64_t)fp) {
      fprintf(stderr,
              "FAIL %s: fingerprint 0x%016" PRIx64
              " but %s says 0x%016llx.\n"
              "  The wire format of %s changed. If that is deliberate, update %s\n"
              "  (lcm_vectors_c print-fingerprints) and every consumer of the type.\n",
              name, (uint64_t)TYPES[i].hash(), file, fp, name, file);
      ++g_failures;
    }
  }
  fclose(f);
  for (i = 0; i < N_TYPES; ++i) {
    if (!seen[i]) {
      fprintf(stderr, "FAIL rectify.%s: missing from %s (add: rectify.%s 0x%016" PRIx64 ")\n", TYPES[i].name, file,
              TYPES[i].name, (uint64_t)TYPES[i].hash());
      ++g_failures;
    }
  }
  if (!g_failures) printf("all %d C fingerprints match %s\n", N_TYPES, file);
  return g_failures ? 1 : 0;
}

static int usage(void) {
  fprintf(stderr,
          "usage: lcm_vectors_c encode <outdir>\n"
          "       lcm_vectors_c decode <indir> [--checked-in]\n"
          "       lcm_vectors_c fingerprints <fingerprints.txt>\n"
          "       lcm_vectors_c print-fingerprints\n");
  return 2;
}

int main(int argc, char** argv) {
  if (argc == 3 && strcmp(argv[1], "encode") == 0) return cmd_encode(argv[2]);
  if (argc == 3 && strcmp(argv[1], "decode") == 0) return cmd_decode(argv[2], 0);
  if (argc == 4 && strcmp(argv[1], "decode") == 0 && strcmp(argv[3], "--checked-in") == 0)
    return cmd_decode(argv[2], 1);
  if (argc == 3 && strcmp(argv[1], "fingerprints") == 0) return cmd_fingerprints(argv[2]);
  if (argc == 2 && strcmp(argv[1], "print-fingerprints") == 0) {
    print_fingerprints(stdout);
    return 0;
  }
  return usage();
}

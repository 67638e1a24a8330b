#include "er10l_analytic.h"

#include <math.h>

/* Joint origins (m) in the parent frame and axes, as in urdf/er10l_c10.urdf. */
static const double origin[6][3] = {{0.0, 0.0, 0.430}, {0.180, 0.0, 0.0}, {0.0, 0.0, 0.580},
                                    {0.0, 0.0, 0.160}, {0.640, 0.0, 0.0}, {0.116, 0.0, 0.0}};
static const double axis[6][3] = {{0, 0, 1}, {0, -1, 0}, {0, -1, 0}, {1, 0, 0}, {0, -1, 0}, {1, 0, 0}};

/* r = r * Rot(axis, angle), row-major 3x3. */
static void rotate(double r[9], const double a[3], double angle) {
  const double c = cos(angle), s = sin(angle), v = 1.0 - c;
  const double m[9] = {a[0] * a[0] * v + c,        a[0] * a[1] * v - a[2] * s, a[0] * a[2] * v + a[1] * s,
                       a[1] * a[0] * v + a[2] * s, a[1] * a[1] * v + c,        a[1] * a[2] * v - a[0] * s,
                       a[2] * a[0] * v - a[1] * s, a[2] * a[1] * v + a[0] * s, a[2] * a[2] * v + c};
  double t[9];
  int i, j;
  for (i = 0; i < 3; ++i) {
    for (j = 0; j < 3; ++j) {
      t[i * 3 + j] = r[i * 3 + 0] * m[0 * 3 + j] + r[i * 3 + 1] * m[1 * 3 + j] + r[i * 3 + 2] * m[2 * 3 + j];
    }
  }
  for (i = 0; i < 9; ++i) {
    r[i] = t[i];
  }
}

/* Walk the chain once; record each joint's world axis and position. */
static void chain(const double* q, double z[6][3], double p[6][3], double tip[3], double rot[9]) {
  double r[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  double pos[3] = {0, 0, 0};
  int i, k;
  for (i = 0; i < 6; ++i) {
    for (k = 0; k < 3; ++k) {
      pos[k] += r[k * 3 + 0] * origin[i][0] + r[k * 3 + 1] * origin[i][1] + r[k * 3 + 2] * origin[i][2];
    }
    for (k = 0; k < 3; ++k) {
      z[i][k] = r[k * 3 + 0] * axis[i][0] + r[k * 3 + 1] * axis[i][1] + r[k * 3 + 2] * axis[i][2];
      p[i][k] = pos[k];
    }
    rotate(r, axis[i], q[i]);
  }
  for (k = 0; k < 3; ++k) {
    tip[k] = pos[k];
  }
  for (k = 0; k < 9; ++k) {
    rot[k] = r[k];
  }
}

void er10l_forward(const double* q, double position[3], double rotation[9]) {
  double z[6][3], p[6][3];
  chain(q, z, p, position, rotation);
}

int er10l_jacobian_tool(void* user, const double* q, int n, double* jacobian) {
  double z[6][3], p[6][3], tip[3], r[9];
  int j, k;
  (void)user;
  if (n != 6) {
    return -1;
  }
  chain(q, z, p, tip, r);
  for (j = 0; j < 6; ++j) {
    const double d[3] = {tip[0] - p[j][0], tip[1] - p[j][1], tip[2] - p[j][2]};
    const double lin[3] = {z[j][1] * d[2] - z[j][2] * d[1], z[j][2] * d[0] - z[j][0] * d[2],
                           z[j][0] * d[1] - z[j][1] * d[0]};
    /* Express in the flange frame: R^T v. */
    for (k = 0; k < 3; ++k) {
      jacobian[j * 6 + k] = r[0 * 3 + k] * lin[0] + r[1 * 3 + k] * lin[1] + r[2 * 3 + k] * lin[2];
      jacobian[j * 6 + 3 + k] = r[0 * 3 + k] * z[j][0] + r[1 * 3 + k] * z[j][1] + r[2 * 3 + k] * z[j][2];
    }
  }
  return 0;
}

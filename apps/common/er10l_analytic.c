#include "er10l_analytic.h"

#include <math.h>

/* The joint table of urdf/er10l_c10.urdf: each joint's origin in its parent
 * frame lies on one coordinate axis (index, length in m), and each joint's
 * axis is a coordinate axis (index, sign). */
static const int origin_axis[6] = {2, 0, 2, 2, 0, 0};
static const double origin_length[6] = {0.430, 0.180, 0.580, 0.160, 0.640, 0.116};
static const int axis_index[6] = {2, 1, 1, 0, 1, 0};
static const double axis_sign[6] = {1, -1, -1, 1, -1, 1};

/* A rotation about coordinate axis k by angle mixes only the other two
 * columns of r (row-major 3x3): a fraction of a full product's cost. */
static void rotate_about_axis(double r[9], const int k, const double angle) {
  const int a = (k + 1) % 3, b = (k + 2) % 3;
  const double c = cos(angle), s = sin(angle);
  int row;
  for (row = 0; row < 3; ++row) {
    const double ra = r[row * 3 + a], rb = r[row * 3 + b];
    r[row * 3 + a] = c * ra + s * rb;
    r[row * 3 + b] = c * rb - s * ra;
  }
}

void er10l_forward(const double* q, double position[3], double rotation[9]) {
  int i, k;
  for (k = 0; k < 9; ++k) {
    rotation[k] = (k % 4 == 0) ? 1.0 : 0.0;
  }
  for (k = 0; k < 3; ++k) {
    position[k] = 0.0;
  }
  for (i = 0; i < 6; ++i) {
    for (k = 0; k < 3; ++k) {
      position[k] += origin_length[i] * rotation[k * 3 + origin_axis[i]];
    }
    rotate_about_axis(rotation, axis_index[i], axis_sign[i] * q[i]);
  }
}

/* One joint of the backward walk from the flange: write joint j's column,
 * then move m (R_flange^T R_j) and d (tip - p_j, flange frame) to joint
 * j - 1. In the flange frame the walk never needs the base, so joint 1's
 * angle is not evaluated and no final R^T is applied. */
static inline void flange_column(const int j, const double q_j, const int last, double m[9], double d[3],
                                 double* column) {
  const int k = axis_index[j], a = (k + 1) % 3, b = (k + 2) % 3;
  const double sg = axis_sign[j];
  double c, s;
  int row;
  for (row = 0; row < 3; ++row) {
    column[3 + row] = sg * m[row * 3 + k];
  }
  column[0] = column[4] * d[2] - column[5] * d[1];
  column[1] = column[5] * d[0] - column[3] * d[2];
  column[2] = column[3] * d[1] - column[4] * d[0];
  if (last) {
    return;
  }
  /* m <- m Rot(axis_j, q_j)^T = m Rot(e_k, -sign q_j) */
  c = cos(q_j);
  s = -sg * sin(q_j);
  for (row = 0; row < 3; ++row) {
    const double ma = m[row * 3 + a], mb = m[row * 3 + b];
    m[row * 3 + a] = c * ma + s * mb;
    m[row * 3 + b] = c * mb - s * ma;
  }
  /* p_j = p_{j-1} + R_{j-1} origin_j; each origin lies on one axis */
  for (row = 0; row < 3; ++row) {
    d[row] += origin_length[j] * m[row * 3 + origin_axis[j]];
  }
}

/* Joint 6, where the walk starts: m is the identity and d zero (the tip is
 * joint 6's origin), so its column is its axis alone and m one rotation,
 * written out rather than multiplied through zeros and ones. */
static inline void flange_start(const double q_6, double m[9], double d[3], double* column) {
  const int j = 5, k = axis_index[j], a = (k + 1) % 3, b = (k + 2) % 3;
  const double sg = axis_sign[j];
  const double c = cos(q_6), s = -sg * sin(q_6);
  int row;
  for (row = 0; row < 3; ++row) {
    column[row] = 0.0;
    column[3 + row] = row == k ? sg : 0.0;
  }
  /* m <- I Rot(e_k, -sign q_6): rows a and b of the identity, mixed */
  for (row = 0; row < 9; ++row) {
    m[row] = 0.0;
  }
  m[k * 3 + k] = 1.0;
  m[a * 3 + a] = c;
  m[a * 3 + b] = -s;
  m[b * 3 + a] = s;
  m[b * 3 + b] = c;
  for (row = 0; row < 3; ++row) {
    d[row] = origin_length[j] * m[row * 3 + origin_axis[j]];
  }
}

int er10l_jacobian_tool(void* user, const double* q, int n, double* jacobian) {
  double m[9], d[3];
  (void)user;
  if (n != 6) {
    return -1;
  }
  /* unrolled, so that each joint's axis and origin are constants */
  flange_start(q[5], m, d, jacobian + 30);
  flange_column(4, q[4], 0, m, d, jacobian + 24);
  flange_column(3, q[3], 0, m, d, jacobian + 18);
  flange_column(2, q[2], 0, m, d, jacobian + 12);
  flange_column(1, q[1], 0, m, d, jacobian + 6);
  flange_column(0, q[0], 1, m, d, jacobian);
  return 0;
}

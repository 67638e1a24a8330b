/*
 * Hand-written geometric Jacobian of the estimated ER10L-C10 chain (the
 * joint table of urdf/er10l_c10.urdf, an estimate from the maker's ER15-1400
 * and 10 kg peers: docs/method.md section 12), for the benchmark
 * and examples: no URDF, no Eigen, so it measures the floor. Expressed in
 * the link_6 (flange) frame, linear rows first.
 */
#ifndef RECTIFY_APPS_ER10L_ANALYTIC_H
#define RECTIFY_APPS_ER10L_ANALYTIC_H

#ifdef __cplusplus
extern "C" {
#endif

/* rectify_jacobian_fn-compatible; user is ignored; n must be 6. */
int er10l_jacobian_tool(void* user, const double* q, int n, double* jacobian);

/* Flange position (m) and rotation (row-major) in base_link. */
void er10l_forward(const double* q, double position[3], double rotation[9]);

#ifdef __cplusplus
}
#endif

#endif

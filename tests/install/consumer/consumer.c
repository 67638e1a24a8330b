/* Minimal vendor-controller use of librectify: init, one sample, one step. */
#include <rectify/rectify.h>
#include <stdio.h>
#include <string.h>

static int identity(void *user, const double *q, int n, double *jac)
{
    int j, r;
    (void)user;
    (void)q;
    for (j = 0; j < n; ++j) {
        for (r = 0; r < 6; ++r) {
            jac[j * 6 + r] = r == j ? 1.0 : 0.0;
        }
    }
    return 0;
}

int main(void)
{
    rectify_config cfg;
    rectify_controller ctl;
    rectify_measurement m;
    rectify_step_input in;
    rectify_step_output out;
    rectify_error e;
    rectify_config_default(&cfg, 6);
    cfg.jacobian = identity;
    if ((e = rectify_init(&ctl, &cfg)) != RECTIFY_OK) {
        printf("init: %s\n", rectify_strerror(e));
        return 1;
    }
    memset(&m, 0, sizeof m);
    memset(&in, 0, sizeof in);
    m.capture_utime = 0;
    m.valid_mask = RECTIFY_AXIS_Y;
    m.x_error[1] = 0.001;
    rectify_submit_measurement(&ctl, &m);
    in.utime = 4000;
    if ((e = rectify_step(&ctl, &in, &out)) != RECTIFY_OK || out.state != RECTIFY_STATE_TRACKING ||
        !(out.correction[1] > 0.0)) {
        printf("step: %s, state %s\n", rectify_strerror(e), rectify_state_name(out.state));
        return 1;
    }
    printf("rectify %s (%s): dq_y = %.3g rad\n", rectify_version(), RECTIFY_VERSION_STRING, out.correction[1]);
    return 0;
}

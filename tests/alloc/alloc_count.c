/*
 * Fails if librectify allocates. Interposes the C allocator (glibc exports
 * __libc_malloc and friends) and counts calls made while library functions
 * run: init, measurements (good and bad), steps across every state.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "rectify/rectify.h"

extern void *__libc_malloc(size_t size);
extern void *__libc_calloc(size_t n, size_t size);
extern void *__libc_realloc(void *p, size_t size);
extern void *__libc_memalign(size_t alignment, size_t size);
extern void __libc_free(void *p);

static int counting = 0;
static long allocations = 0;

void *malloc(size_t size)
{
    allocations += counting;
    return __libc_malloc(size);
}
void *calloc(size_t n, size_t size)
{
    allocations += counting;
    return __libc_calloc(n, size);
}
void *realloc(void *p, size_t size)
{
    allocations += counting;
    return __libc_realloc(p, size);
}
void *memalign(size_t alignment, size_t size)
{
    allocations += counting;
    return __libc_memalign(alignment, size);
}
int posix_memalign(void **out, size_t alignment, size_t size)
{
    allocations += counting;
    *out = __libc_memalign(alignment, size);
    return *out ? 0 : 12;
}
void *aligned_alloc(size_t alignment, size_t size)
{
    allocations += counting;
    return __libc_memalign(alignment, size);
}
void free(void *p)
{
    allocations += counting && p != NULL;
    __libc_free(p);
}

static int jacobian(void *user, const double *q, int n, double *jac)
{
    int j, r;
    (void)user;
    for (j = 0; j < n; ++j) {
        for (r = 0; r < 6; ++r) {
            jac[j * 6 + r] = (r == j % 6 ? 1.0 : 0.1) + 0.01 * sin(q[j]);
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
    double kp[6] = {0.1, 0.1, 0.1, 0, 0, 0}, ki[6] = {3, 3, 3, 1, 1, 1};
    long k;

    /* Self-check: the interposer must see an allocation, or the test proves nothing. */
    {
        void *volatile probe;
        counting = 1;
        probe = malloc(16);
        free(probe);
        counting = 0;
        if (allocations != 2) {
            printf("FAIL: allocator interposition not working (%ld)\n", allocations);
            return 1;
        }
        allocations = 0;
    }

    memset(&m, 0, sizeof m);
    memset(&in, 0, sizeof in);
    counting = 1;
    rectify_config_default(&cfg, 7);
    cfg.jacobian = jacobian;
    rectify_init(&ctl, &cfg);
    for (k = 0; k < 5000; ++k) {
        in.utime = 4000 * (k + 1);
        in.programmed[k % 7] = 0.001 * (double)k;
        if (k % 10 == 0 && (k < 2000 || k > 4000)) {
            m.capture_utime = in.utime - 1000;
            m.seq++;
            m.valid_mask = RECTIFY_AXIS_Y | RECTIFY_AXIS_Z;
            m.x_error[1] = 1e-3;
            m.x_error[2] = (k % 20) ? NAN : -1e-3; /* every other one rejected */
            rectify_submit_measurement(&ctl, &m);
        }
        if (k == 1000)
            rectify_set_gains(&ctl, kp, ki);
        if (k == 4500)
            rectify_set_enabled(&ctl, 0);
        rectify_step(&ctl, &in, &out);
        rectify_strerror((rectify_error)(k % RECTIFY_E_COUNT_));
    }
    counting = 0;
    if (allocations != 0) {
        printf("FAIL: librectify allocated %ld times\n", allocations);
        return 1;
    }
    printf("librectify made 0 allocations in %ld steps\n1 passed, 0 failed\n", k);
    return 0;
}

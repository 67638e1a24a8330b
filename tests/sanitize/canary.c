/*
 * One deliberate finding per sanitizer, for the sanitized tree's canary
 * tests (sanitize.canary.*, tests/sanitize/CMakeLists.txt): each must end
 * the process with that sanitizer's report. They prove that the tree's
 * compile flags (-fno-sanitize-recover=all) and run-time options
 * (tests/sanitize/options.sh) turn a finding into a failed test, so a green
 * sanitized suite means "no findings", not "findings ignored".
 */
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void *volatile g_block;
volatile int g_int;

__attribute__((noinline)) static void leak(void)
{
    for (int i = 0; i < 4; ++i)
        g_block = malloc(64);
    g_block = NULL;
}

int main(int argc, char **argv)
{
    const char *what = argc > 1 ? argv[1] : "";
    if (strcmp(what, "ubsan") == 0) {
        volatile int x = INT_MAX;
        g_int = x + 1; /* signed overflow */
    } else if (strcmp(what, "asan") == 0) {
        char *volatile p = malloc(8); /* volatile: the optimiser may not drop the block */
        volatile int i = 8;
        p[i] = 1; /* one past the end */
        free(p);
    } else if (strcmp(what, "lsan") == 0) {
        leak(); /* reported at exit */
    } else {
        fprintf(stderr, "usage: %s ubsan|asan|lsan\n", argv[0]);
        return 2;
    }
    puts("canary: returned normally");
    return 0;
}

/* Entry points of c99_api.c, a strict C99 translation unit that includes
 * rectify.h and drives the API. Callable from the C++ test. */
#ifndef RECTIFY_TESTS_C99_API_H
#define RECTIFY_TESTS_C99_API_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Runs a small scenario through the C API; 0 on success, else the number of
 * the first check that failed. */
int rectify_c99_scenario(void);

/* Layout as the C compiler sees it, to compare with the C++ view. */
size_t rectify_c99_sizeof(int which);
size_t rectify_c99_offsetof(int which);

#ifdef __cplusplus
}
#endif

#endif

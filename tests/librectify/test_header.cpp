// The public header on its own, first in the translation unit, as C++17,
// with warnings stricter than the project's (this file is compiled with
// -Werror plus -Wold-style-cast -Wzero-as-null-pointer-constant -Wuseless-cast
// -Wcast-qual -Wconversion -Wsign-conversion): rectify.h must be
// self-contained and warning-free for C++ consumers.
#include "rectify/rectify.h"

#include <gtest/gtest.h>

#include <type_traits>

TEST(Header, CompilesCleanlyAsCxxAndIsPlainC)
{
    static_assert(std::is_same<decltype(rectify_strerror(RECTIFY_OK)), const char *>::value, "strerror");
    static_assert(RECTIFY_MAX_JOINTS == 12 && RECTIFY_TASK_DIM == 6, "dimensions");
    static_assert((RECTIFY_AXIS_X | RECTIFY_AXIS_Y | RECTIFY_AXIS_Z | RECTIFY_AXIS_RX | RECTIFY_AXIS_RY |
                   RECTIFY_AXIS_RZ) == RECTIFY_AXES_ALL,
                  "axis bits");
    static_assert(std::is_trivial<rectify_measurement>::value && std::is_trivial<rectify_step_output>::value,
                  "plain C structs");
    SUCCEED();
}

// Drives the C99 translation unit c99_api.c (built with -std=c99 -pedantic
// -Werror) and checks that C and C++ agree on the layout of every public
// struct, so a controller filled in C++ can be handed to C code and back.
#include <gtest/gtest.h>

#include <cstddef>
#include <type_traits>

#include "c99_api.h"
#include "rectify/rectify.h"

static_assert(std::is_trivially_copyable<rectify_controller>::value, "controller must be memcpy-able");
static_assert(std::is_standard_layout<rectify_controller>::value, "controller must be a plain C struct");
static_assert(RECTIFY_E_COUNT_ > RECTIFY_E_STEP_TIME, "error count");

TEST(C99, ScenarioRunsFromStrictC99)
{
    EXPECT_EQ(rectify_c99_scenario(), 0) << "the number is the first failing check in c99_api.c";
}

TEST(C99, StructLayoutAgreesBetweenCAndCxx)
{
    EXPECT_EQ(rectify_c99_sizeof(0), sizeof(rectify_config));
    EXPECT_EQ(rectify_c99_sizeof(1), sizeof(rectify_controller));
    EXPECT_EQ(rectify_c99_sizeof(2), sizeof(rectify_measurement));
    EXPECT_EQ(rectify_c99_sizeof(3), sizeof(rectify_step_input));
    EXPECT_EQ(rectify_c99_sizeof(4), sizeof(rectify_step_output));
    EXPECT_EQ(rectify_c99_sizeof(5), sizeof(rectify_stats));
    EXPECT_EQ(rectify_c99_sizeof(6), sizeof(rectify_error));
    EXPECT_EQ(rectify_c99_sizeof(7), sizeof(rectify_state));
    EXPECT_EQ(rectify_c99_offsetof(0), offsetof(rectify_config, user));
    EXPECT_EQ(rectify_c99_offsetof(1), offsetof(rectify_controller, opaque_));
    EXPECT_EQ(rectify_c99_offsetof(2), offsetof(rectify_config_error, index));
    EXPECT_EQ(rectify_c99_offsetof(3), offsetof(rectify_step_output, state));
    EXPECT_EQ(rectify_c99_offsetof(4), offsetof(rectify_step_output, position_limited_joints));
    EXPECT_EQ(rectify_c99_offsetof(5), offsetof(rectify_measurement, x_error));
    EXPECT_EQ(rectify_c99_offsetof(6), offsetof(rectify_step_input, has_measured));
}

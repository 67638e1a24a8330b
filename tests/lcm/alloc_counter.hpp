// Bytes allocated through operator new in this process (alloc_counter.cpp
// replaces the global operators), to show a decoder allocated nothing.
#pragma once

#include <cstddef>

namespace rectify::test {
size_t allocated_bytes();
}  // namespace rectify::test

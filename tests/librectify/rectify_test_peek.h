// White-box access for tests only: the library's state behind the opaque
// storage of rectify_controller (librectify/src/rectify_internal.h, not
// installed). Callers of the library use the accessors of rectify.h; the
// tests read a few internals no caller needs (the stream's re-synchronisation
// candidate, the last frame's time) and compare whole controllers.
#pragma once

#include "rectify/rectify.h"

#include "../../librectify/src/rectify_internal.h"

inline rectify_impl &peek(rectify_controller &c)
{
    return *rectify_impl_of(&c);
}
inline const rectify_impl &peek(const rectify_controller &c)
{
    return *rectify_impl_of_const(&c);
}

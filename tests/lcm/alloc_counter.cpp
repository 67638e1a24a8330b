// In a translation unit of its own: where the replacement operators are
// visible, gcc 12 inlines them and mistakes malloc/free for a mismatched pair.
#include "alloc_counter.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<size_t> g_bytes{0};
}  // namespace

size_t rectify::test::allocated_bytes() { return g_bytes; }

void* operator new(size_t n) {
  g_bytes += n;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }

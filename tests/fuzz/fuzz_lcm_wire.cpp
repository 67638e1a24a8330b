// fuzz_lcm_wire: arbitrary bytes as each of the seven rectify messages through
// decode_checked (apps/common/lcm_wire.hpp).
//
// Findings: a crash or sanitizer report; an allocation while refusing, or
// more than a valid message can need while accepting (nothing may be
// allocated from an unchecked length field: malloc hooks watch every
// allocation the decoder makes); an accepted message that does not re-encode
// to exactly the input bytes; check_wire and decode_checked disagreeing; the
// generated decoder refusing what the check accepted (kDecodeFailed: the
// layout table is out of step with the .lcm file).
#include <sanitizer/allocator_interface.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "common/lcm_wire.hpp"

namespace {

using rectify::apps::WireError;

// The decoder's allocations: a valid message holds at most 3 arrays of
// RECTIFY_MAX_JOINTS elements and 12 strings of kMaxStringBytes.
constexpr size_t kMaxSingleAllocation = 4096;
constexpr size_t kMaxTotalAllocation = 64 * 1024;

bool g_watch = false;
size_t g_largest = 0, g_total = 0;

void on_malloc(const volatile void*, size_t size) {
  if (!g_watch) return;
  if (size > g_largest) g_largest = size;
  g_total += size;
}
void on_free(const volatile void*) {}

[[noreturn]] void finding(const char* type, const char* what, WireError e) {
  std::fprintf(stderr, "fuzz_lcm_wire: %s: %s (%s)\n", type, what, rectify::apps::wire_error_name(e));
  std::abort();
}

template <class T>
void one(const uint8_t* data, size_t size) {
  T msg{};
  g_largest = g_total = 0;
  g_watch = true;
  const WireError e = rectify::apps::decode_checked(data, size, msg);
  g_watch = false;
  if (e == WireError::kDecodeFailed) finding(T::getTypeName(), "the generated decoder refused a checked message", e);
  if (e != rectify::apps::check_wire<T>(data, size)) finding(T::getTypeName(), "check_wire disagrees", e);
  if (e != WireError::kOk) {
    // Refusing allocates nothing at all.
    if (g_total) finding(T::getTypeName(), "allocated while refusing", e);
    return;
  }
  if (g_largest > kMaxSingleAllocation || g_total > kMaxTotalAllocation)
    finding(T::getTypeName(), "a valid message allocated more than any valid message needs", e);
  if (size > rectify::apps::max_encoded_size<T>()) finding(T::getTypeName(), "accepted beyond max_encoded_size", e);
  std::vector<uint8_t> again(static_cast<size_t>(msg.getEncodedSize()));
  if (again.size() != size) finding(T::getTypeName(), "re-encoded size differs", e);
  if (msg.encode(again.data(), 0, static_cast<int>(again.size())) != static_cast<int>(size) ||
      std::memcmp(again.data(), data, size) != 0)
    finding(T::getTypeName(), "re-encoded bytes differ", e);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // The fingerprint selects the type; every type sees every input, so the
  // other six refuse it (and must do so cheaply and without allocating).
  one<rectify::seam_offset_t>(data, size);
  one<rectify::joint_state_t>(data, size);
  one<rectify::joint_command_t>(data, size);
  one<rectify::robot_state_t>(data, size);
  one<rectify::rectify_status_t>(data, size);
  one<rectify::rectify_params_t>(data, size);
  one<rectify::sim_truth_t>(data, size);
  return 0;
}

// Checked decoding of the rectify LCM messages: the raw bytes of a message
// are validated against its wire layout BEFORE lcm-gen's decoder sees them.
//
// Why: the generated C++ decoders trust the length fields. A joint_state_t
// with n = 50 000 000 in 24 bytes makes them resize four vectors to n
// (1.6 GB) before noticing the bytes are missing; a string length of 0 makes
// them call assign(p, -1) (std::length_error, which ends the process); INT_MIN
// overflows `len - 1` (undefined behaviour, a segfault in practice); a string
// without its NUL and trailing bytes after the last field pass unnoticed. The
// check here walks the bytes once, allocates nothing, and lets the generated
// decoder run only on a message whose every length field is in range and whose
// size is exactly what the fields imply, so it allocates at most what a valid
// message needs (n <= RECTIFY_MAX_JOINTS, strings <= kMaxStringBytes).
//
// One layout table per type (below) states the fields in .lcm order; the
// element type and fixed array size of each come from the generated class
// through member pointers, so they cannot drift from the .lcm file, and the
// table's order and completeness are checked by tests/lcm (every test vector
// accepted; the table against the generated Python's __slots__ / __typenames__
// / __dimensions__) and by the fuzz_lcm_wire round trip.
//
//   rectify::joint_state_t js;
//   if (WireError e = decode_checked(buf, size, js); e != WireError::kOk) ...
//   subscribe_checked<rectify::joint_state_t>(lcm, ch.joint_state,
//       [this](const rectify::joint_state_t& m) { on_state(m); }, malformed_);
#pragma once

#include <lcm/lcm-cpp.hpp>
#include <rectify/rectify.h>

#include <rectify/joint_command_t.hpp>
#include <rectify/joint_state_t.hpp>
#include <rectify/rectify_params_t.hpp>
#include <rectify/rectify_status_t.hpp>
#include <rectify/robot_state_t.hpp>
#include <rectify/seam_offset_t.hpp>
#include <rectify/sim_truth_t.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "common/reject_log.hpp"

namespace rectify::apps {

// Why a message was refused. Checked in this order: size >= 8, fingerprint,
// then field by field, then nothing left over.
enum class WireError : uint8_t {
  kOk = 0,
  kTruncated,         // fewer bytes than the fields imply
  kFingerprint,       // the first 8 bytes are not this type's fingerprint (another type or version)
  kLengthField,       // an array length field outside [0, its bound] (RECTIFY_MAX_JOINTS for joint counts)
  kStringLength,      // a string length field outside [1, kMaxStringBytes]
  kStringTerminator,  // a string whose last byte is not NUL, or with a NUL before its end
  kTrailingBytes,     // bytes left over after the last field
  kTooLarge,          // larger than max_encoded_size<T>(): refused unread (rectify-report's log reader;
                      // check_wire itself reports such a message as kTrailingBytes)
  kDecodeFailed,      // the generated decoder refused what the check accepted (a layout out of step with the .lcm)
};
inline constexpr int kWireErrorCount = 9;

// Short stable names, for counters and reports: "truncated", "fingerprint",
// "length_field", "string_length", "string_terminator", "trailing_bytes",
// "too_large", "decode_failed" ("ok" for kOk).
inline const char* wire_error_name(WireError e) {
  switch (e) {
    case WireError::kOk:
      return "ok";
    case WireError::kTruncated:
      return "truncated";
    case WireError::kFingerprint:
      return "fingerprint";
    case WireError::kLengthField:
      return "length_field";
    case WireError::kStringLength:
      return "string_length";
    case WireError::kStringTerminator:
      return "string_terminator";
    case WireError::kTrailingBytes:
      return "trailing_bytes";
    case WireError::kTooLarge:
      return "too_large";
    case WireError::kDecodeFailed:
      return "decode_failed";
  }
  return "unknown";
}

// One sentence for humans.
inline const char* wire_error_text(WireError e) {
  switch (e) {
    case WireError::kOk:
      return "valid";
    case WireError::kTruncated:
      return "shorter than its fields imply";
    case WireError::kFingerprint:
      return "wrong fingerprint (another type or version)";
    case WireError::kLengthField:
      return "array length field out of range";
    case WireError::kStringLength:
      return "string length field out of range";
    case WireError::kStringTerminator:
      return "string without its NUL terminator, or with a NUL inside";
    case WireError::kTrailingBytes:
      return "bytes after the last field";
    case WireError::kTooLarge:
      return "larger than any valid message of its type";
    case WireError::kDecodeFailed:
      return "refused by the generated decoder";
  }
  return "unknown";
}

namespace wire {

// Longest string accepted, in bytes on the wire: the length field counts the
// trailing NUL, so at most 255 characters. Every string in the rectify types
// is an identifier or a one-line message.
inline constexpr int32_t kMaxStringBytes = 256;
// Bound of every length field that .lcm documents as a joint count.
inline constexpr int32_t kMaxJoints = RECTIFY_MAX_JOINTS;
inline constexpr size_t kMaxFields = 64;

enum class Prim : uint8_t { kInt8, kInt16, kInt32, kInt64, kFloat, kDouble, kString };

constexpr size_t width(Prim p) {
  switch (p) {
    case Prim::kInt8:
      return 1;
    case Prim::kInt16:
      return 2;
    case Prim::kInt32:
      return 4;
    case Prim::kInt64:
      return 8;
    case Prim::kFloat:
      return 4;
    case Prim::kDouble:
      return 8;
    case Prim::kString:
      return 0;
  }
  return 0;
}

// The LCM primitive behind a generated C++ member type (boolean is int8_t
// there, and on the wire). No specialisation = not a type this checker
// knows (a nested struct, say): a compile error, not a silent gap.
template <class M>
struct PrimOf;
template <>
struct PrimOf<int8_t> {
  static constexpr Prim value = Prim::kInt8;
};
template <>
struct PrimOf<uint8_t> {
  static constexpr Prim value = Prim::kInt8;
};  // byte
template <>
struct PrimOf<int16_t> {
  static constexpr Prim value = Prim::kInt16;
};
template <>
struct PrimOf<int32_t> {
  static constexpr Prim value = Prim::kInt32;
};
template <>
struct PrimOf<int64_t> {
  static constexpr Prim value = Prim::kInt64;
};
template <>
struct PrimOf<float> {
  static constexpr Prim value = Prim::kFloat;
};
template <>
struct PrimOf<double> {
  static constexpr Prim value = Prim::kDouble;
};
template <>
struct PrimOf<std::string> {
  static constexpr Prim value = Prim::kString;
};

struct Field {
  const char* name;
  Prim prim;
  int32_t fixed_count;   // elements: 1 for a scalar, N for a fixed-size array
  const char* count_of;  // variable-length array: the earlier field holding its length (else nullptr)
  int32_t max_value;     // >= 0: this integer scalar is an array length, valid in [0, max_value]
  int count_index;       // count_of resolved to a field index (resolve()), else -1
};

template <class C, class M>
constexpr Field scalar(const char* name, M C::*) {
  return {name, PrimOf<M>::value, 1, nullptr, -1, -1};
}
template <class C, class E, size_t N>
constexpr Field fixed_array(const char* name, E (C::*)[N]) {
  return {name, PrimOf<E>::value, static_cast<int32_t>(N), nullptr, -1, -1};
}
template <class C, class M>
constexpr Field length(const char* name, M C::*, int32_t max_value) {
  static_assert(std::is_integral_v<M>, "an array length field is an integer");
  return {name, PrimOf<M>::value, 1, nullptr, max_value, -1};
}
template <class C, class E>
constexpr Field var_array(const char* name, std::vector<E> C::*, const char* count_of) {
  return {name, PrimOf<E>::value, 0, count_of, -1, -1};
}

constexpr bool same_name(const char* a, const char* b) {
  while (*a && *a == *b) ++a, ++b;
  return *a == *b;
}

// Resolves count_of to indices. Throwing in a constant expression is a
// compile error: a variable array whose length field is missing, later, or
// not declared a length is caught when the table is compiled.
template <size_t N>
constexpr std::array<Field, N> resolve(const Field (&raw)[N]) {
  static_assert(N <= kMaxFields, "more fields than check() keeps lengths for");
  std::array<Field, N> f{};
  for (size_t i = 0; i < N; ++i) {
    f[i] = raw[i];
    if (!raw[i].count_of) continue;
    int found = -1;
    for (size_t j = 0; j < i; ++j)
      if (same_name(raw[j].name, raw[i].count_of) && raw[j].max_value >= 0) found = static_cast<int>(j);
    if (found < 0) throw std::logic_error("variable array without an earlier length field");
    f[i].count_index = found;
  }
  return f;
}

template <size_t N>
constexpr size_t max_size(const std::array<Field, N>& f) {
  size_t s = 8;  // fingerprint
  for (const Field& x : f) {
    const size_t elems =
        static_cast<size_t>(x.count_index >= 0 ? f[static_cast<size_t>(x.count_index)].max_value : x.fixed_count);
    s += x.prim == Prim::kString ? elems * (4 + static_cast<size_t>(kMaxStringBytes)) : elems * width(x.prim);
  }
  return s;
}

// ---- the layouts, field by field in .lcm order ----

template <class T>
struct Layout;  // specialised below, one per message type

#define RECTIFY_WIRE_SCALAR(f) ::rectify::apps::wire::scalar(#f, &M::f)
#define RECTIFY_WIRE_FIXED(f) ::rectify::apps::wire::fixed_array(#f, &M::f)
#define RECTIFY_WIRE_LENGTH(f, max) ::rectify::apps::wire::length(#f, &M::f, max)
#define RECTIFY_WIRE_VAR(f, count) ::rectify::apps::wire::var_array(#f, &M::f, #count)

template <>
struct Layout<rectify::seam_offset_t> {
  using M = rectify::seam_offset_t;
  static constexpr Field raw[] = {
      RECTIFY_WIRE_SCALAR(utime),      RECTIFY_WIRE_SCALAR(seq),     RECTIFY_WIRE_FIXED(offset),
      RECTIFY_WIRE_SCALAR(valid_mask), RECTIFY_WIRE_SCALAR(quality), RECTIFY_WIRE_SCALAR(sensor_id),
  };
};

template <>
struct Layout<rectify::joint_state_t> {
  using M = rectify::joint_state_t;
  static constexpr Field raw[] = {
      RECTIFY_WIRE_SCALAR(utime), RECTIFY_WIRE_SCALAR(tick),     RECTIFY_WIRE_LENGTH(n, kMaxJoints),
      RECTIFY_WIRE_VAR(names, n), RECTIFY_WIRE_VAR(position, n), RECTIFY_WIRE_VAR(velocity, n),
      RECTIFY_WIRE_SCALAR(seq),
  };
};

template <>
struct Layout<rectify::robot_state_t> {
  using M = rectify::robot_state_t;
  static constexpr Field raw[] = {
      RECTIFY_WIRE_SCALAR(utime),
      RECTIFY_WIRE_SCALAR(tick),
      RECTIFY_WIRE_LENGTH(n, kMaxJoints),
      RECTIFY_WIRE_VAR(measured, n),
      RECTIFY_WIRE_VAR(programmed, n),
      RECTIFY_WIRE_SCALAR(path_distance),
      RECTIFY_WIRE_SCALAR(has_path_distance),
      RECTIFY_WIRE_SCALAR(seq),
  };
};

template <>
struct Layout<rectify::joint_command_t> {
  using M = rectify::joint_command_t;
  static constexpr Field raw[] = {
      RECTIFY_WIRE_SCALAR(utime),     RECTIFY_WIRE_SCALAR(tick),       RECTIFY_WIRE_LENGTH(n, kMaxJoints),
      RECTIFY_WIRE_VAR(commanded, n), RECTIFY_WIRE_VAR(programmed, n), RECTIFY_WIRE_VAR(correction, n),
      RECTIFY_WIRE_SCALAR(seq),
  };
};

template <>
struct Layout<rectify::rectify_params_t> {
  using M = rectify::rectify_params_t;
  static constexpr Field raw[] = {
      RECTIFY_WIRE_SCALAR(utime), RECTIFY_WIRE_SCALAR(seq), RECTIFY_WIRE_SCALAR(enable),
      RECTIFY_WIRE_SCALAR(mode),  RECTIFY_WIRE_FIXED(kp),   RECTIFY_WIRE_FIXED(ki),
  };
};

template <>
struct Layout<rectify::rectify_status_t> {
  using M = rectify::rectify_status_t;
  static constexpr Field raw[] = {
      RECTIFY_WIRE_SCALAR(utime),
      RECTIFY_WIRE_SCALAR(seq),
      RECTIFY_WIRE_SCALAR(tick),
      RECTIFY_WIRE_SCALAR(state),
      RECTIFY_WIRE_SCALAR(enabled),
      RECTIFY_WIRE_SCALAR(mode),
      RECTIFY_WIRE_FIXED(x_error),
      RECTIFY_WIRE_FIXED(task_correction),
      RECTIFY_WIRE_FIXED(integral),
      RECTIFY_WIRE_SCALAR(limits),
      RECTIFY_WIRE_SCALAR(task_limited_axes),
      RECTIFY_WIRE_SCALAR(position_limited_joints),
      RECTIFY_WIRE_SCALAR(manipulability),
      RECTIFY_WIRE_SCALAR(damping),
      RECTIFY_WIRE_FIXED(tool_position),
      RECTIFY_WIRE_SCALAR(sensor_age_us),
      RECTIFY_WIRE_SCALAR(measurements_accepted),
      RECTIFY_WIRE_SCALAR(measurements_empty),
      RECTIFY_WIRE_SCALAR(rejected_nonfinite),
      RECTIFY_WIRE_SCALAR(rejected_implausible),
      RECTIFY_WIRE_SCALAR(rejected_duplicate),
      RECTIFY_WIRE_SCALAR(rejected_out_of_order),
      RECTIFY_WIRE_SCALAR(rejected_future),
      RECTIFY_WIRE_SCALAR(rejected_mask),
      RECTIFY_WIRE_SCALAR(rejected_wrong_length),
      RECTIFY_WIRE_SCALAR(rejected_stale),
      RECTIFY_WIRE_SCALAR(steps),
      RECTIFY_WIRE_SCALAR(step_errors),
      RECTIFY_WIRE_SCALAR(kinematics_faults),
      RECTIFY_WIRE_SCALAR(last_error),
      RECTIFY_WIRE_SCALAR(last_error_utime),
      RECTIFY_WIRE_SCALAR(rejected_malformed),
      RECTIFY_WIRE_SCALAR(rejected_jump),
      RECTIFY_WIRE_SCALAR(rejected_params),
      RECTIFY_WIRE_SCALAR(rejected_seq_jump),
      RECTIFY_WIRE_SCALAR(servo_gaps),
      RECTIFY_WIRE_SCALAR(command_step_limited),
      RECTIFY_WIRE_SCALAR(robot_link),
      RECTIFY_WIRE_SCALAR(deadline_misses),
      RECTIFY_WIRE_SCALAR(worst_lateness_us),
      RECTIFY_WIRE_SCALAR(robot_timeouts),
      RECTIFY_WIRE_SCALAR(foreign_commands),
      RECTIFY_WIRE_SCALAR(rejected_other_sensor),
      RECTIFY_WIRE_SCALAR(seam_flags),
      RECTIFY_WIRE_SCALAR(seam_points),
      RECTIFY_WIRE_SCALAR(seam_overflows),
      RECTIFY_WIRE_SCALAR(seam_unplaced),
      RECTIFY_WIRE_SCALAR(path_jumps),
      RECTIFY_WIRE_SCALAR(robot_period_us),
      RECTIFY_WIRE_SCALAR(tick_rate_off),
  };
};

template <>
struct Layout<rectify::sim_truth_t> {
  using M = rectify::sim_truth_t;
  static constexpr Field raw[] = {
      RECTIFY_WIRE_SCALAR(utime),     RECTIFY_WIRE_SCALAR(seq),           RECTIFY_WIRE_SCALAR(tick),
      RECTIFY_WIRE_FIXED(true_error), RECTIFY_WIRE_SCALAR(path_distance), RECTIFY_WIRE_FIXED(tool_position),
  };
};

#undef RECTIFY_WIRE_SCALAR
#undef RECTIFY_WIRE_FIXED
#undef RECTIFY_WIRE_LENGTH
#undef RECTIFY_WIRE_VAR

// The resolved layout of T.
template <class T>
inline constexpr auto kLayout = resolve(Layout<T>::raw);

inline uint64_t read_be(const uint8_t* p, size_t w) {
  uint64_t v = 0;
  for (size_t i = 0; i < w; ++i) v = (v << 8) | p[i];
  return v;
}

inline int64_t read_be_signed(const uint8_t* p, size_t w) {
  uint64_t v = read_be(p, w);
  if (w < 8 && ((v >> (8 * w - 1)) & 1)) v |= ~uint64_t{0} << (8 * w);  // sign-extend
  int64_t out;
  std::memcpy(&out, &v, sizeof out);
  return out;
}

// The walk over the bytes: reads only inside [p, p + size), allocates nothing.
// Its work is bounded by the layout (at most kMaxJoints elements per array),
// not by `size`: bytes beyond the fields are only counted as trailing.
inline WireError check(const Field* f, size_t nf, uint64_t hash, const uint8_t* p, size_t size) {
  if (size < 8) return WireError::kTruncated;
  if (read_be(p, 8) != hash) return WireError::kFingerprint;
  size_t pos = 8;
  int64_t lengths[kMaxFields] = {};
  for (size_t i = 0; i < nf; ++i) {
    const Field& x = f[i];
    const int64_t elems = x.count_index >= 0 ? lengths[x.count_index] : x.fixed_count;
    if (x.prim == Prim::kString) {
      for (int64_t e = 0; e < elems; ++e) {
        if (size - pos < 4) return WireError::kTruncated;
        const int64_t len = read_be_signed(p + pos, 4);
        pos += 4;
        if (len < 1 || len > kMaxStringBytes) return WireError::kStringLength;
        const size_t ulen = static_cast<size_t>(len);
        if (size - pos < ulen) return WireError::kTruncated;
        // The generated decoder drops the last byte as the NUL and the
        // encoder writes strlen() bytes: both must hold for a round trip.
        if (p[pos + ulen - 1] != 0 || std::memchr(p + pos, 0, ulen - 1)) return WireError::kStringTerminator;
        pos += ulen;
      }
      continue;
    }
    const size_t w = width(x.prim);
    if (x.max_value >= 0) {
      if (size - pos < w) return WireError::kTruncated;
      const int64_t v = read_be_signed(p + pos, w);
      if (v < 0 || v > x.max_value) return WireError::kLengthField;
      lengths[i] = v;
      pos += w;
      continue;
    }
    const size_t bytes = w * static_cast<size_t>(elems);  // elems <= a checked bound: no overflow
    if (size - pos < bytes) return WireError::kTruncated;
    pos += bytes;
  }
  return pos == size ? WireError::kOk : WireError::kTrailingBytes;
}

}  // namespace wire

// Largest valid encoded message of T, bytes (fingerprint included).
template <class T>
constexpr size_t max_encoded_size() {
  return wire::max_size(wire::kLayout<T>);
}

// Validates the bytes of one T without decoding them.
template <class T>
WireError check_wire(const void* data, size_t size) {
  return wire::check(wire::kLayout<T>.data(), wire::kLayout<T>.size(), static_cast<uint64_t>(T::getHash()),
                     static_cast<const uint8_t*>(data), size);
}

// Validates, then decodes with the generated decoder. `out` is assigned only
// on kOk (and always from a fresh object: the generated decoder leaves an
// array untouched when its length is 0, so decoding into a used message
// would keep the previous one's values).
template <class T>
WireError decode_checked(const void* data, size_t size, T& out) {
  const WireError e = check_wire<T>(data, size);
  if (e != WireError::kOk) return e;
  T fresh{};
  if (fresh.decode(data, 0, static_cast<int>(size)) != static_cast<int>(size)) return WireError::kDecodeFailed;
  out = std::move(fresh);
  return WireError::kOk;
}

// Counts refused packets by channel and kind. Never prints per packet: with a
// RejectLog it reports through that log's rate limit (reason
// "malformed_<kind>"), otherwise it only counts.
class MalformedCounter {
 public:
  using PerKind = std::array<int64_t, kWireErrorCount>;
  // Channel names come from the network: past this many distinct ones, the
  // rest share one entry, so garbage names cannot grow the map without bound.
  static constexpr size_t kMaxChannels = 64;
  static constexpr const char* kOtherChannels = "(other channels)";

  explicit MalformedCounter(RejectLog* log = nullptr) : log_(log) {}

  void add(const std::string& channel, WireError e, size_t size) {
    if (e == WireError::kOk) return;
    const size_t k = static_cast<size_t>(e);
    auto it = by_channel_.find(channel);
    if (it == by_channel_.end())
      it = by_channel_.size() < kMaxChannels ? by_channel_.emplace(channel, PerKind{}).first
                                             : by_channel_.emplace(kOtherChannels, PerKind{}).first;
    ++it->second[k];
    ++by_kind_[k];
    ++total_;
    last_channel_ = it->first;
    last_kind_ = e;
    last_size_ = size;
    if (log_)
      log_->reject(std::string("malformed_") + wire_error_name(e),
                   channel + ": " + wire_error_text(e) + " (" + std::to_string(size) + " bytes)");
  }

  int64_t total() const { return total_; }
  int64_t count(WireError e) const { return by_kind_[static_cast<size_t>(e)]; }
  int64_t count(const std::string& channel) const {
    auto it = by_channel_.find(channel);
    int64_t n = 0;
    if (it != by_channel_.end())
      for (int64_t v : it->second) n += v;
    return n;
  }
  int64_t count(const std::string& channel, WireError e) const {
    auto it = by_channel_.find(channel);
    return it == by_channel_.end() ? 0 : it->second[static_cast<size_t>(e)];
  }
  const std::map<std::string, PerKind>& by_channel() const { return by_channel_; }
  // The latest refusal as "CHANNEL: <kind> (N bytes)", or "" if none, e.g.
  // for rectify_status_t.last_error.
  std::string last() const {
    if (!total_) return "";
    return "malformed message on " + last_channel_ + ": " + wire_error_text(last_kind_) + " (" +
           std::to_string(last_size_) + " bytes)";
  }

 private:
  RejectLog* log_;
  std::map<std::string, PerKind> by_channel_;
  PerKind by_kind_{};
  int64_t total_ = 0;
  std::string last_channel_;
  WireError last_kind_ = WireError::kOk;
  size_t last_size_ = 0;
};

namespace wire {

template <class T, class Handler>
struct CheckedSubscription {
  Handler handler;
  MalformedCounter* malformed;

  // LCM's raw-buffer callback: lcm-cpp's typed subscriptions would decode
  // first (unchecked) and print a line per undecodable packet.
  static void on_raw(const lcm::ReceiveBuffer* rbuf, const std::string& channel,
                     std::shared_ptr<CheckedSubscription> self) {
    T msg{};
    const size_t size = rbuf->data_size;
    const WireError e = decode_checked(rbuf->data, size, msg);
    if (e != WireError::kOk) return self->malformed->add(channel, e, size);
    if constexpr (std::is_invocable_v<Handler&, const T&, const lcm::ReceiveBuffer&, const std::string&>)
      self->handler(static_cast<const T&>(msg), *rbuf, channel);
    else
      self->handler(static_cast<const T&>(msg));
  }
};

}  // namespace wire

// Subscribes `channel` with LCM's raw-buffer handler: every packet is checked
// and decoded with decode_checked<T>; a valid one goes to on_message(const T&)
// (or on_message(const T&, const lcm::ReceiveBuffer&, const std::string&
// channel)), a refused one only to `malformed`. The handler is owned by the
// subscription (LCM frees it with the subscription or itself); `malformed`
// must outlive both. Returns what LCM::subscribe returns (nullptr if LCM is
// not initialised), for LCM::unsubscribe.
template <class T, class Handler>
lcm::Subscription* subscribe_checked(lcm::LCM& lcm, const std::string& channel, Handler&& on_message,
                                     MalformedCounter& malformed) {
  using H = std::decay_t<Handler>;
  static_assert(std::is_invocable_v<H&, const T&> ||
                    std::is_invocable_v<H&, const T&, const lcm::ReceiveBuffer&, const std::string&>,
                "on_message(const T&) or on_message(const T&, const lcm::ReceiveBuffer&, const std::string&)");
  using Sub = wire::CheckedSubscription<T, H>;
  auto state = std::make_shared<Sub>(Sub{H(std::forward<Handler>(on_message)), &malformed});
  return lcm.subscribeFunction(channel, &Sub::on_raw, std::move(state));
}

}  // namespace rectify::apps

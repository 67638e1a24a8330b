// Shared by fuzz_controller_node and fuzz_sim_node: reading a fuzz input as
// a little program of messages, publishing them on an in-process LCM
// (memq://) and dispatching everything that is pending.
//
// The input is read from the front, one field after the other; a field past
// the end of the input reads as zero. Zero always means "the nominal value"
// (the next tick, the robot's own joints, a plausible seam sample), so a
// short input of zeros is already a valid stream, and a seed corpus can be
// written by hand (make_corpus.py --nodes).
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

namespace rectify::fuzz {

// Two's-complement arithmetic for the harness's own bookkeeping of ticks,
// times and sequence numbers that come from the input (signed overflow would
// be undefined behaviour in the harness, not a finding in the node).
inline int64_t wrap_add(int64_t a, int64_t b) {
  return static_cast<int64_t>(static_cast<uint64_t>(a) + static_cast<uint64_t>(b));
}
inline int64_t wrap_mul(int64_t a, int64_t b) {
  return static_cast<int64_t>(static_cast<uint64_t>(a) * static_cast<uint64_t>(b));
}

class Reader {
 public:
  Reader(const uint8_t* data, size_t size) : p_(data), n_(size) {}
  bool empty() const { return i_ >= n_; }
  size_t remaining() const { return i_ < n_ ? n_ - i_ : 0; }

  uint8_t u8() { return i_ < n_ ? p_[i_++] : 0; }
  bool flag() { return (u8() & 1) != 0; }
  // Little-endian, missing bytes zero.
  template <class T>
  T integral() {
    uint64_t v = 0;
    for (size_t b = 0; b < sizeof(T); ++b) v |= static_cast<uint64_t>(u8()) << (8 * b);
    T out;
    std::memcpy(&out, &v, sizeof(T));
    return out;
  }
  double raw_double() {
    const uint64_t bits = integral<uint64_t>();
    double d;
    std::memcpy(&d, &bits, sizeof d);
    return d;
  }
  // A value that is usually ordinary: 0 (nominal), a small or a larger
  // multiple of `scale`, or anything at all (NaN, infinities, 1e300,
  // denormals, any bit pattern).
  double value(double scale) {
    switch (const uint8_t kind = u8()) {
      case 0:
        return 0.0;
      case 1:
        return raw_double();
      case 2:
        return std::numeric_limits<double>::quiet_NaN();
      case 3:
        return std::numeric_limits<double>::infinity();
      case 4:
        return -std::numeric_limits<double>::infinity();
      case 5:
        return (flag() ? -1 : 1) * 1e300;
      case 6:
        return (flag() ? -1 : 1) * 5e-324;
      case 7:
        return static_cast<double>(integral<int16_t>()) / 32768.0 * scale * 1000.0;
      default:
        return (static_cast<double>(kind) - 136.0) / 120.0 * scale;  // -scale .. +scale
    }
  }
  std::vector<uint8_t> bytes(size_t n) {
    std::vector<uint8_t> out;
    while (n-- && !empty()) out.push_back(u8());
    return out;
  }
  // Text of 0..max bytes, any but NUL (an LCM string ends at its first NUL:
  // one inside could not be encoded; raw records send such bytes). The
  // checked decoder refuses strings over 255 bytes, so `max` may go beyond.
  std::string text(size_t max) {
    const size_t n = integral<uint16_t>() % (max + 1);
    std::string s;
    for (size_t k = 0; k < n && !empty(); ++k) {
      const uint8_t c = u8();
      s.push_back(static_cast<char>(c ? c : ' '));
    }
    return s;
  }

 private:
  const uint8_t* p_;
  size_t n_;
  size_t i_ = 0;
};

// Dispatches until nothing is pending (the node's own answers included).
// memq:// never blocks on handleTimeout(0); a bound keeps a node that answered
// its own messages forever from hanging the fuzzer quietly.
inline void dispatch(lcm::LCM& lcm) {
  for (int k = 0; k < 100000; ++k)
    if (lcm.handleTimeout(0) <= 0) return;
  std::fprintf(stderr, "node fuzzer: still dispatching after 100000 messages (a message loop)\n");
  std::abort();
}

template <class T>
std::vector<uint8_t> encode(const T& msg) {
  const int size = msg.getEncodedSize();
  std::vector<uint8_t> out(static_cast<size_t>(size > 0 ? size : 0));
  if (size <= 0 || msg.encode(out.data(), 0, size) != size) {
    // A message the fuzzer built structurally valid must encode; if not, this harness is wrong.
    std::fprintf(stderr, "node fuzzer: %s did not encode (size %d)\n", T::getTypeName(), size);
    std::abort();
  }
  return out;
}

inline void publish(lcm::LCM& lcm, const std::string& channel, const std::vector<uint8_t>& bytes) {
  lcm.publish(channel, bytes.data(), static_cast<unsigned int>(bytes.size()));
  dispatch(lcm);
}

// Raw bytes (anything) on a channel, or a valid message with a few bytes
// flipped: what the checked decoders must refuse, or accept only whole.
inline std::vector<uint8_t> corrupt(Reader& in, std::vector<uint8_t> bytes) {
  const int flips = 1 + in.u8() % 4;
  for (int k = 0; k < flips && !bytes.empty(); ++k) {
    const size_t at = in.integral<uint16_t>() % bytes.size();
    const uint8_t x = in.u8();
    bytes[at] ^= x ? x : 0x80;
  }
  if (in.u8() == 1 && !bytes.empty()) bytes.resize(in.integral<uint16_t>() % bytes.size());  // truncated
  return bytes;
}

}  // namespace rectify::fuzz

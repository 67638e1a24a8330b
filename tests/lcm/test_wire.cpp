// apps/common/lcm_wire.hpp: every malformation of the seven rectify types is
// refused with its kind and without allocating from a length field; every
// valid message (the checked-in vectors, random ones) is accepted and decodes
// to what the generated decoder gives; subscribe_checked over memq:// hands on
// valid messages only and prints nothing per bad packet.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <cctype>
#include <climits>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "common/lcm_wire.hpp"

namespace rectify::apps {
// gtest prints a WireError by name.
void PrintTo(WireError e, std::ostream* os) { *os << wire_error_name(e); }
}  // namespace rectify::apps

namespace {

using rectify::apps::check_wire;
using rectify::apps::decode_checked;
using rectify::apps::max_encoded_size;
using rectify::apps::WireError;
using Bytes = std::vector<uint8_t>;

// Bytes allocated by f().
template <class F>
size_t allocated_by(F&& f) {
  const size_t before = rectify::test::allocated_bytes();
  f();
  return rectify::test::allocated_bytes() - before;
}

Bytes read_hex(const std::string& path) {
  std::ifstream f(path);
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::string hex;
  for (char c : text)
    if (!std::isspace(static_cast<unsigned char>(c))) hex += c;
  Bytes out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2)
    out.push_back(static_cast<uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
  return out;
}

template <class T>
Bytes encode(const T& m) {
  Bytes b(static_cast<size_t>(m.getEncodedSize()));
  EXPECT_EQ(m.encode(b.data(), 0, static_cast<int>(b.size())), static_cast<int>(b.size()));
  return b;
}

void put_be(Bytes& b, size_t at, uint64_t v, size_t w) {
  for (size_t i = 0; i < w; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * (w - 1 - i)));
}
void append_be(Bytes& b, uint64_t v, size_t w) {
  b.resize(b.size() + w);
  put_be(b, b.size() - w, v, w);
}

// A message head: fingerprint, then int64 fields.
template <class T>
Bytes head(std::initializer_list<int64_t> i64s) {
  Bytes b;
  append_be(b, static_cast<uint64_t>(T::getHash()), 8);
  for (int64_t v : i64s) append_be(b, static_cast<uint64_t>(v), 8);
  return b;
}

// ---- valid messages ----

template <class T>
void expect_valid(const Bytes& b) {
  SCOPED_TRACE(T::getTypeName());
  T generated{};
  ASSERT_EQ(generated.decode(b.data(), 0, static_cast<int>(b.size())), static_cast<int>(b.size()));
  T checked{};
  ASSERT_EQ(decode_checked(b.data(), b.size(), checked), WireError::kOk);
  // Equal objects encode equally (field by field, doubles bit for bit).
  EXPECT_EQ(encode(checked), encode(generated));
  EXPECT_EQ(encode(checked), b);
}

std::string vector_path(const char* type) { return std::string(RECTIFY_LCM_GOLDEN_VECTORS) + "/" + type + ".hex"; }

TEST(Wire, AcceptsEveryCheckedInVector) {
  expect_valid<rectify::seam_offset_t>(read_hex(vector_path("seam_offset_t")));
  expect_valid<rectify::joint_state_t>(read_hex(vector_path("joint_state_t")));
  expect_valid<rectify::joint_command_t>(read_hex(vector_path("joint_command_t")));
  expect_valid<rectify::robot_state_t>(read_hex(vector_path("robot_state_t")));
  expect_valid<rectify::rectify_status_t>(read_hex(vector_path("rectify_status_t")));
  expect_valid<rectify::rectify_params_t>(read_hex(vector_path("rectify_params_t")));
  expect_valid<rectify::sim_truth_t>(read_hex(vector_path("sim_truth_t")));
}

TEST(Wire, AcceptsDefaultMessages) {
  // n = 0 and empty strings are valid on the wire (the nodes refuse n != dof).
  expect_valid<rectify::seam_offset_t>(encode(rectify::seam_offset_t{}));
  expect_valid<rectify::joint_state_t>(encode(rectify::joint_state_t{}));
  expect_valid<rectify::joint_command_t>(encode(rectify::joint_command_t{}));
  expect_valid<rectify::robot_state_t>(encode(rectify::robot_state_t{}));
  expect_valid<rectify::rectify_status_t>(encode(rectify::rectify_status_t{}));
  expect_valid<rectify::rectify_params_t>(encode(rectify::rectify_params_t{}));
  expect_valid<rectify::sim_truth_t>(encode(rectify::sim_truth_t{}));
}

struct Random {
  std::mt19937_64 rng{20240611};
  int64_t i64() { return static_cast<int64_t>(rng()); }
  double f64() {
    const uint64_t b = rng();
    double d;
    std::memcpy(&d, &b, sizeof d);
    return d;  // any bit pattern, NaNs included
  }
  std::string str(size_t max_chars) {
    std::string s(std::uniform_int_distribution<size_t>(0, max_chars)(rng), 'x');
    for (char& c : s) c = static_cast<char>(std::uniform_int_distribution<int>(1, 255)(rng));
    return s;
  }
  int32_t joints() { return std::uniform_int_distribution<int32_t>(0, RECTIFY_MAX_JOINTS)(rng); }
  std::vector<double> f64s(int n) {
    std::vector<double> v(static_cast<size_t>(n));
    for (double& d : v) d = f64();
    return v;
  }
};

TEST(Wire, AcceptsRandomValidMessages) {
  Random r;
  for (int i = 0; i < 300; ++i) {
    rectify::seam_offset_t so{};
    so.utime = r.i64();
    so.seq = r.i64();
    for (double& d : so.offset) d = r.f64();
    so.valid_mask = static_cast<int32_t>(r.i64());
    so.quality = r.f64();
    so.sensor_id = r.str(255);
    expect_valid<rectify::seam_offset_t>(encode(so));

    rectify::joint_state_t js{};
    js.utime = r.i64();
    js.tick = r.i64();
    js.n = r.joints();
    for (int j = 0; j < js.n; ++j) js.names.push_back(r.str(255));
    js.position = r.f64s(js.n);
    js.velocity = r.f64s(js.n);
    js.seq = r.i64();
    expect_valid<rectify::joint_state_t>(encode(js));

    rectify::joint_command_t jc{};
    jc.utime = r.i64();
    jc.tick = r.i64();
    jc.n = r.joints();
    jc.commanded = r.f64s(jc.n);
    jc.programmed = r.f64s(jc.n);
    jc.correction = r.f64s(jc.n);
    jc.seq = r.i64();
    expect_valid<rectify::joint_command_t>(encode(jc));

    rectify::robot_state_t rs{};
    rs.utime = r.i64();
    rs.tick = r.i64();
    rs.n = r.joints();
    rs.measured = r.f64s(rs.n);
    rs.programmed = r.f64s(rs.n);
    rs.path_distance = r.f64();
    rs.has_path_distance = static_cast<int8_t>(r.i64() & 1);
    rs.seq = r.i64();
    expect_valid<rectify::robot_state_t>(encode(rs));

    rectify::rectify_status_t st{};
    st.utime = r.i64();
    st.state = static_cast<int8_t>(r.i64());
    st.x_error[3] = r.f64();
    st.last_error = r.str(255);
    st.robot_link = static_cast<int8_t>(r.i64());
    st.rejected_malformed = r.i64();
    st.deadline_misses = r.i64();
    st.worst_lateness_us = r.i64();
    expect_valid<rectify::rectify_status_t>(encode(st));
  }
}

TEST(Wire, LargestValidMessageIsAccepted) {
  rectify::joint_state_t js{};
  js.n = RECTIFY_MAX_JOINTS;
  js.names.assign(RECTIFY_MAX_JOINTS, std::string(rectify::apps::wire::kMaxStringBytes - 1, 'j'));
  js.position.assign(RECTIFY_MAX_JOINTS, 1.0);
  js.velocity.assign(RECTIFY_MAX_JOINTS, 2.0);
  const Bytes b = encode(js);
  EXPECT_EQ(b.size(), max_encoded_size<rectify::joint_state_t>());
  expect_valid<rectify::joint_state_t>(b);
  Bytes more = b;
  more.push_back(0);
  EXPECT_EQ(check_wire<rectify::joint_state_t>(more.data(), more.size()), WireError::kTrailingBytes);

  rectify::robot_state_t rs{};
  rs.n = RECTIFY_MAX_JOINTS;
  rs.measured.assign(RECTIFY_MAX_JOINTS, 1.0);
  rs.programmed.assign(RECTIFY_MAX_JOINTS, 2.0);
  rs.path_distance = 3.0;
  rs.has_path_distance = 1;
  const Bytes r = encode(rs);
  EXPECT_EQ(r.size(), max_encoded_size<rectify::robot_state_t>());
  expect_valid<rectify::robot_state_t>(r);
  Bytes rmore = r;
  rmore.push_back(0);
  EXPECT_EQ(check_wire<rectify::robot_state_t>(rmore.data(), rmore.size()), WireError::kTrailingBytes);
}

// ---- malformations ----

template <class T>
void expect_refused(const Bytes& b, WireError want, const std::string& what) {
  SCOPED_TRACE(std::string(T::getTypeName()) + ": " + what);
  T out{};
  out.utime = 4242;  // untouched on refusal
  WireError got = WireError::kOk;
  const size_t bytes = allocated_by([&] { got = decode_checked(b.data(), b.size(), out); });
  EXPECT_EQ(got, want);
  EXPECT_EQ(bytes, 0u) << "allocated while refusing";
  EXPECT_EQ(out.utime, 4242);
}

// joint_state_t up to and including n.
Bytes joint_state_with_n(int64_t n) {
  Bytes b = head<rectify::joint_state_t>({1, 2});
  append_be(b, static_cast<uint64_t>(n), 4);
  return b;
}

TEST(Wire, RefusesBadJointCounts) {
  for (int64_t n : {-1LL, static_cast<long long>(INT_MIN), 13LL, 50000000LL, static_cast<long long>(INT_MAX)}) {
    Bytes b = joint_state_with_n(n);
    append_be(b, 0, 8);  // seq
    expect_refused<rectify::joint_state_t>(b, WireError::kLengthField, "n = " + std::to_string(n));
  }
  // The observed one: n = 5e7 in a message of 24 + 4 bytes (no arrays at all).
  expect_refused<rectify::joint_state_t>(joint_state_with_n(50000000), WireError::kLengthField, "n = 5e7, 28 bytes");
  // And cut before n.
  expect_refused<rectify::joint_state_t>(head<rectify::joint_state_t>({1, 2}), WireError::kTruncated, "24 bytes");

  Bytes c = head<rectify::joint_command_t>({1, 2});
  append_be(c, static_cast<uint64_t>(-1), 4);
  append_be(c, 0, 8);
  expect_refused<rectify::joint_command_t>(c, WireError::kLengthField, "joint_command n = -1");
}

// robot_state_t up to and including n.
Bytes robot_state_with_n(int64_t n) {
  Bytes b = head<rectify::robot_state_t>({1, 2});
  append_be(b, static_cast<uint64_t>(n), 4);
  return b;
}

TEST(Wire, RefusesBadRobotStateJointCounts) {
  for (int64_t n : {-1LL, static_cast<long long>(INT_MIN), 13LL, 50000000LL, static_cast<long long>(INT_MAX)}) {
    Bytes b = robot_state_with_n(n);
    append_be(b, 0, 8);  // path_distance
    append_be(b, 1, 1);  // has_path_distance
    append_be(b, 0, 8);  // seq
    expect_refused<rectify::robot_state_t>(b, WireError::kLengthField, "n = " + std::to_string(n));
  }
  // n = 5e7 in a short buffer: 24 + 4 bytes, no arrays at all.
  expect_refused<rectify::robot_state_t>(robot_state_with_n(50000000), WireError::kLengthField, "n = 5e7, 28 bytes");
  // n = -1, also in a short buffer.
  expect_refused<rectify::robot_state_t>(robot_state_with_n(-1), WireError::kLengthField, "n = -1, 28 bytes");
  // And cut before n.
  expect_refused<rectify::robot_state_t>(head<rectify::robot_state_t>({1, 2}), WireError::kTruncated, "24 bytes");
  // n = 6 as in the checked-in vector, but its arrays missing.
  expect_refused<rectify::robot_state_t>(robot_state_with_n(6), WireError::kTruncated, "n = 6, 28 bytes");
}

TEST(Wire, GeneratedDecoderWouldAllocateFromTheLengthField) {
  // Why the check exists: the generated decoder resizes to n before it
  // finds the bytes missing (n = 100 000 here; the controller saw 5e7 = 1.6 GB).
  const Bytes b = joint_state_with_n(100000);
  rectify::joint_state_t m{};
  const size_t raw = allocated_by([&] { EXPECT_LT(m.decode(b.data(), 0, static_cast<int>(b.size())), 0); });
  EXPECT_GE(raw, 100000u * sizeof(std::string));
  rectify::joint_state_t c{};
  WireError e = WireError::kOk;
  EXPECT_EQ(allocated_by([&] { e = decode_checked(b.data(), b.size(), c); }), 0u);
  EXPECT_EQ(e, WireError::kLengthField);

  // robot_state_t the same way (a vector<double> of n before the bytes run out).
  const Bytes r = robot_state_with_n(100000);
  rectify::robot_state_t rm{};
  const size_t rraw = allocated_by([&] { EXPECT_LT(rm.decode(r.data(), 0, static_cast<int>(r.size())), 0); });
  EXPECT_GE(rraw, 100000u * sizeof(double));
  rectify::robot_state_t rc{};
  e = WireError::kOk;
  EXPECT_EQ(allocated_by([&] { e = decode_checked(r.data(), r.size(), rc); }), 0u);
  EXPECT_EQ(e, WireError::kLengthField);
}

// joint_state_t with n = 1 and the given name length field and name bytes.
Bytes joint_state_with_name(int64_t len, const std::string& bytes) {
  Bytes b = joint_state_with_n(1);
  append_be(b, static_cast<uint64_t>(len), 4);
  b.insert(b.end(), bytes.begin(), bytes.end());
  append_be(b, 0, 8);  // position[0]
  append_be(b, 0, 8);  // velocity[0]
  append_be(b, 0, 8);  // seq
  return b;
}

TEST(Wire, RefusesBadStringLengths) {
  for (int64_t len : {0LL, -1LL, static_cast<long long>(INT_MIN), 257LL, 1000000LL, static_cast<long long>(INT_MAX)})
    expect_refused<rectify::joint_state_t>(joint_state_with_name(len, std::string("j1\0", 3)), WireError::kStringLength,
                                           "name length " + std::to_string(len));
  // Valid for contrast.
  rectify::joint_state_t ok{};
  EXPECT_EQ(decode_checked(joint_state_with_name(3, std::string("j1\0", 3)).data(),
                           joint_state_with_name(3, std::string("j1\0", 3)).size(), ok),
            WireError::kOk);
  EXPECT_EQ(ok.names.at(0), "j1");

  // seam_offset_t.sensor_id (the last field) and rectify_status_t.last_error (a middle one).
  Bytes so = encode(rectify::seam_offset_t{});  // sensor_id "" = length 1, one NUL
  for (int64_t len : {0LL, -1LL, static_cast<long long>(INT_MIN)}) {
    Bytes b = so;
    put_be(b, b.size() - 5, static_cast<uint64_t>(len), 4);
    expect_refused<rectify::seam_offset_t>(b, WireError::kStringLength, "sensor_id length " + std::to_string(len));
  }
  rectify::rectify_status_t st{};
  Bytes sb = encode(st);
  // last_error follows 29 fixed fields; find its length field: encode with a marker string.
  st.last_error = "MARK";
  const Bytes marked = encode(st);
  static const char kMark[] = "MARK";
  const auto mark = std::search(marked.begin(), marked.end(), kMark, kMark + 4);
  const size_t at = static_cast<size_t>(mark - marked.begin()) - 4;
  for (int64_t len : {0LL, static_cast<long long>(INT_MIN), 4096LL}) {
    Bytes b = sb;
    put_be(b, at, static_cast<uint64_t>(len), 4);
    expect_refused<rectify::rectify_status_t>(b, WireError::kStringLength, "last_error length " + std::to_string(len));
  }
}

TEST(Wire, RefusesStringsWithoutTheirTerminator) {
  expect_refused<rectify::joint_state_t>(joint_state_with_name(3, "j12"), WireError::kStringTerminator, "no NUL");
  expect_refused<rectify::joint_state_t>(joint_state_with_name(3, std::string("j\0\0", 3)),
                                         WireError::kStringTerminator, "NUL inside");
}

template <class T>
void expect_truncations_and_trailing_refused(const Bytes& b) {
  for (size_t len = 0; len < b.size(); ++len)
    expect_refused<T>(Bytes(b.begin(), b.begin() + static_cast<std::ptrdiff_t>(len)), WireError::kTruncated,
                      "first " + std::to_string(len) + " bytes");
  for (size_t extra : {1, 7, 100}) {
    Bytes more = b;
    more.resize(b.size() + extra, 0xAB);
    expect_refused<T>(more, WireError::kTrailingBytes, "+" + std::to_string(extra) + " bytes");
  }
}

TEST(Wire, RefusesTruncatedAndTrailingBytes) {
  expect_truncations_and_trailing_refused<rectify::seam_offset_t>(read_hex(vector_path("seam_offset_t")));
  expect_truncations_and_trailing_refused<rectify::joint_state_t>(read_hex(vector_path("joint_state_t")));
  expect_truncations_and_trailing_refused<rectify::joint_command_t>(read_hex(vector_path("joint_command_t")));
  expect_truncations_and_trailing_refused<rectify::robot_state_t>(read_hex(vector_path("robot_state_t")));
  expect_truncations_and_trailing_refused<rectify::rectify_status_t>(read_hex(vector_path("rectify_status_t")));
  expect_truncations_and_trailing_refused<rectify::rectify_params_t>(read_hex(vector_path("rectify_params_t")));
  expect_truncations_and_trailing_refused<rectify::sim_truth_t>(read_hex(vector_path("sim_truth_t")));
}

TEST(Wire, RefusesWrongFingerprint) {
  const Bytes js = read_hex(vector_path("joint_state_t"));
  for (size_t bit = 0; bit < 64; ++bit) {
    Bytes b = js;
    b[bit / 8] ^= static_cast<uint8_t>(1u << (bit % 8));
    expect_refused<rectify::joint_state_t>(b, WireError::kFingerprint, "fingerprint bit " + std::to_string(bit));
  }
  // Another type's message on the channel.
  expect_refused<rectify::joint_state_t>(read_hex(vector_path("joint_command_t")), WireError::kFingerprint,
                                         "a command");
  expect_refused<rectify::rectify_status_t>(read_hex(vector_path("seam_offset_t")), WireError::kFingerprint, "a seam");
  // joint_state_t and robot_state_t start alike (utime, tick, n): only the fingerprint tells them apart.
  expect_refused<rectify::robot_state_t>(read_hex(vector_path("joint_state_t")), WireError::kFingerprint,
                                         "a joint state");
  expect_refused<rectify::joint_state_t>(read_hex(vector_path("robot_state_t")), WireError::kFingerprint,
                                         "a robot state");
  expect_refused<rectify::rectify_params_t>(Bytes(), WireError::kTruncated, "empty");
  EXPECT_EQ(check_wire<rectify::sim_truth_t>(nullptr, 0), WireError::kTruncated);
}

TEST(Wire, RefusesHugeMessages) {
  Bytes b = head<rectify::rectify_params_t>({});
  b.resize(1 << 20, 0);
  expect_refused<rectify::rectify_params_t>(b, WireError::kTrailingBytes, "1 MiB");
  Bytes js = joint_state_with_n(12);
  js.resize(1 << 20, 0);  // 12 empty-looking names: length field 0
  expect_refused<rectify::joint_state_t>(js, WireError::kStringLength, "1 MiB joint state");
}

Bytes read_file(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return Bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

// What fuzz_lcm_wire checks, on its checked-in corpus (seeds and regression-* inputs).
template <class T>
void check_like_the_fuzzer(const Bytes& b) {
  T out{};
  WireError got = WireError::kOk;
  const size_t bytes = allocated_by([&] { got = decode_checked(b.data(), b.size(), out); });
  EXPECT_NE(got, WireError::kDecodeFailed);
  if (got != WireError::kOk) {
    EXPECT_EQ(bytes, 0u) << T::getTypeName() << ": allocated while refusing";
    return;
  }
  EXPECT_EQ(encode(out), b) << T::getTypeName() << ": does not re-encode to the input";
}

TEST(Wire, FuzzCorpusInputs) {
  const std::filesystem::path dir = std::filesystem::path(RECTIFY_FUZZ_CORPUS) / "fuzz_lcm_wire";
  size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    SCOPED_TRACE(entry.path().filename().string());
    const Bytes b = read_file(entry.path());
    check_like_the_fuzzer<rectify::seam_offset_t>(b);
    check_like_the_fuzzer<rectify::joint_state_t>(b);
    check_like_the_fuzzer<rectify::joint_command_t>(b);
    check_like_the_fuzzer<rectify::robot_state_t>(b);
    check_like_the_fuzzer<rectify::rectify_status_t>(b);
    check_like_the_fuzzer<rectify::rectify_params_t>(b);
    check_like_the_fuzzer<rectify::sim_truth_t>(b);
    ++files;
  }
  EXPECT_GE(files, 20u);
}

TEST(Wire, RegressionJointCommandNegativeCount) {
  // fuzz_lcm_wire's first find against the unchecked generated decoder (n =
  // 0x80000006: std::length_error from vector::resize, the process ends).
  const Bytes b =
      read_file(std::filesystem::path(RECTIFY_FUZZ_CORPUS) / "fuzz_lcm_wire" / "regression-joint_command-n-negative");
  ASSERT_GT(b.size(), 28u);
  expect_refused<rectify::joint_command_t>(b, WireError::kLengthField, "n = 0x80000006");
}

TEST(Wire, ErrorNamesAreDistinct) {
  std::set<std::string> names;
  for (int k = 0; k < rectify::apps::kWireErrorCount; ++k) {
    names.insert(rectify::apps::wire_error_name(static_cast<WireError>(k)));
    EXPECT_STRNE(rectify::apps::wire_error_text(static_cast<WireError>(k)), "unknown");
  }
  EXPECT_EQ(names.size(), static_cast<size_t>(rectify::apps::kWireErrorCount));
}

// ---- MalformedCounter, subscribe_checked ----

TEST(MalformedCounter, CountsByChannelAndKind) {
  rectify::apps::MalformedCounter c;
  EXPECT_EQ(c.last(), "");
  c.add("A", WireError::kTruncated, 3);
  c.add("A", WireError::kTruncated, 4);
  c.add("B", WireError::kLengthField, 28);
  c.add("B", WireError::kOk, 28);  // not a refusal
  EXPECT_EQ(c.total(), 3);
  EXPECT_EQ(c.count(WireError::kTruncated), 2);
  EXPECT_EQ(c.count("A"), 2);
  EXPECT_EQ(c.count("B", WireError::kLengthField), 1);
  EXPECT_EQ(c.count("C"), 0);
  EXPECT_NE(c.last().find("B"), std::string::npos);
  EXPECT_NE(c.last().find("28 bytes"), std::string::npos);
}

TEST(MalformedCounter, BoundsTheChannelsItKeeps) {
  rectify::apps::MalformedCounter c;
  for (int i = 0; i < 1000; ++i) c.add("garbage" + std::to_string(i), WireError::kFingerprint, 8);
  EXPECT_EQ(c.by_channel().size(), rectify::apps::MalformedCounter::kMaxChannels + 1);
  EXPECT_EQ(c.total(), 1000);
  EXPECT_EQ(c.count(rectify::apps::MalformedCounter::kOtherChannels),
            1000 - static_cast<int64_t>(rectify::apps::MalformedCounter::kMaxChannels));
}

TEST(SubscribeChecked, HandsOnValidMessagesOnlyAndPrintsNothing) {
  lcm::LCM lc("memq://");
  ASSERT_TRUE(lc.good());
  rectify::apps::MalformedCounter malformed;
  std::vector<rectify::joint_state_t> got;
  std::vector<std::string> channels;
  ASSERT_NE(rectify::apps::subscribe_checked<rectify::joint_state_t>(
                lc, "JS", [&got](const rectify::joint_state_t& m) { got.push_back(m); }, malformed),
            nullptr);
  ASSERT_NE(rectify::apps::subscribe_checked<rectify::seam_offset_t>(
                lc, "SO",
                [&channels](const rectify::seam_offset_t&, const lcm::ReceiveBuffer&, const std::string& ch) {
                  channels.push_back(ch);
                },
                malformed),
            nullptr);
  const Bytes valid = read_hex(vector_path("joint_state_t"));
  const Bytes bad_n = joint_state_with_n(50000000);
  const Bytes bad_name = joint_state_with_name(0, "");
  testing::internal::CaptureStderr();
  std::mt19937 rng(7);
  for (int i = 0; i < 2000; ++i) {
    Bytes garbage(rng() % 64);
    for (auto& x : garbage) x = static_cast<uint8_t>(rng());
    const Bytes& b = i % 4 == 0 ? garbage : i % 4 == 1 ? bad_n : i % 4 == 2 ? bad_name : valid;
    ASSERT_EQ(lc.publish("JS", b.data(), static_cast<unsigned>(b.size())), 0);
    ASSERT_GT(lc.handleTimeout(1000), 0);
  }
  const Bytes so = read_hex(vector_path("seam_offset_t"));
  lc.publish("SO", so.data(), static_cast<unsigned>(so.size()));
  lc.publish("SO", valid.data(), static_cast<unsigned>(valid.size()));  // wrong type on the channel
  lc.handleTimeout(1000);
  lc.handleTimeout(1000);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(err, "") << "printed per packet";
  EXPECT_EQ(got.size(), 500u);
  EXPECT_EQ(got.back().names.at(0), "joint_1");
  EXPECT_EQ(malformed.count("JS", WireError::kLengthField), 500);
  EXPECT_EQ(malformed.count("JS", WireError::kStringLength), 500);
  EXPECT_EQ(malformed.count("JS"), 1500);
  EXPECT_EQ(channels, std::vector<std::string>{"SO"});
  EXPECT_EQ(malformed.count("SO", WireError::kFingerprint), 1);
}

TEST(SubscribeChecked, RobotStateHandsOnValidMessagesOnly) {
  lcm::LCM lc("memq://");
  ASSERT_TRUE(lc.good());
  rectify::apps::MalformedCounter malformed;
  std::vector<rectify::robot_state_t> got;
  ASSERT_NE(rectify::apps::subscribe_checked<rectify::robot_state_t>(
                lc, "RS", [&got](const rectify::robot_state_t& m) { got.push_back(m); }, malformed),
            nullptr);
  const Bytes valid = read_hex(vector_path("robot_state_t"));
  const Bytes bad_n = robot_state_with_n(50000000);
  const Bytes negative_n = robot_state_with_n(-1);
  const Bytes joint_state = read_hex(vector_path("joint_state_t"));  // wrong type on the channel
  testing::internal::CaptureStderr();
  for (int i = 0; i < 400; ++i) {
    const Bytes& b = i % 4 == 0 ? bad_n : i % 4 == 1 ? negative_n : i % 4 == 2 ? joint_state : valid;
    ASSERT_EQ(lc.publish("RS", b.data(), static_cast<unsigned>(b.size())), 0);
    ASSERT_GT(lc.handleTimeout(1000), 0);
  }
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(err, "") << "printed per packet";
  ASSERT_EQ(got.size(), 100u);
  EXPECT_EQ(got.back().n, 6);
  EXPECT_EQ(got.back().measured.size(), 6u);
  EXPECT_EQ(got.back().has_path_distance, 1);
  EXPECT_EQ(encode(got.back()), valid);
  EXPECT_EQ(malformed.count("RS", WireError::kLengthField), 200);
  EXPECT_EQ(malformed.count("RS", WireError::kFingerprint), 100);
  EXPECT_EQ(malformed.count("RS"), 300);
}

TEST(SubscribeChecked, ReportsThroughARateLimitedLog) {
  lcm::LCM lc("memq://");
  std::vector<std::string> lines;
  int64_t now = 0;
  rectify::apps::RejectLog log(
      "test", [&now] { return now; }, [&lines](const std::string& l) { lines.push_back(l); });
  rectify::apps::MalformedCounter malformed(&log);
  int handled = 0;
  rectify::apps::subscribe_checked<rectify::sim_truth_t>(
      lc, "T", [&handled](const rectify::sim_truth_t&) { ++handled; }, malformed);
  const Bytes short_msg(5, 0);
  for (int i = 0; i < 50000; ++i) {
    now = i * 100;  // 5 s of 10 kHz flood
    lc.publish("T", short_msg.data(), static_cast<unsigned>(short_msg.size()));
    lc.handleTimeout(1000);
  }
  EXPECT_EQ(handled, 0);
  EXPECT_EQ(malformed.count(WireError::kTruncated), 50000);
  EXPECT_EQ(log.count("malformed_truncated"), 50000);
  EXPECT_LE(lines.size(), 6u);
  EXPECT_GE(lines.size(), 5u);
}

}  // namespace

// fuzz_loop_socket: arbitrary frames from a peer on the loop socket
// (apps/common/message_bus.hpp) into a listening MessageBus subscribed as
// rectify-sim is (JOINT_COMMAND and STATUS, checked decoding), one
// connection per input, the bus answering with frames of its own.
//
// Input: records of [u16 little-endian length n][n bytes], each sent as one
// SOCK_SEQPACKET datagram (a frame: u8 channel length, channel, payload).
//
// Findings: a crash or sanitizer report; more frames handled or refused than
// were sent; a bus that never sees the peer leave after it closed; a handler
// called with a message the checked decoder should have refused.
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>

#include "common/lcm_app.hpp"
#include "common/message_bus.hpp"

namespace {

using rectify::apps::MessageBus;

[[noreturn]] void finding(const char* what) {
  std::fprintf(stderr, "fuzz_loop_socket: %s\n", what);
  std::abort();
}

struct Harness {
  std::string dir, path;
  lcm::LCM lcm{"memq://"};
  rectify::apps::Channels ch;
  rectify::apps::MalformedCounter malformed;
  std::unique_ptr<MessageBus> bus;
  int64_t commands = 0, statuses = 0;

  Harness() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "fuzz-loop-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) finding("mkdtemp failed");
    dir = tmpl;
    path = dir + "/loop.sock";
    bus = std::make_unique<MessageBus>(lcm, "fuzz");
    bus->open_loop_socket(path, MessageBus::Role::kListen, ch.servo_loop());
    rectify::apps::subscribe_checked<rectify::joint_command_t>(
        *bus, ch.joint_command,
        [this](const rectify::joint_command_t& c) {
          if (c.n < 0 || static_cast<size_t>(c.n) != c.commanded.size()) finding("an inconsistent command got through");
          ++commands;
        },
        malformed);
    rectify::apps::subscribe_checked<rectify::rectify_status_t>(
        *bus, ch.status, [this](const rectify::rectify_status_t&) { ++statuses; }, malformed);
  }
  ~Harness() {
    bus.reset();
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

Harness& harness() {
  static Harness h;
  return h;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Harness& h = harness();
  const int fd = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path, h.path.data(), h.path.size());
  if (fd < 0 || connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) finding("cannot connect");
  const auto before = h.bus->loop_stats();
  int64_t sent = 0;
  bool open = true;
  for (size_t i = 0; open && i + 2 <= size;) {
    const size_t n = std::min<size_t>(data[i] | (static_cast<size_t>(data[i + 1]) << 8), size - i - 2);
    for (int spins = 0;; ++spins) {
      if (send(fd, data + i + 2, n, MSG_NOSIGNAL | MSG_DONTWAIT) >= 0) {
        ++sent;
        break;
      }
      if (errno != EAGAIN && errno != EWOULDBLOCK) {
        open = false;  // the bus closed a peer that sent an empty frame (it reads as the end)
        break;
      }
      if (spins > 100000) finding("the bus stopped reading a peer");
      h.bus->handle_timeout(0);  // a full queue: let the bus read
    }
    i += 2 + n;
  }
  // Something to send back: a state, to a peer that may have asked for it.
  rectify::joint_state_t js{};
  js.n = 0;
  h.bus->publish(h.ch.joint_state, &js);
  close(fd);
  for (int k = 0; h.bus->peer_connected() || k == 0; ++k) {
    if (k > 100000) finding("the bus never saw the peer leave");
    h.bus->handle_timeout(0);
  }
  const auto& after = h.bus->loop_stats();
  const int64_t seen =
      (after.frames_received - before.frames_received) + (after.refused_frames - before.refused_frames);
  if (seen > sent) finding("more frames handled or refused than were sent");
  if (h.commands + h.statuses > after.frames_received) finding("a handler ran for a frame that was not received");
  return 0;
}

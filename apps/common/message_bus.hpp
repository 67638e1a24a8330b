// How the LCM processes exchange messages: LCM for every message, and, when
// asked (--loop-socket), the servo loop's channels also over a Unix socket
// between rectify-sim and rectify-controller on one host.
//
// Why a second path: with LCM's UDP multicast a message reaches its receiver
// through LCM's receive thread and a notify pipe, two thread hand-offs in each
// process, and every process receives every datagram on the port, its own
// included. A lockstep tick is a state and its command in series, so those
// hand-offs are most of its time. On the socket a message is one wake-up of
// the receiving thread. LCM still carries every message, so lcm-spy and
// lcm-logger see the run as before.
//
// The socket carries exactly the channels given to open_loop_socket(); a
// node receives those from the socket only (an LCM packet on them is not
// subscribed, so no message is handled twice). Everything else, e.g.
// PARAMS, stays on LCM. A frame is one SOCK_SEQPACKET datagram:
//   u8 L (1..kMaxChannelBytes), L bytes of channel name (printable ASCII),
//   the message as LCM encodes it (checked as an LCM packet is).
// On connecting, each side sends a frame on kSubscribeChannel listing the
// channels it receives from the socket (names separated by NUL), and sends a
// channel only once the peer has asked for it.
// The listening side (rectify-sim) takes one peer at a time, of its own
// user id, and a new one after the last has gone (a controller restarted);
// the connecting side (rectify-controller) retries every 100 ms until the
// listener is there and again after it has gone.
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "common/lcm_wire.hpp"
#include "common/reject_log.hpp"

namespace rectify::apps {

struct LoopSocketStats {
  int64_t frames_sent = 0;
  int64_t frames_received = 0;
  int64_t refused_frames = 0;  // bad framing, or a channel the socket does not carry
  int64_t lost_frames = 0;     // not sent: the peer's queue was full or it had gone (LCM still carried them)
  int64_t connections = 0;
  int64_t disconnects = 0;
  int64_t refused_peers = 0;  // a second peer while one was connected, or another user's
};

class MessageBus {
 public:
  enum class Role { kListen, kConnect };
  using RawHandler = std::function<void(const lcm::ReceiveBuffer&, const std::string& channel)>;

  static constexpr size_t kMaxChannelBytes = 63;
  static constexpr size_t kMaxFrameBytes = 65536;
  static constexpr const char* kSubscribeChannel = "#subscribe";

  // `who` prefixes every line this bus writes to stderr (e.g. "rectify-sim").
  MessageBus(lcm::LCM& lcm, std::string who);
  ~MessageBus();
  MessageBus(const MessageBus&) = delete;
  MessageBus& operator=(const MessageBus&) = delete;

  // Opens the loop socket at `path` for `channels`; call before subscribe().
  // Throws std::runtime_error naming the path when it cannot: too long for a
  // socket address, an existing file that is not a socket, a socket another
  // process listens on, or a system call that fails. A listener replaces a
  // stale socket file (no one listening) and removes its file when destroyed.
  void open_loop_socket(const std::string& path, Role role, const std::set<std::string>& channels);

  // `channel` from the loop socket if it carries it, else from LCM.
  void subscribe(const std::string& channel, RawHandler handler);

  // On LCM, and first on the loop socket if it carries `channel` and a peer
  // is connected. With a loop socket the LCM sends wait, in order, until the
  // next handle_timeout() or flush(), so the peer starts on the frame while
  // they go out.
  void publish_raw(const std::string& channel, const void* data, size_t size);
  template <class T>
  void publish(const std::string& channel, const T* msg) {
    const int size = msg->getEncodedSize();
    if (size < 0) return;
    encoded_.resize(static_cast<size_t>(size));
    if (msg->encode(encoded_.data(), 0, size) != size) return;
    publish_raw(channel, encoded_.data(), static_cast<size_t>(size));
  }

  // Waits up to timeout_ms (0: does not wait) for messages on LCM or the
  // loop socket, a peer connecting or leaving, and handles what came.
  // Returns the number of messages handled, 0 if none, < 0 on an LCM error
  // (as lcm::LCM::handleTimeout does).
  int handle_timeout(int timeout_ms);
  // Sends what publish_raw() left for LCM.
  void flush();

  bool loop_socket_open() const { return !path_.empty(); }
  bool peer_connected() const { return conn_fd_ >= 0; }
  // Connected, and the peer's subscriptions have arrived: frames flow both ways.
  bool peer_greeted() const { return conn_fd_ >= 0 && greeted_; }
  const std::string& loop_socket_path() const { return path_; }
  const LoopSocketStats& loop_stats() const { return stats_; }
  // One line for a summary, "" without a loop socket.
  std::string loop_summary() const;
  // LCM sends that failed, each message lost (e.g. ENETUNREACH while the
  // network is down). stderr names them and says when sends work again, at
  // most one line a second.
  int64_t lcm_send_failures() const { return lcm_send_failures_; }

 private:
  void listen_at(const std::string& path);
  bool try_connect();
  void accept_peer();
  int drain_peer();
  void drop_peer(const char* why);
  void refuse_frame(const std::string& reason, const std::string& detail);
  void peer_connected_now();
  void send_subscriptions();
  void on_peer_subscriptions(const uint8_t* data, size_t size);
  bool send_frame(const std::string& channel, const void* data, size_t size);
  void lcm_send(const std::string& channel, const void* data, size_t size);

  lcm::LCM& lcm_;
  std::string who_;
  std::string path_;
  Role role_ = Role::kListen;
  std::set<std::string> loop_channels_;
  std::map<std::string, RawHandler> loop_handlers_;
  int lcm_subscriptions_ = 0;
  std::set<std::string> peer_wants_;  // what the peer announced it receives from the socket
  bool announce_due_ = false;
  int listen_fd_ = -1;
  int conn_fd_ = -1;
  std::chrono::steady_clock::time_point next_connect_{}, waiting_since_{}, next_reminder_{};
  bool said_waiting_ = false, said_turned_away_ = false;
  bool greeted_ = false;  // the peer's subscriptions have arrived on this connection
  LoopSocketStats stats_;
  RejectLog refused_;
  std::vector<uint8_t> encoded_;
  std::vector<uint8_t> frame_in_;
  struct Pending {
    std::string channel;
    std::vector<uint8_t> bytes;
  };
  std::vector<Pending> pending_lcm_;  // kept between flushes, so its buffers are reused
  size_t n_pending_ = 0;
  int64_t lcm_send_failures_ = 0;
  int64_t failing_ = 0;     // failed sends no stderr line has counted yet
  bool in_outage_ = false;  // the last line said sends fail
  std::chrono::steady_clock::time_point failing_line_{};
};

// subscribe_checked (common/lcm_wire.hpp) through a bus: from the loop socket
// or from LCM, each message checked and decoded alike.
template <class T, class Handler>
void subscribe_checked(MessageBus& bus, const std::string& channel, Handler&& on_message, MalformedCounter& malformed) {
  using H = std::decay_t<Handler>;
  using Sub = wire::CheckedSubscription<T, H>;
  auto state = std::make_shared<Sub>(Sub{H(std::forward<Handler>(on_message)), &malformed});
  bus.subscribe(channel,
                [state](const lcm::ReceiveBuffer& rbuf, const std::string& ch) { Sub::on_raw(&rbuf, ch, state); });
}

}  // namespace rectify::apps

#include "common/message_bus.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <utility>

namespace rectify::apps {

namespace {

using Clock = std::chrono::steady_clock;
constexpr auto kReconnectEvery = std::chrono::milliseconds(100);
constexpr auto kRemindEvery = std::chrono::seconds(10);
constexpr auto kSendFailureLineEvery = std::chrono::seconds(1);  // stderr lines about failed sends
constexpr int kMaxFramesPerCall = 256;  // bounded work per handle_timeout, whatever the peer sends

std::string errno_text() { return std::strerror(errno); }

sockaddr_un address_of(const std::string& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof a.sun_path)
    throw std::runtime_error("--loop-socket: '" + path + "' must be 1 to " + std::to_string(sizeof a.sun_path - 1) +
                             " bytes long (a Unix socket address), got " + std::to_string(path.size()));
  std::memcpy(a.sun_path, path.data(), path.size());
  return a;
}

int seqpacket_socket() {
  const int fd = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) throw std::runtime_error("--loop-socket: socket(): " + errno_text());
  return fd;
}

bool printable_channel(const uint8_t* p, size_t n) {
  for (size_t i = 0; i < n; ++i)
    if (p[i] < 0x21 || p[i] > 0x7e) return false;
  return true;
}

void on_lcm_raw(const lcm::ReceiveBuffer* rbuf, const std::string& channel,
                std::shared_ptr<MessageBus::RawHandler> handler) {
  (*handler)(*rbuf, channel);
}

}  // namespace

MessageBus::MessageBus(lcm::LCM& lcm, std::string who)
    : lcm_(lcm), who_(std::move(who)), refused_(who_.c_str()), frame_in_(kMaxFrameBytes + 1) {}

MessageBus::~MessageBus() {
  flush();
  if (conn_fd_ >= 0) close(conn_fd_);
  if (listen_fd_ >= 0) {
    close(listen_fd_);
    unlink(path_.c_str());
  }
}

void MessageBus::open_loop_socket(const std::string& path, Role role, const std::set<std::string>& channels) {
  if (loop_socket_open()) throw std::logic_error("MessageBus: the loop socket is already open");
  for (const std::string& c : channels)
    if (c.empty() || c.size() > kMaxChannelBytes ||
        !printable_channel(reinterpret_cast<const uint8_t*>(c.data()), c.size()))
      throw std::runtime_error("--loop-socket: channel '" + c + "' cannot go over the loop socket (1 to " +
                               std::to_string(kMaxChannelBytes) + " printable characters)");
  address_of(path);  // throws on a bad length
  role_ = role;
  loop_channels_ = channels;
  if (role == Role::kListen) {
    listen_at(path);
  } else {
    path_ = path;
    try_connect();
  }
  path_ = path;
}

void MessageBus::listen_at(const std::string& path) {
  const sockaddr_un a = address_of(path);
  struct stat st {};
  if (lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode))
      throw std::runtime_error("--loop-socket: '" + path + "' exists and is not a socket; not replacing it");
    // A socket file: in use by a listener, or left by one that has gone.
    const int probe = seqpacket_socket();
    const bool in_use = connect(probe, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0 || errno == EAGAIN;
    close(probe);
    if (in_use) throw std::runtime_error("--loop-socket: another process listens on '" + path + "'");
    if (unlink(path.c_str()) != 0)
      throw std::runtime_error("--loop-socket: cannot remove the stale socket '" + path + "': " + errno_text());
  }
  listen_fd_ = seqpacket_socket();
  // Only this user may connect (the peer's uid is checked again on accept).
  const mode_t old_mask = umask(0077);
  const int bound = bind(listen_fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a);
  umask(old_mask);
  if (bound != 0 || listen(listen_fd_, 2) != 0) {
    const std::string why = errno_text();
    close(listen_fd_);
    listen_fd_ = -1;
    throw std::runtime_error("--loop-socket: cannot listen on '" + path + "': " + why);
  }
}

bool MessageBus::try_connect() {
  next_connect_ = Clock::now() + kReconnectEvery;
  const sockaddr_un a = address_of(path_);
  const int fd = seqpacket_socket();
  if (connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const auto now = Clock::now();
    if (!said_waiting_) {
      std::fprintf(stderr, "%s: loop socket '%s': no listener yet (%s); trying every %lld ms\n", who_.c_str(),
                   path_.c_str(), errno_text().c_str(), static_cast<long long>(kReconnectEvery.count()));
      waiting_since_ = next_reminder_ = now;
    }
    if (now - next_reminder_ >= kRemindEvery) {  // a peer without --loop-socket would never come
      std::fprintf(stderr,
                   "%s: loop socket '%s': still no listener after %.0f s (is rectify-sim running with the same "
                   "--loop-socket?)\n",
                   who_.c_str(), path_.c_str(), std::chrono::duration<double>(now - waiting_since_).count());
      next_reminder_ = now;
    }
    said_waiting_ = true;
    close(fd);
    return false;
  }
  ucred cred{};
  socklen_t len = sizeof cred;
  if (getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0 || cred.uid != geteuid()) {
    ++stats_.refused_peers;
    refused_.reject("loop_peer", "the listener on the loop socket '" + path_ + "' is user id " +
                                     std::to_string(cred.uid) + ", not this process's; not using it");
    close(fd);
    return false;
  }
  conn_fd_ = fd;
  peer_connected_now();  // said once the listener's greeting (its subscriptions) arrives
  return true;
}

void MessageBus::accept_peer() {
  const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
  if (fd < 0) return;  // the peer gave up already, or EAGAIN
  ucred cred{};
  socklen_t len = sizeof cred;
  const bool same_user = getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0 && cred.uid == geteuid();
  if (conn_fd_ >= 0 || !same_user) {
    ++stats_.refused_peers;
    refused_.reject("loop_peer", conn_fd_ >= 0 ? "a second peer on the loop socket while one is connected; closed it"
                                               : "a peer of user id " + std::to_string(cred.uid) +
                                                     " on the loop socket; only this user's processes may connect");
    close(fd);
    return;
  }
  conn_fd_ = fd;
  peer_connected_now();
  std::fprintf(stderr, "%s: loop socket '%s': peer connected (pid %d)\n", who_.c_str(), path_.c_str(),
               static_cast<int>(cred.pid));
}

void MessageBus::peer_connected_now() {
  ++stats_.connections;
  peer_wants_.clear();
  announce_due_ = true;
  greeted_ = false;
}

void MessageBus::send_subscriptions() {
  announce_due_ = false;
  std::string names;
  for (const auto& [channel, handler] : loop_handlers_) {
    if (!names.empty()) names += '\0';
    names += channel;
  }
  send_frame(kSubscribeChannel, names.data(), names.size());
}

void MessageBus::on_peer_subscriptions(const uint8_t* data, size_t size) {
  std::set<std::string> wants;
  size_t start = 0;
  for (size_t i = 0; i <= size && size > 0; ++i) {
    if (i < size && data[i] != 0) continue;
    const size_t len = i - start;
    if (len == 0 || len > kMaxChannelBytes || !printable_channel(data + start, len) || wants.size() >= 64)
      return refuse_frame("loop_frame_subscribe", "a subscription list of " + std::to_string(size) +
                                                      " bytes that is not 1 to 64 channel names");
    wants.emplace(reinterpret_cast<const char*>(data + start), len);
    start = i + 1;
  }
  peer_wants_.clear();
  for (const std::string& c : wants)
    if (loop_channels_.count(c)) peer_wants_.insert(c);  // the rest stays on LCM
  if (!greeted_ && role_ == Role::kConnect)
    std::fprintf(stderr, "%s: loop socket '%s': connected\n", who_.c_str(), path_.c_str());
  greeted_ = true;
  said_waiting_ = false;
  said_turned_away_ = false;
}

void MessageBus::drop_peer(const char* why) {
  if (conn_fd_ < 0) return;
  close(conn_fd_);
  conn_fd_ = -1;
  peer_wants_.clear();
  ++stats_.disconnects;
  next_connect_ = Clock::now() + kReconnectEvery;
  if (role_ == Role::kListen || greeted_) {
    std::fprintf(stderr, "%s: loop socket '%s': peer gone (%s)%s\n", who_.c_str(), path_.c_str(), why,
                 role_ == Role::kConnect ? "; reconnecting" : "; waiting for the next");
  } else if (!said_turned_away_) {
    // Closed before its greeting: the listener has a peer already (or is not a rectify-sim).
    std::fprintf(stderr,
                 "%s: loop socket '%s': the listener closed the connection before greeting (is another controller "
                 "connected?); trying every %lld ms\n",
                 who_.c_str(), path_.c_str(), static_cast<long long>(kReconnectEvery.count()));
    said_turned_away_ = true;
  }
}

void MessageBus::refuse_frame(const std::string& reason, const std::string& detail) {
  ++stats_.refused_frames;
  refused_.reject(reason, "loop socket: " + detail);
}

void MessageBus::subscribe(const std::string& channel, RawHandler handler) {
  if (loop_channels_.count(channel)) {
    loop_handlers_[channel] = std::move(handler);
    if (conn_fd_ >= 0) announce_due_ = true;
    return;
  }
  // A name LCM's regular expressions would misread is refused at start (Channels::finish).
  lcm_.subscribeFunction(channel, &on_lcm_raw, std::make_shared<RawHandler>(std::move(handler)));
  ++lcm_subscriptions_;
}

bool MessageBus::send_frame(const std::string& channel, const void* data, size_t size) {
  const auto length = static_cast<uint8_t>(channel.size());
  iovec iov[3] = {{const_cast<uint8_t*>(&length), 1},
                  {const_cast<char*>(channel.data()), channel.size()},
                  {const_cast<void*>(data), size}};
  msghdr m{};
  m.msg_iov = iov;
  m.msg_iovlen = 3;
  if (1 + channel.size() + size > kMaxFrameBytes) {
    ++stats_.lost_frames;
    return false;
  }
  if (sendmsg(conn_fd_, &m, MSG_NOSIGNAL | MSG_DONTWAIT) >= 0) {
    ++stats_.frames_sent;
    return true;
  }
  ++stats_.lost_frames;
  if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) drop_peer(std::strerror(errno));
  return false;
}

void MessageBus::publish_raw(const std::string& channel, const void* data, size_t size) {
  if (conn_fd_ >= 0 && announce_due_) send_subscriptions();
  if (conn_fd_ >= 0 && peer_wants_.count(channel)) send_frame(channel, data, size);
  if (!loop_socket_open()) {
    lcm_send(channel, data, size);
    return;
  }
  if (n_pending_ == pending_lcm_.size()) pending_lcm_.emplace_back();
  Pending& p = pending_lcm_[n_pending_++];
  p.channel.assign(channel);
  p.bytes.assign(static_cast<const uint8_t*>(data), static_cast<const uint8_t*>(data) + size);
}

void MessageBus::flush() {
  for (size_t i = 0; i < n_pending_; ++i)
    lcm_send(pending_lcm_[i].channel, pending_lcm_[i].bytes.data(), pending_lcm_[i].bytes.size());
  n_pending_ = 0;
}

// A failed send loses its message and the process goes on: the peer's own
// timeouts act on the silence, and this says why it fell silent. At most one
// line a second, however the failures and successes alternate: a failure
// after a quiet second is written at once, the ones after it are counted,
// and sends that work again are written once a line is due.
void MessageBus::lcm_send(const std::string& channel, const void* data, size_t size) {
  errno = 0;
  const int r = lcm_.publish(channel, data, static_cast<unsigned int>(size));
  const int err = errno;
  if (r == 0) {
    if ((failing_ == 0 && !in_outage_) || Clock::now() - failing_line_ < kSendFailureLineEvery) return;
    if (failing_ > 0)
      std::fprintf(stderr, "%s: LCM sends work again (%lld lost since the last line, %lld in all)\n", who_.c_str(),
                   static_cast<long long>(failing_), static_cast<long long>(lcm_send_failures_));
    else
      std::fprintf(stderr, "%s: LCM sends work again (%lld lost in all)\n", who_.c_str(),
                   static_cast<long long>(lcm_send_failures_));
    failing_ = 0;
    in_outage_ = false;
    failing_line_ = Clock::now();
    return;
  }
  ++lcm_send_failures_;
  ++failing_;
  const auto now = Clock::now();
  if (now - failing_line_ < kSendFailureLineEvery) return;
  const char* why = r > 0 ? "only part of the message went out" : err != 0 ? std::strerror(err) : "no reason given";
  std::fprintf(stderr, "%s: LCM send on %s failed (%s): %lld lost since the last line, %lld in all\n", who_.c_str(),
               channel.c_str(), why, static_cast<long long>(failing_), static_cast<long long>(lcm_send_failures_));
  failing_ = 0;
  failing_line_ = now;
  in_outage_ = true;
}

int MessageBus::drain_peer() {
  int handled = 0;
  for (int k = 0; k < kMaxFramesPerCall && conn_fd_ >= 0; ++k) {
    const ssize_t n = recv(conn_fd_, frame_in_.data(), frame_in_.size(), MSG_DONTWAIT | MSG_TRUNC);
    if (n == 0) {
      drop_peer("it closed the socket");
      break;
    }
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) drop_peer(std::strerror(errno));
      break;
    }
    const auto size = static_cast<size_t>(n);
    if (size > kMaxFrameBytes) {
      refuse_frame("loop_frame_size", std::to_string(size) + " bytes, more than " + std::to_string(kMaxFrameBytes));
      continue;
    }
    const size_t length = frame_in_[0];
    if (length == 0 || length > kMaxChannelBytes || 1 + length > size ||
        !printable_channel(frame_in_.data() + 1, length)) {
      refuse_frame("loop_frame_channel", "a frame of " + std::to_string(size) +
                                             " bytes without a channel name (length byte " + std::to_string(length) +
                                             ")");
      continue;
    }
    const std::string channel(reinterpret_cast<const char*>(frame_in_.data() + 1), length);
    if (channel == kSubscribeChannel) {
      on_peer_subscriptions(frame_in_.data() + 1 + length, size - 1 - length);
      continue;
    }
    auto h = loop_handlers_.find(channel);
    if (h == loop_handlers_.end()) {
      refuse_frame("loop_frame_channel", "channel '" + channel + "' is not carried by the loop socket here");
      continue;
    }
    ++stats_.frames_received;
    lcm::ReceiveBuffer rbuf{};
    rbuf.data = frame_in_.data() + 1 + length;
    rbuf.data_size = static_cast<uint32_t>(size - 1 - length);
    rbuf.recv_utime = RejectLog::steady_now_us();
    h->second(rbuf, channel);
    ++handled;
  }
  return handled;
}

int MessageBus::handle_timeout(int timeout_ms) {
  if (!loop_socket_open()) return lcm_.handleTimeout(timeout_ms);
  flush();
  int handled = drain_peer();       // what came while the caller was busy, without a poll
  if (handled > 0) timeout_ms = 0;  // and LCM's, if any, without waiting
  if (role_ == Role::kConnect && conn_fd_ < 0 && Clock::now() >= next_connect_) try_connect();
  if (role_ == Role::kConnect && conn_fd_ < 0) {
    const auto until_retry =
        std::chrono::duration_cast<std::chrono::milliseconds>(next_connect_ - Clock::now()).count() + 1;
    if (until_retry < timeout_ms) timeout_ms = static_cast<int>(std::max<int64_t>(0, until_retry));
  }
  if (conn_fd_ >= 0 && announce_due_) send_subscriptions();
  // Without a subscription LCM has no receive socket (and no receive thread,
  // which getFileno() would start): every datagram on the port would wake it.
  pollfd fds[3];
  nfds_t n = 0;
  int at_lcm = -1, at_conn = -1, at_listen = -1;
  if (lcm_subscriptions_ > 0) {
    at_lcm = static_cast<int>(n);
    fds[n++] = {lcm_.getFileno(), POLLIN, 0};
  }
  if (conn_fd_ >= 0) {
    at_conn = static_cast<int>(n);
    fds[n++] = {conn_fd_, POLLIN, 0};
  }
  if (listen_fd_ >= 0) {
    at_listen = static_cast<int>(n);
    fds[n++] = {listen_fd_, POLLIN, 0};
  }
  const int ready = poll(fds, n, timeout_ms);
  if (ready <= 0) {  // timeout, or EINTR (a signal: the caller checks its stop flag)
    flush();
    return handled;
  }
  if (at_listen >= 0 && (fds[at_listen].revents & POLLIN)) accept_peer();
  if (conn_fd_ >= 0 && announce_due_) send_subscriptions();
  if (at_conn >= 0 && fds[at_conn].revents) handled += drain_peer();
  if (at_lcm >= 0 && (fds[at_lcm].revents & POLLIN)) {
    const int r = lcm_.handleTimeout(0);
    if (r < 0) return r;
    handled += r;
  }
  flush();  // what the handlers answered
  return handled;
}

std::string MessageBus::loop_summary() const {
  if (!loop_socket_open()) return "";
  const LoopSocketStats& s = stats_;
  return "loop socket " + path_ + ": " + std::to_string(s.frames_received) + " frames in, " +
         std::to_string(s.frames_sent) + " out, " + std::to_string(s.refused_frames) + " refused, " +
         std::to_string(s.lost_frames) + " lost; " + std::to_string(s.connections) + " connection(s), " +
         std::to_string(s.disconnects) + " ended, " + std::to_string(s.refused_peers) + " peer(s) refused";
}

}  // namespace rectify::apps

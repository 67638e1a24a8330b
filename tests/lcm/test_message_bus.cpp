// MessageBus (apps/common/message_bus.hpp): the servo loop over a Unix
// socket beside LCM. LCM here is memq:// (in process, no network); the
// sockets live in a private temporary directory.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/message_bus.hpp"

namespace {

namespace fs = std::filesystem;
using rectify::apps::MessageBus;
using Role = MessageBus::Role;

const std::set<std::string> kLoop{"STATE", "COMMAND"};

class MessageBusTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "rectify-bus-test-XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
    path_ = (dir_ / "loop.sock").string();
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  // Handles on every bus until `done` holds (or 3 s pass: the test then fails on what it checks).
  static void pump(const std::vector<MessageBus*>& buses, const std::function<bool()>& done) {
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    while (!done() && std::chrono::steady_clock::now() < give_up)
      for (MessageBus* b : buses) b->handle_timeout(1);
  }

  // A raw SEQPACKET client of the listener, for frames no bus would send.
  int raw_client() const {
    const int fd = socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::memcpy(a.sun_path, path_.data(), path_.size());
    EXPECT_EQ(connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a), 0) << std::strerror(errno);
    return fd;
  }
  static void send_frame(int fd, const std::string& bytes) {
    ASSERT_EQ(send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL), static_cast<ssize_t>(bytes.size()));
  }
  static std::string frame(const std::string& channel, const std::string& payload) {
    return std::string(1, static_cast<char>(channel.size())) + channel + payload;
  }

  fs::path dir_;
  std::string path_;
};

struct Received {
  std::vector<std::string> payloads;
  MessageBus::RawHandler handler() {
    return [this](const lcm::ReceiveBuffer& rbuf, const std::string&) {
      payloads.emplace_back(static_cast<const char*>(rbuf.data), rbuf.data_size);
    };
  }
};

TEST_F(MessageBusTest, LoopChannelsGoOverTheSocketAndStillOnLcm) {
  lcm::LCM lcm_sim{"memq://"}, lcm_ctl{"memq://"};
  MessageBus sim(lcm_sim, "sim"), ctl(lcm_ctl, "ctl");
  sim.open_loop_socket(path_, Role::kListen, kLoop);
  ctl.open_loop_socket(path_, Role::kConnect, kLoop);
  Received at_ctl, at_sim, mirrored;
  ctl.subscribe("STATE", at_ctl.handler());
  sim.subscribe("COMMAND", at_sim.handler());
  // The sim's own LCM sees what it mirrors (memq:// loops back to its own subscribers).
  lcm_sim.subscribeFunction(
      "STATE",
      +[](const lcm::ReceiveBuffer*, const std::string&, Received* r) { r->payloads.emplace_back("mirrored"); },
      &mirrored);
  // Each side announces what it receives.
  pump({&sim, &ctl}, [&] { return sim.peer_greeted() && ctl.peer_greeted(); });
  ASSERT_TRUE(sim.peer_greeted() && ctl.peer_greeted());
  sim.publish_raw("STATE", "tick 1", 6);
  pump({&sim, &ctl}, [&] { return !at_ctl.payloads.empty(); });
  ASSERT_EQ(at_ctl.payloads, std::vector<std::string>{"tick 1"});
  ctl.publish_raw("COMMAND", "cmd 1", 5);
  pump({&sim, &ctl}, [&] { return !at_sim.payloads.empty(); });
  EXPECT_EQ(at_sim.payloads, std::vector<std::string>{"cmd 1"});
  lcm_sim.handleTimeout(10);  // the mirrored STATE, flushed by the sim's handle_timeout
  EXPECT_EQ(mirrored.payloads.size(), 1u);
  EXPECT_EQ(sim.loop_stats().refused_frames + ctl.loop_stats().refused_frames, 0);
  EXPECT_EQ(sim.loop_stats().lost_frames + ctl.loop_stats().lost_frames, 0);
}

TEST_F(MessageBusTest, AChannelThePeerDoesNotReceiveIsNotSent) {
  lcm::LCM lcm_sim{"memq://"}, lcm_ctl{"memq://"};
  MessageBus sim(lcm_sim, "sim"), ctl(lcm_ctl, "ctl");
  sim.open_loop_socket(path_, Role::kListen, kLoop);
  ctl.open_loop_socket(path_, Role::kConnect, kLoop);
  Received at_sim;
  sim.subscribe("COMMAND", at_sim.handler());  // the controller subscribes nothing from the socket
  pump({&sim, &ctl}, [&] { return sim.peer_greeted() && ctl.peer_greeted(); });
  const int64_t sent = sim.loop_stats().frames_sent;
  sim.publish_raw("STATE", "x", 1);
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(100);
  pump({&sim, &ctl}, [&] { return std::chrono::steady_clock::now() > until; });  // anything sent has arrived
  EXPECT_EQ(sim.loop_stats().frames_sent, sent);
  EXPECT_EQ(ctl.loop_stats().refused_frames, 0);
}

TEST_F(MessageBusTest, NonLoopChannelsStayOnLcm) {
  lcm::LCM lcm_ctl{"memq://"};
  MessageBus ctl(lcm_ctl, "ctl");
  ctl.open_loop_socket(path_, Role::kConnect, kLoop);  // no listener: LCM goes on regardless
  Received params;
  ctl.subscribe("PARAMS", params.handler());
  lcm_ctl.publish("PARAMS", "gain", 4);
  pump({&ctl}, [&] { return !params.payloads.empty(); });
  EXPECT_EQ(params.payloads, std::vector<std::string>{"gain"});
  EXPECT_FALSE(ctl.peer_connected());
}

TEST_F(MessageBusTest, MalformedFramesAreRefusedAndTheNextGoodOneIsHandled) {
  lcm::LCM lcm_sim{"memq://"};
  MessageBus sim(lcm_sim, "sim");
  sim.open_loop_socket(path_, Role::kListen, kLoop);
  Received at_sim;
  sim.subscribe("COMMAND", at_sim.handler());
  const int fd = raw_client();
  pump({&sim}, [&] { return sim.peer_connected(); });
  send_frame(fd, std::string("\0COMMAND", 8));                    // length byte 0
  send_frame(fd, std::string(1, '\x40') + std::string(64, 'A'));  // longer than 63
  send_frame(fd, std::string("\x09"
                             "COMMAND",
                             8));  // longer than the frame
  send_frame(fd, std::string("\x07"
                             "COMM\x01ND",
                             8));                                                  // not printable
  send_frame(fd, frame("UNKNOWN", "payload"));                                     // a channel not carried
  send_frame(fd, frame("STATE", "payload"));                                       // carried, not received here
  send_frame(fd, frame("#subscribe", std::string("STATE\0\0", 7)));                // an empty name
  send_frame(fd, frame("COMMAND", std::string(MessageBus::kMaxFrameBytes, 'x')));  // too long
  send_frame(fd, frame("COMMAND", "good"));
  pump({&sim}, [&] { return !at_sim.payloads.empty(); });
  EXPECT_EQ(at_sim.payloads, std::vector<std::string>{"good"});
  EXPECT_EQ(sim.loop_stats().refused_frames, 8);
  EXPECT_TRUE(sim.peer_connected());
  close(fd);
  pump({&sim}, [&] { return !sim.peer_connected(); });
  EXPECT_EQ(sim.loop_stats().disconnects, 1);
}

TEST_F(MessageBusTest, OnePeerAtATimeAndTheNextAfterItHasGone) {
  lcm::LCM lcm_sim{"memq://"}, lcm_a{"memq://"}, lcm_b{"memq://"};
  MessageBus sim(lcm_sim, "sim");
  sim.open_loop_socket(path_, Role::kListen, kLoop);
  auto first = std::make_unique<MessageBus>(lcm_a, "first");
  first->open_loop_socket(path_, Role::kConnect, kLoop);
  pump({&sim, first.get()}, [&] { return sim.peer_connected(); });
  MessageBus second(lcm_b, "second");
  second.open_loop_socket(path_, Role::kConnect, kLoop);
  pump({&sim, first.get(), &second}, [&] { return sim.loop_stats().refused_peers > 0; });
  EXPECT_EQ(sim.loop_stats().refused_peers, 1);
  EXPECT_EQ(sim.loop_stats().connections, 1);
  first.reset();  // the controller stops; the one waiting takes over
  pump({&sim, &second}, [&] { return sim.loop_stats().connections == 2 && second.peer_connected(); });
  EXPECT_EQ(sim.loop_stats().connections, 2);
  EXPECT_EQ(sim.loop_stats().disconnects, 1);
}

TEST_F(MessageBusTest, TheConnectingSideReconnectsAfterTheListenerRestarts) {
  lcm::LCM lcm_sim{"memq://"}, lcm_ctl{"memq://"};
  MessageBus ctl(lcm_ctl, "ctl");
  ctl.open_loop_socket(path_, Role::kConnect, kLoop);
  {
    MessageBus sim(lcm_sim, "sim");
    sim.open_loop_socket(path_, Role::kListen, kLoop);
    pump({&sim, &ctl}, [&] { return ctl.peer_connected() && sim.peer_connected(); });
    ASSERT_TRUE(ctl.peer_connected());
  }
  EXPECT_FALSE(fs::exists(path_)) << "the listener removes its socket file";
  pump({&ctl}, [&] { return !ctl.peer_connected(); });
  EXPECT_EQ(ctl.loop_stats().disconnects, 1);
  MessageBus sim(lcm_sim, "sim");
  sim.open_loop_socket(path_, Role::kListen, kLoop);
  pump({&sim, &ctl}, [&] { return ctl.peer_connected() && sim.peer_connected(); });
  EXPECT_EQ(ctl.loop_stats().connections, 2);
}

TEST_F(MessageBusTest, APeerThatDoesNotReadLosesFramesAndNeverBlocksTheSender) {
  lcm::LCM lcm_sim{"memq://"};
  MessageBus sim(lcm_sim, "sim");
  sim.open_loop_socket(path_, Role::kListen, kLoop);
  const int fd = raw_client();
  send_frame(fd, frame("#subscribe", "STATE"));
  pump({&sim}, [&] { return sim.peer_connected(); });
  sim.handle_timeout(10);  // reads the subscription
  const std::string big(1000, 's');
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 10000; ++i) sim.publish_raw("STATE", big.data(), big.size());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto& st = sim.loop_stats();
  EXPECT_GT(st.lost_frames, 0);
  EXPECT_EQ(st.frames_sent + st.lost_frames, 10000 + 1) << "and the subscription announcement";
  EXPECT_LT(seconds, 60.0) << "a blocked send would never return";
  EXPECT_TRUE(sim.peer_connected()) << "a full queue is not a gone peer";
  close(fd);
}

TEST_F(MessageBusTest, TheSocketFileIsPrivateAndReplacedOnlyWhenStale) {
  lcm::LCM lcm1{"memq://"}, lcm2{"memq://"};
  {
    // A socket file nobody listens on (a crashed run's): replaced.
    const int fd = socket(AF_UNIX, SOCK_SEQPACKET, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::memcpy(a.sun_path, path_.data(), path_.size());
    ASSERT_EQ(bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a), 0);
    close(fd);
  }
  MessageBus sim(lcm1, "sim");
  sim.open_loop_socket(path_, Role::kListen, kLoop);
  struct stat st {};
  ASSERT_EQ(stat(path_.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 077, 0u) << "only this user may connect";
  MessageBus other(lcm2, "other");
  try {
    other.open_loop_socket(path_, Role::kListen, kLoop);
    FAIL() << "a second listener on a live socket";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("another process listens on '" + path_ + "'"), std::string::npos) << e.what();
  }
}

TEST_F(MessageBusTest, RefusesPathsItCannotUse) {
  lcm::LCM lcm{"memq://"};
  const std::string file = (dir_ / "not-a-socket").string();
  std::ofstream(file) << "keep me";
  MessageBus a(lcm, "a");
  EXPECT_THROW(
      try { a.open_loop_socket(file, Role::kListen, kLoop); } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find("exists and is not a socket"), std::string::npos) << e.what();
        throw;
      },
      std::runtime_error);
  EXPECT_EQ(fs::file_size(file), 7u) << "left as it was";
  const std::string long_path = "/tmp/" + std::string(120, 'p');
  MessageBus b(lcm, "b");
  EXPECT_THROW(
      try { b.open_loop_socket(long_path, Role::kConnect, kLoop); } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find("got 125"), std::string::npos) << e.what();
        throw;
      },
      std::runtime_error);
  MessageBus c(lcm, "c");
  EXPECT_THROW(c.open_loop_socket(path_, Role::kListen, {"BAD CHANNEL"}), std::runtime_error);
}

}  // namespace

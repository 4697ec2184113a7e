// ControlServer over real AF_UNIX sockets in a temporary directory. The server runs on the test's
// thread: each test writes with non-blocking client sockets and drives service() itself, so a reply
// is in the client's socket when service() returns, and every timeout is judged by the `now` the
// test passes (no sleeps, no wall-clock margins; the wall clock only ends a hang, after 30 s).
// Expectations come from the protocol (docs/control_socket.md): the framing, the server's own error
// codes, the limits (line length, clients, output, requests per pass), decimation by t_s, the stale
// socket rule, the file mode and group as the gate, SO_PEERCRED passed to the handler.
#include "app/control_server.hpp"
#include "support/temp_dir.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <grp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace pdr::app {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
namespace fs = std::filesystem;
using Clock = ControlServer::Clock;

/// Ends a loop that waits for something that cannot come (a bug), not a margin: a passing run
/// never waits, since the server writes before service() returns.
constexpr auto kHang = 30s;
/// A uid/gid nobody has (as root, the socket's group in the group test).
constexpr gid_t kOtherGroup = 4242;
constexpr uid_t kNobody = 65534;

const Clock::time_point t0 = Clock::time_point{} + 1h;

sockaddr_un address_of(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  return addr;
}

/// The client end: a non-blocking stream socket connected at construction.
class Peer {
 public:
  explicit Peer(const std::string& path) {
    fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    const sockaddr_un addr = address_of(path);
    if (::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) connect_errno_ = errno;
  }
  ~Peer() { close(); }
  Peer(const Peer&) = delete;
  Peer& operator=(const Peer&) = delete;

  int fd() const { return fd_; }
  int connect_errno() const { return connect_errno_; }
  void close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  void shutdown_write() const { ::shutdown(fd_, SHUT_WR); }

  /// Reads what is there, non-blocking. Returns false once the server closed (EOF or ECONNRESET).
  bool drain() {
    char buf[65536];
    for (;;) {
      const ssize_t n = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT);
      if (n > 0) {
        in_.append(buf, static_cast<std::size_t>(n));
        received_ += static_cast<std::size_t>(n);
        continue;
      }
      if (n == 0 || errno == ECONNRESET) {
        closed_ = true;
        return false;
      }
      return true;  // EAGAIN
    }
  }
  /// A complete line already received (without its '\n'), if any.
  std::optional<std::string> take_line() {
    const auto nl = in_.find('\n');
    if (nl == std::string::npos) return std::nullopt;
    std::string line = in_.substr(0, nl);
    in_.erase(0, nl + 1);
    return line;
  }
  bool closed() const { return closed_; }
  std::size_t received() const { return received_; }
  const std::string& pending() const { return in_; }

 private:
  int fd_ = -1;
  int connect_errno_ = 0;
  std::string in_;
  std::size_t received_ = 0;
  bool closed_ = false;
};

bool wall_clock_left(Clock::time_point deadline) { return Clock::now() < deadline; }

/// The fixture: a server at <tmp>/pdrd.sock with a fake handler that records its calls.
class ControlServerTest : public ::testing::Test {
 protected:
  ControlServerTest() {
    params_.path = (dir_.path() / "pdrd.sock").string();
    params_.max_output_bytes = 65536;
  }

  /// The fake handler: a few commands with known replies, unknown_command for the rest.
  json handle(const ControlRequest& r) {
    calls_.push_back(r);
    if (r.cmd == "ping") return json{{"pong", true}};
    if (r.cmd == "throw") throw std::runtime_error("handler failed on purpose");
    if (r.cmd == "members") return json{{"value", 42}, {"nested", {{"a", {1, 2}}}}, {"text", "x"}};
    if (r.cmd == "refuse") return json{{"ok", false}, {"error", {{"code", "not_now"}, {"message", "refused"}}}};
    if (r.cmd == "whoami") return json{{"pid", r.peer.pid}, {"uid", r.peer.uid}, {"gid", r.peer.gid}};
    if (r.cmd == "null") return json();
    if (r.cmd == "array") return json::array({1, 2});
    return json{{"ok", false}, {"error", {{"code", "unknown_command"}, {"message", "unknown command " + r.cmd}}}};
  }

  ControlServer& start() {
    server_ = std::make_unique<ControlServer>(params_, [this](const ControlRequest& r) { return handle(r); });
    return *server_;
  }
  void pump() { server_->service(now_); }

  /// Writes all of `data`, serving between writes when the socket is full. False if the server
  /// closed the connection first.
  bool write(Peer& p, std::string_view data) {
    const auto deadline = Clock::now() + kHang;
    while (!data.empty() && wall_clock_left(deadline)) {
      const ssize_t n = ::send(p.fd(), data.data(), data.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
      if (n > 0) {
        data.remove_prefix(static_cast<std::size_t>(n));
        continue;
      }
      if (n < 0 && (errno == EPIPE || errno == ECONNRESET)) return false;
      pump();
      pollfd pfd{p.fd(), POLLOUT, 0};
      (void)::poll(&pfd, 1, 10);
    }
    return data.empty();
  }

  /// The next line from the server, serving until it comes; nullopt if the server closed first.
  std::optional<std::string> line(Peer& p) {
    const auto deadline = Clock::now() + kHang;
    while (wall_clock_left(deadline)) {
      if (auto l = p.take_line()) return l;
      if (p.closed()) return std::nullopt;
      pump();
      if (!p.drain()) continue;  // closed: what it sent before is taken above
      if (auto l = p.take_line()) return l;
      pollfd pfd{p.fd(), POLLIN, 0};
      (void)::poll(&pfd, 1, 10);
    }
    ADD_FAILURE() << "no line from the server within " << kHang.count() << " s";
    return std::nullopt;
  }

  /// The next line, parsed (a failure if none or not JSON).
  json reply(Peer& p) {
    const auto l = line(p);
    if (!l) {
      ADD_FAILURE() << "the server closed instead of replying";
      return json();
    }
    try {
      return json::parse(*l);  // strict: it also proves the line is valid UTF-8
    } catch (const json::exception& e) {
      ADD_FAILURE() << "reply is not JSON: " << e.what() << ": " << *l;
      return json();
    }
  }

  json request(Peer& p, std::string_view text) {
    EXPECT_TRUE(write(p, text));
    return reply(p);
  }

  /// True once the server has closed `p` (EOF or ECONNRESET), serving meanwhile.
  bool closed(Peer& p) {
    const auto deadline = Clock::now() + kHang;
    while (wall_clock_left(deadline)) {
      pump();
      if (!p.drain()) return true;
      pollfd pfd{p.fd(), POLLIN, 0};
      (void)::poll(&pfd, 1, 10);
    }
    return false;
  }

  /// Nothing but `expected` lines arrive after one service() (the server writes before it returns).
  bool no_line_now(Peer& p) {
    pump();
    p.drain();
    return p.pending().find('\n') == std::string::npos;
  }

  static std::string code_of(const json& r) {
    if (!r.is_object() || !r.contains("error") || !r["error"].contains("code")) return "<no error code>";
    return r["error"]["code"].get<std::string>();
  }
  static std::string message_of(const json& r) {
    if (!r.is_object() || !r.contains("error") || !r["error"].contains("message")) return "";
    return r["error"]["message"].get<std::string>();
  }

  pdr::test::TempDir dir_{"control_server_test"};
  ControlServer::Params params_;
  std::unique_ptr<ControlServer> server_;
  std::vector<ControlRequest> calls_;
  Clock::time_point now_ = t0;
};

runtime::CycleRecord record_at(std::uint64_t n) {
  runtime::CycleRecord r;
  r.cycle = n;
  r.t_s = static_cast<double>(n) * 1e-3;  // the loop's t_s: cycle · period
  r.r = 1.0;
  r.y = 0.5 + static_cast<double>(n) * 1e-6;
  return r;
}

// ---- framing and the server's own errors ----

TEST_F(ControlServerTest, InvalidJsonIsBadJsonNamingTheByteOffsetAndTheClientStays) {
  start();
  Peer p(params_.path);
  const json r = request(p, "{bad\n");
  EXPECT_EQ(r["ok"], false);
  EXPECT_EQ(code_of(r), "bad_json");
  EXPECT_NE(message_of(r).find("at byte 2"), std::string::npos) << message_of(r);
  EXPECT_TRUE(calls_.empty());
  EXPECT_EQ(server_->stats().bad_json, 1u);
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\"}\n")["pong"], true) << "the connection is still served";
}

TEST_F(ControlServerTest, ValueThatIsNotAnObjectIsBadJson) {
  start();
  Peer p(params_.path);
  EXPECT_EQ(code_of(request(p, "[1,2]\n")), "bad_json");
  EXPECT_EQ(code_of(request(p, "42\n")), "bad_json");
  EXPECT_EQ(code_of(request(p, "\"cmd\"\n")), "bad_json");
  EXPECT_TRUE(calls_.empty());
}

TEST_F(ControlServerTest, InvalidUtf8IsBadJsonAndTheReplyIsValidUtf8) {
  start();
  Peer p(params_.path);
  const json r = request(p, "{\"cmd\":\"\xff\xfe\"}\n");  // reply() parses strictly: valid UTF-8 or a failure
  EXPECT_EQ(code_of(r), "bad_json");
  EXPECT_TRUE(calls_.empty());
}

TEST_F(ControlServerTest, NumberBeyondADoubleIsBadJson) {
  start();
  Peer p(params_.path);
  EXPECT_EQ(code_of(request(p, "{\"cmd\":\"ping\",\"x\":1e999}\n")), "bad_json");
  EXPECT_TRUE(calls_.empty());
}

TEST_F(ControlServerTest, TenMegabyteLineIsTooLongAndClosedWhileTheNextClientIsServed) {
  start();
  Peer a(params_.path);
  const std::string huge = "{\"cmd\":\"ping\",\"pad\":\"" + std::string(10 << 20, 'a') + "\"}\n";
  EXPECT_FALSE(write(a, huge)) << "the server closes before it has read 10 MB";
  const json r = reply(a);
  EXPECT_EQ(code_of(r), "too_long");
  EXPECT_TRUE(closed(a));
  EXPECT_EQ(server_->stats().too_long, 1u);
  EXPECT_LT(server_->stats().bytes_received, 1u << 20) << "it stopped reading at the limit";
  EXPECT_EQ(server_->clients(), 0u);
  EXPECT_TRUE(calls_.empty());

  Peer b(params_.path);
  EXPECT_EQ(request(b, "{\"cmd\":\"ping\"}\n")["pong"], true);
}

TEST_F(ControlServerTest, LineOfExactlyTheLimitIsServed) {
  params_.max_request_bytes = 64;
  start();
  Peer p(params_.path);
  std::string line = "{\"cmd\":\"ping\",\"pad\":\"\"}";
  line.insert(line.size() - 2, std::string(64 - line.size(), 'x'));
  ASSERT_EQ(line.size(), 64u);
  EXPECT_EQ(request(p, line + "\n")["pong"], true);
  line.insert(line.size() - 2, "x");
  EXPECT_EQ(code_of(request(p, line + "\n")), "too_long");
}

TEST_F(ControlServerTest, UnknownCommandPassesToTheHandler) {
  start();
  Peer p(params_.path);
  const json r = request(p, "{\"cmd\":\"frobnicate\",\"arg\":1}\n");
  EXPECT_EQ(r["ok"], false);
  EXPECT_EQ(code_of(r), "unknown_command");
  ASSERT_EQ(calls_.size(), 1u);
  EXPECT_EQ(calls_[0].cmd, "frobnicate");
  EXPECT_EQ(calls_[0].msg["arg"], 1) << "the handler gets the whole request";
  EXPECT_EQ(server_->stats().handler_calls, 1u);
}

TEST_F(ControlServerTest, CmdMissingOrNotAStringIsABadRequest) {
  start();
  Peer p(params_.path);
  EXPECT_EQ(code_of(request(p, "{\"cmd\":5}\n")), "bad_request");
  EXPECT_EQ(code_of(request(p, "{\"cmd\":null}\n")), "bad_request");
  EXPECT_EQ(code_of(request(p, "{\"cmd\":[\"ping\"]}\n")), "bad_request");
  const json missing = request(p, "{\"command\":\"ping\"}\n");
  EXPECT_EQ(code_of(missing), "bad_request");
  EXPECT_NE(message_of(missing).find("cmd"), std::string::npos);
  EXPECT_TRUE(calls_.empty());
  EXPECT_EQ(server_->stats().bad_request, 4u);
}

TEST_F(ControlServerTest, IdIsEchoedInEveryKindOfReply) {
  start();
  Peer p(params_.path);
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\",\"id\":7}\n")["id"], 7);
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\",\"id\":\"abc\"}\n")["id"], "abc");
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\",\"id\":{\"a\":[1]}}\n")["id"], json::parse("{\"a\":[1]}"));
  EXPECT_EQ(request(p, "{\"cmd\":\"nope\",\"id\":8}\n")["id"], 8) << "handler's error";
  EXPECT_EQ(request(p, "{\"cmd\":5,\"id\":9}\n")["id"], 9) << "bad_request";
  EXPECT_EQ(request(p, "{\"cmd\":\"subscribe\",\"rate_hz\":0,\"id\":10}\n")["id"], 10) << "bad_argument";
  EXPECT_EQ(request(p, "{\"cmd\":\"subscribe\",\"rate_hz\":1,\"id\":11}\n")["id"], 11) << "subscribe";
  EXPECT_FALSE(request(p, "{\"cmd\":\"ping\"}\n").contains("id")) << "no id, none echoed";
}

TEST_F(ControlServerTest, HandlerReplyMembersAppearAfterOkAndId) {
  start();
  Peer p(params_.path);
  ASSERT_TRUE(write(p, "{\"cmd\":\"members\",\"id\":1}\n"));
  const auto raw = line(p);
  ASSERT_TRUE(raw);
  EXPECT_EQ(raw->rfind("{\"ok\":true,\"id\":1,", 0), 0u) << *raw;
  const json r = json::parse(*raw);
  EXPECT_EQ(r["value"], 42);
  EXPECT_EQ(r["nested"]["a"], json::array({1, 2}));
  EXPECT_EQ(r["text"], "x");

  const json refused = request(p, "{\"cmd\":\"refuse\"}\n");
  EXPECT_EQ(refused["ok"], false) << "the handler's ok is respected";
  EXPECT_EQ(code_of(refused), "not_now");

  EXPECT_EQ(request(p, "{\"cmd\":\"null\"}\n"), json::parse("{\"ok\":true}"));
  EXPECT_EQ(code_of(request(p, "{\"cmd\":\"array\"}\n")), "internal") << "a reply that is not an object";
}

TEST_F(ControlServerTest, HandlerThatThrowsGetsInternalAndTheServerGoesOn) {
  start();
  Peer p(params_.path);
  const json r = request(p, "{\"cmd\":\"throw\",\"id\":3}\n");
  EXPECT_EQ(r["ok"], false);
  EXPECT_EQ(r["id"], 3);
  EXPECT_EQ(code_of(r), "internal");
  EXPECT_EQ(message_of(r), "handler failed on purpose");
  EXPECT_EQ(server_->stats().handler_errors, 1u);
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\"}\n")["pong"], true);
  Peer q(params_.path);
  EXPECT_EQ(request(q, "{\"cmd\":\"ping\"}\n")["pong"], true);
}

TEST_F(ControlServerTest, DeepNestingIsBadJsonWithoutCrashing) {
  start();
  Peer p(params_.path);
  const json r = request(p, std::string(10000, '[') + std::string(10000, ']') + "\n");
  EXPECT_EQ(code_of(r), "bad_json");
  EXPECT_NE(message_of(r).find("nesting deeper than 16 at byte 17"), std::string::npos) << message_of(r);
  const json unclosed = request(p, "{\"cmd\":\"ping\",\"a\":" + std::string(10000, '{') + "\n");
  EXPECT_EQ(code_of(unclosed), "bad_json");
  EXPECT_TRUE(calls_.empty());
}

TEST_F(ControlServerTest, NestingOfSixteenIsServedAndSeventeenIsNot) {
  start();
  Peer p(params_.path);
  const auto nested = [](int depth) {  // the request object is level 1
    return "{\"cmd\":\"ping\",\"a\":" + std::string(static_cast<std::size_t>(depth - 1), '[') +
           std::string(static_cast<std::size_t>(depth - 1), ']') + "}\n";
  };
  EXPECT_EQ(request(p, nested(16))["pong"], true);
  EXPECT_EQ(code_of(request(p, nested(17))), "bad_json");
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\",\"s\":\"" + std::string(100, '[') + "\"}\n")["pong"], true)
      << "brackets inside a string do not nest";
  EXPECT_EQ(calls_.size(), 2u);
}

TEST_F(ControlServerTest, PartialLineIsCompletedAcrossTwoWrites) {
  start();
  Peer p(params_.path);
  ASSERT_TRUE(write(p, "{\"cmd\":\"pi"));
  EXPECT_TRUE(no_line_now(p));
  EXPECT_TRUE(calls_.empty());
  ASSERT_TRUE(write(p, "ng\",\"id\":1}\n"));
  const json r = reply(p);
  EXPECT_EQ(r["pong"], true);
  EXPECT_EQ(r["id"], 1);
  EXPECT_EQ(calls_.size(), 1u);
}

TEST_F(ControlServerTest, TwoRequestsInOneWriteAreAnsweredInOrder) {
  start();
  Peer p(params_.path);
  ASSERT_TRUE(write(p, "{\"cmd\":\"ping\",\"id\":1}\n{\"cmd\":\"nope\",\"id\":2}\n"));
  const json first = reply(p);
  const json second = reply(p);
  EXPECT_EQ(first["id"], 1);
  EXPECT_EQ(first["pong"], true);
  EXPECT_EQ(second["id"], 2);
  EXPECT_EQ(code_of(second), "unknown_command");
}

TEST_F(ControlServerTest, CrlfAndBlankLinesAreAccepted) {
  start();
  Peer p(params_.path);
  EXPECT_EQ(request(p, "\n  \r\n{\"cmd\":\"ping\",\"id\":1}\r\n")["id"], 1);
  EXPECT_EQ(server_->stats().requests, 1u) << "blank lines are not requests";
}

TEST_F(ControlServerTest, FloodingClientGetsBoundedWorkPerPass) {
  params_.max_requests_per_pass = 8;
  start();
  Peer p(params_.path);
  std::string flood;
  for (int i = 0; i < 100; ++i) flood += "{\"cmd\":\"ping\",\"id\":" + std::to_string(i) + "}\n";
  ASSERT_TRUE(write(p, flood));  // 2 KB: one write, no service() needed
  std::size_t passes = 0;
  std::size_t most = 0;
  while (calls_.size() < 100 && passes < 1000) {
    const std::size_t before = calls_.size();
    pump();
    ++passes;
    most = std::max(most, calls_.size() - before);
    p.drain();
  }
  EXPECT_EQ(calls_.size(), 100u);
  EXPECT_LE(most, 8u) << "handler calls in one service()";
  EXPECT_GE(passes, 13u);
  for (int i = 0; i < 100; ++i) {
    EXPECT_EQ(reply(p)["id"], i);
  }
}

// ---- clients: count, limits, peers that go away ----

TEST_F(ControlServerTest, HundredClientsConnectAndDrop) {
  params_.max_clients = 128;
  start();
  std::vector<std::unique_ptr<Peer>> peers;
  for (int i = 0; i < 100; ++i) {
    peers.push_back(std::make_unique<Peer>(params_.path));
    EXPECT_EQ(peers.back()->connect_errno(), 0) << "client " << i;
    if (i % 16 == 15) pump();  // the listen backlog is 64
  }
  const auto deadline = Clock::now() + kHang;
  while (server_->clients() < 100 && wall_clock_left(deadline)) pump();
  EXPECT_EQ(server_->clients(), 100u);
  EXPECT_EQ(server_->stats().accepted, 100u);
  peers.clear();
  while (server_->clients() > 0 && wall_clock_left(deadline)) pump();
  EXPECT_EQ(server_->clients(), 0u);
  EXPECT_EQ(server_->stats().closed_by_peer, 100u);
  EXPECT_EQ(server_->stats().refused_full, 0u);
  Peer late(params_.path);
  EXPECT_EQ(request(late, "{\"cmd\":\"ping\"}\n")["pong"], true);
}

TEST_F(ControlServerTest, ClientBeyondMaxClientsGetsBusyAndIsClosed) {
  params_.max_clients = 2;
  start();
  Peer a(params_.path);
  Peer b(params_.path);
  pump();
  ASSERT_EQ(server_->clients(), 2u);
  Peer c(params_.path);
  const json r = reply(c);
  EXPECT_EQ(code_of(r), "busy");
  EXPECT_TRUE(closed(c));
  EXPECT_EQ(server_->stats().refused_full, 1u);
  EXPECT_EQ(server_->clients(), 2u);
  EXPECT_EQ(request(a, "{\"cmd\":\"ping\"}\n")["pong"], true);
  EXPECT_EQ(request(b, "{\"cmd\":\"ping\"}\n")["pong"], true);
}

TEST_F(ControlServerTest, PeerThatLeavesBeforeItsReplyIsCountedOnce) {
  start();
  Peer p(params_.path);
  ASSERT_TRUE(write(p, "{\"cmd\":\"ping\"}\n"));
  p.close();
  pump();
  pump();
  EXPECT_EQ(server_->clients(), 0u);
  EXPECT_EQ(server_->stats().closed_by_peer, 1u);
  Peer q(params_.path);
  EXPECT_EQ(request(q, "{\"cmd\":\"ping\"}\n")["pong"], true);
}

TEST_F(ControlServerTest, HalfClosedClientGetsItsRepliesThenIsClosed) {
  start();
  Peer p(params_.path);
  ASSERT_TRUE(write(p, "{\"cmd\":\"ping\",\"id\":1}\n{\"cmd\":\"ping\",\"id\":2}"));  // the last line unterminated
  p.shutdown_write();
  EXPECT_EQ(reply(p)["id"], 1);
  EXPECT_EQ(reply(p)["id"], 2) << "an unterminated last line is taken at EOF";
  EXPECT_TRUE(closed(p));
  EXPECT_EQ(server_->stats().closed_by_peer, 1u);
  EXPECT_EQ(server_->clients(), 0u);
}

// ---- timeouts, judged by the `now` passed to service() ----

TEST_F(ControlServerTest, UnfinishedLineTimesOut) {
  params_.request_timeout = 5000ms;
  start();
  Peer p(params_.path);
  ASSERT_TRUE(write(p, "{\"cmd\":\"pi"));
  pump();  // read at t0
  now_ = t0 + 4999ms;
  EXPECT_TRUE(no_line_now(p));
  EXPECT_EQ(server_->clients(), 1u);
  now_ = t0 + 5000ms;
  const json r = reply(p);
  EXPECT_EQ(code_of(r), "request_timeout");
  EXPECT_TRUE(closed(p));
  EXPECT_EQ(server_->stats().dropped_timeout, 1u);
  EXPECT_TRUE(calls_.empty());
}

TEST_F(ControlServerTest, EndedLinesDoNotTimeOut) {
  params_.request_timeout = 5000ms;
  start();
  Peer p(params_.path);
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\"}\n")["pong"], true);
  now_ = t0 + 60s;
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\"}\n")["pong"], true);
  EXPECT_EQ(server_->stats().dropped_timeout, 0u);
}

TEST_F(ControlServerTest, IdleClientIsClosedCountingFromItsLastInput) {
  params_.idle_timeout = 600s;
  start();
  Peer p(params_.path);
  pump();  // accepted at t0
  now_ = t0 + 300s;
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\"}\n")["pong"], true);  // input at t0 + 300 s
  now_ = t0 + 899s;
  EXPECT_TRUE(no_line_now(p));
  EXPECT_EQ(server_->clients(), 1u);
  now_ = t0 + 900s;
  EXPECT_EQ(code_of(reply(p)), "idle_timeout");
  EXPECT_TRUE(closed(p));
  EXPECT_EQ(server_->stats().dropped_idle, 1u);
}

TEST_F(ControlServerTest, SubscriberIsNotClosedForIdleness) {
  params_.idle_timeout = 600s;
  start();
  Peer p(params_.path);
  EXPECT_EQ(request(p, "{\"cmd\":\"subscribe\",\"rate_hz\":1}\n")["ok"], true);
  now_ = t0 + 6000s;
  pump();
  EXPECT_EQ(server_->clients(), 1u);
  EXPECT_EQ(server_->stats().dropped_idle, 0u);
}

// ---- subscriptions ----

TEST_F(ControlServerTest, SubscribeRefusesARateOutOfRange) {
  params_.max_subscribe_hz = 1000.0;
  start();
  Peer p(params_.path);
  for (const char* rate : {"0", "-1", "\"NaN\"", "1e9", "1000.5", "true", "null"}) {
    const json r = request(p, std::string("{\"cmd\":\"subscribe\",\"rate_hz\":") + rate + "}\n");
    EXPECT_EQ(code_of(r), "bad_argument") << "rate_hz " << rate;
    EXPECT_NE(message_of(r).find("(0, 1000] Hz"), std::string::npos) << message_of(r);
  }
  EXPECT_EQ(code_of(request(p, "{\"cmd\":\"subscribe\"}\n")), "bad_argument") << "rate_hz missing";
  EXPECT_EQ(server_->subscribers(), 0u);
  server_->publish(record_at(0));
  EXPECT_TRUE(no_line_now(p)) << "no record for a refused subscription";
  const json ok = request(p, "{\"cmd\":\"subscribe\",\"rate_hz\":1000}\n");
  EXPECT_EQ(ok["subscribed"]["rate_hz"], 1000) << "the bound itself is allowed";
  EXPECT_TRUE(calls_.empty()) << "subscribe is the server's own";
}

TEST_F(ControlServerTest, SlowSubscriberIsDroppedWhileAReadingOneGetsEveryDueRecord) {
  params_.max_output_bytes = 65536;
  start();
  Peer reader(params_.path);
  Peer slow(params_.path);
  EXPECT_EQ(request(reader, "{\"cmd\":\"subscribe\",\"rate_hz\":100}\n")["subscribed"]["rate_hz"], 100);
  EXPECT_EQ(request(slow, "{\"cmd\":\"subscribe\",\"rate_hz\":100}\n")["subscribed"]["rate_hz"], 100);
  const std::size_t slow_before = slow.received();  // its reply; from here on it never reads

  std::vector<std::string> lines;  // what the reader got, in order
  std::optional<std::uint64_t> dropped_at;
  std::uint64_t n = 0;
  for (; n < 2'000'000 && (!dropped_at || n < *dropped_at + 1000); ++n) {
    server_->publish(record_at(n));
    if (!dropped_at && server_->stats().dropped_slow > 0) dropped_at = n;
    if (n % 10 == 9) {
      pump();
      reader.drain();
      while (auto l = reader.take_line()) lines.push_back(*l);
    }
  }
  pump();
  reader.drain();
  while (auto l = reader.take_line()) lines.push_back(*l);

  ASSERT_TRUE(dropped_at) << "the subscriber that never reads was not dropped";
  EXPECT_EQ(server_->stats().dropped_slow, 1u);
  EXPECT_EQ(server_->clients(), 1u);
  EXPECT_EQ(*dropped_at % 10, 0u) << "dropped when a record was queued";

  // Every 10th record by t_s (1 kHz records, 100 Hz), none missing, none extra, in order.
  ASSERT_EQ(lines.size(), (n + 9) / 10);
  std::size_t due_bytes_at_drop = 0;
  std::size_t last_line_bytes = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const json rec = json::parse(lines[i]);
    ASSERT_EQ(rec["record"]["t_s"].get<double>(), record_at(10 * i).t_s) << "line " << i;
    if (10 * i <= *dropped_at) {
      due_bytes_at_drop += lines[i].size() + 1;
      last_line_bytes = lines[i].size() + 1;
    }
  }
  // The slow one got what its socket took; the rest was unsent when it was dropped: more than the
  // bound with the last line, not more without it.
  EXPECT_TRUE(closed(slow));
  const std::size_t got = slow.received() - slow_before;
  EXPECT_GT(due_bytes_at_drop - got, params_.max_output_bytes);
  EXPECT_LE(due_bytes_at_drop - last_line_bytes - got, params_.max_output_bytes);
}

TEST_F(ControlServerTest, DecimationFollowsTheRecordTimeWithoutDrift) {
  start();
  Peer p(params_.path);
  EXPECT_EQ(request(p, "{\"cmd\":\"subscribe\",\"rate_hz\":300}\n")["ok"], true);
  std::vector<double> got;
  for (std::uint64_t n = 0; n < 10000; ++n) {
    server_->publish(record_at(n));
    if (n % 10 == 9) {
      pump();
      p.drain();
      while (auto l = p.take_line()) got.push_back(json::parse(*l)["record"]["t_s"].get<double>());
    }
  }
  // Due times k/300 s from the first record: the record due is the first at or after it, n = ceil(10 k / 3).
  std::vector<double> expected;
  for (std::uint64_t k = 0; k < 3000; ++k) expected.push_back(record_at((10 * k + 2) / 3).t_s);
  EXPECT_EQ(got, expected);
}

TEST_F(ControlServerTest, FirstRecordAfterSubscribingIsDueAtOnce) {
  start();
  Peer p(params_.path);
  for (std::uint64_t n = 0; n < 7; ++n) server_->publish(record_at(n));
  EXPECT_EQ(request(p, "{\"cmd\":\"subscribe\",\"rate_hz\":100}\n")["ok"], true);
  server_->publish(record_at(7));
  server_->publish(record_at(8));
  server_->publish(record_at(17));
  server_->publish(record_at(18));
  std::vector<double> got;
  for (int i = 0; i < 2; ++i) got.push_back(reply(p)["record"]["t_s"].get<double>());
  EXPECT_EQ(got, (std::vector<double>{record_at(7).t_s, record_at(17).t_s}));
  EXPECT_TRUE(no_line_now(p));
}

TEST_F(ControlServerTest, UnsubscribeStopsTheRecords) {
  start();
  Peer p(params_.path);
  EXPECT_EQ(request(p, "{\"cmd\":\"subscribe\",\"rate_hz\":1000}\n")["ok"], true);
  server_->publish(record_at(0));
  EXPECT_TRUE(reply(p).contains("record"));
  const json r = request(p, "{\"cmd\":\"unsubscribe\"}\n");
  EXPECT_EQ(r["ok"], true);
  EXPECT_EQ(r["unsubscribed"], true);
  server_->publish(record_at(1));
  EXPECT_TRUE(no_line_now(p));
  EXPECT_EQ(server_->subscribers(), 0u);
  EXPECT_EQ(server_->stats().records_sent, 1u);
}

TEST_F(ControlServerTest, RecordLineHoldsTheTraceColumnsRoundTrippable) {
  start();
  Peer p(params_.path);
  EXPECT_EQ(request(p, "{\"cmd\":\"subscribe\",\"rate_hz\":1000}\n")["ok"], true);
  runtime::CycleRecord rec;
  rec.cycle = 12;
  rec.t_s = 0.1;
  rec.r = 1.0 / 3.0;
  rec.y = -1e-300;
  rec.u = 123456.789;
  rec.spool_percent = std::nextafter(1.0, 2.0);
  rec.e = 5e-324;
  rec.y_3 = 1e308;
  rec.u_2 = -0.0;
  rec.tau_s = 0.8342;
  rec.faults = 5;
  rec.flags = 17;
  rec.wake_latency_ns = 12345;
  rec.exec_ns = -1;
  server_->publish(rec);
  const json line = reply(p);
  ASSERT_TRUE(line.contains("record"));
  EXPECT_EQ(line.size(), 1u);
  const json& r = line["record"];
  std::set<std::string> keys;
  for (auto it = r.begin(); it != r.end(); ++it) keys.insert(it.key());
  EXPECT_EQ(keys, (std::set<std::string>{"t_s", "r", "y", "u", "spool_percent", "e", "y_3", "u_2", "tau_s",
                                         "faults", "flags", "wake_latency_us", "exec_us"}));
  EXPECT_EQ(r["t_s"].get<double>(), rec.t_s);
  EXPECT_EQ(r["r"].get<double>(), rec.r);
  EXPECT_EQ(r["y"].get<double>(), rec.y);
  EXPECT_EQ(r["u"].get<double>(), rec.u);
  EXPECT_EQ(r["spool_percent"].get<double>(), rec.spool_percent);
  EXPECT_EQ(r["e"].get<double>(), rec.e);
  EXPECT_EQ(r["y_3"].get<double>(), rec.y_3);
  EXPECT_TRUE(std::signbit(r["u_2"].get<double>()));
  EXPECT_EQ(r["tau_s"].get<double>(), rec.tau_s);
  EXPECT_EQ(r["faults"], 5);
  EXPECT_EQ(r["flags"], 17);
  EXPECT_EQ(r["wake_latency_us"].get<double>(), 12.345);
  EXPECT_EQ(r["exec_us"].get<double>(), -0.001);

  rec.t_s = 0.2;
  rec.r = std::numeric_limits<double>::infinity();
  server_->publish(rec);
  EXPECT_TRUE(reply(p)["record"]["r"].is_null()) << "JSON has no inf";
}

TEST_F(ControlServerTest, PollFdsAskForOutputOnlyWhilePending) {
  start();
  Peer p(params_.path);
  EXPECT_EQ(request(p, "{\"cmd\":\"subscribe\",\"rate_hz\":1000}\n")["ok"], true);
  const auto events_of_client = [this] {
    std::vector<pollfd> fds;
    server_->add_poll_fds(fds);
    EXPECT_EQ(fds.size(), 2u) << "the listening socket and the client";
    return fds.size() == 2 ? fds[1].events : short{-1};
  };
  EXPECT_EQ(events_of_client(), POLLIN);
  server_->publish(record_at(0));
  EXPECT_EQ(events_of_client(), POLLIN | POLLOUT) << "a record is queued";
  pump();
  EXPECT_EQ(events_of_client(), POLLIN) << "written";
}

// ---- the socket file ----

TEST_F(ControlServerTest, StaleSocketFileIsReplaced) {
  {
    const int s = ::socket(AF_UNIX, SOCK_STREAM, 0);
    const sockaddr_un addr = address_of(params_.path);
    ASSERT_EQ(::bind(s, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0);
    ::close(s);  // the file stays, nobody listens: a crashed pdrd's socket
  }
  ASSERT_TRUE(fs::is_socket(params_.path));
  start();
  Peer p(params_.path);
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\"}\n")["pong"], true);
}

TEST_F(ControlServerTest, LiveSocketIsRefusedAndKeepsServing) {
  start();
  ControlServer::Params second = params_;
  try {
    ControlServer other(second, [](const ControlRequest&) { return json(); });
    ADD_FAILURE() << "a second server bound a served path";
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code().value(), EADDRINUSE);
    EXPECT_NE(std::string(e.what()).find("another pdrd is serving " + params_.path), std::string::npos) << e.what();
  }
  Peer p(params_.path);
  EXPECT_EQ(request(p, "{\"cmd\":\"ping\"}\n")["pong"], true) << "the first server's socket is intact";
}

TEST_F(ControlServerTest, NonSocketFileIsRefusedAndLeftAlone) {
  std::ofstream(params_.path) << "keep me\n";
  try {
    start();
    ADD_FAILURE() << "bound over a regular file";
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code().value(), EEXIST);
    EXPECT_NE(std::string(e.what()).find(params_.path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not a socket"), std::string::npos) << e.what();
  }
  std::ifstream in(params_.path);
  std::string content;
  std::getline(in, content);
  EXPECT_EQ(content, "keep me");
}

TEST_F(ControlServerTest, MissingDirectoryIsNamed) {
  params_.path = (dir_.path() / "missing" / "pdrd.sock").string();
  try {
    start();
    ADD_FAILURE() << "bound in a missing directory";
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code().value(), ENOENT);
    const std::string what = e.what();
    EXPECT_NE(what.find((dir_.path() / "missing").string() + " does not exist"), std::string::npos) << what;
    EXPECT_NE(what.find("RuntimeDirectory="), std::string::npos) << what;
  }
}

TEST_F(ControlServerTest, DestructorUnlinksItsSocketOnly) {
  start();
  server_.reset();
  EXPECT_FALSE(fs::exists(params_.path));

  start();
  fs::remove(params_.path);
  std::ofstream(params_.path) << "a successor's\n";
  server_.reset();
  EXPECT_TRUE(fs::exists(params_.path)) << "not the file it bound: left alone";
}

TEST_F(ControlServerTest, SocketFileGetsTheModeAndGroup) {
  const bool root = ::geteuid() == 0;
  params_.mode = 0660;
  params_.group = root ? kOtherGroup : ::getegid();
  const mode_t old_umask = ::umask(077);  // the bits must come from chmod, not from the umask
  start();
  ::umask(old_umask);
  struct stat st {};
  ASSERT_EQ(::lstat(params_.path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 07777, 0660u);
  EXPECT_EQ(st.st_gid, *params_.group);
}

/// Runs `child` in a forked process (which sets its own credentials) and serves meanwhile; returns
/// its exit status (-1: it did not end within kHang, and was killed).
template <typename F>
int run_child_serving(F child, ControlServer& server, Clock::time_point now) {
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(child());
  const auto deadline = Clock::now() + kHang;
  int status = 0;
  while (wall_clock_left(deadline)) {
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    server.service(now);
    (void)::poll(nullptr, 0, 10);
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return -1;
}

/// In a forked child: become nobody with the given supplementary groups, connect to `path`; with
/// `ask`, send whoami and require uid 65534 in the reply. Exit 0 (connected), 1 (EACCES), 2 (other
/// connect error), 3 (credentials), 4 (reply).
int connect_as_nobody(const std::string& path, const std::vector<gid_t>& groups, bool ask) {
  if (::setgroups(groups.size(), groups.data()) != 0 || ::setgid(kNobody) != 0 || ::setuid(kNobody) != 0) return 3;
  const int s = ::socket(AF_UNIX, SOCK_STREAM, 0);
  const sockaddr_un addr = address_of(path);
  if (::connect(s, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) return errno == EACCES ? 1 : 2;
  if (!ask) return 0;
  const timeval guard{30, 0};
  ::setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &guard, sizeof(guard));
  const char req[] = "{\"cmd\":\"whoami\"}\n";
  if (::send(s, req, sizeof(req) - 1, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof(req) - 1)) return 4;
  std::string got;
  char buf[512];
  while (got.find('\n') == std::string::npos) {
    const ssize_t n = ::recv(s, buf, sizeof buf, 0);
    if (n <= 0) return 4;
    got.append(buf, static_cast<std::size_t>(n));
  }
  return got.find("\"uid\":65534") != std::string::npos ? 0 : 4;
}

TEST_F(ControlServerTest, PeerOutsideTheGroupIsRefusedAtConnect) {
  if (::geteuid() != 0) {
    GTEST_SKIP() << "needs root (to become uid 65534 in a child); not run, not passed";
  }
  params_.mode = 0660;
  params_.group = kOtherGroup;
  fs::permissions(dir_.path(), fs::perms(0755));  // the directory must not be what refuses
  start();
  const std::string path = params_.path;
  EXPECT_EQ(run_child_serving([&] { return connect_as_nobody(path, {}, false); }, *server_, now_), 1)
      << "nobody, outside the socket's group: EACCES expected (exit 1)";
  EXPECT_EQ(run_child_serving([&] { return connect_as_nobody(path, {kOtherGroup}, true); }, *server_, now_), 0)
      << "nobody in the socket's group: connects, and its uid reaches the handler (exit 0)";
  EXPECT_EQ(server_->stats().accepted, 1u) << "the refused peer never reached the server";
}

TEST_F(ControlServerTest, PeerCredentialsReachTheHandler) {
  start();
  Peer p(params_.path);
  const json r = request(p, "{\"cmd\":\"whoami\"}\n");
  EXPECT_EQ(r["pid"], ::getpid());
  EXPECT_EQ(r["uid"], ::geteuid());
  EXPECT_EQ(r["gid"], ::getegid());
  ASSERT_EQ(calls_.size(), 1u);
  EXPECT_EQ(calls_[0].client, 1u);
}

TEST_F(ControlServerTest, RejectsInvalidParams) {
  const auto refused = [this](auto change) {
    ControlServer::Params p = params_;
    change(p);
    EXPECT_THROW(static_cast<void>(ControlServer(p, [](const ControlRequest&) { return json(); })), std::invalid_argument);
  };
  refused([](ControlServer::Params& p) { p.path.clear(); });
  refused([](ControlServer::Params& p) { p.max_clients = 0; });
  refused([](ControlServer::Params& p) { p.max_request_bytes = 0; });
  refused([](ControlServer::Params& p) { p.max_output_bytes = 100; });
  refused([](ControlServer::Params& p) { p.max_read_bytes_per_pass = 0; });
  refused([](ControlServer::Params& p) { p.request_timeout = 0ms; });
  refused([](ControlServer::Params& p) { p.idle_timeout = -1ms; });
  refused([](ControlServer::Params& p) { p.max_subscribe_hz = std::nan(""); });
  refused([](ControlServer::Params& p) { p.max_subscribe_hz = 0.0; });
  refused([](ControlServer::Params& p) { p.max_requests_per_pass = 0; });
  refused([](ControlServer::Params& p) { p.mode = 01777; });
  EXPECT_THROW(static_cast<void>(ControlServer(params_, ControlServer::Handler{})), std::invalid_argument);
  ControlServer::Params long_path = params_;
  long_path.path = "/tmp/" + std::string(200, 'x');
  try {
    ControlServer s(long_path, [](const ControlRequest&) { return json(); });
    ADD_FAILURE() << "a 205-byte path was accepted";
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code().value(), ENAMETOOLONG);
  }
  EXPECT_FALSE(fs::exists(params_.path)) << "nothing was bound";
}

}  // namespace
}  // namespace pdr::app

// libFuzzer harness: the control socket as a client reaches it — any bytes written to a connection
// of pdrd's ControlServer (framing, line length, the nesting scan, JSON, UTF-8, the request's shape)
// and, for what parses, the supervisor's command handler (every command's arguments: set-reference,
// identify, retuner, ...) over a real RT loop that is not running. Per input: a fresh supervisor
// and loop (no state carried from one input to the next: a crash reproduces from its input alone),
// connect, write the input, close the writing side, serve until the server has answered and closed,
// then drop a client the server still holds (a subscriber is kept after a half-close, by design:
// a record sent to it finds the socket gone). Oracles: no crash, no exception out of the handler or
// the server (both counted: a trap), at most one reply line per request line, and no client left.
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "app/control_server.hpp"
#include "app/supervisor_rig.hpp"

namespace {

struct Bench {
  Bench() {
    const char* tmp = std::getenv("TMPDIR");
    std::string dir = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") + "/pdr-fuzz-control-XXXXXX";
    if (mkdtemp(dir.data()) == nullptr) std::abort();
    dir_ = dir;
    path = dir + "/pdrd.sock";
    pdr::app::ControlServer::Params p;
    p.path = path;
    p.max_request_bytes = 256;  // below libFuzzer's 4096-byte inputs: too_long is reachable
    server = std::make_unique<pdr::app::ControlServer>(
        p, [this](const pdr::app::ControlRequest& r) { return rig->supervisor->handle(r); });
  }
  ~Bench() {  // at the fuzzer's exit: the socket and its directory go
    server.reset();
    ::unlink(path.c_str());
    ::rmdir(dir_.c_str());
  }
  std::unique_ptr<pdr::test::SupervisorRig> rig;
  std::string path;
  std::unique_ptr<pdr::app::ControlServer> server;
  std::string dir_;
};

Bench* bench = nullptr;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  static Bench b;
  bench = &b;
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Bench& b = *bench;
  b.rig = std::make_unique<pdr::test::SupervisorRig>(
      pdr::test::SupervisorRig::FromYaml{},
      pdr::test::daemon_yaml("proposed", "auto", 250, "{source: socket, rate_limit_per_s: 0.5}"));
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return 0;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, b.path.c_str(), b.path.size() + 1);
  if (connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    close(fd);
    return 0;
  }
  const auto now = pdr::app::ControlServer::Clock::now();
  b.server->service(now);  // accept
  std::size_t sent = 0;
  while (sent < size) {
    const ssize_t n = send(fd, data + sent, size - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n <= 0) break;
    sent += static_cast<std::size_t>(n);
    b.server->service(now);
  }
  shutdown(fd, SHUT_WR);
  // The server handles 8 lines per client per pass: enough passes for every line of an input.
  std::string out;
  char buf[65536];
  for (int pass = 0; pass < 4096; ++pass) {
    b.server->service(now);
    const ssize_t n = recv(fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n > 0) out.append(buf, static_cast<std::size_t>(n));
    else if (n == 0) break;  // the server closed its side
  }
  close(fd);
  b.server->publish(pdr::runtime::CycleRecord{});  // a subscriber left behind: its send fails, it goes
  b.server->service(now);
  b.server->service(now);
  // An exception out of the handler (the supervisor's argument checks must answer, not throw) or
  // out of the server's own handling of a client; a client the server still holds.
  if (b.server->stats().handler_errors != 0 || b.server->stats().internal_errors != 0) __builtin_trap();
  if (b.server->clients() != 0) __builtin_trap();
  std::size_t lines_in = 1, lines_out = 0;
  for (std::size_t i = 0; i < sent; ++i) lines_in += data[i] == '\n' ? 1 : 0;
  for (char c : out) lines_out += c == '\n' ? 1 : 0;
  if (lines_out > lines_in) __builtin_trap();
  return 0;
}

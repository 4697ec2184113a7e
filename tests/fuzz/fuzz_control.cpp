// libFuzzer harness: the control socket as a client reaches it — any bytes written to a connection
// of pdrd's ControlServer (framing, the nesting scan, JSON, UTF-8, the request's shape) and, for
// what parses, the supervisor's command handler (every command's arguments: set-reference,
// identify, record, retuner, ...) over a real RT loop that is not running. Per input: connect, write
// it, close the writing side, serve until the server has answered, read the replies. Oracles: no
// crash, no exception out of the handler or the server (they would be counted: a trap), and one
// reply line at most per request line.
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
  Bench() : rig(pdr::test::SupervisorRig::FromYaml{}, pdr::test::daemon_yaml("proposed", "auto", 250, "{source: socket, rate_limit_per_s: 0.5}")) {
    char dir[] = "/tmp/pdr-fuzz-control-XXXXXX";
    if (mkdtemp(dir) == nullptr) std::abort();
    path = std::string(dir) + "/pdrd.sock";
    pdr::app::ControlServer::Params p;
    p.path = path;
    p.max_request_bytes = 4096;
    server = std::make_unique<pdr::app::ControlServer>(
        p, [this](const pdr::app::ControlRequest& r) { return rig.supervisor->handle(r); });
    dir_ = dir;
  }
  ~Bench() {  // at the fuzzer's exit: the socket and its directory go
    server.reset();
    ::unlink(path.c_str());
    ::rmdir(dir_.c_str());
  }
  pdr::test::SupervisorRig rig;
  std::string path;
  std::unique_ptr<pdr::app::ControlServer> server;
  std::string dir_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static Bench b;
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
  std::string out;
  char buf[65536];
  for (int pass = 0; pass < 64; ++pass) {
    b.server->service(now);
    const ssize_t n = recv(fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n > 0) out.append(buf, static_cast<std::size_t>(n));
    else if (n == 0) break;  // the server closed its side
  }
  close(fd);
  b.server->service(now);  // the server sees the close
  // An exception out of the handler (the supervisor's argument checks must answer, not throw) or
  // out of the server's own handling of a client.
  if (b.server->stats().handler_errors != 0 || b.server->stats().internal_errors != 0) __builtin_trap();
  std::size_t lines_in = 1, lines_out = 0;
  for (std::size_t i = 0; i < sent; ++i) lines_in += data[i] == '\n' ? 1 : 0;
  for (char c : out) lines_out += c == '\n' ? 1 : 0;
  if (lines_out > lines_in) __builtin_trap();
  return 0;
}

// pdrd as a process, over the cannelloni-compatible UDP transport, against a plant peer written
// here (a PlantModel of the manipulator answering each SYNC): the sd_notify protocol against a
// real NOTIFY_SOCKET listener, SIGTERM/SIGHUP, --check, --stats-json, staleness, and refusal to
// start without real-time when it is required. No kernel CAN needed (the vcan runs are issue 5's).
#include <fcntl.h>
#include <signal.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <grp.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "can/bus_settings.hpp"
#include "can/encoder_codec.hpp"
#include "can/sync_codec.hpp"
#include "can/udp_bus.hpp"
#include "can/valve_codec.hpp"
#include "control/plant_model.hpp"
#include "control/transfer_function.hpp"
#include "support/child_process.hpp"
#include "support/notify_listener.hpp"
#include "support/temp_dir.hpp"

namespace {

using namespace std::chrono_literals;
const std::string kPdrd = PDRD_BINARY;
const std::string kSource = PDR_SOURCE_DIR;

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

using pdr::test::free_udp_port;

// pdrd as a child process: the exit status, or -1 after the timeout (then it is killed).
struct Process : pdr::test::ChildProcess {
  Process(const std::vector<std::string>& argv, const std::vector<std::string>& env,
          std::function<void()> in_child = {})
      : pdr::test::ChildProcess(argv, env, std::move(in_child)) {}
  int wait(std::chrono::milliseconds timeout) { return ChildProcess::wait(timeout).value_or(-1); }
};

// The manipulator answering SYNCs over UDP, on its own thread: y(k+1) from the last valve command.
class PlantPeer {
 public:
  PlantPeer(std::uint16_t local_port, std::uint16_t pdrd_port)
      : bus_(pdr::can::UdpBus::Config{.local_address = "127.0.0.1", .local_port = local_port,
                                      .peer_address = "127.0.0.1", .peer_port = pdrd_port}),
        plant_(pdr::control::PlantModel::zoh(pdr::control::TransferFunction({0.3103}, {0.8681, 1.0}), 0.8342, 1e-3)) {
    thread_ = std::thread([this] { run(); });
  }
  ~PlantPeer() {
    stop_ = true;
    thread_.join();
  }
  void set_answering(bool on) { answering_ = on; }
  double spool() const { return spool_.load(); }
  std::uint16_t control_word() const { return control_word_.load(); }
  double y() const { return y_.load(); }
  long syncs() const { return syncs_.load(); }

 private:
  void run() {
    const pdr::can::FrameLayout layout;
    while (!stop_) {
      can_frame f{};
      pdr::can::RxInfo info{};
      const pdr::can::RxStatus st = bus_.receive(f, info);
      if (st == pdr::can::RxStatus::Empty) {
        std::this_thread::sleep_for(100us);
        continue;
      }
      if (st != pdr::can::RxStatus::Frame) continue;
      const pdr::can::ValveCommand v = pdr::can::decode_valve(f, layout.valve);
      if (v.status == pdr::can::CodecStatus::Ok) {
        spool_ = v.spool_percent;
        control_word_ = v.control_word;
      } else if (pdr::can::is_sync(f, layout.sync)) {
        ++syncs_;
        plant_.update(spool_.load() / 10.0);  // ±100 % = ±10 units
        y_ = plant_.output();
        if (!answering_) continue;
        can_frame enc{};
        if (pdr::can::encode_encoder(0, y_.load(), layout.encoder, enc) == pdr::can::CodecStatus::Ok) (void)bus_.send(enc);
      }
    }
  }
  pdr::can::UdpBus bus_;
  pdr::control::PlantModel plant_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, answering_{true};
  std::atomic<double> spool_{0.0}, y_{0.0};
  std::atomic<std::uint16_t> control_word_{0};
  std::atomic<long> syncs_{0};
};

// A pdrd config over UDP on the given ports.
std::string write_config(const std::string& dir, std::uint16_t pdrd_port, std::uint16_t plant_port,
                         const std::string& tau = "3.5136", const std::string& extra = "",
                         const std::string& reference = "{value: 0.8}") {
  const std::string path = dir + "/pdrd.yaml";
  std::ofstream out(path);
  out << "loop: {rate_hz: 1000}\n"
         "realtime: {enabled: true, priority: 50, lock_memory: true, require_realtime: false}\n"
         "bus: {transport: udp, udp: {local: \"127.0.0.1:" << pdrd_port << "\", peer: \"127.0.0.1:" << plant_port << "\"}}\n"
         "model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}\n"
         "reference: " << reference << "\n"
         "controller: {kind: proposed, lambda: 0.5, tau_s: " << tau << ", lowpass_time_constant_s: 0.2, output_limits: [-10, 10]}\n"
         "valve: {full_scale_units: 10, safe_percent: 0, control_word_enable: 0x000F, control_word_safe: 0x0000}\n"
         "safety: {encoder_timeout_ms: 200, recovery_cycles: 20}\n"
         "telemetry: {status_period_s: 0.2}\n" << extra;
  return path;
}


// The bounds on waits below are hang bounds (tens of seconds for what takes a few), never margins
// on what is judged: judgements use the daemon's own clock (its trace, its statistics) or the order
// of events, so that a loaded machine slows a test down instead of failing it.
constexpr auto kHang = 60s;

// Polls `done` every millisecond until it holds or kHang has passed; returns whether it held.
template <class F>
bool eventually(F&& done) {
  const auto end = std::chrono::steady_clock::now() + kHang;
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(1ms);
  }
  return true;
}

// Waits for a datagram containing `needle`; returns all datagrams seen.
bool await(pdr::test::NotifyListener& l, const std::string& needle, std::chrono::milliseconds timeout,
           std::vector<std::string>* seen = nullptr) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    auto d = l.receive(50ms);
    if (!d) continue;
    if (seen) seen->push_back(*d);
    if (d->find(needle) != std::string::npos) return true;
  }
  return false;
}

TEST(PdrdProcessTest, CheckAcceptsTheShippedConfigsAndNamesTheBadKey) {
  const pdr::test::TempDir tmp("pdrd_process_test");
  const std::string dir = tmp.path().string();
  for (const char* cfg : {"/config/pdrd.yaml", "/config/examples/pdrd_udp.yaml", "/config/examples/pdrd_vcan.yaml",
                          "/config/examples/pdrd_canopen.yaml"}) {
    Process p({kPdrd, "--config", kSource + cfg, "--check"}, {});
    EXPECT_EQ(p.wait(kHang), 0) << cfg << ": " << p.output();
  }
  Process bad({kPdrd, "--config", kSource + "/config/pdrd.yaml", "--check", "--set", "safety.encoder_timeout_ms=-5"}, {});
  EXPECT_EQ(bad.wait(kHang), 2);
  const std::string out = bad.output();
  EXPECT_NE(out.find("safety.encoder_timeout_ms"), std::string::npos) << out;
  EXPECT_NE(out.find("-5"), std::string::npos) << out;
  EXPECT_NE(out.find("allowed"), std::string::npos) << out;
  Process unstable({kPdrd, "--config", kSource + "/config/pdrd.yaml", "--check", "--set", "controller.kind=smith",
                    "--set", "model.kind=ipdt"}, {});
  EXPECT_EQ(unstable.wait(kHang), 2) << unstable.output();
}

// The shipped config at 1 kHz: SYNC (55 bits worst case), encoder (135), valve (95) = 285 kbit/s.
TEST(PdrdProcessTest, CheckJudgesTheBusLoadAgainstTheBitrateAndRefusesAbove90Percent) {
  Process fits({kPdrd, "--config", kSource + "/config/pdrd.yaml", "--check", "--set", "bus.bitrate_bps=1000000"}, {});
  EXPECT_EQ(fits.wait(kHang), 0) << fits.output();
  EXPECT_NE(fits.output().find("bus load 285.0 kbit/s worst case = 28.5 % of 1000.0 kbit/s (bus.bitrate_bps)"),
            std::string::npos)
      << fits.output();
  Process tight({kPdrd, "--config", kSource + "/config/pdrd.yaml", "--check", "--set", "bus.bitrate_bps=500000"}, {});
  EXPECT_EQ(tight.wait(kHang), 0) << tight.output();
  EXPECT_NE(tight.output().find("warning: bus load 285.0 kbit/s worst case = 57.0 %"), std::string::npos) << tight.output();
  Process over({kPdrd, "--config", kSource + "/config/pdrd.yaml", "--check", "--set", "bus.bitrate_bps=250000"}, {});
  EXPECT_EQ(over.wait(kHang), 2) << over.output();
  EXPECT_NE(over.output().find("114.0 % of 250.0 kbit/s (bus.bitrate_bps), above 90 %"), std::string::npos)
      << over.output();
  Process start({kPdrd, "--config", kSource + "/config/pdrd.yaml", "--set", "bus.bitrate_bps=250000"}, {});
  EXPECT_EQ(start.wait(kHang), 78) << "a start refuses what --check refuses: " << start.output();
}

TEST(PdrdProcessTest, NotifiesReadyWatchdogStatusAndStoppingAndLeavesTheValveSafeOnSigterm) {
  const pdr::test::TempDir tmp("pdrd_process_test");
  const std::string dir = tmp.path().string();
  const std::uint16_t base = free_udp_port(), peer = free_udp_port();
  PlantPeer plant(peer, base);
  pdr::test::NotifyListener listener;
  const std::string cfg = write_config(dir, base, peer);
  const std::string notify = "NOTIFY_SOCKET=" + listener.path();
  Process p({kPdrd, "--config", cfg, "--stats-json", dir + "/stats.json"}, {notify, "WATCHDOG_USEC=400000"});
  std::vector<std::string> seen;
  ASSERT_TRUE(await(listener, "READY=1", kHang, &seen)) << p.output();
  // The cadence (half the interval, only while the heartbeat advances) is WatchdogGateTest's.
  EXPECT_TRUE(await(listener, "WATCHDOG=1", kHang, &seen));
  EXPECT_TRUE(await(listener, "WATCHDOG=1", kHang, &seen));
  EXPECT_TRUE(await(listener, "STATUS=", kHang, &seen));
  // It controls: y rises towards 0.8 rad/s through the dead time and the lag.
  EXPECT_TRUE(eventually([&] { return plant.y() > 0.6; })) << p.output();
  EXPECT_EQ(plant.control_word(), 0x000F);
  kill(p.pid(), SIGTERM);
  EXPECT_TRUE(await(listener, "STOPPING=1", kHang, &seen));
  EXPECT_EQ(p.wait(kHang), 0) << p.output();
  EXPECT_TRUE(eventually([&] { return plant.control_word() == 0x0000; })) << "the last command is the safe one";
  EXPECT_EQ(plant.spool(), 0.0);
  EXPECT_EQ(plant.control_word(), 0x0000);
  const std::string stats = slurp(dir + "/stats.json");
  EXPECT_NE(stats.find("\"cycles\": "), std::string::npos) << stats;
  EXPECT_NE(stats.find("\"wake_latency\": {"), std::string::npos) << stats;
  EXPECT_NE(stats.find("\"p99_9_us\""), std::string::npos) << stats;
  EXPECT_NE(stats.find("\"encoder_valid\""), std::string::npos) << stats;
}

// Judged in the daemon's own cycles (its --trace): from the last cycle that read a valid encoder
// frame to the first cycle with the safe command, at most the 200 ms timeout (the frame itself
// reached the socket after the cycle before: ControlLoopTest checks that bound on the bus).
TEST(PdrdProcessTest, StaleEncoderGivesTheSafeCommandWithinTheTimeoutAndRecovers) {
  const pdr::test::TempDir tmp("pdrd_process_test");
  const std::string dir = tmp.path().string();
  const std::uint16_t base = free_udp_port(), peer = free_udp_port();
  PlantPeer plant(peer, base);
  pdr::test::NotifyListener listener;
  const std::string cfg = write_config(dir, base, peer);
  Process p({kPdrd, "--config", cfg, "--stats-json", dir + "/stats.json", "--trace", dir + "/trace.csv"},
            {"NOTIFY_SOCKET=" + listener.path()});
  ASSERT_TRUE(await(listener, "READY=1", kHang)) << p.output();
  ASSERT_TRUE(eventually([&] { return plant.spool() != 0.0; })) << p.output();
  plant.set_answering(false);
  ASSERT_TRUE(eventually([&] { return plant.control_word() == 0x0000; })) << p.output();
  EXPECT_EQ(plant.spool(), 0.0);
  plant.set_answering(true);
  EXPECT_TRUE(eventually([&] { return plant.control_word() == 0x000F; })) << "recovered";
  kill(p.pid(), SIGTERM);
  EXPECT_EQ(p.wait(kHang), 0);
  const std::string stats = slurp(dir + "/stats.json");
  EXPECT_NE(stats.find("\"stale_events\": 1"), std::string::npos) << stats;
  EXPECT_NE(stats.find("\"recoveries\": 1"), std::string::npos) << stats;
  // The trace: t_s (column 1) and flags (column 11: bit 0 fresh, bit 1 safe, bit 4 controlled).
  std::ifstream trace(dir + "/trace.csv");
  std::string line;
  std::getline(trace, line);
  // The loop skips grid points after a late wake-up (skip-on-grid): cycles the trace does not have.
  // The safe command comes in the first cycle run once the timeout can have passed, so a skip just
  // before it moves it by the skipped time (a loaded host without SCHED_FIFO), not more.
  constexpr double kPeriod = 0.001;
  double last_fresh = -1.0, gap = -1.0, prev_t = -1.0, skipped_before_safe = 0.0;
  bool controlled = false;
  while (std::getline(trace, line) && gap < 0.0) {
    std::vector<std::string> col;
    std::stringstream row(line);
    for (std::string c; std::getline(row, c, ',');) col.push_back(c);
    ASSERT_GE(col.size(), 11u) << line;
    const double t = std::stod(col[0]);
    const unsigned flags = static_cast<unsigned>(std::stoul(col[10]));
    if ((flags & 1u) && !(flags & 2u)) last_fresh = t;
    if (flags & 16u) controlled = true;
    if (controlled && (flags & 2u)) {
      gap = t - last_fresh;
      skipped_before_safe = std::max(0.0, t - prev_t - kPeriod);
    }
    prev_t = t;
  }
  ASSERT_GT(gap, 0.0) << "no stale episode in the trace";
  EXPECT_LE(gap, 0.200 + skipped_before_safe + 1e-6) << "skipped just before: " << skipped_before_safe << " s";
  EXPECT_GE(gap, 0.200 - 2e-3) << "not early either";
}

// Connects to `path`; -1 when the connection is refused.
int control_connect(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  path.copy(a.sun_path, sizeof a.sun_path - 1);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// One request line to pdrd's control socket and its reply line ("" when it cannot connect; the
// socket exists once pdrd is READY).
std::string control_request(const std::string& path, const std::string& line) {
  const int fd = control_connect(path);
  if (fd < 0) return "";
  std::string reply;
  const std::string req = line + "\n";
  if (::write(fd, req.data(), req.size()) == static_cast<ssize_t>(req.size())) {
    char c = 0;
    while (::read(fd, &c, 1) == 1 && c != '\n') reply += c;
  }
  ::close(fd);
  return reply;
}

// The control socket of a running pdrd over UDP with the plant: set-reference moves the axis to the
// new set-point (closed loop: the plant's y settles there), disable gives the valve the safe command,
// enable resumes, and pdrd logs each state-changing command with the peer's pid.
TEST(PdrdProcessTest, ControlSocketSetsTheReferenceDisablesAndEnables) {
  const pdr::test::TempDir tmp("pdrd_process_test");
  const std::string dir = tmp.path().string();
  const std::uint16_t base = free_udp_port(), peer = free_udp_port();
  PlantPeer plant(peer, base);
  pdr::test::NotifyListener listener;
  const std::string sock = dir + "/pdrd.sock";
  const std::string cfg = write_config(dir, base, peer, "3.5136", "control: {socket: " + sock + "}\n",
                                       "{source: socket, rate_limit_per_s: 1.0, min: -1, max: 1}");
  Process p({kPdrd, "--config", cfg}, {"NOTIFY_SOCKET=" + listener.path()});
  ASSERT_TRUE(await(listener, "READY=1", kHang)) << p.output();
  std::string reply = control_request(sock, R"({"cmd":"set-reference","value":0.5,"id":1})");
  EXPECT_NE(reply.find(R"("ok":true)"), std::string::npos) << reply;
  EXPECT_TRUE(eventually([&] { return std::abs(plant.y() - 0.5) < 0.02; })) << "y = " << plant.y() << "\n" << p.output();
  reply = control_request(sock, R"({"cmd":"set-reference","value":3})");
  EXPECT_NE(reply.find(R"("code":"out_of_range")"), std::string::npos) << reply;
  reply = control_request(sock, R"({"cmd":"disable"})");
  EXPECT_NE(reply.find(R"("ok":true)"), std::string::npos) << reply;
  EXPECT_TRUE(eventually([&] { return plant.control_word() == 0x0000 && plant.spool() == 0.0; })) << p.output();
  EXPECT_TRUE(eventually([&] {
    return control_request(sock, R"({"cmd":"status"})").find(R"("state":"disabled")") != std::string::npos;
  }));
  reply = control_request(sock, R"({"cmd":"enable"})");
  EXPECT_NE(reply.find(R"("ok":true)"), std::string::npos) << reply;
  EXPECT_TRUE(eventually([&] { return plant.control_word() == 0x000F; })) << p.output();
  kill(p.pid(), SIGTERM);
  EXPECT_EQ(p.wait(kHang), 0) << p.output();
  const std::string me = "from pid " + std::to_string(::getpid()) + " uid " + std::to_string(::getuid());
  EXPECT_NE(p.output().find("set-reference 0.5 " + me), std::string::npos) << p.output();
  EXPECT_NE(p.output().find("disable " + me), std::string::npos) << p.output();
  EXPECT_NE(p.output().find("command #2 disable applied"), std::string::npos) << "the RT loop's acknowledgement";
}

// Hostile and careless clients against a running pdrd: each gets a clear error or is dropped, and
// the loop does not notice: no record or event dropped, no stall, the status still answered, and the
// statistics count every cycle. As root, a peer outside the socket's group is refused by the kernel.
TEST(PdrdProcessTest, ControlSocketSurvivesHostileClients) {
  const pdr::test::TempDir tmp("pdrd_process_test");
  const std::string dir = tmp.path().string();
  const std::uint16_t base = free_udp_port(), peer = free_udp_port();
  PlantPeer plant(peer, base);
  pdr::test::NotifyListener listener;
  const std::string sock = dir + "/pdrd.sock";
  const std::string cfg = write_config(dir, base, peer, "3.5136",
                                       "control: {socket: " + sock + ", max_clients: 16, max_output_bytes: 65536}\n");
  Process p({kPdrd, "--config", cfg, "--stats-json", dir + "/stats.json"}, {"NOTIFY_SOCKET=" + listener.path()});
  ASSERT_TRUE(await(listener, "READY=1", kHang)) << p.output();
  auto has = [](const std::string& reply, const std::string& code) {
    return reply.find("\"code\":\"" + code + "\"") != std::string::npos;
  };
  EXPECT_TRUE(has(control_request(sock, "{not json"), "bad_json"));
  EXPECT_TRUE(has(control_request(sock, R"({"cmd":"fly"})"), "unknown_command"));
  EXPECT_TRUE(has(control_request(sock, R"({"cmd":42})"), "bad_request"));
  EXPECT_TRUE(has(control_request(sock, R"({"cmd":"set-reference","value":"0.5"})"), "bad_argument"));
  EXPECT_TRUE(has(control_request(sock, R"({"cmd":"set-reference","value":0.5})"), "wrong_source"))
      << "source config";
  EXPECT_TRUE(has(control_request(sock, R"({"cmd":"subscribe","rate_hz":1e9})"), "bad_argument"));
  {  // a 10 MB line: too_long, then closed (the writer sees EPIPE/ECONNRESET or the reply)
    const int fd = control_connect(sock);
    ASSERT_GE(fd, 0);
    const std::string junk(10 << 20, 'x');
    std::size_t sent = 0;
    while (sent < junk.size()) {
      const ssize_t n = ::send(fd, junk.data() + sent, junk.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) break;
      sent += static_cast<std::size_t>(n);
    }
    std::string reply;
    char c = 0;
    while (::read(fd, &c, 1) == 1 && c != '\n') reply += c;
    EXPECT_TRUE(has(reply, "too_long")) << "sent " << sent << " bytes; reply: " << reply;
    ::close(fd);
  }
  // A subscriber that never reads: dropped once its output passes 64 KiB, never waited for.
  const int lazy = control_connect(sock);
  ASSERT_GE(lazy, 0);
  const std::string sub = R"({"cmd":"subscribe","rate_hz":1000})" "\n";
  ASSERT_EQ(::write(lazy, sub.data(), sub.size()), static_cast<ssize_t>(sub.size()));
  // 100 clients connecting and dropping, 16 at a time at most (the rest get "busy" or wait).
  int connected = 0;
  for (int round = 0; round < 10; ++round) {
    std::vector<int> fds;
    for (int i = 0; i < 10; ++i)
      if (const int fd = control_connect(sock); fd >= 0) fds.push_back(fd);
    connected += static_cast<int>(fds.size());
    for (int fd : fds) ::close(fd);
  }
  EXPECT_EQ(connected, 100);
  // A peer outside the group: the socket is 0660 root:root here. Only root can become one (the
  // control_server_test case skips, and so fails tools/test.sh, without it; here it is said).
  if (::geteuid() == 0) {
    const pid_t child = ::fork();
    if (child == 0) {
      // Supplementary groups first: root's (group 0 after `sudo -i`) would let the child in.
      if (::setgroups(0, nullptr) != 0 || ::setgid(65534) != 0 || ::setuid(65534) != 0) _exit(126);
      const int fd = control_connect(sock);
      _exit(fd < 0 && errno == EACCES ? 0 : 1);
    }
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFEXITED(status)) << "the uid 65534 child did not exit";
    EXPECT_NE(WEXITSTATUS(status), 126) << "the child could not drop to uid/gid 65534";
    EXPECT_EQ(WEXITSTATUS(status), 0) << "uid 65534 was not refused with EACCES";
  } else {
    std::cout << "note: not root, the peer outside the socket's group was not tried\n";
  }
  // The daemon is fine: status answers, the loop keeps control, and later passes have dropped the
  // lazy subscriber.
  std::string st;
  EXPECT_TRUE(eventually([&] {
    st = control_request(sock, R"({"cmd":"status"})");
    // "clients":1 followed by the next member (the keys are sorted: "controller" comes next): a
    // bare "clients":1 also matched 10..16 while the flood of connections was still being taken in,
    // and the test stopped pdrd before the lazy subscriber had filled its output (a loaded host).
    return st.find(R"("state":"controlling")") != std::string::npos &&
           (st.find(R"("clients":1,)") != std::string::npos || st.find(R"("clients":1})") != std::string::npos);
  })) << st;
  ::close(lazy);  // "clients":1 above is the status request itself: the lazy subscriber is gone
  EXPECT_NE(st.find(R"("heartbeat_stalled":false)"), std::string::npos) << st;
  kill(p.pid(), SIGTERM);
  EXPECT_EQ(p.wait(kHang), 0) << p.output();
  const std::string stats = slurp(dir + "/stats.json");
  EXPECT_NE(stats.find("\"records_dropped\": 0"), std::string::npos) << stats;
  EXPECT_NE(stats.find("\"events_dropped\": 0"), std::string::npos) << stats;
  EXPECT_NE(p.output().find("does not read"), std::string::npos) << "the lazy subscriber was dropped:\n" << p.output();
}

TEST(PdrdProcessTest, SighupAppliesANewTauAndRefusesAModelChange) {
  const pdr::test::TempDir tmp("pdrd_process_test");
  const std::string dir = tmp.path().string();
  const std::uint16_t base = free_udp_port(), peer = free_udp_port();
  PlantPeer plant(peer, base);
  pdr::test::NotifyListener listener;
  std::string cfg = write_config(dir, base, peer);
  Process p({kPdrd, "--config", cfg, "--stats-json", dir + "/stats.json"}, {"NOTIFY_SOCKET=" + listener.path()});
  ASSERT_TRUE(await(listener, "READY=1", kHang)) << p.output();
  ASSERT_TRUE(await(listener, "STATUS=", kHang)) << p.output();
  ASSERT_TRUE(await(listener, "control", kHang)) << "controlling before the reload";
  write_config(dir, base, peer, "7.8614");  // k = 2 of eq. (26): 2/0.23 - 0.8342
  kill(p.pid(), SIGHUP);
  // The switch (the shadow comb's history rebuilt, pre-rolled 5 T_F = 1 s, faded 2 s) has completed
  // when STATUS shows the new tau.
  EXPECT_TRUE(await(listener, "tau=7.8614s", kHang)) << p.output();
  // A model change cannot be applied while running.
  std::string text = slurp(cfg);
  text.replace(text.find("gain: 0.3103"), 12, "gain: 0.4000");
  std::ofstream(cfg) << text;
  kill(p.pid(), SIGHUP);
  kill(p.pid(), SIGTERM);  // handled after the SIGHUP (signalfd delivers lower numbers first)
  EXPECT_EQ(p.wait(kHang), 0);
  const std::string log = p.output();
  EXPECT_NE(log.find("reloaded tuning #1 published"), std::string::npos) << log;
  EXPECT_NE(log.find("bumpless switch to tuning #1 started"), std::string::npos) << log;
  EXPECT_NE(log.find("reload refused: model changed"), std::string::npos) << log;
  const std::string stats = slurp(dir + "/stats.json");
  EXPECT_NE(stats.find("\"reloads\": 2"), std::string::npos) << stats;
  EXPECT_NE(stats.find("\"tau_s\": 7.8614"), std::string::npos) << stats;
}

TEST(PdrdProcessTest, RefusesToStartWithoutRealtimeWhenRequired) {
  // As an unprivileged user with RLIMIT_RTPRIO 0, SCHED_FIFO is refused (EPERM).
  const pdr::test::TempDir tmp("pdrd_process_test");
  const std::string dir = tmp.path().string();
  chmod(dir.c_str(), 0755);
  const std::uint16_t base = free_udp_port(), peer = free_udp_port();
  const std::string cfg = write_config(dir, base, peer);
  std::string text = slurp(cfg);
  text.replace(text.find("require_realtime: false"), 23, "require_realtime: true");
  std::ofstream(cfg) << text;
  chmod(cfg.c_str(), 0644);
  Process p({kPdrd, "--config", cfg}, {}, [] {
    const rlimit none{0, 0};
    setrlimit(RLIMIT_RTPRIO, &none);
    if (getuid() == 0 && (setgid(65534) != 0 || setuid(65534) != 0)) _exit(126);
  });
  const int rc = p.wait(kHang);
  EXPECT_EQ(rc, 1) << p.output();
  EXPECT_NE(p.output().find("require_realtime"), std::string::npos) << p.output();
}

}  // namespace

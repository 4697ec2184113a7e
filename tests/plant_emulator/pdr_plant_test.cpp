// The pdr-plant executable: exit codes and messages, and end-to-end runs over UDP loopback in which
// this test plays pdrd (a UdpBus sending SYNCs and valve RPDOs to a pdr-plant process). No check
// depends on how fast the host is: the test waits for the plant to say its bus is open before the
// first SYNC, waits for each reply that must come (kWait only ends a hang), and counts replies
// against the plant's own summary instead of waiting a while for stragglers.
#include <fcntl.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "can/encoder_codec.hpp"
#include "can/fake_bus.hpp"
#include "can/sync_codec.hpp"
#include "can/udp_bus.hpp"
#include "can/valve_codec.hpp"
#include "config/plant_config.hpp"
#include "plant_emulator/plant_emulator.hpp"
#include "support/child_process.hpp"

namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

/// Bound of a wait for something that must happen: it only ends a hang, it is not a margin.
constexpr std::chrono::milliseconds kWait = 30s;

std::string source(const std::string& rel) { return (fs::path(PDR_SOURCE_DIR) / rel).string(); }

fs::path temp_path(const std::string& name) {
  return fs::temp_directory_path() / ("pdr_plant_exe_" + std::to_string(::getpid()) + "_" + name);
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// pdr-plant as a child process, stdout and stderr in files.
class Plant : public pdr::test::ChildProcess {
 public:
  explicit Plant(const std::vector<std::string>& args) : pdr::test::ChildProcess(with_exe(args)) {}

 private:
  static std::vector<std::string> with_exe(const std::vector<std::string>& args) {
    std::vector<std::string> argv = {PDR_PLANT_EXE};
    argv.insert(argv.end(), args.begin(), args.end());
    return argv;
  }
};

int run_to_exit(const std::vector<std::string>& args, std::string* out = nullptr, std::string* err = nullptr) {
  Plant p(args);
  const auto st = p.wait(30s);
  if (out) *out = p.out();
  if (err) *err = p.err();
  return st ? *st : -1;
}

using pdr::test::free_udp_port;

TEST(PdrPlantTest, CheckAcceptsTheShippedConfigs) {
  for (const char* f : {"config/plant/manipulator.yaml", "config/plant/manipulator_udp.yaml"}) {
    std::string out, err;
    EXPECT_EQ(run_to_exit({"--check", "--config", source(f)}, &out, &err), 0) << f << ": " << err;
    EXPECT_NE(out.find("OK"), std::string::npos) << out;
  }
}

TEST(PdrPlantTest, BrokenConfigExitsTwoNamingKeyAndLine) {
  std::string text = read_text(source("config/plant/manipulator.yaml"));
  const std::size_t at = text.find("saturation_percent: 100");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 23, "saturation_percent: 120");
  const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
  const fs::path bad = temp_path("bad.yaml");
  std::ofstream(bad) << text;
  std::string err;
  EXPECT_EQ(run_to_exit({"--check", "--config", bad.string()}, nullptr, &err), 2);
  EXPECT_NE(err.find(bad.string() + ":" + std::to_string(line) + ": valve.saturation_percent = 120"), std::string::npos)
      << err;
  EXPECT_NE(err.find("(0, 100]"), std::string::npos) << err;
  // Not only with --check: a run refuses it the same way before opening any socket.
  EXPECT_EQ(run_to_exit({"--config", bad.string()}, nullptr, &err), 2);
  EXPECT_NE(err.find("valve.saturation_percent"), std::string::npos) << err;
  fs::remove(bad);
}

TEST(PdrPlantTest, BadCommandLineExitsTwo) {
  const std::string cfg = source("config/plant/manipulator_udp.yaml");
  std::string err;
  EXPECT_EQ(run_to_exit({"--config", cfg, "--frobnicate"}, nullptr, &err), 2);
  EXPECT_NE(err.find("--frobnicate"), std::string::npos) << err;
  EXPECT_EQ(run_to_exit({"--check"}, nullptr, &err), 2);
  EXPECT_NE(err.find("--config"), std::string::npos) << err;
  EXPECT_EQ(run_to_exit({"--check", "--config", cfg, "--duration-s", "-1"}, nullptr, &err), 2);
  EXPECT_NE(err.find("--duration-s"), std::string::npos) << err;
  EXPECT_EQ(run_to_exit({"--check", "--config", cfg, "--set", "valve.command_timeout_ms=0"}, nullptr, &err), 2);
  EXPECT_NE(err.find("--set valve.command_timeout_ms=0: valve.command_timeout_ms = 0: out of range"), std::string::npos)
      << err;
  EXPECT_EQ(run_to_exit({"--check", "--config", source("config/plant/nonexistent.yaml")}, nullptr, &err), 2);
  EXPECT_EQ(run_to_exit({"--help"}), 0);
}

TEST(PdrPlantTest, SocketSetupFailureExitsOne) {
  // The plant's UDP port is taken.
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  socklen_t n = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  std::string err;
  EXPECT_EQ(run_to_exit({"--config", source("config/plant/manipulator_udp.yaml"), "--set",
                         "bus.udp.local=127.0.0.1:" + std::to_string(ntohs(a.sin_port))},
                        nullptr, &err),
            1);
  EXPECT_NE(err.find("bind"), std::string::npos) << err;
  ::close(fd);
  // A CAN interface that does not exist (or a host without kernel CAN at all).
  EXPECT_EQ(run_to_exit({"--config", source("config/plant/manipulator.yaml"), "--set", "bus.interface=nocan9"}, nullptr,
                        &err),
            1);
  EXPECT_FALSE(err.empty());
}

// This test's side of the bus: pdrd's role.
class Daemon {
 public:
  Daemon() : bus_(config()) {}
  std::uint16_t port() const { return bus_.local_port(); }
  void set_peer(std::uint16_t port) { bus_.set_peer("127.0.0.1", port); }

  void send_valve(double spool_percent, std::uint16_t control_word = 0x0001) {
    can_frame f{};
    ASSERT_EQ(pdr::can::encode_valve(spool_percent, control_word, pdr::can::ValveLayout{}, f), pdr::can::CodecStatus::Ok);
    ASSERT_EQ(bus_.send(f), pdr::can::TxStatus::Sent);
  }
  void send_sync() {
    can_frame f{};
    ASSERT_EQ(pdr::can::make_sync(pdr::can::SyncLayout{}, f), pdr::can::CodecStatus::Ok);
    ASSERT_EQ(bus_.send(f), pdr::can::TxStatus::Sent);
  }
  /// The next encoder frame within `timeout`, counted in replies().
  std::optional<can_frame> receive(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      can_frame f{};
      pdr::can::RxInfo info{};
      const pdr::can::RxStatus s = bus_.receive(f, info);
      if (s == pdr::can::RxStatus::Frame && (f.can_id & CAN_SFF_MASK) == 0x190) {
        ++replies_;
        return f;
      }
      if (s == pdr::can::RxStatus::Empty) {
        if (std::chrono::steady_clock::now() > deadline) return std::nullopt;
        std::this_thread::sleep_for(50us);
      }
    }
  }
  /// Waits until `plant` has opened its bus (pdr-plant prints its description line, "... udp
  /// 127.0.0.1:PORT -> ...", after that), then sends one SYNC and waits for its reply: replies() is
  /// then exactly the number of SYNCs the plant has handled (1). A SYNC sent before the plant is
  /// listening would be lost, and waiting "long enough" for stray replies is a margin load breaks.
  bool handshake(const pdr::test::ChildProcess& plant) {
    const auto deadline = std::chrono::steady_clock::now() + kWait;
    while (plant.out().find("udp 127.0.0.1:") == std::string::npos) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(5ms);
    }
    send_sync();
    return receive(kWait).has_value();
  }
  std::uint64_t replies() const { return replies_; }

 private:
  static pdr::can::UdpBus::Config config() {
    pdr::can::UdpBus::Config c;
    c.local_address = "127.0.0.1";
    c.local_port = 0;
    return c;
  }
  pdr::can::UdpBus bus_;
  std::uint64_t replies_ = 0;
};

// K u (1 - e^{-(t - L)/T}) for t > L: the paper's FOPDT (c).
double step_response(double u, double t_s) {
  return t_s > 0.8342 ? 0.3103 * u * (1.0 - std::exp(-(t_s - 0.8342) / 0.8681)) : 0.0;
}

TEST(PdrPlantTest, SyncLockstepOverUdpMatchesTheAnalyticStepResponse) {
  Daemon daemon;
  const std::uint16_t plant_port = free_udp_port();
  const fs::path csv = temp_path("lockstep.csv");
  Plant plant({"--config", source("config/plant/manipulator_udp.yaml"), "--set", "timing=sync", "--set",
               "sync_period_us=10000", "--set", "disturbance=null", "--set",
               "bus.udp.local=127.0.0.1:" + std::to_string(plant_port), "--set",
               "bus.udp.peer=127.0.0.1:" + std::to_string(daemon.port()), "--csv", csv.string()});
  daemon.set_peer(plant_port);
  ASSERT_TRUE(daemon.handshake(plant)) << plant.err();
  const std::uint64_t h = daemon.replies();  // SYNCs handled before the first command: plant time h · 10 ms
  const int n = 200;                         // 2 s of plant time, past L
  const double u = 5.0;                      // 50 % spool
  for (int i = 1; i <= n; ++i) {
    daemon.send_valve(50.0);
    daemon.send_sync();
    const auto f = daemon.receive(kWait);
    ASSERT_TRUE(f) << "no reply to SYNC " << i;
    const pdr::can::EncoderReading r = pdr::can::decode_encoder(*f, pdr::can::EncoderLayout{});
    ASSERT_EQ(r.status, pdr::can::CodecStatus::Ok);
    // The reply to the i-th SYNC after the command carries y(i · 10 ms) of a step applied at 0.
    ASSERT_NEAR(r.velocity_rad_s, step_response(u, i * 0.01), 0.5e-4 + 1e-9) << "SYNC " << i;
  }
  plant.signal(SIGTERM);
  ASSERT_EQ(plant.wait(kWait), std::optional<int>(0)) << plant.err();
  const std::string out = plant.out();
  EXPECT_NE(out.find("SYNCs answered " + std::to_string(h + n) + " "), std::string::npos) << out;
  EXPECT_NE(out.find("valve frames applied " + std::to_string(n) + " / rejected 0"), std::string::npos) << out;
  EXPECT_NE(out.find("stopped by signal"), std::string::npos) << out;

  // The CSV has one row per plant step: 10 per SYNC.
  std::ifstream in(csv);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(line, "t_s,u_applied,spool_percent,d,y_true_rad_s,y_reported_rad_s,position_counts,fail_safe");
  std::uint64_t rows = 0;
  while (std::getline(in, line)) {
    double t = 0, ua = 0, spool = 0, d = 0, y = 0, yr = 0;
    long long counts = 0;
    int fail_safe = 0;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lld,%d", &t, &ua, &spool, &d, &y, &yr, &counts,
                          &fail_safe),
              8)
        << line;
    const bool commanded = rows >= 10 * h;
    ASSERT_EQ(fail_safe, commanded ? 0 : 1) << line;
    ASSERT_DOUBLE_EQ(ua, commanded ? u : 0.0) << line;
    ASSERT_NEAR(y, step_response(u, t - 0.01 * static_cast<double>(h)), 1e-8) << line;
    ++rows;
  }
  EXPECT_EQ(rows, 10 * (h + n));
  fs::remove(csv);
}

TEST(PdrPlantTest, SyncLockstepProcessIsBitIdenticalToTheInProcessEmulator) {
  // The full manipulator config (harmonics + seeded noise) in a process over UDP, and in-process on a
  // FakeBus with the same frames: the same encoder frames, byte for byte.
  Daemon daemon;
  const std::uint16_t plant_port = free_udp_port();
  const std::vector<std::string> sets = {"timing=sync", "sync_period_us=2000"};
  std::vector<std::string> args = {"--config", source("config/plant/manipulator_udp.yaml"),
                                   "--set", "bus.udp.local=127.0.0.1:" + std::to_string(plant_port),
                                   "--set", "bus.udp.peer=127.0.0.1:" + std::to_string(daemon.port())};
  for (const std::string& s : sets) args.insert(args.end(), {"--set", s});
  Plant plant(args);
  daemon.set_peer(plant_port);
  ASSERT_TRUE(daemon.handshake(plant)) << plant.err();
  const std::uint64_t h = daemon.replies();
  const int n = 800;
  auto spool_at = [](int i) { return 60.0 * std::sin(0.01 * i) + (i % 97 == 0 ? 100.0 : 0.0); };
  std::vector<can_frame> got;
  for (int i = 0; i < n; ++i) {
    if (i < 500 || i > 600) daemon.send_valve(std::min(100.0, spool_at(i)));  // a gap: the timeout fires
    daemon.send_sync();
    const auto f = daemon.receive(kWait);
    ASSERT_TRUE(f) << "no reply to SYNC " << i;
    got.push_back(*f);
  }
  plant.signal(SIGINT);
  ASSERT_EQ(plant.wait(kWait), std::optional<int>(0)) << plant.err();
  EXPECT_NE(plant.out().find("timeouts 1)"), std::string::npos) << plant.out();

  pdr::can::FakeBus bus(pdr::can::FakeBus::Config{.rx_capacity = 64, .tx_capacity = 2048,
                                                  .cycle_period = std::chrono::milliseconds(2)});
  pdr::plant_emulator::PlantEmulator emu(
      pdr::config::load_plant_config(source("config/plant/manipulator_udp.yaml"), sets), bus);
  can_frame sync{};
  ASSERT_EQ(pdr::can::make_sync(pdr::can::SyncLayout{}, sync), pdr::can::CodecStatus::Ok);
  for (std::uint64_t i = 0; i < h; ++i) emu.on_frame(sync);
  bus.clear_sent();
  for (int i = 0; i < n; ++i) {
    if (i < 500 || i > 600) {
      can_frame v{};
      ASSERT_EQ(pdr::can::encode_valve(std::min(100.0, spool_at(i)), 0x0001, pdr::can::ValveLayout{}, v),
                pdr::can::CodecStatus::Ok);
      emu.on_frame(v);
    }
    emu.on_frame(sync);
  }
  ASSERT_EQ(bus.sent().size(), got.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    const can_frame& a = bus.sent()[i].frame;
    ASSERT_EQ(a.can_id, got[i].can_id);
    ASSERT_EQ(a.len, got[i].len);
    ASSERT_EQ(std::vector<std::uint8_t>(a.data, a.data + a.len), std::vector<std::uint8_t>(got[i].data, got[i].data + a.len))
        << "reply " << i;
  }
  EXPECT_EQ(emu.counters().timeouts, 1u);
}

TEST(PdrPlantTest, RealtimeOverUdpAnswersEverySyncAndStopsAfterDuration) {
  Daemon daemon;
  const std::uint16_t plant_port = free_udp_port();
  Plant plant({"--config", source("config/plant/manipulator_udp.yaml"), "--duration-s", "6", "--set",
               "bus.udp.local=127.0.0.1:" + std::to_string(plant_port), "--set",
               "bus.udp.peer=127.0.0.1:" + std::to_string(daemon.port())});
  daemon.set_peer(plant_port);
  ASSERT_TRUE(daemon.handshake(plant)) << plant.err();
  const std::uint64_t h = daemon.replies();
  // 200 SYNCs about 2 ms apart; each the plant receives is answered once (no assertion on when:
  // on a loaded host some may even come after its 6 s).
  for (int i = 0; i < 200; ++i) {
    daemon.send_valve(20.0);
    daemon.send_sync();
    while (daemon.receive(0ms)) {
    }
    std::this_thread::sleep_for(2ms);
  }
  // It ends by itself after 6 s of plant time (= wall time in realtime timing).
  ASSERT_EQ(plant.wait(kWait), std::optional<int>(0)) << plant.err();
  const std::string out = plant.out();
  unsigned long long answered = 0, received = 0;
  const auto at = out.find("SYNCs answered ");
  ASSERT_NE(at, std::string::npos) << out;
  ASSERT_EQ(std::sscanf(out.c_str() + at, "SYNCs answered %llu (received %llu", &answered, &received), 2) << out;
  EXPECT_EQ(answered, received) << "every SYNC it received was answered";
  EXPECT_GT(answered, h) << "SYNCs after the handshake were answered";
  while (daemon.replies() < answered && daemon.receive(kWait)) {
  }
  EXPECT_EQ(daemon.replies(), answered) << "each answered exactly once";
  std::printf("[ INFO     ] %llu of the %d SYNCs after the handshake came within the plant's 6 s\n",
              answered - h, 200);
  EXPECT_NE(out.find("plant t = 6.000 s (6000 steps)"), std::string::npos) << out;
  EXPECT_EQ(out.find("stopped by signal"), std::string::npos) << out;
}

}  // namespace

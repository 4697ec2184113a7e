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
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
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

namespace {

using namespace std::chrono_literals;
const std::string kPdrd = PDRD_BINARY;
const std::string kSource = PDR_SOURCE_DIR;

std::string temp_dir() {
  char tmpl[] = "/tmp/pdrd-test-XXXXXX";
  const char* d = mkdtemp(tmpl);
  return d ? d : "/tmp";
}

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
                         const std::string& tau = "3.5136", const std::string& extra = "") {
  const std::string path = dir + "/pdrd.yaml";
  std::ofstream out(path);
  out << "loop: {rate_hz: 1000}\n"
         "realtime: {enabled: true, priority: 50, lock_memory: true, require_realtime: false}\n"
         "bus: {transport: udp, udp: {local: \"127.0.0.1:" << pdrd_port << "\", peer: \"127.0.0.1:" << plant_port << "\"}}\n"
         "model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}\n"
         "reference: {value: 0.8}\n"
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
  const std::string dir = temp_dir();
  for (const char* cfg : {"/config/pdrd.yaml", "/config/examples/pdrd_udp.yaml", "/config/examples/pdrd_vcan.yaml"}) {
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

TEST(PdrdProcessTest, NotifiesReadyWatchdogStatusAndStoppingAndLeavesTheValveSafeOnSigterm) {
  const std::string dir = temp_dir();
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
  const std::string dir = temp_dir();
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

TEST(PdrdProcessTest, SighupAppliesANewTauAndRefusesAModelChange) {
  const std::string dir = temp_dir();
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
  const std::string dir = temp_dir();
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

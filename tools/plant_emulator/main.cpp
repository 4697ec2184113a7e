// pdr-plant: the manipulator's rotation axis (valve, plant, encoder) emulated on a CAN bus for pdrd.
//
//   pdr-plant --config FILE [--set key.path=value]... [--csv FILE] [--duration-s N] [--control FIFO] [--check]
//
// Exit status: 0 success (also after SIGTERM/SIGINT); 2 bad input (CLI flags, config keys); 1 a
// runtime failure (socket setup, the CSV file). One summary line on stdout at exit.
#include <fcntl.h>
#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <variant>
#include <vector>

#include "can/bus_settings.hpp"
#include "can/fake_bus.hpp"
#include "config/plant_config.hpp"
#include "canopen/nmt.hpp"
#include "plant_emulator/fault_command.hpp"
#include "plant_emulator/plant_emulator.hpp"
#include "plant_emulator/sample_csv.hpp"
#include "runtime/cycle_clock.hpp"

namespace {

constexpr int kExitBadInput = 2;
constexpr int kExitFailure = 1;

constexpr std::string_view kUsage =
    "usage: pdr-plant --config FILE [--set key.path=value]... [--csv FILE] [--duration-s N] [--control FIFO]\n"
    "                 [--check]\n"
    "  --config FILE   plant configuration (config/plant/*.yaml; docs/plant_emulator.md)\n"
    "  --set K=V       override a config key before validation, e.g. --set timing=sync\n"
    "  --csv FILE      true plant signals per plant step: t_s,u_applied,spool_percent,d,y_true_rad_s,\n"
    "                  y_reported_rad_s,position_counts,fail_safe\n"
    "  --duration-s N  run for N s of plant time (overrides duration_s; 0 = until SIGTERM/SIGINT)\n"
    "  --control FIFO  with canopen: fault injection, one command per line (reset NODE, heartbeat NODE\n"
    "                  on|off, emcy NODE CODE, fault valve [CODE], refuse NODE INDEX:SUB CODE | off)\n"
    "  --check         validate the configuration and build the models, open no socket, exit\n";

// In sync timing the loop naps whenever the bus is empty: a tenth of the sync period, within
// [kMinSyncNapNs, kMaxSyncNapNs], so a SYNC is answered within about a tenth of pdrd's cycle (100 us
// at 1 kHz, 400 us at 250 Hz) without waking more often than that needs (in an emulated guest,
// every wake-up costs the one vCPU that all the processes share).
constexpr long kMinSyncNapNs = 50'000;
constexpr long kMaxSyncNapNs = 1'000'000;
timespec sync_nap(const pdr::config::PlantConfig& pc) {
  const long ns = std::clamp<long>(static_cast<long>(pc.sync_period_us) * 100, kMinSyncNapNs, kMaxSyncNapNs);
  return timespec{0, ns};
}
// Bus::service() (SocketCAN rebind after a link loss) runs about this often.
constexpr std::chrono::milliseconds kServicePeriod{100};

volatile std::sig_atomic_t g_stop = 0;

extern "C" void on_signal(int) { g_stop = 1; }

struct Cli {
  std::string config;
  std::vector<std::string> overrides;
  std::optional<std::string> csv;
  std::optional<double> duration_s;
  std::optional<std::string> control;
  bool check = false;
  bool help = false;
};

struct CliError {
  std::string message;
};

Cli parse_cli(int argc, char** argv) {
  Cli cli;
  const std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string arg = args[i];
    if (arg == "-h" || arg == "--help") {
      cli.help = true;
      continue;
    }
    if (arg == "--check") {
      cli.check = true;
      continue;
    }
    std::optional<std::string> value;
    if (const std::size_t eq = arg.find('='); arg.rfind("--", 0) == 0 && eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
    }
    auto take = [&]() -> std::string {
      if (value) return *value;
      if (i + 1 >= args.size()) throw CliError{arg + " needs a value"};
      return args[++i];
    };
    if (arg == "--config") {
      if (!cli.config.empty()) throw CliError{"--config given twice"};
      cli.config = take();
    } else if (arg == "--set") {
      cli.overrides.push_back(take());
    } else if (arg == "--csv") {
      cli.csv = take();
      if (cli.csv->empty()) throw CliError{"--csv needs a file name"};
    } else if (arg == "--control") {
      cli.control = take();
      if (cli.control->empty()) throw CliError{"--control needs a FIFO path"};
    } else if (arg == "--duration-s") {
      const std::string text = take();
      double v = 0.0;
      const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
      if (text.empty() || ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(v) || v < 0.0 ||
          v > 1e9)
        throw CliError{"--duration-s " + text + ": expected seconds in [0, 1e9] (0 = until SIGTERM/SIGINT)"};
      cli.duration_s = v;
    } else {
      throw CliError{"unknown argument '" + arg + "'"};
    }
  }
  if (!cli.help && cli.config.empty()) throw CliError{"no --config FILE given"};
  return cli;
}

std::string describe(const pdr::config::PlantConfig& pc) {
  std::string s = pc.plant.to_string() + ", " + pdr::config::to_string(pc.timing);
  if (pc.timing == pdr::config::PlantTiming::Sync) {
    const std::int64_t n = pc.steps_per_sync();
    s += " (" + std::to_string(pc.sync_period_us) + " us per SYNC = " + std::to_string(n) +
         (n == 1 ? " plant step)" : " plant steps)");
  } else {
    char rate[32];
    std::snprintf(rate, sizeof rate, " at %g Hz", pc.sample_rate_hz);
    s += rate;
  }
  s += ", " + pdr::can::describe(pc.bus);
  return s;
}

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a nap ends early, the loop sees g_stop
  ::sigaction(SIGTERM, &sa, nullptr);
  ::sigaction(SIGINT, &sa, nullptr);
}

// --control: the fault-injection FIFO, read without blocking at the service period. Opened
// read-write so that a writer closing it is no end of file.
class ControlFifo {
 public:
  explicit ControlFifo(const std::string& path) : path_(path), fd_(::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC)) {
    if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "open " + path);
  }
  ~ControlFifo() { ::close(fd_); }
  ControlFifo(const ControlFifo&) = delete;
  ControlFifo& operator=(const ControlFifo&) = delete;
  /// Reads what is there; each complete line is a command, carried out (or refused) with a log line.
  void serve(pdr::plant_emulator::PlantEmulator& emu, pdr::can::Bus& bus) {
    char buf[512];
    for (;;) {
      const ssize_t n = ::read(fd_, buf, sizeof buf);
      if (n <= 0) break;
      pending_.append(buf, static_cast<std::size_t>(n));
      if (pending_.size() > 4096) pending_.clear();  // a line that long is no command
    }
    for (std::size_t nl; (nl = pending_.find('\n')) != std::string::npos;) {
      const std::string line = pending_.substr(0, nl);
      pending_.erase(0, nl + 1);
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      const auto c = pdr::plant_emulator::parse_fault_command(line);
      if (const auto* why = std::get_if<std::string>(&c))
        std::cout << "pdr-plant: " << path_ << ": '" << line << "': " << *why << std::endl;
      else
        std::cout << "pdr-plant: t = " << emu.t_s() << " s: " << apply(std::get<0>(c), emu, bus) << std::endl;
    }
  }

 private:
  std::string path_;
  int fd_;
  std::string pending_;
};

struct LoopStats {
  std::uint64_t catch_up_steps = 0;  // realtime: plant steps for grid points the clock skipped
  std::chrono::nanoseconds max_latency{0};
};

// timing: realtime. One tick per grid point of the CycleClock; a grid point the clock skips (an
// overrun of more than a period) is still a plant step, taken late, so plant time stays on the grid.
LoopStats run_realtime(pdr::plant_emulator::PlantEmulator& emu, pdr::can::Bus& bus, std::uint64_t max_steps,
                       ControlFifo* control) {
  using namespace std::chrono;
  LoopStats st;
  const auto period = nanoseconds(std::llround(1e9 * emu.ts_s()));
  pdr::runtime::CycleClock clock(std::max(period, nanoseconds(1)));
  const auto service_every = std::max<std::int64_t>(1, kServicePeriod / std::max(period, nanoseconds(1)));
  std::int64_t countdown = service_every;
  clock.start();
  while (g_stop == 0 && emu.counters().plant_steps < max_steps) {
    const pdr::runtime::CycleWake wake = clock.wait_next();
    st.max_latency = std::max(st.max_latency, wake.latency);
    for (std::uint64_t i = 0; i < wake.skipped && emu.counters().plant_steps < max_steps; ++i) {
      emu.advance();
      ++st.catch_up_steps;
    }
    if (emu.counters().plant_steps >= max_steps) break;
    emu.step_tick();
    if (--countdown == 0) {
      countdown = service_every;
      (void)bus.service();
      if (control) control->serve(emu, bus);
    }
  }
  return st;
}

// timing: sync. Lockstep: plant time advances only with the SYNCs that poll() handles. With CANopen
// the nodes are devices with clocks of their own (heartbeats, the consumer of pdrd's heartbeat):
// when no SYNC has come for two sync periods, plant time runs on by itself, a sync period at a
// time on the wall clock, until SYNCs return (counted: free-running steps).
std::uint64_t run_sync(pdr::plant_emulator::PlantEmulator& emu, pdr::can::Bus& bus, std::uint64_t max_steps,
                       const timespec& nap, ControlFifo* control, const pdr::config::PlantConfig& pc) {
  using namespace std::chrono;
  auto next_service = steady_clock::now() + kServicePeriod;
  const auto period = microseconds(pc.sync_period_us);
  auto last_step = steady_clock::now();
  std::uint64_t steps_seen = emu.counters().plant_steps, free_steps = 0;
  bool free_running = false;
  while (g_stop == 0 && emu.counters().plant_steps < max_steps) {
    if (emu.poll() == 0) ::clock_nanosleep(CLOCK_MONOTONIC, 0, &nap, nullptr);
    if (pc.canopen.enabled) {
      const auto now = steady_clock::now();
      if (emu.counters().plant_steps != steps_seen) {  // a SYNC: lockstep again
        last_step = now;
        free_running = false;
      } else if (free_running || now - last_step >= 2 * period) {
        // Keep up with the wall clock, a sync period at a time (at first the two that were missed).
        free_running = true;
        while (now - last_step >= period) {
          for (std::int64_t i = 0; i < pc.steps_per_sync(); ++i, ++free_steps) emu.advance();
          last_step += period;
        }
      }
      steps_seen = emu.counters().plant_steps;
    }
    if (const auto now = std::chrono::steady_clock::now(); now >= next_service) {
      next_service = now + kServicePeriod;
      (void)bus.service();
      if (control) control->serve(emu, bus);
    }
  }
  return free_steps;
}

int run(int argc, char** argv) {
  using namespace pdr;
  Cli cli;
  try {
    cli = parse_cli(argc, argv);
  } catch (const CliError& e) {
    std::cerr << "pdr-plant: " << e.message << "\n" << kUsage;
    return kExitBadInput;
  }
  if (cli.help) {
    std::cout << kUsage;
    return 0;
  }

  config::PlantConfig pc;
  try {
    pc = config::load_plant_config(cli.config, cli.overrides);
  } catch (const config::ConfigError& e) {
    std::cerr << "pdr-plant: " << e.what() << "\n";
    return kExitBadInput;
  }
  if (cli.duration_s) pc.duration_s = *cli.duration_s;

  if (cli.check) {
    try {
      can::FakeBus bus;
      const plant_emulator::PlantEmulator emu(pc, bus);
      std::cout << "pdr-plant: " << cli.config << ": OK: " << describe(pc) << ", command timeout "
                << emu.timeout_steps() << " plant steps\n";
    } catch (const std::invalid_argument& e) {
      std::cerr << "pdr-plant: " << cli.config << ": " << e.what() << "\n";
      return kExitBadInput;
    }
    return 0;
  }

  if (cli.control && !pc.canopen.enabled) {
    std::cerr << "pdr-plant: --control needs canopen in " << cli.config << " (fault injection acts on its CANopen nodes)\n";
    return kExitBadInput;
  }
  std::unique_ptr<can::Bus> bus;
  std::optional<plant_emulator::CsvSampleWriter> csv;
  std::optional<ControlFifo> control;
  try {
    std::vector<can::CanId> rx_ids = {pc.frames.sync.can_id(), pc.frames.valve.spool.can_id()};
    if (pc.canopen.enabled) {
      // NMT, both nodes' SDO requests, and every node's heartbeat (the master's id is what the
      // master writes into 0x1016:01).
      rx_ids.push_back(can::CanId{canopen::kNmtCobId, false});
      for (std::uint32_t n : {pc.canopen.encoder_node, pc.canopen.valve_node})
        rx_ids.push_back(can::CanId{canopen::kSdoRequestBase + n, false});
      for (std::uint32_t n = 1; n <= canopen::kMaxNodeId; ++n) rx_ids.push_back(can::CanId{canopen::kHeartbeatBase + n, false});
    }
    bus = can::make_bus(pc.bus, rx_ids);
    if (cli.csv) csv.emplace(*cli.csv);
    if (cli.control) control.emplace(*cli.control);
  } catch (const std::exception& e) {
    std::cerr << "pdr-plant: " << e.what() << "\n";
    return kExitFailure;
  }
  plant_emulator::PlantEmulator emu(pc, *bus, csv ? &*csv : nullptr);

  install_signal_handlers();
  const std::uint64_t max_steps =
      pc.duration_s > 0.0 ? static_cast<std::uint64_t>(std::llround(pc.duration_s * pc.sample_rate_hz)) : UINT64_MAX;
  std::cout << "pdr-plant: " << (pc.description.empty() ? cli.config : pc.description) << "\n"
            << "pdr-plant: " << describe(pc) << (pc.duration_s > 0.0 ? "" : ", until SIGTERM/SIGINT") << std::endl;

  LoopStats st;
  std::uint64_t free_steps = 0;
  ControlFifo* ctl = control ? &*control : nullptr;
  if (pc.timing == config::PlantTiming::Realtime) st = run_realtime(emu, *bus, max_steps, ctl);
  else free_steps = run_sync(emu, *bus, max_steps, sync_nap(pc), ctl, pc);

  std::string line = "pdr-plant: " + emu.summary();
  if (pc.timing == config::PlantTiming::Realtime) {
    char extra[96];
    std::snprintf(extra, sizeof extra, ", catch-up steps %llu, max wake latency %.1f us",
                  static_cast<unsigned long long>(st.catch_up_steps),
                  1e-3 * static_cast<double>(st.max_latency.count()));
    line += extra;
  }
  if (pc.canopen.enabled && pc.timing == config::PlantTiming::Sync)
    line += ", free-running steps (no SYNC) " + std::to_string(free_steps);
  if (g_stop != 0) line += ", stopped by signal";
  std::cout << line << std::endl;
  if (csv) {
    try {
      csv->close();
    } catch (const std::exception& e) {
      std::cerr << "pdr-plant: " << e.what() << "\n";
      return kExitFailure;
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // The only catch-all: anything unexpected is reported and ends the program with status 1.
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "pdr-plant: error: " << e.what() << "\n";
    return kExitFailure;
  } catch (...) {
    std::cerr << "pdr-plant: error: unknown exception\n";
    return kExitFailure;
  }
}

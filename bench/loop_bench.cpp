// loop_bench: pdrd's RT loop at a fixed rate for a long run on this host, next to cyclictest (rt-tests)
// at the same SCHED_FIFO priority, period and CPU, in the same invocation. Prints figures; it is not
// pass/fail. Targets (issue 4): wake-up latency ratio loop/cyclictest at p99.9 <= 1.2, execution
// p99.9 <= 20 us, 0 allocations and 0 minor page faults in steady state.
//
//   loop_bench [--duration-s 60] [--rate-hz 1000] [--priority 80] [--cpu 1]
//              [--transport inproc|udp] [--no-cyclictest] [--json FILE]
//
// inproc: the manipulator behind an in-process Bus (no syscall per frame): the loop's own cost.
// udp:    pdr's cannelloni UDP transport to a plant peer thread on loopback (two sendto + recvmsg per
//         cycle), i.e. what pdrd costs on a host without kernel CAN.
// cyclictest runs first, then the loop, both pinned to --cpu, so both see the same CPU and the
// same background; running them concurrently on one CPU would make each delay the other.
#include <pthread.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench/inproc_plant_bus.hpp"
#include "can/udp_bus.hpp"
#include "runtime/control_loop.hpp"
#include "runtime/rt_setup.hpp"
#include "support/manipulator.hpp"  // the example-(c) design the runtime tests use

// Allocation counter for this program's threads (operator new/delete replaced).
namespace {
thread_local std::size_t t_allocations = 0;
void* counted_alloc(std::size_t n) {
  ++t_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void release(void* p) noexcept { std::free(p); }
}  // namespace
void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void operator delete(void* p) noexcept { release(p); }
void operator delete[](void* p) noexcept { release(p); }
void operator delete(void* p, std::size_t) noexcept { operator delete(p); }
void operator delete[](void* p, std::size_t) noexcept { operator delete(p); }

namespace {

using namespace std::chrono_literals;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Percentiles {
  double p50 = kNaN, p99 = kNaN, p999 = kNaN, max = kNaN;
  std::uint64_t samples = 0;
};

Percentiles of(const pdr::runtime::LatencyHistogram& h) {
  auto us = [](std::chrono::nanoseconds d) { return static_cast<double>(d.count()) / 1000.0; };
  return {us(h.percentile(50)), us(h.percentile(99)), us(h.percentile(99.9)), us(h.max()), h.count()};
}

// cyclictest's -h histogram (1 us bins) -> percentiles, like LatencyHistogram's (upper bin edge).
std::optional<Percentiles> run_cyclictest(double duration_s, int priority, int cpu, int interval_us) {
  char cmd[256];
  std::snprintf(cmd, sizeof cmd, "cyclictest -m -q -t1 -p%d -a%d -i%d -D%ds -h10000 2>&1", priority, cpu, interval_us,
                static_cast<int>(std::lround(duration_s)));
  std::FILE* p = ::popen(cmd, "r");
  if (!p) return std::nullopt;
  std::vector<std::uint64_t> bins(10001, 0);
  std::uint64_t overflow = 0, total = 0;
  double max_us = kNaN;
  char line[512];
  while (std::fgets(line, sizeof line, p)) {
    unsigned long bin = 0, count = 0;
    if (line[0] != '#' && std::sscanf(line, "%lu %lu", &bin, &count) == 2 && bin < bins.size()) {
      bins[bin] += count;
      total += count;
    } else if (std::strncmp(line, "# Max Latencies:", 16) == 0) {
      max_us = std::strtod(line + 16, nullptr);
    } else if (std::strncmp(line, "# Histogram Overflows:", 22) == 0) {
      overflow = std::strtoull(line + 22, nullptr, 10);
    }
  }
  const int rc = ::pclose(p);
  if (rc != 0 || total == 0) return std::nullopt;
  total += overflow;
  auto pct = [&](double q) {
    const auto rank = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(total))));
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < bins.size(); ++i) {
      seen += bins[i];
      if (seen >= rank) return std::min(static_cast<double>(i + 1), max_us);
    }
    return max_us;
  };
  return Percentiles{pct(0.50), pct(0.99), pct(0.999), max_us, total};
}


// The plant on loopback for --transport udp (its own thread, SCHED_OTHER, busy-polling in 20 us naps).
class UdpPlantPeer {
 public:
  UdpPlantPeer(std::uint16_t port, std::uint16_t loop_port, double ts_s)
      : bus_(pdr::can::UdpBus::Config{.local_address = "127.0.0.1", .local_port = port, .peer_address = "127.0.0.1",
                                      .peer_port = loop_port}),
        model_(pdr::can::FrameLayout{}, ts_s) {
    thread_ = std::thread([this] {
      while (!stop_.load()) {
        can_frame f{};
        pdr::can::RxInfo info{};
        if (bus_.receive(f, info) != pdr::can::RxStatus::Frame) {
          std::this_thread::sleep_for(20us);
          continue;
        }
        (void)model_.send(f);  // advances on SYNC and queues the encoder frame
        can_frame enc{};
        if (model_.receive(enc, info) == pdr::can::RxStatus::Frame) (void)bus_.send(enc);
      }
    });
  }
  ~UdpPlantPeer() {
    stop_ = true;
    thread_.join();
  }

 private:
  pdr::can::UdpBus bus_;
  pdr::bench::InprocPlantBus model_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

void row(const char* name, const Percentiles& p) {
  std::printf("  %-28s %10.1f %10.1f %10.1f %10.1f %12llu\n", name, p.p50, p.p99, p.p999, p.max,
              static_cast<unsigned long long>(p.samples));
}

}  // namespace

int main(int argc, char** argv) {
  double duration_s = 60.0, rate_hz = 1000.0;
  int priority = 80, cpu = std::min(1, static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN)) - 1);
  bool with_cyclictest = true;
  std::string transport = "inproc", json;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "loop_bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--duration-s") duration_s = std::atof(next().c_str());
    else if (a == "--rate-hz") rate_hz = std::atof(next().c_str());
    else if (a == "--priority") priority = std::atoi(next().c_str());
    else if (a == "--cpu") cpu = std::atoi(next().c_str());
    else if (a == "--transport") transport = next();
    else if (a == "--no-cyclictest") with_cyclictest = false;
    else if (a == "--json") json = next();
    else {
      std::fprintf(stderr, "usage: loop_bench [--duration-s S] [--rate-hz R] [--priority P] [--cpu N] "
                           "[--transport inproc|udp] [--no-cyclictest] [--json FILE]\n");
      return 2;
    }
  }
  if (!(duration_s > 1.0) || !(rate_hz > 0.0) || (transport != "inproc" && transport != "udp")) {
    std::fprintf(stderr, "loop_bench: bad arguments\n");
    return 2;
  }
  const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(1e9 / rate_hz)));
  const double ts = 1.0 / rate_hz;
  std::printf("loop_bench: %.0f s at %.0f Hz, SCHED_FIFO %d on CPU %d, transport %s\n", duration_s, rate_hz, priority,
              cpu, transport.c_str());

  std::optional<Percentiles> ct;
  if (with_cyclictest) {
    std::printf("  cyclictest -m -t1 -p%d -a%d -i%lld -D%.0fs ...\n", priority, cpu,
                static_cast<long long>(period.count() / 1000), duration_s);
    std::fflush(stdout);
    ct = run_cyclictest(duration_s, priority, cpu, static_cast<int>(period.count() / 1000));
    if (!ct) std::printf("  cyclictest did not run (install rt-tests: tools/install-deps.sh --bench)\n");
  }

  // The loop, as pdrd builds it.
  pdr::runtime::LoopSettings s;
  s.period = period;
  s.reference.steps = {{0.0, 0.8}};
  s.encoder_timeout = 50ms;
  s.steady_after = 2s;
  const pdr::control::Design design = pdr::test::manipulator_design(pdr::control::ControllerKind::Proposed, ts);
  std::unique_ptr<pdr::can::Bus> bus;
  std::unique_ptr<UdpPlantPeer> peer;
  if (transport == "udp") {
    bus = std::make_unique<pdr::can::UdpBus>(pdr::can::UdpBus::Config{
        .local_address = "127.0.0.1", .local_port = 23450, .peer_address = "127.0.0.1", .peer_port = 23451});
    peer = std::make_unique<UdpPlantPeer>(23451, 23450, ts);
  } else {
    bus = std::make_unique<pdr::bench::InprocPlantBus>(s.frames, ts);
  }
  pdr::runtime::Telemetry telemetry(1 << 17, 1 << 12);
  pdr::runtime::ParamMailbox<pdr::runtime::TuningRequest> tunings;
  auto loop = std::make_unique<pdr::runtime::ControlLoop>(s, design, *bus, telemetry, tunings);
  pdr::runtime::RtSettings rt;
  rt.priority = priority;
  rt.cpus = {cpu};
  std::atomic<bool> stop{false}, done{false};
  pdr::runtime::RtReport report;
  std::size_t rt_allocations = 0;
  std::thread rt_thread([&] {
    try {
      report = pdr::runtime::apply_rt_settings(rt);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "rt_setup: %s\n", e.what());
    }
    const std::size_t before = t_allocations;
    loop->run(stop, static_cast<std::uint64_t>(std::llround(duration_s * rate_hz)));
    rt_allocations = t_allocations - before;
    done = true;
  });
  // Drain the telemetry as pdrd's supervisor does (and so on another CPU's time).
  std::uint64_t records = 0;
  while (!done.load()) {
    while (telemetry.cycles.front()) {
      telemetry.cycles.pop();
      ++records;
    }
    while (telemetry.events.front()) telemetry.events.pop();
    std::this_thread::sleep_for(20ms);
  }
  rt_thread.join();
  for (const std::string& w : report.warnings) std::printf("  rt_setup warning: %s\n", w.c_str());

  const pdr::runtime::LoopStats& st = loop->stats();
  const Percentiles wake = of(st.wake_latency), exec = of(st.exec_time);
  std::printf("\n  wake-up latency, us             p50        p99      p99.9        max      samples\n");
  if (ct) row("cyclictest", *ct);
  row("pdr loop", wake);
  std::printf("\n  loop execution time, us          p50        p99      p99.9        max      samples\n");
  row("pdr loop (wake to end)", exec);
  const double ratio = ct ? wake.p999 / ct->p999 : kNaN;
  std::printf("\n  ratio loop/cyclictest at p99.9: %.2f   (target <= 1.2)\n", ratio);
  std::printf("  execution p99.9: %.1f us           (target <= 20)\n", exec.p999);
  std::printf("  allocations on the RT thread during run(): %zu   (target 0)\n", rt_allocations);
  std::printf("  minor page faults after %llds: %ld, major: %ld   (target 0)\n",
              static_cast<long long>(std::chrono::duration_cast<std::chrono::seconds>(s.steady_after).count()),
              st.steady_minor_faults, st.steady_major_faults);
  std::printf("  overruns: %llu (cycles skipped %llu), cycles %llu, records drained %llu\n",
              static_cast<unsigned long long>(st.overruns), static_cast<unsigned long long>(st.skipped),
              static_cast<unsigned long long>(st.cycles), static_cast<unsigned long long>(records));
  if (!json.empty()) {
    // A figure that was not measured (no cyclictest, an empty histogram) is null: JSON has no nan.
    const auto num = [](double v) {
      if (!std::isfinite(v)) return std::string("null");
      char b[32];
      std::snprintf(b, sizeof b, "%.17g", v);
      return std::string(b);
    };
    const auto block = [&](const char* name, double p50, double p99, double p999, double max) {
      return std::string("\"") + name + "\": {\"p50_us\": " + num(p50) + ", \"p99_us\": " + num(p99) +
             ", \"p99_9_us\": " + num(p999) + ", \"max_us\": " + num(max) + "}";
    };
    const std::string text =
        "{\"duration_s\": " + num(duration_s) + ", \"rate_hz\": " + num(rate_hz) + ", \"transport\": \"" + transport +
        "\", " + block("cyclictest", ct ? ct->p50 : kNaN, ct ? ct->p99 : kNaN, ct ? ct->p999 : kNaN, ct ? ct->max : kNaN) +
        ", " + block("loop", wake.p50, wake.p99, wake.p999, wake.max) + ", " +
        block("exec", exec.p50, exec.p99, exec.p999, exec.max) + ", \"ratio_p99_9\": " + num(ratio) +
        ", \"allocations\": " + std::to_string(rt_allocations) + ", \"minor_faults\": " +
        std::to_string(st.steady_minor_faults) + ", \"overruns\": " + std::to_string(st.overruns) + "}\n";
    if (std::FILE* f = std::fopen(json.c_str(), "w")) {
      std::fputs(text.c_str(), f);
      std::fclose(f);
    }
  }
  return 0;
}

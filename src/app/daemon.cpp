#include "app/daemon.hpp"

#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <system_error>
#include <thread>

#include "analysis/retuner.hpp"
#include "app/sd_notify.hpp"
#include "app/watchdog_gate.hpp"
#include "can/bus_settings.hpp"
#include "can/signal_codec.hpp"
#include "config/retuner_params.hpp"
#include "runtime/control_loop.hpp"
#include "runtime/fault_latch.hpp"
#include "runtime/rt_setup.hpp"

namespace pdr::app {

namespace {

using Clock = std::chrono::steady_clock;

std::string fault_list(std::uint32_t bits) {
  if (bits == 0) return "none";
  std::string s;
  for (std::size_t i = 0; i < runtime::kFaultCount; ++i) {
    const auto f = static_cast<runtime::Fault>(i);
    if ((bits & runtime::fault_bit(f)) == 0) continue;
    if (!s.empty()) s += ',';
    s += runtime::to_string(f);
  }
  return s;
}

const char* rx_name(std::uint32_t v) { return can::to_string(static_cast<can::RxStatus>(v)); }
const char* tx_name(std::uint32_t v) { return can::to_string(static_cast<can::TxStatus>(v)); }

void log_event(const runtime::EventRecord& e, double ts_s) {
  using runtime::EventCode;
  const double t = static_cast<double>(e.cycle) * ts_s;
  switch (e.code) {
    case EventCode::LoopStarted: spdlog::info("[t={:.3f}s] RT loop started, period {} us", t, e.a); break;
    case EventCode::EncoderOnline: spdlog::info("[t={:.3f}s] encoder online (y = {:.4f} rad/s): control starts", t, e.x); break;
    case EventCode::FaultRaised: {
      const auto f = static_cast<runtime::Fault>(e.a);
      if (f == runtime::Fault::EncoderStale || f == runtime::Fault::Exception)
        spdlog::error("[t={:.3f}s] fault {}: valve in its safe state", t, runtime::to_string(f));
      else
        spdlog::warn("[t={:.3f}s] fault {}", t, runtime::to_string(f));
      break;
    }
    case EventCode::FaultCleared: spdlog::info("[t={:.3f}s] fault {} cleared", t, runtime::to_string(static_cast<runtime::Fault>(e.a))); break;
    case EventCode::EncoderRejected:
      spdlog::warn("[t={:.3f}s] encoder frame id 0x{:X} rejected: {}", t, e.b & CAN_EFF_MASK,
                   can::to_string(static_cast<can::CodecStatus>(e.a)));
      break;
    case EventCode::RxFault: spdlog::warn("[t={:.3f}s] receive fault {} ({})", t, rx_name(e.a), std::strerror(static_cast<int>(e.b))); break;
    case EventCode::TxFault: spdlog::warn("[t={:.3f}s] send fault {} on the {} frame", t, tx_name(e.a), e.b ? "SYNC" : "valve"); break;
    case EventCode::ErrorFrame: spdlog::warn("[t={:.3f}s] CAN error frame, classes 0x{:X}, controller 0x{:02X}", t, e.a, e.b); break;
    case EventCode::KernelDrops: spdlog::warn("[t={:.3f}s] kernel dropped {} received frames", t, e.a); break;
    case EventCode::Overrun: spdlog::warn("[t={:.3f}s] overrun: {} cycles skipped", t, e.a); break;
    case EventCode::TuningStarted:
      spdlog::info("[t={:.3f}s] bumpless switch to tuning #{} started: compensation {}, tau = {:.4f} s", t, e.a,
                   e.b ? "on" : "off", e.x);
      break;
    case EventCode::TuningRefused: spdlog::info("[t={:.3f}s] tuning #{} waits for the running switch", t, e.a); break;
    case EventCode::BusReopened: spdlog::info("[t={:.3f}s] bus socket reopened ({} so far)", t, e.a); break;
    case EventCode::ExecOverBudget: spdlog::warn("[t={:.3f}s] cycle work took {} us, more than the period", t, e.a); break;
    case EventCode::LoopStopped:
      if (e.b) spdlog::info("[t={:.3f}s] RT loop stopped after {} cycles; safe command sent", t, e.a);
      else spdlog::error("[t={:.3f}s] RT loop stopped after {} cycles; the bus refused the safe command: the valve's own timeout must act", t, e.a);
      break;
  }
}

// Minimal JSON writer for the statistics (numbers, strings without control characters, objects).
class Json {
 public:
  Json& key(const std::string& k) {
    comma();
    out_ << '"' << k << "\": ";
    fresh_ = true;
    return *this;
  }
  Json& open() {
    comma();
    out_ << '{';
    fresh_ = true;
    return *this;
  }
  Json& close() {
    out_ << '}';
    fresh_ = false;
    return *this;
  }
  template <typename T>
  Json& value(T v) {
    if constexpr (std::is_convertible_v<T, std::string>) {
      return string(std::string(v));
    }
    comma();
    if constexpr (std::is_convertible_v<T, std::string>) {
    } else if constexpr (std::is_floating_point_v<T>) {
      if (std::isfinite(v)) out_ << v;
      else out_ << "null";
    } else if constexpr (std::is_same_v<T, bool>) {
      out_ << (v ? "true" : "false");
    } else {
      out_ << v;
    }
    fresh_ = false;
    return *this;
  }
  Json& string(const std::string& s) {
    comma();
    out_ << '"';
    for (char c : s) {
      if (c == '"' || c == '\\') out_ << '\\';
      out_ << c;
    }
    out_ << '"';
    fresh_ = false;
    return *this;
  }
  template <typename T>
  Json& field(const std::string& k, T v) {
    key(k);
    return value(v);
  }
  std::string str() const { return out_.str(); }

 private:
  void comma() {
    if (!fresh_ && !first_) out_ << ", ";
    first_ = false;
    fresh_ = false;
  }
  std::ostringstream out_;
  bool fresh_ = true;
  bool first_ = true;
};

double micros(std::chrono::nanoseconds d) { return static_cast<double>(d.count()) / 1000.0; }

void histogram_json(Json& j, const std::string& name, const runtime::LatencyHistogram& h) {
  const auto us = micros;
  j.key(name).open();
  j.field("samples", h.count());
  j.field("p50_us", us(h.percentile(50)));
  j.field("p99_us", us(h.percentile(99)));
  j.field("p99_9_us", us(h.percentile(99.9)));
  j.field("max_us", us(h.max()));
  j.field("over_10ms", h.overflow());
  j.close();
}

struct RunSummary {
  runtime::RtReport rt;
  std::uint64_t tunings_published = 0;
  std::uint64_t tunings_rejected = 0;
  std::uint64_t reloads = 0;
  std::optional<double> f0_hz;
  std::uint64_t records_seen = 0;
  double wall_s = 0.0;
};

std::string stats_json(const config::DaemonConfig& cfg, const runtime::ControlLoop& loop, const can::Bus& bus,
                       const RunSummary& sum) {
  const runtime::LoopStats& st = loop.stats();
  const can::BusStats& b = bus.stats();
  Json j;
  j.open();
  j.field("config", cfg.path.c_str());
  j.field("rate_hz", cfg.rate_hz);
  j.field("controller", std::string(control::to_string(cfg.controller.kind)).c_str());
  j.field("wall_s", sum.wall_s);
  j.key("realtime").open();
  j.field("sched_fifo", sum.rt.scheduler_fifo).field("priority", sum.rt.priority);
  j.field("memory_locked", sum.rt.memory_locked).field("affinity_set", sum.rt.affinity_set);
  j.field("warnings", sum.rt.warnings.size());
  j.close();
  j.field("cycles", st.cycles).field("overruns", st.overruns).field("skipped_cycles", st.skipped);
  j.field("exec_over_period", st.exec_over_period);
  histogram_json(j, "wake_latency", st.wake_latency);
  histogram_json(j, "exec_time", st.exec_time);
  j.field("steady_minor_page_faults", st.steady_minor_faults).field("steady_major_page_faults", st.steady_major_faults);
  j.key("faults").open();
  j.field("latched_at_exit", fault_list(loop.faults().bits()).c_str());
  for (std::size_t i = 0; i < runtime::kFaultCount; ++i)
    j.field(std::string(runtime::to_string(static_cast<runtime::Fault>(i))), st.fault_raised[i]);
  j.close();
  j.key("frames").open();
  j.field("rx", b.rx_frames).field("rx_error_frames", b.rx_error_frames);
  j.field("encoder_valid", st.encoder_frames).field("encoder_rejected", st.encoder_rejected);
  j.field("rejected", st.encoder_rejected + st.rx_discarded);
  j.key("rejected_by_reason").open();
  for (std::size_t i = 1; i < st.rejected_by_status.size(); ++i)
    if (st.rejected_by_status[i]) j.field(can::to_string(static_cast<can::CodecStatus>(i)), st.rejected_by_status[i]);
  j.close();
  j.field("foreign", st.foreign_frames).field("rx_discarded", st.rx_discarded);
  j.field("rx_kernel_dropped", b.rx_kernel_dropped).field("rx_faults", st.rx_faults);
  j.field("rx_enetdown", b.rx_enetdown).field("rx_enodev", b.rx_enodev);
  j.field("tx", b.tx_frames).field("valve_sent", st.valve_sent).field("sync_sent", st.sync_sent);
  j.field("tx_faults", st.tx_faults).field("tx_enobufs", b.tx_enobufs).field("tx_eagain", b.tx_eagain);
  j.field("tx_enetdown", b.tx_enetdown).field("tx_enodev", b.tx_enodev);
  j.field("reopens", b.reopens);
  j.close();
  j.key("safety").open();
  j.field("safe_cycles", st.safe_cycles).field("stale_events", st.stale_events).field("recoveries", st.recoveries);
  j.field("safe_sent_at_stop", st.safe_sent_at_stop).field("encode_failures", st.encode_failures);
  j.close();
  j.key("tuning").open();
  j.field("switches_started", st.tunings_started).field("published", sum.tunings_published);
  j.field("rejected", sum.tunings_rejected).field("reloads", sum.reloads);
  j.field("tau_s", loop.controller().tuning().tau_s).field("compensation", loop.controller().tuning().compensation);
  if (sum.f0_hz) j.field("f0_hz", *sum.f0_hz);
  j.close();
  j.key("telemetry").open();
  j.field("records_dropped", st.records_dropped).field("events_dropped", st.events_dropped);
  j.close();
  j.close();
  return j.str() + "\n";
}

// Blocks the daemon's signals in this thread (and so in every thread started after) and returns a
// signalfd for them.
int block_signals() {
  sigset_t set;
  sigemptyset(&set);
  for (int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&set, s);
  if (const int err = pthread_sigmask(SIG_BLOCK, &set, nullptr); err != 0)
    throw std::system_error(err, std::generic_category(), "pthread_sigmask");
  const int fd = signalfd(-1, &set, SFD_NONBLOCK | SFD_CLOEXEC);
  if (fd < 0) throw std::system_error(errno, std::generic_category(), "signalfd");
  return fd;
}

}  // namespace

int run_daemon(const config::DaemonConfig& cfg, const RunOptions& opt) {
  const int sig_fd = block_signals();
  SdNotifier notifier = SdNotifier::from_environment();
  const double ts = 1.0 / cfg.rate_hz;

  // Everything the RT thread touches is allocated here, before it starts (and before mlockall).
  const std::vector<can::CanId> rx_ids = {cfg.loop.frames.encoder.velocity.can_id()};
  std::unique_ptr<can::Bus> bus = can::make_bus(cfg.bus, rx_ids);
  runtime::Telemetry telemetry(cfg.telemetry.cycle_ring, cfg.telemetry.event_ring);
  runtime::ParamMailbox<runtime::TuningRequest> tunings;
  auto loop = std::make_unique<runtime::ControlLoop>(cfg.loop, cfg.controller, *bus, telemetry, tunings);
  const control::Controller validator = loop->controller();  // validate_tuning() off the RT thread
  spdlog::info("pdrd: {} controller at {} Hz on {}; model {}", control::to_string(cfg.controller.kind), cfg.rate_hz,
               can::describe(cfg.bus), loop->controller().summary().model);
  spdlog::info("pdrd: C = {}; M = {}; tau = {}", loop->controller().summary().c, loop->controller().summary().m,
               std::isnan(cfg.controller.tau_s) ? std::string("auto (retuner)") : std::to_string(cfg.controller.tau_s) + " s");

  std::optional<analysis::Retuner> retuner;
  if (cfg.retuner.enabled) retuner.emplace(config::retuner_params(cfg.retuner, cfg.controller));

  std::FILE* trace = nullptr;
  if (!opt.trace_csv.empty()) {
    trace = std::fopen(opt.trace_csv.c_str(), "w");
    if (!trace) throw std::system_error(errno, std::generic_category(), "open trace " + opt.trace_csv);
    std::setvbuf(trace, nullptr, _IOFBF, 1 << 20);
    std::fprintf(trace, "t_s,r,y,u,spool_percent,e,y_3,u_2,tau_s,faults,flags,wake_latency_us,exec_us\n");
  }

  // The RT thread.
  std::atomic<bool> stop{false};
  std::atomic<bool> rt_done{false};
  std::atomic<int> rt_state{0};  // 0 starting, 1 running, -1 refused
  runtime::RtReport rt_report;
  std::string rt_error;
  const auto max_cycles = static_cast<std::uint64_t>(std::llround(opt.duration_s * cfg.rate_hz));
  std::thread rt([&] {
    try {
      rt_report = runtime::apply_rt_settings(cfg.realtime);
    } catch (const std::exception& ex) {
      rt_error = ex.what();
      rt_state.store(-1, std::memory_order_release);
      rt_done.store(true, std::memory_order_release);
      return;
    }
    rt_state.store(1, std::memory_order_release);
    loop->run(stop, max_cycles);
    rt_done.store(true, std::memory_order_release);
  });

  RunSummary sum;
  const auto t_start = Clock::now();
  bool ready = false;
  std::uint64_t serial = 0;
  auto next_status = Clock::now();
  auto last_beat_change = Clock::now();
  std::uint64_t last_beat = 0;
  bool stall_logged = false;
  bool rt_reported = false;
  runtime::CycleRecord last{};
  std::optional<control::Controller::Tuning> pending;
  std::size_t retuner_logged = 0;
  WatchdogGate watchdog(notifier.watchdog_interval());
  int exit_code = 0;
  const config::DaemonConfig* running_cfg = &cfg;
  std::optional<config::DaemonConfig> reloaded_cfg;

  auto publish = [&](const control::Controller::Tuning& t, const char* origin) {
    try {
      validator.validate_tuning(t);
    } catch (const std::invalid_argument& ex) {
      ++sum.tunings_rejected;
      loop->faults().raise(runtime::Fault::ParamRejected);
      spdlog::error("{} tuning rejected, the running one stays: {}", origin, ex.what());
      return;
    }
    loop->faults().clear_if(runtime::Fault::ParamRejected, true);
    auto req = std::make_unique<runtime::TuningRequest>();
    req->tuning = t;
    req->fade_s = cfg.loop.fade_s;
    req->serial = ++serial;
    tunings.publish(std::move(req));
    ++sum.tunings_published;
    spdlog::info("{} tuning #{} published: compensation {}, tau = {:.4f} s, sigma = {:.4f} s", origin, serial,
                 t.compensation ? "on" : "off", t.tau_s, t.sigma_s);
  };

  auto reload = [&] {
    ++sum.reloads;
    spdlog::info("SIGHUP: reloading {}", cfg.path);
    try {
      config::DaemonConfig fresh = config::load_daemon_config(cfg.path, opt.overrides);
      const std::vector<std::string> keys = config::restart_required(*running_cfg, fresh);
      if (!keys.empty()) {
        std::string list;
        for (const auto& k : keys) {
          if (!list.empty()) list += ", ";
          list += k;
        }
        loop->faults().raise(runtime::Fault::ParamRejected);
        spdlog::error("reload refused: {} changed and need a restart (only controller.tau_s and controller.q reload live)", list);
        return;
      }
      if (!std::isnan(fresh.controller.tau_s)) {
        publish(fresh.tuning(), "reloaded");
      } else {
        spdlog::info("reload: tau_s is auto, nothing to change");
      }
      reloaded_cfg = std::move(fresh);
      running_cfg = &*reloaded_cfg;
    } catch (const std::exception& ex) {  // ConfigError, and anything else the reload throws
      loop->faults().raise(runtime::Fault::ParamRejected);
      spdlog::error("reload refused, the running tuning stays: {}", ex.what());
    }
  };

  // The supervisor's firewall: whatever escapes it stops the RT loop (which sends the safe command)
  // before the process exits, instead of std::terminate on a joinable thread.
  try {
  while (true) {
    pollfd pfd{sig_fd, POLLIN, 0};
    (void)::poll(&pfd, 1, 20);
    signalfd_siginfo si{};
    while (::read(sig_fd, &si, sizeof si) == static_cast<ssize_t>(sizeof si)) {
      if (si.ssi_signo == SIGHUP) {
        reload();
      } else {
        spdlog::info("signal {}: stopping", si.ssi_signo == SIGTERM ? "SIGTERM" : "SIGINT");
        stop.store(true, std::memory_order_release);
      }
    }
    const int state = rt_state.load(std::memory_order_acquire);
    if (state == -1) {
      spdlog::critical("realtime setup failed and realtime.require_realtime is set: {}", rt_error);
      exit_code = 1;
      break;
    }
    if (state == 1 && !rt_reported) {
      rt_reported = true;
      for (const std::string& w : rt_report.warnings) spdlog::warn("realtime: {} (running without it)", w);
      if (rt_report.complete() && cfg.realtime.enabled)
        spdlog::info("realtime: SCHED_FIFO {}, memory locked {}, pinned {}", rt_report.priority, rt_report.memory_locked,
                     rt_report.affinity_set);
    }

    // Events and cycle records.
    while (const runtime::EventRecord* e = telemetry.events.front()) {
      log_event(*e, ts);
      telemetry.events.pop();
    }
    while (const runtime::CycleRecord* r = telemetry.cycles.front()) {
      last = *r;
      ++sum.records_seen;
      if (retuner && (r->flags & runtime::kCycleControlled)) {
        retuner->push(r->e, (r->flags & runtime::kCycleSaturated) != 0);
        if (auto t = retuner->poll(r->t_s)) pending = *t;
      }
      if (trace && r->cycle % opt.trace_every == 0)
        std::fprintf(trace, "%.6f,%.6g,%.6g,%.6g,%.4f,%.6g,%.6g,%.6g,%.6g,%u,%u,%.1f,%.1f\n", r->t_s, r->r, r->y, r->u,
                     r->spool_percent, r->e, r->y_3, r->u_2, r->tau_s, r->faults, r->flags, r->wake_latency_ns / 1000.0,
                     r->exec_ns / 1000.0);
      telemetry.cycles.pop();
    }
    if (retuner) {
      const auto& ev = retuner->events();
      for (; retuner_logged < ev.size(); ++retuner_logged) {
        const analysis::RetuneEvent& e = ev[retuner_logged];
        if (e.action == analysis::RetuneEvent::Action::Collect) continue;
        spdlog::info("retuner [t={:.1f}s] {}: f0 = {:.5f} Hz (sd {:.2g}), tau = {:.4f} s, confidence {:.2f}{}{}", e.t_s,
                     analysis::to_string(e.action), e.f0_hz, e.f0_sd_hz, e.tau_s, e.confidence,
                     e.detail.empty() ? "" : ": ", e.detail);
      }
      if (pending) {
        publish(*pending, "retuner");
        pending.reset();
      }
    }
    (void)bus->service();

    const std::uint64_t beat = loop->heartbeat();
    const auto now = Clock::now();
    if (beat != last_beat) {
      last_beat = beat;
      last_beat_change = now;
      stall_logged = false;
    } else if (state == 1 && !rt_done.load() && now - last_beat_change > std::chrono::milliseconds(500) && !stall_logged) {
      spdlog::error("RT loop heartbeat stalled for 500 ms: WATCHDOG withheld");
      stall_logged = true;
    }
    if (!ready && beat > 0) {
      ready = true;
      notifier.ready("running " + std::string(control::to_string(cfg.controller.kind)) + " at " +
                     std::to_string(static_cast<int>(cfg.rate_hz)) + " Hz on " + can::describe(cfg.bus));
    }
    if (ready && watchdog.should_ping(beat, now)) notifier.watchdog();
    if (ready && now >= next_status) {
      next_status = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(cfg.telemetry.status_period_s));
      char line[256];
      std::snprintf(line, sizeof line, "t=%.1fs r=%.3f y=%.3f rad/s u=%.1f%% %s tau=%s faults=%s", last.t_s, last.r, last.y,
                    last.spool_percent, (last.flags & runtime::kCycleSafe) ? "SAFE" : "control",
                    last.tau_s > 0 ? (std::to_string(last.tau_s).substr(0, 6) + "s").c_str() : "off",
                    fault_list(last.faults).c_str());
      notifier.status(line);
    }
    if (rt_done.load(std::memory_order_acquire) && telemetry.events.empty() && telemetry.cycles.empty()) break;
  }
  } catch (const std::exception& ex) {
    spdlog::critical("supervisor failed ({}): stopping the RT loop", ex.what());
    stop.store(true, std::memory_order_release);
    exit_code = 1;
  } catch (...) {
    spdlog::critical("supervisor failed: stopping the RT loop");
    stop.store(true, std::memory_order_release);
    exit_code = 1;
  }
  rt.join();
  // What the loop pushed after the last drain.
  while (const runtime::EventRecord* e = telemetry.events.front()) {
    log_event(*e, ts);
    telemetry.events.pop();
  }
  notifier.stopping("stopped after " + std::to_string(loop->stats().cycles) + " cycles");
  if (trace) std::fclose(trace);
  if (loop->faults().is_raised(runtime::Fault::Exception)) exit_code = 1;
  sum.rt = rt_report;
  sum.wall_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  if (retuner && retuner->active_estimate().f0_hz > 0.0) sum.f0_hz = retuner->active_estimate().f0_hz;
  const runtime::LoopStats& st = loop->stats();
  spdlog::info("pdrd: {} cycles, {} overruns, wake-up p99.9 {:.1f} us max {:.1f} us, exec p99.9 {:.1f} us, "
               "encoder {} valid / {} rejected, {} safe cycles, faults at exit: {}",
               st.cycles, st.overruns, micros(st.wake_latency.percentile(99.9)), micros(st.wake_latency.max()),
               micros(st.exec_time.percentile(99.9)), st.encoder_frames, st.encoder_rejected, st.safe_cycles,
               fault_list(loop->faults().bits()));
  if (!opt.stats_json.empty()) {
    std::ofstream out(opt.stats_json);
    out << stats_json(cfg, *loop, *bus, sum);
    if (!out) spdlog::error("cannot write {}", opt.stats_json);
  }
  ::close(sig_fd);
  return exit_code;
}

}  // namespace pdr::app

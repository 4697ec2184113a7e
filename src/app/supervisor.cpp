#include "app/supervisor.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "app/event_log.hpp"
#include "can/bus_settings.hpp"
#include "common/format.hpp"
#include "runtime/fault_latch.hpp"

namespace pdr::app {

namespace {

/// identification.record_dir, or the unit's StateDirectory (its first entry), or none.
std::string record_dir(const config::IdentificationSettings& s) {
  if (!s.record_dir.empty()) return s.record_dir;
  const char* sd = std::getenv("STATE_DIRECTORY");
  if (sd == nullptr || *sd == '\0') return {};
  const std::string dir = sd;
  return dir.substr(0, dir.find(':'));
}

Identifier::Params identifier_params(const config::DaemonConfig& c, const RunOptions& o) {
  Identifier::Params p;
  p.record_dir = record_dir(c.identification);
  p.ts_s = 1.0 / c.rate_hz;
  p.lambda_margin = c.identification.lambda_margin;
  p.max_record_s = c.identification.max_record_s;
  p.warmup_s = c.identification.warmup_s;
  p.design = c.controller;
  p.config_path = c.path;
  p.config_overrides = o.overrides;
  return p;
}

}  // namespace

Supervisor::Supervisor(const config::DaemonConfig& config, const RunOptions& options, Io io)
    : config_(config),
      options_(options),
      io_(io),
      ts_s_(1.0 / config.rate_hz),
      gate_(config.controller),
      running_(&config),
      watchdog_(io.notifier.watchdog_interval()),
      live_(config.rate_hz),
      identifier_(identifier_params(config, options)) {
  if (!options.trace_csv.empty()) trace_ = std::make_unique<TraceWriter>(options.trace_csv, options.trace_every);
  if (analysis::runs_retuner(config.controller)) {
    retuner_.emplace(config.retuner, config.controller);
  } else if (std::isnan(config.controller.tau_s)) {
    spdlog::warn("controller.tau_s: auto has no effect with kind {}: it has no periodic (U2) path, so no retuner runs",
                 control::to_string(config.controller.kind));
  }
  if (config.control.enabled) open_control_socket();
  if (config.canopen.enabled) {
    if (!io.canopen || !io.commands) throw std::invalid_argument("canopen.enabled needs the master's queues");
    canopen_ = std::make_unique<CanopenMaster>(config, CanopenMaster::Io{io.canopen->tx, io.canopen->rx, *io.commands});
  }
}

void Supervisor::wait() {
  poll_fds_.clear();
  if (io_.signal_fd >= 0) poll_fds_.push_back(pollfd{io_.signal_fd, POLLIN, 0});
  if (control_) control_->add_poll_fds(poll_fds_);
  const auto period = canopen_ && canopen_->busy() ? CanopenMaster::kBusyPassPeriod : kPassPeriod;
  (void)::poll(poll_fds_.data(), poll_fds_.size(), static_cast<int>(period.count()));
}

void Supervisor::pass(Clock::time_point now, RtThread* rt) {
  on_signals(rt);
  if (rt) on_rt_state(*rt);
  on_events();
  on_cycles();
  on_retuner();
  on_snapshots();
  on_identifier();
  on_canopen(now);
  on_control(now);
  on_bus();
  on_heartbeat(now, rt != nullptr && rt->state() == RtThread::State::Running);
}

void Supervisor::on_signals(RtThread* rt) {
  if (io_.signal_fd < 0) return;
  signalfd_siginfo si{};
  while (::read(io_.signal_fd, &si, sizeof si) == static_cast<ssize_t>(sizeof si)) {
    if (si.ssi_signo == SIGHUP) {
      spdlog::info("SIGHUP");
      (void)reload();
    } else {
      spdlog::info("signal {}: stopping", si.ssi_signo == SIGTERM ? "SIGTERM" : "SIGINT");
      stop_requested_ = true;
      if (rt) rt->stop();
    }
  }
}

void Supervisor::on_rt_state(const RtThread& rt) {
  const RtThread::State state = rt.state();
  if (rt_reported_ || state == RtThread::State::Starting) return;
  rt_reported_ = true;
  if (state == RtThread::State::Refused) {
    spdlog::critical("realtime setup failed and realtime.require_realtime is set: {}", rt.error());
    exit_code_ = 1;
    return;
  }
  summary_.rt = rt.report();
  for (const std::string& w : rt.report().warnings) spdlog::warn("realtime: {} (running without it)", w);
  if (rt.report().complete() && config_.realtime.enabled)
    spdlog::info("realtime: SCHED_FIFO {}, memory locked {}, pinned {}", rt.report().priority, rt.report().memory_locked,
                 rt.report().affinity_set);
}

void Supervisor::on_events() {
  while (const runtime::EventRecord* e = io_.telemetry.events.front()) {
    log_event(*e, ts_s_);
    live_.on_event(*e, ts_s_);
    identifier_.on_event(*e);
    io_.telemetry.events.pop();
  }
}

void Supervisor::on_canopen(Clock::time_point now) {
  if (canopen_) canopen_->service(now - started_);
}

void Supervisor::on_cycles() {
  while (const runtime::CycleRecord* r = io_.telemetry.cycles.front()) {
    last_ = *r;
    ++summary_.records_seen;
    if (retuner_ && (r->flags & runtime::kCycleControlled)) {
      retuner_->push(r->e, (r->flags & runtime::kCycleSaturated) != 0);
      if (auto t = retuner_->poll(r->t_s)) publish(*t, "retuner");
    }
    if (trace_) trace_->write(*r);
    live_.on_record(*r);
    identifier_.on_record(*r);
    if (control_) control_->publish(*r);
    io_.telemetry.cycles.pop();
  }
}

void Supervisor::on_retuner() {
  if (!retuner_ || retuner_->events().empty()) return;
  for (const analysis::RetuneEvent& e : retuner_->drain_events()) {
    if (e.action == analysis::RetuneEvent::Action::Collect) continue;
    last_decision_ = e;
    spdlog::info("retuner [t={:.1f}s] {}: f0 = {:.5f} Hz (sd {:.2g}), tau = {:.4f} s, confidence {:.2f}{}{}", e.t_s,
                 analysis::to_string(e.action), e.f0_hz, e.f0_sd_hz, e.tau_s, e.confidence, e.detail.empty() ? "" : ": ",
                 e.detail);
  }
  summary_.retuner_events_dropped = retuner_->events_dropped();
}

void Supervisor::on_snapshots() {
  while (const runtime::LoopSnapshot* snap = io_.telemetry.snapshots.front()) {
    live_.on_snapshot(*snap);
    identifier_.on_snapshot(*snap);
    if (canopen_) canopen_->on_snapshot(*snap, Clock::now() - started_);
    io_.telemetry.snapshots.pop();
  }
}

void Supervisor::on_identifier() { identifier_.poll(); }

void Supervisor::on_control(Clock::time_point now) {
  if (control_) control_->service(now);
}

void Supervisor::on_bus() { (void)io_.bus.service(); }

void Supervisor::on_heartbeat(Clock::time_point now, bool rt_running) {
  const std::uint64_t beat = io_.loop.heartbeat();
  switch (heartbeat_.update(beat, now)) {
    case HeartbeatMonitor::Change::Stalled:
      if (rt_running) spdlog::error("RT loop heartbeat stalled for {} ms: WATCHDOG withheld", kStallAfter.count());
      break;
    case HeartbeatMonitor::Change::Resumed: spdlog::info("RT loop heartbeat advances again"); break;
    case HeartbeatMonitor::Change::None: break;
  }
  if (!ready_ && beat > 0) {
    ready_ = true;
    io_.notifier.ready("running " + std::string(control::to_string(config_.controller.kind)) + " at " +
                       std::to_string(static_cast<int>(config_.rate_hz)) + " Hz on " + can::describe(config_.bus));
  }
  if (ready_ && watchdog_.should_ping(beat, now)) io_.notifier.watchdog();
  if (ready_ && now >= next_status_) {
    next_status_ = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(config_.telemetry.status_period_s));
    status_line();
  }
}

void Supervisor::status_line() {
  const runtime::CycleRecord& r = last_;
  const std::string tau = r.tau_s > 0 ? format_number(r.tau_s) + "s" : "off";
  char line[256];
  std::snprintf(line, sizeof line, "t=%.1fs r=%.3f y=%.3f rad/s u=%.1f%% %s tau=%s faults=%s", r.t_s, r.r, r.y,
                r.spool_percent, (r.flags & runtime::kCycleSafe) ? "SAFE" : "control", tau.c_str(),
                fault_list(r.faults).c_str());
  io_.notifier.status(line);
}

void Supervisor::publish(const Tuning& t, const char* origin) {
  const analysis::TuningGate::Verdict v = gate_.offer(t);
  if (!v.accepted) {
    ++summary_.tunings_rejected;
    io_.loop.faults().raise(runtime::Fault::ParamRejected);
    spdlog::error("{} tuning rejected, the running one stays: {}", origin, v.reason);
    return;
  }
  io_.loop.faults().clear_if(runtime::Fault::ParamRejected, true);
  // Handed on at once: the mailbox keeps the newest, and the RT loop takes it only between switches.
  (void)gate_.take(false);
  auto req = std::make_unique<runtime::TuningRequest>();
  req->tuning = t;
  req->serial = v.serial;
  io_.tunings.publish(std::move(req));
  identifier_.retuned(t);
  ++summary_.tunings_published;
  spdlog::info("{} tuning #{} published: compensation {}, tau = {:.4f} s, sigma = {:.4f} s", origin, v.serial,
               t.compensation ? "on" : "off", t.tau_s, t.sigma_s);
}

Supervisor::ReloadOutcome Supervisor::reload() {
  ++summary_.reloads;
  spdlog::info("reloading {}", config_.path);
  try {
    config::DaemonConfig fresh = config::load_daemon_config(config_.path, options_.overrides);
    const std::vector<std::string> keys = config::restart_required(*running_, fresh);
    if (!keys.empty()) {
      std::string list;
      for (const auto& k : keys) list += (list.empty() ? "" : ", ") + k;
      io_.loop.faults().raise(runtime::Fault::ParamRejected);
      const std::string why = list + " changed and need a restart (only controller.tau_s and controller.q reload live)";
      spdlog::error("reload refused: {}", why);
      return {false, why};
    }
    std::string what = "tau_s is auto, nothing to change";
    if (!std::isnan(fresh.controller.tau_s)) {
      const std::uint64_t before = summary_.tunings_published;
      publish(fresh.tuning(), "reloaded");
      if (summary_.tunings_published == before) return {false, "the reloaded tuning was rejected (see the log)"};
      what = "tuning published: tau = " + format_number(fresh.controller.tau_s) + " s";
    } else {
      spdlog::info("reload: {}", what);
    }
    reloaded_ = std::move(fresh);
    running_ = &*reloaded_;
    return {true, what};
  } catch (const std::exception& ex) {  // ConfigError, and anything else the reload throws
    io_.loop.faults().raise(runtime::Fault::ParamRejected);
    spdlog::error("reload refused, the running tuning stays: {}", ex.what());
    return {false, ex.what()};
  }
}

int Supervisor::run(RtThread& rt) {
  const auto t_start = Clock::now();
  // The firewall: whatever escapes a duty stops the RT loop (which sends the safe command) before
  // the process exits, instead of std::terminate on a running RT thread.
  try {
    while (exit_code_ == 0) {
      wait();
      pass(Clock::now(), &rt);
      if (rt.state() == RtThread::State::Finished && io_.telemetry.events.empty() && io_.telemetry.cycles.empty()) break;
      if (rt.state() == RtThread::State::Refused) break;
    }
  } catch (const std::exception& ex) {
    spdlog::critical("supervisor failed ({}): stopping the RT loop", ex.what());
    exit_code_ = 1;
  } catch (...) {
    spdlog::critical("supervisor failed: stopping the RT loop");
    exit_code_ = 1;
  }
  rt.stop();
  rt.join();
  on_events();  // what the loop pushed after the last pass
  const runtime::ControlLoop& loop = io_.loop;
  io_.notifier.stopping("stopped after " + std::to_string(loop.stats().cycles) + " cycles");
  if (trace_) trace_->close();
  if (loop.faults().is_raised(runtime::Fault::InternalError)) exit_code_ = 1;
  summary_.wall_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  if (retuner_ && retuner_->active_estimate().f0_hz > 0.0) summary_.f0_hz = retuner_->active_estimate().f0_hz;
  const runtime::LoopStats& st = loop.stats();
  spdlog::info("pdrd: {} cycles, {} overruns, wake-up p99.9 {:.1f} us max {:.1f} us, exec p99.9 {:.1f} us, "
               "encoder {} valid / {} rejected, {} safe cycles, faults at exit: {}",
               st.cycles, st.overruns, micros(st.wake_latency.percentile(99.9)), micros(st.wake_latency.max()),
               micros(st.exec_time.percentile(99.9)), st.encoder_frames, st.encoder_rejected, st.safe_cycles,
               fault_list(loop.faults().bits()));
  if (!options_.stats_json.empty()) {
    std::ofstream out(options_.stats_json);
    out << stats_json(config_, loop, io_.bus, summary_);
    if (!out) spdlog::error("cannot write {}", options_.stats_json);
  }
  return exit_code_;
}

}  // namespace pdr::app

#include "offline_sim/simulation.hpp"

#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

#include "analysis/tuning_gate.hpp"
#include "control/plant_model.hpp"
#include "control/reference_profile.hpp"
#include "control/reference_schedule.hpp"
#include "control/robustness.hpp"
#include "plant/disturbance.hpp"

namespace pdr::sim {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// CPU time of the calling thread: unlike wall time, it does not count time other processes took.
double thread_cpu_s() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void size_trace(Trace& tr, std::size_t n) {
  for (std::vector<double>* c : {&tr.t_s, &tr.r, &tr.y, &tr.u, &tr.d, &tr.e, &tr.y_m, &tr.y_1, &tr.y_3, &tr.u_1,
                                 &tr.u_m, &tr.q, &tr.u_2, &tr.u_requested, &tr.tau_s})
    c->assign(n, 0.0);
  tr.saturated.assign(n, 0);
}


}  // namespace

RunResult simulate(const config::Scenario& sc, control::ControllerKind kind, const RunOptions& options) {
  if (options.trace && options.trace_decimation == 0) throw std::invalid_argument("trace_decimation must be >= 1");
  RunResult res;
  res.kind = kind;
  res.controller = std::string(control::to_string(kind));

  const double ts = sc.ts_s();
  control::Design design = sc.controller;
  design.kind = kind;
  design.ts_s = ts;
  std::optional<control::Controller> ctl;
  try {
    ctl.emplace(design);
  } catch (const std::invalid_argument& ex) {
    res.refused = true;
    res.refusal = ex.what();
    res.refused_key = "controller";
    return res;
  }
  res.summary = ctl->summary();
  const bool delayed = control::has_u2_path(kind);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::optional<analysis::Retuner> retuner;
  if (analysis::runs_retuner(design)) {
    try {
      retuner.emplace(sc.retuner, design);
    } catch (const std::invalid_argument& ex) {
      res.refused = true;
      res.refusal = std::string("retuner: ") + ex.what();
      res.refused_key = "controller.retuner";
      return res;
    }
    res.auto_tuned = true;
  }
  analysis::TuningGate gate(design);
  // The certificate sweep (tens of ms for the delayed kinds) runs on its own copy of the freshly
  // built controller, in parallel with the sample loop: the two share no state.
  std::optional<control::Controller> cert_ctl;
  std::thread cert_thread;
  if (options.certificate && (!options.certificate_in_parallel || options.setup_only)) {
    const auto t0 = std::chrono::steady_clock::now();
    res.certificate = control::certificate(*ctl);
    res.has_certificate = true;
    res.certificate_wall_s = seconds_since(t0);
  } else if (options.certificate) {
    cert_ctl.emplace(*ctl);
    cert_thread = std::thread([&res, &cert_ctl] {
      const auto t0 = std::chrono::steady_clock::now();
      res.certificate = control::certificate(*cert_ctl);
      res.certificate_wall_s = seconds_since(t0);
    });
  }
  struct Joiner {
    std::thread& t;
    ~Joiner() {
      if (t.joinable()) t.join();
    }
  } joiner{cert_thread};

  control::PlantModel plant(control::PlantModel::zoh(sc.plant.rational(), sc.plant.dead_time_s, ts));
  plant::Disturbance::Params dp = sc.disturbance;
  dp.ts_s = ts;
  plant::Disturbance dist(dp);
  MetricsAccumulator acc(MetricsAccumulator::Params{ts, sc.metrics.from_s, sc.metrics.to_s, sc.metrics.steady_from_s});

  if (options.setup_only) return res;
  const std::size_t n = sc.samples();
  res.samples = n;
  // The daemon's reference blocks, on the same sample grid: r* from the schedule, r from the profile
  // (held at y while the controller holds, as the loop's safe state does).
  control::ReferenceSchedule schedule(control::ReferenceSchedule::Params{sc.reference, ts});
  control::ReferenceProfile profile(
      control::ReferenceProfile::Params{sc.reference_rate_limit_per_s, sc.reference_accel_limit_per_s2, ts});
  profile.reset(plant.output());

  const std::size_t dec = options.trace ? options.trace_decimation : 0;
  Trace* tr = nullptr;
  if (options.trace) {
    res.trace.emplace();
    tr = &*res.trace;
    tr->decimation = dec;
    size_trace(*tr, (n + dec - 1) / dec);
  }

  double max_abs_u = 0.0;
  std::size_t saturated = 0;
  std::size_t countdown = 0;  // samples until the next trace point
  std::size_t row = 0;
  std::vector<analysis::RetuneEvent> refused;  // tunings the gate refused, merged into the events at the end

  const double cpu0 = thread_cpu_s();
  const auto t0 = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<std::int64_t>(i);
    const double y = plant.output();
    const double target = schedule.at(k);
    if (i < options.hold_samples) profile.reset(y);
    const double r = i < options.hold_samples ? profile.value() : profile.step(target);
    if (i < options.hold_samples) ctl->hold(options.hold_u);
    const control::Controller::Signals& s = i < options.hold_samples ? ctl->signals() : ctl->step(r, y);
    const double d = dist.step();
    plant.update(s.u + d);

    if (retuner && i >= options.hold_samples) {  // as pdrd: only controlled cycles feed the retuner
      retuner->push(s.e, s.saturated);
      const double t_s = static_cast<double>(i) * ts;
      if (auto t = retuner->poll(t_s)) {
        const analysis::TuningGate::Verdict v = gate.offer(*t);
        if (!v.accepted)
          refused.push_back({t_s, analysis::RetuneEvent::Action::Hold, 0, 0.0, 0.0, t->tau_s, t->sigma_s, 0.0,
                             "tuning refused: " + v.reason});
      }
      if (!retuner->events().empty()) {
        std::vector<analysis::RetuneEvent> fresh = retuner->drain_events();
        res.events.insert(res.events.end(), std::make_move_iterator(fresh.begin()), std::make_move_iterator(fresh.end()));
      }
      if (auto p = gate.take(ctl->transition_active())) (void)ctl->request_tuning(p->tuning);
    }
    acc.add(k, r - y);
    max_abs_u = std::max(max_abs_u, std::abs(s.u));
    saturated += s.saturated ? 1u : 0u;
    if (tr && countdown-- == 0) {
      countdown = dec - 1;
      tr->t_s[row] = static_cast<double>(i) * ts;
      tr->r[row] = r;
      tr->y[row] = y;
      tr->u[row] = s.u;
      tr->d[row] = d;
      tr->e[row] = s.e;
      tr->y_m[row] = s.y_m;
      tr->y_1[row] = s.y_1;
      tr->y_3[row] = s.y_3;
      tr->u_1[row] = s.u_1;
      tr->u_m[row] = s.u_m;
      tr->q[row] = s.q;
      tr->u_2[row] = s.u_2;
      tr->u_requested[row] = s.u_requested;
      tr->saturated[row] = s.saturated ? 1 : 0;
      tr->tau_s[row] = delayed && ctl->tuning().compensation ? ctl->tuning().tau_s : nan;
      ++row;
    }
  }
  res.loop_wall_s = seconds_since(t0);
  res.loop_cpu_s = thread_cpu_s() - cpu0;
  if (cert_thread.joinable()) {
    cert_thread.join();
    res.has_certificate = true;
  }
  const bool on = delayed && ctl->tuning().compensation;
  res.tau_s = on ? ctl->tuning().tau_s : nan;
  res.sigma_s = on ? ctl->tuning().sigma_s : nan;
  res.f0_hz = nan;
  if (retuner) {
    const analysis::Estimate& a = retuner->active_estimate();
    res.f0_hz = a.kind == analysis::Estimate::Kind::Harmonic ? a.f0_hz : nan;
    res.retunes = retuner->retunes();
    res.converged_at_s = retuner->converged_at_s();
    std::vector<analysis::RetuneEvent> rest = retuner->drain_events();
    res.events.insert(res.events.end(), std::make_move_iterator(rest.begin()), std::make_move_iterator(rest.end()));
    res.events.insert(res.events.end(), refused.begin(), refused.end());
    std::stable_sort(res.events.begin(), res.events.end(), [](const auto& a1, const auto& b1) { return a1.t_s < b1.t_s; });
  }
  res.metrics = acc.result();
  res.hold_samples = std::min(options.hold_samples, n);
  res.hold_u = options.hold_u;
  res.max_abs_u = max_abs_u;
  res.saturated_samples = saturated;
  return res;
}

std::vector<RunResult> simulate_all(const config::Scenario& sc, std::span<const control::ControllerKind> kinds,
                                    const RunOptions& options, unsigned threads) {
  std::vector<RunResult> out(kinds.size());
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = std::min<unsigned>(threads, static_cast<unsigned>(std::max<std::size_t>(kinds.size(), 1)));
  if (threads <= 1) {
    for (std::size_t i = 0; i < kinds.size(); ++i) out[i] = simulate(sc, kinds[i], options);
    return out;
  }
  // The workers already fill the cores: one thread per run keeps each loop's timing clean.
  RunOptions per_run = options;
  per_run.certificate_in_parallel = false;
  // Runs are independent (each has its own controller, plant and disturbance); workers take the
  // next index. An exception in a worker is rethrown here, the first one by index.
  std::atomic<std::size_t> next{0};
  std::vector<std::exception_ptr> errors(kinds.size());
  auto worker = [&] {
    for (std::size_t i = next++; i < kinds.size(); i = next++) {
      try {
        out[i] = simulate(sc, kinds[i], per_run);
      } catch (...) {
        errors[i] = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
  return out;
}

}  // namespace pdr::sim

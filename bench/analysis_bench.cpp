// Cost of one analysis update (PeriodEstimator::analyze on the decimated e) at the window sizes
// the retuner uses, and the convergence of the online retuner in simulated seconds for (a) and (c).
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "analysis/period_estimator.hpp"
#include "config/scenario_loader.hpp"
#include "offline_sim/simulation.hpp"

namespace {

// (c)-like e at 25 Hz: three gear harmonics in band-limited noise.
std::vector<double> signal(double window_s) {
  const double rate = 25.0;
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n01;
  const double a = std::exp(-2.0 * std::numbers::pi * 0.3 / rate);
  double ar = 0.0;
  std::vector<double> x(static_cast<std::size_t>(window_s * rate));
  for (std::size_t k = 0; k < x.size(); ++k) {
    const double t = static_cast<double>(k) / rate;
    ar = a * ar + std::sqrt(1.0 - a * a) * 0.03 * n01(rng);
    x[k] = 0.1 * std::sin(2.0 * std::numbers::pi * 0.23 * t) + 0.04 * std::sin(2.0 * std::numbers::pi * 0.46 * t) +
           0.02 * std::sin(2.0 * std::numbers::pi * 0.69 * t) + ar;
  }
  return x;
}

void BM_Analyze(benchmark::State& state) {
  const double window_s = static_cast<double>(state.range(0));
  pdr::analysis::PeriodEstimator::Params p;
  p.segment_s = 20.0;
  p.max_frequency_hz = 10.0;
  pdr::analysis::PeriodEstimator::Setup s;
  s.rate_hz = 25.0;
  s.max_window_s = window_s;
  s.dead_time_s = 0.8342;
  s.tau_max_s = 10.0;
  pdr::analysis::PeriodEstimator est(p, s);
  const std::vector<double> x = signal(window_s);
  for (auto _ : state) benchmark::DoNotOptimize(est.analyze(x).f0_hz);
  state.SetLabel(std::to_string(static_cast<int>(window_s)) + " s window at 25 Hz");
}
BENCHMARK(BM_Analyze)->Arg(25)->Arg(45)->Arg(90)->Arg(120)->Unit(benchmark::kMicrosecond);

// Convergence: simulated time of the first engagement and of the last switch, and f0's error then.
void BM_Convergence(benchmark::State& state) {
  const char* name = state.range(0) == 0 ? "a_auto" : "c_auto";
  const double truth = state.range(0) == 0 ? 1.0 / 3.0 : 0.23;
  const auto sc = pdr::config::load_scenario(std::string(PDR_SCENARIO_DIR) + "/" + name + ".yaml");
  pdr::sim::RunOptions o;
  o.certificate = false;
  pdr::sim::RunResult r;
  for (auto _ : state) r = pdr::sim::simulate(sc, pdr::control::ControllerKind::Proposed, o);
  for (const auto& e : r.events)
    if (e.action == pdr::analysis::RetuneEvent::Action::Engage) {
      state.counters["engage_at_s"] = e.t_s;
      state.counters["engage_f0_rel_err"] = std::abs(e.f0_hz / truth - 1.0);
      break;
    }
  state.counters["converged_at_s"] = r.converged_at_s.value_or(-1.0);
  state.counters["final_f0_rel_err"] = std::abs(r.f0_hz / truth - 1.0);
  state.counters["retunes"] = static_cast<double>(r.retunes);
  state.SetLabel(name);
}
BENCHMARK(BM_Convergence)->Arg(0)->Arg(1)->Iterations(1)->Unit(benchmark::kMillisecond);

}  // namespace

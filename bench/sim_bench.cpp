// Simulated seconds per wall second of the offline simulator on example (c) (120 s at 1 kHz),
// per controller kind: the sample loop alone (no certificate, no trace: the figure the 5,000x
// target is about) and a whole run with the robust-stability certificate.
#include <benchmark/benchmark.h>

#include "config/scenario_loader.hpp"
#include "offline_sim/simulation.hpp"

namespace {

using pdr::control::ControllerKind;

const pdr::config::Scenario& scenario_c() {
  static const pdr::config::Scenario s =
      pdr::config::load_scenario(std::string(PDR_SCENARIO_DIR) + "/c_manipulator.yaml");
  return s;
}

void run(benchmark::State& state, bool certificate) {
  const auto kind = static_cast<ControllerKind>(state.range(0));
  pdr::sim::RunOptions options;
  options.certificate = certificate;
  options.certificate_in_parallel = false;
  double simulated_s = 0.0;
  for (auto _ : state) {
    const pdr::sim::RunResult r = pdr::sim::simulate(scenario_c(), kind, options);
    benchmark::DoNotOptimize(r.metrics.ise);
    simulated_s += static_cast<double>(r.samples) * scenario_c().ts_s();
  }
  // Rate over wall time: simulated seconds per second; x real time is the same number.
  state.counters["x_real_time"] = benchmark::Counter(simulated_s, benchmark::Counter::kIsRate);
  state.SetLabel(std::string(to_string(kind)) + (certificate ? " + certificate" : " loop"));
}

void BM_SimulateLoop(benchmark::State& state) { run(state, false); }
void BM_SimulateWithCertificate(benchmark::State& state) { run(state, true); }

void kinds(benchmark::internal::Benchmark* b) {
  for (ControllerKind k : pdr::control::kAllControllerKinds) b->Arg(static_cast<int>(k));
  b->Unit(benchmark::kMillisecond);
}

BENCHMARK(BM_SimulateLoop)->Apply(kinds);
BENCHMARK(BM_SimulateWithCertificate)->Apply(kinds);

}  // namespace

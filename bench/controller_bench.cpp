// ns per Controller::step() for each controller kind, with the paper's delays at 1 kHz:
// example (a) L = 8 s (8000-sample model delay, 9 s comb), example (c) L = 0.8342 s (fractional).
// Target (issue 2): `proposed` <= 150 ns on the 2-core CI machine.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "control/controller.hpp"

namespace {

using pdr::control::ControllerKind;
using pdr::control::Design;
using pdr::control::ModelSpec;

Design example(int which, ControllerKind kind) {
  Design d;
  d.kind = kind;
  d.ts_s = 1e-3;
  if (which == 0) {
    d.model = {ModelSpec::Kind::Ipdt, 1.0, 1.0, 8.0};
    d.tau_s = 1.0;
    d.lowpass_time_constant_s = 0.005;
  } else {
    d.model = {ModelSpec::Kind::Fopdt, 0.3103, 0.8681, 0.8342};
    d.tau_s = 1.0 / 0.23 - 0.8342;
    d.lowpass_time_constant_s = 0.2;
  }
  d.limits = {-10.0, 10.0, 1e3};
  return d;
}

void BM_Step(benchmark::State& state) {
  const auto kind = static_cast<ControllerKind>(state.range(0));
  const int which = static_cast<int>(state.range(1));
  if (which == 0 && kind == ControllerKind::Smith) {
    state.SkipWithError("smith is refused for the integrating example (a)");
    return;
  }
  pdr::control::Controller c(example(which, kind));
  // Realistic, non-constant measurements so that no branch is trivially predicted.
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<double> y(4096);
  for (std::size_t i = 0; i < y.size(); ++i) y[i] = 0.8 + 0.1 * std::sin(0.0014 * static_cast<double>(i)) + noise(rng);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(c.step(0.8, y[i++ & 4095]).u);
  }
  state.SetLabel(std::string(to_string(kind)) + (which == 0 ? " (a) L=8s" : " (c) L=0.8342s"));
}

void kinds(benchmark::internal::Benchmark* b) {
  for (int which : {1, 0})
    for (ControllerKind k : pdr::control::kAllControllerKinds) b->Args({static_cast<int>(k), which});
}

BENCHMARK(BM_Step)->Apply(kinds);

}  // namespace

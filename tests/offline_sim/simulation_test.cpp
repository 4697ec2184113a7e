// The offline simulation engine in-process, on the paper's examples: the closed-loop facts of
// docs/derivation.md (offset under a load step, ripple reduction), refusals, traces and determinism.
#include "offline_sim/simulation.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <string>
#include <vector>

#include "config/scenario_loader.hpp"
#include "control/robustness.hpp"
#include "offline_sim/trace_import.hpp"
#include "support/scenario_files.hpp"

namespace {

using pdr::control::ControllerKind;
using pdr::sim::RunOptions;
using pdr::sim::RunResult;
using pdr::sim::simulate;

using pdr::test::scenario;

RunOptions fast() {
  RunOptions o;
  o.certificate = false;
  return o;
}

TEST(SimulationTest, AstromKeepsLoadOffsetOnIntegratingPlantAndProposedRemovesIt) {
  const auto sc = scenario("a_load_step");
  const RunResult astrom = simulate(sc, ControllerKind::Astrom, fast());
  const RunResult proposed = simulate(sc, ControllerKind::Proposed, fast());
  ASSERT_FALSE(astrom.refused) << astrom.refusal;
  ASSERT_FALSE(proposed.refused) << proposed.refusal;
  // (β + L)(T/K) d0 = 9 × 0.1; y sits above r.
  EXPECT_NEAR(astrom.metrics.ripple_mean, -0.9, 1e-3);
  EXPECT_LT(std::abs(proposed.metrics.ripple_mean), 1e-3);
}

TEST(SimulationTest, ProposedCutsPeriodicRippleOnNumericalExample) {
  const auto sc = scenario("a_numerical");
  const RunResult astrom = simulate(sc, ControllerKind::Astrom, fast());
  const RunResult proposed = simulate(sc, ControllerKind::Proposed, fast());
  // Issue 2: below 5 % of Åström's steady ripple (4.6 % with T_F = 0.005 s, the scenario's choice).
  EXPECT_LT(proposed.metrics.ripple_rms, 0.05 * astrom.metrics.ripple_rms);
  EXPECT_LT(proposed.metrics.itae, astrom.metrics.itae);
  EXPECT_DOUBLE_EQ(proposed.tau_s, 1.0);
  EXPECT_NEAR(proposed.sigma_s, 4.5, 1e-12);
  EXPECT_TRUE(std::isnan(astrom.tau_s));
}

TEST(SimulationTest, SmithIsRefusedOnIntegratingPlant) {
  const RunResult r = simulate(scenario("a_numerical"), ControllerKind::Smith, fast());
  EXPECT_TRUE(r.refused);
  EXPECT_NE(r.refusal.find("not internally stable"), std::string::npos) << r.refusal;
}

// pdr-sim --check: everything a run builds (the certificate included), no sample simulated.
TEST(SimulationTest, SetupOnlyBuildsTheRunAndSimulatesNothing) {
  RunOptions opt;
  opt.setup_only = true;
  const RunResult r = simulate(pdr::test::scenario("c_auto"), pdr::control::ControllerKind::Proposed, opt);
  ASSERT_FALSE(r.refused) << r.refusal;
  EXPECT_EQ(r.samples, 0u);
  EXPECT_TRUE(r.has_certificate);
  EXPECT_GT(r.certificate.max_abs_h, 0.0);
  EXPECT_TRUE(r.auto_tuned) << "the retuner was built";
  const RunResult smith = simulate(pdr::test::scenario("a_numerical"), pdr::control::ControllerKind::Smith, opt);
  EXPECT_TRUE(smith.refused);
  EXPECT_EQ(smith.refused_key, "controller");
}

TEST(SimulationTest, ReportsCertificateOfTheController) {
  RunOptions o;
  o.certificate = true;
  const auto sc = scenario("c_manipulator", {"duration_s=1", "metrics.to_s=1", "metrics.steady_from_s=0.5"});
  const RunResult r = simulate(sc, ControllerKind::Proposed, o);
  ASSERT_TRUE(r.has_certificate);
  pdr::control::Design d = sc.controller;
  d.kind = ControllerKind::Proposed;
  const auto want = pdr::control::certificate(pdr::control::Controller(d));
  EXPECT_DOUBLE_EQ(r.certificate.max_abs_h, want.max_abs_h);
  EXPECT_DOUBLE_EQ(r.certificate.admissible_delta, want.admissible_delta);
  o.certificate_in_parallel = false;
  EXPECT_DOUBLE_EQ(simulate(sc, ControllerKind::Proposed, o).certificate.max_abs_h, want.max_abs_h);
}

TEST(SimulationTest, TraceIsDecimatedAndConsistentWithMetrics) {
  const auto sc = scenario("c_manipulator", {"duration_s=10", "metrics.to_s=10", "metrics.steady_from_s=5"});
  RunOptions o = fast();
  o.trace = true;
  o.trace_decimation = 1;
  const RunResult full = simulate(sc, ControllerKind::Proposed, o);
  ASSERT_TRUE(full.trace);
  ASSERT_EQ(full.trace->size(), 10000u);
  double ise = 0.0, max_u = 0.0;
  for (std::size_t i = 0; i < full.trace->size(); ++i) {
    const double e = full.trace->r[i] - full.trace->y[i];
    ise += e * e * 1e-3;
    max_u = std::max(max_u, std::abs(full.trace->u[i]));
  }
  EXPECT_NEAR(ise, full.metrics.ise, 1e-9);
  EXPECT_DOUBLE_EQ(max_u, full.max_abs_u);

  o.trace_decimation = 7;
  const RunResult dec = simulate(sc, ControllerKind::Proposed, o);
  ASSERT_EQ(dec.trace->size(), (10000u + 6u) / 7u);
  EXPECT_DOUBLE_EQ(dec.trace->t_s[1], 7e-3);
  EXPECT_DOUBLE_EQ(dec.trace->y[3], full.trace->y[21]);
  EXPECT_DOUBLE_EQ(dec.metrics.ise, full.metrics.ise);  // metrics never depend on the trace
}

TEST(SimulationTest, RunsAreDeterministicAndParallelRunsMatchSequential) {
  const auto sc = scenario("c_manipulator", {"duration_s=20", "metrics.to_s=20", "metrics.steady_from_s=10"});
  const std::vector<ControllerKind> kinds(std::begin(pdr::control::kAllControllerKinds),
                                          std::end(pdr::control::kAllControllerKinds));
  const auto seq = pdr::sim::simulate_all(sc, kinds, fast(), 1);
  const auto par = pdr::sim::simulate_all(sc, kinds, fast(), 2);
  ASSERT_EQ(seq.size(), kinds.size());
  for (std::size_t i = 0; i < kinds.size(); ++i) {
    EXPECT_EQ(seq[i].kind, kinds[i]);
    EXPECT_EQ(par[i].kind, kinds[i]);
    EXPECT_EQ(seq[i].metrics.ise, par[i].metrics.ise) << seq[i].controller;
    EXPECT_EQ(seq[i].metrics.ripple_halfpp, par[i].metrics.ripple_halfpp) << seq[i].controller;
  }
}

TEST(SimulationTest, ModelMismatchChangesTheResult) {
  const auto nominal = simulate(scenario("c_manipulator"), ControllerKind::Proposed, fast());
  const auto plus = simulate(scenario("c_mismatch_plus10"), ControllerKind::Proposed, fast());
  EXPECT_NE(nominal.metrics.ise, plus.metrics.ise);
  EXPECT_LT(plus.metrics.ripple_rms, 0.5 * simulate(scenario("c_mismatch_plus10"), ControllerKind::Astrom, fast()).metrics.ripple_rms);
}

TEST(SimulationTest, EveryControllerStaysStableUnderTenPercentMismatch) {
  // (c) with the true K, T and L all +10 % or all -10 %: no controller may diverge. A stable loop
  // driven by a stationary disturbance has the same ripple in the last 30 s as in the 30 s before;
  // an unstable one grows (or saturates and sticks at a limit).
  for (const char* name : {"c_mismatch_plus10", "c_mismatch_minus10"}) {
    for (ControllerKind kind : pdr::control::kAllControllerKinds) {
      const auto early = simulate(scenario(name, {"metrics.steady_from_s=60", "duration_s=90"}), kind, fast());
      const auto late = simulate(scenario(name, {"metrics.steady_from_s=90", "duration_s=120"}), kind, fast());
      ASSERT_FALSE(late.refused) << name << " " << late.controller << ": " << late.refusal;
      EXPECT_TRUE(std::isfinite(late.metrics.ripple_rms)) << name << " " << late.controller;
      EXPECT_LT(late.metrics.ripple_rms, 1.5 * early.metrics.ripple_rms) << name << " " << late.controller;
      EXPECT_LT(late.max_abs_u, 10.0) << name << " " << late.controller << " rides a limit";
    }
  }
}

}  // namespace

namespace {

// `--controller all` runs the controllers on a thread pool, and with tau_s: auto each builds a
// retuner whose FFT plans were made concurrently: that corrupted FFTW's heap (pdr-sim aborted with
// "double free or corruption" on this scenario at 20 Hz, or refused with "FFTW could not plan").
// The pool must give exactly the sequential results.
TEST(SimulationTest, ThreadPoolGivesTheSequentialResultsWithTheRetuner) {
  for (const char* rate : {"20", "8"}) {
    const auto sc = scenario("c_no_common_period", {std::string("sample_rate_hz=") + rate});
    const std::vector<ControllerKind> kinds(std::begin(pdr::control::kAllControllerKinds),
                                            std::end(pdr::control::kAllControllerKinds));
    const std::vector<RunResult> sequential = pdr::sim::simulate_all(sc, kinds, fast(), 1);
    for (int repeat = 0; repeat < 10; ++repeat) {
      const std::vector<RunResult> pooled = pdr::sim::simulate_all(sc, kinds, fast(), 4);
      ASSERT_EQ(pooled.size(), sequential.size());
      for (std::size_t i = 0; i < kinds.size(); ++i) {
        EXPECT_EQ(pooled[i].refused, sequential[i].refused) << rate << " Hz, " << pooled[i].controller << ": " << pooled[i].refusal;
        EXPECT_EQ(pooled[i].refusal, sequential[i].refusal);
        EXPECT_EQ(pooled[i].metrics.ise, sequential[i].metrics.ise) << rate << " Hz, " << pooled[i].controller;
        EXPECT_EQ(pooled[i].events.size(), sequential[i].events.size()) << rate << " Hz, " << pooled[i].controller;
      }
    }
  }
}

TEST(SimulationTest, HoldSamplesStartLikePdrdBumplessly) {
  // pdrd holds the controller on the safe command until its encoder is online, then steps; C's
  // integrator is aligned so that the first command equals the held one (no proportional kick).
  const auto sc = scenario("c_manipulator", {"sample_rate_hz=250", "duration_s=10", "metrics.to_s=10",
                                             "metrics.steady_from_s=5"});
  RunOptions o = fast();
  o.trace = true;
  const RunResult plain = simulate(sc, ControllerKind::Proposed, o);
  o.hold_samples = 20;
  o.hold_u = 0.0;
  const RunResult held = simulate(sc, ControllerKind::Proposed, o);
  ASSERT_TRUE(held.trace && plain.trace);
  for (std::size_t k = 0; k < 20; ++k) EXPECT_EQ(held.trace->u[k], 0.0) << k;
  EXPECT_NEAR(held.trace->u[20], 0.0, 1e-12) << "the first step's command equals the held one";
  EXPECT_GT(held.trace->u[21], 0.0);
  EXPECT_GT(plain.trace->u[0], 4.0) << "without the hold the controller kicks with Kp r at k = 0";
  EXPECT_EQ(held.hold_samples, 20U);
  EXPECT_NE(held.metrics.ise, plain.metrics.ise);
  o.hold_samples = 0;
  EXPECT_EQ(simulate(sc, ControllerKind::Proposed, o).metrics.ise, plain.metrics.ise) << "0 = the default";
}

TEST(SimulationTest, ReferenceProfileOfTheScenarioRampsRLikePdrd) {
  // reference.rate_limit_per_s: r rises from y = 0 by 0.5 Ts per sample, r(k) = min(0.8, 0.5 (k + 1) Ts)
  // (the profile starts from the measured output and steps at once), exactly as pdrd's loop runs it.
  const auto sc = scenario("c_manipulator", {"duration_s=4", "metrics.to_s=4", "metrics.steady_from_s=3",
                                             "reference.rate_limit_per_s=0.5"});
  RunOptions o = fast();
  o.trace = true;
  const RunResult ramp = simulate(sc, ControllerKind::Proposed, o);
  ASSERT_TRUE(ramp.trace);
  const std::vector<double>& r = ramp.trace->r;
  ASSERT_EQ(r.size(), 4000u);
  for (std::size_t k = 0; k < r.size(); ++k)
    ASSERT_NEAR(r[k], std::min(0.8, 0.5 * static_cast<double>(k + 1) * 1e-3), 1e-12) << "k = " << k;
  // r(k) = r(k-1) + v h leaves rounding of ~1e-14 at k = 1599; the next step lands on r* exactly.
  EXPECT_EQ(r[1600], 0.8);
  EXPECT_EQ(r.back(), 0.8);
  // Without the limit r steps to 0.8 at k = 0 (the paper's step), and ISE is larger for it.
  const RunResult step = simulate(scenario("c_manipulator", {"duration_s=4", "metrics.to_s=4", "metrics.steady_from_s=3"}),
                                  ControllerKind::Proposed, o);
  EXPECT_DOUBLE_EQ(step.trace->r[0], 0.8);
  EXPECT_GT(step.metrics.ise, ramp.metrics.ise);
}

TEST(SimulationTest, ImportedPdrdTraceOfTheSameLoopHasThePredictedMetricsAndStart) {
  // A trace in pdrd's format of exactly the loop pdr-sim simulates (cycle i stamped (i + 1) Ts, the
  // first 20 cycles safe, then controlled): import_trace maps each row to its cycle, finds the start
  // and gives the simulation's metrics (to the trace's 6 printed digits).
  const auto sc = scenario("c_manipulator", {"sample_rate_hz=250", "duration_s=20", "metrics.to_s=10",
                                             "metrics.steady_from_s=10"});
  RunOptions o = fast();
  o.trace = true;
  o.hold_samples = 20;
  const RunResult sim = simulate(sc, ControllerKind::Astrom, o);
  char name[] = "/tmp/pdr-trace-import-XXXXXX";
  const int fd = ::mkstemp(name);
  ASSERT_GE(fd, 0);
  ::close(fd);
  {
    std::FILE* f = std::fopen(name, "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(f, "t_s,r,y,u,spool_percent,e,y_3,u_2,tau_s,faults,flags,wake_latency_us,exec_us\n");
    const pdr::sim::Trace& tr = *sim.trace;
    for (std::size_t k = 0; k < tr.size(); ++k) {
      const unsigned flags = k < 20 ? (k == 0 ? 2U : 3U) : 17U;
      std::fprintf(f, "%.6f,%.6g,%.6g,%.6g,%.4f,%.6g,%.6g,%.6g,%.6g,%u,%u,%.1f,%.1f\n", (double(k) + 1) * sc.ts_s(),
                   tr.r[k], tr.y[k], tr.u[k], 10.0 * tr.u[k], tr.e[k], tr.y_3[k], tr.u_2[k], 0.0, 0U, flags, 30.0, 100.0);
    }
    std::fclose(f);
  }
  const RunResult imported = pdr::sim::import_trace(name, ControllerKind::Astrom, sc);
  std::filesystem::remove(name);
  EXPECT_EQ(imported.hold_samples, 20U);
  EXPECT_EQ(imported.hold_u, 0.0);
  EXPECT_EQ(imported.samples, sim.samples);
  EXPECT_EQ(imported.metrics.steady_samples, sim.metrics.steady_samples);
  EXPECT_NEAR(imported.metrics.ise, sim.metrics.ise, 1e-5 * sim.metrics.ise);
  EXPECT_NEAR(imported.metrics.itae, sim.metrics.itae, 1e-5 * sim.metrics.itae);
  EXPECT_NEAR(imported.metrics.ripple_rms, sim.metrics.ripple_rms, 1e-5 * sim.metrics.ripple_rms);
}

}  // namespace

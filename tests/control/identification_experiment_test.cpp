// IdentificationExperiment: its phases, its steady check, its guards and its aborts, against
// values worked out by hand and a first-order plant simulated here.
#include "control/identification_experiment.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"

namespace pdr::control {
namespace {

using Exp = IdentificationExperiment;
constexpr double kTs = 0.004;

Exp::Params step_params() {
  Exp::Params p;
  p.kind = Exp::Kind::Step;
  p.steady_window_s = 1.0;
  p.steady_band = 0.02;
  p.settle_timeout_s = 5.0;
  p.lead_s = 0.5;
  p.duration_s = 2.0;
  p.max_excursion = 5.0;
  p.step_u = 1.5;
  p.u_min = -10.0;
  p.u_max = 10.0;
  return p;
}

double t_of(int k) { return k * kTs; }

TEST(IdentificationExperimentTest, EveryBadParameterIsNamed) {
  const auto refused = [](void (*bad)(Exp::Params&), const char* word) {
    Exp::Params p = step_params();
    bad(p);
    const char* why = Exp::check(p);
    ASSERT_NE(why, nullptr) << word;
    EXPECT_NE(std::strstr(why, word), nullptr) << why;
    EXPECT_THROW(Exp::validate(p), std::invalid_argument);
  };
  EXPECT_EQ(Exp::check(step_params()), nullptr);
  refused([](Exp::Params& p) { p.steady_window_s = 0.0; }, "steady_window_s");
  refused([](Exp::Params& p) { p.steady_band = -1.0; }, "steady_band");
  refused([](Exp::Params& p) { p.settle_timeout_s = 0.5; }, "settle_timeout_s");
  refused([](Exp::Params& p) { p.lead_s = 0.0; }, "lead_s");
  refused([](Exp::Params& p) { p.duration_s = 0.0; }, "duration_s");
  refused([](Exp::Params& p) { p.max_excursion = 0.0; }, "max_excursion");
  refused([](Exp::Params& p) { p.step_u = 0.0; }, "step_u");
  refused([](Exp::Params& p) { p.pulse_s = 2.0; }, "pulse_s");
  refused([](Exp::Params& p) { p.lead_s = NAN; }, "finite");
  refused([](Exp::Params& p) { p.u_min = 20.0; }, "u_min");
  refused([](Exp::Params& p) { p.kind = Exp::Kind::Relay; p.d_low = 0.0; }, "d_high and d_low");
  refused([](Exp::Params& p) { p.kind = Exp::Kind::Relay; p.hysteresis = -0.1; }, "hysteresis");
  refused([](Exp::Params& p) { p.kind = Exp::Kind::Relay; p.hysteresis = 6.0; }, "below max_excursion");
}

// The operating point is the mean of u and y over the window in which y stayed in the band; the
// window restarts at a sample that leaves it.
TEST(IdentificationExperimentTest, SteadyOperatingPointIsTheWindowsMean) {
  Exp e;
  e.start(step_params(), 0.0);
  int k = 0;
  // 0.6 s far off (y = 1.0), then y alternates 0.50/0.51 with u alternating 2.0/2.2.
  for (; t_of(k) < 0.6; ++k) EXPECT_FALSE(e.step(t_of(k), 1.0, 9.0).drives);
  const int window_start = k;
  while (e.phase() == Exp::Phase::Settling) {
    const bool odd = (k - window_start) % 2 == 1;
    e.step(t_of(k), odd ? 0.51 : 0.50, odd ? 2.2 : 2.0);
    ++k;
  }
  ASSERT_EQ(e.phase(), Exp::Phase::Lead);
  // The window's samples: from window_start to k − 1, t(k − 1) − t(window_start) >= 1 s first.
  const int n = k - window_start;
  EXPECT_EQ(n, 251);  // 1.0 s / 4 ms + 1 (t − t_start >= 1 s at the 251st sample)
  const int odd = n / 2, even = n - odd;
  EXPECT_NEAR(e.u0(), (2.0 * even + 2.2 * odd) / n, 1e-12);
  EXPECT_NEAR(e.y0(), (0.50 * even + 0.51 * odd) / n, 1e-12);
}

TEST(IdentificationExperimentTest, DriftingOutputIsNotSteadyAndNothingMoves) {
  Exp e;
  e.start(step_params(), 10.0);
  int k = 0;
  Exp::Output out;
  // y drifts 0.03 per second: never 1 s within a 0.02 band.
  for (; e.running(); ++k) {
    out = e.step(10.0 + t_of(k), 0.03 * t_of(k), 1.0);
    EXPECT_FALSE(out.drives);
    EXPECT_FALSE(out.safe);
  }
  EXPECT_EQ(e.outcome(), Exp::Outcome::NotSteady);
  EXPECT_NEAR(t_of(k - 1), 5.0, kTs);  // at settle_timeout_s
}

// A slow approach inside the band is not steady: y rises 0.015 per second (three quarters of the
// 0.02 band over the 1 s window, more than half of it), alternating ±0.002 around the ramp.
TEST(IdentificationExperimentTest, ASlowApproachWithinTheBandIsNotSteady) {
  Exp e;
  e.start(step_params(), 0.0);
  for (int k = 0; e.running(); ++k) e.step(t_of(k), 0.5 + 0.015 * std::fmod(t_of(k), 1.2) + (k % 2 ? 0.002 : -0.002), 1.0);
  EXPECT_EQ(e.outcome(), Exp::Outcome::NotSteady);
  // The same noise without the ramp is steady at once.
  e.start(step_params(), 0.0);
  for (int k = 0; e.phase() == Exp::Phase::Settling; ++k) e.step(t_of(k), 0.5 + (k % 2 ? 0.002 : -0.002), 1.0);
  EXPECT_EQ(e.phase(), Exp::Phase::Lead);
  EXPECT_NEAR(e.y0(), 0.5, 1e-5);
}

TEST(IdentificationExperimentTest, ExcitationBeyondTheLimitsIsRefusedBeforeAnythingMoves) {
  Exp::Params p = step_params();
  p.u_max = 3.0;  // u0 2 + Δu 1.5 > 3
  Exp e;
  e.start(p, 0.0);
  for (int k = 0; e.running(); ++k) EXPECT_FALSE(e.step(t_of(k), 0.5, 2.0).drives);
  EXPECT_EQ(e.outcome(), Exp::Outcome::OutOfLimits);
  p.kind = Exp::Kind::Relay;  // relay: u0 − d_low below u_min
  p.u_max = 10.0;
  p.u_min = 1.5;
  p.d_low = 1.0;
  e.start(p, 0.0);
  for (int k = 0; e.running(); ++k) e.step(t_of(k), 0.5, 2.0);
  EXPECT_EQ(e.outcome(), Exp::Outcome::OutOfLimits);
}

/// Runs an experiment on y' = (K u(t − L) − y)/T, Euler at kTs, from rest at (u0, K u0) with a
/// controller that holds u0; returns u of every cycle the experiment drove.
struct Record {
  std::vector<double> u, y;
  int settling_cycles = 0;
  bool ended_safe = false;  ///< the Output of the cycle that finished it had safe set
  Exp::Outcome outcome{};
};
Record run_fopdt(Exp& e, double K, double T, double L, double u0, double y_noise_band = 0.0) {
  Record run;
  const int delay = static_cast<int>(std::lround(L / kTs));
  std::vector<double> u_hist(delay + 1, u0);
  double y = K * u0;
  for (int k = 0; e.running() && k < 100000; ++k) {
    const double y_meas = y + (k % 2 ? y_noise_band : 0.0);
    const Exp::Output out = e.step(t_of(k), y_meas, u0);
    if (!e.running()) run.ended_safe = out.safe;
    const double u = out.drives ? out.u : u0;
    if (out.drives) {
      run.u.push_back(u);
      run.y.push_back(y_meas);
    } else if (e.phase() == Exp::Phase::Settling || e.phase() == Exp::Phase::Lead) {
      ++run.settling_cycles;
    }
    u_hist.push_back(u);
    const double u_delayed = u_hist[u_hist.size() - 1 - delay];
    y += kTs * (K * u_delayed - y) / T;
  }
  run.outcome = e.outcome();
  return run;
}

TEST(IdentificationExperimentTest, StepRunsLeadThenStepThenCompletes) {
  Exp e;
  e.start(step_params(), 0.0);
  const Record run = run_fopdt(e, 0.31, 0.87, 0.83, 2.0);
  EXPECT_EQ(run.outcome, Exp::Outcome::Completed);
  EXPECT_EQ(run.settling_cycles, 251);
  // The lead: 0.5 s at u0 (the cycles from its entry until t − start >= 0.5 s), then 2 s of u0 + 1.5.
  int lead = 0, stepped = 0;
  for (double u : run.u) (u == 2.0 ? lead : stepped) += (u == 2.0 || u == 3.5) ? 1 : 0;
  EXPECT_EQ(lead + stepped, static_cast<int>(run.u.size())) << "only u0 and u0 + Δu";
  EXPECT_EQ(lead, 125);
  EXPECT_EQ(stepped, 500);
  for (std::size_t i = 0; i < run.u.size(); ++i)
    if (run.u[i] == 3.5) {
      EXPECT_EQ(i, 125u) << "the step starts right after the lead and stays";
      break;
    }
  EXPECT_FALSE(e.drives());
}

// The controller's rate limit holds for the experiment's commands too: the step becomes a ramp of
// rate_max · Ts per cycle, and the record is what was sent.
TEST(IdentificationExperimentTest, StepIsRateLimitedLikeTheController) {
  Exp::Params p = step_params();
  p.rate_max_per_s = 10.0;  // 0.04 per 4 ms cycle
  Exp e;
  e.start(p, 0.0);
  const Record run = run_fopdt(e, 0.31, 0.87, 0.83, 2.0);
  ASSERT_EQ(run.outcome, Exp::Outcome::Completed);
  ASSERT_EQ(run.u[124], 2.0);
  for (int i = 0; i < 37; ++i) EXPECT_NEAR(run.u[125 + i], 2.0 + 0.04 * (i + 1), 1e-9) << i;
  EXPECT_EQ(run.u[162], 3.5);  // 1.5 / 0.04 = 37.5 cycles
  for (std::size_t i = 1; i < run.u.size(); ++i) EXPECT_LE(std::abs(run.u[i] - run.u[i - 1]), 0.04 + 1e-9);
}

TEST(IdentificationExperimentTest, BumpReturnsToTheOperatingPointAfterThePulse) {
  Exp::Params p = step_params();
  p.pulse_s = 0.4;
  Exp e;
  e.start(p, 0.0);
  const Record run = run_fopdt(e, 1.0, 1.0, 0.2, 0.0);
  ASSERT_EQ(run.outcome, Exp::Outcome::Completed);
  int high = 0;
  for (std::size_t i = 0; i < run.u.size(); ++i) {
    if (run.u[i] == 1.5) ++high;
    else EXPECT_EQ(run.u[i], 0.0);
  }
  EXPECT_EQ(high, 100);  // 0.4 s
  EXPECT_EQ(run.u.back(), 0.0);
}

TEST(IdentificationExperimentTest, RelayCyclesBetweenItsTwoSidesAroundTheOperatingPoint) {
  Exp::Params p = step_params();
  p.kind = Exp::Kind::Relay;
  p.d_high = 1.0;
  p.d_low = 0.6;
  p.hysteresis = 0.01;
  p.duration_s = 20.0;
  Exp e;
  e.start(p, 0.0);
  const Record run = run_fopdt(e, 0.31, 0.87, 0.83, 2.0);
  ASSERT_EQ(run.outcome, Exp::Outcome::Completed);
  std::size_t i = 0;
  for (; i < run.u.size() && run.u[i] == 2.0; ++i) {}
  EXPECT_EQ(i, 125u);  // the lead
  for (; i < run.u.size(); ++i) ASSERT_TRUE(run.u[i] == 3.0 || run.u[i] == 1.4) << i << ": " << run.u[i];
  // A FOPDT with L/T ≈ 1 under this relay: a period of roughly 4 L (Luyben's relations: 3.3 s);
  // 20 s give at least 8 switches.
  EXPECT_GE(e.switches(), 8u);
  double lo = 1e9, hi = -1e9;
  for (double y : run.y) lo = std::min(lo, y), hi = std::max(hi, y);
  EXPECT_LT(lo, 0.62 - 0.01);
  EXPECT_GT(hi, 0.62 + 0.01);
}

TEST(IdentificationExperimentTest, ExcursionAbortsWithTheSafeCommand) {
  Exp::Params p = step_params();
  p.max_excursion = 0.2;  // K Δu = 0.47 would exceed it
  Exp e;
  e.start(p, 0.0);
  const Record run = run_fopdt(e, 0.31, 0.87, 0.83, 2.0);
  EXPECT_EQ(run.outcome, Exp::Outcome::Excursion);
  EXPECT_TRUE(run.ended_safe) << "the cycle that ends it gets the safe command";
  ASSERT_FALSE(run.y.empty());
  for (double y : run.y) EXPECT_LE(std::abs(y - 0.62), 0.2 + 1e-12);
}

TEST(IdentificationExperimentTest, AbortIsSafeOnlyOnceSomethingMoved) {
  Exp e;
  e.start(step_params(), 0.0);
  e.step(0.0, 0.5, 1.0);
  Exp::Output out = e.abort(Exp::Outcome::Operator);
  EXPECT_FALSE(out.safe);  // settling: the controller drove all along
  EXPECT_EQ(e.outcome(), Exp::Outcome::Operator);
  EXPECT_FALSE(e.running());
  e.start(step_params(), 0.0);
  int k = 0;
  while (!e.drives()) e.step(t_of(k++), 0.5, 1.0);
  e.step(t_of(k++), 0.5, 1.0);
  out = e.abort(Exp::Outcome::Operator);
  EXPECT_TRUE(out.safe);
  EXPECT_FALSE(out.drives);
  e.start(step_params(), 0.0);
  k = 0;
  while (!e.drives()) e.step(t_of(k++), 0.5, 1.0);
  out = e.abort(Exp::Outcome::Fault);
  EXPECT_FALSE(out.safe);  // the loop's own safe state gives the command
  EXPECT_EQ(e.outcome(), Exp::Outcome::Fault);
  EXPECT_FALSE(e.abort(Exp::Outcome::Operator).safe);  // nothing running: nothing to abort
  EXPECT_EQ(e.outcome(), Exp::Outcome::Fault);
}

TEST(IdentificationExperimentTest, RemainingTimeCountsDown) {
  Exp e;
  e.start(step_params(), 0.0);
  EXPECT_NEAR(e.remaining_s(), 1.0 + 0.5 + 2.0, 1e-12);
  double last = e.remaining_s();
  int k = 0;
  for (; e.running(); ++k) {
    e.step(t_of(k), 0.5, 1.0);
    if (!e.running()) break;
    EXPECT_LE(e.remaining_s(), last + 1e-12);
    last = e.remaining_s();
  }
  EXPECT_LT(last, 2 * kTs);
}

TEST(IdentificationExperimentTest, StepAllocatesNothing) {
  Exp::Params p = step_params();
  p.kind = Exp::Kind::Relay;
  p.hysteresis = 0.01;
  Exp e;
  test::AllocationCounter count;
  e.start(p, 0.0);
  double s = 0.0;
  for (int k = 0; e.running() && k < 2000; ++k) s += e.step(t_of(k), 0.5 + 0.001 * (k % 3), 1.0).u;
  EXPECT_EQ(count.allocations(), 0u);
  EXPECT_TRUE(std::isfinite(s));
}

}  // namespace
}  // namespace pdr::control

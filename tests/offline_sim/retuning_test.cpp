// Online identification and retuning (issue 3), end to end in the offline simulator: each
// scenario's truth is the disturbance it was built from (config/scenarios/*_auto*.yaml, c_*.yaml).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "config/scenario_loader.hpp"
#include "support/scenario_files.hpp"
#include "offline_sim/simulation.hpp"

namespace {

using pdr::analysis::RetuneEvent;
using pdr::control::ControllerKind;
using pdr::sim::RunOptions;
using pdr::sim::RunResult;
using pdr::sim::simulate;

using pdr::test::scenario;

RunOptions options(bool trace = false) {
  RunOptions o;
  o.certificate = false;
  o.trace = trace;
  return o;
}

std::size_t count(const RunResult& r, RetuneEvent::Action a) {
  std::size_t n = 0;
  for (const RetuneEvent& e : r.events) n += e.action == a ? 1 : 0;
  return n;
}

double relative_error(double f, double truth) { return std::abs(f / truth - 1.0); }

std::string tau_for(double f0_hz, double dead_time_s) { return std::to_string(1.0 / f0_hz - dead_time_s); }

TEST(RetuningTest, ExampleAFindsTheMissingFundamentalAndRejectsAsWellAsByHand) {
  // Lines at 1, 4/3, 8/3 and 4 Hz: f0 = 1/3 Hz is not among them.
  const RunResult autod = simulate(scenario("a_auto"), ControllerKind::Proposed, options());
  const RunResult hand = simulate(scenario("a_auto", {"controller.tau_s=1.0"}), ControllerKind::Proposed, options());
  ASSERT_TRUE(autod.auto_tuned);
  EXPECT_LT(relative_error(autod.f0_hz, 1.0 / 3.0), 5e-4) << "f0 = " << autod.f0_hz;
  EXPECT_LE(autod.metrics.ripple_rms, 1.5 * hand.metrics.ripple_rms);
  ASSERT_TRUE(autod.converged_at_s.has_value());
  EXPECT_NEAR(autod.tau_s, 1.0, 0.01);  // eq. (26), k = 3
  // Issue 3: f0 within 0.05 % within 60 s on (a): the first engagement already has it.
  const RetuneEvent* first = nullptr;
  for (const RetuneEvent& e : autod.events)
    if (!first && e.action == RetuneEvent::Action::Engage) first = &e;
  ASSERT_NE(first, nullptr);
  EXPECT_LE(first->t_s, 60.0);
  EXPECT_LT(relative_error(first->f0_hz, 1.0 / 3.0), 5e-4) << "at " << first->t_s << " s: " << first->f0_hz;
}

TEST(RetuningTest, ExampleCFindsTheGearPeriodInNoiseAndRejectsAsWellAsByHand) {
  const RunResult autod = simulate(scenario("c_auto"), ControllerKind::Proposed, options());
  const RunResult hand = simulate(scenario("c_manipulator", {"duration_s=220", "metrics.steady_from_s=160"}),
                                  ControllerKind::Proposed, options());
  EXPECT_LT(relative_error(autod.f0_hz, 0.23), 5e-4) << "f0 = " << autod.f0_hz;
  EXPECT_LE(autod.metrics.ripple_rms, 1.5 * hand.metrics.ripple_rms);
  ASSERT_TRUE(autod.converged_at_s.has_value());
  // It starts as astrom: nothing before the first confident, confirmed estimate.
  ASSERT_GE(count(autod, RetuneEvent::Action::Engage), 1u);
  for (const RetuneEvent& e : autod.events) {
    if (e.action == RetuneEvent::Action::Engage) break;
    EXPECT_NE(e.action, RetuneEvent::Action::Retune);
  }
}

TEST(RetuningTest, EveryAnalysisIsAnEventWithItsFigures) {
  const RunResult r = simulate(scenario("c_auto"), ControllerKind::Proposed, options());
  // One analysis every 5 s from 25 s on (min_window_s), 220 s simulated.
  EXPECT_GE(r.events.size(), static_cast<std::size_t>((220 - 25) / 5));
  for (const RetuneEvent& e : r.events) {
    EXPECT_GE(e.t_s, 0.0);
    EXPECT_FALSE(e.detail.empty());
    if (e.action == RetuneEvent::Action::Engage || e.action == RetuneEvent::Action::Retune) {
      EXPECT_GT(e.tau_s, 0.0);
      EXPECT_NEAR(e.sigma_s, 0.5 * (0.8342 + e.tau_s), 1e-9);  // eq. (32)
      EXPECT_GE(e.confidence, 0.5);
      EXPECT_GT(e.lines, 0u);
    }
  }
}

TEST(RetuningTest, SpeedChangeIsReidentifiedAndTheSwitchesAreBumpless) {
  const auto sc = scenario("c_speed_change");
  const RunResult r = simulate(sc, ControllerKind::Proposed, options(true));
  EXPECT_LT(relative_error(r.f0_hz, 0.31), 1e-3) << "f0 = " << r.f0_hz;  // a 90 s window here
  const RunResult hand = simulate(scenario("c_speed_change", {"controller.tau_s=" + tau_for(0.31, 0.8342)}),
                                  ControllerKind::Proposed, options());
  EXPECT_LE(r.metrics.ripple_rms, 1.5 * hand.metrics.ripple_rms);
  // Re-identified within two windows (2 × 90 s) of the change at 150 s.
  ASSERT_TRUE(r.converged_at_s.has_value());
  EXPECT_GT(*r.converged_at_s, 150.0);
  EXPECT_LT(*r.converged_at_s, 150.0 + 2.0 * 90.0);
  // The bump: max |Δu| per sample during each switch (fill, 5 T_F pre-roll and 2 s fade) stays
  // within 2x its steady value — the larger of the 20 s before the switch and of 10..30 s after it
  // (engaging the compensation legitimately changes u: u_2 then carries -d).
  const pdr::sim::Trace& t = *r.trace;
  std::size_t switches = 0;
  for (const RetuneEvent& e : r.events) {
    if (e.action != RetuneEvent::Action::Engage && e.action != RetuneEvent::Action::Retune) continue;
    ++switches;
    double before = 0.0, during = 0.0;
    for (std::size_t i = 1; i < t.size(); ++i) {
      const double du = std::abs(t.u[i] - t.u[i - 1]);
      if (t.t_s[i] >= e.t_s - 20.0 && t.t_s[i] < e.t_s) before = std::max(before, du);
      if (t.t_s[i] >= e.t_s + 10.0 && t.t_s[i] < e.t_s + 30.0) before = std::max(before, du);
      if (t.t_s[i] >= e.t_s && t.t_s[i] < e.t_s + 3.5) during = std::max(during, du);
    }
    EXPECT_LE(during, 2.0 * before) << "switch at " << e.t_s << " s";
  }
  EXPECT_GE(switches, 2u);
}

TEST(RetuningTest, RandomDisturbanceAloneNeverSwitchesTheCompensationOn) {
  // Ten simulated minutes of band-limited noise, no periodic line at all.
  const RunResult r = simulate(scenario("c_random_only"), ControllerKind::Proposed, options());
  EXPECT_EQ(count(r, RetuneEvent::Action::Engage), 0u);
  EXPECT_TRUE(std::isnan(r.tau_s));
  EXPECT_FALSE(r.converged_at_s.has_value());
}

TEST(RetuningTest, SingleLineIsItsOwnFundamental) {
  const RunResult r = simulate(scenario("c_auto", {"disturbance.harmonics=[{amplitude: 0.5, frequency_hz: 0.23}]"}),
                               ControllerKind::Proposed, options());
  EXPECT_LT(relative_error(r.f0_hz, 0.23), 1e-3) << "f0 = " << r.f0_hz;
}

TEST(RetuningTest, MissingFundamentalIsFoundFromItsHarmonics) {
  // Only the 2nd and 3rd harmonics of 0.23 Hz: the largest f0 explaining both is 0.23 Hz.
  const RunResult r = simulate(
      scenario("c_auto", {"disturbance.harmonics=[{amplitude: 0.4, frequency_hz: 0.46}, "
                          "{amplitude: 0.4, frequency_hz: 0.69, phase_rad: 1.2}]"}),
      ControllerKind::Proposed, options());
  EXPECT_LT(relative_error(r.f0_hz, 0.23), 5e-4) << "f0 = " << r.f0_hz;
}

TEST(RetuningTest, LinesWithNoCommonPeriodGetTheTauThatMinimizesJ) {
  const auto sc = scenario("c_no_common_period");
  const RunResult r = simulate(sc, ControllerKind::Proposed, options());
  const RunResult astrom = simulate(sc, ControllerKind::Astrom, options());
  ASSERT_TRUE(std::isfinite(r.tau_s)) << "compensation must be on";
  EXPECT_TRUE(std::isnan(r.f0_hz));  // no fundamental: a Fitted τ
  // Brute force J(τ) with the true lines over the buffer (τ <= max_tau_s = 20 s).
  const double l = 0.8342, f1 = 0.3, f2 = 0.3 * std::sqrt(2.0);
  auto j = [&](double tau) {
    return (0.25 * (1.0 - std::cos(2.0 * std::numbers::pi * f1 * (l + tau))) +
            0.16 * (1.0 - std::cos(2.0 * std::numbers::pi * f2 * (l + tau)))) * 2.0 / (0.25 + 0.16);
  };
  double best = std::numeric_limits<double>::infinity();
  for (double tau = 0.001; tau <= 20.0; tau += 1e-4) best = std::min(best, j(tau));
  EXPECT_LT(j(r.tau_s), best + 0.02) << "tau = " << r.tau_s << ", J = " << j(r.tau_s) << ", best " << best;
  EXPECT_LT(r.metrics.ripple_rms, 0.6 * astrom.metrics.ripple_rms);
}

TEST(RetuningTest, TenPercentModelMismatchStillFindsThePeriod) {
  for (const char* name : {"c_mismatch_plus10", "c_mismatch_minus10"}) {
    const std::vector<std::string> common = {"duration_s=220", "metrics.steady_from_s=160"};
    std::vector<std::string> automatic = common;
    automatic.push_back("controller.tau_s=auto");
    const RunResult autod = simulate(scenario(name, automatic), ControllerKind::Proposed, options());
    const RunResult hand = simulate(scenario(name, common), ControllerKind::Proposed, options());
    EXPECT_LT(relative_error(autod.f0_hz, 0.23), 1e-3) << name << ": f0 = " << autod.f0_hz;
    EXPECT_LE(autod.metrics.ripple_rms, 1.5 * hand.metrics.ripple_rms) << name;
  }
}

TEST(RetuningTest, CompensationGoesOffWhenThePeriodicPartStops) {
  const RunResult r = simulate(scenario("c_periodic_off"), ControllerKind::Proposed, options());
  ASSERT_GE(count(r, RetuneEvent::Action::Engage), 1u);
  bool off_after_stop = false;
  for (const RetuneEvent& e : r.events)
    off_after_stop = off_after_stop || (e.action == RetuneEvent::Action::Disengage && e.t_s > 150.0);
  EXPECT_TRUE(off_after_stop);
  EXPECT_TRUE(std::isnan(r.tau_s)) << "compensation still on at the end, tau " << r.tau_s;
}

// pdr-sim with one controller and tau_s: auto: the certificate sweep runs on its own thread, on a
// copy of the controller, while the sample loop runs the retuner and retunes the original (the
// threaded path that the TSan stage checks). The run must not notice the sweep, and the sweep must
// give what it gives alone.
TEST(RetuningTest, CertificateThreadNextToTheRetunerChangesNothing) {
  const auto sc = scenario("a_auto", {"duration_s=80", "metrics.steady_from_s=60"});
  RunOptions parallel = options();
  parallel.certificate = true;
  ASSERT_TRUE(parallel.certificate_in_parallel);
  RunOptions sequential = parallel;
  sequential.certificate_in_parallel = false;
  const RunResult with = simulate(sc, ControllerKind::Proposed, parallel);
  const RunResult alone = simulate(sc, ControllerKind::Proposed, options());
  const RunResult inline_sweep = simulate(sc, ControllerKind::Proposed, sequential);
  ASSERT_TRUE(with.has_certificate);
  ASSERT_GE(count(with, RetuneEvent::Action::Engage), 1u) << "the retuner must act while the sweep runs";
  EXPECT_EQ(with.metrics.ise, alone.metrics.ise);
  EXPECT_EQ(with.events.size(), alone.events.size());
  EXPECT_EQ(with.tau_s, alone.tau_s);
  EXPECT_EQ(with.certificate.max_abs_h, inline_sweep.certificate.max_abs_h);
  EXPECT_EQ(with.certificate.admissible_delta, inline_sweep.certificate.admissible_delta);
}

}  // namespace

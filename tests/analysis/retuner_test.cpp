// Retuner driven at the controller's rate (1 kHz, decimation 40 → 25 Hz analysis) with a synthetic
// observer error e of known truth: a gear-like disturbance (harmonics 1..4 of f0, falling
// amplitudes), band-limited AR(1) noise (0.3 Hz corner, σ 0.3) and white measurement noise. The
// expectations follow from the truth (f0, eq. (26)) and from the decision rules of retuner.hpp.
#include "analysis/retuner.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "analysis/synthetic.hpp"

namespace pdr::analysis {
namespace {

using Action = RetuneEvent::Action;
using Tuning = Retuner::Tuning;
using test::kTwoPi;

constexpr double kTs = 1e-3;
constexpr double kL = 0.8342;  // example (c)
constexpr double kInf = std::numeric_limits<double>::infinity();

Retuner::Params retuner_params() {
  Retuner::Params p;
  p.decimation = 40;
  return p;
}

/// The design the retuner serves: example (c) at 1 kHz, proposed, an e history for τ <= 10 s.
control::Design design() {
  control::Design d;
  d.kind = control::ControllerKind::Proposed;
  d.ts_s = kTs;
  d.model = {control::ModelSpec::Kind::Fopdt, 0.3103, 0.8681, kL};
  d.tau_s = std::numeric_limits<double>::quiet_NaN();
  d.max_tau_s = 10.0;
  return d;
}

Retuner make(const Retuner::Params& p = retuner_params()) { return Retuner(p, design()); }

/// What e contains, and when.
struct Scenario {
  std::uint64_t seed = 1;
  bool periodic = true;
  double f0_hz = 0.23;
  double f0_after_hz = 0.23;       ///< speed after t_change_s (phase-continuous)
  double t_change_s = kInf;
  double periodic_off_s = kInf;    ///< the periodic part vanishes here
  double saturated_from_s = kInf;  ///< push(…, saturated = true) on [from, to)
  double saturated_to_s = kInf;
  double ar_sd = 0.3;
  double ar_bandwidth_hz = 0.3;
  double white_sd = 0.05;
};

struct Outcome {
  std::vector<std::pair<double, Tuning>> switches;  ///< what poll() returned, and when
};

Outcome simulate(Retuner& r, const Scenario& s, double t_end_s) {
  const double amplitudes[4] = {1.0, 0.5, 0.3, 0.2};
  double theta[4];
  std::mt19937_64 rng(s.seed ^ 0x9e3779b97f4a7c15ULL);
  std::uniform_real_distribution<double> phase(0.0, kTwoPi);
  for (double& th : theta) th = phase(rng);
  test::Noise ar(s.seed, s.ar_sd, 1.0 / kTs, s.ar_bandwidth_hz), white(s.seed + 1, s.white_sd, 1.0 / kTs);
  Outcome out;
  const auto n = static_cast<long>(std::llround(t_end_s / kTs));
  for (long k = 1; k <= n; ++k) {
    const double t = static_cast<double>(k) * kTs;
    const double f0 = t < s.t_change_s ? s.f0_hz : s.f0_after_hz;
    double e = ar.next() + white.next();
    for (int h = 0; h < 4; ++h) {
      theta[h] = std::fmod(theta[h] + kTwoPi * (h + 1) * f0 * kTs, kTwoPi);
      if (s.periodic && t < s.periodic_off_s) e += amplitudes[h] * std::sin(theta[h]);
    }
    r.push(e, t >= s.saturated_from_s && t < s.saturated_to_s);
    if (auto tuning = r.poll(t)) out.switches.emplace_back(t, *tuning);
  }
  return out;
}

bool is_decision(Action a) { return a == Action::Engage || a == Action::Retune || a == Action::Disengage; }
/// One per analysis: Freeze comes from push(), Discard precedes the analysis's own event.
bool is_analysis_event(Action a) { return a != Action::Freeze && a != Action::Discard; }

std::vector<RetuneEvent> of_action(const Retuner& r, Action a) {
  std::vector<RetuneEvent> v;
  for (const RetuneEvent& e : r.events())
    if (e.action == a) v.push_back(e);
  return v;
}

std::string trace(const Retuner& r) {
  std::string s;
  for (const RetuneEvent& e : r.events())
    s += "\n  t " + std::to_string(e.t_s) + " " + std::string(to_string(e.action)) + " f0 " + std::to_string(e.f0_hz) +
         " sd " + std::to_string(e.f0_sd_hz) + " tau " + std::to_string(e.tau_s) + " conf " +
         std::to_string(e.confidence) + ": " + e.detail;
  return s;
}

/// Eq. (26) for the true f0: the smallest k with τ = k/f0 - L > 0.
double true_tau(double f0_hz) { return (std::floor(kL * f0_hz) + 1.0) / f0_hz - kL; }

// Compensation stays off (and poll() returns nothing) until a confident estimate is confirmed by the
// next analysis (the same period within 3 σ, retuner.hpp); then one Engage carries f0 and τ of
// eq. (26) for the true 0.23 Hz (τ = 3.5136 s), σ = (L + τ)/2 and Q.
TEST(RetunerTest, EngagesOnlyOnAConfirmedConfidentEstimateWithTheTruePeriod) {
  const std::uint64_t seed = 7;
  Retuner r = make();
  EXPECT_FALSE(r.active().compensation);
  const Outcome out = simulate(r, Scenario{.seed = seed}, 120.0);
  const auto engages = of_action(r, Action::Engage);
  ASSERT_EQ(engages.size(), 1u) << test::seed_note(seed) << trace(r);
  const RetuneEvent& engage = engages.front();
  const double min_conf = r.params().min_confidence;
  std::vector<RetuneEvent> before;  // the analyses before the Engage
  for (const RetuneEvent& e : r.events()) {
    if (e.t_s >= engage.t_s) break;
    EXPECT_TRUE(e.action == Action::Collect || e.action == Action::Hold || e.action == Action::Discard)
        << "before Engage at t " << e.t_s << ": " << to_string(e.action);
    EXPECT_GE(e.t_s, r.params().min_window_s) << "an analysis before min_window_s";
    if (is_analysis_event(e.action)) before.push_back(e);
  }
  // A confident analysis followed by a confident one within 3 σ is a confirmation: the Engage must
  // come at the first such pair, and the one just before it must be its candidate.
  for (std::size_t i = 0; i + 1 < before.size(); ++i) {
    const bool pair = before[i].confidence >= min_conf && before[i + 1].confidence >= min_conf &&
                      std::abs(before[i].f0_hz - before[i + 1].f0_hz) <=
                          3.0 * std::hypot(before[i].f0_sd_hz, before[i + 1].f0_sd_hz);
    EXPECT_FALSE(pair) << "confirmed at t " << before[i + 1].t_s << " without an Engage" << trace(r);
  }
  ASSERT_FALSE(before.empty()) << trace(r);
  EXPECT_GE(before.back().confidence, min_conf) << "Engage without a candidate" << trace(r);
  EXPECT_LE(std::abs(before.back().f0_hz - engage.f0_hz), 3.0 * std::hypot(before.back().f0_sd_hz, engage.f0_sd_hz))
      << trace(r);
  ASSERT_EQ(out.switches.size(), 1u) << trace(r);
  EXPECT_NEAR(out.switches[0].first, engage.t_s, 1e-9);
  const Tuning& t = out.switches[0].second;
  EXPECT_TRUE(t.compensation);
  EXPECT_NEAR(engage.f0_hz, 0.23, 3.0 * engage.f0_sd_hz) << test::seed_note(seed) << trace(r);
  EXPECT_LT(std::abs(engage.f0_hz - 0.23) / 0.23, 3e-3) << test::seed_note(seed) << trace(r);
  EXPECT_DOUBLE_EQ(t.tau_s, engage.tau_s);
  EXPECT_NEAR(t.tau_s, 1.0 / engage.f0_hz - kL, 1e-9);
  EXPECT_NEAR(t.tau_s, true_tau(0.23), 3.0 * engage.f0_sd_hz / (0.23 * 0.23)) << test::seed_note(seed);
  EXPECT_NEAR(t.sigma_s, 0.5 * (kL + t.tau_s), 1e-12);
  EXPECT_EQ(t.q_a, r.q_a());
  EXPECT_EQ(t.q_b, r.q_b());
  EXPECT_GE(engage.confidence, r.params().min_confidence);
  ASSERT_TRUE(r.converged_at_s().has_value());
  EXPECT_NEAR(*r.converged_at_s(), engage.t_s, 1e-9);
  EXPECT_TRUE(r.active().compensation);
}

// Ten minutes of the same period in noise: one Engage and then only Holds — noise must neither move
// τ nor switch the compensation off. Eight seeds: a decision rule that misfires in a few per cent
// of runs must show here (its rate, measured over 60 seeds, is in the analysis report).
// With the period unchanged for 10 minutes the compensation engages once, never disengages, and
// any Retune is a refinement of an early engagement: it moves f0 towards the truth, and the τ in
// force at the end is within 3 of its estimate's σ of the true τ. Eight seeds.
TEST(RetunerTest, RetunesOnlyTowardTheTruthWhileThePeriodIsUnchanged) {
  for (std::uint64_t seed = 11; seed <= 18; ++seed) {
    Retuner r = make();
    (void)simulate(r, Scenario{.seed = seed}, 600.0);
    EXPECT_EQ(of_action(r, Action::Engage).size(), 1u) << test::seed_note(seed) << trace(r);
    EXPECT_TRUE(of_action(r, Action::Disengage).empty()) << test::seed_note(seed) << trace(r);
    EXPECT_TRUE(r.active().compensation);
    ASSERT_FALSE(of_action(r, Action::Engage).empty()) << test::seed_note(seed);
    RetuneEvent last = of_action(r, Action::Engage).front();
    for (const RetuneEvent& e : of_action(r, Action::Retune)) {
      EXPECT_LT(std::abs(e.f0_hz - 0.23), std::abs(last.f0_hz - 0.23))
          << "a Retune away from 0.23 Hz at t " << e.t_s << "; " << test::seed_note(seed) << trace(r);
      last = e;
    }
    EXPECT_EQ(r.active().tau_s, last.tau_s) << test::seed_note(seed);
    EXPECT_NEAR(r.active().tau_s, true_tau(0.23), 3.0 * last.f0_sd_hz / (0.23 * 0.23)) << test::seed_note(seed);
  }
}

// The gear speeds up from 0.23 to 0.31 Hz at t = 240 s. The newest half of the window shows it
// first; a Retune (the compensation staying on) to τ = 1/0.31 - L = 2.3916 s must follow within
// two windows (180 s). The first Retune may come from a window that still straddles the change and
// a later one refine it (allowed by the rules); each must move towards 0.31 Hz, and the τ in force
// at the end must meet the residual target at the new disturbance's highest harmonic (h = 4):
// 2π h k |Δf0|/f0 < residual_target, i.e. |Δf0| < 6.2e-4 Hz. Six seeds.
TEST(RetunerTest, RetunesToANewPeriodWithinTwoWindows) {
  const double t_change = 240.0;
  for (std::uint64_t seed = 21; seed <= 26; ++seed) {
    Retuner r = make();
    const Outcome out =
        simulate(r, Scenario{.seed = seed, .f0_after_hz = 0.31, .t_change_s = t_change}, t_change + 200.0);
    EXPECT_TRUE(of_action(r, Action::Disengage).empty()) << test::seed_note(seed) << trace(r);
    const auto retunes = of_action(r, Action::Retune);
    ASSERT_FALSE(retunes.empty()) << test::seed_note(seed) << trace(r);
    EXPECT_GT(retunes.front().t_s, t_change) << trace(r);
    EXPECT_LE(retunes.front().t_s, t_change + 2.0 * r.params().window_s) << test::seed_note(seed) << trace(r);
    double previous = std::abs(of_action(r, Action::Engage).front().f0_hz - 0.31);
    for (const RetuneEvent& e : retunes) {
      EXPECT_LT(std::abs(e.f0_hz - 0.31), previous) << "a Retune away from 0.31 Hz at t " << e.t_s << "; "
                                                    << test::seed_note(seed) << trace(r);
      previous = std::abs(e.f0_hz - 0.31);
    }
    const RetuneEvent& last = retunes.back();
    const double df_max = r.params().estimator.residual_target * 0.31 / (kTwoPi * 4.0);
    EXPECT_NEAR(last.f0_hz, 0.31, df_max) << test::seed_note(seed) << trace(r);
    EXPECT_NEAR(last.tau_s, 1.0 / last.f0_hz - kL, 1e-9) << "eq. (26), k = 1";
    EXPECT_TRUE(r.active().compensation);
    EXPECT_DOUBLE_EQ(r.active().tau_s, last.tau_s);
    EXPECT_NEAR(r.active().sigma_s, 0.5 * (kL + r.active().tau_s), 1e-12);
    ASSERT_FALSE(out.switches.empty());
    EXPECT_DOUBLE_EQ(out.switches.back().second.tau_s, r.active().tau_s);
    EXPECT_GT(r.converged_at_s().value_or(0.0), t_change);
  }
}

// A saturation while engaged: a Freeze event at its first sample, then no decision until settle_s
// after it ends (the data of the saturation and the settling are discarded, so the window has to
// refill: the analyses in between only collect). The tuning stays as it was.
TEST(RetunerTest, SaturationFreezesDecisionsUntilSettled) {
  const std::uint64_t seed = 31;
  const double from = 150.0, to = 153.0;
  Retuner r = make();
  const Outcome out =
      simulate(r, Scenario{.seed = seed, .saturated_from_s = from, .saturated_to_s = to}, 260.0);
  const auto freezes = of_action(r, Action::Freeze);
  ASSERT_EQ(freezes.size(), 1u) << test::seed_note(seed) << trace(r);
  EXPECT_NEAR(freezes[0].t_s, from, 2.0 * kTs);
  ASSERT_EQ(of_action(r, Action::Engage).size(), 1u) << trace(r);
  const Tuning before = r.active();
  const double settled = to + r.params().settle_s;
  for (const RetuneEvent& e : r.events()) {
    if (e.t_s < from) continue;
    EXPECT_FALSE(is_decision(e.action)) << "decision at t " << e.t_s << " after the saturation; " << trace(r);
    if (e.t_s <= settled && is_analysis_event(e.action)) {
      EXPECT_EQ(e.action, Action::Collect) << "analysis at t " << e.t_s << " during the freeze";
    }
    if (e.t_s > settled + r.params().min_window_s + r.params().update_period_s && is_analysis_event(e.action)) {
      EXPECT_EQ(e.action, Action::Hold) << "t " << e.t_s << ": the window should have refilled";
    }
  }
  EXPECT_EQ(out.switches.size(), 1u);
  EXPECT_TRUE(r.active().compensation);
  EXPECT_EQ(r.active().tau_s, before.tau_s);
}

// The periodic part stops at t = 200 s (the noise goes on). With confirmations = 3, the compensation
// is switched off at the third consecutive analysis that finds no periodic part, and not before.
TEST(RetunerTest, DisengagesAfterConfirmationsWhenThePeriodicPartVanishes) {
  const std::uint64_t seed = 41;
  const double t_off = 200.0;
  auto p = retuner_params();
  p.confirmations = 3;
  Retuner r = make(p);
  const Outcome out = simulate(r, Scenario{.seed = seed, .periodic_off_s = t_off}, 330.0);
  const auto disengages = of_action(r, Action::Disengage);
  ASSERT_EQ(disengages.size(), 1u) << test::seed_note(seed) << trace(r);
  const double t_dis = disengages[0].t_s;
  EXPECT_GT(t_dis, t_off);
  EXPECT_LE(t_dis, t_off + p.window_s + p.confirmations * p.update_period_s) << trace(r);
  // The analyses just before: confirmations - 1 Holds that already saw no periodic part.
  std::vector<RetuneEvent> analyses;
  for (const RetuneEvent& e : r.events())
    if (is_analysis_event(e.action) && e.t_s < t_dis) analyses.push_back(e);
  ASSERT_GE(analyses.size(), static_cast<std::size_t>(p.confirmations)) << trace(r);
  for (int i = 1; i < p.confirmations; ++i) {
    const RetuneEvent& e = analyses[analyses.size() - static_cast<std::size_t>(i)];
    EXPECT_EQ(e.action, Action::Hold) << "t " << e.t_s;
    EXPECT_NE(e.detail.find("gone"), std::string::npos) << "t " << e.t_s << ": " << e.detail;
  }
  const RetuneEvent& before_that = analyses[analyses.size() - static_cast<std::size_t>(p.confirmations)];
  EXPECT_EQ(before_that.detail.find("gone"), std::string::npos)
      << "more than `confirmations` None analyses before Disengage at t " << before_that.t_s << trace(r);
  ASSERT_EQ(out.switches.size(), 2u) << trace(r);
  EXPECT_FALSE(out.switches.back().second.compensation);
  EXPECT_NEAR(out.switches.back().first, t_dis, 1e-9);
  EXPECT_FALSE(r.active().compensation);
  EXPECT_FALSE(r.converged_at_s().has_value());
}

// Random input only (no periodic part) for 10 simulated minutes, white and band-limited: the
// retuner must never switch the compensation on.
TEST(RetunerTest, NeverEngagesOnRandomInput) {
  struct Noise {
    double ar_sd, white_sd;
  };
  for (const Noise n : {Noise{1.0, 0.05}, Noise{0.0, 1.0}}) {
    for (std::uint64_t seed : {51u, 52u}) {
      Retuner r = make();
      const Outcome out = simulate(
          r, Scenario{.seed = seed, .periodic = false, .ar_sd = n.ar_sd, .white_sd = n.white_sd}, 600.0);
      EXPECT_TRUE(out.switches.empty()) << test::seed_note(seed) << (n.ar_sd > 0 ? ", AR(1)" : ", white") << trace(r);
      EXPECT_TRUE(of_action(r, Action::Engage).empty()) << test::seed_note(seed);
      EXPECT_FALSE(r.active().compensation);
      for (const RetuneEvent& e : r.events()) EXPECT_FALSE(is_decision(e.action)) << "t " << e.t_s;
    }
  }
}

// Every analysis is an event: the first at min_window_s, then one every update_period_s, exactly one
// non-Freeze, non-Discard event each (a Discard is followed by its analysis's own event), and the
// decision events carry the estimate.
TEST(RetunerTest, EveryAnalysisProducesAnEvent) {
  const std::uint64_t seed = 61;
  Retuner r = make();
  const double t_end = 402.5;
  (void)simulate(r,
                 Scenario{.seed = seed, .f0_after_hz = 0.31, .t_change_s = 200.0, .saturated_from_s = 330.0,
                          .saturated_to_s = 331.0},
                 t_end);
  const auto& p = r.params();
  const auto expected = static_cast<std::size_t>(std::floor((t_end - p.min_window_s) / p.update_period_s)) + 1;
  std::vector<const RetuneEvent*> analyses;
  const auto& events = r.events();
  for (std::size_t i = 0; i < events.size(); ++i) {
    if (is_analysis_event(events[i].action)) analyses.push_back(&events[i]);
    if (events[i].action == Action::Discard) {
      ASSERT_LT(i + 1, events.size());
      EXPECT_TRUE(is_analysis_event(events[i + 1].action)) << "t " << events[i].t_s;
      EXPECT_NEAR(events[i + 1].t_s, events[i].t_s, 1e-9);
    }
  }
  ASSERT_EQ(analyses.size(), expected) << test::seed_note(seed) << trace(r);
  for (std::size_t i = 0; i < analyses.size(); ++i) {
    EXPECT_NEAR(analyses[i]->t_s, p.min_window_s + static_cast<double>(i) * p.update_period_s, 2.0 * kTs * static_cast<double>(i + 1))
        << "analysis " << i;
    if (analyses[i]->action == Action::Engage || analyses[i]->action == Action::Retune) {
      EXPECT_GT(analyses[i]->f0_hz, 0.0);
      EXPECT_GT(analyses[i]->tau_s, 0.0);
      EXPECT_NEAR(analyses[i]->sigma_s, 0.5 * (kL + analyses[i]->tau_s), 1e-12);
      EXPECT_GT(analyses[i]->lines, 0u);
    }
  }
}

TEST(RetunerTest, RejectsInvalidParams) {
  auto bad = [](auto mutate) {
    auto p = retuner_params();
    mutate(p);
    return p;
  };
  using P = Retuner::Params;
  control::Design no_ts = design();
  no_ts.ts_s = 0.0;
  EXPECT_THROW(Retuner(retuner_params(), no_ts), std::invalid_argument);
  EXPECT_THROW(make(bad([](P& p) { p.decimation = -1; })), std::invalid_argument);
  EXPECT_THROW(make(bad([](P& p) { p.min_window_s = 100.0; })), std::invalid_argument);
  EXPECT_THROW(make(bad([](P& p) { p.min_window_s = 10.0; })), std::invalid_argument);  // < segment_s
  EXPECT_THROW(make(bad([](P& p) { p.update_period_s = 0.0; })), std::invalid_argument);
  EXPECT_THROW(make(bad([](P& p) { p.settle_s = -1.0; })), std::invalid_argument);
  EXPECT_THROW(make(bad([](P& p) { p.confirmations = 0; })), std::invalid_argument);
  EXPECT_NO_THROW(make());
}

}  // namespace
}  // namespace pdr::analysis

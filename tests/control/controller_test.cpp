// Closed-loop tests of the assembled Controller against the paper's transfer functions.
//
// The plant is the exact ZOH image of the nominal model (P = Pm e^{-Ls}), so the loop's
// sampled frequency response must equal eq. (6) (set-point) and the corrected eq. (7)
// (disturbance at the plant input) up to the discretization's own error. The expectations
// below are written out from the paper's continuous formulas, not from the library.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <complex>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "control/controller.hpp"
#include "control/plant_model.hpp"
#include "support/alloc_counter.hpp"
#include "support/paper_examples.hpp"

namespace pdr::control {
namespace {

using cd = std::complex<double>;
constexpr double kPi = std::numbers::pi;
constexpr double kTs = 1e-3;

using test::example_a;
using test::example_c;

// The paper's continuous blocks, written out here.
struct Paper {
  Design d;
  cd pm(cd s) const {
    return d.model.kind == ModelSpec::Kind::Ipdt ? d.model.gain / (d.model.time_constant_s * s)
                                                 : d.model.gain / (d.model.time_constant_s * s + 1.0);
  }
  cd c(cd s) const { return 1.0 / (pm(s) * d.lambda_s * s); }                            // (9)
  cd m(cd s) const {                                                                     // (16)
    return 1.0 / (pm(s) * (1.0 + d.beta_s * s - std::exp(-d.model.dead_time_s * s)) * (d.phi_s * s + 1.0));
  }
  cd q(cd s) const {                                                                     // (29)
    const double sigma = 0.5 * (d.model.dead_time_s + d.tau_s);
    const cd e = std::exp(-sigma * s);
    return d.q_a * (1.0 - e) / (1.0 + d.q_b * e) + d.q_a * (1.0 + e) / (1.0 - d.q_b * e);
  }
  cd f(cd s) const { return 1.0 / (d.lowpass_time_constant_s * s + 1.0); }
  cd delay(double t, cd s) const { return std::exp(-t * s); }
  cd y_over_r(double w) const {                                                          // (6)
    const cd s(0.0, w);
    return pm(s) * c(s) * delay(d.model.dead_time_s, s) / (pm(s) * c(s) + 1.0);
  }
  cd y_over_d_astrom(double w) const {                                                   // (2)
    const cd s(0.0, w);
    const cd p0 = pm(s) * delay(d.model.dead_time_s, s);
    return p0 / (pm(s) * m(s) * delay(d.model.dead_time_s, s) + 1.0);
  }
  cd y_over_d(double w) const {                                                          // (7), corrected
    const cd s(0.0, w);
    const cd e = delay(d.tau_s + d.model.dead_time_s, s);
    const cd factor = (1.0 - q(s) * f(s) * e + c(s) * pm(s) * (1.0 - e)) / (pm(s) * c(s) + 1.0);
    return factor * y_over_d_astrom(w);
  }
};

// Drives the closed loop with r = A cos(ωt) (to_reference) or d = A cos(ωt) at the plant input,
// lets it settle, and returns the complex gain to y from a single-bin DFT over `window_s`
// (a whole number of periods and of samples, so there is no leakage).
cd measure(const Design& d, double w, bool to_reference, double settle_s, double window_s) {
  Controller c(d);
  PlantModel plant(PlantModel::zoh(d.model.rational(), d.model.dead_time_s, d.ts_s));
  const double amplitude = 0.1;
  const auto settle = static_cast<long>(std::llround(settle_s / d.ts_s));
  const auto window = static_cast<long>(std::llround(window_s / d.ts_s));
  cd acc = 0.0;
  for (long k = 0; k < settle + window; ++k) {
    const double t = static_cast<double>(k) * d.ts_s;
    const double x = amplitude * std::cos(w * t);
    const double y = plant.output();
    const auto& s = c.step(to_reference ? x : 0.0, y);
    plant.update(s.u + (to_reference ? 0.0 : x));
    if (k >= settle) acc += y * std::polar(1.0, -w * t);
  }
  return acc * (2.0 / static_cast<double>(window) / amplitude);
}

// The sampled loop differs from the continuous formulas by the sampling itself: the ZOH's
// half-sample lag e^{-jωTs/2} (relative error ωTs/2) in the set-point path, and in the
// disturbance path also the hold on d and the M loop's sensitivity (|S| <= 2 at low frequency),
// up to ≈ 1.9 ωTs seen. These bounds are the sampling's own; the exact check against the realized
// blocks (below) is 1e-6.
double set_point_tolerance(double w) { return 0.6 * w * kTs; }
double disturbance_tolerance(double w) { return 2.5 * w * kTs; }

// The same loop computed from the realized blocks' discrete responses (no cancellation assumed):
//   e = -P0 d/(1 + P0 M),  W = (C D_τ + Inv Q D_τ2) e/(1 + C Pm),  y = P0 (W + M e + d).
cd realized_y_over_d(const Controller& c, double w) {
  const cd p0 = c.delayed_model_response(w), m = c.m_response(w);
  const bool compensates = c.design().kind != ControllerKind::Astrom;
  const cd forward = !compensates ? cd(0.0) : (c.c_response(w) * c.tau_response(w) +
                      c.inverse_response(w) * c.q_response(w) * c.u2_tap_response(w)) /
                     (1.0 + c.c_response(w) * c.model_response(w));
  return p0 - p0 * p0 * (forward + m) / (1.0 + p0 * m);
}
cd realized_y_over_r(const Controller& c, double w) {
  return c.delayed_model_response(w) * c.c_response(w) / (1.0 + c.c_response(w) * c.model_response(w));
}

// Frequencies for (a): harmonics of L + τ = 9 s that carry the disturbance (1/3, 1, 4/3, 8/3, 4 Hz),
// inter-harmonics (2k+1)/18 Hz where the additional delay alone would double it, and others.
// Every one is m/18 Hz, so an 18 s window holds whole periods.
const std::vector<double> kFrequenciesA = {1.0 / 18, 1.0 / 6, 1.0 / 3, 0.5, 1.0, 4.0 / 3, 1.5,
                                           2.0, 2.5, 8.0 / 3, 3.5, 4.0};

TEST(ControllerTest, SetPointResponseMatchesEquation6) {
  for (ControllerKind kind : {ControllerKind::Astrom, ControllerKind::Proposed}) {
    const Design d = example_a(kind);
    const Paper paper{d};
    for (double f : kFrequenciesA) {
      const double w = 2.0 * kPi * f;
      const cd measured = measure(d, w, true, 40.0, 18.0);
      const cd expected = paper.y_over_r(w);
      EXPECT_LE(std::abs(measured - expected), set_point_tolerance(w) * std::abs(expected) + 1e-6)
          << to_string(kind) << " at " << f << " Hz: measured " << measured << ", eq. (6) " << expected;
    }
  }
}

TEST(ControllerTest, DisturbanceResponseMatchesCorrectedEquation7) {
  const Design d = example_a(ControllerKind::Proposed);
  const Paper paper{d};
  for (double f : kFrequenciesA) {
    const double w = 2.0 * kPi * f;
    // The comb's memory decays by b² = 1/4 every 2σ = 9 s: 90 s leaves < 1e-6 of the start.
    const cd measured = measure(d, w, false, 90.0, 36.0);
    const cd expected = paper.y_over_d(w);
    const double scale = std::abs(paper.y_over_d_astrom(w));
    EXPECT_LE(std::abs(measured - expected), disturbance_tolerance(w) * scale + 1e-6)
        << "at " << f << " Hz: measured " << measured << ", eq. (7) " << expected << ", astrom scale " << scale;
  }
}

TEST(ControllerTest, AstromDisturbanceResponseMatchesEquation2) {
  const Design d = example_a(ControllerKind::Astrom);
  const Paper paper{d};
  for (double f : kFrequenciesA) {
    const double w = 2.0 * kPi * f;
    const cd measured = measure(d, w, false, 60.0, 18.0);
    const cd expected = paper.y_over_d_astrom(w);
    EXPECT_LE(std::abs(measured - expected), disturbance_tolerance(w) * std::abs(expected) + 1e-6)
        << "at " << f << " Hz: measured " << measured << ", expected " << expected;
  }
}

TEST(ControllerTest, LoopEqualsTheCompositionOfTheRealizedBlocks) {
  // Exact to the measurement's precision: every arrow of the diagram is wired as drawn.
  for (ControllerKind kind : {ControllerKind::Astrom, ControllerKind::Proposed, ControllerKind::ProposedLag}) {
    for (const Design& d : {example_a(kind), example_c(kind)}) {
      const Controller c(d);
      for (double f : {1.0 / 18, 0.5, 1.0, 4.0 / 3, 2.5}) {
        const double w = 2.0 * kPi * f;
        const cd yd = measure(d, w, false, 90.0, 36.0);
        const cd yr = measure(d, w, true, 40.0, 36.0);
        EXPECT_LE(std::abs(yd - realized_y_over_d(c, w)), 2e-4 * std::abs(c.delayed_model_response(w)))
            << to_string(kind) << " Y/D at " << f << " Hz: " << yd << " vs " << realized_y_over_d(c, w);
        EXPECT_LE(std::abs(yr - realized_y_over_r(c, w)), 2e-4 * std::abs(realized_y_over_r(c, w)) + 1e-7)
            << to_string(kind) << " Y/R at " << f << " Hz";
      }
    }
  }
}

TEST(ControllerTest, ProposedRejectsHarmonicsAndBoundsInterHarmonics) {
  // At the harmonics of 1/(L+τ) the residual is (1 - Q F)/(1 + C Pm) of Åström's response; at the
  // inter-harmonics Q limits the amplification (docs/derivation.md: at most ≈ 2× at the low ones).
  const Design d = example_a(ControllerKind::Proposed);
  const Paper paper{d};
  for (double f : {1.0 / 3, 1.0, 4.0 / 3, 8.0 / 3}) {
    const double w = 2.0 * kPi * f;
    const double ratio = std::abs(measure(d, w, false, 90.0, 36.0)) / std::abs(paper.y_over_d_astrom(w));
    EXPECT_LT(ratio, 0.12) << "harmonic " << f << " Hz";
  }
  for (double f : {1.0 / 18, 0.5, 1.5, 2.5}) {
    const double w = 2.0 * kPi * f;
    const double ratio = std::abs(measure(d, w, false, 90.0, 36.0)) / std::abs(paper.y_over_d_astrom(w));
    EXPECT_LT(ratio, 2.0) << "inter-harmonic " << f << " Hz";
  }
}

TEST(ControllerTest, FractionalDelaysOfExampleCRejectTheGearHarmonics) {
  // (c): L = 834.2 samples, τ = 3513.6, 2σ = 4347.8 — every delay is fractional. At the harmonics of
  // f0 = 0.23 Hz the measured response must follow eq. (7) too. Windows of 100 periods (434.78 s)
  // are not whole samples: the leakage of a 1-sample misfit is < 1e-5 relative.
  const Design d = example_c(ControllerKind::Proposed);
  const Paper paper{d};
  for (double f : {0.23, 0.46, 0.69}) {
    const double w = 2.0 * kPi * f;
    const cd measured = measure(d, w, false, 60.0, 100.0 / f);
    const cd expected = paper.y_over_d(w);
    const double scale = std::abs(paper.y_over_d_astrom(w));
    EXPECT_LE(std::abs(measured - expected), disturbance_tolerance(w) * scale + 1e-6)
        << "at " << f << " Hz: measured " << measured << ", eq. (7) " << expected;
  }
}

TEST(ControllerTest, StepDoesNotAllocate) {
  for (ControllerKind kind : kAllControllerKinds) {
    const Design d = example_c(kind);
    Controller c(d);
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> y(-1.0, 1.0);
    std::vector<double> ys(20000);
    for (double& v : ys) v = y(rng);
    double sink = 0.0;
    pdr::test::AllocationCounter counter;
    for (double v : ys) sink += c.step(0.8, v).u;
    EXPECT_EQ(counter.allocations(), 0u) << to_string(kind);
    EXPECT_EQ(counter.deallocations(), 0u) << to_string(kind);
    EXPECT_TRUE(std::isfinite(sink));
  }
}

TEST(ControllerTest, IsDeterministic) {
  for (ControllerKind kind : kAllControllerKinds) {
    Controller a(example_c(kind)), b(example_c(kind));
    std::mt19937_64 rng(7);
    std::normal_distribution<double> noise(0.0, 0.3);
    for (int k = 0; k < 20000; ++k) {
      const double y = noise(rng);
      const double ua = a.step(0.8, y).u;
      const double ub = b.step(0.8, y).u;
      ASSERT_EQ(ua, ub) << to_string(kind) << " at sample " << k;
    }
  }
}

TEST(ControllerTest, ResetReproducesTheFirstRun) {
  Controller c(example_c(ControllerKind::Proposed));
  std::vector<double> first;
  for (int k = 0; k < 5000; ++k) first.push_back(c.step(0.8, 0.01 * k).u);
  c.reset();
  for (int k = 0; k < 5000; ++k) ASSERT_EQ(c.step(0.8, 0.01 * k).u, first[k]) << "sample " << k;
}

TEST(ControllerTest, SaturationDoesNotLeakIntoTheObserverError) {
  // Matched plant, no disturbance: the internal model is fed what was applied (minus M's part),
  // so e = Y1 - Y stays zero even while the valve is held at its limits (anti-windup, docs/derivation.md).
  for (ControllerKind kind : {ControllerKind::Astrom, ControllerKind::Proposed}) {
    Design d = example_c(kind);
    d.limits = {-3.0, 3.0, 20.0};
    Controller c(d);
    PlantModel plant(PlantModel::zoh(d.model.rational(), d.model.dead_time_s, d.ts_s));
    int saturated = 0;
    double max_rate = 0.0, prev_u = 0.0;
    for (int k = 0; k < 30000; ++k) {
      const auto& s = c.step(k < 15000 ? 2.0 : -1.0, plant.output());  // y = 2 needs u = 6.4 > 3
      saturated += s.saturated ? 1 : 0;
      ASSERT_NEAR(s.e, 0.0, 1e-12) << to_string(kind) << " at " << k;
      ASSERT_LE(s.u, 3.0);
      ASSERT_GE(s.u, -3.0);
      max_rate = std::max(max_rate, std::abs(s.u - prev_u) / kTs);
      prev_u = s.u;
      plant.update(s.u);
    }
    EXPECT_GT(saturated, 1000) << "the test must actually saturate";
    EXPECT_LE(max_rate, 20.0 + 1e-9);
  }
}

TEST(ControllerTest, BackCalculationLimitsOvershootAfterSaturation) {
  // With back-calculation C's integrator does not wind up while the output is limited: after a
  // step that saturates, y must settle without the long overshoot of a wound-up integrator.
  Design d = example_c(ControllerKind::Astrom);
  d.limits = {-10.0, 3.0, std::numeric_limits<double>::infinity()};
  Controller c(d);
  PlantModel plant(PlantModel::zoh(d.model.rational(), d.model.dead_time_s, d.ts_s));
  const double r = 0.9;  // needs u = 2.9: just reachable, the transient saturates
  double y_max = 0.0;
  for (int k = 0; k < 40000; ++k) {
    const double y = plant.output();
    y_max = std::max(y_max, y);
    plant.update(c.step(r, y).u);
  }
  EXPECT_LT(y_max, r * 1.02);
  EXPECT_NEAR(plant.output(), r, 1e-3);
}

// Runs (c) with a gear disturbance whose fundamental jumps from 0.23 to 0.31 Hz at 60 s; at 150 s
// the tuning is switched to τ(0.31 Hz), abruptly or bumplessly. Returns {max |Δu| over the 20 s
// before the switch, max |Δu| over the 10 s after it, ripple RMS of the last 30 s}.
struct SwitchRun {
  double du_steady = 0.0, du_switch = 0.0, ripple = 0.0;
};
SwitchRun run_switch(bool bumpless) {
  Design d = example_c(ControllerKind::Proposed);
  Controller c(d);
  PlantModel plant(PlantModel::zoh(d.model.rational(), d.model.dead_time_s, d.ts_s));
  const double tau_new = 1.0 / 0.31 - d.model.dead_time_s;
  const Controller::Tuning next{true, tau_new, 0.5 * (d.model.dead_time_s + tau_new), 0.25, 0.5};
  validate_tuning(d, next);
  SwitchRun out;
  double phase = 0.0, u_prev = 0.0, se = 0.0;
  long n = 0;
  for (long k = 0; k < 240000; ++k) {
    const double t = static_cast<double>(k) * kTs;
    phase += 2.0 * kPi * (t < 60.0 ? 0.23 : 0.31) * kTs;
    const double dist = 0.5 * std::sin(phase) + 0.25 * std::sin(2.0 * phase + 0.3);
    if (k == 150000) {
      if (bumpless) EXPECT_EQ(c.request_tuning(next), U2Path::RequestStatus::Started);
      else c.set_tuning(next);
    }
    const double y = plant.output();
    const double u = c.step(0.8, y).u;
    plant.update(u + dist);
    const double du = std::abs(u - u_prev);
    u_prev = u;
    if (t >= 130.0 && t < 150.0) out.du_steady = std::max(out.du_steady, du);
    if (t >= 150.0 && t < 160.0) out.du_switch = std::max(out.du_switch, du);
    if (t >= 210.0) {
      se += (0.8 - y) * (0.8 - y);
      ++n;
    }
  }
  out.ripple = std::sqrt(se / static_cast<double>(n));
  return out;
}

TEST(ControllerTest, RetuneIsBumpless) {
  // Issue 3: the retune bump (max |Δu| per sample during a switch) stays within 2x its steady value.
  const SwitchRun abrupt = run_switch(false);
  const SwitchRun smooth = run_switch(true);
  EXPECT_GT(abrupt.du_switch, 2.0 * abrupt.du_steady) << "an abrupt switch must bump, or this test proves nothing";
  EXPECT_LE(smooth.du_switch, 2.0 * smooth.du_steady)
      << "bumpless: " << smooth.du_switch << " vs steady " << smooth.du_steady;
  // And after it the new tuning rejects the new period as well as the abrupt switch does.
  EXPECT_LT(smooth.ripple, 1.05 * abrupt.ripple);
}

TEST(ControllerTest, NonFiniteMeasurementIsRejectedWithoutPoisoningTheState) {
  for (ControllerKind kind : kAllControllerKinds) {
    const Design d = example_c(kind);
    Controller a(d), b(d);
    PlantModel pa(PlantModel::zoh(d.model.rational(), d.model.dead_time_s, d.ts_s));
    PlantModel pb(PlantModel::zoh(d.model.rational(), d.model.dead_time_s, d.ts_s));
    double held = 0.0;
    for (int k = 0; k < 20000; ++k) {
      const bool bad = k >= 5000 && k < 5010;  // ten NaN/Inf readings
      const double ya = pa.output();
      const auto& sa = a.step(0.8, bad ? (k % 2 ? std::nan("") : std::numeric_limits<double>::infinity()) : ya);
      if (k == 4999) held = sa.u;
      if (bad) {
        ASSERT_TRUE(sa.input_rejected) << to_string(kind);
        ASSERT_EQ(sa.u, held) << to_string(kind) << ": the command is held";
      }
      ASSERT_TRUE(std::isfinite(sa.u)) << to_string(kind) << " at " << k;
      pa.update(sa.u);
      pb.update(b.step(0.8, pb.output()).u);
    }
    // After the burst the loop is back on its set-point, like an undisturbed twin.
    EXPECT_NEAR(pa.output(), pb.output(), 1e-3) << to_string(kind);
  }
}

TEST(ControllerTest, HoldThenResumeIsBumplessAndReturnsToTheSetPoint) {
  // The daemon's staleness path: 1.5 s (> L) without y while the valve gets a safe 0, then y is back.
  // The first command after the hold equals the held one (C's integrator is aligned), the command
  // then moves at most as fast as the loop's own step response does, and the loop settles on r.
  for (ControllerKind kind : kAllControllerKinds) {
    const Design d = example_c(kind);
    Controller c(d);
    PlantModel plant(PlantModel::zoh(d.model.rational(), d.model.dead_time_s, d.ts_s));
    for (int k = 0; k < 20000; ++k) plant.update(c.step(0.8, plant.output()).u);
    const double steady_u = c.signals().u;
    ASSERT_NEAR(steady_u, 0.8 / 0.3103, 0.05);
    constexpr double kSafe = 0.0;
    for (int k = 0; k < 1500; ++k) {
      c.hold(kSafe);
      const auto& t = c.signals();
      ASSERT_EQ(t.u, kSafe) << to_string(kind);
      ASSERT_TRUE(t.input_rejected);
      plant.update(kSafe);
    }
    const double y_dip = plant.output();
    ASSERT_LT(y_dip, 0.75) << to_string(kind) << ": the safe command must have moved the plant";
    double prev_u = kSafe, max_jump_after = 0.0;
    for (int k = 0; k < 30000; ++k) {
      const auto& s = c.step(0.8, plant.output());
      ASSERT_FALSE(s.input_rejected);
      if (k == 0) {
        EXPECT_NEAR(s.u, kSafe, 1e-12) << to_string(kind) << ": no bump at resume";
      }
      max_jump_after = std::max(max_jump_after, std::abs(s.u - prev_u));
      prev_u = s.u;
      plant.update(s.u);
    }
    // Without the alignment the first command would jump from 0 back to about the steady u of
    // r/K = 2.58 at once; aligned, no sample moves it by more than 2 % of that.
    EXPECT_LT(max_jump_after, 0.02 * steady_u) << to_string(kind);
    EXPECT_NEAR(plant.output(), 0.8, 2e-3) << to_string(kind);
  }
}

TEST(ControllerTest, CompensationStaysInPhaseThroughAHold) {
  // A 2.0 s hold (not a multiple of the 4.35 s period) in the middle of a gear disturbance: the comb
  // keeps stepping on e's history, so after the resume the compensation is in phase and the ripple
  // is close to an undisturbed twin's, not shifted by 2 s (which costs more than the hold itself).
  const Design d = example_c(ControllerKind::Proposed);
  Controller held(d), twin(d), astrom(example_c(ControllerKind::Astrom));
  const auto plant = [&] { return PlantModel(PlantModel::zoh(d.model.rational(), d.model.dead_time_s, d.ts_s)); };
  PlantModel ph = plant(), pt = plant(), pa = plant();
  const auto dist = [](int k) { return 0.5 * std::sin(2.0 * kPi * 0.23 * k * kTs) + 0.25 * std::sin(2.0 * kPi * 0.46 * k * kTs); };
  double ms_held = 0.0, ms_twin = 0.0, ms_astrom = 0.0;
  for (int k = 0; k < 90000; ++k) {
    const double dk = dist(k);
    if (k >= 40000 && k < 42000) {
      // Holding the last command keeps the plant near its set-point: what differs after the
      // resume is the compensation's phase, not a recovery from a stop.
      const double u_last = held.signals().u;
      held.hold(u_last);
      ph.update(u_last + dk);
    } else {
      ph.update(held.step(0.8, ph.output()).u + dk);
    }
    pt.update(twin.step(0.8, pt.output()).u + dk);
    pa.update(astrom.step(0.8, pa.output()).u + dk);
    if (k >= 47000 && k < 62000) {  // 5 to 20 s after the resume
      ms_held += std::pow(0.8 - ph.output(), 2);
      ms_twin += std::pow(0.8 - pt.output(), 2);
      ms_astrom += std::pow(0.8 - pa.output(), 2);
    }
  }
  EXPECT_LT(ms_twin, 0.2 * ms_astrom) << "the test needs a compensation that works";
  // The held e (2 s of a constant) still passes through e^{-τs} once; a comb left 2 s behind (the
  // behaviour before hold() stepped it) gives 3.5x the twin here, in phase 2.2x.
  EXPECT_LT(ms_held, 2.5 * ms_twin) << "held " << ms_held << " twin " << ms_twin << " astrom " << ms_astrom;
}

// The controller passes the U2 path's answer on, so the daemon's log can say why a tuning was not
// started: a running switch, or a structure without a U2 path.
TEST(ControllerTest, RequestTuningSaysWhyItDidNotStart) {
  Controller c(example_c(ControllerKind::Proposed));
  const Controller::Tuning t = c.tuning();
  ASSERT_EQ(c.request_tuning(t), U2Path::RequestStatus::Started);
  EXPECT_TRUE(c.transition_active());
  EXPECT_EQ(c.request_tuning(t), U2Path::RequestStatus::SwitchRunning);
  for (int k = 0; k < 5000 && c.transition_active(); ++k) c.step(0.0, 0.0);
  EXPECT_FALSE(c.transition_active());
  EXPECT_EQ(c.request_tuning(t), U2Path::RequestStatus::Started);
  for (ControllerKind kind : {ControllerKind::Pi, ControllerKind::Smith, ControllerKind::Astrom}) {
    Controller other(example_c(kind));
    EXPECT_EQ(other.request_tuning(t), U2Path::RequestStatus::NoPeriodicPath) << to_string(kind);
    EXPECT_FALSE(other.transition_active());
  }
}

TEST(ControllerTest, BumplessSwitchDoesNotAllocate) {
  Controller c(example_c(ControllerKind::Proposed));
  Controller::Tuning t = c.tuning();
  t.tau_s = 1.0 / 0.31 - 0.8342;
  t.sigma_s = 0.5 / 0.31;
  validate_tuning(c.design(), t);
  pdr::test::AllocationCounter counter;
  ASSERT_EQ(c.request_tuning(t), U2Path::RequestStatus::Started);
  for (int k = 0; k < 5000; ++k) c.step(0.8, 0.1 * std::sin(0.001 * k));
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_FALSE(c.transition_active());
}

}  // namespace
}  // namespace pdr::control

// U2Path: e^{-τs}, Q and Pm^{-1} F_LP of Fig. 2 and the bumpless switch. Expectations: the three
// blocks run independently on a history kept here (DelayLine::read, CombFilter, LinearFilter), the
// product of their realized responses, the phase lengths the header states (warm start, pre-roll
// 5 T_F, cross-fade), and during the fade the blend of the old tuning's output with that of a twin
// that ran the new tuning from the start (the warm start makes the shadow equal to it, up to the
// truncated comb sum b^16 and F_LP's e^{-5}).
#include "control/u2_path.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>
#include <string>

#include "control/controller_design.hpp"
#include "support/alloc_counter.hpp"
#include "support/construction_error.hpp"
#include "support/paper_examples.hpp"

namespace pdr::control {
namespace {

using cd = std::complex<double>;
using Status = U2Path::RequestStatus;
constexpr double kTs = test::kExampleTs;
constexpr double kPi = std::numbers::pi;

// Example (c)'s U2 path as designed, with its e history.
struct Rig {
  explicit Rig(ControllerKind kind = ControllerKind::Proposed)
      : blocks(design_controller(test::example_c(kind))), path(blocks.u2), e(blocks.e_history) {
    path.set_tuning(blocks.tuning);
  }
  U2Path::Output step(double x) {
    e.push(x);
    return path.step(e);
  }
  ControllerBlocks blocks;
  U2Path path;
  DelayLine e;
};

U2Path::Tuning tuning_for(double f0_hz, double dead_time_s = 0.8342) {
  const double tau = 1.0 / f0_hz - dead_time_s;
  return U2Path::Tuning{true, tau, 0.5 * (dead_time_s + tau), 0.25, 0.5};
}

TEST(U2PathTest, InitialOutputIsZero) {
  Rig rig;
  for (int k = 0; k < 10000; ++k) {
    const U2Path::Output o = rig.step(0.0);
    ASSERT_EQ(o.y_3, 0.0);
    ASSERT_EQ(o.q, 0.0);
    ASSERT_EQ(o.u_2, 0.0);
  }
}

TEST(U2PathTest, MatchesDifferenceEquation) {
  Rig rig;
  CombFilter q(CombFilter::Params{0.25, 0.5, rig.blocks.tuning.sigma_s, rig.blocks.u2.max_sigma_s, kTs});
  LinearFilter inverse(rig.blocks.u2.inverse);
  DelayLine history(rig.blocks.e_history);
  const double tau_samples = rig.blocks.tuning.tau_s / kTs;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01;
  for (int k = 0; k < 20000; ++k) {
    const double x = n01(rng);
    history.push(x);
    const double y_3 = history.read(tau_samples);
    const double q_k = q.step(y_3);
    const double u_2 = inverse.step(q_k);
    const U2Path::Output o = rig.step(x);
    ASSERT_EQ(o.y_3, y_3) << "seed 5, k " << k;
    ASSERT_EQ(o.q, q_k) << "seed 5, k " << k;
    ASSERT_EQ(o.u_2, u_2) << "seed 5, k " << k;
  }
}

// proposed-lag: the comb reads e at τ - T_F, y_3 stays at τ.
TEST(U2PathTest, ProposedLagFeedsTheCombFromTheShortenedTap) {
  Rig rig(ControllerKind::ProposedLag);
  ASSERT_DOUBLE_EQ(rig.blocks.u2.lead_s, 0.2);
  DelayLine history(rig.blocks.e_history);
  CombFilter q(CombFilter::Params{0.25, 0.5, rig.blocks.tuning.sigma_s, rig.blocks.u2.max_sigma_s, kTs});
  for (int k = 0; k < 12000; ++k) {
    const double x = std::sin(0.01 * k);
    history.push(x);
    const double q_k = q.step(history.read((rig.blocks.tuning.tau_s - 0.2) / kTs));
    const U2Path::Output o = rig.step(x);
    ASSERT_EQ(o.y_3, history.read(rig.blocks.tuning.tau_s / kTs));
    ASSERT_EQ(o.q, q_k);
  }
}

// u_2/e at e^{jωTs} is the product of the realized delay, comb and inverse; and within the
// discretization's error the continuous e^{-τs} Q(s) Pm^{-1}(s) F_LP(s).
TEST(U2PathTest, FrequencyResponseMatchesTransferFunction) {
  for (double f : {0.23, 0.5, 1.3}) {
    Rig rig;
    const double w = 2.0 * kPi * f;
    cd acc = 0.0;
    const long settle = 60000, window = static_cast<long>(std::lround(20.0 / f / kTs));
    for (long k = 0; k < settle + window; ++k) {
      const double t = static_cast<double>(k) * kTs;
      const U2Path::Output o = rig.step(std::cos(w * t));
      if (k >= settle) acc += o.u_2 * std::polar(1.0, -w * t);
    }
    const cd measured = acc * (2.0 / static_cast<double>(window));
    const cd realized = rig.path.tau_response(w) * rig.path.q_response(w) * rig.path.inverse_response(w);
    EXPECT_LT(std::abs(measured - realized), 2e-3 * std::abs(realized)) << f << " Hz";
    const cd s(0.0, w);
    const double tau = rig.blocks.tuning.tau_s, sigma = rig.blocks.tuning.sigma_s;
    const cd pm_inv = (0.8681 * s + 1.0) / 0.3103, f_lp = 1.0 / (0.2 * s + 1.0);
    const cd continuous = std::exp(-tau * s) * CombFilter::continuous_response(0.25, 0.5, sigma, w) * pm_inv * f_lp;
    EXPECT_LT(std::abs(realized - continuous), 0.02 * std::abs(continuous)) << f << " Hz";
  }
}

TEST(U2PathTest, ResetClearsState) {
  Rig rig;
  for (int k = 0; k < 8000; ++k) (void)rig.step(std::sin(0.003 * k));
  rig.path.reset();
  rig.e.reset();
  for (int k = 0; k < 100; ++k) {
    const U2Path::Output o = rig.step(0.0);
    ASSERT_EQ(o.q, 0.0);
    ASSERT_EQ(o.u_2, 0.0);
  }
}

TEST(U2PathTest, RejectsInvalidParams) {
  const U2Path::Params good = design_controller(test::example_c(ControllerKind::Proposed)).u2;
  U2Path::Params p = good;
  p.ts_s = 0.0;
  EXPECT_NE(test::construction_error<U2Path>(p).find("ts_s"), std::string::npos);
  p = good;
  p.fade_s = 0.0;
  EXPECT_NE(test::construction_error<U2Path>(p).find("fade_s"), std::string::npos);
  p = good;
  p.preroll_s = -1.0;
  EXPECT_NE(test::construction_error<U2Path>(p).find("preroll_s"), std::string::npos);
  EXPECT_EQ(test::construction_error<U2Path>(good), "no exception");
}

TEST(U2PathTest, RequestSaysWhyItDidNotStart) {
  Rig rig;
  EXPECT_EQ(rig.path.request(tuning_for(0.31)), Status::Started);
  EXPECT_EQ(rig.path.request(tuning_for(0.23)), Status::SwitchRunning);
  Rig astrom(ControllerKind::Astrom);
  EXPECT_EQ(astrom.path.request(tuning_for(0.31)), Status::NoPeriodicPath);
  EXPECT_FALSE(astrom.path.switching());
  for (int k = 0; k < 1000; ++k) ASSERT_EQ(astrom.step(std::sin(0.01 * k)).u_2, 0.0);
}

// Filling takes ⌈(⌈N⌉ + 3)/256⌉ samples (N = 2σ/Ts), the pre-roll ⌈5 T_F/Ts⌉, the fade
// round(fade_s/Ts) (+1 for rounding); then the new tuning is active.
TEST(U2PathTest, SwitchGoesThroughFillingPrerollAndFadeThenTheNewTuningIsActive) {
  Rig rig;
  for (int k = 0; k < 10000; ++k) (void)rig.step(std::sin(0.002 * k));
  const U2Path::Tuning next = tuning_for(0.31);
  ASSERT_EQ(rig.path.request(next), Status::Started);
  const long n = static_cast<long>(std::ceil(2.0 * next.sigma_s / kTs));
  const long filling = (n + 3 + U2Path::kWarmChunk - 1) / U2Path::kWarmChunk;
  const long preroll = static_cast<long>(std::ceil(5.0 * 0.2 / kTs));
  const long fade = static_cast<long>(std::lround(rig.blocks.u2.fade_s / kTs));
  long in_filling = 0, in_preroll = 0, in_fade = 0;
  for (long k = 0; k < filling + preroll + fade + 10 && rig.path.switching(); ++k) {
    const U2Path::Phase before = rig.path.phase();
    (void)rig.step(std::sin(0.002 * static_cast<double>(k)));
    if (before == U2Path::Phase::Filling) ++in_filling;
    if (before == U2Path::Phase::Preroll) ++in_preroll;
    if (before == U2Path::Phase::Fading) ++in_fade;
  }
  EXPECT_FALSE(rig.path.switching());
  EXPECT_EQ(in_filling, filling);
  EXPECT_EQ(in_preroll, preroll);
  // α accumulates 1/fade per sample: it reaches 1 on the fade-th sample or, by rounding, the next.
  EXPECT_GE(in_fade, fade);
  EXPECT_LE(in_fade, fade + 1);
  EXPECT_EQ(rig.path.tuning().tau_s, next.tau_s);
  EXPECT_EQ(rig.path.tuning().sigma_s, next.sigma_s);
}

// During the fade the output is (1 - α)·old + α·new, where "new" is what a path that had run the new
// tuning all along gives: the warm start rebuilt its comb history from e's history.
TEST(U2PathTest, FadeBlendsTheOldTuningIntoAWarmStartedNewOne) {
  Rig switching, old_twin, new_twin;
  const U2Path::Tuning next = tuning_for(0.31);
  new_twin.path.set_tuning(next);
  auto e_of = [](long k) {
    const double t = static_cast<double>(k) * kTs;
    return 0.5 * std::sin(2.0 * kPi * 0.23 * t) + 0.2 * std::sin(2.0 * kPi * 0.62 * t + 1.0);
  };
  long k = 0;
  for (; k < 30000; ++k) {
    (void)switching.step(e_of(k));
    (void)old_twin.step(e_of(k));
    (void)new_twin.step(e_of(k));
  }
  ASSERT_EQ(switching.path.request(next), Status::Started);
  double worst = 0.0, scale = 0.0;
  int faded = 0;
  for (; switching.path.switching(); ++k) {
    const bool fading = switching.path.phase() == U2Path::Phase::Fading;
    const U2Path::Output o = switching.step(e_of(k));
    const U2Path::Output a = old_twin.step(e_of(k));
    const U2Path::Output b = new_twin.step(e_of(k));
    if (!fading) {
      ASSERT_EQ(o.u_2, a.u_2) << "before the fade only the old tuning acts";
      continue;
    }
    ++faded;
    const double alpha = std::min(1.0, faded / std::round(switching.blocks.u2.fade_s / kTs));
    worst = std::max(worst, std::abs(o.u_2 - ((1.0 - alpha) * a.u_2 + alpha * b.u_2)));
    scale = std::max(scale, std::abs(b.u_2));
  }
  ASSERT_GT(faded, 0);
  EXPECT_LT(worst, 0.01 * scale) << "worst " << worst << " of " << scale;
  // Afterwards the path is the new twin, up to the same warm-start error.
  for (int i = 0; i < 2000; ++i, ++k)
    ASSERT_NEAR(switching.step(e_of(k)).u_2, new_twin.step(e_of(k)).u_2, 0.01 * scale);
}

TEST(U2PathTest, StepDoesNotAllocate) {
  Rig rig;
  for (int k = 0; k < 5000; ++k) (void)rig.step(std::sin(0.002 * k));
  test::AllocationCounter counter;
  ASSERT_EQ(rig.path.request(tuning_for(0.31)), Status::Started);
  for (int k = 0; k < 5000; ++k) (void)rig.step(std::sin(0.002 * k));
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_FALSE(rig.path.switching());
}

}  // namespace
}  // namespace pdr::control

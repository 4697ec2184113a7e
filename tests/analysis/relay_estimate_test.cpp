// estimate_relay and the fit that it starts: the manipulator's FOPDT (K 0.3103, T 0.8681, L 0.8342,
// L/T ≈ 1) in closed loop with an asymmetric relay with hysteresis, simulated exactly at the
// samples. Expectations: the exact limit-cycle relations recover T and L without noise up to the
// relay's sampling, where the describing function makes T about 15 % short (17 % for a symmetric
// ideal relay); with noise of 1 % of K d
// on the measurement the relay switches on, the output-error fit started from the relations is
// within 2 % for T and L over 20 seeds (the bound), with the spread printed.
#include "analysis/relay_estimate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include "analysis/model_fit.hpp"
#include "control/plant_model.hpp"
#include "control/relay_feedback.hpp"

namespace pdr::analysis {
namespace {

constexpr double kK = 0.3103, kT = 0.8681, kL = 0.8342;

struct RelayRun {
  std::vector<double> u, y;
  RelaySettings settings;
};

/// 5 s at the operating point, then the relay for `relay_s`; y read with white noise of rms `noise`.
RelayRun relay_run(double ts, double noise, double hysteresis, std::uint64_t seed, double relay_s = 36.0) {
  control::ModelSpec m;
  m.gain = kK;
  m.time_constant_s = kT;
  control::PlantModel plant(control::PlantModel::zoh(m.rational(), kL, ts));
  const double u0 = 2.578, y0 = kK * u0;  // at rest at 0.8 rad/s
  RelayRun r;
  r.settings = {.u0 = u0, .d_high = 1.0, .d_low = 0.6, .hysteresis = hysteresis, .y_ref = y0, .skip_cycles = 2};
  control::RelayFeedback relay({.u0 = u0, .d_high = 1.0, .d_low = 0.6, .hysteresis = hysteresis, .y_ref = y0});
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> white(0.0, noise);
  const auto n = static_cast<std::size_t>((5.0 + relay_s) / ts);
  for (std::size_t k = 0; k < n; ++k) {
    const double y = y0 + plant.output() + (noise > 0.0 ? white(rng) : 0.0);
    const double u = static_cast<double>(k) * ts < 5.0 ? u0 : relay.step(y);
    r.y.push_back(y);
    r.u.push_back(u);
    plant.update(u - u0);
  }
  return r;
}

TEST(RelayEstimateTest, TheExactRelationsRecoverTAndLWhereTheDescribingFunctionMakesTShort) {
  const double ts = 2e-4;  // a fine relay: the continuous relations' own error is the sampling's
  const RelayRun r = relay_run(ts, 0.0, 0.01, 1);
  const RelayEstimate e = estimate_relay(r.u, r.y, ts, r.settings);
  ASSERT_EQ(e.status, RelayStatus::Ok) << e.report();
  std::printf("%s\n", e.report().c_str());
  EXPECT_NEAR(e.gain, kK, 1e-3 * kK) << e.report();
  EXPECT_NEAR(e.time_constant_s, kT, 1e-3 * kT) << e.report();
  EXPECT_NEAR(e.dead_time_s, kL, 1e-3 * kL) << e.report();
  // The describing function on the same cycle: K_u = 4 d/(π a), ω_u = 2π/P_u, T = √((K K_u)² − 1)/ω_u.
  const double d = 0.5 * (1.0 + 0.6), a = 0.5 * (e.y_max - e.y_min);
  const double ku = 4.0 * d / (std::numbers::pi * a), wu = 2.0 * std::numbers::pi / e.period_s;
  const double t_df = std::sqrt((kK * ku) * (kK * ku) - 1.0) / wu;
  std::printf("describing function: T = %.4f s (%+.1f %%)\n", t_df, 100.0 * (t_df / kT - 1.0));
  EXPECT_LT(t_df / kT - 1.0, -0.10) << "the describing function's T is well short";
}

TEST(RelayEstimateTest, WithOnePercentNoiseTheFitFromTheRelationsIsWithinTwoPercent) {
  const double ts = 4e-3, noise = 0.01 * kK * 1.0, eps = 3.0 * noise;
  std::vector<double> et, el, ek, rt, rl;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const RelayRun r = relay_run(ts, noise, eps, seed);
    const RelayEstimate e = estimate_relay(r.u, r.y, ts, r.settings);
    ASSERT_EQ(e.status, RelayStatus::Ok) << "seed " << seed << ": " << e.report();
    rt.push_back(e.time_constant_s / kT - 1.0);
    rl.push_back(e.dead_time_s / kL - 1.0);
    const ModelFit f = fit_model(r.u, r.y, ts, {.initial = InitialModel{e.gain, e.time_constant_s, e.dead_time_s}});
    ASSERT_EQ(f.status, FitStatus::Converged) << "seed " << seed << "\n" << f.report();
    ek.push_back(f.gain.value / kK - 1.0);
    et.push_back(f.time_constant.value / kT - 1.0);
    el.push_back(f.dead_time.value / kL - 1.0);
    EXPECT_LE(std::abs(et.back()), 0.02) << "seed " << seed << "\n" << f.report();
    EXPECT_LE(std::abs(el.back()), 0.02) << "seed " << seed << "\n" << f.report();
    EXPECT_LE(std::abs(ek.back()), 0.02) << "seed " << seed << "\n" << f.report();
  }
  const auto stats = [](const std::vector<double>& v) {
    double m = 0.0, s = 0.0, w = 0.0;
    for (double x : v) m += x / static_cast<double>(v.size());
    for (double x : v) {
      s += (x - m) * (x - m) / static_cast<double>(v.size() - 1);
      w = std::max(w, std::abs(x));
    }
    return std::array<double, 3>{100 * m, 100 * std::sqrt(s), 100 * w};
  };
  const auto t = stats(et), l = stats(el), k = stats(ek), t0 = stats(rt), l0 = stats(rl);
  std::printf("relay, 1 %% noise, ε = 3σ, 20 seeds: fit K %+.3f %% ± %.3f %% (worst %.3f %%), T %+.3f %% ± %.3f %% "
              "(worst %.3f %%), L %+.3f %% ± %.3f %% (worst %.3f %%); the relations alone: T %+.2f %% ± %.2f %%, "
              "L %+.2f %% ± %.2f %%\n",
              k[0], k[1], k[2], t[0], t[1], t[2], l[0], l[1], l[2], t0[0], t0[1], l0[0], l0[1]);
}

TEST(RelayEstimateTest, ARecordItCannotUseSaysWhy) {
  const RelayRun r = relay_run(4e-3, 0.0, 0.01, 1, 4.0);  // one or two periods only
  EXPECT_EQ(estimate_relay(r.u, r.y, 4e-3, r.settings).status, RelayStatus::TooFewCycles);
  RelaySettings sym = r.settings;
  sym.d_low = sym.d_high;
  EXPECT_EQ(estimate_relay(r.u, r.y, 4e-3, sym).status, RelayStatus::Symmetric);
  EXPECT_EQ(estimate_relay(r.u, std::vector<double>(3, 0.0), 4e-3, r.settings).status, RelayStatus::BadRecord);
}

}  // namespace
}  // namespace pdr::analysis

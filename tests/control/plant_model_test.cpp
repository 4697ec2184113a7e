// PlantModel: Pm(s) e^{-Ls}, ZOH + modified z-transform. Expectations: the first-order ZOH
// recursions written out here, the analytic FOPDT step and IPDT ramp, and G(jω) e^{-jω(L + Ts/2)}.
#include "control/plant_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/construction_error.hpp"
#include "support/alloc_counter.hpp"
#include "support/frequency_probe.hpp"

namespace pdr::control {
namespace {

using cd = std::complex<double>;
using test::GainNear;

constexpr double kTs = 1e-3;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// Example (c): 0.3103 e^{-0.8342 s}/(0.8681 s + 1); example (a): e^{-8 s}/s.
constexpr double kKc = 0.3103, kTc = 0.8681, kLc = 0.8342;
constexpr double kKa = 1.0, kTa = 1.0, kLa = 8.0;
const TransferFunction kPc{{kKc}, {kTc, 1.0}};
const TransferFunction kPa{{kKa}, {kTa, 0.0}};

// d and θ of L = d Ts + θ, computed here.
void split_delay(double l, int& d, double& theta) {
  const double samples = l / kTs;
  d = static_cast<int>(std::floor(samples + 1e-9));
  theta = std::max(0.0, l - d * kTs);
}

// y(k+1) = a y(k) + b0 u(k-d) + b1 u(k-d-1) with an input history kept here.
struct FirstOrderZoh {
  double a, b0, b1;
  int d;
  std::vector<double> u;
  double y = 0.0;
  double step(double uk) {  // returns y(k), then advances
    const double out = y;
    u.push_back(uk);
    const long k = static_cast<long>(u.size()) - 1;
    auto u_at = [&](long j) { return j >= 0 ? u[static_cast<std::size_t>(j)] : 0.0; };
    y = a * y + b0 * u_at(k - d) + b1 * u_at(k - d - 1);
    return out;
  }
};

// K e^{-Ls}/(T s + 1): a = e^{-h/T}, b0 = K(1 - e^{-(h-θ)/T}), b1 = K(e^{-(h-θ)/T} - e^{-h/T}).
FirstOrderZoh fopdt_ref(double k, double t, double l) {
  int d;
  double theta;
  split_delay(l, d, theta);
  const double a = std::exp(-kTs / t);
  return {a, k * (1.0 - std::exp(-(kTs - theta) / t)), k * (std::exp(-(kTs - theta) / t) - a), d, {}};
}

// K e^{-Ls}/(T s): a = 1, b0 = (K/T)(h - θ), b1 = (K/T) θ.
FirstOrderZoh ipdt_ref(double k, double t, double l) {
  int d;
  double theta;
  split_delay(l, d, theta);
  return {1.0, (k / t) * (kTs - theta), (k / t) * theta, d, {}};
}

double step_model(PlantModel& m, double u) {
  const double y = m.output();
  m.update(u);
  return y;
}

std::string throws_message(const PlantModel::Params& p) { return pdr::test::construction_error<PlantModel>(p); }

TEST(PlantModelTest, InitialOutputIsZero) {
  PlantModel m(PlantModel::zoh(kPc, kLc, kTs));
  EXPECT_EQ(m.output(), 0.0);
  for (double x : m.state().x) EXPECT_EQ(x, 0.0);
  // The dead time: with u = 1 from k = 0, y(k) = 0 exactly for k <= d = 834, and not after.
  for (int k = 0; k <= 834; ++k) ASSERT_EQ(step_model(m, 1.0), 0.0) << "k = " << k;
  EXPECT_GT(step_model(m, 1.0), 0.0);
}

TEST(PlantModelTest, MatchesDifferenceEquation) {
  const std::uint64_t seed = 8342;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  RecordProperty("seed", std::to_string(seed));
  std::mt19937_64 rng(seed);
  struct Case {
    const char* name;
    PlantModel model;
    FirstOrderZoh ref;
  };
  std::vector<Case> cases;
  cases.push_back({"(c) FOPDT, L = 834.2 samples", PlantModel(PlantModel::zoh(kPc, kLc, kTs)), fopdt_ref(kKc, kTc, kLc)});
  cases.push_back({"(a) IPDT, L = 8000 samples", PlantModel(PlantModel::zoh(kPa, kLa, kTs)), ipdt_ref(kKa, kTa, kLa)});
  cases.push_back({"IPDT, L = 12.37 samples", PlantModel(PlantModel::zoh({{2.0}, {0.5, 0.0}}, 0.01237, kTs)),
                   ipdt_ref(2.0, 0.5, 0.01237)});
  for (Case& c : cases) {
    SCOPED_TRACE(c.name);
    double worst = 0.0, scale = 0.0;
    for (int k = 0; k < 30000; ++k) {
      const double u = test::uniform_pm1(rng);
      const double y = c.ref.step(u);
      worst = std::max(worst, std::abs(step_model(c.model, u) - y));
      scale = std::max(scale, std::abs(y));
    }
    // Same recursion, coefficients equal to ~1 ulp: differences are rounding, amplified at
    // most 1/(1 - a) ~ 900 times (integrators: accumulated over 3e4 steps).
    EXPECT_LT(worst, 1e-11 * std::max(scale, 1.0));
  }
  // A second-order plant against its partial fractions, 1/((s+1)(s+2)) = 1/(s+1) - 0.5/(0.5s+1).
  PlantModel m2(PlantModel::zoh({{1.0}, {1.0, 3.0, 2.0}}, 0.0237, kTs));
  FirstOrderZoh r1 = fopdt_ref(1.0, 1.0, 0.0237), r2 = fopdt_ref(-0.5, 0.5, 0.0237);
  double worst = 0.0;
  for (int k = 0; k < 30000; ++k) {
    const double u = test::uniform_pm1(rng);
    const double y = r1.step(u) + r2.step(u);
    worst = std::max(worst, std::abs(step_model(m2, u) - y));
  }
  EXPECT_LT(worst, 1e-11);
}

TEST(PlantModelTest, FrequencyResponseMatchesTransferFunction) {
  // Exact image: H(z) = (b0 + b1 z^{-1}) z^{-d}/(z - a) from the closed-form coefficients.
  // Continuous: the ZOH staircase is the input delayed by half a sample up to O((ωTs)²): for
  // 1/s, h/(z - 1) = e^{-jωh/2}/(jω) · (ωh/2)/sin(ωh/2), an error (ωh)²/24 = 1.6e-4 at 10 Hz
  // and no phase error; the first-order lag and the modified z-transform's θ add terms of the
  // same order. So G(jω) e^{-jω(L + Ts/2)} is asserted to 1 %, 1 deg up to 10 Hz.
  const double band_hz = 10.0;
  struct Case {
    const char* name;
    TransferFunction g;
    double l;
    FirstOrderZoh ref;
    std::int64_t settle;
  };
  const Case cases[] = {
      {"(c)", kPc, kLc, fopdt_ref(kKc, kTc, kLc), 28000},  // d + 30 T
      {"(a)", kPa, kLa, ipdt_ref(kKa, kTa, kLa), 8100},    // d + a few: the integrator's offset is rejected
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    PlantModel m(PlantModel::zoh(c.g, c.l, kTs));
    for (const auto& p : test::log_probes(0.05, 100.0, 10, kTs)) {
      SCOPED_TRACE(p.label());
      m.reset();
      const test::Measurement meas = test::measure([&](double u) { return step_model(m, u); }, p, c.settle);
      ASSERT_LT(meas.window_change, test::kSettledChange);
      const double w = p.omega();
      const cd z = std::polar(1.0, w * kTs);
      const cd exact = (c.ref.b0 + c.ref.b1 / z) * std::pow(z, -c.ref.d) / (z - c.ref.a);
      EXPECT_TRUE(GainNear(meas.gain, exact, test::kExactMag, test::kExactPhaseDeg));
      EXPECT_TRUE(GainNear(m.frequency_response(w), meas.gain, test::kExactMag, test::kExactPhaseDeg));
      if (p.hz() <= band_hz) {
        const cd continuous = c.g(cd(0.0, w)) * std::polar(1.0, -w * (c.l + 0.5 * kTs));
        EXPECT_TRUE(GainNear(meas.gain, continuous, test::kReqMag, test::kReqPhaseDeg));
      }
    }
  }
}

TEST(PlantModelTest, ResetClearsState) {
  const std::uint64_t seed = 3;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  PlantModel m(PlantModel::zoh(kPc, kLc, kTs));
  for (int k = 0; k < 2000; ++k) m.update(test::uniform_pm1(rng));
  m.reset();
  EXPECT_EQ(m.output(), 0.0);
  for (double x : m.state().x) EXPECT_EQ(x, 0.0);
  PlantModel fresh(PlantModel::zoh(kPc, kLc, kTs));
  for (int k = 0; k < 3000; ++k) {  // covers the dead time: the input history was cleared too
    const double u = test::uniform_pm1(rng);
    ASSERT_EQ(step_model(m, u), step_model(fresh, u)) << "k = " << k;
  }
}

TEST(PlantModelTest, RejectsInvalidParams) {
  const PlantModel::Params good = PlantModel::zoh(kPc, kLc, kTs);
  auto expect_msg = [](const PlantModel::Params& p, const char* what) {
    const std::string msg = throws_message(p);
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  };
  auto p = good;
  p.n = 0;
  expect_msg(p, "state dimension");
  p.n = kMaxOrder + 1;
  expect_msg(p, "state dimension");
  p = good;
  p.ts_s = 0.0;
  expect_msg(p, "sample time");
  p = good;
  p.d = -1;
  expect_msg(p, "dead time");
  p.d = -5;  // (d + 1) Ts < 0 must not reach the input history's own check first
  expect_msg(p, "dead time");
  p = good;
  p.theta_s = -1e-4;
  expect_msg(p, "dead time");
  p.theta_s = kTs;
  expect_msg(p, "dead time");
  p = good;
  p.gamma1[0] = kNaN;
  expect_msg(p, "coefficients");
  EXPECT_THROW((void)PlantModel::zoh({{1.0, 1.0}, {2.0, 1.0}}, kLc, kTs), std::invalid_argument);  // biproper
  EXPECT_THROW((void)PlantModel::zoh(kPc, -0.1, kTs), std::invalid_argument);
}

TEST(PlantModelTest, StepDoesNotAllocate) {
  PlantModel m(PlantModel::zoh(kPc, kLc, kTs));
  double acc = 0.0;
  test::AllocationCounter c;
  for (int k = 0; k < 20000; ++k) acc += step_model(m, std::sin(0.01 * k));
  EXPECT_EQ(c.allocations(), 0u);
  EXPECT_EQ(c.deallocations(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

TEST(PlantModelTest, StepResponseIsTheAnalyticFopdt) {
  // u = 1 from t = 0 (held): y(t) = K(1 - e^{-(t - L)/T}) for t >= L, exact at t = k Ts, with the
  // fractional L = 834.2 samples. Rounding of the recursion: ~eps/(1 - a) ≈ 2e-13.
  PlantModel m(PlantModel::zoh(kPc, kLc, kTs));
  double worst = 0.0;
  for (int k = 0; k < 8000; ++k) {
    const double t = k * kTs;
    const double expected = t >= kLc ? kKc * (1.0 - std::exp(-(t - kLc) / kTc)) : 0.0;
    worst = std::max(worst, std::abs(step_model(m, 1.0) - expected));
  }
  EXPECT_LT(worst, 1e-12);
  // The first sample after the delay resolves θ: t - L = 0.8 ms at k = 835.
  PlantModel m2(PlantModel::zoh(kPc, kLc, kTs));
  for (int k = 0; k < 835; ++k) (void)step_model(m2, 1.0);
  EXPECT_NEAR(m2.output(), kKc * (1.0 - std::exp(-(0.835 - kLc) / kTc)), 1e-15);
}

TEST(PlantModelTest, RampResponseIsTheAnalyticIpdt) {
  // u = 1: y(t) = (K/T)(t - L) for t >= L; (a) with L = 8 s and a fractional L = 8.0003 s.
  // Rounding: k additions of ~1e-3, relative error ~k eps ≈ 4e-12 at k = 20000.
  for (double l : {kLa, 8.0003}) {
    PlantModel m(PlantModel::zoh(kPa, l, kTs));
    double worst = 0.0;
    for (int k = 0; k < 20000; ++k) {
      const double t = k * kTs;
      const double expected = t >= l ? (kKa / kTa) * (t - l) : 0.0;
      worst = std::max(worst, std::abs(step_model(m, 1.0) - expected));
    }
    EXPECT_LT(worst, 1e-10) << "L = " << l;
  }
}

}  // namespace
}  // namespace pdr::control

// Robust stability of the built controller (robustness.hpp): the certificate against the paper's
// closed-form bound, and the small-gain loop H(ω) against the loop measured in closed loop by
// injecting a signal where the multiplicative uncertainty acts.
#include "control/robustness.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>
#include <numbers>

#include "control/controller.hpp"
#include "control/plant_model.hpp"
#include "support/paper_examples.hpp"

namespace pdr::control {
namespace {

using cd = std::complex<double>;
using test::example_a;
constexpr double kPi = std::numbers::pi;
constexpr double kTs = test::kExampleTs;

TEST(RobustnessTest, CertificateIsConsistentWithTheSmallGainBoundOfEquation38) {
  // For M of eq. (14) (φ = 0) and Q F = 1 the paper bounds |H| by 1 + 2/sqrt(1 + β²ω²), eq. (37);
  // the realized H with the real Q, F_LP and φ may exceed it by a few per cent (docs/derivation.md §6.3). The
  // certificate must be finite, > 1 (H → e^{-Ls} M Pm/(1 + ...) ≈ 1 at low frequency) and < 3 + 10 %.
  const RobustnessCertificate cert = certificate(Controller(example_a(ControllerKind::Proposed)));
  EXPECT_GT(cert.max_abs_h, 1.0);
  EXPECT_LT(cert.max_abs_h, 3.3);
  EXPECT_NEAR(cert.admissible_delta, 1.0 / cert.max_abs_h, 1e-12);
  EXPECT_GT(cert.grid_points, 1000u);
}

TEST(RobustnessTest, CertificateMatchesTheMeasuredUncertaintyLoop) {
  // H of eq. (33) is the loop seen by a multiplicative output uncertainty. Inject v at the output
  // (y = z + v) and measure z/v: it must equal uncertainty_loop(ω).
  const Design d = example_a(ControllerKind::Proposed);
  for (double f : {1.0 / 18, 0.5, 1.0}) {
    const double w = 2.0 * kPi * f;
    Controller c(d);
    PlantModel plant(PlantModel::zoh(d.model.rational(), d.model.dead_time_s, d.ts_s));
    cd acc = 0.0;
    const long settle = 90000, window = 36000;
    for (long k = 0; k < settle + window; ++k) {
      const double t = static_cast<double>(k) * kTs;
      const double v = 0.1 * std::cos(w * t);
      const double z = plant.output();
      plant.update(c.step(0.0, z + v).u);
      if (k >= settle) acc += z * std::polar(1.0, -w * t);
    }
    const cd measured = acc * (2.0 / static_cast<double>(window) / 0.1);
    const cd expected = uncertainty_loop(c, w);
    EXPECT_LE(std::abs(measured - expected), 1e-3 * std::abs(expected) + 1e-6) << f << " Hz";
  }
}

// Every structure has a loop of its own kind: pi (1 + P0 C), smith (through Pm), astrom (M only),
// proposed with the compensation off equals astrom with the same M.
TEST(RobustnessTest, CompensationOffGivesAstromsLoop) {
  Design d = example_a(ControllerKind::Proposed);
  d.tau_s = std::numeric_limits<double>::quiet_NaN();  // auto: starts with the compensation off
  const Controller proposed_off(d);
  ASSERT_FALSE(proposed_off.compensating());
  const Controller astrom(example_a(ControllerKind::Astrom));
  for (double w : {0.01, 0.3, 1.0, 5.0, 30.0})
    EXPECT_LT(std::abs(uncertainty_loop(proposed_off, w) - uncertainty_loop(astrom, w)), 1e-12) << w;
}

}  // namespace
}  // namespace pdr::control

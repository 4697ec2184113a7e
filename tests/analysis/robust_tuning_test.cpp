// choose_lambda on the manipulator (example (c), proposed controller at 250 Hz): a model known
// better gets a faster λ; the chosen λ passes its own test with the margin; and, independently of
// the certificate, the controller designed with it on the identified model, run against the true
// plants at the corners of the ±3σ box, settles on the reference with no growing oscillation.
#include "analysis/robust_tuning.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "control/controller.hpp"
#include "control/plant_model.hpp"
#include "support/manipulator.hpp"

namespace pdr::analysis {
namespace {

constexpr double kTs = 4e-3;

ModelFit identified(double rel_sigma_k, double rel_sigma_t, double sigma_l_s) {
  ModelFit f;
  f.status = FitStatus::Converged;
  f.structure = ModelStructure::Fopdt;
  f.gain = {0.3103, rel_sigma_k * 0.3103};
  f.time_constant = {0.8681, rel_sigma_t * 0.8681};
  f.dead_time = {0.8342, sigma_l_s};
  return f;
}

control::Design base() {
  control::Design d = test::manipulator_design(control::ControllerKind::Proposed, kTs);
  return d;
}

/// The closed loop of `design` against the true plant K e^{-Ls}/(T s + 1): r = 0.8 from rest; the
/// largest |r − y| over the last 10 s of 60 (settled: small; an unstable loop: large or NaN).
double settled_error(const control::Design& design, double k, double t, double l) {
  control::Controller c(design);
  control::ModelSpec m;
  m.gain = k;
  m.time_constant_s = t;
  control::PlantModel plant(control::PlantModel::zoh(m.rational(), l, kTs));
  double worst = 0.0;
  for (int i = 0; i < static_cast<int>(60.0 / kTs); ++i) {
    const double y = plant.output();
    const double u = c.step(0.8, y).u;
    plant.update(u);
    if (i * kTs > 50.0) worst = std::max(worst, std::abs(0.8 - y));
    if (!std::isfinite(y)) return INFINITY;
  }
  return worst;
}

TEST(RobustTuningTest, AModelKnownBetterGetsAFasterLambdaAndTheChosenOnePassesWithItsMargin) {
  const LambdaChoice tight = choose_lambda(base(), identified(0.001, 0.003, 0.0013), {});
  const LambdaChoice loose = choose_lambda(base(), identified(0.02, 0.05, 0.03), {});
  ASSERT_TRUE(tight.found) << tight.report();
  ASSERT_TRUE(loose.found) << loose.report();
  std::printf("tight: %s\nloose: %s\n", tight.report().c_str(), loose.report().c_str());
  EXPECT_LT(tight.lambda_s, loose.lambda_s);
  EXPECT_LT(tight.worst * 1.5, 1.0);
  EXPECT_LT(loose.worst * 1.5, 1.0);
  // Every λ tried before the chosen one failed the test (the smallest that passes).
  for (const LambdaChoice::Row& r : loose.table) {
    if (r.lambda_s < loose.lambda_s) {
      EXPECT_TRUE(!r.designed || r.worst * 1.5 >= 1.0) << r.lambda_s;
    }
  }
  // The tight model passes at the grid's lower end: the report says that the uncertainty is not what
  // limits λ there.
  EXPECT_TRUE(tight.at_grid_start) << tight.report();
  EXPECT_NE(tight.report().find("lower end"), std::string::npos) << tight.report();
  EXPECT_FALSE(loose.at_grid_start);
}

TEST(RobustTuningTest, TheChosenLambdaSettlesAgainstTheTruePlantsAtTheBoxCorners) {
  const ModelFit f = identified(0.02, 0.05, 0.03);
  const LambdaChoice ch = choose_lambda(base(), f, {});
  ASSERT_TRUE(ch.found) << ch.report();
  control::Design d = base();
  d.model = f.model();
  d.lambda_s = ch.lambda_s;
  for (int sk : {-1, 1})
    for (int st : {-1, 1})
      for (int sl : {-1, 1}) {
        const double k = 0.3103 * (1 + sk * 0.06), t = 0.8681 * (1 + st * 0.15), l = 0.8342 + sl * 0.09;
        const double e = settled_error(d, k, t, l);
        EXPECT_LT(e, 0.02) << "K " << k << " T " << t << " L " << l << ": |r − y| " << e;
      }
}

}  // namespace
}  // namespace pdr::analysis

// fit_model: the model of an axis from a step record. The truth is the manipulator's FOPDT of the
// paper (K 0.3103, T 0.8681, L 0.8342) and example (a)'s IPDT (1/s e^{-8s}), simulated exactly at
// the samples, with white noise and the encoder's quantization; the expectations are the issue's
// accuracy bounds (1 % noise: K and T within 2 %, L within 1 % or one sample; 5 % noise: 5 % and 2 %)
// over seeds, with the spread printed, and σ checked against that spread.
#include "analysis/model_fit.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "config/daemon_config.hpp"
#include "control/plant_model.hpp"

namespace pdr::analysis {
namespace {

struct Truth {
  ModelStructure s;
  double k, t, l;
};
constexpr Truth kManipulator{ModelStructure::Fopdt, 0.3103, 0.8681, 0.8342};
constexpr Truth kExampleA{ModelStructure::Ipdt, 1.0, 0.0, 8.0};

struct Record {
  std::vector<double> u, y;
  double ts = 0.0;
  double response = 0.0;  ///< the step response's size (FOPDT: K Δu; IPDT: its rise over the record)
};

/// A step of `du` at `t_step` from the operating point (u0, y0), simulated by the true plant, with
/// white noise of rms `noise` (as a fraction of the response) and the output rounded to `quantum`.
/// `pulse_s` > 0: the input steps back after that long (the bump test of an integrating plant, which
/// brings it to rest again; its response is the rise K du pulse_s).
Record step_record(const Truth& tr, double du, double t_step, double duration, double ts, double noise,
                   std::uint64_t seed, double quantum = 1e-4, double pulse_s = 0.0) {
  control::ModelSpec m;
  m.kind = tr.s == ModelStructure::Fopdt ? control::ModelSpec::Kind::Fopdt : control::ModelSpec::Kind::Ipdt;
  m.gain = tr.k;
  m.time_constant_s = tr.s == ModelStructure::Fopdt ? tr.t : 1.0;
  control::PlantModel plant(control::PlantModel::zoh(m.rational(), tr.l, ts));
  Record r;
  r.ts = ts;
  const auto n = static_cast<std::size_t>(std::llround(duration / ts));
  const double u0 = 1.0, y0 = 0.2;  // an operating point off zero (FOPDT: y0 ≠ K u0, e.g. a load)
  r.response = tr.s == ModelStructure::Fopdt ? tr.k * du
              : pulse_s > 0.0               ? tr.k * du * pulse_s
                                            : tr.k * du * (duration - t_step - tr.l);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> white(0.0, noise * std::abs(r.response));
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * ts;
    const double u = t >= t_step && (pulse_s <= 0.0 || t < t_step + pulse_s) ? u0 + du : u0;
    const double y = y0 + plant.output() + white(rng);
    r.y.push_back(quantum > 0.0 ? std::round(y / quantum) * quantum : y);
    r.u.push_back(u);
    plant.update(u - u0);  // at rest at u0 (the IPDT is balanced there)
  }
  return r;
}

double rel(double est, double truth) { return (est - truth) / truth; }

TEST(ModelFitTest, ANoiseFreeStepGivesTheTruthBackWithAFractionalDeadTime) {
  for (double l : {0.8342, 0.8360, 0.0021}) {
    const Truth tr{ModelStructure::Fopdt, 0.3103, 0.8681, l};
    const Record r = step_record(tr, 2.578, 1.0, 8.0, 4e-3, 0.0, 1, 0.0);
    const ModelFit f = fit_model(r.u, r.y, r.ts, {.structure = ModelStructure::Fopdt});
    ASSERT_EQ(f.status, FitStatus::Converged) << f.report();
    EXPECT_NEAR(f.gain.value, tr.k, 1e-6 * tr.k) << f.report();
    EXPECT_NEAR(f.time_constant.value, tr.t, 1e-6 * tr.t) << f.report();
    EXPECT_NEAR(f.dead_time.value, l, 1e-6) << f.report();
    EXPECT_NEAR(f.y0.value, 0.2, 1e-9) << f.report();
    EXPECT_GT(f.nrmse_percent, 99.999);
  }
  const Record a = step_record(kExampleA, 0.1, 20.0, 60.0, 0.05, 0.0, 1, 0.0);
  const ModelFit fa = fit_model(a.u, a.y, a.ts, {.structure = ModelStructure::Ipdt, .max_dead_time_s = 15.0});
  ASSERT_EQ(fa.status, FitStatus::Converged) << fa.report();
  EXPECT_NEAR(fa.gain.value, 1.0, 1e-6) << fa.report();
  EXPECT_NEAR(fa.dead_time.value, 8.0, 1e-6) << fa.report();
  EXPECT_NEAR(fa.u_bias.value, 1.0, 1e-6) << fa.report();
}

struct Spread {
  double mean = 0.0, sd = 0.0, worst = 0.0;
};
Spread spread(const std::vector<double>& v) {
  Spread s;
  for (double x : v) s.mean += x / static_cast<double>(v.size());
  for (double x : v) {
    s.sd += (x - s.mean) * (x - s.mean) / static_cast<double>(v.size() - 1);
    s.worst = std::max(s.worst, std::abs(x));
  }
  s.sd = std::sqrt(s.sd);
  return s;
}

/// Over `seeds` noisy steps: the relative errors of K, T and the error of L; each within its bound,
/// the spread printed, and the σ the fit reports within a factor 2 of the spread it saw.
void accuracy_over_seeds(const Truth& tr, double du, double t_step, double duration, double ts, double noise,
                         double kt_bound, double l_bound_rel, int seeds, const char* name, double pulse_s = 0.0) {
  std::vector<double> ek, et, el, sk, st, sl;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Record r = step_record(tr, du, t_step, duration, ts, noise, static_cast<std::uint64_t>(seed), 1e-4, pulse_s);
    const ModelFit f = fit_model(r.u, r.y, r.ts, {.structure = tr.s, .max_dead_time_s = 2.0 * tr.l});
    ASSERT_TRUE(f.status == FitStatus::Converged) << name << " seed " << seed << "\n" << f.report();
    ek.push_back(rel(f.gain.value, tr.k));
    sk.push_back(f.gain.sigma / tr.k);
    if (tr.s == ModelStructure::Fopdt) {
      et.push_back(rel(f.time_constant.value, tr.t));
      st.push_back(f.time_constant.sigma / tr.t);
    }
    el.push_back(f.dead_time.value - tr.l);
    sl.push_back(f.dead_time.sigma);
    EXPECT_LE(std::abs(ek.back()), kt_bound) << name << " seed " << seed << "\n" << f.report();
    if (!et.empty()) {
      EXPECT_LE(std::abs(et.back()), kt_bound) << name << " seed " << seed << "\n" << f.report();
    }
    EXPECT_LE(std::abs(el.back()), std::max(l_bound_rel * tr.l, ts)) << name << " seed " << seed << "\n" << f.report();
  }
  const Spread k = spread(ek), l = spread(el), ks = spread(sk), ls = spread(sl);
  std::printf("%s, %d seeds: K error %+.3f %% ± %.3f %% (worst %.3f %%, fit's σ %.3f %%)", name, seeds, 100 * k.mean,
              100 * k.sd, 100 * k.worst, 100 * ks.mean);
  if (!et.empty()) {
    const Spread t = spread(et), ts2 = spread(st);
    std::printf(", T %+.3f %% ± %.3f %% (worst %.3f %%, σ %.3f %%)", 100 * t.mean, 100 * t.sd, 100 * t.worst,
                100 * ts2.mean);
    EXPECT_LT(t.sd, 2.0 * ts2.mean) << name << ": T's spread beyond twice its σ";
    EXPECT_GT(t.sd, 0.5 * ts2.mean) << name << ": T's σ more than twice its spread";
  }
  std::printf(", L %+.4f s ± %.4f s (worst %.4f s, σ %.4f s)\n", l.mean, l.sd, l.worst, ls.mean);
  EXPECT_LT(k.sd, 2.0 * ks.mean) << name << ": K's spread beyond twice its σ";
  EXPECT_GT(k.sd, 0.5 * ks.mean) << name << ": K's σ more than twice its spread";
}

TEST(ModelFitTest, AStepWithOnePercentNoiseIsWithinTwoPercentAndLWithinOnePercent) {
  accuracy_over_seeds(kManipulator, 2.578, 1.0, 8.0, 4e-3, 0.01, 0.02, 0.01, 20, "FOPDT step, 1 % noise");
}

TEST(ModelFitTest, AStepWithFivePercentNoiseIsWithinFivePercentAndLWithinTwoPercent) {
  accuracy_over_seeds(kManipulator, 2.578, 1.0, 8.0, 4e-3, 0.05, 0.05, 0.02, 20, "FOPDT step, 5 % noise");
}

TEST(ModelFitTest, ExampleAsIntegratingPlantIsWithinTheSameBounds) {
  // The bump test: 20 s still (the operating point u_b is seen only while y is still), a pulse of
  // one dead time, then 24 s of y at rest at the new level. Noise relative to the rise K du L.
  accuracy_over_seeds(kExampleA, 0.1, 20.0, 60.0, 0.05, 0.01, 0.02, 0.01, 20, "IPDT pulse, 1 % noise", 8.0);
  accuracy_over_seeds(kExampleA, 0.1, 20.0, 60.0, 0.05, 0.05, 0.05, 0.02, 20, "IPDT pulse, 5 % noise", 8.0);
}

TEST(ModelFitTest, TheYamlIsAModelTheDaemonsConfigReads) {
  const Record r = step_record(kManipulator, 2.578, 1.0, 8.0, 4e-3, 0.01, 3);
  const ModelFit f = fit_model(r.u, r.y, r.ts, {});
  const std::string yaml = R"(loop: {rate_hz: 250}
bus: {transport: socketcan, interface: vcan0}
reference: {value: 0.8}
controller: {kind: astrom, lambda: 0.5, tau_s: 3.5136, output_limits: [-10, 10]}
)" + f.yaml() + "\n";
  const config::DaemonConfig c = config::parse_daemon_config(yaml, "t.yaml");
  EXPECT_EQ(c.controller.model.kind, control::ModelSpec::Kind::Fopdt);
  EXPECT_NEAR(c.controller.model.gain, f.gain.value, 1e-5 * f.gain.value);
  EXPECT_NEAR(c.controller.model.time_constant_s, f.time_constant.value, 1e-5 * f.time_constant.value);
  EXPECT_NEAR(c.controller.model.dead_time_s, f.dead_time.value, 1e-5 * f.dead_time.value);
}

TEST(ModelFitTest, AStructureThatMissesDynamicsShowsInTheResidualsAutocorrelation) {
  // A second-order plant fitted as FOPDT: coloured residuals (Ljung–Box Q far beyond χ²(20)'s 95 %);
  // the FOPDT truth with white noise: below it in about 95 % of the seeds.
  int white_seeds = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    const Record white = step_record(kManipulator, 2.578, 1.0, 8.0, 4e-3, 0.01, seed, 0.0);
    white_seeds += fit_model(white.u, white.y, white.ts, {}).residuals_white() ? 1 : 0;
  }
  EXPECT_GE(white_seeds, 34) << "of 40 (95 % expected; 34 is 3σ below 38)";
  control::ModelSpec m;
  m.kind = control::ModelSpec::Kind::Tf;
  m.num = {0.3103};
  m.den = {0.8681 * 0.3, 0.8681 + 0.3, 1.0};  // (0.8681 s + 1)(0.3 s + 1)
  control::PlantModel p(control::PlantModel::zoh(m.rational(), 0.5, 4e-3));
  std::vector<double> u, y;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nz(0.0, 0.008);
  for (int k = 0; k < 2000; ++k) {
    const double uk = k >= 250 ? 2.578 : 0.0;
    y.push_back(p.output() + nz(rng));
    u.push_back(uk);
    p.update(uk);
  }
  const ModelFit fc = fit_model(u, y, 4e-3, {});
  EXPECT_FALSE(fc.residuals_white()) << fc.report();
  EXPECT_GT(fc.ljung_box_q, 10 * 31.41) << fc.report();
  EXPECT_NE(fc.report().find("coloured"), std::string::npos) << fc.report();
}

TEST(ModelFitTest, ARecordThatCannotBeFittedSaysWhy) {
  std::vector<double> u(100, 1.0), y(100, 0.0);
  EXPECT_EQ(fit_model(u, y, 4e-3, {}).status, FitStatus::NoExcitation);
  EXPECT_EQ(fit_model(std::vector<double>(10, 1.0), std::vector<double>(10, 1.0), 4e-3, {}).status, FitStatus::BadRecord);
  EXPECT_EQ(fit_model(u, std::vector<double>(99, 0.0), 4e-3, {}).status, FitStatus::BadRecord);
  u[50] = 2.0;
  y[60] = std::nan("");
  EXPECT_EQ(fit_model(u, y, 4e-3, {}).status, FitStatus::BadRecord);
  y[60] = 0.0;
  EXPECT_EQ(fit_model(u, y, 0.0, {}).status, FitStatus::BadRecord);
}

}  // namespace
}  // namespace pdr::analysis

// fit_model: the model of an axis from a step record. The truth is the manipulator's FOPDT of the
// paper (K 0.3103, T 0.8681, L 0.8342) and example (a)'s IPDT (1/s e^{-8s}), simulated exactly at
// the samples, with white noise and the encoder's quantization; the expectations are the issue's
// accuracy bounds (1 % noise: K and T within 2 %, L within 1 % or one sample; 5 % noise: 5 % and 2 %)
// over seeds, with the spread printed, and σ checked against that spread.
#include "analysis/model_fit.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <cstdio>
#include <random>
#include <vector>

#include "config/daemon_config.hpp"
#include "control/plant_model.hpp"
#include "analysis/synthetic.hpp"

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
  int with_lines = 0;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Record r = step_record(tr, du, t_step, duration, ts, noise, static_cast<std::uint64_t>(seed), 1e-4, pulse_s);
    // As pdrd fits: lines searched for (white noise has none to find).
    const ModelFit f = fit_model(r.u, r.y, r.ts, {.structure = tr.s, .max_dead_time_s = 2.0 * tr.l, .find_lines = true});
    ASSERT_TRUE(f.status == FitStatus::Converged) << name << " seed " << seed << "\n" << f.report();
    with_lines += f.lines.empty() ? 0 : 1;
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
  std::printf(", L %+.4f s ± %.4f s (worst %.4f s, σ %.4f s); a line found in %d records\n", l.mean, l.sd, l.worst,
              ls.mean, with_lines);
  // A false line has a nominal chance of about 1e-6 per record (model_fit.hpp, find_lines).
  EXPECT_LE(with_lines, 1) << name << ": lines found in white noise";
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

/// The emulator's axis in a running loop (config/plant/manipulator.yaml's disturbance at the valve:
/// 0.5, 0.25, 0.15 at 0.23, 0.46, 0.69 Hz, phases shifted by `phase`, and its random part, an AR(1)
/// low-pass of 0.3 Hz and rms `noise_rms`): 25 s under a PI controller (SIMC, λ 2 s) at r = 0.8,
/// then the experiment as pdrd runs it — the lead at u0 (the mean of u over the last 4 s) for 3 s
/// and a step of 3 for 30 s. The encoder adds white noise of 1e-3 rms and rounds to 1e-4. The
/// record begins `warmup_s` before the lead, as the identifier's does.
struct LoopRecord {
  std::vector<double> u, y;
  double u0 = 0.0;
};
LoopRecord loop_record(std::uint64_t seed, double noise_rms, double warmup_s, double phase) {
  constexpr double ts = 4e-3, r = 0.8, kc = 0.8681 / (0.3103 * (2.0 + 0.8342)), ti = 0.8681;
  control::ModelSpec m;
  m.kind = control::ModelSpec::Kind::Fopdt;
  m.gain = kManipulator.k;
  m.time_constant_s = kManipulator.t;
  control::PlantModel plant(control::PlantModel::zoh(m.rational(), kManipulator.l, ts));
  test::Noise random_part(seed, noise_rms, 1.0 / ts, 0.3), encoder(seed + 1000, 1e-3, 1.0 / ts);
  const auto gear = [&](double t) {
    return 0.5 * std::sin(2 * std::numbers::pi * 0.23 * t + phase) +
           0.25 * std::sin(2 * std::numbers::pi * 0.46 * t + 0.5 + 2 * phase) +
           0.15 * std::sin(2 * std::numbers::pi * 0.69 * t + 1.2 + 3 * phase);
  };
  const int closed = static_cast<int>(25.0 / ts), lead = static_cast<int>(3.0 / ts), step = static_cast<int>(30.0 / ts);
  const int from = closed - static_cast<int>(std::lround(warmup_s / ts));
  LoopRecord rec;
  double integral = 0.0, u_sum = 0.0;
  for (int k = 0; k < closed + lead + step; ++k) {
    const double t = k * ts;
    const double y = std::round((plant.output() + encoder.next()) / 1e-4) * 1e-4;
    double u;
    if (k < closed) {
      integral += (r - y) * ts / ti;
      u = r / kManipulator.k + kc * (r - y + integral);
      if (k >= closed - static_cast<int>(4.0 / ts)) u_sum += u;
      if (k == closed - 1) rec.u0 = u_sum / (4.0 / ts);
    } else {
      u = k < closed + lead ? rec.u0 : rec.u0 + 3.0;
    }
    if (k >= from) {
      rec.u.push_back(u);
      rec.y.push_back(y);
    }
    plant.update(u + gear(t) + random_part.next());
  }
  return rec;
}

TEST(ModelFitTest, TheGearDisturbanceIsFittedWithTheModelFromTheLoopsOwnRecord) {
  // Without the random part: with the lines and the warm-up the structure is exact.
  const LoopRecord rec = loop_record(1, 0.0, 10.0, 0.0);
  FitSettings fs{.operating_u = rec.u0, .find_lines = true, .fit_from_s = 10.0};
  const ModelFit f = fit_model(rec.u, rec.y, 4e-3, fs);
  ASSERT_EQ(f.status, FitStatus::Converged) << f.report();
  std::printf("lines + warm-up: K %+.3f %%, T %+.3f %%, L %+.2f ms\n%s", 100 * rel(f.gain.value, kManipulator.k),
              100 * rel(f.time_constant.value, kManipulator.t), 1e3 * (f.dead_time.value - kManipulator.l),
              f.report().c_str());
  EXPECT_NEAR(f.gain.value, kManipulator.k, 0.003 * kManipulator.k);
  EXPECT_NEAR(f.time_constant.value, kManipulator.t, 0.005 * kManipulator.t);
  EXPECT_NEAR(f.dead_time.value, kManipulator.l, 0.004);  // one sample
  ASSERT_EQ(f.lines.size(), 3u) << f.report();
  for (double line : {0.23, 0.46, 0.69}) {
    EXPECT_TRUE(std::any_of(f.lines.begin(), f.lines.end(), [&](const FittedLine& l) {
      return std::abs(l.frequency_hz - line) < 1e-3 && l.found;
    })) << line << " Hz not found\n" << f.report();
  }
  // The same record without the lines: biased by the disturbance, as the emulator's first run was.
  fs.find_lines = false;
  const ModelFit plain = fit_model(rec.u, rec.y, 4e-3, fs);
  const double plain_worst =
      std::max({std::abs(rel(plain.gain.value, kManipulator.k)), std::abs(rel(plain.time_constant.value, kManipulator.t)),
                std::abs(rel(plain.dead_time.value, kManipulator.l))});
  std::printf("without lines: K %+.2f %%, T %+.2f %%, L %+.2f %%\n", 100 * rel(plain.gain.value, kManipulator.k),
              100 * rel(plain.time_constant.value, kManipulator.t), 100 * rel(plain.dead_time.value, kManipulator.l));
  EXPECT_GT(plain_worst, 0.05) << plain.report();
  // With the lines but without the loop's record before the experiment (it starts at the lead, as
  // if the axis had rested at u0): the switch from the loop's u to u0 is not in the model.
  const LoopRecord bare = loop_record(1, 0.0, 0.0, 0.0);
  const ModelFit nowarm = fit_model(bare.u, bare.y, 4e-3, {.operating_u = bare.u0, .find_lines = true});
  std::printf("lines, no warm-up: K %+.3f %%, T %+.3f %%, L %+.2f ms\n", 100 * rel(nowarm.gain.value, kManipulator.k),
              100 * rel(nowarm.time_constant.value, kManipulator.t), 1e3 * (nowarm.dead_time.value - kManipulator.l));
  // Worse than with the warm-up's bounds above (measured: K +1.0 %, L −8.9 ms).
  EXPECT_TRUE(std::abs(rel(nowarm.gain.value, kManipulator.k)) > 0.003 || std::abs(nowarm.dead_time.value - kManipulator.l) > 0.004)
      << nowarm.report();
}

TEST(ModelFitTest, UnderTheGearsRandomPartTheLinesStillHelpAndSigmaWidens) {
  // The emulator's random part (0.1 rms below 0.3 Hz at the valve) overlaps the step response's
  // band: no fit removes it, and it is not white. What must hold: the lines are still found and
  // the fit with them is better than without; the σ reported allows for the correlation (it is
  // above the white σ). What does not (measured, docs/commissioning.md): σ covering the spread —
  // about a third of the errors lie beyond 3σ, because the nuisance parameters take up part of
  // the few degrees of freedom such a noise has in 33 s.
  std::vector<double> ek, et, el;
  double with_t = 0.0, with_l = 0.0, plain_t = 0.0, plain_l = 0.0;
  int within3 = 0, within6 = 0, cases = 0;
  constexpr int kSeeds = 8;
  for (std::uint64_t seed = 1; seed <= kSeeds; ++seed) {
    const LoopRecord rec = loop_record(seed, 0.1, 10.0, 0.7 * static_cast<double>(seed));
    FitSettings fs{.operating_u = rec.u0, .find_lines = true, .fit_from_s = 10.0};
    const ModelFit f = fit_model(rec.u, rec.y, 4e-3, fs);
    ASSERT_EQ(f.status, FitStatus::Converged) << f.report();
    EXPECT_FALSE(f.residuals_white()) << f.report();
    EXPECT_GT(f.sigma_factor, 1.5) << f.report();
    EXPECT_TRUE(std::any_of(f.lines.begin(), f.lines.end(),
                            [](const FittedLine& l) { return std::abs(l.frequency_hz - 0.23) < 2e-3; }))
        << "seed " << seed << ": the fundamental not found\n" << f.report();
    fs.find_lines = false;
    const ModelFit plain = fit_model(rec.u, rec.y, 4e-3, fs);
    ek.push_back(rel(f.gain.value, kManipulator.k));
    et.push_back(rel(f.time_constant.value, kManipulator.t));
    el.push_back(f.dead_time.value - kManipulator.l);
    with_t += std::abs(et.back()) / kSeeds;
    with_l += std::abs(el.back()) / kSeeds;
    plain_t += std::abs(rel(plain.time_constant.value, kManipulator.t)) / kSeeds;
    plain_l += std::abs(plain.dead_time.value - kManipulator.l) / kSeeds;
    std::printf("seed %d: K %+.2f %% (σ %.2f %%), T %+.2f %% (σ %.2f %%), L %+.1f ms (σ %.1f ms), σ ×%.1f over %d lags, "
                "%zu lines; without lines T %+.2f %%, L %+.1f ms\n",
                static_cast<int>(seed), 100 * ek.back(), 100 * f.gain.sigma / kManipulator.k, 100 * et.back(),
                100 * f.time_constant.sigma / kManipulator.t, 1e3 * el.back(), 1e3 * f.dead_time.sigma,
                f.sigma_factor, f.sigma_lags, f.lines.size(), 100 * rel(plain.time_constant.value, kManipulator.t),
                1e3 * (plain.dead_time.value - kManipulator.l));
    for (const auto& [err, sigma] : {std::pair{ek.back() * kManipulator.k, f.gain.sigma},
                                     std::pair{et.back() * kManipulator.t, f.time_constant.sigma},
                                     std::pair{el.back(), f.dead_time.sigma}}) {
      ++cases;
      within3 += std::abs(err) <= 3.0 * sigma ? 1 : 0;
      within6 += std::abs(err) <= 6.0 * sigma ? 1 : 0;
    }
  }
  const Spread k = spread(ek), t = spread(et), l = spread(el);
  std::printf("%d seeds: K %+.2f %% ± %.2f %%, T %+.2f %% ± %.2f %%, L %+.1f ms ± %.1f ms; |T| %.2f %%, |L| %.1f ms "
              "(without lines %.2f %%, %.1f ms); %d of %d errors within 3σ, %d within 6σ\n",
              kSeeds, 100 * k.mean, 100 * k.sd, 100 * t.mean, 100 * t.sd, 1e3 * l.mean, 1e3 * l.sd, 100 * with_t,
              1e3 * with_l, 100 * plain_t, 1e3 * plain_l, within3, cases, within6);
  EXPECT_LT(with_t, plain_t);
  EXPECT_LT(with_l, plain_l);
  EXPECT_EQ(within6, cases);
  EXPECT_GE(2 * within3, cases);  // measured 17 of 24: about a third beyond 3σ (the test's comment)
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

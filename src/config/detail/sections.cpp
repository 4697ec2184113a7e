#include "config/detail/sections.hpp"

#include <arpa/inet.h>

#include <cmath>
#include <complex>
#include <net/if.h>

#include "control/controller.hpp"
#include "control/discretize.hpp"
#include "control/tuning.hpp"
#include "control/u2_path.hpp"
#include "control/plant_model.hpp"

namespace pdr::config::detail {

double zero_or(const Loader& ld, const Field& f, double lo, double hi, const std::string& unit) {
  const Range r{lo, hi, false, false, unit};
  const std::string allowed = "0, or " + r.text();
  const auto v = ld.parse_double(f.node);
  if (!v) ld.fail(f, "expected a number", allowed);
  if (*v != 0.0 && !r.contains(*v)) ld.fail(f, "out of range", allowed);
  return *v;
}

namespace {

// |v| within [lo, hi] (either sign), for gains.
double magnitude_in(const Loader& ld, const Field& f, double lo, double hi, const std::string& what) {
  const std::string allowed = "|" + what + "| in [" + fmt(lo) + ", " + fmt(hi) + "], either sign";
  const auto v = ld.parse_double(f.node);
  if (!v) ld.fail(f, "expected a number", allowed);
  if (!(std::abs(*v) >= lo && std::abs(*v) <= hi)) ld.fail(f, "out of range", allowed);
  return *v;
}

// Roots of a tf model at the origin (an integrator, a differentiator: a trailing zero coefficient)
// or with time constants 1/|s| that an fopdt's time_constant_s could have. A root merely near the
// origin (den [0.5, 10, 1e-12]) is a lag of 1e13 s, not an integrator.
void check_roots(const Loader& ld, const Field& f, const std::vector<double>& coefficients,
                 std::vector<std::complex<double>> roots, const char* what) {
  std::size_t at_origin = 0;
  for (auto c = coefficients.rbegin(); c != coefficients.rend() && *c == 0.0; ++c) ++at_origin;
  std::sort(roots.begin(), roots.end(), [](auto a, auto b) { return std::abs(a) < std::abs(b); });
  for (std::size_t i = std::min(at_origin, roots.size()); i < roots.size(); ++i) {
    const std::complex<double> r = roots[i];
    const double m = std::abs(r);
    if (!(m >= 1.0 / kMaxTimeConstantS && m <= 1.0 / kMinTimeConstantS))
      ld.fail(f, std::string("a ") + what + " at s = " + fmt(r.real()) + (r.imag() != 0.0 ? " + " + fmt(r.imag()) + "j" : "") +
                     ", time constant 1/|s| = " + fmt(1.0 / m) + " s",
              std::string(what) + "s at s = 0 or with 1/|s| in [" + fmt(kMinTimeConstantS) + ", " +
                  fmt(kMaxTimeConstantS) + "] s, as an fopdt's time_constant_s");
  }
}

}  // namespace

control::ModelSpec parse_model(const Loader& ld, const Field& f, double ts_s) {
  const std::string kinds = "fopdt, ipdt, tf";
  if (!f.node.IsMap()) ld.fail(f, "expected a map", "{kind: fopdt|ipdt|tf, ...}");
  const Field kind_f = ld.require(f, "kind", kinds);
  const std::string kind = ld.string(kind_f, kinds);
  control::ModelSpec m;
  // L: 0 (none), or from 1 us (less is no delay at any rate) to what the input history holds.
  auto dead_time = [&] {
    const std::string key = "dead_time_s";
    const Field d = ld.require(f, key, "0, or [" + fmt(kMinTimeConstantS) + ", ...] s");
    return zero_or(ld, d, kMinTimeConstantS, kMaxDeadTimeSamples * ts_s,
                   "s, at most 2^20 samples: the model's input history");
  };
  if (kind == "fopdt" || kind == "ipdt") {
    ld.expect_map(f, {"kind", "gain", "time_constant_s", "dead_time_s"});
    m.kind = kind == "fopdt" ? control::ModelSpec::Kind::Fopdt : control::ModelSpec::Kind::Ipdt;
    m.gain = magnitude_in(ld, ld.require(f, "gain", "a finite non-zero number"), kMinGain, kMaxGain, "K");
    m.time_constant_s = ld.number(f, "time_constant_s", Range{kMinTimeConstantS, kMaxTimeConstantS, false, false, "s"});
    m.dead_time_s = dead_time();
  } else if (kind == "tf") {
    ld.expect_map(f, {"kind", "num", "den", "dead_time_s"});
    m.kind = control::ModelSpec::Kind::Tf;
    const std::string poly = "a list of numbers, descending powers of s, leading coefficient non-zero";
    const Field num = ld.require(f, "num", poly);
    const Field den = ld.require(f, "den", poly);
    m.num = ld.numbers(num, poly);
    m.den = ld.numbers(den, poly);
    if (m.num.empty() || (m.num.size() > 1 && m.num.front() == 0.0) ||
        std::all_of(m.num.begin(), m.num.end(), [](double v) { return v == 0.0; }))
      ld.fail(num, "invalid numerator", poly + ", not all zero");
    if (m.den.empty() || m.den.front() == 0.0) ld.fail(den, "invalid denominator", poly);
    if (m.den.size() > static_cast<std::size_t>(control::kMaxOrder) + 1)
      ld.fail(den, "order " + std::to_string(m.den.size() - 1) + " is too high",
              "order <= " + std::to_string(control::kMaxOrder));
    if (m.num.size() >= m.den.size())
      ld.fail(num, "G(s) must be strictly proper", "deg num < deg den = " + std::to_string(m.den.size() - 1));
    for (const Field* p : {&num, &den}) {
      const std::vector<double>& c = p == &num ? m.num : m.den;
      for (std::size_t i = 0; i < c.size(); ++i)
        if (c[i] != 0.0 && !(std::abs(c[i]) >= kMinCoefficient && std::abs(c[i]) <= kMaxCoefficient))
          ld.fail(Field{p->node[i], p->path + "." + std::to_string(i)}, "out of range",
                  "0, or |c| in [" + fmt(kMinCoefficient) + ", " + fmt(kMaxCoefficient) + "]");
    }
    const control::TransferFunction g{m.num, m.den};
    check_roots(ld, num, m.num, g.zeros(), "zero");
    check_roots(ld, den, m.den, g.poles(), "pole");
    m.dead_time_s = dead_time();
  } else {
    ld.fail(kind_f, "unknown model kind", kinds);
  }
  // The same check the simulator's ZOH discretization makes, reported against this key; and the ZOH
  // must be finite: an unstable pole p with p Ts beyond ~700 overflows e^{A Ts} (den [-1e-5, 10, 0]
  // has one at +1e6 rad/s), which the plant model then refused naming no key.
  try {
    const control::PlantModel::Params zoh = control::PlantModel::zoh(m.rational(), m.dead_time_s, ts_s);
    bool finite = true;
    for (double v : zoh.phi) finite = finite && std::isfinite(v);
    for (double v : zoh.gamma0) finite = finite && std::isfinite(v);
    for (double v : zoh.gamma1) finite = finite && std::isfinite(v);
    if (!finite)
      ld.fail(f, "its zero-order-hold discretization at Ts = " + fmt(ts_s) + " s overflows (an unstable pole grows "
                 "beyond the double range within one sample)",
              "a stable-or-integrating strictly proper G(s), or unstable poles slower than Ts");
  } catch (const std::invalid_argument& ex) {
    ld.fail(f, std::string("not a valid model: ") + ex.what(), "a stable-or-integrating strictly proper G(s)");
  }
  return m;
}

ReferenceSpec parse_reference(const Loader& ld, const Field& f, double last_at_s, const std::string& at_unit,
                              const std::vector<std::string>& extra_keys, bool steps_optional) {
  std::vector<std::string> keys = {"value", "at_s", "steps", "rate_limit_per_s", "accel_limit_per_s2"};
  keys.insert(keys.end(), extra_keys.begin(), extra_keys.end());
  ld.expect_map(f, keys);
  ReferenceSpec spec;
  // The profile's limits: > 0 up to the signal bound per second (absent: none, the paper's steps).
  spec.rate_limit_per_s =
      ld.number_or(f, "rate_limit_per_s", Range{0.0, kMaxSignal, true, false, "plant-output units/s"}, kInf);
  spec.accel_limit_per_s2 =
      ld.number_or(f, "accel_limit_per_s2", Range{0.0, kMaxSignal, true, false, "plant-output units/s²"}, kInf);
  if (steps_optional && !Loader::child(f, "steps") && !Loader::child(f, "value") && !Loader::child(f, "at_s"))
    return spec;
  const Range at = Range{0.0, last_at_s, false, true, at_unit};
  // Plant-output units: beyond 1e9 a unit error (and r - y, C's integrator, ISE overflow long before
  // the double range: r = 1e308 made u and the metrics inf).
  const Range signal{-kMaxSignal, kMaxSignal, false, false, "plant-output units"};
  std::vector<control::ReferenceSchedule::Step>& out = spec.steps;
  if (auto steps = Loader::child(f, "steps")) {
    if (Loader::child(f, "value") || Loader::child(f, "at_s"))
      ld.fail(f, "give either value/at_s or steps, not both", "{value, at_s} or {steps: [{at_s, value}, ...]}");
    const auto items = ld.sequence(*steps, "a non-empty list of {at_s, value}");
    if (items.empty()) ld.fail(*steps, "empty list", "a non-empty list of {at_s, value}");
    for (const Field& item : items) {
      ld.expect_map(item, {"at_s", "value"});
      control::ReferenceSchedule::Step s{ld.number(item, "at_s", at), ld.number(item, "value", signal)};
      if (!out.empty() && !(s.at_s > out.back().at_s))
        ld.fail(*Loader::child(item, "at_s"), "not after the previous step's " + fmt(out.back().at_s) + " s",
                "strictly increasing at_s");
      out.push_back(s);
    }
  } else {
    control::ReferenceSchedule::Step step;
    step.at_s = ld.number_or(f, "at_s", at, step.at_s);
    step.value = ld.number(f, "value", signal);
    out.push_back(step);
  }
  return spec;
}

plant::Disturbance::Params parse_disturbance(const Loader& ld, const Field& f, double ts_s, double duration_s,
                                             const std::vector<std::string>& extra_keys) {
  plant::Disturbance::Params d;
  d.ts_s = ts_s;
  if (f.node.IsNull()) return d;
  std::vector<std::string> keys = {"harmonics", "steps", "noise"};
  keys.insert(keys.end(), extra_keys.begin(), extra_keys.end());
  ld.expect_map(f, keys);
  const double nyquist = 0.5 / ts_s;
  if (auto h = Loader::child(f, "harmonics")) {
    for (const Field& item : ld.sequence(*h, "a list of {amplitude, frequency_hz, phase_rad, from_s, to_s}")) {
      ld.expect_map(item, {"amplitude", "frequency_hz", "phase_rad", "from_s", "to_s"});
      plant::Disturbance::Harmonic x;
      // Plant-input units, as the steps and the noise: up to 1e9 (the reference's bound).
      x.amplitude = ld.number(item, "amplitude", Range{0.0, kMaxSignal, false, false, "plant-input units; phase_rad: 3.14159 flips the sign"});
      x.frequency_hz = ld.number(item, "frequency_hz", Range{0.0, nyquist, true, true, "Hz, below Nyquist"});
      x.phase_rad = ld.number_or(item, "phase_rad", any("rad"), x.phase_rad);
      x.from_s = ld.number_or(item, "from_s", Range{0.0, duration_s, false, false, "s, start of the active window"}, x.from_s);
      x.to_s = ld.number_or(item, "to_s", Range{x.from_s, kInf, true, false, "s, after from_s"}, x.to_s);
      d.harmonics.push_back(x);
    }
  }
  if (auto s = Loader::child(f, "steps")) {
    for (const Field& item : ld.sequence(*s, "a list of {at_s, value}")) {
      ld.expect_map(item, {"at_s", "value"});
      plant::Disturbance::Step x;
      x.at_s = ld.number(item, "at_s", Range{0.0, duration_s, false, false, "s, within the simulation"});
      x.value = ld.number(item, "value", Range{-kMaxSignal, kMaxSignal, false, false, "plant-input units"});
      d.steps.push_back(x);
    }
  }
  if (auto n = Loader::child(f, "noise")) {
    ld.expect_map(*n, {"rms", "bandwidth_hz", "seed"});
    d.noise.rms = ld.number(*n, "rms", Range{0.0, kMaxSignal, false, false, "plant-input units"});
    d.noise.bandwidth_hz = ld.number(*n, "bandwidth_hz", Range{0.0, nyquist, true, false, "Hz, up to Nyquist"});
    if (auto seed = Loader::child(*n, "seed")) d.noise.seed = ld.unsigned_integer(*seed);
  }
  return d;
}

void parse_retuner(const Loader& ld, const Field& f, double ts_s, analysis::Retuner::Params& r, double& fade_s) {
  ld.expect_map(f, {"decimation", "window_s", "min_window_s", "segment_s", "update_period_s", "settle_s", "fade_s",
                    "min_frequency_hz", "max_frequency_hz", "line_threshold", "min_confidence", "residual_target",
                    "confirmations"});
  analysis::PeriodEstimator::Params& e = r.estimator;
  if (auto d = Loader::child(f, "decimation")) {
    const std::uint64_t v = ld.unsigned_integer(*d);
    if (v < 1 || v > 100000) ld.fail(*d, "out of range", "an integer from 1 to 100000");
    r.decimation = static_cast<int>(v);
  }
  // The analysis runs at the sample rate / decimation (by default to ~25 Hz, as the Retuner
  // derives it); its buffers are sized in those samples. A Welch segment needs 16 samples to have a
  // spectrum, and the longest window is 2^20 samples: its periodogram is zero-padded 4x, a 2^22-point
  // FFT (~100 MiB with the window's copy). window_s = 1e308 overflowed that size to 0 ("FFT length
  // must be >= 2" at best), segment_s = 1e-308 gave a 0-point FFT.
  const int decimation = analysis::Retuner::decimation_for(r, ts_s);
  const double rate = 1.0 / (ts_s * decimation);
  constexpr double kMaxWindowSamples = 1 << 20;
  const double longest = kMaxWindowSamples / rate;
  const std::string at = "the analysis runs at " + fmt(rate) + " Hz (sample rate / decimation)";
  const Range samples{16.0 / rate, longest, false, false,
                      "s, 16 to 2^20 analysis samples (the periodogram's FFT is 4x that); " + at};
  const auto seg_f = Loader::child(f, "segment_s");
  const auto min_f = Loader::child(f, "min_window_s");
  const auto win_f = Loader::child(f, "window_s");
  e.segment_s = ld.number_or(f, "segment_s", samples, e.segment_s);
  r.min_window_s = ld.number_or(f, "min_window_s", samples, r.min_window_s);
  r.window_s = ld.number_or(f, "window_s", samples, r.window_s);
  // segment_s <= min_window_s <= window_s, a default included (segment_s = 100 s against the default
  // min_window_s of 25 s passed, and the retuner refused it): a key given is named, and a default
  // is marked as one.
  auto value = [](const char* key, double v, bool given) {
    return std::string(key) + " = " + fmt(v) + " s" + (given ? "" : " (default)");
  };
  if (!(e.segment_s <= r.min_window_s))
    ld.fail(seg_f ? *seg_f : *min_f, value("segment_s", e.segment_s, seg_f.has_value()) + " is longer than " +
                                         value("min_window_s", r.min_window_s, min_f.has_value()),
            "segment_s <= min_window_s <= window_s");
  if (!(r.min_window_s <= r.window_s))
    ld.fail(min_f ? *min_f : *win_f, value("min_window_s", r.min_window_s, min_f.has_value()) + " is longer than " +
                                         value("window_s", r.window_s, win_f.has_value()),
            "segment_s <= min_window_s <= window_s");
  // At least one analysis per window, else data are dropped unanalysed.
  r.update_period_s = ld.number_or(f, "update_period_s", Range{ts_s, r.window_s, false, false, "s, from Ts to window_s"}, r.update_period_s);
  // A settling or a cross-fade of more than an hour would never end in a run of the axis.
  r.settle_s = ld.number_or(f, "settle_s", Range{0.0, 3600.0, false, false, "s"}, r.settle_s);
  fade_s = ld.number_or(f, "fade_s", Range{ts_s, 3600.0, false, false, "s"}, fade_s);
  // Lines are looked for up to 0.45 x the analysis rate (the estimator's limit: the decimator's
  // transition band is above); max_frequency_hz defaults to 0.4 x.
  const double top = 0.45 * rate;
  const auto max_f = Loader::child(f, "max_frequency_hz");
  e.min_frequency_hz = ld.number_or(
      f, "min_frequency_hz",
      Range{0.0, max_f ? top : 0.4 * rate, true, true,
            "Hz, below max_frequency_hz" + std::string(max_f ? "" : " (default 0.4 x the analysis rate)") + "; " + at},
      e.min_frequency_hz);
  // Absent: the estimator's own default (0, i.e. 0.4 x the analysis rate), which the range of
  // min_frequency_hz above already lies below.
  if (max_f)
    e.max_frequency_hz = ld.number(*max_f, Range{e.min_frequency_hz, top, true, false,
                                                "Hz, > min_frequency_hz, <= 0.45 x the analysis rate; " + at});
  e.line_threshold = ld.number_or(f, "line_threshold", greater(1.0, "x the local noise floor"), e.line_threshold);
  r.min_confidence = ld.number_or(f, "min_confidence", Range{0.0, 1.0, true, false, ""}, r.min_confidence);
  e.residual_target = ld.number_or(f, "residual_target", Range{0.0, 1.0, true, false, ""}, e.residual_target);
  if (auto c = Loader::child(f, "confirmations")) {
    const std::uint64_t v = ld.unsigned_integer(*c);
    if (v < 1 || v > 100) ld.fail(*c, "out of range", "an integer from 1 to 100");
    r.confirmations = static_cast<int>(v);
  }
}

namespace {

// The e history as the design sizes it (U2Path::history_s: tau, the lead tap and kWarmTerms comb
// periods 2 max_sigma for the warm start, plus a chunk), in samples as DelayLine counts them.
double history_samples(double max_tau_s, double l_s, double ts_s) {
  const double max_sigma = 0.5 * (l_s + max_tau_s) + ts_s;
  return std::ceil(control::U2Path::history_s(max_tau_s, max_sigma, ts_s) / ts_s) + 3.0;
}

// The largest max_tau_s whose e history fits in kMaxHistorySamples (a sample of margin for ceil).
double max_tau_fitting(double l_s, double ts_s) {
  constexpr double k = control::U2Path::kWarmTerms;
  constexpr double chunk = control::U2Path::kWarmChunk + 4;
  return ((kMaxHistorySamples - 5.0) * ts_s - k * l_s - (2.0 * k + chunk) * ts_s) / (1.0 + k);
}

std::string mib(double samples) { return fmt(samples * 8.0 / (1 << 20)) + " MiB"; }

}  // namespace

control::Design parse_controller(const Loader& ld, const Field& f, double ts_s, const control::ModelSpec& model,
                                 const std::string& model_key, analysis::Retuner::Params& retuner) {
  ld.expect_map(f, {"kind", "lambda", "beta", "phi", "tau_s", "q", "lowpass_time_constant_s", "output_limits",
                    "rate_limit_per_s", "derivative_filter_s", "max_tau_s", "pi", "retuner"});
  control::Design d;
  d.ts_s = ts_s;
  d.model = model;
  const std::string kinds = "pi, smith, astrom, proposed, proposed-lag";
  if (auto k = Loader::child(f, "kind")) {
    const auto kind = control::parse_controller_kind(ld.string(*k, kinds));
    if (!kind) ld.fail(*k, "unknown controller kind", kinds);
    d.kind = *kind;
  }
  // lambda, beta, phi, T_F, gamma and the pi times are time constants of the loop's filters: the
  // physical bounds of sections.hpp (kMinTimeConstantS..kMaxTimeConstantS); phi, T_F and td_s may be
  // 0 (the filter is left out), a positive value below 1 us is none at any sample rate but puts a
  // pole at -1/phi that the design's Tustin map cannot represent.
  const Range time_constant{kMinTimeConstantS, kMaxTimeConstantS, false, false, "s"};
  d.lambda_s = ld.number(f, "lambda", Range{kMinTimeConstantS, kMaxTimeConstantS, false, false,
                                            "s, C = Pm^-1/(lambda s), eq. 9"});
  d.beta_s = ld.number_or(f, "beta", Range{0.5 * ts_s, kMaxTimeConstantS, true, false, "s, > Ts/2, eq. 14"}, d.beta_s);
  if (auto phi = Loader::child(f, "phi")) d.phi_s = zero_or(ld, *phi, kMinTimeConstantS, kMaxTimeConstantS, "s, eq. 16");

  const Range tau_range = at_least(ts_s, "s, >= Ts; eq. 26: k/f0 - L");
  const Field tau = ld.require(f, "tau_s", tau_range.text());
  const bool automatic = tau.node.IsScalar() && tau.node.Scalar() == "auto";
  if (automatic) {
    d.tau_s = std::numeric_limits<double>::quiet_NaN();  // found online by the retuner
  } else {
    d.tau_s = ld.number(tau, tau_range);
  }
  if (auto rt = Loader::child(f, "retuner")) {
    if (!automatic) ld.fail(*rt, "retuner settings need tau_s: auto", "omit retuner, or set tau_s: auto");
    parse_retuner(ld, *rt, ts_s, retuner, d.switch_fade_s);
  }

  if (auto q = Loader::child(f, "q")) {
    ld.expect_map(*q, {"a", "b", "sigma_s"});
    d.q_a = ld.number_or(*q, "a", greater(0.0, "eq. 29, 2a + b = 1"), d.q_a);
    d.q_b = ld.number_or(*q, "b", Range{0.0, 1.0, false, true, "eq. 29, 2a + b = 1"}, d.q_b);
    if (std::abs(2.0 * d.q_a + d.q_b - 1.0) > 1e-9)
      ld.fail(*q, "2a + b = " + fmt(2.0 * d.q_a + d.q_b) + ", must be 1 (eq. 31)",
              "a and b with 2a + b = 1, e.g. {a: 0.25, b: 0.5}");
    if (auto sigma = Loader::child(*q, "sigma_s")) {
      if (automatic) ld.fail(*sigma, "sigma_s is found online with tau_s: auto", "omit sigma_s");
      const double want = 0.5 * (model.dead_time_s + d.tau_s);
      d.sigma_s = ld.number(*sigma, greater(0.0));
      if (std::abs(2.0 * d.sigma_s - (model.dead_time_s + d.tau_s)) > ts_s + 1e-12)
        ld.fail(*sigma, "must equal (L + tau_s)/2 = " + fmt(want) + " s (eq. 32), within Ts/2",
                "[" + fmt(want - 0.5 * ts_s) + ", " + fmt(want + 0.5 * ts_s) + "] s, or omit it");
    }
  }
  const auto lowpass = Loader::child(f, "lowpass_time_constant_s");
  d.lowpass_time_constant_s =
      lowpass ? zero_or(ld, *lowpass, kMinTimeConstantS, kMaxTimeConstantS, "s, 0 = no F_LP") : d.lowpass_time_constant_s;
  if (auto lim = Loader::child(f, "output_limits")) {
    const std::string allowed = "[lo, hi] with lo < hi, each within ±" + fmt(kMaxSignal) + " (controller units)";
    const auto v = ld.numbers(*lim, allowed);
    if (v.size() != 2 || !(v[0] < v[1]) || !(std::abs(v[0]) <= kMaxSignal && std::abs(v[1]) <= kMaxSignal))
      ld.fail(*lim, "invalid limits", allowed);
    d.limits.u_min = v[0];
    d.limits.u_max = v[1];
  }
  // A rate limit below 1e-9 units/s freezes the output for good, one above 1e12 units/s is none.
  if (auto r = Loader::child(f, "rate_limit_per_s"))
    d.limits.rate_max_per_s = ld.number(*r, Range{1e-9, 1e12, false, false, "units/s"});
  if (auto g = Loader::child(f, "derivative_filter_s")) d.derivative_filter_s = ld.number(*g, time_constant);

  // The e history is sized from max_tau_s (or its default from L and tau_s): bounded in memory,
  // and the message names the model's dead time, which the history also holds eight times.
  const double l = model.dead_time_s;
  const double fit = max_tau_fitting(l, ts_s);
  const std::string with_l = " with L = " + model_key + ".dead_time_s = " + fmt(l) + " s at Ts = " + fmt(ts_s) + " s";
  const std::string bound = "an e history (tau and 8 comb periods for the warm start) of at most 2^24 samples (" +
                            mib(kMaxHistorySamples) + ")";
  if (auto mt = Loader::child(f, "max_tau_s")) {
    // With tau_s: auto the retuner looks for tau in [Ts, max_tau_s]: that range must not be empty.
    const double lo = automatic ? ts_s : d.tau_s;
    if (fit < lo)  // (with L <= 2^20 samples, eight of them always leave room: defence in depth)
      ld.fail(*mt, "no e history with max_tau_s >= " + fmt(lo) + " s fits" + with_l,
              bound + ": a shorter " + model_key + ".dead_time_s or a lower sample rate");
    d.max_tau_s = ld.number(*mt, Range{lo, fit, automatic, false,
                                       std::string(automatic ? "s, > Ts (the retuner's tau range is [Ts, max_tau_s]); "
                                                             : "s, >= tau_s; ") + bound + with_l});
  } else if (const double need = history_samples(d.max_tau_or_default(), l, ts_s); need > kMaxHistorySamples) {
    ld.fail(tau, "the default max_tau_s = max(2 (L + tau_s), 10 s, tau_s + 1 s) = " + fmt(d.max_tau_or_default()) +
                     " s needs an e history of " + fmt(need) + " samples (" + mib(need) + ")" + with_l,
            bound + (fit >= ts_s ? ": max_tau_s <= " + fmt(fit) + " s (set it, or a smaller tau_s)"
                                 : ": a shorter " + model_key + ".dead_time_s or a lower sample rate"));
  }
  // The kind configured here (pdr-sim --controller may substitute another, whose refusal is a row of
  // its table): proposed-lag reads e at tau - T_F, so tau must reach T_F, and the retuner looks for
  // tau in [T_F + Ts, max_tau_s].
  if (d.kind == control::ControllerKind::ProposedLag) {
    if (!automatic && d.tau_s < d.lowpass_time_constant_s)
      ld.fail(tau, "proposed-lag reads e at tau_s - lowpass_time_constant_s",
              ">= lowpass_time_constant_s = " + fmt(d.lowpass_time_constant_s) + " s");
    if (automatic && !(d.lowpass_time_constant_s + ts_s < d.max_tau_or_default()))
      ld.fail(Loader::child(f, "max_tau_s") ? *Loader::child(f, "max_tau_s") : lowpass ? *lowpass : f,
              "proposed-lag with tau_s: auto looks for tau in [T_F + Ts, max_tau_s]: T_F = " +
                  fmt(d.lowpass_time_constant_s) + " s, max_tau_s = " + fmt(d.max_tau_or_default()) + " s",
              "lowpass_time_constant_s < max_tau_s - Ts");
  }
  if (auto pi = Loader::child(f, "pi")) {
    ld.expect_map(*pi, {"kp", "ti_s", "td_s", "tau_c_s"});
    // kp up to 1000 x the SIMC gain of this model (the tuning that leaves a gain margin of ~3): beyond,
    // the pi loop is unstable beyond doubt, and its argument-principle count would have to sweep
    // |C Pm| > 0.2 up to ~5 kp K/T rad/s (kp = 1e5 on example (c): "count_rhp_zeros: inconclusive").
    double kp_max = kMaxGain;
    std::string kp_unit;
    try {
      const double simc = control::simc_pi(model, std::numeric_limits<double>::quiet_NaN()).kp;
      if (std::isfinite(simc) && simc > 0.0 && 1e3 * simc < kp_max) {
        kp_max = 1e3 * simc;
        kp_unit = "at most 1000 x the SIMC gain " + fmt(simc) + " of this model";
      }
    } catch (const std::invalid_argument&) {
      // A model SIMC cannot reduce: the absolute bound only.
    }
    d.pi.kp = ld.number_or(*pi, "kp", Range{kMinGain, kp_max, false, false, kp_unit}, d.pi.kp);
    d.pi.ti_s = ld.number_or(*pi, "ti_s", time_constant, d.pi.ti_s);
    if (auto td = Loader::child(*pi, "td_s")) d.pi.td_s = zero_or(ld, *td, kMinTimeConstantS, kMaxTimeConstantS, "s");
    d.pi.tau_c_s = ld.number_or(*pi, "tau_c_s", time_constant, d.pi.tau_c_s);
  }
  return d;
}

std::uint64_t parse_integer(const Loader& ld, const Field& f, std::uint64_t lo, std::uint64_t hi) {
  const std::string allowed = "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (decimal or 0x hex)";
  if (!f.node.IsScalar() || f.node.Tag() == "!") ld.fail(f, "expected an integer", allowed);
  ld.check_tag(f, {"int"}, allowed);
  std::string_view s = f.node.Scalar();
  int base = 10;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    s.remove_prefix(2);
    base = 16;
  }
  std::uint64_t v = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v, base);
  if (s.empty() || ec != std::errc() || ptr != s.data() + s.size()) ld.fail(f, "expected an integer", allowed);
  if (v < lo || v > hi) ld.fail(f, "out of range", allowed);
  return v;
}

bool parse_bool(const Loader& ld, const Field& f) {
  if (f.node.IsScalar() && f.node.Tag() != "!") {
    ld.check_tag(f, {"bool"}, "true or false");
    const std::string& s = f.node.Scalar();
    if (s == "true") return true;
    if (s == "false") return false;
  }
  ld.fail(f, "expected a boolean", "true or false");
}

namespace {

// "a.b.c.d:port" or "a.b.c.d" (port from the default).
void parse_endpoint(const Loader& ld, const Field& f, std::string& address, std::uint16_t& port,
                    std::uint16_t default_port) {
  const std::string allowed = "\"a.b.c.d:port\" (IPv4, port 1..65535)";
  const std::string text = ld.string(f, allowed);
  const std::size_t colon = text.rfind(':');
  address = text.substr(0, colon);
  in_addr probe{};
  if (address.empty() || ::inet_pton(AF_INET, address.c_str(), &probe) != 1) ld.fail(f, "not an IPv4 address", allowed);
  if (colon == std::string::npos) {
    port = default_port;
    return;
  }
  const std::string p = text.substr(colon + 1);
  unsigned v = 0;
  const auto [ptr, ec] = std::from_chars(p.data(), p.data() + p.size(), v);
  if (p.empty() || ec != std::errc() || ptr != p.data() + p.size() || v < 1 || v > 65535)
    ld.fail(f, "invalid port", allowed);
  port = static_cast<std::uint16_t>(v);
}

// One signal's placement inside a frame whose id the caller sets.
void parse_signal(const Loader& ld, const Field& f, can::SignalSpec& s, bool physical) {
  std::vector<std::string> keys = {"byte_offset", "length_bytes", "byte_order", "signed"};
  if (physical) keys.insert(keys.end(), {"scale", "offset", "min", "max"});
  ld.expect_map(f, keys);
  if (auto v = Loader::child(f, "byte_offset")) s.byte_offset = static_cast<std::uint8_t>(parse_integer(ld, *v, 0, 7));
  if (auto v = Loader::child(f, "length_bytes")) {
    const std::uint64_t n = parse_integer(ld, *v, 1, 4);
    if (n == 3) ld.fail(*v, "out of range", "1, 2 or 4");
    s.length_bytes = static_cast<std::uint8_t>(n);
  }
  if (auto v = Loader::child(f, "byte_order")) {
    const std::string o = ld.string(*v, "little or big");
    if (o == "little") s.byte_order = can::ByteOrder::Little;
    else if (o == "big") s.byte_order = can::ByteOrder::Big;
    else ld.fail(*v, "unknown byte order", "little or big");
  }
  if (auto v = Loader::child(f, "signed")) s.is_signed = parse_bool(ld, *v);
  if (!physical) {
    // A raw field (position counts, control word): its range is the whole field.
    const double bits = 8.0 * s.length_bytes;
    s.min = s.is_signed ? -std::ldexp(1.0, static_cast<int>(bits) - 1) : 0.0;
    s.max = s.is_signed ? std::ldexp(1.0, static_cast<int>(bits) - 1) - 1.0 : std::ldexp(1.0, static_cast<int>(bits)) - 1.0;
    return;
  }
  if (auto v = Loader::child(f, "scale")) {
    s.scale = ld.number(*v, any("physical units per count"));
    if (s.scale == 0.0) ld.fail(*v, "out of range", "a finite non-zero number (physical units per count)");
  }
  s.offset = ld.number_or(f, "offset", any(), s.offset);
  s.min = ld.number_or(f, "min", any(), s.min);
  s.max = ld.number_or(f, "max", Range{s.min, kInf, false, false, ">= min"}, s.max);
  if (can::validate(s) != can::CodecStatus::Ok)
    ld.fail(f, "the field cannot hold [min, max] with this scale and offset, or does not fit in 8 bytes",
            "byte_offset + length_bytes <= 8, and min/max encodable in the field");
  // A servo signal resolves its range into 100 steps at least: coarser, and every spool command (or
  // velocity) encodes to the same few counts — scale = 1e308 sent 0 counts for every command.
  if (const double counts = (s.max - s.min) / std::abs(s.scale); !(counts >= 100.0))
    ld.fail(Loader::child(f, "scale").value_or(f),
            "resolves [min, max] = [" + fmt(s.min) + ", " + fmt(s.max) + "] into " + fmt(counts) + " counts",
            "|scale| <= (max - min)/100 = " + fmt((s.max - s.min) / 100.0) + " (physical units per count)");
}

// id/extended of one message; returns the CanId.
can::CanId parse_id(const Loader& ld, const Field& f, can::CanId fallback) {
  can::CanId id = fallback;
  if (auto e = Loader::child(f, "extended")) id.extended = parse_bool(ld, *e);
  if (auto v = Loader::child(f, "id")) id.id = static_cast<std::uint32_t>(parse_integer(ld, *v, 0, id.extended ? 0x1FFFFFFF : 0x7FF));
  else if (!can::is_valid(id)) ld.fail_missing(f, "id", "an 11-bit id (or 29-bit with extended: true)");
  return id;
}

void set_id(can::SignalSpec& s, can::CanId id) {
  s.id = id.id;
  s.extended = id.extended;
}

}  // namespace

can::BusSettings parse_bus(const Loader& ld, const Field& f, std::uint16_t default_local_port,
                           std::uint16_t default_peer_port) {
  ld.expect_map(f, {"transport", "interface", "sndbuf_bytes", "rcvbuf_bytes", "require_link_up", "udp", "bitrate_bps"});
  can::BusSettings b;
  // Classic CAN runs 10 kbit/s to 1 Mbit/s (CiA 301's bit timing table).
  if (auto v = Loader::child(f, "bitrate_bps")) b.bitrate_bps = static_cast<std::uint32_t>(parse_integer(ld, *v, 10000, 1000000));
  const std::string kinds = "socketcan, udp";
  const Field t = ld.require(f, "transport", kinds);
  const std::string transport = ld.string(t, kinds);
  if (transport == "socketcan") b.transport = can::Transport::SocketCan;
  else if (transport == "udp") b.transport = can::Transport::Udp;
  else ld.fail(t, "unknown transport", kinds);
  if (b.transport == can::Transport::SocketCan) {
    if (Loader::child(f, "udp")) ld.fail(*Loader::child(f, "udp"), "udp settings with transport: socketcan", "omit udp");
    const Field i = ld.require(f, "interface", "a CAN interface name, e.g. can0 or vcan0");
    b.socketcan.interface = ld.string(i, "a CAN interface name, 1 to 15 characters");
    // Printable ASCII: the kernel would take other bytes, but a NUL would cut the name that
    // if_nametoindex() sees (can0\0x is can0), and control bytes are no interface a user typed.
    const auto unusual = [](char c) { return c <= ' ' || c > '~' || c == '/' || c == ':'; };
    if (b.socketcan.interface.empty() || b.socketcan.interface.size() >= IFNAMSIZ ||
        std::any_of(b.socketcan.interface.begin(), b.socketcan.interface.end(), unusual))
      ld.fail(i, "not an interface name", "1 to 15 printable ASCII characters, no '/', ':' or spaces");
    if (auto v = Loader::child(f, "sndbuf_bytes")) b.socketcan.sndbuf_bytes = static_cast<int>(parse_integer(ld, *v, 0, 1 << 24));
    if (auto v = Loader::child(f, "rcvbuf_bytes")) b.socketcan.rcvbuf_bytes = static_cast<int>(parse_integer(ld, *v, 0, 1 << 24));
    if (auto v = Loader::child(f, "require_link_up")) b.socketcan.require_link_up = parse_bool(ld, *v);
  } else {
    for (const char* k : {"interface", "sndbuf_bytes", "require_link_up"})
      if (auto v = Loader::child(f, k)) ld.fail(*v, std::string(k) + " with transport: udp", "omit it, or transport: socketcan");
    const Field u = ld.require(f, "udp", "{local: \"addr:port\", peer: \"addr:port\"}");
    ld.expect_map(u, {"local", "peer", "accept_any_sender"});
    b.udp.local_port = default_local_port;
    b.udp.peer_port = default_peer_port;
    if (auto v = Loader::child(u, "local")) parse_endpoint(ld, *v, b.udp.local_address, b.udp.local_port, default_local_port);
    if (auto v = Loader::child(u, "peer")) parse_endpoint(ld, *v, b.udp.peer_address, b.udp.peer_port, default_peer_port);
    if (auto v = Loader::child(u, "accept_any_sender")) b.udp.accept_any_sender = parse_bool(ld, *v);
    if (auto v = Loader::child(f, "rcvbuf_bytes")) b.udp.rcvbuf_bytes = static_cast<int>(parse_integer(ld, *v, 0, 1 << 24));
  }
  return b;
}

can::FrameLayout parse_frames(const Loader& ld, const Field& f, can::FrameLayout defaults) {
  ld.expect_map(f, {"sync", "encoder", "valve", "setpoint", "valve_status"});
  can::FrameLayout l = std::move(defaults);
  if (auto s = Loader::child(f, "sync")) {
    ld.expect_map(*s, {"id", "extended", "dlc"});
    const can::CanId id = parse_id(ld, *s, l.sync.can_id());
    l.sync.id = id.id;
    l.sync.extended = id.extended;
    if (auto d = Loader::child(*s, "dlc")) l.sync.dlc = static_cast<std::uint8_t>(parse_integer(ld, *d, 0, 8));
  }
  if (auto e = Loader::child(f, "encoder")) {
    ld.expect_map(*e, {"id", "extended", "dlc", "position", "velocity"});
    const can::CanId id = parse_id(ld, *e, l.encoder.can_id());
    set_id(l.encoder.position, id);
    set_id(l.encoder.velocity, id);
    if (auto d = Loader::child(*e, "dlc")) l.encoder.dlc = static_cast<std::uint8_t>(parse_integer(ld, *d, 1, 8));
    if (auto p = Loader::child(*e, "position")) parse_signal(ld, *p, l.encoder.position, false);
    if (auto v = Loader::child(*e, "velocity")) parse_signal(ld, *v, l.encoder.velocity, true);
    if (can::validate(l.encoder) != can::CodecStatus::Ok)
      ld.fail(*e, "invalid encoder layout", "position and velocity in distinct bytes, both within dlc");
  }
  // The valve's command and (with CANopen) its status: the same two-field shape.
  const auto valve_layout = [&](const Field& v, can::ValveLayout& layout, const char* first, const char* second) {
    ld.expect_map(v, {"id", "extended", "dlc", first, second});
    const can::CanId id = parse_id(ld, v, layout.spool.can_id());
    set_id(layout.control_word, id);
    set_id(layout.spool, id);
    if (auto d = Loader::child(v, "dlc")) layout.dlc = static_cast<std::uint8_t>(parse_integer(ld, *d, 1, 8));
    if (auto c = Loader::child(v, first)) parse_signal(ld, *c, layout.control_word, false);
    if (auto s = Loader::child(v, second)) parse_signal(ld, *s, layout.spool, true);
    if (can::validate(layout) != can::CodecStatus::Ok)
      ld.fail(v, "invalid valve layout", std::string(first) + " and " + second + " in distinct bytes, both within dlc");
  };
  if (auto v = Loader::child(f, "valve")) valve_layout(*v, l.valve, "control_word", "spool");
  if (auto v = Loader::child(f, "valve_status")) {
    l.valve_status = can::FrameLayout::default_valve_status();
    valve_layout(*v, *l.valve_status, "status_word", "spool");
  }
  if (auto p = Loader::child(f, "setpoint")) {
    // The cell PLC's PDO: its id is the PLC program's, so there is no default.
    ld.expect_map(*p, {"id", "extended", "dlc", "value", "command"});
    can::SetpointLayout sp;
    if (!Loader::child(*p, "id")) ld.fail_missing(*p, "id", "the PLC's set-point PDO id (11-bit, or 29-bit with extended: true)");
    const can::CanId id = parse_id(ld, *p, sp.value.can_id());
    set_id(sp.value, id);
    set_id(sp.command, id);
    if (auto v = Loader::child(*p, "value")) parse_signal(ld, *v, sp.value, true);
    if (auto c = Loader::child(*p, "command")) {
      ld.expect_map(*c, {"byte_offset", "length_bytes", "enable_bit"});
      sp.has_command = true;
      if (auto v = Loader::child(*c, "byte_offset")) sp.command.byte_offset = static_cast<std::uint8_t>(parse_integer(ld, *v, 0, 7));
      std::uint64_t n = sp.command.length_bytes;
      if (auto v = Loader::child(*c, "length_bytes")) n = parse_integer(ld, *v, 1, 2);
      sp.command.length_bytes = static_cast<std::uint8_t>(n);
      sp.command.max = n == 1 ? 255.0 : 65535.0;
      if (auto v = Loader::child(*c, "enable_bit")) sp.enable_bit = static_cast<std::uint8_t>(parse_integer(ld, *v, 0, 8 * n - 1));
    }
    const std::uint8_t covering = sp.has_command ? std::max(sp.value.end_byte(), sp.command.end_byte()) : sp.value.end_byte();
    sp.dlc = covering;
    if (auto d = Loader::child(*p, "dlc")) sp.dlc = static_cast<std::uint8_t>(parse_integer(ld, *d, covering, 8));
    if (can::validate(sp) != can::CodecStatus::Ok)
      ld.fail(*p, "invalid set-point layout", "value and command word in distinct bytes, both within dlc");
    l.setpoint = sp;
  }
  if (const char* why = can::check(l)) ld.fail(f, why, "valid layouts with distinct ids");
  return l;
}

}  // namespace pdr::config::detail

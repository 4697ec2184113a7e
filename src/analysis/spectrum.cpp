#include "analysis/spectrum.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <numbers>
#include <numeric>
#include <stdexcept>

namespace pdr::analysis {

namespace {
// FFTW's planner keeps global state (its wisdom, its twiddle cache): of its API only fftw_execute
// is thread-safe (FFTW manual §5.4, "Thread safety"). Every plan of pdr is made and destroyed here,
// so this one lock serializes them for the whole process — pdr-sim's `--controller all` builds a
// retuner per worker thread, and the daemon's supervisor plans while the simulator's tests run
// others. fftw_execute() on a plan of one's own needs no lock.
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}
}  // namespace

RealFft::RealFft(std::size_t n) : n_(n) {
  if (n < 2) throw std::invalid_argument("FFT length must be >= 2");
  const std::lock_guard<std::mutex> lock(planner_mutex());
  in_ = fftw_alloc_real(n);
  auto* out = fftw_alloc_complex(n / 2 + 1);
  out_ = out;
  if (in_ && out) {
    std::fill(in_, in_ + n, 0.0);
    plan_ = fftw_plan_dft_r2c_1d(static_cast<int>(n), in_, out, FFTW_ESTIMATE);
  }
  if (!plan_) {
    // The destructor does not run for a constructor that throws: free here.
    fftw_free(in_);
    fftw_free(out_);
    throw std::runtime_error(in_ && out ? "FFTW could not plan a " + std::to_string(n) + "-point FFT"
                                        : "FFTW could not allocate " + std::to_string(n) + " points");
  }
}

RealFft::~RealFft() {
  const std::lock_guard<std::mutex> lock(planner_mutex());
  fftw_destroy_plan(static_cast<fftw_plan>(plan_));
  fftw_free(in_);
  fftw_free(out_);
}

std::span<const std::complex<double>> RealFft::execute() noexcept {
  fftw_execute(static_cast<fftw_plan>(plan_));
  // fftw_complex is layout-compatible with std::complex<double> (FFTW manual §4.1.1).
  return {reinterpret_cast<const std::complex<double>*>(out_), n_ / 2 + 1};
}

namespace {
std::vector<double> hann(std::size_t n) {
  std::vector<double> w(n);
  for (std::size_t i = 0; i < n; ++i)
    w[i] = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(n));
  return w;
}
}  // namespace

WelchSpectrum::WelchSpectrum(std::size_t segment_length, double rate_hz)
    : fft_(segment_length), rate_hz_(rate_hz), window_(hann(segment_length)) {
  if (!(rate_hz > 0.0)) throw std::invalid_argument("Welch: rate must be > 0");
  for (double w : window_) window_power_ += w * w;
}

std::size_t WelchSpectrum::compute(std::span<const double> x, std::vector<double>& psd) {
  const std::size_t n = fft_.size(), hop = n / 2;
  psd.assign(bins(), 0.0);
  if (x.size() < n) return 0;
  const double mean = std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(x.size());
  std::size_t segments = 0;
  // Segments end at the newest sample, so the most recent data always counts.
  for (std::size_t end = x.size(); end >= n; end -= hop) {
    const std::size_t start = end - n;
    double* in = fft_.input();
    for (std::size_t i = 0; i < n; ++i) in[i] = (x[start + i] - mean) * window_[i];
    const auto bins_out = fft_.execute();
    for (std::size_t k = 0; k < bins_out.size(); ++k) psd[k] += std::norm(bins_out[k]);
    ++segments;
    if (end < n + hop) break;
  }
  const double scale = 1.0 / (static_cast<double>(segments) * window_power_);
  for (double& p : psd) p *= scale;
  return segments;
}

Periodogram::Periodogram(std::size_t fft_length, double rate_hz) : fft_(fft_length), rate_hz_(rate_hz) {
  if (!(rate_hz > 0.0)) throw std::invalid_argument("Periodogram: rate must be > 0");
}

void Periodogram::compute(std::span<const double> x, std::vector<double>& magnitude) {
  const std::size_t n = std::min(x.size(), fft_.size());
  const double mean = n ? std::accumulate(x.end() - n, x.end(), 0.0) / static_cast<double>(n) : 0.0;
  double* in = fft_.input();
  std::fill(in, in + fft_.size(), 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const double w = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(n));
    in[i] = (x[x.size() - n + i] - mean) * w;
  }
  const auto bins_out = fft_.execute();
  magnitude.resize(bins_out.size());
  for (std::size_t k = 0; k < bins_out.size(); ++k) magnitude[k] = std::abs(bins_out[k]);
}

}  // namespace pdr::analysis

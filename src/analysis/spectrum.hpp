#pragma once
/// @file
/// Spectra of the decimated observer error, through FFTW3 (no hand-written FFT).
///
///   Welch:        P[k] = (1/K) Σ_segments |FFT(w · x_seg)[k]|² / Σ w²,  Hann w, 50 % overlap
///   Periodogram:  X[k] = FFT(w · x, zero-padded), Hann w — for sub-bin line refinement
/// Non-RT: runs on the analysis thread (or synchronously in pdr-sim). FFTW plans are made once, at
/// construction (FFTW_ESTIMATE: deterministic, no timing-dependent planning). Plans are made and
/// destroyed under one process-wide lock (FFTW's planner is not thread-safe); an object is used by
/// one thread at a time, and objects of different threads execute concurrently.

#include <complex>
#include <cstddef>
#include <span>
#include <vector>

namespace pdr::analysis {

/// One real-to-complex FFT of fixed length, its plan and aligned buffers. Non-RT. Construction and
/// destruction are thread-safe (the planner lock); execute() needs no lock.
class RealFft {
 public:
  /// @throws std::invalid_argument for n < 2, std::runtime_error if FFTW cannot allocate or plan.
  explicit RealFft(std::size_t n);
  ~RealFft();
  RealFft(const RealFft&) = delete;
  RealFft& operator=(const RealFft&) = delete;

  std::size_t size() const noexcept { return n_; }
  /// Input buffer (n reals), filled by the caller.
  double* input() noexcept { return in_; }
  /// Runs the transform; returns n/2 + 1 complex bins.
  std::span<const std::complex<double>> execute() noexcept;

 private:
  std::size_t n_;
  double* in_ = nullptr;
  void* out_ = nullptr;  // fftw_complex*
  void* plan_ = nullptr; // fftw_plan
};

/// Welch power spectral density with a Hann window and 50 % overlap.
class WelchSpectrum {
 public:
  /// segment_length: samples per segment (a power of two is fastest), rate_hz: sample rate.
  WelchSpectrum(std::size_t segment_length, double rate_hz);
  /// One-sided power per bin of x (mean removed); returns the number of segments averaged (0 if
  /// x is shorter than one segment).
  std::size_t compute(std::span<const double> x, std::vector<double>& psd);
  double bin_hz() const noexcept { return rate_hz_ / static_cast<double>(fft_.size()); }
  std::size_t bins() const noexcept { return fft_.size() / 2 + 1; }

 private:
  RealFft fft_;
  double rate_hz_;
  std::vector<double> window_;
  double window_power_ = 0.0;
};

/// Zero-padded Hann periodogram magnitude of a whole window, for sub-bin refinement.
class Periodogram {
 public:
  /// fft_length >= the longest window analysed; rate_hz: sample rate.
  Periodogram(std::size_t fft_length, double rate_hz);
  /// |X[k]| of x (mean removed, Hann over x.size(), zero-padded to fft_length).
  void compute(std::span<const double> x, std::vector<double>& magnitude);
  double bin_hz() const noexcept { return rate_hz_ / static_cast<double>(fft_.size()); }
  std::size_t size() const noexcept { return fft_.size(); }

 private:
  RealFft fft_;
  double rate_hz_;
};

}  // namespace pdr::analysis

#include "analysis/decimator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace pdr::analysis {

Decimator::Decimator(const Params& p) : p_(p) {
  if (p.factor < 1) throw std::invalid_argument("decimation factor must be >= 1");
  if (!(p.input_rate_hz > 0.0)) throw std::invalid_argument("decimator input rate must be > 0");
  if (p.factor == 1) {
    h_ = {1.0};
  } else {
    // Blackman's transition band is ≈ 5.5/(n-1) cycles per sample wide, centred on fc: n - 1 = 28 D
    // puts its stop edge at f_s,out/2 (8 D, the old length, reached 70 dB only at 0.75 f_s,out).
    const int n = 28 * p.factor + 1;
    const double fc = 0.8 * 0.5 / p.factor;  // cycles per input sample
    h_.resize(n);
    double sum = 0.0;
    for (int i = 0; i < n; ++i) {
      const double m = i - 0.5 * (n - 1);
      const double sinc = m == 0.0 ? 2.0 * fc : std::sin(2.0 * std::numbers::pi * fc * m) / (std::numbers::pi * m);
      const double w = 0.42 - 0.5 * std::cos(2.0 * std::numbers::pi * i / (n - 1)) +
                       0.08 * std::cos(4.0 * std::numbers::pi * i / (n - 1));
      h_[i] = sinc * w;
      sum += h_[i];
    }
    for (double& v : h_) v /= sum;
  }
  x_.assign(h_.size(), 0.0);
}

bool Decimator::push(double x, double& y) noexcept {
  head_ = head_ + 1 == x_.size() ? 0 : head_ + 1;
  x_[head_] = x;
  if (++phase_ < p_.factor) return false;
  phase_ = 0;
  double acc = 0.0;
  std::size_t j = head_;
  for (double hi : h_) {
    acc += hi * x_[j];
    j = j == 0 ? x_.size() - 1 : j - 1;
  }
  y = acc;
  return true;
}

void Decimator::reset() noexcept {
  std::fill(x_.begin(), x_.end(), 0.0);
  head_ = 0;
  phase_ = 0;
}

}  // namespace pdr::analysis

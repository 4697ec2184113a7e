#pragma once
/// @file
/// Test-only reference implementations, written independently of src/control's realizations so
/// that the blocks can be checked against them. Non-RT (test support).
///
/// BilinearDirectForm: the Tustin image of G(s) = Σ b_i s^i / Σ a_i s^i as a transfer function in
/// z^{-1}, obtained by substituting s = c (1 - z^{-1})/(1 + z^{-1}), c = 2/Ts, and multiplying
/// through by (1 + z^{-1})^n, then run as the direct-form difference equation
///   A_0 y(k) = Σ_j B_j u(k-j) - Σ_{j>=1} A_j y(k-j).
/// (src/control realizes the same H(z) in controllable-canonical state space instead.)

#include <complex>
#include <cstddef>
#include <deque>
#include <vector>

namespace pdr::test {

/// Polynomial in q = z^{-1}, ascending powers.
using QPoly = std::vector<double>;

inline QPoly q_multiply(const QPoly& a, const QPoly& b) {
  QPoly r(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  return r;
}

/// Σ_i p_i c^i (1 - q)^i (1 + q)^{n-i}; `descending` holds p in descending powers of s and has
/// at most n + 1 coefficients.
inline QPoly bilinear_substitute(const std::vector<double>& descending, int n, double c) {
  QPoly out(static_cast<std::size_t>(n) + 1, 0.0);
  const int deg = static_cast<int>(descending.size()) - 1;
  for (int i = 0; i <= deg; ++i) {  // coefficient of s^i
    const double p = descending[static_cast<std::size_t>(deg - i)];
    QPoly term{1.0};
    for (int k = 0; k < i; ++k) term = q_multiply(term, {c, -c});
    for (int k = 0; k < n - i; ++k) term = q_multiply(term, {1.0, 1.0});
    for (std::size_t j = 0; j < term.size(); ++j) out[j] += p * term[j];
  }
  return out;
}

/// Tustin image of num/den (descending powers of s, proper) run as a direct-form recursion.
class BilinearDirectForm {
 public:
  BilinearDirectForm(const std::vector<double>& num, const std::vector<double>& den, double ts_s) {
    const int n = static_cast<int>(den.size()) - 1;
    b_ = bilinear_substitute(num, n, 2.0 / ts_s);
    a_ = bilinear_substitute(den, n, 2.0 / ts_s);
    u_.assign(b_.size(), 0.0);
    y_.assign(a_.size(), 0.0);
  }
  double step(double u) {
    u_.pop_back();
    u_.push_front(u);
    double acc = 0.0;
    for (std::size_t j = 0; j < b_.size(); ++j) acc += b_[j] * u_[j];
    for (std::size_t j = 1; j < a_.size(); ++j) acc -= a_[j] * y_[j - 1];
    const double y = acc / a_[0];
    y_.pop_back();
    y_.push_front(y);
    return y;
  }
  /// H(z) = B(z^{-1}) / A(z^{-1}) at z = e^{jωTs}.
  std::complex<double> response(double omega_rad_s, double ts_s) const {
    const std::complex<double> q = std::polar(1.0, -omega_rad_s * ts_s);
    std::complex<double> nb = 0.0, na = 0.0, qp = 1.0;
    for (std::size_t j = 0; j < a_.size(); ++j, qp *= q) {
      if (j < b_.size()) nb += b_[j] * qp;
      na += a_[j] * qp;
    }
    return nb / na;
  }

 private:
  QPoly b_, a_;
  std::deque<double> u_, y_;
};

}  // namespace pdr::test

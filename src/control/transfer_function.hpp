#pragma once
/// @file
/// Rational transfer functions in s, used at design time only (Non-RT): the paper's blocks
/// C(s), M(s), Pm(s)^{-1} F_LP(s) are built, checked and discretized from these.

#include <complex>
#include <string>
#include <vector>

namespace pdr::control {

/// Polynomial in s with real coefficients in descending powers: {a0, a1, ..., an} = a0 s^n + ... + an.
using Polynomial = std::vector<double>;

/// p(s) evaluated by Horner's rule.
std::complex<double> evaluate(const Polynomial& p, std::complex<double> s);
/// p * q.
Polynomial multiply(const Polynomial& p, const Polynomial& q);
/// p + q (aligned at the constant term).
Polynomial add(const Polynomial& p, const Polynomial& q);
/// p scaled by k.
Polynomial scale(const Polynomial& p, double k);
/// p without leading zeros (a zero polynomial stays {0}).
Polynomial trim(const Polynomial& p);
/// Degree of trim(p) (0 for a constant, also for the zero polynomial).
int degree(const Polynomial& p);
/// Roots of p (companion-matrix eigenvalues).
std::vector<std::complex<double>> roots(const Polynomial& p);
/// (γ s + 1)^n.
Polynomial lag_power(double gamma_s, int n);
/// "0.5 s^2 + 10 s" style text.
std::string to_string(const Polynomial& p);

/// G(s) = num(s) / den(s). A value type; Non-RT.
struct TransferFunction {
  Polynomial num{0.0};
  Polynomial den{1.0};

  /// G(s) at a complex frequency.
  std::complex<double> operator()(std::complex<double> s) const { return evaluate(num, s) / evaluate(den, s); }
  /// deg den - deg num.
  int relative_degree() const { return degree(den) - degree(num); }
  bool is_proper() const { return relative_degree() >= 0; }
  bool is_strictly_proper() const { return relative_degree() >= 1; }
  /// Multiplicity of the pole at s = 0 after cancelling common factors s^k.
  int poles_at_origin() const;
  /// Cancels common factors s^k of num and den (exact: trailing zero coefficients).
  TransferFunction cancel_origin() const;
  /// 1 / G.
  TransferFunction inverse() const { return {den, num}; }
  std::vector<std::complex<double>> poles() const { return roots(den); }
  std::vector<std::complex<double>> zeros() const { return roots(num); }
  /// "(2.798 s + 3.223) / (1)" style text.
  std::string to_string() const;
};

TransferFunction operator*(const TransferFunction& g, const TransferFunction& h);

/// G(s) = k_i/s + G_rest(s): the explicit integrator of a block, so that anti-windup can reach it.
struct IntegratorSplit {
  double k_i = 0.0;          ///< residue at s = 0 (0 when G has no pole there)
  TransferFunction rest;     ///< proper remainder without a pole at s = 0
};

/// Splits off a simple pole at s = 0.
/// @throws std::invalid_argument if G is improper or has a pole at s = 0 of multiplicity > 1.
IntegratorSplit split_integrator(const TransferFunction& g);

/// G(s) / (γ s + 1)^r with r = the smallest power that makes G proper (r = 0 if it already is):
/// the derivative filter of an improper model inverse.
/// @throws std::invalid_argument if G is improper and γ <= 0.
TransferFunction make_proper(const TransferFunction& g, double gamma_s);

}  // namespace pdr::control

#include "control/design.hpp"

#include <algorithm>
#include <sstream>
#include <stdexcept>

namespace pdr::control {

std::string_view to_string(ControllerKind kind) {
  switch (kind) {
    case ControllerKind::Pi: return "pi";
    case ControllerKind::Smith: return "smith";
    case ControllerKind::Astrom: return "astrom";
    case ControllerKind::Proposed: return "proposed";
    case ControllerKind::ProposedLag: return "proposed-lag";
  }
  return "?";
}

std::optional<ControllerKind> parse_controller_kind(std::string_view name) {
  for (ControllerKind k : kAllControllerKinds)
    if (to_string(k) == name) return k;
  return std::nullopt;
}

TransferFunction ModelSpec::rational() const {
  auto finite = [](double v) { return std::isfinite(v); };
  switch (kind) {
    case Kind::Fopdt:
      if (!finite(gain) || gain == 0.0) throw std::invalid_argument("model gain must be finite and non-zero");
      if (!(time_constant_s > 0.0) || !finite(time_constant_s))
        throw std::invalid_argument("model time constant must be > 0");
      return {{gain}, {time_constant_s, 1.0}};
    case Kind::Ipdt:
      if (!finite(gain) || gain == 0.0) throw std::invalid_argument("model gain must be finite and non-zero");
      if (!(time_constant_s > 0.0) || !finite(time_constant_s))
        throw std::invalid_argument("model time constant must be > 0");
      return {{gain}, {time_constant_s, 0.0}};
    case Kind::Tf: {
      if (num.empty() || den.empty()) throw std::invalid_argument("model num and den must not be empty");
      if (!std::all_of(num.begin(), num.end(), finite) || !std::all_of(den.begin(), den.end(), finite))
        throw std::invalid_argument("model coefficients must be finite");
      TransferFunction g{trim(num), trim(den)};
      if (g.num.size() == 1 && g.num[0] == 0.0) throw std::invalid_argument("model numerator is zero");
      if (g.den.size() == 1 && g.den[0] == 0.0) throw std::invalid_argument("model denominator is zero");
      return g;
    }
  }
  throw std::invalid_argument("unknown model kind");
}

std::string ModelSpec::to_string() const {
  std::ostringstream os;
  os.precision(6);
  switch (kind) {
    case Kind::Fopdt: os << gain << " e^{-" << dead_time_s << " s}/(" << time_constant_s << " s + 1)"; break;
    case Kind::Ipdt: os << gain << " e^{-" << dead_time_s << " s}/(" << time_constant_s << " s)"; break;
    case Kind::Tf: os << TransferFunction{num, den}.to_string() << " e^{-" << dead_time_s << " s}"; break;
  }
  return os.str();
}

double Design::max_tau_or_default() const {
  if (!std::isnan(max_tau_s)) return max_tau_s;
  const double tau = std::isnan(tau_s) ? 0.0 : tau_s;  // NaN: τ found online ("auto")
  return std::max({2.0 * (model.dead_time_s + tau), 10.0, tau + 1.0});
}

}  // namespace pdr::control

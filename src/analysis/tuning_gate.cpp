#include "analysis/tuning_gate.hpp"

#include <stdexcept>

namespace pdr::analysis {

TuningGate::Verdict TuningGate::offer(const Tuning& t) {
  try {
    control::validate_tuning(design_, t);
  } catch (const std::invalid_argument& ex) {
    ++refused_;
    return Verdict{false, 0, ex.what()};
  }
  pending_ = Proposal{t, ++accepted_};
  return Verdict{true, accepted_, {}};
}

std::optional<TuningGate::Proposal> TuningGate::take(bool switch_running) {
  if (switch_running || !pending_) return std::nullopt;
  std::optional<Proposal> out = pending_;
  pending_.reset();
  return out;
}

}  // namespace pdr::analysis

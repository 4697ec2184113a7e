#include "canopen/cia408.hpp"

namespace pdr::canopen {

const char* to_string(ValveState s) noexcept {
  switch (s) {
    case ValveState::NotReady: return "not ready";
    case ValveState::Init: return "init";
    case ValveState::Disabled: return "disabled";
    case ValveState::Hold: return "hold";
    case ValveState::Active: return "active";
    case ValveState::FaultDisabled: return "fault disabled";
    case ValveState::FaultHold: return "fault hold";
    case ValveState::FaultReaction: return "fault reaction";
    case ValveState::Invalid: return "invalid";
  }
  return "invalid";
}

ValveEnabler::Output ValveEnabler::step(std::uint16_t status_word, bool active) noexcept {
  namespace cw = control_word;
  const ValveState s = valve_state(status_word);
  Output out;
  if (is_fault(s) || s == ValveState::Invalid) {
    out.control_word = safe_word();
    if (reset_phase_ == 1) {
      reset_phase_ = 2;  // this cycle R = 0, the next R = 1
    } else if (reset_phase_ == 2) {
      out.control_word |= cw::kResetFault;
      reset_phase_ = 0;
    }
    return out;
  }
  reset_phase_ = 0;  // nothing to reset
  if (!active) {
    out.control_word = safe_word();
    return out;
  }
  switch (s) {
    case ValveState::NotReady:
    case ValveState::Init: out.control_word = cw::kDisabled; break;
    case ValveState::Disabled: out.control_word = cw::kHolding; break;
    case ValveState::Hold: out.control_word = cw::kActive; break;
    case ValveState::Active:
      out.control_word = cw::kActive;
      out.following = true;
      break;
    default: out.control_word = safe_word(); break;
  }
  return out;
}

}  // namespace pdr::canopen

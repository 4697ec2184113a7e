#pragma once
/// @file
/// CiA 408 (fluid power: proportional and servo valves), the device state machine as the master
/// sees it. The control word 0x6040 and the status word 0x6041 carry it in their low nibble, bits
/// D (0), H (1), M (2) and R (3):
///
///   control word   MHD = 001 → DISABLED   011 → HOLD   111 → DEVICE_MODE_ACTIVE   (000 → INIT)
///                  R: a rising edge (0 → 1) resets a fault
///   status word    R M H D    0000 NOT_READY (or FAULT_INIT)   1000 INIT   1001 DISABLED
///                             1011 HOLD   1111 ACTIVE   0001 FAULT_DISABLED   0011 FAULT_HOLD
///                             0111 FAULT_REACTION          (R = ready: clear in every fault state)
///
/// The spool set-point 0x6300:01 acts only in ACTIVE and with device mode 0x6042 = 1 (set-point via
/// bus); in HOLD the valve controls to its hold set-point 0x6314:01; in DISABLED and INIT the spool
/// goes to its fail-safe position. ValveEnabler is the RT block that walks the valve up
/// (DISABLED → HOLD → ACTIVE, each step confirmed by the status word) and down to the configured
/// safe state, and resets a fault on request. Pure functions and a small block: RT-safe: wait-free.

#include <cstdint>

namespace pdr::canopen {

/// Control-word bits (0x6040) and the words of the three target states.
namespace control_word {
inline constexpr std::uint16_t kDisable = 1U << 0;      ///< D
inline constexpr std::uint16_t kHold = 1U << 1;         ///< H
inline constexpr std::uint16_t kDeviceMode = 1U << 2;   ///< M
inline constexpr std::uint16_t kResetFault = 1U << 3;   ///< R (rising edge)
inline constexpr std::uint16_t kStateMask = 0x000F;
inline constexpr std::uint16_t kInit = 0x0000;
inline constexpr std::uint16_t kDisabled = kDisable;
inline constexpr std::uint16_t kHolding = kDisable | kHold;
inline constexpr std::uint16_t kActive = kDisable | kHold | kDeviceMode;
}  // namespace control_word

/// The valve's device state, from its status word.
enum class ValveState : std::uint8_t {
  NotReady,       ///< 0000: power-up, or FAULT_INIT
  Init,           ///< 1000
  Disabled,       ///< 1001
  Hold,           ///< 1011
  Active,         ///< 1111: DEVICE_MODE_ACTIVE, the bus set-point acts
  FaultDisabled,  ///< 0001
  FaultHold,      ///< 0011
  FaultReaction,  ///< 0111
  Invalid,        ///< any other nibble: not a CiA 408 state
};
/// "not ready", "init", "disabled", "hold", "active", "fault disabled", "fault hold",
/// "fault reaction", "invalid". RT-safe: wait-free.
const char* to_string(ValveState s) noexcept;

/// The state the status word's low nibble says. RT-safe: wait-free.
constexpr ValveState valve_state(std::uint16_t status_word) noexcept {
  switch (status_word & 0xF) {
    case 0x0: return ValveState::NotReady;
    case 0x8: return ValveState::Init;
    case 0x9: return ValveState::Disabled;
    case 0xB: return ValveState::Hold;
    case 0xF: return ValveState::Active;
    case 0x1: return ValveState::FaultDisabled;
    case 0x3: return ValveState::FaultHold;
    case 0x7: return ValveState::FaultReaction;
    default: return ValveState::Invalid;
  }
}
/// True for the three fault states (R clear with D set). RT-safe: wait-free.
constexpr bool is_fault(ValveState s) noexcept {
  return s == ValveState::FaultDisabled || s == ValveState::FaultHold || s == ValveState::FaultReaction;
}

/// Where the valve is taken when pdrd commands its safe state (valve.cia408_safe_state).
enum class ValveSafeState : std::uint8_t {
  Disabled,  ///< DISABLED: the spool's fail-safe position (the valve's own, hydraulic)
  Hold,      ///< HOLD: the valve holds its hold set-point 0x6314 (e.g. centred: the axis stands)
};

/// The RT block that drives a CiA 408 valve's state machine, one call per cycle with the newest
/// status word. Its output is the control word to send with this cycle's set-point and whether the
/// valve follows the set-point now (ACTIVE confirmed):
///
///   target active:  the valve goes one state per confirmed step: INIT/NOT_READY → cw DISABLED; DISABLED →
///                   cw HOLD; HOLD → cw ACTIVE; ACTIVE → cw ACTIVE, following = true
///   target safe:    cw of the safe state (DISABLED or HOLD) at once (CiA 408 allows ACTIVE → DISABLED)
///   fault state:    cw stays at the safe state's word without R; request_reset() makes the next
///                   call send the word with R = 0 (if it was not already) and the one after with
///                   R = 1 — the rising edge CiA 408 asks for — then R = 0 again
///
/// It never jumps ACTIVE before the status word confirmed HOLD, so the valve cannot take a stale
/// set-point on the way up. RT-safe: wait-free.
class ValveEnabler {
 public:
  struct Output {
    std::uint16_t control_word = control_word::kDisabled;
    bool following = false;  ///< the valve is ACTIVE: the set-point sent now acts
  };

  explicit ValveEnabler(ValveSafeState safe = ValveSafeState::Disabled) noexcept : safe_(safe) {}

  /// One cycle: `status_word` the newest one the valve sent, `active` what pdrd wants (true while
  /// it controls). RT-safe: wait-free.
  Output step(std::uint16_t status_word, bool active) noexcept;
  /// Asks for a fault reset (a rising edge of R over the next two cycles). RT-safe: wait-free.
  void request_reset() noexcept { reset_phase_ = 1; }
  /// The control word of the safe state. RT-safe: wait-free.
  std::uint16_t safe_word() const noexcept {
    return safe_ == ValveSafeState::Hold ? control_word::kHolding : control_word::kDisabled;
  }

 private:
  ValveSafeState safe_;
  int reset_phase_ = 0;  ///< 0 none; 1 send R = 0; 2 send R = 1
};

}  // namespace pdr::canopen

#pragma once
/// @file
/// A CiA 408 valve for the tests, written from the standard's state table, not from pdrd's code:
/// one step per control word — D clear → INIT; D set, H clear → DISABLED; D, H set, M clear → HOLD;
/// MHD 111 → DEVICE_MODE_ACTIVE from HOLD or ACTIVE (from below it, one step up: HOLD) — no
/// transition in a fault state until a rising edge of R (then DISABLED); the spool follows the
/// set-point only in ACTIVE (else 0: fail-safe position / hold set-point 0).

#include <cstdint>

namespace pdr::test {

struct Cia408Valve {
  std::uint16_t status = 0x8;  ///< the status word's low nibble: INIT
  std::uint16_t last_cw = 0;
  bool fault = false;
  double spool = 0.0;          ///< % of stroke

  /// One control word and spool set-point (%), as an RPDO brings them.
  void take(std::uint16_t cw, double set_point = 0.0) {
    const bool edge = (cw & 0x8) != 0 && (last_cw & 0x8) == 0;
    last_cw = cw;
    if (fault) {
      if (edge) {
        fault = false;
        status = 0x9;
      }
    } else {
      if ((cw & 0x1) == 0) status = 0x8;
      else if ((cw & 0x2) == 0) status = 0x9;
      else if ((cw & 0x4) == 0) status = 0xB;
      else status = (status == 0xB || status == 0xF) ? 0xF : 0xB;
    }
    spool = status == 0xF ? set_point : 0.0;
  }
  /// A fault (e.g. its monitoring tripped): FAULT_HOLD.
  void enter_fault() {
    fault = true;
    status = 0x3;
  }
};

}  // namespace pdr::test

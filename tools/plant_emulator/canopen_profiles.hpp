#pragma once
/// @file
/// The two CANopen slaves pdr-plant emulates, on CanopenSlave (canopen_slave.hpp), with the default
/// mappings their profiles' devices come with — not pdr's frames: the master must remap them.
///
/// EncoderNode, CiA 406 (device type 0x00020196: multi-turn absolute rotary):
///   0x6000 operating parameters (u16), 0x6001 measuring units per revolution (u32, ro),
///   0x6004 position (u32, mappable), 0x6030:01 speed (i32 steps/s, or i16 steps/ms: mappable),
///   0x6200 cyclic timer (u16 ms). Default TPDO1: 0x180 + id with bit 30 set (many encoders report
///   0x40000190), type 254, event timer 100 ms, mapping {0x60040020}: position only.
///
/// ValveNode, CiA 408 (device type 0x00000198):
///   0x6040 control word, 0x6041 status word, 0x6042 device mode (i8, default 0: not via bus),
///   0x6043 control mode (i8, 2), 0x6300:01 spool set-point, 0x6301:01 actual spool,
///   0x6311:01 reference value (16384 = 100 %, ro), 0x6314:01 hold set-point, 0x6320:01/0x6321:01
///   limits (±16384). Default RPDO1 {0x60400010} (control word only, type 255), TPDO1 {0x60410010}
///   (status word only, type 254, event timer 10 ms).
///   Its state machine (control word D, H, M; a rising edge of R resets a fault): INIT → DISABLED →
///   HOLD → ACTIVE one step per RPDO; the spool follows 0x6300:01 only in ACTIVE with device mode 1,
///   the hold set-point in HOLD and FAULT_HOLD, the fail-safe position otherwise. The loss of the
///   master's heartbeat (0x1016:01) is its fault reaction: FAULT_HOLD (or FAULT_DISABLED), with EMCY
///   0x8130 from the slave. Not thread-safe; no allocation after construction.

#include <cstdint>

#include "plant_emulator/canopen_slave.hpp"

namespace pdr::plant_emulator {

class EncoderNode {
 public:
  enum class SpeedUnit : std::uint8_t { StepsPerS, StepsPerMs };
  EncoderNode(canopen::NodeId node, std::uint32_t resolution, SpeedUnit unit);
  /// The objects at a SYNC or an event: the angle in counts (not wrapped; 0x6004 wraps it at its
  /// total measuring range 0x6002: resolution · 4096 turns, fewer turns for a resolution above 2^20)
  /// and the speed, rad/s.
  void update(std::int64_t angle_counts, double speed_rad_s) noexcept;
  CanopenSlave& slave() noexcept { return slave_; }
  const CanopenSlave& slave() const noexcept { return slave_; }

 private:
  CanopenSlave slave_;
  std::uint32_t resolution_;
  std::int64_t range_;  ///< 0x6002
  SpeedUnit unit_;
};

class ValveNode {
 public:
  /// Where the valve goes when it loses the master's heartbeat (its fault reaction).
  enum class Reaction : std::uint8_t { Hold, Disable };
  ValveNode(canopen::NodeId node, double fail_safe_percent, Reaction reaction);
  /// The control word after an RPDO: one state machine step.
  void on_control_word() noexcept;
  /// Every plant step: the fault reaction, the status word and actual spool objects.
  void step() noexcept;
  /// Fault injection: enter FAULT_HOLD (e.g. its monitoring tripped), with an EMCY `code`.
  void enter_fault(can::Bus& bus, std::uint16_t code) noexcept;
  /// The spool position it drives, % of stroke.
  double spool_percent() const noexcept;
  std::uint16_t status_nibble() const noexcept { return status_; }
  CanopenSlave& slave() noexcept { return slave_; }
  const CanopenSlave& slave() const noexcept { return slave_; }
  /// After an NMT reset: INIT.
  void reset() noexcept;

 private:
  CanopenSlave slave_;
  double fail_safe_percent_;
  Reaction reaction_;
  std::uint16_t status_ = 0x8;  ///< INIT
  std::uint16_t last_cw_ = 0;
  bool fault_ = false;
  bool reacted_ = false;  ///< the master-heartbeat fault reaction was taken for the current loss
};

}  // namespace pdr::plant_emulator

#pragma once
/// @file
/// Latched fault bits: the RT thread raises a fault and it stays set
/// until it is cleared explicitly, and only when its clearing condition holds. The bits are one
/// lock-free atomic word, so a non-RT thread (telemetry, the logger) may read them while the RT
/// thread raises and clears.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace pdr::runtime {

/// The faults the daemon latches. Each is one bit of FaultLatch::bits(); each line says what raises
/// it (runtime/control_loop.cpp unless noted).
enum class Fault : std::uint8_t {
  EncoderStale,     ///< No valid encoder frame can have arrived within encoder_timeout. Safe state.
  EncoderRejected,  ///< A frame on the encoder id failed decoding (DLC, IDE, RTR, error flag) or its range,
                    ///< or (speed from position) gave an implausible speed.
  TxOverflow,       ///< A send (valve or SYNC) found the transmit queue full (ENOBUFS / EAGAIN).
  LinkDown,         ///< A read or a send failed on the link: interface down, gone or an I/O error
                    ///< (ENETDOWN, ENODEV, EIO, ...).
  BusOff,           ///< An error frame reported bus-off.
  RxOverflow,       ///< The kernel dropped received frames (SO_RXQ_OVFL).
  Overrun,          ///< A wake-up came so late that whole cycles were skipped (skip-on-grid).
  ParamRejected,    ///< The supervisor refused a tuning (validation) or a reload (src/app/supervisor.cpp).
  InternalError,    ///< A defect of pdrd: an exception reached the RT thread's firewall, a command could
                    ///< not be encoded, or the bus refused a frame our codec built as invalid. Safe state.
  SetpointStale,    ///< reference.source can: no valid set-point frame within reference.timeout_ms. r* takes
                    ///< reference.on_timeout; latched until a reset-faults finds the frames fresh again.
  SetpointRejected, ///< A frame on the set-point id failed decoding or was outside [reference.min, max].
  NodeLost,         ///< CANopen: a node's heartbeat older than its consumer time (runtime/canopen_link.cpp).
                    ///< Safe state; clears when the master has booted the node again.
  NodeReset,        ///< CANopen: a boot-up message from a node the master had booted (it reset and lost
                    ///< its configuration). Safe state; clears when the master has booted it again.
  ValveFault,       ///< CANopen: the CiA 408 valve reports a fault state (status word). Safe state; a
                    ///< reset-faults sends the rising edge of R, and it clears once the valve is out of it.
  NodeEmergency,    ///< CANopen: an EMCY from a node (other than "error reset"); latched until reset-faults.
  Count             ///< Number of faults; not a fault.
};

/// Number of distinct faults.
inline constexpr std::size_t kFaultCount = static_cast<std::size_t>(Fault::Count);

/// Name of a fault, for the logger thread and telemetry. RT-safe: wait-free.
[[nodiscard]] constexpr std::string_view to_string(Fault f) noexcept {
  switch (f) {
    case Fault::EncoderStale: return "EncoderStale";
    case Fault::EncoderRejected: return "EncoderRejected";
    case Fault::TxOverflow: return "TxOverflow";
    case Fault::LinkDown: return "LinkDown";
    case Fault::BusOff: return "BusOff";
    case Fault::RxOverflow: return "RxOverflow";
    case Fault::Overrun: return "Overrun";
    case Fault::ParamRejected: return "ParamRejected";
    case Fault::InternalError: return "InternalError";
    case Fault::SetpointStale: return "SetpointStale";
    case Fault::SetpointRejected: return "SetpointRejected";
    case Fault::NodeLost: return "NodeLost";
    case Fault::NodeReset: return "NodeReset";
    case Fault::ValveFault: return "ValveFault";
    case Fault::NodeEmergency: return "NodeEmergency";
    case Fault::Count: break;
  }
  return "Unknown";
}

/// True for the faults that put the valve in its safe state (the others are diagnostic: counted,
/// latched for diagnostic_hold, then cleared). RT-safe: wait-free.
[[nodiscard]] constexpr bool puts_valve_in_safe_state(Fault f) noexcept {
  return f == Fault::EncoderStale || f == Fault::InternalError || f == Fault::NodeLost || f == Fault::NodeReset ||
         f == Fault::ValveFault;
}

/// The bit of a fault in FaultLatch::bits(). RT-safe: wait-free.
[[nodiscard]] constexpr std::uint32_t fault_bit(Fault f) noexcept {
  return std::uint32_t{1} << static_cast<unsigned>(f);
}

/// A latching set of faults.
class FaultLatch {
  static_assert(kFaultCount <= 32, "Fault must fit in one 32-bit word");
  static_assert(std::atomic<std::uint32_t>::is_always_lock_free, "fault bits must be lock-free");

 public:
  /// Latches `f`; returns true if it was not latched before (a new event to publish).
  /// RT-safe: wait-free.
  bool raise(Fault f) noexcept {
    return (bits_.fetch_or(fault_bit(f), std::memory_order_acq_rel) & fault_bit(f)) == 0;
  }

  /// Clears `f` only if `condition` holds (e.g. "encoder fresh again and operator reset");
  /// returns true if the fault was latched and is now cleared. RT-safe: wait-free.
  bool clear_if(Fault f, bool condition) noexcept {
    if (!condition) {
      return false;
    }
    return (bits_.fetch_and(~fault_bit(f), std::memory_order_acq_rel) & fault_bit(f)) != 0;
  }

  /// True if `f` is latched. RT-safe: wait-free.
  [[nodiscard]] bool is_raised(Fault f) const noexcept {
    return (bits_.load(std::memory_order_acquire) & fault_bit(f)) != 0;
  }

  /// True if any fault is latched, diagnostic ones included (puts_valve_in_safe_state() says which
  /// faults mean the safe state). RT-safe: wait-free.
  [[nodiscard]] bool any() const noexcept { return bits_.load(std::memory_order_acquire) != 0; }

  /// All latched faults as a bitmask of fault_bit(). RT-safe: wait-free.
  [[nodiscard]] std::uint32_t bits() const noexcept {
    return bits_.load(std::memory_order_acquire);
  }

 private:
  std::atomic<std::uint32_t> bits_{0};
};

}  // namespace pdr::runtime

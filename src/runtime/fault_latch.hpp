#pragma once
/// @file
/// Latched fault bits (STYLE §3 "Faults latch"): the RT thread raises a fault and it stays set
/// until it is cleared explicitly, and only when its clearing condition holds. The bits are one
/// lock-free atomic word, so a non-RT thread (telemetry, the logger) may read them while the RT
/// thread raises and clears.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace pdr::runtime {

/// The faults the daemon latches. Each is one bit of FaultLatch::bits().
enum class Fault : std::uint8_t {
  EncoderStale,     ///< No encoder frame within its timeout.
  EncoderRejected,  ///< An encoder frame failed decoding or plausibility.
  TxOverflow,       ///< A valve write returned ENOBUFS.
  LinkDown,         ///< The CAN interface reported ENETDOWN.
  BusOff,           ///< The controller reported bus-off.
  RxOverflow,       ///< The kernel dropped received frames (SO_RXQ_OVFL).
  Overrun,          ///< A cycle missed its deadline by more than one period.
  ParamRejected,    ///< A published parameter set failed validation.
  Exception,        ///< An exception reached the RT thread's firewall.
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
    case Fault::Exception: return "Exception";
    case Fault::Count: break;
  }
  return "Unknown";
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

  /// True if any fault is latched (the valve must be in its safe state). RT-safe: wait-free.
  [[nodiscard]] bool any() const noexcept { return bits_.load(std::memory_order_acquire) != 0; }

  /// All latched faults as a bitmask of fault_bit(). RT-safe: wait-free.
  [[nodiscard]] std::uint32_t bits() const noexcept {
    return bits_.load(std::memory_order_acquire);
  }

 private:
  std::atomic<std::uint32_t> bits_{0};
};

}  // namespace pdr::runtime

#pragma once
/// @file
/// NodeBoot: the master's boot of one CANopen slave, a script of steps run off the RT thread (CiA 302-2
/// "boot slave", reduced to what pdrd needs). A script is built from the config once
/// (canopen/boot_script.hpp) and typically reads:
///
///   1. NMT reset communication → the node's boot-up message (0x700 + id [00]) within boot_timeout
///      (the reset is sent again up to boot_retries times; a node that is already pre-operational and
///      silent still answers a reset with its boot-up)
///   2. reads that check the device: device type 0x1000, identity 0x1018:01..03 (compared under a mask)
///      and values the configuration depends on (the valve's reference value and limits)
///   3. reads the caller needs: the encoder's resolution 0x6001, the valve's reference 0x6311:01, …
///   4. writes: device mode 0x6042 (valve), PDO communication and mapping objects (disable, count 0,
///      entries, count, type, enable), heartbeat producer 0x1017, the consumer of the master's
///      heartbeat 0x1016:01 (valve), the config's extra writes; a write with check Equal is read
///      back and compared
///   5. NMT start → the node's heartbeat says OPERATIONAL within boot_timeout
///
/// SDO requests are expedited, one at a time: a reply must come within sdo_timeout, a request that
/// times out is sent again up to sdo_retries times; an abort ends the boot at once (the device says
/// no; asking again does not change that). A boot-up message in the middle of steps 2..5 (the node
/// reset itself) restarts the script after step 1. On failure failure_text() says which step, which
/// object and why ("SDO abort 0x06040041: object cannot be mapped to the PDO"), and the owner decides
/// when to try again. Non-RT (std::vector, std::string); never blocks: frames go out through a
/// FrameSink and the owner calls poll() at its own rate.

#include <linux/can.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "canopen/nmt.hpp"
#include "canopen/sdo.hpp"

namespace pdr::canopen {

/// Where a master's frames go (pdrd: a queue to the RT thread, which sends them after its cycle's
/// frames). Non-RT callers; send() must not block.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  /// Queues one frame; false when it cannot now (the caller tries again at its next poll).
  virtual bool send(const can_frame& frame) noexcept = 0;
};

/// One step of a boot script.
struct BootStep {
  enum class Kind : std::uint8_t {
    ResetCommunication,  ///< NMT reset communication, then await the boot-up message
    Read,                ///< SDO upload, then `check`
    Write,               ///< SDO download of `size` bytes; with check Equal, read back and compared
    Start,               ///< NMT start, then await a heartbeat saying OPERATIONAL
  };
  /// What the value read (a Read's, or a Write's read-back) must satisfy.
  enum class Check : std::uint8_t {
    None,     ///< Read: the value is only kept (values()); Write: no read-back
    Equal,    ///< (read & mask) == (value & mask)
    AtLeast,  ///< the read, as a signed integer of `size` bytes (1, 2 or 4), >= bound
    AtMost,   ///< likewise <= bound
  };
  Kind kind = Kind::Read;
  ObjectAddress at{};
  std::uint32_t value = 0;           ///< Write: the value; Read with Equal: the expected value
  std::uint8_t size = 4;             ///< Write: 1..4 bytes; AtLeast/AtMost: the object's width
  Check check = Check::None;
  std::uint32_t mask = 0xFFFFFFFF;   ///< Equal: the bits compared (a COB-ID's read-back skips bit 30)
  std::int64_t bound = 0;            ///< AtLeast/AtMost
  std::string what;                  ///< for logs: "device type", "TPDO1 mapping entry 1", …
};

/// Timeouts and retries of one node's boot (canopen.nodes[].boot_*, sdo_*).
struct BootSettings {
  NodeId node = 0;
  std::chrono::milliseconds boot_timeout{2000};  ///< reset → boot-up, and start → OPERATIONAL heartbeat
  int boot_retries = 2;                          ///< resets sent again after a boot-up timeout
  std::chrono::milliseconds sdo_timeout{100};    ///< request → reply
  int sdo_retries = 3;                           ///< requests sent again after a timeout
};

/// How a boot stands.
enum class BootStatus : std::uint8_t { Idle, Running, Done, Failed };
const char* to_string(BootStatus s) noexcept;

/// Why a boot failed.
enum class BootFailure : std::uint8_t {
  None,
  NoBootUp,      ///< no boot-up message after the reset (and its retries)
  NotOperational,///< no OPERATIONAL heartbeat after NMT start
  SdoTimeout,    ///< no reply to a request (and its retries)
  SdoAbort,      ///< the device aborted the transfer (code in failure_code())
  Segmented,     ///< the object is larger than 4 bytes (segmented transfer: not supported)
  Mismatch,      ///< a read (or a write's read-back) fails its check (compared as numbers)
};
const char* to_string(BootFailure f) noexcept;

/// One finished step, for the log.
struct BootStepRecord {
  std::size_t index = 0;           ///< into the script
  std::chrono::nanoseconds took{0};
  int attempts = 1;                ///< requests sent (1 + retries used)
  std::uint32_t value = 0;         ///< Read: the value read
};

class NodeBoot {
 public:
  /// @throws std::invalid_argument for an invalid node id, non-positive timeouts, negative retries,
  ///         or a Write of a size outside 1..4.
  NodeBoot(BootSettings settings, std::vector<BootStep> script);

  /// Starts (or restarts) the script at its first step. Non-RT.
  void start(std::chrono::nanoseconds now, FrameSink& sink);
  /// A frame from the bus: this node's SDO replies, boot-up and heartbeats are used, anything else
  /// is ignored. Returns true when the frame was this node's. Non-RT.
  bool on_frame(const can_frame& frame, std::chrono::nanoseconds now, FrameSink& sink);
  /// Timeouts and retries (a frame the sink refused counts as sent and lost). Call at least every
  /// few ms. Non-RT.
  void poll(std::chrono::nanoseconds now, FrameSink& sink);

  BootStatus status() const noexcept { return status_; }
  BootFailure failure() const noexcept { return failure_; }
  /// The abort code (SdoAbort), the value read (Mismatch) or the object's size (Segmented).
  std::uint32_t failure_code() const noexcept { return failure_code_; }
  /// The step that failed (or runs).
  std::size_t step() const noexcept { return index_; }
  /// "step 6/14 (TPDO1 mapping entry 1: write 0x1A00:01 = 0x60040020): SDO abort 0x06040041 (object
  /// cannot be mapped to the PDO)"; empty unless Failed.
  std::string failure_text() const;
  /// The value each Read step read (0 for the others), valid for steps done.
  const std::vector<std::uint32_t>& values() const noexcept { return values_; }
  /// Finished steps since the last call (the owner logs them). Non-RT.
  std::vector<BootStepRecord> take_records();
  const std::vector<BootStep>& script() const noexcept { return script_; }
  const BootSettings& settings() const noexcept { return settings_; }
  /// Time from start() to Done (0 before).
  std::chrono::nanoseconds took() const noexcept { return took_; }

 private:
  enum class Phase : std::uint8_t { Send, AwaitReply, AwaitReadBack, AwaitBootUp, AwaitOperational };

  void begin_step(std::size_t index, std::chrono::nanoseconds now, FrameSink& sink);
  void transmit(std::chrono::nanoseconds now, FrameSink& sink);
  void finish_step(std::chrono::nanoseconds now, FrameSink& sink, std::uint32_t value = 0);
  void fail(BootFailure why, std::uint32_t code = 0);
  void on_sdo(const SdoReply& reply, std::chrono::nanoseconds now, FrameSink& sink);
  std::chrono::nanoseconds timeout_of_phase() const noexcept;
  int retries_of_phase() const noexcept;

  BootSettings settings_;
  std::vector<BootStep> script_;
  std::vector<std::uint32_t> values_;
  std::vector<BootStepRecord> records_;
  BootStatus status_ = BootStatus::Idle;
  BootFailure failure_ = BootFailure::None;
  std::uint32_t failure_code_ = 0;
  std::size_t index_ = 0;
  Phase phase_ = Phase::Send;
  can_frame request_{};                  ///< the current request (for retries)
  int attempts_ = 0;                     ///< requests of the current phase sent
  std::chrono::nanoseconds deadline_{0};
  std::chrono::nanoseconds step_started_{0};
  std::chrono::nanoseconds started_{0};
  std::chrono::nanoseconds took_{0};
};

}  // namespace pdr::canopen

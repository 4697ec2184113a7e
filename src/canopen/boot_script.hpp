#pragma once
/// @file
/// The boot scripts of pdrd's two CANopen slaves, derived from the frames pdrd exchanges with them
/// (can::FrameLayout) and the `canopen:` section of pdrd.yaml. The PDO mappings are not configured
/// twice: each signal of a frame maps to its profile's object, in byte order, gaps filled with dummy
/// entries (CiA 301: index 0x0005/0x0006/0x0007 = UNSIGNED8/16/32):
///
///   encoder TPDO  position → 0x6004:00, velocity → 0x6030:01 (CiA 406)   transmission type 1 (every SYNC)
///   valve RPDO    control word → 0x6040:00, spool set-point → 0x6300:01 (CiA 408)   type 255 or 1..240
///   valve TPDO    status word → 0x6041:00, actual spool → 0x6301:01                 type 1
///
/// and each PDO is written in CiA 301's order: COB-ID with bit 31 set (disabled), mapping count 0,
/// the entries, the count, the transmission type, the COB-ID without bit 31 (read back, bit 30
/// ignored: many devices report it set). The valve's device mode 0x6042 = 1 comes before its PDOs;
/// then heartbeat producer 0x1017, (valve) the consumer of pdrd's heartbeat 0x1016:01, the config's
/// extra writes, NMT start.
/// Checks before any write: device type 0x1000 (the profile number in its low word, or the whole
/// configured value), identity 0x1018:01..03 where configured, the encoder's resolution 0x6001
/// and total measuring range 0x6002 where configured (an encoder without a speed in its frame has
/// its TPDO mapped to the position 0x6004 alone), the valve's reference value 0x6311:01 (the spool count of 100 % that pdrd's
/// spool scale assumes) and its limits (the spool pdrd may command must lie inside them, or the
/// valve would clip it without a word). Non-RT.

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "can/bus_settings.hpp"
#include "canopen/cia408.hpp"
#include "canopen/node_boot.hpp"

namespace pdr::canopen {

/// A node's device profile (canopen.nodes.<name>.profile).
enum class DeviceProfile : std::uint8_t {
  Cia406,  ///< encoder: remapped and checked as above
  Cia408,  ///< valve: remapped, checked, its state machine driven by pdrd
  Raw,     ///< configured by its vendor's tool: only reset, device type (if given), heartbeat, start
};
const char* to_string(DeviceProfile p) noexcept;

/// An extra SDO write of the config (canopen.nodes.<name>.sdo[]), after the profile's.
struct SdoWrite {
  ObjectAddress at{};
  std::uint32_t value = 0;
  std::uint8_t size = 4;  ///< 1, 2 or 4 bytes
  bool verify = false;    ///< read back and compare (not for command objects like 0x1010 "store")
};

/// One slave (canopen.nodes.encoder / canopen.nodes.valve).
struct NodeSettings {
  NodeId node = 0;
  DeviceProfile profile = DeviceProfile::Raw;
  std::uint32_t device_type = 0;   ///< 0x1000 expected; 0: the profile number only (raw: unchecked)
  std::uint32_t vendor_id = 0;     ///< 0x1018:01 expected; 0: unchecked
  std::uint32_t product_code = 0;  ///< 0x1018:02
  std::uint32_t revision = 0;      ///< 0x1018:03
  std::chrono::milliseconds boot_timeout{2000};
  int boot_retries = 2;
  std::chrono::milliseconds sdo_timeout{100};
  int sdo_retries = 3;
  std::chrono::milliseconds heartbeat_producer{50};  ///< written to the node's 0x1017
  std::chrono::milliseconds heartbeat_timeout{150};  ///< pdrd's consumer time for it (> producer)
  int tpdo = 1;                  ///< the TPDO (1..512) carrying the node's frame to pdrd
  int rpdo = 1;                  ///< valve: the RPDO (1..512) carrying pdrd's command
  std::uint8_t rpdo_transmission = 255;  ///< valve: 255 (on reception) or 1..240 (at the next SYNC)
  std::uint32_t resolution = 0;  ///< encoder: 0x6001 units per revolution expected; 0: unchecked
  /// encoder: 0x6002 total measuring range expected (the position wraps there); 0 or 2^32 (more than
  /// the UNSIGNED32 object holds): unchecked. The speed differentiated from the position needs it
  /// (canopen.nodes.encoder.speed: position).
  std::uint64_t total_range = 0;
  /// encoder: read 0x6002 at boot and compare it with total_range (false: an encoder without the
  /// object, e.g. some of CiA 406's class C1; total_range is then the configured value alone).
  bool check_total_range = true;
  /// valve: consumer time of pdrd's heartbeat written to 0x1016:01 (its fault reaction on loss).
  std::chrono::milliseconds master_heartbeat_timeout{150};
  ValveSafeState safe_state = ValveSafeState::Disabled;  ///< valve: where pdrd's safe command takes it
  /// valve: a fault state is reset by pdrd itself (after fault_reset_delay, at most fault_reset_max
  /// times until an operator's reset-faults), not only by reset-faults.
  bool auto_fault_reset = false;
  std::chrono::milliseconds fault_reset_delay{1000};
  int fault_reset_max = 3;
  std::vector<SdoWrite> sdo;
};

/// canopen: in pdrd.yaml.
struct MasterSettings {
  bool enabled = false;                              ///< false: raw mode (no NMT, no SDO)
  NodeId node = 1;                                   ///< pdrd's own node id (its heartbeat 0x700 + id)
  std::chrono::milliseconds heartbeat_producer{50};  ///< pdrd's heartbeat period
  NodeSettings encoder = make_node(0x10, DeviceProfile::Cia406);  ///< the predefined set's TPDO1 0x190
  NodeSettings valve = make_node(0x20, DeviceProfile::Cia408);   ///< RPDO1 0x220, TPDO1 0x1A0

  static NodeSettings make_node(NodeId id, DeviceProfile profile) {
    NodeSettings n;
    n.node = id;
    n.profile = profile;
    return n;
  }
};

/// The spool counts pdrd may send (controller output limits through the valve layout's scale),
/// which the valve's limits 0x6320:01/0x6321:01 must enclose.
struct SpoolRange {
  std::int64_t lo = -16384;
  std::int64_t hi = 16384;
};

/// The encoder's script. @throws std::invalid_argument naming what cannot be mapped (a big-endian
/// signal, a signal that overlaps another, a PDO number outside 1..512).
std::vector<BootStep> encoder_script(const MasterSettings& master, const can::EncoderLayout& frame);
/// The valve's script: `command` is pdrd's frame to it, `status` the valve's frame to pdrd (the
/// same two fields: its status word in `control_word`, its actual spool in `spool`), `spool` what
/// pdrd may command. @throws std::invalid_argument.
std::vector<BootStep> valve_script(const MasterSettings& master, const can::ValveLayout& command,
                                   const can::ValveLayout& status, SpoolRange spool);
/// The BootSettings of a node.
BootSettings boot_settings(const NodeSettings& node) noexcept;

}  // namespace pdr::canopen

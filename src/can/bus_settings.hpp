#pragma once
/// @file
/// BusSettings and FrameLayout: which transport a process talks CAN over, and where the three
/// messages of the default CANopen-style layout sit. Both the daemon and the plant emulator are
/// configured with these (config/ parses them from YAML); make_bus() opens the transport.
///
/// Default layout (all ids and scales configurable):
///   0x080  SYNC, DLC 0, sent by the daemon every cycle
///   0x190  encoder TPDO1 (node 0x10): int32 LE position (counts), int32 LE velocity (1e-4 rad/s)
///   0x220  valve RPDO1 (node 0x20): uint16 LE control word, int16 LE spool set-point (±16384 = ±100 %)
///   (id)   the cell PLC's set-point PDO, when reference.source is can (setpoint_codec.hpp)
///   0x1A0  valve TPDO1 (node 0x20), with CANopen: uint16 LE status word, int16 LE actual spool
///          (the ValveLayout shape: status word in `control_word`, actual spool in `spool`)

#include <memory>
#include <optional>
#include <span>
#include <string>

#include "can/bus.hpp"
#include "can/encoder_codec.hpp"
#include "can/setpoint_codec.hpp"
#include "can/socketcan_bus.hpp"
#include "can/sync_codec.hpp"
#include "can/udp_bus.hpp"
#include "can/valve_codec.hpp"

namespace pdr::can {

/// The messages the daemon and the emulator exchange, and the cell PLC's set-point.
struct FrameLayout {
  SyncLayout sync{};
  EncoderLayout encoder{};
  ValveLayout valve{};
  std::optional<SetpointLayout> setpoint;  ///< only with reference.source: can
  std::optional<ValveLayout> valve_status;  ///< only with canopen: the valve's status word and actual spool

  /// valve_status's default: the valve layout's shape on TPDO1 of node 0x20. RT-safe: wait-free.
  static ValveLayout default_valve_status() noexcept {
    ValveLayout l;
    l.control_word.id = l.spool.id = 0x1A0;
    return l;
  }
};

/// Checks every layout and that the messages have distinct identifiers. Returns nullptr when
/// valid, else a static text naming what is wrong. RT-safe: wait-free.
const char* check(const FrameLayout& layout) noexcept;

/// The transport.
enum class Transport : std::uint8_t {
  SocketCan,  ///< kernel SocketCAN raw socket (can0, vcan0, …)
  Udp,        ///< cannelloni-compatible CAN over UDP (hosts without kernel CAN)
};

/// Transport and its settings; the receive ids are given to make_bus() by the process.
struct BusSettings {
  Transport transport = Transport::SocketCan;
  SocketCanBus::Config socketcan{};  ///< interface, buffers, error mask (rx_ids filled by make_bus)
  UdpBus::Config udp{};              ///< local and peer address
  /// The bus's bitrate for the bus-load check (bus.bitrate_bps); nullopt: the interface's own, as
  /// the kernel reports it (none for vcan or UDP).
  std::optional<std::uint32_t> bitrate_bps;
};

/// "socketcan vcan0" or "udp 127.0.0.1:20000 -> 127.0.0.1:20001", for logs. Non-RT.
std::string describe(const BusSettings& settings);

/// Opens the transport, receiving only `rx_ids` (SocketCAN: exact filters; UDP: all datagrams from
/// the peer, the caller ignores other ids). Non-RT.
/// @throws std::system_error / std::invalid_argument as the transport's constructor.
std::unique_ptr<Bus> make_bus(const BusSettings& settings, std::span<const CanId> rx_ids);

}  // namespace pdr::can

#pragma once
/// @file
/// SocketCAN error message frames (<linux/can/error.h>): `can_id` carries CAN_ERR_FLAG and a bit mask
/// of error classes (bus-off, controller problems, restarted, protocol violation, …), and the payload
/// (DLC CAN_ERR_DLC = 8) the details. The kernel delivers them only to sockets that set
/// CAN_RAW_ERR_FILTER; a user-space writer may inject them (vcan generates none). Pure functions:
/// RT-safe: wait-free.

#include <linux/can.h>
#include <linux/can/error.h>

#include <cstdint>

#include "can/signal_codec.hpp"

namespace pdr::can {

/// One decoded error frame. Detail bytes beyond the frame's DLC read as 0 (never read past the DLC).
struct [[nodiscard]] ErrorFrameInfo {
  CodecStatus status = CodecStatus::NotErrorFrame;  ///< Ok, or NotErrorFrame / DlcInvalid (DLC > 8)
  std::uint32_t classes = 0;                        ///< CAN_ERR_* class bits (can_id & CAN_ERR_MASK)
  std::uint8_t lost_arbitration_bit = 0;            ///< data[0]: bit number (CAN_ERR_LOSTARB)
  std::uint8_t controller = 0;                      ///< data[1]: CAN_ERR_CRTL_* (CAN_ERR_CRTL)
  std::uint8_t protocol_type = 0;                   ///< data[2]: CAN_ERR_PROT_* (CAN_ERR_PROT)
  std::uint8_t protocol_location = 0;               ///< data[3]: CAN_ERR_PROT_LOC_* (CAN_ERR_PROT)
  std::uint8_t transceiver = 0;                     ///< data[4]: CAN_ERR_TRX_* (CAN_ERR_TRX)
  std::uint8_t tx_error_counter = 0;                ///< data[6] (CAN_ERR_CNT)
  std::uint8_t rx_error_counter = 0;                ///< data[7] (CAN_ERR_CNT)
};

/// Error frames seen, by class (one frame may count in several classes) and by controller state.
struct ErrorFrameCounts {
  std::uint64_t total = 0;              ///< error frames seen
  std::uint64_t tx_timeout = 0;         ///< CAN_ERR_TX_TIMEOUT
  std::uint64_t lost_arbitration = 0;   ///< CAN_ERR_LOSTARB
  std::uint64_t controller = 0;         ///< CAN_ERR_CRTL (any controller problem)
  std::uint64_t protocol = 0;           ///< CAN_ERR_PROT
  std::uint64_t transceiver = 0;        ///< CAN_ERR_TRX
  std::uint64_t no_ack = 0;             ///< CAN_ERR_ACK
  std::uint64_t bus_off = 0;            ///< CAN_ERR_BUSOFF
  std::uint64_t bus_error = 0;          ///< CAN_ERR_BUSERROR
  std::uint64_t restarted = 0;          ///< CAN_ERR_RESTARTED
  std::uint64_t controller_rx_overflow = 0;  ///< CAN_ERR_CRTL_RX_OVERFLOW
  std::uint64_t controller_tx_overflow = 0;  ///< CAN_ERR_CRTL_TX_OVERFLOW
  std::uint64_t error_warning = 0;      ///< CAN_ERR_CRTL_RX_WARNING or _TX_WARNING
  std::uint64_t error_passive = 0;      ///< CAN_ERR_CRTL_RX_PASSIVE or _TX_PASSIVE
  std::uint64_t error_active = 0;       ///< CAN_ERR_CRTL_ACTIVE (recovered)
};

/// Decodes an error frame; NotErrorFrame when CAN_ERR_FLAG is clear, DlcInvalid for DLC > 8.
/// RT-safe: wait-free.
ErrorFrameInfo decode_error_frame(const can_frame& frame) noexcept;

/// Adds one decoded error frame (status Ok) to the counts; anything else is ignored. RT-safe: wait-free.
void count_error_frame(const ErrorFrameInfo& info, ErrorFrameCounts& counts) noexcept;

}  // namespace pdr::can

#include "can/error_frame_codec.hpp"

namespace pdr::can {

ErrorFrameInfo decode_error_frame(const can_frame& frame) noexcept {
  ErrorFrameInfo info{};
  if ((frame.can_id & CAN_ERR_FLAG) == 0) return info;
  if (frame.len > CAN_MAX_DLEN) {
    info.status = CodecStatus::DlcInvalid;
    return info;
  }
  info.status = CodecStatus::Ok;
  info.classes = frame.can_id & CAN_ERR_MASK;
  // An injected or truncated error frame may be shorter than CAN_ERR_DLC: bytes past it stay 0.
  const auto byte = [&frame](unsigned i) -> std::uint8_t { return i < frame.len ? frame.data[i] : 0; };
  info.lost_arbitration_bit = byte(0);
  info.controller = byte(1);
  info.protocol_type = byte(2);
  info.protocol_location = byte(3);
  info.transceiver = byte(4);
  info.tx_error_counter = byte(6);
  info.rx_error_counter = byte(7);
  return info;
}

void count_error_frame(const ErrorFrameInfo& info, ErrorFrameCounts& counts) noexcept {
  if (info.status != CodecStatus::Ok) return;
  const std::uint32_t c = info.classes;
  ++counts.total;
  counts.tx_timeout += (c & CAN_ERR_TX_TIMEOUT) ? 1 : 0;
  counts.lost_arbitration += (c & CAN_ERR_LOSTARB) ? 1 : 0;
  counts.controller += (c & CAN_ERR_CRTL) ? 1 : 0;
  counts.protocol += (c & CAN_ERR_PROT) ? 1 : 0;
  counts.transceiver += (c & CAN_ERR_TRX) ? 1 : 0;
  counts.no_ack += (c & CAN_ERR_ACK) ? 1 : 0;
  counts.bus_off += (c & CAN_ERR_BUSOFF) ? 1 : 0;
  counts.bus_error += (c & CAN_ERR_BUSERROR) ? 1 : 0;
  counts.restarted += (c & CAN_ERR_RESTARTED) ? 1 : 0;
  if (c & CAN_ERR_CRTL) {
    const std::uint8_t d = info.controller;
    counts.controller_rx_overflow += (d & CAN_ERR_CRTL_RX_OVERFLOW) ? 1 : 0;
    counts.controller_tx_overflow += (d & CAN_ERR_CRTL_TX_OVERFLOW) ? 1 : 0;
    counts.error_warning += (d & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) ? 1 : 0;
    counts.error_passive += (d & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) ? 1 : 0;
    counts.error_active += (d & CAN_ERR_CRTL_ACTIVE) ? 1 : 0;
  }
}

}  // namespace pdr::can

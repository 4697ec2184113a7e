#include "canopen/emcy.hpp"

#include <cstring>

namespace pdr::canopen {

can_frame make_emcy(NodeId node, const Emergency& e) noexcept {
  can_frame f{};
  f.can_id = kEmcyBase + node;
  f.len = 8;
  f.data[0] = static_cast<std::uint8_t>(e.code & 0xFF);
  f.data[1] = static_cast<std::uint8_t>(e.code >> 8);
  f.data[2] = e.error_register;
  for (std::size_t i = 0; i < e.manufacturer.size(); ++i) f.data[3 + i] = e.manufacturer[i];
  return f;
}

EmergencyFrame decode_emcy(const can_frame& frame, NodeId node) noexcept {
  EmergencyFrame r;
  if (!is_valid_node(node)) return r;  // InvalidSpec
  r.status = can::check_header(frame, can::CanId{kEmcyBase + node, false}, 8);
  if (r.status != can::CodecStatus::Ok) return r;
  if (frame.len != 8) {
    r.status = can::CodecStatus::DlcInvalid;
    return r;
  }
  r.emcy.code = static_cast<std::uint16_t>(frame.data[0] | frame.data[1] << 8);
  r.emcy.error_register = frame.data[2];
  for (std::size_t i = 0; i < r.emcy.manufacturer.size(); ++i) r.emcy.manufacturer[i] = frame.data[3 + i];
  return r;
}

std::optional<NodeId> emcy_node(const can_frame& frame) noexcept {
  if ((frame.can_id & (CAN_EFF_FLAG | CAN_ERR_FLAG | CAN_RTR_FLAG)) != 0) return std::nullopt;
  const std::uint32_t id = frame.can_id & CAN_SFF_MASK;
  if (id <= kEmcyBase || id > kEmcyBase + kMaxNodeId) return std::nullopt;
  return static_cast<NodeId>(id - kEmcyBase);
}

const char* eec_text(std::uint16_t code) noexcept {
  switch (code) {  // the codes CiA 301 defines one by one
    case 0x0000: return "error reset or no error";
    case 0x1000: return "generic error";
    case 0x8100: return "communication";
    case 0x8110: return "CAN overrun (objects lost)";
    case 0x8120: return "CAN in error passive mode";
    case 0x8130: return "life guard error or heartbeat error";
    case 0x8140: return "recovered from bus off";
    case 0x8150: return "CAN-ID collision";
    case 0x8200: return "protocol error";
    case 0x8210: return "PDO not processed due to length error";
    case 0x8220: return "PDO length exceeded";
    case 0x8230: return "DAM MPDO not processed, destination object not available";
    case 0x8240: return "unexpected SYNC data length";
    case 0x8250: return "RPDO timeout";
    default: break;
  }
  switch (code >> 8) {  // then the classes
    case 0x00: return "error reset or no error";
    case 0x10: return "generic error";
    case 0x20: return "current";
    case 0x21: return "current, device input side";
    case 0x22: return "current inside the device";
    case 0x23: return "current, device output side";
    case 0x30: return "voltage";
    case 0x31: return "mains voltage";
    case 0x32: return "voltage inside the device";
    case 0x33: return "output voltage";
    case 0x40: return "temperature";
    case 0x41: return "ambient temperature";
    case 0x42: return "device temperature";
    case 0x50: return "device hardware";
    case 0x60: return "device software";
    case 0x61: return "internal software";
    case 0x62: return "user software";
    case 0x63: return "data set";
    case 0x70: return "additional modules";
    case 0x80: return "monitoring";
    case 0x81: return "communication";
    case 0x82: return "protocol error";
    case 0x90: return "external error";
    case 0xF0: return "additional functions";
    case 0xFF: return "device specific";
    default: break;
  }
  return "reserved error code";
}

const char* error_register_text(std::uint8_t reg, char* out, std::size_t size) noexcept {
  static constexpr const char* kNames[8] = {"generic", "current", "voltage", "temperature", "communication",
                                            "device profile", "reserved bit 6", "manufacturer"};
  if (size == 0) return out;
  out[0] = '\0';
  if (reg == 0) {
    std::strncat(out, "none", size - 1);
    return out;
  }
  for (int bit = 0; bit < 8; ++bit) {
    if ((reg & (1U << bit)) == 0) continue;
    if (out[0] != '\0') std::strncat(out, ", ", size - 1 - std::strlen(out));
    std::strncat(out, kNames[bit], size - 1 - std::strlen(out));
  }
  return out;
}

}  // namespace pdr::canopen

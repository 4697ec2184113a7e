#include "canopen/sdo.hpp"

namespace pdr::canopen {

namespace {

constexpr std::uint8_t kDlc = 8;

// Command specifier fields of byte 0.
constexpr std::uint8_t specifier(std::uint8_t b0) noexcept { return static_cast<std::uint8_t>(b0 >> 5); }
constexpr std::uint8_t empty_bytes(std::uint8_t b0) noexcept { return static_cast<std::uint8_t>((b0 >> 2) & 0x3); }
constexpr bool expedited(std::uint8_t b0) noexcept { return (b0 & 0x2) != 0; }
constexpr bool size_indicated(std::uint8_t b0) noexcept { return (b0 & 0x1) != 0; }

// Client command specifiers (ccs) and server command specifiers (scs) of the initiate services.
constexpr std::uint8_t kCcsDownload = 1, kCcsUpload = 2, kAbort = 4;
constexpr std::uint8_t kScsUpload = 2, kScsDownload = 3;

std::uint32_t data_of(const can_frame& f) noexcept {
  return static_cast<std::uint32_t>(f.data[4]) | static_cast<std::uint32_t>(f.data[5]) << 8 |
         static_cast<std::uint32_t>(f.data[6]) << 16 | static_cast<std::uint32_t>(f.data[7]) << 24;
}

/// The value's low `size` bytes (size 0: all four).
std::uint32_t masked(std::uint32_t value, std::uint8_t size) noexcept {
  return size == 0 || size >= 4 ? value : value & ((1U << (8U * size)) - 1U);
}

can_frame make(std::uint32_t cob_id, std::uint8_t b0, ObjectAddress at, std::uint32_t data) noexcept {
  can_frame f{};
  f.can_id = cob_id;
  f.len = kDlc;
  f.data[0] = b0;
  f.data[1] = static_cast<std::uint8_t>(at.index & 0xFF);
  f.data[2] = static_cast<std::uint8_t>(at.index >> 8);
  f.data[3] = at.sub;
  for (int i = 0; i < 4; ++i) f.data[4 + i] = static_cast<std::uint8_t>(data >> (8 * i));
  return f;
}

/// The expedited byte 0 for `size` data bytes: base | n << 2 | e | s.
std::uint8_t expedited_b0(std::uint8_t base, std::uint8_t size) noexcept {
  const std::uint8_t n = static_cast<std::uint8_t>(4 - (size < 1 ? 1 : size > 4 ? 4 : size));
  return static_cast<std::uint8_t>(base | n << 2 | 0x3);
}

can::CodecStatus check(const can_frame& frame, std::uint32_t id) noexcept {
  const can::CodecStatus s = can::check_header(frame, can::CanId{id, false}, kDlc);
  if (s != can::CodecStatus::Ok) return s;
  return frame.len == kDlc ? can::CodecStatus::Ok : can::CodecStatus::DlcInvalid;
}

ObjectAddress address_of(const can_frame& f) noexcept {
  return {static_cast<std::uint16_t>(f.data[1] | f.data[2] << 8), f.data[3]};
}

}  // namespace

const char* abort_text(std::uint32_t code) noexcept {
  switch (code) {
    case abort_code::kToggleBit: return "toggle bit not alternated";
    case abort_code::kTimeout: return "SDO protocol timed out";
    case abort_code::kCommandSpecifier: return "client/server command specifier not valid or unknown";
    case 0x05040002: return "invalid block size";
    case 0x05040003: return "invalid sequence number";
    case 0x05040004: return "CRC error";
    case abort_code::kOutOfMemory: return "out of memory";
    case abort_code::kUnsupportedAccess: return "unsupported access to an object";
    case abort_code::kWriteOnly: return "attempt to read a write only object";
    case abort_code::kReadOnly: return "attempt to write a read only object";
    case abort_code::kNoObject: return "object does not exist in the object dictionary";
    case abort_code::kNotMappable: return "object cannot be mapped to the PDO";
    case abort_code::kPdoLength: return "the number and length of the objects to be mapped would exceed PDO length";
    case abort_code::kIncompatible: return "general parameter incompatibility reason";
    case 0x06040047: return "general internal incompatibility in the device";
    case abort_code::kHardware: return "access failed due to a hardware error";
    case abort_code::kLengthMismatch: return "data type does not match, length of service parameter does not match";
    case abort_code::kLengthTooHigh: return "data type does not match, length of service parameter too high";
    case abort_code::kLengthTooLow: return "data type does not match, length of service parameter too low";
    case abort_code::kNoSubIndex: return "sub-index does not exist";
    case abort_code::kInvalidValue: return "invalid value for parameter (download only)";
    case abort_code::kValueTooHigh: return "value of parameter written too high (download only)";
    case abort_code::kValueTooLow: return "value of parameter written too low (download only)";
    case 0x06090036: return "maximum value is less than minimum value";
    case 0x060A0023: return "resource not available: SDO connection";
    case abort_code::kGeneral: return "general error";
    case abort_code::kCannotStore: return "data cannot be transferred or stored to the application";
    case abort_code::kLocalControl: return "data cannot be transferred or stored to the application because of local control";
    case abort_code::kDeviceState: return "data cannot be transferred or stored to the application because of the present device state";
    case abort_code::kNoDictionary: return "object dictionary dynamic generation fails or no object dictionary is present";
    case 0x08000024: return "no data available";
  }
  return "unknown abort code";
}

can_frame make_sdo_download(NodeId node, ObjectAddress at, std::uint32_t value, std::uint8_t size) noexcept {
  return make(kSdoRequestBase + node, expedited_b0(kCcsDownload << 5, size), at, masked(value, size));
}

can_frame make_sdo_upload(NodeId node, ObjectAddress at) noexcept {
  return make(kSdoRequestBase + node, kCcsUpload << 5, at, 0);
}

can_frame make_sdo_abort(NodeId node, ObjectAddress at, std::uint32_t code, bool from_server) noexcept {
  return make((from_server ? kSdoResponseBase : kSdoRequestBase) + node, kAbort << 5, at, code);
}

can_frame make_sdo_download_done(NodeId node, ObjectAddress at) noexcept {
  return make(kSdoResponseBase + node, kScsDownload << 5, at, 0);
}

can_frame make_sdo_upload_data(NodeId node, ObjectAddress at, std::uint32_t value, std::uint8_t size) noexcept {
  return make(kSdoResponseBase + node, expedited_b0(kScsUpload << 5, size), at, masked(value, size));
}

SdoReply decode_sdo_reply(const can_frame& frame, NodeId node) noexcept {
  SdoReply r;
  if (!is_valid_node(node)) return r;  // InvalidSpec
  r.status = check(frame, kSdoResponseBase + node);
  if (r.status != can::CodecStatus::Ok) return r;
  const std::uint8_t b0 = frame.data[0];
  r.at = address_of(frame);
  r.value = data_of(frame);
  switch (specifier(b0)) {
    case kScsDownload:
      r.kind = SdoReplyKind::DownloadDone;
      r.value = 0;
      return r;
    case kScsUpload:
      if (!expedited(b0)) {
        r.kind = SdoReplyKind::Segmented;  // s = 1: bytes 4..7 give the size; s = 0: unknown (value 0)
        if (!size_indicated(b0)) r.value = 0;
        return r;
      }
      r.kind = SdoReplyKind::UploadData;
      r.size = size_indicated(b0) ? static_cast<std::uint8_t>(4 - empty_bytes(b0)) : 0;
      r.value = masked(r.value, r.size);
      return r;
    case kAbort:
      r.kind = SdoReplyKind::Abort;
      return r;
    default:
      r.status = can::CodecStatus::OutOfRange;
      return r;
  }
}

SdoRequest decode_sdo_request(const can_frame& frame, NodeId node) noexcept {
  SdoRequest r;
  if (!is_valid_node(node)) return r;  // InvalidSpec
  r.status = check(frame, kSdoRequestBase + node);
  if (r.status != can::CodecStatus::Ok) return r;
  const std::uint8_t b0 = frame.data[0];
  r.at = address_of(frame);
  switch (specifier(b0)) {
    case kCcsDownload:
      if (!expedited(b0)) return r;  // Unsupported: a segmented download
      r.kind = SdoRequestKind::Download;
      r.size = size_indicated(b0) ? static_cast<std::uint8_t>(4 - empty_bytes(b0)) : 0;
      r.value = masked(data_of(frame), r.size);
      return r;
    case kCcsUpload:
      r.kind = SdoRequestKind::Upload;
      return r;
    case kAbort:
      r.kind = SdoRequestKind::Abort;
      r.value = data_of(frame);
      return r;
    default:
      return r;  // Unsupported: segments, block transfers (ccs 0, 3, 5, 6) and ccs 7
  }
}

}  // namespace pdr::canopen

#pragma once
/// @file
/// CiA 301 SDO, expedited transfers only (≤ 4 data bytes: every object pdrd configures or reads
/// fits), at the byte level. A request goes to 0x600 + node, the response comes on 0x580 + node,
/// both always with DLC 8:
///
///   byte 0     command specifier: bits 7..5 ccs/scs, bits 3..2 n (bytes 4..7 without data),
///              bit 1 e (expedited), bit 0 s (size indicated)
///   byte 1..2  index, little endian     byte 3  sub-index      byte 4..7  data or abort code, LE
///
///   download (write)  client 0x23/0x27/0x2B/0x2F (4/3/2/1 bytes)    server 0x60
///   upload (read)     client 0x40                                    server 0x43/0x47/0x4B/0x4F, or
///                                                                    0x42 (size not indicated), or
///                                                                    0x41 (segmented: > 4 bytes)
///   abort             either side 0x80, bytes 4..7 the abort code
///
/// A response belongs to the request with the same index and sub-index (the multiplexer); anything
/// else on 0x580 + node is a stray (WrongMultiplexer). Segmented and block transfers are not
/// implemented: a 0x41 answer is reported as Segmented, and the client aborts the transfer.
/// Both sides are here: the client (pdrd's master) and the server (the plant emulator).
/// Pure functions on `struct can_frame`: RT-safe: wait-free.

#include <linux/can.h>

#include <cstdint>

#include "can/signal_codec.hpp"
#include "canopen/nmt.hpp"

namespace pdr::canopen {

/// An object dictionary entry.
struct ObjectAddress {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  friend constexpr bool operator==(const ObjectAddress&, const ObjectAddress&) = default;
};

/// SDO abort codes (CiA 301 §7.2.4.3.17) a master meets while configuring a device.
namespace abort_code {
inline constexpr std::uint32_t kToggleBit = 0x05030000;
inline constexpr std::uint32_t kTimeout = 0x05040000;
inline constexpr std::uint32_t kCommandSpecifier = 0x05040001;
inline constexpr std::uint32_t kOutOfMemory = 0x05040005;
inline constexpr std::uint32_t kUnsupportedAccess = 0x06010000;
inline constexpr std::uint32_t kWriteOnly = 0x06010001;
inline constexpr std::uint32_t kReadOnly = 0x06010002;
inline constexpr std::uint32_t kNoObject = 0x06020000;
inline constexpr std::uint32_t kNotMappable = 0x06040041;
inline constexpr std::uint32_t kPdoLength = 0x06040042;
inline constexpr std::uint32_t kIncompatible = 0x06040043;
inline constexpr std::uint32_t kHardware = 0x06060000;
inline constexpr std::uint32_t kLengthMismatch = 0x06070010;
inline constexpr std::uint32_t kLengthTooHigh = 0x06070012;
inline constexpr std::uint32_t kLengthTooLow = 0x06070013;
inline constexpr std::uint32_t kNoSubIndex = 0x06090011;
inline constexpr std::uint32_t kInvalidValue = 0x06090030;
inline constexpr std::uint32_t kValueTooHigh = 0x06090031;
inline constexpr std::uint32_t kValueTooLow = 0x06090032;
inline constexpr std::uint32_t kGeneral = 0x08000000;
inline constexpr std::uint32_t kCannotStore = 0x08000020;
inline constexpr std::uint32_t kLocalControl = 0x08000021;
inline constexpr std::uint32_t kDeviceState = 0x08000022;
inline constexpr std::uint32_t kNoDictionary = 0x08000023;
}  // namespace abort_code

/// The meaning of an abort code as CiA 301 words it ("object does not exist in the object
/// dictionary", …); "unknown abort code" for one it does not define. RT-safe: wait-free.
const char* abort_text(std::uint32_t code) noexcept;

/// A download (write) request of `size` bytes (1..4) of `value` (little endian, the bytes above
/// `size` zero) to `node`. RT-safe: wait-free.
can_frame make_sdo_download(NodeId node, ObjectAddress at, std::uint32_t value, std::uint8_t size) noexcept;
/// An upload (read) request. RT-safe: wait-free.
can_frame make_sdo_upload(NodeId node, ObjectAddress at) noexcept;
/// An abort: from the client (`from_server` false, on 0x600 + node) or the server (0x580 + node).
/// RT-safe: wait-free.
can_frame make_sdo_abort(NodeId node, ObjectAddress at, std::uint32_t code, bool from_server) noexcept;
/// The server's answers: download done; expedited upload of `size` bytes (1..4). RT-safe: wait-free.
can_frame make_sdo_download_done(NodeId node, ObjectAddress at) noexcept;
can_frame make_sdo_upload_data(NodeId node, ObjectAddress at, std::uint32_t value, std::uint8_t size) noexcept;

/// What a server's frame says.
enum class SdoReplyKind : std::uint8_t {
  DownloadDone,  ///< 0x60: the write was accepted
  UploadData,    ///< 0x4x expedited: `value`, `size` bytes (size 0: not indicated, all 4 bytes)
  Segmented,     ///< 0x41: the object is larger than 4 bytes (`value` = its size); not supported
  Abort,         ///< 0x80: `value` = the abort code
};

/// One decoded server frame.
struct [[nodiscard]] SdoReply {
  /// Ok; WrongId (not 0x580 + node), WrongFormat, RemoteFrame, ErrorFrame; DlcTooShort / DlcInvalid
  /// (DLC ≠ 8); OutOfRange (a command specifier a server does not send in answer to an initiate
  /// request: segment responses, block transfers).
  can::CodecStatus status = can::CodecStatus::InvalidSpec;
  SdoReplyKind kind = SdoReplyKind::Abort;
  ObjectAddress at{};
  std::uint32_t value = 0;  ///< data (bytes above `size` zero), segmented size, or abort code
  std::uint8_t size = 0;    ///< UploadData: 1..4, or 0 when the server did not indicate it
};
/// Decodes a server frame of `node`. RT-safe: wait-free.
SdoReply decode_sdo_reply(const can_frame& frame, NodeId node) noexcept;

/// What a client's frame asks (the server side: the plant emulator).
enum class SdoRequestKind : std::uint8_t {
  Download,     ///< expedited write of `size` bytes (size 0: not indicated, take all 4)
  Upload,       ///< read
  Abort,        ///< the client aborts (`value` = code)
  Unsupported,  ///< segmented or block transfers (the server answers abort 0x05040001)
};

/// One decoded client frame.
struct [[nodiscard]] SdoRequest {
  can::CodecStatus status = can::CodecStatus::InvalidSpec;  ///< as SdoReply::status, for 0x600 + node
  SdoRequestKind kind = SdoRequestKind::Unsupported;
  ObjectAddress at{};
  std::uint32_t value = 0;
  std::uint8_t size = 0;
};
/// Decodes a client frame addressed to `node`. RT-safe: wait-free.
SdoRequest decode_sdo_request(const can_frame& frame, NodeId node) noexcept;

}  // namespace pdr::canopen

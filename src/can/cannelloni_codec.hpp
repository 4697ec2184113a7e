#pragma once
/// @file
/// The cannelloni UDP wire format, version 2 (github.com/mguentner/cannelloni: cannelloni.h,
/// parser.cpp, doc/udp_format.md), for classic CAN. Everything is big-endian (network order):
///
///   datagram  = header, then `count` frame records, nothing after them
///   header    = version u8 (= 2) | op_code u8 (0 = DATA; 1 ACK, 2 NACK are TCP-only) |
///               seq_no u8 (+1 per datagram, wraps at 256) | count u16          — 5 bytes
///   record    = can_id u32 (the SocketCAN word, with CAN_EFF_FLAG/RTR/ERR flags) |
///               len u8 (payload length; bit 0x80 = CAN FD record) |
///               [flags u8 — CAN FD records only] |
///               data[len & 0x7F] — absent when CAN_RTR_FLAG is set (len is then the requested DLC)
///
/// check_datagram() validates a whole datagram before any frame of it is used, so a datagram is taken
/// or rejected as a unit and nothing past its end is ever read. CAN FD records are well-formed but not
/// supported here: they are skipped and counted. Pure functions: RT-safe: wait-free.

#include <linux/can.h>

#include <cstddef>
#include <cstdint>
#include <span>

namespace pdr::can::cannelloni {

inline constexpr std::uint8_t kVersion = 2;           ///< CANNELLONI_FRAME_VERSION
inline constexpr std::uint8_t kOpData = 0;            ///< op_codes::DATA
inline constexpr std::size_t kHeaderBytes = 5;        ///< CANNELLONI_DATA_PACKET_BASE_SIZE
inline constexpr std::size_t kRecordHeaderBytes = 5;  ///< CANNELLONI_FRAME_BASE_SIZE (can_id + len)
inline constexpr std::uint8_t kFdFlag = 0x80;         ///< CANFD_FRAME, in `len`
inline constexpr std::size_t kFdMaxLen = 64;          ///< CANFD_MAX_DLEN
/// Largest datagram a single classic frame needs: header + record header + 8 data bytes.
inline constexpr std::size_t kMaxSingleFrameBytes = kHeaderBytes + kRecordHeaderBytes + CAN_MAX_DLEN;

/// Why a datagram was rejected.
enum class [[nodiscard]] DatagramStatus : std::uint8_t {
  Ok,
  TooShort,       ///< fewer than the 5 header bytes
  BadVersion,     ///< version != 2
  BadOpCode,      ///< op_code != DATA
  Truncated,      ///< a record is cut off by the end of the datagram
  CountMismatch,  ///< fewer records than `count` (datagram ends between records), or bytes after the last
  BadLength,      ///< classic record with len > 8, or CAN FD record with len > 64
  BadCanId,       ///< standard (non-EFF, non-ERR) record with identifier bits above bit 10
};

/// Enumerator name, for logs. RT-safe: wait-free.
const char* to_string(DatagramStatus status) noexcept;

/// Result of check_datagram().
struct [[nodiscard]] DatagramInfo {
  DatagramStatus status = DatagramStatus::TooShort;  ///< Ok, or why the datagram was rejected
  std::uint8_t seq_no = 0;                           ///< header sequence number (valid from BadOpCode on)
  std::uint16_t count = 0;                           ///< header record count
  std::uint16_t classic_frames = 0;                  ///< classic CAN records (status Ok)
  std::uint16_t fd_frames = 0;                       ///< CAN FD records, to be skipped (status Ok)
};

/// Validates a whole datagram. RT-safe: wait-free.
DatagramInfo check_datagram(std::span<const std::uint8_t> datagram) noexcept;

/// Reads the next classic record at or after byte `offset` of a datagram check_datagram() accepted,
/// skipping CAN FD records; `offset` starts at kHeaderBytes. Returns the offset after the record read,
/// or 0 when no classic record is left (then `frame` is untouched). Bounds-checked even so. Remote
/// frames come back with zero data and len = their DLC. RT-safe: wait-free.
std::size_t next_classic_frame(std::span<const std::uint8_t> datagram, std::size_t offset, can_frame& frame) noexcept;

/// Writes a one-record DATA datagram carrying `frame` with sequence number `seq_no` into `out`.
/// Returns its size, or 0 if the frame is not a well-formed classic frame (is_well_formed()) or `out`
/// is too small. RT-safe: wait-free.
std::size_t encode_datagram(const can_frame& frame, std::uint8_t seq_no, std::span<std::uint8_t> out) noexcept;

/// How a received sequence number relates to the previous accepted one.
enum class SeqVerdict : std::uint8_t {
  InOrder,    ///< previous + 1 (mod 256)
  Gap,        ///< previous + 2 … previous + 128: `missing` datagrams skipped (lost, or yet to come)
  Late,       ///< previous − 127 … previous − 1: arrived after a later one (reordered)
  Duplicate,  ///< equal to the previous
};

/// Result of classify_sequence().
struct SeqResult {
  SeqVerdict verdict = SeqVerdict::InOrder;  ///< the relation
  std::uint8_t missing = 0;                  ///< datagrams skipped, for Gap
};

/// Classifies `seq` against the previous accepted `last` with u8 wrap-around (serial-number
/// arithmetic: the nearer interpretation wins, a forward jump of up to 128 is a gap). RT-safe: wait-free.
constexpr SeqResult classify_sequence(std::uint8_t last, std::uint8_t seq) noexcept {
  const auto d = static_cast<std::uint8_t>(seq - last);
  if (d == 0) return {SeqVerdict::Duplicate, 0};
  if (d == 1) return {SeqVerdict::InOrder, 0};
  if (d <= 128) return {SeqVerdict::Gap, static_cast<std::uint8_t>(d - 1)};
  return {SeqVerdict::Late, 0};
}

}  // namespace pdr::can::cannelloni

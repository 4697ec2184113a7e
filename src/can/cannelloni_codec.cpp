#include "can/cannelloni_codec.hpp"

#include <cstring>

#include "can/can_id.hpp"

namespace pdr::can::cannelloni {
namespace {

std::uint32_t load_be32(const std::uint8_t* p) noexcept {
  return (static_cast<std::uint32_t>(p[0]) << 24U) | (static_cast<std::uint32_t>(p[1]) << 16U) |
         (static_cast<std::uint32_t>(p[2]) << 8U) | static_cast<std::uint32_t>(p[3]);
}

void store_be32(std::uint8_t* p, std::uint32_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v >> 24U);
  p[1] = static_cast<std::uint8_t>(v >> 16U);
  p[2] = static_cast<std::uint8_t>(v >> 8U);
  p[3] = static_cast<std::uint8_t>(v);
}

/// One record's layout, parsed from its header bytes.
struct Record {
  canid_t can_id;
  std::uint8_t len;        // payload length (FD flag removed)
  bool fd;
  std::size_t data_at;     // offset of the data section
  std::size_t data_bytes;  // bytes on the wire (0 for RTR)
};

/// Parses the record at `at` (which has >= kRecordHeaderBytes bytes); returns false on Truncated.
bool parse_record(std::span<const std::uint8_t> d, std::size_t at, Record& r) noexcept {
  r.can_id = load_be32(d.data() + at);
  const std::uint8_t len_byte = d[at + 4];
  r.fd = (len_byte & kFdFlag) != 0;
  r.len = static_cast<std::uint8_t>(len_byte & ~kFdFlag);
  r.data_at = at + kRecordHeaderBytes + (r.fd ? 1U : 0U);  // FD records carry a flags byte
  r.data_bytes = (r.can_id & CAN_RTR_FLAG) != 0 ? 0U : r.len;  // RTR: no data section despite len
  return r.data_at <= d.size() && d.size() - r.data_at >= r.data_bytes;
}

}  // namespace

const char* to_string(DatagramStatus status) noexcept {
  switch (status) {
    case DatagramStatus::Ok: return "Ok";
    case DatagramStatus::TooShort: return "TooShort";
    case DatagramStatus::BadVersion: return "BadVersion";
    case DatagramStatus::BadOpCode: return "BadOpCode";
    case DatagramStatus::Truncated: return "Truncated";
    case DatagramStatus::CountMismatch: return "CountMismatch";
    case DatagramStatus::BadLength: return "BadLength";
    case DatagramStatus::BadCanId: return "BadCanId";
  }
  return "Unknown";
}

DatagramInfo check_datagram(std::span<const std::uint8_t> d) noexcept {
  DatagramInfo info{};
  if (d.size() < kHeaderBytes) return info;  // TooShort
  info.seq_no = d[2];
  info.count = static_cast<std::uint16_t>((d[3] << 8U) | d[4]);
  if (d[0] != kVersion) {
    info.status = DatagramStatus::BadVersion;
    return info;
  }
  if (d[1] != kOpData) {
    info.status = DatagramStatus::BadOpCode;
    return info;
  }
  std::size_t at = kHeaderBytes;
  for (unsigned i = 0; i < info.count; ++i) {
    const std::size_t left = d.size() - at;
    if (left == 0) {
      info.status = DatagramStatus::CountMismatch;
      return info;
    }
    if (left < kRecordHeaderBytes) {
      info.status = DatagramStatus::Truncated;
      return info;
    }
    Record r{};
    const bool complete = parse_record(d, at, r);
    // Length is judged before completeness: a len of 0x7F is corrupt, not merely cut off.
    if (r.len > (r.fd ? kFdMaxLen : CAN_MAX_DLEN)) {
      info.status = DatagramStatus::BadLength;
      return info;
    }
    if (!complete) {
      info.status = DatagramStatus::Truncated;
      return info;
    }
    if (!r.fd && (r.can_id & (CAN_EFF_FLAG | CAN_ERR_FLAG)) == 0 && (r.can_id & CAN_EFF_MASK) > CAN_SFF_MASK) {
      info.status = DatagramStatus::BadCanId;
      return info;
    }
    if (r.fd) {
      ++info.fd_frames;
    } else {
      ++info.classic_frames;
    }
    at = r.data_at + r.data_bytes;
  }
  info.status = at == d.size() ? DatagramStatus::Ok : DatagramStatus::CountMismatch;
  return info;
}

std::size_t next_classic_frame(std::span<const std::uint8_t> d, std::size_t at, can_frame& frame) noexcept {
  while (at >= kHeaderBytes && at < d.size() && d.size() - at >= kRecordHeaderBytes) {
    Record r{};
    if (!parse_record(d, at, r) || r.len > (r.fd ? kFdMaxLen : CAN_MAX_DLEN)) return 0;
    const std::size_t next = r.data_at + r.data_bytes;
    if (!r.fd) {
      can_frame f{};
      f.can_id = r.can_id;
      f.len = r.len;
      std::memcpy(f.data, d.data() + r.data_at, r.data_bytes);
      frame = f;
      return next;
    }
    at = next;
  }
  return 0;
}

std::size_t encode_datagram(const can_frame& frame, std::uint8_t seq_no, std::span<std::uint8_t> out) noexcept {
  if (!is_well_formed(frame)) return 0;
  const bool rtr = (frame.can_id & CAN_RTR_FLAG) != 0;
  const std::size_t data_bytes = rtr ? 0U : frame.len;
  const std::size_t size = kHeaderBytes + kRecordHeaderBytes + data_bytes;
  if (out.size() < size) return 0;
  out[0] = kVersion;
  out[1] = kOpData;
  out[2] = seq_no;
  out[3] = 0;  // count = 1, big-endian
  out[4] = 1;
  store_be32(&out[kHeaderBytes], frame.can_id);
  out[kHeaderBytes + 4] = frame.len;
  std::memcpy(&out[kHeaderBytes + kRecordHeaderBytes], frame.data, data_bytes);
  return size;
}

}  // namespace pdr::can::cannelloni

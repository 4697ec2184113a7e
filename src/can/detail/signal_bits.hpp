#pragma once
/// @file
/// Unchecked byte-level helpers of signal_codec: callers have validated the spec (length 1/2/4,
/// byte_offset + length <= 8) and the DLC first. Internal to pdr::can. RT-safe: wait-free.

#include <cmath>
#include <cstdint>

#include "can/signal_codec.hpp"

namespace pdr::can::detail {

/// Smallest and largest raw value the field can hold, as doubles (exact for <= 32 bits).
struct RawBounds {
  double lo;
  double hi;
};

inline RawBounds raw_bounds(const SignalSpec& spec) noexcept {
  const int bits = 8 * spec.length_bytes;
  if (spec.is_signed) {
    const double half = std::ldexp(1.0, bits - 1);
    return {-half, half - 1.0};
  }
  return {0.0, std::ldexp(1.0, bits) - 1.0};
}

/// The field's raw value, sign-extended when signed. Reads bytes [byte_offset, end_byte()) only.
inline std::int64_t extract(const std::uint8_t* data, const SignalSpec& spec) noexcept {
  const unsigned n = spec.length_bytes;
  const std::uint8_t* p = data + spec.byte_offset;
  std::uint32_t u = 0;
  if (spec.byte_order == ByteOrder::Little) {
    for (unsigned i = 0; i < n; ++i) u |= static_cast<std::uint32_t>(p[i]) << (8U * i);
  } else {
    for (unsigned i = 0; i < n; ++i) u = (u << 8U) | p[i];
  }
  if (!spec.is_signed) return static_cast<std::int64_t>(u);
  const unsigned shift = 32U - 8U * n;  // move the field's sign bit to bit 31, then shift back (C++20: arithmetic)
  return static_cast<std::int64_t>(static_cast<std::int32_t>(u << shift) >> shift);
}

/// Writes the low length_bytes bytes of raw (two's complement) into bytes [byte_offset, end_byte()).
inline void insert(std::uint8_t* data, const SignalSpec& spec, std::int64_t raw) noexcept {
  const unsigned n = spec.length_bytes;
  std::uint8_t* p = data + spec.byte_offset;
  const auto u = static_cast<std::uint32_t>(static_cast<std::uint64_t>(raw));
  for (unsigned i = 0; i < n; ++i) {
    const unsigned byte = spec.byte_order == ByteOrder::Little ? i : n - 1U - i;
    p[byte] = static_cast<std::uint8_t>(u >> (8U * i));
  }
}

/// raw · scale + offset.
inline double physical(const SignalSpec& spec, std::int64_t raw) noexcept {
  return static_cast<double>(raw) * spec.scale + spec.offset;
}

/// [min, max] test; false for NaN.
inline bool in_range(const SignalSpec& spec, double value) noexcept {
  return value >= spec.min && value <= spec.max;
}

/// round((value − offset)/scale) when it fits the field; false otherwise (also for NaN/inf).
inline bool to_raw(const SignalSpec& spec, double value, std::int64_t& raw) noexcept {
  const double r = std::round((value - spec.offset) / spec.scale);
  const RawBounds b = raw_bounds(spec);
  if (!(r >= b.lo && r <= b.hi)) return false;
  raw = static_cast<std::int64_t>(r);
  return true;
}

/// The largest end_byte() of two fields: the DLC that covers both.
inline std::uint8_t covering_dlc(const SignalSpec& a, const SignalSpec& b) noexcept {
  return a.end_byte() > b.end_byte() ? a.end_byte() : b.end_byte();
}

}  // namespace pdr::can::detail

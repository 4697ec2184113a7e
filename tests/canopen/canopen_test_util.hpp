#pragma once
// Helpers shared by the pdr::canopen tests: frames written the way candump prints them.

#include <linux/can.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace pdr::canopen::test {

/// A frame from candump's compact notation "ID#HEXBYTES" (standard id; "R" after # is not handled).
inline can_frame frame(const std::string& text) {
  const auto hash = text.find('#');
  can_frame f{};
  f.can_id = static_cast<canid_t>(std::strtoul(text.substr(0, hash).c_str(), nullptr, 16));
  const std::string bytes = text.substr(hash + 1);
  f.len = static_cast<std::uint8_t>(bytes.size() / 2);
  for (std::size_t i = 0; i < f.len; ++i)
    f.data[i] = static_cast<std::uint8_t>(std::strtoul(bytes.substr(2 * i, 2).c_str(), nullptr, 16));
  return f;
}

/// The frame in candump's compact notation, e.g. "610#2300180190010080".
inline std::string text(const can_frame& f) {
  char buf[40];
  int n = std::snprintf(buf, sizeof buf, "%03X#", f.can_id & CAN_SFF_MASK);
  for (int i = 0; i < f.len && i < 8; ++i) n += std::snprintf(buf + n, sizeof buf - n, "%02X", f.data[i]);
  return buf;
}

}  // namespace pdr::canopen::test

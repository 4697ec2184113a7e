#pragma once
// Small helpers shared by the pdr::can tests.

#include <linux/can.h>

#include <cstdint>
#include <initializer_list>

namespace pdr::can::test {

/// A frame with this can_id word, DLC and leading payload bytes (the rest zero).
inline can_frame make_frame(canid_t can_id, std::uint8_t dlc, std::initializer_list<std::uint8_t> bytes = {}) {
  can_frame f{};
  f.can_id = can_id;
  f.len = dlc;
  unsigned i = 0;
  for (std::uint8_t b : bytes) f.data[i++] = b;
  return f;
}

}  // namespace pdr::can::test

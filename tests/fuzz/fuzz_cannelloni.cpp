// libFuzzer harness: the cannelloni UDP datagram decoder (pdr's UDP transport, pdr-plant's peer).
// Any bytes: check_datagram() classifies the datagram, and next_classic_frame() walks its records
// without reading beyond it and always makes progress or stops; for an accepted datagram the walk
// finds exactly the classic records check_datagram() counted (a trap otherwise).
#include <linux/can.h>

#include <cstddef>
#include <cstdint>
#include <span>

#include "can/cannelloni_codec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> d(data, size);
  const pdr::can::cannelloni::DatagramInfo info = pdr::can::cannelloni::check_datagram(d);
  volatile std::size_t sink = static_cast<std::size_t>(info.status);
  // The records of an accepted datagram; the walk is bounds-checked even on a rejected one.
  std::size_t offset = pdr::can::cannelloni::kHeaderBytes;
  std::size_t walked = 0;
  for (int records = 0; records < 70000 && offset < size; ++records) {
    can_frame f{};
    const std::size_t next = pdr::can::cannelloni::next_classic_frame(d, offset, f);
    if (next <= offset || next > size) break;  // 0: the end or a malformed record
    sink = sink + f.len + f.can_id;
    offset = next;
    ++walked;
  }
  // An accepted datagram has exactly the classic records it counted.
  if (info.status == pdr::can::cannelloni::DatagramStatus::Ok && walked != info.classic_frames) __builtin_trap();
  return 0;
}

// libFuzzer harness: pdrd's CAN frame decoders with their default layouts — the encoder's TPDO, the
// valve's RPDO (pdr-plant's side), the PLC's set-point, SYNC and error frames. Input: 4 bytes of
// can_id (little-endian, as the kernel's can_frame holds it), 1 byte of DLC (any value, also > 8),
// then up to 8 data bytes. A decoder must classify every frame (a status) and never read beyond it.
#include <linux/can.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "can/encoder_codec.hpp"
#include "can/error_frame_codec.hpp"
#include "can/setpoint_codec.hpp"
#include "can/sync_codec.hpp"
#include "can/valve_codec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 5) return 0;
  can_frame f{};
  std::memcpy(&f.can_id, data, 4);
  f.len = data[4];
  std::memcpy(f.data, data + 5, std::min<std::size_t>(size - 5, sizeof f.data));
  using namespace pdr::can;
  volatile auto sink = 0.0;
  const EncoderReading e = decode_encoder(f, EncoderLayout{});
  sink = sink + e.velocity_rad_s + static_cast<double>(e.position_counts) + static_cast<int>(e.status);
  const ValveCommand v = decode_valve(f, ValveLayout{});
  sink = sink + v.spool_percent + static_cast<int>(v.status);
  const SetpointReading s = decode_setpoint(f, SetpointLayout{});
  sink = sink + static_cast<int>(s.status);
  sink = sink + static_cast<int>(check_sync(f, SyncLayout{}));
  const ErrorFrameInfo x = decode_error_frame(f);
  sink = sink + static_cast<int>(x.status) + x.classes;
  return 0;
}

// libFuzzer harness: the CANopen decoders — SDO replies (pdrd, the master) and requests (pdr-plant's
// slaves), EMCY, NMT commands and heartbeats. Input: 1 byte of node id (taken modulo 127, + 1), 4
// bytes of can_id (little-endian), 1 byte of DLC (any value), up to 8 data bytes. Oracle beyond "no
// crash": an expedited SDO download or upload request that decodes Ok is the frame the master's
// encoder makes for the same fields (make_sdo_download / make_sdo_upload, then decoded again).
#include <linux/can.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "canopen/emcy.hpp"
#include "canopen/nmt.hpp"
#include "canopen/sdo.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 6) return 0;
  const auto node = static_cast<pdr::canopen::NodeId>(data[0] % 127 + 1);
  can_frame f{};
  std::memcpy(&f.can_id, data + 1, 4);
  f.len = data[5];
  std::memcpy(f.data, data + 6, std::min<std::size_t>(size - 6, sizeof f.data));
  using namespace pdr::canopen;
  volatile std::uint32_t sink = 0;
  const SdoReply reply = decode_sdo_reply(f, node);
  sink = sink + reply.value + static_cast<std::uint32_t>(reply.status);
  const SdoRequest req = decode_sdo_request(f, node);
  sink = sink + req.value + static_cast<std::uint32_t>(req.status);
  if (req.status == pdr::can::CodecStatus::Ok && req.kind == SdoRequestKind::Download && req.size >= 1) {
    const SdoRequest again = decode_sdo_request(make_sdo_download(node, req.at, req.value, req.size), node);
    if (again.status != pdr::can::CodecStatus::Ok || again.kind != req.kind || again.at.index != req.at.index ||
        again.at.sub != req.at.sub || again.value != req.value || again.size != req.size)
      __builtin_trap();
  }
  if (req.status == pdr::can::CodecStatus::Ok && req.kind == SdoRequestKind::Upload) {
    const SdoRequest again = decode_sdo_request(make_sdo_upload(node, req.at), node);
    if (again.status != pdr::can::CodecStatus::Ok || again.kind != req.kind || again.at.index != req.at.index ||
        again.at.sub != req.at.sub)
      __builtin_trap();
  }
  const EmergencyFrame e = decode_emcy(f, node);
  sink = sink + static_cast<std::uint32_t>(e.status);
  const NmtFrame n = decode_nmt(f);
  sink = sink + n.node + static_cast<std::uint32_t>(n.status);
  const HeartbeatFrame h = decode_heartbeat(f, node);
  sink = sink + static_cast<std::uint32_t>(h.status);
  return 0;
}

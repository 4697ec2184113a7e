#pragma once
// A CANopen slave written from CiA 301 for the tests of the master's boot (an object dictionary,
// NMT, an expedited SDO server), the sink that collects the master's frames, and the loop that runs
// a boot against the slave on a 1 ms grid. Shares no code with the plant emulator's slaves.

#include <linux/can.h>

#include <chrono>
#include <deque>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "canopen/nmt.hpp"
#include "canopen/node_boot.hpp"
#include "canopen/sdo.hpp"
#include "canopen_test_util.hpp"

namespace pdr::canopen::test {

/// Collects what the boot sends.
struct Sink : FrameSink {
  std::deque<can_frame> out;
  std::vector<std::string> log;  // every frame sent, candump notation
  bool refuse = false;
  bool send(const can_frame& f) noexcept override {
    log.push_back(text(f));
    if (refuse) return false;
    out.push_back(f);
    return true;
  }
};

/// A slave written from CiA 301 for this test: an object dictionary, NMT, expedited SDO server.
struct Slave {
  NodeId node = 0x10;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t> od;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint8_t> sizes;  // bytes of each object (default 4)
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t> aborts;  // object → abort code
  int drop_requests = 0;        // SDO requests ignored before answering
  int reset_after_requests = -1;  // send a boot-up (as after a reset) when this many requests came in
  bool silent = false;          // no boot-up, no heartbeat
  bool heartbeat_on_start = true;
  int requests = 0;
  NmtState state = NmtState::PreOperational;

  std::vector<can_frame> take(const can_frame& f) {
    std::vector<can_frame> replies;
    if ((f.can_id & CAN_SFF_MASK) == kNmtCobId) {
      const NmtFrame n = decode_nmt(f);
      if (n.status != can::CodecStatus::Ok || (n.node != 0 && n.node != node) || silent) return replies;
      if (n.command == NmtCommand::ResetCommunication || n.command == NmtCommand::ResetNode) {
        state = NmtState::PreOperational;
        replies.push_back(make_heartbeat(node, NmtState::BootUp));
      } else if (n.command == NmtCommand::Start) {
        state = NmtState::Operational;
        if (heartbeat_on_start) replies.push_back(make_heartbeat(node, state));
      }
      return replies;
    }
    const SdoRequest r = decode_sdo_request(f, node);
    if (r.status != can::CodecStatus::Ok) return replies;
    ++requests;
    if (requests == reset_after_requests) {
      replies.push_back(make_heartbeat(node, NmtState::BootUp));
      return replies;
    }
    if (drop_requests > 0) {
      --drop_requests;
      return replies;
    }
    const auto key = std::pair{r.at.index, r.at.sub};
    if (auto a = aborts.find(key); a != aborts.end()) {
      replies.push_back(make_sdo_abort(node, r.at, a->second, true));
      return replies;
    }
    if (r.kind == SdoRequestKind::Download) {
      od[key] = r.value;
      sizes[key] = r.size == 0 ? 4 : r.size;
      replies.push_back(make_sdo_download_done(node, r.at));
    } else if (r.kind == SdoRequestKind::Upload) {
      auto it = od.find(key);
      if (it == od.end()) replies.push_back(make_sdo_abort(node, r.at, abort_code::kNoObject, true));
      else replies.push_back(make_sdo_upload_data(node, r.at, it->second, sizes.count(key) ? sizes[key] : 4));
    }
    return replies;
  }
};

/// Runs the boot against the slave, 1 ms per step, until it ends or `limit` passes.
inline std::chrono::nanoseconds run(NodeBoot& boot, Slave& slave, Sink& sink,
                                    std::chrono::nanoseconds limit = std::chrono::seconds(10)) {
  std::chrono::nanoseconds now{0};
  boot.start(now, sink);
  while (boot.status() == BootStatus::Running && now < limit) {
    while (!sink.out.empty()) {
      const can_frame f = sink.out.front();
      sink.out.pop_front();
      for (const can_frame& reply : slave.take(f)) boot.on_frame(reply, now, sink);
    }
    now += std::chrono::milliseconds(1);
    boot.poll(now, sink);
  }
  return now;
}

}  // namespace pdr::canopen::test

#include "canopen/nmt.hpp"

namespace pdr::canopen {

namespace {

bool known(std::uint8_t cs) noexcept {
  switch (static_cast<NmtCommand>(cs)) {
    case NmtCommand::Start:
    case NmtCommand::Stop:
    case NmtCommand::EnterPreOperational:
    case NmtCommand::ResetNode:
    case NmtCommand::ResetCommunication: return true;
  }
  return false;
}

bool known_state(std::uint8_t s) noexcept {
  switch (static_cast<NmtState>(s)) {
    case NmtState::BootUp:
    case NmtState::Stopped:
    case NmtState::Operational:
    case NmtState::PreOperational: return true;
  }
  return false;
}

/// check_header() with the exact length: DlcTooShort below, DlcInvalid above.
can::CodecStatus check_exact(const can_frame& frame, std::uint32_t id, std::uint8_t dlc) noexcept {
  const can::CodecStatus s = can::check_header(frame, can::CanId{id, false}, dlc);
  if (s != can::CodecStatus::Ok) return s;
  return frame.len == dlc ? can::CodecStatus::Ok : can::CodecStatus::DlcInvalid;
}

}  // namespace

const char* to_string(NmtCommand c) noexcept {
  switch (c) {
    case NmtCommand::Start: return "start";
    case NmtCommand::Stop: return "stop";
    case NmtCommand::EnterPreOperational: return "enter pre-operational";
    case NmtCommand::ResetNode: return "reset node";
    case NmtCommand::ResetCommunication: return "reset communication";
  }
  return "unknown NMT command";
}

const char* to_string(NmtState s) noexcept {
  switch (s) {
    case NmtState::BootUp: return "boot-up";
    case NmtState::Stopped: return "stopped";
    case NmtState::Operational: return "operational";
    case NmtState::PreOperational: return "pre-operational";
  }
  return "unknown NMT state";
}

can_frame make_nmt(NmtCommand command, std::uint8_t node) noexcept {
  can_frame f{};
  f.can_id = kNmtCobId;
  f.len = 2;
  f.data[0] = static_cast<std::uint8_t>(command);
  f.data[1] = node;
  return f;
}

can_frame make_heartbeat(NodeId node, NmtState state) noexcept {
  can_frame f{};
  f.can_id = kHeartbeatBase + node;
  f.len = 1;
  f.data[0] = static_cast<std::uint8_t>(state);
  return f;
}

NmtFrame decode_nmt(const can_frame& frame) noexcept {
  NmtFrame r;
  r.status = check_exact(frame, kNmtCobId, 2);
  if (r.status != can::CodecStatus::Ok) return r;
  if (!known(frame.data[0]) || frame.data[1] > kMaxNodeId) {
    r.status = can::CodecStatus::OutOfRange;
    return r;
  }
  r.command = static_cast<NmtCommand>(frame.data[0]);
  r.node = frame.data[1];
  return r;
}

HeartbeatFrame decode_heartbeat(const can_frame& frame, NodeId node) noexcept {
  HeartbeatFrame r;
  if (!is_valid_node(node)) return r;  // InvalidSpec
  r.status = check_exact(frame, kHeartbeatBase + node, 1);
  if (r.status != can::CodecStatus::Ok) return r;
  if (!known_state(frame.data[0])) {
    r.status = can::CodecStatus::OutOfRange;
    return r;
  }
  r.state = static_cast<NmtState>(frame.data[0]);
  return r;
}

std::optional<NodeId> heartbeat_node(const can_frame& frame) noexcept {
  if ((frame.can_id & (CAN_EFF_FLAG | CAN_ERR_FLAG)) != 0) return std::nullopt;
  const std::uint32_t id = frame.can_id & CAN_SFF_MASK;
  if (id <= kHeartbeatBase || id > kHeartbeatBase + kMaxNodeId) return std::nullopt;
  return static_cast<NodeId>(id - kHeartbeatBase);
}

}  // namespace pdr::canopen

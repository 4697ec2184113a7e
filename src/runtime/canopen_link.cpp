#include "runtime/canopen_link.hpp"

#include <stdexcept>
#include <string>

#include "canopen/sdo.hpp"

namespace pdr::runtime {

namespace {

constexpr std::uint8_t bit(std::size_t i) noexcept { return static_cast<std::uint8_t>(1U << i); }

bool standard_data(const can_frame& f) noexcept { return (f.can_id & (CAN_EFF_FLAG | CAN_ERR_FLAG | CAN_RTR_FLAG)) == 0; }

}  // namespace

const char* to_string(CanopenNode n) noexcept {
  switch (n) {
    case CanopenNode::Encoder: return "encoder";
    case CanopenNode::Valve: return "valve";
  }
  return "unknown";
}

CanopenLink::CanopenLink(const CanopenLinkSettings& settings, SpscQueue<can_frame>& tx, SpscQueue<ServiceFrame>& rx)
    : settings_(settings), tx_(tx), rx_(rx), enabler_(settings.safe_state) {
  const auto& s = settings_;
  for (canopen::NodeId id : {s.master, s.node[0], s.node[1]})
    if (!canopen::is_valid_node(id)) throw std::invalid_argument("CanopenLink: node id " + std::to_string(id) + " outside 1..127");
  if (s.node[0] == s.node[1] || s.node[0] == s.master || s.node[1] == s.master)
    throw std::invalid_argument("CanopenLink: pdrd, the encoder and the valve need distinct node ids");
  if (s.master_heartbeat.count() <= 0 || s.heartbeat_timeout[0].count() <= 0 || s.heartbeat_timeout[1].count() <= 0)
    throw std::invalid_argument("CanopenLink: heartbeat times must be > 0");
  if (s.tx_per_cycle < 1) throw std::invalid_argument("CanopenLink: tx_per_cycle must be >= 1");
  if (s.valve_cia408 && can::validate(s.valve_status) != can::CodecStatus::Ok)
    throw std::invalid_argument("CanopenLink: invalid valve status layout");
}

void CanopenLink::forward(const can_frame& frame, std::int64_t now_ns) noexcept {
  if (!rx_.try_push(ServiceFrame{frame, now_ns})) ++stats_.rx_forward_dropped;
}

bool CanopenLink::on_frame(const can_frame& frame, std::int64_t now_ns) noexcept {
  if (!standard_data(frame)) return false;
  const std::uint32_t id = frame.can_id & CAN_SFF_MASK;
  if (settings_.valve_cia408 && !settings_.valve_status.spool.extended && id == settings_.valve_status.spool.id) {
    const can::ValveCommand st = can::decode_valve(frame, settings_.valve_status);
    if (st.status == can::CodecStatus::Ok) {
      ++stats_.valve_status_frames;
      status_word_ = st.control_word;
      actual_spool_ = st.spool_percent;
      status_fresh_ = true;
    } else {
      ++stats_.valve_status_rejected;
    }
    return true;
  }
  for (std::size_t i = 0; i < kCanopenNodes; ++i) {
    const canopen::NodeId n = settings_.node[i];
    NodeState& node = nodes_[i];
    if (id == canopen::kHeartbeatBase + n) {
      const canopen::HeartbeatFrame hb = canopen::decode_heartbeat(frame, n);
      if (hb.status == can::CodecStatus::Ok) {
        ++stats_.heartbeats[i];
        node.nmt = hb.state;
        node.last_heartbeat_ns = now_ns;
        node.heard = true;
        if (hb.state == canopen::NmtState::BootUp) {
          ++stats_.boot_ups[i];
          // A node the master had configured has reset: its configuration is gone.
          if (node.booted) {
            pending_reset_ |= bit(i);
            ++stats_.resets[i];
          }
          node.booted = false;
          if (i == static_cast<std::size_t>(CanopenNode::Valve)) forget_valve_status();
        } else if (hb.state != canopen::NmtState::Operational && node.booted) {
          pending_left_ |= bit(i);  // pre-operational or stopped: no PDO flows; a loss to boot again
        }
      }
      forward(frame, now_ns);
      return true;
    }
    if (id == canopen::kEmcyBase + n) {
      const canopen::EmergencyFrame e = canopen::decode_emcy(frame, n);
      if (e.status == can::CodecStatus::Ok) {
        ++stats_.emergencies[i];
        node.last_emcy = e.emcy;
        if (e.emcy.code != 0) pending_emcy_ |= bit(i);
      }
      forward(frame, now_ns);
      return true;
    }
    if (id == canopen::kSdoResponseBase + n) {
      forward(frame, now_ns);
      return true;
    }
  }
  return false;
}

void CanopenLink::forget_valve_status() noexcept {
  status_word_ = 0;  // NOT_READY until the valve says otherwise
  actual_spool_ = 0.0;
  status_fresh_ = false;
}

bool CanopenLink::ready(std::size_t i, std::int64_t now_ns) const noexcept {
  const NodeState& n = nodes_[i];
  if (!n.booted || !n.heard || n.nmt != canopen::NmtState::Operational) return false;
  if (now_ns - n.last_heartbeat_ns > settings_.heartbeat_timeout[i].count()) return false;
  if (i == static_cast<std::size_t>(CanopenNode::Valve) && settings_.valve_cia408 &&
      (!status_fresh_ || canopen::is_fault(valve_state()) || valve_state() == canopen::ValveState::Invalid))
    return false;
  return true;
}

CanopenLink::Supervision CanopenLink::supervise(std::int64_t now_ns) noexcept {
  Supervision s;
  for (std::size_t i = 0; i < kCanopenNodes; ++i) {
    NodeState& n = nodes_[i];
    // The heartbeat consumer watches a node from its boot on: silent longer than its timeout is lost.
    const bool left = (pending_left_ >> i) & 1U;
    if (n.booted && (left || now_ns - n.last_heartbeat_ns > settings_.heartbeat_timeout[i].count())) {
      ++stats_.losses[i];
      s.lost |= bit(i);
      n.booted = false;
      if (!left) n.heard = false;
      if (i == static_cast<std::size_t>(CanopenNode::Valve)) forget_valve_status();
    }
  }
  pending_left_ = 0;
  s.reset = pending_reset_;
  s.emergency = pending_emcy_;
  pending_reset_ = pending_emcy_ = 0;
  const bool faulted = settings_.valve_cia408 && canopen::is_fault(valve_state());
  s.valve_fault_now = faulted && !valve_faulted_;
  valve_faulted_ = faulted;
  s.ready = ready(0, now_ns) && ready(1, now_ns);
  return s;
}

void CanopenLink::mark_booted(CanopenNode n, bool booted) noexcept {
  NodeState& node = nodes_[static_cast<std::size_t>(n)];
  node.booted = booted;
  // A (new) boot of the valve: only a status PDO sent after it counts.
  if (n == CanopenNode::Valve) forget_valve_status();
}

canopen::ValveEnabler::Output CanopenLink::valve_output(bool active) noexcept {
  return enabler_.step(status_word_, active && nodes_[static_cast<std::size_t>(CanopenNode::Valve)].booted);
}

void CanopenLink::transmit(can::Bus& bus, std::int64_t now_ns) noexcept {
  if (now_ns >= next_heartbeat_ns_) {
    const can::TxStatus st = bus.send(canopen::make_heartbeat(settings_.master, canopen::NmtState::Operational));
    if (st == can::TxStatus::Sent) {
      ++stats_.master_heartbeats_sent;
      // On the grid of the period; after a long gap (a stall) from now on.
      next_heartbeat_ns_ += settings_.master_heartbeat.count();
      if (next_heartbeat_ns_ <= now_ns) next_heartbeat_ns_ = now_ns + settings_.master_heartbeat.count();
    } else {
      ++stats_.tx_faults;  // tried again next cycle: one lost frame must not trip the valve's consumer
    }
  }
  for (int k = 0; k < settings_.tx_per_cycle; ++k) {
    const can_frame* f = tx_.front();
    if (!f) return;
    const can::TxStatus st = bus.send(*f);
    if (st == can::TxStatus::QueueFull) {
      ++stats_.tx_faults;
      return;  // kept for the next cycle
    }
    if (st == can::TxStatus::Sent) ++stats_.master_frames_sent;
    else ++stats_.tx_faults;  // lost: the master's timeout and retry deal with it
    tx_.pop();
  }
}

}  // namespace pdr::runtime

#include "plant_emulator/canopen_slave.hpp"

#include <stdexcept>
#include <string>

namespace pdr::plant_emulator {

namespace {

/// Plant time is k·Ts in doubles: 0.45 - 0.30 is 0.15000000000000002. Comparisons of times allow
/// this much rounding.
constexpr double kTimeEps = 1e-9;
constexpr std::uint32_t kInvalid = 0x80000000U;  ///< COB-ID bit 31: PDO not valid

bool is_pdo_map(std::uint16_t i) noexcept { return (i >= 0x1600 && i < 0x1604) || (i >= 0x1A00 && i < 0x1A04); }
bool is_dummy(std::uint16_t index) noexcept { return index >= 0x0005 && index <= 0x0007; }

}  // namespace

CanopenSlave::CanopenSlave(canopen::NodeId node, std::uint32_t device_type, std::uint32_t vendor,
                           std::uint32_t product, std::uint32_t revision)
    : node_(node) {
  if (!canopen::is_valid_node(node)) throw std::invalid_argument("CanopenSlave: node id outside 1..127");
  add({0x1000, 0, 4, false, false, device_type, device_type});
  add({0x1001, 0, 1, false, false, 0, 0});  // error register
  add({0x1016, 1, 4, true, false, 0, 0});   // consumer heartbeat: node << 16 | ms
  add({0x1017, 0, 2, true, false, 0, 0});   // producer heartbeat, ms
  add({0x1018, 1, 4, false, false, vendor, vendor});
  add({0x1018, 2, 4, false, false, product, product});
  add({0x1018, 3, 4, false, false, revision, revision});
  add({0x1018, 4, 4, false, false, 0x00001234, 0x00001234});
  for (std::uint16_t n = 0; n < kPdos; ++n) {
    // The predefined connection set's COB-IDs, every PDO invalid until the profile says otherwise.
    const std::uint32_t rx = (0x200 + 0x100 * n + node) | kInvalid, tx = (0x180 + 0x100 * n + node) | kInvalid;
    add({static_cast<std::uint16_t>(0x1400 + n), 1, 4, true, false, rx, rx});
    add({static_cast<std::uint16_t>(0x1400 + n), 2, 1, true, false, 255, 255});
    add({static_cast<std::uint16_t>(0x1600 + n), 0, 1, true, false, 0, 0});
    add({static_cast<std::uint16_t>(0x1800 + n), 1, 4, true, false, tx, tx});
    add({static_cast<std::uint16_t>(0x1800 + n), 2, 1, true, false, 254, 254});
    add({static_cast<std::uint16_t>(0x1800 + n), 5, 2, true, false, 0, 0});  // event timer, ms
    add({static_cast<std::uint16_t>(0x1A00 + n), 0, 1, true, false, 0, 0});
    for (std::uint8_t s = 1; s <= 8; ++s) {
      add({static_cast<std::uint16_t>(0x1600 + n), s, 4, true, false, 0, 0});
      add({static_cast<std::uint16_t>(0x1A00 + n), s, 4, true, false, 0, 0});
    }
  }
}

void CanopenSlave::add(const OdEntry& e) {
  if (e.size != 1 && e.size != 2 && e.size != 4) throw std::invalid_argument("CanopenSlave: object size must be 1, 2 or 4");
  if (find(e.index, e.sub)) throw std::invalid_argument("CanopenSlave: object " + std::to_string(e.index) + " added twice");
  if (size_ == od_.size()) throw std::length_error("CanopenSlave: object dictionary full");
  od_[size_++] = e;
}

OdEntry* CanopenSlave::find(std::uint16_t index, std::uint8_t sub) noexcept {
  for (std::size_t i = 0; i < size_; ++i)
    if (od_[i].index == index && od_[i].sub == sub) return &od_[i];
  return nullptr;
}

const OdEntry* CanopenSlave::find(std::uint16_t index, std::uint8_t sub) const noexcept {
  return const_cast<CanopenSlave*>(this)->find(index, sub);
}

std::uint32_t CanopenSlave::get(std::uint16_t index, std::uint8_t sub) const noexcept {
  const OdEntry* e = find(index, sub);
  return e ? e->value : 0;
}

bool CanopenSlave::set(std::uint16_t index, std::uint8_t sub, std::uint32_t value) noexcept {
  OdEntry* e = find(index, sub);
  if (!e) return false;
  e->value = value;
  return true;
}

void CanopenSlave::defaults(bool communication_only) noexcept {
  for (std::size_t i = 0; i < size_; ++i)
    if (!communication_only || (od_[i].index >= 0x1000 && od_[i].index <= 0x1FFF)) od_[i].value = od_[i].default_value;
  rpdo_ = {};
  tpdo_ = {};
  master_last_s_ = -1.0;
  master_lost_ = false;
}

void CanopenSlave::send(can::Bus& bus, const can_frame& f) noexcept { (void)bus.send(f); }

void CanopenSlave::boot_up(can::Bus& bus, double t_s) noexcept {
  state_ = canopen::NmtState::PreOperational;
  ++counters_.boot_ups;
  send(bus, canopen::make_heartbeat(node_, canopen::NmtState::BootUp));
  next_heartbeat_s_ = t_s;
}

void CanopenSlave::power_on(can::Bus& bus, double t_s) noexcept {
  defaults(false);
  boot_up(bus, t_s);
}

void CanopenSlave::on_nmt(const can_frame& f, double t_s, can::Bus& bus, Event& ev) noexcept {
  const canopen::NmtFrame n = canopen::decode_nmt(f);
  if (n.status != can::CodecStatus::Ok || (n.node != 0 && n.node != node_)) return;
  ++counters_.nmt;
  switch (n.command) {
    case canopen::NmtCommand::Start:
      state_ = canopen::NmtState::Operational;
      ev = Event::Started;
      break;
    case canopen::NmtCommand::Stop: state_ = canopen::NmtState::Stopped; break;
    case canopen::NmtCommand::EnterPreOperational: state_ = canopen::NmtState::PreOperational; break;
    case canopen::NmtCommand::ResetNode:
      defaults(false);
      boot_up(bus, t_s);
      ev = Event::Reset;
      break;
    case canopen::NmtCommand::ResetCommunication:
      defaults(true);
      boot_up(bus, t_s);
      ev = Event::Reset;
      break;
  }
}

unsigned CanopenSlave::mapped_bits(std::uint16_t map) const noexcept {
  unsigned bits = 0;
  const std::uint32_t count = get(map, 0);
  for (std::uint8_t s = 1; s <= count && s <= 8; ++s) bits += get(map, s) & 0xFF;
  return bits;
}

std::uint32_t CanopenSlave::check_write(const OdEntry& e, canopen::ObjectAddress at, std::uint32_t value) const noexcept {
  if (!e.writable) return canopen::abort_code::kReadOnly;
  if (refuse_code_ != 0 && refused_ == at) return refuse_code_;
  if (e.size < 4 && value >= (1U << (8U * e.size))) return canopen::abort_code::kValueTooHigh;
  if (is_pdo_map(at.index)) {
    // CiA 301: a mapping is changed only while its PDO is invalid and its count is 0.
    const std::uint16_t comm = static_cast<std::uint16_t>(at.index - 0x200);
    if ((get(comm, 1) & kInvalid) == 0) return canopen::abort_code::kUnsupportedAccess;
    if (at.sub != 0) {
      if (get(at.index, 0) != 0) return canopen::abort_code::kUnsupportedAccess;
      const auto index = static_cast<std::uint16_t>(value >> 16);
      const auto sub = static_cast<std::uint8_t>((value >> 8) & 0xFF);
      const unsigned bits = value & 0xFF;
      if (is_dummy(index)) {
        if (bits != 8U * (1U << (index - 0x0005))) return canopen::abort_code::kNotMappable;
      } else {
        const OdEntry* target = find(index, sub);
        if (!target || !target->mappable || bits != 8U * target->size) return canopen::abort_code::kNotMappable;
      }
    } else {
      if (value > 8) return canopen::abort_code::kValueTooHigh;
      unsigned bits = 0;
      for (std::uint8_t s = 1; s <= value; ++s) bits += get(at.index, s) & 0xFF;
      if (bits > 64) return canopen::abort_code::kPdoLength;
    }
  }
  return 0;
}

void CanopenSlave::on_sdo(const can_frame& f, can::Bus& bus) noexcept {
  const canopen::SdoRequest r = canopen::decode_sdo_request(f, node_);
  if (r.status != can::CodecStatus::Ok) return;
  ++counters_.sdo_requests;
  auto abort = [&](std::uint32_t code) {
    ++counters_.sdo_aborts_sent;
    send(bus, canopen::make_sdo_abort(node_, r.at, code, true));
  };
  if (r.kind == canopen::SdoRequestKind::Abort) return;
  if (r.kind == canopen::SdoRequestKind::Unsupported) return abort(canopen::abort_code::kCommandSpecifier);
  OdEntry* e = find(r.at.index, r.at.sub);
  if (!e) {
    // An index that exists with another sub-index is "sub-index does not exist".
    for (std::size_t i = 0; i < size_; ++i)
      if (od_[i].index == r.at.index) return abort(canopen::abort_code::kNoSubIndex);
    return abort(canopen::abort_code::kNoObject);
  }
  if (r.kind == canopen::SdoRequestKind::Upload) {
    send(bus, canopen::make_sdo_upload_data(node_, r.at, e->value, e->size));
    return;
  }
  if (r.size != 0 && r.size != e->size)
    return abort(r.size > e->size ? canopen::abort_code::kLengthTooHigh : canopen::abort_code::kLengthTooLow);
  if (const std::uint32_t code = check_write(*e, r.at, r.value); code != 0) return abort(code);
  e->value = r.value;
  if (r.at.index == 0x1017 || r.at.index == 0x1016) master_last_s_ = -1.0;  // monitoring starts at the next heartbeat
  send(bus, canopen::make_sdo_download_done(node_, r.at));
}

int CanopenSlave::rpdo_of(const can_frame& f) const noexcept {
  const std::uint32_t id = f.can_id & CAN_SFF_MASK;
  for (int n = 0; n < kPdos; ++n) {
    const std::uint32_t cob = get(static_cast<std::uint16_t>(0x1400 + n), 1);
    if ((cob & kInvalid) == 0 && (cob & 0x7FF) == id) return n;
  }
  return -1;
}

bool CanopenSlave::apply_rpdo(int n, const can_frame& f, can::Bus& bus) noexcept {
  const auto map = static_cast<std::uint16_t>(0x1600 + n);
  const unsigned bytes = mapped_bits(map) / 8;
  if (f.len < bytes) {
    ++counters_.rpdos_short;
    emergency(bus, 0x8210, canopen::error_register::kGeneric | canopen::error_register::kCommunication);
    return false;
  }
  if (f.len > bytes) {
    ++counters_.rpdos_long;
    emergency(bus, 0x8220, canopen::error_register::kGeneric | canopen::error_register::kCommunication);
  }
  unsigned at = 0;
  for (std::uint8_t s = 1; s <= get(map, 0) && s <= 8; ++s) {
    const std::uint32_t entry = get(map, s);
    const unsigned size = (entry & 0xFF) / 8;
    std::uint32_t v = 0;
    for (unsigned b = 0; b < size; ++b) v |= static_cast<std::uint32_t>(f.data[at + b]) << (8 * b);
    const auto index = static_cast<std::uint16_t>(entry >> 16);
    if (!is_dummy(index)) set(index, static_cast<std::uint8_t>((entry >> 8) & 0xFF), v);
    at += size;
  }
  ++counters_.rpdos;
  return true;
}

void CanopenSlave::send_tpdo(int n, can::Bus& bus) noexcept {
  const auto comm = static_cast<std::uint16_t>(0x1800 + n), map = static_cast<std::uint16_t>(0x1A00 + n);
  can_frame f{};
  f.can_id = get(comm, 1) & 0x7FF;
  unsigned at = 0;
  for (std::uint8_t s = 1; s <= get(map, 0) && s <= 8; ++s) {
    const std::uint32_t entry = get(map, s);
    const unsigned size = (entry & 0xFF) / 8;
    const auto index = static_cast<std::uint16_t>(entry >> 16);
    const std::uint32_t v = is_dummy(index) ? 0 : get(index, static_cast<std::uint8_t>((entry >> 8) & 0xFF));
    for (unsigned b = 0; b < size && at + b < 8; ++b) f.data[at + b] = static_cast<std::uint8_t>(v >> (8 * b));
    at += size;
  }
  f.len = static_cast<std::uint8_t>(at > 8 ? 8 : at);
  ++counters_.tpdos;
  send(bus, f);
}

void CanopenSlave::tick(double t_s, can::Bus& bus) noexcept {
  if (state_ == canopen::NmtState::BootUp) return;
  const std::uint32_t period_ms = get(0x1017, 0);
  if (period_ms != 0 && !heartbeat_silenced_ && t_s >= next_heartbeat_s_ - kTimeEps) {
    ++counters_.heartbeats;
    send(bus, canopen::make_heartbeat(node_, state_));
    next_heartbeat_s_ = t_s + 1e-3 * period_ms;
  }
  if (operational()) {
    for (int n = 0; n < kPdos; ++n) {
      const auto comm = static_cast<std::uint16_t>(0x1800 + n);
      const std::uint32_t type = get(comm, 2), timer = get(comm, 5);
      if ((get(comm, 1) & kInvalid) != 0 || type < 254 || timer == 0) continue;
      if (t_s >= tpdo_[n].next_event_s - kTimeEps) {
        send_tpdo(n, bus);
        tpdo_[n].next_event_s = t_s + 1e-3 * timer;
      }
    }
  }
  // The consumer of the master's heartbeat: monitored from its first heartbeat on.
  const std::uint32_t consumer = get(0x1016, 1), timeout_ms = consumer & 0xFFFF;
  if (consumer != 0 && timeout_ms != 0 && master_last_s_ >= 0.0 && !master_lost_ &&
      t_s - master_last_s_ > 1e-3 * timeout_ms + kTimeEps) {
    master_lost_ = true;
    ++master_losses_;
    emergency(bus, 0x8130, canopen::error_register::kGeneric | canopen::error_register::kCommunication);
  }
}

void CanopenSlave::emergency(can::Bus& bus, std::uint16_t code, std::uint8_t error_register) noexcept {
  ++counters_.emergencies;
  set(0x1001, 0, code == 0 ? 0 : error_register);
  send(bus, canopen::make_emcy(node_, {code, error_register, {}}));
}

}  // namespace pdr::plant_emulator

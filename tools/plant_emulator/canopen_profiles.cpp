#include "plant_emulator/canopen_profiles.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace pdr::plant_emulator {

namespace {

constexpr std::uint32_t kBit30 = 1U << 30;
constexpr double kFull = 16384.0;  ///< the valve's reference value 0x6311:01: 100 %

std::int16_t as_i16(std::uint32_t v) noexcept { return static_cast<std::int16_t>(v & 0xFFFF); }
std::uint32_t from_i16(double v) noexcept {
  const double r = std::round(std::fmax(-32768.0, std::fmin(32767.0, v)));
  return static_cast<std::uint32_t>(static_cast<std::uint16_t>(static_cast<std::int16_t>(r)));
}

/// 4096 turns of the resolution, fewer (halved) where that would not fit 0x6002's UNSIGNED32: a whole
/// number of turns, as a multi-turn encoder counts.
std::int64_t total_range(std::uint32_t resolution) noexcept {
  std::int64_t turns = 4096;
  while (turns > 1 && std::int64_t{resolution} * turns > 0xFFFFFFFF) turns /= 2;
  return std::int64_t{resolution} * turns;
}

}  // namespace

EncoderNode::EncoderNode(canopen::NodeId node, std::uint32_t resolution, SpeedUnit unit)
    : slave_(node, 0x00020196, 0x000000A5, 0x00000406, 0x00010000),
      resolution_(resolution),
      range_(total_range(resolution)),
      unit_(unit) {
  const auto range = static_cast<std::uint32_t>(range_);
  slave_.add({0x6000, 0, 2, true, false, 0, 0});
  slave_.add({0x6001, 0, 4, false, false, resolution, resolution});
  slave_.add({0x6002, 0, 4, false, false, range, range});
  slave_.add({0x6004, 0, 4, false, true, 0, 0});
  slave_.add({0x6030, 1, static_cast<std::uint8_t>(unit == SpeedUnit::StepsPerS ? 4 : 2), false, true, 0, 0});
  slave_.add({0x6200, 0, 2, true, false, 100, 100});
  // Default TPDO1: position only, on its event timer; valid, bit 30 set as many encoders report it.
  const std::uint32_t cob = (0x180U + node) | kBit30;
  OdEntry* e = slave_.find(0x1800, 1);
  e->value = e->default_value = cob;
  e = slave_.find(0x1800, 5);
  e->value = e->default_value = 100;
  e = slave_.find(0x1A00, 0);
  e->value = e->default_value = 1;
  e = slave_.find(0x1A00, 1);
  e->value = e->default_value = 0x60040020;
}

void EncoderNode::update(std::int64_t angle_counts, double speed_rad_s) noexcept {
  const std::int64_t wrapped = ((angle_counts % range_) + range_) % range_;  // 0..range-1, as CiA 406's 0x6004
  slave_.set(0x6004, 0, static_cast<std::uint32_t>(wrapped));
  const double steps_per_s = speed_rad_s * resolution_ / (2.0 * std::numbers::pi);
  if (unit_ == SpeedUnit::StepsPerS) {
    const double r = std::round(std::fmax(-2147483648.0, std::fmin(2147483647.0, steps_per_s)));
    slave_.set(0x6030, 1, static_cast<std::uint32_t>(static_cast<std::int32_t>(r)));
  } else {
    slave_.set(0x6030, 1, from_i16(steps_per_s * 1e-3));  // INT16 steps/ms saturates, as TR's do
  }
}

ValveNode::ValveNode(canopen::NodeId node, double fail_safe_percent, Reaction reaction)
    : slave_(node, 0x00000198, 0x000000A6, 0x00000408, 0x00010000),
      fail_safe_percent_(fail_safe_percent),
      reaction_(reaction) {
  slave_.add({0x6040, 0, 2, true, true, 0, 0});
  slave_.add({0x6041, 0, 2, false, true, 0x8, 0x8});
  slave_.add({0x6042, 0, 1, true, false, 0, 0});
  slave_.add({0x6043, 0, 1, true, false, 2, 2});
  slave_.add({0x6300, 1, 2, true, true, 0, 0});
  slave_.add({0x6301, 1, 2, false, true, 0, 0});
  slave_.add({0x6311, 1, 2, false, false, 16384, 16384});
  slave_.add({0x6314, 1, 2, true, false, 0, 0});
  slave_.add({0x6320, 1, 2, true, false, 16384, 16384});
  slave_.add({0x6321, 1, 2, true, false, from_i16(-16384), from_i16(-16384)});
  auto set_default = [&](std::uint16_t i, std::uint8_t s, std::uint32_t v) {
    OdEntry* e = slave_.find(i, s);
    e->value = e->default_value = v;
  };
  set_default(0x1400, 1, 0x200U + node);  // RPDO1 valid: {control word}
  set_default(0x1600, 0, 1);
  set_default(0x1600, 1, 0x60400010);
  set_default(0x1800, 1, 0x180U + node);  // TPDO1 valid: {status word}, every 10 ms
  set_default(0x1800, 5, 10);
  set_default(0x1A00, 0, 1);
  set_default(0x1A00, 1, 0x60410010);
}

void ValveNode::reset() noexcept {
  status_ = 0x8;
  last_cw_ = 0;
  fault_ = false;
  reacted_ = false;
}

void ValveNode::on_control_word() noexcept {
  const auto cw = static_cast<std::uint16_t>(slave_.get(0x6040, 0));
  const bool edge = (cw & 0x8) != 0 && (last_cw_ & 0x8) == 0;
  last_cw_ = cw;
  if (fault_) {
    if (edge) {  // a rising edge of R: out of the fault, DISABLED
      fault_ = false;
      status_ = 0x9;
    }
    return;
  }
  if ((cw & 0x1) == 0) status_ = 0x8;
  else if ((cw & 0x2) == 0) status_ = 0x9;
  else if ((cw & 0x4) == 0) status_ = 0xB;
  else status_ = (status_ == 0xB || status_ == 0xF) ? 0xF : 0xB;
}

void ValveNode::enter_fault(can::Bus& bus, std::uint16_t code) noexcept {
  fault_ = true;
  status_ = reaction_ == Reaction::Hold ? 0x3 : 0x1;
  slave_.emergency(bus, code, canopen::error_register::kGeneric);
}

void ValveNode::step() noexcept {
  if (slave_.master_heartbeat_lost()) {
    if (!reacted_) {  // the fault reaction, once per loss (the slave has sent EMCY 0x8130)
      reacted_ = true;
      fault_ = true;
      status_ = reaction_ == Reaction::Hold ? 0x3 : 0x1;
    }
  } else {
    reacted_ = false;
  }
  slave_.set(0x6041, 0, status_);
  slave_.set(0x6301, 1, from_i16(spool_percent() / 100.0 * kFull));
}

double ValveNode::spool_percent() const noexcept {
  const double hold = 100.0 * as_i16(slave_.get(0x6314, 1)) / kFull;
  switch (status_) {
    case 0xF:
      if (slave_.get(0x6042, 0) == 1) {
        const double upper = as_i16(slave_.get(0x6320, 1)), lower = as_i16(slave_.get(0x6321, 1));
        const double sp = std::fmax(lower, std::fmin(upper, static_cast<double>(as_i16(slave_.get(0x6300, 1)))));
        return 100.0 * sp / kFull;
      }
      return hold;
    case 0xB:
    case 0x3: return hold;
    default: return fail_safe_percent_;
  }
}

}  // namespace pdr::plant_emulator

#include "plant_emulator/fault_command.hpp"

#include <charconv>
#include <cstdio>
#include <sstream>
#include <vector>

namespace pdr::plant_emulator {

namespace {

bool number(const std::string& t, std::uint32_t& out, std::uint32_t max) {
  const bool hex = t.size() > 2 && t[0] == '0' && (t[1] == 'x' || t[1] == 'X');
  const char* b = t.data() + (hex ? 2 : 0);
  const char* e = t.data() + t.size();
  std::uint64_t v = 0;
  const auto [p, ec] = std::from_chars(b, e, v, hex ? 16 : 10);
  if (b == e || ec != std::errc() || p != e || v > max) return false;
  out = static_cast<std::uint32_t>(v);
  return true;
}

std::string hex(std::uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, v);
  return buf;
}

}  // namespace

std::variant<FaultCommand, std::string> parse_fault_command(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> w;
  for (std::string s; in >> s;) w.push_back(s);
  if (w.empty()) return std::string("empty command");
  FaultCommand c;
  const std::string& cmd = w[0];
  auto node = [&](std::size_t i) -> std::optional<std::string> {
    if (w.size() <= i) return "'" + cmd + "' needs a node: encoder or valve";
    if (w[i] == "valve") c.valve = true;
    else if (w[i] != "encoder") return "unknown node '" + w[i] + "'; expected encoder or valve";
    return std::nullopt;
  };
  if (cmd == "reset") {
    c.kind = FaultCommand::Kind::Reset;
    if (auto e = node(1)) return *e;
    if (w.size() != 2) return std::string("reset takes one node");
  } else if (cmd == "heartbeat") {
    c.kind = FaultCommand::Kind::Heartbeat;
    if (auto e = node(1)) return *e;
    if (w.size() != 3 || (w[2] != "on" && w[2] != "off")) return std::string("heartbeat NODE on|off");
    c.on = w[2] == "on";
  } else if (cmd == "emcy") {
    c.kind = FaultCommand::Kind::Emcy;
    if (auto e = node(1)) return *e;
    if (w.size() != 3 || !number(w[2], c.code, 0xFFFF)) return std::string("emcy NODE CODE (0..0xFFFF)");
  } else if (cmd == "fault") {
    c.kind = FaultCommand::Kind::Fault;
    if (auto e = node(1)) return *e;
    if (!c.valve) return std::string("fault: only the valve has a fault state");
    c.code = 0x5000;
    if (w.size() == 3 && !number(w[2], c.code, 0xFFFF)) return std::string("fault valve [CODE] (0..0xFFFF)");
    if (w.size() > 3) return std::string("fault valve [CODE]");
  } else if (cmd == "refuse") {
    c.kind = FaultCommand::Kind::Refuse;
    if (auto e = node(1)) return *e;
    if (w.size() == 3 && w[2] == "off") {
      c.on = false;
    } else {
      const auto colon = w.size() == 4 ? w[2].find(':') : std::string::npos;
      std::uint32_t index = 0, sub = 0;
      if (colon == std::string::npos || !number(w[2].substr(0, colon), index, 0xFFFF) ||
          !number("0x" + w[2].substr(colon + 1), sub, 0xFF) || !number(w[3], c.code, 0xFFFFFFFF) || c.code == 0)
        return std::string("refuse NODE INDEX:SUB CODE (e.g. 0x6042:00 0x06010002), or refuse NODE off");
      c.at = {static_cast<std::uint16_t>(index), static_cast<std::uint8_t>(sub)};
    }
  } else {
    return "unknown command '" + cmd + "'; expected reset, heartbeat, emcy, fault or refuse";
  }
  return c;
}

std::string apply(const FaultCommand& c, PlantEmulator& emu, can::Bus& bus) {
  CanopenSlave& slave = c.valve ? emu.canopen_valve().slave() : emu.canopen_encoder().slave();
  const std::string who = std::string(c.valve ? "valve" : "encoder") + " (node " + std::to_string(slave.node()) + ")";
  switch (c.kind) {
    case FaultCommand::Kind::Reset:
      emu.power_cycle(c.valve);
      return who + " power-cycled: boot-up, defaults";
    case FaultCommand::Kind::Heartbeat:
      slave.set_heartbeat_silenced(!c.on);
      return who + " heartbeat " + (c.on ? "on" : "off");
    case FaultCommand::Kind::Emcy:
      slave.emergency(bus, static_cast<std::uint16_t>(c.code), canopen::error_register::kGeneric);
      return who + " sent EMCY " + hex(c.code, 4);
    case FaultCommand::Kind::Fault:
      emu.canopen_valve().enter_fault(bus, static_cast<std::uint16_t>(c.code));
      return who + " in its fault state, EMCY " + hex(c.code, 4);
    case FaultCommand::Kind::Refuse:
      slave.refuse_writes(c.at, c.on ? c.code : 0);
      return c.on ? who + " refuses writes to " + hex(c.at.index, 4) + ":" + hex(c.at.sub, 2).substr(2) + " with " +
                        hex(c.code, 8)
                  : who + " accepts writes again";
  }
  return "";
}

}  // namespace pdr::plant_emulator

#pragma once
/// @file
/// pdr-plant's fault injection with CANopen (`--control FIFO`, one command per line):
///
///   reset encoder|valve                 power-cycle the node: its defaults, a boot-up message
///   heartbeat encoder|valve off|on      stop / restart its heartbeat producer
///   emcy encoder|valve CODE             send an EMCY with this error code (e.g. 0x5000)
///   fault valve [CODE]                  the valve enters FAULT_HOLD (or FAULT_DISABLED), EMCY CODE (0x5000)
///   refuse encoder|valve INDEX:SUB CODE abort SDO writes to that object with CODE (e.g. 0x6042:00 0x06010002)
///   refuse encoder|valve off            accept writes again
///
/// parse_fault_command() turns a line into a FaultCommand or says what is wrong with it; apply()
/// carries it out on the emulator. Non-RT (pdr-plant's loop reads the FIFO every 100 ms).

#include <cstdint>
#include <optional>
#include <string>
#include <variant>

#include "canopen/sdo.hpp"
#include "plant_emulator/plant_emulator.hpp"

namespace pdr::plant_emulator {

struct FaultCommand {
  enum class Kind : std::uint8_t { Reset, Heartbeat, Emcy, Fault, Refuse };
  Kind kind = Kind::Reset;
  bool valve = false;      ///< the node: valve (else encoder)
  bool on = true;          ///< heartbeat on/off; refuse on/off
  std::uint32_t code = 0;  ///< EMCY / abort code
  canopen::ObjectAddress at{};
};

/// The command of a line, or the reason it is none ("unknown command 'x'; expected reset, heartbeat,
/// emcy, fault or refuse").
std::variant<FaultCommand, std::string> parse_fault_command(const std::string& line);

/// Carries a command out; returns what was done, for pdr-plant's log. Requires emu.canopen().
std::string apply(const FaultCommand& c, PlantEmulator& emu, can::Bus& bus);

}  // namespace pdr::plant_emulator

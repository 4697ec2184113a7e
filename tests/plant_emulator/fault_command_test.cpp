// pdr-plant's fault-injection commands (--control FIFO): each command parsed and carried out on the
// emulator's CANopen nodes, and every malformed line refused with what is wrong.
#include "plant_emulator/fault_command.hpp"

#include <gtest/gtest.h>

#include "can/fake_bus.hpp"
#include "config/plant_config.hpp"

namespace pdr::plant_emulator {
namespace {

const std::string kPlant = R"(sample_rate_hz: 1000
timing: sync
sync_period_us: 1000
plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
encoder: {counts_per_rev: 4096}
bus: {transport: udp, udp: {local: "127.0.0.1:1", peer: "127.0.0.1:2"}}
canopen: {}
)";

FaultCommand parsed(const std::string& line) {
  const auto c = parse_fault_command(line);
  EXPECT_TRUE(std::holds_alternative<FaultCommand>(c)) << line << ": " << (std::holds_alternative<std::string>(c) ? std::get<std::string>(c) : "");
  return std::holds_alternative<FaultCommand>(c) ? std::get<FaultCommand>(c) : FaultCommand{};
}

std::string refused(const std::string& line) {
  const auto c = parse_fault_command(line);
  EXPECT_TRUE(std::holds_alternative<std::string>(c)) << line;
  return std::holds_alternative<std::string>(c) ? std::get<std::string>(c) : "";
}

TEST(FaultCommandTest, EachCommandIsParsed) {
  EXPECT_EQ(parsed("reset valve").kind, FaultCommand::Kind::Reset);
  EXPECT_TRUE(parsed("reset valve").valve);
  EXPECT_FALSE(parsed("  reset   encoder ").valve);
  EXPECT_FALSE(parsed("heartbeat encoder off").on);
  EXPECT_EQ(parsed("emcy encoder 0x4210").code, 0x4210U);
  EXPECT_EQ(parsed("fault valve").code, 0x5000U);
  EXPECT_EQ(parsed("fault valve 0x2310").code, 0x2310U);
  const FaultCommand r = parsed("refuse valve 0x6042:00 0x06010002");
  EXPECT_EQ(r.at, (canopen::ObjectAddress{0x6042, 0}));
  EXPECT_EQ(r.code, 0x06010002U);
  EXPECT_FALSE(parsed("refuse valve off").on);
}

TEST(FaultCommandTest, MalformedLinesSayWhatIsWrong) {
  EXPECT_EQ(refused("explode valve"), "unknown command 'explode'; expected reset, heartbeat, emcy, fault or refuse");
  EXPECT_EQ(refused("reset pump"), "unknown node 'pump'; expected encoder or valve");
  EXPECT_EQ(refused("reset"), "'reset' needs a node: encoder or valve");
  EXPECT_EQ(refused("heartbeat valve maybe"), "heartbeat NODE on|off");
  EXPECT_EQ(refused("emcy valve 0x10000"), "emcy NODE CODE (0..0xFFFF)");
  EXPECT_EQ(refused("fault encoder"), "fault: only the valve has a fault state");
  EXPECT_NE(refused("refuse valve 0x6042 0x06010002").find("INDEX:SUB"), std::string::npos);
  EXPECT_NE(refused("refuse valve 0x6042:00 0").find("INDEX:SUB"), std::string::npos) << "code 0 refuses nothing";
  EXPECT_EQ(refused(""), "empty command");
}

TEST(FaultCommandTest, CommandsActOnTheNodes) {
  const config::PlantConfig pc = config::parse_plant_config(kPlant, "plant.yaml");
  can::FakeBus bus;
  PlantEmulator emu(pc, bus);
  (void)emu.poll();  // power-on: both boot-ups
  bus.clear_sent();
  EXPECT_EQ(apply(parsed("reset valve"), emu, bus), "valve (node 32) power-cycled: boot-up, defaults");
  ASSERT_EQ(bus.sent().size(), 1U);
  EXPECT_EQ(bus.sent()[0].frame.can_id, 0x720U);
  bus.clear_sent();
  EXPECT_EQ(apply(parsed("emcy encoder 0x4210"), emu, bus), "encoder (node 16) sent EMCY 0x4210");
  ASSERT_EQ(bus.sent().size(), 1U);
  EXPECT_EQ(bus.sent()[0].frame.can_id, 0x090U);
  EXPECT_EQ(bus.sent()[0].frame.data[0], 0x10);
  EXPECT_EQ(bus.sent()[0].frame.data[1], 0x42);
  EXPECT_EQ(apply(parsed("fault valve"), emu, bus), "valve (node 32) in its fault state, EMCY 0x5000");
  EXPECT_EQ(emu.canopen_valve().status_nibble(), 0x3);
  EXPECT_EQ(apply(parsed("refuse valve 0x6042:00 0x06010002"), emu, bus),
            "valve (node 32) refuses writes to 0x6042:00 with 0x06010002");
  EXPECT_EQ(apply(parsed("heartbeat valve off"), emu, bus), "valve (node 32) heartbeat off");
}

}  // namespace
}  // namespace pdr::plant_emulator

// pdr-plant's CANopen slave against CiA 301 as a master sees it: boot-up and NMT states, the SDO
// server (expedited, abort codes), PDO remapping in CiA 301's order and what a device refuses,
// PDOs gated by NMT state, wrong RPDO lengths → EMCY, synchronous RPDOs applied at SYNC, the
// heartbeat producer and the consumer of the master's heartbeat. Frames are compared as candump
// writes them.
#include "plant_emulator/canopen_slave.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "can/fake_bus.hpp"
#include "canopen/canopen_test_util.hpp"

namespace pdr::plant_emulator {
namespace {

using canopen::test::frame;
using canopen::test::text;

struct Rig {
  can::FakeBus bus;
  CanopenSlave slave{0x10, 0x00020196, 0x123, 0x456, 0x1};
  double t = 0.0;
  Rig() {
    slave.add({0x6004, 0, 4, false, true, 0, 0});
    slave.add({0x6030, 1, 4, false, true, 0, 0});
    slave.add({0x6000, 0, 2, true, false, 0, 0});
  }
  /// Sends `f` to the slave; returns what it put on the bus, candump style.
  std::vector<std::string> to_slave(const std::string& f) {
    bus.clear_sent();
    (void)slave.on_frame(frame(f), t, bus, [] {});
    return sent();
  }
  std::vector<std::string> sent() {
    std::vector<std::string> out;
    for (const auto& s : bus.sent()) out.push_back(text(s.frame));
    return out;
  }
  using V = std::vector<std::string>;
};

TEST(CanopenSlaveTest, PowerOnSendsItsBootUpAndWaitsPreOperationalWithoutPdos) {
  Rig r;
  r.slave.power_on(r.bus, 0.0);
  EXPECT_EQ(r.sent(), Rig::V{"710#00"});
  EXPECT_EQ(r.slave.state(), canopen::NmtState::PreOperational);
  EXPECT_TRUE(r.to_slave("080#").empty()) << "no TPDO on SYNC while pre-operational";
  EXPECT_EQ(r.to_slave("610#4000100000000000"), Rig::V{"590#4300100096010200"}) << "SDO works";
  EXPECT_TRUE(r.to_slave("000#0111").empty()) << "a start for another node";
  EXPECT_TRUE(r.to_slave("000#0110").empty());
  EXPECT_EQ(r.slave.state(), canopen::NmtState::Operational);
  EXPECT_EQ(r.to_slave("000#8210"), Rig::V{"710#00"}) << "reset communication: boot-up again";
  EXPECT_EQ(r.slave.state(), canopen::NmtState::PreOperational);
}

TEST(CanopenSlaveTest, TheSdoServerAnswersWithTheObjectsSizeAndAbortsByCiA301) {
  Rig r;
  r.slave.power_on(r.bus, 0.0);
  EXPECT_EQ(r.to_slave("610#4018100100000000"), Rig::V{"590#4318100123010000"});  // vendor 0x123
  EXPECT_EQ(r.to_slave("610#4000600000000000"), Rig::V{"590#4B00600000000000"});  // u16: 2 bytes
  EXPECT_EQ(r.to_slave("610#4000650000000000"), Rig::V{"590#8000650000000206"});  // no object
  EXPECT_EQ(r.to_slave("610#4018100900000000"), Rig::V{"590#8018100911000906"});  // no sub-index
  EXPECT_EQ(r.to_slave("610#2300100000000000"), Rig::V{"590#8000100002000106"});  // read only
  EXPECT_EQ(r.to_slave("610#2300600001000000"), Rig::V{"590#8000600012000706"});  // 4 bytes into a u16
  EXPECT_EQ(r.to_slave("610#2B00600004000000"), Rig::V{"590#6000600000000000"});
  EXPECT_EQ(r.slave.get(0x6000, 0), 4U);
  EXPECT_EQ(r.to_slave("610#2100600002000000"), Rig::V{"590#8000600001000405"}) << "segmented: not supported";
  r.slave.refuse_writes({0x6000, 0}, canopen::abort_code::kDeviceState);
  EXPECT_EQ(r.to_slave("610#2B00600005000000"), Rig::V{"590#8000600022000008"});
}

TEST(CanopenSlaveTest, RemappingFollowsCiA301sOrderAndRefusesWhatADeviceMust) {
  Rig r;
  r.slave.power_on(r.bus, 0.0);
  // TPDO1 is invalid at power-on here (bit 31 set): its mapping may be written after count 0.
  EXPECT_EQ(r.to_slave("610#23001A0120000460"), Rig::V{"590#6000" "1A01" "00000000"}) << "count is 0 already";
  EXPECT_EQ(r.to_slave("610#2F001A0001000000"), Rig::V{"590#60001A0000000000"});
  EXPECT_EQ(r.to_slave("610#23001A0220013060"), Rig::V{"590#80001A0200000106"}) << "an entry while count != 0";
  EXPECT_EQ(r.to_slave("610#2F001A0000000000"), Rig::V{"590#60001A0000000000"});
  EXPECT_EQ(r.to_slave("610#23001A0220000060"), Rig::V{"590#80001A0241000406"}) << "0x6000 is not mappable";
  EXPECT_EQ(r.to_slave("610#23001A0210013060"), Rig::V{"590#80001A0241000406"}) << "0x6030:01 is 32 bits, not 16";
  EXPECT_EQ(r.to_slave("610#23001A0220013060"), Rig::V{"590#60001A0200000000"});
  EXPECT_EQ(r.to_slave("610#23001A0320000700"), Rig::V{"590#60001A0300000000"}) << "a 32-bit dummy";
  EXPECT_EQ(r.to_slave("610#2F001A0003000000"), Rig::V{"590#80001A0042000406"}) << "96 bits > 64";
  EXPECT_EQ(r.to_slave("610#2F001A0002000000"), Rig::V{"590#60001A0000000000"});
  EXPECT_EQ(r.to_slave("610#2F00180201000000"), Rig::V{"590#6000180200000000"});
  EXPECT_EQ(r.to_slave("610#2300180190010000"), Rig::V{"590#6000180100000000"});  // valid now
  EXPECT_EQ(r.to_slave("610#2F001A0000000000"), Rig::V{"590#80001A0000000106"}) << "no remap while valid";
  r.to_slave("000#0110");
  r.slave.set(0x6004, 0, 0x11223344);
  r.slave.set(0x6030, 1, 0xFFFFFFFE);
  EXPECT_EQ(r.to_slave("080#"), Rig::V{"190#44332211FEFFFFFF"}) << "TPDO1 = {0x6004, 0x6030:01} on SYNC";
}

TEST(CanopenSlaveTest, RpdoLengthsOtherThanTheMappingGiveEmcyAndASynchronousOneWaitsForSync) {
  Rig r;
  r.slave.add({0x6040, 0, 2, true, true, 0, 0});
  r.slave.power_on(r.bus, 0.0);
  r.to_slave("610#2F00160001000000");  // RPDO1 is invalid at power-on: map {0x6040}
  EXPECT_EQ(r.to_slave("610#2F00160000000000"), Rig::V{"590#6000160000000000"});
  EXPECT_EQ(r.to_slave("610#2300160110004060"), Rig::V{"590#6000160100000000"});
  EXPECT_EQ(r.to_slave("610#2F00160001000000"), Rig::V{"590#6000160000000000"});
  EXPECT_EQ(r.to_slave("610#2300140110020000"), Rig::V{"590#6000140100000000"});  // valid on 0x210
  EXPECT_TRUE(r.to_slave("210#0700").empty()) << "not operational: ignored";
  EXPECT_EQ(r.slave.get(0x6040, 0), 0U);
  r.to_slave("000#0110");
  EXPECT_EQ(r.to_slave("210#07"), Rig::V{"090#1082110000000000"}) << "too short: EMCY 0x8210, ignored";
  EXPECT_EQ(r.slave.get(0x6040, 0), 0U);
  EXPECT_EQ(r.to_slave("210#070000"), Rig::V{"090#2082110000000000"}) << "too long: EMCY 0x8220, applied";
  EXPECT_EQ(r.slave.get(0x6040, 0), 7U);
  r.to_slave("610#2F00140201000000");  // type 1: applied at the next SYNC
  EXPECT_TRUE(r.to_slave("210#0300").empty());
  EXPECT_EQ(r.slave.get(0x6040, 0), 7U);
  (void)r.to_slave("080#");
  EXPECT_EQ(r.slave.get(0x6040, 0), 3U);
}

TEST(CanopenSlaveTest, HeartbeatProducerAndTheConsumerOfTheMastersHeartbeat) {
  Rig r;
  r.slave.power_on(r.bus, 0.0);
  r.to_slave("610#2B17100032000000");  // 50 ms
  r.to_slave("610#2316100196000100");  // watch node 1, 150 ms
  r.bus.clear_sent();
  int heartbeats = 0;
  for (int k = 0; k <= 1000; ++k) {  // 1 s at 1 ms
    r.t = k * 1e-3;
    if (k <= 300 && k % 50 == 0) (void)r.slave.on_frame(canopen::make_heartbeat(1, canopen::NmtState::Operational), r.t, r.bus, [] {});
    r.slave.tick(r.t, r.bus);
    for (const auto& s : r.bus.sent())
      if ((s.frame.can_id & CAN_SFF_MASK) == 0x710) ++heartbeats;
    if (r.slave.master_heartbeat_lost()) {
      EXPECT_EQ(k, 300 + 151) << "the master's last heartbeat at 300 ms, 150 ms consumer time";
      break;
    }
    r.bus.clear_sent();
  }
  EXPECT_TRUE(r.slave.master_heartbeat_lost());
  EXPECT_EQ(heartbeats, 10) << "every 50 ms from 0 to 450 ms, pre-operational state byte";
  EXPECT_EQ(r.slave.master_losses(), 1U);
  EXPECT_EQ(text(r.bus.sent().back().frame), "090#3081110000000000") << "EMCY 0x8130 on the loss";
  r.slave.set_heartbeat_silenced(true);
  r.bus.clear_sent();
  for (int k = 452; k < 700; ++k) r.slave.tick(k * 1e-3, r.bus);
  EXPECT_TRUE(r.bus.sent().empty()) << "a silenced producer";
}

}  // namespace
}  // namespace pdr::plant_emulator

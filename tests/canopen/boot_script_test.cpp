#include "canopen/boot_script.hpp"

#include <gtest/gtest.h>

#include "canopen_test_util.hpp"
#include "scripted_slave.hpp"

namespace pdr::canopen {
namespace {

using test::run;
using test::Sink;
using test::Slave;

/// The frames a boot sent, without the read-backs (an upload of the object just written): what a
/// hand-written boot script lists.
std::vector<std::string> without_read_backs(const std::vector<std::string>& log) {
  std::vector<std::string> out;
  for (const std::string& f : log) {
    const bool upload = f.size() == 20 && f.substr(4, 2) == "40";
    if (upload && !out.empty() && out.back().size() == 20 && out.back().substr(0, 4) == f.substr(0, 4) &&
        out.back().substr(6, 6) == f.substr(6, 6) && out.back().substr(4, 1) == "2")
      continue;
    out.push_back(f);
  }
  return out;
}

Slave encoder_slave() {
  Slave s;
  s.node = 0x10;
  s.od[{0x1000, 0}] = 0x00020196;  // CiA 406, multi-turn absolute rotary
  s.od[{0x6001, 0}] = 4096;
  return s;
}

Slave valve_slave() {
  Slave s;
  s.node = 0x20;
  s.od[{0x1000, 0}] = 0x00000198;  // CiA 408
  s.od[{0x6311, 1}] = 16384;
  s.od[{0x6320, 1}] = 16384;
  s.od[{0x6321, 1}] = 0xC000;  // -16384
  for (auto at : {std::pair<std::uint16_t, std::uint8_t>{0x6311, 1}, {0x6320, 1}, {0x6321, 1}}) s.sizes[at] = 2;
  return s;
}

// The encoder's boot with pdr's default frame (0x190: position int32, velocity int32) is the
// hand-written script of CiA 406 node 0x10, frame for frame (reset, device type, resolution,
// TPDO1 := {0x6004, 0x6030:01} on every SYNC, 50 ms heartbeat), then NMT start.
TEST(BootScriptTest, EncoderScriptIsTheHandWrittenCiA406Boot) {
  MasterSettings m;
  NodeBoot boot(boot_settings(m.encoder), encoder_script(m, can::EncoderLayout{}));
  Slave slave = encoder_slave();
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Done) << boot.failure_text();
  const std::vector<std::string> expected = {
      "000#8210",
      "610#4000100000000000",  // 0x1000
      "610#4001600000000000",  // 0x6001
      "610#2300180190010080",  // 0x1800:01 = 0x80000190 (disabled)
      "610#2F001A0000000000",  // 0x1A00:00 = 0
      "610#23001A0120000460",  // 0x1A00:01 = 0x60040020
      "610#23001A0220013060",  // 0x1A00:02 = 0x60300120
      "610#2F001A0002000000",  // 0x1A00:00 = 2
      "610#2F00180201000000",  // 0x1800:02 = 1 (every SYNC)
      "610#2300180190010000",  // 0x1800:01 = 0x00000190 (enabled)
      "610#2B17100032000000",  // 0x1017 = 50 ms
      "000#0110",
  };
  EXPECT_EQ(without_read_backs(sink.log), expected);
  EXPECT_EQ(boot.values()[2], 4096U) << "the resolution is read and kept";
  EXPECT_EQ(slave.state, NmtState::Operational);
}

// An encoder without a speed object: its TPDO1 := {0x6004} alone (4 bytes), and its total measuring
// range 0x6002 is read and checked (the differentiator wraps the position there). A wrong range fails
// the boot naming the object.
TEST(BootScriptTest, APositionOnlyEncoderMapsThePositionAloneAndChecksItsRange) {
  MasterSettings m;
  m.encoder.resolution = 4096;
  m.encoder.total_range = 4096u * 4096u;
  can::EncoderLayout frame;
  frame.velocity_in_frame = false;
  frame.dlc = 4;
  NodeBoot boot(boot_settings(m.encoder), encoder_script(m, frame));
  Slave slave = encoder_slave();
  slave.od[{0x6002, 0}] = 4096u * 4096u;
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Done) << boot.failure_text();
  const std::vector<std::string> expected = {
      "000#8210",
      "610#4000100000000000",  // 0x1000
      "610#4001600000000000",  // 0x6001
      "610#4002600000000000",  // 0x6002
      "610#2300180190010080",  // 0x1800:01 = 0x80000190 (disabled)
      "610#2F001A0000000000",  // 0x1A00:00 = 0
      "610#23001A0120000460",  // 0x1A00:01 = 0x60040020
      "610#2F001A0001000000",  // 0x1A00:00 = 1
      "610#2F00180201000000",  // 0x1800:02 = 1 (every SYNC)
      "610#2300180190010000",  // 0x1800:01 = 0x00000190 (enabled)
      "610#2B17100032000000",  // 0x1017 = 50 ms
      "000#0110",
  };
  EXPECT_EQ(without_read_backs(sink.log), expected);

  Slave wrong = encoder_slave();
  wrong.od[{0x6002, 0}] = 4096u * 65536u;
  NodeBoot failed(boot_settings(m.encoder), encoder_script(m, frame));
  Sink sink2;
  run(failed, wrong, sink2);
  ASSERT_EQ(failed.status(), BootStatus::Failed);
  EXPECT_NE(failed.failure_text().find("total measuring range"), std::string::npos) << failed.failure_text();
  EXPECT_NE(failed.failure_text().find("0x6002"), std::string::npos) << failed.failure_text();

  // An encoder without 0x6002 (check_total_range: false): the object is not read, the boot goes on.
  m.encoder.check_total_range = false;
  Slave without = encoder_slave();
  NodeBoot unchecked(boot_settings(m.encoder), encoder_script(m, frame));
  Sink sink3;
  run(unchecked, without, sink3);
  ASSERT_EQ(unchecked.status(), BootStatus::Done) << unchecked.failure_text();
  for (const std::string& f : sink3.log) EXPECT_EQ(f.find("610#40026000"), std::string::npos) << f;
}

// The valve's: CiA 408 node 0x20, RPDO1 := {0x6040, 0x6300:01} applied on reception, TPDO1 :=
// {0x6041, 0x6301:01} on every SYNC, device mode 1, 50 ms heartbeat, the master (node 1) watched
// with 150 ms. Besides the hand-written script: the limits 0x6320:01/0x6321:01 are read and checked.
TEST(BootScriptTest, ValveScriptIsTheHandWrittenCiA408BootPlusTheLimitChecks) {
  MasterSettings m;
  can::ValveLayout status;
  status.control_word.id = status.spool.id = 0x1A0;
  NodeBoot boot(boot_settings(m.valve), valve_script(m, can::ValveLayout{}, status, {-16384, 16384}));
  Slave slave = valve_slave();
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Done) << boot.failure_text();
  const std::vector<std::string> expected = {
      "000#8220",
      "620#4000100000000000",  // 0x1000
      "620#4011630100000000",  // 0x6311:01
      "620#4020630100000000",  // 0x6320:01 (not in the hand-written script)
      "620#4021630100000000",  // 0x6321:01 (not in the hand-written script)
      "620#2F42600001000000",  // 0x6042 = 1
      "620#2300140120020080", "620#2F00160000000000", "620#2300160110004060", "620#2300160210010063",
      "620#2F00160002000000",
      "620#2F001402FF000000",  // 0x1400:02 = 255
      "620#2300140120020000",
      "620#23001801A0010080", "620#2F001A0000000000", "620#23001A0110004160", "620#23001A0210010163",
      "620#2F001A0002000000", "620#2F00180201000000", "620#23001801A0010000",
      "620#2B17100032000000",  // 0x1017 = 50 ms
      "620#2316100196000100",  // 0x1016:01 = node 1, 150 ms
      "000#0120",
  };
  EXPECT_EQ(without_read_backs(sink.log), expected);
}

TEST(BootScriptTest, AValveWhoseLimitsAreNarrowerThanWhatPdrdMayCommandIsRefused) {
  MasterSettings m;
  can::ValveLayout status;
  status.control_word.id = status.spool.id = 0x1A0;
  NodeBoot boot(boot_settings(m.valve), valve_script(m, can::ValveLayout{}, status, {-16384, 16384}));
  Slave slave = valve_slave();
  slave.od[{0x6320, 1}] = 12000;
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Failed);
  EXPECT_NE(boot.failure_text().find("spool upper limit: read 0x6320:01, expected at least 16384): read 12000"),
            std::string::npos)
      << boot.failure_text();
}

TEST(BootScriptTest, AValveWithAnotherReferenceValueThanTheSpoolScaleIsRefused) {
  MasterSettings m;
  can::ValveLayout status;
  status.control_word.id = status.spool.id = 0x1A0;
  NodeBoot boot(boot_settings(m.valve), valve_script(m, can::ValveLayout{}, status, {-16384, 16384}));
  Slave slave = valve_slave();
  slave.od[{0x6311, 1}] = 10000;  // this valve's 100 %
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Failed);
  EXPECT_NE(boot.failure_text().find("spool reference value (100 %): read 0x6311:01, expected 0x00004000 under mask "
                                     "0x0000FFFF): read 0x00002710"),
            std::string::npos)
      << boot.failure_text();
}

TEST(BootScriptTest, GapsAndTheTailUpToTheDlcAreMappedAsDummyEntries) {
  MasterSettings m;
  can::EncoderLayout f;
  f.velocity.length_bytes = 2;  // INT16 speed at byte 6: bytes 4..5 are a gap
  f.velocity.byte_offset = 6;
  const auto script = encoder_script(m, f);
  std::vector<std::uint32_t> entries;
  for (const BootStep& s : script)
    if (s.kind == BootStep::Kind::Write && s.at.index == 0x1A00 && s.at.sub != 0) entries.push_back(s.value);
  EXPECT_EQ(entries, (std::vector<std::uint32_t>{0x60040020, 0x00060010, 0x60300110}));

  can::ValveLayout short_frame;
  short_frame.dlc = 6;  // pdrd sends 6 bytes: the valve must map 6 or it discards the frame
  can::ValveLayout status;
  status.control_word.id = status.spool.id = 0x1A0;
  std::vector<std::uint32_t> rpdo;
  for (const BootStep& s : valve_script(m, short_frame, status, {-16384, 16384}))
    if (s.kind == BootStep::Kind::Write && s.at.index == 0x1600 && s.at.sub != 0) rpdo.push_back(s.value);
  EXPECT_EQ(rpdo, (std::vector<std::uint32_t>{0x60400010, 0x63000110, 0x00060010}));
}

TEST(BootScriptTest, ConfiguredIdentityExtraWritesAndPdoNumbersAppearInTheScript) {
  MasterSettings m;
  m.encoder.vendor_id = 0x00000123;
  m.encoder.resolution = 8192;
  m.encoder.tpdo = 2;
  m.encoder.sdo.push_back({.at = {0x6000, 0}, .value = 0x0004, .size = 2, .verify = true});
  const auto script = encoder_script(m, can::EncoderLayout{});
  // The first step on an object, or a Start step when there is none.
  auto find = [&](std::uint16_t index, std::uint8_t sub) {
    for (const BootStep& s : script)
      if (s.kind != BootStep::Kind::Start && s.at.index == index && s.at.sub == sub) return s;
    return BootStep{.kind = BootStep::Kind::Start, .what = "none"};
  };
  EXPECT_EQ(find(0x1018, 1).value, 0x123U);
  EXPECT_EQ(find(0x1018, 1).check, BootStep::Check::Equal);
  EXPECT_EQ(find(0x1018, 2).what, "none") << "product code not configured: not checked";
  EXPECT_EQ(find(0x6001, 0).check, BootStep::Check::Equal);
  EXPECT_EQ(find(0x6001, 0).value, 8192U);
  EXPECT_EQ(find(0x1801, 1).what, "TPDO2 disable") << "TPDO2 is 0x1801/0x1A01";
  EXPECT_EQ(find(0x1A01, 1).value, 0x60040020U);
  EXPECT_EQ(find(0x6000, 0).check, BootStep::Check::Equal);
  EXPECT_EQ(find(0x6000, 0).value, 4U);
  EXPECT_EQ(script.back().kind, BootStep::Kind::Start);
}

TEST(BootScriptTest, RawNodesAreOnlyResetCheckedIfAskedGivenTheirHeartbeatAndStarted) {
  MasterSettings m;
  m.encoder.profile = DeviceProfile::Raw;
  const auto script = encoder_script(m, can::EncoderLayout{});
  ASSERT_EQ(script.size(), 3U);
  EXPECT_EQ(script[0].kind, BootStep::Kind::ResetCommunication);
  EXPECT_EQ(script[1].at, (ObjectAddress{0x1017, 0}));
  EXPECT_EQ(script[2].kind, BootStep::Kind::Start);
}

TEST(BootScriptTest, LayoutsCANopenCannotCarryAreRefusedNamingTheSignal) {
  MasterSettings m;
  can::EncoderLayout big;
  big.velocity.byte_order = can::ByteOrder::Big;
  try {
    (void)encoder_script(m, big);
    FAIL() << "a big-endian signal was mapped";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "TPDO1: velocity is big-endian; CANopen PDOs are little-endian");
  }
  m.encoder.tpdo = 0;
  EXPECT_THROW((void)encoder_script(m, can::EncoderLayout{}), std::invalid_argument);
  MasterSettings v;
  v.valve.rpdo_transmission = 241;
  EXPECT_THROW((void)valve_script(v, can::ValveLayout{}, can::ValveLayout{}, {}), std::invalid_argument);
}

}  // namespace
}  // namespace pdr::canopen

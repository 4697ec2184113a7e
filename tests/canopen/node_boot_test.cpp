#include "canopen/node_boot.hpp"

#include <gtest/gtest.h>

#include <deque>
#include <map>
#include <string>

#include "canopen/nmt.hpp"
#include "canopen/sdo.hpp"
#include "canopen_test_util.hpp"
#include "scripted_slave.hpp"

namespace pdr::canopen {
namespace {

using namespace std::chrono_literals;
using test::run;
using test::Sink;
using test::Slave;
using test::text;

std::vector<BootStep> encoder_script() {
  using K = BootStep::Kind;
  using C = BootStep::Check;
  return {
      {.kind = K::ResetCommunication, .what = "reset"},
      {.kind = K::Read, .at = {0x1000, 0}, .value = 0x0196, .check = C::Equal, .mask = 0xFFFF, .what = "device type"},
      {.kind = K::Read, .at = {0x6001, 0}, .what = "resolution"},
      {.kind = K::Write, .at = {0x1800, 1}, .value = 0x80000190, .size = 4, .what = "TPDO1 disable"},
      {.kind = K::Write, .at = {0x1A00, 0}, .value = 0, .size = 1, .what = "TPDO1 mapping count 0"},
      {.kind = K::Write, .at = {0x1A00, 1}, .value = 0x60040020, .size = 4, .check = C::Equal, .what = "TPDO1 mapping entry 1"},
      {.kind = K::Write, .at = {0x1A00, 0}, .value = 1, .size = 1, .check = C::Equal, .what = "TPDO1 mapping count"},
      {.kind = K::Write, .at = {0x1800, 1}, .value = 0x00000190, .size = 4, .check = C::Equal, .what = "TPDO1 enable"},
      {.kind = K::Start, .what = "start"},
  };
}

Slave encoder() {
  Slave s;
  s.od[{0x1000, 0}] = 0x00020196;
  s.od[{0x6001, 0}] = 65536;
  return s;
}

TEST(NodeBootTest, BootsAConformingSlaveInScriptOrderAndKeepsWhatItRead) {
  NodeBoot boot({.node = 0x10}, encoder_script());
  Slave slave = encoder();
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Done) << boot.failure_text();
  EXPECT_EQ(boot.values()[2], 65536U);
  EXPECT_EQ(slave.od[(std::pair<std::uint16_t, std::uint8_t>{0x1A00, 1})], 0x60040020U);
  EXPECT_EQ(slave.state, NmtState::Operational);
  // The frames in order: reset, two reads, each write (with its read-back where verified), start.
  const std::vector<std::string> expected = {
      "000#8210", "610#4000100000000000", "610#4001600000000000", "610#2300180190010080",
      "610#2F001A0000000000", "610#23001A0120000460", "610#40001A0100000000", "610#2F001A0001000000",
      "610#40001A0000000000", "610#2300180190010000", "610#4000180100000000", "000#0110"};
  EXPECT_EQ(sink.log, expected);
  EXPECT_EQ(boot.take_records().size(), encoder_script().size());
  EXPECT_TRUE(boot.take_records().empty());
}

TEST(NodeBootTest, ADeviceTypeOfAnotherProfileFailsNamingTheStepAndBothValues) {
  NodeBoot boot({.node = 0x10}, encoder_script());
  Slave slave = encoder();
  slave.od[{0x1000, 0}] = 0x00010198;  // a CiA 408 device where a 406 one was expected
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Failed);
  EXPECT_EQ(boot.failure(), BootFailure::Mismatch);
  EXPECT_EQ(boot.step(), 1U);
  EXPECT_EQ(boot.failure_text(),
            "node 16 step 2/9 (device type: read 0x1000:00, expected 0x00000196 under mask 0x0000FFFF): read "
            "0x00010198, expected 0x00000196 under mask 0x0000FFFF");
  EXPECT_EQ(slave.state, NmtState::PreOperational) << "never started";
}

TEST(NodeBootTest, AnAbortEndsTheBootAtOnceWithTheCodeByName) {
  NodeBoot boot({.node = 0x10}, encoder_script());
  Slave slave = encoder();
  slave.aborts[{0x1A00, 1}] = abort_code::kNotMappable;
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Failed);
  EXPECT_EQ(boot.failure(), BootFailure::SdoAbort);
  EXPECT_EQ(boot.failure_code(), abort_code::kNotMappable);
  EXPECT_NE(boot.failure_text().find("TPDO1 mapping entry 1: write 0x1A00:01 = 0x60040020, read back): SDO abort "
                                     "0x06040041 (object cannot be mapped to the PDO)"),
            std::string::npos)
      << boot.failure_text();
}

TEST(NodeBootTest, ALostRequestIsSentAgainAfterTheSdoTimeoutUpToTheRetries) {
  NodeBoot boot({.node = 0x10, .sdo_timeout = 50ms, .sdo_retries = 3}, encoder_script());
  Slave slave = encoder();
  slave.drop_requests = 3;  // the first request and two retries are lost
  Sink sink;
  const auto took = run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Done) << boot.failure_text();
  EXPECT_GE(took, 150ms);
  EXPECT_LT(took, 200ms);
  const auto records = boot.take_records();
  EXPECT_EQ(records[1].attempts, 4);
}

TEST(NodeBootTest, ASilentServerFailsAfterTimeoutTimesOnePlusRetriesAndIsToldSo) {
  NodeBoot boot({.node = 0x10, .sdo_timeout = 20ms, .sdo_retries = 2}, encoder_script());
  Slave slave = encoder();
  slave.drop_requests = 1000;
  Sink sink;
  const auto took = run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Failed);
  EXPECT_EQ(boot.failure(), BootFailure::SdoTimeout);
  EXPECT_EQ(took, 60ms);
  EXPECT_EQ(sink.log.back(), "610#8000100000000405") << "abort 0x05040000 (SDO protocol timed out)";
  EXPECT_NE(boot.failure_text().find("no SDO reply within 20 ms (sent 3 times)"), std::string::npos)
      << boot.failure_text();
}

TEST(NodeBootTest, ANodeThatNeverSendsItsBootUpFailsAfterTheResetsAndItsTimeouts) {
  NodeBoot boot({.node = 0x10, .boot_timeout = 300ms, .boot_retries = 2}, encoder_script());
  Slave slave = encoder();
  slave.silent = true;
  Sink sink;
  const auto took = run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Failed);
  EXPECT_EQ(boot.failure(), BootFailure::NoBootUp);
  EXPECT_EQ(took, 900ms);
  EXPECT_EQ(std::count(sink.log.begin(), sink.log.end(), "000#8210"), 3);
  EXPECT_NE(boot.failure_text().find("no boot-up message within 300 ms of the reset (sent 3 times)"),
            std::string::npos);
}

TEST(NodeBootTest, ANodeWithoutHeartbeatAfterStartFailsAsNotOperational) {
  NodeBoot boot({.node = 0x10, .boot_timeout = 200ms}, encoder_script());
  Slave slave = encoder();
  slave.heartbeat_on_start = false;
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Failed);
  EXPECT_EQ(boot.failure(), BootFailure::NotOperational);
  EXPECT_EQ(std::count(sink.log.begin(), sink.log.end(), "000#0110"), 1) << "start is not repeated";
}

TEST(NodeBootTest, AResetInTheMiddleRestartsTheConfigurationAfterTheResetStep) {
  NodeBoot boot({.node = 0x10}, encoder_script());
  Slave slave = encoder();
  slave.reset_after_requests = 5;  // the 5th SDO request (mapping entry 1) finds the node rebooting
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Done) << boot.failure_text();
  EXPECT_EQ(std::count(sink.log.begin(), sink.log.end(), "000#8210"), 1) << "no second NMT reset";
  EXPECT_EQ(std::count(sink.log.begin(), sink.log.end(), "610#4000100000000000"), 2) << "device type read again";
}

TEST(NodeBootTest, AReadBackThatDiffersIsAMismatchNamingBothValues) {
  NodeBoot boot({.node = 0x10}, encoder_script());
  Slave slave = encoder();
  Sink sink;
  // A device that keeps bit 30 set in its COB-ID (many do): the enable read-back differs.
  slave.od[{0x1800, 1}] = 0;
  auto take = [&](const can_frame& f) {
    auto replies = slave.take(f);
    slave.od[{0x1800, 1}] |= 0x40000000;
    return replies;
  };
  std::chrono::nanoseconds now{0};
  boot.start(now, sink);
  while (boot.status() == BootStatus::Running && now < 5s) {
    while (!sink.out.empty()) {
      const can_frame f = sink.out.front();
      sink.out.pop_front();
      for (const can_frame& r : take(f)) boot.on_frame(r, now, sink);
    }
    now += 1ms;
    boot.poll(now, sink);
  }
  ASSERT_EQ(boot.status(), BootStatus::Failed);
  EXPECT_EQ(boot.failure(), BootFailure::Mismatch);
  EXPECT_NE(boot.failure_text().find("read back 0x40000190, wrote 0x00000190"), std::string::npos)
      << boot.failure_text();
}

TEST(NodeBootTest, StrayRepliesAndOtherNodesFramesDoNotAdvanceTheScript) {
  NodeBoot boot({.node = 0x10}, encoder_script());
  Sink sink;
  boot.start(0ns, sink);
  EXPECT_TRUE(boot.on_frame(make_heartbeat(0x10, NmtState::BootUp), 1ms, sink));
  ASSERT_EQ(boot.step(), 1U);  // reading the device type
  // A reply to another object, another node's reply and a heartbeat change nothing.
  EXPECT_TRUE(boot.on_frame(make_sdo_upload_data(0x10, {0x6001, 0}, 1, 4), 2ms, sink));
  EXPECT_FALSE(boot.on_frame(make_sdo_upload_data(0x11, {0x1000, 0}, 0x196, 4), 2ms, sink));
  EXPECT_TRUE(boot.on_frame(make_heartbeat(0x10, NmtState::PreOperational), 2ms, sink));
  EXPECT_EQ(boot.step(), 1U);
  EXPECT_TRUE(boot.on_frame(make_sdo_upload_data(0x10, {0x1000, 0}, 0x00020196, 4), 3ms, sink));
  EXPECT_EQ(boot.step(), 2U);
}

TEST(NodeBootTest, RangeChecksReadTheObjectAsASignedIntegerOfItsWidth) {
  using K = BootStep::Kind;
  using C = BootStep::Check;
  // A valve whose lower spool limit is -8192 (50 %) while the controller may command -80 %.
  NodeBoot boot({.node = 0x20}, {{.kind = K::Read, .at = {0x6320, 1}, .size = 2, .check = C::AtLeast, .bound = 13107,
                                  .what = "upper spool limit"},
                                 {.kind = K::Read, .at = {0x6321, 1}, .size = 2, .check = C::AtMost, .bound = -13107,
                                  .what = "lower spool limit"}});
  Slave slave;
  slave.node = 0x20;
  slave.od[{0x6320, 1}] = 16384;
  slave.od[{0x6321, 1}] = 0xE000;  // -8192 as INT16
  slave.sizes[{0x6320, 1}] = 2;
  slave.sizes[{0x6321, 1}] = 2;
  Sink sink;
  run(boot, slave, sink);
  ASSERT_EQ(boot.status(), BootStatus::Failed);
  EXPECT_EQ(boot.step(), 1U);
  EXPECT_NE(boot.failure_text().find("(lower spool limit: read 0x6321:01, expected at most -13107): read -8192, "
                                     "expected at most -13107"),
            std::string::npos)
      << boot.failure_text();
  slave.od[{0x6321, 1}] = 0xC000;  // -16384
  run(boot, slave, sink);
  EXPECT_EQ(boot.status(), BootStatus::Done) << boot.failure_text();
  EXPECT_EQ(boot.values()[1], 0xC000U);
}

TEST(NodeBootTest, RefusesScriptsAndSettingsItCannotRun) {
  EXPECT_THROW(NodeBoot({.node = 0}, {}), std::invalid_argument);
  EXPECT_THROW(NodeBoot({.node = 128}, {}), std::invalid_argument);
  EXPECT_THROW(NodeBoot({.node = 1, .sdo_timeout = 0ms}, {}), std::invalid_argument);
  EXPECT_THROW(NodeBoot({.node = 1, .sdo_retries = -1}, {}), std::invalid_argument);
  EXPECT_THROW(NodeBoot({.node = 1}, {{.kind = BootStep::Kind::Write, .at = {0x2000, 0}, .size = 5, .what = "x"}}),
               std::invalid_argument);
  EXPECT_THROW(NodeBoot({.node = 1}, {{.kind = BootStep::Kind::Read, .at = {0x6320, 1}, .size = 3,
                                       .check = BootStep::Check::AtLeast, .what = "x"}}),
               std::invalid_argument);
  NodeBoot empty({.node = 1}, {});
  Sink sink;
  empty.start(0ns, sink);
  EXPECT_EQ(empty.status(), BootStatus::Done);
}

}  // namespace
}  // namespace pdr::canopen

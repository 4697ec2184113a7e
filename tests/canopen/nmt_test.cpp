#include "canopen/nmt.hpp"

#include <gtest/gtest.h>

#include "canopen_test_util.hpp"

namespace pdr::canopen {
namespace {

using can::CodecStatus;
using test::frame;
using test::text;

// CiA 301 §7.2.8.3.1: NMT = COB-ID 0, [cs, node]; the boot script resets node 0x10 with 000#8210.
TEST(NmtTest, CommandsAreTheBytesCiA301Gives) {
  EXPECT_EQ(text(make_nmt(NmtCommand::ResetCommunication, 0x10)), "000#8210");
  EXPECT_EQ(text(make_nmt(NmtCommand::Start, 0)), "000#0100");  // start all
  EXPECT_EQ(text(make_nmt(NmtCommand::ResetNode, 0x20)), "000#8120");
  EXPECT_EQ(text(make_nmt(NmtCommand::EnterPreOperational, 0x7F)), "000#807F");
  EXPECT_EQ(text(make_nmt(NmtCommand::Stop, 1)), "000#0201");
}

TEST(NmtTest, DecodeNmtTakesOnlyTwoBytesAKnownCommandAndANodeId) {
  const NmtFrame ok = decode_nmt(frame("000#8210"));
  ASSERT_EQ(ok.status, CodecStatus::Ok);
  EXPECT_EQ(ok.command, NmtCommand::ResetCommunication);
  EXPECT_EQ(ok.node, 0x10);
  EXPECT_EQ(decode_nmt(frame("000#01")).status, CodecStatus::DlcTooShort);
  EXPECT_EQ(decode_nmt(frame("000#010000")).status, CodecStatus::DlcInvalid);
  EXPECT_EQ(decode_nmt(frame("000#0310")).status, CodecStatus::OutOfRange);  // no command 0x03
  EXPECT_EQ(decode_nmt(frame("000#0180")).status, CodecStatus::OutOfRange);  // node 128
  EXPECT_EQ(decode_nmt(frame("001#0100")).status, CodecStatus::WrongId);
  can_frame rtr = frame("000#0100");
  rtr.can_id |= CAN_RTR_FLAG;
  EXPECT_EQ(decode_nmt(rtr).status, CodecStatus::RemoteFrame);
}

// Boot-up 0x700+id [00]; heartbeat states 0x04/0x05/0x7F (CiA 301 Table 53).
TEST(NmtTest, HeartbeatAndBootUpCarryTheStateByte) {
  EXPECT_EQ(text(make_heartbeat(0x10, NmtState::BootUp)), "710#00");
  EXPECT_EQ(text(make_heartbeat(0x01, NmtState::Operational)), "701#05");
  EXPECT_EQ(text(make_heartbeat(0x20, NmtState::PreOperational)), "720#7F");
  EXPECT_EQ(text(make_heartbeat(0x7F, NmtState::Stopped)), "77F#04");
  for (auto [bytes, state] : {std::pair{"00", NmtState::BootUp}, {"04", NmtState::Stopped},
                              {"05", NmtState::Operational}, {"7F", NmtState::PreOperational}}) {
    const HeartbeatFrame hb = decode_heartbeat(frame(std::string("720#") + bytes), 0x20);
    ASSERT_EQ(hb.status, CodecStatus::Ok) << bytes;
    EXPECT_EQ(hb.state, state) << bytes;
  }
}

TEST(NmtTest, HeartbeatDecodeRejectsWhatIsNoHeartbeatOfThatNode) {
  EXPECT_EQ(decode_heartbeat(frame("721#05"), 0x20).status, CodecStatus::WrongId);
  EXPECT_EQ(decode_heartbeat(frame("720#"), 0x20).status, CodecStatus::DlcTooShort);
  EXPECT_EQ(decode_heartbeat(frame("720#0500"), 0x20).status, CodecStatus::DlcInvalid);
  EXPECT_EQ(decode_heartbeat(frame("720#85"), 0x20).status, CodecStatus::OutOfRange);  // guarding toggle bit
  EXPECT_EQ(decode_heartbeat(frame("720#06"), 0x20).status, CodecStatus::OutOfRange);
  can_frame guard_request = frame("720#");
  guard_request.can_id |= CAN_RTR_FLAG;
  EXPECT_EQ(decode_heartbeat(guard_request, 0x20).status, CodecStatus::RemoteFrame);
  EXPECT_EQ(decode_heartbeat(frame("700#05"), 0).status, CodecStatus::InvalidSpec);
}

TEST(NmtTest, HeartbeatNodeNamesTheNodeOfAnErrorControlFrameOnly) {
  EXPECT_EQ(heartbeat_node(frame("701#05")), 1);
  EXPECT_EQ(heartbeat_node(frame("77F#05")), 127);
  EXPECT_EQ(heartbeat_node(frame("700#05")), std::nullopt);  // node 0 is none
  EXPECT_EQ(heartbeat_node(frame("780#05")), std::nullopt);
  EXPECT_EQ(heartbeat_node(frame("190#05")), std::nullopt);
  can_frame ext = frame("710#00");
  ext.can_id |= CAN_EFF_FLAG;
  EXPECT_EQ(heartbeat_node(ext), std::nullopt);
}

}  // namespace
}  // namespace pdr::canopen

#include "canopen/emcy.hpp"

#include <gtest/gtest.h>

#include "canopen_test_util.hpp"

namespace pdr::canopen {
namespace {

using can::CodecStatus;
using test::frame;
using test::text;

// CiA 301 §7.2.7.3.1: [EEC LE, error register, 5 manufacturer bytes].
TEST(EmcyTest, FrameLayoutIsCodeRegisterAndManufacturerBytes) {
  const Emergency e{0x8130, error_register::kGeneric | error_register::kCommunication, {0x6E, 0, 0, 0, 0}};
  EXPECT_EQ(text(make_emcy(0x20, e)), "0A0#3081116E00000000");
  const EmergencyFrame d = decode_emcy(frame("0A0#3081116E00000000"), 0x20);
  ASSERT_EQ(d.status, CodecStatus::Ok);
  EXPECT_EQ(d.emcy, e);
  const EmergencyFrame reset = decode_emcy(frame("090#0000000000000000"), 0x10);
  ASSERT_EQ(reset.status, CodecStatus::Ok);
  EXPECT_EQ(reset.emcy.code, 0);
  EXPECT_STREQ(eec_text(reset.emcy.code), "error reset or no error");
}

TEST(EmcyTest, DecodeRejectsOtherIdsAndLengthsOtherThanEight) {
  EXPECT_EQ(decode_emcy(frame("0A1#3081110000000000"), 0x20).status, CodecStatus::WrongId);
  EXPECT_EQ(decode_emcy(frame("0A0#308111"), 0x20).status, CodecStatus::DlcTooShort);
  EXPECT_EQ(decode_emcy(frame("080#"), 0x20).status, CodecStatus::WrongId);  // SYNC
  EXPECT_EQ(emcy_node(frame("080#")), std::nullopt);
  EXPECT_EQ(emcy_node(frame("0A0#3081110000000000")), 0x20);
  EXPECT_EQ(emcy_node(frame("0FF#3081110000000000")), 0x7F);
  EXPECT_EQ(emcy_node(frame("100#3081110000000000")), std::nullopt);
}

TEST(EmcyTest, CodesAreNamedBySpecificCodeThenByClass) {
  EXPECT_STREQ(eec_text(0x8210), "PDO not processed due to length error");
  EXPECT_STREQ(eec_text(0x8220), "PDO length exceeded");
  EXPECT_STREQ(eec_text(0x8240), "unexpected SYNC data length");
  EXPECT_STREQ(eec_text(0x8130), "life guard error or heartbeat error");
  EXPECT_STREQ(eec_text(0x2310), "current, device output side");
  EXPECT_STREQ(eec_text(0x4210), "device temperature");
  EXPECT_STREQ(eec_text(0x5030), "device hardware");
  EXPECT_STREQ(eec_text(0xFF01), "device specific");
  EXPECT_STREQ(eec_text(0xA000), "reserved error code");
}

TEST(EmcyTest, ErrorRegisterBitsAreListedByName) {
  char buf[96];
  EXPECT_STREQ(error_register_text(0, buf, sizeof buf), "none");
  EXPECT_STREQ(error_register_text(0x11, buf, sizeof buf), "generic, communication");
  EXPECT_STREQ(error_register_text(0x8A, buf, sizeof buf), "current, temperature, manufacturer");
  char small[8];
  EXPECT_STREQ(error_register_text(0x11, small, sizeof small), "generic");  // truncated, terminated
}

}  // namespace
}  // namespace pdr::canopen

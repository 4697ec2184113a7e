// setpoint_codec: the PLC's set-point PDO byte for byte (int32 LE, 1e-4 rad/s per count), the
// optional command word's enable bit, and every frame-level reject counted by its status.
#include "can/setpoint_codec.hpp"

#include <linux/can/error.h>

#include <gtest/gtest.h>

#include "can/bus_settings.hpp"
#include "can_test_util.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::can {
namespace {

using test::make_frame;

SetpointLayout with_command(std::uint8_t bit) {
  SetpointLayout l;
  l.has_command = true;
  l.command.byte_offset = 4;
  l.command.length_bytes = 2;
  l.command.max = 65535.0;
  l.enable_bit = bit;
  l.dlc = 6;
  return l;
}

TEST(SetpointCodecTest, DecodesLittleEndianScaledValue) {
  // 8000 counts = 0x00001F40 → 0.8 rad/s; −5000 = 0xFFFFEC78 → −0.5 rad/s.
  SetpointReading r = decode_setpoint(make_frame(0x211, 4, {0x40, 0x1F, 0x00, 0x00}), SetpointLayout{});
  ASSERT_EQ(r.status, CodecStatus::Ok);
  EXPECT_NEAR(r.value, 0.8, 1e-12);
  EXPECT_TRUE(r.enable);  // no command word: always enabled
  r = decode_setpoint(make_frame(0x211, 8, {0x78, 0xEC, 0xFF, 0xFF, 0xAA, 0xBB, 0xCC, 0xDD}), SetpointLayout{});
  ASSERT_EQ(r.status, CodecStatus::Ok);
  EXPECT_NEAR(r.value, -0.5, 1e-12);
}

TEST(SetpointCodecTest, EnableBitOfTheCommandWord) {
  const SetpointLayout l = with_command(9);  // bit 9 of a uint16 at bytes 4..5: byte 5, bit 1
  SetpointReading r = decode_setpoint(make_frame(0x211, 6, {0x40, 0x1F, 0, 0, 0x00, 0x02}), l);
  ASSERT_EQ(r.status, CodecStatus::Ok);
  EXPECT_TRUE(r.enable);
  r = decode_setpoint(make_frame(0x211, 6, {0x40, 0x1F, 0, 0, 0xFF, 0xFD}), l);  // every bit but 9
  ASSERT_EQ(r.status, CodecStatus::Ok);
  EXPECT_FALSE(r.enable);
  can_frame f{};
  ASSERT_EQ(encode_setpoint(0.8, true, l, f), CodecStatus::Ok);
  EXPECT_EQ(f.len, 6);
  EXPECT_EQ(f.data[4], 0x00);
  EXPECT_EQ(f.data[5], 0x02);
  ASSERT_EQ(encode_setpoint(0.8, false, l, f), CodecStatus::Ok);
  EXPECT_EQ(f.data[5], 0x00);
}

TEST(SetpointCodecTest, EncodesTheBytesItDecodes) {
  can_frame f{};
  ASSERT_EQ(encode_setpoint(-1.2345, true, SetpointLayout{}, f), CodecStatus::Ok);
  EXPECT_EQ(f.can_id, 0x211U);
  EXPECT_EQ(f.len, 4);
  EXPECT_EQ(f.data[0], 0xC7);  // −12345 = 0xFFFFCFC7
  EXPECT_EQ(f.data[1], 0xCF);
  EXPECT_EQ(f.data[2], 0xFF);
  EXPECT_EQ(f.data[3], 0xFF);
  const SetpointReading r = decode_setpoint(f, SetpointLayout{});
  ASSERT_EQ(r.status, CodecStatus::Ok);
  EXPECT_NEAR(r.value, -1.2345, 1e-12);
}

TEST(SetpointCodecTest, RejectsEachBadFrameWithItsReason) {
  const SetpointLayout l{};
  EXPECT_EQ(decode_setpoint(make_frame(0x212, 4, {1, 0, 0, 0}), l).status, CodecStatus::WrongId);
  EXPECT_EQ(decode_setpoint(make_frame(0x211 | CAN_EFF_FLAG, 4, {1, 0, 0, 0}), l).status, CodecStatus::WrongFormat);
  EXPECT_EQ(decode_setpoint(make_frame(0x211 | CAN_RTR_FLAG, 4), l).status, CodecStatus::RemoteFrame);
  EXPECT_EQ(decode_setpoint(make_frame(0x211 | CAN_ERR_FLAG, 8), l).status, CodecStatus::ErrorFrame);
  EXPECT_EQ(decode_setpoint(make_frame(0x211, 3, {1, 0, 0}), l).status, CodecStatus::DlcTooShort);
  // 1,000,001 counts = 100.0001 rad/s: beyond max 100, rejected, not clamped.
  EXPECT_EQ(decode_setpoint(make_frame(0x211, 4, {0x41, 0x42, 0x0F, 0x00}), l).status, CodecStatus::OutOfRange);
  // A command word the DLC does not cover rejects the whole frame.
  EXPECT_EQ(decode_setpoint(make_frame(0x211, 5, {1, 0, 0, 0, 2}), with_command(9)).status, CodecStatus::DlcTooShort);
  can_frame f{};
  EXPECT_EQ(encode_setpoint(100.5, true, l, f), CodecStatus::OutOfRange);
  EXPECT_EQ(encode_setpoint(std::numeric_limits<double>::quiet_NaN(), true, l, f), CodecStatus::NotFinite);
}

TEST(SetpointCodecTest, ValidateRefusesInconsistentLayouts) {
  EXPECT_EQ(validate(SetpointLayout{}), CodecStatus::Ok);
  EXPECT_EQ(validate(with_command(15)), CodecStatus::Ok);
  EXPECT_EQ(validate(with_command(16)), CodecStatus::InvalidSpec);  // outside the uint16
  SetpointLayout l = with_command(0);
  l.command.byte_offset = 2;  // overlaps the value
  EXPECT_EQ(validate(l), CodecStatus::InvalidSpec);
  l = with_command(0);
  l.command.id = 0x212;  // another frame
  EXPECT_EQ(validate(l), CodecStatus::InvalidSpec);
  l = with_command(0);
  l.command.is_signed = true;
  l.command.min = -32768.0;
  EXPECT_EQ(validate(l), CodecStatus::InvalidSpec);
  l = with_command(0);
  l.dlc = 5;  // does not cover the uint16 at 4..5
  EXPECT_EQ(validate(l), CodecStatus::InvalidSpec);
}

TEST(SetpointCodecTest, FrameLayoutNeedsADistinctSetpointId) {
  FrameLayout f;
  EXPECT_EQ(check(f), nullptr);
  f.setpoint = SetpointLayout{};
  EXPECT_EQ(check(f), nullptr);
  f.setpoint->value.id = f.encoder.velocity.id;
  ASSERT_NE(check(f), nullptr);
  EXPECT_NE(std::string(check(f)).find("id of its own"), std::string::npos);
}

TEST(SetpointCodecTest, DecodeDoesNotAllocate) {
  const can_frame f = make_frame(0x211, 6, {0x40, 0x1F, 0, 0, 0x00, 0x02});
  const SetpointLayout l = with_command(9);
  pdr::test::AllocationCounter counter;
  double sum = 0.0;
  for (int i = 0; i < 1000; ++i) sum += decode_setpoint(f, l).value;
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_GT(sum, 0.0);
}

}  // namespace
}  // namespace pdr::can

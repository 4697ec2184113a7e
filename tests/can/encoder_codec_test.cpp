// encoder_codec: the default TPDO1 layout byte for byte, round trips at the int32 limits, and the
// frame-level rejects (a DLC covering position but not velocity rejects the whole frame).
#include "can/encoder_codec.hpp"

#include <linux/can/error.h>

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>

#include "can_test_util.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::can {
namespace {

using test::make_frame;

TEST(EncoderCodecTest, DefaultLayoutIsValidAndCanOpenStyle) {
  const EncoderLayout layout{};
  EXPECT_EQ(validate(layout), CodecStatus::Ok);
  EXPECT_EQ(layout.position.id, 0x190U);
  EXPECT_FALSE(layout.position.extended);
  EXPECT_EQ(layout.dlc, 8);
}

TEST(EncoderCodecTest, DecodesLittleEndianPositionAndScaledVelocity) {
  // position 0x00012345 = 74565 counts, velocity −12345 counts · 1e-4 = −1.2345 rad/s.
  const can_frame f = make_frame(0x190, 8, {0x45, 0x23, 0x01, 0x00, 0xC7, 0xCF, 0xFF, 0xFF});
  const EncoderReading r = decode_encoder(f, EncoderLayout{});
  ASSERT_EQ(r.status, CodecStatus::Ok);
  EXPECT_EQ(r.position_counts, 74565);
  EXPECT_NEAR(r.velocity_rad_s, -1.2345, 1e-12);
}

TEST(EncoderCodecTest, EncodesTheExactBytesItDecodes) {
  can_frame f{};
  ASSERT_EQ(encode_encoder(-2, 0.0001, EncoderLayout{}, f), CodecStatus::Ok);
  EXPECT_EQ(f.can_id, 0x190U);
  EXPECT_EQ(f.len, 8);
  const std::uint8_t expected[8] = {0xFE, 0xFF, 0xFF, 0xFF, 0x01, 0x00, 0x00, 0x00};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], expected[i]) << i;
}

TEST(EncoderCodecTest, RoundTripsAtTheInt32Limits) {
  for (std::int64_t p : {std::int64_t{std::numeric_limits<std::int32_t>::min()}, std::int64_t{-1}, std::int64_t{0},
                         std::int64_t{std::numeric_limits<std::int32_t>::max()}}) {
    for (double v : {-100.0, -0.0001, 0.0, 42.4242, 100.0}) {
      can_frame f{};
      ASSERT_EQ(encode_encoder(p, v, EncoderLayout{}, f), CodecStatus::Ok);
      const EncoderReading r = decode_encoder(f, EncoderLayout{});
      ASSERT_EQ(r.status, CodecStatus::Ok);
      EXPECT_EQ(r.position_counts, p);
      EXPECT_NEAR(r.velocity_rad_s, v, 0.5e-4);
    }
  }
}

TEST(EncoderCodecTest, RejectsOutOfRangeValuesWithoutTouchingTheFrame) {
  const can_frame original = make_frame(0x123, 3, {9, 9, 9});
  can_frame f = original;
  EXPECT_EQ(encode_encoder(std::int64_t{1} << 31, 0.0, EncoderLayout{}, f), CodecStatus::RawOverflow);
  EXPECT_EQ(encode_encoder(0, 100.001, EncoderLayout{}, f), CodecStatus::OutOfRange);
  EXPECT_EQ(encode_encoder(0, std::numeric_limits<double>::quiet_NaN(), EncoderLayout{}, f), CodecStatus::NotFinite);
  EXPECT_EQ(f.can_id, original.can_id);
  EXPECT_EQ(f.len, original.len);
  EXPECT_EQ(f.data[0], 9);
  // A velocity field beyond the configured ±100 rad/s decodes as OutOfRange.
  const can_frame fast = make_frame(0x190, 8, {0, 0, 0, 0, 0x41, 0x42, 0x0F, 0x00});  // 1000001 counts
  EXPECT_EQ(decode_encoder(fast, EncoderLayout{}).status, CodecStatus::OutOfRange);
}

TEST(EncoderCodecTest, RejectsWrongFrames) {
  const EncoderLayout layout{};
  const can_frame good = make_frame(0x190, 8);
  ASSERT_EQ(decode_encoder(good, layout).status, CodecStatus::Ok);
  EXPECT_EQ(decode_encoder(make_frame(0x191, 8), layout).status, CodecStatus::WrongId);
  EXPECT_EQ(decode_encoder(make_frame(0x190 | CAN_EFF_FLAG, 8), layout).status, CodecStatus::WrongFormat);
  EXPECT_EQ(decode_encoder(make_frame(0x190 | CAN_RTR_FLAG, 8), layout).status, CodecStatus::RemoteFrame);
  EXPECT_EQ(decode_encoder(make_frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF, 8), layout).status, CodecStatus::ErrorFrame);
  EXPECT_EQ(decode_encoder(make_frame(0x190, 9), layout).status, CodecStatus::DlcInvalid);
  // DLC 4 covers position but not velocity: the frame is rejected as a whole.
  const EncoderReading half = decode_encoder(make_frame(0x190, 4, {1, 0, 0, 0}), layout);
  EXPECT_EQ(half.status, CodecStatus::DlcTooShort);
  EXPECT_EQ(half.position_counts, 0);
  EXPECT_EQ(decode_encoder(make_frame(0x190, 7), layout).status, CodecStatus::DlcTooShort);
}

TEST(EncoderCodecTest, RejectsInvalidLayouts) {
  auto bad = [](auto mutate) {
    EncoderLayout l{};
    mutate(l);
    return validate(l);
  };
  EXPECT_EQ(bad([](EncoderLayout& l) { l.velocity.id = 0x191; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](EncoderLayout& l) { l.velocity.extended = true; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](EncoderLayout& l) { l.velocity.byte_offset = 2; }), CodecStatus::InvalidSpec);  // overlap
  EXPECT_EQ(bad([](EncoderLayout& l) { l.position.scale = 2.0; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](EncoderLayout& l) { l.position.offset = 1.0; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](EncoderLayout& l) { l.dlc = 7; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](EncoderLayout& l) { l.dlc = 9; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](EncoderLayout& l) { l.velocity.max = 1e5; }), CodecStatus::Ok);  // int32 · 1e-4 holds it
  EXPECT_EQ(bad([](EncoderLayout& l) { l.velocity.max = 3e5; }), CodecStatus::InvalidSpec);  // > 214748.3647
  EXPECT_EQ(bad([](EncoderLayout& l) { l.velocity.length_bytes = 2; }), CodecStatus::InvalidSpec);  // ±100 > ±3.2767
  EncoderLayout l{};
  l.dlc = 9;
  can_frame f{};
  EXPECT_EQ(decode_encoder(make_frame(0x190, 8), l).status, CodecStatus::InvalidSpec);
  EXPECT_EQ(encode_encoder(0, 0.0, l, f), CodecStatus::InvalidSpec);
}

TEST(EncoderCodecTest, APositionOnlyFrameIsFourBytesAndItsVelocityIsNeitherReadNorChecked) {
  // A CiA 406 TPDO of 0x6004 alone: 4 bytes. The velocity spec may be anything (here one that would
  // overlap the position and is out of its own range): it is not part of the frame.
  EncoderLayout l{};
  l.velocity_in_frame = false;
  l.velocity.byte_offset = 0;
  l.velocity.length_bytes = 2;
  l.dlc = 4;
  ASSERT_EQ(validate(l), CodecStatus::Ok);
  EXPECT_EQ(l.covering_dlc(), 4);
  const EncoderReading r = decode_encoder(make_frame(0x190, 4, {0x45, 0x23, 0x01, 0x00}), l);
  ASSERT_EQ(r.status, CodecStatus::Ok);
  EXPECT_EQ(r.position_counts, 74565);
  EXPECT_EQ(r.velocity_rad_s, 0.0);
  // An encoder that sends more bytes than its mapping is still read (the DLC covers the position).
  EXPECT_EQ(decode_encoder(make_frame(0x190, 8, {0x45, 0x23, 0x01, 0x00, 9, 9, 9, 9}), l).position_counts, 74565);
  EXPECT_EQ(decode_encoder(make_frame(0x190, 3, {0x45, 0x23, 0x01}), l).status, CodecStatus::DlcTooShort);
  can_frame f{};
  ASSERT_EQ(encode_encoder(-2, 1e9, l, f), CodecStatus::Ok);  // the velocity is ignored, not range-checked
  EXPECT_EQ(f.len, 4);
  const std::uint8_t expected[8] = {0xFE, 0xFF, 0xFF, 0xFF, 0, 0, 0, 0};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], expected[i]) << i;
  l.dlc = 3;
  EXPECT_EQ(validate(l), CodecStatus::InvalidSpec);  // shorter than the position
  // With the velocity in the frame the same spec is refused (it overlaps the position).
  l.dlc = 4;
  l.velocity_in_frame = true;
  EXPECT_EQ(validate(l), CodecStatus::InvalidSpec);
}

TEST(EncoderCodecTest, SupportsBigEndianExtendedLayouts) {
  EncoderLayout l{};
  for (SignalSpec* s : {&l.position, &l.velocity}) {
    s->id = 0x18FF0010;
    s->extended = true;
    s->byte_order = ByteOrder::Big;
  }
  l.position.is_signed = false;
  l.position.min = 0.0;
  l.position.max = 4294967295.0;
  can_frame f{};
  ASSERT_EQ(encode_encoder(0xFEDCBA98LL, -3.0, l, f), CodecStatus::Ok);
  EXPECT_EQ(f.can_id, 0x18FF0010U | CAN_EFF_FLAG);
  EXPECT_EQ(f.data[0], 0xFE);
  EXPECT_EQ(f.data[3], 0x98);
  const EncoderReading r = decode_encoder(f, l);
  ASSERT_EQ(r.status, CodecStatus::Ok);
  EXPECT_EQ(r.position_counts, 0xFEDCBA98LL);
  EXPECT_NEAR(r.velocity_rad_s, -3.0, 1e-12);
  EXPECT_EQ(decode_encoder(f, EncoderLayout{}).status, CodecStatus::WrongFormat);
}

TEST(EncoderCodecTest, StepDoesNotAllocate) {
  const EncoderLayout layout{};
  can_frame f{};
  std::int64_t sum = 0;
  pdr::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) {
    if (encode_encoder(i, 0.001 * i, layout, f) != CodecStatus::Ok) break;
    const EncoderReading r = decode_encoder(f, layout);
    sum += r.position_counts;
  }
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_EQ(sum, 999 * 1000 / 2);
}

}  // namespace
}  // namespace pdr::can

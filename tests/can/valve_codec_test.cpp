// valve_codec: RPDO1 bytes, the ±16384 = ±100 % boundaries, out-of-range rejected (not clamped),
// and the frame rejects on the emulator's decode side.
#include "can/valve_codec.hpp"

#include <linux/can/error.h>

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>

#include "can_test_util.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::can {
namespace {

using test::make_frame;

TEST(ValveCodecTest, DefaultLayoutIsValidAndCanOpenStyle) {
  const ValveLayout layout{};
  EXPECT_EQ(validate(layout), CodecStatus::Ok);
  EXPECT_EQ(layout.spool.id, 0x220U);
  EXPECT_EQ(layout.dlc, 4);
}

TEST(ValveCodecTest, EncodesControlWordAndSpoolLittleEndian) {
  can_frame f{};
  ASSERT_EQ(encode_valve(50.0, 0x000F, ValveLayout{}, f), CodecStatus::Ok);
  EXPECT_EQ(f.can_id, 0x220U);
  EXPECT_EQ(f.len, 4);
  EXPECT_EQ(f.data[0], 0x0F);
  EXPECT_EQ(f.data[1], 0x00);
  EXPECT_EQ(f.data[2], 0x00);  // 8192 = 0x2000
  EXPECT_EQ(f.data[3], 0x20);
  for (int i = 4; i < 8; ++i) EXPECT_EQ(f.data[i], 0);
}

TEST(ValveCodecTest, FullScaleIsPlusMinus16384) {
  can_frame f{};
  ASSERT_EQ(encode_valve(100.0, 0, ValveLayout{}, f), CodecStatus::Ok);
  EXPECT_EQ(f.data[2] | (f.data[3] << 8), 16384);
  ASSERT_EQ(encode_valve(-100.0, 0, ValveLayout{}, f), CodecStatus::Ok);
  EXPECT_EQ(static_cast<std::int16_t>(f.data[2] | (f.data[3] << 8)), -16384);
  const ValveCommand plus = decode_valve(make_frame(0x220, 4, {0, 0, 0x00, 0x40}), ValveLayout{});
  ASSERT_EQ(plus.status, CodecStatus::Ok);
  EXPECT_EQ(plus.spool_percent, 100.0);
  const ValveCommand minus = decode_valve(make_frame(0x220, 4, {0, 0, 0x00, 0xC0}), ValveLayout{});
  ASSERT_EQ(minus.status, CodecStatus::Ok);
  EXPECT_EQ(minus.spool_percent, -100.0);
}

TEST(ValveCodecTest, RejectsSetPointsBeyondFullScaleInsteadOfClamping) {
  can_frame f = make_frame(0x7FF, 1, {0x5A});
  const can_frame before = f;
  EXPECT_EQ(encode_valve(100.0 + 1e-9, 0, ValveLayout{}, f), CodecStatus::OutOfRange);
  EXPECT_EQ(encode_valve(-100.01, 0, ValveLayout{}, f), CodecStatus::OutOfRange);
  EXPECT_EQ(encode_valve(250.0, 0, ValveLayout{}, f), CodecStatus::OutOfRange);
  EXPECT_EQ(encode_valve(std::numeric_limits<double>::quiet_NaN(), 0, ValveLayout{}, f), CodecStatus::NotFinite);
  EXPECT_EQ(f.can_id, before.can_id);
  EXPECT_EQ(f.len, before.len);
  EXPECT_EQ(f.data[0], 0x5A);
  // 16385 and −16385 on the wire are beyond ±100 %: the emulator rejects them.
  EXPECT_EQ(decode_valve(make_frame(0x220, 4, {0, 0, 0x01, 0x40}), ValveLayout{}).status, CodecStatus::OutOfRange);
  EXPECT_EQ(decode_valve(make_frame(0x220, 4, {0, 0, 0xFF, 0xBF}), ValveLayout{}).status, CodecStatus::OutOfRange);
  EXPECT_EQ(decode_valve(make_frame(0x220, 4, {0, 0, 0xFF, 0x7F}), ValveLayout{}).status, CodecStatus::OutOfRange);
}

TEST(ValveCodecTest, RoundTripsEveryStepNearTheLimits) {
  const ValveLayout layout{};
  const double step = 100.0 / 16384.0;
  for (int raw : {-16384, -16383, -1, 0, 1, 16383, 16384}) {
    can_frame f{};
    ASSERT_EQ(encode_valve(raw * step, 0xABCD, layout, f), CodecStatus::Ok) << raw;
    const ValveCommand c = decode_valve(f, layout);
    ASSERT_EQ(c.status, CodecStatus::Ok);
    EXPECT_EQ(c.spool_percent, raw * step);
    EXPECT_EQ(c.control_word, 0xABCD);
  }
}

TEST(ValveCodecTest, RejectsWrongFrames) {
  const ValveLayout layout{};
  EXPECT_EQ(decode_valve(make_frame(0x220, 4), layout).status, CodecStatus::Ok);
  EXPECT_EQ(decode_valve(make_frame(0x221, 4), layout).status, CodecStatus::WrongId);
  EXPECT_EQ(decode_valve(make_frame(0x220 | CAN_EFF_FLAG, 4), layout).status, CodecStatus::WrongFormat);
  EXPECT_EQ(decode_valve(make_frame(0x220 | CAN_RTR_FLAG, 4), layout).status, CodecStatus::RemoteFrame);
  EXPECT_EQ(decode_valve(make_frame(CAN_ERR_FLAG | CAN_ERR_CRTL, 8), layout).status, CodecStatus::ErrorFrame);
  EXPECT_EQ(decode_valve(make_frame(0x220, 3), layout).status, CodecStatus::DlcTooShort);
  EXPECT_EQ(decode_valve(make_frame(0x220, 2), layout).status, CodecStatus::DlcTooShort);
  EXPECT_EQ(decode_valve(make_frame(0x220, 12), layout).status, CodecStatus::DlcInvalid);
  EXPECT_EQ(decode_valve(make_frame(0x220, 8), layout).status, CodecStatus::Ok) << "a longer DLC is accepted";
}

TEST(ValveCodecTest, RejectsInvalidLayouts) {
  auto bad = [](auto mutate) {
    ValveLayout l{};
    mutate(l);
    return validate(l);
  };
  EXPECT_EQ(bad([](ValveLayout& l) { l.spool.id = 0x221; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](ValveLayout& l) { l.spool.byte_offset = 1; }), CodecStatus::InvalidSpec);  // overlap
  EXPECT_EQ(bad([](ValveLayout& l) { l.control_word.scale = 0.5; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](ValveLayout& l) { l.control_word.is_signed = true; l.control_word.min = -1.0; }),
            CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](ValveLayout& l) { l.dlc = 3; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](ValveLayout& l) { l.spool.max = 199.0; }), CodecStatus::Ok);  // raw 32604 fits int16
  EXPECT_EQ(bad([](ValveLayout& l) { l.spool.max = 200.0; }), CodecStatus::InvalidSpec);  // raw 32768 does not
  EXPECT_EQ(bad([](ValveLayout& l) { l.spool.length_bytes = 1; }), CodecStatus::InvalidSpec);
}

TEST(ValveCodecTest, ControlWordOutsideItsConfiguredRangeIsRejected) {
  ValveLayout l{};
  l.control_word.length_bytes = 1;
  l.control_word.max = 255.0;
  ASSERT_EQ(validate(l), CodecStatus::Ok);
  can_frame f{};
  EXPECT_EQ(encode_valve(0.0, 0x100, l, f), CodecStatus::OutOfRange);
  EXPECT_EQ(encode_valve(0.0, 0xFF, l, f), CodecStatus::Ok);
}

TEST(ValveCodecTest, StepDoesNotAllocate) {
  const ValveLayout layout{};
  can_frame f{};
  double sum = 0.0;
  pdr::test::AllocationCounter counter;
  for (int i = -100; i <= 100; ++i) {
    if (encode_valve(i, 0x0F, layout, f) != CodecStatus::Ok) break;
    sum += decode_valve(f, layout).spool_percent;
  }
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_NEAR(sum, 0.0, 1e-9);
}

}  // namespace
}  // namespace pdr::can

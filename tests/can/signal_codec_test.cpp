// signal_codec: raw field extraction/insertion in both byte orders and signednesses, the physical
// mapping raw·scale + offset, and every reject status (no clamping, no read past the DLC).
#include "can/signal_codec.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "can_test_util.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::can {
namespace {

using test::make_frame;

SignalSpec spec(std::uint8_t offset, std::uint8_t length, ByteOrder order, bool is_signed, double scale = 1.0,
                double phys_offset = 0.0) {
  SignalSpec s{};
  s.id = 0x190;
  s.byte_offset = offset;
  s.length_bytes = length;
  s.byte_order = order;
  s.is_signed = is_signed;
  s.scale = scale;
  s.offset = phys_offset;
  // The whole raw range, in physical units.
  const int bits = 8 * length;
  const double lo = is_signed ? -std::ldexp(1.0, bits - 1) : 0.0;
  const double hi = is_signed ? std::ldexp(1.0, bits - 1) - 1.0 : std::ldexp(1.0, bits) - 1.0;
  s.min = std::min(lo * scale + phys_offset, hi * scale + phys_offset);
  s.max = std::max(lo * scale + phys_offset, hi * scale + phys_offset);
  return s;
}

TEST(SignalCodecTest, DecodesLittleEndianFields) {
  const can_frame f = make_frame(0x190, 8, {0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08});
  std::int64_t raw = 0;
  ASSERT_EQ(decode_raw(f, spec(0, 1, ByteOrder::Little, false), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, 0x01);
  ASSERT_EQ(decode_raw(f, spec(1, 2, ByteOrder::Little, false), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, 0x0302);
  ASSERT_EQ(decode_raw(f, spec(4, 4, ByteOrder::Little, false), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, 0x08070605);
}

TEST(SignalCodecTest, DecodesBigEndianFields) {
  const can_frame f = make_frame(0x190, 8, {0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08});
  std::int64_t raw = 0;
  ASSERT_EQ(decode_raw(f, spec(1, 2, ByteOrder::Big, false), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, 0x0203);
  ASSERT_EQ(decode_raw(f, spec(4, 4, ByteOrder::Big, false), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, 0x05060708);
}

TEST(SignalCodecTest, SignExtendsSignedFieldsOnly) {
  const can_frame f = make_frame(0x190, 8, {0xFF, 0xFF, 0xFE, 0xFF, 0xFF, 0xFF, 0x00, 0x80});
  std::int64_t raw = 0;
  ASSERT_EQ(decode_raw(f, spec(0, 1, ByteOrder::Little, true), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, -1);
  ASSERT_EQ(decode_raw(f, spec(0, 1, ByteOrder::Little, false), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, 255);
  ASSERT_EQ(decode_raw(f, spec(2, 2, ByteOrder::Little, true), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, -2);  // 0xFFFE
  ASSERT_EQ(decode_raw(f, spec(2, 2, ByteOrder::Big, true), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, -257);  // 0xFEFF
  ASSERT_EQ(decode_raw(f, spec(4, 4, ByteOrder::Little, true), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, static_cast<std::int64_t>(std::numeric_limits<std::int32_t>::min()) + 0xFFFF);  // 0x8000FFFF
  ASSERT_EQ(decode_raw(f, spec(4, 4, ByteOrder::Little, false), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, 0x8000FFFFLL);
}

TEST(SignalCodecTest, RoundTripsEveryLayoutAtItsRawLimits) {
  for (std::uint8_t length : {std::uint8_t{1}, std::uint8_t{2}, std::uint8_t{4}}) {
    for (bool is_signed : {false, true}) {
      for (ByteOrder order : {ByteOrder::Little, ByteOrder::Big}) {
        const SignalSpec s = spec(static_cast<std::uint8_t>(8 - length), length, order, is_signed);
        const int bits = 8 * length;
        const std::int64_t lo = is_signed ? -(std::int64_t{1} << (bits - 1)) : 0;
        const std::int64_t hi = is_signed ? (std::int64_t{1} << (bits - 1)) - 1 : (std::int64_t{1} << bits) - 1;
        for (std::int64_t raw : {lo, lo + 1, std::int64_t{0}, std::int64_t{1}, hi - 1, hi}) {
          can_frame f = make_frame(0x190, 8);
          ASSERT_EQ(encode_raw(raw, s, f), CodecStatus::Ok) << int(length) << is_signed << raw;
          std::int64_t back = -12345;
          ASSERT_EQ(decode_raw(f, s, back), CodecStatus::Ok);
          EXPECT_EQ(back, raw) << "length " << int(length) << " signed " << is_signed;
          for (unsigned i = 0; i < 8U - length; ++i) EXPECT_EQ(f.data[i], 0) << "byte outside the field written";
        }
      }
    }
  }
}

TEST(SignalCodecTest, RandomPhysicalRoundTripIsWithinHalfAStep) {
  const unsigned seed = 20240611;
  SCOPED_TRACE(testing::Message() << "seed " << seed);
  std::mt19937 rng(seed);
  SignalSpec s = spec(1, 4, ByteOrder::Big, true, 1e-4, 2.5);
  s.min = -100.0;
  s.max = 100.0;
  std::uniform_real_distribution<double> value(-100.0, 100.0);
  for (int i = 0; i < 2000; ++i) {
    const double v = value(rng);
    can_frame f = make_frame(0x190, 8);
    ASSERT_EQ(encode_signal(v, s, f), CodecStatus::Ok);
    double back = 0.0;
    ASSERT_EQ(decode_signal(f, s, back), CodecStatus::Ok);
    EXPECT_NEAR(back, v, 0.5e-4 + 1e-12);
  }
}

TEST(SignalCodecTest, AppliesScaleAndOffset) {
  SignalSpec s = spec(0, 2, ByteOrder::Little, true, 0.5, 10.0);
  can_frame f = make_frame(0x190, 2, {0xFC, 0xFF});  // raw −4
  double v = 0.0;
  ASSERT_EQ(decode_signal(f, s, v), CodecStatus::Ok);
  EXPECT_DOUBLE_EQ(v, 8.0);
  ASSERT_EQ(encode_signal(11.2, s, f), CodecStatus::Ok);  // (11.2 − 10)/0.5 = 2.4 → 2
  EXPECT_EQ(f.data[0], 2);
  ASSERT_EQ(encode_signal(11.25, s, f), CodecStatus::Ok);  // 2.5 → 3 (half away from zero)
  EXPECT_EQ(f.data[0], 3);
  ASSERT_EQ(encode_signal(8.75, s, f), CodecStatus::Ok);  // −2.5 → −3
  EXPECT_EQ(f.data[0], 0xFD);
  EXPECT_EQ(f.data[1], 0xFF);
}

TEST(SignalCodecTest, RejectsOutOfRangeValuesInsteadOfClamping) {
  SignalSpec s = spec(0, 2, ByteOrder::Little, true, 100.0 / 16384.0);
  s.min = -100.0;
  s.max = 100.0;
  can_frame f = make_frame(0x190, 2, {0xAA, 0xBB});
  EXPECT_EQ(encode_signal(100.0001, s, f), CodecStatus::OutOfRange);
  EXPECT_EQ(encode_signal(-100.0001, s, f), CodecStatus::OutOfRange);
  EXPECT_EQ(encode_signal(1e9, s, f), CodecStatus::OutOfRange);
  EXPECT_EQ(f.data[0], 0xAA) << "a rejected encode must not touch the frame";
  EXPECT_EQ(f.data[1], 0xBB);
  // Decoding a raw value outside [min, max] is rejected too: 16385 · 100/16384 > 100.
  f = make_frame(0x190, 2, {0x01, 0x40});
  double v = 42.0;
  EXPECT_EQ(decode_signal(f, s, v), CodecStatus::OutOfRange);
  EXPECT_EQ(v, 42.0);
}

TEST(SignalCodecTest, RejectsNonFiniteValues) {
  const SignalSpec s = spec(0, 2, ByteOrder::Little, true);
  can_frame f = make_frame(0x190, 2);
  EXPECT_EQ(encode_signal(std::numeric_limits<double>::quiet_NaN(), s, f), CodecStatus::NotFinite);
  EXPECT_EQ(encode_signal(std::numeric_limits<double>::infinity(), s, f), CodecStatus::NotFinite);
  EXPECT_EQ(encode_signal(-std::numeric_limits<double>::infinity(), s, f), CodecStatus::NotFinite);
}

TEST(SignalCodecTest, RejectsRawValuesTheFieldCannotHold) {
  const SignalSpec s = spec(0, 2, ByteOrder::Little, true);
  SignalSpec wide = s;
  wide.min = -1e6;  // physical range wider than int16 would be an invalid spec, so test encode_raw
  can_frame f = make_frame(0x190, 2);
  EXPECT_EQ(encode_raw(32768, s, f), CodecStatus::RawOverflow);
  EXPECT_EQ(encode_raw(-32769, s, f), CodecStatus::RawOverflow);
  EXPECT_EQ(encode_raw(32767, s, f), CodecStatus::Ok);
  const SignalSpec u8 = spec(0, 1, ByteOrder::Little, false);
  EXPECT_EQ(encode_raw(-1, u8, f), CodecStatus::RawOverflow);
  EXPECT_EQ(encode_raw(256, u8, f), CodecStatus::RawOverflow);
  EXPECT_EQ(validate(wide), CodecStatus::InvalidSpec);
}

TEST(SignalCodecTest, RejectsInvalidSpecs) {
  const SignalSpec good = spec(0, 2, ByteOrder::Little, true);
  ASSERT_EQ(validate(good), CodecStatus::Ok);
  auto bad = [&](auto mutate) {
    SignalSpec s = good;
    mutate(s);
    return validate(s);
  };
  EXPECT_EQ(bad([](SignalSpec& s) { s.length_bytes = 3; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](SignalSpec& s) { s.length_bytes = 8; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](SignalSpec& s) { s.length_bytes = 0; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](SignalSpec& s) { s.byte_offset = 7; }), CodecStatus::InvalidSpec);  // 7 + 2 > 8
  EXPECT_EQ(bad([](SignalSpec& s) { s.byte_offset = 250; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](SignalSpec& s) { s.scale = 0.0; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](SignalSpec& s) { s.scale = std::numeric_limits<double>::quiet_NaN(); }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](SignalSpec& s) { s.offset = std::numeric_limits<double>::infinity(); }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](SignalSpec& s) { s.min = 1.0; s.max = -1.0; }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](SignalSpec& s) { s.max = std::numeric_limits<double>::infinity(); }), CodecStatus::InvalidSpec);
  EXPECT_EQ(bad([](SignalSpec& s) { s.id = 0x800; }), CodecStatus::InvalidSpec);  // 12 bits, standard
  EXPECT_EQ(bad([](SignalSpec& s) { s.id = 0x800; s.extended = true; }), CodecStatus::Ok);
  EXPECT_EQ(bad([](SignalSpec& s) { s.id = 0x20000000; s.extended = true; }), CodecStatus::InvalidSpec);
  // An invalid spec is refused by every function, before the frame is looked at.
  SignalSpec s = good;
  s.length_bytes = 3;
  can_frame f = make_frame(0x190, 8);
  std::int64_t raw = 0;
  double v = 0.0;
  EXPECT_EQ(decode_raw(f, s, raw), CodecStatus::InvalidSpec);
  EXPECT_EQ(decode_signal(f, s, v), CodecStatus::InvalidSpec);
  EXPECT_EQ(encode_signal(0.0, s, f), CodecStatus::InvalidSpec);
  EXPECT_EQ(encode_raw(0, s, f), CodecStatus::InvalidSpec);
}

TEST(SignalCodecTest, RejectsEachWrongHeaderWithItsOwnStatus) {
  const SignalSpec s = spec(0, 2, ByteOrder::Little, false);
  std::int64_t raw = 0;
  EXPECT_EQ(decode_raw(make_frame(0x190, 2), s, raw), CodecStatus::Ok);
  EXPECT_EQ(decode_raw(make_frame(0x191, 2), s, raw), CodecStatus::WrongId);
  EXPECT_EQ(decode_raw(make_frame(0x190 | 0x800, 2), s, raw), CodecStatus::WrongId) << "bits above bit 10";
  EXPECT_EQ(decode_raw(make_frame(0x190 | CAN_EFF_FLAG, 2), s, raw), CodecStatus::WrongFormat);
  EXPECT_EQ(decode_raw(make_frame(0x190 | CAN_RTR_FLAG, 2), s, raw), CodecStatus::RemoteFrame);
  EXPECT_EQ(decode_raw(make_frame(CAN_ERR_FLAG | 0x40, 8), s, raw), CodecStatus::ErrorFrame);
  EXPECT_EQ(decode_raw(make_frame(0x190, 1), s, raw), CodecStatus::DlcTooShort);
  EXPECT_EQ(decode_raw(make_frame(0x190, 0), s, raw), CodecStatus::DlcTooShort);
  EXPECT_EQ(decode_raw(make_frame(0x190, 9), s, raw), CodecStatus::DlcInvalid);
  EXPECT_EQ(decode_raw(make_frame(0x190, 15), s, raw), CodecStatus::DlcInvalid);
}

TEST(SignalCodecTest, DistinguishesStandardAndExtendedIds) {
  SignalSpec ext = spec(0, 1, ByteOrder::Little, false);
  ext.extended = true;
  ext.id = 0x190;
  std::int64_t raw = 0;
  EXPECT_EQ(decode_raw(make_frame(0x190 | CAN_EFF_FLAG, 1), ext, raw), CodecStatus::Ok);
  EXPECT_EQ(decode_raw(make_frame(0x190, 1), ext, raw), CodecStatus::WrongFormat);
  ext.id = 0x1ABCDEF0;
  EXPECT_EQ(decode_raw(make_frame(0x1ABCDEF0 | CAN_EFF_FLAG, 1), ext, raw), CodecStatus::Ok);
  EXPECT_EQ(decode_raw(make_frame(0x1ABCDEF1 | CAN_EFF_FLAG, 1), ext, raw), CodecStatus::WrongId);
}

TEST(SignalCodecTest, NeverReadsPastTheDlc) {
  // Bytes past the DLC hold garbage; a field that reaches them is rejected, one inside decodes.
  can_frame f = make_frame(0x190, 3, {0x11, 0x22, 0x33, 0xEE, 0xEE, 0xEE, 0xEE, 0xEE});
  std::int64_t raw = 0;
  EXPECT_EQ(decode_raw(f, spec(2, 2, ByteOrder::Little, false), raw), CodecStatus::DlcTooShort);
  ASSERT_EQ(decode_raw(f, spec(1, 2, ByteOrder::Little, false), raw), CodecStatus::Ok);
  EXPECT_EQ(raw, 0x3322);
}

TEST(SignalCodecTest, CheckHeaderOrderIsErrorRemoteFormatIdDlc) {
  const CanId id{0x190, false};
  EXPECT_EQ(check_header(make_frame(CAN_ERR_FLAG | CAN_RTR_FLAG | CAN_EFF_FLAG, 99), id, 2), CodecStatus::ErrorFrame);
  EXPECT_EQ(check_header(make_frame(CAN_RTR_FLAG | CAN_EFF_FLAG | 0x5, 99), id, 2), CodecStatus::RemoteFrame);
  EXPECT_EQ(check_header(make_frame(CAN_EFF_FLAG | 0x5, 99), id, 2), CodecStatus::WrongFormat);
  EXPECT_EQ(check_header(make_frame(0x5, 99), id, 2), CodecStatus::WrongId);
  EXPECT_EQ(check_header(make_frame(0x190, 99), id, 2), CodecStatus::DlcInvalid);
  EXPECT_EQ(check_header(make_frame(0x190, 1), id, 2), CodecStatus::DlcTooShort);
}

TEST(SignalCodecTest, EveryStatusHasAName) {
  for (int i = 0; i <= static_cast<int>(CodecStatus::InvalidSpec); ++i) {
    EXPECT_STRNE(to_string(static_cast<CodecStatus>(i)), "Unknown") << i;
  }
}

TEST(SignalCodecTest, StepDoesNotAllocate) {
  const SignalSpec s = spec(2, 4, ByteOrder::Big, true, 1e-3);
  can_frame f = make_frame(0x190, 8);
  double sum = 0.0;
  pdr::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) {
    if (encode_signal(static_cast<double>(i) * 0.01, s, f) != CodecStatus::Ok) break;
    double v = 0.0;
    if (decode_signal(f, s, v) == CodecStatus::Ok) sum += v;
  }
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_GT(sum, 0.0);
}

}  // namespace
}  // namespace pdr::can

#include "canopen/sdo.hpp"

#include <gtest/gtest.h>

#include <cstring>

#include "canopen_test_util.hpp"

namespace pdr::canopen {
namespace {

using can::CodecStatus;
using test::frame;
using test::text;

// The boot script's requests, byte for byte (CiA 301 §7.2.4.3: 0x23/0x27/0x2B/0x2F by size).
TEST(SdoTest, DownloadRequestsAreTheBytesOfTheBootScript) {
  EXPECT_EQ(text(make_sdo_download(0x10, {0x1800, 1}, 0x80000190, 4)), "610#2300180190010080");
  EXPECT_EQ(text(make_sdo_download(0x10, {0x1A00, 0}, 0, 1)), "610#2F001A0000000000");
  EXPECT_EQ(text(make_sdo_download(0x10, {0x1A00, 1}, 0x60040020, 4)), "610#23001A0120000460");
  EXPECT_EQ(text(make_sdo_download(0x10, {0x1017, 0}, 50, 2)), "610#2B17100032000000");
  EXPECT_EQ(text(make_sdo_download(0x20, {0x1016, 1}, 0x00010096, 4)), "620#2316100196000100");
  EXPECT_EQ(text(make_sdo_download(0x20, {0x6042, 0}, 1, 1)), "620#2F42600001000000");
  EXPECT_EQ(text(make_sdo_download(0x20, {0x1234, 5}, 0xABCDEF, 3)), "620#27341205EFCDAB00");
  // Only `size` bytes go out: the rest is zero.
  EXPECT_EQ(text(make_sdo_download(0x20, {0x6042, 0}, 0xFFFFFF01, 1)), "620#2F42600001000000");
}

TEST(SdoTest, UploadRequestAndAbortsAreTheirFixedBytes) {
  EXPECT_EQ(text(make_sdo_upload(0x10, {0x1000, 0})), "610#4000100000000000");
  EXPECT_EQ(text(make_sdo_upload(0x20, {0x6311, 1})), "620#4011630100000000");
  EXPECT_EQ(text(make_sdo_abort(0x10, {0x6500, 0}, abort_code::kNoObject, true)), "590#8000650000000206");
  EXPECT_EQ(text(make_sdo_abort(0x10, {0x1000, 0}, abort_code::kTimeout, false)), "610#8000100000000405");
  EXPECT_EQ(text(make_sdo_download_done(0x10, {0x1017, 0})), "590#6017100000000000");
  EXPECT_EQ(text(make_sdo_upload_data(0x10, {0x1000, 0}, 0x00020196, 4)), "590#4300100096010200");
  EXPECT_EQ(text(make_sdo_upload_data(0x20, {0x6311, 1}, 16384, 2)), "5A0#4B11630100400000");
}

// Replies as python-canopen's LocalNode sent them here (frames observed on a virtual bus).
TEST(SdoTest, ReplyDecodeReadsFramesOfAnotherStack) {
  const SdoReply dev_type = decode_sdo_reply(frame("590#4300100096010200"), 0x10);
  ASSERT_EQ(dev_type.status, CodecStatus::Ok);
  EXPECT_EQ(dev_type.kind, SdoReplyKind::UploadData);
  EXPECT_EQ(dev_type.at, (ObjectAddress{0x1000, 0}));
  EXPECT_EQ(dev_type.value, 0x00020196U);
  EXPECT_EQ(dev_type.size, 4);

  const SdoReply done = decode_sdo_reply(frame("590#6017100000000000"), 0x10);
  ASSERT_EQ(done.status, CodecStatus::Ok);
  EXPECT_EQ(done.kind, SdoReplyKind::DownloadDone);
  EXPECT_EQ(done.at, (ObjectAddress{0x1017, 0}));

  const SdoReply abort = decode_sdo_reply(frame("590#8000650000000206"), 0x10);
  ASSERT_EQ(abort.status, CodecStatus::Ok);
  EXPECT_EQ(abort.kind, SdoReplyKind::Abort);
  EXPECT_EQ(abort.at, (ObjectAddress{0x6500, 0}));
  EXPECT_EQ(abort.value, abort_code::kNoObject);
  EXPECT_STREQ(abort_text(abort.value), "object does not exist in the object dictionary");
}

TEST(SdoTest, ReplyDecodeTakesTheSizeFromNAndMasksTheUnusedBytes) {
  const SdoReply one = decode_sdo_reply(frame("590#4F001A0002FFFFFF"), 0x10);  // n = 3: one byte
  ASSERT_EQ(one.status, CodecStatus::Ok);
  EXPECT_EQ(one.size, 1);
  EXPECT_EQ(one.value, 2U);
  const SdoReply two = decode_sdo_reply(frame("590#4B17100032001111"), 0x10);
  EXPECT_EQ(two.size, 2);
  EXPECT_EQ(two.value, 50U);
  const SdoReply three = decode_sdo_reply(frame("590#47001000AABBCCDD"), 0x10);
  EXPECT_EQ(three.size, 3);
  EXPECT_EQ(three.value, 0xCCBBAAU);
  const SdoReply unsized = decode_sdo_reply(frame("590#4200100001020304"), 0x10);  // e = 1, s = 0
  EXPECT_EQ(unsized.kind, SdoReplyKind::UploadData);
  EXPECT_EQ(unsized.size, 0);
  EXPECT_EQ(unsized.value, 0x04030201U);
  const SdoReply segmented = decode_sdo_reply(frame("590#4108100014000000"), 0x10);  // 0x1008: 20 bytes
  EXPECT_EQ(segmented.kind, SdoReplyKind::Segmented);
  EXPECT_EQ(segmented.value, 20U);
}

TEST(SdoTest, ReplyDecodeRejectsOtherNodesShortFramesAndSpecifiersNoServerSends) {
  EXPECT_EQ(decode_sdo_reply(frame("591#6017100000000000"), 0x10).status, CodecStatus::WrongId);
  EXPECT_EQ(decode_sdo_reply(frame("610#6017100000000000"), 0x10).status, CodecStatus::WrongId);  // a request
  EXPECT_EQ(decode_sdo_reply(frame("590#60171000"), 0x10).status, CodecStatus::DlcTooShort);
  EXPECT_EQ(decode_sdo_reply(frame("590#0017100000000000"), 0x10).status, CodecStatus::OutOfRange);  // upload segment
  EXPECT_EQ(decode_sdo_reply(frame("590#A017100000000000"), 0x10).status, CodecStatus::OutOfRange);  // block
  can_frame ext = frame("590#6017100000000000");
  ext.can_id |= CAN_EFF_FLAG;
  EXPECT_EQ(decode_sdo_reply(ext, 0x10).status, CodecStatus::WrongFormat);
  EXPECT_EQ(decode_sdo_reply(frame("580#6017100000000000"), 0).status, CodecStatus::InvalidSpec);
}

TEST(SdoTest, RequestDecodeIsTheInverseOfTheClientsFrames) {
  const SdoRequest w = decode_sdo_request(make_sdo_download(0x20, {0x1016, 1}, 0x00010096, 4), 0x20);
  ASSERT_EQ(w.status, CodecStatus::Ok);
  EXPECT_EQ(w.kind, SdoRequestKind::Download);
  EXPECT_EQ(w.at, (ObjectAddress{0x1016, 1}));
  EXPECT_EQ(w.value, 0x00010096U);
  EXPECT_EQ(w.size, 4);
  for (std::uint8_t size = 1; size <= 4; ++size) {
    const SdoRequest r = decode_sdo_request(make_sdo_download(0x20, {0x2000, 0}, 0xA1B2C3D4, size), 0x20);
    EXPECT_EQ(r.size, size);
    EXPECT_EQ(r.value, size == 4 ? 0xA1B2C3D4U : 0xA1B2C3D4U & ((1U << (8 * size)) - 1));
  }
  const SdoRequest u = decode_sdo_request(frame("620#4011630100000000"), 0x20);
  EXPECT_EQ(u.kind, SdoRequestKind::Upload);
  EXPECT_EQ(u.at, (ObjectAddress{0x6311, 1}));
  const SdoRequest a = decode_sdo_request(frame("620#8011630100000405"), 0x20);
  EXPECT_EQ(a.kind, SdoRequestKind::Abort);
  EXPECT_EQ(a.value, abort_code::kTimeout);
  EXPECT_EQ(decode_sdo_request(frame("620#2111630114000000"), 0x20).kind, SdoRequestKind::Unsupported);  // segmented
  EXPECT_EQ(decode_sdo_request(frame("620#C011630100000000"), 0x20).kind, SdoRequestKind::Unsupported);  // block
  EXPECT_EQ(decode_sdo_request(frame("5A0#4011630100000000"), 0x20).status, CodecStatus::WrongId);
}

TEST(SdoTest, EveryAbortCodeOfTheBootScriptTableHasItsText) {
  for (std::uint32_t code : {abort_code::kTimeout, abort_code::kCommandSpecifier, abort_code::kReadOnly,
                             abort_code::kNoObject, abort_code::kNotMappable, abort_code::kPdoLength,
                             abort_code::kLengthMismatch, abort_code::kNoSubIndex, abort_code::kInvalidValue,
                             abort_code::kValueTooHigh, abort_code::kValueTooLow, abort_code::kCannotStore,
                             abort_code::kLocalControl, abort_code::kDeviceState})
    EXPECT_STRNE(abort_text(code), "unknown abort code") << std::hex << code;
  EXPECT_STREQ(abort_text(0x12345678), "unknown abort code");
  EXPECT_NE(std::strstr(abort_text(abort_code::kDeviceState), "present device state"), nullptr);
}

}  // namespace
}  // namespace pdr::canopen

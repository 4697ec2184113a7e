// cannelloni_codec: the v2 UDP wire format byte for byte (header, big-endian can_id with flags, len,
// no data for RTR, FD flags byte), every malformed-datagram status, and u8 sequence arithmetic.
#include "can/cannelloni_codec.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include "can_test_util.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::can::cannelloni {
namespace {

using Bytes = std::vector<std::uint8_t>;
using pdr::can::test::make_frame;

Bytes header(std::uint16_t count, std::uint8_t seq = 7, std::uint8_t version = 2, std::uint8_t op = 0) {
  return {version, op, seq, static_cast<std::uint8_t>(count >> 8), static_cast<std::uint8_t>(count)};
}

void add_record(Bytes& d, std::uint32_t can_id, std::uint8_t len, const Bytes& data, int fd_flags = -1) {
  for (int shift : {24, 16, 8, 0}) d.push_back(static_cast<std::uint8_t>(can_id >> shift));
  d.push_back(len);
  if (fd_flags >= 0) d.push_back(static_cast<std::uint8_t>(fd_flags));
  d.insert(d.end(), data.begin(), data.end());
}

/// Three classic records: standard with data, extended, remote request (no data on the wire).
Bytes three_frames() {
  Bytes d = header(3);
  add_record(d, 0x190, 3, {0xA1, 0xA2, 0xA3});
  add_record(d, 0x1234567 | CAN_EFF_FLAG, 8, {1, 2, 3, 4, 5, 6, 7, 8});
  add_record(d, 0x220 | CAN_RTR_FLAG, 4, {});
  return d;
}

TEST(CannelloniCodecTest, EncodesOneFrameByteForByte) {
  std::array<std::uint8_t, kMaxSingleFrameBytes> out{};
  const can_frame f = make_frame(0x190, 3, {0xA1, 0xA2, 0xA3});
  ASSERT_EQ(encode_datagram(f, 0x42, out), 13U);
  const Bytes expected = {2, 0, 0x42, 0, 1, 0x00, 0x00, 0x01, 0x90, 3, 0xA1, 0xA2, 0xA3};
  EXPECT_EQ(Bytes(out.begin(), out.begin() + 13), expected);
}

TEST(CannelloniCodecTest, EncodesFlagsInTheBigEndianCanId) {
  std::array<std::uint8_t, kMaxSingleFrameBytes> out{};
  ASSERT_EQ(encode_datagram(make_frame(0x1234567 | CAN_EFF_FLAG, 8), 0, out), 18U);
  EXPECT_EQ(out[5], 0x81);
  EXPECT_EQ(out[6], 0x23);
  EXPECT_EQ(out[7], 0x45);
  EXPECT_EQ(out[8], 0x67);
  // A remote request carries its DLC in len but no data section.
  ASSERT_EQ(encode_datagram(make_frame(0x220 | CAN_RTR_FLAG, 4, {9, 9, 9, 9}), 0, out), 10U);
  EXPECT_EQ(out[5], 0x40);
  EXPECT_EQ(out[9], 4);
  // Error frames travel like any other frame.
  ASSERT_EQ(encode_datagram(make_frame(CAN_ERR_FLAG | 0x40, 8), 0, out), 18U);
  EXPECT_EQ(out[5], 0x20);
}

TEST(CannelloniCodecTest, EncodeRefusesFramesItCannotCarry) {
  std::array<std::uint8_t, kMaxSingleFrameBytes> out{};
  EXPECT_EQ(encode_datagram(make_frame(0x190, 9), 0, out), 0U);
  EXPECT_EQ(encode_datagram(make_frame(0x800, 1), 0, out), 0U);  // 11-bit id with bit 11 set
  std::array<std::uint8_t, 12> small{};
  EXPECT_EQ(encode_datagram(make_frame(0x190, 8), 0, small), 0U);
}

TEST(CannelloniCodecTest, ParsesBatchedDatagramsRecordByRecord) {
  const Bytes d = three_frames();
  const DatagramInfo info = check_datagram(d);
  ASSERT_EQ(info.status, DatagramStatus::Ok);
  EXPECT_EQ(info.seq_no, 7);
  EXPECT_EQ(info.count, 3);
  EXPECT_EQ(info.classic_frames, 3);
  EXPECT_EQ(info.fd_frames, 0);

  can_frame f{};
  std::size_t at = next_classic_frame(d, kHeaderBytes, f);
  ASSERT_NE(at, 0U);
  EXPECT_EQ(f.can_id, 0x190U);
  EXPECT_EQ(f.len, 3);
  EXPECT_EQ(f.data[2], 0xA3);
  EXPECT_EQ(f.data[3], 0);
  at = next_classic_frame(d, at, f);
  ASSERT_NE(at, 0U);
  EXPECT_EQ(f.can_id, 0x1234567U | CAN_EFF_FLAG);
  EXPECT_EQ(f.data[7], 8);
  at = next_classic_frame(d, at, f);
  ASSERT_NE(at, 0U);
  EXPECT_EQ(f.can_id, 0x220U | CAN_RTR_FLAG);
  EXPECT_EQ(f.len, 4);
  EXPECT_EQ(f.data[0], 0);
  EXPECT_EQ(at, d.size());
  EXPECT_EQ(next_classic_frame(d, at, f), 0U);
}

TEST(CannelloniCodecTest, EncodedDatagramsParseBack) {
  std::array<std::uint8_t, kMaxSingleFrameBytes> out{};
  for (std::uint8_t dlc = 0; dlc <= 8; ++dlc) {
    const can_frame f = make_frame(0x7FF, dlc, {1, 2, 3, 4, 5, 6, 7, 8});
    const std::size_t n = encode_datagram(f, dlc, out);
    const std::span<const std::uint8_t> d(out.data(), n);
    ASSERT_EQ(check_datagram(d).status, DatagramStatus::Ok);
    can_frame back{};
    ASSERT_EQ(next_classic_frame(d, kHeaderBytes, back), n);
    EXPECT_EQ(back.can_id, f.can_id);
    ASSERT_EQ(back.len, dlc);
    for (unsigned i = 0; i < dlc; ++i) EXPECT_EQ(back.data[i], f.data[i]);
    for (unsigned i = dlc; i < 8; ++i) EXPECT_EQ(back.data[i], 0);
  }
}

TEST(CannelloniCodecTest, AcceptsEmptyDatagrams) {
  const DatagramInfo info = check_datagram(header(0));
  EXPECT_EQ(info.status, DatagramStatus::Ok);
  EXPECT_EQ(info.classic_frames, 0);
}

TEST(CannelloniCodecTest, RejectsShortHeaders) {
  const Bytes h = header(1);
  for (std::size_t n = 0; n < kHeaderBytes; ++n) {
    EXPECT_EQ(check_datagram(std::span(h.data(), n)).status, DatagramStatus::TooShort) << n;
  }
}

TEST(CannelloniCodecTest, RejectsWrongVersionAndOpCode) {
  Bytes d = header(1, 0, 1);
  add_record(d, 0x190, 0, {});
  EXPECT_EQ(check_datagram(d).status, DatagramStatus::BadVersion);
  d[0] = 3;
  EXPECT_EQ(check_datagram(d).status, DatagramStatus::BadVersion);
  d[0] = 2;
  d[1] = 1;  // ACK (TCP only)
  EXPECT_EQ(check_datagram(d).status, DatagramStatus::BadOpCode);
  d[1] = 2;  // NACK
  EXPECT_EQ(check_datagram(d).status, DatagramStatus::BadOpCode);
}

TEST(CannelloniCodecTest, RejectsCountAndLengthMismatches) {
  Bytes more = header(2);  // says 2, holds 1
  add_record(more, 0x190, 1, {5});
  EXPECT_EQ(check_datagram(more).status, DatagramStatus::CountMismatch);
  Bytes trailing = header(1);  // says 1, holds 1 and a stray byte
  add_record(trailing, 0x190, 1, {5});
  trailing.push_back(0);
  EXPECT_EQ(check_datagram(trailing).status, DatagramStatus::CountMismatch);
  Bytes zero_with_data = header(0);
  add_record(zero_with_data, 0x190, 1, {5});
  EXPECT_EQ(check_datagram(zero_with_data).status, DatagramStatus::CountMismatch);
}

TEST(CannelloniCodecTest, RejectsEveryTruncation) {
  const Bytes d = three_frames();
  for (std::size_t n = kHeaderBytes; n < d.size(); ++n) {
    const DatagramStatus s = check_datagram(std::span(d.data(), n)).status;
    EXPECT_TRUE(s == DatagramStatus::Truncated || s == DatagramStatus::CountMismatch) << n << " " << to_string(s);
  }
  // Cut inside a record header, and inside a data section.
  EXPECT_EQ(check_datagram(std::span(d.data(), kHeaderBytes + 3)).status, DatagramStatus::Truncated);
  EXPECT_EQ(check_datagram(std::span(d.data(), kHeaderBytes + 5 + 2)).status, DatagramStatus::Truncated);
  // Cut exactly between records: too few records for the count.
  EXPECT_EQ(check_datagram(std::span(d.data(), kHeaderBytes + 5 + 3)).status, DatagramStatus::CountMismatch);
}

TEST(CannelloniCodecTest, RejectsLengthsBeyondTheFormat) {
  Bytes classic = header(1);
  add_record(classic, 0x190, 9, {1, 2, 3, 4, 5, 6, 7, 8, 9});
  EXPECT_EQ(check_datagram(classic).status, DatagramStatus::BadLength);
  Bytes huge = header(1);
  add_record(huge, 0x190, 0x7F, {});
  EXPECT_EQ(check_datagram(huge).status, DatagramStatus::BadLength) << "corrupt, not merely truncated";
  Bytes fd = header(1);
  add_record(fd, 0x190, kFdFlag | 65, Bytes(65, 0), 0);
  EXPECT_EQ(check_datagram(fd).status, DatagramStatus::BadLength);
  Bytes rtr = header(1);
  add_record(rtr, 0x190 | CAN_RTR_FLAG, 9, {});
  EXPECT_EQ(check_datagram(rtr).status, DatagramStatus::BadLength);
}

TEST(CannelloniCodecTest, RejectsStandardIdsWithHighBits) {
  Bytes d = header(1);
  add_record(d, 0x990, 0, {});
  EXPECT_EQ(check_datagram(d).status, DatagramStatus::BadCanId);
  Bytes ext = header(1);
  add_record(ext, 0x990 | CAN_EFF_FLAG, 0, {});
  EXPECT_EQ(check_datagram(ext).status, DatagramStatus::Ok);
}

TEST(CannelloniCodecTest, SkipsAndCountsCanFdRecords) {
  Bytes d = header(3);
  add_record(d, 0x190, 1, {0x11});
  add_record(d, 0x191, kFdFlag | 12, Bytes(12, 0xFD), 0x01);  // FD record: flags byte, 12 bytes
  add_record(d, 0x192, 1, {0x22});
  const DatagramInfo info = check_datagram(d);
  ASSERT_EQ(info.status, DatagramStatus::Ok);
  EXPECT_EQ(info.classic_frames, 2);
  EXPECT_EQ(info.fd_frames, 1);
  can_frame f{};
  std::size_t at = next_classic_frame(d, kHeaderBytes, f);
  EXPECT_EQ(f.can_id, 0x190U);
  at = next_classic_frame(d, at, f);
  EXPECT_EQ(f.can_id, 0x192U);
  EXPECT_EQ(f.data[0], 0x22);
  EXPECT_EQ(next_classic_frame(d, at, f), 0U);
}

TEST(CannelloniCodecTest, RandomBytesNeverPassUnchecked) {
  const unsigned seed = 777;
  SCOPED_TRACE(testing::Message() << "seed " << seed);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<std::size_t> size(0, 64);
  int accepted = 0;
  for (int i = 0; i < 20000; ++i) {
    Bytes d(size(rng));
    for (auto& b : d) b = static_cast<std::uint8_t>(byte(rng));
    if (d.size() >= 2) {  // make the header plausible half of the time
      if (i % 2 == 0) {
        d[0] = 2;
        d[1] = 0;
        if (d.size() >= 5) {
          d[3] = 0;
          d[4] = static_cast<std::uint8_t>(i % 4);
        }
      }
    }
    const DatagramInfo info = check_datagram(d);
    if (info.status != DatagramStatus::Ok) continue;
    ++accepted;
    // Walk what was accepted: every record must lie inside the datagram.
    can_frame f{};
    std::size_t at = kHeaderBytes;
    unsigned frames = 0;
    while ((at = next_classic_frame(d, at, f)) != 0) {
      ASSERT_LE(at, d.size());
      ASSERT_LE(f.len, 8);
      ++frames;
    }
    EXPECT_EQ(frames, info.classic_frames);
  }
  EXPECT_GT(accepted, 0);
}

TEST(CannelloniCodecTest, ClassifiesSequenceNumbersAcrossTheWrap) {
  EXPECT_EQ(classify_sequence(254, 255).verdict, SeqVerdict::InOrder);
  EXPECT_EQ(classify_sequence(255, 0).verdict, SeqVerdict::InOrder);
  EXPECT_EQ(classify_sequence(0, 0).verdict, SeqVerdict::Duplicate);
  const SeqResult gap = classify_sequence(254, 1);  // 255 and 0 missing
  EXPECT_EQ(gap.verdict, SeqVerdict::Gap);
  EXPECT_EQ(gap.missing, 2);
  EXPECT_EQ(classify_sequence(1, 255).verdict, SeqVerdict::Late);
  EXPECT_EQ(classify_sequence(0, 128).verdict, SeqVerdict::Gap);
  EXPECT_EQ(classify_sequence(0, 128).missing, 127);
  EXPECT_EQ(classify_sequence(0, 129).verdict, SeqVerdict::Late);
}

TEST(CannelloniCodecTest, EveryStatusHasAName) {
  for (int i = 0; i <= static_cast<int>(DatagramStatus::BadCanId); ++i) {
    EXPECT_STRNE(to_string(static_cast<DatagramStatus>(i)), "Unknown") << i;
  }
}

TEST(CannelloniCodecTest, StepDoesNotAllocate) {
  const Bytes d = three_frames();
  std::array<std::uint8_t, kMaxSingleFrameBytes> out{};
  unsigned frames = 0;
  pdr::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) {
    if (check_datagram(d).status != DatagramStatus::Ok) break;
    can_frame f{};
    for (std::size_t at = kHeaderBytes; (at = next_classic_frame(d, at, f)) != 0;) ++frames;
    frames += encode_datagram(f, static_cast<std::uint8_t>(i), out) != 0 ? 1U : 0U;
  }
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_EQ(frames, 4000U);
}

}  // namespace
}  // namespace pdr::can::cannelloni

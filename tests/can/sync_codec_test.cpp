// sync_codec: the SYNC frame the daemon sends every cycle, and its strict recognition.
#include "can/sync_codec.hpp"

#include <gtest/gtest.h>

#include "can_test_util.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::can {
namespace {

using test::make_frame;

TEST(SyncCodecTest, DefaultSyncIsId080WithDlcZero) {
  can_frame f = make_frame(0x123, 8, {1, 2, 3, 4, 5, 6, 7, 8});
  ASSERT_EQ(make_sync(SyncLayout{}, f), CodecStatus::Ok);
  EXPECT_EQ(f.can_id, 0x080U);
  EXPECT_EQ(f.len, 0);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], 0);
  EXPECT_TRUE(is_sync(f, SyncLayout{}));
}

TEST(SyncCodecTest, RecognisesOnlyTheExactSync) {
  const SyncLayout s{};
  EXPECT_EQ(check_sync(make_frame(0x081, 0), s), CodecStatus::WrongId);
  EXPECT_EQ(check_sync(make_frame(0x080 | CAN_EFF_FLAG, 0), s), CodecStatus::WrongFormat);
  EXPECT_EQ(check_sync(make_frame(0x080 | CAN_RTR_FLAG, 0), s), CodecStatus::RemoteFrame);
  EXPECT_EQ(check_sync(make_frame(CAN_ERR_FLAG | 0x080, 0), s), CodecStatus::ErrorFrame);
  EXPECT_EQ(check_sync(make_frame(0x080, 1), s), CodecStatus::DlcInvalid);
  EXPECT_FALSE(is_sync(make_frame(0x080, 1), s));
  SyncLayout with_counter{};
  with_counter.dlc = 1;
  EXPECT_EQ(check_sync(make_frame(0x080, 0), with_counter), CodecStatus::DlcTooShort);
  EXPECT_EQ(check_sync(make_frame(0x080, 1), with_counter), CodecStatus::Ok);
}

TEST(SyncCodecTest, SupportsConfiguredExtendedIds) {
  const SyncLayout s{.id = 0x1F000080, .extended = true, .dlc = 0};
  can_frame f{};
  ASSERT_EQ(make_sync(s, f), CodecStatus::Ok);
  EXPECT_EQ(f.can_id, 0x1F000080U | CAN_EFF_FLAG);
  EXPECT_TRUE(is_sync(f, s));
  EXPECT_FALSE(is_sync(f, SyncLayout{}));
}

TEST(SyncCodecTest, RejectsInvalidLayouts) {
  can_frame f = make_frame(0x5, 0);
  EXPECT_EQ(make_sync(SyncLayout{.id = 0x800, .extended = false, .dlc = 0}, f), CodecStatus::InvalidSpec);
  EXPECT_EQ(make_sync(SyncLayout{.id = 0x80, .extended = false, .dlc = 9}, f), CodecStatus::InvalidSpec);
  EXPECT_EQ(f.can_id, 0x5U) << "untouched on failure";
  EXPECT_EQ(check_sync(f, SyncLayout{.id = 0x800, .extended = false, .dlc = 0}), CodecStatus::InvalidSpec);
}

TEST(SyncCodecTest, StepDoesNotAllocate) {
  can_frame f{};
  int n = 0;
  pdr::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) {
    if (make_sync(SyncLayout{}, f) == CodecStatus::Ok && is_sync(f, SyncLayout{})) ++n;
  }
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_EQ(n, 1000);
}

}  // namespace
}  // namespace pdr::can

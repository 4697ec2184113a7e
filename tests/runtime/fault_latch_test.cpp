#include "runtime/fault_latch.hpp"

#include <gtest/gtest.h>

#include "support/alloc_counter.hpp"

namespace pdr::runtime {
namespace {

TEST(FaultLatchTest, StartsClear) {
  FaultLatch latch;
  EXPECT_FALSE(latch.any());
  EXPECT_EQ(latch.bits(), 0u);
  EXPECT_FALSE(latch.is_raised(Fault::BusOff));
}

TEST(FaultLatchTest, RaiseLatchesAndReportsOnlyTheFirstEdge) {
  FaultLatch latch;
  EXPECT_TRUE(latch.raise(Fault::TxOverflow));
  EXPECT_FALSE(latch.raise(Fault::TxOverflow));
  EXPECT_TRUE(latch.is_raised(Fault::TxOverflow));
  EXPECT_FALSE(latch.is_raised(Fault::LinkDown));
  EXPECT_TRUE(latch.any());
  EXPECT_EQ(latch.bits(), fault_bit(Fault::TxOverflow));
}

TEST(FaultLatchTest, ClearIfClearsOnlyWhenConditionHolds) {
  FaultLatch latch;
  (void)latch.raise(Fault::EncoderStale);
  (void)latch.raise(Fault::Overrun);
  EXPECT_FALSE(latch.clear_if(Fault::EncoderStale, false));
  EXPECT_TRUE(latch.is_raised(Fault::EncoderStale));
  EXPECT_TRUE(latch.clear_if(Fault::EncoderStale, true));
  EXPECT_FALSE(latch.is_raised(Fault::EncoderStale));
  EXPECT_FALSE(latch.clear_if(Fault::EncoderStale, true));  // already clear
  EXPECT_TRUE(latch.any());                                  // Overrun stays latched
  EXPECT_TRUE(latch.clear_if(Fault::Overrun, true));
  EXPECT_FALSE(latch.any());
}

TEST(FaultLatchTest, EveryFaultHasItsOwnBitAndName) {
  std::uint32_t all = 0;
  for (std::size_t i = 0; i < kFaultCount; ++i) {
    const auto f = static_cast<Fault>(i);
    EXPECT_EQ(all & fault_bit(f), 0u);
    all |= fault_bit(f);
    EXPECT_NE(to_string(f), "Unknown");
  }
  FaultLatch latch;
  for (std::size_t i = 0; i < kFaultCount; ++i) {
    (void)latch.raise(static_cast<Fault>(i));
  }
  EXPECT_EQ(latch.bits(), all);
  EXPECT_EQ(to_string(Fault::BusOff), "BusOff");
}

TEST(FaultLatchTest, RaiseAndClearDoNotAllocate) {
  FaultLatch latch;
  pdr::test::AllocationCounter counter;
  for (int i = 0; i < 100; ++i) {
    (void)latch.raise(Fault::EncoderRejected);
    (void)latch.clear_if(Fault::EncoderRejected, i % 2 == 0);
  }
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_EQ(counter.deallocations(), 0u);
}

}  // namespace
}  // namespace pdr::runtime

// The allocation counter itself: it must see an allocation, or StepDoesNotAllocate proves nothing.
#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "support/alloc_counter.hpp"

TEST(AllocationCounterTest, CountsAVectorGrowing) {
  std::vector<double> v;
  pdr::test::AllocationCounter counter;
  v.push_back(1.0);
  EXPECT_GE(counter.allocations(), 1u);
}

TEST(AllocationCounterTest, CountsNothingForArithmetic) {
  volatile double x = 1.0;
  pdr::test::AllocationCounter counter;
  for (int i = 0; i < 100; ++i) x = x * 1.0001;
  EXPECT_EQ(counter.allocations(), 0u);
}

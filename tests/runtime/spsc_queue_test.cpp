#include "runtime/spsc_queue.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <thread>

#include "support/alloc_counter.hpp"

namespace pdr::runtime {
namespace {

/// Pops the front element into `out`; false if the queue was empty.
template <typename T>
bool pop_into(SpscQueue<T>& q, T& out) {
  if (const T* p = q.front()) {
    out = *p;
    q.pop();
    return true;
  }
  return false;
}

TEST(SpscQueueTest, PopsInFifoOrder) {
  SpscQueue<int> q(8);
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(q.try_push(i));
  }
  for (int i = 0; i < 5; ++i) {
    int v = -1;
    ASSERT_TRUE(pop_into(q, v));
    EXPECT_EQ(v, i);
  }
  EXPECT_EQ(q.front(), nullptr);
}

TEST(SpscQueueTest, ReportsFullAndEmpty) {
  SpscQueue<int> q(3);
  EXPECT_EQ(q.capacity(), 3u);
  EXPECT_TRUE(q.empty());
  EXPECT_EQ(q.front(), nullptr);
  EXPECT_TRUE(q.try_push(1));
  EXPECT_TRUE(q.try_push(2));
  EXPECT_TRUE(q.try_push(3));
  EXPECT_TRUE(q.full());
  EXPECT_FALSE(q.try_push(4));
  EXPECT_EQ(q.size(), 3u);
  q.pop();
  EXPECT_FALSE(q.full());
  EXPECT_TRUE(q.try_push(4));
  EXPECT_FALSE(q.try_push(5));
}

TEST(SpscQueueTest, WrapsAroundTheRing) {
  SpscQueue<std::uint32_t> q(4);
  std::uint32_t next_in = 0;
  std::uint32_t next_out = 0;
  // 3 in, 2 out per round walks the indices around the 5-slot ring many times.
  for (int round = 0; round < 50; ++round) {
    while (q.size() < 4 && q.try_push(next_in)) {
      ++next_in;
    }
    std::uint32_t v = 0;
    for (int k = 0; k < 3 && pop_into(q, v); ++k) {
      ASSERT_EQ(v, next_out);
      ++next_out;
    }
  }
  std::uint32_t v = 0;
  while (pop_into(q, v)) {
    ASSERT_EQ(v, next_out);
    ++next_out;
  }
  EXPECT_EQ(next_in, next_out);
  EXPECT_GT(next_in, 100u);
}

TEST(SpscQueueTest, RejectsZeroCapacity) { EXPECT_THROW(SpscQueue<int>(0), std::invalid_argument); }

TEST(SpscQueueTest, TwoThreadsDeliverEveryItemOnceInOrder) {
  constexpr std::uint64_t kItems = 1'000'000;
  SpscQueue<std::uint64_t> q(1024);
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kItems; ++i) {
      while (!q.try_push(i)) {
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t expected = 0;
  std::uint64_t mismatches = 0;
  while (expected < kItems) {
    if (const std::uint64_t* v = q.front()) {
      mismatches += (*v != expected) ? 1 : 0;
      q.pop();
      ++expected;
    } else {
      std::this_thread::yield();
    }
  }
  producer.join();
  EXPECT_EQ(mismatches, 0u);
  EXPECT_EQ(expected, kItems);
  EXPECT_EQ(q.front(), nullptr);
}

TEST(SpscQueueTest, TryPushDoesNotAllocate) {
  struct Record {
    std::uint64_t cycle;
    double values[6];
  };
  SpscQueue<Record> q(16);
  pdr::test::AllocationCounter counter;
  for (std::uint64_t i = 0; i < 64; ++i) {
    (void)q.try_push(Record{i, {}});
    if (q.front() != nullptr && i % 2 == 0) {
      q.pop();
    }
  }
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_EQ(counter.deallocations(), 0u);
}

}  // namespace
}  // namespace pdr::runtime

#include "runtime/param_mailbox.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <thread>

#include "support/alloc_counter.hpp"

namespace pdr::runtime {
namespace {

std::atomic<int> g_constructed{0};
std::atomic<int> g_destroyed{0};

/// A numbered parameter set that counts its constructions and destructions.
struct Counted {
  explicit Counted(int n) : id(n) { g_constructed.fetch_add(1, std::memory_order_relaxed); }
  ~Counted() { g_destroyed.fetch_add(1, std::memory_order_relaxed); }
  Counted(const Counted&) = delete;
  Counted& operator=(const Counted&) = delete;
  int id;
};

class ParamMailboxTest : public ::testing::Test {
 protected:
  void SetUp() override {
    g_constructed = 0;
    g_destroyed = 0;
  }
};

TEST_F(ParamMailboxTest, TakeReturnsNullWhenNothingPublished) {
  ParamMailbox<Counted> box;
  EXPECT_EQ(box.take(), nullptr);
  EXPECT_EQ(box.current(), nullptr);
}

TEST_F(ParamMailboxTest, LatestPublishedWins) {
  {
    ParamMailbox<Counted> box;
    box.publish(std::make_unique<Counted>(1));
    box.publish(std::make_unique<Counted>(2));  // frees 1, never taken
    EXPECT_EQ(g_destroyed.load(), 1);
    Counted* p = box.take();
    ASSERT_NE(p, nullptr);
    EXPECT_EQ(p->id, 2);
    EXPECT_EQ(box.take(), nullptr);  // nothing new
    EXPECT_EQ(box.current(), p);
    box.publish(std::make_unique<Counted>(3));
    Counted* q = box.take();
    ASSERT_NE(q, nullptr);
    EXPECT_EQ(q->id, 3);
    EXPECT_EQ(g_destroyed.load(), 1);  // 2 is retired, not yet freed
    EXPECT_EQ(box.collect(), 1u);
    EXPECT_EQ(g_destroyed.load(), 2);
  }
  EXPECT_EQ(g_constructed.load(), g_destroyed.load());
}

TEST_F(ParamMailboxTest, DestructorFreesPendingCurrentAndRetired) {
  {
    ParamMailbox<Counted> box(1);
    box.publish(std::make_unique<Counted>(1));
    ASSERT_NE(box.take(), nullptr);
    box.publish(std::make_unique<Counted>(2));
    ASSERT_NE(box.take(), nullptr);             // 1 retired: the one-slot queue is full
    EXPECT_EQ(box.take(), nullptr);             // nothing pending: not a deferral
    EXPECT_EQ(box.deferred_takes(), 0u);
    box.publish(std::make_unique<Counted>(3));  // collects 1, 3 pending
    EXPECT_EQ(g_destroyed.load(), 1);
  }
  EXPECT_EQ(g_constructed.load(), 3);
  EXPECT_EQ(g_destroyed.load(), 3);
}

TEST_F(ParamMailboxTest, TakeDoesNotAllocateOrFree) {
  ParamMailbox<Counted> box;
  for (int i = 0; i < 10; ++i) {
    box.publish(std::make_unique<Counted>(i));
    pdr::test::AllocationCounter counter;
    Counted* p = box.take();
    EXPECT_EQ(box.take(), nullptr);
    EXPECT_EQ(counter.allocations(), 0u);
    EXPECT_EQ(counter.deallocations(), 0u);
    ASSERT_NE(p, nullptr);
    EXPECT_EQ(p->id, i);
  }
}

TEST_F(ParamMailboxTest, TwoThreadsSeeMonotonicIdsWithoutLeaks) {
  constexpr int kObjects = 100'000;
  std::size_t rt_allocations = 0;
  std::size_t rt_frees = 0;
  int non_monotonic = 0;
  int seen = 0;
  {
    ParamMailbox<Counted> box;
    std::atomic<bool> done{false};
    std::thread rt([&] {
      pdr::test::AllocationCounter counter;
      int last = -1;
      while (last != kObjects - 1) {
        if (const Counted* p = box.take()) {
          non_monotonic += (p->id <= last) ? 1 : 0;
          last = p->id;
          ++seen;
        }
      }
      rt_allocations = counter.allocations();
      rt_frees = counter.deallocations();
      done = true;
    });
    for (int i = 0; i < kObjects; ++i) {
      box.publish(std::make_unique<Counted>(i));
    }
    while (!done) {
      box.collect();
      std::this_thread::yield();
    }
    rt.join();
  }
  EXPECT_EQ(non_monotonic, 0);
  EXPECT_GT(seen, 0);
  RecordProperty("objects_seen_by_rt", seen);
  EXPECT_EQ(rt_allocations, 0u);
  EXPECT_EQ(rt_frees, 0u);
  EXPECT_EQ(g_constructed.load(), kObjects);
  EXPECT_EQ(g_destroyed.load(), kObjects);
}

}  // namespace
}  // namespace pdr::runtime

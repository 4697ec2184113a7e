#include "runtime/latency_histogram.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <memory>

#include "support/alloc_counter.hpp"

namespace pdr::runtime {
namespace {

using namespace std::chrono_literals;

TEST(LatencyHistogramTest, EmptyHistogramReportsZero) {
  auto h = std::make_unique<LatencyHistogram>();
  EXPECT_EQ(h->count(), 0u);
  EXPECT_EQ(h->max(), 0ns);
  EXPECT_EQ(h->percentile(50.0), 0ns);
}

TEST(LatencyHistogramTest, PercentilesOfUniformInputsRoundUpToBinEdge) {
  auto h = std::make_unique<LatencyHistogram>();
  // 100 samples at k µs + 500 ns, k = 0..99: the p-th percentile is the upper edge of bin p-1.
  for (int k = 0; k < 100; ++k) {
    h->record(std::chrono::microseconds(k) + 500ns);
  }
  EXPECT_EQ(h->count(), 100u);
  EXPECT_EQ(h->percentile(1.0), 1us);
  EXPECT_EQ(h->percentile(50.0), 50us);
  EXPECT_EQ(h->percentile(90.0), 90us);
  EXPECT_EQ(h->percentile(99.0), 99us);
  EXPECT_EQ(h->percentile(100.0), 99500ns);  // capped at the exact max
  EXPECT_EQ(h->max(), 99500ns);
  EXPECT_EQ(h->percentile(0.0), 1us);        // rank 1: the smallest sample's bin
}

TEST(LatencyHistogramTest, SkewedInputsGiveTailPercentiles) {
  auto h = std::make_unique<LatencyHistogram>();
  for (int i = 0; i < 990; ++i) {
    h->record(20us);
  }
  for (int i = 0; i < 10; ++i) {
    h->record(750us);
  }
  EXPECT_EQ(h->percentile(50.0), 21us);
  EXPECT_EQ(h->percentile(99.0), 21us);
  EXPECT_EQ(h->percentile(99.9), 750us);
  EXPECT_EQ(h->max(), 750us);
}

TEST(LatencyHistogramTest, OverflowBinReportsExactMax) {
  auto h = std::make_unique<LatencyHistogram>();
  h->record(5us);
  h->record(25ms);
  EXPECT_EQ(h->overflow(), 1u);
  EXPECT_EQ(h->percentile(100.0), 25ms);
  EXPECT_EQ(h->percentile(50.0), 6us);  // 5 µs lies in [5, 6) µs
  EXPECT_EQ(h->max(), 25ms);
}

TEST(LatencyHistogramTest, NegativeSamplesCountInFirstBin) {
  auto h = std::make_unique<LatencyHistogram>();
  h->record(-3us);
  h->record(2500ns);
  EXPECT_EQ(h->count(), 2u);
  EXPECT_EQ(h->percentile(50.0), 1us);  // the first bin's upper edge
  EXPECT_EQ(h->max(), 2500ns);
}

TEST(LatencyHistogramTest, ResetClearsState) {
  auto h = std::make_unique<LatencyHistogram>();
  h->record(7us);
  h->reset();
  EXPECT_EQ(h->count(), 0u);
  EXPECT_EQ(h->max(), 0ns);
  EXPECT_EQ(h->percentile(99.0), 0ns);
}

TEST(LatencyHistogramTest, RecordDoesNotAllocate) {
  auto h = std::make_unique<LatencyHistogram>();
  pdr::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) {
    h->record(std::chrono::microseconds(i * 13));
  }
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_EQ(counter.deallocations(), 0u);
}

}  // namespace
}  // namespace pdr::runtime

#pragma once
/// @file
/// Fixed-bin latency histogram for cycle wake-up latency and jitter: 1 µs bins from
/// 0 to 10 ms plus one overflow bin, in a std::array, so recording never allocates.
///
/// Threads: one owner. The RT thread records; percentiles are computed off the RT thread on a
/// copy (or after the loop stopped). The object is ~80 KB: keep it a member, not on the RT stack.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace pdr::runtime {

/// Histogram of durations with kBinWidth resolution up to kRange, plus an overflow bin.
class LatencyHistogram {
 public:
  /// Width of one bin.
  static constexpr std::chrono::nanoseconds kBinWidth{1'000};
  /// Upper end of the binned range; larger values go to the overflow bin.
  static constexpr std::chrono::nanoseconds kRange{10'000'000};
  /// Number of regular bins (the overflow bin comes after them).
  static constexpr std::size_t kBins = static_cast<std::size_t>(kRange / kBinWidth);

  /// Adds one sample. Negative values (early wake-ups) count in the first bin.
  /// RT-safe: wait-free.
  void record(std::chrono::nanoseconds d) noexcept {
    const std::int64_t ns = std::max<std::int64_t>(d.count(), 0);
    const auto bin = static_cast<std::size_t>(ns / kBinWidth.count());
    ++counts_[std::min(bin, kBins)];
    ++count_;
    max_ = count_ == 1 ? d : std::max(max_, d);
  }

  /// Samples recorded since construction or reset(). RT-safe: wait-free.
  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }

  /// The largest sample recorded, exact (0 if empty). RT-safe: wait-free.
  [[nodiscard]] std::chrono::nanoseconds max() const noexcept { return max_; }

  /// Samples beyond kRange. RT-safe: wait-free.
  [[nodiscard]] std::uint64_t overflow() const noexcept { return counts_[kBins]; }

  /// The p-th percentile (p in [0, 100], clamped), rounded up to its bin's upper edge: at least
  /// p % of the samples are <= the result, and it never exceeds max(). Returns max() if that rank lies in the overflow bin,
  /// and 0 when empty. Non-RT (scans every bin).
  [[nodiscard]] std::chrono::nanoseconds percentile(double p) const noexcept {
    if (count_ == 0) {
      return std::chrono::nanoseconds::zero();
    }
    const double q = std::clamp(p, 0.0, 100.0) / 100.0;
    const auto rank = std::max<std::uint64_t>(
        1, static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_))));
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < kBins; ++i) {
      seen += counts_[i];
      if (seen >= rank) {
        // Every sample is <= max_, so the bound never needs to exceed it.
        return std::min(kBinWidth * static_cast<std::int64_t>(i + 1), max_);
      }
    }
    return max_;
  }

  /// Forgets every sample. RT-safe: wait-free (bounded: clears the array).
  void reset() noexcept {
    counts_.fill(0);
    count_ = 0;
    max_ = std::chrono::nanoseconds::zero();
  }

 private:
  std::array<std::uint64_t, kBins + 1> counts_{};
  std::uint64_t count_{0};
  std::chrono::nanoseconds max_{0};
};

}  // namespace pdr::runtime

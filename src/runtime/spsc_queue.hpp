#pragma once
/// @file
/// Bounded wait-free single-producer/single-consumer ring buffer (after rigtorp/SPSCQueue).
///
/// Protocol: exactly one producer thread calls try_push(); exactly one consumer thread calls
/// front()/pop(). The capacity is fixed at construction (the only allocation); there is
/// deliberately no blocking push: a full queue is reported, never waited on.
/// One slot is kept empty to tell "full" from "empty", so capacity + 1 slots are allocated.

#include <atomic>
#include <cstddef>
#include <memory>
#include <new>
#include <stdexcept>
#include <type_traits>

#include "common/assert.hpp"

namespace pdr::runtime {

/// Cache-line size used to separate the producer's and the consumer's indices. A constant instead
/// of std::hardware_destructive_interference_size, whose value GCC warns is not ABI-stable.
inline constexpr std::size_t kCacheLineBytes = 64;

/// Bounded wait-free SPSC FIFO of trivially copyable T.
template <typename T>
class SpscQueue {
  static_assert(std::is_trivially_copyable_v<T>, "SpscQueue payloads must be trivially copyable");
  static_assert(std::atomic<std::size_t>::is_always_lock_free, "index atomics must be lock-free");

 public:
  /// Allocates capacity + 1 slots. Non-RT.
  /// @throws std::invalid_argument if capacity is 0.
  explicit SpscQueue(std::size_t capacity)
      : slots_(checked_slots(capacity)), buffer_(std::make_unique<T[]>(slots_)) {}

  SpscQueue(const SpscQueue&) = delete;
  SpscQueue& operator=(const SpscQueue&) = delete;

  /// Copies v into the queue; returns false (and leaves the queue unchanged) if it is full.
  /// Producer only. RT-safe: wait-free.
  [[nodiscard]] bool try_push(const T& v) noexcept {
    const std::size_t write = write_idx_.load(std::memory_order_relaxed);
    const std::size_t next = increment(write);
    if (next == read_idx_cache_) {
      read_idx_cache_ = read_idx_.load(std::memory_order_acquire);
      if (next == read_idx_cache_) {
        return false;
      }
    }
    buffer_[write] = v;
    write_idx_.store(next, std::memory_order_release);
    return true;
  }

  /// The oldest element, or nullptr if the queue is empty. The pointer stays valid until pop().
  /// Consumer only. RT-safe: wait-free.
  [[nodiscard]] T* front() noexcept {
    const std::size_t read = read_idx_.load(std::memory_order_relaxed);
    if (read == write_idx_cache_) {
      write_idx_cache_ = write_idx_.load(std::memory_order_acquire);
      if (read == write_idx_cache_) {
        return nullptr;
      }
    }
    return &buffer_[read];
  }

  /// Removes the oldest element. Precondition: front() != nullptr. Consumer only.
  /// RT-safe: wait-free.
  void pop() noexcept {
    const std::size_t read = read_idx_.load(std::memory_order_relaxed);
    PDR_ASSERT(read != write_idx_.load(std::memory_order_acquire));  // front() != nullptr
    read_idx_.store(increment(read), std::memory_order_release);
  }

  /// True if the producer cannot push right now. Exact when called by the producer (only the
  /// producer fills the queue). RT-safe: wait-free.
  [[nodiscard]] bool full() const noexcept {
    const std::size_t next = increment(write_idx_.load(std::memory_order_relaxed));
    return next == read_idx_.load(std::memory_order_acquire);
  }

  /// Number of elements; approximate while the other side runs. RT-safe: wait-free.
  [[nodiscard]] std::size_t size() const noexcept {
    const std::size_t write = write_idx_.load(std::memory_order_acquire);
    const std::size_t read = read_idx_.load(std::memory_order_acquire);
    return write >= read ? write - read : slots_ - read + write;
  }

  /// True if there is nothing to pop; approximate while the producer runs. RT-safe: wait-free.
  [[nodiscard]] bool empty() const noexcept { return size() == 0; }

  /// The fixed capacity given at construction. RT-safe: wait-free.
  [[nodiscard]] std::size_t capacity() const noexcept { return slots_ - 1; }

 private:
  static std::size_t checked_slots(std::size_t capacity) {
    if (capacity == 0) {
      throw std::invalid_argument("SpscQueue: capacity must be > 0");
    }
    return capacity + 1;
  }

  std::size_t increment(std::size_t i) const noexcept { return i + 1 == slots_ ? 0 : i + 1; }

  const std::size_t slots_;
  const std::unique_ptr<T[]> buffer_;
  // Producer-owned line: the write index and the producer's cached copy of the read index.
  alignas(kCacheLineBytes) std::atomic<std::size_t> write_idx_{0};
  std::size_t read_idx_cache_{0};
  // Consumer-owned line: the read index and the consumer's cached copy of the write index.
  alignas(kCacheLineBytes) std::atomic<std::size_t> read_idx_{0};
  std::size_t write_idx_cache_{0};
  // alignas makes sizeof(SpscQueue) a multiple of the line, so the next object is off this line.
};

}  // namespace pdr::runtime

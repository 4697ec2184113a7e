#pragma once
/// @file
/// Lock-free mailbox that hands a complete parameter set from one non-RT thread to the RT thread
/// (after hogliux/farbot's NonRealtimeMutatable): the RT side never allocates and never frees.
///
/// Ownership protocol (three places an object can be, each with exactly one owner):
///  1. **pending** (`pending_`, atomic pointer): the newest published object, not yet seen by the RT
///     side. publish() swaps the new object in; if the swap returns an older object the RT side
///     never took, publish() frees it at once (the RT side can no longer reach it).
///  2. **current** (`current_`, RT-owned plain pointer): the object returned by the last take()
///     that returned non-null. The RT side may read it until its next take() returns non-null.
///  3. **retired** (`retired_`, an SpscQueue of pointers, RT produces, non-RT consumes): objects
///     the RT side has stopped using. take() pushes the old current there; collect() pops and
///     frees them. The release push / acquire pop orders the RT side's last read of an object
///     before its delete.
/// take() first checks that the retire queue has room (exact: only the RT side fills it); if it
/// is full, take() leaves the new object pending and returns nullptr, so the RT side never has to
/// free or wait. publish() calls collect() first, so the queue drains on every publish.
///
/// Threads: publish() and collect() from one non-RT thread; take() and current() from one RT
/// thread. Construction and destruction with both sides quiescent.

#include <atomic>
#include <cstddef>
#include <memory>

#include "runtime/spsc_queue.hpp"

namespace pdr::runtime {

/// Single-writer (non-RT) / single-reader (RT) mailbox of heap-allocated T.
template <typename T>
class ParamMailbox {
  static_assert(std::atomic<T*>::is_always_lock_free, "pointer atomics must be lock-free");

 public:
  /// Default number of retired objects that may wait for collect().
  static constexpr std::size_t kDefaultRetireCapacity = 4;

  /// Allocates the retire queue. Non-RT.
  /// @throws std::invalid_argument if retire_capacity is 0.
  explicit ParamMailbox(std::size_t retire_capacity = kDefaultRetireCapacity)
      : retired_(retire_capacity) {}

  ParamMailbox(const ParamMailbox&) = delete;
  ParamMailbox& operator=(const ParamMailbox&) = delete;

  /// Frees every object still owned by the mailbox (pending, current and retired). Non-RT;
  /// requires that neither side is running.
  ~ParamMailbox() {
    collect();
    delete pending_.exchange(nullptr, std::memory_order_acquire);
    delete current_;
  }

  /// Makes `params` the newest object for the RT side; frees an earlier published object the RT
  /// side never took, and frees retired objects (collect()). A null `params` is ignored. Non-RT.
  void publish(std::unique_ptr<T> params) {
    collect();
    if (!params) {
      return;
    }
    // acq_rel: release publishes the constructed object; acquire pairs with the RT side's
    // exchange so an object we get back was never handed out.
    delete pending_.exchange(params.release(), std::memory_order_acq_rel);
  }

  /// Frees the objects the RT side has retired; returns how many. Non-RT.
  std::size_t collect() noexcept {
    std::size_t freed = 0;
    while (T* const* p = retired_.front()) {
      delete *p;
      retired_.pop();
      ++freed;
    }
    return freed;
  }

  /// At a cycle boundary: returns the newest published object and makes it current (retiring the
  /// previous current one), or nullptr if nothing new was published or the retire queue is full
  /// (then the object stays pending for a later take()). A returned pointer is valid until the
  /// next take() that returns non-null. RT-safe: wait-free (one atomic exchange and one push).
  [[nodiscard]] T* take() noexcept {
    if (current_ != nullptr && retired_.full()) {
      if (pending_.load(std::memory_order_relaxed) != nullptr) {
        ++deferred_;
      }
      return nullptr;
    }
    T* const fresh = pending_.exchange(nullptr, std::memory_order_acq_rel);
    if (fresh == nullptr) {
      return nullptr;
    }
    if (current_ != nullptr) {
      // Cannot fail: full() was false and only this thread pushes.
      [[maybe_unused]] const bool pushed = retired_.try_push(current_);
    }
    current_ = fresh;
    return fresh;
  }

  /// The object returned by the last non-null take(), or nullptr. RT side only.
  /// RT-safe: wait-free.
  [[nodiscard]] T* current() const noexcept { return current_; }

  /// How many take() calls left a pending object waiting because the retire queue was full
  /// (collect() not called often enough).
  /// RT side only. RT-safe: wait-free.
  [[nodiscard]] std::size_t deferred_takes() const noexcept { return deferred_; }

 private:
  std::atomic<T*> pending_{nullptr};
  SpscQueue<T*> retired_;
  T* current_{nullptr};
  std::size_t deferred_{0};
};

}  // namespace pdr::runtime

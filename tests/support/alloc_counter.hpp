#pragma once
/// @file
/// Test-only allocation counter (after drake's LimitMalloc): global operator new/delete are
/// replaced in the test binaries, and an AllocationCounter counts what the current thread
/// allocates while it lives. Non-RT (test support).

#include <cstddef>

namespace pdr::test {

/// Allocations (operator new calls) made by this thread since the program started.
std::size_t thread_allocations() noexcept;
/// Deallocations (operator delete calls) made by this thread since the program started.
std::size_t thread_deallocations() noexcept;

/// Counts allocations and frees of the current thread during its lifetime; also forbids Eigen's
/// internal heap use (EIGEN_RUNTIME_NO_MALLOC) while it lives.
class AllocationCounter {
 public:
  AllocationCounter() noexcept;
  ~AllocationCounter();
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  /// operator new calls so far.
  std::size_t allocations() const noexcept { return thread_allocations() - start_new_; }
  /// operator delete calls so far.
  std::size_t deallocations() const noexcept { return thread_deallocations() - start_delete_; }

 private:
  std::size_t start_new_;
  std::size_t start_delete_;
};

}  // namespace pdr::test

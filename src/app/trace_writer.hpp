#pragma once
/// @file
/// TraceWriter: `pdrd --trace FILE`, every N-th cycle record as one CSV row (the columns pdr-report
/// reads: t_s, r, y, u, spool_percent, e, y_3, u_2, tau_s, faults, flags, wake_latency_us,
/// exec_us). Buffered (1 MiB), written by the supervisor, never by the RT thread. Non-RT.

#include <cstdint>
#include <cstdio>
#include <string>

#include "runtime/telemetry.hpp"

namespace pdr::app {

class TraceWriter {
 public:
  /// Opens `path` and writes the header. @throws std::system_error naming the file.
  TraceWriter(const std::string& path, std::uint64_t every);
  ~TraceWriter();
  TraceWriter(const TraceWriter&) = delete;
  TraceWriter& operator=(const TraceWriter&) = delete;

  /// One row when the record's cycle is a multiple of `every`.
  void write(const runtime::CycleRecord& r);
  /// Flushes and closes (also done by the destructor).
  void close();

 private:
  std::FILE* file_ = nullptr;
  std::uint64_t every_ = 1;
};

}  // namespace pdr::app

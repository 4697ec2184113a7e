#pragma once
/// @file
/// CsvSampleWriter: pdr-plant's `--csv FILE`, one row per plant step through a large stdio buffer,
/// so the realtime loop formats a row (about a microsecond) and only every few thousand rows hands a
/// block to the page cache. Columns:
///
///   t_s,u_applied,spool_percent,d,y_true_rad_s,y_reported_rad_s,position_counts,fail_safe

#include <cstdio>
#include <string>

#include "plant_emulator/plant_emulator.hpp"

namespace pdr::plant_emulator {

/// The CSV header line (without the newline).
inline constexpr const char* kCsvHeader =
    "t_s,u_applied,spool_percent,d,y_true_rad_s,y_reported_rad_s,position_counts,fail_safe";

class CsvSampleWriter final : public SampleSink {
 public:
  /// stdio buffer size: 1 MiB, about 15 s of rows at 1 kHz.
  static constexpr std::size_t kBufferBytes = std::size_t{1} << 20;

  /// Opens (truncates) `path` and writes the header. Non-RT.
  /// @throws std::system_error(errno, ..., "open PATH") when the file cannot be opened.
  explicit CsvSampleWriter(const std::string& path);
  /// Closes the file (errors are reported by close(), not here). Non-RT.
  ~CsvSampleWriter() override;
  CsvSampleWriter(const CsvSampleWriter&) = delete;
  CsvSampleWriter& operator=(const CsvSampleWriter&) = delete;

  /// Formats one row into the stdio buffer. A write error is remembered and reported by close().
  /// No allocation; blocks only when the 1 MiB buffer is handed to the kernel.
  void record(const PlantSample& sample) noexcept override;
  /// Rows written.
  std::size_t rows() const noexcept { return rows_; }
  /// Flushes and closes. Non-RT.
  /// @throws std::system_error when a write, the flush or the close failed.
  void close();

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  char* buffer_ = nullptr;
  std::size_t rows_ = 0;
  int error_ = 0;
};

}  // namespace pdr::plant_emulator

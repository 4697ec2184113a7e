#pragma once
/// @file
/// CsvSampleWriter: pdr-plant's `--csv FILE`, one row per plant step. The plant's loop only formats
/// a row into a block of memory (about a microsecond); full blocks are written to the file by a
/// writer thread of its own, at SCHED_OTHER, so the loop never waits for the file system (a 1 MiB
/// write stalled a lockstep plant for tens of ms in an emulated guest). Columns:
///
///   t_s,u_applied,spool_percent,d,y_true_rad_s,y_reported_rad_s,position_counts,fail_safe

#include <condition_variable>
#include <cstddef>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "plant_emulator/plant_emulator.hpp"

namespace pdr::plant_emulator {

/// The CSV header line (without the newline).
inline constexpr const char* kCsvHeader =
    "t_s,u_applied,spool_percent,d,y_true_rad_s,y_reported_rad_s,position_counts,fail_safe";

class CsvSampleWriter final : public SampleSink {
 public:
  /// One block: about 3 000 rows (3 s at 1 kHz).
  static constexpr std::size_t kBlockBytes = std::size_t{256} << 10;
  /// Blocks in the pool: the writer thread may fall this many blocks behind before record() waits.
  static constexpr std::size_t kBlocks = 4;

  /// Opens (truncates) `path`, allocates the blocks, puts the header into the first one and starts
  /// the writer thread. Non-RT.
  /// @throws std::system_error(errno, ..., "open PATH") when the file cannot be opened.
  explicit CsvSampleWriter(const std::string& path);
  /// Writes what is queued and closes the file (errors are reported by close(), not here). Non-RT.
  ~CsvSampleWriter() override;
  CsvSampleWriter(const CsvSampleWriter&) = delete;
  CsvSampleWriter& operator=(const CsvSampleWriter&) = delete;

  /// Formats one row into the current block; a full block goes to the writer thread. No allocation
  /// and no file I/O; it waits only when all kBlocks blocks are queued for writing (counted in
  /// stalls()). A write error is remembered and reported by close().
  void record(const PlantSample& sample) noexcept override;
  /// Rows recorded.
  std::size_t rows() const noexcept { return rows_; }
  /// Times record() had to wait for the writer thread.
  std::size_t stalls() const noexcept { return stalls_; }
  /// Writes the rest, stops the writer thread and closes. Non-RT.
  /// @throws std::system_error when a write or the close failed.
  void close();

 private:
  struct Block {
    std::vector<char> bytes;
    std::size_t used = 0;
  };
  void hand_over() noexcept;  // the current block to the writer; takes a free one (may wait)
  void writer_loop() noexcept;
  void finish() noexcept;     // hands over the last block and joins the writer

  std::string path_;
  int fd_ = -1;
  std::vector<Block> blocks_;
  std::size_t current_ = 0;   // the block record() fills (owned by the recording thread)
  std::size_t rows_ = 0;
  std::size_t stalls_ = 0;

  std::mutex mutex_;          // guards the queues, stop_ and error_
  std::condition_variable cv_;
  std::vector<std::size_t> full_;  // blocks to write, in order (capacity kBlocks)
  std::vector<std::size_t> free_;  // blocks to fill (capacity kBlocks)
  bool stop_ = false;
  int error_ = 0;
  std::thread writer_;
};

}  // namespace pdr::plant_emulator

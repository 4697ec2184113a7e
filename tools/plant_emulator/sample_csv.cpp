#include "plant_emulator/sample_csv.hpp"

#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <system_error>

namespace pdr::plant_emulator {

namespace {

// A row is at most 8 numbers of at most 24 characters plus separators.
constexpr std::size_t kMaxRowBytes = 256;

int write_all(int fd, const char* p, std::size_t n) noexcept {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return 0;
}

}  // namespace

CsvSampleWriter::CsvSampleWriter(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "open " + path);
  blocks_.resize(kBlocks);
  for (Block& b : blocks_) b.bytes.resize(kBlockBytes);
  full_.reserve(kBlocks);
  free_.reserve(kBlocks);
  for (std::size_t i = 1; i < kBlocks; ++i) free_.push_back(i);
  current_ = 0;
  const int n = std::snprintf(blocks_[0].bytes.data(), kBlockBytes, "%s\n", kCsvHeader);
  blocks_[0].used = static_cast<std::size_t>(std::max(n, 0));
  writer_ = std::thread([this] { writer_loop(); });
}

CsvSampleWriter::~CsvSampleWriter() {
  finish();
  if (fd_ >= 0) ::close(fd_);
}

void CsvSampleWriter::record(const PlantSample& s) noexcept {
  if (fd_ < 0) return;
  Block* b = &blocks_[current_];
  if (kBlockBytes - b->used < kMaxRowBytes) {
    hand_over();
    b = &blocks_[current_];
  }
  // %.9g keeps the 1e-4 rad/s quanta; %.12g keeps t_s exact to the microsecond for 1e5 s.
  const int n = std::snprintf(b->bytes.data() + b->used, kBlockBytes - b->used, "%.12g,%.9g,%.9g,%.9g,%.9g,%.9g,%lld,%d\n",
                              s.t_s, s.u_applied, s.spool_percent, s.d, s.y_true_rad_s, s.y_reported_rad_s,
                              static_cast<long long>(s.position_counts), s.fail_safe ? 1 : 0);
  if (n > 0) b->used += std::min(static_cast<std::size_t>(n), kBlockBytes - b->used - 1);
  ++rows_;
}

void CsvSampleWriter::hand_over() noexcept {
  std::unique_lock lock(mutex_);
  full_.push_back(current_);
  if (free_.empty()) {
    ++stalls_;
    cv_.notify_all();
    cv_.wait(lock, [this] { return !free_.empty(); });
  }
  current_ = free_.back();
  free_.pop_back();
  blocks_[current_].used = 0;
  lock.unlock();
  cv_.notify_all();
}

void CsvSampleWriter::writer_loop() noexcept {
  // The thread inherits the plant's policy (pdr-plant may run SCHED_FIFO): file I/O must never
  // compete with the loop, so this thread goes back to SCHED_OTHER.
  const sched_param normal{};
  (void)::pthread_setschedparam(::pthread_self(), SCHED_OTHER, &normal);
  std::unique_lock lock(mutex_);
  for (;;) {
    cv_.wait(lock, [this] { return stop_ || !full_.empty(); });
    if (full_.empty()) return;  // stop_ and nothing left
    const std::size_t i = full_.front();
    full_.erase(full_.begin());
    const bool failed = error_ != 0;
    lock.unlock();
    const int err = failed ? 0 : write_all(fd_, blocks_[i].bytes.data(), blocks_[i].used);
    lock.lock();
    if (err != 0 && error_ == 0) error_ = err;
    free_.push_back(i);
    cv_.notify_all();
  }
}

void CsvSampleWriter::finish() noexcept {
  if (!writer_.joinable()) return;
  {
    std::lock_guard lock(mutex_);
    if (blocks_[current_].used > 0) full_.push_back(current_);
    stop_ = true;
  }
  cv_.notify_all();
  writer_.join();
}

void CsvSampleWriter::close() {
  if (fd_ < 0) return;
  finish();
  int err = error_;
  if (::close(fd_) != 0 && err == 0) err = errno;
  fd_ = -1;
  if (err != 0) throw std::system_error(err, std::generic_category(), "write " + path_);
}

}  // namespace pdr::plant_emulator

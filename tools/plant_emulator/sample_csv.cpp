#include "plant_emulator/sample_csv.hpp"

#include <cerrno>
#include <cstdlib>
#include <system_error>

namespace pdr::plant_emulator {

CsvSampleWriter::CsvSampleWriter(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "w");
  if (!file_) throw std::system_error(errno, std::generic_category(), "open " + path);
  buffer_ = static_cast<char*>(std::malloc(kBufferBytes));
  if (buffer_) std::setvbuf(file_, buffer_, _IOFBF, kBufferBytes);
  if (std::fprintf(file_, "%s\n", kCsvHeader) < 0) error_ = errno;
}

CsvSampleWriter::~CsvSampleWriter() {
  if (file_) std::fclose(file_);
  std::free(buffer_);
}

void CsvSampleWriter::record(const PlantSample& s) noexcept {
  if (!file_) return;
  // %.9g keeps the 1e-4 rad/s quanta; %.12g keeps t_s exact to the microsecond for 1e5 s.
  if (std::fprintf(file_, "%.12g,%.9g,%.9g,%.9g,%.9g,%.9g,%lld,%d\n", s.t_s, s.u_applied, s.spool_percent, s.d,
                   s.y_true_rad_s, s.y_reported_rad_s, static_cast<long long>(s.position_counts),
                   s.fail_safe ? 1 : 0) < 0 &&
      error_ == 0)
    error_ = errno != 0 ? errno : EIO;
  ++rows_;
}

void CsvSampleWriter::close() {
  if (!file_) return;
  if (std::fflush(file_) != 0 && error_ == 0) error_ = errno;
  if (std::fclose(file_) != 0 && error_ == 0) error_ = errno;
  file_ = nullptr;
  if (error_ != 0) throw std::system_error(error_, std::generic_category(), "write " + path_);
}

}  // namespace pdr::plant_emulator

#include "app/trace_writer.hpp"

#include <cerrno>
#include <system_error>

namespace pdr::app {

TraceWriter::TraceWriter(const std::string& path, std::uint64_t every) : every_(every < 1 ? 1 : every) {
  file_ = std::fopen(path.c_str(), "w");
  if (!file_) throw std::system_error(errno, std::generic_category(), "open trace " + path);
  std::setvbuf(file_, nullptr, _IOFBF, 1 << 20);
  std::fprintf(file_, "t_s,r,y,u,spool_percent,e,y_3,u_2,tau_s,faults,flags,wake_latency_us,exec_us\n");
}

TraceWriter::~TraceWriter() { close(); }

void TraceWriter::write(const runtime::CycleRecord& r) {
  if (!file_ || r.cycle % every_ != 0) return;
  std::fprintf(file_, "%.6f,%.6g,%.6g,%.6g,%.4f,%.6g,%.6g,%.6g,%.6g,%u,%u,%.1f,%.1f\n", r.t_s, r.r, r.y, r.u,
               r.spool_percent, r.e, r.y_3, r.u_2, r.tau_s, r.faults, r.flags, r.wake_latency_ns / 1000.0,
               r.exec_ns / 1000.0);
}

void TraceWriter::close() {
  if (file_) std::fclose(file_);
  file_ = nullptr;
}

}  // namespace pdr::app

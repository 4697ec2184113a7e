// libFuzzer harness: the CSV imports of recorded runs — pdr-identify's record reader (read_record +
// analysis::on_grid: header, columns, numbers, the sampling grid) and pdr-report's trace import
// (import_trace, against example (c)'s scenario). Each returns its result or throws its own error
// (RecordError, TraceError) naming the row; anything else escaping is a finding. The input goes
// through a memfd, as the readers take a path.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "config/scenario_loader.hpp"
#include "offline_sim/identify.hpp"
#include "offline_sim/trace_import.hpp"

namespace {

const pdr::config::Scenario& scenario() {
  static const pdr::config::Scenario s = pdr::config::load_scenario(PDR_SOURCE_DIR "/config/scenarios/c_manipulator.yaml");
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const int fd = memfd_create("fuzz_record", MFD_CLOEXEC);
  if (fd < 0) return 0;
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = write(fd, data + done, size - done);
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  const std::string path = "/proc/self/fd/" + std::to_string(fd);
  try {
    (void)pdr::sim::read_record(path, pdr::sim::RecordColumns{});
  } catch (const pdr::sim::RecordError&) {
  }
  try {
    (void)pdr::sim::import_trace(path, pdr::control::ControllerKind::Proposed, scenario());
  } catch (const pdr::sim::TraceError&) {
  }
  close(fd);
  return 0;
}

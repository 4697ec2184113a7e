// `pdrctl record` against pdrd's own transport and trace writer: the same CycleRecords published by a
// real app::ControlServer (on a thread of this test, as the supervisor runs it) and written by
// app::TraceWriter (pdrd --trace, every cycle) must give the same file, byte for byte — header,
// number formats, rounding, -0, denormals, huge values, NaN, the int32 latency extremes. The one
// thing the JSON protocol cannot carry is ±inf (pdrd sends null, as for NaN): shown at the end.
#include <gtest/gtest.h>
#include <poll.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "app/control_server.hpp"
#include "app/trace_writer.hpp"
#include "pdrctl/fake_pdrd.hpp"
#include "pdrctl/format.hpp"
#include "runtime/fault_latch.hpp"
#include "runtime/telemetry.hpp"
#include "support/child_process.hpp"

namespace pdr::ctl {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Cycles at 1 kHz whose values cover what the formats must agree on.
std::vector<runtime::CycleRecord> cycles(std::size_t n) {
  const double odd[] = {0.0,     -0.0,   1.0,     -1.0,       0.1,         1.0 / 3.0, 2.0 / 3.0, 123456.789,
                        1e-7,    -5e-5,  1e300,   -1e-300,    4.9e-324,    0.00050000001, 99.99995, 12.34565,
                        1e15,    -1e21,  0.5,     2.5,        std::nan("")};
  const std::size_t k = std::size(odd);
  std::vector<runtime::CycleRecord> out(n);
  std::uint64_t s = 0x2545F4914F6CDD1DULL;
  const auto next = [&s] {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
  };
  for (std::size_t i = 0; i < n; ++i) {
    runtime::CycleRecord& r = out[i];
    r.cycle = i;
    r.t_s = static_cast<double>(i + 1) * 0.001;
    r.r = odd[i % k];
    r.y = odd[(i + 3) % k] * 1.5;
    r.u = odd[(i + 5) % k] - 0.25;
    r.spool_percent = odd[(i + 7) % k] * 100.0;
    r.e = static_cast<double>(next() % 2000001) * 1e-6 - 1.0;
    r.y_3 = odd[(i + 11) % k];
    r.u_2 = std::ldexp(static_cast<double>(next() % 1000), -static_cast<int>(i % 60));
    r.tau_s = i % 4 == 0 ? 0.0 : 3.4658 + static_cast<double>(i) * 1e-5;
    r.faults = static_cast<std::uint32_t>(next() & 0x7ff);
    r.flags = static_cast<std::uint32_t>(next() & 0x3f);
    r.wake_latency_ns = i % 10 == 0 ? std::numeric_limits<std::int32_t>::min()
                        : i % 10 == 1 ? std::numeric_limits<std::int32_t>::max()
                                      : static_cast<std::int32_t>(next() % 200001) - 100000;
    r.exec_ns = static_cast<std::int32_t>(next() % 1000000);
  }
  return out;
}

/// A real ControlServer at `path` on its own thread; once a client subscribes it publishes `recs`.
class ServerThread {
 public:
  ServerThread(std::string path, std::vector<runtime::CycleRecord> recs) : recs_(std::move(recs)) {
    thread_ = std::thread([this, path] {
      app::ControlServer::Params p;
      p.path = path;
      p.max_subscribe_hz = 1000.0;
      app::ControlServer server(p, [](const app::ControlRequest&) { return json::object(); });
      ready_ = true;
      bool published = false;
      while (!stop_) {
        server.service(Clock::now());
        if (!published && server.subscribers() > 0) {
          for (const runtime::CycleRecord& r : recs_) server.publish(r);
          published = true;
        }
        std::vector<pollfd> fds;
        server.add_poll_fds(fds);
        ::poll(fds.data(), fds.size(), 10);
      }
    });
    const auto deadline = Clock::now() + 30s;
    while (!ready_ && Clock::now() < deadline) std::this_thread::sleep_for(1ms);
  }
  ~ServerThread() {
    stop_ = true;
    thread_.join();
  }
  ServerThread(const ServerThread&) = delete;
  ServerThread& operator=(const ServerThread&) = delete;

 private:
  std::vector<runtime::CycleRecord> recs_;
  std::atomic<bool> ready_{false}, stop_{false};
  std::thread thread_;
};

int record(const std::string& sock, const std::string& out, const char* duration, std::string& err) {
  pdr::test::ChildProcess p(
      {PDRCTL_EXE, "--socket", sock, "record", out, "--rate-hz", "1000", "--duration-s", duration});
  const auto st = p.wait(30s);
  err = p.err() + p.out();
  return st.value_or(-1);
}

TEST(PdrctlTraceCompat, RecordOfTheControlSocketIsTheTraceOfTheSameCycles) {
  test::TempDir dir{"pdrctl_trace_compat_test"};
  const std::string sock = (dir.path() / "pdrd.sock").string();
  const std::string trace = (dir.path() / "trace.csv").string();
  const std::string recorded = (dir.path() / "recorded.csv").string();
  const std::vector<runtime::CycleRecord> recs = cycles(260);
  // --duration-s 0.2495 from t_s = 0.001 keeps t_s < 0.2505: the first 250 cycles.
  {
    app::TraceWriter tw(trace, 1);
    for (std::size_t i = 0; i < 250; ++i) tw.write(recs[i]);
  }
  {
    ServerThread server(sock, recs);
    std::string err;
    ASSERT_EQ(record(sock, recorded, "0.2495", err), 0) << err;
    EXPECT_NE(err.find("250 rows written"), std::string::npos) << err;
  }
  const std::string want = read_file(trace), got = read_file(recorded);
  ASSERT_FALSE(want.empty());
  EXPECT_EQ(got, want);
  if (got != want) {  // the first line that differs
    std::istringstream a(want), b(got);
    std::string la, lb;
    for (int line = 1; std::getline(a, la) && std::getline(b, lb); ++line)
      if (la != lb) {
        ADD_FAILURE() << "line " << line << ": trace '" << la << "', record '" << lb << "'";
        break;
      }
  }
}

TEST(PdrctlTraceCompat, InfinityCannotCrossTheProtocolAndIsWrittenAsNan) {
  test::TempDir dir{"pdrctl_trace_compat_test"};
  const std::string sock = (dir.path() / "pdrd.sock").string();
  const std::string trace = (dir.path() / "trace.csv").string();
  const std::string recorded = (dir.path() / "recorded.csv").string();
  std::vector<runtime::CycleRecord> recs = cycles(3);
  recs[0].y = std::numeric_limits<double>::infinity();
  {
    app::TraceWriter tw(trace, 1);
    tw.write(recs[0]);
  }
  {
    ServerThread server(sock, recs);
    std::string err;
    ASSERT_EQ(record(sock, recorded, "0.0015", err), 0) << err;
  }
  std::istringstream a(read_file(trace)), b(read_file(recorded));
  std::string ta, tb;
  std::getline(a, ta);
  std::getline(b, tb);
  ASSERT_TRUE(std::getline(a, ta) && std::getline(b, tb));
  EXPECT_NE(ta.find(",inf,"), std::string::npos) << ta;
  EXPECT_EQ(tb, ta.replace(ta.find(",inf,"), 5, ",nan,")) << "pdrd's record line has null for inf";
}

// pdrctl cannot include src/runtime: its copy of the fault names must follow runtime::Fault.
TEST(TraceCompatTest, PdrctlsFaultNamesAreRuntimesInBitOrder) {
  ASSERT_EQ(kFaultNames.size(), runtime::kFaultCount);
  for (std::size_t i = 0; i < runtime::kFaultCount; ++i)
    EXPECT_EQ(kFaultNames[i], runtime::to_string(static_cast<runtime::Fault>(i))) << "bit " << i;
}

}  // namespace
}  // namespace pdr::ctl

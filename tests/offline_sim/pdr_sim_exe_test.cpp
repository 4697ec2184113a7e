// pdr-sim as a process: --check (exit 0 for the shipped scenarios, 2 with one line naming the key for a
// bad one, 2 for a design the configured controller refuses) and the memory bound of --csv.
#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <vector>

#include "support/child_process.hpp"

namespace {

using namespace std::chrono_literals;
const std::string kSim = PDR_SIM_EXE;
const std::string kSource = PDR_SOURCE_DIR;

struct SimRun {
  int status;
  std::string out, err;
};

SimRun run(const std::vector<std::string>& args) {
  std::vector<std::string> argv{kSim};
  for (const std::string& a : args) argv.push_back(a);
  pdr::test::ChildProcess p(argv);
  const int status = p.wait(120s).value_or(-1);
  return {status, p.out(), p.err()};
}

std::size_t lines(const std::string& s) {
  std::size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST(PdrSimExeTest, CheckBuildsTheControllersWithoutSimulating) {
  for (const char* sc : {"c_manipulator", "c_auto", "b_casting"}) {
    const SimRun r = run({kSource + "/config/scenarios/" + sc + ".yaml", "--check", "--controller", "all"});
    EXPECT_EQ(r.status, 0) << sc << ": " << r.out << r.err;
    EXPECT_EQ(lines(r.out), 5u) << r.out;  // one per controller kind
    EXPECT_NE(r.out.find("proposed: valid (max |H| = "), std::string::npos) << r.out;
    EXPECT_EQ(r.err, "");
  }
  const SimRun bad = run({kSource + "/config/scenarios/c_manipulator.yaml", "--check", "--set", "controller.lambda=-1"});
  EXPECT_EQ(bad.status, 2);
  EXPECT_EQ(lines(bad.err), 1u) << bad.err;
  EXPECT_NE(bad.err.find("controller.lambda = -1: out of range"), std::string::npos) << bad.err;
  // The configured kind refuses its design: as a run would, exit 2 naming the section and the --set.
  const SimRun smith = run({kSource + "/config/scenarios/a_numerical.yaml", "--check", "--set", "controller.kind=smith"});
  EXPECT_EQ(smith.status, 2);
  EXPECT_NE(smith.err.find("a_numerical.yaml:23, after --set controller.kind=smith: controller = smith: design refused: "
                           "not internally stable"),
            std::string::npos)
      << smith.err;
}

// --csv keeps the whole trace in memory: a scenario of 1e9 samples asked for 113 GiB (std::bad_alloc
// and exit 1, or the OOM killer). Refused before the run, naming duration_s.
TEST(PdrSimExeTest, CsvOfMoreSamplesThanMemoryHoldsIsRefusedBeforeTheRun) {
  const SimRun r = run({kSource + "/config/scenarios/c_manipulator.yaml", "--csv", "/dev/null", "--set", "duration_s=1000000"});
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_EQ(lines(r.err), 1u) << r.err;
  EXPECT_NE(r.err.find("duration_s * sample_rate_hz = 1000000000 samples"), std::string::npos) << r.err;
  EXPECT_EQ(r.out, "");
}

}  // namespace

// run_bounded() is what the bad-config tests rely on to turn a hang, a crash or an exception into a
// named failure of one case: each of those must be reported, and the cases after it still run.
#include "support/bounded_cases.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace pdr::test {
namespace {

volatile double g_sink = 0.0;

std::string check(std::size_t i) {
  switch (i) {
    case 1: return "a wrong result";
    case 2: throw std::runtime_error("a surprise");
    case 3:
      for (;;) g_sink = g_sink + 1.0;  // spins until the CPU budget ends the child
    case 4: std::abort();
    default: return "";
  }
}

bool has(const std::string& failure, const std::string& part) { return failure.find(part) != std::string::npos; }

TEST(BoundedCasesTest, ReportsAFailingAThrowingASpinningAndAnAbortingCaseAndRunsTheRest) {
  const BoundedRun run = run_bounded(6, check, 0.5, 0, [](std::size_t i) { return "case number " + std::to_string(i); });
  EXPECT_EQ(run.cases, 6u);
  ASSERT_EQ(run.failures.size(), 4u);
  EXPECT_TRUE(has(run.failures[0], "a wrong result")) << run.failures[0];
  EXPECT_TRUE(has(run.failures[1], "a surprise")) << run.failures[1];
  EXPECT_TRUE(has(run.failures[2], "case number 3") && has(run.failures[2], "CPU budget")) << run.failures[2];
  EXPECT_TRUE(has(run.failures[3], "case number 4") && has(run.failures[3], "signal 6")) << run.failures[3];
  // The spin and the abort each ended a child: the cases after them ran in new ones.
  EXPECT_EQ(run.children, 3u);
  // The spin was stopped by its budget (the failure says SIGPROF ended it, above), not by anything
  // after it: the children used no more than a few times the 0.5 s budget. (No lower bound: the
  // children's CPU time as getrusage reports it was 0.37 s on a loaded host, tick accounting.)
  EXPECT_LT(run.cpu_s, 5.0);
  for (const std::string& f : run.failures) std::printf("[bounded cases] %s\n", f.c_str());
}

TEST(BoundedCasesTest, AllPassingCasesRunInOneChild) {
  const BoundedRun run = run_bounded(50, [](std::size_t) { return std::string(); }, 1.0);
  EXPECT_EQ(run.cases, 50u);
  EXPECT_TRUE(run.failures.empty());
  EXPECT_EQ(run.children, 1u);
}

}  // namespace
}  // namespace pdr::test

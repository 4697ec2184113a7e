// Reports: JSON escaping and shape, CSV header and rows.
#include "offline_sim/report.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "config/scenario_loader.hpp"

namespace {

using pdr::sim::RunResult;

const std::string kScenario =
    "duration_s: 0.01\n"
    "plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}\n"
    "reference: {value: 0.8}\n"
    "controller: {lambda: 0.5, tau_s: 3.5136}\n";

TEST(ReportTest, JsonStringEscapesQuotesBackslashesAndControls) {
  EXPECT_EQ(pdr::sim::json_string("a\"b\\c\nd\te\x01"), "\"a\\\"b\\\\c\\nd\\te\\u0001\"");
  EXPECT_EQ(pdr::sim::json_string("Åström"), "\"Åström\"");
}

TEST(ReportTest, JsonListHasOneObjectPerRunAndNullsForRefused) {
  const auto sc = pdr::config::parse_scenario(kScenario, "r.yaml");
  RunResult ok;
  ok.controller = "proposed";
  ok.metrics.ise = 1.5;
  ok.tau_s = 3.5136;
  RunResult refused;
  refused.controller = "smith";
  refused.refused = true;
  refused.refusal = "not internally stable: \"x\"";
  const std::string json = pdr::sim::to_json(sc, {ok, refused}, true);
  EXPECT_EQ(json.front(), '[');
  EXPECT_NE(json.find("\"controller\": \"proposed\""), std::string::npos);
  EXPECT_NE(json.find("\"ise\": 1.5,"), std::string::npos);
  EXPECT_NE(json.find("\"refused\": true"), std::string::npos);
  EXPECT_NE(json.find("\"refusal\": \"not internally stable: \\\"x\\\"\""), std::string::npos);
  EXPECT_NE(json.find("\"ise\": null"), std::string::npos);
  const std::string single = pdr::sim::to_json(sc, {ok}, false);
  EXPECT_EQ(single.front(), '{');
}

TEST(ReportTest, CsvHasHeaderAndOneRowPerTracePoint) {
  const auto sc = pdr::config::parse_scenario(kScenario, "r.yaml");
  pdr::sim::RunOptions o;
  o.trace = true;
  o.certificate = false;
  const RunResult a = pdr::sim::simulate(sc, pdr::control::ControllerKind::Proposed, o);
  const RunResult b = pdr::sim::simulate(sc, pdr::control::ControllerKind::Astrom, o);
  char name[] = "/tmp/pdr-report-test-XXXXXX";
  const int fd = mkstemp(name);
  ASSERT_GE(fd, 0);
  close(fd);
  pdr::sim::write_csv(name, {a});
  std::ifstream in(name);
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("t_s,r,y,u,d,e,u2,", 0), 0u) << header;
  std::size_t rows = 0;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, 10u);
  pdr::sim::write_csv(name, {a, b});
  std::ifstream in2(name);
  std::getline(in2, header);
  EXPECT_EQ(header.rfind("controller,t_s,", 0), 0u) << header;
  std::getline(in2, line);
  EXPECT_EQ(line.rfind("proposed,0,", 0), 0u) << line;
  std::remove(name);
}

}  // namespace

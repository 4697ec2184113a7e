// pdrctl's output functions (tools/pdrctl/format.hpp), in-process: the ASCII plot against positions
// worked out by hand, the Prometheus exposition against the text format's rules (a small parser
// here), the CSV row against pdrd --trace's printf formats written out, the status summary, and the
// reading of record objects.
#include "pdrctl/format.hpp"

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "pdrctl/fake_pdrd.hpp"

namespace pdr::ctl {
namespace {

using nlohmann::json;

// ---- the plot -------------------------------------------------------------------------------------

/// The cells of `lines` (plot area only: right of the label column and its '|') holding `mark`, as
/// (row, column) pairs.
std::set<std::pair<int, int>> marks(const std::vector<std::string>& lines, char mark, int plot_rows) {
  std::set<std::pair<int, int>> out;
  for (int row = 0; row < plot_rows; ++row) {
    const std::string& l = lines[static_cast<std::size_t>(row)];
    for (std::size_t i = kPlotLabelWidth + 1; i < l.size(); ++i)
      if (l[i] == mark) out.emplace(row, static_cast<int>(i) - kPlotLabelWidth - 1);
  }
  return out;
}

TEST(PdrctlPlot, ARampIsTheDiagonalAndAStepItsTwoLevels) {
  // 11 plot columns for t in [0, 10]: column = t. 11 plot rows for values in [0, 10]: row = 10 - v.
  PlotOptions o;
  o.t0 = 0.0;
  o.t1 = 10.0;
  o.width = kPlotLabelWidth + 1 + 11;
  o.height = 11 + 2;
  o.y_min = 0.0;
  o.y_max = 10.0;
  PlotSeries ramp{'o', {}}, step{'.', {}};
  for (int t = 0; t <= 10; ++t) ramp.points.emplace_back(t, t);
  for (int t = 0; t <= 10; ++t) step.points.emplace_back(t, t < 5 ? 2.0 : 8.0);
  const std::vector<std::string> lines = plot({step, ramp}, o);
  ASSERT_EQ(lines.size(), 13u);
  for (const std::string& l : lines) EXPECT_EQ(l.size(), static_cast<std::size_t>(o.width)) << "'" << l << "'";

  std::set<std::pair<int, int>> want_ramp;
  for (int t = 0; t <= 10; ++t) want_ramp.emplace(10 - t, t);
  EXPECT_EQ(marks(lines, 'o', 11), want_ramp);
  // The step: row 10 - 2 = 8 for t < 5, row 10 - 8 = 2 from t = 5; the ramp, drawn later, covers it
  // where they meet: (8, 2) and (2, 8).
  std::set<std::pair<int, int>> want_step;
  for (int t = 0; t <= 10; ++t)
    if (t != 2 && t != 8) want_step.emplace(t < 5 ? 8 : 2, t);
  EXPECT_EQ(marks(lines, '.', 11), want_step);

  // The frame: labels at the top, middle and bottom rows, '|' after them, the axis, the time labels.
  EXPECT_EQ(lines[0].substr(0, kPlotLabelWidth + 1), "       10|");
  EXPECT_EQ(lines[5].substr(0, kPlotLabelWidth + 1), "        5|");
  EXPECT_EQ(lines[10].substr(0, kPlotLabelWidth + 1), "        0|");
  EXPECT_EQ(lines[3].substr(0, kPlotLabelWidth + 1), "         |");
  EXPECT_EQ(lines[11], std::string(kPlotLabelWidth, ' ') + "+" + std::string(11, '-'));
  EXPECT_EQ(lines[12], std::string(kPlotLabelWidth + 1, ' ') + "0        10");
}

TEST(PdrctlPlot, RoundsToTheNearestCellAndClampsOutOfRangeValues) {
  // 21 plot columns over t in [100, 102]: 0.1 s per column; 5 rows over [-1, 1]: 0.5 per row.
  PlotOptions o;
  o.t0 = 100.0;
  o.t1 = 102.0;
  o.width = kPlotLabelWidth + 1 + 21;
  o.height = 5 + 2;
  o.y_min = -1.0;
  o.y_max = 1.0;
  o.t0_label = "-2 s";
  o.t1_label = "now";
  PlotSeries s{'#', {{100.04, 0.2} /* col 0.4 -> 0, row 1.6 -> 2 */,
                     {100.96, -0.3} /* col 9.6 -> 10, row 2.6 -> 3 */,
                     {101.5, 7.0} /* clamped to 1: row 0, col 15 */,
                     {102.0, -9.0} /* clamped to -1: row 4, col 20 */,
                     {99.9, 0.0} /* before t0: not drawn */,
                     {101.0, std::numeric_limits<double>::quiet_NaN()} /* not drawn */}};
  const std::vector<std::string> lines = plot({s}, o);
  const std::set<std::pair<int, int>> want{{2, 0}, {3, 10}, {0, 15}, {4, 20}};
  EXPECT_EQ(marks(lines, '#', 5), want);
  EXPECT_EQ(lines[6], std::string(kPlotLabelWidth + 1, ' ') + "-2 s" + std::string(21 - 4 - 3, ' ') + "now");
}

TEST(PdrctlPlot, DefaultRangeIsTheDataAndAFlatLineSitsInTheMiddle) {
  PlotOptions o;
  o.t0 = 0.0;
  o.t1 = 4.0;
  o.width = kPlotLabelWidth + 1 + 5;
  o.height = 9 + 2;
  PlotSeries range{'x', {{0.0, -3.0}, {4.0, 5.0}}};  // the minimum at the bottom row, the maximum at the top
  auto lines = plot({range}, o);
  EXPECT_EQ(marks(lines, 'x', 9), (std::set<std::pair<int, int>>{{8, 0}, {0, 4}}));
  EXPECT_EQ(lines[0].substr(0, kPlotLabelWidth), "        5");
  EXPECT_EQ(lines[8].substr(0, kPlotLabelWidth), "       -3");
  EXPECT_EQ(lines[4].substr(0, kPlotLabelWidth), "        1");  // (5 + -3) / 2 at the middle row

  PlotSeries flat{'x', {{0.0, 2.5}, {2.0, 2.5}, {4.0, 2.5}}};
  lines = plot({flat}, o);
  EXPECT_EQ(marks(lines, 'x', 9), (std::set<std::pair<int, int>>{{4, 0}, {4, 2}, {4, 4}}));
}

TEST(PdrctlPlot, TooSmallIsBlankAndNoDataIsAnEmptyFrame) {
  PlotOptions o;
  o.width = kPlotLabelWidth + 2;
  o.height = 10;
  auto lines = plot({PlotSeries{'x', {{0.5, 1.0}}}}, o);
  ASSERT_EQ(lines.size(), 10u);
  for (const auto& l : lines) EXPECT_EQ(l, std::string(static_cast<std::size_t>(o.width), ' '));
  o.width = 40;
  o.height = 3;
  lines = plot({PlotSeries{'x', {{0.5, 1.0}}}}, o);
  ASSERT_EQ(lines.size(), 3u);
  for (const auto& l : lines) EXPECT_EQ(l, std::string(40, ' '));
  o.height = 6;
  lines = plot({}, o);
  ASSERT_EQ(lines.size(), 6u);
  EXPECT_EQ(lines[0], std::string(kPlotLabelWidth, ' ') + "|" + std::string(40 - kPlotLabelWidth - 1, ' '));
  EXPECT_EQ(lines[4], std::string(kPlotLabelWidth, ' ') + "+" + std::string(40 - kPlotLabelWidth - 1, '-'));
}

// ---- the CSV row ----------------------------------------------------------------------------------

TEST(PdrctlCsv, HeaderAndRowAreThoseOfPdrdTrace) {
  EXPECT_EQ(kCsvHeader, "t_s,r,y,u,spool_percent,e,y_3,u_2,tau_s,faults,flags,wake_latency_us,exec_us\n");
  Record r;
  r.t_s = 12.004;
  r.r = 1.5;
  r.y = 1.49873456;
  r.u = -0.25;
  r.spool_percent = 12.345678;
  r.e = 0.0012654321;
  r.y_3 = -0.0;
  r.u_2 = 1e-7;
  r.tau_s = 3.4658;
  r.faults = 5;
  r.flags = 17;
  r.wake_latency_us = 12.375;
  r.exec_us = 3.0;
  // %.6f, %.6g ×3, %.4f, %.6g ×4, %u ×2, %.1f ×2 — worked out by hand.
  EXPECT_EQ(csv_row(r), "12.004000,1.5,1.49873,-0.25,12.3457,0.00126543,-0,1e-07,3.4658,5,17,12.4,3.0\n");
  r.r = std::numeric_limits<double>::quiet_NaN();
  r.tau_s = 0.0;
  EXPECT_EQ(csv_row(r), "12.004000,nan,1.49873,-0.25,12.3457,0.00126543,-0,1e-07,0,5,17,12.4,3.0\n");
  r.t_s = 1e300;  // longer than any fixed buffer in %.6f
  const std::string long_row = csv_row(r);
  EXPECT_EQ(long_row.size(), 301 + 7 + std::string(",nan,1.49873,-0.25,12.3457,0.00126543,-0,1e-07,0,5,17,12.4,3.0\n").size());
  EXPECT_EQ(long_row.back(), '\n');
}

TEST(PdrctlCsv, ParseRecordReadsTheRecordObjectAndRefusesWhatItCannotWrite) {
  const json rec = json::parse(R"({"t_s":0.004,"r":1,"y":null,"u":-2.5,"spool_percent":-15.25,"e":0,"y_3":0,
      "u_2":0,"tau_s":0,"faults":4294967295,"flags":48,"wake_latency_us":1.5,"exec_us":2})");
  const Record r = parse_record(rec);
  EXPECT_EQ(r.t_s, 0.004);
  EXPECT_EQ(r.r, 1.0);
  EXPECT_TRUE(std::isnan(r.y)) << "null (pdrd's NaN/inf) reads as NaN";
  EXPECT_EQ(r.spool_percent, -15.25);
  EXPECT_EQ(r.faults, 4294967295u);
  EXPECT_EQ(r.flags, 48u);
  EXPECT_EQ(r.exec_us, 2.0);
  for (const char* key : {"t_s", "faults", "exec_us"}) {
    json missing = rec;
    missing.erase(key);
    try {
      parse_record(missing);
      ADD_FAILURE() << key << " missing was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
  json bad = rec;
  bad["faults"] = 4294967296ULL;
  EXPECT_THROW(parse_record(bad), std::invalid_argument);
  bad["faults"] = -1;
  EXPECT_THROW(parse_record(bad), std::invalid_argument);
  bad = rec;
  bad["u"] = "2";
  EXPECT_THROW(parse_record(bad), std::invalid_argument);
  EXPECT_THROW(parse_record(json::array()), std::invalid_argument);
}

TEST(PdrctlFaults, NamesInTheBitOrderOfRuntimeFault) {
  EXPECT_EQ(fault_names(0), "none");
  EXPECT_EQ(fault_names(1u << 0), "EncoderStale");
  EXPECT_EQ(fault_names((1u << 6) | (1u << 10)), "Overrun,SetpointRejected");
  EXPECT_EQ(fault_names(1u << 8), "InternalError");
  EXPECT_EQ(fault_names(1u << 13), "ValveFault");
  EXPECT_EQ(fault_names(1u << 20), "bit20");
}

// ---- Prometheus text ------------------------------------------------------------------------------

struct Sample {
  std::string name;
  std::map<std::string, std::string> labels;
  double value = 0.0;
};

bool name_start(char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_' || c == ':'; }
bool name_char(char c) { return name_start(c) || (c >= '0' && c <= '9'); }

/// The metric (or, with colons = false, label) name at `at`, advancing `at`; "" if none.
std::string take_name(const std::string& s, std::size_t& at, bool colons = true) {
  const std::size_t from = at;
  if (at < s.size() && name_start(s[at]) && (colons || s[at] != ':')) {
    ++at;
    while (at < s.size() && name_char(s[at]) && (colons || s[at] != ':')) ++at;
  }
  return s.substr(from, at - from);
}

/// Parses `text` by the rules of the Prometheus text format 0.0.4 and fails the test for each line
/// that breaks one: a sample is `name{label="value",...} value` (label values with \\, \" and \n
/// escapes), every sample's name was declared by a `# TYPE name gauge|counter|...` line before it, a
/// family's samples are contiguous, no family is declared twice, no series (name and labels)
/// appears twice, every line ends in '\n'. (A hand-written parser: GCC 12's <regex> does not compile
/// warning-free in the sanitizer trees.)
std::vector<Sample> parse_exposition(const std::string& text) {
  std::vector<Sample> out;
  EXPECT_FALSE(text.empty());
  EXPECT_EQ(text.back(), '\n');
  const std::set<std::string> types = {"counter", "gauge", "histogram", "summary", "untyped"};
  std::set<std::string> declared, closed, series;
  std::string current;
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.rfind("# TYPE ", 0) == 0 || line.rfind("# HELP ", 0) == 0) {
      std::size_t at = 7;
      const std::string name = take_name(line, at);
      const bool type = line[2] == 'T';
      if (name.empty() || at >= line.size() || line[at] != ' ') {
        ADD_FAILURE() << lineno << ": bad # TYPE/HELP line: " << line;
        continue;
      }
      if (!type) continue;
      EXPECT_EQ(types.count(line.substr(at + 1)), 1u) << lineno << ": bad type: " << line;
      EXPECT_TRUE(declared.insert(name).second) << lineno << ": family declared twice: " << name;
      if (!current.empty()) closed.insert(current);
      current = name;
      continue;
    }
    if (line.rfind('#', 0) == 0) continue;  // a comment
    Sample smp;
    std::size_t at = 0;
    smp.name = take_name(line, at);
    if (smp.name.empty()) {
      ADD_FAILURE() << lineno << ": not a sample line: '" << line << "'";
      continue;
    }
    std::string labels_text;
    bool ok = true;
    if (at < line.size() && line[at] == '{') {
      const std::size_t open = at++;
      while (ok && at < line.size() && line[at] != '}') {
        const std::string label = take_name(line, at, false);
        if (label.empty() || line.compare(at, 2, "=\"") != 0) {
          ok = false;
          break;
        }
        at += 2;
        std::string value;
        while (at < line.size() && line[at] != '"') {
          if (line[at] == '\\') {
            if (at + 1 >= line.size() || (line[at + 1] != '\\' && line[at + 1] != '"' && line[at + 1] != 'n')) {
              ok = false;
              break;
            }
            value += line[at + 1] == 'n' ? '\n' : line[at + 1];
            at += 2;
          } else {
            value += line[at++];
          }
        }
        if (!ok || at >= line.size()) {
          ok = false;
          break;
        }
        ++at;  // the closing quote
        EXPECT_TRUE(smp.labels.emplace(label, value).second) << lineno << ": label twice: " << label;
        if (at < line.size() && line[at] == ',') ++at;
        else if (at < line.size() && line[at] != '}') ok = false;
      }
      if (!ok || at >= line.size()) {
        ADD_FAILURE() << lineno << ": bad labels: '" << line << "'";
        continue;
      }
      labels_text = line.substr(open, at + 1 - open);
      ++at;  // '}'
    }
    if (at >= line.size() || line[at] != ' ') {
      ADD_FAILURE() << lineno << ": no ' value' after the name: '" << line << "'";
      continue;
    }
    const std::string v = line.substr(at + 1);
    if (v == "NaN") smp.value = std::numeric_limits<double>::quiet_NaN();
    else if (v == "+Inf") smp.value = std::numeric_limits<double>::infinity();
    else if (v == "-Inf") smp.value = -std::numeric_limits<double>::infinity();
    else {
      char* end = nullptr;
      smp.value = std::strtod(v.c_str(), &end);
      EXPECT_TRUE(!v.empty() && end == v.c_str() + v.size() && v.find_first_of(" \t") == std::string::npos)
          << lineno << ": bad value '" << v << "'";
    }
    EXPECT_TRUE(declared.count(smp.name) == 1) << lineno << ": no # TYPE before " << smp.name;
    EXPECT_EQ(smp.name, current) << lineno << ": sample of " << smp.name << " outside its family's block";
    EXPECT_EQ(closed.count(smp.name), 0u) << lineno << ": family " << smp.name << " continued after another";
    EXPECT_TRUE(series.insert(smp.name + labels_text).second) << lineno << ": series twice: " << smp.name << labels_text;
    out.push_back(std::move(smp));
  }
  return out;
}

TEST(PdrctlMetrics, TheParserOfThisTestRefusesWhatTheFormatForbids) {
  // The checker itself: each of these must fail it (counted with a scoped trace of failures).
  const char* bad[] = {
      "pdr_x 1\n",                                              // no # TYPE
      "# TYPE pdr_x gauge\npdr_x{a=\"1\"\n",                      // unterminated labels
      "# TYPE pdr_x gauge\npdr_x{a=1} 1\n",                      // unquoted label value
      "# TYPE pdr_x gauge\npdr_x one\n",                         // not a number
      "# TYPE pdr_x gauge\n# TYPE pdr_y gauge\npdr_x 1\npdr_y 1\n",  // pdr_x outside its block
      "# TYPE pdr_x gauge\npdr_x 1\npdr_x 2\n",                  // the same series twice
      "# TYPE pdr_x gauge\n# TYPE pdr_x gauge\npdr_x 1\n",       // declared twice
      "# TYPE pdr_x gauges\npdr_x 1\n",                          // no such type
      "# TYPE pdr_x gauge\npdr_x{a=\"\\q\"} 1\n",                 // bad escape
      "# TYPE pdr_x gauge\npdr_x 1",                             // no final newline
  };
  for (const char* text : bad) {
    ::testing::TestPartResultArray failures;
    {
      ::testing::ScopedFakeTestPartResultReporter reporter(
          ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &failures);
      parse_exposition(text);
    }
    EXPECT_GT(failures.size(), 0) << "accepted: " << text;
  }
  ::testing::TestPartResultArray failures;
  {
    ::testing::ScopedFakeTestPartResultReporter reporter(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &failures);
    const auto s = parse_exposition("# HELP pdr_x x\n# TYPE pdr_x gauge\npdr_x{a=\"q\\\"\\\\\\n\",b=\"\"} -1.5e-3\n"
                                    "# TYPE pdr_y_total counter\npdr_y_total NaN\n");
    ASSERT_EQ(s.size(), 2u);
    EXPECT_EQ(s[0].labels.at("a"), "q\"\\\n");
    EXPECT_EQ(s[0].value, -1.5e-3);
  }
  EXPECT_EQ(failures.size(), 0) << "a valid text refused";
}

std::optional<double> find(const std::vector<Sample>& samples, const std::string& name,
                           const std::map<std::string, std::string>& labels = {}) {
  for (const Sample& s : samples)
    if (s.name == name && s.labels == labels) return s.value;
  return std::nullopt;
}

TEST(PdrctlMetrics, StatusIsValidPrometheusTextWithTheDaemonsValues) {
  const json st = test::sample_status();
  const std::string text = metrics_text(st);
  const std::vector<Sample> s = parse_exposition(text);
  ASSERT_FALSE(s.empty()) << text;
  EXPECT_EQ(find(s, "pdr_r"), 1.5);
  EXPECT_EQ(find(s, "pdr_y"), 1.49873);
  EXPECT_EQ(find(s, "pdr_u"), 2.3456);
  EXPECT_EQ(find(s, "pdr_spool_percent"), 12.345);
  EXPECT_EQ(find(s, "pdr_tau_seconds"), 3.4658);
  EXPECT_EQ(find(s, "pdr_state", {{"state", "controlling"}}), 1.0);
  EXPECT_EQ(find(s, "pdr_state", {{"state", "safe"}}), 0.0);
  EXPECT_EQ(find(s, "pdr_fault_latched", {{"fault", "EncoderStale"}}), 1.0);
  EXPECT_EQ(find(s, "pdr_fault_latched", {{"fault", "Overrun"}}), 0.0);
  EXPECT_EQ(find(s, "pdr_fault_latched", {{"fault", "BusOff"}}), 0.0) << "every known fault has a series";
  EXPECT_EQ(find(s, "pdr_fault_raised_total", {{"fault", "EncoderStale"}}), 3.0);
  EXPECT_EQ(find(s, "pdr_fault_raised_total", {{"fault", "Overrun"}}), 1.0);
  EXPECT_EQ(find(s, "pdr_fault_raised_total", {{"fault", "LinkDown"}}), 0.0);
  EXPECT_EQ(find(s, "pdr_fault_last_raised_seconds", {{"fault", "EncoderStale"}}), 3700.25);
  EXPECT_EQ(find(s, "pdr_fault_last_raised_seconds", {{"fault", "Overrun"}}), std::nullopt) << "null: no sample";
  EXPECT_EQ(find(s, "pdr_cycles_total"), 930001.0);
  EXPECT_EQ(find(s, "pdr_overruns_total"), 1.0);
  EXPECT_EQ(find(s, "pdr_encoder_frames_total"), 929000.0);
  EXPECT_EQ(find(s, "pdr_encoder_rejected_total"), 4.0);
  EXPECT_EQ(find(s, "pdr_encoder_rejected_by_reason_total", {{"reason", "DlcTooShort"}}), 3.0);
  EXPECT_EQ(find(s, "pdr_setpoint_frames_total"), 0.0);
  EXPECT_EQ(find(s, "pdr_commands_refused_total"), 1.0);
  EXPECT_DOUBLE_EQ(*find(s, "pdr_wake_latency_seconds", {{"window", "1m"}, {"quantile", "0.99"}}), 40.25e-6);
  EXPECT_DOUBLE_EQ(*find(s, "pdr_wake_latency_seconds", {{"window", "start"}, {"quantile", "0.999"}}), 90e-6);
  EXPECT_DOUBLE_EQ(*find(s, "pdr_exec_time_seconds", {{"window", "1m"}, {"quantile", "0.5"}}), 3.5e-6);
  EXPECT_DOUBLE_EQ(*find(s, "pdr_wake_latency_max_seconds", {{"window", "start"}}), 250e-6);
  EXPECT_EQ(find(s, "pdr_wake_latency_samples", {{"window", "1m"}}), 15000.0);
  EXPECT_EQ(find(s, "pdr_retuner_state", {{"state", "engaged"}}), 1.0);
  EXPECT_EQ(find(s, "pdr_retuner_f0_hertz"), 0.23);
  EXPECT_EQ(find(s, "pdr_retuner_retunes_total"), 2.0);
  EXPECT_EQ(find(s, "pdr_info", {{"controller", "proposed"}, {"bus", "socketcan can0"}}), 1.0);
  EXPECT_EQ(find(s, "pdr_heartbeat_stalled"), 0.0);
  // Counters end in _total and are declared counter.
  for (const Sample& x : s) {
    if (x.name.size() > 6 && x.name.substr(x.name.size() - 6) == "_total") {
      EXPECT_NE(text.find("# TYPE " + x.name + " counter\n"), std::string::npos) << x.name;
    }
  }
}

TEST(PdrctlMetrics, NullsAreNaNAndUnknownCountersAndStatesStillExposed) {
  json st = test::sample_status();
  st["tau_s"] = nullptr;
  st["r"] = nullptr;
  st["retuner"] = nullptr;
  st["state"] = "levitating";
  st["counters"]["new_counter.x"] = 12;
  st["reference"]["target"] = nullptr;
  st["faults"].push_back(json{{"name", "Quux\"\\"}, {"latched", true}, {"raised", 1}, {"last_raised_s", 1.0}});
  const std::vector<Sample> s = parse_exposition(metrics_text(st));
  EXPECT_TRUE(std::isnan(*find(s, "pdr_tau_seconds")));
  EXPECT_TRUE(std::isnan(*find(s, "pdr_r")));
  EXPECT_TRUE(std::isnan(*find(s, "pdr_reference_target")));
  EXPECT_EQ(find(s, "pdr_retuner_state", {{"state", "engaged"}}), std::nullopt);
  EXPECT_EQ(find(s, "pdr_state", {{"state", "levitating"}}), 1.0);
  EXPECT_EQ(find(s, "pdr_state", {{"state", "controlling"}}), 0.0);
  EXPECT_EQ(find(s, "pdr_new_counter_x_total"), 12.0);
  EXPECT_EQ(find(s, "pdr_fault_latched", {{"fault", "Quux\"\\"}}), 1.0) << "label values escaped";
  // Even an empty object is valid text.
  parse_exposition(metrics_text(json::object()));
}

// ---- the status summary ---------------------------------------------------------------------------

TEST(PdrctlStatusText, ShowsWhatTheBriefAsksFor) {
  const std::string t = status_text(test::sample_status());
  for (const char* want :
       {"controlling", "proposed", "250 Hz", "socketcan can0", "up 1h 02m 03s", "r 1.5", "y 1.49873", "u 2.3456",
        "spool 12.35 %", "e 0.00127", "u_2 -0.0123", "τ 3.4658 s", "f0 0.23 Hz", "source socket", "target 1.5",
        "operator enabled", "PLC enabled", "EncoderStale", "LATCHED (valve in safe state)", "raised 3 times",
        "last at t = 3700.250 s (19.8s ago)", "Overrun", "cleared, raised once", "engaged", "2 retunes",
        "last decision at t = 300 s: retune", "confidence 0.98", "moved by 6 sigma", "wake-up, last 60 s",
        "execution, since start", "loop time 3720.004 s", "   40.2", "  250.0", "930001 run, 1 overruns", "encoder 929000 (4 rejected: DlcTooShort 3, OutOfRange 1)",
        "heartbeat  ok",
        "the last, #7 set-reference 9 refused (outside [reference.min, reference.max]) at t = 3701.500 s"})
    EXPECT_NE(t.find(want), std::string::npos) << "missing '" << want << "' in:\n" << t;
}

TEST(PdrctlStatusText, NeverThrowsOnMissingOrOddMembers) {
  EXPECT_NO_THROW(status_text(json::object()));
  EXPECT_NO_THROW(status_text(json::array()));
  json st = test::sample_status();
  st["faults"] = 3;
  st["latency"]["wake_last_window"] = "x";
  st["counters"]["cycles"] = "many";
  st["retuner"] = nullptr;
  st["tau_s"] = nullptr;
  const std::string t = status_text(st);
  EXPECT_NE(t.find("τ off"), std::string::npos) << t;
  json rt = test::sample_status()["retuner"];
  rt["last_estimate"] = {{"f0_hz", 0.0}, {"f0_sd_hz", 0.0}, {"tau_s", 0.0}};  // what pdrd sends before one
  EXPECT_NE(retuner_text(rt).find("; no estimate yet"), std::string::npos) << retuner_text(rt);
  EXPECT_NE(t.find("retuner    none"), std::string::npos) << t;
  EXPECT_NE(t.find("cycles     - run"), std::string::npos) << t;
  st["last_command"] = nullptr;  // before the loop has taken a command
  EXPECT_EQ(status_text(st).find("the last, #"), std::string::npos);
}

TEST(PdrctlDuration, Formats) {
  EXPECT_EQ(format_duration(4.25), "4.2s");
  EXPECT_EQ(format_duration(64.0), "1m 04s");
  EXPECT_EQ(format_duration(3723.5), "1h 02m 03s");
  EXPECT_EQ(format_duration(2 * 86400 + 3600 + 61), "2d 01h 01m 01s");
  EXPECT_EQ(format_duration(-1.0), "-");
  EXPECT_EQ(format_duration(std::nan("")), "-");
}

}  // namespace
}  // namespace pdr::ctl

namespace pdr::ctl {
namespace {

TEST(FormatTest, StatusShowsEachCanopenNodeAndTheValvesSpool) {
  const nlohmann::json st = nlohmann::json::parse(R"json({
    "state": "controlling", "canopen": {"master_node_id": 1, "heartbeat_producer_ms": 50,
      "nodes": [
        {"name": "encoder", "node_id": 16, "profile": "cia406", "state": "booted", "boots": 1, "failed_boots": 0,
         "steps": 12, "last_boot_ms": 80.4, "heartbeat_age_s": 0.012},
        {"name": "valve", "node_id": 32, "profile": "cia408", "state": "waiting", "boots": 1, "failed_boots": 2,
         "step": 6, "steps": 24, "last_boot_ms": 112.0, "retry_in_s": 3.5, "heartbeat_age_s": null,
         "last_failure": "node 32 step 6/24 (device mode: set-point via bus: write 0x6042:00 = 0x01, read back): SDO abort 0x06010002 (attempt to write a read only object)",
         "last_emcy": {"code": 33072, "text": "life guard error or heartbeat error", "error_register": 17,
                       "error_register_text": "generic, communication", "ago_s": 12.3}}],
      "valve": {"state": "fault hold", "status_word": 3, "spool_set_point_percent": 0.0,
                "spool_actual_percent": -0.12, "status_frames": 900}}})json");
  const std::string t = status_text(st);
  EXPECT_NE(t.find("canopen    pdrd node 1, heartbeat every 50 ms\n"), std::string::npos) << t;
  EXPECT_NE(t.find("encoder node 16 (cia406) booted; 1 boot(s), the last in 80 ms; heartbeat 12 ms ago\n"),
            std::string::npos)
      << t;
  EXPECT_NE(t.find("valve node 32 (cia408) waiting; 1 boot(s), the last in 112 ms; next try in 3.5 s\n"),
            std::string::npos)
      << t;
  EXPECT_NE(t.find("last failure: node 32 step 6/24"), std::string::npos) << t;
  EXPECT_NE(t.find("last EMCY: 0x8130 life guard error or heartbeat error, error register generic, communication, 12.3 s ago"),
            std::string::npos)
      << t;
  EXPECT_NE(t.find("valve fault hold (status word 0x0003); spool set-point 0.00 %, actual -0.12 %"), std::string::npos)
      << t;
  EXPECT_EQ(status_text(nlohmann::json::parse(R"({"state": "controlling"})")).find("canopen"), std::string::npos)
      << "no CANopen lines in raw mode";
}

}  // namespace
}  // namespace pdr::ctl

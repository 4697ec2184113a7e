// The frame of `pdrctl watch` (render_watch, tools/pdrctl/watch.hpp) as a pure function: its size
// for any terminal, the header from the newest record and status, the two panels and where a
// known series lands in them.
#include "pdrctl/watch.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <deque>
#include <string>

#include "pdrctl/fake_pdrd.hpp"

namespace pdr::ctl {
namespace {

std::deque<Record> ramp() {
  std::deque<Record> d;
  for (int i = 0; i <= 100; ++i) {  // t 10 … 20 s, r = 1, y ramps 0 … 2, u = -y
    Record r;
    r.t_s = 10.0 + 0.1 * i;
    r.r = 1.0;
    r.y = 0.02 * i;
    r.u = -r.y;
    r.spool_percent = 12.5;
    r.faults = 1u << 6;  // Overrun
    r.flags = 4 | 16;    // saturated, controlled
    d.push_back(r);
  }
  return d;
}

TEST(PdrctlWatchFrame, FillsTheTerminalWithTheHeaderAndBothPanels) {
  const std::deque<Record> recs = ramp();
  WatchView v;
  v.records = &recs;
  v.status = test::sample_status();
  v.window_s = 10.0;
  v.socket = "/run/pdr/pdrd.sock";
  const std::vector<std::string> f = render_watch(v, 80, 24);
  ASSERT_EQ(f.size(), 24u);
  for (const std::string& l : f) EXPECT_LE(l.size(), 80u) << l;
  EXPECT_EQ(f[0].rfind("pdrd controlling  faults: Overrun  proposed 250 Hz  up 1h 02m 03s", 0), 0u) << f[0];
  EXPECT_EQ(f[1].rfind("r 1  y 2  e 0  u -2 (12.5 %)  u_2 0  tau off  t 20 s  [saturated]", 0), 0u) << f[1];
  EXPECT_NE(f[2].find("retuner engaged f0 0.23 Hz"), std::string::npos) << f[2];
  EXPECT_NE(f[2].find("wake p99 40.2 max 120.0 us"), std::string::npos) << f[2];
  EXPECT_EQ(f[3].rfind("-- r (.) and y (o), last 10 s", 0), 0u) << f[3];
  // 21 rows left after the header: 19 for the panels, 12 (two thirds) and 7, each under a title.
  EXPECT_EQ(f[16], "-- u (+)");
  // r/y panel (lines 4…15: 10 plot rows, the axis, the time labels), values 0 … 2: y = 2 (the newest,
  // t = 20 s) is the top right cell, y = 0 (t = 10 s) the bottom left, r = 1 … covered by y where they cross.
  const int c0 = kPlotLabelWidth + 1, c1 = 79;
  EXPECT_EQ(f[4][static_cast<std::size_t>(c1)], 'o');
  EXPECT_EQ(f[13][static_cast<std::size_t>(c0)], 'o');
  // r = 1 is row round(4.5) = 5 of 0…9, line 9: '.' across the plot area but where y covers it.
  const std::string area = f[9].substr(static_cast<std::size_t>(c0));
  EXPECT_GE(std::count(area.begin(), area.end(), '.'), 60) << f[9];
  EXPECT_EQ(f[8].substr(static_cast<std::size_t>(c0)).find('.'), std::string::npos) << f[8];
  EXPECT_EQ(f[14].substr(static_cast<std::size_t>(kPlotLabelWidth), 2), "+-");
  EXPECT_EQ(f[15].substr(static_cast<std::size_t>(c0), 5), "-10 s");
  EXPECT_NE(f[15].find("now (t = 20 s)"), std::string::npos) << f[15];
  // u panel (lines 17…23: 5 plot rows): u = 0 at t = 10 top left, u = -2 at t = 20 bottom right.
  EXPECT_EQ(f[17][static_cast<std::size_t>(c0)], '+');
  EXPECT_EQ(f[21][static_cast<std::size_t>(c1)], '+');
}

TEST(PdrctlWatchFrame, SmallTerminalsAndNoDataStillGiveTheRequestedSize) {
  const std::deque<Record> none;
  WatchView v;
  v.records = &none;
  v.status_error = "no status reply within 5 s";
  v.since_record_s = 3.0;
  for (const auto& [cols, rows] : {std::pair{80, 24}, std::pair{20, 5}, std::pair{200, 60}, std::pair{1, 1}}) {
    const std::vector<std::string> f = render_watch(v, cols, rows);
    ASSERT_EQ(f.size(), static_cast<std::size_t>(rows));
    for (const std::string& l : f) EXPECT_LE(l.size(), static_cast<std::size_t>(cols));
  }
  const std::vector<std::string> f = render_watch(v, 120, 6);
  EXPECT_NE(f[1].find("no record yet  NO RECORD FOR 3.0s"), std::string::npos) << f[1];
  EXPECT_EQ(f[2].rfind("status: no status reply within 5 s", 0), 0u) << f[2];
  EXPECT_EQ(f[3], "(terminal too small for the plots)");
  EXPECT_TRUE(render_watch(v, 80, 0).empty());
}

}  // namespace
}  // namespace pdr::ctl

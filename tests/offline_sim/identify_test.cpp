// pdr-identify's engine and program on records written here from the manipulator's FOPDT (K 0.3103,
// T 0.8681, L 0.8342) in pdrd --trace's format: the model comes back within its σ, a relay record is
// started from its relations, rows pdrd skipped are filled, and a record that cannot be used is
// refused naming the file, the line and the column. The program's model: block is read back by the
// daemon's config parser, and its plot is a PNG.
#include "offline_sim/identify.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "config/daemon_config.hpp"
#include "control/plant_model.hpp"
#include "control/relay_feedback.hpp"
#include "support/child_process.hpp"

namespace pdr::sim {
namespace {

using namespace std::chrono_literals;
constexpr double kK = 0.3103, kT = 0.8681, kL = 0.8342, kTs = 4e-3;

struct TempPath {
  std::string path;
  explicit TempPath(const std::string& suffix) {
    char name[] = "/tmp/pdr-identify-test-XXXXXX";
    const int fd = ::mkstemp(name);
    ::close(fd);
    ::unlink(name);
    path = std::string(name) + suffix;
  }
  ~TempPath() { ::unlink(path.c_str()); }
};

/// A trace like pdrd's (t_s first, then r, y, u and the rest), of a step or (relay) a relay
/// experiment from rest at u0; rows whose index is in `skip` are left out (cycles pdrd skipped).
void write_trace(const std::string& path, bool relay, double noise, const std::vector<int>& skip = {}) {
  control::ModelSpec m;
  m.gain = kK;
  m.time_constant_s = kT;
  control::PlantModel plant(control::PlantModel::zoh(m.rational(), kL, kTs));
  const double u0 = 2.578, y0 = kK * u0;
  control::RelayFeedback rf({.u0 = u0, .d_high = 1.0, .d_low = 0.6, .hysteresis = 0.01, .y_ref = y0});
  std::mt19937_64 rng(3);
  std::normal_distribution<double> white(0.0, noise);
  std::ofstream out(path);
  out << "t_s,r,y,u,spool_percent,e,y_3,u_2,tau_s,faults,flags,wake_latency_us,exec_us\n";
  const int n = relay ? 10000 : 2500;
  for (int k = 0; k < n; ++k) {
    const double t = (k + 1) * kTs;  // pdrd stamps cycle k with (k + 1) Ts
    const double y = y0 + plant.output() + white(rng);
    const double u = relay ? (k * kTs < 5.0 ? u0 : rf.step(y)) : (k * kTs < 1.0 ? u0 : u0 + 2.578);
    plant.update(u - u0);
    if (std::find(skip.begin(), skip.end(), k) != skip.end()) continue;
    char line[256];
    std::snprintf(line, sizeof line, "%.6f,0.8,%.6g,%.6g,%.4f,0,0,0,0,0,16,10.0,5.0\n", t, y, u, 10.0 * u);
    out << line;
  }
}

TEST(IdentifyTest, AStepTraceGivesTheModelBackAndRowsPdrdSkippedAreFilled) {
  TempPath csv(".csv");
  write_trace(csv.path, false, 0.008, {700, 1400, 1401});
  const IoRecord rec = read_record(csv.path, {});
  EXPECT_EQ(rec.filled, 3u);
  EXPECT_NEAR(rec.ts_s, kTs, 1e-9);
  ASSERT_EQ(rec.t.size(), 2500u);
  const Identification id = identify(rec, {});
  ASSERT_EQ(id.fit.status, analysis::FitStatus::Converged) << id.report();
  EXPECT_NEAR(id.fit.gain.value, kK, 4 * id.fit.gain.sigma + 1e-4) << id.report();
  EXPECT_NEAR(id.fit.time_constant.value, kT, 4 * id.fit.time_constant.sigma + 1e-3) << id.report();
  EXPECT_NEAR(id.fit.dead_time.value, kL, 4 * id.fit.dead_time.sigma + kTs) << id.report();
  EXPECT_FALSE(id.relay.has_value());
}

TEST(IdentifyTest, ARateThatIsNoWholeNumberOfMicrosecondsIsOnItsGrid) {
  // 1280 Hz (781.25 µs) printed with %.6f as pdrd does: the printed spacing alternates, its median is
  // off by the rounding, which would add up to a quarter sample within 0.6 s.
  TempPath csv(".csv");
  {
    std::ofstream out(csv.path);
    out << "t_s,u,y\n";
    for (int k = 0; k < 10000; ++k) {
      char line[64];
      std::snprintf(line, sizeof line, "%.6f,%d,%d\n", (k + 1) / 1280.0, k > 5000, k > 5300);
      out << line;
    }
  }
  const IoRecord rec = read_record(csv.path, {});
  EXPECT_EQ(rec.t.size(), 10000u);
  EXPECT_EQ(rec.filled, 0u);
  EXPECT_NEAR(rec.ts_s, 1.0 / 1280.0, 1e-10);
}

TEST(IdentifyTest, ARelayRecordThatBeginsWithTheRelayIsFittedFromTheRelaysCentre) {
  // The relay from the first row (no still stretch): its relations cannot tell y0, but the fit, told
  // the relay's centre, is still the model; a command that wanders about u0 before the relay is no
  // switch of it.
  TempPath csv(".csv");
  write_trace(csv.path, true, 0.001);
  IoRecord rec = read_record(csv.path, {});
  const std::size_t start = static_cast<std::size_t>(5.0 / kTs);
  IoRecord cut = rec;
  cut.t.erase(cut.t.begin(), cut.t.begin() + static_cast<std::ptrdiff_t>(start));
  cut.u.erase(cut.u.begin(), cut.u.begin() + static_cast<std::ptrdiff_t>(start));
  cut.y.erase(cut.y.begin(), cut.y.begin() + static_cast<std::ptrdiff_t>(start));
  const analysis::RelaySettings rs{.u0 = 2.578, .d_high = 1.0, .d_low = 0.6, .hysteresis = 0.01, .y_ref = kK * 2.578};
  const Identification id = identify(cut, {.fit = {}, .relay = rs});
  EXPECT_EQ(id.relay->status, analysis::RelayStatus::NoOperatingPoint) << id.report();
  ASSERT_EQ(id.fit.status, analysis::FitStatus::Converged) << id.report();
  EXPECT_NEAR(id.fit.gain.value, kK, 0.01 * kK) << id.report();
  EXPECT_NEAR(id.fit.time_constant.value, kT, 0.01 * kT) << id.report();
  EXPECT_NEAR(id.fit.dead_time.value, kL, 0.01 * kL) << id.report();
  IoRecord dither = rec;
  for (std::size_t k = 0; k < start; ++k) dither.u[k] += k % 2 ? 1e-3 : -1e-3;
  const Identification d = identify(dither, {.fit = {}, .relay = rs});
  ASSERT_EQ(d.relay->status, analysis::RelayStatus::Ok) << d.report();
  EXPECT_NEAR(d.relay->time_constant_s, kT, 0.02 * kT) << d.report();
}

TEST(IdentifyTest, ARelayTraceStartsTheFitFromItsRelationsAndTheyAgree) {
  TempPath csv(".csv");
  write_trace(csv.path, true, 0.001);
  const IoRecord rec = read_record(csv.path, {});
  const Identification id =
      identify(rec, {.fit = {}, .relay = analysis::RelaySettings{.u0 = 2.578, .d_high = 1.0, .d_low = 0.6, .hysteresis = 0.01,
                                                      .y_ref = kK * 2.578}});
  ASSERT_TRUE(id.relay.has_value());
  ASSERT_EQ(id.relay->status, analysis::RelayStatus::Ok) << id.report();
  EXPECT_FALSE(id.relay_disagrees) << id.report();
  EXPECT_EQ(id.fit.initial_dead_time_s, id.relay->dead_time_s) << "the fit started from the relations";
  EXPECT_NEAR(id.fit.time_constant.value, kT, 0.01 * kT) << id.report();
  EXPECT_NEAR(id.fit.dead_time.value, kL, 0.01 * kL) << id.report();
  EXPECT_NE(id.report().find("relay: ok"), std::string::npos);
}

TEST(IdentifyTest, ARecordThatCannotBeUsedIsRefusedNamingWhere) {
  TempPath csv(".csv");
  const auto refused = [&](const std::string& text, const RecordColumns& cols, const std::string& what) {
    { std::ofstream(csv.path) << text; }
    try {
      (void)read_record(csv.path, cols);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const RecordError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  std::string rows;
  for (int k = 0; k < 30; ++k) rows += std::to_string(0.004 * (k + 1)) + ",1,2\n";
  refused("t_s,u,y\n" + rows, {.time = "t_s", .input = "spool", .output = "y"}, "no column 'spool' (--input");
  refused("t_s,u,y\n" + rows + "0.2,1\n", {}, ":32: 2 cells, the header has 3");
  refused("t_s,u,y\n" + rows + "0.3,x,2\n", {}, ":32: u = 'x' is not a finite number");
  refused("t_s,u,y\n" + rows + "0.1,1,2\n", {}, "t_s does not increase");
  refused("t_s,u,y\n" + rows + "0.1215,1,2\n", {}, "two rows on one grid point");
  refused("t_s,u,y\n" + rows + "0.1255,1,2\n", {}, "samples off the grid");
  refused("t_s,u,y\n" + rows, {.from_s = 0.1}, "rows in the chosen stretch");
  std::string sparse;
  for (int k = 0; k < 300; k += (k % 10 == 0 ? 2 : 1)) sparse += std::to_string(0.004 * (k + 1)) + ",1,2\n";
  refused("t_s,u,y\n" + sparse, {}, "more than 1 %");
}

TEST(IdentifyTest, TheProgramWritesAModelBlockTheDaemonReadsAndAPlot) {
  TempPath csv(".csv"), yaml(".yaml"), png(".png");
  write_trace(csv.path, false, 0.008);
  pdr::test::ChildProcess p({PDR_IDENTIFY_EXE, csv.path, "--yaml", yaml.path, "--plot", png.path});
  const int status = p.wait(120s).value_or(-1);
  ASSERT_EQ(status, 0) << p.out() << p.err();
  EXPECT_NE(p.out().find("fopdt fit: converged"), std::string::npos) << p.out();
  EXPECT_NE(p.out().find("model: {kind: fopdt, gain: 0.31"), std::string::npos) << p.out();
  std::ifstream in(yaml.path);
  std::string block, line;
  while (std::getline(in, line)) block += line + "\n";
  const config::DaemonConfig c = config::parse_daemon_config(
      "loop: {rate_hz: 250}\nbus: {transport: socketcan, interface: vcan0}\nreference: {value: 0.8}\n"
      "controller: {kind: proposed, lambda: 0.5, tau_s: 3.5136, output_limits: [-10, 10]}\n" + block,
      "pdrd.yaml");
  EXPECT_NEAR(c.controller.model.gain, kK, 0.01 * kK);
  EXPECT_NEAR(c.controller.model.time_constant_s, kT, 0.02 * kT);
  EXPECT_NEAR(c.controller.model.dead_time_s, kL, 0.01 * kL);
  std::ifstream image(png.path, std::ios::binary);
  char magic[4] = {};
  image.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  // --tune: λ for the shipped pdrd.yaml's controller with the identified model.
  pdr::test::ChildProcess tune({PDR_IDENTIFY_EXE, csv.path, "--tune", std::string(PDR_SOURCE_DIR) + "/config/pdrd.yaml"});
  ASSERT_EQ(tune.wait(120s).value_or(-1), 0) << tune.out() << tune.err();
  EXPECT_NE(tune.out().find("λ = "), std::string::npos) << tune.out();
  EXPECT_NE(tune.out().find("controller: {lambda: "), std::string::npos) << tune.out();
  // Bad input: exit 2 with one line naming it.
  pdr::test::ChildProcess bad({PDR_IDENTIFY_EXE, csv.path, "--structure", "sopdt"});
  EXPECT_EQ(bad.wait(30s).value_or(-1), 2);
  EXPECT_NE(bad.err().find("--structure sopdt: fopdt or ipdt"), std::string::npos) << bad.err();
}

}  // namespace
}  // namespace pdr::sim

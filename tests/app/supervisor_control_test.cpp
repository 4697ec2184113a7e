// The supervisor's control-socket duty, end to end inside one process: a real AF_UNIX socket served
// by Supervisor::pass(), a real ControlLoop over a FakeBus advanced cycle by cycle (an encoder that
// reports a fixed y), and a client that writes request lines and reads reply lines. Expectations from
// the commands' rules (docs/control_socket.md): set-reference goes to the RT loop and r follows it
// through the profile's rate limit; a refused one is answered at once with the rule's reason;
// disable gives the safe command; status reports what the cycles did; the retuner's freeze/thaw.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "app/supervisor.hpp"
#include "app/supervisor_rig.hpp"
#include "can/encoder_codec.hpp"
#include "runtime/telemetry.hpp"
#include "support/temp_dir.hpp"

namespace pdr::app {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;


// The rig with source socket (rate limit 0.5 /s, r* in [-1, 1]) and a control socket in `dir`.
std::string yaml(const std::string& dir, const std::string& kind = "astrom", const std::string& tau = "auto") {
  return test::daemon_yaml(kind, tau, 250, "{source: socket, rate_limit_per_s: 0.5, min: -1, max: 1}",
                           "{socket: " + dir + "/pdrd.sock}");
}

struct Client {
  explicit Client(const std::string& path) {
    fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    path.copy(a.sun_path, sizeof a.sun_path - 1);
    connected = ::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
  }
  ~Client() { ::close(fd); }
  void send(const json& j) {
    const std::string line = j.dump() + "\n";
    ASSERT_EQ(::write(fd, line.data(), line.size()), static_cast<ssize_t>(line.size()));
  }
  // One line, or "" when none arrived while `serve` ran a few passes.
  template <class Serve>
  std::string line(Serve serve) {
    for (int i = 0; i < 200; ++i) {
      if (const auto nl = buf.find('\n'); nl != std::string::npos) {
        std::string l = buf.substr(0, nl);
        buf.erase(0, nl + 1);
        return l;
      }
      serve();
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 5) == 1) {
        char tmp[4096];
        const ssize_t n = ::recv(fd, tmp, sizeof tmp, MSG_DONTWAIT);
        if (n > 0) buf.append(tmp, static_cast<std::size_t>(n));
      }
    }
    return "";
  }
  int fd = -1;
  bool connected = false;
  std::string buf;
};

struct Axis {
  explicit Axis(const std::string& dir, const std::string& kind = "astrom", const std::string& tau = "auto")
      : rig(test::SupervisorRig::FromYaml{}, yaml(dir, kind, tau)), client(dir + "/pdrd.sock") {}
  // One RT cycle (the encoder reports y) and one supervisor pass.
  void cycle() {
    can_frame f{};
    EXPECT_EQ(can::encode_encoder(0, y, rig.config.loop.frames.encoder, f), can::CodecStatus::Ok);
    EXPECT_TRUE(rig.bus.push_frame(f));
    rig.loop.run_cycle(std::chrono::nanoseconds(k * rig.config.loop.period.count()), 0ns);
    ++k;
    rig.supervisor->pass(now, nullptr);
  }
  void cycles(int n) {
    for (int i = 0; i < n; ++i) cycle();
  }
  json request(const json& req) {
    client.send(req);
    const std::string l = client.line([&] { rig.supervisor->pass(now, nullptr); });
    return l.empty() ? json() : json::parse(l);
  }
  test::SupervisorRig rig;
  Client client;
  double y = 0.2;
  std::int64_t k = 0;
  Supervisor::Clock::time_point now = Supervisor::Clock::time_point{} + 1h;
};

TEST(SupervisorControlTest, SetReferenceReachesTheLoopAndRFollowsAtTheRateLimit) {
  const pdr::test::TempDir tmp("supervisor_control_test");
  const std::string dir_path = tmp.path().string();
  Axis ax(dir_path);
  ASSERT_TRUE(ax.client.connected);
  ax.cycles(60);  // past recovery_cycles (20): controlling, r = y = 0.2 (no set-point yet)
  EXPECT_NEAR(ax.rig.supervisor->last_record().r, 0.2, 1e-12);
  EXPECT_TRUE(ax.request({{"cmd", "status"}})["last_command"].is_null()) << "no command yet";
  const json rep = ax.request({{"cmd", "set-reference"}, {"value", 0.6}, {"id", 7}});
  ASSERT_TRUE(rep.value("ok", false)) << rep.dump();
  EXPECT_EQ(rep["id"], 7);
  EXPECT_TRUE(rep["queued"].get<bool>());
  // Applied at the next cycle; then r rises by 0.5 /s * 4 ms = 2e-3 per cycle from 0.2.
  ax.cycle();
  const double r1 = ax.rig.supervisor->last_record().r;
  EXPECT_NEAR(r1, 0.2 + 0.002, 1e-9);
  ax.cycles(100);
  EXPECT_NEAR(ax.rig.supervisor->last_record().r, r1 + 100 * 0.002, 1e-9);
  ax.cycles(150);  // 0.4 / 0.002 = 200 cycles in all: there
  EXPECT_NEAR(ax.rig.supervisor->last_record().r, 0.6, 1e-12);
  EXPECT_EQ(ax.rig.loop.stats().commands_applied, 1u);
  // Status tells the client what became of the command it queued: #serial, applied, at cycle 60.
  const json last = ax.request({{"cmd", "status"}})["last_command"];
  ASSERT_TRUE(last.is_object()) << last;
  EXPECT_EQ(last["serial"], rep["serial"]);
  EXPECT_EQ(last["cmd"], "set-reference");
  EXPECT_EQ(last["outcome"], "applied");
  EXPECT_FALSE(last.contains("reason"));
  EXPECT_DOUBLE_EQ(last["value"].get<double>(), 0.6);
  EXPECT_NEAR(last["t_s"].get<double>(), 60 * 0.004, 1e-9);
}

TEST(SupervisorControlTest, RefusalsAreAnsweredAtOnceWithTheRulesReason) {
  const pdr::test::TempDir tmp("supervisor_control_test");
  const std::string dir_path = tmp.path().string();
  Axis ax(dir_path);
  ax.cycles(30);
  json rep = ax.request({{"cmd", "set-reference"}, {"value", 1.5}});
  EXPECT_FALSE(rep.value("ok", true));
  EXPECT_EQ(rep["error"]["code"], "out_of_range") << rep.dump();
  rep = ax.request({{"cmd", "set-reference"}, {"value", "fast"}});
  EXPECT_EQ(rep["error"]["code"], "bad_argument");
  rep = ax.request({{"cmd", "set-reference"}});
  EXPECT_EQ(rep["error"]["code"], "bad_argument");
  rep = ax.request({{"cmd", "warp"}});
  EXPECT_EQ(rep["error"]["code"], "unknown_command");
  rep = ax.request({{"cmd", "retuner"}, {"action", "freeze"}});
  EXPECT_EQ(rep["error"]["code"], "no_retuner") << "astrom has no U2 path";
  ax.cycles(5);
  EXPECT_EQ(ax.rig.loop.stats().commands_applied, 0u) << "nothing refused reached the loop";
  EXPECT_EQ(ax.rig.loop.stats().commands_refused, 0u);
}

TEST(SupervisorControlTest, SetReferenceWithAnotherSourceIsWrongSource) {
  const pdr::test::TempDir tmp("supervisor_control_test");
  const std::string dir_path = tmp.path().string();
  test::SupervisorRig rig(test::SupervisorRig::FromYaml{},
                          test::daemon_yaml("astrom", "auto", 250, "{value: 0.8}", "{socket: " + dir_path + "/pdrd.sock}"));
  Client c(dir_path + "/pdrd.sock");
  ASSERT_TRUE(c.connected);
  c.send({{"cmd", "set-reference"}, {"value", 0.5}});
  const json rep = json::parse(c.line([&] { rig.supervisor->pass(Supervisor::Clock::now(), nullptr); }));
  EXPECT_EQ(rep["error"]["code"], "wrong_source");
  EXPECT_NE(rep["error"]["message"].get<std::string>().find("config"), std::string::npos) << rep.dump();
}

TEST(SupervisorControlTest, DisableGivesTheSafeCommandAndStatusSaysSo) {
  const pdr::test::TempDir tmp("supervisor_control_test");
  const std::string dir_path = tmp.path().string();
  Axis ax(dir_path);
  ax.cycles(40);
  json st = ax.request({{"cmd", "status"}});
  EXPECT_EQ(st["state"], "controlling") << st.dump();
  ASSERT_TRUE(ax.request({{"cmd", "disable"}}).value("ok", false));
  ax.cycles(10);  // applied at the first; the snapshot every 100 ms = 25 cycles follows
  ax.cycles(30);
  st = ax.request({{"cmd", "status"}});
  EXPECT_EQ(st["state"], "disabled");
  EXPECT_FALSE(st["reference"]["operator_enabled"].get<bool>());
  EXPECT_GE(st["counters"]["disabled_cycles"].get<int>(), 25);
  EXPECT_EQ(ax.rig.loop.stats().disabled_cycles, 40u) << "the cycle that applied it and every one after";
  ax.y = 0.35;  // the axis drifts while disabled
  ax.cycles(3);
  ASSERT_TRUE(ax.request({{"cmd", "enable"}}).value("ok", false));
  ax.cycles(2);
  // Resumes from r = y = 0.35 toward the r* it had (0.2, the speed when control first started),
  // one rate-limited step of 0.5 /s * 4 ms per cycle.
  EXPECT_NEAR(ax.rig.supervisor->last_record().r, 0.35 - 2 * 0.002, 1e-9);
  st = ax.request({{"cmd", "status"}});
  EXPECT_EQ(st["state"], "controlling");
}

TEST(SupervisorControlTest, StatusReportsTheCyclesCountersAndLatencies) {
  const pdr::test::TempDir tmp("supervisor_control_test");
  const std::string dir_path = tmp.path().string();
  Axis ax(dir_path);
  ax.cycles(250);  // 1 s
  const json st = ax.request({{"cmd", "status"}});
  EXPECT_EQ(st["controller"], "astrom");
  EXPECT_DOUBLE_EQ(st["rate_hz"].get<double>(), 250.0);
  EXPECT_NEAR(st["y"].get<double>(), 0.2, 1e-4) << "the encoder's resolution is 1e-4";
  EXPECT_NEAR(st["t_s"].get<double>(), 249 * 0.004, 1e-9);
  EXPECT_EQ(st["counters"]["cycles"].get<int>(), 250) << "the snapshot after cycle 250";
  EXPECT_EQ(st["counters"]["encoder_frames"].get<int>(), 250);
  EXPECT_EQ(st["latency"]["wake_last_window"]["samples"].get<int>(), 250);
  EXPECT_EQ(st["reference"]["source"], "socket");
  EXPECT_TRUE(st["retuner"].is_null());
  EXPECT_TRUE(st["faults"].is_array());
}

TEST(SupervisorControlTest, RetunerFreezeThawAndAnalyzeNow) {
  const pdr::test::TempDir tmp("supervisor_control_test");
  const std::string dir_path = tmp.path().string();
  Axis ax(dir_path, "proposed", "auto");
  const analysis::Retuner* retuner = ax.rig.supervisor->retuner();
  ASSERT_NE(retuner, nullptr);
  ax.cycles(5);
  json rep = ax.request({{"cmd", "retuner"}, {"action", "freeze"}});
  ASSERT_TRUE(rep.value("ok", false)) << rep.dump();
  EXPECT_EQ(rep["retuner"]["state"], "frozen");
  EXPECT_TRUE(retuner->frozen());
  rep = ax.request({{"cmd", "retuner"}, {"action", "thaw"}});
  EXPECT_EQ(rep["retuner"]["state"], "off");
  EXPECT_FALSE(retuner->frozen());
  rep = ax.request({{"cmd", "retuner"}, {"action", "spin"}});
  EXPECT_EQ(rep["error"]["code"], "bad_argument");
}

TEST(SupervisorControlTest, ASubscriberGetsTheCycleRecordsDecimated) {
  const pdr::test::TempDir tmp("supervisor_control_test");
  const std::string dir_path = tmp.path().string();
  Axis ax(dir_path);
  const json rep = ax.request({{"cmd", "subscribe"}, {"rate_hz", 25}});
  ASSERT_TRUE(rep.value("ok", false)) << rep.dump();
  ax.cycles(100);  // 0.4 s at 250 Hz: records at t = 0, 0.04, …, 0.36 → 10
  int n = 0;
  double last_t = -1.0;
  for (;;) {
    const std::string l = ax.client.line([] {});
    if (l.empty()) break;
    const json r = json::parse(l);
    ASSERT_TRUE(r.contains("record"));
    EXPECT_GT(r["record"]["t_s"].get<double>(), last_t);
    last_t = r["record"]["t_s"].get<double>();
    ++n;
  }
  EXPECT_EQ(n, 10);
}

}  // namespace
}  // namespace pdr::app

// pdrctl as a process (its path: PDRCTL_EXE) against the fake daemon of fake_pdrd.hpp: the request
// each command sends, what it prints, and its exit statuses — 0 ok, 1 refused, 2 usage, 3 cannot
// connect (missing socket, nobody listening, permission denied: as root, a socket chmod'ed 0 and
// pdrctl run as uid 65534), 4 timeout or a malformed reply; `record`'s CSV file, duration, SIGINT
// and lost connection; `metrics`; `watch` refused without a terminal, streaming with --json, and on
// a pseudo-terminal (alternate screen, refresh rate, resize, q and SIGINT restore the terminal).
#include <fcntl.h>
#include <grp.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "pdrctl/fake_pdrd.hpp"
#include "pdrctl/format.hpp"
#include "support/child_process.hpp"

namespace pdr::ctl {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using test::FakePdrd;
using Clock = std::chrono::steady_clock;

/// Ends a wait for something that cannot come (a bug), not a margin.
constexpr auto kHang = 30s;
constexpr uid_t kNobody = 65534;

struct Outcome {
  int status = -1;
  std::string out, err;
  Clock::duration took{};
};

/// PDRCTL_EXE, then `args` (built by appending: GCC 12 at -O2 warns of a null dereference inside
/// vector::insert at begin(), a false positive).
std::vector<std::string> pdrctl_argv(const std::vector<std::string>& args) {
  std::vector<std::string> argv{PDRCTL_EXE};
  for (const std::string& a : args) argv.push_back(a);
  return argv;
}

Outcome run(const std::vector<std::string>& args, const std::vector<std::string>& env = {},
            std::function<void()> in_child = {}) {
  const auto t0 = Clock::now();
  pdr::test::ChildProcess p(pdrctl_argv(args), env, std::move(in_child));
  const std::optional<int> st = p.wait(std::chrono::duration_cast<std::chrono::milliseconds>(kHang));
  Outcome r;
  r.took = Clock::now() - t0;
  r.status = st.value_or(-1);
  r.out = p.out();
  r.err = p.err();
  return r;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string l;
  while (std::getline(in, l)) out.push_back(l);
  return out;
}

/// Answers every command as pdrd does when all goes well.
FakePdrd::Answer happy(const json& req) {
  const std::string cmd = req.is_object() && req.contains("cmd") ? req["cmd"].get<std::string>() : "";
  if (cmd == "status") return {{test::ok_line(req, test::sample_status())}};
  if (cmd == "set-reference" || cmd == "enable" || cmd == "disable" || cmd == "reset-faults")
    return {{test::ok_line(req, {{"serial", 42}, {"queued", true}})}};
  if (cmd == "reload") return {{test::ok_line(req, {{"message", "tau_s 3.47 -> 3.5 applied"}})}};
  if (cmd == "retuner") return {{test::ok_line(req, {{"retuner", test::sample_status()["retuner"]}})}};
  if (cmd == "subscribe") return {{test::ok_line(req, {{"subscribed", {{"rate_hz", req["rate_hz"]}}}})}, false, true};
  return {{test::error_line(req, "unknown_command", "no command")}};
}

class PdrctlTest : public ::testing::Test {
 protected:
  std::string sock() const { return (dir_.path() / "pdrd.sock").string(); }
  std::string file(const char* name) const { return (dir_.path() / name).string(); }
  test::TempDir dir_{"pdrctl_test"};
};

// ---- requests -------------------------------------------------------------------------------------

TEST_F(PdrctlTest, EachCommandSendsItsRequest) {
  struct Case {
    std::vector<std::string> args;
    json expected;  // the request without its id
  };
  const std::vector<Case> cases = {
      {{"status"}, {{"cmd", "status"}}},
      {{"metrics"}, {{"cmd", "status"}}},
      {{"set-reference", "1.5"}, {{"cmd", "set-reference"}, {"value", 1.5}}},
      {{"set-reference", "-2e-1"}, {{"cmd", "set-reference"}, {"value", -0.2}}},
      {{"set-reference", "--", "-3"}, {{"cmd", "set-reference"}, {"value", -3.0}}},
      {{"enable"}, {{"cmd", "enable"}}},
      {{"disable"}, {{"cmd", "disable"}}},
      {{"reset-faults"}, {{"cmd", "reset-faults"}}},
      {{"reload"}, {{"cmd", "reload"}}},
      {{"retuner", "freeze"}, {{"cmd", "retuner"}, {"action", "freeze"}}},
      {{"retuner", "thaw"}, {{"cmd", "retuner"}, {"action", "thaw"}}},
      {{"retuner", "analyze-now"}, {{"cmd", "retuner"}, {"action", "analyze-now"}}},
      {{"retuner", "status"}, {{"cmd", "retuner"}, {"action", "status"}}},
      {{"record", "OUT", "--rate-hz", "100", "--duration-s", "0.05"}, {{"cmd", "subscribe"}, {"rate_hz", 100.0}}},
      {{"record", "OUT", "--rate-hz", "50", "--duration-s", "0.05"}, {{"cmd", "subscribe"}, {"rate_hz", 50.0}}},
      {{"watch", "--json", "--rate-hz=20"}, {{"cmd", "subscribe"}, {"rate_hz", 20.0}}},
  };
  for (const Case& c : cases) {
    FakePdrd server(sock(), happy, test::simple_record);
    std::vector<std::string> args = {"--socket", sock()};
    for (const std::string& a : c.args) args.push_back(a == "OUT" ? file("out.csv") : a);
    Outcome r;
    if (c.args[0] == "watch") {  // streams until SIGINT
      pdr::test::ChildProcess p(pdrctl_argv(args));
      const auto deadline = Clock::now() + kHang;
      while (server.requests().empty() && Clock::now() < deadline) std::this_thread::sleep_for(10ms);
      std::this_thread::sleep_for(100ms);
      p.signal(SIGINT);
      r.status = p.wait(std::chrono::duration_cast<std::chrono::milliseconds>(kHang)).value_or(-1);
      r.err = p.err();
    } else {
      r = run(args);
    }
    EXPECT_EQ(r.status, 0) << c.args[0] << ": " << r.err;
    const auto reqs = server.requests();
    ASSERT_EQ(reqs.size(), 1u) << c.args[0];
    json got = reqs[0];
    ASSERT_TRUE(got.is_object()) << got;
    EXPECT_TRUE(got.contains("id") && got["id"].is_number()) << got;
    got.erase("id");
    EXPECT_EQ(got, c.expected) << "pdrctl " << c.args[0];
  }
}

TEST_F(PdrctlTest, SocketComesFromTheOptionThenPdrSocketThenTheDefault) {
  FakePdrd server(sock(), happy);
  EXPECT_EQ(run({"enable"}, {"PDR_SOCKET=" + sock()}).status, 0);
  EXPECT_EQ(server.connections(), 1);
  const Outcome wrong = run({"--socket", sock(), "enable"}, {"PDR_SOCKET=" + file("elsewhere.sock")});
  EXPECT_EQ(wrong.status, 0) << wrong.err;
  EXPECT_EQ(server.connections(), 2) << "--socket wins over $PDR_SOCKET";
  const Outcome dflt = run({"status"}, {"PDR_SOCKET="});
  if (::access("/run/pdr/pdrd.sock", F_OK) != 0) {
    EXPECT_EQ(dflt.status, 3) << dflt.err;
    EXPECT_NE(dflt.err.find("/run/pdr/pdrd.sock"), std::string::npos) << dflt.err;
  }
}

// ---- output and exit status 0 ---------------------------------------------------------------------

TEST_F(PdrctlTest, PrintsReadableTextOrWithJsonTheReplyLine) {
  FakePdrd server(sock(), happy);
  Outcome r = run({"--socket", sock(), "status"});
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, status_text(test::sample_status()));
  EXPECT_EQ(r.err, "");
  r = run({"--socket", sock(), "--json", "status"});
  EXPECT_EQ(r.status, 0);
  const json reply = json::parse(r.out);
  EXPECT_EQ(reply["ok"], true);
  EXPECT_EQ(reply["state"], "controlling");
  EXPECT_EQ(lines_of(r.out).size(), 1u) << "one JSON line";
  r = run({"--socket", sock(), "set-reference", "0.75"});
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out, "set-reference 0.75: queued as command #42\n");
  r = run({"--socket", sock(), "reload"});
  EXPECT_EQ(r.out, "reload: tau_s 3.47 -> 3.5 applied\n");
  r = run({"--socket", sock(), "retuner", "status"});
  EXPECT_EQ(r.out, retuner_text(test::sample_status()["retuner"]));
  r = run({"--socket", sock(), "--json", "enable"});
  EXPECT_EQ(json::parse(r.out)["serial"], 42);
}

TEST_F(PdrctlTest, MetricsPrintsTheExpositionOfTheStatus) {
  FakePdrd server(sock(), happy);
  const Outcome r = run({"--socket", sock(), "metrics"});
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, metrics_text(test::sample_status()));  // format_test checks that text against the format's rules
  EXPECT_NE(r.out.find("# TYPE pdr_cycles_total counter\npdr_cycles_total 930001\n"), std::string::npos) << r.out;
}

TEST_F(PdrctlTest, HelpAndVersion) {
  Outcome r = run({"--help"});
  EXPECT_EQ(r.status, 0);
  for (const char* want : {"status", "set-reference", "watch", "record", "metrics", "exit status", "--timeout-s"})
    EXPECT_NE(r.out.find(want), std::string::npos) << want;
  r = run({"--version"});
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out.rfind("pdrctl ", 0), 0u) << r.out;
}

// ---- exit status 1: refused -----------------------------------------------------------------------

TEST_F(PdrctlTest, ARefusalIsExitStatus1WithTheDaemonsCodeAndMessage) {
  FakePdrd server(sock(), [](const json& req) {
    if (req["cmd"] == "set-reference")
      return FakePdrd::Answer{{test::error_line(req, "out_of_range", "outside [min, max]: [-5, 5]")}};
    if (req["cmd"] == "retuner")
      return FakePdrd::Answer{{test::error_line(req, "no_retuner", "no retuner runs here")}};
    if (req["cmd"] == "subscribe")
      return FakePdrd::Answer{{test::error_line(req, "bad_argument", "rate_hz = 5000: out of range")}};
    // busy: what the server sends a client beyond max_clients, without an id, then closes
    return FakePdrd::Answer{{test::error_line(json::object(), "busy", "too many clients (16); try again later")}, true};
  });
  Outcome r = run({"--socket", sock(), "set-reference", "9"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("out_of_range"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("outside [min, max]: [-5, 5]"), std::string::npos) << r.err;
  EXPECT_EQ(r.out, "");
  r = run({"--socket", sock(), "--json", "set-reference", "9"});
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(json::parse(r.out)["error"]["code"], "out_of_range") << "--json: the reply on stdout too";
  r = run({"--socket", sock(), "retuner", "freeze"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("no_retuner"), std::string::npos) << r.err;
  r = run({"--socket", sock(), "status"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("busy: too many clients"), std::string::npos) << r.err;
  r = run({"--socket", sock(), "record", file("x.csv"), "--rate-hz", "5000"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("bad_argument"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(file("x.csv"))) << "a refused subscription leaves no file";
}

TEST_F(PdrctlTest, BusyAtConnectIsARefusalWhateverTheOrderOfCloseAndRequest) {
  // pdrd accepts a client beyond max_clients, sends it one id-less busy line and closes it: the
  // request may then fail to go out (EPIPE), or go out and be answered by EOF; either way that
  // line is the answer.
  FakePdrd server(sock(), happy, {}, test::error_line(json::object(), "busy", "too many clients (16); try again later"),
                  true);
  for (int i = 0; i < 10; ++i) {
    const Outcome r = run({"--socket", sock(), i % 2 == 0 ? "status" : "enable"});
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_NE(r.err.find("busy: too many clients (16)"), std::string::npos) << r.err;
  }
}

// ---- exit status 2: usage -------------------------------------------------------------------------

TEST_F(PdrctlTest, UsageErrorsAreExitStatus2AndConnectNowhere) {
  FakePdrd server(sock(), happy);
  const std::vector<std::vector<std::string>> cases = {
      {},
      {"frobnicate"},
      {"status", "extra"},
      {"set-reference"},
      {"set-reference", "abc"},
      {"set-reference", "nan"},
      {"set-reference", "1e999"},
      {"set-reference", "1", "2"},
      {"retuner"},
      {"retuner", "explode"},
      {"record"},
      {"record", "a.csv", "b.csv"},
      {"record", "a.csv", "--rate-hz", "0"},
      {"record", "a.csv", "--duration-s", "-1"},
      {"record", "0", "a.csv"},
      {"record", "-5", "a.csv"},
      {"record", "5x", "a.csv"},
      {"record", "min", "a.csv"},
      {"record", "2e9", "a.csv"},
      {"record", "10", "a.csv", "--duration-s", "10"},
      {"record", "1", "2", "a.csv"},
      {"watch", "--rate-hz", "2"},
      {"watch", "--window-s", "0"},
      {"status", "--rate-hz", "10"},
      {"status", "--duration-s", "10"},
      {"--timeout-s", "-1", "status"},
      {"--timeout-s", "x", "status"},
      {"--timeout-s"},
      {"--bogus", "status"},
      {"-x", "status"},
      {"--json=1", "status"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> args = {"--socket", sock()};
    args.insert(args.end(), c.begin(), c.end());
    const Outcome r = run(args);
    std::string shown;
    for (const auto& a : c) shown += a + " ";
    EXPECT_EQ(r.status, 2) << shown << ": " << r.err;
    EXPECT_EQ(r.err.rfind("pdrctl: ", 0), 0u) << shown << ": " << r.err;
    EXPECT_NE(r.err.find("--help"), std::string::npos) << shown << ": " << r.err;
  }
  EXPECT_EQ(server.connections(), 0);
}

TEST_F(PdrctlTest, WatchWithoutATerminalIsRefusedWithTheAlternatives) {
  FakePdrd server(sock(), happy);
  const Outcome r = run({"--socket", sock(), "watch"});  // stdout is a file
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("not a terminal"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("pdrctl record"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--json"), std::string::npos) << r.err;
  EXPECT_EQ(server.connections(), 0);
}

TEST_F(PdrctlTest, RecordToAFileThatCannotBeWrittenIsExitStatus2) {
  FakePdrd server(sock(), happy, test::simple_record);
  const Outcome r = run({"--socket", sock(), "record", file("no-dir/x.csv"), "--duration-s", "0.1"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(file("no-dir/x.csv")), std::string::npos) << r.err;
}

// ---- exit status 3: cannot connect ----------------------------------------------------------------

TEST_F(PdrctlTest, NoSocketOrNobodyListeningIsExitStatus3NamingThePath) {
  Outcome r = run({"--socket", sock(), "status"});
  EXPECT_EQ(r.status, 3);
  EXPECT_NE(r.err.find(sock()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no such socket"), std::string::npos) << r.err;
  r = run({"--socket", file("nodir/pdrd.sock"), "status"});
  EXPECT_EQ(r.status, 3);
  EXPECT_NE(r.err.find("directory " + file("nodir") + " does not exist"), std::string::npos) << r.err;
  {
    const int s = ::socket(AF_UNIX, SOCK_STREAM, 0);  // bound, not listening: a stale socket
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::memcpy(addr.sun_path, sock().c_str(), sock().size() + 1);
    ASSERT_EQ(::bind(s, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0);
    r = run({"--socket", sock(), "enable"});
    ::close(s);
  }
  EXPECT_EQ(r.status, 3);
  EXPECT_NE(r.err.find("connection refused: no pdrd is listening"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(sock()), std::string::npos) << r.err;
}

TEST_F(PdrctlTest, PermissionDeniedIsExitStatus3NamingThePathAndTheMode) {
  if (::geteuid() != 0) {
    GTEST_SKIP() << "needs root (to run pdrctl as uid 65534 against a socket chmod'ed 0); not run, not passed";
  }
  FakePdrd server(sock(), happy);
  ASSERT_EQ(::chmod(sock().c_str(), 0), 0);
  const Outcome r = run({"--socket", sock(), "status"}, {}, [] {
    if (::setgroups(0, nullptr) != 0 || ::setgid(kNobody) != 0 || ::setuid(kNobody) != 0) ::_exit(99);
  });
  EXPECT_EQ(r.status, 3) << r.err;
  EXPECT_NE(r.err.find("permission denied"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(sock()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("s---------"), std::string::npos) << "the socket's mode: " << r.err;
  EXPECT_EQ(server.connections(), 0);
  // The same socket, readable and writable by all: nobody connects.
  ASSERT_EQ(::chmod(sock().c_str(), 0666), 0);
  const Outcome ok = run({"--socket", sock(), "enable"}, {}, [] {
    if (::setgroups(0, nullptr) != 0 || ::setgid(kNobody) != 0 || ::setuid(kNobody) != 0) ::_exit(99);
  });
  EXPECT_EQ(ok.status, 0) << ok.err;
}

// ---- exit status 4: timeout, malformed reply ------------------------------------------------------

TEST_F(PdrctlTest, NoReplyWithinTheTimeoutIsExitStatus4) {
  FakePdrd server(sock(), [](const json&) { return FakePdrd::Answer{}; });
  const Outcome r = run({"--socket", sock(), "--timeout-s", "0.3", "status"});
  EXPECT_EQ(r.status, 4) << r.err;
  EXPECT_NE(r.err.find("no reply to 'status'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("within 0.3 s"), std::string::npos) << r.err;
  EXPECT_GE(r.took, 300ms);
  EXPECT_LT(r.took, 10s);
  EXPECT_EQ(server.requests().size(), 1u);
}

TEST_F(PdrctlTest, AMalformedReplyIsExitStatus4) {
  const std::vector<std::pair<FakePdrd::Answer, std::string>> cases = {
      {{{"this is not json\n"}}, "not JSON"},
      {{{"[1,2,3]\n"}}, "not an object"},
      {{{R"({"ok":"yes","id":1})" "\n"}}, "no boolean \"ok\""},
      {{{R"({"ok":true,"id":77})" "\n"}}, "another request"},
      {{{R"({"ok":false,"id":1,"error":{"message":"x"}})" "\n"}}, "no error.code"},
      {{{}, true}, "closed the connection"},
      {{{R"({"ok":true,"id":1)"}, true}, "in the middle of a line"},
  };
  for (const auto& [answer, want] : cases) {
    FakePdrd server(sock(), [answer = answer](const json&) { return answer; });
    const Outcome r = run({"--socket", sock(), "status"});
    EXPECT_EQ(r.status, 4) << want << ": " << r.err;
    EXPECT_NE(r.err.find(want), std::string::npos) << r.err;
  }
}

// ---- record ---------------------------------------------------------------------------------------

TEST_F(PdrctlTest, RecordWritesTheTraceHeaderAndRowsInPdrdsFormats) {
  // Two hand-made records, then the simple stream; the rows of the first two worked out by hand
  // from TraceWriter's formats (%.6f,%.6g,%.6g,%.6g,%.4f,%.6g,%.6g,%.6g,%.6g,%u,%u,%.1f,%.1f).
  FakePdrd server(sock(), [](const json& req) {
    FakePdrd::Answer a = happy(req);
    a.lines.push_back(test::record_line("0.004", "1.5", "1.49873456", "-0.25", "12.345678", "0.0012654321", "-0.0",
                                        "1e-07", "3.4658", "5", "17", "12.375", "3"));
    a.lines.push_back(test::record_line("0.008", "-1e+300", "null", "0", "-100", "2.5e-310", "7", "-7", "0",
                                        "4294967295", "0", "-3.5", "1000000"));
    return a;
  }, test::simple_record);
  const std::string out = file("trace.csv");
  const Outcome r = run({"--socket", sock(), "record", out, "--duration-s", "0.5"});
  EXPECT_EQ(r.status, 0) << r.err;
  const std::vector<std::string> rows = lines_of(read_file(out));
  ASSERT_GE(rows.size(), 3u);
  EXPECT_EQ(rows[0], "t_s,r,y,u,spool_percent,e,y_3,u_2,tau_s,faults,flags,wake_latency_us,exec_us");
  EXPECT_EQ(rows[1], "0.004000,1.5,1.49873,-0.25,12.3457,0.00126543,-0,1e-07,3.4658,5,17,12.4,3.0");
  EXPECT_EQ(rows[2], "0.008000,-1e+300,nan,0,-100.0000,2.5e-310,7,-7,0,4294967295,0,-3.5,1000000.0");
  // The stream: t_s = 0.01 (n + 1); --duration-s 0.5 from the first row's 0.004 keeps t_s < 0.504.
  ASSERT_EQ(rows.size(), 3u + 50u) << read_file(out);
  EXPECT_EQ(rows[3], "0.010000,1.5,1.25,0.5,3.1250,0.25,0,0,0,1,16,12.5,3.5");
  EXPECT_EQ(rows.back().substr(0, 9), "0.500000,");
  EXPECT_NE(r.out.find("52 rows written to " + out), std::string::npos) << r.out;
}

TEST_F(PdrctlTest, RecordToStdoutAndAsJsonLines) {
  FakePdrd server(sock(), happy, test::simple_record);
  Outcome r = run({"--socket", sock(), "record", "-", "--duration-s", "0.1"});
  EXPECT_EQ(r.status, 0) << r.err;
  std::vector<std::string> rows = lines_of(r.out);
  ASSERT_EQ(rows.size(), 11u) << r.out;
  EXPECT_EQ(rows[0] + "\n", kCsvHeader);
  EXPECT_NE(r.err.find("10 rows written to stdout"), std::string::npos) << "the count on stderr: " << r.err;
  r = run({"--socket", sock(), "--json", "record", "-", "--duration-s", "0.05"});
  EXPECT_EQ(r.status, 0) << r.err;
  rows = lines_of(r.out);
  ASSERT_EQ(rows.size(), 5u) << r.out;
  EXPECT_EQ(rows[0] + "\n", test::simple_record(0)) << "the record lines as pdrd sent them";
}

TEST_F(PdrctlTest, RecordWithoutARateAsksTheLoopsRateAndTakesEveryCycle) {
  // pdr-report's integral metrics sum rows times Ts: one row per cycle, so the loop's rate.
  {
    FakePdrd server(sock(), happy, test::simple_record);
    const Outcome r = run({"--socket", sock(), "record", file("out.csv"), "--duration-s", "0.05"});
    EXPECT_EQ(r.status, 0) << r.err;
    const auto reqs = server.requests();
    ASSERT_EQ(reqs.size(), 2u);
    EXPECT_EQ(reqs[0]["cmd"], "status");
    EXPECT_EQ(reqs[1]["cmd"], "subscribe");
    EXPECT_EQ(reqs[1]["rate_hz"], test::sample_status()["rate_hz"]) << reqs[1];
  }
  // A status without a usable rate_hz is a protocol error (exit 4), a refused one a refusal (1).
  for (const json& rate : {json(nullptr), json("250"), json(0), json(-5)}) {
    FakePdrd server(sock(), [&rate](const json& req) {
      if (req.value("cmd", "") != "status") return happy(req);
      json st = test::sample_status();
      st["rate_hz"] = rate;
      return FakePdrd::Answer{{test::ok_line(req, st)}};
    });
    const Outcome r = run({"--socket", sock(), "record", file("out.csv"), "--duration-s", "0.05"});
    EXPECT_EQ(r.status, 4) << rate << ": " << r.err;
    EXPECT_NE(r.err.find("rate_hz"), std::string::npos) << r.err;
    EXPECT_EQ(server.requests().size(), 1u) << "no subscription";
  }
  FakePdrd server(sock(), [](const json& req) {
    return FakePdrd::Answer{{test::error_line(req, "internal", "status failed")}};
  });
  const Outcome r = run({"--socket", sock(), "record", file("out.csv")});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("status failed"), std::string::npos) << r.err;
}

TEST_F(PdrctlTest, RecordTakesTheDurationAsATimeSpanBeforeTheFile) {
  // `record DURATION FILE`: a plain number is seconds, like --duration-s.
  {
    FakePdrd server(sock(), happy, test::simple_record);
    for (const std::string d : {"0.1", "0.1s"}) {
      const Outcome r = run({"--socket", sock(), "record", d, "-"});
      EXPECT_EQ(r.status, 0) << d << ": " << r.err;
      EXPECT_EQ(lines_of(r.out).size(), 11u) << d << ": header and t_s = 0.01 ... 0.10\n" << r.out;
    }
  }
  // Minutes: records 10 s apart (t_s = 10, 20, ...), 2 min from the first keeps t_s < 130.
  FakePdrd server(sock(), happy, [](std::uint64_t n) {
    return test::record_line(std::to_string(10 * (n + 1)), "1.5", "1.25", "0.5", "3.125", "0.25", "0", "0", "0", "1",
                             "16", "12.5", "3.5");
  });
  for (const std::string d : {"2min", "2m"}) {
    const Outcome r = run({"--socket", sock(), "record", d, "-"});
    EXPECT_EQ(r.status, 0) << d << ": " << r.err;
    const std::vector<std::string> rows = lines_of(r.out);
    ASSERT_EQ(rows.size(), 13u) << d << ": header and t_s = 10 ... 120\n" << r.out;
    EXPECT_EQ(rows.back().substr(0, 11), "120.000000,") << d;
  }
}

TEST_F(PdrctlTest, RecordStopsCleanlyAtSigintAndFlushes) {
  std::atomic<int> sent{0};
  FakePdrd server(sock(), happy, [&sent](std::uint64_t n) {
    ++sent;
    return n < 30 ? test::simple_record(n) : std::string();  // 30 records, then silence
  });
  const std::string out = file("int.csv");
  pdr::test::ChildProcess p({PDRCTL_EXE, "--socket", sock(), "--timeout-s", "60", "record", out});
  const auto deadline = Clock::now() + kHang;
  while (sent.load() < 60 && Clock::now() < deadline) std::this_thread::sleep_for(10ms);
  p.signal(SIGINT);
  EXPECT_EQ(p.wait(std::chrono::duration_cast<std::chrono::milliseconds>(kHang)), 0) << p.err();
  EXPECT_EQ(lines_of(read_file(out)).size(), 31u) << read_file(out);
  EXPECT_NE(p.out().find("30 rows written"), std::string::npos) << p.out();
}

TEST_F(PdrctlTest, RecordKeepsItsRowsWhenTheConnectionIsLostAndExits4) {
  FakePdrd server(sock(), [](const json& req) {
    FakePdrd::Answer a = happy(req);
    a.stream = false;
    for (std::uint64_t n = 0; n < 7; ++n) a.lines.push_back(test::simple_record(n));
    a.close = true;
    return a;
  });
  const std::string out = file("lost.csv");
  const Outcome r = run({"--socket", sock(), "record", out, "--rate-hz", "100"});
  EXPECT_EQ(r.status, 4) << r.err;
  EXPECT_NE(r.err.find("closed the connection"), std::string::npos) << r.err;
  EXPECT_EQ(lines_of(read_file(out)).size(), 8u);
  EXPECT_NE(r.out.find("7 rows written"), std::string::npos) << r.out;
}

TEST_F(PdrctlTest, RecordWithoutRecordsTimesOutWithExit4) {
  FakePdrd server(sock(), happy);  // subscribes, sends nothing
  const Outcome r = run({"--socket", sock(), "--timeout-s", "0.3", "record", file("none.csv"), "--rate-hz", "100"});
  EXPECT_EQ(r.status, 4) << r.err;
  EXPECT_NE(r.err.find("no record from pdrd within 0.31 s"), std::string::npos) << r.err;  // 0.3 s and 1/100 Hz
  EXPECT_EQ(read_file(file("none.csv")), std::string(kCsvHeader));
}

TEST_F(PdrctlTest, AMalformedRecordIsExit4) {
  FakePdrd server(sock(), happy, [](std::uint64_t) { return std::string(R"({"record":{"t_s":1,"r":"x"}})" "\n"); });
  const Outcome r = run({"--socket", sock(), "record", file("bad.csv")});
  EXPECT_EQ(r.status, 4) << r.err;
  EXPECT_NE(r.err.find("malformed record"), std::string::npos) << r.err;
}

// ---- watch ----------------------------------------------------------------------------------------

TEST_F(PdrctlTest, WatchJsonStreamsTheRecordLinesUntilSigint) {
  FakePdrd server(sock(), happy, test::simple_record);
  pdr::test::ChildProcess p({PDRCTL_EXE, "--socket", sock(), "--json", "watch"});
  std::this_thread::sleep_for(500ms);
  p.signal(SIGINT);
  EXPECT_EQ(p.wait(std::chrono::duration_cast<std::chrono::milliseconds>(kHang)), 0) << p.err();
  const std::vector<std::string> rows = lines_of(p.out());
  ASSERT_GE(rows.size(), 5u);
  for (std::size_t i = 0; i < rows.size(); ++i) EXPECT_EQ(rows[i] + "\n", test::simple_record(i));
}

/// pdrctl on a pseudo-terminal of `cols` x `rows`, its stderr in a file.
class PtyChild {
 public:
  PtyChild(const std::vector<std::string>& args, int cols, int rows, std::string err_path) : err_path_(std::move(err_path)) {
    winsize ws{};
    ws.ws_col = static_cast<unsigned short>(cols);
    ws.ws_row = static_cast<unsigned short>(rows);
    int slave = -1;
    if (::openpty(&master_, &slave, nullptr, nullptr, &ws) != 0) throw std::system_error(errno, std::generic_category(), "openpty");
    std::vector<std::string> argv = pdrctl_argv(args);
    pid_ = ::fork();
    if (pid_ == 0) {
      ::setsid();
      ::ioctl(slave, TIOCSCTTY, 0);
      ::dup2(slave, STDIN_FILENO);
      ::dup2(slave, STDOUT_FILENO);
      const int e = ::open(err_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(e, STDERR_FILENO);
      ::close(master_);
      ::close(slave);
      std::vector<char*> a;
      for (std::string& s : argv) a.push_back(s.data());
      a.push_back(nullptr);
      ::execv(a[0], a.data());
      ::_exit(127);
    }
    ::close(slave);
    ::fcntl(master_, F_SETFL, O_NONBLOCK);
  }
  ~PtyChild() {
    if (pid_ > 0 && !status_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(master_);
  }
  /// Reads the terminal's output until `done(output)` or `timeout`; true if done.
  bool read_until(const std::function<bool(const std::string&)>& done, Clock::duration timeout) {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      if (done(out_)) return true;
      if (Clock::now() >= deadline) return false;
      pollfd p{master_, POLLIN, 0};
      ::poll(&p, 1, 20);
      char buf[65536];
      const ssize_t n = ::read(master_, buf, sizeof buf);
      if (n > 0) out_.append(buf, static_cast<std::size_t>(n));
      else if (n < 0 && errno == EIO && exited()) return done(out_);  // the child is gone
    }
  }
  void key(char c) { [[maybe_unused]] const ssize_t n = ::write(master_, &c, 1); }
  void resize(int cols, int rows) {
    winsize ws{};
    ws.ws_col = static_cast<unsigned short>(cols);
    ws.ws_row = static_cast<unsigned short>(rows);
    ::ioctl(master_, TIOCSWINSZ, &ws);  // the kernel sends SIGWINCH to the terminal's foreground group
  }
  void signal(int sig) { ::kill(pid_, sig); }
  bool exited() {
    if (status_) return true;
    int st = 0;
    if (::waitpid(pid_, &st, WNOHANG) == pid_) status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return status_.has_value();
  }
  std::optional<int> wait(Clock::duration timeout) {
    read_until([this](const std::string&) { return exited(); }, timeout);
    drain();
    return status_;
  }
  /// Reads what is left in the terminal's buffer (after the child ended).
  void drain() {
    char buf[65536];
    for (;;) {
      const ssize_t n = ::read(master_, buf, sizeof buf);
      if (n <= 0) return;
      out_.append(buf, static_cast<std::size_t>(n));
    }
  }
  const std::string& out() const { return out_; }
  std::string err() const { return read_file(err_path_); }

 private:
  int master_ = -1;
  pid_t pid_ = -1;
  std::optional<int> status_;
  std::string out_;
  std::string err_path_;
};

std::size_t count_of(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (auto at = s.find(what); at != std::string::npos; at = s.find(what, at + what.size())) ++n;
  return n;
}

const std::string kEnter = "\x1b[?1049h\x1b[?25l";  // alternate screen, cursor hidden
const std::string kLeave = "\x1b[?25h\x1b[?1049l";  // cursor shown, normal screen

TEST_F(PdrctlTest, WatchOnATerminalDrawsRefreshesResizesAndRestoresOnQ) {
  FakePdrd server(sock(), happy, test::simple_record);
  PtyChild p({"--socket", sock(), "watch", "--window-s", "2"}, 100, 30, file("watch.err"));
  ASSERT_TRUE(p.read_until([](const std::string& o) { return o.find("pdrd controlling") != std::string::npos; }, kHang))
      << p.out() << p.err();
  EXPECT_EQ(p.out().rfind(kEnter, 0), 0u) << "starts on the alternate screen with the cursor hidden";
  const std::string& o = p.out();
  EXPECT_NE(o.find("faults: EncoderStale"), std::string::npos) << "faults from the record bits";
  EXPECT_NE(o.find("y 1.25"), std::string::npos);
  EXPECT_NE(o.find("-- r (.) and y (o), last 2 s"), std::string::npos);
  EXPECT_NE(o.find("-- u (+)"), std::string::npos);
  // 100 columns: the axis is the label column, '+' and 90 '-'.
  EXPECT_NE(o.find(std::string(kPlotLabelWidth, ' ') + "+" + std::string(90, '-') + "\x1b[K"), std::string::npos);
  // At least 5 frames a second (each frame starts with the cursor going home).
  const std::size_t frames = count_of(p.out(), "\x1b[H");
  p.read_until([](const std::string&) { return false; }, 2s);  // reading all the while: a full pty would block pdrctl
  EXPECT_GE(count_of(p.out(), "\x1b[H") - frames, 10u) << "frames in 2 s";
  EXPECT_GE(server.connections(), 2) << "the status comes over a second connection";
  // Resize: the next frames are 60 columns wide.
  const std::size_t before = p.out().size();
  p.resize(60, 20);
  const std::string axis60 = std::string(kPlotLabelWidth, ' ') + "+" + std::string(50, '-') + "\x1b[K";
  EXPECT_TRUE(p.read_until([&](const std::string& s) { return s.find(axis60, before) != std::string::npos; }, kHang))
      << "no 60-column frame after SIGWINCH";
  // q: exit 0, the terminal restored.
  p.key('q');
  EXPECT_EQ(p.wait(kHang), 0) << p.err();
  EXPECT_EQ(p.out().substr(p.out().size() - kLeave.size()), kLeave) << "ends with the screen and cursor restored";
}

TEST_F(PdrctlTest, WatchRestoresTheTerminalOnSigintAndSigterm) {
  for (const int sig : {SIGINT, SIGTERM}) {
    FakePdrd server(sock(), happy, test::simple_record);
    PtyChild p({"--socket", sock(), "watch"}, 80, 24, file("watch.err"));
    ASSERT_TRUE(p.read_until([](const std::string& o) { return o.find("y 1.25") != std::string::npos; }, kHang))
        << p.out() << p.err();
    p.signal(sig);
    EXPECT_EQ(p.wait(kHang), 0) << p.err();
    EXPECT_EQ(p.out().substr(p.out().size() - kLeave.size()), kLeave);
  }
}

TEST_F(PdrctlTest, WatchLosingTheSubscriptionRestoresTheTerminalAndExits4) {
  FakePdrd server(sock(), [](const json& req) {
    FakePdrd::Answer a = happy(req);
    if (req["cmd"] == "subscribe") {
      a.stream = false;
      a.lines.push_back(test::simple_record(0));
      a.close = true;
    }
    return a;
  });
  PtyChild p({"--socket", sock(), "watch"}, 80, 24, file("watch.err"));
  EXPECT_EQ(p.wait(kHang), 4) << p.err();
  EXPECT_EQ(p.out().substr(p.out().size() - kLeave.size()), kLeave);
  EXPECT_NE(p.err().find("closed the connection"), std::string::npos) << p.err();
}

}  // namespace
}  // namespace pdr::ctl

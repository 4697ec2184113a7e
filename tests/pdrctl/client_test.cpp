// pdrctl's client (tools/pdrctl/client.hpp) in-process, against the fake daemon of fake_pdrd.hpp
// (a real AF_UNIX socket, a thread answering canned lines): the request line it sends, how it tells
// a reply from a record and from another request's reply, the deadline, and what it says when it
// cannot connect.
#include "pdrctl/client.hpp"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>

#include <chrono>
#include <cstring>
#include <string>
#include <thread>

#include "pdrctl/fake_pdrd.hpp"

namespace pdr::ctl {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using test::FakePdrd;

Message msg(const std::string& line) { return parse_message(line); }

TEST(PdrctlReply, ClassifiesRepliesRecordsAndBrokenLines) {
  Reply r = to_reply(msg(R"({"ok":true,"id":3,"serial":7})"), 3);
  EXPECT_TRUE(r.ok);
  EXPECT_EQ(r.body["serial"], 7);
  r = to_reply(msg(R"({"ok":false,"id":3,"error":{"code":"out_of_range","message":"outside"}})"), 3);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.code, "out_of_range");
  EXPECT_EQ(r.message, "outside");
  // The server's connection-level errors carry no id (busy at connect, too_long, the timeouts).
  r = to_reply(msg(R"J({"ok":false,"error":{"code":"busy","message":"too many clients (16)"}})J"), 1);
  EXPECT_EQ(r.code, "busy");
  EXPECT_THROW(to_reply(msg(R"({"ok":true})"), 1), ProtocolError) << "a success must echo the id";
  EXPECT_THROW(to_reply(msg(R"({"ok":true,"id":2})"), 1), ProtocolError) << "another request's reply";
  EXPECT_THROW(to_reply(msg(R"({"ok":"yes","id":1})"), 1), ProtocolError);
  EXPECT_THROW(to_reply(msg(R"({"id":1})"), 1), ProtocolError);
  EXPECT_THROW(to_reply(msg(R"({"ok":false,"id":1,"error":"no"})"), 1), ProtocolError);
  EXPECT_THROW(to_reply(msg(R"({"record":{"t_s":1}})"), 1), ProtocolError);
  EXPECT_TRUE(msg(R"({"record":{"t_s":1}})").is_record());
  EXPECT_THROW(msg("not json"), ProtocolError);
  EXPECT_THROW(msg("[1,2]"), ProtocolError);
  EXPECT_THROW(msg("42"), ProtocolError);
  EXPECT_EQ(error_of(msg(R"({"ok":false,"error":{"code":"idle_timeout","message":"no request"}})")),
            std::string("idle_timeout: no request"));
  EXPECT_EQ(error_of(msg(R"({"ok":true,"id":1})")), std::nullopt);
}

class PdrctlClientTest : public ::testing::Test {
 protected:
  std::string path() const { return (dir_.path() / "pdrd.sock").string(); }
  test::TempDir dir_{"pdrctl_client_test"};
};

TEST_F(PdrctlClientTest, SendsOneRequestLineWithCmdArgumentsAndAnIdAndReadsItsReplyPastRecords) {
  FakePdrd server(path(), [](const json& req) {
    return FakePdrd::Answer{{R"({"record":{"t_s":1}})" "\n", test::ok_line(req, {{"serial", 9}})}};
  });
  const auto deadline = Clock::now() + 10s;
  Connection c(server.path(), deadline);
  const Reply r = c.call("set-reference", json{{"value", -2.5}}, deadline);
  EXPECT_TRUE(r.ok);
  EXPECT_EQ(r.body["serial"], 9);
  const Reply r2 = c.call("enable", json(), deadline);
  EXPECT_TRUE(r2.ok);
  const auto reqs = server.requests();
  ASSERT_EQ(reqs.size(), 2u);
  EXPECT_EQ(reqs[0], (json{{"cmd", "set-reference"}, {"value", -2.5}, {"id", 1}}));
  EXPECT_EQ(reqs[1], (json{{"cmd", "enable"}, {"id", 2}}));
}

TEST_F(PdrctlClientTest, ANextWithAPastDeadlineDoesNotWaitAndACallTimesOut) {
  FakePdrd server(path(), [](const json&) { return FakePdrd::Answer{}; });  // never answers
  Connection c(server.path(), Clock::now() + 10s);
  auto t0 = Clock::now();
  EXPECT_EQ(c.next(Clock::time_point{}), std::nullopt);
  EXPECT_LT(Clock::now() - t0, 1s);
  t0 = Clock::now();
  EXPECT_THROW(c.call("status", json(), Clock::now() + 200ms), TimeoutError);
  const auto took = Clock::now() - t0;
  EXPECT_GE(took, 200ms);
  EXPECT_LT(took, 5s);
}

TEST_F(PdrctlClientTest, AClosedConnectionAndAHalfLineAreProtocolErrors) {
  FakePdrd server(path(), [](const json&) { return FakePdrd::Answer{{R"({"ok":tr)"}, true}; });
  Connection c(server.path(), Clock::now() + 10s);
  try {
    c.call("status", json(), Clock::now() + 10s);
    ADD_FAILURE() << "no error";
  } catch (const TimeoutError& e) {
    ADD_FAILURE() << "a timeout instead of the closed connection: " << e.what();
  } catch (const ProtocolError& e) {
    EXPECT_NE(std::string(e.what()).find("closed the connection in the middle of a line"), std::string::npos)
        << e.what();
  }
}

TEST_F(PdrctlClientTest, ConnectErrorsSayWhichAndThePath) {
  const auto expect_error = [](const std::string& p, const std::string& want) {
    try {
      Connection c(p, Clock::now() + 1s);
      ADD_FAILURE() << "connected to " << p;
    } catch (const ConnectError& e) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  };
  expect_error(path(), "no such socket");
  expect_error((dir_.path() / "no-dir" / "pdrd.sock").string(), "does not exist");
  expect_error("/tmp/" + std::string(120, 'x'), "at most 107");
  {  // a socket bound but not listening: what a pdrd that died leaves behind
    const int s = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::memcpy(addr.sun_path, path().c_str(), path().size() + 1);
    ASSERT_EQ(::bind(s, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0);
    expect_error(path(), "no pdrd is listening");
    ::close(s);
    ::unlink(path().c_str());
  }
  {
    std::FILE* f = std::fopen(path().c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fclose(f);
    expect_error(path(), "not a socket");
  }
}

}  // namespace
}  // namespace pdr::ctl

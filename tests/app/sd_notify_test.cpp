// SdNotifier against a real AF_UNIX datagram listener (the service manager's end), both at a
// filesystem path and in the abstract namespace: the exact datagrams, the environment parsing
// ($NOTIFY_SOCKET, $WATCHDOG_USEC, $WATCHDOG_PID) and the failure paths (no listener, full queue).
#include "app/sd_notify.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#include "support/notify_listener.hpp"

namespace pdr::app {
namespace {

using namespace std::chrono_literals;
using pdr::test::NotifyListener;

// A datagram on an AF_UNIX socket is queued when sendmsg returns, so these waits never wait in a
// passing run: the bound only ends a hang (on a loaded host, 2 s could be a margin).
constexpr auto kTimeout = 30000ms;

/// Voluntary context switches of the calling thread so far: a call that blocks sleeps, and each
/// sleep is one; preemption by other work (a loaded host) counts elsewhere (ru_nivcsw).
long voluntary_switches() {
  rusage ru{};
  ::getrusage(RUSAGE_THREAD, &ru);
  return ru.ru_nvcsw;
}

/// Sets (or, with nullptr, unsets) an environment variable for the scope and restores it after.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    if (value != nullptr) {
      ::setenv(name, value, 1);
    } else {
      ::unsetenv(name);
    }
  }
  ~ScopedEnv() {
    if (old_) {
      ::setenv(name_, old_->c_str(), 1);
    } else {
      ::unsetenv(name_);
    }
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

/// The environment systemd would set, all three variables given (nullptr: unset).
struct Environment {
  Environment(const char* socket, const char* usec, const char* pid)
      : socket_("NOTIFY_SOCKET", socket), usec_("WATCHDOG_USEC", usec), pid_("WATCHDOG_PID", pid) {}
  ScopedEnv socket_, usec_, pid_;
};

std::string own_pid() { return std::to_string(::getpid()); }

/// Counts SIGPIPE deliveries while it lives.
class SigpipeCounter {
 public:
  SigpipeCounter() {
    count_.store(0);
    struct sigaction sa {};
    sa.sa_handler = [](int) { count_.fetch_add(1); };
    sigemptyset(&sa.sa_mask);
    ::sigaction(SIGPIPE, &sa, &old_);
  }
  ~SigpipeCounter() { ::sigaction(SIGPIPE, &old_, nullptr); }
  SigpipeCounter(const SigpipeCounter&) = delete;
  SigpipeCounter& operator=(const SigpipeCounter&) = delete;
  static int count() { return count_.load(); }

 private:
  static_assert(std::atomic<int>::is_always_lock_free);  // async-signal-safe
  static inline std::atomic<int> count_{0};
  struct sigaction old_ {};
};

TEST(SdNotifierTest, ReadySendsReadyAndStatus) {
  NotifyListener listener;
  SdNotifier notifier(listener.path());
  ASSERT_TRUE(notifier.enabled());
  EXPECT_TRUE(notifier.ready("running at 1000 Hz"));
  EXPECT_EQ(notifier.last_error(), 0);
  EXPECT_EQ(listener.receive(kTimeout), "READY=1\nSTATUS=running at 1000 Hz");
}

TEST(SdNotifierTest, StatusSendsOneStatusLine) {
  NotifyListener listener;
  SdNotifier notifier(listener.path());
  EXPECT_TRUE(notifier.status("cycle 1 ms, overruns 0"));
  EXPECT_EQ(listener.receive(kTimeout), "STATUS=cycle 1 ms, overruns 0");
}

TEST(SdNotifierTest, StatusCannotInjectAnotherAssignment) {
  NotifyListener listener;
  SdNotifier notifier(listener.path());
  EXPECT_TRUE(notifier.status("two\nREADY=1\r\nlines"));
  EXPECT_EQ(listener.receive(kTimeout), "STATUS=two READY=1  lines");
}

TEST(SdNotifierTest, WatchdogSendsWatchdog) {
  NotifyListener listener;
  SdNotifier notifier(listener.path(), 2s);
  EXPECT_TRUE(notifier.watchdog());
  EXPECT_EQ(listener.receive(kTimeout), "WATCHDOG=1");
}

TEST(SdNotifierTest, StoppingSendsStoppingAndStatus) {
  NotifyListener listener;
  SdNotifier notifier(listener.path());
  EXPECT_TRUE(notifier.stopping("SIGTERM: valve in safe state"));
  EXPECT_EQ(listener.receive(kTimeout), "STOPPING=1\nSTATUS=SIGTERM: valve in safe state");
}

TEST(SdNotifierTest, ReloadingSendsMonotonicTime) {
  NotifyListener listener;
  SdNotifier notifier(listener.path());
  timespec before{};
  ::clock_gettime(CLOCK_MONOTONIC, &before);
  EXPECT_TRUE(notifier.reloading("SIGHUP: reloading tuning"));
  timespec after{};
  ::clock_gettime(CLOCK_MONOTONIC, &after);
  const auto text = listener.receive(kTimeout);
  ASSERT_TRUE(text);
  const auto usec = pdr::test::notify_field(*text, "MONOTONIC_USEC");
  ASSERT_TRUE(usec) << *text;
  EXPECT_EQ(*text, "RELOADING=1\nMONOTONIC_USEC=" + *usec + "\nSTATUS=SIGHUP: reloading tuning");
  const auto to_us = [](const timespec& t) {
    return static_cast<std::uint64_t>(t.tv_sec) * 1000000U + static_cast<std::uint64_t>(t.tv_nsec) / 1000U;
  };
  const std::uint64_t sent = std::stoull(*usec);
  EXPECT_LE(to_us(before), sent);
  EXPECT_GE(to_us(after), sent);
}

TEST(SdNotifierTest, NotifySendsTheMessageUnchanged) {
  NotifyListener listener;
  SdNotifier notifier(listener.path());
  EXPECT_TRUE(notifier.notify("EXTEND_TIMEOUT_USEC=5000000\nSTATUS=waiting for can0"));
  EXPECT_EQ(listener.receive(kTimeout), "EXTEND_TIMEOUT_USEC=5000000\nSTATUS=waiting for can0");
}

TEST(SdNotifierTest, SendsEveryNotificationInOrder) {
  NotifyListener listener;
  SdNotifier notifier(listener.path(), 2s);
  EXPECT_TRUE(notifier.ready("up"));
  EXPECT_TRUE(notifier.watchdog());
  EXPECT_TRUE(notifier.status("busy"));
  EXPECT_TRUE(notifier.watchdog());
  EXPECT_TRUE(notifier.stopping("down"));
  EXPECT_EQ(listener.receive(kTimeout), "READY=1\nSTATUS=up");
  EXPECT_EQ(listener.receive(kTimeout), "WATCHDOG=1");
  EXPECT_EQ(listener.receive(kTimeout), "STATUS=busy");
  EXPECT_EQ(listener.receive(kTimeout), "WATCHDOG=1");
  EXPECT_EQ(listener.receive(kTimeout), "STOPPING=1\nSTATUS=down");
  EXPECT_EQ(listener.receive(50ms), std::nullopt);
}

TEST(SdNotifierTest, ReachesAnAbstractSocket) {
  NotifyListener listener(NotifyListener::Namespace::Abstract);
  ASSERT_EQ(listener.path().front(), '@');
  SdNotifier notifier(listener.path());
  EXPECT_TRUE(notifier.ready("abstract"));
  EXPECT_EQ(listener.receive(kTimeout), "READY=1\nSTATUS=abstract");
  EXPECT_TRUE(notifier.watchdog());
  EXPECT_EQ(listener.receive(kTimeout), "WATCHDOG=1");
  EXPECT_TRUE(notifier.stopping("bye"));
  EXPECT_EQ(listener.receive(kTimeout), "STOPPING=1\nSTATUS=bye");
}

TEST(SdNotifierTest, AcceptsTheLongestAbstractName) {
  NotifyListener listener("@" + std::string(sizeof(sockaddr_un::sun_path) - 1, 'x'));
  SdNotifier notifier(listener.path());
  EXPECT_TRUE(notifier.watchdog());
  EXPECT_EQ(listener.receive(kTimeout), "WATCHDOG=1");
}

TEST(SdNotifierTest, FromEnvironmentUsesNotifySocketPath) {
  NotifyListener listener;
  Environment env(listener.path().c_str(), nullptr, nullptr);
  SdNotifier notifier = SdNotifier::from_environment();
  ASSERT_TRUE(notifier.enabled());
  EXPECT_EQ(notifier.socket_path(), listener.path());
  EXPECT_EQ(notifier.watchdog_interval(), 0us);
  EXPECT_TRUE(notifier.ready("from env"));
  EXPECT_EQ(listener.receive(kTimeout), "READY=1\nSTATUS=from env");
}

TEST(SdNotifierTest, FromEnvironmentUsesAbstractNotifySocket) {
  NotifyListener listener(NotifyListener::Namespace::Abstract);
  Environment env(listener.path().c_str(), "1000000", own_pid().c_str());
  SdNotifier notifier = SdNotifier::from_environment();
  EXPECT_EQ(notifier.watchdog_interval(), 1s);
  EXPECT_TRUE(notifier.watchdog());
  EXPECT_EQ(listener.receive(kTimeout), "WATCHDOG=1");
}

TEST(SdNotifierTest, SenderIsThisProcessEvenFromAnotherThread) {
  // NotifyAccess=main accepts a thread of the main process: the kernel reports the thread group id.
  NotifyListener listener;
  SdNotifier notifier(listener.path(), 2s);
  bool sent = false;
  std::thread supervisor([&] { sent = notifier.watchdog(); });
  supervisor.join();
  EXPECT_TRUE(sent);
  const auto d = listener.receive_datagram(kTimeout);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->text, "WATCHDOG=1");
  EXPECT_EQ(d->sender_pid, ::getpid());
  EXPECT_EQ(d->sender_uid, ::getuid());
}

TEST(SdNotifierTest, WatchdogUsecWithoutPidIsOurs) {
  NotifyListener listener;
  Environment env(listener.path().c_str(), "2000000", nullptr);
  EXPECT_EQ(SdNotifier::from_environment().watchdog_interval(), 2s);
}

TEST(SdNotifierTest, WatchdogPidOfThisProcessKeepsTheWatchdog) {
  NotifyListener listener;
  Environment env(listener.path().c_str(), "1500000", own_pid().c_str());
  EXPECT_EQ(SdNotifier::from_environment().watchdog_interval(), 1500ms);
}

TEST(SdNotifierTest, WatchdogPidOfAnotherProcessMeansNoWatchdog) {
  NotifyListener listener;
  const std::string other = std::to_string(::getpid() + 1);
  Environment env(listener.path().c_str(), "2000000", other.c_str());
  SdNotifier notifier = SdNotifier::from_environment();
  EXPECT_TRUE(notifier.enabled());  // notifications still go out; only the watchdog is not ours
  EXPECT_EQ(notifier.watchdog_interval(), 0us);
}

TEST(SdNotifierTest, GarbageWatchdogUsecMeansNoWatchdog) {
  NotifyListener listener;
  for (const char* usec : {"", "0", "abc", "12abc", "2000000 ", " 2000000", "-2000000", "+2000000", "2e6",
                           "0x1e8480", "99999999999999999999999"}) {
    Environment env(listener.path().c_str(), usec, nullptr);
    SdNotifier notifier = SdNotifier::from_environment();
    EXPECT_TRUE(notifier.enabled()) << "WATCHDOG_USEC='" << usec << "'";
    EXPECT_EQ(notifier.watchdog_interval(), 0us) << "WATCHDOG_USEC='" << usec << "'";
  }
}

TEST(SdNotifierTest, GarbageWatchdogPidMeansNoWatchdog) {
  NotifyListener listener;
  const std::string padded = " " + own_pid();
  for (const char* pid : {"", "abc", "-1", padded.c_str(), "99999999999999999999999"}) {
    Environment env(listener.path().c_str(), "2000000", pid);
    EXPECT_EQ(SdNotifier::from_environment().watchdog_interval(), 0us) << "WATCHDOG_PID='" << pid << "'";
  }
}

TEST(SdNotifierTest, ParsesWatchdogInterval) {
  const pid_t self = 4242;
  EXPECT_EQ(parse_watchdog_interval("2000000", nullptr, self), 2s);
  EXPECT_EQ(parse_watchdog_interval("1", nullptr, self), 1us);
  EXPECT_EQ(parse_watchdog_interval("2000000", "4242", self), 2s);
  EXPECT_EQ(parse_watchdog_interval("2000000", "4243", self), 0us);
  EXPECT_EQ(parse_watchdog_interval("9223372036854775807", nullptr, self),
            std::chrono::microseconds(9223372036854775807LL));
  EXPECT_EQ(parse_watchdog_interval("9223372036854775808", nullptr, self), 0us);
  EXPECT_EQ(parse_watchdog_interval(nullptr, nullptr, self), 0us);
  EXPECT_EQ(parse_watchdog_interval(nullptr, "4242", self), 0us);
}

TEST(SdNotifierTest, UnsetNotifySocketDisablesEverything) {
  Environment env(nullptr, "2000000", own_pid().c_str());
  SdNotifier notifier = SdNotifier::from_environment();
  EXPECT_FALSE(notifier.enabled());
  EXPECT_EQ(notifier.watchdog_interval(), 0us);  // nobody to send WATCHDOG=1 to
  EXPECT_FALSE(notifier.ready("x"));
  EXPECT_FALSE(notifier.status("x"));
  EXPECT_FALSE(notifier.watchdog());
  EXPECT_FALSE(notifier.reloading("x"));
  EXPECT_FALSE(notifier.stopping("x"));
  EXPECT_FALSE(notifier.notify("READY=1"));
  EXPECT_EQ(notifier.last_error(), 0);  // nothing failed: there is nothing to notify
}

TEST(SdNotifierTest, EmptyNotifySocketDisables) {
  Environment env("", nullptr, nullptr);
  SdNotifier notifier = SdNotifier::from_environment();
  EXPECT_FALSE(notifier.enabled());
  EXPECT_FALSE(notifier.watchdog());
}

TEST(SdNotifierTest, DefaultConstructedIsDisabled) {
  SdNotifier notifier;
  EXPECT_FALSE(notifier.enabled());
  EXPECT_FALSE(notifier.ready("x"));
  EXPECT_EQ(notifier.last_error(), 0);
  EXPECT_EQ(SdNotifier("").enabled(), false);
}

TEST(SdNotifierTest, GoneListenerFailsWithErrnoAndNoSigpipe) {
  SigpipeCounter sigpipe;
  std::string path;
  {
    NotifyListener listener;
    path = listener.path();
  }  // socket file removed
  SdNotifier notifier(path, 2s);
  EXPECT_TRUE(notifier.enabled());
  EXPECT_FALSE(notifier.ready("nobody"));
  EXPECT_EQ(notifier.last_error(), ENOENT);
  EXPECT_FALSE(notifier.watchdog());
  EXPECT_EQ(notifier.last_error(), ENOENT);
  EXPECT_FALSE(notifier.stopping("nobody"));
  EXPECT_EQ(SigpipeCounter::count(), 0);
}

TEST(SdNotifierTest, ClosedListenerFailsWithConnectionRefused) {
  SigpipeCounter sigpipe;
  NotifyListener listener;
  SdNotifier notifier(listener.path());
  EXPECT_TRUE(notifier.status("before"));
  listener.close();  // the socket file stays, nobody reads it
  EXPECT_FALSE(notifier.status("after"));
  EXPECT_EQ(notifier.last_error(), ECONNREFUSED);
  EXPECT_FALSE(notifier.watchdog());
  EXPECT_EQ(notifier.last_error(), ECONNREFUSED);
  EXPECT_EQ(SigpipeCounter::count(), 0);
}

TEST(SdNotifierTest, ClosedAbstractListenerFailsWithConnectionRefused) {
  SigpipeCounter sigpipe;
  NotifyListener listener(NotifyListener::Namespace::Abstract);
  SdNotifier notifier(listener.path());
  listener.close();
  EXPECT_FALSE(notifier.watchdog());
  EXPECT_EQ(notifier.last_error(), ECONNREFUSED);
  EXPECT_EQ(SigpipeCounter::count(), 0);
}

TEST(SdNotifierTest, ReachesAListenerThatComesBack) {
  // The destination is named on every send, so a manager that re-creates its socket is found again.
  NotifyListener first(NotifyListener::Namespace::Abstract);
  const std::string name = first.path();
  SdNotifier notifier(name);
  first.close();
  EXPECT_FALSE(notifier.watchdog());
  NotifyListener second(name);
  EXPECT_TRUE(notifier.watchdog());
  EXPECT_EQ(notifier.last_error(), 0);
  EXPECT_EQ(second.receive(kTimeout), "WATCHDOG=1");
}

TEST(SdNotifierTest, FullQueueFailsWithEagainInsteadOfBlocking) {
  NotifyListener listener;  // never reads
  SdNotifier notifier(listener.path());
  int sent = 0;
  bool failed = false;
  const std::string text(1024, 's');
  const long before = voluntary_switches();
  for (; sent < 1'000'000 && !failed; ++sent) failed = !notifier.status(text);
  const long slept = voluntary_switches() - before;
  EXPECT_TRUE(failed) << "the receive queue never filled after " << sent << " datagrams";
  EXPECT_EQ(notifier.last_error(), EAGAIN);
  EXPECT_LT(slept, 10) << "a send that waited for room would sleep (" << sent << " sends)";
  ASSERT_TRUE(listener.receive(kTimeout));  // room again
  EXPECT_TRUE(notifier.watchdog());
}

TEST(SdNotifierTest, MoveTransfersTheSocket) {
  NotifyListener listener;
  SdNotifier a(listener.path(), 3s);
  SdNotifier b(std::move(a));
  EXPECT_FALSE(a.enabled());  // NOLINT(bugprone-use-after-move): moved-from is defined as disabled
  EXPECT_FALSE(a.watchdog());
  EXPECT_TRUE(b.enabled());
  EXPECT_EQ(b.watchdog_interval(), 3s);
  EXPECT_TRUE(b.watchdog());
  EXPECT_EQ(listener.receive(kTimeout), "WATCHDOG=1");
  SdNotifier c;
  c = std::move(b);
  EXPECT_FALSE(b.enabled());  // NOLINT(bugprone-use-after-move)
  EXPECT_TRUE(c.ready("moved"));
  EXPECT_EQ(listener.receive(kTimeout), "READY=1\nSTATUS=moved");
}

TEST(SdNotifierTest, RejectsMalformedAddresses) {
  EXPECT_THROW(SdNotifier("run/systemd/notify"), std::invalid_argument);
  EXPECT_THROW(SdNotifier("@"), std::invalid_argument);
  EXPECT_THROW(SdNotifier("/" + std::string(sizeof(sockaddr_un::sun_path) - 1, 'p')), std::invalid_argument);
  EXPECT_THROW(SdNotifier("@" + std::string(sizeof(sockaddr_un::sun_path), 'p')), std::invalid_argument);
  EXPECT_THROW(SdNotifier(std::string("/run/a\0b", 8)), std::invalid_argument);
  EXPECT_THROW(SdNotifier("/run/systemd/notify", std::chrono::microseconds(-1)), std::invalid_argument);
  Environment env("vsock:2:1234", nullptr, nullptr);
  EXPECT_THROW(SdNotifier::from_environment(), std::invalid_argument);
}

TEST(SdNotifierTest, AcceptsTheLongestFilesystemPath) {
  const std::string path = "/" + std::string(sizeof(sockaddr_un::sun_path) - 2, 'p');
  SdNotifier notifier(path);  // need not exist: sending later fails with ENOENT, no throw
  EXPECT_TRUE(notifier.enabled());
  EXPECT_FALSE(notifier.watchdog());
  EXPECT_EQ(notifier.last_error(), ENOENT);
}

}  // namespace
}  // namespace pdr::app

#include "support/bounded_cases.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <system_error>

namespace pdr::test {

namespace {

// Child -> parent records: 'B' index (a case begins), 'E' index cpu_us length text (it ended),
// 'D' (all done).
struct Writer {
  int fd;
  void bytes(const void* p, std::size_t n) const {
    const char* c = static_cast<const char*>(p);
    while (n > 0) {
      const ssize_t w = ::write(fd, c, n);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) ::_exit(3);
      c += w;
      n -= static_cast<std::size_t>(w);
    }
  }
  void u64(std::uint64_t v) const { bytes(&v, sizeof v); }
};

// Reads exactly n bytes; false at end of file. A child that makes no progress for this long is
// stuck without spending CPU (a deadlock): then it is killed. Generous on purpose: the CPU budget is
// the bound; this only keeps a blocked child from hanging the test forever.
constexpr int kStuckMs = 600'000;

bool read_exact(int fd, void* p, std::size_t n, bool& stuck) {
  char* c = static_cast<char*>(p);
  while (n > 0) {
    pollfd pfd{fd, POLLIN, 0};
    const int r = ::poll(&pfd, 1, kStuckMs);
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) {
      stuck = true;
      return false;
    }
    const ssize_t got = ::read(fd, c, n);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return false;
    c += got;
    n -= static_cast<std::size_t>(got);
  }
  return true;
}

void set_prof_timer(double s) {
  itimerval t{};
  const double whole = std::floor(s);
  t.it_value.tv_sec = static_cast<time_t>(whole);
  t.it_value.tv_usec = static_cast<suseconds_t>((s - whole) * 1e6);
  ::setitimer(ITIMER_PROF, &t, nullptr);
}

// The address space this process has mapped, bytes (/proc/self/statm: pages).
std::size_t mapped_bytes() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  unsigned long pages = 0;
  if (f) {
    if (std::fscanf(f, "%lu", &pages) != 1) pages = 0;
    std::fclose(f);
  }
  return static_cast<std::size_t>(pages) * static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
}

[[noreturn]] void child_main(int fd, std::size_t start, std::size_t n,
                             const std::function<std::string(std::size_t)>& check, double budget,
                             std::size_t memory_limit) {
  // What is mapped now (under ASan: terabytes of reserved shadow) plus the allowance: an allocation
  // beyond fails (std::bad_alloc, or ASan's out-of-memory report and abort) and ends the case.
  if (memory_limit > 0) {
    const rlim_t as = mapped_bytes() + memory_limit;
    const rlimit lim{as, as};
    ::setrlimit(RLIMIT_AS, &lim);
  }
  ::signal(SIGPROF, SIG_DFL);  // the budget's expiry ends the child
  // A backstop for the whole child, should a case disarm the timer.
  const auto total = static_cast<rlim_t>(std::ceil(budget * static_cast<double>(n - start) + 60.0));
  const rlimit cpu{total, total + 5};
  ::setrlimit(RLIMIT_CPU, &cpu);
  const Writer w{fd};
  for (std::size_t i = start; i < n; ++i) {
    w.bytes("B", 1);
    w.u64(i);
    const double cpu0 = process_cpu_s();
    set_prof_timer(budget);
    std::string result;
    try {
      result = check(i);
    } catch (const std::exception& e) {
      result = std::string("unexpected exception: ") + e.what();
    } catch (...) {
      result = "unexpected exception of an unknown type";
    }
    set_prof_timer(0.0);
    const double used = process_cpu_s() - cpu0;
    w.bytes("E", 1);
    w.u64(i);
    w.u64(static_cast<std::uint64_t>(used * 1e6));
    w.u64(result.size());
    w.bytes(result.data(), result.size());
  }
  w.bytes("D", 1);
  ::_exit(0);
}

std::string describe_status(int status, double budget) {
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    if (sig == SIGPROF) return "exceeded the CPU budget of " + std::to_string(budget) + " s (killed by SIGPROF)";
    if (sig == SIGXCPU) return "exceeded the child's total CPU limit (SIGXCPU)";
    return std::string("killed by signal ") + std::to_string(sig) + " (" + ::strsignal(sig) + ")";
  }
  if (WIFEXITED(status)) return "the child exited with status " + std::to_string(WEXITSTATUS(status));
  return "the child ended with wait status " + std::to_string(status);
}

// CPU time of every child waited for so far (it accumulates over the process's life).
double children_cpu_s() {
  rusage ru{};
  ::getrusage(RUSAGE_CHILDREN, &ru);
  return static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

}  // namespace

double process_cpu_s() {
  timespec ts{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

BoundedRun run_bounded(std::size_t n, const std::function<std::string(std::size_t)>& check, double cpu_budget_s,
                       std::size_t memory_limit_bytes, const std::function<std::string(std::size_t)>& describe) {
  BoundedRun run;
  const double children_cpu0 = children_cpu_s();
  std::size_t next = 0;
  while (next < n) {
    int fds[2];
    if (::pipe(fds) != 0) throw std::system_error(errno, std::generic_category(), "pipe");
    const pid_t pid = ::fork();
    if (pid < 0) throw std::system_error(errno, std::generic_category(), "fork");
    if (pid == 0) {
      ::close(fds[0]);
      child_main(fds[1], next, n, check, cpu_budget_s, memory_limit_bytes);
    }
    ::close(fds[1]);
    ++run.children;
    bool done = false, stuck = false, in_case = false;
    std::uint64_t current = next;
    while (true) {
      char tag = 0;
      if (!read_exact(fds[0], &tag, 1, stuck)) break;
      if (tag == 'D') {
        done = true;
        break;
      }
      std::uint64_t index = 0;
      if (!read_exact(fds[0], &index, sizeof index, stuck)) break;
      if (tag == 'B') {
        current = index;
        in_case = true;
        continue;
      }
      std::uint64_t cpu_us = 0, len = 0;
      if (!read_exact(fds[0], &cpu_us, sizeof cpu_us, stuck) || !read_exact(fds[0], &len, sizeof len, stuck)) break;
      std::string text(len, '\0');
      if (len > 0 && !read_exact(fds[0], text.data(), len, stuck)) break;
      in_case = false;
      ++run.cases;
      const double cpu = 1e-6 * static_cast<double>(cpu_us);
      if (cpu > run.max_case_cpu_s) {
        run.max_case_cpu_s = cpu;
        run.max_case = index;
      }
      if (!text.empty()) run.failures.push_back("case " + std::to_string(index) + ": " + text);
      next = index + 1;
    }
    if (stuck) ::kill(pid, SIGKILL);
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    ::close(fds[0]);
    if (done) break;
    if (in_case) {
      ++run.cases;
      run.failures.push_back("case " + std::to_string(current) +
                             (describe ? " (" + describe(static_cast<std::size_t>(current)) + ")" : std::string()) + ": " +
                             (stuck ? std::string("no progress for 600 s of wall time (blocked)")
                                    : describe_status(status, cpu_budget_s)));
      next = current + 1;
    } else if (!done) {
      run.failures.push_back("child lost between cases after case " + std::to_string(next) + ": " +
                             describe_status(status, cpu_budget_s));
      break;
    }
  }
  run.cpu_s = children_cpu_s() - children_cpu0;
  return run;
}

}  // namespace pdr::test

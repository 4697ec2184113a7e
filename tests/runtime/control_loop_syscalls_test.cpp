// The RT rule "no blocking call in the cycle" checked by the kernel: the loop thread
// runs under a seccomp filter that lets through only the syscalls a cycle may make —
// clock_nanosleep (the one intended wait), recvmsg/sendto (the UDP transport's non-blocking I/O),
// getrusage (page-fault counters) — and traps every other one (futex of a contended lock, poll,
// read of a file, write to a log, brk/mmap of an allocation that needs fresh memory, …) into a
// SIGSYS handler that records it. What seccomp cannot see — an uncontended lock, a malloc served
// from the arena — is covered by the allocation counter (around the whole run() here, and around
// run_cycle() in control_loop_test) and by the code having no lock at all.
// Real sockets: UdpBus on loopback, with the plant answering SYNC from another thread. Nothing here
// depends on how fast the host is: the loop runs until its telemetry shows it has controlled for
// kControlledCycles cycles (the loop and the plant are not real-time threads in a test, so a loaded
// host only makes that take longer), and the plant's last valve frame is awaited, not slept for.
#include <linux/audit.h>
#include <linux/filter.h>
#include <linux/seccomp.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/syscall.h>
#include <ucontext.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cstddef>
#include <thread>

#include "can/bus_settings.hpp"
#include "can/udp_bus.hpp"
#include "control/plant_model.hpp"
#include "control/transfer_function.hpp"
#include "runtime/control_loop.hpp"
#include "support/alloc_counter.hpp"
#include "support/manipulator.hpp"

namespace pdr::runtime {
namespace {

using namespace std::chrono_literals;

std::atomic<bool> g_recording{false};
std::atomic<int> g_trapped{0};
std::array<std::atomic<long>, 16> g_numbers{};

void on_sigsys(int, siginfo_t* info, void* ctx) {
  if (g_recording.load()) {
    const int i = g_trapped.fetch_add(1);
    if (i < static_cast<int>(g_numbers.size())) g_numbers[static_cast<std::size_t>(i)] = info->si_syscall;
  }
  // The trapped call fails with EPERM instead of running.
  auto* uc = static_cast<ucontext_t*>(ctx);
  uc->uc_mcontext.gregs[REG_RAX] = -EPERM;
}

// Allow-list filter for the calling thread only (no TSYNC).
bool install_filter() {
#if defined(__x86_64__)
  const unsigned allowed[] = {SYS_clock_nanosleep, SYS_clock_gettime, SYS_recvmsg, SYS_sendto, SYS_getrusage,
                              SYS_rt_sigreturn, SYS_exit, SYS_gettid};
  std::array<sock_filter, 64> prog{};
  std::size_t n = 0;
  prog[n++] = BPF_STMT(BPF_LD | BPF_W | BPF_ABS, offsetof(seccomp_data, arch));
  prog[n++] = BPF_JUMP(BPF_JMP | BPF_JEQ | BPF_K, AUDIT_ARCH_X86_64, 1, 0);
  prog[n++] = BPF_STMT(BPF_RET | BPF_K, SECCOMP_RET_KILL_PROCESS);
  prog[n++] = BPF_STMT(BPF_LD | BPF_W | BPF_ABS, offsetof(seccomp_data, nr));
  for (unsigned nr : allowed) {
    prog[n++] = BPF_JUMP(BPF_JMP | BPF_JEQ | BPF_K, nr, 0, 1);
    prog[n++] = BPF_STMT(BPF_RET | BPF_K, SECCOMP_RET_ALLOW);
  }
  prog[n++] = BPF_STMT(BPF_RET | BPF_K, SECCOMP_RET_TRAP);
  sock_fprog fprog{static_cast<unsigned short>(n), prog.data()};
  if (prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0) return false;
  return syscall(SYS_seccomp, SECCOMP_SET_MODE_FILTER, 0, &fprog) == 0;
#else
  return false;
#endif
}


// The loop on UdpBus over loopback for 1.5 s, the plant on another thread; with `filter`, the loop
// thread runs under the allow-list and every trapped syscall fails the test.
void run_over_udp(bool filter) {
  struct sigaction sa{};
  sa.sa_sigaction = on_sigsys;
  sa.sa_flags = SA_SIGINFO;
  ASSERT_EQ(sigaction(SIGSYS, &sa, nullptr), 0);

  can::UdpBus loop_bus(can::UdpBus::Config{.local_address = "127.0.0.1", .local_port = 0, .peer_address = ""});
  can::UdpBus plant_bus(can::UdpBus::Config{.local_address = "127.0.0.1", .local_port = 0, .peer_address = ""});
  loop_bus.set_peer("127.0.0.1", plant_bus.local_port());
  plant_bus.set_peer("127.0.0.1", loop_bus.local_port());

  LoopSettings s;
  s.period = 1ms;
  s.reference.steps = {{0.0, 0.8}};
  s.encoder_timeout = 10s;  // once online, a plant thread starved by a loaded host never trips it
  s.steady_after = 100ms;
  Telemetry telemetry(1 << 12, 1 << 10);
  ParamMailbox<TuningRequest> tunings;
  ControlLoop loop(s, test::manipulator_design(control::ControllerKind::Proposed), loop_bus, telemetry, tunings);

  // The plant: answers each SYNC with the encoder PDO of a FOPDT driven by the valve command.
  std::atomic<bool> stop_plant{false};
  std::atomic<double> last_spool{-1.0};
  std::atomic<unsigned> last_word{0xFFFF};
  std::thread plant([&] {
    control::PlantModel p(control::PlantModel::zoh(control::TransferFunction({0.3103}, {0.8681, 1.0}), 0.8342, 1e-3));
    double u = 0.0;
    const can::FrameLayout layout;
    last_spool = -1.0;
    while (!stop_plant.load()) {
      can_frame f{};
      can::RxInfo info{};
      if (plant_bus.receive(f, info) != can::RxStatus::Frame) {
        std::this_thread::sleep_for(50us);
        continue;
      }
      const can::ValveCommand v = can::decode_valve(f, layout.valve);
      if (v.status == can::CodecStatus::Ok) {
        u = v.spool_percent / 10.0;
        last_spool = v.spool_percent;
        last_word = v.control_word;
      } else if (can::is_sync(f, layout.sync)) {
        p.update(u);
        can_frame enc{};
        if (can::encode_encoder(0, p.output(), layout.encoder, enc) == can::CodecStatus::Ok) (void)plant_bus.send(enc);
      }
    }
  });

  bool filtered = false;
  std::size_t rt_allocations = 1;
  std::atomic<bool> stop{false};
  std::atomic<bool> rt_done{false};
  std::thread rt([&] {
    if (filter) {
      filtered = install_filter();
      if (filtered) g_recording = true;
    }
    if (!filter || filtered) {
      test::AllocationCounter count;
      loop.run(stop, 0);  // start, waiting for the encoder, control, stop, safe command
      rt_allocations = count.allocations() + count.deallocations();
    }
    g_recording = false;
    rt_done = true;
  });
  // The loop's own account of its cycles, read as the daemon's supervisor reads it.
  constexpr std::uint64_t kControlledCycles = 500;
  std::uint64_t controlled = 0;
  std::uint32_t last_flags = 0;
  auto drain = [&] {
    while (const CycleRecord* r = telemetry.cycles.front()) {
      if ((r->flags & kCycleControlled) != 0) ++controlled;
      last_flags = r->flags;
      telemetry.cycles.pop();
    }
    while (telemetry.events.front() != nullptr) telemetry.events.pop();
  };
  while (controlled < kControlledCycles && !rt_done.load()) {
    drain();
    std::this_thread::sleep_for(1ms);
  }
  stop = true;
  rt.join();
  drain();
  // The plant reads what is left on its socket: the safe valve frame sent at stop.
  for (int i = 0; i < 30000 && !(last_spool.load() == 0.0 && last_word.load() == 0u); ++i)
    std::this_thread::sleep_for(1ms);  // 30 s: ends a hang only
  stop_plant = true;
  plant.join();
  if (filter) {
    ASSERT_TRUE(filtered) << "seccomp filter could not be installed";
    std::string trapped;
    for (int i = 0; i < std::min<int>(g_trapped.load(), static_cast<int>(g_numbers.size())); ++i)
      trapped += std::to_string(g_numbers[static_cast<std::size_t>(i)].load()) + " ";
    EXPECT_EQ(g_trapped.load(), 0) << "syscalls outside the RT allow-list (x86-64 numbers): " << trapped;
  }
  // The run was real: it controlled, and the loop ran its cycles over the sockets.
  EXPECT_GE(controlled, kControlledCycles);
  EXPECT_GE(loop.stats().cycles, kControlledCycles);
  EXPECT_GE(loop.stats().encoder_frames, kControlledCycles);
  EXPECT_NE(last_flags & kCycleControlled, 0u) << "it was controlling when told to stop";
  EXPECT_FALSE(loop.in_safe_state()) << "it was controlling when told to stop";
  EXPECT_EQ(rt_allocations, 0u) << "allocations on the RT thread during run()";
  // A controlling loop that stops leaves the valve with the safe command.
  EXPECT_TRUE(loop.stats().safe_sent_at_stop);
  EXPECT_EQ(last_spool.load(), 0.0);
  EXPECT_EQ(last_word.load(), 0u);
}

// The seccomp allow-list check is the Release tree's only: the sanitizer runtimes make syscalls of
// their own on the loop thread (mmap for their allocator and ASan's fake stacks, open of the report
// file, exit_group on a report), which the allow-list would trap. It is not built there, rather than
// built and skipped: a skip must never read as a pass. The next test runs the same loop unfiltered.
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
TEST(ControlLoopSyscallsTest, ACycleMakesOnlyNonBlockingIoAndTheAbsoluteSleep) { run_over_udp(true); }
#endif

// The same run without the filter: the loop thread and the plant thread over real sockets, the
// allocation count, the safe command at stop (what the sanitizer trees check of this file).
TEST(ControlLoopSyscallsTest, LoopAndPlantThreadOverUdpControlAndStopSafe) { run_over_udp(false); }

}  // namespace
}  // namespace pdr::runtime

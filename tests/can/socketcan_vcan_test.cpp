// SocketCanBus against the real kernel path: needs kernel CAN, the vcan module, an interface that is
// up (vcan0, or $PDR_VCAN_IF) and root (the tests run `ip link` and `tc`). Label `vcan`. ctest runs
// this executable through the vcan harness (tools/vcan/run.sh: natively where the host kernel has
// vcan, else in a qemu guest; docs/vcan_harness.md) as the one test `vcan.socketcan_bus`. On a host
// with vcan0 it also runs directly: `sudo build/tests/can/socketcan_vcan_test`. Where vcan cannot be
// opened every test FAILS with the reason: they are never skipped and never pass by default.
// No assertion here depends on how fast the host is. A wait for a frame that must come is bounded
// only to end a hang (kWait); "nothing else arrives" is checked by writing a sentinel frame after the
// others and reading up to it (one writer, pinned to one CPU: the kernel delivers its frames in
// order); "does not block" is checked by the thread's voluntary context switches, not by a clock.
#include "can/socketcan_bus.hpp"

#include <linux/can/raw.h>
#include <net/if.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <linux/can/error.h>

#include <gtest/gtest.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "can/encoder_codec.hpp"

namespace pdr::can {
namespace {

using namespace std::chrono_literals;

/// Bound of a wait for something that must happen: it only ends a hang, it is not a margin.
constexpr std::chrono::milliseconds kWait = 30s;

/// Voluntary context switches of the calling thread so far: a call that blocks sleeps, and each
/// sleep is one; preemption by other work (a loaded host) counts elsewhere (ru_nivcsw).
long voluntary_switches() {
  rusage ru{};
  ::getrusage(RUSAGE_THREAD, &ru);
  return ru.ru_nvcsw;
}

std::string vcan_interface() {
  const char* env = std::getenv("PDR_VCAN_IF");
  return env != nullptr && *env != '\0' ? env : "vcan0";
}

/// Runs a shell command with the sbin directories on PATH; returns its exit status.
int run(const std::string& command) {
  const std::string full = "PATH=/usr/sbin:/sbin:/usr/bin:/bin:$PATH " + command;
  const int rc = std::system(full.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

can_frame frame(canid_t id, std::uint8_t len, std::uint8_t fill = 0) {
  can_frame f{};
  f.can_id = id;
  f.len = len;
  std::memset(f.data, fill, len < CAN_MAX_DLEN ? len : CAN_MAX_DLEN);
  return f;
}

/// An independent raw CAN socket on the same interface: the other node on the bus. It receives
/// every frame, or with `only_id` only that standard id.
class CanPeer {
 public:
  explicit CanPeer(const std::string& interface, bool fd_frames = false, canid_t only_id = CAN_EFF_FLAG) {
    fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
    if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "peer socket " + interface);
    if (fd_frames) {
      const int on = 1;
      ::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof(on));
    }
    if (only_id != CAN_EFF_FLAG) {
      const can_filter only{only_id, CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_SFF_MASK};
      ::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, &only, sizeof(only));
    }
    timeval tv{kWait.count() / 1000, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(::if_nametoindex(interface.c_str()));
    if (addr.can_ifindex == 0) {
      const int err = errno;
      ::close(fd_);
      throw std::system_error(err, std::generic_category(), "peer if_nametoindex " + interface);
    }
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) < 0) {
      const int err = errno;
      ::close(fd_);
      throw std::system_error(err, std::generic_category(), "peer bind " + interface);
    }
  }
  ~CanPeer() { ::close(fd_); }
  CanPeer(const CanPeer&) = delete;
  CanPeer& operator=(const CanPeer&) = delete;

  /// 0, or the errno of the write.
  int write(const can_frame& f) const {
    return ::write(fd_, &f, CAN_MTU) == static_cast<ssize_t>(CAN_MTU) ? 0 : errno;
  }
  int write_fd(const canfd_frame& f) const {
    return ::write(fd_, &f, CANFD_MTU) == static_cast<ssize_t>(CANFD_MTU) ? 0 : errno;
  }
  /// Reads one frame (false only after kWait without one).
  bool read(can_frame& f) const { return ::read(fd_, &f, CAN_MTU) == static_cast<ssize_t>(CAN_MTU); }

 private:
  int fd_ = -1;
};

/// Polls receive() until it returns something other than Empty (or the timeout, a hang bound, passes).
RxStatus receive_within(Bus& bus, can_frame& f, RxInfo& info, std::chrono::milliseconds timeout = kWait) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const RxStatus s = bus.receive(f, info);
    if (s != RxStatus::Empty || std::chrono::steady_clock::now() > deadline) return s;
    std::this_thread::sleep_for(200us);
  }
}

class SocketCanVcanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    interface_ = vcan_interface();
    // One CPU: frames written by this thread go through one CPU's backlog, so the kernel delivers
    // them in the order written (the sentinel checks rely on it).
    const int cpu = ::sched_getcpu();
    if (cpu >= 0) {
      cpu_set_t one;
      CPU_ZERO(&one);
      CPU_SET(cpu, &one);
      ::sched_setaffinity(0, sizeof(one), &one);
    }
    try {
      CanPeer probe(interface_);
      usable_ = true;
    } catch (const std::system_error& e) {
      FAIL() << "vcan tests need kernel CAN and an up '" << interface_ << "' (set PDR_VCAN_IF to change it): "
             << e.what() << ". These tests are meant for the qemu guest; this run does NOT count them as passed.";
    }
  }
  void TearDown() override {
    if (!usable_) return;  // never touch a host's interfaces when vcan was not there to begin with
    // Leave the interface as the next test expects it, whatever this one did to it.
    if (::if_nametoindex(interface_.c_str()) == 0) run("ip link add dev " + interface_ + " type vcan");
    run("tc qdisc del dev " + interface_ + " root 2>/dev/null");
    run("ip link set up " + interface_);
  }

  SocketCanBus::Config config(std::vector<CanId> ids = {{0x190, false}}) const {
    SocketCanBus::Config c;
    c.interface = interface_;
    c.rx_ids = std::move(ids);
    return c;
  }

  std::string interface_;
  bool usable_ = false;
};

TEST_F(SocketCanVcanTest, ReceivesExactlyTheFilteredIds) {
  // The id and its format must match; remote frames of a filtered id pass too (see the next test).
  SocketCanBus bus(config({{0x190, false}, {0x1234567, true}}));
  CanPeer peer(interface_);
  for (const can_frame& f : {frame(0x190 | CAN_EFF_FLAG, 1), frame(0x191, 1), frame(0x190 | CAN_RTR_FLAG, 0),
                             frame(0x191 | CAN_RTR_FLAG, 0), frame(0x190 | CAN_EFF_FLAG | CAN_RTR_FLAG, 0),
                             frame(0x7FF, 1), frame(0x190, 1, 0xAA), frame(0x1234567 | CAN_EFF_FLAG, 2, 0xBB),
                             frame(0x1234567, 0x00) /* 11-bit 0x567 */, frame(0x190, 1, 0xCC) /* sentinel */}) {
    ASSERT_EQ(peer.write(f), 0);
  }
  const canid_t expected[] = {0x190U | CAN_RTR_FLAG, 0x190U, 0x1234567U | CAN_EFF_FLAG, 0x190U};
  can_frame f{};
  RxInfo info{};
  for (const canid_t id : expected) {
    ASSERT_EQ(receive_within(bus, f, info), RxStatus::Frame);
    EXPECT_EQ(f.can_id, id);
  }
  EXPECT_EQ(f.data[0], 0xCC) << "nothing unfiltered arrived before the sentinel";
  EXPECT_EQ(bus.stats().rx_frames, 4U);
  EXPECT_EQ(bus.service(), ServiceStatus::Healthy);
}

TEST_F(SocketCanVcanTest, RemoteFramesOnTheEncoderIdAreReceivedForTheDecoderToReject) {
  // A remote request on the encoder's id (another node asking for TPDO1) reaches the bus, so pdrd
  // counts it as rejected by reason RemoteFrame instead of the kernel dropping it unseen.
  SocketCanBus bus(config({{0x190, false}}));
  CanPeer peer(interface_);
  ASSERT_EQ(peer.write(frame(0x190 | CAN_RTR_FLAG, 0)), 0);
  ASSERT_EQ(peer.write(frame(0x190 | CAN_RTR_FLAG, 8)), 0);  // a remote frame's DLC may say 8
  can_frame f{};
  RxInfo info{};
  for (const std::uint8_t len : {std::uint8_t{0}, std::uint8_t{8}}) {
    ASSERT_EQ(receive_within(bus, f, info), RxStatus::Frame);
    EXPECT_EQ(f.can_id, 0x190U | CAN_RTR_FLAG);
    EXPECT_EQ(f.len, len);
    EXPECT_EQ(decode_encoder(f, EncoderLayout{}).status, CodecStatus::RemoteFrame);
  }
  EXPECT_EQ(bus.stats().rx_frames, 2U);
  EXPECT_EQ(bus.stats().rx_discarded, 0U);
}

TEST_F(SocketCanVcanTest, ReceiveNeverBlocks) {
  SocketCanBus bus(config());
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(bus.receive(f, info), RxStatus::Empty);  // code and socket warm
  const long before = voluntary_switches();
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(bus.receive(f, info), RxStatus::Empty);
  EXPECT_LT(voluntary_switches() - before, 10) << "a receive that waited would sleep in (nearly) every call";
}

TEST_F(SocketCanVcanTest, SendsFramesThePeerReceives) {
  SocketCanBus bus(config());
  CanPeer peer(interface_);
  ASSERT_EQ(bus.send(frame(0x220, 4, 0x11)), TxStatus::Sent);
  can_frame f{};
  ASSERT_TRUE(peer.read(f));
  EXPECT_EQ(f.can_id, 0x220U);
  EXPECT_EQ(f.len, 4);
  EXPECT_EQ(f.data[3], 0x11);
  EXPECT_EQ(bus.send(frame(0x220, 9)), TxStatus::InvalidFrame);
  EXPECT_EQ(bus.stats().tx_frames, 1U);
}

TEST_F(SocketCanVcanTest, ReceivesErrorFramesThroughTheErrorFilter) {
  SocketCanBus bus(config());
  CanPeer peer(interface_);
  can_frame crtl = frame(CAN_ERR_FLAG | CAN_ERR_CRTL, CAN_ERR_DLC);
  crtl.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  ASSERT_EQ(peer.write(frame(CAN_ERR_FLAG | CAN_ERR_LOSTARB, CAN_ERR_DLC)), 0);  // not subscribed
  ASSERT_EQ(peer.write(frame(CAN_ERR_FLAG | CAN_ERR_BUSERROR, CAN_ERR_DLC)), 0);  // not subscribed
  ASSERT_EQ(peer.write(frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF, CAN_ERR_DLC)), 0);
  ASSERT_EQ(peer.write(crtl), 0);
  ASSERT_EQ(peer.write(frame(CAN_ERR_FLAG | CAN_ERR_RESTARTED, CAN_ERR_DLC)), 0);
  ASSERT_EQ(peer.write(frame(0x190, 1, 0xCC)), 0);  // sentinel: every error frame before it was delivered
  can_frame f{};
  RxInfo info{};
  for (int i = 0; i < 3; ++i) ASSERT_EQ(receive_within(bus, f, info), RxStatus::ErrorFrame) << i;
  ASSERT_EQ(receive_within(bus, f, info), RxStatus::Frame) << "nothing unsubscribed before the sentinel";
  EXPECT_EQ(f.data[0], 0xCC);
  const ErrorFrameCounts& e = bus.stats().error_frames;
  EXPECT_EQ(e.bus_off, 1U);
  EXPECT_EQ(e.controller, 1U);
  EXPECT_EQ(e.error_passive, 1U);
  EXPECT_EQ(e.restarted, 1U);
  EXPECT_EQ(e.lost_arbitration, 0U);
  EXPECT_EQ(e.bus_error, 0U);
  EXPECT_EQ(bus.stats().rx_error_frames, 3U);
}

TEST_F(SocketCanVcanTest, KernelTimestampsArePresentAndRealtime) {
  SocketCanBus bus(config());
  CanPeer peer(interface_);
  auto realtime_now = [] {
    std::timespec now{};
    ::clock_gettime(CLOCK_REALTIME, &now);
    return std::chrono::nanoseconds(std::chrono::seconds(now.tv_sec) + std::chrono::nanoseconds(now.tv_nsec));
  };
  const auto before = realtime_now();
  ASSERT_EQ(peer.write(frame(0x190, 0)), 0);
  ASSERT_EQ(peer.write(frame(0x190, 0)), 0);
  can_frame f{};
  RxInfo first{};
  RxInfo second{};
  ASSERT_EQ(receive_within(bus, f, first), RxStatus::Frame);
  ASSERT_EQ(receive_within(bus, f, second), RxStatus::Frame);
  const auto after = realtime_now();
  EXPECT_EQ(first.clock, RxClock::KernelRealtime);
  // Stamped by the kernel between the write and the read, on CLOCK_REALTIME (1 ms for a clock step).
  EXPECT_GE(first.timestamp, before - 1ms);
  EXPECT_LE(second.timestamp, after + 1ms);
  EXPECT_LE(first.timestamp, second.timestamp);
}

TEST_F(SocketCanVcanTest, CountsKernelDropsFromRxqOvfl) {
  SocketCanBus::Config c = config();
  c.rcvbuf_bytes = 1;  // raised to the kernel's floor: a few frames
  SocketCanBus bus(c);
  CanPeer peer(interface_);
  CanPeer witness(interface_, false, 0x191);  // receives the sentinel only
  constexpr int kSent = 300;  // below netdev_max_backlog, so only the socket queue overflows
  for (int i = 0; i < kSent; ++i) ASSERT_EQ(peer.write(frame(0x190, 8, static_cast<std::uint8_t>(i))), 0);
  // When the sentinel, written last, has reached the witness, the kernel has delivered (or dropped)
  // every frame before it: no sleep that a slow host could outlast.
  ASSERT_EQ(peer.write(frame(0x191, 0)), 0);
  can_frame sentinel{};
  ASSERT_TRUE(witness.read(sentinel));
  ASSERT_EQ(sentinel.can_id, 0x191U);
  int received = 0;
  can_frame f{};
  RxInfo info{};
  while (bus.receive(f, info) == RxStatus::Frame) ++received;
  ASSERT_GT(received, 0);
  ASSERT_LT(received, kSent) << "the minimal receive buffer should have overflowed";
  // SO_RXQ_OVFL travels with the next frame the kernel queues.
  ASSERT_EQ(peer.write(frame(0x190, 8)), 0);
  ASSERT_EQ(receive_within(bus, f, info), RxStatus::Frame);
  EXPECT_EQ(info.dropped_before, static_cast<std::uint32_t>(kSent - received));
  EXPECT_NE(info.flags & kRxKernelDrops, 0U);
  EXPECT_EQ(bus.stats().rx_kernel_dropped, static_cast<std::uint64_t>(kSent - received));
}

TEST_F(SocketCanVcanTest, FdFramesNeverReachTheClassicSocket) {
  SocketCanBus bus(config());
  CanPeer peer(interface_, /*fd_frames=*/true);
  canfd_frame fd{};
  fd.can_id = 0x190;
  fd.len = 12;
  const int err = peer.write_fd(fd);
  ASSERT_TRUE(err == 0 || err == EINVAL) << "write of a CAN FD frame: " << std::strerror(err);
  ASSERT_EQ(peer.write(frame(0x190, 1, 0x5A)), 0);
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(receive_within(bus, f, info), RxStatus::Frame) << "the FD frame, written first, was not delivered";
  EXPECT_EQ(f.len, 1);
  EXPECT_EQ(f.data[0], 0x5A);
  EXPECT_EQ(bus.stats().rx_fd_rejected, 0U);
  EXPECT_EQ(bus.stats().rx_discarded, 0U);
}

TEST_F(SocketCanVcanTest, FullTxQueueIsCountedNotRetried) {
  // vcan itself never pushes back: a slow qdisc does (notes/vcan-in-qemu.md). With the default,
  // minimal SO_SNDBUF (4608 bytes: a handful of frames in flight) the socket's send buffer fills
  // long before the qdisc's 100 frames, so the real kernel reports EAGAIN, never ENOBUFS.
  ASSERT_EQ(run("tc qdisc add dev " + interface_ + " root tbf rate 500kbit burst 1600 limit 1600"), 0);
  SocketCanBus bus(config());
  int full = 0;
  const long before = voluntary_switches();
  for (int i = 0; i < 2000; ++i) {
    const TxStatus s = bus.send(frame(0x220, 8));
    if (s == TxStatus::QueueFull) ++full;
    ASSERT_TRUE(s == TxStatus::Sent || s == TxStatus::QueueFull) << to_string(s);
  }
  EXPECT_LT(voluntary_switches() - before, 10) << "send() must never wait for room (a wait is a sleep)";
  EXPECT_GT(full, 0);
  EXPECT_EQ(bus.stats().tx_enobufs + bus.stats().tx_eagain, static_cast<std::uint64_t>(full));
  EXPECT_EQ(bus.stats().tx_eagain, static_cast<std::uint64_t>(full)) << "minimal SO_SNDBUF: EAGAIN, not ENOBUFS";
  EXPECT_EQ(bus.stats().tx_frames + static_cast<std::uint64_t>(full), 2000U);
  std::printf("[ INFO     ] 2000 sends: %llu sent, %llu EAGAIN, %llu ENOBUFS\n",
              static_cast<unsigned long long>(bus.stats().tx_frames),
              static_cast<unsigned long long>(bus.stats().tx_eagain),
              static_cast<unsigned long long>(bus.stats().tx_enobufs));
}

TEST_F(SocketCanVcanTest, QdiscDropsAreCountedAsEnobufsWithALargeSendBuffer) {
  // With a send buffer larger than the qdisc's limit (1600 bytes = 100 frames), the qdisc drops
  // first and write() returns ENOBUFS: the path a real CAN controller's full TX queue takes.
  ASSERT_EQ(run("tc qdisc add dev " + interface_ + " root tbf rate 500kbit burst 1600 limit 1600"), 0);
  SocketCanBus::Config c = config();
  c.sndbuf_bytes = 1 << 20;  // capped by the kernel at net.core.wmem_max (212992 by default)
  SocketCanBus bus(c);
  int full = 0;
  for (int i = 0; i < 2000; ++i) {
    const TxStatus s = bus.send(frame(0x220, 8));
    if (s == TxStatus::QueueFull) ++full;
    ASSERT_TRUE(s == TxStatus::Sent || s == TxStatus::QueueFull) << to_string(s);
  }
  EXPECT_GT(bus.stats().tx_enobufs, 0U);
  EXPECT_EQ(bus.stats().tx_enobufs + bus.stats().tx_eagain, static_cast<std::uint64_t>(full));
  EXPECT_EQ(bus.stats().last_errno, ENOBUFS);
  std::printf("[ INFO     ] 2000 sends: %llu sent, %llu EAGAIN, %llu ENOBUFS\n",
              static_cast<unsigned long long>(bus.stats().tx_frames),
              static_cast<unsigned long long>(bus.stats().tx_eagain),
              static_cast<unsigned long long>(bus.stats().tx_enobufs));
}

TEST_F(SocketCanVcanTest, LinkDownIsCountedAndServiceRebindsWhenItComesBack) {
  SocketCanBus bus(config());
  ASSERT_EQ(run("ip link set down " + interface_), 0);
  can_frame f{};
  RxInfo info{};
  EXPECT_EQ(receive_within(bus, f, info), RxStatus::LinkDown);
  EXPECT_EQ(info.error, ENETDOWN);
  EXPECT_EQ(bus.receive(f, info), RxStatus::Empty) << "ENETDOWN is reported once on read";
  EXPECT_EQ(bus.send(frame(0x220, 4)), TxStatus::LinkDown);
  EXPECT_EQ(bus.stats().rx_enetdown, 1U);
  EXPECT_GE(bus.stats().tx_enetdown, 1U);
  EXPECT_EQ(bus.link_state(), SocketCanBus::LinkState::RebindPending);
  EXPECT_EQ(bus.service(), ServiceStatus::Waiting) << "the interface is still down";
  EXPECT_EQ(bus.last_service_errno(), ENETDOWN);

  ASSERT_EQ(run("ip link set up " + interface_), 0);
  EXPECT_EQ(bus.service(), ServiceStatus::Published);
  EXPECT_EQ(bus.service(), ServiceStatus::AwaitingAdoption);
  bus.begin_cycle();
  EXPECT_EQ(bus.stats().reopens, 1U);
  EXPECT_EQ(bus.link_state(), SocketCanBus::LinkState::Up);
  EXPECT_EQ(bus.service(), ServiceStatus::Healthy);  // and closes the retired socket

  CanPeer peer(interface_);
  ASSERT_EQ(peer.write(frame(0x190, 1, 0x42)), 0);
  ASSERT_EQ(peer.write(frame(0x190, 1, 0x43)), 0);  // sentinel
  ASSERT_EQ(receive_within(bus, f, info), RxStatus::Frame);
  EXPECT_EQ(f.data[0], 0x42);
  ASSERT_EQ(receive_within(bus, f, info), RxStatus::Frame);
  EXPECT_EQ(f.data[0], 0x43) << "no duplicate from the old socket";
  ASSERT_EQ(bus.send(frame(0x220, 4, 0x24)), TxStatus::Sent);
  ASSERT_TRUE(peer.read(f));
  EXPECT_EQ(f.data[0], 0x24);
}

TEST_F(SocketCanVcanTest, DeletedAndReAddedInterfaceRebinds) {
  SocketCanBus bus(config());
  ASSERT_EQ(run("ip link del " + interface_), 0);
  can_frame f{};
  RxInfo info{};
  EXPECT_EQ(receive_within(bus, f, info), RxStatus::NoDevice);
  const TxStatus tx = bus.send(frame(0x220, 4));
  EXPECT_TRUE(tx == TxStatus::NoDevice || tx == TxStatus::LinkDown) << to_string(tx);
  EXPECT_GE(bus.stats().rx_enodev, 1U);
  EXPECT_EQ(bus.service(), ServiceStatus::Waiting);
  EXPECT_EQ(bus.last_service_errno(), ENODEV);

  ASSERT_EQ(run("ip link add dev " + interface_ + " type vcan && ip link set up " + interface_), 0);
  EXPECT_EQ(bus.service(), ServiceStatus::Published);
  bus.begin_cycle();
  EXPECT_EQ(bus.stats().reopens, 1U);
  CanPeer peer(interface_);
  ASSERT_EQ(peer.write(frame(0x190, 1, 0x77)), 0);
  ASSERT_EQ(receive_within(bus, f, info), RxStatus::Frame);
  EXPECT_EQ(f.data[0], 0x77);
  ASSERT_EQ(bus.send(frame(0x220, 1, 0x88)), TxStatus::Sent);
  ASSERT_TRUE(peer.read(f));
  EXPECT_EQ(f.data[0], 0x88);
}

TEST_F(SocketCanVcanTest, ConstructorRequiresTheLinkUp) {
  ASSERT_EQ(run("ip link set down " + interface_), 0);
  try {
    SocketCanBus bus(config());
    ADD_FAILURE() << "a down interface must be refused at startup";
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code().value(), ENETDOWN);
    EXPECT_NE(std::string(e.what()).find(interface_), std::string::npos);
  }
  SocketCanBus::Config lenient = config();
  lenient.require_link_up = false;
  SocketCanBus bus(lenient);
  can_frame f{};
  RxInfo info{};
  EXPECT_EQ(bus.receive(f, info), RxStatus::LinkDown) << "bind to a down link flags ENETDOWN on the socket";
}

}  // namespace
}  // namespace pdr::can

// UdpBus over loopback, in-process: two buses talking to each other, and a raw UDP socket playing a
// (possibly misbehaving) cannelloni peer with hand-made datagrams.
#include "can/udp_bus.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <linux/can/error.h>

#include <gtest/gtest.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <ctime>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "can_test_util.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::can {
namespace {

using Bytes = std::vector<std::uint8_t>;
using test::make_frame;
using namespace std::chrono_literals;

UdpBus::Config local_config() {
  UdpBus::Config c;
  c.local_address = "127.0.0.1";
  c.local_port = 0;  // ephemeral: tests never collide on a port
  return c;
}

/// Bound of a wait for something that must happen: it only ends a hang, it is not a margin.
constexpr std::chrono::milliseconds kWait = 30s;

/// Voluntary context switches of the calling thread so far: a call that blocks sleeps, and each
/// sleep is one; preemption by other work (a loaded host) counts elsewhere (ru_nivcsw).
long voluntary_switches() {
  rusage ru{};
  ::getrusage(RUSAGE_THREAD, &ru);
  return ru.ru_nvcsw;
}

/// CLOCK_REALTIME now, the clock of the kernel's receive timestamps.
std::chrono::nanoseconds realtime_now() {
  std::timespec now{};
  ::clock_gettime(CLOCK_REALTIME, &now);
  return std::chrono::seconds(now.tv_sec) + std::chrono::nanoseconds(now.tv_nsec);
}

/// Polls receive() until it returns something other than Empty (loopback delivery is normally done
/// when sendto returns; a softirq deferred on a loaded host may take longer: `timeout` ends a hang).
RxStatus receive_within(Bus& bus, can_frame& f, RxInfo& info, std::chrono::milliseconds timeout = kWait) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const RxStatus s = bus.receive(f, info);
    if (s != RxStatus::Empty || std::chrono::steady_clock::now() > deadline) return s;
    std::this_thread::sleep_for(100us);
  }
}

/// A plain UDP socket standing in for a cannelloni peer.
class RawPeer {
 public:
  RawPeer() : fd_(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0)) {
    if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "socket");
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) < 0) {
      throw std::system_error(errno, std::generic_category(), "bind");
    }
    socklen_t n = sizeof(a);
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
    timeval tv{kWait.count() / 1000, 0};  // a datagram that must come: the bound only ends a hang
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  }
  ~RawPeer() { ::close(fd_); }
  RawPeer(const RawPeer&) = delete;
  RawPeer& operator=(const RawPeer&) = delete;

  std::uint16_t port() const { return port_; }
  void send_to(std::uint16_t port, const Bytes& d) const {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(port);
    ASSERT_EQ(::sendto(fd_, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&a), sizeof(a)),
              static_cast<ssize_t>(d.size()));
  }
  Bytes receive() const {
    Bytes d(4096);
    const ssize_t n = ::recv(fd_, d.data(), d.size(), 0);
    d.resize(n < 0 ? 0 : static_cast<std::size_t>(n));
    return d;
  }

 private:
  int fd_;
  std::uint16_t port_ = 0;
};

Bytes datagram(std::uint8_t seq, std::initializer_list<can_frame> frames) {
  Bytes d = {2, 0, seq, 0, static_cast<std::uint8_t>(frames.size())};
  for (const can_frame& f : frames) {
    for (int shift : {24, 16, 8, 0}) d.push_back(static_cast<std::uint8_t>(f.can_id >> shift));
    d.push_back(f.len);
    if ((f.can_id & CAN_RTR_FLAG) == 0) d.insert(d.end(), f.data, f.data + f.len);
  }
  return d;
}

/// A bus that accepts datagrams from the raw peer (same host, 127.0.0.1).
struct PeerAndBus {
  RawPeer peer;
  UdpBus bus{local_config()};
  PeerAndBus() { bus.set_peer("127.0.0.1", peer.port()); }
};

TEST(UdpBusTest, RoundTripsFramesBetweenTwoBuses) {
  UdpBus a(local_config());
  UdpBus b(local_config());
  a.set_peer("127.0.0.1", b.local_port());
  b.set_peer("127.0.0.1", a.local_port());

  const std::vector<can_frame> frames = {
      make_frame(0x080, 0),
      make_frame(0x190, 8, {1, 2, 3, 4, 5, 6, 7, 8}),
      make_frame(0x1234567 | CAN_EFF_FLAG, 2, {0xAB, 0xCD}),
      make_frame(0x220 | CAN_RTR_FLAG, 4),
  };
  const auto before = realtime_now();
  for (const can_frame& f : frames) ASSERT_EQ(a.send(f), TxStatus::Sent);

  for (const can_frame& f : frames) {
    can_frame got{};
    RxInfo info{};
    ASSERT_EQ(receive_within(b, got, info), RxStatus::Frame);
    EXPECT_EQ(got.can_id, f.can_id);
    ASSERT_EQ(got.len, f.len);
    if ((f.can_id & CAN_RTR_FLAG) == 0) {
      for (unsigned i = 0; i < f.len; ++i) EXPECT_EQ(got.data[i], f.data[i]);
    }
    EXPECT_EQ(info.clock, RxClock::KernelRealtime);
    // Stamped by the kernel between the send and this read (1 ms for a clock step).
    EXPECT_GE(info.timestamp, before - 1ms);
    EXPECT_LE(info.timestamp, realtime_now() + 1ms);
    EXPECT_EQ(info.flags, 0U);
  }
  can_frame got{};
  RxInfo info{};
  EXPECT_EQ(b.receive(got, info), RxStatus::Empty);
  EXPECT_EQ(a.stats().tx_frames, 4U);
  EXPECT_EQ(a.udp_stats().tx_datagrams, 4U);
  EXPECT_EQ(b.stats().rx_frames, 4U);
  EXPECT_EQ(b.udp_stats().rx_datagrams, 4U);
  EXPECT_EQ(b.udp_stats().rx_lost, 0U);

  // And back the other way.
  ASSERT_EQ(b.send(make_frame(0x220, 4, {1, 0, 0, 0x40})), TxStatus::Sent);
  ASSERT_EQ(receive_within(a, got, info), RxStatus::Frame);
  EXPECT_EQ(got.can_id, 0x220U);
  EXPECT_EQ(got.data[3], 0x40);
}

TEST(UdpBusTest, SendsTheCannelloniWireFormatWithIncrementingSequence) {
  PeerAndBus pb;
  for (int i = 0; i < 3; ++i) ASSERT_EQ(pb.bus.send(make_frame(0x190, 2, {0x12, 0x34})), TxStatus::Sent);
  for (std::uint8_t seq = 0; seq < 3; ++seq) {
    const Bytes d = pb.peer.receive();
    const Bytes expected = {2, 0, seq, 0, 1, 0, 0, 0x01, 0x90, 2, 0x12, 0x34};
    EXPECT_EQ(d, expected);
  }
}

TEST(UdpBusTest, ReceiveOnAnEmptySocketReturnsEmptyWithoutBlocking) {
  UdpBus bus(local_config());
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(bus.receive(f, info), RxStatus::Empty);  // code and socket warm
  const long before = voluntary_switches();
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(bus.receive(f, info), RxStatus::Empty);
  EXPECT_LT(voluntary_switches() - before, 10) << "a receive that waited would sleep in (nearly) every call";
  EXPECT_EQ(bus.stats().rx_discarded, 0U);
}

TEST(UdpBusTest, DeliversBatchedDatagramsOneFramePerCall) {
  PeerAndBus pb;
  pb.peer.send_to(pb.bus.local_port(),
                  datagram(0, {make_frame(0x190, 1, {1}), make_frame(0x191, 1, {2}), make_frame(0x192, 1, {3})}));
  can_frame f{};
  RxInfo info{};
  for (canid_t id : {0x190U, 0x191U, 0x192U}) {
    ASSERT_EQ(receive_within(pb.bus, f, info), RxStatus::Frame);
    EXPECT_EQ(f.can_id, id);
  }
  EXPECT_EQ(pb.bus.receive(f, info), RxStatus::Empty);
  EXPECT_EQ(pb.bus.udp_stats().rx_datagrams, 1U);
  EXPECT_EQ(pb.bus.stats().rx_frames, 3U);
}

TEST(UdpBusTest, ReturnsErrorFramesCountedByClass) {
  PeerAndBus pb;
  pb.peer.send_to(pb.bus.local_port(), datagram(0, {make_frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF, 8)}));
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(receive_within(pb.bus, f, info), RxStatus::ErrorFrame);
  EXPECT_EQ(pb.bus.stats().rx_error_frames, 1U);
  EXPECT_EQ(pb.bus.stats().error_frames.bus_off, 1U);
  EXPECT_EQ(pb.bus.stats().rx_frames, 0U);
}

TEST(UdpBusTest, RejectsAndCountsEachKindOfMalformedDatagram) {
  PeerAndBus pb;
  const std::uint16_t port = pb.bus.local_port();
  Bytes good = datagram(0, {make_frame(0x190, 2, {1, 2})});
  Bytes trailing = good;
  trailing.push_back(0);
  Bytes bad_len = datagram(0, {make_frame(0x190, 8)});
  bad_len[9] = 9;
  bad_len.push_back(0);
  Bytes bad_id = datagram(0, {make_frame(0x190, 0)});
  bad_id[7] = 0x09;  // id 0x990 without EFF
  const std::vector<std::pair<Bytes, std::uint64_t UdpBus::UdpStats::*>> cases = {
      {{2, 0, 0}, &UdpBus::UdpStats::rx_too_short},
      {{1, 0, 0, 0, 0}, &UdpBus::UdpStats::rx_bad_version},
      {{2, 1, 0, 0, 0}, &UdpBus::UdpStats::rx_bad_opcode},
      {Bytes(good.begin(), good.end() - 1), &UdpBus::UdpStats::rx_truncated},
      {trailing, &UdpBus::UdpStats::rx_count_mismatch},
      {{2, 0, 0, 0, 1}, &UdpBus::UdpStats::rx_count_mismatch},
      {bad_len, &UdpBus::UdpStats::rx_bad_length},
      {bad_id, &UdpBus::UdpStats::rx_bad_id},
      {Bytes(3000, 2), &UdpBus::UdpStats::rx_oversize},
  };
  std::uint64_t expected_malformed = 0;
  for (const auto& [bytes, counter] : cases) {
    const std::uint64_t before = pb.bus.udp_stats().*counter;
    pb.peer.send_to(port, bytes);
    can_frame f{};
    RxInfo info{};
    ASSERT_EQ(receive_within(pb.bus, f, info), RxStatus::Discarded) << bytes.size() << " bytes";
    EXPECT_EQ(pb.bus.udp_stats().*counter, before + 1) << bytes.size() << " bytes";
    ++expected_malformed;
  }
  EXPECT_EQ(pb.bus.udp_stats().rx_malformed(), expected_malformed);
  EXPECT_EQ(pb.bus.stats().rx_discarded, expected_malformed);
  EXPECT_EQ(pb.bus.udp_stats().rx_datagrams, 0U);
  // The bus still works after all that, and malformed datagrams did not enter the sequence tracking.
  pb.peer.send_to(port, good);
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(receive_within(pb.bus, f, info), RxStatus::Frame);
  EXPECT_EQ(f.data[1], 2);
  EXPECT_EQ(pb.bus.udp_stats().rx_lost, 0U);
}

TEST(UdpBusTest, SkipsAndCountsCanFdRecords) {
  PeerAndBus pb;
  Bytes d = {2, 0, 0, 0, 2, 0, 0, 0x01, 0x91, 0x80 | 12, 0x01};  // FD record: flags byte + 12 bytes
  for (int i = 0; i < 12; ++i) d.push_back(0xFD);
  for (int b : {0x00, 0x00, 0x01, 0x90, 0x01, 0x77}) d.push_back(static_cast<std::uint8_t>(b));
  pb.peer.send_to(pb.bus.local_port(), d);
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(receive_within(pb.bus, f, info), RxStatus::Frame);
  EXPECT_EQ(f.can_id, 0x190U);
  EXPECT_EQ(f.data[0], 0x77);
  EXPECT_EQ(pb.bus.stats().rx_fd_rejected, 1U);
  // A datagram of FD records only yields nothing.
  Bytes fd_only = {2, 0, 1, 0, 1, 0, 0, 0x01, 0x91, 0x80 | 1, 0x00, 0xFD};
  pb.peer.send_to(pb.bus.local_port(), fd_only);
  EXPECT_EQ(receive_within(pb.bus, f, info), RxStatus::Discarded);
  EXPECT_EQ(pb.bus.stats().rx_fd_rejected, 2U);
  EXPECT_EQ(pb.bus.udp_stats().rx_empty, 1U);
}

TEST(UdpBusTest, CountsLossReorderingAndDuplicatesAcrossTheU8Wrap) {
  PeerAndBus pb;
  const std::uint16_t port = pb.bus.local_port();
  // 253 254 255 0 | 2 (1 lost) 3 | 1 (late) | 3 (duplicate) | 6 (4, 5 lost)
  const std::vector<std::uint8_t> seqs = {253, 254, 255, 0, 2, 3, 1, 3, 6};
  std::vector<std::uint32_t> flags;
  for (std::uint8_t seq : seqs) {
    pb.peer.send_to(port, datagram(seq, {make_frame(0x190, 1, {seq})}));
    can_frame f{};
    RxInfo info{};
    ASSERT_EQ(receive_within(pb.bus, f, info), RxStatus::Frame);
    EXPECT_EQ(f.data[0], seq) << "frames are delivered, late or not";
    flags.push_back(info.flags);
  }
  const UdpBus::UdpStats& s = pb.bus.udp_stats();
  EXPECT_EQ(s.rx_lost, 3U);
  EXPECT_EQ(s.rx_reordered, 1U);
  EXPECT_EQ(s.rx_duplicate, 1U);
  EXPECT_EQ(flags[6], kRxLate);
  EXPECT_EQ(flags[7], kRxDuplicate);
  EXPECT_EQ(flags[3], 0U) << "255 -> 0 is in order";
}

TEST(UdpBusTest, LongInOrderStreamsWrapWithoutLoss) {
  UdpBus a(local_config());
  UdpBus b(local_config());
  a.set_peer("127.0.0.1", b.local_port());
  int received = 0;
  for (int i = 0; i < 700; ++i) {
    ASSERT_EQ(a.send(make_frame(0x190, 2, {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8)})),
              TxStatus::Sent);
    can_frame f{};
    RxInfo info{};
    ASSERT_EQ(receive_within(b, f, info), RxStatus::Frame);
    EXPECT_EQ(f.data[0] | (f.data[1] << 8), i);
    ++received;
  }
  EXPECT_EQ(received, 700);
  EXPECT_EQ(b.udp_stats().rx_lost, 0U);
  EXPECT_EQ(b.udp_stats().rx_reordered, 0U);
  EXPECT_EQ(b.udp_stats().rx_duplicate, 0U);
}

TEST(UdpBusTest, CountsKernelDropsFromRxqOvfl) {
  RawPeer peer;
  UdpBus::Config c = local_config();
  c.rcvbuf_bytes = 1;  // the kernel raises it to its floor: a handful of datagrams
  UdpBus bus(c);
  bus.set_peer("127.0.0.1", peer.port());
  constexpr int kSent = 100;  // few enough that the u8 sequence gap (< 128) is exact too
  for (int i = 0; i < kSent; ++i) peer.send_to(bus.local_port(), datagram(static_cast<std::uint8_t>(i), {make_frame(0x190, 8)}));
  int received = 0;
  can_frame f{};
  RxInfo info{};
  while (bus.receive(f, info) == RxStatus::Frame) ++received;
  ASSERT_GT(received, 0);
  ASSERT_LT(received, kSent) << "the small receive buffer should have overflowed";
  ASSERT_GT(received, kSent - 128);
  // The kernel reports the drop count with the next datagram it queues.
  peer.send_to(bus.local_port(), datagram(static_cast<std::uint8_t>(kSent), {make_frame(0x190, 8)}));
  ASSERT_EQ(receive_within(bus, f, info), RxStatus::Frame);
  EXPECT_EQ(info.dropped_before, static_cast<std::uint32_t>(kSent - received));
  EXPECT_NE(info.flags & kRxKernelDrops, 0U);
  EXPECT_EQ(bus.stats().rx_kernel_dropped, static_cast<std::uint64_t>(kSent - received));
  // ... and the sequence numbers saw the same loss.
  EXPECT_EQ(bus.udp_stats().rx_lost, static_cast<std::uint64_t>(kSent - received));
}

TEST(UdpBusTest, DiscardsDatagramsFromOtherHosts) {
  RawPeer stranger;
  UdpBus bus(local_config());
  bus.set_peer("127.0.0.2", 20000);  // the configured peer is another address
  stranger.send_to(bus.local_port(), datagram(0, {make_frame(0x190, 0)}));
  can_frame f{};
  RxInfo info{};
  EXPECT_EQ(receive_within(bus, f, info), RxStatus::Discarded);
  EXPECT_EQ(bus.udp_stats().rx_foreign, 1U);

  UdpBus::Config open = local_config();
  open.accept_any_sender = true;
  UdpBus any(open);
  any.set_peer("127.0.0.2", 20000);
  stranger.send_to(any.local_port(), datagram(0, {make_frame(0x190, 0)}));
  EXPECT_EQ(receive_within(any, f, info), RxStatus::Frame);
}

TEST(UdpBusTest, SendFaultsAreCountedNotRetried) {
  UdpBus bus(local_config());  // no peer yet
  EXPECT_EQ(bus.send(make_frame(0x190, 1)), TxStatus::NoDevice);
  EXPECT_EQ(bus.stats().tx_enodev, 1U);
  bus.set_peer("127.0.0.1", 9);
  EXPECT_EQ(bus.send(make_frame(0x190, 9)), TxStatus::InvalidFrame);
  EXPECT_EQ(bus.send(make_frame(0xFFF, 1)), TxStatus::InvalidFrame);
  EXPECT_EQ(bus.stats().tx_invalid, 2U);
  EXPECT_EQ(bus.stats().tx_frames, 0U);
}

TEST(UdpBusTest, ConstructorReportsSetupErrors) {
  UdpBus::Config bad = local_config();
  bad.local_address = "localhost";
  EXPECT_THROW(UdpBus{bad}, std::invalid_argument);
  UdpBus::Config bad_peer = local_config();
  bad_peer.peer_address = "1.2.3";
  EXPECT_THROW(UdpBus{bad_peer}, std::invalid_argument);

  UdpBus first(local_config());
  UdpBus::Config same = local_config();
  same.local_port = first.local_port();
  try {
    UdpBus second(same);
    FAIL() << "binding a port in use must throw";
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code().value(), EADDRINUSE);
    const std::string what = e.what();
    EXPECT_NE(what.find("bind udp 127.0.0.1:" + std::to_string(first.local_port())), std::string::npos) << what;
  }
}

TEST(UdpBusTest, ServiceAndBeginCycleAreNoOps) {
  UdpBus bus(local_config());
  bus.begin_cycle();
  EXPECT_EQ(bus.service(), ServiceStatus::Healthy);
}

TEST(UdpBusTest, StepDoesNotAllocate) {
  UdpBus a(local_config());
  UdpBus b(local_config());
  a.set_peer("127.0.0.1", b.local_port());
  b.set_peer("127.0.0.1", a.local_port());
  const can_frame frame = make_frame(0x190, 8, {1, 2, 3, 4, 5, 6, 7, 8});
  int received = 0;
  can_frame f{};
  RxInfo info{};
  pdr::test::AllocationCounter counter;
  for (int i = 0; i < 500; ++i) {
    if (a.send(frame) != TxStatus::Sent) break;
    for (int spin = 0; spin < 10000; ++spin) {
      const RxStatus s = b.receive(f, info);
      if (s == RxStatus::Frame) {
        ++received;
        break;
      }
      if (s != RxStatus::Empty) break;
    }
  }
  static_cast<void>(b.receive(f, info));
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_EQ(received, 500);
}

}  // namespace
}  // namespace pdr::can

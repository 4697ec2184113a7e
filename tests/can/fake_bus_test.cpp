// FakeBus: scripted receive queue with delays in cycles, injected faults mirroring the kernel's
// (error frames, ENETDOWN/ENODEV once then on every write, ENOBUFS, drop counts, bad reads), the
// rebind handshake, and the sent-frame record. No allocation after construction.
#include "can/fake_bus.hpp"

#include <linux/can/error.h>

#include <gtest/gtest.h>

#include <cerrno>
#include <atomic>
#include <stdexcept>
#include <thread>

#include "can/encoder_codec.hpp"
#include "can_test_util.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::can {
namespace {

using test::make_frame;

TEST(FakeBusTest, ReceivesPushedFramesInOrderThenEmpty) {
  FakeBus bus;
  ASSERT_TRUE(bus.push_frame(make_frame(0x190, 1, {1})));
  ASSERT_TRUE(bus.push_frame(make_frame(0x191, 1, {2})));
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(f.can_id, 0x190U);
  EXPECT_EQ(info.clock, RxClock::Simulated);
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(f.can_id, 0x191U);
  EXPECT_EQ(bus.receive(f, info), RxStatus::Empty);
  EXPECT_EQ(bus.stats().rx_frames, 2U);
  EXPECT_EQ(bus.queued(), 0U);
}

TEST(FakeBusTest, DelaysFramesByCyclesWithoutBlockingLaterOnes) {
  FakeBus bus(FakeBus::Config{.rx_capacity = 8, .tx_capacity = 8, .cycle_period = std::chrono::microseconds(500)});
  ASSERT_TRUE(bus.push_frame(make_frame(0x190, 0), 2));
  ASSERT_TRUE(bus.push_frame(make_frame(0x191, 0), 0));
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);  // cycle 0: the undelayed one overtakes
  EXPECT_EQ(f.can_id, 0x191U);
  EXPECT_EQ(bus.receive(f, info), RxStatus::Empty);
  bus.begin_cycle();  // cycle 1
  EXPECT_EQ(bus.receive(f, info), RxStatus::Empty);
  bus.begin_cycle();  // cycle 2
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(f.can_id, 0x190U);
  EXPECT_EQ(info.timestamp, std::chrono::microseconds(1000));
  EXPECT_EQ(bus.cycle(), 2U);
}

TEST(FakeBusTest, DeliversBadFramesAsTheKernelWould) {
  FakeBus bus;
  ASSERT_TRUE(bus.push_frame(make_frame(0x190 | CAN_RTR_FLAG, 8)));
  ASSERT_TRUE(bus.push_frame(make_frame(0x190, 3)));
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(decode_encoder(f, EncoderLayout{}).status, CodecStatus::RemoteFrame);
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(decode_encoder(f, EncoderLayout{}).status, CodecStatus::DlcTooShort);
}

TEST(FakeBusTest, InjectsErrorFramesCountedByClass) {
  FakeBus bus;
  ASSERT_TRUE(bus.push_error_frame(CAN_ERR_BUSOFF));
  ASSERT_TRUE(bus.push_error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_OVERFLOW));
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(bus.receive(f, info), RxStatus::ErrorFrame);
  EXPECT_EQ(f.can_id, CAN_ERR_FLAG | CAN_ERR_BUSOFF);
  EXPECT_EQ(f.len, CAN_ERR_DLC);
  ASSERT_EQ(bus.receive(f, info), RxStatus::ErrorFrame);
  EXPECT_EQ(bus.stats().rx_error_frames, 2U);
  EXPECT_EQ(bus.stats().error_frames.bus_off, 1U);
  EXPECT_EQ(bus.stats().error_frames.controller_rx_overflow, 1U);
}

TEST(FakeBusTest, InjectsOneShotReceiveFaultsAndBadReads) {
  FakeBus bus;
  ASSERT_TRUE(bus.push_rx_fault(RxStatus::IoError));
  ASSERT_TRUE(bus.push_discard());
  EXPECT_FALSE(bus.push_rx_fault(RxStatus::Frame));
  can_frame f{};
  RxInfo info{};
  EXPECT_EQ(bus.receive(f, info), RxStatus::IoError);
  EXPECT_EQ(info.error, EIO);
  EXPECT_EQ(bus.receive(f, info), RxStatus::Discarded);
  EXPECT_EQ(bus.receive(f, info), RxStatus::Empty);
  EXPECT_EQ(bus.stats().rx_io_errors, 1U);
  EXPECT_EQ(bus.stats().rx_bad_size, 1U);
  EXPECT_EQ(bus.stats().rx_discarded, 1U);
  EXPECT_EQ(bus.service(), ServiceStatus::Healthy) << "an I/O error asks for no rebind";
}

TEST(FakeBusTest, ReportsKernelDropsOnTheNextFrame) {
  FakeBus bus;
  bus.add_kernel_drops(5);
  ASSERT_TRUE(bus.push_frame(make_frame(0x190, 0)));
  ASSERT_TRUE(bus.push_frame(make_frame(0x190, 0)));
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(info.dropped_before, 5U);
  EXPECT_EQ(info.flags, kRxKernelDrops);
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(info.dropped_before, 0U);
  EXPECT_EQ(bus.stats().rx_kernel_dropped, 5U);
}

TEST(FakeBusTest, RecordsSentFramesWithTheirCycle) {
  FakeBus bus(FakeBus::Config{.rx_capacity = 4, .tx_capacity = 2, .cycle_period = std::chrono::milliseconds(1)});
  ASSERT_EQ(bus.send(make_frame(0x080, 0)), TxStatus::Sent);
  bus.begin_cycle();
  ASSERT_EQ(bus.send(make_frame(0x220, 4, {1, 2, 3, 4})), TxStatus::Sent);
  ASSERT_EQ(bus.send(make_frame(0x221, 0)), TxStatus::Sent);  // beyond the record: counted
  ASSERT_EQ(bus.sent().size(), 2U);
  EXPECT_EQ(bus.sent()[0].frame.can_id, 0x080U);
  EXPECT_EQ(bus.sent()[0].cycle, 0U);
  EXPECT_EQ(bus.sent()[1].frame.data[3], 4);
  EXPECT_EQ(bus.sent()[1].cycle, 1U);
  EXPECT_EQ(bus.sent_overflow(), 1U);
  EXPECT_EQ(bus.stats().tx_frames, 3U);
  bus.clear_sent();
  EXPECT_TRUE(bus.sent().empty());
}

TEST(FakeBusTest, InjectedSendFaultsAreCountedAndNotRecorded) {
  FakeBus bus;
  bus.fail_sends(TxStatus::QueueFull, 2);
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::QueueFull);
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::QueueFull);
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::Sent);
  EXPECT_EQ(bus.stats().tx_enobufs, 2U);
  EXPECT_EQ(bus.stats().last_errno, ENOBUFS);
  EXPECT_EQ(bus.sent().size(), 1U);
  bus.fail_sends(TxStatus::IoError, 1);
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::IoError);
  EXPECT_EQ(bus.stats().tx_io_errors, 1U);
  EXPECT_EQ(bus.send(make_frame(0x220, 9)), TxStatus::InvalidFrame);
  EXPECT_EQ(bus.stats().tx_invalid, 1U);
}

TEST(FakeBusTest, LinkDownThenUpRebindsThroughService) {
  FakeBus bus;
  ASSERT_TRUE(bus.push_frame(make_frame(0x190, 0)));
  bus.set_link(FakeBus::Link::Down);
  can_frame f{};
  RxInfo info{};
  EXPECT_EQ(bus.receive(f, info), RxStatus::LinkDown);
  EXPECT_EQ(info.error, ENETDOWN);
  EXPECT_EQ(bus.receive(f, info), RxStatus::Empty) << "ENETDOWN is reported once, like sk_err";
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::LinkDown);
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::LinkDown);
  EXPECT_EQ(bus.stats().rx_enetdown, 1U);
  EXPECT_EQ(bus.stats().tx_enetdown, 2U);
  EXPECT_EQ(bus.service(), ServiceStatus::Waiting);

  bus.set_link(FakeBus::Link::Up);
  EXPECT_EQ(bus.service(), ServiceStatus::Published);
  EXPECT_EQ(bus.service(), ServiceStatus::AwaitingAdoption);
  bus.begin_cycle();
  EXPECT_EQ(bus.stats().reopens, 1U);
  EXPECT_EQ(bus.service(), ServiceStatus::Healthy);
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::Sent);

  // A second outage is reported again.
  bus.set_link(FakeBus::Link::Down);
  EXPECT_EQ(bus.receive(f, info), RxStatus::LinkDown);
}

TEST(FakeBusTest, DeletedInterfaceStaysUnboundUntilRebind) {
  FakeBus bus;
  bus.set_link(FakeBus::Link::Gone);
  can_frame f{};
  RxInfo info{};
  EXPECT_EQ(bus.receive(f, info), RxStatus::NoDevice);
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::NoDevice);
  bus.set_link(FakeBus::Link::Up);  // re-added: the old socket is still unbound
  ASSERT_TRUE(bus.push_frame(make_frame(0x190, 0)));
  EXPECT_EQ(bus.receive(f, info), RxStatus::Empty);
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::NoDevice);
  EXPECT_EQ(bus.stats().rx_enodev, 1U);
  EXPECT_EQ(bus.stats().tx_enodev, 2U);
  EXPECT_EQ(bus.service(), ServiceStatus::Published);
  bus.begin_cycle();
  EXPECT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(bus.send(make_frame(0x220, 4)), TxStatus::Sent);
  EXPECT_EQ(bus.stats().reopens, 1U);
}

TEST(FakeBusTest, PushFailsWhenTheQueueIsFull) {
  FakeBus bus(FakeBus::Config{.rx_capacity = 2, .tx_capacity = 1, .cycle_period = std::chrono::milliseconds(1)});
  EXPECT_TRUE(bus.push_frame(make_frame(1, 0)));
  EXPECT_TRUE(bus.push_frame(make_frame(2, 0), 5));
  EXPECT_FALSE(bus.push_frame(make_frame(3, 0)));
  can_frame f{};
  RxInfo info{};
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_TRUE(bus.push_frame(make_frame(3, 0))) << "a slot frees once the oldest entry is received";
  ASSERT_EQ(bus.receive(f, info), RxStatus::Frame);
  EXPECT_EQ(f.can_id, 3U);
}

TEST(FakeBusTest, RejectsInvalidConfig) {
  EXPECT_THROW(FakeBus(FakeBus::Config{.rx_capacity = 0, .tx_capacity = 1, .cycle_period = std::chrono::milliseconds(1)}),
               std::invalid_argument);
  EXPECT_THROW(FakeBus(FakeBus::Config{.rx_capacity = 1, .tx_capacity = 0, .cycle_period = std::chrono::milliseconds(1)}),
               std::invalid_argument);
  EXPECT_THROW(FakeBus(FakeBus::Config{.rx_capacity = 1, .tx_capacity = 1, .cycle_period = std::chrono::nanoseconds(0)}),
               std::invalid_argument);
}

TEST(FakeBusTest, ServiceAndLinkChangesMayComeFromAnotherThread) {
  // The supervisor thread flips the link and calls service() while the RT thread cycles: the
  // handover is atomics only (run under TSan to check). The RT thread calls only what the Bus
  // threading contract gives it (begin_cycle, receive, send, stats); the supervisor calls service()
  // and set_link(). No deadline: each round waits for what the RT side reports having seen, so the
  // test takes as long as the scheduler needs and cannot time out under load.
  //   round: a burst of unsynchronized flips (races with the RT thread's cycles), then
  //          set_link(Down) -> wait until the RT thread saw a send fail with LinkDown in a cycle that
  //          began after the flip -> set_link(Up) -> service() until the RT thread has adopted a rebind.
  constexpr int kRounds = 50;
  FakeBus bus;
  std::atomic<bool> stop{false};
  std::atomic<int> round{0};                    // supervisor -> RT: the round whose Down is set
  std::atomic<int> down_seen{0};                // RT -> supervisor: the round whose Down a send saw
  std::atomic<std::uint64_t> reopens_at_seen{0};  // RT's reopens when it saw it
  std::atomic<std::uint64_t> reopens{0};        // RT's reopens after each cycle
  std::atomic<std::uint64_t> cycles{0};
  int published = 0;                            // supervisor only
  std::thread rt([&] {
    while (!stop.load()) {
      const int r = round.load();  // before this cycle's sends: they run after round r's Down
      bus.begin_cycle();
      can_frame f{};
      RxInfo info{};
      static_cast<void>(bus.receive(f, info));
      const TxStatus st = bus.send(make_frame(0x220, 4));
      if (st == TxStatus::LinkDown && r > down_seen.load()) {
        reopens_at_seen.store(bus.stats().reopens);
        down_seen.store(r);
      }
      reopens.store(bus.stats().reopens);
      cycles.fetch_add(1);
      std::this_thread::yield();
    }
  });
  auto service = [&] {
    if (bus.service() == ServiceStatus::Published) ++published;
    std::this_thread::yield();
  };
  for (int r = 1; r <= kRounds; ++r) {
    for (int i = 0; i < 20; ++i) {
      bus.set_link(i % 2 == 0 ? FakeBus::Link::Down : FakeBus::Link::Up);
      service();
    }
    bus.set_link(FakeBus::Link::Down);
    round.store(r);
    while (down_seen.load() < r) service();  // Waiting while the link is down
    // The RT thread requested a rebind in that cycle; only an adoption clears the request, so
    // service() publishes one (or one is already pending) and the RT thread adopts it.
    const std::uint64_t before = reopens_at_seen.load();
    bus.set_link(FakeBus::Link::Up);
    while (reopens.load() <= before) service();
  }
  stop.store(true);
  rt.join();
  bus.begin_cycle();  // the RT side is stopped: adopt a rebind published after its last cycle, if any
  EXPECT_GE(bus.stats().reopens, static_cast<std::uint64_t>(kRounds)) << "each round adopts at least one rebind";
  EXPECT_EQ(bus.stats().reopens, static_cast<std::uint64_t>(published)) << "every publish adopted exactly once";
  EXPECT_GT(cycles.load(), 0U);
}

TEST(FakeBusTest, StepDoesNotAllocate) {
  FakeBus bus(FakeBus::Config{.rx_capacity = 64, .tx_capacity = 4096, .cycle_period = std::chrono::milliseconds(1)});
  int received = 0;
  pdr::test::AllocationCounter counter;
  for (int cycle = 0; cycle < 1000; ++cycle) {
    bus.begin_cycle();
    if (!bus.push_frame(make_frame(0x190, 8), 1)) break;
    if (cycle % 100 == 0 && !bus.push_error_frame(CAN_ERR_BUSOFF)) break;
    can_frame f{};
    RxInfo info{};
    for (RxStatus s; (s = bus.receive(f, info)) != RxStatus::Empty;) received += s == RxStatus::Frame ? 1 : 0;
    if (bus.send(make_frame(0x220, 4)) != TxStatus::Sent) break;
    static_cast<void>(bus.service());
  }
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_EQ(received, 999);
  EXPECT_EQ(bus.sent().size(), 1000U);
}

}  // namespace
}  // namespace pdr::can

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
  // handover is atomics only (run under TSan to check).
  FakeBus bus;
  std::atomic<bool> stop{false};
  std::atomic<int> published{0};
  std::thread supervisor([&] {
    for (int i = 0; i < 200; ++i) {
      bus.set_link(i % 2 == 0 ? FakeBus::Link::Down : FakeBus::Link::Up);
      for (int k = 0; k < 50; ++k) {
        if (bus.service() == ServiceStatus::Published) published.fetch_add(1);
        std::this_thread::yield();
      }
    }
    bus.set_link(FakeBus::Link::Up);
    while (!stop.load()) {
      if (bus.service() == ServiceStatus::Published) published.fetch_add(1);
      std::this_thread::yield();
    }
  });
  std::uint64_t cycles = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline) {
    bus.begin_cycle();
    ++cycles;
    can_frame f{};
    RxInfo info{};
    static_cast<void>(bus.receive(f, info));
    static_cast<void>(bus.send(make_frame(0x220, 4)));
    if (cycles > 1000 && bus.stats().reopens > 0 && bus.service() == ServiceStatus::Healthy) break;
  }
  stop.store(true);
  supervisor.join();
  bus.begin_cycle();  // adopts a rebind published after the loop's last cycle, if any
  EXPECT_GT(bus.stats().reopens, 0U);
  EXPECT_EQ(bus.stats().reopens, static_cast<std::uint64_t>(published.load())) << "every publish adopted exactly once";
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

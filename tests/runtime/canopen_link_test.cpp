// CanopenLink, the RT half of the CANopen master: heartbeat consumers timed against the consumer
// time, an unexpected boot-up seen as a reset in the cycle it arrives, EMCY, the frames forwarded to
// the master, pdrd's heartbeat on its grid, the master's frames sent after the loop's, the valve's
// state machine, and no allocation in any of it.
#include "runtime/canopen_link.hpp"

#include <gtest/gtest.h>

#include "can/fake_bus.hpp"
#include "canopen/sdo.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::runtime {
namespace {

using namespace std::chrono_literals;
constexpr std::int64_t kMs = 1'000'000;

struct Rig {
  SpscQueue<can_frame> tx{64};
  SpscQueue<ServiceFrame> rx{64};
  CanopenLinkSettings settings = [] {
    CanopenLinkSettings s;
    s.valve_status.control_word.id = s.valve_status.spool.id = 0x1A0;
    return s;
  }();
  CanopenLink link{settings, tx, rx};

  void heartbeat(CanopenNode n, canopen::NmtState st, std::int64_t t) {
    ASSERT_TRUE(link.on_frame(canopen::make_heartbeat(settings.node[static_cast<std::size_t>(n)], st), t));
  }
  void valve_status(std::uint16_t word, std::int64_t t) {
    can_frame f{};
    ASSERT_EQ(can::encode_valve(0.0, word, settings.valve_status, f), can::CodecStatus::Ok);
    ASSERT_TRUE(link.on_frame(f, t));
  }
  /// Both nodes booted and operational, the valve ACTIVE, at t.
  void all_ready(std::int64_t t) {
    heartbeat(CanopenNode::Encoder, canopen::NmtState::Operational, t);
    heartbeat(CanopenNode::Valve, canopen::NmtState::Operational, t);
    link.mark_booted(CanopenNode::Encoder, true);
    link.mark_booted(CanopenNode::Valve, true);
    valve_status(0x000F, t);
  }
  /// The oldest forwarded frame (can_id 0xFFFFFFFF when none), popped.
  ServiceFrame pop_rx() {
    ServiceFrame out{};
    out.frame.can_id = 0xFFFFFFFF;
    if (const ServiceFrame* f = rx.front()) {
      out = *f;
      rx.pop();
    }
    return out;
  }
  std::size_t drain_rx() {
    std::size_t n = 0;
    while (rx.front()) {
      rx.pop();
      ++n;
    }
    return n;
  }
};

TEST(CanopenLinkTest, ReadyOnlyWhenBootedOperationalFreshAndTheValveNotFaulted) {
  Rig r;
  EXPECT_FALSE(r.link.supervise(0).ready) << "nothing heard";
  r.heartbeat(CanopenNode::Encoder, canopen::NmtState::Operational, 0);
  r.heartbeat(CanopenNode::Valve, canopen::NmtState::Operational, 0);
  EXPECT_FALSE(r.link.supervise(1 * kMs).ready) << "heard but not booted by the master";
  r.link.mark_booted(CanopenNode::Encoder, true);
  r.link.mark_booted(CanopenNode::Valve, true);
  r.valve_status(0x000F, 1 * kMs);
  EXPECT_TRUE(r.link.supervise(2 * kMs).ready);
  r.valve_status(0x0003, 3 * kMs);  // FAULT_HOLD
  const auto s = r.link.supervise(3 * kMs);
  EXPECT_FALSE(s.ready);
  EXPECT_TRUE(s.valve_fault_now);
  EXPECT_FALSE(r.link.supervise(4 * kMs).valve_fault_now) << "reported once, on entry";
  r.valve_status(0x000F, 5 * kMs);
  EXPECT_TRUE(r.link.supervise(5 * kMs).ready);
  r.heartbeat(CanopenNode::Valve, canopen::NmtState::PreOperational, 6 * kMs);
  const auto left = r.link.supervise(6 * kMs);
  EXPECT_FALSE(left.ready) << "a node that left OPERATIONAL sends no PDO";
  EXPECT_EQ(left.lost, 1U << static_cast<unsigned>(CanopenNode::Valve)) << "and is a loss: booted again";
  EXPECT_EQ(r.link.drops(CanopenNode::Valve), 1U);
}

// The heartbeat consumer: the node is lost in the first cycle whose time is past the last heartbeat
// + the consumer time, so the loop's safe command follows within the consumer time + one cycle.
TEST(CanopenLinkTest, AHeartbeatOlderThanTheConsumerTimeIsALossInThatCycle) {
  Rig r;
  r.all_ready(0);
  std::int64_t lost_at = -1;
  for (std::int64_t k = 1; k <= 400; ++k) {
    const std::int64_t t = k * kMs;
    if (k % 50 == 0 && k <= 100) r.heartbeat(CanopenNode::Encoder, canopen::NmtState::Operational, t);
    if (k % 50 == 0) r.heartbeat(CanopenNode::Valve, canopen::NmtState::Operational, t);
    const auto s = r.link.supervise(t);
    if (s.lost != 0) {
      EXPECT_EQ(s.lost, 1U << static_cast<unsigned>(CanopenNode::Encoder));
      lost_at = k;
      break;
    }
    EXPECT_TRUE(s.ready) << k;
  }
  EXPECT_EQ(lost_at, 100 + 150 + 1) << "last heartbeat at 100 ms, consumer time 150 ms, 1 ms cycles";
  EXPECT_EQ(r.link.stats().losses[0], 1U);
  EXPECT_FALSE(r.link.node(CanopenNode::Encoder).booted) << "the master must boot it again";
  EXPECT_EQ(r.link.supervise(260 * kMs).lost, 0U) << "one loss, not one per cycle";
}

TEST(CanopenLinkTest, ABootUpFromABootedNodeIsAResetInTheCycleItArrives) {
  Rig r;
  r.all_ready(0);
  r.valve_status(0x000F, 1 * kMs);  // a status since the boot
  EXPECT_TRUE(r.link.supervise(1 * kMs).ready);
  r.heartbeat(CanopenNode::Valve, canopen::NmtState::BootUp, 2 * kMs);
  const auto s = r.link.supervise(2 * kMs);
  EXPECT_EQ(s.reset, 1U << static_cast<unsigned>(CanopenNode::Valve));
  EXPECT_FALSE(s.ready);
  EXPECT_EQ(r.link.drops(CanopenNode::Valve), 1U);
  EXPECT_EQ(r.link.valve_status_word(), 0U) << "the word from before the reset is gone";
  EXPECT_EQ(r.link.supervise(3 * kMs).reset, 0U);
  // A boot-up before the master's boot (the first power-on) is no reset.
  Rig fresh;
  fresh.heartbeat(CanopenNode::Encoder, canopen::NmtState::BootUp, 0);
  EXPECT_EQ(fresh.link.supervise(0).reset, 0U);
}

TEST(CanopenLinkTest, EmergenciesAreLatchedPerNodeButTheErrorResetIsNot) {
  Rig r;
  ASSERT_TRUE(r.link.on_frame(canopen::make_emcy(0x20, {0x8130, 0x11, {0x6E, 0, 0, 0, 0}}), 5 * kMs));
  const auto s = r.link.supervise(5 * kMs);
  EXPECT_EQ(s.emergency, 1U << static_cast<unsigned>(CanopenNode::Valve));
  EXPECT_EQ(r.link.node(CanopenNode::Valve).last_emcy.code, 0x8130);
  ASSERT_TRUE(r.link.on_frame(canopen::make_emcy(0x20, {}), 6 * kMs));
  EXPECT_EQ(r.link.supervise(6 * kMs).emergency, 0U);
  EXPECT_EQ(r.link.stats().emergencies[1], 2U);
}

TEST(CanopenLinkTest, TheNodesServiceFramesGoToTheMasterWithTheirTimeAndNothingElseIsTaken) {
  Rig r;
  EXPECT_TRUE(r.link.on_frame(canopen::make_sdo_download_done(0x10, {0x1017, 0}), 7 * kMs));
  EXPECT_TRUE(r.link.on_frame(canopen::make_heartbeat(0x20, canopen::NmtState::PreOperational), 8 * kMs));
  EXPECT_TRUE(r.link.on_frame(canopen::make_emcy(0x10, {0x5000, 1, {}}), 9 * kMs));
  const ServiceFrame first = r.pop_rx();
  EXPECT_EQ(first.frame.can_id, 0x590U);
  EXPECT_EQ(first.t_ns, 7 * kMs);
  EXPECT_EQ(r.drain_rx(), 2U);
  r.valve_status(0x0009, 10 * kMs);
  EXPECT_EQ(r.drain_rx(), 0U) << "the status PDO is the loop's, decoded here, not the master's";
  EXPECT_EQ(r.link.valve_state(), canopen::ValveState::Disabled);
  for (canid_t other : {0x190U, 0x080U, 0x711U, 0x591U, 0x701U}) {  // the encoder PDO, SYNC, strangers, pdrd's own
    can_frame f{};
    f.can_id = other;
    f.len = 1;
    EXPECT_FALSE(r.link.on_frame(f, 0)) << std::hex << other;
  }
  EXPECT_EQ(r.drain_rx(), 0U);
}

TEST(CanopenLinkTest, PdrdsHeartbeatKeepsItsGridAndTheMastersFramesFollowAFewPerCycle) {
  Rig r;
  can::FakeBus bus;
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(r.tx.try_push(canopen::make_sdo_upload(0x10, {0x1000, 0})));
  std::vector<std::int64_t> heartbeats;
  std::vector<std::size_t> per_cycle;
  for (std::int64_t k = 0; k < 160; ++k) {
    bus.begin_cycle();
    bus.clear_sent();
    r.link.transmit(bus, k * kMs);
    std::size_t sdo = 0;
    for (const auto& f : bus.sent()) {
      if (f.frame.can_id == 0x701) {
        EXPECT_EQ(f.frame.len, 1);
        EXPECT_EQ(f.frame.data[0], 0x05) << "pdrd is operational";
        heartbeats.push_back(k);
      } else if (f.frame.can_id == 0x610) {
        ++sdo;
      }
    }
    per_cycle.push_back(sdo);
  }
  EXPECT_EQ(heartbeats, (std::vector<std::int64_t>{0, 50, 100, 150}));
  EXPECT_EQ(per_cycle[0], 4U);
  EXPECT_EQ(per_cycle[1], 4U);
  EXPECT_EQ(per_cycle[2], 2U);
  EXPECT_EQ(per_cycle[3], 0U);
  // A full transmit queue keeps the master's frame for the next cycle.
  ASSERT_TRUE(r.tx.try_push(canopen::make_sdo_upload(0x20, {0x1000, 0})));
  bus.begin_cycle();
  bus.clear_sent();
  bus.fail_sends(can::TxStatus::QueueFull, 1);
  r.link.transmit(bus, 161 * kMs);
  EXPECT_NE(r.tx.front(), nullptr);
  bus.begin_cycle();
  r.link.transmit(bus, 162 * kMs);
  EXPECT_EQ(r.tx.front(), nullptr);
  EXPECT_EQ(r.link.stats().master_frames_sent, 11U);
}

TEST(CanopenLinkTest, TheValveIsWalkedUpOnlyOnceTheMasterBootedIt) {
  Rig r;
  r.valve_status(0x0008, 0);  // INIT
  EXPECT_EQ(r.link.valve_output(true).control_word, canopen::control_word::kDisabled) << "not booted: safe word";
  r.link.mark_booted(CanopenNode::Valve, true);
  EXPECT_EQ(r.link.valve_output(true).control_word, canopen::control_word::kDisabled);
  r.valve_status(0x0009, 1);
  EXPECT_EQ(r.link.valve_output(true).control_word, canopen::control_word::kHolding);
  r.valve_status(0x000B, 2);
  EXPECT_EQ(r.link.valve_output(true).control_word, canopen::control_word::kActive);
  r.valve_status(0x000F, 3);
  EXPECT_TRUE(r.link.valve_output(true).following);
  EXPECT_FALSE(r.link.valve_output(false).following);
}

TEST(CanopenLinkTest, NothingAllocatesPerFrameOrPerCycle) {
  Rig r;
  can::FakeBus bus;
  r.all_ready(0);
  std::size_t allocations = 0;
  for (std::int64_t k = 1; k < 3000; ++k) {
    const can_frame hb = canopen::make_heartbeat(0x10, canopen::NmtState::Operational);
    const can_frame emcy = canopen::make_emcy(0x20, {0x8210, 0x10, {}});
    (void)r.tx.try_push(canopen::make_sdo_upload(0x10, {0x1000, 0}));
    bus.begin_cycle();
    bus.clear_sent();
    {
      test::AllocationCounter count;
      (void)r.link.on_frame(hb, k * kMs);
      if (k % 100 == 0) (void)r.link.on_frame(emcy, k * kMs);
      (void)r.link.supervise(k * kMs);
      (void)r.link.valve_output(true);
      r.link.transmit(bus, k * kMs);
      allocations += count.allocations() + count.deallocations();
    }
    r.drain_rx();
  }
  EXPECT_EQ(allocations, 0U);
}

TEST(CanopenLinkTest, RefusesSettingsItCannotSupervise) {
  SpscQueue<can_frame> tx{4};
  SpscQueue<ServiceFrame> rx{4};
  CanopenLinkSettings same;
  same.node = {0x10, 0x10};
  EXPECT_THROW(CanopenLink(same, tx, rx), std::invalid_argument);
  CanopenLinkSettings master;
  master.master = 0x20;
  EXPECT_THROW(CanopenLink(master, tx, rx), std::invalid_argument);
  CanopenLinkSettings zero;
  zero.heartbeat_timeout[1] = 0ns;
  EXPECT_THROW(CanopenLink(zero, tx, rx), std::invalid_argument);
  CanopenLinkSettings bad_status;
  bad_status.valve_status.dlc = 9;
  EXPECT_THROW(CanopenLink(bad_status, tx, rx), std::invalid_argument);
}

}  // namespace
}  // namespace pdr::runtime

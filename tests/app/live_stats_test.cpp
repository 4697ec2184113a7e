// LiveStats, what `status` shows of the running loop: the window's percentiles against ranks worked
// out by hand (the sample at rank ceil(q n)), the window forgetting what is older than it, the
// since-start histograms keeping it, the state a record shows, and a fault's history.
#include "app/live_stats.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>

namespace pdr::app {
namespace {

using runtime::CycleRecord;

CycleRecord record(std::int32_t wake_ns, std::int32_t exec_ns, std::uint32_t flags = runtime::kCycleControlled,
                   std::uint32_t faults = 0) {
  CycleRecord r;
  r.wake_latency_ns = wake_ns;
  r.exec_ns = exec_ns;
  r.flags = flags;
  r.faults = faults;
  return r;
}

TEST(LiveStatsTest, WindowPercentilesAreTheSamplesAtRankCeilQN) {
  LiveStats s(100.0, std::chrono::seconds(10));  // a window of 1000 records
  // wake = 1, 2, ..., 1000 us in a shuffled order (k * 7 mod 1000 visits every residue: 7 and 1000
  // are coprime); exec = twice that.
  for (int k = 0; k < 1000; ++k) {
    const int v = (k * 7) % 1000 + 1;
    s.on_record(record(v * 1000, 2 * v * 1000));
  }
  const LiveStats::Percentiles w = s.wake_window();
  EXPECT_EQ(w.samples, 1000u);
  EXPECT_DOUBLE_EQ(w.p50_us, 500.0);   // rank 500
  EXPECT_DOUBLE_EQ(w.p99_us, 990.0);   // rank 990
  EXPECT_DOUBLE_EQ(w.p999_us, 999.0);  // rank 999
  EXPECT_DOUBLE_EQ(w.max_us, 1000.0);
  const LiveStats::Percentiles x = s.exec_window();
  EXPECT_DOUBLE_EQ(x.p50_us, 1000.0);
  EXPECT_DOUBLE_EQ(x.max_us, 2000.0);
}

TEST(LiveStatsTest, WindowForgetsWhatIsOlderAndEveryNewRecordCounts) {
  LiveStats s(10.0, std::chrono::seconds(10));  // 100 records
  for (int k = 0; k < 100; ++k) s.on_record(record(1'000'000, 1000));  // 1000 us each
  EXPECT_DOUBLE_EQ(s.wake_window().max_us, 1000.0);
  EXPECT_DOUBLE_EQ(s.wake_window().max_us, 1000.0) << "asked twice, no new record: the same";
  // One new record: seen at once, although the window was just worked out.
  s.on_record(record(5'000'000, 1000));
  EXPECT_DOUBLE_EQ(s.wake_window().max_us, 5000.0);
  EXPECT_DOUBLE_EQ(s.wake_window().p50_us, 1000.0);
  // 100 more of 10 us: the window holds only those; since start still has the 5000 us one.
  for (int k = 0; k < 100; ++k) s.on_record(record(10'000, 1000));
  const LiveStats::Percentiles w = s.wake_window();
  EXPECT_EQ(w.samples, 100u);
  EXPECT_DOUBLE_EQ(w.max_us, 10.0);
  EXPECT_DOUBLE_EQ(w.p999_us, 10.0);
  const LiveStats::Percentiles t = s.wake_total();
  EXPECT_EQ(t.samples, 201u);
  EXPECT_DOUBLE_EQ(t.max_us, 5000.0);
  EXPECT_GE(t.p50_us, 1000.0) << "101 of 201 samples are >= 1000 us";
  EXPECT_EQ(s.records(), 201u);
}

TEST(LiveStatsTest, EmptyWindowHasNoSamples) {
  const LiveStats s(1000.0);
  EXPECT_EQ(s.wake_window().samples, 0u);
  EXPECT_EQ(s.exec_total().samples, 0u);
  EXPECT_EQ(s.state(), AxisState::Starting);
  EXPECT_THROW(LiveStats(0.0), std::invalid_argument);
  EXPECT_THROW(LiveStats(100.0, std::chrono::seconds(0)), std::invalid_argument);
}

TEST(LiveStatsTest, StateIsWhatTheNewestRecordShows) {
  using runtime::Fault;
  using runtime::fault_bit;
  LiveStats s(100.0);
  s.on_record(record(0, 0, runtime::kCycleSafe));
  EXPECT_EQ(s.state(), AxisState::Waiting) << "safe command without a safe-state fault: the encoder coming up";
  s.on_record(record(0, 0, runtime::kCycleSafe, fault_bit(Fault::EncoderStale)));
  EXPECT_EQ(s.state(), AxisState::Safe);
  s.on_record(record(0, 0, runtime::kCycleSafe, fault_bit(Fault::InternalError)));
  EXPECT_EQ(s.state(), AxisState::Safe);
  s.on_record(record(0, 0, runtime::kCycleDisabled));
  EXPECT_EQ(s.state(), AxisState::Disabled);
  s.on_record(record(0, 0, runtime::kCycleControlled, fault_bit(Fault::Overrun)));
  EXPECT_EQ(s.state(), AxisState::Controlling) << "a fault that does not stop control";
}

TEST(LiveStatsTest, FaultHistoryIsTheSnapshotsCountAndTheNewestRaisesTime) {
  using runtime::Fault;
  LiveStats s(250.0);
  EXPECT_EQ(s.fault(Fault::Overrun).raised, 0u);
  EXPECT_DOUBLE_EQ(s.fault(Fault::Overrun).last_raised_s, -1.0);
  runtime::EventRecord e;
  e.code = runtime::EventCode::FaultRaised;
  e.a = static_cast<std::uint32_t>(Fault::Overrun);
  e.cycle = 500;
  s.on_event(e, 0.004);
  e.cycle = 750;
  s.on_event(e, 0.004);
  runtime::LoopSnapshot snap;
  snap.counters.fault_raised[static_cast<std::size_t>(Fault::Overrun)] = 2;
  s.on_snapshot(snap);
  EXPECT_EQ(s.fault(Fault::Overrun).raised, 2u);
  EXPECT_DOUBLE_EQ(s.fault(Fault::Overrun).last_raised_s, 3.0);  // cycle 750 at 4 ms
  EXPECT_EQ(s.fault(Fault::EncoderStale).raised, 0u);
  e.a = 200;  // not a fault: ignored, no out-of-range write
  s.on_event(e, 0.004);
  e.code = runtime::EventCode::LoopStarted;
  e.a = static_cast<std::uint32_t>(Fault::EncoderStale);
  s.on_event(e, 0.004);
  EXPECT_DOUBLE_EQ(s.fault(Fault::EncoderStale).last_raised_s, -1.0) << "only FaultRaised events count";
}

TEST(LiveStatsTest, LastCommandIsTheNewestAppliedOrRefusedOneDecodedFromItsEvent) {
  using runtime::CommandRefusal;
  using runtime::EventCode;
  using Kind = runtime::OperatorCommand::Kind;
  LiveStats s(250.0);
  EXPECT_FALSE(s.last_command().has_value());
  runtime::EventRecord e;  // as ControlLoop::apply emits them: a = kind (| refusal << 8), b = serial, x = value
  e.code = EventCode::CommandApplied;
  e.a = static_cast<std::uint32_t>(Kind::SetReference);
  e.b = 3;
  e.x = 0.5;
  e.cycle = 250;
  s.on_event(e, 0.004);
  ASSERT_TRUE(s.last_command().has_value());
  EXPECT_EQ(s.last_command()->serial, 3u);
  EXPECT_EQ(s.last_command()->kind, Kind::SetReference);
  EXPECT_TRUE(s.last_command()->applied);
  EXPECT_DOUBLE_EQ(s.last_command()->value, 0.5);
  EXPECT_DOUBLE_EQ(s.last_command()->t_s, 1.0);
  e.code = EventCode::CommandRefused;
  e.a = static_cast<std::uint32_t>(Kind::SetReference) | static_cast<std::uint32_t>(CommandRefusal::OutOfRange) << 8;
  e.b = 4;
  e.x = 9.0;
  s.on_event(e, 0.004);
  EXPECT_EQ(s.last_command()->serial, 4u);
  EXPECT_EQ(s.last_command()->kind, Kind::SetReference);
  EXPECT_FALSE(s.last_command()->applied);
  EXPECT_EQ(s.last_command()->refusal, CommandRefusal::OutOfRange);
  e.code = EventCode::CommandApplied;
  e.a = static_cast<std::uint32_t>(Kind::Disable);
  e.b = 5;
  s.on_event(e, 0.004);
  EXPECT_EQ(s.last_command()->kind, Kind::Disable);
  EXPECT_TRUE(s.last_command()->applied);
}

}  // namespace
}  // namespace pdr::app

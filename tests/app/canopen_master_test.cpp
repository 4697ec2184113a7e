// CanopenMaster with the RT loop over a FakeBus and two CANopen slaves written for this test from
// CiA 301/406/408 (NMT, an expedited SDO server with an object dictionary, heartbeat producers,
// PDOs only while OPERATIONAL, a valve state machine): cold boot to control, a refused write, a
// node's reset mid-run, a heartbeat loss and the node's return. Time runs on the loop's 1 ms grid;
// the master is served every 2 ms, as the supervisor does while a boot runs.
#include "app/canopen_master.hpp"

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <map>
#include <memory>

#include "app/supervisor_rig.hpp"
#include "can/encoder_codec.hpp"
#include "can/fake_bus.hpp"
#include "can/valve_codec.hpp"
#include "canopen/nmt.hpp"
#include "canopen/sdo.hpp"
#include "config/daemon_config.hpp"
#include "control/plant_model.hpp"
#include "runtime/control_loop.hpp"
#include "support/cia408_valve.hpp"

namespace pdr::app {
namespace {

using namespace std::chrono_literals;
using canopen::NmtState;

/// One slave: NMT, SDO server, heartbeat producer (0x1017), PDOs gated by NMT state.
struct Slave {
  canopen::NodeId id = 0;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t> od;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t> refuse;  // object → abort code
  NmtState state = NmtState::PreOperational;
  bool powered = true;
  bool silent_heartbeat = false;  // its heartbeat producer stops (firmware): PDOs still flow
  std::int64_t next_heartbeat = 0;

  void boot_up(can::FakeBus& bus, std::int64_t k) {
    state = NmtState::PreOperational;
    ASSERT_TRUE(bus.push_frame(canopen::make_heartbeat(id, NmtState::BootUp)));
    next_heartbeat = k + heartbeat_ms();
  }
  std::int64_t heartbeat_ms() const { return od.count({0x1017, 0}) ? od.at({0x1017, 0}) : 0; }
  /// A frame pdrd sent; replies go to `bus` (read by the loop next cycle).
  void take(const can_frame& f, can::FakeBus& bus, std::int64_t k) {
    if (!powered) return;
    const canid_t cid = f.can_id & CAN_SFF_MASK;
    if (cid == canopen::kNmtCobId) {
      const canopen::NmtFrame n = canopen::decode_nmt(f);
      if (n.status != can::CodecStatus::Ok || (n.node != 0 && n.node != id)) return;
      if (n.command == canopen::NmtCommand::ResetCommunication || n.command == canopen::NmtCommand::ResetNode) boot_up(bus, k);
      if (n.command == canopen::NmtCommand::Start) state = NmtState::Operational;
      if (n.command == canopen::NmtCommand::EnterPreOperational) state = NmtState::PreOperational;
      return;
    }
    const canopen::SdoRequest r = canopen::decode_sdo_request(f, id);
    if (r.status != can::CodecStatus::Ok) return;
    const auto key = std::pair{r.at.index, r.at.sub};
    if (auto it = refuse.find(key); it != refuse.end()) {
      ASSERT_TRUE(bus.push_frame(canopen::make_sdo_abort(id, r.at, it->second, true)));
    } else if (r.kind == canopen::SdoRequestKind::Download) {
      od[key] = r.value;
      ASSERT_TRUE(bus.push_frame(canopen::make_sdo_download_done(id, r.at)));
    } else if (r.kind == canopen::SdoRequestKind::Upload) {
      if (od.count(key)) ASSERT_TRUE(bus.push_frame(canopen::make_sdo_upload_data(id, r.at, od[key], 4)));
      else ASSERT_TRUE(bus.push_frame(canopen::make_sdo_abort(id, r.at, canopen::abort_code::kNoObject, true)));
    }
  }
  void tick(can::FakeBus& bus, std::int64_t k) {
    if (!powered || silent_heartbeat || heartbeat_ms() == 0 || k < next_heartbeat) return;
    ASSERT_TRUE(bus.push_frame(canopen::make_heartbeat(id, state)));
    next_heartbeat = k + heartbeat_ms();
  }
};

const std::string kCanopen =
    "canopen:\n  nodes: {encoder: {resolution: 4096}, valve: {}}\n";

struct World {
  World()
      : config(config::parse_daemon_config(
            test::daemon_yaml("astrom", "auto", 1000, "{value: 0.8, rate_limit_per_s: 0.5}") + kCanopen, "t.yaml")),
        bus(can::FakeBus::Config{.rx_capacity = 1024, .tx_capacity = 1024, .cycle_period = 1ms}),
        telemetry(1 << 16, 1 << 12),
        loop(config.loop, config.controller, bus, telemetry, tunings, &commands, &queues),
        master(config, CanopenMaster::Io{tx, rx, commands}),
        plant(control::PlantModel::zoh(config.controller.model.rational(), config.controller.model.dead_time_s, 1e-3)) {
    spdlog::set_level(spdlog::level::off);
    encoder.id = 0x10;
    encoder.od = {{{0x1000, 0}, 0x00020196}, {{0x6001, 0}, 4096}};
    valve.id = 0x20;
    valve.od = {{{0x1000, 0}, 0x00000198}, {{0x6311, 1}, 16384}, {{0x6320, 1}, 16384}, {{0x6321, 1}, 0xC000}};
    encoder.boot_up(bus, 0);  // power-on
    valve.boot_up(bus, 0);
  }

  void cycle() {
    bus.clear_sent();
    loop.run_cycle(std::chrono::nanoseconds(k * 1'000'000), 0ns);
    bool sync = false;
    for (const auto& s : bus.sent()) {
      const can_frame& f = s.frame;
      const canid_t id = f.can_id & CAN_SFF_MASK;
      log.push_back(f);
      if (id == 0x080) sync = true;
      if (id == 0x220 && valve.powered && valve.state == NmtState::Operational) {  // RPDO1, type 255
        const can::ValveCommand c = can::decode_valve(f, config.loop.frames.valve);
        ASSERT_EQ(c.status, can::CodecStatus::Ok);
        valve_model.take(c.control_word, c.spool_percent);
      }
      encoder.take(f, bus, k);
      valve.take(f, bus, k);
    }
    plant.update(valve_model.spool / 10.0);
    if (sync && encoder.powered && encoder.state == NmtState::Operational) {
      can_frame f{};
      ASSERT_EQ(can::encode_encoder(0, plant.output(), config.loop.frames.encoder, f), can::CodecStatus::Ok);
      ASSERT_TRUE(bus.push_frame(f));
    }
    if (sync && valve.powered && valve.state == NmtState::Operational) {
      can_frame f{};
      ASSERT_EQ(can::encode_valve(0.0, valve_model.status, *config.loop.frames.valve_status, f), can::CodecStatus::Ok);
      ASSERT_TRUE(bus.push_frame(f));
    }
    encoder.tick(bus, k);
    valve.tick(bus, k);
    while (const runtime::EventRecord* e = telemetry.events.front()) {
      if (e->code == runtime::EventCode::CanopenReady && ready_at < 0) ready_at = k;
      telemetry.events.pop();
    }
    while (const runtime::CycleRecord* r = telemetry.cycles.front()) {
      controlled = (r->flags & runtime::kCycleControlled) != 0;
      telemetry.cycles.pop();
    }
    while (const runtime::LoopSnapshot* sn = telemetry.snapshots.front()) {  // as the supervisor does
      master.on_snapshot(*sn, std::chrono::milliseconds(k));
      telemetry.snapshots.pop();
    }
    if (k % 2 == 0) master.service(std::chrono::milliseconds(k));
    ++k;
  }
  void run(int cycles) {
    for (int i = 0; i < cycles; ++i) cycle();
  }

  config::DaemonConfig config;
  can::FakeBus bus;
  runtime::Telemetry telemetry;
  runtime::ParamMailbox<runtime::TuningRequest> tunings;
  runtime::SpscQueue<runtime::OperatorCommand> commands{64};
  runtime::SpscQueue<can_frame> tx{1024};
  runtime::SpscQueue<runtime::ServiceFrame> rx{1024};
  runtime::CanopenQueues queues{tx, rx};
  runtime::ControlLoop loop;
  CanopenMaster master;
  control::PlantModel plant;
  Slave encoder, valve;
  test::Cia408Valve valve_model;
  std::int64_t k = 0, ready_at = -1;
  bool controlled = false;
  std::vector<can_frame> log;
};

TEST(CanopenMasterTest, ColdBootOfBothNodesToControlWellWithinTwoSeconds) {
  World w;
  w.run(2000);
  EXPECT_EQ(w.master.state(runtime::CanopenNode::Encoder), "booted");
  EXPECT_EQ(w.master.state(runtime::CanopenNode::Valve), "booted");
  ASSERT_GE(w.ready_at, 0) << w.master.status_json(2000ms).dump();
  EXPECT_LT(w.ready_at, 2000);
  std::printf("cold boot to control: %lld ms (encoder boot %.1f ms, valve boot %.1f ms, %zu frames from pdrd)\n",
              static_cast<long long>(w.ready_at), w.master.status_json(2000ms)["nodes"][0]["last_boot_ms"].get<double>(),
              w.master.status_json(2000ms)["nodes"][1]["last_boot_ms"].get<double>(), w.log.size());
  EXPECT_TRUE(w.controlled);
  EXPECT_EQ(w.valve_model.status, 0xF);
  // What the boots wrote: the mappings of pdr's frames, the heartbeats, the valve's device mode and
  // its consumer of pdrd's heartbeat.
  EXPECT_EQ(w.encoder.od[(std::pair<std::uint16_t, std::uint8_t>{0x1A00, 2})], 0x60300120U);
  EXPECT_EQ(w.encoder.od[(std::pair<std::uint16_t, std::uint8_t>{0x1800, 1})], 0x190U);
  EXPECT_EQ(w.valve.od[(std::pair<std::uint16_t, std::uint8_t>{0x1600, 2})], 0x63000110U);
  EXPECT_EQ(w.valve.od[(std::pair<std::uint16_t, std::uint8_t>{0x6042, 0})], 1U);
  EXPECT_EQ(w.valve.od[(std::pair<std::uint16_t, std::uint8_t>{0x1016, 1})], 0x00010096U);
  // The order on the bus: both resets before any SDO, each node's start after its last SDO.
  std::vector<canid_t> nmt;
  std::size_t first_sdo = 0, last_sdo_to_valve = 0, start_valve = 0;
  for (std::size_t i = 0; i < w.log.size(); ++i) {
    const canid_t id = w.log[i].can_id & CAN_SFF_MASK;
    if (id == 0x000 && w.log[i].data[0] == 0x82) nmt.push_back(w.log[i].data[1]);
    if ((id == 0x610 || id == 0x620) && first_sdo == 0) first_sdo = i;
    if (id == 0x620) last_sdo_to_valve = i;
    if (id == 0x000 && w.log[i].data[0] == 0x01 && w.log[i].data[1] == 0x20) start_valve = i;
  }
  EXPECT_EQ(nmt, (std::vector<canid_t>{0x10, 0x20}));
  EXPECT_GT(start_valve, last_sdo_to_valve);
  const nlohmann::json st = w.master.status_json(2000ms);
  EXPECT_EQ(st["nodes"][0]["boots"], 1);
  EXPECT_LT(st["nodes"][1]["last_boot_ms"].get<double>(), 1000.0);
}

TEST(CanopenMasterTest, ARefusedWriteFailsTheBootNamingTheObjectAndIsTriedAgainAfterABackOff) {
  World w;
  w.valve.refuse[{0x6042, 0}] = canopen::abort_code::kReadOnly;
  w.run(3000);
  EXPECT_LT(w.ready_at, 0) << "never controlling with a valve that refuses its device mode";
  EXPECT_TRUE(w.loop.in_safe_state());
  const nlohmann::json st = w.master.status_json(3000ms);
  const std::string failure = st["nodes"][1]["last_failure"];
  EXPECT_NE(failure.find("write 0x6042:00 = 0x01"), std::string::npos) << failure;
  EXPECT_NE(failure.find("SDO abort 0x06010002 (attempt to write a read only object)"), std::string::npos) << failure;
  EXPECT_GE(st["nodes"][1]["failed_boots"].get<int>(), 2) << "tried again after 1 s, then after 2 s";
  EXPECT_EQ(w.master.state(runtime::CanopenNode::Encoder), "booted");
  // The device is fixed (e.g. its write protection lifted): the next try boots it and control starts.
  w.valve.refuse.clear();
  w.run(5000);
  EXPECT_GE(w.ready_at, 0);
  EXPECT_TRUE(w.controlled);
}

TEST(CanopenMasterTest, AValveThatResetsMidRunIsBootedAgainAndControlResumes) {
  World w;
  w.run(2000);
  ASSERT_TRUE(w.controlled);
  w.valve.od.erase({0x1600, 1});  // a reset loses the configuration: defaults again
  w.valve.od.erase({0x1016, 1});
  w.valve_model.status = 0x8;
  w.valve.boot_up(w.bus, w.k);
  w.cycle();
  w.cycle();
  EXPECT_TRUE(w.loop.in_safe_state()) << "safe in the cycle that read the boot-up";
  EXPECT_TRUE(w.loop.faults().is_raised(runtime::Fault::NodeReset));
  w.run(2000);
  EXPECT_EQ(w.master.boots(runtime::CanopenNode::Valve), 2U);
  EXPECT_EQ(w.valve.od[(std::pair<std::uint16_t, std::uint8_t>{0x1016, 1})], 0x00010096U) << "configured again";
  EXPECT_TRUE(w.controlled);
  EXPECT_FALSE(w.loop.faults().is_raised(runtime::Fault::NodeReset));
}

TEST(CanopenMasterTest, AHeartbeatAloneStoppingIsNodeLostWithinTheConsumerTimeAndTheNodeIsBootedAgain) {
  World w;
  w.run(2000);
  ASSERT_TRUE(w.controlled);
  // Its PDOs keep coming (no EncoderStale): only the heartbeat producer stops.
  while (w.encoder.next_heartbeat != w.k) w.cycle();
  w.cycle();  // its last heartbeat goes out in this cycle
  const std::int64_t last = w.k - 1;
  w.encoder.silent_heartbeat = true;
  std::int64_t safe_at = -1;
  for (int i = 0; i < 400 && safe_at < 0; ++i) {
    w.cycle();
    if (w.loop.in_safe_state()) safe_at = w.k - 1;
  }
  ASSERT_GT(safe_at, 0);
  EXPECT_TRUE(w.loop.faults().is_raised(runtime::Fault::NodeLost));
  EXPECT_FALSE(w.loop.faults().is_raised(runtime::Fault::EncoderStale)) << "the PDOs still came";
  EXPECT_GE(safe_at - last, 150);
  EXPECT_LE(safe_at - last, 152) << "consumer time 150 ms + one 1 ms cycle (+ the frame's cycle)";
  w.encoder.silent_heartbeat = false;
  w.run(3000);
  EXPECT_EQ(w.master.boots(runtime::CanopenNode::Encoder), 2U) << "booted again, told by the loop's snapshot";
  EXPECT_TRUE(w.controlled);
}

TEST(CanopenMasterTest, ABootedNodeThatLeavesOperationalIsBootedAgain) {
  World w;
  w.run(2000);
  ASSERT_TRUE(w.controlled);
  w.valve.state = NmtState::PreOperational;  // e.g. its own reaction to a missed heartbeat of pdrd
  w.run(200);
  EXPECT_TRUE(w.loop.faults().is_raised(runtime::Fault::NodeLost) || w.master.boots(runtime::CanopenNode::Valve) == 2U);
  w.run(3000);
  EXPECT_EQ(w.master.boots(runtime::CanopenNode::Valve), 2U);
  EXPECT_TRUE(w.controlled);
  EXPECT_FALSE(w.loop.faults().is_raised(runtime::Fault::NodeLost));
}

TEST(CanopenMasterTest, AHeartbeatLossIsSafeWithinTheConsumerTimeAndTheNodeIsBootedWhenItReturns) {
  World w;
  w.run(2000);
  ASSERT_TRUE(w.controlled);
  w.encoder.powered = false;  // power lost: no heartbeat, no PDO, no answers
  std::int64_t off_at = w.k, safe_at = -1;
  for (int i = 0; i < 400 && safe_at < 0; ++i) {
    w.cycle();
    if (w.loop.in_safe_state()) safe_at = w.k;
  }
  ASSERT_GT(safe_at, 0);
  // The encoder PDO stops first: EncoderStale after 50 ms; NodeLost follows within 150 ms + 1 cycle
  // of its last heartbeat (at most 50 ms before the power went).
  EXPECT_LE(safe_at - off_at, 60);
  std::printf("encoder power off at %lld ms: safe at %lld ms\n", static_cast<long long>(off_at),
              static_cast<long long>(safe_at));
  w.run(400);
  EXPECT_TRUE(w.loop.faults().is_raised(runtime::Fault::NodeLost));
  w.run(3000);
  EXPECT_NE(w.master.state(runtime::CanopenNode::Encoder), "booted") << "a node without power does not boot";
  w.encoder.powered = true;  // power back: it boots with its defaults
  w.encoder.od.erase({0x1017, 0});
  w.encoder.boot_up(w.bus, w.k);
  w.run(8000);  // the master's next try (back-off up to a few seconds) boots it
  EXPECT_EQ(w.master.state(runtime::CanopenNode::Encoder), "booted");
  EXPECT_TRUE(w.controlled);
  EXPECT_FALSE(w.loop.faults().is_raised(runtime::Fault::NodeLost));
}

}  // namespace
}  // namespace pdr::app

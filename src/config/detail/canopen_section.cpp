#include "config/detail/canopen_section.hpp"

#include "config/detail/sections.hpp"
#include "control/speed_from_position.hpp"

namespace pdr::config::detail {

namespace {

const std::vector<std::string> kNodeKeys = {
    "node_id",       "profile",        "device_type",       "vendor_id",          "product_code",
    "revision_number", "boot_timeout_ms", "boot_retries",   "sdo_timeout_ms",     "sdo_retries",
    "heartbeat_producer_ms", "heartbeat_consumer_ms", "tpdo", "sdo"};
const std::vector<std::string> kEncoderKeys = {"resolution", "total_range", "check_total_range", "speed",
                                               "speed_filter_ms", "max_speed_rad_s"};
const std::vector<std::string> kValveKeys = {"rpdo", "rpdo_transmission", "master_heartbeat_timeout_ms", "safe_state",
                                             "fault_reset", "fault_reset_delay_ms", "fault_reset_max"};

std::chrono::milliseconds ms(const Loader& ld, const Field& f, std::uint64_t lo, std::uint64_t hi) {
  return std::chrono::milliseconds(static_cast<std::int64_t>(parse_integer(ld, f, lo, hi)));
}

std::vector<canopen::SdoWrite> parse_writes(const Loader& ld, const Field& f) {
  std::vector<canopen::SdoWrite> out;
  for (const Field& w : ld.sequence(f, "a list of {index, sub_index, value, size, verify}")) {
    ld.expect_map(w, {"index", "sub_index", "value", "size", "verify"});
    canopen::SdoWrite s;
    s.at.index = static_cast<std::uint16_t>(parse_integer(ld, ld.require(w, "index", "0x1000..0xFFFF"), 0x1000, 0xFFFF));
    s.at.sub = static_cast<std::uint8_t>(parse_integer(ld, ld.require(w, "sub_index", "0..255"), 0, 255));
    const Field size = ld.require(w, "size", "1, 2 or 4 bytes");
    const std::uint64_t n = parse_integer(ld, size, 1, 4);
    if (n == 3) ld.fail(size, "out of range", "1, 2 or 4 bytes (an expedited SDO of an integer object)");
    s.size = static_cast<std::uint8_t>(n);
    const std::uint64_t max = n == 4 ? 0xFFFFFFFFULL : (1ULL << (8 * n)) - 1;
    s.value = static_cast<std::uint32_t>(
        parse_integer(ld, ld.require(w, "value", "0.." + std::to_string(max) + " (the object's raw bytes)"), 0, max));
    if (auto v = Loader::child(w, "verify")) s.verify = parse_bool(ld, *v);
    out.push_back(s);
  }
  return out;
}

/// The keys every node has. `role` is "encoder" or "valve".
void parse_node(const Loader& ld, const Field& f, canopen::NodeSettings& n, double ts_s, const std::string& role) {
  if (auto v = Loader::child(f, "node_id")) n.node = static_cast<canopen::NodeId>(parse_integer(ld, *v, 1, 127));
  if (auto v = Loader::child(f, "profile")) {
    const std::string expected = role == "encoder" ? "cia406" : "cia408";
    const std::string p = ld.string(*v, expected + " or raw");
    if (p == expected) n.profile = role == "encoder" ? canopen::DeviceProfile::Cia406 : canopen::DeviceProfile::Cia408;
    else if (p == "raw") n.profile = canopen::DeviceProfile::Raw;
    else ld.fail(*v, "not a profile of the " + role, expected + " or raw (configured by its vendor's tool)");
  }
  if (auto v = Loader::child(f, "device_type")) n.device_type = static_cast<std::uint32_t>(parse_integer(ld, *v, 1, 0xFFFFFFFF));
  if (auto v = Loader::child(f, "vendor_id")) n.vendor_id = static_cast<std::uint32_t>(parse_integer(ld, *v, 1, 0xFFFFFFFF));
  if (auto v = Loader::child(f, "product_code")) n.product_code = static_cast<std::uint32_t>(parse_integer(ld, *v, 1, 0xFFFFFFFF));
  if (auto v = Loader::child(f, "revision_number")) n.revision = static_cast<std::uint32_t>(parse_integer(ld, *v, 1, 0xFFFFFFFF));
  if (auto v = Loader::child(f, "boot_timeout_ms")) n.boot_timeout = ms(ld, *v, 10, 600000);
  if (auto v = Loader::child(f, "boot_retries")) n.boot_retries = static_cast<int>(parse_integer(ld, *v, 0, 100));
  if (auto v = Loader::child(f, "sdo_timeout_ms")) n.sdo_timeout = ms(ld, *v, 1, 60000);
  if (auto v = Loader::child(f, "sdo_retries")) n.sdo_retries = static_cast<int>(parse_integer(ld, *v, 0, 100));
  // 0x1017 is a u16 in ms; 0 (off) would leave pdrd nothing to supervise the node by.
  if (auto v = Loader::child(f, "heartbeat_producer_ms")) n.heartbeat_producer = ms(ld, *v, 1, 65535);
  const auto period_ms = static_cast<std::uint64_t>(std::ceil(2e3 * ts_s));
  if (auto v = Loader::child(f, "heartbeat_consumer_ms")) {
    n.heartbeat_timeout = ms(ld, *v, period_ms, 65535);
  }
  if (n.heartbeat_timeout <= n.heartbeat_producer) {
    const auto c = Loader::child(f, "heartbeat_consumer_ms");
    const std::string allowed = "> heartbeat_producer_ms = " + std::to_string(n.heartbeat_producer.count()) +
                                " ms (CiA 301 practice: 1.5 to 3 times it)";
    if (c) ld.fail(*c, "not longer than the node's heartbeat period: every heartbeat would come late", allowed);
    ld.fail_missing(f, "heartbeat_consumer_ms", allowed + "; the default 150 ms is not");
  }
  if (auto v = Loader::child(f, "tpdo")) n.tpdo = static_cast<int>(parse_integer(ld, *v, 1, 512));
  if (auto v = Loader::child(f, "sdo")) n.sdo = parse_writes(ld, *v);
}

}  // namespace

CanopenSection parse_canopen(const Loader& ld, const Field& f, double ts_s) {
  ld.expect_map(f, {"enabled", "node_id", "heartbeat_producer_ms", "nodes"});
  CanopenSection out;
  canopen::MasterSettings& m = out.master;
  m.enabled = true;  // a canopen section means CANopen, unless it says enabled: false
  if (auto v = Loader::child(f, "enabled")) m.enabled = parse_bool(ld, *v);
  if (auto v = Loader::child(f, "node_id")) m.node = static_cast<canopen::NodeId>(parse_integer(ld, *v, 1, 127));
  if (auto v = Loader::child(f, "heartbeat_producer_ms")) m.heartbeat_producer = ms(ld, *v, 1, 65535);
  if (const double p_ms = static_cast<double>(m.heartbeat_producer.count()); p_ms < 1e3 * ts_s) {
    ld.fail(Loader::child(f, "heartbeat_producer_ms").value_or(f), "shorter than one loop period (the RT loop sends it)",
            ">= 1e3/loop.rate_hz = " + fmt(1e3 * ts_s) + " ms");
  }
  const Field nodes = ld.require(f, "nodes", "{encoder: {...}, valve: {...}}");
  ld.expect_map(nodes, {"encoder", "valve"});
  if (auto e = Loader::child(nodes, "encoder")) {
    std::vector<std::string> keys = kNodeKeys;
    keys.insert(keys.end(), kEncoderKeys.begin(), kEncoderKeys.end());
    ld.expect_map(*e, keys);
    parse_node(ld, *e, m.encoder, ts_s, "encoder");
    if (auto v = Loader::child(*e, "resolution")) m.encoder.resolution = static_cast<std::uint32_t>(parse_integer(ld, *v, 1, 0xFFFFFFFF));
    if (auto v = Loader::child(*e, "total_range")) m.encoder.total_range = parse_integer(ld, *v, 2, 1ULL << 32);
    if (auto v = Loader::child(*e, "check_total_range")) {
      m.encoder.check_total_range = parse_bool(ld, *v);
      if (m.encoder.total_range == 0) ld.fail(*v, "without total_range", "total_range: the encoder's range, then this");
    }
    const char* units = "steps_per_s or steps_per_ms (0x6030:01 as the encoder's manual gives it), or position "
                        "(no speed object: 0x6004 differentiated)";
    if (auto v = Loader::child(*e, "speed")) {
      const std::string s = ld.string(*v, units);
      if (s == "steps_per_s") out.speed = EncoderSpeedUnit::StepsPerS;
      else if (s == "steps_per_ms") out.speed = EncoderSpeedUnit::StepsPerMs;
      else if (s == "position") out.speed = EncoderSpeedUnit::Position;
      else ld.fail(*v, "unknown speed unit", units);
      if (m.encoder.resolution == 0) ld.fail_missing(*e, "resolution", "the encoder's 0x6001 (measuring units per revolution): the speed's scale needs it");
    }
    if (out.speed == EncoderSpeedUnit::Position) {
      if (m.encoder.total_range == 0)
        ld.fail_missing(*e, "total_range", "the encoder's 0x6002 (total measuring range, 2..2^32 counts): where the position wraps");
      const Field tf = ld.require(*e, "speed_filter_ms",
                                  "0..1000 ms: the low-pass on the differentiated position (its lag belongs in model.dead_time_s)");
      out.speed_filter_s = 1e-3 * ld.number(tf, Range{0.0, 1000.0, false, false, "ms"});
      out.max_speed_rad_s = ld.number_or(*e, "max_speed_rad_s", Range{0.0, 1e6, true, false, "rad/s"},
                                         control::SpeedFromPosition::Params{}.max_speed_rad_s);
    } else {
      for (const char* key : {"speed_filter_ms", "max_speed_rad_s"})
        if (auto v = Loader::child(*e, key)) ld.fail(*v, "only with speed: position", "speed: position, or remove it");
    }
  }
  if (auto v = Loader::child(nodes, "valve")) {
    std::vector<std::string> keys = kNodeKeys;
    keys.insert(keys.end(), kValveKeys.begin(), kValveKeys.end());
    ld.expect_map(*v, keys);
    parse_node(ld, *v, m.valve, ts_s, "valve");
    if (auto r = Loader::child(*v, "rpdo")) m.valve.rpdo = static_cast<int>(parse_integer(ld, *r, 1, 512));
    if (auto r = Loader::child(*v, "rpdo_transmission")) {
      const std::uint64_t t = parse_integer(ld, *r, 1, 255);
      if (t > 240 && t != 255)
        ld.fail(*r, "not a transmission type for a set-point", "255 (applied on reception) or 1..240 (at the n-th SYNC)");
      m.valve.rpdo_transmission = static_cast<std::uint8_t>(t);
    }
    if (auto r = Loader::child(*v, "master_heartbeat_timeout_ms")) m.valve.master_heartbeat_timeout = ms(ld, *r, 1, 65535);
    if (m.valve.master_heartbeat_timeout <= m.heartbeat_producer) {
      const std::string allowed = "> canopen.heartbeat_producer_ms = " + std::to_string(m.heartbeat_producer.count()) + " ms";
      if (auto r = Loader::child(*v, "master_heartbeat_timeout_ms"))
        ld.fail(*r, "not longer than pdrd's heartbeat period: the valve would fault on every heartbeat", allowed);
      ld.fail_missing(*v, "master_heartbeat_timeout_ms", allowed + "; the default 150 ms is not");
    }
    if (auto r = Loader::child(*v, "safe_state")) {
      const std::string s = ld.string(*r, "disabled or hold");
      if (s == "disabled") m.valve.safe_state = canopen::ValveSafeState::Disabled;
      else if (s == "hold") m.valve.safe_state = canopen::ValveSafeState::Hold;
      else ld.fail(*r, "not a CiA 408 safe state", "disabled (the valve's fail-safe spool position) or hold (its hold set-point 0x6314)");
    }
    if (auto r = Loader::child(*v, "fault_reset")) {
      const std::string s = ld.string(*r, "manual or auto");
      if (s == "auto") m.valve.auto_fault_reset = true;
      else if (s != "manual")
        ld.fail(*r, "not a reset policy", "manual (only pdrctl reset-faults) or auto (pdrd resets it after fault_reset_delay_ms)");
    }
    for (const char* key : {"fault_reset_delay_ms", "fault_reset_max"})
      if (auto r = Loader::child(*v, key); r && !m.valve.auto_fault_reset)
        ld.fail(*r, "only with fault_reset: auto", "remove it, or fault_reset: auto");
    if (auto r = Loader::child(*v, "fault_reset_delay_ms")) m.valve.fault_reset_delay = ms(ld, *r, 10, 3600000);
    if (auto r = Loader::child(*v, "fault_reset_max")) m.valve.fault_reset_max = static_cast<int>(parse_integer(ld, *r, 1, 1000));
  }
  // Node ids: distinct, and none is pdrd's own.
  const auto id_of = [&](const char* role) { return Loader::child(nodes, role).value_or(nodes); };
  if (m.encoder.node == m.valve.node) {
    const auto written = Loader::child(id_of("valve"), "node_id");  // blame the id that was written
    ld.fail(written.value_or(Loader::child(id_of("encoder"), "node_id").value_or(id_of("valve"))),
            written ? "the same node id as the encoder" : "the same node id as the valve", "distinct node ids (1..127)");
  }
  for (const char* role : {"encoder", "valve"}) {
    const canopen::NodeId id = std::string(role) == "encoder" ? m.encoder.node : m.valve.node;
    if (id == m.node)
      ld.fail(Loader::child(id_of(role), "node_id").value_or(Loader::child(f, "node_id").value_or(f)),
              "the same node id as pdrd (canopen.node_id)", "a node id other than " + std::to_string(m.node));
  }
  return out;
}

}  // namespace pdr::config::detail

#include "config/daemon_config.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <numbers>
#include <limits>

#include "can/fake_bus.hpp"
#include "config/detail/canopen_section.hpp"
#include "config/detail/sections.hpp"
#include "runtime/param_mailbox.hpp"
#include "runtime/telemetry.hpp"
#include "config/detail/yaml_reader.hpp"

namespace pdr::config {

using namespace detail;

namespace {

const std::vector<std::string> kTopKeys = {"description", "loop", "realtime", "bus", "frames", "model",
                                           "reference", "controller", "valve", "safety", "telemetry",
                                           "control", "canopen", "identification"};

std::string canonical_text(const YAML::Node& n) {
  YAML::Emitter out;
  out << YAML::Flow << n;
  return out.c_str();
}

}  // namespace

canopen::SpoolRange spool_counts(const DaemonConfig& c) {
  const double scale = c.loop.frames.valve.spool.scale;
  const double a = runtime::spool_of(c.controller.limits.u_min, c.loop.valve_full_scale_units) / scale;
  const double b = runtime::spool_of(c.controller.limits.u_max, c.loop.valve_full_scale_units) / scale;
  const double safe = c.loop.safe_spool_percent / scale;
  return {static_cast<std::int64_t>(std::floor(std::min({a, b, safe}))),
          static_cast<std::int64_t>(std::ceil(std::max({a, b, safe})))};
}

namespace {

runtime::RtSettings parse_realtime(const Loader& ld, const Field& f) {
  ld.expect_map(f, {"enabled", "priority", "cpus", "lock_memory", "require_realtime", "prefault_stack_kib"});
  runtime::RtSettings r;
  if (auto v = Loader::child(f, "enabled")) r.enabled = parse_bool(ld, *v);
  if (auto v = Loader::child(f, "priority")) r.priority = static_cast<int>(parse_integer(ld, *v, 1, 99));
  if (auto v = Loader::child(f, "cpus")) {
    for (const Field& c : ld.sequence(*v, "a list of CPU numbers, e.g. [1]")) {
      const int cpu = static_cast<int>(parse_integer(ld, c, 0, 1023));
      r.cpus.push_back(cpu);
    }
    runtime::RtSettings probe = r;
    probe.enabled = true;
    probe.priority = 1;
    if (const std::string why = runtime::check(probe); !why.empty()) ld.fail(*v, why, "CPUs of this machine");
  }
  if (auto v = Loader::child(f, "lock_memory")) r.lock_memory = parse_bool(ld, *v);
  if (auto v = Loader::child(f, "require_realtime")) r.require_realtime = parse_bool(ld, *v);
  if (auto v = Loader::child(f, "prefault_stack_kib"))
    r.prefault_stack_bytes = static_cast<std::size_t>(parse_integer(ld, *v, 0, 1024)) * 1024;  // thread stacks are >= 2 MiB
  return r;
}

// reference: the source of r*, its schedule (source config), the profile's limits, the set-point
// range and the PLC's timeout. `frames` is already parsed (source can needs frames.setpoint).
runtime::ReferenceSettings parse_loop_reference(const Loader& ld, const Field& root, const Field& f,
                                                const can::FrameLayout& frames, double ts) {
  runtime::ReferenceSettings r;
  if (auto s = Loader::child(f, "source")) {
    const std::string v = ld.string(*s, "config, can or socket");
    if (v == "config") r.source = runtime::ReferenceSource::Config;
    else if (v == "can") r.source = runtime::ReferenceSource::Can;
    else if (v == "socket") r.source = runtime::ReferenceSource::Socket;
    else ld.fail(*s, "unknown reference source", "config, can or socket");
  }
  const bool from_config = r.source == runtime::ReferenceSource::Config;
  if (!from_config)
    for (const char* k : {"value", "at_s", "steps"})
      if (auto v = Loader::child(f, k))
        ld.fail(*v, std::string("r* comes from the ") + runtime::to_string(r.source) + ", not from the config",
                "no value/at_s/steps with source " + std::string(runtime::to_string(r.source)));
  const ReferenceSpec spec =
      parse_reference(ld, f, kMaxRunS, "s after the loop starts",
                      {"source", "min", "max", "timeout_ms", "on_timeout", "timeout_value"}, !from_config);
  if (from_config && spec.steps.empty()) ld.fail_missing(f, "value", "{value} or {steps: [...]} with source config");
  if (!spec.steps.empty()) r.steps = spec.steps;
  // r* from a PLC or an operator changes at any moment: without a rate limit r would jump with it
  // (an axis commanded through a socket or a PDO must not). A step test sets a large limit.
  if (!from_config && !Loader::child(f, "rate_limit_per_s"))
    ld.fail_missing(f, "rate_limit_per_s",
                    "a rate limit in plant-output units/s with source " + std::string(runtime::to_string(r.source)) +
                        " (r must not jump when r* does; e.g. 0.5, or 1e6 for step tests)");
  r.rate_limit_per_s = spec.rate_limit_per_s;
  r.accel_limit_per_s2 = spec.accel_limit_per_s2;
  r.min = ld.number_or(f, "min", Range{-kMaxSignal, kMaxSignal, false, false, "plant-output units"}, r.min);
  r.max = ld.number_or(f, "max", Range{r.min, kMaxSignal, false, false, "plant-output units, >= min"}, r.max);
  const Range in_range{r.min, r.max, false, false, "plant-output units, within [min, max]"};
  if (auto st = Loader::child(f, "steps")) {
    const auto items = ld.sequence(*st, "a list");
    for (std::size_t i = 0; i < items.size(); ++i)
      if (!in_range.contains(r.steps[i].value))
        ld.fail(*Loader::child(items[i], "value"), "out of range", in_range.text());
  } else if (auto v = Loader::child(f, "value"); v && !in_range.contains(r.steps[0].value)) {
    ld.fail(*v, "out of range", in_range.text());
  }
  const bool can = r.source == runtime::ReferenceSource::Can;
  if (can && !frames.setpoint)
    ld.fail(*Loader::child(f, "source"), "source can needs the PLC's set-point PDO", "a frames.setpoint section");
  if (!can && frames.setpoint) {
    const Field fr = *Loader::child(root, "frames");
    ld.fail(*Loader::child(fr, "setpoint"), "a set-point PDO is only read with reference.source: can",
            "no frames.setpoint, or reference.source: can");
  }
  for (const char* k : {"timeout_ms", "on_timeout", "timeout_value"})
    if (auto v = Loader::child(f, k); v && !can)
      ld.fail(*v, "only for reference.source: can (the PLC's set-point)", "no " + std::string(k) + " here");
  if (can) {
    using Ms = std::chrono::duration<double, std::milli>;
    const double ms = ld.number_or(f, "timeout_ms", Range{2e3 * ts, 60000.0, false, false, "ms, >= two periods"},
                                   Ms(r.timeout).count());
    r.timeout = std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(ms * 1e6)));
    if (auto a = Loader::child(f, "on_timeout")) {
      const std::string v = ld.string(*a, "hold or ramp");
      if (v == "hold") r.on_timeout = runtime::StaleAction::Hold;
      else if (v == "ramp") r.on_timeout = runtime::StaleAction::Ramp;
      else ld.fail(*a, "unknown action", "hold (keep the last set-point) or ramp (to timeout_value)");
    }
    if (r.on_timeout == runtime::StaleAction::Ramp) r.timeout_value = ld.number_or(f, "timeout_value", in_range, r.timeout_value);
    else if (auto v = Loader::child(f, "timeout_value")) ld.fail(*v, "only with on_timeout: ramp", "on_timeout: ramp");
  }
  return r;
}

/// The `canopen` section and what it changes in the others: the encoder's speed scale, the valve's
/// status frame, the boot scripts (built here, so that --check refuses what a start would), and the
/// ids the CANopen services of the configured nodes take.
/// The velocity scale the canopen section gives (0x6030:01 counts steps, 1/resolution of a turn, per
/// second or per millisecond); nullopt without one.
std::optional<double> speed_scale(const CanopenSection& co) {
  if (!co.master.enabled || co.speed == EncoderSpeedUnit::None || co.speed == EncoderSpeedUnit::Position) return std::nullopt;
  const double per_s = co.speed == EncoderSpeedUnit::StepsPerMs ? 1000.0 : 1.0;
  return 2.0 * std::numbers::pi * per_s / co.master.encoder.resolution;
}

void parse_canopen_wiring(const Loader& ld, const Field& root, DaemonConfig& c, const CanopenSection& co) {
  const auto fr = Loader::child(root, "frames");
  const auto frame_field = [&](const char* name) { return fr ? Loader::child(*fr, name) : std::nullopt; };
  const auto section = Loader::child(root, "canopen");
  c.canopen = co.master;
  if (!c.canopen.enabled) {
    if (auto vs = frame_field("valve_status"))
      ld.fail(*vs, "the valve's status frame is read only with CANopen", "remove it, or add canopen: {enabled: true, ...}");
    return;
  }
  const Field& s = *section;
  const Field nodes = ld.require(s, "nodes", "{encoder: {...}, valve: {...}}");
  const Field enc = Loader::child(nodes, "encoder").value_or(nodes);
  const Field valve = Loader::child(nodes, "valve").value_or(nodes);
  can::FrameLayout& frames = c.loop.frames;
  if (speed_scale(co)) {
    // parse_frames() took the scale as the velocity's default; a scale written there as well is one too many.
    std::optional<Field> scale;
    if (auto e = frame_field("encoder"))
      if (auto v = Loader::child(*e, "velocity")) scale = Loader::child(*v, "scale");
    if (scale)
      ld.fail(*scale, "set twice: canopen.nodes.encoder.speed and resolution give the velocity's scale",
              "remove frames.encoder.velocity.scale, or canopen.nodes.encoder.speed");
    if (can::validate(frames.encoder.velocity) != can::CodecStatus::Ok)
      ld.fail(*Loader::child(enc, "speed"), "the velocity field cannot hold frames.encoder.velocity [min, max] at this scale",
              "a wider velocity field (length_bytes), or a narrower [min, max]");
  }
  if (co.speed == EncoderSpeedUnit::Position) {
    if (auto e = frame_field("encoder"))
      if (auto v = Loader::child(*e, "velocity"))
        ld.fail(*v, "the encoder's speed is its position differentiated (canopen.nodes.encoder.speed: position): "
                    "its frame has no velocity", "remove frames.encoder.velocity, or a speed unit of 0x6030:01");
    // A gap of timeout/period samples makes the encoder stale (the loop latches EncoderStale in the last
    // cycle before the silence exceeds the timeout): a position after it starts anew, so no speed
    // averaged over a silence that stopped control reaches the controller.
    control::SpeedFromPosition::Params sp;
    sp.resolution = c.canopen.encoder.resolution;
    sp.range_counts = c.canopen.encoder.total_range;
    sp.filter_time_constant_s = co.speed_filter_s;
    sp.max_speed_rad_s = co.max_speed_rad_s;
    sp.max_gap_samples = std::max<std::uint32_t>(1, static_cast<std::uint32_t>(c.loop.encoder_timeout / c.loop.period) - 1);
    sp.field_bits = static_cast<std::uint8_t>(8 * frames.encoder.position.length_bytes);
    sp.ts_s = 1.0 / c.rate_hz;
    if (const std::uint64_t span = 1ull << (8 * frames.encoder.position.length_bytes); sp.range_counts > span)
      ld.fail(Loader::child(enc, "total_range").value_or(enc),
              "larger than the position field counts (" + std::to_string(span) + ")", "<= 2^(8 · frames.encoder.position.length_bytes)");
    try {
      control::SpeedFromPosition::validate(sp);
    } catch (const std::invalid_argument& e) {
      // Half the range, in rad, over the longest gap: the largest speed whose difference cannot wrap.
      const double bound = std::numbers::pi * static_cast<double>(sp.range_counts) / std::max<double>(1.0, sp.resolution) /
                           (static_cast<double>(sp.max_gap_samples) * sp.ts_s);
      ld.fail(Loader::child(enc, "max_speed_rad_s").value_or(enc), e.what(),
              "max_speed_rad_s below π · total_range / resolution / (the encoder timeout in s, less one period) = " +
                  fmt(bound) + " rad/s (or a shorter encoder timeout)");
    }
    c.loop.speed_from_position = sp;
  }
  if (c.canopen.valve.profile == canopen::DeviceProfile::Cia408) {
    if (!frames.valve_status) frames.valve_status = can::FrameLayout::default_valve_status();
    if (auto v = Loader::child(root, "valve"))
      for (const char* key : {"control_word_enable", "control_word_safe"})
        if (auto w = Loader::child(*v, key))
          ld.fail(*w, "the control word is CiA 408's state machine with canopen.nodes.valve.profile: cia408",
                  "remove valve." + std::string(key) + " (canopen.nodes.valve.safe_state chooses the safe state)");
  }
  if (const char* why = can::check(frames)) ld.fail(fr.value_or(root), why, "valid layouts with distinct ids");
  try {
    (void)canopen::encoder_script(c.canopen, frames.encoder);
  } catch (const std::invalid_argument& e) {
    ld.fail(enc, std::string("cannot map the encoder frame: ") + e.what(), "a little-endian frame of at most 8 entries");
  }
  if (c.canopen.valve.profile == canopen::DeviceProfile::Cia408) {
    try {
      (void)canopen::valve_script(c.canopen, frames.valve, *frames.valve_status, spool_counts(c));
    } catch (const std::invalid_argument& e) {
      ld.fail(valve, std::string("cannot map the valve frames: ") + e.what(), "little-endian frames of at most 8 entries");
    }
  }
  // What the RT loop supervises (runtime/canopen_link.hpp).
  runtime::CanopenLinkSettings link;
  link.master = c.canopen.node;
  link.master_heartbeat = c.canopen.heartbeat_producer;
  link.node = {c.canopen.encoder.node, c.canopen.valve.node};
  link.heartbeat_timeout = {c.canopen.encoder.heartbeat_timeout, c.canopen.valve.heartbeat_timeout};
  link.valve_cia408 = c.canopen.valve.profile == canopen::DeviceProfile::Cia408;
  link.safe_state = c.canopen.valve.safe_state;
  link.auto_fault_reset = c.canopen.valve.auto_fault_reset;
  link.fault_reset_delay = c.canopen.valve.fault_reset_delay;
  link.fault_reset_max = c.canopen.valve.fault_reset_max;
  if (frames.valve_status) link.valve_status = *frames.valve_status;
  c.loop.canopen = link;
  // A PDO or SYNC on an id a CANopen service of the bus already takes would be read as that service.
  std::vector<std::pair<std::uint32_t, std::string>> services = {{canopen::kNmtCobId, "NMT"}};
  for (canopen::NodeId n : {c.canopen.node, c.canopen.encoder.node, c.canopen.valve.node}) {
    const std::string node = " of node " + std::to_string(n);
    services.push_back({canopen::kEmcyBase + n, "EMCY" + node});
    services.push_back({canopen::kSdoResponseBase + n, "SDO reply" + node});
    services.push_back({canopen::kSdoRequestBase + n, "SDO request" + node});
    services.push_back({canopen::kHeartbeatBase + n, "heartbeat" + node});
  }
  std::vector<std::pair<can::CanId, const char*>> messages = {{frames.sync.can_id(), "sync"},
                                                              {frames.encoder.can_id(), "encoder"},
                                                              {frames.valve.spool.can_id(), "valve"}};
  if (frames.setpoint) messages.push_back({frames.setpoint->value.can_id(), "setpoint"});
  if (frames.valve_status) messages.push_back({frames.valve_status->spool.can_id(), "valve_status"});
  for (const auto& [id, name] : messages) {
    if (id.extended) continue;
    for (const auto& [service, what] : services)
      if (id.id == service) {
        const auto mf = frame_field(name);
        ld.fail(mf ? Loader::child(*mf, "id").value_or(*mf) : s, "frames." + std::string(name) + " has the id of the " + what,
                "an id no CANopen service of the bus uses");
      }
  }
}

DaemonConfig build(const YAML::Node& root_node, const Loader& ld) {
  const Field root{root_node, ""};
  if (!root.node.IsMap())
    throw ConfigError(ld.source(), "(top level)", Loader::text_of(root.node), "expected a map of pdrd keys",
                      join(kTopKeys, ", "));
  ld.expect_map(root, kTopKeys);
  DaemonConfig c;
  for (const std::string& k : kTopKeys)
    if (auto f = Loader::child(root, k)) c.canonical[k] = canonical_text(f->node);
  if (auto d = Loader::child(root, "description")) c.description = ld.string(*d, "text");

  const Field loop = ld.require(root, "loop", "{rate_hz: 1000}");
  ld.expect_map(loop, {"rate_hz", "max_rx_per_cycle"});
  // A hydraulic axis is not controlled below 1 Hz, and no CAN bus carries SYNC and two PDOs above
  // 20 kHz. (rate_hz = 1e-308 made the period infinite: llround(inf) is undefined, and every range
  // derived from Ts — beta > Ts/2, tau_s >= Ts — refused its own key instead.)
  const Field rate = ld.require(loop, "rate_hz", "[1, 20000] Hz");
  c.rate_hz = ld.number(rate, Range{1.0, 20000.0, false, false, "Hz"});
  const double period_ns = 1e9 / c.rate_hz;
  if (std::abs(period_ns - std::round(period_ns)) > 1e-6)
    ld.fail(rate, "the period 1/rate_hz is not a whole number of nanoseconds", "e.g. 1000, 500, 250, 200, 100 Hz");
  c.loop.period = std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(period_ns)));
  const double ts = 1.0 / c.rate_hz;
  if (auto v = Loader::child(loop, "max_rx_per_cycle"))
    c.loop.max_rx_per_cycle = static_cast<int>(parse_integer(ld, *v, 1, 4096));

  if (auto r = Loader::child(root, "realtime")) c.realtime = parse_realtime(ld, *r);
  c.bus = parse_bus(ld, ld.require(root, "bus", "{transport: socketcan, interface: can0}"), can::kPdrdUdpPort,
                    can::kPlantUdpPort);
  // canopen first: the encoder's speed unit and resolution give the velocity's scale (a default
  // that frames.encoder.velocity's own range is checked against).
  const auto co_field = Loader::child(root, "canopen");
  const CanopenSection co = co_field ? parse_canopen(ld, *co_field, 1.0 / c.rate_hz) : CanopenSection{};
  can::FrameLayout frame_defaults;
  if (const auto scale = speed_scale(co)) {
    frame_defaults.encoder.velocity.scale = *scale;
    // Without a velocity of its own in frames, the default field must carry ±max at this scale:
    // the key to change is then the resolution (or the speed unit).
    std::optional<Field> velocity;
    if (auto fr = Loader::child(root, "frames"))
      if (auto e = Loader::child(*fr, "encoder")) velocity = Loader::child(*e, "velocity");
    const can::SignalSpec& v = frame_defaults.encoder.velocity;
    if (!velocity && can::validate(v) != can::CodecStatus::Ok) {
      const Field enc = Loader::child(*Loader::child(*co_field, "nodes"), "encoder").value();
      ld.fail(Loader::child(enc, "resolution").value_or(enc),
              "at this resolution the speed of ±" + fmt(v.max) + " rad/s needs more counts than the " +
                  std::to_string(8 * v.length_bytes) + "-bit velocity field holds",
              "a lower resolution, speed: steps_per_ms, or frames.encoder.velocity with a narrower range");
    }
  }
  if (co.master.enabled && co.speed == EncoderSpeedUnit::Position) {
    // The encoder's frame is its position alone (pdrd maps 0x6004 only); y is differentiated from it.
    frame_defaults.encoder.velocity_in_frame = false;
    frame_defaults.encoder.dlc = frame_defaults.encoder.position.end_byte();
  }
  c.loop.frames = frame_defaults;
  if (auto f = Loader::child(root, "frames")) c.loop.frames = parse_frames(ld, *f, frame_defaults);

  const control::ModelSpec model = parse_model(ld, ld.require(root, "model", "{kind: fopdt|ipdt|tf, ...}"), ts);
  c.loop.reference = parse_loop_reference(ld, root, ld.require(root, "reference", "{value} or {steps: [...]}"),
                                          c.loop.frames, ts);
  const Field ctl = ld.require(root, "controller", "a map with at least lambda and tau_s");
  c.controller = parse_controller(ld, ctl, ts, model, "model", c.retuner);
  c.design_origin = ld.where_all(ctl.path, ctl.node);
  if (auto q = Loader::child(ctl, "q")) c.canonical["controller.q"] = canonical_text(q->node);
  for (auto it = ctl.node.begin(); it != ctl.node.end(); ++it)
    c.canonical["controller." + it->first.Scalar()] = canonical_text(it->second);
  c.canonical.erase("controller");

  if (auto v = Loader::child(root, "valve")) {
    ld.expect_map(*v, {"full_scale_units", "safe_percent", "control_word_enable", "control_word_safe"});
    c.loop.valve_full_scale_units = ld.number_or(
        *v, "full_scale_units", Range{kMinGain, kMaxSignal, false, false, "controller units at 100 % spool"},
        c.loop.valve_full_scale_units);
    c.loop.safe_spool_percent = ld.number_or(*v, "safe_percent", Range{-100.0, 100.0, false, false, "% spool"}, c.loop.safe_spool_percent);
    if (auto w = Loader::child(*v, "control_word_enable")) c.loop.control_word_enable = static_cast<std::uint16_t>(parse_integer(ld, *w, 0, 0xFFFF));
    if (auto w = Loader::child(*v, "control_word_safe")) c.loop.control_word_safe = static_cast<std::uint16_t>(parse_integer(ld, *w, 0, 0xFFFF));
  }
  const double fs = c.loop.valve_full_scale_units;
  if (!(c.controller.limits.u_min >= -fs && c.controller.limits.u_max <= fs)) {
    const auto lim = Loader::child(ctl, "output_limits");
    const std::string allowed = "within ±valve.full_scale_units = ±" + fmt(fs) + " (every command must be encodable)";
    if (lim) ld.fail(*lim, "beyond the valve's full scale", allowed);
    ld.fail_missing(ctl, "output_limits", allowed);
  }
  {
    // Every command the loop can send must be encodable in the valve frame (nothing is clamped). The
    // message says which part does not fit: the spool set-point (named with the spool's range, whose
    // keys may be what was changed) or the control word.
    const auto vf = Loader::child(root, "valve");
    const Field valve = vf ? *vf : root;
    const can::SignalSpec& spool = c.loop.frames.valve.spool;
    const std::string spool_range = "frames.valve.spool.min = " + fmt(spool.min) + " and frames.valve.spool.max = " +
                                    fmt(spool.max) + " %";
    std::optional<Field> spool_field;
    if (auto fr = Loader::child(root, "frames"))
      if (auto v = Loader::child(*fr, "valve")) spool_field = Loader::child(*v, "spool");
    const auto in_spool = [&](double percent) { return percent >= spool.min && percent <= spool.max; };
    can_frame probe{};
    if (can::encode_valve(c.loop.safe_spool_percent, c.loop.control_word_safe, c.loop.frames.valve, probe) != can::CodecStatus::Ok) {
      if (!in_spool(c.loop.safe_spool_percent))
        ld.fail(Loader::child(valve, "safe_percent").value_or(spool_field.value_or(valve)),
                "the safe command is outside the valve frame's spool range, " + spool_range,
                "safe_percent within frames.valve.spool [min, max]");
      ld.fail(Loader::child(valve, "control_word_safe").value_or(valve), "the safe control word cannot be encoded",
              "control_word_safe within the control word's width");
    }
    for (double u : {c.controller.limits.u_min, c.controller.limits.u_max}) {
      const double percent = runtime::spool_of(u, fs);
      if (can::encode_valve(percent, c.loop.control_word_enable, c.loop.frames.valve, probe) == can::CodecStatus::Ok)
        continue;
      if (!in_spool(percent))
        ld.fail(spool_field.value_or(Loader::child(ctl, "output_limits").value_or(ctl)),
                "the command at the output limit " + fmt(u) + " is spool " + fmt(percent) + " %, outside " + spool_range,
                "frames.valve.spool covering the output limits at valve.full_scale_units (±100 % for ±full scale)");
      ld.fail(Loader::child(valve, "control_word_enable").value_or(valve),
              "the enabling control word cannot be encoded in the valve frame",
              "control_word_enable within the control word's width");
    }
  }
  using Ms = std::chrono::duration<double, std::milli>;
  const Range timeout_range{2e3 * ts, 60000.0, false, false, "ms, >= two periods"};
  if (auto s = Loader::child(root, "safety")) {
    ld.expect_map(*s, {"encoder_timeout_ms", "recovery_cycles", "diagnostic_hold_ms"});
    const double timeout_ms = ld.number_or(*s, "encoder_timeout_ms", timeout_range, Ms(c.loop.encoder_timeout).count());
    c.loop.encoder_timeout = std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(timeout_ms * 1e6)));
    if (auto v = Loader::child(*s, "recovery_cycles")) c.loop.recovery_cycles = static_cast<int>(parse_integer(ld, *v, 1, 1000000));
    const double hold_ms =
        ld.number_or(*s, "diagnostic_hold_ms", Range{0.0, 3.6e6, false, false, "ms"}, Ms(c.loop.diagnostic_hold).count());
    c.loop.diagnostic_hold = std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(hold_ms * 1e6)));
  } else if (const double timeout_ms = Ms(c.loop.encoder_timeout).count(); !timeout_range.contains(timeout_ms)) {
    // No safety section: the default timeout, held to the range a written one would be (loop.rate_hz
    // moves it).
    throw ConfigError(ld.where(root.path, root.node), "safety.encoder_timeout_ms", fmt(timeout_ms) + " (default)",
                      "the default is out of range here; set it", timeout_range.text());
  }
  if (auto t = Loader::child(root, "telemetry")) {
    ld.expect_map(*t, {"status_period_s", "cycle_ring", "event_ring"});
    c.telemetry.status_period_s = ld.number_or(*t, "status_period_s", Range{0.05, 3600.0, false, false, "s"}, c.telemetry.status_period_s);
    // Records in flight from the RT thread, allocated and locked in memory at start: 2^20 cycle records
    // are 52 s at 20 kHz, 96 MiB (2^24 were 1.5 GiB, and pdrd --check did not allocate them).
    if (auto v = Loader::child(*t, "cycle_ring")) c.telemetry.cycle_ring = parse_integer(ld, *v, 16, 1 << 20);
    if (auto v = Loader::child(*t, "event_ring")) c.telemetry.event_ring = parse_integer(ld, *v, 16, 1 << 20);
  }
  parse_canopen_wiring(ld, root, c, co);
  if (auto k = Loader::child(root, "identification")) {
    ld.expect_map(*k, {"record_dir", "lambda_margin", "max_record_s", "warmup_s"});
    IdentificationSettings& is = c.identification;
    if (auto v = Loader::child(*k, "record_dir")) {
      is.record_dir = ld.string(*v, "an absolute directory path");
      if (is.record_dir.empty() || is.record_dir.front() != '/') ld.fail(*v, "not an absolute path", "an absolute directory path");
    }
    is.lambda_margin = ld.number_or(*k, "lambda_margin", Range{1.0, 100.0, false, false, ""}, is.lambda_margin);
    is.max_record_s = ld.number_or(*k, "max_record_s", Range{1.0, 86400.0, false, false, "s"}, is.max_record_s);
    // The warm-up's ring is part of the record's bounded memory: at most 2^20 loop periods.
    const double warmup_max = std::min(600.0, 1048576.0 / c.rate_hz);
    is.warmup_s = ld.number_or(*k, "warmup_s", Range{0.0, warmup_max, false, false, "s, at most 2^20 loop periods"},
                               is.warmup_s);
  }
  if (auto k = Loader::child(root, "control")) {
    ld.expect_map(*k, {"enabled", "socket", "group", "mode", "start_enabled", "max_clients", "max_request_bytes",
                       "max_output_bytes", "request_timeout_s", "idle_timeout_s"});
    ControlSettings& cs = c.control;
    if (auto v = Loader::child(*k, "enabled")) cs.enabled = parse_bool(ld, *v);
    if (auto v = Loader::child(*k, "socket")) {
      cs.socket = ld.string(*v, "an absolute path shorter than 108 bytes");
      if (cs.socket.empty() || cs.socket.front() != '/' || cs.socket.size() >= 108)
        ld.fail(*v, "not an absolute path shorter than 108 bytes", "an absolute path shorter than 108 bytes");
    }
    if (auto v = Loader::child(*k, "group")) {
      cs.group = ld.string(*v, "a group name");
      if (cs.group.empty()) ld.fail(*v, "empty", "a group name");
    }
    if (auto v = Loader::child(*k, "mode")) {
      // Octal as chmod(1) writes it (0660 or 660), not YAML's decimal reading of 0660.
      const std::string allowed = "octal permission bits, e.g. 0660 (at most 0777)";
      if (!v->node.IsScalar()) ld.fail(*v, "expected octal digits", allowed);
      const std::string& text = v->node.Scalar();
      unsigned mode = 0;
      const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), mode, 8);
      if (text.empty() || ec != std::errc() || ptr != text.data() + text.size() || mode > 0777)
        ld.fail(*v, "not octal permission bits", allowed);
      cs.mode = mode;
    }
    if (auto v = Loader::child(*k, "start_enabled")) c.loop.start_enabled = parse_bool(ld, *v);
    if (auto v = Loader::child(*k, "max_clients")) cs.max_clients = parse_integer(ld, *v, 1, 1024);
    if (auto v = Loader::child(*k, "max_request_bytes")) cs.max_request_bytes = parse_integer(ld, *v, 256, 1 << 24);
    if (auto v = Loader::child(*k, "max_output_bytes")) cs.max_output_bytes = parse_integer(ld, *v, 4096, 1 << 28);
    cs.request_timeout_s = ld.number_or(*k, "request_timeout_s", Range{0.01, 3600.0, false, false, "s"}, cs.request_timeout_s);
    cs.idle_timeout_s = ld.number_or(*k, "idle_timeout_s", Range{0.01, 86400.0 * 365, false, false, "s"}, cs.idle_timeout_s);
  }
  return c;
}

}  // namespace

control::Controller::Tuning DaemonConfig::tuning() const {
  control::Controller::Tuning t;
  t.compensation = !std::isnan(controller.tau_s);
  t.tau_s = t.compensation ? controller.tau_s : 0.0;
  t.sigma_s = t.compensation ? controller.sigma_or_default() : 0.0;
  t.q_a = controller.q_a;
  t.q_b = controller.q_b;
  return t;
}

DaemonConfig parse_daemon_config(const std::string& yaml_text, const std::string& source_name,
                                 const std::vector<std::string>& overrides) {
  const Document doc = parse_document(yaml_text, source_name, overrides, {"loop.rate_hz"});
  DaemonConfig c = build(doc.root, doc.loader);
  c.path = source_name;
  return c;
}

DaemonConfig load_daemon_config(const std::string& path, const std::vector<std::string>& overrides) {
  return parse_daemon_config(read_file(path, "pdrd config file"), path, overrides);
}

std::vector<can::PeriodicFrame> periodic_frames(const DaemonConfig& c) {
  const can::FrameLayout& f = c.loop.frames;
  std::vector<can::PeriodicFrame> out = {
      {"SYNC", f.sync.dlc, f.sync.extended, c.rate_hz},
      {"encoder PDO", f.encoder.dlc, f.encoder.velocity.extended, c.rate_hz},
      {"valve command", f.valve.dlc, f.valve.spool.extended, c.rate_hz},
  };
  if (f.setpoint) out.push_back({"PLC set-point (once per cycle at most)", f.setpoint->dlc, f.setpoint->value.extended, c.rate_hz});
  if (c.canopen.enabled) {
    if (f.valve_status) out.push_back({"valve status", f.valve_status->dlc, f.valve_status->spool.extended, c.rate_hz});
    const auto per_s = [](std::chrono::milliseconds p) { return 1e3 / static_cast<double>(p.count()); };
    out.push_back({"heartbeat of pdrd (node " + std::to_string(c.canopen.node) + ")", 1, false, per_s(c.canopen.heartbeat_producer)});
    for (const canopen::NodeSettings* n : {&c.canopen.encoder, &c.canopen.valve})
      out.push_back({"heartbeat of node " + std::to_string(n->node), 1, false, per_s(n->heartbeat_producer)});
  }
  return out;
}

std::optional<SpeedSourceNote> speed_source_note(const DaemonConfig& c) {
  if (!c.loop.speed_from_position) return std::nullopt;
  const control::SpeedFromPosition s(*c.loop.speed_from_position);
  const control::SpeedFromPosition::Params& p = s.params();
  const double lag = s.lag_s(), dead = c.controller.model.dead_time_s;
  SpeedSourceNote n;
  n.warning = lag > 0.1 * dead;
  const std::string share = dead > 0.0 ? fmt(100.0 * lag / dead) + " % of model.dead_time_s " + fmt(1e3 * dead) + " ms"
                                       : "and model.dead_time_s is 0";
  n.text = "speed from position: " + std::to_string(p.resolution) + " counts per turn, wrapping at " +
           std::to_string(p.range_counts) + ", filter " + fmt(1e3 * p.filter_time_constant_s) + " ms: lag " +
           fmt(1e3 * lag) + " ms, " + share + " (which is to include it); rounding noise " +
           fmt(s.quantization_noise_rad_s()) + " rad/s rms; a speed beyond ±" + fmt(p.max_speed_rad_s) +
           " rad/s is refused";
  return n;
}

can::BusLoad bus_load(const DaemonConfig& c) {
  if (c.bus.bitrate_bps) return can::judge_bus_load(periodic_frames(c), c.bus.bitrate_bps, "bus.bitrate_bps");
  if (c.bus.transport != can::Transport::SocketCan)
    return can::judge_bus_load(periodic_frames(c), std::nullopt, "CAN over UDP");
  const std::string& i = c.bus.socketcan.interface;
  const auto rate = can::interface_bitrate(i);
  return can::judge_bus_load(periodic_frames(c), rate,
                             rate ? "the interface " + i : "the interface " + i + " is absent or has no bit timing");
}

void check_daemon_setup(const DaemonConfig& c) {
  const std::string kind(control::to_string(c.controller.kind));
  try {
    can::FakeBus bus;
    runtime::Telemetry telemetry(c.telemetry.cycle_ring, c.telemetry.event_ring);
    runtime::ParamMailbox<runtime::TuningRequest> tunings;
    runtime::SpscQueue<can_frame> tx(4);
    runtime::SpscQueue<runtime::ServiceFrame> rx(4);
    const runtime::CanopenQueues queues{tx, rx};
    const runtime::ControlLoop loop(c.loop, c.controller, bus, telemetry, tunings, nullptr, &queues);
  } catch (const std::invalid_argument& ex) {
    throw design_refused(c.design_origin, "controller", kind, ex.what());
  }
  if (!analysis::runs_retuner(c.controller)) return;  // as pdrd's start decides it
  try {
    const analysis::Retuner retuner(c.retuner, c.controller);
  } catch (const std::invalid_argument& ex) {
    throw design_refused(c.design_origin, "controller.retuner", kind, ex.what());
  }
}

std::vector<std::string> restart_required(const DaemonConfig& running, const DaemonConfig& reloaded) {
  const bool fixed = !std::isnan(running.controller.tau_s) && !std::isnan(reloaded.controller.tau_s);
  std::vector<std::string> keys;
  auto reloadable = [&](const std::string& k) { return fixed && (k == "controller.tau_s" || k == "controller.q"); };
  for (const auto& [k, v] : running.canonical) {
    if (reloadable(k) || k == "description") continue;
    const auto it = reloaded.canonical.find(k);
    if (it == reloaded.canonical.end() || it->second != v) keys.push_back(k);
  }
  for (const auto& [k, v] : reloaded.canonical)
    if (!reloadable(k) && k != "description" && !running.canonical.count(k)) keys.push_back(k);
  return keys;
}

}  // namespace pdr::config

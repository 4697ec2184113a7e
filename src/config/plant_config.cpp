#include "config/plant_config.hpp"

#include <cmath>

#include "config/detail/sections.hpp"
#include "config/detail/yaml_reader.hpp"
#include "control/plant_model.hpp"

namespace pdr::config {

using namespace detail;

namespace {

const std::vector<std::string> kTopKeys = {"description", "sample_rate_hz", "timing", "sync_period_us", "duration_s",
                                           "plant", "valve", "disturbance", "encoder", "bus", "frames",
                                           "canopen"};


// The encoder reports the integral of the output, simulated exactly as G(s)/s with the same dead time:
// that needs one more state than G itself.
void check_integrable(const Loader& ld, const Field& f, const control::ModelSpec& m, double ts_s) {
  const control::TransferFunction g = m.rational();
  const control::TransferFunction angle{g.num, control::multiply(g.den, {1.0, 0.0})};
  try {
    (void)control::PlantModel::zoh(angle, m.dead_time_s, ts_s);
  } catch (const std::invalid_argument& ex) {
    ld.fail(f, std::string("the encoder angle G(s)/s cannot be simulated: ") + ex.what(),
            "a plant of order <= " + std::to_string(control::kMaxOrder - 1));
  }
}

PlantValveSettings parse_valve(const Loader& ld, const Field& root, double min_timeout_ms,
                               const std::string& min_timeout_what, const can::ValveLayout& layout) {
  PlantValveSettings v;
  const std::optional<Field> f = Loader::child(root, "valve");
  if (!f) {
    // No valve section: the defaults, held to the range a written command_timeout_ms would be.
    if (!(v.command_timeout_ms >= min_timeout_ms))
      throw ConfigError(ld.where(root.path, root.node), "valve.command_timeout_ms",
                        fmt(v.command_timeout_ms) + " (default)", "the default is out of range here; set it",
                        ">= " + fmt(min_timeout_ms) + " ms (" + min_timeout_what + ")");
    return v;
  }
  ld.expect_map(*f, {"full_scale_units", "saturation_percent", "fail_safe_percent", "command_timeout_ms",
                     "enable_mask"});
  v.full_scale_units = ld.number_or(*f, "full_scale_units",
                                    Range{kMinGain, kMaxSignal, false, false, "valve units at +100 % spool"},
                                    v.full_scale_units);
  v.saturation_percent = ld.number_or(*f, "saturation_percent", Range{0.0, 100.0, true, false, "%"},
                                      v.saturation_percent);
  v.fail_safe_percent = ld.number_or(
      *f, "fail_safe_percent",
      Range{-v.saturation_percent, v.saturation_percent, false, false, "%, within ±saturation_percent"},
      v.fail_safe_percent);
  v.command_timeout_ms = ld.number_or(*f, "command_timeout_ms",
                                      Range{min_timeout_ms, 1e7, false, false, "ms, >= " + min_timeout_what},
                                      v.command_timeout_ms);
  if (auto m = Loader::child(*f, "enable_mask")) {
    v.enable_mask = static_cast<std::uint16_t>(parse_integer(ld, *m, 0, 0xFFFF));
    if (static_cast<double>(v.enable_mask) > layout.control_word.max)
      ld.fail(*m, "needs bits the control word (max " + fmt(layout.control_word.max) + ") cannot carry",
              "a mask <= " + fmt(layout.control_word.max) + " (frames.valve.control_word)");
  }
  return v;
}

PlantEncoderSettings parse_encoder(const Loader& ld, const std::optional<Field>& f, const can::EncoderLayout& layout) {
  PlantEncoderSettings e;
  if (!f) return e;
  ld.expect_map(*f, {"counts_per_rev", "velocity_quantum_rad_s", "noise_rms_rad_s", "noise_seed"});
  if (auto c = Loader::child(*f, "counts_per_rev")) e.counts_per_rev = parse_integer(ld, *c, 1, 4294967296ULL);
  // A quantum finer than the frame's scale changes nothing, and 1e-308 made y/quantum overflow: every
  // encoder frame was dropped as unencodable. Up to the reference's 1e9.
  if (auto q = Loader::child(*f, "velocity_quantum_rad_s"))
    e.velocity_quantum_rad_s = zero_or(ld, *q, std::abs(layout.velocity.scale), kMaxSignal,
                                       "rad/s, from frames.encoder.velocity.scale; 0 = that scale only");
  e.noise_rms_rad_s = ld.number_or(*f, "noise_rms_rad_s", Range{0.0, kMaxSignal, false, false, "rad/s"}, e.noise_rms_rad_s);
  if (auto c = Loader::child(*f, "noise_seed")) e.noise_seed = parse_integer(ld, *c, 0, std::uint64_t{1} << 63);
  return e;
}

PlantConfig build(const YAML::Node& root_node, const Loader& ld) {
  const Field root{root_node, ""};
  if (!root.node.IsMap())
    throw ConfigError(ld.source(), "(top level)", Loader::text_of(root.node), "expected a map of plant keys",
                      join(kTopKeys, ", "));
  ld.expect_map(root, kTopKeys);
  PlantConfig pc;
  if (auto d = Loader::child(root, "description")) pc.description = ld.string(*d, "text");
  // As pdrd's loop: below 1 Hz no axis is integrated, above 100 kHz no emulator keeps real time.
  pc.sample_rate_hz = ld.number_or(root, "sample_rate_hz", Range{1.0, 1e5, false, false, "Hz"}, pc.sample_rate_hz);
  const double ts = pc.ts_s();

  const std::string timings = "realtime, sync";
  const auto timing = Loader::child(root, "timing");
  if (timing) {
    const std::string t = ld.string(*timing, timings);
    if (t == "realtime") pc.timing = PlantTiming::Realtime;
    else if (t == "sync") pc.timing = PlantTiming::Sync;
    else ld.fail(*timing, "unknown timing", timings);
  }
  const auto sync_period = Loader::child(root, "sync_period_us");
  if (sync_period) pc.sync_period_us = static_cast<std::int64_t>(parse_integer(ld, *sync_period, 1, 10000000));
  if (pc.timing == PlantTiming::Sync) {
    const double steps = static_cast<double>(pc.sync_period_us) * 1e-6 * pc.sample_rate_hz;
    if (steps < 1.0 - 1e-9 || std::abs(steps - std::round(steps)) > 1e-6) {
      const std::string allowed = "a whole multiple of the plant step 1e6/sample_rate_hz = " + fmt(1e6 * ts) + " us";
      const std::string problem = "is " + fmt(steps) + " plant steps, not a whole number >= 1";
      if (sync_period) ld.fail(*sync_period, problem, allowed);
      ld.fail(*timing, "the default sync_period_us: " + std::to_string(pc.sync_period_us) + " " + problem, allowed);
    }
  }
  pc.duration_s = ld.number_or(root, "duration_s", Range{0.0, 1e9, false, false, "s, 0 = until SIGTERM/SIGINT"},
                               pc.duration_s);

  const Field plant = ld.require(root, "plant", "{kind: fopdt|ipdt|tf, ...}");
  pc.plant = parse_model(ld, plant, ts);
  check_integrable(ld, plant, pc.plant, ts);

  if (auto fr = Loader::child(root, "frames")) pc.frames = parse_frames(ld, *fr);

  const bool sync = pc.timing == PlantTiming::Sync;
  const double min_timeout_ms = sync ? static_cast<double>(pc.sync_period_us) * 1e-3 : 1e3 * ts;
  pc.valve = parse_valve(ld, root, min_timeout_ms,
                         sync ? "one sync period" : "one plant step", pc.frames.valve);

  // Without a duration, windows end within the longest run (kMaxRunS): a start at 1e308 s overflowed
  // the sample index the disturbance computes from it.
  const double window_end_s = pc.duration_s > 0.0 ? pc.duration_s : kMaxRunS;
  if (auto d = Loader::child(root, "disturbance")) {
    pc.disturbance = parse_disturbance(ld, *d, ts, window_end_s, {"speed_proportional"});
    if (d->node.IsMap()) {
      if (auto sp = Loader::child(*d, "speed_proportional")) {
        ld.expect_map(*sp, {"reference_speed_rad_s"});
        pc.speed_proportional.enabled = true;
        pc.speed_proportional.reference_speed_rad_s =
            ld.number(*sp, "reference_speed_rad_s",
                      Range{kMinGain, kMaxSignal, false, false, "rad/s: |y| at which the harmonics have their amplitude"});
      }
    }
  } else {
    pc.disturbance.ts_s = ts;
  }
  pc.encoder = parse_encoder(ld, Loader::child(root, "encoder"), pc.frames.encoder);
  pc.bus = parse_bus(ld, ld.require(root, "bus", "{transport: socketcan|udp, ...}"), can::kPlantUdpPort,
                     can::kPdrdUdpPort);
  if (auto co = Loader::child(root, "canopen")) {
    ld.expect_map(*co, {"enabled", "encoder", "valve"});
    pc.canopen.enabled = true;
    if (auto v = Loader::child(*co, "enabled")) pc.canopen.enabled = parse_bool(ld, *v);
    if (auto e = Loader::child(*co, "encoder")) {
      ld.expect_map(*e, {"node_id", "speed"});
      if (auto v = Loader::child(*e, "node_id")) pc.canopen.encoder_node = static_cast<std::uint8_t>(parse_integer(ld, *v, 1, 127));
      if (auto v = Loader::child(*e, "speed")) {
        const std::string u = ld.string(*v, "steps_per_s or steps_per_ms");
        if (u != "steps_per_s" && u != "steps_per_ms") ld.fail(*v, "unknown speed unit", "steps_per_s or steps_per_ms");
        pc.canopen.speed_steps_per_ms = u == "steps_per_ms";
      }
    }
    if (auto vl = Loader::child(*co, "valve")) {
      ld.expect_map(*vl, {"node_id", "fault_reaction"});
      if (auto v = Loader::child(*vl, "node_id")) pc.canopen.valve_node = static_cast<std::uint8_t>(parse_integer(ld, *v, 1, 127));
      if (auto v = Loader::child(*vl, "fault_reaction")) {
        const std::string r = ld.string(*v, "hold or disable");
        if (r != "hold" && r != "disable") ld.fail(*v, "unknown fault reaction", "hold (FAULT_HOLD) or disable (FAULT_DISABLED)");
        pc.canopen.fault_reaction_disable = r == "disable";
      }
    }
    if (pc.canopen.enabled && pc.canopen.encoder_node == pc.canopen.valve_node)
      ld.fail(*co, "the encoder and the valve have the same node id", "distinct node ids (1..127)");
    if (pc.canopen.enabled && pc.encoder.counts_per_rev > 0xFFFFFFFFULL)
      ld.fail(Loader::child(root, "encoder").value_or(root), "counts_per_rev does not fit 0x6001 (u32)", "<= 4294967295");
  }
  return pc;
}

}  // namespace

const char* to_string(PlantTiming timing) noexcept {
  return timing == PlantTiming::Sync ? "sync" : "realtime";
}

std::int64_t PlantConfig::steps_per_sync() const {
  return std::llround(static_cast<double>(sync_period_us) * 1e-6 * sample_rate_hz);
}

PlantConfig parse_plant_config(const std::string& yaml_text, const std::string& source_name,
                               const std::vector<std::string>& overrides) {
  const Document doc =
      parse_document(yaml_text, source_name, overrides, {"sample_rate_hz", "duration_s", "timing", "sync_period_us"});
  PlantConfig pc = build(doc.root, doc.loader);
  pc.path = source_name;
  pc.overrides = overrides;
  return pc;
}

PlantConfig load_plant_config(const std::string& path, const std::vector<std::string>& overrides) {
  return parse_plant_config(read_file(path, "plant config file"), path, overrides);
}

}  // namespace pdr::config

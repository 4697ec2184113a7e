#include "plant_emulator/plant_emulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

#include "can/bus_settings.hpp"
#include "can/encoder_codec.hpp"
#include "can/sync_codec.hpp"
#include "can/valve_codec.hpp"
#include "common/assert.hpp"
#include "control/transfer_function.hpp"

namespace pdr::plant_emulator {

namespace {

// Checked again here (the loader has), because tests and benches build configs by hand.
const config::PlantConfig& checked(const config::PlantConfig& c) {
  auto demand = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("PlantEmulator: ") + what);
  };
  demand(c.sample_rate_hz > 0.0 && std::isfinite(c.sample_rate_hz), "sample_rate_hz must be > 0");
  if (const char* why = can::check(c.frames)) throw std::invalid_argument(std::string("PlantEmulator: frames: ") + why);
  const config::PlantValveSettings& v = c.valve;
  demand(v.full_scale_units > 0.0 && std::isfinite(v.full_scale_units), "valve.full_scale_units must be > 0");
  demand(v.saturation_percent > 0.0 && v.saturation_percent <= 100.0, "valve.saturation_percent must be in (0, 100]");
  demand(std::abs(v.fail_safe_percent) <= v.saturation_percent, "valve.fail_safe_percent must be within ±saturation");
  demand(v.command_timeout_ms > 0.0 && std::isfinite(v.command_timeout_ms), "valve.command_timeout_ms must be > 0");
  demand(c.encoder.counts_per_rev >= 1, "encoder.counts_per_rev must be >= 1");
  demand(c.encoder.velocity_quantum_rad_s >= 0.0 && std::isfinite(c.encoder.velocity_quantum_rad_s),
         "encoder.velocity_quantum_rad_s must be >= 0");
  demand(!c.speed_proportional.enabled || c.speed_proportional.reference_speed_rad_s > 0.0,
         "disturbance.speed_proportional.reference_speed_rad_s must be > 0");
  if (c.timing == config::PlantTiming::Sync) {
    const double steps = static_cast<double>(c.sync_period_us) * 1e-6 * c.sample_rate_hz;
    demand(steps >= 1.0 - 1e-9 && std::abs(steps - std::round(steps)) <= 1e-6,
           "sync_period_us must be a whole number of plant steps");
  }
  return c;
}

control::TransferFunction integrated(const control::TransferFunction& g) {
  return {g.num, control::multiply(g.den, {1.0, 0.0})};
}

plant::Disturbance::Params disturbance_params(const config::PlantConfig& c) {
  plant::Disturbance::Params p = c.disturbance;
  p.ts_s = c.ts_s();
  return p;
}

can::CanId id_of(const can_frame& frame) noexcept {
  const bool extended = (frame.can_id & CAN_EFF_FLAG) != 0;
  return can::CanId{frame.can_id & (extended ? CAN_EFF_MASK : CAN_SFF_MASK), extended};
}

}  // namespace

const char* to_string(ValveState state) noexcept {
  switch (state) {
    case ValveState::NoCommand: return "no command";
    case ValveState::Following: return "following";
    case ValveState::TimedOut: return "timed out";
    case ValveState::Disabled: return "disabled";
  }
  return "?";
}

PlantEmulator::PlantEmulator(const config::PlantConfig& settings, can::Bus& bus, SampleSink* sink)
    : config_(checked(settings)),
      bus_(bus),
      sink_(sink),
      ts_s_(settings.ts_s()),
      velocity_(control::PlantModel::zoh(settings.plant.rational(), settings.plant.dead_time_s, ts_s_)),
      angle_(control::PlantModel::zoh(integrated(settings.plant.rational()), settings.plant.dead_time_s, ts_s_)),
      disturbance_(disturbance_params(settings)),
      noise_rng_(settings.encoder.noise_seed),
      // A timeout that is a whole number of steps up to rounding is that number, not one more.
      timeout_steps_(std::max<std::int64_t>(
          1, static_cast<std::int64_t>(std::ceil(settings.valve.command_timeout_ms * 1e-3 / ts_s_ - 1e-9)))),
      steps_per_sync_(settings.timing == config::PlantTiming::Sync ? settings.steps_per_sync() : 0),
      counts_per_rad_(static_cast<double>(settings.encoder.counts_per_rev) / (2.0 * std::numbers::pi)),
      position_modulus_(std::ldexp(1.0, 8 * settings.frames.encoder.position.length_bytes)),
      position_signed_(settings.frames.encoder.position.is_signed) {
  // The first state's noise too (one draw per state reached).
  if (config_.encoder.noise_rms_rad_s > 0.0) measurement_noise_ = config_.encoder.noise_rms_rad_s * noise_normal_(noise_rng_);
  if (config_.canopen.enabled) {
    co_encoder_.emplace(config_.canopen.encoder_node, static_cast<std::uint32_t>(config_.encoder.counts_per_rev),
                        config_.canopen.speed_steps_per_ms ? EncoderNode::SpeedUnit::StepsPerMs
                                                           : EncoderNode::SpeedUnit::StepsPerS);
    co_valve_.emplace(config_.canopen.valve_node, config_.valve.fail_safe_percent,
                      config_.canopen.fault_reaction_disable ? ValveNode::Reaction::Disable : ValveNode::Reaction::Hold);
  }
}

EncoderNode& PlantEmulator::canopen_encoder() {
  PDR_DEMAND(co_encoder_.has_value());
  return *co_encoder_;
}

ValveNode& PlantEmulator::canopen_valve() {
  PDR_DEMAND(co_valve_.has_value());
  return *co_valve_;
}

void PlantEmulator::power_cycle(bool valve) noexcept {
  if (!co_encoder_) return;
  if (valve) {
    co_valve_->reset();
    co_valve_->slave().power_on(bus_, t_s());
  } else {
    co_encoder_->slave().power_on(bus_, t_s());
  }
}

void PlantEmulator::canopen_frame(const can_frame& frame) noexcept {
  const double t = t_s();
  const can::FrameLayout& layout = config_.frames;
  if (id_of(frame) == layout.sync.can_id() && can::check_sync(frame, layout.sync) == can::CodecStatus::Ok) {
    ++counters_.syncs_received;
    for (std::int64_t i = 0; i < steps_per_sync_; ++i) advance();  // timing: sync
    const std::uint64_t before = co_encoder_->slave().counters().tpdos;
    (void)co_encoder_->slave().on_frame(frame, t_s(), bus_,
                                        [&] { co_encoder_->update(angle_counts(), velocity_.output() + measurement_noise_); });
    if (co_encoder_->slave().counters().tpdos != before) ++counters_.syncs_answered;
    const CanopenSlave::Event ev = co_valve_->slave().on_frame(frame, t_s(), bus_, [&] { co_valve_->step(); });
    if (ev == CanopenSlave::Event::RpdoApplied) co_valve_->on_control_word();
    return;
  }
  (void)co_encoder_->slave().on_frame(frame, t, bus_, [] {});
  switch (co_valve_->slave().on_frame(frame, t, bus_, [] {})) {
    case CanopenSlave::Event::RpdoApplied:
      ++counters_.valve_applied;
      co_valve_->on_control_word();
      break;
    case CanopenSlave::Event::Reset: co_valve_->reset(); break;
    default: break;
  }
}

void PlantEmulator::step_tick() noexcept {
  (void)poll();
  if (steps_per_sync_ == 0) advance();  // timing realtime
}

int PlantEmulator::poll() noexcept {
  bus_.begin_cycle();
  if (co_encoder_ && !co_started_) {  // power-on: both nodes boot pre-operational
    co_started_ = true;
    co_encoder_->slave().power_on(bus_, t_s());
    co_valve_->slave().power_on(bus_, t_s());
  }
  int handled = 0;
  for (int i = 0; i < kMaxFramesPerPoll; ++i) {
    can_frame frame{};
    can::RxInfo info{};
    switch (bus_.receive(frame, info)) {
      case can::RxStatus::Frame:
        on_frame(frame);
        ++handled;
        break;
      case can::RxStatus::ErrorFrame:
        ++counters_.rx_error_frames;
        break;
      case can::RxStatus::Discarded:
        break;  // counted by the bus
      case can::RxStatus::Empty:
        return handled;
      case can::RxStatus::LinkDown:
      case can::RxStatus::NoDevice:
      case can::RxStatus::IoError:
        ++counters_.rx_faults;
        return handled;
    }
  }
  return handled;
}

void PlantEmulator::on_frame(const can_frame& frame) noexcept {
  if ((frame.can_id & CAN_ERR_FLAG) != 0) {
    ++counters_.rx_error_frames;
    return;
  }
  if (co_encoder_) {
    canopen_frame(frame);
    return;
  }
  const can::CanId id = id_of(frame);
  const can::FrameLayout& layout = config_.frames;
  if (id == layout.valve.spool.can_id()) {
    const can::ValveCommand cmd = can::decode_valve(frame, layout.valve);
    if (cmd.status != can::CodecStatus::Ok) {
      ++counters_.valve_rejected;  // the previous command stays, and keeps ageing
      return;
    }
    have_command_ = true;
    setpoint_percent_ = cmd.spool_percent;
    control_word_ = cmd.control_word;
    command_step_ = static_cast<std::int64_t>(counters_.plant_steps);
    ++counters_.valve_applied;
    return;
  }
  if (id == layout.sync.can_id()) {
    if (can::check_sync(frame, layout.sync) != can::CodecStatus::Ok) {
      ++counters_.syncs_rejected;
      return;
    }
    ++counters_.syncs_received;
    for (std::int64_t i = 0; i < steps_per_sync_; ++i) advance();  // timing: sync (0 steps otherwise)
    reply();
    return;
  }
  ++counters_.ignored_frames;
}

void PlantEmulator::advance() noexcept {
  const auto k = static_cast<std::int64_t>(counters_.plant_steps);
  const config::PlantValveSettings& valve = config_.valve;

  // Valve state for this step: the timeout latches (have_command_ drops) until a valid RPDO returns.
  const ValveState before = state_;
  if (have_command_ && k - command_step_ >= timeout_steps_) have_command_ = false;
  ValveState now = ValveState::NoCommand;
  if (co_valve_) {
    // CANopen: the CiA 408 state machine decides; its heartbeat consumer is the timeout.
    co_encoder_->slave().tick(static_cast<double>(k) * ts_s_, bus_);
    co_valve_->slave().tick(static_cast<double>(k) * ts_s_, bus_);
    co_valve_->step();
    now = co_valve_->status_nibble() == 0xF ? ValveState::Following
          : co_valve_->slave().master_heartbeat_lost() ? ValveState::TimedOut
                                                       : ValveState::Disabled;
  } else if (have_command_) {
    now = (control_word_ & valve.enable_mask) == valve.enable_mask ? ValveState::Following : ValveState::Disabled;
  } else if (before != ValveState::NoCommand) {
    now = ValveState::TimedOut;
  }
  if (now == ValveState::TimedOut && before != ValveState::TimedOut) ++counters_.timeouts;
  if (before == ValveState::Following && now != ValveState::Following) ++counters_.fail_safe_activations;
  state_ = now;

  double spool = valve.fail_safe_percent;
  if (co_valve_) {
    spool = co_valve_->spool_percent();  // follows the set-point in ACTIVE, the hold set-point in HOLD
    if (std::abs(spool) > valve.saturation_percent) {
      spool = std::copysign(valve.saturation_percent, spool);
      ++counters_.saturated_steps;
    }
  } else if (now == ValveState::Following) {
    spool = setpoint_percent_;
    if (std::abs(spool) > valve.saturation_percent) {
      spool = std::copysign(valve.saturation_percent, spool);
      ++counters_.saturated_steps;
    }
  }
  const double u = spool * 0.01 * valve.full_scale_units;

  const double y = velocity_.output();
  double d = disturbance_.step();
  if (config_.speed_proportional.enabled) {
    const plant::Disturbance::Parts& p = disturbance_.parts();
    d = p.periodic * (std::abs(y) / config_.speed_proportional.reference_speed_rad_s) + p.steps + p.noise;
  }

  last_ = PlantSample{static_cast<double>(k) * ts_s_, u, spool, d, y, quantize_velocity(y + measurement_noise_),
                      wrap_counts(angle_.output()), now != ValveState::Following};
  if (sink_) sink_->record(last_);

  velocity_.update(u + d);
  angle_.update(u + d);
  if (config_.encoder.noise_rms_rad_s > 0.0) measurement_noise_ = config_.encoder.noise_rms_rad_s * noise_normal_(noise_rng_);
  ++counters_.plant_steps;
}

void PlantEmulator::reply() noexcept {
  // The range check applies to the value the frame carries: y already rounded to the frame's scale
  // (encode_encoder() rounds it again, exactly).
  can_frame frame{};
  if (can::encode_encoder(position_counts(), y_reported_rad_s(), config_.frames.encoder, frame) !=
      can::CodecStatus::Ok) {
    ++counters_.encoder_range_faults;
    return;
  }
  if (bus_.send(frame) == can::TxStatus::Sent) ++counters_.syncs_answered;
  else ++counters_.tx_faults;
}

double PlantEmulator::quantize_velocity(double y) const noexcept {
  const double q = config_.encoder.velocity_quantum_rad_s;
  const double v = q > 0.0 ? std::round(y / q) * q : y;
  const can::SignalSpec& s = config_.frames.encoder.velocity;
  return s.offset + std::round((v - s.offset) / s.scale) * s.scale;
}

std::int64_t PlantEmulator::angle_counts() const noexcept {
  const double c = std::round(angle_.output() * counts_per_rad_);
  return std::isfinite(c) && std::abs(c) < 0x1p62 ? static_cast<std::int64_t>(c) : 0;
}

std::int64_t PlantEmulator::wrap_counts(double angle_rad) const noexcept {
  double c = std::round(angle_rad * counts_per_rad_);
  if (!std::isfinite(c)) return 0;
  c = std::fmod(c, position_modulus_);  // exact: c is an integer-valued double, |c| < 2^53 from here on
  if (position_signed_) {
    const double half = 0.5 * position_modulus_;
    if (c >= half) c -= position_modulus_;
    else if (c < -half) c += position_modulus_;
  } else if (c < 0.0) {
    c += position_modulus_;
  }
  return static_cast<std::int64_t>(c);
}

std::string PlantEmulator::summary() const {
  const EmulatorCounters& n = counters_;
  auto u = [](std::uint64_t v) { return std::to_string(v); };
  std::string s = "SYNCs answered " + u(n.syncs_answered) + " (received " + u(n.syncs_received) + ", rejected " +
                  u(n.syncs_rejected) + "), valve frames applied " + u(n.valve_applied) + " / rejected " +
                  u(n.valve_rejected) + ", fail-safe activations " + u(n.fail_safe_activations) + " (timeouts " +
                  u(n.timeouts) + "), encoder range faults " + u(n.encoder_range_faults);
  if (n.encoder_range_faults > 0) s += " (replies NOT sent: values outside the encoder frame's range)";
  s += ", tx faults " + u(n.tx_faults) + ", rx faults " + u(n.rx_faults) + ", error frames " + u(n.rx_error_frames) +
       ", ignored frames " + u(n.ignored_frames) + ", saturated steps " + u(n.saturated_steps);
  char t[64];
  std::snprintf(t, sizeof t, ", plant t = %.3f s (%llu steps)", t_s(), static_cast<unsigned long long>(n.plant_steps));
  s += t;
  s += std::string(", valve ") + to_string(state_);
  return s;
}

}  // namespace pdr::plant_emulator

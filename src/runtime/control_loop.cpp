#include "runtime/control_loop.hpp"

#include <linux/can/error.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "can/encoder_codec.hpp"
#include "can/setpoint_codec.hpp"
#include "can/sync_codec.hpp"
#include "can/valve_codec.hpp"
#include "common/assert.hpp"
#include "common/format.hpp"

namespace pdr::runtime {

const char* to_string(EventCode c) noexcept {
  switch (c) {
    case EventCode::LoopStarted: return "loop started";
    case EventCode::EncoderOnline: return "encoder online";
    case EventCode::FaultRaised: return "fault raised";
    case EventCode::FaultCleared: return "fault cleared";
    case EventCode::EncoderRejected: return "encoder frame rejected";
    case EventCode::RxFault: return "receive fault";
    case EventCode::TxFault: return "send fault";
    case EventCode::ErrorFrame: return "CAN error frame";
    case EventCode::KernelDrops: return "kernel dropped frames";
    case EventCode::Overrun: return "overrun";
    case EventCode::TuningStarted: return "tuning switch started";
    case EventCode::TuningDropped: return "tuning dropped";
    case EventCode::BusReopened: return "bus reopened";
    case EventCode::ExecOverBudget: return "cycle work exceeded the period";
    case EventCode::LoopStopped: return "loop stopped";
    case EventCode::SetpointRejected: return "set-point frame rejected";
    case EventCode::CommandApplied: return "command applied";
    case EventCode::CommandRefused: return "command refused";
    case EventCode::NodeLost: return "CANopen node lost";
    case EventCode::NodeReset: return "CANopen node reset";
    case EventCode::NodeEmergency: return "CANopen emergency";
    case EventCode::ValveFault: return "valve fault state";
    case EventCode::CanopenReady: return "CANopen nodes ready";
    case EventCode::ValveFaultReset: return "valve fault reset";
    case EventCode::SpeedImplausible: return "speed from position implausible";
    case EventCode::ExperimentPhase: return "identification phase";
    case EventCode::ExperimentEnded: return "identification ended";
  }
  return "unknown event";
}

const char* to_string(ReferenceSource s) noexcept {
  switch (s) {
    case ReferenceSource::Config: return "config";
    case ReferenceSource::Can: return "can";
    case ReferenceSource::Socket: return "socket";
  }
  return "unknown";
}

const char* to_string(OperatorCommand::Kind k) noexcept {
  switch (k) {
    case OperatorCommand::Kind::SetReference: return "set-reference";
    case OperatorCommand::Kind::Enable: return "enable";
    case OperatorCommand::Kind::Disable: return "disable";
    case OperatorCommand::Kind::ResetFaults: return "reset-faults";
    case OperatorCommand::Kind::NodeBooted: return "node-booted";
    case OperatorCommand::Kind::NodeBooting: return "node-booting";
    case OperatorCommand::Kind::Identify: return "identify";
    case OperatorCommand::Kind::Abort: return "abort";
  }
  return "unknown";
}

const char* to_string(CommandRefusal r) noexcept {
  switch (r) {
    case CommandRefusal::WrongSource: return "the reference source is not socket";
    case CommandRefusal::OutOfRange: return "outside [reference.min, reference.max]";
    case CommandRefusal::NotCanopen: return "CANopen is not enabled";
    case CommandRefusal::BadExperiment: return "the experiment's parameters are invalid";
    case CommandRefusal::ExperimentRunning: return "an identification experiment is running";
    case CommandRefusal::NotControlling: return "the axis is not under steady control (safe state, disabled, or a tuning switch running)";
    case CommandRefusal::NoExperiment: return "no identification experiment is running";
  }
  return "unknown";
}

std::optional<CommandRefusal> check_command(const OperatorCommand& c, const ReferenceSettings& r) noexcept {
  if (c.kind == OperatorCommand::Kind::Identify && control::IdentificationExperiment::check(c.experiment) != nullptr)
    return CommandRefusal::BadExperiment;
  if (c.kind != OperatorCommand::Kind::SetReference) return std::nullopt;
  if (r.source != ReferenceSource::Socket) return CommandRefusal::WrongSource;
  if (!(c.value >= r.min && c.value <= r.max)) return CommandRefusal::OutOfRange;  // NaN fails both
  return std::nullopt;
}

double spool_of(double u, double full_scale_units) noexcept {
  const double spool = 100.0 * u / full_scale_units;
  // u = ±full scale can come out as 100.00000000000001 %: that is rounding, not a command beyond
  // the valve's range (the config refuses limits beyond the full scale), so it is ±100 % exactly.
  if (std::abs(spool) > 100.0 && std::abs(spool) <= 100.0 * (1.0 + 1e-12)) return spool > 0.0 ? 100.0 : -100.0;
  return spool;
}

namespace {

void check_settings(const LoopSettings& s, const control::Design& d) {
  using namespace std::chrono;
  if (s.period <= nanoseconds::zero()) throw std::invalid_argument("loop period must be > 0");
  const double ts = duration<double>(s.period).count();
  if (std::abs(ts - d.ts_s) > 1e-12 * std::max(1.0, ts))
    throw std::invalid_argument("controller Ts " + format_number(d.ts_s) + " s differs from the loop period " +
                                format_number(ts) + " s");
  if (const char* why = can::check(s.frames)) throw std::invalid_argument(std::string("frames: ") + why);
  if (!(s.valve_full_scale_units > 0.0) || !std::isfinite(s.valve_full_scale_units))
    throw std::invalid_argument("valve full scale must be a finite number > 0");
  if (!(std::abs(s.safe_spool_percent) <= 100.0)) throw std::invalid_argument("safe spool set-point outside ±100 %");
  const double fs = s.valve_full_scale_units;
  if (!(d.limits.u_min >= -fs && d.limits.u_max <= fs))
    throw std::invalid_argument("controller output limits [" + format_number(d.limits.u_min) + ", " +
                                format_number(d.limits.u_max) + "] exceed the valve's full scale ±" + format_number(fs) +
                                ": every command must be encodable, nothing is clamped silently");
  can_frame probe{};
  if (can::encode_valve(s.safe_spool_percent, s.control_word_safe, s.frames.valve, probe) != can::CodecStatus::Ok)
    throw std::invalid_argument("the safe valve command (spool " + format_number(s.safe_spool_percent) +
                                " %, control word " + std::to_string(s.control_word_safe) +
                                ") cannot be encoded in the valve frame");
  for (double u : {d.limits.u_min, d.limits.u_max, 0.0}) {
    if (!std::isfinite(u)) continue;
    if (can::encode_valve(spool_of(u, fs), s.control_word_enable, s.frames.valve, probe) != can::CodecStatus::Ok)
      throw std::invalid_argument("the valve command for u = " + format_number(u) + " (control word " +
                                  std::to_string(s.control_word_enable) + ") cannot be encoded in the valve frame");
  }
  // A frame answers the SYNC of one cycle and is read in the next: between two valid frames the loop
  // knows of, up to two periods pass.
  if (s.encoder_timeout < 2 * s.period) throw std::invalid_argument("encoder timeout shorter than two periods");
  if (s.speed_from_position.has_value() == s.frames.encoder.velocity_in_frame)
    throw std::invalid_argument(s.frames.encoder.velocity_in_frame
                                    ? "speed from position with a velocity in the encoder frame: one speed only"
                                    : "an encoder frame without a velocity needs speed from position");
  if (s.speed_from_position) {
    control::SpeedFromPosition::validate(*s.speed_from_position);
    if (std::abs(s.speed_from_position->ts_s - ts) > 1e-12 * ts)
      throw std::invalid_argument("speed from position: ts_s " + format_number(s.speed_from_position->ts_s) +
                                  " s differs from the loop period " + format_number(ts) + " s");
  }
  if (s.recovery_cycles < 1) throw std::invalid_argument("recovery_cycles must be >= 1");
  if (s.max_rx_per_cycle < 1) throw std::invalid_argument("max_rx_per_cycle must be >= 1");
  const ReferenceSettings& r = s.reference;
  if (!(r.min <= r.max) || !std::isfinite(r.min) || !std::isfinite(r.max))
    throw std::invalid_argument("reference range [" + format_number(r.min) + ", " + format_number(r.max) +
                                "] must be finite with min <= max");
  // Only source config follows the schedule: for can and socket it is the unused default {0, 0}, and
  // their range need not contain 0.
  if (r.source == ReferenceSource::Config)
    for (const control::ReferenceSchedule::Step& st : r.steps)
      if (!(st.value >= r.min && st.value <= r.max))
        throw std::invalid_argument("reference step value " + format_number(st.value) + " outside [" +
                                    format_number(r.min) + ", " + format_number(r.max) + "]");
  if (r.source == ReferenceSource::Can) {
    if (!s.frames.setpoint) throw std::invalid_argument("reference source can needs frames.setpoint");
    if (r.timeout < 2 * s.period) throw std::invalid_argument("set-point timeout shorter than two periods");
    if (r.on_timeout == StaleAction::Ramp && !(r.timeout_value >= r.min && r.timeout_value <= r.max))
      throw std::invalid_argument("reference timeout_value " + format_number(r.timeout_value) + " outside [" +
                                  format_number(r.min) + ", " + format_number(r.max) + "]");
  } else if (s.frames.setpoint) {
    throw std::invalid_argument("frames.setpoint is given but reference source is " +
                                std::string(to_string(r.source)));
  }
  if (s.canopen && s.canopen->valve_cia408 && !s.frames.valve_status)
    throw std::invalid_argument("a CiA 408 valve needs frames.valve_status (its status word and actual spool)");
}

/// The settings as the loop runs them: with a CiA 408 valve the safe command's control word is
/// the state machine's safe state.
LoopSettings effective(LoopSettings s) {
  if (s.canopen && s.canopen->valve_cia408) {
    s.control_word_safe = canopen::ValveEnabler(s.canopen->safe_state).safe_word();
    if (s.frames.valve_status) s.canopen->valve_status = *s.frames.valve_status;  // absent: refused by check_settings
  }
  return s;
}

control::ReferenceProfile::Params profile_params(const ReferenceSettings& r, double ts_s) {
  return control::ReferenceProfile::Params{r.rate_limit_per_s, r.accel_limit_per_s2, ts_s};
}

const control::Design& checked(const LoopSettings& s, const control::Design& d) {
  check_settings(s, d);
  return d;
}

}  // namespace

ControlLoop::ControlLoop(const LoopSettings& settings, const control::Design& design, can::Bus& bus,
                         Telemetry& telemetry, ParamMailbox<TuningRequest>& tunings,
                         SpscQueue<OperatorCommand>* commands, const CanopenQueues* canopen)
    : settings_(effective(settings)),
      controller_(checked(settings, design)),
      bus_(bus),
      telemetry_(telemetry),
      tunings_(tunings),
      commands_(commands),
      schedule_(control::ReferenceSchedule::Params{settings_.reference.steps, design.ts_s}),
      profile_(profile_params(settings_.reference, design.ts_s)),
      snapshot_every_(std::max<std::uint64_t>(1, static_cast<std::uint64_t>(kSnapshotPeriod / settings_.period))),
      operator_enabled_(settings_.start_enabled),
      plc_enabled_(!(settings_.frames.setpoint && settings_.frames.setpoint->has_command)) {
  // Both fixed frames are encoded once here (their layouts were checked above), not every cycle.
  PDR_DEMAND(can::encode_valve(settings_.safe_spool_percent, settings_.control_word_safe, settings_.frames.valve,
                               safe_frame_) == can::CodecStatus::Ok);
  PDR_DEMAND(can::make_sync(settings_.frames.sync, sync_frame_) == can::CodecStatus::Ok);
  if (settings_.canopen) {
    if (!canopen) throw std::invalid_argument("CANopen needs the master's queues");
    link_.emplace(*settings_.canopen, canopen->tx, canopen->rx);
  }
  if (settings_.speed_from_position) speed_.emplace(*settings_.speed_from_position);
}

void ControlLoop::emit(EventCode code, std::uint32_t a, std::uint32_t b, double x) noexcept {
  if (!telemetry_.events.try_push(EventRecord{cycle_, code, a, b, x})) ++stats_.events_dropped;
}

void ControlLoop::raise(Fault f) noexcept {
  last_seen_ns_[static_cast<std::size_t>(f)] = now_ns_;
  if (faults_.raise(f)) {
    ++stats_.fault_raised[static_cast<std::size_t>(f)];
    emit(EventCode::FaultRaised, static_cast<std::uint32_t>(f));
  }
}

void ControlLoop::clear(Fault f) noexcept {
  if (faults_.clear_if(f, true)) emit(EventCode::FaultCleared, static_cast<std::uint32_t>(f));
}

void ControlLoop::take_tuning() noexcept {
  // take() only when no switch runs: the pointer it returns stays valid until the next take().
  // An experiment's record would not be the axis' response under one controller: the tuning waits.
  if (controller_.transition_active() || safe_ || experiment_.running()) return;
  const TuningRequest* req = tunings_.take();
  if (!req) return;
  const auto serial = static_cast<std::uint32_t>(req->serial);
  const control::U2Path::RequestStatus st = controller_.request_tuning(req->tuning);
  if (st == control::U2Path::RequestStatus::Started) {
    ++stats_.tunings_started;
    emit(EventCode::TuningStarted, serial, req->tuning.compensation ? 1 : 0, req->tuning.tau_s);
  } else {
    ++stats_.tunings_dropped;
    emit(EventCode::TuningDropped, serial, static_cast<std::uint32_t>(st));
  }
}

void ControlLoop::take_commands() noexcept {
  if (!commands_) return;
  for (int i = 0; i < kCommandsPerCycle; ++i) {
    const OperatorCommand* c = commands_->front();
    if (!c) return;
    apply(*c);
    commands_->pop();
  }
}

void ControlLoop::apply(const OperatorCommand& c) noexcept {
  const auto kind = static_cast<std::uint32_t>(c.kind);
  const auto serial = static_cast<std::uint32_t>(c.serial);
  auto refuse = [&](CommandRefusal why) {
    ++stats_.commands_refused;
    emit(EventCode::CommandRefused, kind | static_cast<std::uint32_t>(why) << 8, serial, c.value);
  };
  double x = c.value;
  switch (c.kind) {
    case OperatorCommand::Kind::SetReference: {
      if (const auto why = check_command(c, settings_.reference)) return refuse(*why);
      target_ = c.value;
      target_set_ = true;
      break;
    }
    case OperatorCommand::Kind::Enable: operator_enabled_ = true; break;
    case OperatorCommand::Kind::Disable: operator_enabled_ = false; break;
    case OperatorCommand::Kind::ResetFaults: x = static_cast<double>(reset_faults()); break;
    case OperatorCommand::Kind::NodeBooted:
    case OperatorCommand::Kind::NodeBooting: {
      if (!link_) return refuse(CommandRefusal::NotCanopen);
      // The range on the double first: a cast of NaN or 1e300 to an integer is undefined.
      if (!(c.value >= 0.0 && c.value < static_cast<double>(kCanopenNodes))) return refuse(CommandRefusal::OutOfRange);
      const auto n = static_cast<std::size_t>(c.value);
      link_->mark_booted(static_cast<CanopenNode>(n), c.kind == OperatorCommand::Kind::NodeBooted);
      break;
    }
    case OperatorCommand::Kind::Identify:
      if (const auto why = start_experiment(c)) return refuse(*why);
      break;
    case OperatorCommand::Kind::Abort: {
      if (!experiment_.running()) return refuse(CommandRefusal::NoExperiment);
      const auto before = experiment_.phase();
      note_experiment(experiment_.abort(control::IdentificationExperiment::Outcome::Operator), before);
      break;
    }
  }
  ++stats_.commands_applied;
  emit(EventCode::CommandApplied, kind, serial, x);
}

std::optional<CommandRefusal> ControlLoop::start_experiment(const OperatorCommand& c) noexcept {
  if (experiment_.running()) return CommandRefusal::ExperimentRunning;
  // The previous cycle's state: the experiment starts from an axis under control.
  if (!controlled_ || disabled() || controller_.transition_active())
    return CommandRefusal::NotControlling;
  control::IdentificationExperiment::Params p = c.experiment;
  const control::Limits& lim = controller_.design().limits;
  p.u_min = lim.u_min;
  p.u_max = lim.u_max;
  p.rate_max_per_s = lim.rate_max_per_s;
  if (control::IdentificationExperiment::check(p) != nullptr) return CommandRefusal::BadExperiment;
  experiment_.start(p, static_cast<double>(now_ns_) * 1e-9);
  experiment_serial_ = c.serial;
  emit(EventCode::ExperimentPhase, static_cast<std::uint32_t>(experiment_.phase()), static_cast<std::uint32_t>(c.serial));
  return std::nullopt;
}

void ControlLoop::note_experiment(const control::IdentificationExperiment::Output& out,
                                  control::IdentificationExperiment::Phase before) noexcept {
  using Phase = control::IdentificationExperiment::Phase;
  const Phase now = experiment_.phase();
  if (out.safe) experiment_safe_ = true;
  if (now == before) return;
  const auto serial = static_cast<std::uint32_t>(experiment_serial_);
  if (now == Phase::Finished)
    emit(EventCode::ExperimentEnded, static_cast<std::uint32_t>(experiment_.outcome()), serial, y_);
  else
    emit(EventCode::ExperimentPhase, static_cast<std::uint32_t>(now), serial, experiment_.y0());
}

std::uint32_t ControlLoop::reset_faults() noexcept {
  std::uint32_t cleared = 0;
  auto clear_bit = [&](Fault f) {
    if (faults_.clear_if(f, true)) {
      cleared |= fault_bit(f);
      emit(EventCode::FaultCleared, static_cast<std::uint32_t>(f));
    }
  };
  if (setpoint_fresh()) clear_bit(Fault::SetpointStale);
  clear_bit(Fault::ParamRejected);
  clear_bit(Fault::NodeEmergency);
  // A valve in a CiA 408 fault state gets the rising edge of R; ValveFault clears once it is out.
  // The operator's reset also gives the automatic resets their count back.
  if (link_ && canopen::is_fault(link_->valve_state())) link_->request_fault_reset();
  auto_resets_ = 0;
  for (Fault f : {Fault::EncoderRejected, Fault::SetpointRejected, Fault::TxOverflow, Fault::RxOverflow,
                  Fault::Overrun, Fault::LinkDown, Fault::BusOff}) {
    const bool needs_traffic = f == Fault::LinkDown || f == Fault::BusOff;
    if (needs_traffic && !frame_since_link_fault_) continue;
    // Seen in an earlier cycle, not in this one: its cause is gone for now.
    if (last_seen_ns_[static_cast<std::size_t>(f)] < now_ns_) clear_bit(f);
  }
  return cleared;
}

bool ControlLoop::setpoint_fresh() const noexcept {
  return plc_seen_ && now_ns_ - last_setpoint_ns_ + settings_.period.count() <= settings_.reference.timeout.count();
}

void ControlLoop::on_setpoint_frame(const can_frame& frame) noexcept {
  const can::SetpointReading sp = can::decode_setpoint(frame, *settings_.frames.setpoint);
  can::CodecStatus st = sp.status;
  const ReferenceSettings& r = settings_.reference;
  if (st == can::CodecStatus::Ok && !(sp.value >= r.min && sp.value <= r.max)) st = can::CodecStatus::OutOfRange;
  if (st != can::CodecStatus::Ok) {
    ++stats_.setpoint_rejected;
    ++stats_.setpoint_rejected_by_status[static_cast<std::size_t>(st) % stats_.setpoint_rejected_by_status.size()];
    raise(Fault::SetpointRejected);
    emit(EventCode::SetpointRejected, static_cast<std::uint32_t>(st), frame.can_id);
    return;
  }
  ++stats_.setpoint_frames;
  plc_seen_ = true;
  last_setpoint_ns_ = last_drain_ns_;  // as the encoder's: it arrived after the last drained cycle
  if (faults_.is_raised(Fault::SetpointStale)) {
    // Latched: the PLC's values wait for a reset-faults; a disable is obeyed at once.
    ++stats_.setpoint_ignored;
    if (!sp.enable) plc_enabled_ = false;
    return;
  }
  plc_value_ = sp.value;
  target_ = sp.value;
  target_set_ = true;
  plc_enabled_ = sp.enable;
}

double ControlLoop::reference(bool controlling) noexcept {
  const ReferenceSettings& rs = settings_.reference;
  double target = target_;
  switch (rs.source) {
    case ReferenceSource::Config: target = schedule_.at(now_ns_ / settings_.period.count()); break;
    case ReferenceSource::Can:
    case ReferenceSource::Socket:
      // Before any set-point: hold the speed the axis has when control first starts.
      if (!target_set_ && controlling) {
        target_ = y_;
        target_set_ = true;
      }
      target = target_set_ ? target_ : y_;
      break;
  }
  // What status reports as r*: none yet while a set-point source has given none (r* follows y).
  r_target_ = rs.source == ReferenceSource::Config || target_set_ ? target : std::numeric_limits<double>::quiet_NaN();
  if (!controlling) {
    profile_.reset(y_);  // control resumes from r = y
    return profile_.value();
  }
  return profile_.step(target);
}

void ControlLoop::receive_frames() noexcept {
  const can::CanId encoder_id = settings_.frames.encoder.can_id();
  const canid_t setpoint_id =
      settings_.frames.setpoint ? can::to_canid(settings_.frames.setpoint->value.can_id()) : CAN_ERR_FLAG;
  can_frame frame{};
  can::RxInfo info{};
  drained_ = false;
  for (int i = 0; i < settings_.max_rx_per_cycle; ++i) {
    const can::RxStatus st = bus_.receive(frame, info);
    if (st == can::RxStatus::Empty) {
      drained_ = true;
      break;
    }
    if (info.dropped_before > 0) {
      stats_.kernel_dropped += info.dropped_before;
      raise(Fault::RxOverflow);
      emit(EventCode::KernelDrops, info.dropped_before);
    }
    switch (st) {
      case can::RxStatus::Frame: {
        frame_since_link_fault_ = true;
        const canid_t id = frame.can_id & (CAN_EFF_FLAG | CAN_EFF_MASK);
        if (id == setpoint_id) {
          on_setpoint_frame(frame);
          break;
        }
        if (id != can::to_canid(encoder_id)) {
          if (link_ && link_->on_frame(frame, last_drain_ns_)) break;  // a node's service frame or the valve's status
          ++stats_.foreign_frames;
          break;
        }
        const can::EncoderReading reading = can::decode_encoder(frame, settings_.frames.encoder);
        if (reading.status != can::CodecStatus::Ok) {
          reject_encoder(reading.status);
          emit(EventCode::EncoderRejected, static_cast<std::uint32_t>(reading.status), frame.can_id);
        } else if (speed_) {
          position_ = reading.position_counts;  // differentiated once, after the reads (derive_speed)
          position_arrived_ = true;
        } else {
          ++stats_.encoder_frames;
          y_ = reading.velocity_rad_s;
          fresh_ = true;
        }
        break;
      }
      case can::RxStatus::ErrorFrame: {
        ++stats_.error_frames;
        const std::uint32_t classes = frame.can_id & CAN_ERR_MASK;
        emit(EventCode::ErrorFrame, classes, frame.len > 1 ? frame.data[1] : 0);
        if ((classes & CAN_ERR_BUSOFF) != 0) {
          frame_since_link_fault_ = false;
          raise(Fault::BusOff);
        }
        break;
      }
      case can::RxStatus::Discarded: ++stats_.rx_discarded; break;
      case can::RxStatus::Empty: break;
      case can::RxStatus::LinkDown:
      case can::RxStatus::NoDevice:
      case can::RxStatus::IoError:
        ++stats_.rx_faults;
        frame_since_link_fault_ = false;
        raise(Fault::LinkDown);
        emit(EventCode::RxFault, static_cast<std::uint32_t>(st), static_cast<std::uint32_t>(info.error));
        return;  // nothing more to read this cycle
    }
  }
}

void ControlLoop::reject_encoder(can::CodecStatus why) noexcept {
  ++stats_.encoder_rejected;
  ++stats_.rejected_by_status[static_cast<std::size_t>(why) % stats_.rejected_by_status.size()];
  raise(Fault::EncoderRejected);
}

void ControlLoop::derive_speed() noexcept {
  if (!position_arrived_) return;
  position_arrived_ = false;
  // The position answers the SYNC of the previous cycle: its grid index, so that the cycles an
  // overrun skipped count in the interval.
  const control::SpeedFromPosition::Result r = speed_->step(position_, sync_grid_);
  switch (r.status) {
    case control::SpeedFromPosition::Status::Speed:
      ++stats_.encoder_frames;
      y_ = r.speed_rad_s;
      fresh_ = true;
      break;
    case control::SpeedFromPosition::Status::Started:  // a position, but no interval yet: not a speed
      ++stats_.encoder_frames;
      break;
    case control::SpeedFromPosition::Status::Implausible:
      // Counted with the frames rejected for their range; the event says which range.
      reject_encoder(can::CodecStatus::OutOfRange);
      emit(EventCode::SpeedImplausible, 0, can::to_canid(settings_.frames.encoder.can_id()), r.speed_rad_s);
      break;
  }
}

bool ControlLoop::supervise_nodes() noexcept {
  const CanopenLink::Supervision s = link_->supervise(now_ns_);
  for (std::size_t i = 0; i < kCanopenNodes; ++i) {
    const auto node = static_cast<CanopenNode>(i);
    const auto index = static_cast<std::uint32_t>(i);
    const std::uint32_t id = settings_.canopen->node[i];
    const CanopenLink::NodeState& n = link_->node(node);
    if ((s.lost >> i) & 1U) {
      raise(Fault::NodeLost);
      emit(EventCode::NodeLost, index, id, static_cast<double>(now_ns_ - n.last_heartbeat_ns) * 1e-6);
    }
    if ((s.reset >> i) & 1U) {
      raise(Fault::NodeReset);
      emit(EventCode::NodeReset, index, id);
    }
    // An encoder lost or reset (its position may have been preset by the boot): the difference starts anew.
    if (speed_ && node == CanopenNode::Encoder && (((s.lost | s.reset) >> i) & 1U)) speed_->reset();
    if ((s.emergency >> i) & 1U) {
      raise(Fault::NodeEmergency);
      emit(EventCode::NodeEmergency, index | id << 8,
           static_cast<std::uint32_t>(n.last_emcy.code) | static_cast<std::uint32_t>(n.last_emcy.error_register) << 16);
    }
  }
  if (s.valve_fault_now) {
    raise(Fault::ValveFault);
    emit(EventCode::ValveFault, link_->valve_status_word());
    valve_fault_since_ns_ = now_ns_;
  }
  // The configured automatic reset: after the delay, a limited number of times.
  const CanopenLinkSettings& cs = *settings_.canopen;
  if (cs.auto_fault_reset && canopen::is_fault(link_->valve_state()) && auto_resets_ < cs.fault_reset_max &&
      now_ns_ - valve_fault_since_ns_ >= cs.fault_reset_delay.count()) {
    link_->request_fault_reset();
    ++auto_resets_;
    valve_fault_since_ns_ = now_ns_;  // the next try, if the fault stays, one delay later
    emit(EventCode::ValveFaultReset, static_cast<std::uint32_t>(auto_resets_), static_cast<std::uint32_t>(cs.fault_reset_max));
  }
  // Recovery: the master has booted the nodes again and they are ready; the valve out of its fault.
  if (s.ready) {
    clear(Fault::NodeLost);
    clear(Fault::NodeReset);
  }
  const canopen::ValveState vs = link_->valve_state();
  if (!canopen::is_fault(vs) && vs != canopen::ValveState::Invalid) clear(Fault::ValveFault);
  return s.ready;
}

void ControlLoop::update_diagnostics() noexcept {
  const std::int64_t hold = settings_.diagnostic_hold.count();
  for (Fault f : {Fault::EncoderRejected, Fault::SetpointRejected, Fault::TxOverflow, Fault::RxOverflow,
                  Fault::Overrun, Fault::LinkDown, Fault::BusOff}) {
    if (!faults_.is_raised(f)) continue;
    const bool needs_traffic = f == Fault::LinkDown || f == Fault::BusOff;
    if (needs_traffic && !frame_since_link_fault_) continue;
    if (now_ns_ - last_seen_ns_[static_cast<std::size_t>(f)] >= hold) clear(f);
  }
}

void ControlLoop::send_valve(double spool_percent, std::uint16_t control_word) noexcept {
  can_frame frame{};
  if (can::encode_valve(spool_percent, control_word, settings_.frames.valve, frame) != can::CodecStatus::Ok) {
    // Not expected (the construction checked the limits' commands); if it happens anyway, the valve
    // gets the safe frame encoded at construction and the loop latches its safe state.
    ++stats_.encode_failures;
    raise(Fault::InternalError);
    frame = safe_frame_;
  }
  send_counted(frame, stats_.valve_sent, 0);
}

void ControlLoop::send_counted(const can_frame& frame, std::uint64_t& sent, std::uint32_t which) noexcept {
  const can::TxStatus st = bus_.send(frame);
  if (st == can::TxStatus::Sent) {
    ++sent;
    return;
  }
  ++stats_.tx_faults;
  switch (st) {
    case can::TxStatus::QueueFull: raise(Fault::TxOverflow); break;
    // The bus refused a frame our own codec built: a defect, so the valve goes to its safe state.
    case can::TxStatus::InvalidFrame: raise(Fault::InternalError); break;
    default:  // LinkDown, NoDevice, IoError: the link; cleared once frames flow again
      raise(Fault::LinkDown);
      frame_since_link_fault_ = false;
      break;
  }
  emit(EventCode::TxFault, static_cast<std::uint32_t>(st), which);
}

bool ControlLoop::send_safe_command() noexcept {
  const std::uint64_t before = stats_.valve_sent;
  send_counted(safe_frame_, stats_.valve_sent, 0);
  return stats_.valve_sent != before;
}

void ControlLoop::run_cycle(std::chrono::nanoseconds t, std::chrono::nanoseconds wake_latency) noexcept {
  now_ns_ = t.count();
  fresh_ = false;
  bus_.begin_cycle();
  if (bus_.stats().reopens != reopens_seen_) {
    reopens_seen_ = bus_.stats().reopens;
    emit(EventCode::BusReopened, static_cast<std::uint32_t>(reopens_seen_));
  }

  // 1. A published tuning, when no switch is running; the operator's commands.
  take_tuning();
  take_commands();

  // 2. Frames.
  receive_frames();
  if (speed_) derive_speed();

  // 3. Staleness and recovery.
  const std::int64_t timeout = settings_.encoder_timeout.count();
  if (fresh_) {
    last_fresh_ns_ = last_drain_ns_;  // it arrived after the last cycle that emptied the socket
    ++fresh_run_;
  } else {
    fresh_run_ = 0;
  }
  if (drained_) last_drain_ns_ = now_ns_;
  // Stale in the last cycle before the silence since that arrival could exceed the timeout: the
  // next cycle would be too late.
  if (!faults_.is_raised(Fault::EncoderStale) && now_ns_ - last_fresh_ns_ + settings_.period.count() > timeout) {
    ++stats_.stale_events;
    raise(Fault::EncoderStale);
  }
  if (fresh_run_ >= settings_.recovery_cycles) {
    if (faults_.is_raised(Fault::EncoderStale)) {
      ++stats_.recoveries;
      clear(Fault::EncoderStale);
    }
    if (!online_) {
      online_ = true;
      emit(EventCode::EncoderOnline, 0, 0, y_);
    }
  }
  // The PLC's set-point: stale in the last cycle before its silence could exceed the timeout.
  // Before its first valid frame the PLC has not fallen silent: r* holds the axis' speed, unlatched.
  if (settings_.reference.source == ReferenceSource::Can && plc_seen_ && !faults_.is_raised(Fault::SetpointStale) &&
      now_ns_ - last_setpoint_ns_ + settings_.period.count() > settings_.reference.timeout.count()) {
    ++stats_.setpoint_stale_events;
    raise(Fault::SetpointStale);
    if (settings_.reference.on_timeout == StaleAction::Ramp) {
      target_ = settings_.reference.timeout_value;
      target_set_ = true;
    }
  }
  update_diagnostics();
  nodes_ready_ = !link_ || supervise_nodes();
  safe_ = !online_ || !nodes_ready_ || faults_.is_raised(Fault::EncoderStale) ||
          faults_.is_raised(Fault::InternalError) || faults_.is_raised(Fault::NodeLost) ||
          faults_.is_raised(Fault::NodeReset) || faults_.is_raised(Fault::ValveFault);
  static_assert(puts_valve_in_safe_state(Fault::EncoderStale) && puts_valve_in_safe_state(Fault::InternalError) &&
                puts_valve_in_safe_state(Fault::NodeLost) && puts_valve_in_safe_state(Fault::NodeReset) &&
                puts_valve_in_safe_state(Fault::ValveFault));
  const bool disabled_now = disabled();

  // 4-5. Reference, control and output. A CiA 408 valve is walked up to ACTIVE first (the safe
  // spool set-point goes with each step); the controller starts when the valve follows.
  const bool want = !safe_ && !disabled_now;
  bool follow = want;
  std::uint16_t cw_enable = settings_.control_word_enable;
  std::uint16_t cw_safe = settings_.control_word_safe;
  if (link_ && settings_.canopen->valve_cia408) {
    const canopen::ValveEnabler::Output out = link_->valve_output(want);
    cw_enable = cw_safe = out.control_word;
    follow = want && out.following;
    if (follow && !valve_following_) emit(EventCode::CanopenReady, link_->valve_status_word());
    valve_following_ = follow;
  }
  const double fs = settings_.valve_full_scale_units;
  // The experiment: the safe state or a disable ends it; it drives u from its lead on.
  using ExpOutcome = control::IdentificationExperiment::Outcome;
  if (experiment_.running() && !follow) {
    const auto before = experiment_.phase();
    note_experiment(experiment_.abort(disabled_now && !safe_ ? ExpOutcome::Disabled : ExpOutcome::Fault), before);
  }
  double exp_u = 0.0;
  bool exp_drives = false;
  if (follow && experiment_.drives()) {
    const auto before = experiment_.phase();
    const control::IdentificationExperiment::Output out =
        experiment_.step(static_cast<double>(now_ns_) * 1e-9, y_, std::numeric_limits<double>::quiet_NaN());
    note_experiment(out, before);
    exp_drives = out.drives;
    exp_u = out.u;
  }
  const bool abort_safe = experiment_safe_;
  experiment_safe_ = false;
  const bool controls = follow && !exp_drives && !abort_safe;
  const double r = reference(controls);
  std::uint32_t flags = fresh_ ? kCycleFresh : 0;
  double u = 0.0;
  if (exp_drives) {
    u = exp_u;
    controller_.hold(u);
    send_valve(spool_of(u, fs), cw_enable);
    flags |= kCycleExperiment;
  } else if (abort_safe && follow) {
    // An experiment's abort (the operator's, its excursion guard): the safe command for this cycle.
    u = settings_.safe_spool_percent / 100.0 * fs;
    controller_.hold(u);
    if (cw_safe == settings_.control_word_safe) send_counted(safe_frame_, stats_.valve_sent, 0);
    else send_valve(settings_.safe_spool_percent, cw_safe);
    ++stats_.safe_cycles;
    flags |= kCycleSafe;
  } else if (!follow) {
    u = settings_.safe_spool_percent / 100.0 * fs;
    controller_.hold(u);
    if (cw_safe == settings_.control_word_safe) send_counted(safe_frame_, stats_.valve_sent, 0);
    else send_valve(settings_.safe_spool_percent, cw_safe);
    if (safe_ || !disabled_now) {
      ++stats_.safe_cycles;
      flags |= kCycleSafe;
    } else {
      ++stats_.disabled_cycles;
    }
    if (disabled_now) flags |= kCycleDisabled;
  } else {
    const control::Controller::Signals& s = controller_.step(r, y_);
    u = s.u;
    send_valve(spool_of(u, fs), cw_enable);
    flags |= kCycleControlled | (s.saturated ? kCycleSaturated : 0);
    if (experiment_.running()) {  // settling: it watches the controlled loop
      const auto before = experiment_.phase();
      note_experiment(experiment_.step(static_cast<double>(now_ns_) * 1e-9, y_, u), before);
    }
  }
  if (controller_.transition_active()) flags |= kCycleSwitching;
  controlled_ = (flags & kCycleControlled) != 0;
  send_counted(sync_frame_, stats_.sync_sent, 1);
  sync_grid_ = static_cast<std::uint64_t>(now_ns_ / settings_.period.count());
  if (link_) link_->transmit(bus_, now_ns_);  // pdrd's heartbeat, then the master's frames

  // 6. Telemetry.
  const control::Controller::Signals& s = controller_.signals();
  const control::Controller::Tuning& tn = controller_.tuning();
  CycleRecord rec;
  rec.cycle = cycle_;
  rec.t_s = static_cast<double>(now_ns_) * 1e-9;
  rec.r = r;
  rec.y = y_;
  rec.u = u;
  rec.spool_percent = spool_of(u, fs);
  rec.e = s.e;
  rec.y_3 = s.y_3;
  rec.u_2 = s.u_2;
  rec.tau_s = tn.compensation ? tn.tau_s : 0.0;
  rec.faults = faults_.bits();
  rec.flags = flags;
  rec.wake_latency_ns = static_cast<std::int32_t>(std::min<std::int64_t>(wake_latency.count(), INT32_MAX));
  rec.exec_ns = last_exec_ns_;
  if (!telemetry_.cycles.try_push(rec)) ++stats_.records_dropped;
  stats_.wake_latency.record(wake_latency);
  ++stats_.cycles;
  ++cycle_;
  if (cycle_ % snapshot_every_ == 0) push_snapshot();
  heartbeat_.store(cycle_, std::memory_order_release);
}

// The snapshot's per-node arrays are indexed by CanopenNode (telemetry.hpp cannot name it).
static_assert(std::tuple_size_v<decltype(LoopSnapshot::node_drops)> == kCanopenNodes &&
              std::tuple_size_v<decltype(LoopSnapshot::heartbeat_age_s)> == kCanopenNodes);

void ControlLoop::push_snapshot() noexcept {
  LoopSnapshot snap;
  snap.cycle = cycle_;
  snap.t_s = static_cast<double>(now_ns_) * 1e-9;
  snap.counters = stats_;
  snap.target = r_target_;
  snap.operator_enabled = operator_enabled_;
  snap.plc_enabled = plc_enabled_;
  snap.plc_seen = plc_seen_;
  snap.experiment.serial = experiment_serial_;
  snap.experiment.kind = static_cast<std::uint8_t>(experiment_.params().kind);
  snap.experiment.phase = static_cast<std::uint8_t>(experiment_.phase());
  snap.experiment.outcome = static_cast<std::uint8_t>(experiment_.outcome());
  snap.experiment.elapsed_s = experiment_.elapsed_s();
  snap.experiment.remaining_s = experiment_.remaining_s();
  snap.experiment.u0 = experiment_.u0();
  snap.experiment.y0 = experiment_.y0();
  snap.experiment.switches = experiment_.switches();
  if (link_) {
    snap.canopen = true;
    snap.valve_status_word = link_->valve_status_word();
    snap.valve_actual_spool_percent = link_->valve_actual_spool_percent();
    snap.valve_status_frames = link_->stats().valve_status_frames;
    for (std::size_t i = 0; i < kCanopenNodes; ++i) {
      const CanopenLink::NodeState& n = link_->node(static_cast<CanopenNode>(i));
      snap.heartbeat_age_s[i] = n.heard ? static_cast<double>(now_ns_ - n.last_heartbeat_ns) * 1e-9 : -1.0;
      snap.node_drops[i] = link_->drops(static_cast<CanopenNode>(i));
    }
  }
  // The supervisor keeps the newest; one that finds the ring full is simply not needed.
  (void)telemetry_.snapshots.try_push(snap);
}

void ControlLoop::run(const std::atomic<bool>& stop, std::uint64_t max_cycles) noexcept {
  constexpr int kSafeRetries = 100;
  try {
    CycleClock clock(settings_.period);
    clock.start();
    const auto start = clock.start_time();
    emit(EventCode::LoopStarted, static_cast<std::uint32_t>(settings_.period.count() / 1000));
    PageFaults steady_start{};
    bool steady = false;
    while (!stop.load(std::memory_order_acquire) && (max_cycles == 0 || stats_.cycles < max_cycles)) {
      const CycleWake wake = clock.wait_next();
      if (wake.skipped > 0) {
        stats_.skipped += wake.skipped;
        ++stats_.overruns;
        raise(Fault::Overrun);
        emit(EventCode::Overrun, static_cast<std::uint32_t>(wake.skipped));
      }
      const auto woke = wake.deadline + wake.latency;
      run_cycle(wake.deadline - start, wake.latency);
      const auto exec = MonotonicClock::now() - woke;
      stats_.exec_time.record(exec);
      last_exec_ns_ = static_cast<std::int32_t>(std::min<std::int64_t>(exec.count(), INT32_MAX));
      if (exec > settings_.period) {
        ++stats_.exec_over_period;
        emit(EventCode::ExecOverBudget, static_cast<std::uint32_t>(exec.count() / 1000));
      }
      if (!steady && wake.deadline - start >= settings_.steady_after) {
        steady = true;
        steady_start = thread_page_faults();
      }
    }
    if (steady) {
      const PageFaults end = thread_page_faults();
      stats_.steady_minor_faults = end.minor - steady_start.minor;
      stats_.steady_major_faults = end.major - steady_start.major;
    }
    // The safe command, retried on the grid while the bus refuses it (a full queue, a link down),
    // for at most kSafeRetries cycles.
    stats_.safe_sent_at_stop = send_safe_command();
    for (int i = 0; i < kSafeRetries && !stats_.safe_sent_at_stop; ++i) {
      (void)clock.wait_next();
      bus_.begin_cycle();
      stats_.safe_sent_at_stop = send_safe_command();
    }
    emit(EventCode::LoopStopped, static_cast<std::uint32_t>(stats_.cycles), stats_.safe_sent_at_stop ? 1 : 0);
  } catch (...) {
    raise(Fault::InternalError);
    safe_ = true;
    stats_.safe_sent_at_stop = send_safe_command();
  }
}

}  // namespace pdr::runtime

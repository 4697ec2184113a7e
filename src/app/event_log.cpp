#include "app/event_log.hpp"

#include <linux/can.h>
#include <spdlog/spdlog.h>

#include <cstring>

#include "can/bus.hpp"
#include "can/signal_codec.hpp"
#include "canopen/cia408.hpp"
#include "canopen/emcy.hpp"
#include "control/u2_path.hpp"
#include "runtime/control_loop.hpp"
#include "runtime/fault_latch.hpp"

namespace pdr::app {

namespace {

const char* rx_name(std::uint32_t v) { return can::to_string(static_cast<can::RxStatus>(v)); }
const char* tx_name(std::uint32_t v) { return can::to_string(static_cast<can::TxStatus>(v)); }

const char* dropped_because(std::uint32_t status) {
  switch (static_cast<control::U2Path::RequestStatus>(status)) {
    case control::U2Path::RequestStatus::Started: return "started";
    case control::U2Path::RequestStatus::SwitchRunning: return "a switch was still running";
    case control::U2Path::RequestStatus::NoPeriodicPath: return "this controller kind has no periodic (U2) path";
  }
  return "unknown reason";
}

}  // namespace

std::string fault_list(std::uint32_t bits) {
  if (bits == 0) return "none";
  std::string s;
  for (std::size_t i = 0; i < runtime::kFaultCount; ++i) {
    const auto f = static_cast<runtime::Fault>(i);
    if ((bits & runtime::fault_bit(f)) == 0) continue;
    if (!s.empty()) s += ',';
    s += runtime::to_string(f);
  }
  return s;
}

void log_event(const runtime::EventRecord& e, double ts_s) {
  using runtime::EventCode;
  const double t = static_cast<double>(e.cycle) * ts_s;
  switch (e.code) {
    case EventCode::LoopStarted: spdlog::info("[t={:.3f}s] RT loop started, period {} us", t, e.a); break;
    case EventCode::EncoderOnline: spdlog::info("[t={:.3f}s] encoder online (y = {:.4f} rad/s): control starts", t, e.x); break;
    case EventCode::FaultRaised: {
      const auto f = static_cast<runtime::Fault>(e.a);
      if (runtime::puts_valve_in_safe_state(f))
        spdlog::error("[t={:.3f}s] fault {}: valve in its safe state", t, runtime::to_string(f));
      else
        spdlog::warn("[t={:.3f}s] fault {}", t, runtime::to_string(f));
      break;
    }
    case EventCode::FaultCleared: spdlog::info("[t={:.3f}s] fault {} cleared", t, runtime::to_string(static_cast<runtime::Fault>(e.a))); break;
    case EventCode::EncoderRejected:
      spdlog::warn("[t={:.3f}s] encoder frame id 0x{:X} rejected: {}", t, e.b & CAN_EFF_MASK,
                   can::to_string(static_cast<can::CodecStatus>(e.a)));
      break;
    case EventCode::RxFault: spdlog::warn("[t={:.3f}s] receive fault {} ({})", t, rx_name(e.a), std::strerror(static_cast<int>(e.b))); break;
    case EventCode::TxFault: spdlog::warn("[t={:.3f}s] send fault {} on the {} frame", t, tx_name(e.a), e.b ? "SYNC" : "valve"); break;
    case EventCode::ErrorFrame: spdlog::warn("[t={:.3f}s] CAN error frame, classes 0x{:X}, controller 0x{:02X}", t, e.a, e.b); break;
    case EventCode::KernelDrops: spdlog::warn("[t={:.3f}s] kernel dropped {} received frames", t, e.a); break;
    case EventCode::Overrun: spdlog::warn("[t={:.3f}s] overrun: {} cycles skipped", t, e.a); break;
    case EventCode::TuningStarted:
      spdlog::info("[t={:.3f}s] bumpless switch to tuning #{} started: compensation {}, tau = {:.4f} s", t, e.a,
                   e.b ? "on" : "off", e.x);
      break;
    case EventCode::TuningDropped:
      spdlog::warn("[t={:.3f}s] tuning #{} dropped: {}", t, e.a, dropped_because(e.b));
      break;
    case EventCode::BusReopened: spdlog::info("[t={:.3f}s] bus socket reopened ({} so far)", t, e.a); break;
    case EventCode::ExecOverBudget: spdlog::warn("[t={:.3f}s] cycle work took {} us, more than the period", t, e.a); break;
    case EventCode::SetpointRejected:
      spdlog::warn("[t={:.3f}s] set-point frame id 0x{:X} rejected: {}", t, e.b & CAN_EFF_MASK,
                   can::to_string(static_cast<can::CodecStatus>(e.a)));
      break;
    case EventCode::CommandApplied: {
      const auto kind = static_cast<runtime::OperatorCommand::Kind>(e.a);
      if (kind == runtime::OperatorCommand::Kind::NodeBooted || kind == runtime::OperatorCommand::Kind::NodeBooting)
        spdlog::debug("[t={:.3f}s] the RT loop took the CANopen {} as {}", t,
                      runtime::to_string(static_cast<runtime::CanopenNode>(static_cast<int>(e.x))),
                      kind == runtime::OperatorCommand::Kind::NodeBooted ? "booted" : "booting");
      else if (kind == runtime::OperatorCommand::Kind::SetReference)
        spdlog::info("[t={:.3f}s] command #{} {} {:.6g} applied", t, e.b, runtime::to_string(kind), e.x);
      else if (kind == runtime::OperatorCommand::Kind::ResetFaults)
        spdlog::info("[t={:.3f}s] command #{} reset-faults applied: cleared {}", t, e.b,
                     fault_list(static_cast<std::uint32_t>(e.x)));
      else
        spdlog::info("[t={:.3f}s] command #{} {} applied", t, e.b, runtime::to_string(kind));
      break;
    }
    case EventCode::CommandRefused:
      spdlog::warn("[t={:.3f}s] command #{} {} {:.6g} refused: {}", t, e.b,
                   runtime::to_string(static_cast<runtime::OperatorCommand::Kind>(e.a & 0xFF)), e.x,
                   runtime::to_string(static_cast<runtime::CommandRefusal>(e.a >> 8)));
      break;
    case EventCode::LoopStopped:
      if (e.b) spdlog::info("[t={:.3f}s] RT loop stopped after {} cycles; safe command sent", t, e.a);
      else spdlog::error("[t={:.3f}s] RT loop stopped after {} cycles; the bus refused the safe command: the valve's own timeout must act", t, e.a);
      break;
    case EventCode::NodeLost:
      spdlog::error("[t={:.3f}s] CANopen {} (node {}) lost: no heartbeat for {:.1f} ms; valve safe until it is booted again",
                    t, runtime::to_string(static_cast<runtime::CanopenNode>(e.a)), e.b, e.x);
      break;
    case EventCode::NodeReset:
      spdlog::error("[t={:.3f}s] CANopen {} (node {}) sent a boot-up: it reset and lost its configuration; valve "
                    "safe until it is booted again",
                    t, runtime::to_string(static_cast<runtime::CanopenNode>(e.a)), e.b);
      break;
    case EventCode::NodeEmergency: {
      char reg[96];
      const auto code = static_cast<std::uint16_t>(e.b & 0xFFFF);
      spdlog::error("[t={:.3f}s] CANopen EMCY from the {} (node {}): 0x{:04X} {}, error register 0x{:02X} ({})", t,
                    runtime::to_string(static_cast<runtime::CanopenNode>(e.a & 0xFF)), e.a >> 8, code,
                    canopen::eec_text(code), (e.b >> 16) & 0xFF,
                    canopen::error_register_text(static_cast<std::uint8_t>((e.b >> 16) & 0xFF), reg, sizeof reg));
      break;
    }
    case EventCode::ValveFault:
      spdlog::error("[t={:.3f}s] the valve reports {} (status word 0x{:04X}); valve safe; reset-faults sends the reset",
                    t, canopen::to_string(canopen::valve_state(static_cast<std::uint16_t>(e.a))), e.a);
      break;
    case EventCode::ValveFaultReset:
      spdlog::warn("[t={:.3f}s] the valve's fault reset sent automatically (attempt {} of {})", t, e.a, e.b);
      break;
    case EventCode::SpeedImplausible:
      spdlog::warn("[t={:.3f}s] encoder frame id 0x{:X} rejected: the speed from its position, {:.4g} rad/s, is beyond "
                   "max_speed_rad_s (a corrupt position, a preset of 0x6003, or a total_range other than the encoder's)",
                   t, e.b & CAN_EFF_MASK, e.x);
      break;
    case EventCode::CanopenReady:
      spdlog::info("[t={:.3f}s] CANopen nodes ready, the valve active (status word 0x{:04X}): control starts", t, e.a);
      break;
    case EventCode::ExperimentPhase: {
      using Phase = control::IdentificationExperiment::Phase;
      const auto ph = static_cast<Phase>(e.a);
      if (ph == Phase::Settling)
        spdlog::info("[t={:.3f}s] identification #{}: settling (waiting for a steady operating point)", t, e.b);
      else
        spdlog::info("[t={:.3f}s] identification #{}: {} (y0 = {:.6g})", t, e.b, control::to_string(ph), e.x);
      break;
    }
    case EventCode::ExperimentEnded: {
      using Outcome = control::IdentificationExperiment::Outcome;
      const auto o = static_cast<Outcome>(e.a);
      if (o == Outcome::Completed)
        spdlog::info("[t={:.3f}s] identification #{}: completed (y = {:.6g}); control resumes", t, e.b, e.x);
      else
        spdlog::warn("[t={:.3f}s] identification #{} ended: {} (y = {:.6g}); control resumes", t, e.b, control::to_string(o), e.x);
      break;
    }
  }
}

}  // namespace pdr::app

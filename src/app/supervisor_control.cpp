/// @file
/// The supervisor's control-socket duty: opening the socket and answering its commands
/// (docs/control_socket.md). The transport — framing, limits, timeouts, subscriptions — is
/// ControlServer's; what each command means is here.
#include <grp.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <system_error>

#include "app/event_log.hpp"
#include "app/supervisor.hpp"
#include "can/bus_settings.hpp"
#include "can/signal_codec.hpp"
#include "canopen/cia408.hpp"
#include "common/format.hpp"
#include "runtime/fault_latch.hpp"

namespace pdr::app {

namespace {

using nlohmann::json;

json error_reply(const char* code, const std::string& message) {
  return json{{"ok", false}, {"error", {{"code", code}, {"message", message}}}};
}

json percentiles(const LiveStats::Percentiles& p) {
  return json{{"samples", p.samples}, {"p50_us", p.p50_us}, {"p99_us", p.p99_us}, {"p999_us", p.p999_us},
              {"max_us", p.max_us}};
}

/// NaN and ±inf are not JSON: null.
json number_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

/// The socket's group: a name from the config, looked up at start (an unknown group is a start-up error).
gid_t group_id(const std::string& name) {
  std::vector<char> buf(16384);
  group g{};
  group* found = nullptr;
  const int err = ::getgrnam_r(name.c_str(), &g, buf.data(), buf.size(), &found);
  if (err != 0) throw std::system_error(err, std::generic_category(), "control.group: looking up '" + name + "'");
  if (found == nullptr) throw std::invalid_argument("control.group: no group '" + name + "' on this machine");
  return g.gr_gid;
}

}  // namespace

void Supervisor::open_control_socket() {
  const config::ControlSettings& cs = config_.control;
  std::string path = cs.socket;
  if (path.empty()) {
    // Not configured: the unit's RuntimeDirectory= (systemd exports it; the first entry when there
    // are several). Started by hand without control.socket: no socket, so that a test or a second
    // pdrd never takes the service's.
    const char* rd = std::getenv("RUNTIME_DIRECTORY");
    if (rd == nullptr || *rd == '\0') {
      spdlog::info("control socket off: not under the unit (no $RUNTIME_DIRECTORY) and control.socket not set");
      return;
    }
    std::string dir = rd;
    path = dir.substr(0, dir.find(':')) + "/" + config::ControlSettings::kSocketName;
  }
  ControlServer::Params p;
  p.path = path;
  p.mode = static_cast<mode_t>(cs.mode);
  if (!cs.group.empty()) p.group = group_id(cs.group);
  p.max_clients = cs.max_clients;
  p.max_request_bytes = cs.max_request_bytes;
  p.max_output_bytes = cs.max_output_bytes;
  p.request_timeout = std::chrono::milliseconds(std::llround(cs.request_timeout_s * 1e3));
  p.idle_timeout = std::chrono::milliseconds(std::llround(cs.idle_timeout_s * 1e3));
  p.max_subscribe_hz = config_.rate_hz;
  control_ = std::make_unique<ControlServer>(p, [this](const ControlRequest& req) { return handle(req); });
  spdlog::info("control socket {} (mode {:04o}{}{})", path, cs.mode, cs.group.empty() ? "" : ", group ", cs.group);
}

json Supervisor::handle(const ControlRequest& req) {
  using Kind = runtime::OperatorCommand::Kind;
  const std::string& cmd = req.cmd;
  if (cmd == "status") return status_json(Clock::now());
  if (cmd == "set-reference") {
    const auto it = req.msg.find("value");
    if (it == req.msg.end() || !it->is_number())
      return error_reply("bad_argument", "set-reference needs a number \"value\" (plant-output units, rad/s)");
    return queue_command(req, Kind::SetReference, it->get<double>());
  }
  if (cmd == "enable") return queue_command(req, Kind::Enable, 0.0);
  if (cmd == "disable") return queue_command(req, Kind::Disable, 0.0);
  if (cmd == "reset-faults") return queue_command(req, Kind::ResetFaults, 0.0);
  if (cmd == "retuner") return retuner_command(req);
  if (cmd == "identify") return identify_command(req);
  if (cmd == "abort") return queue_command(req, Kind::Abort, 0.0);
  if (cmd == "identification") return identifier_.result_json();
  if (cmd == "reload") {
    spdlog::info("control: reload from pid {} uid {} (client {})", req.peer.pid, req.peer.uid, req.client);
    const ReloadOutcome r = reload();
    if (!r.ok) return error_reply("refused", r.message);
    return json{{"message", r.message}};
  }
  return error_reply("unknown_command", "no command '" + cmd +
                                            "' (status, set-reference, enable, disable, reset-faults, retuner, "
                                            "identify, abort, identification, reload, subscribe, unsubscribe)");
}

json Supervisor::queue_command(const ControlRequest& req, runtime::OperatorCommand::Kind kind, double value) {
  runtime::OperatorCommand c;
  c.kind = kind;
  c.value = value;
  const std::string what = kind == runtime::OperatorCommand::Kind::SetReference
                               ? std::string(runtime::to_string(kind)) + " " + format_number(value)
                               : std::string(runtime::to_string(kind));
  return queue(req, c, what);
}

json Supervisor::queue(const ControlRequest& req, runtime::OperatorCommand c, const std::string& what) {
  c.serial = next_command_serial_;
  if (const auto why = runtime::check_command(c, config_.loop.reference)) {
    spdlog::warn("control: {} from pid {} uid {} refused: {}", what, req.peer.pid, req.peer.uid, runtime::to_string(*why));
    const char* code = *why == runtime::CommandRefusal::WrongSource ? "wrong_source"
                       : *why == runtime::CommandRefusal::BadExperiment ? "bad_argument"
                                                                        : "out_of_range";
    std::string message = runtime::to_string(*why);
    if (*why == runtime::CommandRefusal::WrongSource)
      message += " (reference.source is " + std::string(runtime::to_string(config_.loop.reference.source)) + ")";
    else if (*why == runtime::CommandRefusal::OutOfRange)
      message += ": [" + format_number(config_.loop.reference.min) + ", " + format_number(config_.loop.reference.max) + "]";
    return error_reply(code, message);
  }
  if (io_.commands == nullptr || !io_.commands->try_push(c)) {
    spdlog::warn("control: {} from pid {} uid {} not queued: {}", what, req.peer.pid, req.peer.uid,
                 io_.commands ? "the command queue is full" : "this loop takes no commands");
    return error_reply("busy", io_.commands ? "the RT loop's command queue is full; try again" : "no command queue");
  }
  ++next_command_serial_;
  spdlog::info("control: {} from pid {} uid {} (client {}): queued as #{}", what, req.peer.pid, req.peer.uid, req.client,
               c.serial);
  return json{{"serial", c.serial}, {"queued", true}};
}

json Supervisor::identify_command(const ControlRequest& req) {
  using Exp = control::IdentificationExperiment;
  const json& m = req.msg;
  const auto kind_it = m.find("kind");
  const std::string kind = kind_it != m.end() && kind_it->is_string() ? kind_it->get<std::string>() : "";
  if (kind != "step" && kind != "relay") return error_reply("bad_argument", "identify needs \"kind\": step or relay");
  Identifier::Request r;
  Exp::Params& e = r.experiment;
  e.kind = kind == "step" ? Exp::Kind::Step : Exp::Kind::Relay;
  // The members a kind takes; anything else is named and refused.
  std::vector<std::pair<const char*, double*>> numbers = {
      {"duration_s", &e.duration_s},           {"lead_s", &e.lead_s},     {"steady_window_s", &e.steady_window_s},
      {"steady_band", &e.steady_band},         {"settle_timeout_s", &e.settle_timeout_s},
      {"max_excursion", &e.max_excursion}};
  std::vector<const char*> required = {"max_excursion"};
  if (e.kind == Exp::Kind::Step) {
    numbers.insert(numbers.end(), {{"step_u", &e.step_u}, {"pulse_s", &e.pulse_s}});
    required.push_back("step_u");
  } else {
    numbers.insert(numbers.end(), {{"d_high", &e.d_high}, {"d_low", &e.d_low}, {"hysteresis", &e.hysteresis}});
    required.insert(required.end(), {"d_high", "d_low", "hysteresis"});
  }
  for (const auto& [key, value] : m.items()) {
    if (key == "cmd" || key == "id" || key == "kind") continue;
    if (key == "model") {
      const std::string s = value.is_string() ? value.get<std::string>() : "";
      if (s == "fopdt") r.structure = analysis::ModelStructure::Fopdt;
      else if (s == "ipdt") r.structure = analysis::ModelStructure::Ipdt;
      else return error_reply("bad_argument", "identify: \"model\" must be fopdt or ipdt");
      continue;
    }
    bool known = false;
    for (const auto& [name, target] : numbers) {
      if (key != name) continue;
      if (!value.is_number()) return error_reply("bad_argument", "identify: \"" + key + "\" must be a number");
      *target = value.get<double>();
      known = true;
    }
    if (!known) return error_reply("bad_argument", "identify " + kind + ": no argument \"" + key + "\"");
  }
  for (const char* key : required)
    if (!m.contains(key))
      return error_reply("bad_argument", "identify " + kind + " needs \"" + key + "\" (no default is safe for every axis)");
  // The controller's limits, as the loop will set them, so that check() judges what will run.
  e.u_min = config_.controller.limits.u_min;
  e.u_max = config_.controller.limits.u_max;
  e.rate_max_per_s = config_.controller.limits.rate_max_per_s;
  if (const auto why = identifier_.check(r)) {
    spdlog::warn("control: identify {} from pid {} uid {} refused: {}", kind, req.peer.pid, req.peer.uid, *why);
    const bool busy = identifier_.state() == Identifier::State::Queued ||
                      identifier_.state() == Identifier::State::Running ||
                      identifier_.state() == Identifier::State::Fitting;
    return error_reply(busy ? "experiment_running" : "bad_argument", *why);
  }
  runtime::OperatorCommand c;
  c.kind = runtime::OperatorCommand::Kind::Identify;
  c.experiment = e;
  json reply = queue(req, c, "identify " + kind);
  if (reply.contains("serial")) {
    r.serial = reply["serial"].get<std::uint64_t>();
    identifier_.begin(r);
  }
  return reply;
}

json Supervisor::retuner_command(const ControlRequest& req) {
  const auto it = req.msg.find("action");
  const std::string action = it != req.msg.end() && it->is_string() ? it->get<std::string>() : "";
  if (action != "freeze" && action != "thaw" && action != "analyze-now" && action != "status")
    return error_reply("bad_argument", "retuner needs \"action\": freeze, thaw, analyze-now or status");
  if (!retuner_) return error_reply("no_retuner", "no retuner runs here (it needs a U2 path and controller.tau_s: auto)");
  if (action != "status")
    spdlog::info("control: retuner {} from pid {} uid {} (client {})", action, req.peer.pid, req.peer.uid, req.client);
  if (action == "freeze") retuner_->set_frozen(true);
  if (action == "thaw") retuner_->set_frozen(false);
  if (action == "analyze-now") retuner_->analyze_now();
  json st = status_json(Clock::now());
  return json{{"retuner", st["retuner"]}};
}

json Supervisor::status_json(Clock::time_point now) const {
  const runtime::CycleRecord& r = live_.last();
  const runtime::LoopSnapshot& snap = live_.snapshot();
  const runtime::LoopCounters& n = snap.counters;
  json faults = json::array();
  for (std::size_t i = 0; i < runtime::kFaultCount; ++i) {
    const auto f = static_cast<runtime::Fault>(i);
    const LiveStats::FaultEntry e = live_.fault(f);
    const bool latched = (r.faults & runtime::fault_bit(f)) != 0;
    if (!latched && e.raised == 0) continue;
    faults.push_back(json{{"name", std::string(runtime::to_string(f))},
                          {"latched", latched},
                          {"safe_state", runtime::puts_valve_in_safe_state(f)},
                          {"raised", e.raised},
                          {"last_raised_s", e.last_raised_s >= 0.0 ? json(e.last_raised_s) : json(nullptr)}});
  }
  const runtime::ReferenceSettings& rs = config_.loop.reference;
  json reference{{"source", runtime::to_string(rs.source)},
                 {"target", live_.have_snapshot() ? number_or_null(snap.target) : json(nullptr)},
                 {"rate_limit_per_s", number_or_null(rs.rate_limit_per_s)},
                 {"accel_limit_per_s2", number_or_null(rs.accel_limit_per_s2)},
                 {"min", rs.min},
                 {"max", rs.max},
                 {"operator_enabled", snap.operator_enabled},
                 {"plc_enabled", snap.plc_enabled}};
  if (rs.source == runtime::ReferenceSource::Can) reference["plc_seen"] = snap.plc_seen;
  json retuner = nullptr;
  if (retuner_) {
    const analysis::Estimate& active = retuner_->active_estimate();
    const analysis::Estimate& last = retuner_->last_estimate();
    retuner = json{{"state", retuner_->frozen() ? "frozen" : (retuner_->active().compensation ? "engaged" : "off")},
                   {"f0_hz", active.f0_hz > 0.0 ? json(active.f0_hz) : json(nullptr)},
                   {"tau_s", retuner_->active().compensation ? json(retuner_->active().tau_s) : json(nullptr)},
                   {"retunes", retuner_->retunes()},
                   {"last_estimate", {{"f0_hz", last.f0_hz}, {"f0_sd_hz", last.f0_sd_hz}, {"tau_s", last.tau_s}}}};
    if (last_decision_) {
      const analysis::RetuneEvent& d = *last_decision_;
      retuner["last_decision"] = json{{"t_s", d.t_s},        {"action", std::string(analysis::to_string(d.action))},
                                      {"f0_hz", d.f0_hz},    {"tau_s", d.tau_s},
                                      {"confidence", d.confidence}, {"detail", d.detail}};
    }
  }
  json counters{{"cycles", n.cycles},
                {"overruns", n.overruns},
                {"skipped", n.skipped},
                {"exec_over_period", n.exec_over_period},
                {"safe_cycles", n.safe_cycles},
                {"disabled_cycles", n.disabled_cycles},
                {"encoder_frames", n.encoder_frames},
                {"encoder_rejected", n.encoder_rejected},
                {"setpoint_frames", n.setpoint_frames},
                {"setpoint_rejected", n.setpoint_rejected},
                {"setpoint_ignored", n.setpoint_ignored},
                {"foreign_frames", n.foreign_frames},
                {"error_frames", n.error_frames},
                {"rx_faults", n.rx_faults},
                {"kernel_dropped", n.kernel_dropped},
                {"valve_sent", n.valve_sent},
                {"sync_sent", n.sync_sent},
                {"tx_faults", n.tx_faults},
                {"records_dropped", n.records_dropped},
                {"events_dropped", n.events_dropped},
                {"commands_applied", n.commands_applied},
                {"commands_refused", n.commands_refused}};
  json rejected = json::object();
  for (std::size_t i = 0; i < n.rejected_by_status.size(); ++i)
    if (n.rejected_by_status[i] > 0)
      rejected[can::to_string(static_cast<can::CodecStatus>(i))] = n.rejected_by_status[i];
  counters["encoder_rejected_by_reason"] = rejected;
  json sp_rejected = json::object();
  for (std::size_t i = 0; i < n.setpoint_rejected_by_status.size(); ++i)
    if (n.setpoint_rejected_by_status[i] > 0)
      sp_rejected[can::to_string(static_cast<can::CodecStatus>(i))] = n.setpoint_rejected_by_status[i];
  counters["setpoint_rejected_by_reason"] = sp_rejected;
  json last_command = nullptr;
  if (const auto& c = live_.last_command()) {
    last_command = json{{"serial", c->serial},
                        {"cmd", runtime::to_string(c->kind)},
                        {"outcome", c->applied ? "applied" : "refused"},
                        {"t_s", c->t_s}};
    if (!c->applied) last_command["reason"] = runtime::to_string(c->refusal);
    if (c->kind == runtime::OperatorCommand::Kind::SetReference) last_command["value"] = c->value;
  }
  json st{{"state", to_string(live_.state())},
              {"controller", control::to_string(config_.controller.kind)},
              {"rate_hz", config_.rate_hz},
              {"bus", can::describe(config_.bus)},
              {"uptime_s", std::chrono::duration<double>(now - started_).count()},
              {"t_s", r.t_s},
              {"r", r.r},
              {"y", r.y},
              {"u", r.u},
              {"spool_percent", r.spool_percent},
              {"e", r.e},
              {"u_2", r.u_2},
              {"tau_s", r.tau_s > 0.0 ? json(r.tau_s) : json(nullptr)},
              {"faults", faults},
              {"reference", reference},
              {"retuner", retuner},
              {"latency", {{"window_s", live_.window_s()},
                           {"wake_last_window", percentiles(live_.wake_window())},
                           {"exec_last_window", percentiles(live_.exec_window())},
                           {"wake_since_start", percentiles(live_.wake_total())},
                           {"exec_since_start", percentiles(live_.exec_total())}}},
              {"counters", counters},
              {"last_command", last_command},
              {"heartbeat_stalled", heartbeat_.stalled()},
              {"clients", control_ ? control_->clients() : 0},
              {"identification", identifier_.status_json()}};
  if (canopen_) {
    json co = canopen_->status_json(now - started_);
    if (live_.have_snapshot() && live_.snapshot().canopen) {
      const runtime::LoopSnapshot& sn = live_.snapshot();
      for (std::size_t i = 0; i < runtime::kCanopenNodes && i < co["nodes"].size(); ++i)
        co["nodes"][i]["heartbeat_age_s"] = sn.heartbeat_age_s[i] < 0 ? json(nullptr) : json(sn.heartbeat_age_s[i]);
      if (config_.canopen.valve.profile == canopen::DeviceProfile::Cia408)
        co["valve"] = {{"state", canopen::to_string(canopen::valve_state(sn.valve_status_word))},
                       {"status_word", sn.valve_status_word},
                       {"spool_set_point_percent", r.spool_percent},
                       {"spool_actual_percent", sn.valve_status_frames ? json(sn.valve_actual_spool_percent) : json(nullptr)},
                       {"status_frames", sn.valve_status_frames}};
    }
    st["canopen"] = std::move(co);
  }
  return st;
}

}  // namespace pdr::app

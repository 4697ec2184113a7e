#include "app/canopen_master.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>

namespace pdr::app {

namespace {

/// Serials of the master's commands to the loop: a range of their own, apart from the operator's.
constexpr std::uint64_t kSerialBase = 1ULL << 31;

double ms(std::chrono::nanoseconds d) { return static_cast<double>(d.count()) * 1e-6; }

}  // namespace

CanopenMaster::CanopenMaster(const config::DaemonConfig& config, Io io)
    : config_(config), io_(io), sink_(io.tx) {
  const canopen::MasterSettings& m = config.canopen;
  const can::FrameLayout& f = config.loop.frames;
  nodes_[0].which = runtime::CanopenNode::Encoder;
  nodes_[0].name = "encoder";
  nodes_[0].boot = std::make_unique<canopen::NodeBoot>(canopen::boot_settings(m.encoder), canopen::encoder_script(m, f.encoder));
  nodes_[1].which = runtime::CanopenNode::Valve;
  nodes_[1].name = "valve";
  std::vector<canopen::BootStep> valve;
  if (m.valve.profile == canopen::DeviceProfile::Cia408) {
    if (!f.valve_status) throw std::invalid_argument("CanopenMaster: a CiA 408 valve needs frames.valve_status");
    valve = canopen::valve_script(m, f.valve, *f.valve_status, config::spool_counts(config));
  } else {
    valve = canopen::valve_script(m, f.valve, f.valve, config::spool_counts(config));  // raw: reset, heartbeat, start
  }
  nodes_[1].boot = std::make_unique<canopen::NodeBoot>(canopen::boot_settings(m.valve), std::move(valve));
}

bool CanopenMaster::tell_loop(const Node& n, bool booted) {
  const runtime::OperatorCommand c{booted ? runtime::OperatorCommand::Kind::NodeBooted
                                          : runtime::OperatorCommand::Kind::NodeBooting,
                                   static_cast<double>(n.which), kSerialBase + serial_};
  // The queue holds 64 commands and the loop takes 8 per cycle: full only for a moment (an operator's
  // burst) or when the loop has stopped.
  if (!io_.commands.try_push(c)) return false;
  ++serial_;
  return true;
}

void CanopenMaster::start(Node& n, std::chrono::nanoseconds now, const char* why) {
  const canopen::BootSettings& s = n.boot->settings();
  spdlog::info("CANopen: booting the {} (node {}, {} steps, boot timeout {} ms, SDO timeout {} ms × {} tries): {}",
               n.name, s.node, n.boot->script().size(), s.boot_timeout.count(), s.sdo_timeout.count(),
               s.sdo_retries + 1, why);
  if (n.booted) (void)tell_loop(n, false);  // the loop takes a lost or reset node as unbooted by itself
  n.booted = false;
  n.tell_pending = false;
  n.retry_pending = false;
  n.boot->start(now, sink_);
}

void CanopenMaster::log_steps(Node& n) {
  for (const canopen::BootStepRecord& r : n.boot->take_records()) {
    const canopen::BootStep& st = n.boot->script()[r.index];
    if (st.kind == canopen::BootStep::Kind::Read)
      spdlog::info("CANopen: {} (node {}) step {}/{} {}: 0x{:04X}:{:02X} = 0x{:08X} ({:.1f} ms{})", n.name,
                   n.boot->settings().node, r.index + 1, n.boot->script().size(), st.what, st.at.index, st.at.sub,
                   r.value, ms(r.took), r.attempts > 1 ? ", " + std::to_string(r.attempts) + " tries" : "");
    else
      spdlog::info("CANopen: {} (node {}) step {}/{} {} ({:.1f} ms{})", n.name, n.boot->settings().node, r.index + 1,
                   n.boot->script().size(), st.what, ms(r.took),
                   r.attempts > 1 ? ", " + std::to_string(r.attempts) + " tries" : "");
  }
}

void CanopenMaster::service(std::chrono::nanoseconds now) {
  if (!started_) {
    started_ = true;
    for (Node& n : nodes_) start(n, now, "pdrd started");
  }
  // The frames the loop passed on. Their time is the loop's; the boots run on `now`.
  while (const runtime::ServiceFrame* sf = io_.rx.front()) {
    const can_frame f = sf->frame;
    io_.rx.pop();
    for (Node& n : nodes_) {
      if (const auto id = canopen::emcy_node(f); id && *id == n.boot->settings().node) {
        const canopen::EmergencyFrame e = canopen::decode_emcy(f, *id);
        if (e.status == can::CodecStatus::Ok) {
          n.emcy_seen = true;
          n.last_emcy = e.emcy;
          n.last_emcy_at = now;
        }
      }
      if (n.boot->status() == canopen::BootStatus::Running) (void)n.boot->on_frame(f, now, sink_);
    }
  }
  for (Node& n : nodes_) {
    if (n.tell_pending) n.tell_pending = !tell_loop(n, true);
    if (n.retry_pending && now >= n.retry_at) start(n, now, "retry after a failed boot");
    if (n.boot->status() == canopen::BootStatus::Running) n.boot->poll(now, sink_);
    log_steps(n);
    if (n.boot->status() == canopen::BootStatus::Done && !n.booted) {
      n.booted = true;
      ++n.boots;
      n.retry_after = kRetryAfter;
      n.last_boot_took = n.boot->took();
      spdlog::info("CANopen: {} (node {}) booted in {:.1f} ms: operational", n.name, n.boot->settings().node,
                   ms(n.last_boot_took));
      n.tell_pending = !tell_loop(n, true);
      if (n.tell_pending) spdlog::warn("CANopen: the RT loop's command queue is full; the {} is told at the next pass", n.name);
    } else if (n.boot->status() == canopen::BootStatus::Failed && !n.retry_pending) {
      ++n.failures;
      n.last_failure = n.boot->failure_text();
      n.retry_pending = true;
      n.retry_at = now + n.retry_after;
      spdlog::error("CANopen: boot of the {} failed: {}; next try in {} s", n.name, n.last_failure,
                    std::chrono::duration_cast<std::chrono::seconds>(n.retry_after).count());
      n.retry_after = std::min<std::chrono::nanoseconds>(2 * n.retry_after, kMaxRetryAfter);
    }
  }
}

void CanopenMaster::on_snapshot(const runtime::LoopSnapshot& s, std::chrono::nanoseconds now) {
  if (!s.canopen) return;
  for (Node& n : nodes_) {
    const std::uint64_t drops = s.node_drops[static_cast<std::size_t>(n.which)];
    if (drops == n.drops_seen) continue;
    n.drops_seen = drops;
    n.booted = false;  // the loop has already taken it as not booted
    start(n, now, "the loop lost it (its heartbeat stopped or left OPERATIONAL, or it reset)");
  }
}

bool CanopenMaster::busy() const noexcept {
  if (!started_) return true;
  for (const Node& n : nodes_)
    if (n.boot->status() == canopen::BootStatus::Running) return true;
  return false;
}

std::string CanopenMaster::state(runtime::CanopenNode which) const {
  const Node& n = nodes_[static_cast<std::size_t>(which)];
  if (n.retry_pending) return "waiting";
  switch (n.boot->status()) {
    case canopen::BootStatus::Done: return "booted";
    case canopen::BootStatus::Running: return "booting";
    case canopen::BootStatus::Failed: return "failed";
    case canopen::BootStatus::Idle: break;
  }
  return "waiting";
}

nlohmann::json CanopenMaster::status_json(std::chrono::nanoseconds now) const {
  nlohmann::json nodes = nlohmann::json::array();
  for (const Node& n : nodes_) {
    nlohmann::json j = {{"name", n.name},
                        {"node_id", n.boot->settings().node},
                        {"profile", canopen::to_string(n.which == runtime::CanopenNode::Encoder ? config_.canopen.encoder.profile
                                                                                               : config_.canopen.valve.profile)},
                        {"state", state(n.which)},
                        {"boots", n.boots},
                        {"failed_boots", n.failures},
                        {"steps", n.boot->script().size()}};
    if (n.boot->status() != canopen::BootStatus::Done) j["step"] = n.boot->step() + 1;
    if (n.boots > 0) j["last_boot_ms"] = ms(n.last_boot_took);
    if (!n.last_failure.empty()) j["last_failure"] = n.last_failure;
    if (n.retry_pending) j["retry_in_s"] = std::max(0.0, ms(n.retry_at - now) * 1e-3);
    if (n.emcy_seen) {
      char reg[96];
      j["last_emcy"] = {{"code", n.last_emcy.code},
                        {"text", canopen::eec_text(n.last_emcy.code)},
                        {"error_register", n.last_emcy.error_register},
                        {"error_register_text", canopen::error_register_text(n.last_emcy.error_register, reg, sizeof reg)},
                        {"ago_s", ms(now - n.last_emcy_at) * 1e-3}};
    }
    nodes.push_back(std::move(j));
  }
  return {{"master_node_id", config_.canopen.node},
          {"heartbeat_producer_ms", config_.canopen.heartbeat_producer.count()},
          {"nodes", std::move(nodes)}};
}

}  // namespace pdr::app

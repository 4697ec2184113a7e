#include "app/identifier.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

#include "runtime/control_loop.hpp"

namespace pdr::app {

namespace {

using nlohmann::json;
using Exp = control::IdentificationExperiment;

/// The shortest lead: the loop's snapshot (every 100 ms) must see the operating point before the end.
constexpr double kMinLead_s = 0.5;

std::string exact(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

json estimated(const analysis::Estimated& e) { return json{{"value", e.value}, {"sigma", e.sigma}}; }

}  // namespace

const char* to_string(Identifier::State s) noexcept {
  switch (s) {
    case Identifier::State::Idle: return "idle";
    case Identifier::State::Queued: return "queued";
    case Identifier::State::Running: return "running";
    case Identifier::State::Fitting: return "fitting";
    case Identifier::State::Done: return "done";
    case Identifier::State::Failed: return "failed";
  }
  return "unknown";
}

Identifier::Identifier(Params p) : p_(std::move(p)) {
  if (!(p_.ts_s > 0.0)) throw std::invalid_argument("identifier: ts_s must be > 0");
  if (!(p_.max_record_s > 0.0)) throw std::invalid_argument("identifier: max_record_s must be > 0");
}

Identifier::~Identifier() {
  if (worker_.valid()) worker_.wait();  // the worker reads nothing of ours, but its result is ours to drop
}

std::optional<std::string> Identifier::check(const Request& r) const {
  if (state_ == State::Queued || state_ == State::Running || state_ == State::Fitting)
    return "identification #" + std::to_string(req_.serial) + " is " + to_string(state_) +
           " (pdrctl abort ends a running one)";
  if (const char* why = Exp::check(r.experiment)) return why;
  const Exp::Params& e = r.experiment;
  if (e.kind == Exp::Kind::Relay && r.structure != analysis::ModelStructure::Fopdt)
    return "a relay experiment identifies a FOPDT (model: fopdt)";
  if (e.lead_s < kMinLead_s) return "lead_s must be >= " + exact(kMinLead_s) + " s";
  const double total = e.settle_timeout_s + e.lead_s + e.duration_s;
  if (total > p_.max_record_s)
    return "settle_timeout_s + lead_s + duration_s = " + exact(total) +
           " s exceeds identification.max_record_s = " + exact(p_.max_record_s) + " s";
  return std::nullopt;
}

void Identifier::begin(const Request& r) {
  req_ = r;
  state_ = State::Queued;
  reason_.clear();
  status_ = runtime::ExperimentStatus{};
  ended_ = false;
  end_cycle_ = 0;
  overflow_ = false;
  result_.reset();
  csv_path_.clear();
  yaml_path_.clear();
  // The driven cycles: lead + duration, and a margin for the rounding of both to the grid.
  capacity_ = static_cast<std::size_t>(std::ceil((r.experiment.lead_s + r.experiment.duration_s) / p_.ts_s)) + 16;
  t_.clear();
  u_.clear();
  y_.clear();
  t_.reserve(capacity_);
  u_.reserve(capacity_);
  y_.reserve(capacity_);
}

void Identifier::on_event(const runtime::EventRecord& e) {
  if (state_ != State::Queued && state_ != State::Running) return;
  const auto serial = static_cast<std::uint32_t>(req_.serial);
  if (e.b != serial) return;
  switch (e.code) {
    case runtime::EventCode::CommandRefused:
      if ((e.a & 0xFF) != static_cast<std::uint32_t>(runtime::OperatorCommand::Kind::Identify)) return;
      state_ = State::Failed;
      reason_ = std::string("the RT loop refused it: ") + runtime::to_string(static_cast<runtime::CommandRefusal>(e.a >> 8));
      return;
    case runtime::EventCode::ExperimentPhase: state_ = State::Running; return;
    case runtime::EventCode::ExperimentEnded: {
      const auto o = static_cast<Exp::Outcome>(e.a);
      if (o == Exp::Outcome::Completed) {
        ended_ = true;
        end_cycle_ = e.cycle;
      } else {
        state_ = State::Failed;
        reason_ = control::to_string(o);
      }
      return;
    }
    default: return;
  }
}

void Identifier::on_snapshot(const runtime::ExperimentStatus& s) {
  if (s.serial != req_.serial || s.serial == 0) return;
  status_ = s;
}

void Identifier::on_record(const runtime::CycleRecord& r) {
  last_cycle_ = r.cycle;
  any_cycle_ = true;
  if (state_ != State::Running || (r.flags & runtime::kCycleExperiment) == 0) return;
  if (t_.size() >= capacity_) {
    overflow_ = true;
    return;
  }
  t_.push_back(r.t_s);
  u_.push_back(r.u);
  y_.push_back(r.y);
}

void Identifier::poll() {
  if (state_ == State::Running && ended_ && any_cycle_ && last_cycle_ >= end_cycle_ &&
      status_.phase == static_cast<std::uint8_t>(Exp::Phase::Finished)) {
    if (overflow_) {
      state_ = State::Failed;
      reason_ = "more driven cycles than the experiment can have: the record is not this experiment's";
    } else {
      launch();
    }
  }
  if (state_ == State::Fitting && worker_.valid() &&
      worker_.wait_for(std::chrono::seconds(0)) == std::future_status::ready)
    finish(worker_.get());
}

void Identifier::launch() {
  analysis::IdentifyOptions opt;
  opt.fit.structure = req_.structure;
  const Exp::Params& e = req_.experiment;
  if (e.kind == Exp::Kind::Relay)
    opt.relay = analysis::RelaySettings{.u0 = status_.u0, .d_high = e.d_high, .d_low = e.d_low,
                                        .hysteresis = e.hysteresis, .y_ref = status_.y0};
  state_ = State::Fitting;
  spdlog::info("identification #{}: fitting {} samples", req_.serial, t_.size());
  worker_ = std::async(std::launch::async, [t = std::move(t_), u = std::move(u_), y = std::move(y_), opt,
                                            design = p_.design, margin = p_.lambda_margin]() mutable {
    Outcome o;
    try {
      o.record = analysis::on_grid(t, u, y);
      o.id = analysis::identify(o.record, opt);
      if (o.id.ok()) {
        analysis::LambdaSettings ls;
        ls.margin = margin;
        o.lambda = analysis::choose_lambda(design, o.id.fit, ls);
      }
    } catch (const std::exception& ex) {
      o.error = ex.what();
    }
    o.raw_t = std::move(t);
    o.raw_u = std::move(u);
    o.raw_y = std::move(y);
    return o;
  });
  t_.clear();
  u_.clear();
  y_.clear();
}

std::string Identifier::offline_command(const std::string& csv) const {
  std::string c = "pdr-identify " + csv;
  if (req_.structure == analysis::ModelStructure::Ipdt) c += " --structure ipdt";
  const Exp::Params& e = req_.experiment;
  if (e.kind == Exp::Kind::Relay)
    c += " --relay " + exact(status_.u0) + "," + exact(e.d_high) + "," + exact(e.d_low) + "," + exact(e.hysteresis) + "," +
         exact(status_.y0);
  if (!p_.config_path.empty()) c += " --tune " + p_.config_path + " --margin " + exact(p_.lambda_margin);
  return c;
}

void Identifier::finish(Outcome&& o) {
  if (!o.error.empty()) {
    state_ = State::Failed;
    reason_ = "the record: " + o.error;
    spdlog::error("identification #{}: {}", req_.serial, reason_);
    return;
  }
  if (!o.id.ok()) {
    state_ = State::Failed;
    reason_ = std::string("no model: ") + analysis::to_string(o.id.fit.status);
    spdlog::error("identification #{}: {}", req_.serial, reason_);
    return;
  }
  state_ = State::Done;
  result_ = std::move(o);
  const analysis::ModelFit& f = result_->id.fit;
  spdlog::info("identification #{}: K = {:.6g} ± {:.2g}, T = {:.6g} ± {:.2g} s, L = {:.6g} ± {:.2g} s, NRMSE fit {:.2f} %{}",
               req_.serial, f.gain.value, f.gain.sigma, f.time_constant.value, f.time_constant.sigma, f.dead_time.value,
               f.dead_time.sigma, f.nrmse_percent, f.residuals_white() ? "" : " (residuals coloured)");
  if (p_.record_dir.empty()) return;
  const std::string base = p_.record_dir + "/identify-" + std::to_string(req_.serial) + "-" +
                           control::to_string(req_.experiment.kind);
  {
    std::ofstream csv(base + ".csv");
    csv << "t_s,u,y\n";
    // The samples as the loop gave them (not the grid's fill): pdr-identify grids them the same way.
    for (std::size_t i = 0; i < result_->raw_t.size(); ++i)
      csv << exact(result_->raw_t[i]) << ',' << exact(result_->raw_u[i]) << ',' << exact(result_->raw_y[i]) << '\n';
    if (csv) csv_path_ = base + ".csv";
  }
  {
    std::ofstream yaml(base + ".yaml");
    yaml << "# identification #" << req_.serial << " (" << control::to_string(req_.experiment.kind) << "), "
         << analysis::to_string(f.structure) << "\n";
    std::string report = result_->id.report();
    for (std::size_t at = 0, nl; at < report.size(); at = nl + 1) {
      nl = report.find('\n', at);
      if (nl == std::string::npos) nl = report.size();
      yaml << "# " << report.substr(at, nl - at) << "\n";
    }
    yaml << f.yaml() << "\n";
    if (result_->lambda.found) yaml << "# proposed: controller: {lambda: " << exact(result_->lambda.lambda_s) << "}\n";
    if (yaml) yaml_path_ = base + ".yaml";
  }
  if (csv_path_.empty() || yaml_path_.empty())
    spdlog::warn("identification #{}: cannot write {}.csv/.yaml (identification.record_dir)", req_.serial, base);
  else
    spdlog::info("identification #{}: record {}, model {}", req_.serial, csv_path_, yaml_path_);
}

json Identifier::status_json() const {
  json j{{"state", to_string(state_)}};
  if (state_ == State::Idle) return j;
  const Exp::Params& e = req_.experiment;
  j["serial"] = req_.serial;
  j["kind"] = control::to_string(e.kind);
  j["model"] = analysis::to_string(req_.structure);
  const bool seen = status_.serial == req_.serial;
  const auto phase = static_cast<Exp::Phase>(seen ? status_.phase : 0);
  j["phase"] = control::to_string(phase);
  const double planned = e.steady_window_s + e.lead_s + e.duration_s;
  double remaining = planned;
  if (seen && phase != Exp::Phase::Idle) remaining = status_.remaining_s;
  if (state_ == State::Fitting || state_ == State::Done) remaining = 0.0;
  j["elapsed_s"] = seen ? status_.elapsed_s : 0.0;
  j["remaining_s"] = remaining;
  j["progress"] = std::clamp(1.0 - remaining / planned, 0.0, 1.0);
  if (seen && (phase == Exp::Phase::Lead || phase == Exp::Phase::Exciting || phase == Exp::Phase::Finished)) {
    j["u0"] = status_.u0;
    j["y0"] = status_.y0;
  }
  if (e.kind == Exp::Kind::Relay && seen) j["switches"] = status_.switches;
  if (!reason_.empty()) j["reason"] = reason_;
  return j;
}

json Identifier::result_json() const {
  json j = status_json();
  if (!result_) return j;
  const analysis::ModelFit& f = result_->id.fit;
  j["samples"] = result_->record.t.size();
  j["ts_s"] = result_->record.ts_s;
  j["filled"] = result_->record.filled;
  json m{{"kind", analysis::to_string(f.structure)},
         {"gain", estimated(f.gain)},
         {"dead_time_s", estimated(f.dead_time)},
         {"y0", estimated(f.y0)},
         {"u_bias", estimated(f.u_bias)}};
  if (f.structure == analysis::ModelStructure::Fopdt) m["time_constant_s"] = estimated(f.time_constant);
  j["model_fit"] = m;
  j["fit"] = json{{"status", analysis::to_string(f.status)},
                  {"iterations", f.iterations},
                  {"nrmse_percent", f.nrmse_percent},
                  {"residual_rms", f.residual_rms},
                  {"ljung_box_q", f.ljung_box_q},
                  {"residuals_white", f.residuals_white()}};
  if (const auto& r = result_->id.relay) {
    j["relay"] = json{{"status", analysis::to_string(r->status)}, {"cycles", r->cycles},     {"period_s", r->period_s},
                      {"gain", r->gain},                          {"time_constant_s", r->time_constant_s},
                      {"dead_time_s", r->dead_time_s},            {"disagrees", result_->id.relay_disagrees}};
  }
  const analysis::LambdaChoice& l = result_->lambda;
  j["lambda"] = json{{"found", l.found},
                     {"lambda_s", l.lambda_s},
                     {"worst", l.worst},
                     {"margin", p_.lambda_margin},
                     {"nominal_admissible", l.nominal_admissible},
                     {"report", l.report()}};
  j["yaml"] = f.yaml();
  j["report"] = result_->id.report();
  if (!csv_path_.empty()) {
    j["record_path"] = csv_path_;
    j["offline_command"] = offline_command(csv_path_);
  }
  if (!yaml_path_.empty()) j["model_path"] = yaml_path_;
  return j;
}

}  // namespace pdr::app

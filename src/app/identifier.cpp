#include "app/identifier.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <stdexcept>
#include <string_view>

#include "common/shell_word.hpp"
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
  if (!(p_.warmup_s >= 0.0) || p_.warmup_s / p_.ts_s > static_cast<double>(kMaxSamples))
    throw std::invalid_argument("identifier: warmup_s must be >= 0 and at most kMaxSamples periods");
  // The warm-up ring runs from the start, whatever the state: an experiment asked for on an axis
  // that is already steady begins a steady window later, and its record still gets warmup_s.
  pre_capacity_ = static_cast<std::size_t>(std::ceil(p_.warmup_s / p_.ts_s));
  for (auto* v : {&pre_t_, &pre_u_, &pre_y_}) v->reserve(pre_capacity_);
}

Identifier::~Identifier() {
  if (worker_.valid()) worker_.wait();  // the worker reads nothing of ours, but its result is ours to drop
}

void Identifier::retuned(const control::U2Path::Tuning& t) {
  if (!t.compensation) return;  // the periodic loop switched off: λ stays proposed for the structure with it
  p_.design.tau_s = t.tau_s;
  p_.design.sigma_s = t.sigma_s;
  p_.design.q_a = t.q_a;
  p_.design.q_b = t.q_b;
  retuned_ = true;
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
  if (e.steady_window_s < kMinSteadyPeriods * p_.ts_s)
    return "steady_window_s must be >= " + std::to_string(kMinSteadyPeriods) + " loop periods (" +
           exact(kMinSteadyPeriods * p_.ts_s) + " s)";
  if ((p_.warmup_s + e.lead_s + e.duration_s) / p_.ts_s > static_cast<double>(kMaxSamples))
    return "identification.warmup_s + lead_s + duration_s = " + exact(p_.warmup_s + e.lead_s + e.duration_s) +
           " s is more than " + std::to_string(kMaxSamples) + " samples at the loop's rate";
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
  t_begin_ = -1.0;
  result_.reset();
  // The driven cycles: lead + duration, and a margin for the rounding of both to the grid.
  capacity_ = static_cast<std::size_t>(std::ceil((r.experiment.lead_s + r.experiment.duration_s) / p_.ts_s)) + 16;
  warmup_s_ = 0.0;
  warmup_samples_ = 0;
  t_.clear();
  u_.clear();
  y_.clear();
  t_.reserve(capacity_ + pre_capacity_);
  u_.reserve(capacity_ + pre_capacity_);
  y_.reserve(capacity_ + pre_capacity_);
}

void Identifier::clear_warmup() {
  pre_t_.clear();
  pre_u_.clear();
  pre_y_.clear();
  pre_head_ = 0;
}

void Identifier::fail(std::string why) {
  state_ = State::Failed;
  reason_ = std::move(why);
  t_.clear();
  u_.clear();
  y_.clear();
}

void Identifier::ended(std::uint64_t end_cycle) {
  if (ended_) return;
  ended_ = true;
  end_cycle_ = end_cycle;
}

void Identifier::on_event(const runtime::EventRecord& e) {
  if (state_ != State::Queued && state_ != State::Running) return;
  using Kind = runtime::OperatorCommand::Kind;
  if (e.code == runtime::EventCode::CommandRefused && (e.a & 0xFF) == static_cast<std::uint32_t>(Kind::Abort) &&
      static_cast<runtime::CommandRefusal>(e.a >> 8) == runtime::CommandRefusal::NoExperiment) {
    // The loop has none running (its end's event was lost): ours is over.
    return fail("the RT loop has no experiment running (an abort found none)");
  }
  if (e.b != static_cast<std::uint32_t>(req_.serial)) return;
  switch (e.code) {
    case runtime::EventCode::CommandRefused:
      if ((e.a & 0xFF) != static_cast<std::uint32_t>(Kind::Identify)) return;
      return fail(std::string("the RT loop refused it: ") +
                  runtime::to_string(static_cast<runtime::CommandRefusal>(e.a >> 8)));
    case runtime::EventCode::ExperimentPhase: state_ = State::Running; return;
    case runtime::EventCode::ExperimentEnded: {
      const auto o = static_cast<Exp::Outcome>(e.a);
      if (o == Exp::Outcome::Completed) ended(e.cycle);  // its record is the last one with a cycle below e.cycle
      else fail(control::to_string(o));
      return;
    }
    default: return;
  }
}

void Identifier::on_snapshot(const runtime::LoopSnapshot& snap) {
  if (state_ != State::Queued && state_ != State::Running) return;
  if (t_begin_ < 0.0) t_begin_ = snap.t_s;
  const runtime::ExperimentStatus& s = snap.experiment;
  if (s.serial == req_.serial && s.serial != 0) {
    status_ = s;
    // The same transitions as the events give, from the loop's state (an event may have been dropped).
    if (state_ == State::Queued) state_ = State::Running;
    if (s.phase == static_cast<std::uint8_t>(Exp::Phase::Finished)) {
      const auto o = static_cast<Exp::Outcome>(s.outcome);
      if (o != Exp::Outcome::Completed) return fail(control::to_string(o));
      ended(snap.cycle - 1);  // the snapshot follows the cycle snap.cycle − 1 (and its record)
    }
    return;
  }
  const Exp::Params& e = req_.experiment;
  if (snap.t_s - t_begin_ > e.settle_timeout_s + e.lead_s + e.duration_s + kSlack_s)
    fail("no end of the experiment seen by t = " + exact(snap.t_s) + " s (its command or its events were lost)");
}

void Identifier::on_record(const runtime::CycleRecord& r) {
  last_cycle_ = r.cycle;
  any_cycle_ = true;
  // Queued too: a pass reads the events before the records, so a driven record can come before the
  // event that says the experiment started.
  const bool driven = (r.flags & runtime::kCycleExperiment) != 0;
  const bool collecting = state_ == State::Running || state_ == State::Queued;
  if (!driven) {
    if (pre_capacity_ == 0) return;
    if (pre_t_.size() < pre_capacity_) {
      pre_t_.push_back(r.t_s);
      pre_u_.push_back(r.u);
      pre_y_.push_back(r.y);
    } else {
      pre_t_[pre_head_] = r.t_s;
      pre_u_[pre_head_] = r.u;
      pre_y_[pre_head_] = r.y;
      pre_head_ = (pre_head_ + 1) % pre_capacity_;
    }
    return;
  }
  if (!collecting) {  // another experiment's cycles (one given up on): a later warm-up must not span them
    clear_warmup();
    return;
  }
  if (t_.empty()) {  // the first driven cycle: the warm-up goes first, oldest first
    for (std::size_t i = 0; i < pre_t_.size(); ++i) {
      const std::size_t at = (pre_head_ + i) % pre_t_.size();
      t_.push_back(pre_t_[at]);
      u_.push_back(pre_u_[at]);
      y_.push_back(pre_y_[at]);
    }
    warmup_s_ = t_.empty() ? 0.0 : r.t_s - t_.front();
    warmup_samples_ = t_.size();
    clear_warmup();
  }
  if (t_.size() >= capacity_ + warmup_samples_) {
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
    if (overflow_) fail("more driven cycles than the experiment can have: the record is not this experiment's");
    else launch();
  }
  if (state_ == State::Fitting && worker_.valid() &&
      worker_.wait_for(std::chrono::seconds(0)) == std::future_status::ready)
    finish(worker_.get());
}

namespace {

/// "20261222T081500Z": the files of one session do not overwrite another's (the serial restarts).
std::string utc_stamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y%m%dT%H%M%SZ", &tm);
  return b;
}

}  // namespace

void Identifier::launch() {
  const analysis::IdentifyOptions opt = options();
  const Exp::Params& e = req_.experiment;
  std::string base;
  if (!p_.record_dir.empty())
    base = p_.record_dir + "/identify-" + utc_stamp() + "-" + std::to_string(req_.serial) + "-" + control::to_string(e.kind);
  const std::string title = "identification #" + std::to_string(req_.serial) + " (" + control::to_string(e.kind) + ")";
  spdlog::info("identification #{}: fitting {} samples", req_.serial, t_.size());
  try {
    worker_ = std::async(std::launch::async, [t = std::move(t_), u = std::move(u_), y = std::move(y_), opt,
                                              design = p_.design, margin = p_.lambda_margin, base, title,
                                              command = base.empty() ? std::string() : offline_command(base + ".csv")]() {
      Outcome o;
      o.offline_command = command;  // spelled now: the design λ is proposed for is this one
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
        return o;
      }
      if (base.empty() || !o.id.ok()) return o;
      // The samples as the loop gave them (not the grid's fill): pdr-identify grids them the same way.
      std::ofstream csv(base + ".csv");
      csv << "t_s,u,y\n";
      for (std::size_t i = 0; i < t.size(); ++i) csv << exact(t[i]) << ',' << exact(u[i]) << ',' << exact(y[i]) << '\n';
      csv.close();
      if (csv) o.csv_path = base + ".csv";
      std::ofstream yaml(base + ".yaml");
      yaml << "# " << title << ", " << analysis::to_string(o.id.fit.structure) << "\n";
      const std::string report = o.id.report();
      for (std::size_t at = 0, nl; at < report.size(); at = nl + 1) {
        nl = report.find('\n', at);
        if (nl == std::string::npos) nl = report.size();
        yaml << "# " << report.substr(at, nl - at) << "\n";
      }
      yaml << o.id.fit.yaml() << "\n";
      if (o.lambda.found) yaml << "# proposed: controller: {lambda: " << exact(o.lambda.lambda_s) << "}\n";
      yaml.close();
      if (yaml) o.yaml_path = base + ".yaml";
      if (o.csv_path.empty() || o.yaml_path.empty()) o.write_error = "cannot write " + base + ".csv/.yaml";
      return o;
    });
  } catch (const std::exception& ex) {  // no thread (TasksMax), no memory: no fit, the axis goes on
    fail(std::string("the fit could not start: ") + ex.what());
    return;
  }
  state_ = State::Fitting;
  t_.clear();
  u_.clear();
  y_.clear();
}

analysis::IdentifyOptions Identifier::options() const {
  analysis::IdentifyOptions opt;
  opt.fit.structure = req_.structure;
  opt.fit.find_lines = true;  // pdr-identify's --lines auto
  opt.fit.fit_from_s = warmup_s_;
  const Exp::Params& e = req_.experiment;
  if (e.kind == Exp::Kind::Relay)
    opt.relay = analysis::RelaySettings{.u0 = status_.u0, .d_high = e.d_high, .d_low = e.d_low,
                                        .hysteresis = e.hysteresis, .y_ref = status_.y0};
  else
    opt.fit.operating_u = status_.u0;  // the steady window's mean, not the first sample's
  return opt;
}

std::string Identifier::offline_command(const std::string& csv) const {
  // Every option that options() sets, so that pdr-identify runs the same fit.
  const analysis::IdentifyOptions opt = options();
  std::string c = "pdr-identify " + shell_word(csv);
  if (req_.structure == analysis::ModelStructure::Ipdt) c += " --structure ipdt";
  if (opt.fit.fit_from_s > 0.0) c += " --warmup " + exact(opt.fit.fit_from_s);
  if (opt.relay)
    c += " --relay " + exact(opt.relay->u0) + "," + exact(opt.relay->d_high) + "," + exact(opt.relay->d_low) + "," +
         exact(opt.relay->hysteresis) + "," + exact(opt.relay->y_ref);
  else if (opt.fit.operating_u)
    c += " --u0 " + exact(*opt.fit.operating_u);
  if (!p_.config_path.empty()) {
    c += " --tune " + shell_word(p_.config_path) + " --margin " + exact(p_.lambda_margin);
    for (const std::string& o : p_.config_overrides) c += " --set " + shell_word(o);
    if (retuned_)  // the tuning λ is proposed for, not the file's (whose tau_s may be auto)
      c += " --tuning " + exact(p_.design.tau_s) + "," + exact(p_.design.sigma_s) + "," + exact(p_.design.q_a) + "," +
           exact(p_.design.q_b);
  }
  return c;
}

void Identifier::finish(Outcome&& o) {
  if (!o.error.empty()) {
    fail("the record: " + o.error);
    spdlog::error("identification #{}: {}", req_.serial, reason_);
    return;
  }
  if (!o.id.ok()) {
    fail(std::string("no model: ") + analysis::to_string(o.id.fit.status));
    spdlog::error("identification #{}: {}", req_.serial, reason_);
    return;
  }
  state_ = State::Done;
  result_ = std::move(o);
  const analysis::ModelFit& f = result_->id.fit;
  spdlog::info("identification #{}: K = {:.6g} ± {:.2g}, T = {:.6g} ± {:.2g} s, L = {:.6g} ± {:.2g} s, NRMSE fit {:.2f} %{}",
               req_.serial, f.gain.value, f.gain.sigma, f.time_constant.value, f.time_constant.sigma, f.dead_time.value,
               f.dead_time.sigma, f.nrmse_percent, f.residuals_white() ? "" : " (residuals coloured)");
  if (!result_->write_error.empty())
    spdlog::warn("identification #{}: {} (identification.record_dir)", req_.serial, result_->write_error);
  else if (!result_->csv_path.empty())
    spdlog::info("identification #{}: record {}, model {}", req_.serial, result_->csv_path, result_->yaml_path);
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
  // Before the loop's snapshot shows it (the command still on its way, or just taken): "queued",
  // not the block's own idle.
  const bool waiting = (state_ == State::Queued || state_ == State::Running) && (!seen || phase == Exp::Phase::Idle);
  j["phase"] = waiting ? "queued" : control::to_string(phase);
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
                  {"residuals_white", f.residuals_white()},
                  {"sigma_factor", f.sigma_factor},
                  {"warmup_s", f.fit_from_s}};
  json lines = json::array();
  for (const analysis::FittedLine& l : f.lines)
    lines.push_back(json{{"frequency_hz", l.frequency_hz}, {"frequency_sigma_hz", l.frequency_sigma_hz},
                         {"amplitude", l.amplitude}, {"found", l.found}});
  j["lines"] = lines;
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
  if (!result_->csv_path.empty()) {
    j["record_path"] = result_->csv_path;
    j["offline_command"] = result_->offline_command;
  }
  if (!result_->yaml_path.empty()) j["model_path"] = result_->yaml_path;
  if (!result_->write_error.empty()) j["write_error"] = result_->write_error;
  return j;
}

}  // namespace pdr::app

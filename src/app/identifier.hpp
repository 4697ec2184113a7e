#pragma once
/// @file
/// Identifier: the supervisor's identification duty (docs/commissioning.md). It follows one
/// experiment that the control socket's `identify` queued for the RT loop
/// (control/identification_experiment.hpp), collects its record — the cycles flagged
/// kCycleExperiment — and, once it completed, fits the model off the supervisor's thread:
///
///   1. request   `identify` → check() (the block's own checks, the model structure, the record's
///                length against max_record_s, one experiment at a time) → begin() after the
///                command was queued;
///   2. follow    on_event(): the loop's ExperimentPhase / ExperimentEnded / CommandRefused for its
///                serial; on_snapshot(): phase, elapsed, remaining, the operating point (u_0, y_0) —
///                and the same transitions again, so that an event the full ring dropped loses
///                nothing; an experiment that shows no end by settle timeout + lead + duration +
///                kSlack_s of loop time after begin() has been lost track of (Failed);
///                on_record(): u and y of each driven cycle, in memory reserved at begin(), and
///                before them the last warmup_s of the loop's own cycles (a ring that runs from
///                pdrd's start, in every state): the fit's
///                warm-up (analysis::FitSettings::fit_from_s), so that the model starts from what
///                the loop really sent, not from a rest the axis was never at;
///   3. fit       poll(), once the records up to the end have arrived: analysis::on_grid and
///                analysis::identify with the disturbance lines searched for (the procedure
///                pdr-identify runs on a CSV, with the same options), then
///                analysis::choose_lambda for the running design — on a worker thread, so that the
///                supervisor's pass keeps its 20 ms;
///   4. result    the worker also writes the record as CSV (t_s,u,y at full precision) and the
///                model block as YAML in record_dir (identify-YYYYmmddTHHMMSSZ-N-KIND.*: a restart
///                does not overwrite an earlier session's), so that no file I/O runs on the
///                supervisor's thread; poll() takes the result when the worker is done;
///                status_json() / result_json() for `pdrctl`, with the pdr-identify command that
///                gives the same result from that CSV.
///
/// An experiment that did not complete (aborted, a fault, refused by the loop) ends in Failed with
/// the reason; nothing is fitted. Memory: one record at a time, at most max_record_s long.
/// Non-RT (the supervisor's thread; the worker only reads what poll() handed it).

#include <cstdint>
#include <future>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "analysis/identification.hpp"
#include "analysis/robust_tuning.hpp"
#include "control/design.hpp"
#include "control/u2_path.hpp"
#include "control/identification_experiment.hpp"
#include "runtime/telemetry.hpp"

namespace pdr::app {

class Identifier {
 public:
  /// Loop time beyond the experiment's longest run after which an experiment without an end seen
  /// is given up (the command or its events lost).
  static constexpr double kSlack_s = 10.0;
  /// The record's size limit in samples (lead + duration at the loop's rate): three doubles each,
  /// locked in memory with the rest of pdrd (mlockall).
  static constexpr std::size_t kMaxSamples = std::size_t{1} << 20;
  /// The shortest steady window, in loop periods.
  static constexpr int kMinSteadyPeriods = 10;
  struct Params {
    std::string record_dir;        ///< where the CSV and YAML go; empty: no files
    double ts_s = 1e-3;            ///< the loop's period
    double lambda_margin = 1.5;    ///< analysis::LambdaSettings::margin
    double max_record_s = 600.0;   ///< settle timeout + lead + duration at most
    double warmup_s = 10.0;        ///< the loop's cycles before the experiment in the record (> L)
    control::Design design{};      ///< the running controller: λ is proposed for it
    std::string config_path;       ///< for the offline command's --tune
    std::vector<std::string> config_overrides;  ///< pdrd's --set, repeated in that command
  };

  /// One `identify` request.
  struct Request {
    control::IdentificationExperiment::Params experiment{};
    analysis::ModelStructure structure = analysis::ModelStructure::Fopdt;
    std::uint64_t serial = 0;  ///< the command's
  };

  enum class State : std::uint8_t {
    Idle,     ///< none since start
    Queued,   ///< the command is on its way to the RT loop
    Running,  ///< the loop runs it (phase in status)
    Fitting,  ///< the worker fits the record
    Done,     ///< a model (result_json)
    Failed,   ///< no model: reason()
  };

  explicit Identifier(Params p);
  ~Identifier();
  Identifier(const Identifier&) = delete;
  Identifier& operator=(const Identifier&) = delete;

  /// The running controller took a new tuning (the retuner, a reload): the λ is proposed for it.
  /// (A tuning with the compensation off changes nothing: λ is proposed for the structure with it.)
  void retuned(const control::U2Path::Tuning& t);
  /// Step 1: why `r` cannot run (a sentence), or nullopt.
  std::optional<std::string> check(const Request& r) const;
  /// Step 1: the command was queued; a previous result is dropped.
  void begin(const Request& r);
  /// Step 2.
  void on_event(const runtime::EventRecord& e);
  void on_snapshot(const runtime::LoopSnapshot& s);
  void on_record(const runtime::CycleRecord& r);
  /// Steps 3 and 4.
  void poll();

  State state() const noexcept { return state_; }
  const std::string& reason() const noexcept { return reason_; }
  /// The newest result (Done), else null.
  const analysis::Identification* result() const noexcept { return result_ ? &result_->id : nullptr; }
  /// `status`'s "identification" member: state, kind, phase, elapsed, remaining, progress (0..1).
  nlohmann::json status_json() const;
  /// `identification`'s reply: status_json() and, when Done, the model with its σ, the fit's
  /// quality, the λ proposed with its certificate, the YAML block, the files and the offline command.
  nlohmann::json result_json() const;

  struct Outcome {
    analysis::IoRecord record;  ///< on the grid
    analysis::Identification id;
    analysis::LambdaChoice lambda;
    std::string error;          ///< on_grid refused the record (or the fit threw)
    std::string csv_path, yaml_path, write_error;
    std::string offline_command;  ///< spelled at launch, for the design the λ was proposed for
  };
  void launch();
  void finish(Outcome&& o);
  void fail(std::string why);
  void ended(std::uint64_t end_cycle);
  /// The pdr-identify command that fits `csv` as pdrd did, proposes λ for the running design
  /// (pdrd's --set overrides and a tuning changed since the start included); words with spaces or
  /// shell characters in single quotes.
  std::string offline_command(const std::string& csv) const;

 private:
  /// The fit's options for the record collected (pdr-identify's, spelled by offline_command()).
  analysis::IdentifyOptions options() const;

  Params p_;
  bool retuned_ = false;  ///< p_.design's tuning is the running one's, not the file's
  State state_ = State::Idle;
  std::string reason_;
  Request req_{};
  runtime::ExperimentStatus status_{};
  bool ended_ = false;
  std::uint64_t end_cycle_ = 0;
  std::uint64_t last_cycle_ = 0;
  bool any_cycle_ = false;
  std::size_t capacity_ = 0;
  bool overflow_ = false;
  std::vector<double> t_, u_, y_;
  /// The warm-up ring: the newest cycles before the first driven one, oldest at pre_head_ once full.
  std::vector<double> pre_t_, pre_u_, pre_y_;
  std::size_t pre_capacity_ = 0, pre_head_ = 0;
  double warmup_s_ = 0.0;  ///< the warm-up the record got (its first driven cycle's time − its first)
  std::size_t warmup_samples_ = 0;
  void clear_warmup();
  double t_begin_ = -1.0;  ///< the loop time of the first snapshot after begin() (-1: none yet)
  std::future<Outcome> worker_;
  std::optional<Outcome> result_;
};

const char* to_string(Identifier::State s) noexcept;

}  // namespace pdr::app

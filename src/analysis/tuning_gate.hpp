#pragma once
/// @file
/// TuningGate: the one policy by which pdrd and pdr-sim pass a tuning the retuner (or a SIGHUP
/// reload) proposes on to the controller:
///   1. it is validated against the design (control::validate_tuning): a refused tuning is counted
///      and reported with the reason, and the running one stays;
///   2. the newest accepted proposal replaces an older one not yet applied;
///   3. it is applied only between switches: the controller takes it when no switch runs (pdr-sim:
///      take() with the controller's state; pdrd: the RT loop takes it from the parameter mailbox
///      the supervisor publishes the taken proposal to).
/// Non-RT (the supervisor thread; pdr-sim's loop).

#include <cstdint>
#include <optional>
#include <string>

#include "control/controller_design.hpp"
#include "control/design.hpp"
#include "control/u2_path.hpp"

namespace pdr::analysis {

class TuningGate {
 public:
  using Tuning = control::U2Path::Tuning;

  /// A tuning that passed validation, numbered in the order of acceptance.
  struct Proposal {
    Tuning tuning{};
    std::uint64_t serial = 0;
  };
  /// The outcome of offer().
  struct Verdict {
    bool accepted = false;
    std::uint64_t serial = 0;  ///< of the accepted proposal (0 when refused)
    std::string reason;        ///< why it was refused (std::invalid_argument::what() of the validation)
  };

  explicit TuningGate(const control::Design& design) : design_(design) {}

  /// Validates `t`; an accepted one becomes the pending proposal (replacing an older one). Non-RT.
  Verdict offer(const Tuning& t);
  /// The pending proposal, unless a switch is running (then it stays pending). Non-RT.
  std::optional<Proposal> take(bool switch_running);
  bool pending() const noexcept { return pending_.has_value(); }
  std::uint64_t accepted() const noexcept { return accepted_; }
  std::uint64_t refused() const noexcept { return refused_; }
  const control::Design& design() const noexcept { return design_; }

 private:
  control::Design design_;
  std::optional<Proposal> pending_;
  std::uint64_t accepted_ = 0;
  std::uint64_t refused_ = 0;
};

}  // namespace pdr::analysis

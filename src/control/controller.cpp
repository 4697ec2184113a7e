#include "control/controller.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "common/assert.hpp"

namespace pdr::control {

Controller::Controller(const Design& design) : Controller(design, design_controller(design)) {}

Controller::Controller(const Design& design, ControllerBlocks&& b)
    : design_(design),
      summary_(std::move(b.summary)),
      y_m_(b.model),
      y_1_(b.delayed_model),
      e_history_(b.e_history),
      c_(b.c),
      m_(b.m),
      u2_(b.u2),
      sat_(b.limits) {
  // The U2 path reads e's history at τ, its lead tap and the warm start's comb periods.
  PDR_DEMAND(e_history_.max_delay_samples() * design.ts_s >=
             U2Path::history_s(design.max_tau_or_default(), b.u2.max_sigma_s, design.ts_s) - 2.0 * design.ts_s);
  u2_.set_tuning(b.tuning);
  reset();
}

void Controller::reset() noexcept {
  y_m_.reset();
  y_1_.reset();
  e_history_.reset();
  c_.reset();
  m_.reset();
  u2_.reset();
  sat_.reset(std::clamp(0.0, design_.limits.u_min, design_.limits.u_max));
  sig_ = Signals{};
  resume_pending_ = false;
}

void Controller::advance_models(double u_model) noexcept {
  y_m_.update(u_model);
  y_1_.update(u_model);
}

U2Path::Output Controller::observe(double e) noexcept {
  e_history_.push(e);
  return u2_.step(e_history_);
}

void Controller::hold(double u_applied) noexcept {
  Signals& s = sig_;
  if (!std::isfinite(u_applied)) u_applied = sat_.last();
  s.input_rejected = true;
  s.u_1 = u_applied;
  s.u_m = 0.0;
  s.q = 0.0;
  s.u_2 = 0.0;
  s.u_requested = u_applied;
  s.u = u_applied;
  s.saturated = false;
  sat_.reset(u_applied);
  advance_models(u_applied);
  // e's history repeats its last value and the U2 path keeps its step with it, so that after the
  // hold the compensation is still in phase with the disturbance; its output is not applied.
  s.y_3 = observe(s.e).y_3;
  resume_pending_ = true;
}

const Controller::Signals& Controller::step(double r, double y) noexcept {
  Signals& s = sig_;
  if (!std::isfinite(r) || !std::isfinite(y)) [[unlikely]] {
    // A non-finite input must not poison any state: hold the applied command, keep the models
    // and e's history running on what the plant is getting (the comb keeps its step), report it.
    s.input_rejected = true;
    advance_models(s.u - s.u_m);
    (void)observe(s.e);
    return s;
  }
  s.input_rejected = false;
  s.r = r;
  s.y = y;
  // Observer: the delayed model against the measurement.
  s.y_m = y_m_.output();
  s.y_1 = y_1_.output();
  s.e = s.y_1 - y;
  // The U2 path: y_3 = e^{-τs} e, q = Q y_3, u_2 = Pm^{-1} F_LP q.
  const U2Path::Output u2 = observe(s.e);
  s.y_3 = u2.y_3;
  s.q = u2.q;
  s.u_2 = u2.u_2;

  // C's input, per structure.
  double v_c = 0.0;
  switch (design_.kind) {
    case ControllerKind::Pi: v_c = r - y; break;
    case ControllerKind::Smith: v_c = r - s.y_m + s.e; break;
    case ControllerKind::Astrom: v_c = r - s.y_m; break;
    case ControllerKind::Proposed:
    case ControllerKind::ProposedLag: v_c = r - s.y_m + s.y_3; break;
  }
  const bool with_m = has_stabilizer(design_.kind);
  s.u_m = with_m ? m_.output(s.e) : 0.0;
  if (resume_pending_) [[unlikely]] {
    // Bumpless resume after hold(): C continues from what the plant was getting.
    c_.align_output(v_c, sat_.last() - s.u_m - s.u_2);
    resume_pending_ = false;
  }
  s.u_1 = c_.output(v_c);
  s.u_requested = s.u_1 + s.u_m + s.u_2;

  // Limits: u_1 + u_m first, u_2 in the headroom that is left (anti-windup, docs/equations.md).
  const Saturation::Window win = sat_.window();
  const double u_13 = s.u_1 + s.u_m;
  const double u_13_applied = std::clamp(u_13, win.lo, win.hi);
  const double deficit = u_13_applied - u_13;
  const double u_2_applied = std::clamp(s.u_2, win.lo - u_13_applied, win.hi - u_13_applied);
  s.u = sat_.apply(u_13_applied + u_2_applied);
  s.saturated = deficit != 0.0 || u_2_applied != s.u_2;

  c_.update(v_c, deficit);
  if (with_m) m_.update(deficit);
  // The internal model gets what was applied minus M's part, so a saturation deficit does not
  // appear in e as a fake disturbance.
  advance_models(s.u - s.u_m);
  return s;
}

}  // namespace pdr::control

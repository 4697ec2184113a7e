#include "app/live_stats.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pdr::app {

const char* to_string(AxisState s) noexcept {
  switch (s) {
    case AxisState::Starting: return "starting";
    case AxisState::Waiting: return "waiting";
    case AxisState::Safe: return "safe";
    case AxisState::Disabled: return "disabled";
    case AxisState::Controlling: return "controlling";
  }
  return "unknown";
}

LiveStats::LiveStats(double rate_hz, std::chrono::seconds window) : window_s_(static_cast<double>(window.count())) {
  if (!(rate_hz > 0.0) || window.count() <= 0) throw std::invalid_argument("LiveStats: rate and window must be > 0");
  const auto n = static_cast<std::size_t>(std::ceil(rate_hz * window_s_));
  wake_.assign(n, 0);
  exec_.assign(n, 0);
  scratch_.reserve(n);
  last_raised_s_.fill(-1.0);
}

void LiveStats::on_record(const runtime::CycleRecord& r) {
  last_ = r;
  ++records_;
  wake_[next_] = r.wake_latency_ns;
  exec_[next_] = r.exec_ns;
  next_ = (next_ + 1) % wake_.size();
  filled_ = std::min(filled_ + 1, wake_.size());
  wake_total_.record(std::chrono::nanoseconds(r.wake_latency_ns));
  exec_total_.record(std::chrono::nanoseconds(r.exec_ns));
}

void LiveStats::on_event(const runtime::EventRecord& e, double ts_s) {
  using runtime::EventCode;
  const double t = static_cast<double>(e.cycle) * ts_s;
  if (e.code == EventCode::FaultRaised && e.a < runtime::kFaultCount) {
    last_raised_s_[e.a] = t;
  } else if (e.code == EventCode::CommandApplied || e.code == EventCode::CommandRefused) {
    // Applied: a = kind; refused: a = kind | refusal << 8 (ControlLoop::apply); b = serial, x = value.
    // The CANopen master's node commands are not the operator's.
    const auto kind = static_cast<runtime::OperatorCommand::Kind>(e.a & 0xFF);
    if (kind == runtime::OperatorCommand::Kind::NodeBooted || kind == runtime::OperatorCommand::Kind::NodeBooting) return;
    CommandOutcome c;
    c.serial = e.b;
    c.kind = static_cast<runtime::OperatorCommand::Kind>(e.a & 0xFF);
    c.applied = e.code == EventCode::CommandApplied;
    if (!c.applied) c.refusal = static_cast<runtime::CommandRefusal>(e.a >> 8);
    c.value = e.x;
    c.t_s = t;
    last_command_ = c;
  }
}

AxisState LiveStats::state() const noexcept {
  if (records_ == 0) return AxisState::Starting;
  if (last_.flags & runtime::kCycleSafe) {
    const std::uint32_t safe_bits =
        runtime::fault_bit(runtime::Fault::EncoderStale) | runtime::fault_bit(runtime::Fault::InternalError);
    return (last_.faults & safe_bits) ? AxisState::Safe : AxisState::Waiting;
  }
  if (last_.flags & runtime::kCycleDisabled) return AxisState::Disabled;
  return AxisState::Controlling;
}

LiveStats::FaultEntry LiveStats::fault(runtime::Fault f) const noexcept {
  const auto i = static_cast<std::size_t>(f);
  FaultEntry e;
  e.raised = have_snapshot_ ? snapshot_.counters.fault_raised[i] : 0;
  e.last_raised_s = last_raised_s_[i];
  return e;
}

LiveStats::Percentiles LiveStats::window_percentiles(const std::vector<std::int32_t>& ring, Cached& cache) const {
  if (cache.records == records_) return cache.p;
  Percentiles& p = cache.p;
  p = Percentiles{};
  cache.records = records_;
  p.samples = filled_;
  if (filled_ == 0) return p;
  // The filled part of the ring (all of it once it wrapped), ranked like LatencyHistogram: the
  // sample at rank ceil(q · n), so at least q of the samples are <= the result.
  scratch_.assign(ring.begin(), ring.begin() + static_cast<std::ptrdiff_t>(filled_));
  auto at = [&](double q) {
    const auto n = scratch_.size();
    std::size_t k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(n)));
    k = std::clamp<std::size_t>(k, 1, n) - 1;
    std::nth_element(scratch_.begin(), scratch_.begin() + static_cast<std::ptrdiff_t>(k), scratch_.end());
    return static_cast<double>(scratch_[k]) / 1000.0;
  };
  p.p50_us = at(0.50);
  p.p99_us = at(0.99);
  p.p999_us = at(0.999);
  p.max_us = static_cast<double>(*std::max_element(scratch_.begin(), scratch_.end())) / 1000.0;
  return p;
}

LiveStats::Percentiles LiveStats::histogram_percentiles(const runtime::LatencyHistogram& h) {
  Percentiles p;
  p.samples = h.count();
  if (p.samples == 0) return p;
  auto us = [](std::chrono::nanoseconds d) { return static_cast<double>(d.count()) / 1000.0; };
  p.p50_us = us(h.percentile(50.0));
  p.p99_us = us(h.percentile(99.0));
  p.p999_us = us(h.percentile(99.9));
  p.max_us = us(h.max());
  return p;
}

}  // namespace pdr::app

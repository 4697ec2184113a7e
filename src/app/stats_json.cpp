#include "app/stats_json.hpp"

#include <cmath>
#include <sstream>
#include <type_traits>

#include "app/event_log.hpp"
#include "can/signal_codec.hpp"
#include "runtime/fault_latch.hpp"

namespace pdr::app {

namespace {

// Minimal JSON writer for the statistics (numbers, strings without control characters, objects).
class Json {
 public:
  Json& key(const std::string& k) {
    comma();
    out_ << '"' << k << "\": ";
    fresh_ = true;
    return *this;
  }
  Json& open() {
    comma();
    out_ << '{';
    fresh_ = true;
    return *this;
  }
  Json& close() {
    out_ << '}';
    fresh_ = false;
    return *this;
  }
  template <typename T>
  Json& value(T v) {
    if constexpr (std::is_convertible_v<T, std::string>) {
      return string(std::string(v));
    }
    comma();
    if constexpr (std::is_convertible_v<T, std::string>) {
    } else if constexpr (std::is_floating_point_v<T>) {
      if (std::isfinite(v)) out_ << v;
      else out_ << "null";
    } else if constexpr (std::is_same_v<T, bool>) {
      out_ << (v ? "true" : "false");
    } else {
      out_ << v;
    }
    fresh_ = false;
    return *this;
  }
  Json& string(const std::string& s) {
    comma();
    out_ << '"';
    for (char c : s) {
      if (c == '"' || c == '\\') out_ << '\\';
      out_ << c;
    }
    out_ << '"';
    fresh_ = false;
    return *this;
  }
  template <typename T>
  Json& field(const std::string& k, T v) {
    key(k);
    return value(v);
  }
  std::string str() const { return out_.str(); }

 private:
  void comma() {
    if (!fresh_ && !first_) out_ << ", ";
    first_ = false;
    fresh_ = false;
  }
  std::ostringstream out_;
  bool fresh_ = true;
  bool first_ = true;
};

void histogram_json(Json& j, const std::string& name, const runtime::LatencyHistogram& h) {
  const auto us = micros;
  j.key(name).open();
  j.field("samples", h.count());
  j.field("p50_us", us(h.percentile(50)));
  j.field("p99_us", us(h.percentile(99)));
  j.field("p99_9_us", us(h.percentile(99.9)));
  j.field("max_us", us(h.max()));
  j.field("over_10ms", h.overflow());
  j.close();
}

}  // namespace

std::string stats_json(const config::DaemonConfig& cfg, const runtime::ControlLoop& loop, const can::Bus& bus,
                       const RunSummary& sum) {
  const runtime::LoopStats& st = loop.stats();
  const can::BusStats& b = bus.stats();
  Json j;
  j.open();
  j.field("config", cfg.path.c_str());
  j.field("rate_hz", cfg.rate_hz);
  j.field("controller", std::string(control::to_string(cfg.controller.kind)).c_str());
  j.field("wall_s", sum.wall_s);
  j.key("realtime").open();
  j.field("sched_fifo", sum.rt.scheduler_fifo).field("priority", sum.rt.priority);
  j.field("memory_locked", sum.rt.memory_locked).field("affinity_set", sum.rt.affinity_set);
  j.field("warnings", sum.rt.warnings.size());
  j.close();
  j.field("cycles", st.cycles).field("overruns", st.overruns).field("skipped_cycles", st.skipped);
  j.field("exec_over_period", st.exec_over_period);
  histogram_json(j, "wake_latency", st.wake_latency);
  histogram_json(j, "exec_time", st.exec_time);
  j.field("steady_minor_page_faults", st.steady_minor_faults).field("steady_major_page_faults", st.steady_major_faults);
  j.key("faults").open();
  j.field("latched_at_exit", fault_list(loop.faults().bits()).c_str());
  for (std::size_t i = 0; i < runtime::kFaultCount; ++i)
    j.field(std::string(runtime::to_string(static_cast<runtime::Fault>(i))), st.fault_raised[i]);
  j.close();
  j.key("frames").open();
  j.field("rx", b.rx_frames).field("rx_error_frames", b.rx_error_frames);
  j.field("encoder_valid", st.encoder_frames).field("encoder_rejected", st.encoder_rejected);
  j.field("rejected", st.encoder_rejected + st.rx_discarded);
  j.key("rejected_by_reason").open();
  for (std::size_t i = 1; i < st.rejected_by_status.size(); ++i)
    if (st.rejected_by_status[i]) j.field(can::to_string(static_cast<can::CodecStatus>(i)), st.rejected_by_status[i]);
  j.close();
  j.field("foreign", st.foreign_frames).field("rx_discarded", st.rx_discarded);
  j.field("rx_kernel_dropped", b.rx_kernel_dropped).field("rx_faults", st.rx_faults);
  j.field("rx_enetdown", b.rx_enetdown).field("rx_enodev", b.rx_enodev);
  j.field("tx", b.tx_frames).field("valve_sent", st.valve_sent).field("sync_sent", st.sync_sent);
  j.field("tx_faults", st.tx_faults).field("tx_enobufs", b.tx_enobufs).field("tx_eagain", b.tx_eagain);
  j.field("tx_enetdown", b.tx_enetdown).field("tx_enodev", b.tx_enodev);
  j.field("reopens", b.reopens);
  j.close();
  j.key("reference").open();
  j.field("source", runtime::to_string(cfg.loop.reference.source));
  j.field("setpoint_valid", st.setpoint_frames).field("setpoint_rejected", st.setpoint_rejected);
  j.key("setpoint_rejected_by_reason").open();
  for (std::size_t i = 1; i < st.setpoint_rejected_by_status.size(); ++i)
    if (st.setpoint_rejected_by_status[i])
      j.field(can::to_string(static_cast<can::CodecStatus>(i)), st.setpoint_rejected_by_status[i]);
  j.close();
  j.field("setpoint_ignored", st.setpoint_ignored).field("setpoint_stale_events", st.setpoint_stale_events);
  j.field("commands_applied", st.commands_applied).field("commands_refused", st.commands_refused);
  j.field("disabled_cycles", st.disabled_cycles);
  j.close();
  j.key("safety").open();
  j.field("safe_cycles", st.safe_cycles).field("stale_events", st.stale_events).field("recoveries", st.recoveries);
  j.field("safe_sent_at_stop", st.safe_sent_at_stop).field("encode_failures", st.encode_failures);
  j.close();
  j.key("tuning").open();
  j.field("switches_started", st.tunings_started).field("published", sum.tunings_published);
  j.field("rejected", sum.tunings_rejected).field("reloads", sum.reloads).field("dropped", st.tunings_dropped);
  j.field("tau_s", loop.controller().tuning().tau_s).field("compensation", loop.controller().tuning().compensation);
  if (sum.f0_hz) j.field("f0_hz", *sum.f0_hz);
  j.close();
  j.key("telemetry").open();
  j.field("records_dropped", st.records_dropped).field("events_dropped", st.events_dropped);
  j.field("retuner_events_dropped", sum.retuner_events_dropped);
  j.close();
  j.close();
  return j.str() + "\n";
}

}  // namespace pdr::app

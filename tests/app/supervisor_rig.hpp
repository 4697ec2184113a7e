#pragma once
/// @file
/// Test support for the supervisor's duties: a daemon config (example (c), over a FakeBus instead of
/// the configured transport), the RT loop built from it (not running: the tests call run_cycle or
/// push records), and the Supervisor serving them without a signalfd or a NOTIFY_SOCKET. Logging is
/// off (the tests check state, not log text).

#include <spdlog/spdlog.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "app/daemon.hpp"
#include "app/sd_notify.hpp"
#include "app/supervisor.hpp"
#include "can/fake_bus.hpp"
#include "config/daemon_config.hpp"
#include "runtime/control_loop.hpp"

namespace pdr::test {

inline std::string daemon_yaml(const std::string& kind, const std::string& tau, int rate_hz = 250,
                               const std::string& reference = "{value: 0.8}",
                               const std::string& control = "{enabled: false}") {
  return "loop: {rate_hz: " + std::to_string(rate_hz) +
         "}\n"
         "realtime: {enabled: false}\n"
         "bus: {transport: udp, udp: {local: \"127.0.0.1:1\", peer: \"127.0.0.1:2\"}}\n"
         "model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}\n"
         "reference: " + reference + "\n"
         "controller: {kind: " + kind + ", lambda: 0.5, tau_s: " + tau + ", output_limits: [-10, 10]}\n"
         "telemetry: {cycle_ring: 16384, event_ring: 1024}\n"
         "control: " + control + "\n";
}

struct SupervisorRig {
  explicit SupervisorRig(const std::string& kind = "proposed", const std::string& tau = "auto", int rate_hz = 250)
      : SupervisorRig(FromYaml{}, daemon_yaml(kind, tau, rate_hz)) {}
  /// From a whole daemon YAML (daemon_yaml with another reference or control section).
  struct FromYaml {};
  SupervisorRig(FromYaml, const std::string& yaml)
      : config(config::parse_daemon_config(yaml, "test.yaml")),
        bus(can::FakeBus::Config{.rx_capacity = 256, .tx_capacity = 1024, .cycle_period = config.loop.period}),
        telemetry(config.telemetry.cycle_ring, config.telemetry.event_ring),
        commands(64),
        loop(config.loop, config.controller, bus, telemetry, tunings, &commands) {
    spdlog::set_level(spdlog::level::off);
    supervisor = std::make_unique<app::Supervisor>(
        config, options, app::Supervisor::Io{loop, bus, telemetry, tunings, notifier, -1, &commands});
  }

  config::DaemonConfig config;
  app::RunOptions options;
  can::FakeBus bus;
  runtime::Telemetry telemetry;
  runtime::ParamMailbox<runtime::TuningRequest> tunings;
  app::SdNotifier notifier;  // disabled: no NOTIFY_SOCKET
  runtime::SpscQueue<runtime::OperatorCommand> commands;
  runtime::ControlLoop loop;
  std::unique_ptr<app::Supervisor> supervisor;
};

}  // namespace pdr::test

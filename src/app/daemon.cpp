#include "app/daemon.hpp"

#include <pthread.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <cerrno>
#include <cmath>
#include <memory>
#include <system_error>
#include <vector>

#include "app/rt_thread.hpp"
#include "app/sd_notify.hpp"
#include "app/supervisor.hpp"
#include "can/bus_settings.hpp"
#include "common/format.hpp"
#include "runtime/control_loop.hpp"
#include "runtime/param_mailbox.hpp"
#include "runtime/telemetry.hpp"

namespace pdr::app {

namespace {

/// Operator commands in flight to the RT loop (it applies up to ControlLoop::kCommandsPerCycle a
/// cycle; the control socket answers "busy" when the queue is full).
constexpr std::size_t kCommandQueue = 64;
/// The CANopen master's queues, each way.
constexpr std::size_t kCanopenQueue = 1024;

// Blocks the daemon's signals in this thread (and so in every thread started after: the RT thread
// never sees one) and returns a signalfd for them; closed at scope exit.
class SignalFd {
 public:
  SignalFd() {
    sigset_t set;
    sigemptyset(&set);
    for (int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&set, s);
    if (const int err = pthread_sigmask(SIG_BLOCK, &set, nullptr); err != 0)
      throw std::system_error(err, std::generic_category(), "pthread_sigmask");
    fd_ = signalfd(-1, &set, SFD_NONBLOCK | SFD_CLOEXEC);
    if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "signalfd");
  }
  ~SignalFd() { ::close(fd_); }
  SignalFd(const SignalFd&) = delete;
  SignalFd& operator=(const SignalFd&) = delete;
  int fd() const noexcept { return fd_; }

 private:
  int fd_ = -1;
};

}  // namespace

int run_daemon(const config::DaemonConfig& cfg, const RunOptions& opt) {
  const SignalFd signals;
  SdNotifier notifier = SdNotifier::from_environment();

  // Everything the RT thread touches is allocated here, before it starts (and before mlockall).
  // The kernel filter lets in exactly the frames the loop reads: the encoder's and the PLC's set-point.
  std::vector<can::CanId> rx_ids = {cfg.loop.frames.encoder.can_id()};
  if (cfg.loop.frames.setpoint) rx_ids.push_back(cfg.loop.frames.setpoint->value.can_id());
  // With CANopen also the nodes' heartbeats, EMCY and SDO replies, and the valve's status PDO.
  if (cfg.canopen.enabled) {
    for (canopen::NodeId n : {cfg.canopen.encoder.node, cfg.canopen.valve.node})
      for (std::uint32_t base : {canopen::kHeartbeatBase, canopen::kEmcyBase, canopen::kSdoResponseBase})
        rx_ids.push_back(can::CanId{base + n, false});
    if (cfg.loop.frames.valve_status) rx_ids.push_back(cfg.loop.frames.valve_status->spool.can_id());
  }
  std::unique_ptr<can::Bus> bus = can::make_bus(cfg.bus, rx_ids);
  runtime::Telemetry telemetry(cfg.telemetry.cycle_ring, cfg.telemetry.event_ring);
  runtime::ParamMailbox<runtime::TuningRequest> tunings;
  runtime::SpscQueue<runtime::OperatorCommand> commands(kCommandQueue);
  // The CANopen master's frames in and out (a boot script is a few dozen frames; the nodes'
  // heartbeats come every few tens of ms).
  runtime::SpscQueue<can_frame> canopen_tx(kCanopenQueue);
  runtime::SpscQueue<runtime::ServiceFrame> canopen_rx(kCanopenQueue);
  const runtime::CanopenQueues canopen{canopen_tx, canopen_rx};
  runtime::ControlLoop loop(cfg.loop, cfg.controller, *bus, telemetry, tunings, &commands, &canopen);
  const control::Controller::Summary& design = loop.controller().summary();
  spdlog::info("pdrd: {} controller at {} Hz on {}; model {}", control::to_string(cfg.controller.kind), cfg.rate_hz,
               can::describe(cfg.bus), design.model);
  spdlog::info("pdrd: C = {}; M = {}; tau = {}", design.c, design.m,
               std::isnan(cfg.controller.tau_s) ? std::string("auto (retuner)") : format_number(cfg.controller.tau_s) + " s");

  Supervisor supervisor(cfg, opt,
                        Supervisor::Io{loop, *bus, telemetry, tunings, notifier, signals.fd(), &commands,
                                       cfg.canopen.enabled ? &canopen : nullptr});
  RtThread rt(loop, cfg.realtime, static_cast<std::uint64_t>(std::llround(opt.duration_s * cfg.rate_hz)));
  return supervisor.run(rt);
}

}  // namespace pdr::app

#include "can/bus_settings.hpp"

namespace pdr::can {

const char* check(const FrameLayout& layout) noexcept {
  if (validate(layout.sync) != CodecStatus::Ok) return "sync: invalid id or DLC";
  if (validate(layout.encoder) != CodecStatus::Ok) return "encoder: invalid layout";
  if (validate(layout.valve) != CodecStatus::Ok) return "valve: invalid layout";
  const CanId sync = layout.sync.can_id();
  const CanId encoder = layout.encoder.can_id();
  const CanId valve = layout.valve.spool.can_id();
  if (sync == encoder || sync == valve || encoder == valve) return "sync, encoder and valve need distinct ids";
  if (layout.setpoint) {
    if (validate(*layout.setpoint) != CodecStatus::Ok) return "setpoint: invalid layout";
    const CanId sp = layout.setpoint->value.can_id();
    if (sp == sync || sp == encoder || sp == valve) return "the set-point needs an id of its own (not sync, encoder or valve)";
  }
  if (layout.valve_status) {
    if (validate(*layout.valve_status) != CodecStatus::Ok) return "valve_status: invalid layout";
    const CanId vs = layout.valve_status->spool.can_id();
    if (vs == sync || vs == encoder || vs == valve || (layout.setpoint && vs == layout.setpoint->value.can_id()))
      return "the valve status needs an id of its own (not sync, encoder, valve or set-point)";
  }
  return nullptr;
}

std::string describe(const BusSettings& settings) {
  if (settings.transport == Transport::SocketCan) return "socketcan " + settings.socketcan.interface;
  return "udp " + settings.udp.local_address + ":" + std::to_string(settings.udp.local_port) + " -> " +
         (settings.udp.peer_address.empty() ? std::string("(first sender)")
                                            : settings.udp.peer_address + ":" + std::to_string(settings.udp.peer_port));
}

std::unique_ptr<Bus> make_bus(const BusSettings& settings, std::span<const CanId> rx_ids) {
  if (settings.transport == Transport::SocketCan) {
    SocketCanBus::Config c = settings.socketcan;
    c.rx_ids.assign(rx_ids.begin(), rx_ids.end());
    return std::make_unique<SocketCanBus>(std::move(c));
  }
  return std::make_unique<UdpBus>(settings.udp);
}

}  // namespace pdr::can

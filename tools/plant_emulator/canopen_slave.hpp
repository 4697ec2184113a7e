#pragma once
/// @file
/// CanopenSlave: one CiA 301 slave as pdr-plant emulates it — an object dictionary of integer
/// objects, the NMT state machine, an expedited SDO server, a heartbeat producer (0x1017) and
/// consumer (0x1016:01), EMCY, and up to four RPDOs and TPDOs whose communication and mapping
/// objects (0x1400/0x1600, 0x1800/0x1A00) the master writes:
///
///   power_on() / NMT reset node / reset communication → boot-up (0x700+id [00]) → PRE-OPERATIONAL;
///   reset communication restores 0x1000..0x1FFF to their defaults, reset node every object
///   NMT start → OPERATIONAL (PDOs flow), stop → STOPPED, enter pre-operational → PRE-OPERATIONAL
///   SDO (any state but STOPPED): expedited upload/download; a write to a mapping entry while its PDO
///   is valid (COB-ID bit 31 clear) or its count is not 0 → abort 0x06010000 (CiA 301's order is
///   disable, count 0, entries, count); an entry of an object that does not exist or cannot be mapped
///   → 0x06040041; a count whose entries exceed 64 bits → 0x06040042; a read-only object → 0x06010002
///   RPDO (OPERATIONAL): DLC shorter than the mapping → ignored, EMCY 0x8210; longer → applied, EMCY
///   0x8220; type 255 (or 254) applied on reception, 1..240 at the next SYNC
///   TPDO (OPERATIONAL): types 1..240 on every n-th SYNC; 254/255 every event timer (0x18xx:05) ms
///
/// The profile (CiA 406 encoder, CiA 408 valve: canopen_profiles.hpp) adds its objects and
/// default mappings and reads/writes the application objects. Time is the emulator's plant time.
/// No allocation after construction (the dictionary is a fixed array). Not thread-safe.

#include <linux/can.h>

#include <array>
#include <cstdint>
#include <optional>

#include "can/bus.hpp"
#include "canopen/emcy.hpp"
#include "canopen/nmt.hpp"
#include "canopen/sdo.hpp"

namespace pdr::plant_emulator {

/// One integer object of the dictionary.
struct OdEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint8_t size = 4;       ///< bytes: 1, 2 or 4
  bool writable = true;
  bool mappable = false;
  std::uint32_t value = 0;
  std::uint32_t default_value = 0;
};

class CanopenSlave {
 public:
  static constexpr std::size_t kMaxObjects = 160;
  static constexpr int kPdos = 4;

  /// What on_frame() did that the profile acts on.
  enum class Event : std::uint8_t {
    None,
    RpdoApplied,  ///< mapped objects were written by an RPDO (or a buffered one at SYNC)
    Sync,         ///< a SYNC arrived (the TPDOs due were sent after the profile's update)
    Reset,        ///< an NMT reset: the profile re-initialises its state
    Started,      ///< NMT start
  };

  /// `device_type`: 0x1000; identity 0x1018:01..04.
  CanopenSlave(canopen::NodeId node, std::uint32_t device_type, std::uint32_t vendor, std::uint32_t product,
               std::uint32_t revision);

  /// Adds an object (construction time: the profile's). @throws std::length_error when full,
  /// std::invalid_argument for a duplicate or a size other than 1, 2, 4.
  void add(const OdEntry& e);
  /// The object, or nullptr.
  OdEntry* find(std::uint16_t index, std::uint8_t sub) noexcept;
  const OdEntry* find(std::uint16_t index, std::uint8_t sub) const noexcept;
  /// Value of an object that exists (0 otherwise).
  std::uint32_t get(std::uint16_t index, std::uint8_t sub) const noexcept;
  /// Sets an application object (the profile's outputs, e.g. the position); false if absent.
  bool set(std::uint16_t index, std::uint8_t sub, std::uint32_t value) noexcept;

  /// Power-on (or a reset node): every object to its default, boot-up, PRE-OPERATIONAL.
  void power_on(can::Bus& bus, double t_s) noexcept;
  /// One received frame. SYNC: `before_tpdo` runs (the profile updates its objects), then the due
  /// TPDOs go out. RT-safe: wait-free.
  template <class F>
  Event on_frame(const can_frame& frame, double t_s, can::Bus& bus, F&& before_tpdo) noexcept;
  /// Heartbeat producer, event-timer TPDOs, the consumer of the master's heartbeat. Call every
  /// plant step. RT-safe: wait-free.
  void tick(double t_s, can::Bus& bus) noexcept;
  /// True once the master's heartbeat (0x1016:01) came late: cleared by its next heartbeat.
  bool master_heartbeat_lost() const noexcept { return master_lost_; }
  /// Counts each loss (transition).
  std::uint64_t master_losses() const noexcept { return master_losses_; }
  /// Sends an EMCY (and keeps it as the last one). RT-safe: wait-free.
  void emergency(can::Bus& bus, std::uint16_t code, std::uint8_t error_register) noexcept;

  // Fault injection (pdr-plant's control commands).
  void set_heartbeat_silenced(bool silenced) noexcept { heartbeat_silenced_ = silenced; }
  /// SDO writes to this object are aborted with `code` until cleared (code 0).
  void refuse_writes(canopen::ObjectAddress at, std::uint32_t code) noexcept {
    refused_ = at;
    refuse_code_ = code;
  }

  canopen::NodeId node() const noexcept { return node_; }
  canopen::NmtState state() const noexcept { return state_; }
  bool operational() const noexcept { return state_ == canopen::NmtState::Operational; }

  struct Counters {
    std::uint64_t sdo_requests = 0, sdo_aborts_sent = 0, rpdos = 0, rpdos_short = 0, rpdos_long = 0;
    std::uint64_t tpdos = 0, heartbeats = 0, emergencies = 0, nmt = 0, boot_ups = 0;
  };
  const Counters& counters() const noexcept { return counters_; }

 private:
  struct Pdo {
    bool pending = false;  ///< RPDO type 1..240: data waiting for the next SYNC
    can_frame data{};
    int sync_count = 0;           ///< TPDO: SYNCs since the last send
    double next_event_s = 0.0;    ///< TPDO: the event timer's next send
  };

  void defaults(bool communication_only) noexcept;
  void send(can::Bus& bus, const can_frame& f) noexcept;
  void boot_up(can::Bus& bus, double t_s) noexcept;
  void on_nmt(const can_frame& f, double t_s, can::Bus& bus, Event& ev) noexcept;
  void on_sdo(const can_frame& f, can::Bus& bus) noexcept;
  std::uint32_t check_write(const OdEntry& e, canopen::ObjectAddress at, std::uint32_t value) const noexcept;
  bool apply_rpdo(int n, const can_frame& f, can::Bus& bus) noexcept;
  void send_tpdo(int n, can::Bus& bus) noexcept;
  int rpdo_of(const can_frame& f) const noexcept;
  unsigned mapped_bits(std::uint16_t mapping_index) const noexcept;

  canopen::NodeId node_;
  std::array<OdEntry, kMaxObjects> od_{};
  std::size_t size_ = 0;
  canopen::NmtState state_ = canopen::NmtState::BootUp;
  std::array<Pdo, kPdos> rpdo_{}, tpdo_{};
  double next_heartbeat_s_ = 0.0;
  double master_last_s_ = -1.0;  ///< the master's last heartbeat (-1: none yet: not monitored)
  bool master_lost_ = false;
  std::uint64_t master_losses_ = 0;
  bool heartbeat_silenced_ = false;
  canopen::ObjectAddress refused_{};
  std::uint32_t refuse_code_ = 0;
  Counters counters_;
};

template <class F>
CanopenSlave::Event CanopenSlave::on_frame(const can_frame& frame, double t_s, can::Bus& bus, F&& before_tpdo) noexcept {
  Event ev = Event::None;
  if ((frame.can_id & (CAN_EFF_FLAG | CAN_ERR_FLAG | CAN_RTR_FLAG)) != 0) return ev;
  const std::uint32_t id = frame.can_id & CAN_SFF_MASK;
  if (id == canopen::kNmtCobId) {
    on_nmt(frame, t_s, bus, ev);
    return ev;
  }
  if (state_ == canopen::NmtState::Stopped) return ev;  // only NMT and error control while stopped
  if (id == canopen::kSdoRequestBase + node_) {
    on_sdo(frame, bus);
    return ev;
  }
  // The master's heartbeat, when 0x1016:01 names a node.
  const std::uint32_t consumer = get(0x1016, 1);
  if (consumer != 0 && id == canopen::kHeartbeatBase + ((consumer >> 16) & 0x7F)) {
    master_last_s_ = t_s;
    master_lost_ = false;
    return ev;
  }
  if (id == canopen::kSyncCobId && frame.len == 0) {
    if (!operational()) return ev;
    for (int n = 0; n < kPdos; ++n)
      if (rpdo_[n].pending) {
        rpdo_[n].pending = false;
        if (apply_rpdo(n, rpdo_[n].data, bus)) ev = Event::RpdoApplied;
      }
    before_tpdo();
    for (int n = 0; n < kPdos; ++n) {
      const std::uint32_t cob = get(static_cast<std::uint16_t>(0x1800 + n), 1);
      const std::uint32_t type = get(static_cast<std::uint16_t>(0x1800 + n), 2);
      if ((cob & 0x80000000U) != 0 || type == 0 || type > 240) continue;
      if (++tpdo_[n].sync_count >= static_cast<int>(type)) {
        tpdo_[n].sync_count = 0;
        send_tpdo(n, bus);
      }
    }
    return ev == Event::None ? Event::Sync : ev;
  }
  if (!operational()) return ev;
  if (const int n = rpdo_of(frame); n >= 0) {
    const std::uint32_t type = get(static_cast<std::uint16_t>(0x1400 + n), 2);
    if (type >= 1 && type <= 240) {
      rpdo_[n].pending = true;
      rpdo_[n].data = frame;
    } else if (apply_rpdo(n, frame, bus)) {
      ev = Event::RpdoApplied;
    }
  }
  return ev;
}

}  // namespace pdr::plant_emulator

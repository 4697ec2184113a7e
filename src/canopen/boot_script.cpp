#include "canopen/boot_script.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pdr::canopen {

namespace {

using K = BootStep::Kind;
using C = BootStep::Check;

constexpr std::uint32_t kPdoDisabled = 1U << 31;  ///< COB-ID bit 31: PDO not valid
constexpr std::uint32_t kNoRtr = 1U << 30;         ///< COB-ID bit 30 (TPDO: no RTR allowed); ignored on read-back
constexpr std::uint32_t kExtendedId = 1U << 29;    ///< COB-ID bit 29: 29-bit CAN-ID
constexpr std::uint8_t kSyncEvery = 1;             ///< transmission type: every SYNC

/// One signal of a frame and the object it maps to.
struct Mapped {
  const can::SignalSpec* spec;
  ObjectAddress object;
  const char* name;
};

std::uint32_t cob_id(const can::SignalSpec& s) noexcept { return s.id | (s.extended ? kExtendedId : 0U); }

std::uint32_t entry(ObjectAddress at, unsigned bits) noexcept {
  return static_cast<std::uint32_t>(at.index) << 16 | static_cast<std::uint32_t>(at.sub) << 8 | bits;
}

/// The mapping entries of a frame: its signals in byte order, gaps and the tail up to `dlc` filled
/// with dummy entries (UNSIGNED32/16/8 = index 0x0007/0x0006/0x0005).
std::vector<std::uint32_t> mapping(std::vector<Mapped> signals, std::uint8_t dlc, const std::string& pdo) {
  std::sort(signals.begin(), signals.end(),
            [](const Mapped& a, const Mapped& b) { return a.spec->byte_offset < b.spec->byte_offset; });
  std::vector<std::uint32_t> out;
  auto pad = [&](unsigned from, unsigned to) {
    while (from < to) {
      const unsigned gap = to - from;
      const unsigned bytes = gap >= 4 ? 4 : gap >= 2 ? 2 : 1;
      out.push_back(entry({static_cast<std::uint16_t>(bytes == 4 ? 0x0007 : bytes == 2 ? 0x0006 : 0x0005), 0},
                          8 * bytes));
      from += bytes;
    }
  };
  unsigned at = 0;
  for (const Mapped& m : signals) {
    if (m.spec->byte_order != can::ByteOrder::Little)
      throw std::invalid_argument(pdo + ": " + m.name + " is big-endian; CANopen PDOs are little-endian");
    if (m.spec->byte_offset < at)
      throw std::invalid_argument(pdo + ": " + m.name + " overlaps the signal before it");
    pad(at, m.spec->byte_offset);
    out.push_back(entry(m.object, 8U * m.spec->length_bytes));
    at = m.spec->end_byte();
  }
  pad(at, std::max<unsigned>(at, dlc));
  if (out.size() > 8) throw std::invalid_argument(pdo + ": more than 8 mapping entries");
  return out;
}

void check_pdo_number(int n, const std::string& key) {
  if (n < 1 || n > 512) throw std::invalid_argument(key + " " + std::to_string(n) + " outside 1..512");
}

/// The writes that (re)map one PDO, in CiA 301's order.
void remap(std::vector<BootStep>& script, const std::string& pdo, std::uint16_t comm, std::uint16_t map,
           std::uint32_t cob, std::uint8_t transmission, const std::vector<std::uint32_t>& entries) {
  script.push_back({.kind = K::Write, .at = {comm, 1}, .value = cob | kPdoDisabled, .size = 4,
                    .what = pdo + " disable"});
  script.push_back({.kind = K::Write, .at = {map, 0}, .value = 0, .size = 1, .what = pdo + " mapping count 0"});
  for (std::size_t i = 0; i < entries.size(); ++i)
    script.push_back({.kind = K::Write, .at = {map, static_cast<std::uint8_t>(i + 1)}, .value = entries[i],
                      .size = 4, .check = C::Equal, .what = pdo + " mapping entry " + std::to_string(i + 1)});
  script.push_back({.kind = K::Write, .at = {map, 0}, .value = static_cast<std::uint32_t>(entries.size()), .size = 1,
                    .check = C::Equal, .what = pdo + " mapping count"});
  script.push_back({.kind = K::Write, .at = {comm, 2}, .value = transmission, .size = 1, .check = C::Equal,
                    .what = pdo + " transmission type"});
  script.push_back({.kind = K::Write, .at = {comm, 1}, .value = cob, .size = 4, .check = C::Equal,
                    .mask = ~kNoRtr, .what = pdo + " enable"});
}

/// Reset, device type and identity: the checks before anything is written.
void identify(std::vector<BootStep>& script, const NodeSettings& n, std::uint32_t profile_number) {
  script.push_back({.kind = K::ResetCommunication, .what = "reset communication"});
  if (n.device_type != 0) {
    script.push_back({.kind = K::Read, .at = {0x1000, 0}, .value = n.device_type, .check = C::Equal,
                      .what = "device type"});
  } else if (profile_number != 0) {
    script.push_back({.kind = K::Read, .at = {0x1000, 0}, .value = profile_number, .check = C::Equal, .mask = 0xFFFF,
                      .what = "device type (profile CiA " + std::to_string(profile_number) + ")"});
  }
  const std::pair<std::uint32_t, const char*> identity[] = {
      {n.vendor_id, "vendor id"}, {n.product_code, "product code"}, {n.revision, "revision number"}};
  for (std::uint8_t sub = 1; sub <= 3; ++sub)
    if (identity[sub - 1].first != 0)
      script.push_back({.kind = K::Read, .at = {0x1018, sub}, .value = identity[sub - 1].first, .check = C::Equal,
                        .what = identity[sub - 1].second});
}

void heartbeat(std::vector<BootStep>& script, const NodeSettings& n) {
  script.push_back({.kind = K::Write, .at = {0x1017, 0}, .value = static_cast<std::uint32_t>(n.heartbeat_producer.count()),
                    .size = 2, .check = C::Equal, .what = "heartbeat producer time (ms)"});
}

/// The config's extra writes, NMT start.
void finish(std::vector<BootStep>& script, const NodeSettings& n) {
  for (const SdoWrite& w : n.sdo)
    script.push_back({.kind = K::Write, .at = w.at, .value = w.value, .size = w.size,
                      .check = w.verify ? C::Equal : C::None, .what = "configured write"});
  script.push_back({.kind = K::Start, .what = "start"});
}

/// A node its vendor's tool configured: reset, its device type if one is given, heartbeat, start.
std::vector<BootStep> raw_script(const NodeSettings& n) {
  std::vector<BootStep> script;
  identify(script, n, 0);
  heartbeat(script, n);
  finish(script, n);
  return script;
}

}  // namespace

const char* to_string(DeviceProfile p) noexcept {
  switch (p) {
    case DeviceProfile::Cia406: return "cia406";
    case DeviceProfile::Cia408: return "cia408";
    case DeviceProfile::Raw: return "raw";
  }
  return "unknown";
}

BootSettings boot_settings(const NodeSettings& n) noexcept {
  return {.node = n.node, .boot_timeout = n.boot_timeout, .boot_retries = n.boot_retries,
          .sdo_timeout = n.sdo_timeout, .sdo_retries = n.sdo_retries};
}

std::vector<BootStep> encoder_script(const MasterSettings& master, const can::EncoderLayout& frame) {
  const NodeSettings& n = master.encoder;
  if (n.profile == DeviceProfile::Raw) return raw_script(n);
  std::vector<BootStep> script;
  if (n.profile != DeviceProfile::Cia406) throw std::invalid_argument("canopen.nodes.encoder: profile must be cia406 or raw");
  identify(script, n, 406);
  script.push_back({.kind = K::Read, .at = {0x6001, 0}, .value = n.resolution,
                    .check = n.resolution != 0 ? C::Equal : C::None, .what = "measuring units per revolution"});
  if (n.check_total_range && n.total_range != 0 && n.total_range <= 0xFFFFFFFFULL) {
    // 0x6002 is UNSIGNED32: it cannot hold a range of 2^32 (a counter that wraps with its field), which
    // is therefore not checked.
    script.push_back({.kind = K::Read, .at = {0x6002, 0}, .value = static_cast<std::uint32_t>(n.total_range),
                      .check = C::Equal, .what = "total measuring range"});
  }
  check_pdo_number(n.tpdo, "canopen.nodes.encoder.tpdo");
  const std::string pdo = "TPDO" + std::to_string(n.tpdo);
  std::vector<Mapped> signals = {{&frame.position, {0x6004, 0}, "position"}};
  if (frame.velocity_in_frame) signals.push_back({&frame.velocity, {0x6030, 1}, "velocity"});
  const auto entries = mapping(std::move(signals), frame.dlc, pdo);
  remap(script, pdo, static_cast<std::uint16_t>(0x1800 + n.tpdo - 1), static_cast<std::uint16_t>(0x1A00 + n.tpdo - 1),
        cob_id(frame.position), kSyncEvery, entries);
  heartbeat(script, n);
  finish(script, n);
  return script;
}

std::vector<BootStep> valve_script(const MasterSettings& master, const can::ValveLayout& command,
                                   const can::ValveLayout& status, SpoolRange spool) {
  const NodeSettings& n = master.valve;
  if (n.profile == DeviceProfile::Raw) return raw_script(n);
  std::vector<BootStep> script;
  if (n.profile != DeviceProfile::Cia408) throw std::invalid_argument("canopen.nodes.valve: profile must be cia408 or raw");
  if (n.rpdo_transmission == 0 || (n.rpdo_transmission > 240 && n.rpdo_transmission != 255))
    throw std::invalid_argument("canopen.nodes.valve.rpdo_transmission " + std::to_string(n.rpdo_transmission) +
                                " is not 1..240 or 255");
  identify(script, n, 408);
  // 100 % of spool in counts, as pdrd's spool scale assumes it (16384 at the default 100/16384 % per count).
  const double full = 100.0 / command.spool.scale;
  if (!(std::abs(full - std::round(full)) < 1e-6 && std::abs(full) <= 32767))
    throw std::invalid_argument("frames.valve.spool.scale: 100 % is " + std::to_string(full) +
                                " counts, not an INT16 count the valve's reference value 0x6311:01 can hold");
  script.push_back({.kind = K::Read, .at = {0x6311, 1}, .value = static_cast<std::uint32_t>(std::lround(full)) & 0xFFFF,
                    .check = C::Equal, .mask = 0xFFFF, .what = "spool reference value (100 %)"});
  script.push_back({.kind = K::Read, .at = {0x6320, 1}, .size = 2, .check = C::AtLeast, .bound = spool.hi,
                    .what = "spool upper limit"});
  script.push_back({.kind = K::Read, .at = {0x6321, 1}, .size = 2, .check = C::AtMost, .bound = spool.lo,
                    .what = "spool lower limit"});
  script.push_back({.kind = K::Write, .at = {0x6042, 0}, .value = 1, .size = 1, .check = C::Equal,
                    .what = "device mode: set-point via bus"});
  check_pdo_number(n.rpdo, "canopen.nodes.valve.rpdo");
  check_pdo_number(n.tpdo, "canopen.nodes.valve.tpdo");
  const std::string rpdo = "RPDO" + std::to_string(n.rpdo), tpdo = "TPDO" + std::to_string(n.tpdo);
  remap(script, rpdo, static_cast<std::uint16_t>(0x1400 + n.rpdo - 1), static_cast<std::uint16_t>(0x1600 + n.rpdo - 1),
        cob_id(command.spool), n.rpdo_transmission,
        mapping({{&command.control_word, {0x6040, 0}, "control word"}, {&command.spool, {0x6300, 1}, "spool set-point"}},
                command.dlc, rpdo));
  remap(script, tpdo, static_cast<std::uint16_t>(0x1800 + n.tpdo - 1), static_cast<std::uint16_t>(0x1A00 + n.tpdo - 1),
        cob_id(status.spool), kSyncEvery,
        mapping({{&status.control_word, {0x6041, 0}, "status word"}, {&status.spool, {0x6301, 1}, "actual spool"}},
                status.dlc, tpdo));
  heartbeat(script, n);
  const std::uint32_t consumer = static_cast<std::uint32_t>(master.node) << 16 |
                                 static_cast<std::uint32_t>(n.master_heartbeat_timeout.count() & 0xFFFF);
  script.push_back({.kind = K::Write, .at = {0x1016, 1}, .value = consumer, .size = 4, .check = C::Equal,
                    .what = "consumer of pdrd's heartbeat (node, ms)"});
  finish(script, n);
  return script;
}

}  // namespace pdr::canopen

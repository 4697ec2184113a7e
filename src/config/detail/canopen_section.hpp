#pragma once
/// @file
/// The `canopen:` section of pdrd.yaml → canopen::MasterSettings (keys after ros2_canopen's bus.yml
/// where they fit, with the unit in every name). Private to src/config. Non-RT.
///
///   canopen:
///     enabled: true                  # false (the default): raw mode, no NMT/SDO/heartbeat
///     node_id: 1                     # pdrd's own node id: its heartbeat is 0x700 + node_id
///     heartbeat_producer_ms: 50      # pdrd's heartbeat period
///     nodes:
///       encoder: {node_id: 0x10, profile: cia406 | raw, device_type: 0x00020196, vendor_id: …,
///                 product_code: …, revision_number: …, boot_timeout_ms: 2000, boot_retries: 2,
///                 sdo_timeout_ms: 100, sdo_retries: 3, heartbeat_producer_ms: 50,
///                 heartbeat_consumer_ms: 150, tpdo: 1, resolution: 4096,
///                 total_range: 16777216,               # 0x6002, checked at boot (where the position wraps)
///                 check_total_range: true,             # false: an encoder without 0x6002 (class C1)
///                 speed: steps_per_s | steps_per_ms,   # 0x6030:01; sets frames.encoder.velocity.scale
///                 speed: position,                     # or: 0x6004 differentiated (no velocity in the frame),
///                 speed_filter_ms: 10, max_speed_rad_s: 100,   # with these two (and total_range)
///                 sdo: [{index: 0x6000, sub_index: 0, value: 4, size: 2, verify: true}]}
///       valve:   {node_id: 0x20, profile: cia408 | raw, …the same…, rpdo: 1, tpdo: 1,
///                 rpdo_transmission: 255, master_heartbeat_timeout_ms: 150, safe_state: disabled | hold,
///                 fault_reset: manual | auto, fault_reset_delay_ms: 1000, fault_reset_max: 3}
///
/// Every error is a ConfigError naming key, value, allowed range and file:line.

#include "canopen/boot_script.hpp"
#include "config/detail/yaml_reader.hpp"

namespace pdr::config::detail {

/// How the encoder gives its speed (canopen.nodes.encoder.speed): its speed object 0x6030:01 in
/// steps/s or steps/ms, or none (Position: pdrd differentiates the position 0x6004).
enum class EncoderSpeedUnit : std::uint8_t { None, StepsPerS, StepsPerMs, Position };

/// What parse_canopen() read besides the settings.
struct CanopenSection {
  canopen::MasterSettings master;
  EncoderSpeedUnit speed = EncoderSpeedUnit::None;  ///< None: frames.encoder.velocity.scale as given
  double speed_filter_s = 0.0;    ///< Position: the filter's time constant T_f (speed_filter_ms)
  double max_speed_rad_s = 0.0;   ///< Position: a larger difference is a rejected frame
};

/// Parses `canopen` (ts_s: the loop period, the floor of every heartbeat time). @throws ConfigError.
CanopenSection parse_canopen(const Loader& ld, const Field& f, double ts_s);

}  // namespace pdr::config::detail

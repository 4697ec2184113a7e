# pdrd as the CANopen master of a CiA 406 encoder (node 0x10) and a CiA 408 valve (node 0x20) on
# can0 at 500 kbit/s (docs/canopen.md). pdrd resets both nodes, checks their device type, the
# encoder's resolution and the valve's reference value and limits, remaps their PDOs to the frames
# below, sets their heartbeats and the valve's consumer of pdrd's heartbeat, starts them, and walks
# the valve to DEVICE_MODE_ACTIVE before it controls.
description: "manipulator rotation axis, CiA 406 encoder + CiA 408 valve booted by pdrd"
loop: {rate_hz: 500}          # 500 Hz: 5 frames per cycle stay under 50 % of 500 kbit/s
realtime: {enabled: true, priority: 80, lock_memory: true, require_realtime: false}
bus: {transport: socketcan, interface: can0, bitrate_bps: 500000}
model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
reference: {value: 0.8, rate_limit_per_s: 0.5}
controller:
  kind: proposed
  lambda: 0.5
  tau_s: 3.5136
  lowpass_time_constant_s: 0.2
  output_limits: [-10, 10]
valve: {full_scale_units: 10, safe_percent: 0}
safety: {encoder_timeout_ms: 50, recovery_cycles: 20}
frames:
  encoder: {id: 0x190}        # TPDO1: 0x6004 position int32, 0x6030:01 speed int32 (steps/s)
  valve: {id: 0x220}          # RPDO1: 0x6040 control word, 0x6300:01 spool set-point
  valve_status: {id: 0x1A0}   # TPDO1: 0x6041 status word, 0x6301:01 actual spool
canopen:
  node_id: 1
  heartbeat_producer_ms: 50
  nodes:
    encoder:
      node_id: 0x10
      profile: cia406
      resolution: 4096            # 0x6001, checked at boot
      speed: steps_per_s          # 0x6030:01 as this encoder's manual gives it
      # An encoder without a speed object: pdrd maps 0x6004 alone and differentiates it; its lag
      # (about speed_filter_ms) belongs in model.dead_time_s (docs/canopen.md).
      #   total_range: 16777216     # 0x6002, checked at boot: where the position wraps
      #   speed: position
      #   speed_filter_ms: 10
      #   max_speed_rad_s: 20       # a faster difference is a corrupt position: the frame is refused
      heartbeat_producer_ms: 50
      heartbeat_consumer_ms: 150
      boot_timeout_ms: 2000
      sdo_timeout_ms: 100
      sdo_retries: 3
    valve:
      node_id: 0x20
      profile: cia408
      rpdo_transmission: 255      # applied on reception (1: at the next SYNC, one cycle later)
      heartbeat_producer_ms: 50
      heartbeat_consumer_ms: 150
      master_heartbeat_timeout_ms: 150   # 0x1016:01: the valve's fault reaction when pdrd falls silent
      safe_state: disabled

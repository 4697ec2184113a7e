# pdrd against pdr-plant on vcan0 (the end-to-end tests and the demo). Pair: config/plant/manipulator.yaml.
description: "manipulator on vcan0, proposed with a fixed tau (eq. 26)"
loop: {rate_hz: 1000}
realtime: {enabled: true, priority: 80, lock_memory: true, require_realtime: false}
bus: {transport: socketcan, interface: vcan0}
model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
reference: {value: 0.8}
controller:
  kind: proposed
  lambda: 0.5
  tau_s: 3.5136
  lowpass_time_constant_s: 0.2
  output_limits: [-10, 10]
valve: {full_scale_units: 10, safe_percent: 0}
safety: {encoder_timeout_ms: 50, recovery_cycles: 20}

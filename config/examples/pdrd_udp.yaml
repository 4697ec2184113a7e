# pdrd against pdr-plant over the cannelloni-compatible UDP transport (hosts without kernel CAN).
# Pair: config/plant/manipulator_udp.yaml. A real `cannelloni -I can0 -R 127.0.0.1 -r 20000 -l 20001`
# bridges this to a CAN interface instead.
description: "manipulator over UDP, proposed with a fixed tau (eq. 26)"
loop: {rate_hz: 1000}
realtime: {enabled: true, priority: 80, lock_memory: true, require_realtime: false}
bus:
  transport: udp
  udp: {local: "127.0.0.1:20000", peer: "127.0.0.1:20001"}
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

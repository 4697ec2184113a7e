# Example (c) of Shen & Li (2014) with a load step on the manipulator instead of the gear
# disturbance (a sudden load torque), to compare the structures on a non-periodic disturbance.
# The Y3 loop may amplify slow non-periodic disturbances near the low inter-harmonics by up to
# about 2x relative to astrom (docs/derivation.md, section 8.8); this scenario shows how much.
description: "(c) manipulator, load step 1.0 at 30 s, no periodic part"
sample_rate_hz: 1000
duration_s: 120

plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
reference: {value: 0.8, at_s: 0}   # rad/s

disturbance:
  steps: [{at_s: 30, value: 1.0}]   # valve units at the plant input: 0.31 rad/s at steady state

controller:
  kind: proposed
  lambda: 0.5
  beta: 1.0
  phi: 0.5
  tau_s: 3.5136
  q: {a: 0.25, b: 0.5}
  lowpass_time_constant_s: 0.2
  output_limits: [-10, 10]

# ISE/IAE/ITAE over the load response (30-60 s); ripple (= residual offset) afterwards.
metrics: {from_s: 30, to_s: 60, steady_from_s: 90}

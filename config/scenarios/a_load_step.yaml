# Example (a) of Shen & Li (2014) with a load step instead of the periodic disturbance.
# On the integrating plant K/(T s), astrom's scheme with this M keeps a steady offset
# (beta + L)(K/T) d0 = (1 + 8)(1/1)(0.1) = 0.9 under a load step d0 = 0.1; the proposed scheme
# removes it (the Y3 loop feeds the delayed observer error back into C's input).
# Derivation: docs/derivation.md, section 7 ("A load step on the integrating plant").
description: "(a) integrating plant e^{-8s}/s, load step 0.1 at 30 s, no periodic part"
sample_rate_hz: 1000
duration_s: 120

plant: {kind: ipdt, gain: 1.0, time_constant_s: 1.0, dead_time_s: 8.0}
reference: {value: 1.0, at_s: 0}

disturbance:
  steps: [{at_s: 30, value: 0.1}]

controller:
  kind: proposed
  lambda: 0.5
  beta: 1.0
  phi: 0.5
  tau_s: 1.0
  q: {a: 0.25, b: 0.5}
  lowpass_time_constant_s: 0.005   # as a_numerical.yaml (the paper gives no F_LP for (a))

# ISE/IAE/ITAE over the load response (30-60 s); the steady window shows the offset.
metrics: {from_s: 30, to_s: 60, steady_from_s: 90}

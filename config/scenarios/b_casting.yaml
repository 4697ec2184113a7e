# Example (b) of Shen & Li (2014), Section 4.2: continuous-casting mould level, Figs. 8-9.
# Numbers and their derivation: docs/derivation.md, section 7 ("The three worked examples").
description: "(b) casting 3.648 e^{-0.5s}/(s(0.5s+10)), f0 = 0.2 Hz bulging (Fig. 9)"
sample_rate_hz: 1000
duration_s: 120

# P(s) = 3.648 e^{-0.5s} / (s (0.5 s + 10)) = 3.648 e^{-0.5s} / (0.5 s^2 + 10 s).
plant: {kind: tf, num: [3.648], den: [0.5, 10, 0], dead_time_s: 0.5}

reference: {value: 1.0, at_s: 0}

# Fig. 8 (the disturbance spectrum) was lost in the text. The tuning fixes its period:
# L + tau = 0.5 + 4.5 = 5 s = one period of f0 = 0.2 Hz (eq. 26, k = 1). Chosen here: the
# fundamental and two harmonics of decreasing amplitude (a bulging-like periodic flow
# disturbance), all lines k f0 that e^{-(L+tau)s} cancels.
disturbance:
  harmonics:
    - {amplitude: 0.5, frequency_hz: 0.2, phase_rad: 0}
    - {amplitude: 0.25, frequency_hz: 0.4, phase_rad: 0.7}
    - {amplitude: 0.15, frequency_hz: 0.6, phase_rad: 1.9}

controller:
  kind: proposed
  lambda: 0.8        # C = (0.5 s + 10)/2.9184 (improper: the automatic derivative filter makes it proper)
  beta: 1.0
  phi: 0.5
  tau_s: 4.5         # paper; sigma = (L + tau)/2 = 2.5 s
  q: {a: 0.25, b: 0.5}
  lowpass_time_constant_s: 0.05   # not given in the paper; fast against the 0.6 Hz line

metrics: {from_s: 0, to_s: 50, steady_from_s: 60}

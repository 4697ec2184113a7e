# Example (c) of Shen & Li (2014) with model-plant mismatch: the true plant's K, T and L are all
# +10 % of the identified model, which the controller keeps as its nominal model.
# Base scenario: c_manipulator.yaml (Fig. 12, Table 1); numbers: docs/derivation.md, section 7.
description: "(c) manipulator, true plant K, T, L +10 % vs the model, gear disturbance + noise"
sample_rate_hz: 1000
duration_s: 120

# True plant: K, T, L of the identified model times 1.1.
plant: {kind: fopdt, gain: 0.34133, time_constant_s: 0.95491, dead_time_s: 0.91762}
# The controller's nominal model: the identified one.
model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}

reference: {value: 0.8, at_s: 0}   # rad/s

# The measured disturbance is not given: the tuning implies a gear period L + tau = 4.3478 s,
# f0 = 0.2300 Hz. Chosen here: f0 and two harmonics (gear eccentricity and mesh) plus the random
# part the paper mentions, as band-limited noise the comb cannot (and should not) cancel.
disturbance:
  harmonics:
    - {amplitude: 0.5, frequency_hz: 0.23, phase_rad: 0}
    - {amplitude: 0.25, frequency_hz: 0.46, phase_rad: 0.5}
    - {amplitude: 0.15, frequency_hz: 0.69, phase_rad: 1.2}
  noise: {rms: 0.1, bandwidth_hz: 0.3, seed: 1}

controller:
  kind: proposed
  lambda: 0.5        # C = 5.595 + 6.445/s (eq. 11)
  beta: 1.0          # the text says beta = 1 (the printed M used 0.8)
  phi: 0.5
  tau_s: 3.5136      # eq. (26): L + tau = 4.3478 s = 1/f0; sigma = 2.1739 s by default (eq. 32)
  q: {a: 0.25, b: 0.5}
  lowpass_time_constant_s: 0.2    # F_LP = 1/(0.2 s + 1), paper
  output_limits: [-10, 10]        # valve command range

# Fig. 12 shows 0-25 s (Table 1's window); ripple in steady state.
metrics: {from_s: 0, to_s: 25, steady_from_s: 60}

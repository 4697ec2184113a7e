# Example (c) of Shen & Li (2014) with the online retuner (issue 3): starts as astrom, engages
# once the period is known well enough, refines it while running. Window 90 s, analyses every 5 s.
description: "(c) with tau_s: auto — the retuner finds the gear fundamental 0.23 Hz in e, noise included"
sample_rate_hz: 1000
duration_s: 220

# Identified model, used as the true plant here (c_mismatch_*.yaml perturb it).
plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}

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
  tau_s: auto        # found online from e (issue 3); by hand 3.5136 s (eq. 26, k = 1)
  retuner: {window_s: 120}   # f0 to ~3e-4 relative with this noise (90 s: ~5e-4)
  q: {a: 0.25, b: 0.5}
  lowpass_time_constant_s: 0.2    # F_LP = 1/(0.2 s + 1), paper
  output_limits: [-10, 10]        # valve command range

# Fig. 12 shows 0-25 s (Table 1's window); ripple in steady state.
metrics: {from_s: 0, to_s: 25, steady_from_s: 160}

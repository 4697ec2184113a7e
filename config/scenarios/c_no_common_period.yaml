# (c) with tau_s: auto and two lines with no common period (0.3 Hz and 0.3 sqrt(2) Hz): tau is
# chosen to minimize J(tau) = sum P_i |1 - e^{-j 2 pi f_i (L + tau)}|^2 within the buffer.
description: "(c) auto, lines at 0.3 and 0.4243 Hz (no common period)"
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
    - {amplitude: 0.5, frequency_hz: 0.3, phase_rad: 0}
    - {amplitude: 0.4, frequency_hz: 0.42426406871192845, phase_rad: 0.7}
  noise: {rms: 0.02, bandwidth_hz: 0.3, seed: 1}   # quiet: with rms 0.1 the lines' frequency errors over L + tau = 16.6 s leave no tau confident, and the compensation rightly stays off

controller:
  kind: proposed
  lambda: 0.5        # C = 5.595 + 6.445/s (eq. 11)
  beta: 1.0          # the text says beta = 1 (the printed M used 0.8)
  phi: 0.5
  tau_s: auto        # found online from e (issue 3)
  max_tau_s: 20       # room for L + tau = 16.6 s = 4.98 and 7.04 periods of the two lines
  q: {a: 0.25, b: 0.5}
  lowpass_time_constant_s: 0.2    # F_LP = 1/(0.2 s + 1), paper
  output_limits: [-10, 10]        # valve command range

# Fig. 12 shows 0-25 s (Table 1's window); ripple in steady state.
metrics: {from_s: 0, to_s: 25, steady_from_s: 160}

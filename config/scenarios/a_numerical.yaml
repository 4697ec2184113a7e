# Example (a) of Shen & Li (2014), Section 4.1: numerical simulation, Figs. 5-6.
# Numbers and their derivation: docs/derivation.md, section 7 ("The three worked examples").
description: "(a) integrating plant e^{-8s}/s, four periodic lines (Fig. 6)"
sample_rate_hz: 1000
duration_s: 120

# P(s) = e^{-8s}/s: K = 1, T = 1, L = 8 (IPDT K e^{-Ls}/(Ts)).
plant: {kind: ipdt, gain: 1.0, time_constant_s: 1.0, dead_time_s: 8.0}
# model: the controller's model equals the plant (no mismatch in the paper's simulation).

reference: {value: 1.0, at_s: 0}

# d = 0.8 sin 2πt + 0.8 sin 8πt - 0.2 sin(8πt/3) - 0.2 sin(16πt/3): lines at 1, 4, 4/3, 8/3 Hz
# (T0 = 3 s); the two negative amplitudes are written as phase π.
disturbance:
  harmonics:
    - {amplitude: 0.8, frequency_hz: 1.0, phase_rad: 0}
    - {amplitude: 0.8, frequency_hz: 4.0, phase_rad: 0}
    - {amplitude: 0.2, frequency_hz: 1.3333333333333333, phase_rad: 3.141592653589793}
    - {amplitude: 0.2, frequency_hz: 2.6666666666666667, phase_rad: 3.141592653589793}

controller:
  kind: proposed
  lambda: 0.5        # C = 2 (eq. 13 with T/K = 1)
  beta: 1.0          # M of eq. (16): beta = 1, phi = 0.5
  phi: 0.5
  tau_s: 1.0         # eq. (26): L + tau = 9 s = 3 T0 (k = 3); sigma = (L + tau)/2 = 4.5 s by default
  q: {a: 0.25, b: 0.5}
  # The paper gives no F_LP for (a). T_F = 0.005 s keeps the 4 Hz line: the proposed steady
  # ripple is then about 4.6 % of astrom's; a larger T_F lags away the 4 Hz rejection.
  lowpass_time_constant_s: 0.005

# Fig. 6 shows 0-50 s; the paper reports "little ripples after 26 s" (2L + tau + 2 sigma).
metrics: {from_s: 0, to_s: 50, steady_from_s: 60}

sample_rate_hz: 250
duration_s: 10
plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
reference: {value: 0.8}
controller: {kind: astrom, lambda: 0.5, tau_s: 3.5}

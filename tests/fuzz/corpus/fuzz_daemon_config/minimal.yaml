loop: {rate_hz: 250}
bus: {transport: socketcan, interface: vcan0}
model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
reference: {value: 0.8}
controller: {kind: proposed, lambda: 0.5, tau_s: 3.5136, output_limits: [-10, 10]}

sample_rate_hz: 1000
plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
bus: {transport: socketcan, interface: vcan0}

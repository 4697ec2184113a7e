# pdr-plant: the forging manipulator's rotation axis of Shen & Li (2014), example (c), emulated on a
# CAN bus for pdrd. Plant and disturbance as config/scenarios/c_manipulator.yaml (the paper's FOPDT and
# its gear disturbance f0 = 0.23 Hz + harmonics + random part); docs/plant_emulator.md explains each key.
description: "(c) manipulator rotation axis 0.3103 e^{-0.8342s}/(0.8681s+1), gear disturbance f0 = 0.23 Hz + noise"
sample_rate_hz: 1000          # plant integration rate (timing: realtime); Ts = 1 ms
timing: realtime              # realtime: own CLOCK_MONOTONIC clock | sync: one sync_period_us per SYNC
sync_period_us: 1000          # plant time per SYNC with timing: sync (= pdrd's cycle)
duration_s: 0                 # 0: until SIGTERM/SIGINT

# Input u in valve units (the controller's output_limits [-10, 10]), output angular velocity in rad/s.
plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}

valve:
  full_scale_units: 10        # u at +100 % spool
  saturation_percent: 100     # the spool saturates at ±100 %
  fail_safe_percent: 0        # centred spool without valid commands
  command_timeout_ms: 100     # no valid RPDO for 100 ms: fail-safe, latched until valid commands return
  enable_mask: 0x0001         # control-word bit 0 enables the set-point

# Added at the plant input: y = P(s) e^{-Ls} (u + d).
disturbance:
  harmonics:
    - {amplitude: 0.5, frequency_hz: 0.23, phase_rad: 0}
    - {amplitude: 0.25, frequency_hz: 0.46, phase_rad: 0.5}
    - {amplitude: 0.15, frequency_hz: 0.69, phase_rad: 1.2}
  noise: {rms: 0.1, bandwidth_hz: 0.3, seed: 1}

encoder:
  counts_per_rev: 1048576     # 20-bit absolute encoder
  velocity_quantum_rad_s: 0   # the frame's 1e-4 rad/s only
  noise_rms_rad_s: 0          # white noise on the reported speed (the gear's random part is in disturbance)

bus: {transport: socketcan, interface: vcan0}
# frames: omitted: the default layout (SYNC 0x080, encoder TPDO1 0x190, valve RPDO1 0x220)

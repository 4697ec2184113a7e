# pdrd: the manipulator rotation axis (Shen & Li 2014, example (c)) on a real CAN bus.
# Installed as /etc/pdr/pdrd.yaml. `pdrd --config FILE --check` validates a change before a reload.
# Units are in the key names; times in seconds unless the key says otherwise.
description: "forging manipulator rotation axis, 0.3103 e^{-0.8342s}/(0.8681s+1), proposed controller"

loop:
  rate_hz: 1000              # cycle = controller Ts; SYNC is sent every cycle
  max_rx_per_cycle: 32       # receive() calls per cycle at most (a flood cannot stretch a cycle)

realtime:
  enabled: true
  priority: 80               # SCHED_FIFO; needs LimitRTPRIO (the unit sets it) or root
  cpus: [1]                  # pin the RT thread; isolate this CPU (isolcpus/nohz_full) on the controller
  lock_memory: true          # mlockall; needs LimitMEMLOCK=infinity (the unit sets it)
  require_realtime: true     # on the machine, refuse to run without SCHED_FIFO + mlockall

bus:
  transport: socketcan
  interface: can0            # bitrate is set outside pdrd: `ip link set can0 type can bitrate 500000` or networkd
  require_link_up: true

# The CANopen-style default layout, written out (every key optional).
frames:
  sync: {id: 0x080, dlc: 0}
  encoder:                   # CiA 406 encoder, node 0x10, TPDO1
    id: 0x190
    dlc: 8
    position: {byte_offset: 0, length_bytes: 4, byte_order: little, signed: true}
    velocity: {byte_offset: 4, length_bytes: 4, byte_order: little, signed: true, scale: 1.0e-4, min: -100, max: 100}
  valve:                     # CiA 408 valve, node 0x20, RPDO1
    id: 0x220
    dlc: 4
    control_word: {byte_offset: 0, length_bytes: 2, byte_order: little, signed: false}
    spool: {byte_offset: 2, length_bytes: 2, byte_order: little, signed: true, scale: 0.006103515625, min: -100, max: 100}

# The identified model Pm e^{-Ls} (input: valve command units, output: angular velocity rad/s).
model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}

# r*: from this file (value or steps, timed from the loop's start), from the cell PLC's set-point PDO
# (source: can, frames.setpoint), or from the control socket (source: socket: pdrctl set-reference).
# The profile limits r's rate and acceleration for every source; r starts at the measured speed.
reference:
  source: config             # config | can | socket
  value: 0.8                 # rad/s (source config only)
  # rate_limit_per_s: 0.5    # rad/s per s; required with source can or socket (none: r* steps)
  min: -1.2                  # r* outside [min, max] is refused (set-reference) or rejected (PDO)
  max: 1.2
  # source: can only:
  # timeout_ms: 200          # PLC silent this long -> SetpointStale
  # on_timeout: ramp         # hold | ramp
  # timeout_value: 0.0       # ramp: r* after the timeout

controller:
  kind: proposed             # pi | smith | astrom | proposed | proposed-lag
  lambda: 0.5                # C = Pm^-1/(lambda s), eq. (9)
  beta: 1.0
  phi: 0.5
  tau_s: auto                # found online from an FFT of e (eq. 26); or a fixed value, e.g. 3.5136
  retuner: {window_s: 120}
  q: {a: 0.25, b: 0.5}
  lowpass_time_constant_s: 0.2
  output_limits: [-10, 10]   # controller units; ±valve.full_scale_units = ±100 % spool
  rate_limit_per_s: 200

valve:
  full_scale_units: 10       # controller units at ±100 % spool
  safe_percent: 0            # spool set-point of the safe state (closed centre: the axis stops)
  control_word_enable: 0x000F
  control_word_safe: 0x0000

safety:
  encoder_timeout_ms: 50     # no valid encoder PDO for this long -> safe valve command, latched fault
  recovery_cycles: 20        # consecutive fresh PDOs that end the safe state (bumpless resume)
  diagnostic_hold_ms: 1000

telemetry:
  status_period_s: 1

# The control socket (docs/control_socket.md; pdrctl). Under the unit: /run/pdr/pdrd.sock.
control:
  enabled: true
  # socket: /run/pdr/pdrd.sock   # default: pdrd.sock in $RUNTIME_DIRECTORY; by hand: set it
  mode: 0660                     # group members may command the axis
  start_enabled: true            # false: the axis stays disabled until `pdrctl enable`

# Identification experiments (`pdrctl identify`, docs/commissioning.md). Under the unit the record
# and the model go to its StateDirectory, /var/lib/pdr; another record_dir needs ReadWritePaths= in
# a drop-in (the unit has ProtectSystem=strict).
identification:
  # record_dir: /var/lib/pdr
  lambda_margin: 1.5         # the λ proposed keeps the certificate × 1.5 < 1 over the model's ±3σ
  max_record_s: 600          # settle timeout + lead + duration at most
  warmup_s: 10               # the loop's own cycles before the experiment kept in the record: the
                             # fit starts its model there (longer than the axis' dead time L)

board: sim
rt:
  enforce: true
  priority: 80
  cpu: 1
  lock_memory: true
  dma_latency: true
exec:
  overrun_limit: 3
  watchdog: ""
c4g:
  bind: 0.0.0.0
  port: 1000
  peer: 192.168.0.2
  velocity_scale: 1.0
  missed_limit: 3
  sim: c4g_sim.yaml
can:
  interface: can0
  node_id: 0x10
  udp_port: 11898
  heartbeat_ms: 100
  diag_period_ms: 50
  pendant_timeout_ms: 50
  channel_disagree_ms: 20
sensor:
  comedi:
    device: /dev/comedi0
    subdevice: 0
    channels: [0, 1, 2, 3, 4, 5]
    range: 0
    aref: diff
    buffer_scans: 4096
  calibration:
    serial: FT8578
    matrix:
      - [ -0.11562,  -0.06102,   0.15054, -13.80428,  -0.09449,  14.03035]
      - [  0.09238,  16.01054,   0.02446,  -8.05074,   0.15012,  -8.06005]
      - [ 24.71959,  -0.33527,  25.07417,  -0.55206,  24.86714,  -0.78715]
      - [  0.00230,   0.19585,  -0.72004,  -0.07826,   0.72169,  -0.12478]
      - [  0.83393,  -0.01320,  -0.41312,   0.17997,  -0.41133,  -0.15503]
      - [ -0.00314,  -0.42802,   0.00102,  -0.43048,   0.00629,  -0.43589]
  bias: auto
  bias_window_s: 0.1
  deadband: {force: 0.0, torque: 0.0}
  limits:
    force: [130, 130, 400]
    torque: [10, 10, 10]
  saturation_v: 9.9
  stuck:
    enabled: false
    window_s: 0.5
    tolerance_counts: 0
  missing_limit: 50
robot:
  model: comau_smart_six
  flange_to_sensor: {xyz: [0, 0, 0.0], rpy: [0, 0, 0]}
tool:
  mass: 1.0
  com: [0, 0, 0.05]
  grasp: {xyz: [0, 0, 0.10], rpy: [0, 0, 0]}
  tcp:   {xyz: [0, 0, 0.15], rpy: [0, 0, 0]}
  monitored_points: []
virtual_tool:
  mass: 50.0
  inertia: [0.05, 0.05, 0.05]
  com: [0, 0, 0]
  gravity: false
  damping:
    translational: 50.0
    rotational: 10.0
  variable_damping:
    d_min: 50.0
    d_max: 100.0
    v_min: 0.010
    v_max: 0.040
    fit: v_max
  speed_limit:
    v_safe: 0.25
    d_safe: 800.0
    dv_safe: 0.01
walls:
  - {name: front, point: [1.1, 0, 0],  normal: [-1, 0, 0], stiffness: 5000, damping: 1000, max_force: 50}
  - {name: left,  point: [0, 0.4, 0],  normal: [0, -1, 0], stiffness: 5000, damping: 1000, max_force: 50}
  - {name: right, point: [0, -0.4, 0], normal: [0, 1, 0],  stiffness: 5000, damping: 1000, max_force: 50}
safety:
  max_tcp_speed: 0.25
  max_penetration: 0.02
  stop_time_s: 0.1
  max_joint_decel: [20, 20, 20, 35, 45, 45]
  joint_margin_deg: 2.0
program:
  record_rate_hz: 50
  playback_speed: 0.5
  playback_tolerance_m: 0.001
log:
  max_bytes: 100e6
  keep: 5

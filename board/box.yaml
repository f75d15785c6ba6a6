# TEMPLATE - the box's wtp configuration (installed as /etc/wtp/box.yaml).
# The config schema is still being written: the keys follow CONTRACT.md
# section 2 and include/wtp/config.hpp as it stands; check with `wtp check`.
# Physical values (tool, virtual tool, walls) must follow config/cell.yaml,
# the paper's cell.
board: cell                      # comedi + udp (C4G) + socketcan

c4g:
  bind: 0.0.0.0                  # eth0 is 192.168.0.1/24 (board/board.conf)
  port: 1000
  peer: 192.168.0.2              # the C4G's open-mode board

can:
  interface: can0                # 1 Mbit/s, restart-ms 100 (board/init)
  node_id: 0x10                  # heartbeat 0x710, EMCY 0x090
  heartbeat_ms: 100
  diag_period_ms: 50

sensor:
  comedi:                        # NI PCI-6221 style board (ni_pcimio)
    device: /dev/comedi0
    subdevice: 0                 # analog input
    channels: [0, 1, 2, 3, 4, 5] # SG0..SG5 of the SI-130-10
    range: 0                     # +-10 V
    aref: diff
  deadband: {force: 0.0, torque: 0.0}
  # calibration: built-in default, the ATI FT8578 UserAxis matrix

robot:
  flange_to_sensor: {xyz: [0, 0, 0.0], rpy: [0, 0, 0]}

tool:
  mass: 1.0
  com: [0, 0, 0.05]
  grasp: {xyz: [0, 0, 0.10], rpy: [0, 0, 0]}
  tcp:   {xyz: [0, 0, 0.15], rpy: [0, 0, 0]}

virtual_tool:
  mass: 50.0
  inertia: [0.05, 0.05, 0.05]
  com: [0, 0, 0]
  gravity: false
  damping: {translational: 50.0, rotational: 10.0}
  variable_damping: {d_min: 50.0, d_max: 100.0, v_min: 0.010, v_max: 0.040, fit: v_max}
  speed_limit: {v_safe: 0.25, d_safe: 800.0, dv_safe: 0.01}

walls:
  - {name: front, point: [1.1, 0, 0], normal: [-1, 0, 0], stiffness: 5000, damping: 1000, max_force: 50}

safety:
  max_tcp_speed: 0.25
  max_penetration: 0.02

rt:
  enforce: true                  # board: cell - a missing RT right is an error
  cpu: 1                         # the isolated control core (board/cmdline.txt)
  priority: 80                   # SCHED_FIFO, below 99
  lock_memory: true
  dma_latency: true

exec:
  watchdog: /dev/watchdog        # softdog, 10 s margin (board/modules.txt)

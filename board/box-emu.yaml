# TEMPLATE - the emulated box (qemu target test, wtp.mode=emu), installed as
# /etc/wtp/box-emu.yaml: the same box with the sensor on comedi_test
# (/dev/comedi0, channel 0 sawtooth, channel 1 1 V square wave, 100 ms),
# CAN on vcan0 and the C4G simulator (build/c4g_sim) on the guest's loopback.
# Keys marked "schema: TBD" wait for the config schema (config/cell.yaml).
board: {sensor: comedi, c4g: udp, can: socketcan}

c4g:
  bind: 127.0.0.1
  port: 1000
  peer: 127.0.0.1                # c4g_sim runs inside the guest

can:
  interface: vcan0
  node_id: 0x10

sensor:
  device: /dev/comedi0           # schema: TBD (comedi_test)
  subdevice: 0                   # schema: TBD
  channels: [0, 1, 2, 3, 4, 5]   # schema: TBD
  range: 0                       # schema: TBD (+-10 V)
  calibration: /etc/wtp/FT8578-SI-130-10.cal   # schema: TBD
  deadband: {force: 0.0, torque: 0.0}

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

safety:
  max_tcp_speed: 0.25
  max_penetration: 0.02

rt:                              # schema: TBD
  enforce: false                 # TCG emulation: report, do not refuse
  cpu: 1
  priority: 80
  watchdog: /dev/watchdog

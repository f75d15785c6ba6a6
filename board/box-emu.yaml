# TEMPLATE - the emulated box (qemu target test, wtp.mode=emu), installed as
# /etc/wtp/box-emu.yaml: the same box with the sensor on comedi_test
# (/dev/comedi0, channel 0 sawtooth, channel 1 1 V square wave, 100 ms),
# CAN on vcan0 and the C4G simulator (build/c4g_sim) on the guest's loopback.
# The config schema is still being written: the keys follow CONTRACT.md
# section 2 and include/wtp/config.hpp as it stands; check with `wtp check`.
board: {sensor: comedi, c4g: udp, can: socketcan}

c4g:
  bind: 127.0.0.1
  port: 1000
  peer: 127.0.0.1                # c4g_sim runs inside the guest

can:
  interface: vcan0
  node_id: 0x10                  # heartbeat 0x710, EMCY 0x090
  heartbeat_ms: 100
  diag_period_ms: 50             # 20 Hz: fast enough to see the 100 ms square wave

sensor:
  comedi:                        # comedi_test (auto-configured by the module)
    device: /dev/comedi0
    subdevice: 0                 # AI: 8 channels, 16 bit; ch 1 = 1 V square wave
    channels: [0, 1, 2, 3, 4, 5]
    range: 0                     # +-10 V
    aref: ground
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

safety:
  max_tcp_speed: 0.25
  max_penetration: 0.02

rt:
  enforce: false                 # TCG emulation: report what is missing, carry on
  cpu: 1                         # the isolated control core (board/cmdline.txt)
  priority: 80                   # SCHED_FIFO, below 99
  lock_memory: true
  dma_latency: true

exec:
  watchdog: /dev/watchdog        # softdog, 10 s margin (board/modules.txt)

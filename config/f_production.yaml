# Production playback experiment (config/scenarios/f_production.yaml, `make run`):
# config/cell.yaml with two keys changed, so that the points taught in the
# session play with 30 mm fly-by corners on straight lines:
#   program.blend: 0.03   (cell.yaml: 0)
#   program.move: linear  (cell.yaml: joint)
# Every other line is cell.yaml's (tests/integration/test_playback.cpp checks it).
#
# wtp cell configuration: the cell of the paper (COMAU Smart SiX + ATI SI-130-10).
#
# Rules of this file (checked by `wtp check --config config/cell.yaml`):
# - every key is typed and range-checked; unknown keys, duplicate keys,
#   anchors/aliases and explicit tags are errors;
# - every problem is reported at once as FILE:LINE:COL: key.path: what (got X);
#   sequence indices in key paths are 0-based (walls[0] is the first wall);
# - each key's comment starts with its type, range and unit, then (its default),
#   (required) or (optional), as config/keys.md's key reference states them:
#   a key with a default may be left out and then takes it, an optional key or
#   section may be left out (its comment says what that means), a required one
#   must be written (inside its section, when the section is given);
# - integers accept decimal, 0x hex, 0o octal and integral exponent forms (100e6);
#   numbers must be written unquoted and finite.
# SI units everywhere (m, s, kg, N, N m, rad) unless the key name says otherwise.

# Which implementation drives each port.
#   sim  = all ports simulated in-process (the simulated cell)
#   cell = sensor: comedi, c4g: udp, can: socketcan (the real box)
#   or per port, e.g. {sensor: sim, c4g: udp, can: sim} (all three keys required)
board: sim                 # sim | cell | {sensor: sim|comedi, c4g: sim|udp, can: sim|socketcan|udp} (required)

# Real-time setup of the executive thread (ignored when every port is simulated).
rt:                        # (optional)
  enforce: true        # bool (true): a missing RT right (mlockall, SCHED_FIFO, affinity,
                       #   cpu_dma_latency) is an error; false = report it and carry on
  priority: 80         # int 1..98 (80): SCHED_FIFO priority of the executive
  cpu: 1               # int -1..1023 (1): CPU the executive is pinned to, -1 = no affinity
  lock_memory: true    # bool (true): mlockall(MCL_CURRENT | MCL_FUTURE) and prefault
  dma_latency: true    # bool (true): hold /dev/cpu_dma_latency at 0

# Executive (slot table: 100 us minor frame, 2 ms major frame).
exec:                      # (optional)
  overrun_limit: 3     # int 1..1000000 (3): consecutive budget overruns of one slot -> fault `overrun`
  overrun_fault: auto  # auto | always | never (auto): whether those overruns are the fault. auto = a
                       #   fault where the real-time set-up is complete (PREEMPT_RT kernel, rt.cpu
                       #   isolated, every rt knob applied) and on the virtual clock (wtp sim); elsewhere
                       #   (a developer's PC, a CI runner) they are counted and reported, never a fault
  watchdog: ""         # string (""): hardware watchdog device kicked every major frame,
                       #   "" = none; on the box /dev/watchdog
  pacing: minor        # minor | major (minor): minor = every 100 us minor frame on the clock;
                       #   major = minor frames 1..19 run right after the C4G packet (needs c4g: udp;
                       #   for emulated targets that cannot wake every 100 us, never on the box)

# C4G open exchange over UDP (the C4G sends every 2 ms and is the clock master).
c4g:                       # (required)
  bind: 0.0.0.0        # IPv4 (required): UDP address the box listens on
  port: 1000           # int 1..65535 (required): UDP port the box listens on
  peer: 192.168.0.2    # IPv4 (required): the only source address accepted
  velocity_scale: 1.0  # float (0, 100] (1): factor applied to the velocity field of the reply
  missed_limit: 3      # int 1..1000 (3): consecutive missed C4G packets -> fault `c4g_link`
  jitter_tolerance_us: 1000   # int 100..1900 us (1000): a packet up to this late still gets its own
                       #   control cycle (the major frame waits for it); later counts as missed
  restart_after_ms: 200  # int 10..60000 ms (200): a new start-up of the controller is accepted after
                       #   its cycle stream was silent this long (before that it is ignored)
  stall_fault: auto    # auto | always | never (auto): whether a host stall is the fault `c4g_link`. A
                       #   stall: missed_limit packets missed in a row, then the stream goes on in
                       #   sequence (nothing lost, only late). always = the fault at missed_limit;
                       #   never = counted and reported (wtp check, start-up lines, exit summary), the
                       #   fault only with a packet lost or restart_after_ms of silence; auto = always
                       #   where the real-time set-up is complete (as exec.overrun_fault) and on the
                       #   virtual clock (wtp sim), else never (board/c4g_link.md, "A bench PC")
  # sim: c4g_sim.yaml  # path (optional): the simulated controller, read with board c4g: sim (then it
                       #   must exist), relative to this file's directory; absent = the built-in
                       #   defaults, which are config/c4g_sim.yaml's values

# CAN bus to the enabling device / pendant and for diagnostics.
can:                       # (required)
  interface: can0      # string (required): SocketCAN interface, at most 15 characters
  node_id: 0x10        # int 1..127 (required): CANopen node id of the box (hex allowed)
  udp_port: 11898      # int 1..65535 (11898): UDP port of the `udp` CAN port (bench); not c4g.port
  heartbeat_ms: 100    # int 10..1000 ms (100): CANopen heartbeat period
  diag_period_ms: 50   # int 20..100 ms (50): diagnostics frame period
  pendant_timeout_ms: 50   # int 10..1000 ms (50): no valid pendant frame this long -> `pendant_lost`
  channel_disagree_ms: 20  # int 0..1000 ms (20): the two enabling channels may disagree this long
  # CANopen CiA 301 slave (board/can.md, board/wtp.eds). TPDO1..4 use the
  # node's own ids 0x180/0x280/0x380/0x480 + node_id; the four below set the
  # COB-IDs of the other diagnostics TPDOs: 0 = not sent (readable by SDO),
  # else 0x182..0x57F or 0x680..0x6DF, not 0x181 (pendant), not one of the
  # node's own PDO ids, all distinct. Choose ids no other node on the bus uses.
  auto_start: true     # bool (true): operational right after boot-up; false = pre-operational until NMT start
  sdo_timeout_ms: 1000 # int 10..60000 ms (1000): a segmented SDO transfer idle this long is aborted
  torque_cob_id: 0x6A0 # int 0..0x7FF (0): TPDO5 WTP_OpTorque
  slot_cob_id: 0x6A1   # int 0..0x7FF (0): TPDO6 WTP_Slot
  bus_cob_id: 0x6A2    # int 0..0x7FF (0): TPDO7 WTP_CanBus
  tool_cob_id: 0x6A3   # int 0..0x7FF (0): TPDO8 WTP_Tool (tool identification outcome)

# ATI SI-130-10 force/torque sensor on the flange.
sensor:                    # (required)
  comedi:                  # (optional)
    device: /dev/comedi0   # string (/dev/comedi0): Comedi device node
    subdevice: 0           # int 0..255 (0): analog input subdevice
    channels: [0, 1, 2, 3, 4, 5]   # 6 distinct ints 0..255 ([0, 1, 2, 3, 4, 5]): channels of gauges G0..G5
    range: 0               # int 0..255 (0): Comedi range index (must be the +-10 V range)
    aref: diff             # ground | common | diff | other (diff): analog reference
    buffer_scans: 4096     # int 16..1048576 (4096): streaming buffer size, in 6-channel scans
  calibration:             # (optional)
    serial: FT8578         # string (""): sensor serial, informational
    # volts (G0..G5) -> [Fx, Fy, Fz] N, [Tx, Ty, Tz] N m in S; the UserAxis rows of
    # FT8578-SI-130-10.cal. Must be invertible (2-norm condition number <= 1e8).
    matrix:                # 6x6 floats (the FT8578 UserAxis rows)
      - [ -0.11562,  -0.06102,   0.15054, -13.80428,  -0.09449,  14.03035]   # Fx
      - [  0.09238,  16.01054,   0.02446,  -8.05074,   0.15012,  -8.06005]   # Fy
      - [ 24.71959,  -0.33527,  25.07417,  -0.55206,  24.86714,  -0.78715]   # Fz
      - [  0.00230,   0.19585,  -0.72004,  -0.07826,   0.72169,  -0.12478]   # Tx
      - [  0.83393,  -0.01320,  -0.41312,   0.17997,  -0.41133,  -0.15503]   # Ty
      - [ -0.00314,  -0.42802,   0.00102,  -0.43048,   0.00629,  -0.43589]   # Tz
  bias: auto               # auto | 6 floats -10..10 V (auto): gauge offsets; auto = taken at boot
  bias_window_s: 0.1       # float 0.001..2 s (0.1): averaging window of the auto bias
  deadband:                # (required): smooth deadband on the operator wrench (0 = off)
    force: 0.0             # float >= 0 N (required): below the smallest sensor.limits.force
    torque: 0.0            # float >= 0 N m (required): below the smallest sensor.limits.torque
  limits:                  # (optional): measuring range per axis; beyond it -> fault `sensor_range`
    force: [130, 130, 400] # 3 floats > 0 N ([130, 130, 400]): |Fx|, |Fy|, |Fz|
    torque: [10, 10, 10]   # 3 floats > 0 N m ([10, 10, 10]): |Tx|, |Ty|, |Tz|
  saturation_v: 9.9        # float (0, 10] V (9.9): |V| at or above this a channel counts as saturated
  stuck:                   # (optional): stuck-channel detection -> fault `sensor_stuck`
    enabled: false         # bool (false)
    window_s: 0.5          # float (0, 60] s (0.5): time a channel must stay constant
    tolerance_counts: 0    # int 0..65535 (0): ADC counts of change still counted as constant
  missing_limit: 50        # int 1..1000000 (50): consecutive 10 kHz slots without a scan -> `sensor_read`
  drift:                   # (optional): hands-off zero drift tracking -> fault `sensor_drift`, config/sensor.md
    enabled: true          # bool (true): track the drift while released and at rest
    window: 0.5            # float 0.05..10 s (0.5): averaging window of the residual
    rate_force: 0.1        # float (0, 10] N/s (0.1): force rate bound (fault above; the tracker slews at twice it)
    rate_torque: 0.01      # float (0, 1] N m/s (0.01): torque rate bound (fault above)
    total_force: 10.0      # float (0, 130] N (10): force total bound (fault above)
    total_torque: 1.0      # float (0, 10] N m (1): torque total bound (fault above)
    load_force: 1.0        # float (0, 130] N (1): a window mean above it is a load (a hand, a lean): not learned
    load_torque: 0.1       # float (0, 10] N m (0.1): a window mean above it is a load: not learned
    noise_force: 0.05      # float 0..10 N (0.05): a window mean within it is noise: not learned
    noise_torque: 0.005    # float 0..1 N m (0.005): a window mean within it is noise: not learned

# The robot.
robot:                     # (required)
  model: comau_smart_six   # comau_smart_six (comau_smart_six): COMAU Smart SiX 6-1.4, board/robot.md
  flange_to_sensor: {xyz: [0, 0, 0.0], rpy: [0, 0, 0]}   # pose (required): S w.r.t. flange,
                           #   xyz m in -10..10, rpy rad in -2pi..2pi, R = Rz(yaw) Ry(pitch) Rx(roll)

# The real tool + handle mounted on the sensor.
tool:                      # (required)
  mass: 1.0                # float 0..100 kg (required): its weight is compensated
  com: [0, 0, 0.05]        # 3 floats -10..10 m (required): its centre of mass, in S
  grasp: {xyz: [0, 0, 0.10], rpy: [0, 0, 0]}   # pose (required): P (grasp point) w.r.t. S: S_r_SP m, S_R_P rpy rad
  tcp:   {xyz: [0, 0, 0.15], rpy: [0, 0, 0]}   # pose (required): TCP w.r.t. P: m, rpy rad
  monitored_points: []     # list of at most 8 [x, y, z] -10..10 m ([]): extra points of the tool, in P,
                           #   kept under safety.max_tcp_speed and inside the walls

# The virtual tool the operator feels (admittance, eqs 2-9).
virtual_tool:              # (required)
  mass: 50.0               # float (0, 10000] kg (required): m; a sphere of 50 kg, r = 5 cm
  inertia: [0.05, 0.05, 0.05]   # 3 floats (0, 10000] kg m^2 (required): diagonal of P_I_B (2/5 m r^2)
  com: [0, 0, 0]           # 3 floats -10..10 m (required): P_r_B,P, centre of mass w.r.t. P
  gravity: false           # bool (required): true = the operator feels the virtual tool's weight (m g)
  damping:                 # (required)
    translational: 50.0    # float > 0 N s/m (required): D_t (used when variable_damping is absent)
    rotational: 10.0       # float > 0 N m s/rad (required): D_r
  variable_damping:        # (optional): eq (8), friction falls from d_max at low speed to d_min
    d_min: 50.0            # float > 0 N s/m (required)
    d_max: 100.0           # float > 0 N s/m (required): above 1.021 d_min (else a2 has the wrong sign)
    v_min: 0.010           # float > 0 m/s (required)
    v_max: 0.040           # float > 0 m/s (required): above v_min
    fit: v_max             # v_max | v_min (v_max): v_max: D(v_max) = 1.01 d_min ; v_min: D(v_min) = 0.99 d_max
  speed_limit:             # (optional): eq (9), friction rises to d_safe around v_safe
    v_safe: 0.25           # float (0, 10] m/s (required): centre of the rise (b3)
    d_safe: 800.0          # float > 0 N s/m (required): above d_max (above damping.translational
                           #   without variable_damping) (b1)
    dv_safe: 0.01          # float (0, 10] m/s (required): width of the rise (b2 = 2 / dv_safe)
  # Stability observer (absent = on with these defaults; README "Stability observer").
  # Watches the mean power the operator puts into the robot in a band above voluntary motion
  # (operator force x P's actual velocity, band-passed); when the robot side generates it (a coupled
  # oscillation through the position loop's lag) the virtual tool's mass, inertia and damping are
  # multiplied by `adapt` until it is gone, then adapt relaxes back to 1. Log: stability, adapt.
  stability:               # (optional)
    enabled: true          # bool (true): false = adapt stays 1 (the index is still computed and logged)
    band_hz: [15, 60]      # 2 floats (0, 100] Hz ([15, 60]): the band, low < high (2nd-order high-pass, 1st-order low-pass)
    window_s: 0.1          # float 0.02..5 s (0.1): averaging time of the band power
    threshold_w: 0.04      # float (0, 1000] W (0.04): generated band power at which the index reaches 1
    rise_s: 0.1            # float 0.005..10 s (0.1): adapt doubles every rise_s while the index is >= 1
    adapt_max: 20          # float (1, 1000] (20): largest factor
    hold_s: 1.0            # float 0..60 s (1): quiet time (index < 0.5) before adapt relaxes
    relax_s: 2.0           # float 0.01..600 s (2): time constant of ln(adapt) back towards its floor
    floor_keep: 0.8        # float 0..1 (0.8): share of ln(adapt) kept as a floor after a detection
    floor_relax_s: 20.0    # float 0.01..3600 s (20): time constant of the floor back to 1

# Virtual walls (absent = none). The force acts on the TCP:
# mu = max(0, (p_w - r_TCP) . n), f = min(K mu + D dmu/dt, max_force) n, never pulling. Each wall:
#   name       string (required): unique, not empty
#   point      3 floats -100..100 m (required): a point on the plane (world)
#   normal     3 floats (required): not zero, pointing into the allowed region, normalised on load
#   stiffness  float > 0 N/m (required): K
#   damping    float >= 0 N s/m (required): D
#   max_force  float > 0 N (required)
walls:                     # list of at most 8 walls (optional)
  - {name: front, point: [1.1, 0, 0],  normal: [-1, 0, 0], stiffness: 5000, damping: 1000, max_force: 50}
  - {name: left,  point: [0, 0.4, 0],  normal: [0, -1, 0], stiffness: 5000, damping: 1000, max_force: 50}
  - {name: right, point: [0, -0.4, 0], normal: [0, 1, 0],  stiffness: 5000, damping: 1000, max_force: 50}

# Hard limits enforced by the safety slot.
safety:                    # (required)
  max_tcp_speed: 0.25      # float (0, 0.25] m/s (required): hard speed limit at P, flange and TCP
  max_penetration: 0.02    # float (0, 1] m (required): hard containment behind every wall (TCP, flange)
  stop_time_s: 0.1         # float 0.01..0.5 s (0.1): time allowed to bring the robot to a hold
  max_joint_decel: [20, 20, 20, 35, 45, 45]   # 6 floats (0, 1000] rad/s^2 ([20, 20, 20, 35, 45, 45]): deceleration of a hold
  joint_margin_deg: 2.0    # float 0..90 deg (2): slow-down zone before each joint limit
  # Edges of guiding (board/robot.md "Edges"): near the arm's reach, the shoulder and wrist singularities
  # and every joint limit the tool meets a soft wall instead of a fault: in each zone a spring and damper
  # push it out (force growing with depth), and it comes to rest at the zone's stop line, never past it.
  edges:                   # (optional)
    joint_deg: 10          # float (0, 45] deg (10): zone before each joint's stop line (1 deg inside safety.joint_margin_deg)
    reach_m: 0.025         # float (0, 0.3] m (0.025): zone before the reach stop line (the wrist centre 0.02 m short of full stretch)
    shoulder_m: 0.10       # float (0, 0.5] m (0.1): zone before the shoulder stop line (the wrist centre 0.15 m from axis 1)
    wrist_deg: 10          # float (0, 45] deg (10): zone before the wrist stop line (|J5| = 10 deg)
    stiffness: 2000        # float (0, 20000] N/m (2000): spring of the zones at P: the resisting force grows by this per metre of depth
    damping: 600           # float 0..5000 N s/m (600): damper of the zones at P, against motion into an edge only

# Guidance modes (absent = one mode `free`, every axis free). README "Guidance modes".
# The first mode is active at boot, the pendant's `mode` button selects the next (cyclic)
# in any state; a change while guiding brings the velocity along newly locked axes to zero within
# the joints' acceleration limits, and they hold the pose reached when they stopped. Each mode:
#   name       string (required): 1..23 characters of letters, digits, _ and -, unique; log column `mode`
#   free       6 flags 0..1 ([1, 1, 1, 1, 1, 1]): [x, y, z, rx, ry, rz], 1 free / 0 locked, at least
#              one free: translations of P and rotations about axes through P. A locked axis does not
#              move at all while guiding (its pose is the one at mode entry)
#   frame      world | tool (world): the axes of the flags; tool = the TCP's axes at mode entry,
#              fixed while the mode stays active
#   scale      float (0, 1] (1): factor on the operator's wrench (fine positioning)
#   max_speed  float > 0 m/s (safety.max_tcp_speed): speed limit of P, flange, TCP and the monitored
#              points in this mode, at most safety.max_tcp_speed
#   space      cartesian | joint (cartesian): joint = the flags of `free` are the joints J1..J6; the
#              operator's wrench becomes joint torques J^T w, each free joint a virtual inertia with
#              damping, a locked joint does not move at all (config/guidance.md "Joint-space modes")
#   joint_inertia  6 floats (0, 1000] kg m^2 ([8, 8, 6, 0.3, 0.3, 0.2]): space joint: each joint's inertia
#   joint_damping  6 floats (0, 10000] N m s/rad ([60, 60, 40, 3, 3, 2]): space joint: each joint's damping
guidance:                  # (optional)
  modes:                   # list of 1 to 8 modes (required)
    - {name: free}
    - {name: translate, free: [1, 1, 1, 0, 0, 0], frame: world}      # orientation kept
    - {name: along_tool_z, free: [0, 0, 1, 0, 0, 0], frame: tool}    # a straight move along the tool axis
    - {name: table, free: [1, 1, 0, 0, 0, 1], frame: world}          # a point on a table: x, y, turn about z
    - {name: fine, scale: 0.25, max_speed: 0.05}                     # every axis, a quarter of the push, 50 mm/s
  # - {name: base, space: joint, free: [1, 0, 0, 0, 0, 0], joint_inertia: [8, 8, 6, 0.3, 0.3, 0.2], joint_damping: [60, 60, 40, 3, 3, 2]}
  #                          a joint-space mode (J1 alone), left out here: e_guidance steps through the five above

# Teaching and playback.
program:                   # (optional)
  record_rate_hz: 50       # float 1..500 Hz (50): rate of the continuous path recording
  playback_speed: 0.5      # float 0.01..1 (0.5): fraction of the joint / TCP speed limits used by playback
  playback_tolerance_m: 0.001   # float 1e-05..0.001 m (0.001): TCP must pass each fine point within this
  blend: 0.03              # float 0..1 m (0): fly-by radius of points without `blend` (0 = stop on each point,
                           #   else at least 0.001)
  move: linear             # joint | linear (joint): motion towards points without `move` (taught points too)
  path_tolerance: 0.002    # float 0.0001..0.05 m (0.002): significant points of a continuous recording: their playback passes within this of every recorded sample
  contact_force: 40        # float 5..1000 N (40): operator force at P that stops playback (fault contact);
                           #   above a hand resting on the handle, below the sensor range (130 N)
  contact_torque: 4        # float 0.5..100 N m (4): operator torque at P that stops playback (fault contact)
  force_search: 0.02       # float 0.001..0.1 m (0.02): force points: how far the TCP may advance along its z axis beyond the taught pose without contact (then fault contact_lost)

# Run log (`wtp run`).
log:                       # (optional)
  max_bytes: 100e6         # int >= 1000000 bytes (100000000): size cap of one log file
  keep: 5                  # int 1..1000 (5): rotated log files kept

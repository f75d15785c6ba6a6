// Cell configuration (config/cell.yaml): every key typed, range-checked and
// defaulted; derived values (normalised wall normals, friction coefficients of
// eqs 8-9, calibration inverse) computed on load. Boot time only: allocates.
//
// Field names mirror the YAML keys exactly (cfg.virtual_tool.damping.translational
// is `virtual_tool: damping: translational:`). Each key is declared once, in
// the key table of src/config/keys.cpp (type, range, default, unit, need,
// meaning; config/keys.md is written from it); a field's initializer here is
// that key's default, and tests/unit/test_config_keys.cpp holds the two equal.
#pragma once
#include <array>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "wtp/control/control.hpp"
#include "wtp/control/stability.hpp"
#include "wtp/math/math.hpp"
#include "wtp/yaml/yaml.hpp"

namespace wtp {

/// Sensor port implementation.
enum class SensorBoard : uint8_t { sim = 0, comedi };
/// C4G port implementation.
enum class C4gBoard : uint8_t { sim = 0, udp };
/// CAN (pendant / diagnostics) port implementation.
enum class CanBoard : uint8_t { sim = 0, socketcan, udp };

const char* to_string(SensorBoard b);
const char* to_string(C4gBoard b);
const char* to_string(CanBoard b);

/// `board:` — `sim` (all simulated), `cell` (comedi, udp, socketcan) or a per-port mapping.
struct BoardConfig {
  std::string name = "sim";               ///< "sim", "cell" or "custom" (per-port mapping)
  SensorBoard sensor = SensorBoard::sim;  ///< sensor port
  C4gBoard c4g = C4gBoard::sim;           ///< C4G port
  CanBoard can = CanBoard::sim;           ///< CAN port
  /// True when every port is simulated.
  bool all_sim() const { return sensor == SensorBoard::sim && c4g == C4gBoard::sim && can == CanBoard::sim; }
};

/// `rt:` real-time setup of the executive thread.
struct RtConfig {
  bool enforce = true;      ///< a missing RT right is an error (cell boards); ignored on all-sim
  int priority = 80;        ///< SCHED_FIFO priority, 1..98
  int cpu = 1;              ///< CPU to pin the RT thread to, -1 = no affinity
  bool lock_memory = true;  ///< mlockall(MCL_CURRENT | MCL_FUTURE)
  bool dma_latency = true;  ///< hold /dev/cpu_dma_latency at 0
};

/// `exec:` executive.
struct ExecConfig {
  int overrun_limit = 3;  ///< consecutive budget overruns of one slot -> fault `overrun`, >= 1
  /// `overrun_fault`: whether overruns beyond overrun_limit are the fault `overrun`.
  /// auto: where the real-time set-up is complete (PREEMPT_RT kernel, rt.cpu
  /// isolated, the rt knobs applied) or on the virtual clock; always; never.
  enum class OverrunFault : uint8_t { auto_detect = 0, always, never };
  OverrunFault overrun_fault = OverrunFault::auto_detect;  ///< default auto
  std::string watchdog;   ///< hardware watchdog device path, "" = none (box: /dev/watchdog)
  bool major_pacing = false;  ///< `pacing: major`: minor frames 1..19 run right after the C4G packet
                              ///< (emulated targets that cannot wake every 100 us); default `minor`
};

/// `c4g:` C4G open exchange (UDP).
struct C4gConfig {
  std::string bind = "0.0.0.0";        ///< IPv4 address the box listens on
  int port = 1000;                     ///< UDP port, 1..65535
  std::string peer = "192.168.0.2";    ///< the only source IPv4 address accepted
  double velocity_scale = 1.0;         ///< scale of the velocity field of the reply, > 0
  int missed_limit = 3;                ///< consecutive missed packets -> fault c4g_link, >= 1
  int jitter_tolerance_us = 1000;      ///< a packet up to this late still starts its own control cycle (the
                                       ///< major frame is held for it); later = missed, 100..1900 us
  int restart_after_ms = 200;          ///< a new start-up is a controller restart after the cycle stream was
                                       ///< silent this long (before: ignored), 10..60000 ms
  /// `stall_fault`: whether a host stall is the fault c4g_link. A stall: missed_limit or more
  /// packets missed in a row, then the stream goes on in sequence (nothing lost, only late).
  /// always: the fault at missed_limit (the real box); never: counted and reported, the fault
  /// only with a packet lost or restart_after_ms of silence; auto: always where the real-time
  /// set-up is complete (as exec.overrun_fault) and on the virtual clock, else never.
  enum class StallFault : uint8_t { auto_detect = 0, always, never };
  StallFault stall_fault = StallFault::auto_detect;  ///< default auto
  std::string sim;                     ///< simulated controller file as written (relative to the config dir);
                                       ///< "" = absent: the controller's built-in defaults, no file
  std::string sim_path;                ///< `sim` resolved against the config file's directory, "" when absent
  Mark sim_mark;                       ///< position of the `sim` value (messages about that file)
};

/// `can:` pendant and diagnostics bus.
struct CanConfig {
  std::string interface = "can0";  ///< SocketCAN interface name
  int node_id = 0x10;              ///< CANopen node id, 1..127 (hex accepted)
  int udp_port = 11898;            ///< UDP port of the `udp` CAN port, 1..65535
  int heartbeat_ms = 100;          ///< CANopen heartbeat period, 10..1000 ms
  int diag_period_ms = 50;         ///< diagnostics frame period, 20..100 ms
  int pendant_timeout_ms = 50;     ///< no valid pendant frame for this long -> pendant_lost, 10..1000 ms
  int channel_disagree_ms = 20;    ///< two enabling channels may disagree this long, 0..1000 ms
  bool auto_start = true;          ///< CANopen: operational right after boot-up (else pre-operational until NMT start)
  int sdo_timeout_ms = 1000;       ///< CANopen: a segmented SDO transfer idle this long is aborted, 10..60000 ms
  int torque_cob_id = 0;           ///< COB-ID of TPDO5 (operator torque), 0 = not sent; see canopen::check_tpdo_cob_id
  int slot_cob_id = 0;             ///< COB-ID of TPDO6 (slot timing), 0 = not sent
  int bus_cob_id = 0;              ///< COB-ID of TPDO7 (CAN bus status), 0 = not sent
  int tool_cob_id = 0;             ///< COB-ID of TPDO8 (tool identification outcome), 0 = not sent
};

/// Comedi analog reference.
enum class Aref : uint8_t { ground = 0, common, diff, other };
const char* to_string(Aref a);

/// `sensor.comedi:` acquisition.
struct ComediConfig {
  std::string device = "/dev/comedi0";      ///< device node
  int subdevice = 0;                        ///< analog input subdevice, >= 0
  std::array<int, 6> channels{{0, 1, 2, 3, 4, 5}};  ///< gauge channels, 6 distinct, >= 0
  int range = 0;                            ///< comedi range index, >= 0
  Aref aref = Aref::diff;                   ///< analog reference
  int buffer_scans = 4096;                  ///< streaming buffer size in scans, 16..1048576
};

/// `sensor.calibration:` volts -> (N, N m) in S.
struct CalibrationConfig {
  Mat6 matrix;             ///< 6x6 calibration (default: ATI FT8578 UserAxis rows)
  std::string serial;      ///< sensor serial, informational ("" = not given)
  Mat6 matrix_inv;         ///< derived: inverse of `matrix` ((N, N m) -> volts)
  double condition = 0.0;  ///< derived: 2-norm condition number of `matrix`
  CalibrationConfig();
};

/// Largest accepted condition number of the calibration matrix (2-norm,
/// sigma_max / sigma_min). A real 6-gauge calibration is around 1e2; above
/// 1e8 the inverse (used by the bias and the simulated sensor) loses more
/// than half of the double precision digits and the matrix is refused.
constexpr double kMaxCalibrationCondition = 1e8;

/// The FT8578 (ATI SI-130-10) UserAxis rows, volts -> (N, N m).
Mat6 default_calibration_matrix();

/// `sensor.deadband:` smooth deadband on the operator wrench (0 = off).
struct DeadbandConfig {
  double force = 0.0;   ///< N, >= 0
  double torque = 0.0;  ///< N m, >= 0
};

/// `sensor.limits:` measuring range per axis.
struct SensorLimitsConfig {
  Vec3 force = Vec3(130.0, 130.0, 400.0);  ///< N, each > 0
  Vec3 torque = Vec3(10.0, 10.0, 10.0);    ///< N m, each > 0
};

/// `sensor.stuck:` stuck-channel detection.
struct StuckConfig {
  bool enabled = false;      ///< detection on
  double window_s = 0.5;     ///< s a channel must stay constant, > 0
  int tolerance_counts = 0;  ///< ADC counts of change still counted as constant, >= 0
};

/// `sensor.drift:` hands-off drift tracking (config/sensor.md "Drift").
struct DriftConfig {
  bool enabled = true;          ///< track and correct the zero drift
  double window = 0.5;          ///< s, 0.05..10: averaging window of the residual
  double rate_force = 0.1;      ///< N/s, (0, 10]: rate bound (fault above; the tracker slews at twice it)
  double rate_torque = 0.01;    ///< N m/s, (0, 1]: rate bound of the torque
  double total_force = 10.0;    ///< N, (0, 130]: total bound (fault above)
  double total_torque = 1.0;    ///< N m, (0, 10]: total bound of the torque
  double load_force = 1.0;      ///< N, (0, 130]: a window's mean above it is a load, not learned
  double load_torque = 0.1;     ///< N m, (0, 10]: likewise for the torque
  double noise_force = 0.05;    ///< N, [0, 10]: a window's mean within it is not learned
  double noise_torque = 0.005;  ///< N m, [0, 1]: likewise for the torque
};

/// `sensor:` F/T sensor.
struct SensorConfig {
  ComediConfig comedi;
  CalibrationConfig calibration;
  bool bias_auto = true;               ///< `bias: auto` (taken at boot), else bias_v is used
  Vec6 bias_v = Vec6::Zero();          ///< fixed bias, volts (when !bias_auto)
  double bias_window_s = 0.1;          ///< averaging window of the auto bias, 0.001..2 s
  DeadbandConfig deadband;             ///< config/keys.md
  SensorLimitsConfig limits;           ///< range limits -> fault sensor_range
  double saturation_v = 9.9;           ///< |V| at or above which a channel is saturated, (0, 10]
  StuckConfig stuck;
  int missing_limit = 50;              ///< consecutive 10 kHz slots without a scan -> sensor_read, >= 1
  DriftConfig drift;                   ///< hands-off drift tracking
};

/// `{xyz, rpy}` transform: m, and fixed-axis rpy rad (R = Rz(yaw) Ry(pitch) Rx(roll)).
struct XyzRpy {
  Vec3 xyz = Vec3::Zero();  ///< m
  Vec3 rpy = Vec3::Zero();  ///< rad
  /// The transform as a Pose.
  Pose pose() const { return make_pose(xyz, rpy); }
};

/// `robot:`
struct RobotConfig {
  std::string model = "comau_smart_six";  ///< only value accepted
  XyzRpy flange_to_sensor;                ///< S w.r.t. flange (config/keys.md)
};

/// `tool:` real tool + handle on the sensor (config/keys.md).
struct ToolConfig {
  double mass = 1.0;                  ///< kg, >= 0; its weight is compensated
  Vec3 com = Vec3(0, 0, 0.05);        ///< centre of mass, m, in S
  XyzRpy grasp;                       ///< P w.r.t. S
  XyzRpy tcp;                         ///< TCP w.r.t. P
  std::vector<Vec3> monitored_points; ///< extra points in P (m), kept under the speed limit and inside walls
};

/// Which end of eq 8's transition is fitted (the control module's type: one home).
using control::FrictionFit;
const char* to_string(FrictionFit f);

/// `virtual_tool.damping:`
struct DampingConfig {
  double translational = 50.0;  ///< D_t, N s/m, > 0 (used when variable_damping is absent)
  double rotational = 10.0;     ///< D_r, N m s/rad, > 0
};

/// `virtual_tool.variable_damping:` eq (8), optional.
struct VariableDampingConfig {
  bool enabled = false;               ///< key present
  double d_min = 50.0;                ///< N s/m, > 0
  double d_max = 100.0;               ///< N s/m, > control::kFrictionMinDMaxOverDMin * d_min
  double v_min = 0.010;               ///< m/s, > 0
  double v_max = 0.040;               ///< m/s, > v_min
  FrictionFit fit = FrictionFit::v_max;  ///< v_max: D(v_max) = 1.01 d_min; v_min: D(v_min) = 0.99 d_max
};

/// `virtual_tool.speed_limit:` eq (9), optional.
struct SpeedLimitConfig {
  bool enabled = false;  ///< key present
  double v_safe = 0.25;  ///< m/s, > 0, centre of the safety ramp
  double d_safe = 800.0; ///< N s/m, > d_max (or > damping.translational)
  double dv_safe = 0.01; ///< m/s, > 0, width of the ramp (b2 = 2/dv_safe)
};

/// `virtual_tool:` (config/keys.md).
struct VirtualToolConfig {
  double mass = 50.0;                         ///< m, kg, > 0
  Vec3 inertia = Vec3(0.05, 0.05, 0.05);      ///< diagonal of P_I_B, kg m^2, each > 0
  Vec3 com = Vec3::Zero();                    ///< P_r_B,P, m
  bool gravity = false;                       ///< operator feels m g
  DampingConfig damping;
  VariableDampingConfig variable_damping;
  SpeedLimitConfig speed_limit;
  /// `virtual_tool.stability:` the stability observer (optional; absent = on with the defaults of
  /// control::StabilitySpec, README "Stability observer").
  control::StabilitySpec stability;
  control::FrictionParams friction;           ///< derived on load: control::make_friction(friction_spec())
  /// The friction description of eqs (8)-(9) for the control module.
  control::FrictionSpec friction_spec() const;
};

/// One `walls:` entry: soft wall acting on the TCP (config/keys.md).
struct WallConfig {
  std::string name;                  ///< unique, non-empty
  Vec3 point = Vec3::Zero();         ///< a point on the plane, world, m
  Vec3 normal = Vec3::UnitX();       ///< unit normal into the allowed region (normalised on load)
  double stiffness = 5000.0;         ///< K, N/m, > 0
  double damping = 1000.0;           ///< D, N s/m, >= 0
  double max_force = 50.0;           ///< N, > 0
};
constexpr std::size_t kMaxMonitoredPoints = 8;  ///< most extra monitored points per tool

/// `safety.edges:` the edges of guiding (board/robot.md "Edges"): zone widths in front of each stop line.
struct EdgesConfig {
  double joint_deg = 10.0;     ///< deg, (0, 45]: zone before each joint's stop line
  double reach_m = 0.025;      ///< m, (0, 0.3]: zone before the reach stop line
  double shoulder_m = 0.10;    ///< m, (0, 0.5]: zone before the shoulder stop line
  double wrist_deg = 10.0;     ///< deg, (0, 45]: zone before the wrist stop line
  double stiffness = 2000.0;   ///< N/m, (0, 20000]: spring of the zones at P
  double damping = 600.0;      ///< N s/m, 0..5000: damper of the zones at P (one-sided)
};

/// `safety:`
struct SafetyConfig {
  double max_tcp_speed = 0.25;     ///< m/s, (0, 0.25], hard limit at P, flange, TCP (config/keys.md)
  double max_penetration = 0.02;   ///< m, > 0, hard containment behind walls (config/keys.md)
  double stop_time_s = 0.1;        ///< s, 0.01..0.5, time allowed to bring the robot to a hold
  Vec6 max_joint_decel = (Vec6() << 20, 20, 20, 35, 45, 45).finished();  ///< rad/s^2, each > 0
  double joint_margin_deg = 2.0;   ///< deg, >= 0, slow-down zone before each joint limit
  EdgesConfig edges;               ///< `safety.edges:` (optional; absent = the defaults)
};

/// One `guidance.modes` entry (README "Guidance modes").
struct GuidanceModeConfig {
  std::string name = "free";          ///< unique, 1..23 characters of A-Z a-z 0-9 _ -
  std::array<bool, 6> free{{true, true, true, true, true, true}};  ///< [x, y, z, rx, ry, rz]: true = free; one at least
  bool tool_frame = false;            ///< `frame: tool` (the TCP's axes at mode entry); default `world`
  double scale = 1.0;                 ///< (0, 1]: factor on the operator's wrench
  double max_speed = 0.25;            ///< m/s, (0, safety.max_tcp_speed]; default safety.max_tcp_speed
  bool joint_space = false;           ///< `space: joint`: `free` flags J1..J6, each free joint a virtual inertia
  Vec6 joint_inertia = (Vec6() << 8, 8, 6, 0.3, 0.3, 0.2).finished();  ///< kg m^2, each (0, 1000]: space joint
  Vec6 joint_damping = (Vec6() << 60, 60, 40, 3, 3, 2).finished();     ///< N m s/rad, each (0, 10000]: space joint
};
constexpr std::size_t kMaxGuidanceModes = 8;      ///< most guidance modes
constexpr std::size_t kMaxGuidanceNameChars = 23; ///< longest mode name

/// `guidance:` (optional; absent = one mode `free`, every axis free).
struct GuidanceConfig {
  std::vector<GuidanceModeConfig> modes{GuidanceModeConfig{}};  ///< 1..8; the first is active at boot
};

/// `program:`
struct ProgramConfig {
  double record_rate_hz = 50.0;         ///< path recording rate, 1..500 Hz
  double playback_speed = 0.5;          ///< fraction of the limits used by playback, (0, 1]
  double playback_tolerance_m = 0.001;  ///< TCP tolerance at each point, (0, 0.001] m
  // Production playback (README, "Production playback").
  double blend = 0.0;                   ///< m, [0, 1]: fly-by radius of points without `blend` (0 = fine)
  bool move_linear = false;             ///< `move`: joint (false) | linear: motion of points without `move`
  double path_tolerance = 0.002;        ///< m, [0.0001, 0.05]: significant points' playback within this of every path sample
  double contact_force = 40.0;          ///< N, (0, 1000]: operator force at P that stops playback (fault contact)
  double contact_torque = 4.0;          ///< N m, (0, 100]: operator torque at P that stops playback
  double force_search = 0.02;           ///< m, [0.001, 0.1]: force points' advance along tool z without contact
};

/// `log:`
struct LogConfig {
  int64_t max_bytes = 100000000;  ///< size cap of one log file on `wtp run`, >= 1e6
  int keep = 5;                   ///< rotated files kept, >= 1
};

/// The whole configuration.
struct Config {
  BoardConfig board;
  RtConfig rt;
  ExecConfig exec;
  C4gConfig c4g;
  CanConfig can;
  SensorConfig sensor;
  RobotConfig robot;
  ToolConfig tool;
  VirtualToolConfig virtual_tool;
  std::vector<WallConfig> walls;
  SafetyConfig safety;
  GuidanceConfig guidance;
  ProgramConfig program;
  LogConfig log;
  std::string source;   ///< file name it was loaded from
  std::string hash;     ///< config_hash(): FNV-1a 64 of the file bytes, 16 hex digits
};

/// Loads and validates a configuration from its text; `name` stands for the
/// file name in messages and for resolving relative paths (c4g.sim, not
/// opened here). On any problem every error goes to `diag`, false is returned
/// and `out` is left untouched (no partial state). Limits: InputKind::config.
bool load_config_string(const std::string& text, const std::string& name, Config& out, Diagnostics& diag);

/// The TCP in the flange frame: flange_to_sensor * grasp * tcp.
inline Pose flange_T_tcp(const Config& c) {
  return c.robot.flange_to_sensor.pose() * c.tool.grasp.pose() * c.tool.tcp.pose();
}

/// FNV-1a 64-bit hash of `bytes` as 16 lower-case hex digits.
std::string config_hash(const std::string& bytes);

/// Human summary: board, robot, sensor, tool, virtual tool (with friction
/// coefficients), walls, limits. The slot table is printed after it by the caller.
void print_config_summary(const Config& cfg, std::ostream& os);

}  // namespace wtp

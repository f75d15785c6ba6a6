// Scenario file of `wtp sim --scenario` (config/scenario.md): loader with strict
// validation, and pure evaluation helpers (operator wrench, enabling device).
// Loading allocates (boot time); the evaluation helpers do not allocate.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "wtp/math/math.hpp"
#include "wtp/math/types.hpp"
#include "wtp/yaml/yaml.hpp"

namespace wtp {

/// One key of the operator wrench, applied at P in the world frame.
struct OperatorKey {
  double t = 0.0;                 ///< s, >= 0
  Vec3 force = Vec3::Zero();      ///< N (zero when left out of the key)
  Vec3 torque = Vec3::Zero();     ///< N m (zero when left out of the key)
};

/// One intended position of the hand (`operator.targets`): P at `p` by time `t`.
struct HandTarget {
  double t = 0.0;            ///< s, > 0: reached by then (the move starts at the previous target's t)
  Vec3 p = Vec3::Zero();     ///< m, world: intended position of P
};

/// Tremor of the hand (`operator.tremor`): a sinusoidal force on each world axis.
struct HandTremor {
  double force = 0.0;        ///< N, amplitude per axis, >= 0 (0 = none)
  double hz = 9.0;           ///< Hz, frequency, (0, 50]
};

/// `operator: {model: hand, ...}`: a hand that grips P and follows an intent (README,
/// "The hand"). Force on P, world frame: K (x_d - x_P) + D (v_d - v_P) - m a_P + tremor.
struct HandSpec {
  bool enabled = false;                  ///< `operator` is a hand (not a wrench list)
  double mass = 2.0;                     ///< kg, [0, 20]: hand and forearm, moved with P
  Vec3 stiffness = Vec3(800, 800, 800);  ///< N/m per world axis, [0, 1e5]
  Vec3 damping = Vec3(40, 40, 40);       ///< N s/m per world axis, [0, 1e4]
  HandTremor tremor;                     ///< optional
  std::vector<HandTarget> targets;       ///< strictly increasing t; may be empty (the hand holds where it gripped)
  double grip_t = -1.0;                  ///< s: first `center` key of `enabling` (the hand grips then); < 0 never
};

/// One key of the three-position enabling device (piecewise constant).
struct EnableKey {
  double t = 0.0;                     ///< s, >= 0
  Enable position = Enable::released; ///< released | center | panic
};

/// One pendant button press (a rising edge at `t`).
struct PendantPress {
  double t = 0.0;                       ///< s, >= 0
  Button button = Button::record_point; ///< record_point | record_toggle | play | stop | reset | bias
};

/// Injected fault kinds (config/scenario.md names).
enum class FaultKind : uint8_t {
  c4g_drop = 0,       ///< no C4G packets
  c4g_late,           ///< C4G packets late by delay_us
  sensor_stuck,       ///< one channel frozen (channel)
  sensor_saturate,    ///< one channel at the rail (channel)
  sensor_disconnect,  ///< no scans at all
  pendant_silence,    ///< no pendant frames
  pendant_bad_crc,    ///< pendant frames with a wrong CRC
  slot_overrun,       ///< one slot takes extra_us longer (slot)
  c4g_reorder,        ///< C4G packets swapped in pairs (the second of two arrives first)
  c4g_drive_off,      ///< the simulated controller's drives off (the robot braked), on again at the end
  sensor_drift        ///< the gauges' zero drifts at `rate` (S, per second) over the window, the offset stays
};
constexpr int kFaultKindCount = 11;
/// Contract name of a fault kind.
const char* to_string(FaultKind k);
/// Parses a fault-kind name of config/scenario.md; false if unknown.
bool parse_fault_kind(const std::string& s, FaultKind& out);

/// One injected fault, active on [t, t + duration).
struct FaultInjection {
  double t = 0.0;                        ///< s, >= 0
  FaultKind kind = FaultKind::c4g_drop;  ///< what is injected
  double duration = 0.0;                 ///< s, > 0
  int channel = -1;                      ///< 0..5 for sensor_stuck / sensor_saturate, else -1
  int64_t delay_us = 0;                  ///< > 0 for c4g_late, else 0
  std::string slot;                      ///< slot name for slot_overrun, else ""
  int64_t extra_us = 0;                  ///< > 0 for slot_overrun, else 0
  Vec6 rate = Vec6::Zero();              ///< sensor_drift: N/s (force), N m/s (torque) in S, each -100..100
};

/// `noise:` standard deviation of each 10 kHz sample of the S-frame wrench.
struct NoiseSpec {
  double force = 0.0;   ///< N, >= 0
  double torque = 0.0;  ///< N m, >= 0
};

/// `true_tool:` the tool the simulated sensor really carries (README "Tool
/// identification"); absent = the configuration's `tool` (mass and com).
struct TrueToolSpec {
  bool given = false;       ///< the key is present
  double mass = 0.0;        ///< kg, 0..100 (as tool.mass)
  Vec3 com = Vec3::Zero();  ///< centre of mass in S, m, each -10..10 (as tool.com)
};

/// `surfaces:` one plane of the simulated cell that the TCP touches (config/scenario.md
/// "Surfaces"): behind the plane (against the normal) the tool tip feels the reaction
/// stiffness x depth along the normal and Coulomb friction against its sliding.
struct SurfaceSpec {
  Vec3 point = Vec3::Zero();             ///< m, world: a point of the plane, each -10..10
  Vec3 normal = Vec3(0, 0, 1);           ///< unit (normalised on load), world: out of the material
  double stiffness_npm = 0.0;            ///< N/m, [100, 1e7]: reaction per metre of depth
  double friction = 0.0;                 ///< Coulomb coefficient, [0, 2]: tangential force / normal force
};
/// Most planes in `surfaces`.
constexpr std::size_t kMaxSurfaces = 16;

/// A whole scenario. Every list has strictly increasing times in [0, duration].
struct Scenario {
  double duration = 0.0;                   ///< s of simulated time, (0, kMaxScenarioDuration_s] (required)
  Vec6 initial_joints = Vec6::Zero();      ///< rad (required)
  NoiseSpec noise;                         ///< optional, default 0
  double drive_on_at = 0.0;                ///< s, when the simulated C4G reports drive on, in [0, duration]
  TrueToolSpec true_tool;                  ///< optional: the real tool on the simulated sensor
  std::vector<OperatorKey> operator_keys;  ///< `operator:` as a wrench list (a C++ keyword, hence the name)
  HandSpec hand;                           ///< `operator:` as a hand (then operator_keys is empty)
  std::vector<EnableKey> enabling;         ///< `enabling:`
  std::vector<PendantPress> pendant;       ///< `pendant:`
  std::vector<FaultInjection> faults;      ///< `faults:`
  std::vector<SurfaceSpec> surfaces;       ///< `surfaces:` planes the TCP touches (at most kMaxSurfaces)
  std::string source;                      ///< file name it was loaded from
};

/// Longest scenario, s of simulated time (nothing in the model grows with it,
/// but a run does: the log, the taught path).
constexpr double kMaxScenarioDuration_s = 3600.0;
/// Most keys in each of `operator`, `enabling`, `pendant`, `faults` (checked
/// while parsing: the list after the last allowed key is refused there).
constexpr std::size_t kMaxScenarioKeys = 100000;

/// Loads and validates a scenario from its text; `name` stands for the file
/// name in messages. On any problem every error goes to `diag`, false is
/// returned and `out` is untouched. Limits: InputKind::scenario; the keyed
/// lists are read item by item while parsing (memory of the output only).
bool load_scenario_string(const std::string& text, const std::string& name, Scenario& out, Diagnostics& diag);

/// Operator wrench [force N; torque N m] of the wrench list at time t_s: zero
/// before the first key, piecewise linear between keys, held after the last
/// (zero for a hand: its force depends on the robot, see wtp/sim/hand.hpp).
Vec6 operator_wrench_at(const Scenario& s, double t_s);
/// Enabling device at t_s: released before the first key, else the position
/// of the last key with key.t <= t_s.
Enable enabling_at(const Scenario& s, double t_s);
/// True when `f` is active at t_s: f.t <= t_s < f.t + f.duration.
inline bool fault_active(const FaultInjection& f, double t_s) { return t_s >= f.t && t_s < f.t + f.duration; }

}  // namespace wtp

// Layer 2: the safety supervisor (500 Hz slot "safety"), pure. It implements
// the safety procedure of the paper's section 3.1 (drive power switched on
// from outside the cell, three-position enabling device, 250 mm/s at flange
// and TCP) as the box state machine of config/log.md, monitors every
// fault of the list in config/log.md and brings the robot to rest with a bounded
// deceleration. It never switches drive power and never replaces the C4G's
// wired safety chain: it is the monitored second channel.
//
// State machine (one call of safety_step per 2 ms control cycle):
//
//   boot --c4g link up--> drive_off --C4G drive on--> (bias window: state
//   stays drive_off, take_bias = 1 for bias_time_s, then wait for bias_done)
//   --> ready (robot held)
//   (no valid pendant frame since boot: the box waits in drive_off, not
//   ready, and a silent pendant is no fault until it has been seen once)
//   ready --released seen in ready, then center--> guiding
//   ready --play | step_fwd | step_back, device at center held since a release,
//           program loaded--> playback (SafetyOutputs::started_by says which)
//   ready --identify, device at center held since a release--> identify
//   guiding --the same buttons--> stopping --at rest--> playback | identify
//   guiding/playback --device not center | stop | program (or step) done--> stopping --at rest--> ready
//   identify --device not center | stop | identification done--> stopping --at rest--> ready
//   any state --fault entry--> stopping --at rest--> fault
//   fault --reset, device released, no fault active--> ready
//   ready --bias button, device released--> ready with a new bias window
//
// A device that goes panic -> center (position 3 -> 2) never enables motion
// (IEC 60204-1 10.9): guiding needs a `released` seen in `ready` first, and
// `play` needs center held continuously since a `released`. `released` is
// always a position both channels agree on: a frame whose channels disagree
// reads `unknown` (no motion, no reset, no bias) and changes nothing the edge
// rules remember (they go by SafetyInputs::enable_held meanwhile), so it
// neither arms nor counts as the released half of a released -> center edge.
//
// The EMCY frame of each fault (its code and error register bits) is the
// CANopen module's: include/wtp/can/emcy.hpp.
#pragma once
#include <array>
#include <cstdint>

#include "wtp/math/math.hpp"
#include "wtp/math/types.hpp"

namespace wtp {

/// Per-joint deceleration limits of the Smart SiX (board/robot.md), rad/s^2.
inline Joints default_max_joint_decel() { return (Joints() << 20, 20, 20, 35, 45, 45).finished(); }

/// Safety parameters (the integrator maps `safety.*`, `sensor.*`, `exec.*` onto these).
struct SafetyParams {
  double stop_time_s = 0.1;             ///< s, (0, 1]: time to bring the robot to rest (safety.stop_time_s)
  Joints max_joint_decel = default_max_joint_decel();  ///< rad/s^2, each > 0 (safety.max_joint_decel)
  double bias_time_s = 0.1;             ///< s, > 0: bias window, take_bias is high this long (sensor.bias_window_s)
  bool auto_bias = true;                ///< take the bias at drive-on (false: fixed bias, ready at drive-on)
  double max_tcp_speed_mps = 0.25;      ///< m/s, (0, 0.25] (safety.max_tcp_speed)
  double speed_fault_factor = 1.02;     ///< speed_limit fault above this x max_tcp_speed_mps (config/keys.md)
  double max_penetration_m = 0.02;      ///< m, > 0 (safety.max_penetration)
  double penetration_fault_factor = 1.02;  ///< penetration fault above this x max_penetration_m (config/keys.md)
  int overrun_limit = 3;                ///< >= 1: a slot over budget this many times in a row -> overrun
  bool overrun_fault = true;            ///< overruns beyond overrun_limit are the fault `overrun`; false: counted
                                        ///< and reported only (exec.overrun_fault, resolved at start)
};

/// Inputs of one safety cycle, all sampled in the same control cycle.
struct SafetyInputs {
  // Enabling device and pendant (PendantMonitor::sample of this cycle).
  Enable enable = Enable::unknown;      ///< debounced enabling position both channels agree on (unknown: no
                                        ///< valid frame, or the channels disagree)
  Enable enable_held = Enable::unknown; ///< while the channels disagree (enable unknown, within
                                        ///< can.channel_disagree_ms): the last position they agreed on
                                        ///< (PendantReading::held); the edge rules go by it, motion never
  ButtonMask button_edges = 0;          ///< rising edges since the last cycle, bit i = Button(i)
  bool pendant_lost = false;            ///< no valid pendant frame for can.pendant_timeout_ms
  bool pendant_waiting = false;         ///< no valid pendant frame since boot yet: the box waits (not ready)
                                        ///< and pendant_lost is not raised (README "CAN")
  bool pendant_invalid = false;         ///< invalid pendant frame, or channels A/B disagreeing too long
  // C4G link.
  bool c4g_link_ok = false;             ///< cyclic exchange running (handshake done, no loss beyond the link's limit)
  bool c4g_drive_on = false;            ///< the C4G reports DRIVE_ON
  bool c4g_following_error = false;     ///< the C4G reports a following error (mode 508)
  // Sensing chain.
  FaultMask sensor_faults = 0;          ///< sensing chain fault bits (sensor_range..sensor_read, sensor_drift;
                                        ///< others ignored)
  bool bias_done = false;               ///< the bias requested by the last take_bias window is complete
  // Motion monitoring (from the references about to be sent).
  double max_point_speed_mps = 0.0;     ///< m/s, >= 0: largest speed of P, flange, TCP
  double max_penetration_m = 0.0;       ///< m, >= 0: largest penetration of TCP/flange behind any wall
  bool joint_limit = false;             ///< a joint reference beyond its limit
  bool ik_failed = false;               ///< inverse kinematics found no solution
  int overrun_streak = 0;               ///< >= 0: longest current run of consecutive budget overruns of any slot
  int overrun_slot = -1;                ///< index of that slot (EMCY detail), -1 none
  bool non_finite = false;              ///< a non-finite value on the way to the robot
  bool contact = false;                 ///< playback / stepping: the wrench at P exceeds program.contact_force / _torque
  bool contact_lost = false;            ///< playback: a force point found no contact within program.force_search
  bool c4g_invalid = false;             ///< the controller sent implausible data (non-finite, unknown mode, a joint jump)
  // Program.
  bool program_loaded = false;          ///< a program is loaded for playback
  bool program_done = false;            ///< playback reached its last point (or a step its point) and is at rest
  bool identify_done = false;           ///< the tool identification is back at its start pose, at rest
  // Joint references (rad, rad/s): the ones sent to the C4G in the previous cycle, and the actual joints.
  Joints q_ref_rad = Joints::Zero();    ///< last joint reference sent, rad
  Joints dq_ref_rad = Joints::Zero();   ///< its velocity, rad/s
  Joints q_actual_rad = Joints::Zero(); ///< actual joints reported by the C4G, rad
  bool packet_answered = true;          ///< this cycle's references answer a C4G cycle packet: the stopping ramp
                                        ///< advances one cycle; false (the packet late or lost): it holds
};

/// Stopping ramp (category 2 stop): from the reference and velocity at the
/// start of stopping, every joint decelerates linearly with the same time
/// scaling, q(t) = q0 + dq0 (t - t^2 / 2T) for t < T, so the joint-space path
/// is kept, the velocity is continuous and there is no position step. T is
/// the stop time (deceleration |dq0_i| / T), lengthened only if a joint would
/// exceed its deceleration limit: T = max(t_stop, max_i |dq0_i| / a_max_i).
/// The ramp advances one control cycle per C4G cycle packet answered
/// (SafetyInputs::packet_answered). Nothing is ramped that no servo follows:
/// with the drives off (the C4G's latest packet says so: the robot is braked)
/// the stop takes the measured joints at once, at rest; with the link lost it
/// keeps the reference the controller last had, at rest (the controller stops
/// the robot itself).
class StopRamp {
 public:
  /// Starts a ramp from q0 (rad) and dq0 (rad/s). Non-finite dq0 is taken as 0.
  void start(const Joints& q0, const Joints& dq0, const Joints& max_decel_rad_s2, double stop_time_s);
  /// Advances by dt_s (> 0) and writes the reference of this cycle.
  void step(double dt_s, Joints& q_rad, Joints& dq_rad);
  /// True once the reference is at rest (elapsed >= duration).
  bool done() const { return elapsed_s_ >= duration_s_ - 1e-12; }
  /// Ramp duration T, s (0 when starting at rest).
  double duration_s() const { return duration_s_; }
  /// Time since start, s.
  double elapsed_s() const { return elapsed_s_; }
  /// Deceleration of joint i, rad/s^2 (|dq0_i| / T).
  double decel_rad_s2(int i) const;
  /// Final rest position, rad (q0 + dq0 T / 2).
  Joints rest_rad() const { return q0_ + dq0_ * (0.5 * duration_s_); }

 private:
  Joints q0_ = Joints::Zero();
  Joints dq0_ = Joints::Zero();
  double duration_s_ = 0.0;
  double elapsed_s_ = 0.0;
};

/// Bias sub-phase (the bias is not a box state).
enum class BiasPhase : uint8_t { none = 0, window, waiting };

/// Persistent state of the supervisor (value type; zero-initialised = boot).
struct SafetyState {
  BoxState state = BoxState::boot;  ///< current box state
  BoxState after_stop = BoxState::ready;  ///< where stopping goes when at rest (ready, playback; fault wins)
  FaultMask latched = 0;            ///< faults latched since the last reset
  FaultMask prev_active = 0;        ///< active mask of the previous cycle (entry detection)
  bool link_seen = false;           ///< the C4G link has been up at least once
  bool drive_seen_on = false;       ///< the C4G has reported drive on at least once
  bool bias_valid = false;          ///< a bias has been completed
  BiasPhase bias_phase = BiasPhase::none;  ///< bias request in progress
  double bias_elapsed_s = 0.0;      ///< s spent in the bias window
  bool armed = false;               ///< `released` seen in ready (a center then starts guiding)
  bool center_chain = false;        ///< device at center continuously since a `released`
  Enable prev_enable = Enable::unknown;  ///< enabling position of the previous cycle (the held one while the
                                         ///< channels disagreed)
  bool hold_valid = false;          ///< q_hold_rad is set
  Joints q_hold_rad = Joints::Zero();    ///< rad: where the robot is held
  StopRamp ramp;                    ///< active while state == stopping
  Button started_by = Button::play; ///< the button that asked for the playback / identification being entered
  uint32_t cycles = 0;              ///< cycles run
};

/// Outputs of one safety cycle.
struct SafetyOutputs {
  BoxState state = BoxState::boot;  ///< state after this cycle (log column `state`)
  bool motion_allowed = false;      ///< guiding/playback: the admittance/playback references may be sent
  bool hold = true;                 ///< send q_cmd_rad with zero velocity (robot held)
  bool stopping = false;            ///< send q_cmd_rad / dq_cmd_rad of the stopping ramp
  bool take_bias = false;           ///< sensing chain: average for the bias during this cycle
  bool biasing = false;             ///< a bias is in progress (window or waiting): guiding refused
  Joints q_cmd_rad = Joints::Zero();   ///< rad: reference to send when !motion_allowed
  Joints dq_cmd_rad = Joints::Zero();  ///< rad/s: its velocity (0 on hold)
  FaultMask faults_active = 0;      ///< faults detected in this cycle
  FaultMask faults_latched = 0;     ///< faults latched since the last reset (includes active)
  Fault fault = Fault::none;        ///< first latched fault in priority order (log column `fault`)
  FaultMask new_faults = 0;         ///< fault entries of this cycle (one EMCY each)
  std::array<uint16_t, kFaultCount> detail{};  ///< EMCY detail of each new fault (see fault_detail)
  bool reset_accepted = false;      ///< a reset cleared the latched faults this cycle (EMCY 0x0000)
  int started_by = -1;              ///< playback or identify entered this cycle: the Button that asked for it, else -1
  bool waiting_pendant = false;     ///< held out of ready: no valid pendant frame since boot ("waiting for the pendant")
};

/// One safety cycle: fault detection, state transitions and the command
/// replacing the references when motion is not allowed. Pure; dt_s > 0 is the
/// control period (0.002 s). A fault reacts in the same call that sees it.
void safety_step(const SafetyParams& p, const SafetyInputs& in, SafetyState& st, SafetyOutputs& out,
                 double dt_s);

/// Faults of this cycle from the inputs (used by safety_step; exposed for tests).
FaultMask detect_faults(const SafetyParams& p, const SafetyInputs& in, const SafetyState& st);

/// EMCY detail value of a fault entry: speed_limit mm/s, penetration 0.01 mm,
/// overrun slot index, sensor faults the sensing mask's low 16 bits, else 0.
uint16_t fault_detail(Fault f, const SafetyInputs& in);

/// Joint limits the last-line check holds (README, "Robot model").
struct ReferenceLimits {
  Joints q_min_rad = Joints::Zero();     ///< lower joint limits, rad
  Joints q_max_rad = Joints::Zero();     ///< upper joint limits, rad
  Joints dq_max_radps = Joints::Zero();  ///< joint speed limits, rad/s (> 0)
};

/// The references to send this cycle, after safety_step: the motion's
/// candidate (q_cand, dq_cand) while the supervisor allows motion in guiding,
/// playback or identify, else its hold or stopping-ramp command. Then the last line
/// before the robot: finite, every |dq_i| within its limit (1e-4 relative
/// slack), q within the joint limits unless the previous reference q_prev was
/// already outside them. A failing check sends a hold at q_prev (zero
/// velocity) and returns false (the caller reports non_finite).
bool select_references(const SafetyOutputs& o, const Joints& q_cand, const Joints& dq_cand, const Joints& q_prev,
                       const ReferenceLimits& lim, Joints& q, Joints& dq);
/// True in the states whose references come from a motion source (guiding, playback, identify).
inline bool motion_state(BoxState s) {
  return s == BoxState::guiding || s == BoxState::playback || s == BoxState::identify;
}


/// Orderly exit (SIGINT/SIGTERM of `wtp run`, the end of a scenario): the
/// request becomes one `stop` edge, as if the pendant's stop button was
/// pressed, and the enabling device reads `released` from then on; once the
/// robot has been at rest (not guiding, playback or stopping) for two cycles,
/// the C4G is told to leave open mode.
class ShutdownSequence {
 public:
  /// Before safety_step: the edges to use this cycle (the stop edge once after the request).
  ButtonMask edges(bool requested, ButtonMask edges_in);
  /// Before safety_step: the enabling position to use.
  Enable enable(bool requested, Enable e) const { return requested ? Enable::released : e; }
  /// After safety_step with the new state: true from the cycle the exit request is due on.
  bool after_step(bool requested, BoxState s);
  /// The exit request went out (the controller leaving open mode is no fault then).
  bool done() const { return done_; }

 private:
  bool stop_sent_ = false, done_ = false;
  int rest_cycles_ = 0;
};

/// Mask of the sensing chain's faults (sensor_range..sensor_read, sensor_drift).
constexpr FaultMask kSensorFaultMask = fault_bit(Fault::sensor_range) | fault_bit(Fault::sensor_saturated) |
                                       fault_bit(Fault::sensor_stuck) | fault_bit(Fault::sensor_nan) |
                                       fault_bit(Fault::sensor_read) | fault_bit(Fault::sensor_drift);

}  // namespace wtp

// The box core: the stages of the control pipeline, each owning its state,
// and the typed values they hand to each other. No port, no clock, no
// pointer out: each stage function takes what it reads `const&` and its own
// state `&`, so a unit test drives it with literal values
// (tests/unit/test_box_slots.cpp).
//
//   stage       state          reads                                   publishes
//   link        LinkStage      C4G datagrams, the command               LinkView, replies
//   sense       SenseStage     DAQ scans, LinkView, the verdict, pendant WrenchAtP
//   pendant     PendantStage   pendant frames                           PendantReading
//   motion      MotionStage    WrenchAtP, LinkView, verdict, command    MotionRef
//   safety      SafetyStage    all of the above                         verdict, JointCommand
//   teach       TeachStage     verdict, command                         program events
//   record      LogStage       everything published                     log row, CycleKinematics
//   diag        DiagStage      everything published                     CAN frames
//
// The slot table of include/wtp/box/box.hpp calls the stages in this order; its
// rows (src/box/box.cpp) are the whole data flow of a cycle.
#pragma once
#include <array>
#include <climits>
#include <cstdint>
#include <string>
#include <vector>

#include "wtp/box/io.hpp"
#include "wtp/link/c4g.hpp"
#include "wtp/can/can.hpp"
#include "wtp/can/canopen.hpp"
#include "wtp/config/config.hpp"
#include "wtp/control/control.hpp"
#include "wtp/exec/exec.hpp"
#include "wtp/guidance/cycle.hpp"
#include "wtp/identify/identify.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/program/recorder.hpp"
#include "wtp/program/program_file.hpp"
#include "wtp/program/motion.hpp"
#include "wtp/control/reference.hpp"
#include "wtp/box/runlog.hpp"
#include "wtp/safety/safety.hpp"
#include "wtp/sense/sense.hpp"
#include "wtp/program/trajectory.hpp"
#include "wtp/program/force.hpp"

namespace wtp {

/// Options that are not configuration.
struct BoxOptions {
  bool exact_reference = false;  ///< integrate the exact nonlinear model beside the filters (sim)
};

// ====================================================================== parameters (boot time, then read only)

/// The robot and the cell, shared by every stage that moves or judges the arm.
struct CellParams {
  kin::IkParams ik{};                ///< the robot model (kin), the inverse kinematics' bounds
  control::WatchedPoints watched{};  ///< flange -> P, TCP and the tool's monitored points
  control::WallSet walls{};          ///< virtual walls
  ReferenceLimits limits{};          ///< joint limits of the last-line check
  Pose flange_T_S{};                 ///< the sensor w.r.t. the flange
  std::vector<std::string> wall_names;  ///< walls[i].name, for the messages of refused motions (boot time)
};

/// The sensing chain: DAQ format, gauges, calibration, health.
struct SenseParams {
  AdcFormat fmt{};                   ///< the DAQ's count-to-volt mapping
  sense::AdcParams adc{};            ///< rails, stuck detection
  sense::HealthParams health{};      ///< measuring range, missing scans
  Mat6 C_inv = Mat6::Identity();     ///< inverse calibration matrix (bias, identification)
};

/// The motion sources: guiding, production playback, tool identification.
struct MotionParams {
  guidance::CycleParams guide{};     ///< the guiding cycle (virtual tool, walls, modes, observer, IK)
  MotionDefaults defaults{};         ///< program.move: motion of points without `move` (taught points too)
  double contact_force_n = 40.0;     ///< program.contact_force, N (> 0)
  double contact_torque_nm = 4.0;    ///< program.contact_torque, N m (> 0)
  force::ForceParams force{};        ///< force points: the loop along tool z (search_m = program.force_search)
  double max_tcp_speed_mps = 0.25;   ///< safety.max_tcp_speed (identification's Cartesian limit)
  Mat6 C_inv = Mat6::Identity();     ///< inverse calibration matrix (the identification's fit)
};

/// Every stage's parameters.
struct BoxParams {
  CellParams cell{};
  SenseParams sense{};
  MotionParams motion{};
  SafetyParams safety{};
  BoxOptions opt{};
};

// ====================================================================== hand-offs (the typed values between stages)

/// The controller's side as the other stages see it (link -> all).
struct LinkView {
  bool has_actual = false;            ///< the controller has reported its joints
  Joints q_actual_rad = Joints::Zero();    ///< actual joints of the latest good cycle packet, rad
  Joints dq_actual_radps = Joints::Zero(); ///< actual joint velocities, rad/s
  bool up = false;                    ///< the cyclic exchange runs (or a client restart may still be followed)
  bool lost = false;                  ///< c4g_link: missed beyond the limit (latched)
  bool drive_on = false;              ///< the controller reports DRIVE_ON
  bool following_error = false;       ///< a following error (mode 508, latched)
  bool invalid = false;               ///< implausible data (latched)
  bool packet_answered = false;       ///< this control cycle answers a cycle packet (false: it is late or lost;
                                      ///< no motion source advances and the stopping ramp holds)
};

/// The operator's wrench at P and the sensor's health (sense -> motion, safety, record, diag).
struct WrenchAtP {
  sense::WrenchOutputs w{};           ///< at P (world), raw and after the deadband, and in S; zero before the bias
  FaultMask faults = 0;               ///< sensing chain faults of this cycle
  bool bias_valid = false;            ///< a bias is in use
  bool bias_done = false;             ///< the bias requested by the last window is complete
  bool bias_settable = false;         ///< no bias window is open (an identified bias may replace the bias)
  Vec6 bias_v = Vec6::Zero();         ///< the gauge bias in use, V
  Vec6 drift_S = Vec6::Zero();        ///< the learned zero drift subtracted in S, N, N m (log column drift_f)
};

/// The motion sources' candidate references and what they say about them (motion -> safety, record).
struct MotionRef {
  Joints q_rad = Joints::Zero();      ///< candidate joint references, rad
  Joints dq_rad = Joints::Zero();     ///< their velocity, rad/s
  control::ReferenceMeasure measure{};///< their speeds and wall depths (after the governor)
  bool valid = false;                 ///< a candidate was made this cycle (measure is of q_rad, dq_rad)
  bool non_finite = false;            ///< a non-finite value in a motion source
  bool ik_failed = false;             ///< the inverse kinematics found no solution
  bool joint_limit = false;           ///< a reference at or beyond a joint limit
  bool program_loaded = false;        ///< a program is loaded for playback
  bool program_done = false;          ///< playback (or a step) reached its point and rests there
  bool identify_done = false;         ///< the identification is back at its start pose, at rest
  bool contact = false;               ///< playback: the wrench at P is above the contact stop
  bool contact_lost = false;          ///< playback: a force point found no contact within program.force_search
  double f_contact_n = 0.0;           ///< measured force along the TCP's z axis, N, pressing positive (log column f_contact)
};

/// The references sent to the controller (safety -> link, record, next cycle's motion).
struct JointCommand {
  Joints q_rad = Joints::Zero();      ///< joint references being sent, rad
  Joints dq_rad = Joints::Zero();     ///< their velocity, rad/s
  bool valid = false;                 ///< references exist (from the controller's first joints on)
  bool check_failed = false;          ///< the last-line check replaced this cycle's (reported as non_finite next cycle)
};

/// The kinematics of the references sent, as logged (record -> diag).
struct CycleKinematics {
  double tcp_speed_mps = 0.0;         ///< |v_TCP|, m/s
  double flange_speed_mps = 0.0;      ///< |v_flange|, m/s
  double wall_mu_m = 0.0;             ///< largest TCP penetration into the soft walls, m
  double damping_nspm = 0.0;          ///< D(|v|) in use, N s/m
};

/// An accepted tool identification for the gravity compensation (motion -> sense, from the next cycle).
struct ToolUpdate {
  uint32_t seq = 0;                   ///< fits accepted so far; a new value is applied once
  double mass_kg = 0.0;               ///< the tool's mass, kg
  Vec3 com_S_m = Vec3::Zero();        ///< its centre of mass in S, m
  Vec6 bias_v = Vec6::Zero();         ///< the gauge bias, V
};

/// The latest value of every hand-off, written by one stage, read by the later ones.
struct Bus {
  LinkView link{};                    ///< c4g_receive (and safety after a reset)
  WrenchAtP wrench{};                 ///< wrench
  PendantReading pendant{};           ///< safety (sampled once per cycle)
  MotionRef motion{};                 ///< admittance
  SafetyOutputs verdict{};            ///< safety
  JointCommand command{};             ///< safety
  CycleKinematics sent{};             ///< record
  ToolUpdate tool{};                  ///< admittance (identification)
};

// ====================================================================== stage states

/// The reply a cycle packet waits for (c4g_send).
struct PendingReply {
  bool due = false;                   ///< a cycle packet waits for its reply
  int64_t rx_ns = 0;                  ///< its arrival
  uint32_t addr = 0;                  ///< where its reply goes (the session's peer)
  uint16_t port = 0;
};

/// link: the C4G open session.
struct LinkStage {
  C4gLink link;                       ///< the session's state machine and counters
  uint8_t tx_buf[c4g::kMaxPacketBytes] = {};  ///< the reply being encoded
  PendingReply reply{};               ///< the cycle packet waiting for c4g_send
  int64_t last_cycle_ns = INT64_MIN / 2;  ///< minor frame of the last control cycle that answered a cycle packet
};

/// sense: DAQ scans -> volts -> the wrench at P.
struct SenseStage {
  sense::AdcState adc{};              ///< rails, stuck detection, empty reads
  sense::FtFilterState filt{};        ///< the 10-tap moving average
  sense::BiasWindow bias{};           ///< the gauge bias (auto window or fixed, replaced by an identification)
  sense::WrenchParams wrench{};       ///< calibration, grasp frame, deadband, the tool's weight (replaced by an identification)
  uint32_t tool_seq = 0;              ///< ToolUpdate::seq applied
  sense::DriftTracker drift{};        ///< the hands-off zero drift (config/sensor.md "Drift")
};

/// pendant: the enabling device and the pendant's buttons.
struct PendantStage {
  PendantMonitor monitor;             ///< CRC, alive counter, channels, timeout
};

/// A force run of the playback: the loop along tool z and the path references it offsets.
struct ForceRun {
  force::ForceState loop{};             ///< the admittance along tool z
  Joints q_path_rad = Joints::Zero();   ///< the playback's own joint references of this cycle, rad
  Joints dq_path_rad = Joints::Zero();  ///< their velocity, rad/s
};

/// Production playback (motion source of state playback).
struct PlaybackStage {
  Trajectory traj;                    ///< the program and its trajectory generator (buffers allocated at boot)
  bool started = false;               ///< planned on the first cycle in playback
  bool done = false;                  ///< reached its point and at rest
  int segment = -1;                   ///< program index of the point being approached, -1 none (log column `segment`)
  int request = -1;                   ///< Button (play, step_fwd, step_back) that started this playback, -1 none
  TrajError error = TrajError::none;  ///< why the last plan ended early or was refused
  int error_point = -1;               ///< program index of the point whose motion failed, -1 none
  PlanRefusal refusal{};              ///< the last play / step refused before it moved
  bool refusal_pending = false;       ///< refusal waits for the frame I/O (ProgramEvent::refused)
  double override_pct = 100.0;        ///< playback speed override, percent (log column `override`)
  int edit_point = -1;                ///< program index touch_up / delete_point act on: the point last
                                      ///< reached in playback or taught, whichever came last (-1 none)
  ForceRun force{};                   ///< force points (config/playback.md "Force points")
};

/// The identification's tour may take no watched point deeper behind a wall than it was at the start.
struct TourLimit {
  const CellParams* cell = nullptr;   ///< the robot and its walls
  double start_depth_m = 0.0;         ///< deepest watched point behind a wall at the start (m, >= 0)
};

/// Tool identification (motion source of state identify).
struct IdentifyStage {
  ident::IdentParams params{};        ///< parameters of the run (set when it starts)
  ident::Identifier run;              ///< the run
  bool running = false;               ///< a run was started and has no outcome yet
  bool done = false;                  ///< back at the start pose, at rest (MotionRef::identify_done)
  int pose = 0;                       ///< pose index while identifying, 0 none (log column `identify`)
  TourLimit tour{};                   ///< the walls' limit of the tour (set when it starts)
  uint32_t seq = 0;                   ///< outcomes since boot
  ToolResult last{};                  ///< the latest outcome
  ToolDiag diag{};                    ///< the latest outcome as the diagnostics carry it (WTP_Tool, 0x2040)
};

/// motion: the motion source of the state, then the reference governor.
struct MotionStage {
  guidance::CycleState guide;         ///< guiding
  PlaybackStage play;                 ///< playback and stepping
  IdentifyStage ident;                ///< tool identification
};

/// safety: the supervisor, the orderly exit.
struct SafetyStage {
  SafetyState st{};                   ///< the state machine
  ShutdownSequence shutdown;          ///< SIGINT/SIGTERM or the end of a scenario
};

/// teach: taught points and the continuous recording.
struct TeachStage {
  Recorder recorder;
};

/// Running maxima and counts for the exit summary.
struct BoxSummary {
  uint64_t cycles = 0;
  double max_tcp_speed_mps = 0, max_flange_speed_mps = 0, max_p_speed_mps = 0;
  double max_penetration_m = 0;   ///< deepest TCP/flange point behind a wall
  double max_wall_mu_m = 0;       ///< largest soft-wall penetration of the TCP
  double max_exact_err_m = 0;     ///< filters vs exact model
  FaultMask faults_seen = 0;      ///< every fault that was active at some cycle
  uint32_t fault_entries = 0;     ///< EMCY-worthy fault entries
  uint32_t points_taught = 0, path_samples = 0;
  C4gLinkDiag c4g{};              ///< the C4G link's counters (and reply latency) at the last cycle
  uint32_t ring_full = 0;
  std::array<uint32_t, kBoxStateCount> state_cycles{};
};

/// record: the log's time origin and the exit summary.
struct LogStage {
  bool t0_set = false;                ///< the time origin is set (the first tick, or box_set_time_origin)
  int64_t t0_ns = 0;                  ///< executive time that is t = 0 of the log
  BoxSummary sum{};                   ///< maxima and counts
};

/// diag: the CANopen slave and the frames it sends.
struct DiagStage {
  canopen::Slave slave;               ///< NMT, SDO server, object dictionary
  DiagScheduler sched;                ///< heartbeat, EMCY, TPDO periods
  FaultMask emcy_pending = 0;         ///< fault entries since the last diag_tx
  std::array<uint16_t, kFaultCount> emcy_detail{};  ///< their details
  bool emcy_reset = false;            ///< a reset was accepted since the last diag_tx
};

/// The box core: parameters, the stages and the hand-offs between them.
struct BoxCore {
  BoxParams p;
  LinkStage link;
  SenseStage sense;
  PendantStage pendant;
  MotionStage motion;
  SafetyStage safety;
  TeachStage teach;
  LogStage log;
  DiagStage diag;
  Bus bus;

  BoxCore();
};

/// Maps the configuration (already checked by the loader) onto every stage.
/// fmt: the DAQ's count-to-volt mapping. Boot time only (may allocate);
/// false with err when a program plan buffer cannot be set up.
bool box_init(BoxCore& c, const Config& cfg, const AdcFormat& fmt, const BoxOptions& opt, std::string* err);
/// Loads the program that `play` plays back (points with their playback fields,
/// absent fields from the configured defaults) and plans it once from its first
/// point (boot time): false with err naming the point whose motion cannot be
/// played (a linear move out of reach, through a singularity ..., a point or a
/// motion that takes a watched point too far behind a wall), as
/// `FILE:LINE:COL: points[i]: what (got X)` for a program loaded from a file.
bool box_load_program(BoxCore& c, const Program& p, std::string* err);
/// The cell of the configuration as box_init maps it: the robot, the frames of the
/// tool, the walls, the joint limits (boot time and the non-real-time side).
void cell_params(const Config& cfg, CellParams& p);
/// The production playback's trajectory limits as box_init gives them to the
/// playback stage (robot, joint limits, tool, walls, the speed of every watched
/// point): what a reduced recording is checked with (wtp/program/reduce.hpp).
/// The point-speed callback reads `cell`, which must outlive the result.
TrajParams playback_traj_params(const Config& cfg, const CellParams& cell);
/// Time (executive clock, ns) that counts as t = 0 of the log; default: the first tick.
void box_set_time_origin(BoxCore& c, int64_t t0_ns);

}  // namespace wtp

// The stage functions of the box core (include/wtp/box/core.hpp): each takes
// what it reads `const&`, its parameters `const&` and its own state `&`, and
// writes its hand-off; time is passed in. The rows of the slot table
// (src/box/box.cpp) call them in the order of the data flow.
#pragma once
#include "wtp/box/core.hpp"

namespace wtp {
namespace stage {

// ------------------------------------------------------------------ link (src/box/stage_link.cpp)

/// 10 kHz: feeds the replies that left back to the latency statistics, then
/// hands every waiting datagram to the link, in order (handshake replies at
/// once). The reference advances at most once per controller period
/// (board/c4g_link.md, "The cycle"): a new cycle packet waits for c4g_send and
/// gets this minor frame's control cycle when it is the newest one waiting
/// and the last control cycle that answered a packet ran at least half a
/// period ago; any other (a backlog, a packet right behind a late one) is
/// answered at once with the references `cmd` being sent. Returns the frame
/// gate: `now` when a packet of the controller arrived, `hold` at a boundary
/// while one is due within the tolerance, else `clock`. A reference the link
/// refuses sets cmd.check_failed (the supervisor hears of it next cycle).
exec::FrameStart c4g_receive(C4gInbox& in, const exec::SlotTick& t, LinkStage& s, C4gOutbox& out,
                             JointCommand& cmd);
/// 500 Hz: the reply to the waiting cycle packet with the references `cmd`
/// (the measured joints when the packet reports the drives off).
void c4g_send(LinkStage& s, C4gOutbox& out, JointCommand& cmd);
/// The link as the other stages see it at t_ns.
void link_view(const LinkStage& s, int64_t t_ns, LinkView& out);
/// The link's counters as the log, the summary and the diagnostics report them
/// (foreign: datagrams the port itself dropped; overflow: those its queue had no room for).
C4gLinkDiag link_diag(const LinkStage& s, uint64_t foreign, uint64_t overflow);
/// A reset with the device released: the latches whose cause is gone are cleared.
void link_reset(int64_t t_ns, LinkStage& s);
/// The orderly exit: every further reply asks the controller to leave open mode.
void link_exit(LinkStage& s);

// ------------------------------------------------------------------ sense (src/box/stage_sense.cpp)

/// 10 kHz: the minor frame's scans -> volts, rail flags, empty reads.
void adc_sample(const ScanInbox& in, const SenseParams& p, SenseStage& s);
/// 10 kHz: the 10-tap moving average; the volts only in the control cycle's minor frame.
void ft_filter(const ScanInbox& in, const SenseParams& p, bool control_minor, SenseStage& s);
/// 500 Hz: a new identified tool, the bias window the verdict opens, the
/// wrench at P with the gravity compensation of the sensor's orientation
/// (from the actual joints, the references until the controller reported
/// them), the sensor's health; the hands-off drift tracked while the device
/// (the previous sample) is released and the robot at rest in ready or
/// drive_off, its correction applied in every state.
void wrench(const LinkView& link, const JointCommand& cmd, const SafetyOutputs& verdict, const PendantReading& pendant,
            const ToolUpdate& tool, const CellParams& cell, const SenseParams& p, SenseStage& s, WrenchAtP& out);
/// True when the drift tracker may learn this cycle (device released, at rest, a bias valid, no window open,
/// state ready or drive_off).
bool drift_tracking(const LinkView& link, const JointCommand& cmd, const SafetyOutputs& verdict,
                    const PendantReading& pendant, const SenseStage& s);

// ------------------------------------------------------------------ pendant (src/box/stage_pendant.cpp)

/// 10 kHz: the pendant's frames of this minor frame (every NMT state): every
/// one is checked, only the newest is acted on (board/can.md).
void pendant_rx(const CanInbox& in, int64_t t_ns, PendantStage& s);
/// 500 Hz: the debounced reading of this control cycle (edges since the previous one).
void pendant_sample(int64_t t_ns, PendantStage& s, PendantReading& out);

// ------------------------------------------------------------------ motion (src/box/stage_motion.cpp, stage_playback.cpp, stage_identify.cpp)

/// What the motion stage reads: this cycle's link and wrench, the previous cycle's verdict, command and pendant.
struct MotionInputs {
  const LinkView& link;
  const WrenchAtP& wrench;
  const SafetyOutputs& verdict;
  const JointCommand& command;
  const PendantReading& pendant;
};

/// Where the motion stage's reports go: a tool identification's outcome to
/// `tool` (the writer) and `update` (the gravity compensation), a play or
/// step refused before it moved to `program` (the program writer says why).
struct MotionReports {
  ToolUpdate& update;
  ToolOutbox& tool;
  ProgramOutbox& program;
};

/// 500 Hz: the motion source of the state the verdict decided (guiding,
/// playback, identify; the others idle), the last-line finite check, then
/// the hard speed governor and the measure of the candidate. t_s: the log's time.
void motion(const MotionInputs& in, const CellParams& cell, const MotionParams& p, double dt_s, double t_s,
            MotionStage& s, MotionRef& out, MotionReports reports);
/// The pendant's edges of this cycle after the verdict: the `mode` button
/// (any state), the speed override and the button that started playback,
/// an identification entered.
void motion_buttons(ButtonMask edges, const SafetyOutputs& verdict, const JointCommand& cmd, const WrenchAtP& wrench,
                    const CellParams& cell, const MotionParams& p, MotionStage& s);
/// Points taught this cycle (events first..) are appended to the program played back (with the
/// defaults of program.*); each event gets the index its point has there (-1: not appended).
void playback_append(ProgramOutbox& events, int first, const MotionParams& p, PlaybackStage& s, MotionRef& out);
/// The pendant's `touch_up` (guiding: the point last reached in playback or taught takes the
/// references being sent, keeping its fields) and `delete_point` (ready: that point is deleted):
/// the playback program changes at once and an event tells the program writer (file rewritten).
void program_edit(ButtonMask edges, BoxState st, const JointCommand& cmd, double t_s, const CellParams& cell,
                  PlaybackStage& s, ProgramOutbox& out, MotionRef& ref);

// ------------------------------------------------------------------ safety (src/box/stage_safety.cpp)

/// The first references: the controller's actual joints at rest (once it reported them).
bool command_seed(const LinkView& link, JointCommand& cmd);

/// What the safety stage reads besides the hand-offs.
struct SafetyEnv {
  bool shutdown_request = false;   ///< an orderly exit was asked for
  int overrun_streak = 0;          ///< longest run of overruns since the previous cycle
  int overrun_slot = -1;           ///< its slot
};

/// 500 Hz, before the supervisor: the edges and the enabling position of this
/// cycle (the orderly exit turns into a stop edge and a released device).
void safety_edges(const PendantReading& pendant, const SafetyEnv& env, SafetyStage& s, ButtonMask& edges,
                  Enable& enable);
/// 500 Hz: the supervisor's cycle (state machine, faults, hold / stopping
/// ramp) on this cycle's hand-offs, then the references to send (the
/// candidate only while motion is allowed, never a non-finite or
/// out-of-limit value).
void safety(const PendantReading& pendant, ButtonMask edges, Enable enable, const LinkView& link,
            const WrenchAtP& wrench, const MotionRef& motion, const SafetyEnv& env, const CellParams& cell,
            const SafetyParams& p, double dt_s, SafetyStage& s, SafetyOutputs& verdict, JointCommand& cmd);
/// After the supervisor: true once the orderly exit is due (the link asks the controller to leave).
bool safety_exit_due(const SafetyEnv& env, const SafetyOutputs& verdict, SafetyStage& s);

// ------------------------------------------------------------------ teach (src/box/stage_teach.cpp)

/// The references being sent as a program event's point: joints, the TCP they give, time t_s.
RecordedPoint recorded_point(const JointCommand& cmd, double t_s, const CellParams& cell);
/// 500 Hz, after the supervisor: taught points and path samples of the references being sent.
void teach(const SafetyOutputs& verdict, ButtonMask edges, const JointCommand& cmd, double t_s, const CellParams& cell,
           TeachStage& s, ProgramOutbox& out);

// ------------------------------------------------------------------ record (src/box/stage_record.cpp)

/// What the log row reads.
struct RecordInputs {
  const SafetyOutputs& verdict;
  const PendantReading& pendant;
  const WrenchAtP& wrench;
  const MotionRef& motion;
  const JointCommand& command;
  const LinkView& link;
  const C4gLinkDiag& link_counters;
  const guidance::CycleState& guide;   ///< the virtual tool, the mode, the observer
  const PlaybackStage& play;           ///< segment, override
  const IdentifyStage& ident;          ///< pose
  const Recorder& recorder;            ///< recording, points
  const Vec6& volts;                   ///< filtered gauge volts
  uint32_t record_dropped;             ///< log rows the ring refused
};

/// Seconds since the log's time origin (the first call sets it unless box_set_time_origin did).
double log_time_s(int64_t t_ns, LogStage& s);
/// 500 Hz: the cycle's log row, the exit summary and the kinematics of the references sent.
void record(const RecordInputs& in, int64_t t_ns, const CellParams& cell, const control::FrictionParams& friction,
            LogStage& s, CycleRecord& row, CycleKinematics& sent);
/// After the supervisor: faults seen and entered, for the summary.
void log_faults(const SafetyOutputs& verdict, LogStage& s);

// ------------------------------------------------------------------ diag (src/box/stage_diag.cpp)

/// 10 kHz: NMT commands and SDO requests to the CANopen slave (at most one answer each).
void canopen_rx(const CanInbox& in, int64_t t_ns, DiagStage& s, CanOutbox& out);
/// After the supervisor: the fault entries and resets waiting for an EMCY.
void diag_faults(const SafetyOutputs& verdict, DiagStage& s);

/// What the diagnostics read.
struct DiagInputs {
  const SafetyOutputs& verdict;
  const PendantReading& pendant;
  const WrenchAtP& wrench;
  const CycleKinematics& sent;
  const guidance::CycleState& guide;   ///< mode index, wall force, observer
  const ToolDiag& tool;                ///< the latest tool identification
  const ExecView& exec;                ///< per-slot timing
  const C4gLinkDiag& link_counters;
  const CanBusStatus& can;
  bool program_loaded;
  bool recording;
  bool shutting_down;                  ///< the exit request went out
  bool overrun_fault;                  ///< overruns are the fault `overrun`
};

/// 50 Hz: boot-up, heartbeat, EMCY, diagnostics TPDOs (as the NMT state allows).
void diag_tx(const DiagInputs& in, int64_t t_ns, DiagStage& s, CanOutbox& out);

}  // namespace stage
}  // namespace wtp

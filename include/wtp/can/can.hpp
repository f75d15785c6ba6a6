// Layer 2: CAN codecs of the box (board/can.md), pure: no
// I/O, no clock reads (time passed in, int64 ns of the executive's clock), no
// allocation. Every frame is described in board/wtp.dbc (Intel byte order).
// CanFrame is the layer-1 wire value of include/wtp/math/io_types.hpp.
// The CANopen slave (NMT, SDO server, object dictionary) is include/wtp/can/canopen.hpp.
//
//   id (n = node_id)  dir  what                                   rate
//   0x181             rx   pendant / enabling device               10 ms
//   0x000             rx   NMT command (canopen::Slave)            event
//   0x600+n / 0x580+n rx/tx SDO request / response (canopen::Slave) event
//   0x700+n           tx   boot-up, then heartbeat (NMT state)     0x1017 (can.heartbeat_ms, 100 ms)
//   0x080+n           tx   EMCY, one per fault entry               event
//   0x180+n  TPDO1    tx   WTP_State: state, fault, enable, guidance mode, flags, active faults, edge  diag period (50 ms) + on change
//   0x280+n  TPDO2    tx   WTP_Motion: TCP/flange speed, wall penetration, damping     diag period
//   0x380+n  TPDO3    tx   WTP_OpForce: operator force at P (world), wall force norm   diag period
//   0x480+n  TPDO4    tx   WTP_C4gLink: C4G link counters (mod 2^16)                   link period (100 ms)
//   config   TPDO5    tx   WTP_OpTorque: operator torque at P (world)   diag period      can.torque_cob_id (0 = not sent)
//   config   TPDO6    tx   WTP_Slot: per-slot timing (mux by slot index)  slot period (20 ms)  can.slot_cob_id
//   config   TPDO7    tx   WTP_CanBus: bus state, error counters          link period     can.bus_cob_id
//   config   TPDO8    tx   WTP_Tool: tool identification outcome (3 pages)  on each outcome + one page per link period
//                                                                                          can.tool_cob_id
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>

#include "wtp/can/canopen_ids.hpp"
#include "wtp/math/math.hpp"
#include "wtp/math/io_types.hpp"
#include "wtp/can/emcy.hpp"
#include "wtp/safety/safety.hpp"
#include "wtp/math/types.hpp"

namespace wtp {

namespace canopen {
class Slave;
}

constexpr uint32_t kPendantCanId = canopen::kPendantCobId;     ///< pendant -> box frame id
constexpr uint32_t kHeartbeatCanBase = canopen::kHeartbeatBase; ///< heartbeat id = base + node_id
constexpr uint32_t kEmcyCanBase = canopen::kEmcyBase;           ///< EMCY id = base + node_id

/// The diagnostics frames as transmit PDOs: TPDO number = value + 1 (CiA 301
/// communication parameter object 0x1800 + value). TPDO1..4 use the node's
/// pre-defined COB-IDs, TPDO5..8 the COB-IDs the configuration sets.
enum class DiagTpdo : uint8_t { state = 0, motion, force, c4g, torque, slot, bus, tool };
constexpr int kDiagTpdoCount = 8;             ///< TPDO1..8
constexpr int kDiagToolPages = 3;             ///< WTP_Tool pages: 0 outcome, 1 centre of mass, 2 residuals
constexpr int kDiagMaxSlots = 16;             ///< slot multiplexer values 0..15

// ------------------------------------------------------------------ CRC

/// CRC-8 SAE J1850: poly 0x1D, init 0xFF, final xor 0xFF, not reflected.
/// Check value of "123456789" is 0x4B.
uint8_t crc8_j1850(const uint8_t* data, size_t len);

// ------------------------------------------------------------------ pendant frame

/// Decoded content of a pendant frame (raw codes, before any plausibility across frames).
struct PendantFrame {
  uint8_t chan_a = 0;   ///< channel A code: 0 released, 1 center, 2 panic (3 invalid)
  uint8_t chan_b = 0;   ///< channel B code, same coding; must agree with A
  ButtonMask buttons = 0;  ///< button levels, bit i = Button(i), bits 0..11
  uint8_t counter = 0;  ///< alive counter 0..15
};

/// Result of decoding one frame.
enum class PendantDecode : uint8_t { ok = 0, wrong_id, bad_dlc, bad_crc, bad_reserved, bad_channel };

/// Channel code of an enabling position (released 0, center 1, panic 2; unknown -> 3).
inline uint8_t enable_code(Enable e) { return e == Enable::unknown ? 3 : static_cast<uint8_t>(e); }

/// Pendant frame: id 0x181, DLC 8, byte 0 = A | B << 2, byte 1 buttons 0-5,
/// byte 2 buttons 6-11, bytes 3-5 zero, byte 6 low nibble counter, byte 7 CRC-8 over bytes 0-6.
/// corrupt_crc inverts the CRC (test and `pendant_bad_crc` injection).
CanFrame encode_pendant(const PendantFrame& f, bool corrupt_crc = false);
/// Checks id, DLC, CRC, reserved bytes 2-5 and channel codes (0..2); fills out on ok.
PendantDecode decode_pendant(const CanFrame& frame, PendantFrame& out);

/// Pendant monitoring parameters (can.* keys).
struct PendantParams {
  int64_t timeout_ns = 50'000'000;         ///< no valid frame this long -> lost (can.pendant_timeout_ms)
  int64_t disagree_ns = 20'000'000;        ///< channels A/B may disagree this long (can.channel_disagree_ms)
  int center_debounce_frames = 2;          ///< >= 1: consecutive valid frames at center before `center`
};

/// What the safety slot reads once per cycle.
struct PendantReading {
  Enable enable = Enable::unknown;  ///< debounced position both channels agree on; unknown before a valid frame,
                                    ///< when lost, after an invalid frame and while the channels disagree
  bool disagree = false;            ///< the channels of the judged frame disagree (enable is unknown meanwhile)
  Enable held = Enable::unknown;    ///< while they disagree: the last position both agreed on, which the
                                    ///< disagreement does not change (panic if a disagreeing channel reads panic);
                                    ///< unknown when they agree or nothing was agreed since a loss / invalid frame
  ButtonMask buttons = 0;           ///< button levels of the last valid frame
  ButtonMask rising = 0;            ///< rising edges since the previous sample (bit i = Button(i))
  bool lost = false;                ///< pendant_lost condition (also before the first valid frame, after the timeout)
  bool seen = false;                ///< a valid frame has arrived since the monitor started (never cleared by a loss)
  bool invalid = false;             ///< pendant_invalid: an invalid frame since the previous sample, or channels disagreeing > disagree_ns
};

/// Counters of the monitor (diagnostics).
struct PendantCounters {
  uint32_t frames_ok = 0, crc_errors = 0, format_errors = 0, counter_errors = 0, disagree_faults = 0, timeouts = 0;
  uint32_t stale = 0;  ///< valid frames checked but not acted on: a newer one came in the same batch (on_frames)
};

/// Tracks the pendant stream: timeout, alive counter (step 1..3 accepted, 0
/// or > 3 invalid, resynchronised on the frame), channel agreement (a
/// disagreement is no position: enable reads unknown and the accepted position
/// stays, a channel at panic withdraws it), center debounce, button rising
/// edges (the first valid frame, also after a loss, only sets the levels).
class PendantMonitor {
 public:
  explicit PendantMonitor(const PendantParams& p = PendantParams{}, int64_t start_ns = 0);
  /// Restarts the monitor (no frame seen) at start_ns; the timeout runs from there.
  void reset(int64_t start_ns);
  /// Feeds one received frame (frames of other ids are ignored) at now_ns.
  void on_frame(const CanFrame& f, int64_t now_ns);
  /// Feeds the frames of one minor frame (n >= 0, other ids ignored), oldest
  /// first: every pendant frame is checked (format, CRC, alive counter step from
  /// the frame before it), only the newest is acted on (position, buttons,
  /// timeout); valid older ones are stale (counted, dropped).
  void on_frames(const CanFrame* frames, int n, int64_t now_ns);
  /// Evaluates timeout and disagreement at now_ns; returns the reading and
  /// clears the edges / invalid events accumulated since the previous sample.
  PendantReading sample(int64_t now_ns);
  /// Frame statistics.
  const PendantCounters& counters() const { return cnt_; }

 private:
  bool check(const CanFrame& f, PendantFrame& pf);  // decode + alive counter; false: invalid (counted)
  void judge(const PendantFrame& pf, int64_t now_ns);  // acts on a valid frame
  PendantParams p_;
  PendantCounters cnt_;
  int64_t start_ns_ = 0;
  int64_t last_valid_ns_ = 0;
  int64_t disagree_since_ns_ = 0;
  bool have_valid_ = false;       // a valid frame since start / the last loss
  bool seen_ = false;             // a valid frame since start (kept through a loss)
  bool counter_ref_ = false;      // last_counter_ is a reference
  uint8_t last_counter_ = 0;
  ButtonMask buttons_ = 0;
  ButtonMask rising_ = 0;
  bool invalid_event_ = false;
  bool disagree_ = false;
  bool disagree_reported_ = false;
  bool last_invalid_ = false;     // the latest frame was invalid
  bool lost_ = false;
  int center_count_ = 0;
  Enable out_ = Enable::unknown;  // accepted position: debounced, of frames whose channels agree
  PendantMonitor(const PendantParams& p, int, int);  // defaults only (used by reset)
};

// ------------------------------------------------------------------ CANopen

/// CANopen NMT states carried by the heartbeat.
enum class NmtState : uint8_t { boot_up = 0x00, stopped = 0x04, operational = 0x05, pre_operational = 0x7F };
/// NMT state shown for a box state: boot, drive_off, fault -> pre-operational
/// (CiA 301 error behaviour); ready, guiding, stopping, playback ->
/// operational; shutting down -> stopped.
NmtState nmt_state_for(BoxState s, bool shutting_down);
/// Heartbeat frame 0x700 + node_id, DLC 1.
CanFrame encode_heartbeat(uint8_t node_id, NmtState s);
/// EMCY frame 0x080 + node_id, DLC 8: bytes 0-1 error code (LE, emcy_code),
/// byte 2 error register of (latched | f), byte 3 fault index, byte 4 box
/// state, byte 5 first latched fault, bytes 6-7 detail (LE, fault_detail).
/// Fault::none gives the error-reset EMCY (code 0x0000).
CanFrame encode_emcy(uint8_t node_id, Fault f, FaultMask latched, BoxState s, uint16_t detail);

// ------------------------------------------------------------------ diagnostics

/// Timing of one executive slot (diagnostics).
struct SlotDiag {
  double max_exec_us = 0.0;  ///< us, largest execution time (0..6553.5 sent, 0.1 us)
  double budget_us = 0.0;    ///< us, the slot's budget (0..6553.5 sent)
  uint32_t overruns = 0;     ///< budget overruns so far (sent mod 2^24)
};

/// C4G link statistics. The first four go out in WTP_C4gLink (mod 2^16);
/// all are readable by SDO (object 0x2020, mod 2^32). Counters the link does
/// not provide stay 0.
struct C4gLinkDiag {
  uint32_t rx_packets = 0;      ///< cycle packets received
  uint32_t missed = 0;          ///< cycles with no packet
  uint32_t late = 0;            ///< packets that arrived late (within the jitter tolerance or beyond)
  uint32_t seq_errors = 0;      ///< repeated / older / jumping sequence numbers
  uint32_t answered = 0;        ///< cycle packets answered
  uint32_t early = 0;           ///< packets that arrived early
  uint32_t foreign = 0;         ///< datagrams from another peer
  uint32_t malformed = 0;       ///< datagrams of a bad size or field
  uint32_t implausible = 0;     ///< packets with implausible values
  uint32_t restarts = 0;        ///< link restarts (handshakes after the first)
  uint32_t reply_p50_us = 0;    ///< us, median reply latency
  uint32_t reply_p99_us = 0;    ///< us, 99th percentile reply latency
  uint32_t reply_max_us = 0;    ///< us, largest reply latency
  uint32_t overflow = 0;        ///< datagrams the socket's receive queue had no room for (a flood; summary and
                                ///< run metadata only)
};

/// The latest tool identification outcome (README "Tool identification"),
/// carried by WTP_Tool (TPDO8) and object 0x2040.
struct ToolDiag {
  uint32_t seq = 0;              ///< outcomes since boot (0 = none yet: WTP_Tool not sent); sent mod 256
  uint8_t result = 0;            ///< 0 accepted and applied, else the reason code (ident::Reason, README)
  uint8_t poses = 0;             ///< poses measured, 0..12
  double mass_kg = 0.0;          ///< fitted mass, kg (0..131.07 sent, 2 g; a refused fit's raw value, saturated)
  Vec3 com_S_m = Vec3::Zero();   ///< fitted centre of mass in S, m (+-0.65536 sent, 0.02 mm)
  double residual_force_n = 0.0;   ///< RMS force residual, N (0..6.5535 sent)
  double residual_torque_nm = 0.0; ///< RMS torque residual, N m (0..0.65535 sent)
  double condition = 0.0;        ///< condition number of the fit (0..655.35 sent)
  double duration_s = 0.0;       ///< from the start of state identify to the outcome, s (0..655.35 sent)
};

/// Everything the diagnostics frames carry, filled by the executive.
struct DiagSnapshot {
  BoxState state = BoxState::boot;  ///< box state
  Fault fault = Fault::none;        ///< first latched fault (SafetyOutputs::fault)
  Enable enable = Enable::unknown;  ///< enabling position
  bool motion_allowed = false, hold = false, stopping = false, biasing = false;  ///< SafetyOutputs flags
  bool program_loaded = false, recording = false;  ///< program module flags
  bool waiting_pendant = false;     ///< no valid pendant frame since boot: the box waits, not ready (README "CAN")
  bool overrun_fault = false;       ///< overruns beyond exec.overrun_limit are the fault `overrun` (false: counted only)
  uint8_t guidance_mode = 0;        ///< index of the active guidance mode in guidance.modes, 0..7 (sent 0..15)
  FaultMask faults_active = 0;      ///< active fault mask (faults 0..23 sent)
  FaultMask faults_latched = 0;     ///< latched fault mask (EMCY error register)
  double tcp_speed_mps = 0.0;       ///< m/s, 0..6.5535 (0.1 mm/s)
  double flange_speed_mps = 0.0;    ///< m/s, 0..6.5535
  double wall_mu_m = 0.0;           ///< m, largest penetration, 0..0.65535 (10 um)
  double damping_nspm = 0.0;        ///< N s/m, 0..6553.5 (0.1)
  Vec3 fh_n = Vec3::Zero();         ///< N, operator force at P, world, +-327.67 (0.01 N)
  Vec3 th_nm = Vec3::Zero();        ///< N m, operator torque at P, world, +-32.767 (1 mN m)
  double wall_force_n = 0.0;        ///< N, norm of the total wall force, 0..655.35
  double stability_index = 0.0;     ///< the stability observer's index (0 passive, >= 1 detected; SDO 0x2003 sub 1)
  double adapt = 1.0;               ///< the observer's factor on the virtual tool's mass and damping (SDO 0x2003 sub 2)
  uint8_t edge = 0;                 ///< guidance::Edge of guiding, 0 none .. 9 wrist (WTP_State byte 7)
  std::array<SlotDiag, kDiagMaxSlots> slots{};  ///< per-slot timing
  int slot_count = 0;               ///< 0..16 slots in use
  C4gLinkDiag c4g;                  ///< C4G link counters
  CanBusStatus can;                 ///< CAN port status
  FaultMask emcy_new = 0;           ///< fault entries since the previous step (OR of SafetyOutputs::new_faults)
  std::array<uint16_t, kFaultCount> emcy_detail{};  ///< detail of each entry (SafetyOutputs::detail)
  bool emcy_reset = false;          ///< a reset was accepted since the previous step (EMCY 0x0000)
  bool shutting_down = false;       ///< the box is exiting (heartbeat `stopped`)
  ToolDiag tool;                    ///< latest tool identification outcome
};

/// Diagnostics encoders (layouts in board/wtp.dbc), on COB-ID cob_id (see
/// diag_cob_id). Values are rounded to the nearest step and saturated to the
/// signal's range; non-finite values send 0.
CanFrame encode_diag_state(const DiagSnapshot& s, uint32_t cob_id);
CanFrame encode_diag_motion(const DiagSnapshot& s, uint32_t cob_id);
CanFrame encode_diag_force(const DiagSnapshot& s, uint32_t cob_id);
CanFrame encode_diag_torque(const DiagSnapshot& s, uint32_t cob_id);
/// Slot frame of slot index (0..15), multiplexer in byte 0.
CanFrame encode_diag_slot(const DiagSnapshot& s, int index, uint32_t cob_id);
/// The C4G link frame, page 0..kC4gDiagPages-1 in byte 0 (multiplexer): 0 answered, missed, late,
/// early; 1 foreign, malformed, implausible, restarts; 2 reply latency p50, p99, max (us), seq errors.
CanFrame encode_diag_c4g(const DiagSnapshot& s, uint32_t cob_id, int page);
constexpr int kC4gDiagPages = 3;  ///< pages of the C4G link frame, all sent every link period
CanFrame encode_diag_bus(const DiagSnapshot& s, uint32_t cob_id);
/// Tool identification frame, page 0..kDiagToolPages-1 (multiplexer in byte 0, outcome counter in byte 1).
CanFrame encode_diag_tool(const DiagSnapshot& s, int page, uint32_t cob_id);

/// Scheduler periods and COB-IDs (can.* keys).
struct DiagParams {
  uint8_t node_id = 0x10;                 ///< CANopen node id, 1..127 (can.node_id)
  int64_t heartbeat_ns = 100'000'000;     ///< heartbeat period (can.heartbeat_ms; the slave's 0x1017 power-on value)
  int64_t diag_ns = 50'000'000;           ///< state / motion / wrench frames (can.diag_period_ms, 20..100 ms)
  int64_t slot_ns = 20'000'000;           ///< one slot frame per period, cycling through the slots
  int64_t link_ns = 100'000'000;          ///< C4G link and CAN bus frames
  bool state_on_change = true;            ///< also send WTP_State at once when state/fault/enable/guidance mode change
  uint32_t torque_cob_id = 0;             ///< TPDO5 WTP_OpTorque COB-ID (can.torque_cob_id), 0 = not sent
  uint32_t slot_cob_id = 0;               ///< TPDO6 WTP_Slot COB-ID (can.slot_cob_id), 0 = not sent
  uint32_t bus_cob_id = 0;                ///< TPDO7 WTP_CanBus COB-ID (can.bus_cob_id), 0 = not sent
  uint32_t tool_cob_id = 0;               ///< TPDO8 WTP_Tool COB-ID (can.tool_cob_id), 0 = not sent
};

/// COB-ID of a diagnostics TPDO: 0x180/0x280/0x380/0x480 + node_id for
/// TPDO1..4; the configured id for TPDO5..8, or 0 (not sent) when it is 0,
/// fails canopen::check_tpdo_cob_id or repeats an earlier TPDO's id.
uint32_t diag_cob_id(const DiagParams& p, DiagTpdo t);
/// Period of a diagnostics TPDO, ns (diag_ns, slot_ns or link_ns; > 0). WTP_Tool
/// also goes out at once, all pages, on each new outcome (DiagSnapshot::tool.seq).
int64_t diag_period_ns(const DiagParams& p, DiagTpdo t);

/// Decides which frames are due (pure; call it from the diag_tx slot, any
/// rate up to the fastest period). EMCY go out in the priority order of the
/// faults, then the reset EMCY; EMCY that do not fit in cap stay pending for
/// the next step.
///
/// Two ways to run it:
///  - step(now, s, out, cap) without a CANopen slave: EMCY, then the boot-up
///    message (first step) or a heartbeat every heartbeat_ns whose NMT state
///    follows the box state (nmt_state_for), then the TPDOs; all are sent.
///  - step(now, s, slave, out, cap) with the box's canopen::Slave: the slave
///    gets the snapshot (its object dictionary) and every EMCY entry (its
///    error history 0x1003); its poll() frames come first (boot-up, SDO
///    timeout abort, heartbeat with period 0x1017), then EMCY, only while
///    the slave allows them (pre-operational, operational; entries seen in
///    stopped are recorded but never sent), then the TPDOs, only in
///    operational (CiA 301). shutting_down makes the slave stop locally.
class DiagScheduler {
 public:
  static constexpr int kMaxFramesPerStep = 32;  ///< cap that always fits one step
  explicit DiagScheduler(const DiagParams& p = DiagParams{});
  /// Without a slave: writes the frames due at now_ns into out (up to cap); returns the count.
  int step(int64_t now_ns, const DiagSnapshot& s, CanFrame* out, int cap);
  /// With the box's CANopen slave (see the class comment); returns the count.
  int step(int64_t now_ns, const DiagSnapshot& s, canopen::Slave& slave, CanFrame* out, int cap);
  /// EMCY still pending (did not fit).
  FaultMask emcy_pending() const { return pending_; }

 private:
  struct Timer { int64_t period_ns; int64_t next_ns; };
  bool due(Timer& t, int64_t now_ns);
  void start(int64_t now_ns);
  void collect_emcy(const DiagSnapshot& s);
  int push_emcy(const DiagSnapshot& s, CanFrame* out, int n, int cap);
  int push_tpdos(int64_t now_ns, const DiagSnapshot& s, canopen::Slave* slave, bool send, CanFrame* out, int n, int cap);
  DiagParams p_;
  std::array<uint32_t, kDiagTpdoCount> cob_{};
  bool started_ = false;
  FaultMask pending_ = 0;
  bool pending_reset_ = false;
  std::array<uint16_t, kFaultCount> detail_{};
  Timer hb_{}, state_{}, motion_{}, force_{}, torque_{}, slot_{}, c4g_{}, bus_{}, tool_{};
  int next_slot_ = 0;
  int next_tool_page_ = 0;
  uint32_t last_tool_seq_ = 0;
  BoxState last_state_ = BoxState::boot;
  Fault last_fault_ = Fault::none;
  Enable last_enable_ = Enable::unknown;
  uint8_t last_mode_ = 0;
};

}  // namespace wtp

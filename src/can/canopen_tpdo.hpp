// The TPDO table: the one description of the box's transmit PDOs. From it
// come the mapping objects 0x1A00+ and the mapped objects 0x2200+ of the
// dictionary (canopen_od.cpp), the frames the diagnostics encoders send
// (encode_tpdo) and the TPDO messages of board/wtp.dbc (canopen_dbc.cpp).
// Private to src/can/. Every value is the raw content of the frame: scaled
// values rounded to the nearest step and saturated to the field, non-finite
// values 0, counters modulo the field. Mapping granularity is one byte:
// fields the DBC describes bit by bit (flags, the enable / mode nibbles) are
// one UNSIGNED8 object holding those bits.
#pragma once
#include <cmath>
#include <cstdint>

#include "wtp/can/can.hpp"
#include "wtp/can/canopen.hpp"
#include "wtp/guidance/edges.hpp"
#include "wtp/identify/identify.hpp"
#include "wtp/safety/safety.hpp"
#include "wtp/math/types.hpp"

namespace wtp {
namespace canopen {
namespace tpdo {

// ---------------------------------------------------------------- raw values

/// Physical value -> raw unsigned, rounded, saturated to 0..max_raw (non-finite -> 0).
inline uint32_t uraw(double x, double factor, uint32_t max_raw) {
  if (!std::isfinite(x)) return 0;
  const double r = std::round(x / factor);
  if (r <= 0.0) return 0;
  if (r >= static_cast<double>(max_raw)) return max_raw;
  return static_cast<uint32_t>(r);
}
/// Physical value -> raw int16 two's complement bits, rounded, saturated.
inline uint32_t sraw16(double x, double factor) {
  if (!std::isfinite(x)) return 0;
  double r = std::round(x / factor);
  if (r < -32768.0) r = -32768.0;
  if (r > 32767.0) r = 32767.0;
  return static_cast<uint16_t>(static_cast<int16_t>(r));
}
inline uint32_t sat(uint32_t v, uint32_t max) { return v > max ? max : v; }
inline int clamp_mux(int mux, int count) { return mux < 0 ? 0 : (mux >= count ? count - 1 : mux); }
/// The flags byte of WTP_State (bit 0 motion allowed .. bit 7 overrun is a fault).
inline uint32_t state_flags(const DiagSnapshot& s) {
  return (s.motion_allowed ? 0x01u : 0u) | (s.hold ? 0x02u : 0u) | (s.stopping ? 0x04u : 0u) |
         (s.biasing ? 0x08u : 0u) | (s.program_loaded ? 0x10u : 0u) | (s.recording ? 0x20u : 0u) |
         (s.waiting_pendant ? 0x40u : 0u) | (s.overrun_fault ? 0x80u : 0u);
}

// ---------------------------------------------------------------- value tables (DBC VAL_)

inline bool values_state(int i, uint32_t& v, const char*& n) {
  if (i < 0 || i >= kBoxStateCount) return false;
  v = static_cast<uint32_t>(i);
  n = to_string(static_cast<BoxState>(i));
  return true;
}
inline bool values_fault(int i, uint32_t& v, const char*& n) {
  if (i < 0 || i >= kFaultCount) return false;
  v = static_cast<uint32_t>(i);
  n = to_string(static_cast<Fault>(i));
  return true;
}
inline bool values_enable(int i, uint32_t& v, const char*& n) {
  if (i < 0 || i > 3) return false;
  v = static_cast<uint32_t>(i);
  n = to_string(static_cast<Enable>(i));
  return true;
}
inline bool values_edge(int i, uint32_t& v, const char*& n) {
  if (i < 0 || i >= guidance::kEdgeCount) return false;
  v = static_cast<uint32_t>(i);
  n = guidance::to_string(static_cast<guidance::Edge>(i));
  return true;
}
inline bool values_can_state(int i, uint32_t& v, const char*& n) {
  static const char* const names[] = {"error_active", "warning", "passive", "bus_off"};
  if (i < 0 || i > 3) return false;
  v = static_cast<uint32_t>(i);
  n = names[i];
  return true;
}
inline bool values_tool_result(int i, uint32_t& v, const char*& n) {
  if (i < 0 || i > static_cast<int>(ident::Reason::path_blocked)) return false;
  v = static_cast<uint32_t>(i);
  n = i == 0 ? "accepted" : ident::to_string(static_cast<ident::Reason>(i));
  return true;
}

constexpr double umax(int bits, double factor) { return static_cast<double>((uint64_t(1) << bits) - 1) * factor; }
constexpr double smin(int bits, double factor) { return -static_cast<double>(uint64_t(1) << (bits - 1)) * factor; }
constexpr double smax(int bits, double factor) { return static_cast<double>((uint64_t(1) << (bits - 1)) - 1) * factor; }

constexpr DataType U8 = DataType::uint8;
constexpr DataType U16 = DataType::uint16;
constexpr DataType U24 = DataType::uint24;
constexpr DataType U32 = DataType::uint32;
constexpr DataType I16 = DataType::int16;
constexpr int8_t ALL = kMuxAlways;
constexpr int8_t SEL = kMuxSelector;
constexpr int8_t EACH = kMuxEach;

#define WTP_N(a) a, static_cast<int>(sizeof a / sizeof a[0])

// ---------------------------------------------------------------- TPDO1 WTP_State

inline constexpr SignalDef kStateSig[] = {{"State", 0, 8, false, 1, 0, kBoxStateCount - 1, "", ALL, "", &values_state}};
inline constexpr SignalDef kFaultSig[] = {{"Fault", 0, 8, false, 1, 0, kFaultCount - 1, "", ALL, "", &values_fault}};
inline constexpr SignalDef kEnableModeSig[] = {
    {"Enable", 0, 4, false, 1, 0, 3, "", ALL, "Enabling position: 0 released, 1 center, 2 panic, 3 unknown.",
     &values_enable},
    {"GuidanceMode", 4, 4, false, 1, 0, 7, "", ALL,
     "Index of the active guidance mode in guidance.modes (0 = the first, active at boot; README Guidance modes). A "
     "change is sent at once.",
     nullptr}};
inline constexpr SignalDef kFlagsSig[] = {
    {"MotionAllowed", 0, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"Hold", 1, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"Stopping", 2, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"Biasing", 3, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"ProgramLoaded", 4, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"Recording", 5, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"WaitingPendant", 6, 1, false, 1, 0, 1, "", ALL,
     "1: no valid pendant frame since boot; the box waits for the pendant (not ready, no pendant_lost). A pendant "
     "lost after it was seen is pendant_lost.",
     nullptr},
    {"OverrunFault", 7, 1, false, 1, 0, 1, "", ALL,
     "1: slot overruns beyond exec.overrun_limit are the fault overrun (exec.overrun_fault, README Configuration "
     "reference); 0: they are counted and reported only.",
     nullptr}};
inline constexpr SignalDef kFaultsActiveSig[] = {{"FaultsActive", 0, 24, false, 1, 0,
                                                  static_cast<double>((uint64_t(1) << kFaultCount) - 1), "", ALL,
                                                  "Bit i = fault index i active this cycle.", nullptr}};
inline constexpr SignalDef kEdgeSig[] = {
    {"Edge", 0, 8, false, 1, 0, guidance::kEdgeCount - 1, "", ALL,
     "The nearest edge of the arm in whose zone guiding is (board/robot.md Edges): none, joint1..joint6, reach, "
     "shoulder, wrist.",
     &values_edge}};
inline constexpr MappedObject kState[] = {
    {"State", U8, [](const DiagSnapshot& s, int) -> uint32_t { return static_cast<uint8_t>(s.state); },
     WTP_N(kStateSig)},
    {"First latched fault", U8, [](const DiagSnapshot& s, int) -> uint32_t { return static_cast<uint8_t>(s.fault); },
     WTP_N(kFaultSig)},
    {"Enabling position (bits 0-3) and guidance mode (bits 4-7)", U8,
     [](const DiagSnapshot& s, int) -> uint32_t {
       return (static_cast<uint32_t>(s.enable) & 0x0Fu) | (sat(s.guidance_mode, 15) << 4);
     },
     WTP_N(kEnableModeSig)},
    {"Flags (bit 0 motion allowed, 1 hold, 2 stopping, 3 biasing, 4 program loaded, 5 recording, 6 waiting for "
     "the pendant, 7 overrun is a fault)",
     U8, [](const DiagSnapshot& s, int) -> uint32_t { return state_flags(s); }, WTP_N(kFlagsSig)},
    {"Active faults (bit i = fault index i)", U24,
     [](const DiagSnapshot& s, int) -> uint32_t { return s.faults_active & 0xFFFFFFu; }, WTP_N(kFaultsActiveSig)},
    {"Edge of guiding (0 none, 1..6 joint1..joint6, 7 reach, 8 shoulder, 9 wrist)", U8,
     [](const DiagSnapshot& s, int) -> uint32_t { return sat(s.edge, guidance::kEdgeCount - 1); }, WTP_N(kEdgeSig)},
};

// ---------------------------------------------------------------- TPDO2 WTP_Motion

inline constexpr SignalDef kTcpSpeedSig[] = {{"TcpSpeed", 0, 16, false, 1e-4, 0, umax(16, 1e-4), "m/s", ALL, "", nullptr}};
inline constexpr SignalDef kFlangeSpeedSig[] = {
    {"FlangeSpeed", 0, 16, false, 1e-4, 0, umax(16, 1e-4), "m/s", ALL, "", nullptr}};
inline constexpr SignalDef kPenetrationSig[] = {
    {"WallPenetration", 0, 16, false, 1e-5, 0, umax(16, 1e-5), "m", ALL, "", nullptr}};
inline constexpr SignalDef kDampingSig[] = {{"Damping", 0, 16, false, 0.1, 0, umax(16, 0.1), "N.s/m", ALL, "", nullptr}};
inline constexpr MappedObject kMotion[] = {
    {"TCP speed [0.0001 m/s]", U16,
     [](const DiagSnapshot& s, int) -> uint32_t { return uraw(s.tcp_speed_mps, 1e-4, 0xFFFF); }, WTP_N(kTcpSpeedSig)},
    {"Flange speed [0.0001 m/s]", U16,
     [](const DiagSnapshot& s, int) -> uint32_t { return uraw(s.flange_speed_mps, 1e-4, 0xFFFF); },
     WTP_N(kFlangeSpeedSig)},
    {"Wall penetration [1e-05 m]", U16,
     [](const DiagSnapshot& s, int) -> uint32_t { return uraw(s.wall_mu_m, 1e-5, 0xFFFF); }, WTP_N(kPenetrationSig)},
    {"Damping [0.1 N.s/m]", U16,
     [](const DiagSnapshot& s, int) -> uint32_t { return uraw(s.damping_nspm, 0.1, 0xFFFF); }, WTP_N(kDampingSig)},
};

// ---------------------------------------------------------------- TPDO3 WTP_OpForce

inline constexpr SignalDef kForceXSig[] = {{"ForceX", 0, 16, true, 0.01, smin(16, 0.01), smax(16, 0.01), "N", ALL, "", nullptr}};
inline constexpr SignalDef kForceYSig[] = {{"ForceY", 0, 16, true, 0.01, smin(16, 0.01), smax(16, 0.01), "N", ALL, "", nullptr}};
inline constexpr SignalDef kForceZSig[] = {{"ForceZ", 0, 16, true, 0.01, smin(16, 0.01), smax(16, 0.01), "N", ALL, "", nullptr}};
inline constexpr SignalDef kWallForceSig[] = {{"WallForce", 0, 16, false, 0.01, 0, umax(16, 0.01), "N", ALL, "", nullptr}};
inline constexpr MappedObject kForce[] = {
    {"Force X [0.01 N]", I16, [](const DiagSnapshot& s, int) -> uint32_t { return sraw16(s.fh_n[0], 0.01); },
     WTP_N(kForceXSig)},
    {"Force Y [0.01 N]", I16, [](const DiagSnapshot& s, int) -> uint32_t { return sraw16(s.fh_n[1], 0.01); },
     WTP_N(kForceYSig)},
    {"Force Z [0.01 N]", I16, [](const DiagSnapshot& s, int) -> uint32_t { return sraw16(s.fh_n[2], 0.01); },
     WTP_N(kForceZSig)},
    {"Wall force [0.01 N]", U16,
     [](const DiagSnapshot& s, int) -> uint32_t { return uraw(s.wall_force_n, 0.01, 0xFFFF); }, WTP_N(kWallForceSig)},
};

// ---------------------------------------------------------------- TPDO4 WTP_C4gLink (3 pages)

// Page p's counter of field f (mod 2^16 or 2^8; latencies saturated).
inline uint32_t c4g_field(const C4gLinkDiag& c, int page, int f) {
  const uint32_t t[3][4] = {{c.answered & 0xFFFF, c.missed & 0xFFFF, c.late & 0xFFFF, c.early & 0xFF},
                            {c.foreign & 0xFFFF, c.malformed & 0xFFFF, c.implausible & 0xFFFF, c.restarts & 0xFF},
                            {sat(c.reply_p50_us, 0xFFFF), sat(c.reply_p99_us, 0xFFFF), sat(c.reply_max_us, 0xFFFF),
                             c.seq_errors & 0xFF}};
  return t[clamp_mux(page, kC4gDiagPages)][f];
}
inline constexpr SignalDef kC4gPageSig[] = {{"C4gPage", 0, 8, false, 1, 0, kC4gDiagPages - 1, "", SEL, "", nullptr}};
inline constexpr SignalDef kC4gField1Sig[] = {
    {"C4gAnswered", 0, 16, false, 1, 0, umax(16, 1), "", 0, "Cycle packets answered.", nullptr},
    {"C4gForeign", 0, 16, false, 1, 0, umax(16, 1), "", 1,
     "Datagrams from another source than the session's peer (address and port): dropped.", nullptr},
    {"C4gReplyP50", 0, 16, false, 1, 0, umax(16, 1), "us", 2,
     "Reply latency (arrival of the packet to the reply leaving), median, us.", nullptr}};
inline constexpr SignalDef kC4gField2Sig[] = {
    {"C4gMissed", 0, 16, false, 1, 0, umax(16, 1), "", 0,
     "Cycle packets that did not arrive in their window (expected arrival +- c4g.jitter_tolerance_us).", nullptr},
    {"C4gMalformed", 0, 16, false, 1, 0, umax(16, 1), "", 1,
     "Datagrams of a wrong size, sequence number or phase, and start-ups inside a running session: dropped.", nullptr},
    {"C4gReplyP99", 0, 16, false, 1, 0, umax(16, 1), "us", 2, "", nullptr}};
inline constexpr SignalDef kC4gField3Sig[] = {
    {"C4gLate", 0, 16, false, 1, 0, umax(16, 1), "", 0,
     "Cycle packets more than one minor frame (100 us) after their expected arrival.", nullptr},
    {"C4gImplausible", 0, 16, false, 1, 0, umax(16, 1), "", 1,
     "Cycle packets with non-finite values, unknown modes, joints beyond their limits or a jump the joint speeds "
     "cannot make (fault c4g_invalid).",
     nullptr},
    {"C4gReplyMax", 0, 16, false, 1, 0, umax(16, 1), "us", 2, "", nullptr}};
inline constexpr SignalDef kC4gField4Sig[] = {
    {"C4gEarly", 0, 8, false, 1, 0, umax(8, 1), "", 0,
     "Cycle packets more than one minor frame before their expected arrival.", nullptr},
    {"C4gRestarts", 0, 8, false, 1, 0, umax(8, 1), "", 1,
     "Controller start-ups accepted after the first (a new session after its stream was silent "
     "c4g.restart_after_ms).",
     nullptr},
    {"C4gSeqErrors", 0, 8, false, 1, 0, umax(8, 1), "", 2, "", nullptr}};
inline constexpr MappedObject kC4g[] = {
    {"Page (0 cycle, 1 dropped datagrams, 2 reply latency)", U8,
     [](const DiagSnapshot&, int mux) -> uint32_t { return static_cast<uint32_t>(clamp_mux(mux, kC4gDiagPages)); },
     WTP_N(kC4gPageSig)},
    {"Field 1: answered (page 0), foreign (page 1), reply latency p50 us (page 2)", U16,
     [](const DiagSnapshot& s, int mux) -> uint32_t { return c4g_field(s.c4g, mux, 0); }, WTP_N(kC4gField1Sig)},
    {"Field 2: missed (page 0), malformed (page 1), reply latency p99 us (page 2)", U16,
     [](const DiagSnapshot& s, int mux) -> uint32_t { return c4g_field(s.c4g, mux, 1); }, WTP_N(kC4gField2Sig)},
    {"Field 3: late (page 0), implausible (page 1), reply latency max us (page 2)", U16,
     [](const DiagSnapshot& s, int mux) -> uint32_t { return c4g_field(s.c4g, mux, 2); }, WTP_N(kC4gField3Sig)},
    {"Field 4: early (page 0), restarts (page 1), sequence errors (page 2)", U8,
     [](const DiagSnapshot& s, int mux) -> uint32_t { return c4g_field(s.c4g, mux, 3); }, WTP_N(kC4gField4Sig)},
};

// ---------------------------------------------------------------- TPDO5 WTP_OpTorque

inline constexpr SignalDef kTorqueXSig[] = {
    {"TorqueX", 0, 16, true, 0.001, smin(16, 0.001), smax(16, 0.001), "N.m", ALL, "", nullptr}};
inline constexpr SignalDef kTorqueYSig[] = {
    {"TorqueY", 0, 16, true, 0.001, smin(16, 0.001), smax(16, 0.001), "N.m", ALL, "", nullptr}};
inline constexpr SignalDef kTorqueZSig[] = {
    {"TorqueZ", 0, 16, true, 0.001, smin(16, 0.001), smax(16, 0.001), "N.m", ALL, "", nullptr}};
inline constexpr MappedObject kTorque[] = {
    {"Torque X [0.001 N.m]", I16, [](const DiagSnapshot& s, int) -> uint32_t { return sraw16(s.th_nm[0], 0.001); },
     WTP_N(kTorqueXSig)},
    {"Torque Y [0.001 N.m]", I16, [](const DiagSnapshot& s, int) -> uint32_t { return sraw16(s.th_nm[1], 0.001); },
     WTP_N(kTorqueYSig)},
    {"Torque Z [0.001 N.m]", I16, [](const DiagSnapshot& s, int) -> uint32_t { return sraw16(s.th_nm[2], 0.001); },
     WTP_N(kTorqueZSig)},
};

// ---------------------------------------------------------------- TPDO6 WTP_Slot (one slot per frame)

inline const SlotDiag& slot_of(const DiagSnapshot& s, int mux) {
  return s.slots[static_cast<size_t>(clamp_mux(mux, kDiagMaxSlots))];
}
inline constexpr SignalDef kSlotIndexSig[] = {{"SlotIndex", 0, 8, false, 1, 0, kDiagMaxSlots - 1, "", SEL, "", nullptr}};
inline constexpr SignalDef kSlotExecSig[] = {{"SlotMaxExec", 0, 16, false, 0.1, 0, umax(16, 0.1), "us", EACH, "", nullptr}};
inline constexpr SignalDef kSlotBudgetSig[] = {{"SlotBudget", 0, 16, false, 0.1, 0, umax(16, 0.1), "us", EACH, "", nullptr}};
inline constexpr SignalDef kSlotOverrunsSig[] = {{"SlotOverruns", 0, 24, false, 1, 0, umax(24, 1), "", EACH, "", nullptr}};
inline constexpr MappedObject kSlot[] = {
    {"Slot index (the slot table's order)", U8,
     [](const DiagSnapshot&, int mux) -> uint32_t { return static_cast<uint32_t>(clamp_mux(mux, kDiagMaxSlots)); },
     WTP_N(kSlotIndexSig)},
    {"Slot max execution time [0.1 us]", U16,
     [](const DiagSnapshot& s, int mux) -> uint32_t { return uraw(slot_of(s, mux).max_exec_us, 0.1, 0xFFFF); },
     WTP_N(kSlotExecSig)},
    {"Slot budget [0.1 us]", U16,
     [](const DiagSnapshot& s, int mux) -> uint32_t { return uraw(slot_of(s, mux).budget_us, 0.1, 0xFFFF); },
     WTP_N(kSlotBudgetSig)},
    {"Slot overruns (mod 2^24)", U24,
     [](const DiagSnapshot& s, int mux) -> uint32_t { return slot_of(s, mux).overruns & 0xFFFFFFu; },
     WTP_N(kSlotOverrunsSig)},
};

// ---------------------------------------------------------------- TPDO7 WTP_CanBus

inline constexpr SignalDef kCanStateSig[] = {{"CanState", 0, 8, false, 1, 0, 3, "", ALL, "", &values_can_state}};
inline constexpr SignalDef kCanTxErrSig[] = {{"CanTxErr", 0, 8, false, 1, 0, umax(8, 1), "", ALL, "", nullptr}};
inline constexpr SignalDef kCanRxErrSig[] = {{"CanRxErr", 0, 8, false, 1, 0, umax(8, 1), "", ALL, "", nullptr}};
inline constexpr SignalDef kCanReservedSig[] = {{"CanReserved", 0, 8, false, 1, 0, 0, "", ALL, "Always 0.", nullptr}};
inline constexpr SignalDef kCanErrorFramesSig[] = {
    {"CanErrorFrames", 0, 16, false, 1, 0, umax(16, 1), "", ALL, "", nullptr}};
inline constexpr SignalDef kCanTxDroppedSig[] = {{"CanTxDropped", 0, 16, false, 1, 0, umax(16, 1), "", ALL, "", nullptr}};
inline constexpr MappedObject kBus[] = {
    {"Bus state (0 error-active, 1 warning, 2 passive, 3 bus-off)", U8,
     [](const DiagSnapshot& s, int) -> uint32_t { return s.can.state; }, WTP_N(kCanStateSig)},
    {"Transmit error counter (saturated at 255)", U8,
     [](const DiagSnapshot& s, int) -> uint32_t { return sat(s.can.tx_err, 255); }, WTP_N(kCanTxErrSig)},
    {"Receive error counter (saturated at 255)", U8,
     [](const DiagSnapshot& s, int) -> uint32_t { return sat(s.can.rx_err, 255); }, WTP_N(kCanRxErrSig)},
    {"Reserved (0)", U8, [](const DiagSnapshot&, int) -> uint32_t { return 0; }, WTP_N(kCanReservedSig)},
    {"Error frames (mod 2^16)", U16,
     [](const DiagSnapshot& s, int) -> uint32_t { return static_cast<uint32_t>(s.can.error_frames & 0xFFFF); },
     WTP_N(kCanErrorFramesSig)},
    {"Transmit frames dropped (mod 2^16)", U16,
     [](const DiagSnapshot& s, int) -> uint32_t { return static_cast<uint32_t>(s.can.tx_dropped & 0xFFFF); },
     WTP_N(kCanTxDroppedSig)},
};

// ---------------------------------------------------------------- TPDO8 WTP_Tool (3 pages)

// Page p's field f (16 bits): page 0 result | poses << 8, mass, condition;
// page 1 the centre of mass (int16 bits); page 2 residuals and duration.
inline uint32_t tool_field(const ToolDiag& t, int page, int f) {
  switch (clamp_mux(page, kDiagToolPages)) {
    case 0:
      if (f == 0) return static_cast<uint32_t>(t.result) | (static_cast<uint32_t>(t.poses) << 8);
      return f == 1 ? uraw(t.mass_kg, 0.002, 0xFFFF) : uraw(t.condition, 0.01, 0xFFFF);
    case 1: return sraw16(t.com_S_m[f], 2e-5);
    default:
      if (f == 0) return uraw(t.residual_force_n, 1e-4, 0xFFFF);
      return f == 1 ? uraw(t.residual_torque_nm, 1e-5, 0xFFFF) : uraw(t.duration_s, 0.01, 0xFFFF);
  }
}
inline constexpr SignalDef kToolPageSig[] = {{"ToolPage", 0, 8, false, 1, 0, kDiagToolPages - 1, "", SEL, "", nullptr}};
inline constexpr SignalDef kToolSeqSig[] = {
    {"ToolSeq", 0, 8, false, 1, 0, umax(8, 1), "", ALL,
     "Identification outcomes since boot, mod 256: a new value is a new outcome.", nullptr}};
inline constexpr SignalDef kToolField1Sig[] = {
    {"ToolResult", 0, 8, false, 1, 0, 15, "", 0,
     "0 accepted and applied to the gravity compensation (and written to --tool-out); else why nothing was applied.",
     &values_tool_result},
    {"ToolPoses", 8, 8, false, 1, 0, 12, "", 0, "", nullptr},
    {"ToolComX", 0, 16, true, 2e-5, smin(16, 2e-5), smax(16, 2e-5), "m", 1,
     "Fitted centre of mass in the sensor frame S (0 when the mass is below 0.05 kg).", nullptr},
    {"ToolResidualForce", 0, 16, false, 1e-4, 0, umax(16, 1e-4), "N", 2,
     "RMS over the poses of the force residual (accepted up to 0.3 N).", nullptr}};
inline constexpr SignalDef kToolField2Sig[] = {
    {"ToolMass", 0, 16, false, 0.002, 0, umax(16, 0.002), "kg", 0,
     "Fitted mass (a refused fit: the raw value, saturated to the signal range).", nullptr},
    {"ToolComY", 0, 16, true, 2e-5, smin(16, 2e-5), smax(16, 2e-5), "m", 1, "", nullptr},
    {"ToolResidualTorque", 0, 16, false, 1e-5, 0, umax(16, 1e-5), "N.m", 2,
     "RMS over the poses of the torque residual (accepted up to 0.03 N m).", nullptr}};
inline constexpr SignalDef kToolField3Sig[] = {
    {"ToolCondition", 0, 16, false, 0.01, 0, umax(16, 0.01), "", 0,
     "Condition number of the column-scaled regressor (accepted up to 10).", nullptr},
    {"ToolComZ", 0, 16, true, 2e-5, smin(16, 2e-5), smax(16, 2e-5), "m", 1, "", nullptr},
    {"ToolDuration", 0, 16, false, 0.01, 0, umax(16, 0.01), "s", 2, "From the start of state identify to the outcome.",
     nullptr}};
inline constexpr MappedObject kTool[] = {
    {"Page (0 outcome, 1 centre of mass, 2 residuals)", U8,
     [](const DiagSnapshot&, int mux) -> uint32_t { return static_cast<uint32_t>(clamp_mux(mux, kDiagToolPages)); },
     WTP_N(kToolPageSig)},
    {"Outcomes since boot (mod 256)", U8, [](const DiagSnapshot& s, int) -> uint32_t { return s.tool.seq & 0xFF; },
     WTP_N(kToolSeqSig)},
    {"Field 1: result (bits 0-7) and poses (bits 8-15) (page 0), centre of mass X [2e-05 m] signed (page 1), "
     "residual force [0.0001 N] (page 2)",
     U16, [](const DiagSnapshot& s, int mux) -> uint32_t { return tool_field(s.tool, mux, 0); }, WTP_N(kToolField1Sig)},
    {"Field 2: mass [0.002 kg] (page 0), centre of mass Y [2e-05 m] signed (page 1), residual torque [1e-05 N.m] "
     "(page 2)",
     U16, [](const DiagSnapshot& s, int mux) -> uint32_t { return tool_field(s.tool, mux, 1); }, WTP_N(kToolField2Sig)},
    {"Field 3: condition number [0.01] (page 0), centre of mass Z [2e-05 m] signed (page 1), duration [0.01 s] "
     "(page 2)",
     U16, [](const DiagSnapshot& s, int mux) -> uint32_t { return tool_field(s.tool, mux, 2); }, WTP_N(kToolField3Sig)},
};

// ---------------------------------------------------------------- the table (DiagTpdo order)

inline constexpr TpdoDef kTpdo[kDiagTpdoCount] = {
    {"WTP_State", "TPDO1 mapped objects: box state", WTP_N(kState), 0,
     "TPDO1 (0x180+n). Box state, every can.diag_period_ms (50 ms) and at once on a change of state, fault, enable "
     "or guidance mode. Not sent when can.node_id is 1 (0x181 is the pendant frame)."},
    {"WTP_Motion", "TPDO2 mapped objects: motion", WTP_N(kMotion), 0,
     "TPDO2 (0x280+n). Speeds from the joint references, largest wall penetration, friction in use."},
    {"WTP_OpForce", "TPDO3 mapped objects: operator force", WTP_N(kForce), 0,
     "TPDO3 (0x380+n). Estimated operator force at the grasp point P (world frame), and the norm of the total "
     "virtual wall force."},
    {"WTP_C4gLink", "TPDO4 mapped objects: C4G link (3 pages)", WTP_N(kC4g), kC4gDiagPages,
     "TPDO4 (0x480+n). C4G open link statistics every 100 ms, three pages (C4gPage) back to back; counters mod 2^16 "
     "or 2^8, full counts in 0x2020."},
    {"WTP_OpTorque", "TPDO5 mapped objects: operator torque", WTP_N(kTorque), 0,
     "TPDO5 (can.torque_cob_id). Estimated operator torque at P (world frame), every can.diag_period_ms."},
    {"WTP_Slot", "TPDO6 mapped objects: slot timing (one slot per frame)", WTP_N(kSlot), kDiagMaxSlots,
     "TPDO6 (can.slot_cob_id). Executive slot timing, one slot per frame every 20 ms, cycling through the slot table "
     "(SlotIndex = table index)."},
    {"WTP_CanBus", "TPDO7 mapped objects: CAN bus", WTP_N(kBus), 0,
     "TPDO7 (can.bus_cob_id). CAN port status every 100 ms: CanState 0 error-active, 1 warning, 2 passive, 3 "
     "bus-off."},
    {"WTP_Tool", "TPDO8 mapped objects: tool identification (3 pages)", WTP_N(kTool), kDiagToolPages,
     "TPDO8 (can.tool_cob_id). Outcome of the latest tool identification (README, Tool identification; also object "
     "0x2040): all three pages at once when an identification ends (accepted, refused or aborted), then one page per "
     "100 ms, cycling. Not sent before the first identification."},
};

#undef WTP_N

/// Bytes of TPDO k: the sum of its objects' sizes.
constexpr int dlc(int k) {
  int n = 0;
  for (int i = 0; i < kTpdo[k].count; ++i) n += data_type_size(kTpdo[k].objects[i].type);
  return n;
}
/// Every TPDO fits a classic frame, maps at most kMaxMapped objects, and
/// every signal lies inside its object.
constexpr bool table_ok() {
  for (int k = 0; k < kDiagTpdoCount; ++k) {
    const TpdoDef& t = kTpdo[k];
    if (t.count < 1 || t.count > kMaxMapped || dlc(k) < 1 || dlc(k) > 8) return false;
    for (int i = 0; i < t.count; ++i) {
      const MappedObject& m = t.objects[i];
      const int bits = 8 * data_type_size(m.type);
      if (bits == 0 || m.signal_count < 1) return false;
      for (int j = 0; j < m.signal_count; ++j)
        if (m.signals[j].bits < 1 || m.signals[j].bit + m.signals[j].bits > bits) return false;
    }
  }
  return true;
}
static_assert(table_ok(), "TPDO table: each frame 1..8 bytes, at most 8 objects, signals inside their objects");
static_assert(kFaultCount <= 24, "WTP_State carries the active faults in 24 bits");
static_assert(dlc(0) == 8 && dlc(1) == 8 && dlc(2) == 8 && dlc(3) == 8 && dlc(4) == 6 && dlc(5) == 8 &&
                  dlc(6) == 8 && dlc(7) == 8,
              "TPDO lengths of board/wtp.dbc");

}  // namespace tpdo
}  // namespace canopen
}  // namespace wtp

// board/wtp.dbc from the frame descriptions: the fixed frames here (pendant,
// NMT, SDO, heartbeat, EMCY) and the TPDOs from the TPDO table
// (canopen_tpdo.hpp), the same table the dictionary's mapping objects and
// the encoders come from. Ids are those of node 0x10 and of
// config/cell.yaml's TPDO5..8 COB-IDs (0x6A0..0x6A3).
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "canopen_tpdo.hpp"
#include "wtp/can/can.hpp"
#include "wtp/can/canopen.hpp"
#include "wtp/safety/safety.hpp"

namespace wtp {
namespace canopen {
namespace {

constexpr uint8_t kDbcNode = 0x10;
constexpr uint32_t kDbcExtraCob[4] = {0x6A0, 0x6A1, 0x6A2, 0x6A3};  // TPDO5..8 as config/cell.yaml sets them
constexpr int8_t ALL = kMuxAlways;

// ---------------------------------------------------------------- value tables of the fixed frames

bool values_channel(int i, uint32_t& v, const char*& n) {
  if (i < 0 || i > 2) return false;
  v = static_cast<uint32_t>(i);
  n = to_string(static_cast<Enable>(i));
  return true;
}
bool values_nmt_state(int i, uint32_t& v, const char*& n) {
  static const uint32_t vals[] = {0x00, 0x04, 0x05, 0x7F};
  static const char* const names[] = {"boot_up", "stopped", "operational", "pre_operational"};
  if (i < 0 || i > 3) return false;
  v = vals[i];
  n = names[i];
  return true;
}
bool values_nmt_command(int i, uint32_t& v, const char*& n) {
  static const uint32_t vals[] = {0x01, 0x02, 0x80, 0x81, 0x82};
  static const char* const names[] = {"start", "stop", "enter_pre_operational", "reset_node", "reset_communication"};
  if (i < 0 || i > 4) return false;
  v = vals[i];
  n = names[i];
  return true;
}
// EMCY error codes: each fault's code (error_reset for 0x0000), then the supervisor's 0xFF01.
bool values_emcy_code(int i, uint32_t& v, const char*& n) {
  if (i < 0 || i > kFaultCount) return false;
  if (i == kFaultCount) {
    v = 0xFF01;
    n = "wtp_exited";
    return true;
  }
  v = emcy_code(static_cast<Fault>(i));
  n = i == 0 ? "error_reset" : to_string(static_cast<Fault>(i));
  return true;
}

// ---------------------------------------------------------------- the fixed frames

const SignalDef kPendantSig[] = {
    {"EnableA", 0, 2, false, 1, 0, 2, "", ALL, "Enabling device channel A: 0 released, 1 center, 2 panic.",
     &values_channel},
    {"EnableB", 2, 2, false, 1, 0, 2, "", ALL, "Enabling device channel B, same coding; must equal EnableA.",
     &values_channel},
    {"BtnRecordPoint", 8, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"BtnRecordToggle", 9, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"BtnPlay", 10, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"BtnStop", 11, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"BtnReset", 12, 1, false, 1, 0, 1, "", ALL, "", nullptr},
    {"BtnBias", 13, 1, false, 1, 0, 1, "", ALL, "Accepted only in ready with the device released.", nullptr},
    {"BtnMode", 16, 1, false, 1, 0, 1, "", ALL, "Selects the next guidance mode (cyclic), in any state.", nullptr},
    {"BtnStepFwd", 17, 1, false, 1, 0, 1, "", ALL,
     "Playback step mode: to the next point of the program and stop (accepted where play is).", nullptr},
    {"BtnStepBack", 18, 1, false, 1, 0, 1, "", ALL,
     "Playback step mode: to the previous point and stop (accepted where play is).", nullptr},
    {"BtnSpeedUp", 19, 1, false, 1, 0, 1, "", ALL, "Playback speed override one step up (10, 25, 50, 75, 100 %).",
     nullptr},
    {"BtnSpeedDown", 20, 1, false, 1, 0, 1, "", ALL, "Playback speed override one step down.", nullptr},
    {"BtnIdentify", 21, 1, false, 1, 0, 1, "", ALL, "Tool identification (accepted where play is).", nullptr},
    {"BtnTouchUp", 22, 1, false, 1, 0, 1, "", ALL,
     "While guiding: the point last reached or taught takes the current pose, keeping its fields.", nullptr},
    {"BtnDeletePoint", 23, 1, false, 1, 0, 1, "", ALL, "In ready: deletes the point last reached or taught.",
     nullptr},
    {"Reserved", 24, 24, false, 1, 0, 0, "", ALL, "Bytes 3-5, must be 0 (else the frame is invalid).", nullptr},
    {"AliveCounter", 48, 4, false, 1, 0, 15, "", ALL,
     "+1 mod 16 per frame; a step of 1-3 is accepted, 0 or more than 3 is invalid.", nullptr},
    {"Crc", 56, 8, false, 1, 0, 255, "", ALL,
     "CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) over bytes 0-6; check value of 123456789 is 0x4B.",
     nullptr},
};
const SignalDef kHeartbeatSig[] = {
    {"NmtState", 0, 8, false, 1, 0, 127, "", ALL,
     "NMT state of the CANopen slave: 0x00 boot-up (once, after start and after an NMT reset), 0x7F "
     "pre-operational, 0x05 operational, 0x04 stopped (NMT stop, or the box shutting down). It follows the NMT "
     "commands, not the box state.",
     &values_nmt_state},
};
const SignalDef kEmcySig[] = {
    {"ErrorCode", 0, 16, false, 1, 0, 65535, "", ALL,
     "CiA 301 error code of the fault (value table); 0x0000 error reset; 0xFF01 is sent by board/wtp-supervise when "
     "the wtp process dies (Detail = exit status).",
     &values_emcy_code},
    {"ErrorRegister", 16, 8, false, 1, 0, 255, "", ALL,
     "CiA 301 object 0x1001 over every latched fault: bit 0 generic, bit 4 communication, bit 5 device profile, bit "
     "7 manufacturer specific.",
     nullptr},
    {"FaultIndex", 24, 8, false, 1, 0, kFaultCount - 1, "", ALL, "", &tpdo::values_fault},
    {"EmcyState", 32, 8, false, 1, 0, kBoxStateCount - 1, "", ALL, "", &tpdo::values_state},
    {"FirstFault", 40, 8, false, 1, 0, kFaultCount - 1, "", ALL, "", &tpdo::values_fault},
    {"Detail", 48, 16, false, 1, 0, 65535, "", ALL,
     "speed_limit: mm/s; penetration: 0.01 mm; overrun: slot index; sensor faults: active fault mask low 16 bits; "
     "else 0.",
     nullptr},
};
const SignalDef kNmtSig[] = {
    {"NmtCommand", 0, 8, false, 1, 0, 130, "", ALL,
     "0x01 start, 0x02 stop, 0x80 enter pre-operational, 0x81 reset node, 0x82 reset communication.",
     &values_nmt_command},
    {"NmtNode", 8, 8, false, 1, 0, 127, "", ALL, "", nullptr},
};
const SignalDef kSdoRequestSig[] = {
    {"SdoCommand", 0, 8, false, 1, 0, 255, "", ALL,
     "bits 7-5 client command specifier: 0 download segment, 1 initiate download, 2 initiate upload, 3 upload "
     "segment, 4 abort (5, 6 block transfer: answered with abort 0x05040001).",
     nullptr},
    {"SdoIndex", 8, 16, false, 1, 0, 65535, "", ALL, "", nullptr},
    {"SdoSubIndex", 24, 8, false, 1, 0, 255, "", ALL, "", nullptr},
    {"SdoData", 32, 32, false, 1, 0, 4294967295.0, "", ALL, "", nullptr},
};
const SignalDef kSdoResponseSig[] = {
    {"SdoCommand", 0, 8, false, 1, 0, 255, "", ALL,
     "bits 7-5 server command specifier: 0 upload segment, 1 download segment, 2 initiate upload, 3 initiate "
     "download, 4 abort.",
     nullptr},
    {"SdoIndex", 8, 16, false, 1, 0, 65535, "", ALL, "", nullptr},
    {"SdoSubIndex", 24, 8, false, 1, 0, 255, "", ALL, "", nullptr},
    {"SdoData", 32, 32, false, 1, 0, 4294967295.0, "", ALL, "", nullptr},
};

/// One message of the DBC: a fixed frame (signals) or TPDO tpdo (0..7).
struct FrameDef {
  const char* name;
  uint32_t id;
  int dlc;
  const char* sender;
  const char* receiver;
  const SignalDef* signals;
  int signal_count;
  int tpdo;  // -1: a fixed frame
  const char* comment;
};

#define WTP_N(a) a, static_cast<int>(sizeof a / sizeof a[0])
const FrameDef kFrames[] = {
    {"Pendant", kPendantCobId, 8, "PENDANT", "WTP", WTP_N(kPendantSig), -1,
     "Enabling device and buttons, every 10 ms. Both channels must agree (disagreement longer than "
     "can.channel_disagree_ms = pendant_invalid). Buttons are levels, acted on at their rising edge. No valid frame "
     "for can.pendant_timeout_ms = pendant_lost."},
    {"Heartbeat", kHeartbeatBase + kDbcNode, 1, "WTP", "PENDANT", WTP_N(kHeartbeatSig), -1,
     "CANopen heartbeat every 0x1017 ms (power-on value can.heartbeat_ms, 100 ms; 0 = off); 0x00 boot-up once at "
     "start and after an NMT reset."},
    {"Emcy", kEmcyBase + kDbcNode, 8, "WTP", "PENDANT", WTP_N(kEmcySig), -1,
     "CANopen EMCY on each fault entry; ErrorCode 0x0000 after a reset. Sent in NMT pre-operational and operational "
     "(not in stopped); every entry is also recorded in 0x1003."},
    {nullptr, 0, 0, "WTP", "PENDANT", nullptr, 0, static_cast<int>(DiagTpdo::state), nullptr},
    {nullptr, 0, 0, "WTP", "PENDANT", nullptr, 0, static_cast<int>(DiagTpdo::motion), nullptr},
    {nullptr, 0, 0, "WTP", "PENDANT", nullptr, 0, static_cast<int>(DiagTpdo::force), nullptr},
    {nullptr, 0, 0, "WTP", "PENDANT", nullptr, 0, static_cast<int>(DiagTpdo::torque), nullptr},
    {nullptr, 0, 0, "WTP", "PENDANT", nullptr, 0, static_cast<int>(DiagTpdo::slot), nullptr},
    {nullptr, 0, 0, "WTP", "PENDANT", nullptr, 0, static_cast<int>(DiagTpdo::c4g), nullptr},
    {nullptr, 0, 0, "WTP", "PENDANT", nullptr, 0, static_cast<int>(DiagTpdo::bus), nullptr},
    {nullptr, 0, 0, "WTP", "PENDANT", nullptr, 0, static_cast<int>(DiagTpdo::tool), nullptr},
    {"Nmt", kNmtCobId, 2, "MASTER", "WTP", WTP_N(kNmtSig), -1,
     "CANopen NMT command from the master: NmtNode = can.node_id or 0 for all nodes. Acted on in every state; it "
     "never moves the robot nor resets the box (reset node / reset communication restart the CANopen layer only)."},
    {"SdoRequest", kSdoRxBase + kDbcNode, 8, "MASTER", "WTP", WTP_N(kSdoRequestSig), -1,
     "SDO request to the box (0x600+n). Initiate frames carry index, sub-index and up to 4 data bytes; segment "
     "frames carry the command byte and 7 data bytes in place of index, sub-index and data. Frames of DLC other than "
     "8 are ignored; none in NMT stopped."},
    {"SdoResponse", kSdoTxBase + kDbcNode, 8, "WTP", "MASTER", WTP_N(kSdoResponseSig), -1,
     "SDO response of the box (0x580+n): initiate responses and aborts carry index and sub-index (SdoData = the "
     "expedited value, the size, or the abort code), segment responses the command byte and 7 data bytes."},
};
#undef WTP_N

constexpr const char* kGlobalComment =
    "wtp cell-controller box <-> enabling-device/pendant unit and a CANopen master (PLC, tool), classic CAN 1 "
    "Mbit/s. The box is a CANopen CiA 301 slave (object dictionary board/wtp.eds; each TPDO's mapping 0x1A00+ maps "
    "the objects of 0x2200+, bit for bit the signals here; both files are generated from one table by "
    "build/wtp_eds). Ids shown for the default can.node_id n = 0x10: NMT 0x000, EMCY 0x080+n = 0x090, TPDO1..4 "
    "0x180/0x280/0x380/0x480+n = 0x190/0x290/0x390/0x490, SDO 0x600+n = 0x610 -> 0x580+n = 0x590, heartbeat 0x700+n "
    "= 0x710; TPDO5..8 (WTP_OpTorque, WTP_Slot, WTP_CanBus, WTP_Tool) on the ids of can.torque_cob_id, "
    "can.slot_cob_id, can.bus_cob_id, can.tool_cob_id, shown with the values of config/cell.yaml (0x6A0, 0x6A1, "
    "0x6A2, 0x6A3; not sent when 0, the default). In NMT stopped only the heartbeat is sent; TPDOs only in "
    "operational. All signals Intel (little-endian). Counters wrap (mod 2^n); scaled values are rounded and "
    "saturated to the signal range.";

// ---------------------------------------------------------------- text

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.15g", v);
  return b;
}

/// A signal placed in its frame: start bit, DBC name and multiplexing.
struct Placed {
  const SignalDef* s;
  int start;
  std::string name;
  std::string mux;  // "", " M", " mN"
};

std::vector<Placed> placed_signals(const FrameDef& f) {
  std::vector<Placed> out;
  if (f.tpdo < 0) {
    for (int i = 0; i < f.signal_count; ++i) out.push_back({&f.signals[i], f.signals[i].bit, f.signals[i].name, ""});
    return out;
  }
  const TpdoDef& t = tpdo::kTpdo[f.tpdo];
  // the signals of every frame first, then those of each multiplexor value
  for (int v = -1; v < t.mux_count; ++v) {
    int pos = 0;
    for (int i = 0; i < t.count; ++i) {
      const MappedObject& m = t.objects[i];
      for (int j = 0; j < m.signal_count; ++j) {
        const SignalDef& s = m.signals[j];
        const int start = pos + s.bit;
        if (v < 0 && s.mux == kMuxAlways) out.push_back({&s, start, s.name, ""});
        if (v < 0 && s.mux == kMuxSelector) out.push_back({&s, start, s.name, " M"});
        if (v >= 0 && (s.mux == v || s.mux == kMuxEach)) {
          std::string name = s.name;
          if (s.mux == kMuxEach) name += "_" + std::to_string(v);
          out.push_back({&s, start, name, " m" + std::to_string(v)});
        }
      }
      pos += 8 * data_type_size(m.type);
    }
  }
  return out;
}

FrameDef resolved(const FrameDef& f) {
  if (f.tpdo < 0) return f;
  FrameDef r = f;
  DiagParams p;
  p.node_id = kDbcNode;
  p.torque_cob_id = kDbcExtraCob[0];
  p.slot_cob_id = kDbcExtraCob[1];
  p.bus_cob_id = kDbcExtraCob[2];
  p.tool_cob_id = kDbcExtraCob[3];
  const TpdoDef& t = tpdo::kTpdo[f.tpdo];
  r.name = t.frame;
  r.id = diag_cob_id(p, static_cast<DiagTpdo>(f.tpdo));
  r.dlc = tpdo::dlc(f.tpdo);
  r.comment = t.comment;
  return r;
}

}  // namespace

std::string dbc_text() {
  std::ostringstream o;
  o << "VERSION \"wtp 1\"\n\n\nNS_ :\n\tCM_\n\tBA_DEF_\n\tBA_\n\tVAL_\n\tBA_DEF_DEF_\n\tSIG_GROUP_\n\nBS_:\n\n"
       "BU_: WTP PENDANT MASTER\n\n";
  for (const FrameDef& raw : kFrames) {
    const FrameDef f = resolved(raw);
    o << "\nBO_ " << f.id << " " << f.name << ": " << f.dlc << " " << f.sender << "\n";
    for (const Placed& p : placed_signals(f)) {
      const SignalDef& s = *p.s;
      o << " SG_ " << p.name << p.mux << " : " << p.start << "|" << int(s.bits) << "@1" << (s.is_signed ? "-" : "+")
        << " (" << num(s.factor) << ",0) [" << num(s.min) << "|" << num(s.max) << "] \"" << s.unit << "\" "
        << f.receiver << "\n";
    }
  }
  o << "\n\nCM_ \"" << kGlobalComment << "\";\n";
  o << "CM_ BU_ WTP \"The cell-controller box (CANopen node can.node_id).\";\n";
  o << "CM_ BU_ PENDANT \"Enabling-device and pendant unit (scripts/pendant.py simulates it).\";\n";
  o << "CM_ BU_ MASTER \"A CANopen NMT master / SDO client (PLC, CANopen tool, scripts/pendant.py --nmt / "
       "--sdo-read / --sdo-write).\";\n";
  for (const FrameDef& raw : kFrames) {
    const FrameDef f = resolved(raw);
    o << "CM_ BO_ " << f.id << " \"" << f.comment << "\";\n";
    for (const Placed& p : placed_signals(f))
      if (p.s->comment[0] != '\0') o << "CM_ SG_ " << f.id << " " << p.name << " \"" << p.s->comment << "\";\n";
  }
  for (const FrameDef& raw : kFrames) {
    const FrameDef f = resolved(raw);
    for (const Placed& p : placed_signals(f)) {
      if (!p.s->values) continue;
      o << "VAL_ " << f.id << " " << p.name;
      uint32_t v = 0;
      const char* n = nullptr;
      for (int i = 0; p.s->values(i, v, n); ++i) o << " " << v << " \"" << n << "\"";
      o << " ;\n";
    }
  }
  return o.str();
}

}  // namespace canopen
}  // namespace wtp

// board/wtp.dbc against the codecs, bit for bit: every frame the box sends is
// decoded with the DBC definitions and compared with the source values; pendant
// frames are encoded from the DBC definitions and decoded by decode_pendant;
// the ids are those of the default node 0x10 and of config/cell.yaml.
// The DBC parser is this file's own (Vector DBC subset: BO_, SG_, multiplexing).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "wtp/can/can.hpp"
#include "wtp/can/canopen.hpp"
#include "wtp/can/canopen_ids.hpp"

using namespace wtp;

namespace {

struct Sig {
  std::string name;
  bool is_mux = false;  // the multiplexor (M)
  int mux_value = -1;   // mN: only when the multiplexor is N
  int start = 0, len = 0;
  bool intel = true, is_signed = false;
  double factor = 1, offset = 0, min = 0, max = 0;
  std::string unit;
};
struct Msg {
  uint32_t id = 0;
  std::string name;
  int dlc = 0;
  std::string sender;
  std::vector<Sig> sigs;
  const Sig& sig(const std::string& n) const {
    for (const Sig& s : sigs)
      if (s.name == n) return s;
    static Sig none;
    ADD_FAILURE() << "no signal " << n << " in " << name;
    return none;
  }
};

std::string repo_root() {
  std::string f = __FILE__;
  const std::string tail = "tests/unit/test_can_dbc.cpp";
  if (f.size() >= tail.size() && f.compare(f.size() - tail.size(), tail.size(), tail) == 0)
    return f.substr(0, f.size() - tail.size());
  return "";
}

std::map<uint32_t, Msg> parse_dbc(const std::string& path) {
  std::map<uint32_t, Msg> out;
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  const std::regex bo(R"(^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+)\s*$)");
  const std::regex sg(
      R"(^\s*SG_\s+(\w+)\s*(M|m\d+)?\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*\(([^,]+),([^)]+)\)\s*\[([^|]+)\|([^\]]+)\]\s*\"([^\"]*)\"\s*(.*)$)");
  std::string line;
  Msg* cur = nullptr;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_match(line, m, bo)) {
      Msg msg;
      msg.id = static_cast<uint32_t>(std::stoul(m[1]));
      msg.name = m[2];
      msg.dlc = std::stoi(m[3]);
      msg.sender = m[4];
      cur = &(out[msg.id] = msg);
    } else if (std::regex_match(line, m, sg)) {
      EXPECT_NE(cur, nullptr) << line;
      if (!cur) continue;
      Sig s;
      s.name = m[1];
      const std::string mx = m[2];
      if (mx == "M") s.is_mux = true;
      else if (!mx.empty()) s.mux_value = std::stoi(mx.substr(1));
      s.start = std::stoi(m[3]);
      s.len = std::stoi(m[4]);
      s.intel = m[5] == "1";
      s.is_signed = m[6] == "-";
      s.factor = std::stod(m[7]);
      s.offset = std::stod(m[8]);
      s.min = std::stod(m[9]);
      s.max = std::stod(m[10]);
      s.unit = m[11];
      cur->sigs.push_back(s);
    } else if (line.rfind("BO_ ", 0) == 0 || std::regex_search(line, std::regex(R"(^\s*SG_\s)"))) {
      ADD_FAILURE() << "unparsed DBC line: " << line;
    } else if (line.empty()) {
      cur = nullptr;
    }
  }
  return out;
}

uint64_t bits_of(const CanFrame& f) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(f.data[i]) << (8 * i);
  return v;
}
uint64_t mask_of(const Sig& s) { return (s.len >= 64 ? ~0ull : ((1ull << s.len) - 1)) << s.start; }
int64_t raw_of(const Sig& s, const CanFrame& f) {
  uint64_t r = (bits_of(f) >> s.start) & (s.len >= 64 ? ~0ull : ((1ull << s.len) - 1));
  if (s.is_signed && s.len < 64 && (r >> (s.len - 1)) & 1) return static_cast<int64_t>(r) - (int64_t(1) << s.len);
  return static_cast<int64_t>(r);
}
double phys_of(const Sig& s, const CanFrame& f) { return static_cast<double>(raw_of(s, f)) * s.factor + s.offset; }
void put(const Sig& s, CanFrame& f, double phys) {
  const int64_t raw = std::llround((phys - s.offset) / s.factor);
  uint64_t v = bits_of(f) & ~mask_of(s);
  v |= (static_cast<uint64_t>(raw) << s.start) & mask_of(s);
  for (int i = 0; i < 8; ++i) f.data[i] = static_cast<uint8_t>(v >> (8 * i));
}
// This test's own CRC-8 SAE J1850 (table-free, MSB first).
uint8_t ref_crc(const uint8_t* d, int n) {
  unsigned c = 0xFF;
  for (int i = 0; i < n; ++i)
    for (int b = 7; b >= 0; --b) {
      const unsigned in = (d[i] >> b) & 1u;
      const unsigned top = (c >> 7) & 1u;
      c = (c << 1) & 0xFF;
      if (top ^ in) c ^= 0x1D;
    }
  return static_cast<uint8_t>(c ^ 0xFF);
}

class Dbc : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { db_ = new std::map<uint32_t, Msg>(parse_dbc(repo_root() + "board/wtp.dbc")); }
  static void TearDownTestSuite() {
    delete db_;
    db_ = nullptr;
  }
  const Msg& msg(uint32_t id) {
    static Msg none;
    auto it = db_->find(id);
    if (it == db_->end()) {
      ADD_FAILURE() << "no message 0x" << std::hex << id;
      return none;
    }
    return it->second;
  }
  // The frame's id and DLC as in the DBC, and no bit set outside its signals.
  void check_frame(const CanFrame& f, int mux = -1) {
    const Msg& m = msg(f.id);
    EXPECT_EQ(f.dlc, m.dlc) << m.name;
    uint64_t used = 0;
    for (const Sig& s : m.sigs)
      if (s.mux_value < 0 || s.mux_value == mux) used |= mask_of(s);
    EXPECT_EQ(bits_of(f) & ~used, 0u) << m.name << ": bits outside every signal";
  }
  void expect_sig(const CanFrame& f, const char* name, double source, int mux = -1) {
    const Msg& m = msg(f.id);
    const Sig& s = m.sig(name);
    EXPECT_EQ(s.mux_value, mux) << name;
    // the source value is within the signal's documented range, and decodes to it within half a step
    EXPECT_GE(source, s.min - 1e-9) << name;
    EXPECT_LE(source, s.max + 1e-9) << name;
    EXPECT_NEAR(phys_of(s, f), source, 0.5 * s.factor + 1e-12) << m.name << "." << name;
  }
  static std::map<uint32_t, Msg>* db_;
};
std::map<uint32_t, Msg>* Dbc::db_ = nullptr;

}  // namespace

// TPDO5..8 on the ids config/cell.yaml gives them.
constexpr uint32_t kTorqueId = 0x6A0, kSlotId = 0x6A1, kBusId = 0x6A2, kToolId = 0x6A3;

TEST_F(Dbc, DescribesEveryFrameAndIsWellFormed) {
  // pendant, heartbeat, EMCY, TPDO1..4 (node 0x10), TPDO5..8, NMT, SDO request / response
  const uint32_t ids[] = {0x181,     0x710,   0x090,  0x190,   0x290, 0x390, 0x490,
                          kTorqueId, kSlotId, kBusId, kToolId, 0x000, 0x610, 0x590};
  EXPECT_EQ(db_->size(), sizeof(ids) / sizeof(ids[0]));
  for (uint32_t id : ids) {
    const Msg& m = msg(id);
    const char* sender = id == 0x181 ? "PENDANT" : (id == 0x000 || id == 0x610) ? "MASTER" : "WTP";
    EXPECT_EQ(m.sender, sender) << m.name;
    ASSERT_FALSE(m.sigs.empty()) << m.name;
    int muxes = 0;
    for (size_t i = 0; i < m.sigs.size(); ++i) {
      const Sig& a = m.sigs[i];
      EXPECT_TRUE(a.intel) << a.name;
      EXPECT_GT(a.len, 0);
      EXPECT_LE(a.start + a.len, 8 * m.dlc) << a.name;
      muxes += a.is_mux;
      for (size_t j = 0; j < i; ++j) {
        const Sig& b = m.sigs[j];
        const bool disjoint_mux = a.mux_value >= 0 && b.mux_value >= 0 && a.mux_value != b.mux_value;
        if (!disjoint_mux) {
          EXPECT_EQ(mask_of(a) & mask_of(b), 0u) << a.name << " overlaps " << b.name;
        }
      }
    }
    EXPECT_EQ(muxes, id == kSlotId || id == 0x490 || id == kToolId ? 1 : 0) << m.name;  // WTP_Slot, the C4G link's and the tool's pages
  }
  // every id the box sends for node 0x10 is of its own pre-defined set, or one the config sets
  for (const auto& kv : *db_) {
    if (kv.second.sender != "WTP") continue;
    const uint32_t id = kv.first;
    const bool own = id == 0x090 || id == 0x190 || id == 0x290 || id == 0x390 || id == 0x490 || id == 0x590 || id == 0x710;
    const bool configured = id == kTorqueId || id == kSlotId || id == kBusId || id == kToolId;
    EXPECT_TRUE(own || configured) << std::hex << id;
    if (configured) {
      EXPECT_EQ(canopen::check_tpdo_cob_id(id, 0x10), canopen::CobIdCheck::ok) << std::hex << id;
    }
  }
  int slot_sigs = 0;
  for (const Sig& s : msg(kSlotId).sigs) slot_sigs += s.mux_value >= 0;
  EXPECT_EQ(slot_sigs, 3 * kDiagMaxSlots);
}

TEST_F(Dbc, PendantEncodedFromDbcDecodesWithOurDecoder) {
  const Msg& m = msg(0x181);
  const char* bnames[kButtonCount] = {"BtnRecordPoint", "BtnRecordToggle", "BtnPlay",   "BtnStop",
                                      "BtnReset",       "BtnBias",         "BtnMode",   "BtnStepFwd",
                                      "BtnStepBack",    "BtnSpeedUp",      "BtnSpeedDown", "BtnIdentify",
                                      "BtnTouchUp",     "BtnDeletePoint"};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      for (int buttons = 0; buttons < (1 << kButtonCount); buttons += 371)
        for (int counter = 0; counter < 16; counter += 3) {
          CanFrame f;
          f.id = m.id;
          f.dlc = static_cast<uint8_t>(m.dlc);
          put(m.sig("EnableA"), f, a);
          put(m.sig("EnableB"), f, b);
          for (int k = 0; k < kButtonCount; ++k) put(m.sig(bnames[k]), f, (buttons >> k) & 1);
          put(m.sig("Reserved"), f, 0);
          put(m.sig("AliveCounter"), f, counter);
          put(m.sig("Crc"), f, ref_crc(f.data.data(), 7));
          PendantFrame out;
          ASSERT_EQ(decode_pendant(f, out), PendantDecode::ok);
          EXPECT_EQ(out.chan_a, a);
          EXPECT_EQ(out.chan_b, b);
          EXPECT_EQ(out.buttons, buttons);
          EXPECT_EQ(out.counter, counter);
          // and our encoder produces the same bytes
          PendantFrame in{static_cast<uint8_t>(a), static_cast<uint8_t>(b), static_cast<ButtonMask>(buttons),
                          static_cast<uint8_t>(counter)};
          const CanFrame g = encode_pendant(in);
          EXPECT_EQ(g.id, f.id);
          EXPECT_EQ(g.dlc, f.dlc);
          EXPECT_EQ(g.data, f.data);
        }
}

TEST_F(Dbc, HeartbeatAndEmcy) {
  for (NmtState s : {NmtState::boot_up, NmtState::stopped, NmtState::operational, NmtState::pre_operational}) {
    const CanFrame h = encode_heartbeat(0x10, s);
    check_frame(h);
    expect_sig(h, "NmtState", static_cast<int>(s));
  }
  for (int i = 0; i < kFaultCount; ++i) {
    const Fault f = static_cast<Fault>(i);
    const FaultMask latched = fault_bit(Fault::speed_limit) | (i ? fault_bit(f) : 0);
    const CanFrame e = encode_emcy(0x10, f, latched, BoxState::stopping, static_cast<uint16_t>(1000 + i));
    check_frame(e);
    expect_sig(e, "ErrorCode", emcy_code(f));
    expect_sig(e, "ErrorRegister", error_register(latched));
    expect_sig(e, "FaultIndex", i);
    expect_sig(e, "EmcyState", static_cast<int>(BoxState::stopping));
    expect_sig(e, "FirstFault", static_cast<int>(first_fault(latched)));
    expect_sig(e, "Detail", 1000 + i);
  }
}

TEST_F(Dbc, NmtAndSdoFramesOfTheSlave) {
  canopen::Slave slave;
  slave.init(canopen::SlaveParams{});  // node 0x10, auto start
  CanFrame out[4];
  ASSERT_EQ(slave.poll(0, out, 4), 1);
  check_frame(out[0]);
  expect_sig(out[0], "NmtState", 0);  // boot-up
  // NMT stop built from the DBC
  const Msg& nmt = msg(0x000);
  CanFrame f;
  f.id = nmt.id;
  f.dlc = static_cast<uint8_t>(nmt.dlc);
  put(nmt.sig("NmtCommand"), f, 0x02);
  put(nmt.sig("NmtNode"), f, 0x10);
  EXPECT_EQ(slave.on_frame(f, 1'000'000, out, 4), 0);
  EXPECT_EQ(slave.nmt(), NmtState::stopped);
  put(nmt.sig("NmtCommand"), f, 0x01);
  put(nmt.sig("NmtNode"), f, 0);  // all nodes
  slave.on_frame(f, 2'000'000, out, 4);
  EXPECT_EQ(slave.nmt(), NmtState::operational);
  // SDO upload of 0x1018 sub 2 (product code), then of a missing object
  const Msg& req = msg(0x610);
  CanFrame r;
  r.id = req.id;
  r.dlc = static_cast<uint8_t>(req.dlc);
  put(req.sig("SdoCommand"), r, 0x40);
  put(req.sig("SdoIndex"), r, 0x1018);
  put(req.sig("SdoSubIndex"), r, 2);
  put(req.sig("SdoData"), r, 0);
  ASSERT_EQ(slave.on_frame(r, 3'000'000, out, 4), 1);
  check_frame(out[0]);
  expect_sig(out[0], "SdoCommand", 0x43);  // expedited, 4 bytes
  expect_sig(out[0], "SdoIndex", 0x1018);
  expect_sig(out[0], "SdoSubIndex", 2);
  expect_sig(out[0], "SdoData", 0x00575450);
  put(req.sig("SdoIndex"), r, 0x1234);
  ASSERT_EQ(slave.on_frame(r, 4'000'000, out, 4), 1);
  expect_sig(out[0], "SdoCommand", 0x80);
  expect_sig(out[0], "SdoIndex", 0x1234);
  expect_sig(out[0], "SdoData", 0x06020000);
}

TEST_F(Dbc, DiagnosticsFrames) {
  DiagSnapshot s;
  s.state = BoxState::guiding;
  s.fault = Fault::none;
  s.enable = Enable::center;
  s.guidance_mode = 6;
  s.motion_allowed = true;
  s.recording = true;
  s.biasing = false;
  s.waiting_pendant = true;
  s.overrun_fault = false;
  s.faults_active = fault_bit(Fault::overrun) | fault_bit(Fault::pendant_lost) | fault_bit(Fault::non_finite);
  s.tcp_speed_mps = 0.24837;
  s.flange_speed_mps = 0.19012;
  s.wall_mu_m = 0.004567;
  s.damping_nspm = 812.34;
  s.fh_n = Vec3(-12.344, 98.765, -250.0);
  s.th_nm = Vec3(1.2345, -9.8765, 0.0004);
  s.wall_force_n = 49.996;
  s.c4g = C4gLinkDiag{70000, 12, 3, 300, 70001, 257, 9, 8, 7, 2, 41, 187, 70000};
  s.can.state = 2;
  s.can.tx_err = 130;
  s.can.rx_err = 7;
  s.can.error_frames = 65537;
  s.can.tx_dropped = 42;

  CanFrame f = encode_diag_state(s, 0x190);
  check_frame(f);
  expect_sig(f, "State", 3);
  expect_sig(f, "Fault", 0);
  expect_sig(f, "Enable", 1);
  expect_sig(f, "GuidanceMode", 6);
  expect_sig(f, "MotionAllowed", 1);
  expect_sig(f, "Hold", 0);
  expect_sig(f, "Stopping", 0);
  expect_sig(f, "Biasing", 0);
  expect_sig(f, "ProgramLoaded", 0);
  expect_sig(f, "Recording", 1);
  expect_sig(f, "WaitingPendant", 1);
  expect_sig(f, "OverrunFault", 0);
  expect_sig(f, "FaultsActive", s.faults_active);

  f = encode_diag_motion(s, 0x290);
  check_frame(f);
  expect_sig(f, "TcpSpeed", s.tcp_speed_mps);
  expect_sig(f, "FlangeSpeed", s.flange_speed_mps);
  expect_sig(f, "WallPenetration", s.wall_mu_m);
  expect_sig(f, "Damping", s.damping_nspm);

  f = encode_diag_force(s, 0x390);
  check_frame(f);
  expect_sig(f, "ForceX", s.fh_n.x());
  expect_sig(f, "ForceY", s.fh_n.y());
  expect_sig(f, "ForceZ", s.fh_n.z());
  expect_sig(f, "WallForce", s.wall_force_n);

  f = encode_diag_torque(s, kTorqueId);
  check_frame(f);
  expect_sig(f, "TorqueX", s.th_nm.x());
  expect_sig(f, "TorqueY", s.th_nm.y());
  expect_sig(f, "TorqueZ", s.th_nm.z());

  f = encode_diag_c4g(s, 0x490, 0);
  check_frame(f, 0);
  expect_sig(f, "C4gPage", 0);
  expect_sig(f, "C4gAnswered", 70001 % 65536, 0);
  expect_sig(f, "C4gMissed", 12, 0);
  expect_sig(f, "C4gLate", 3, 0);
  expect_sig(f, "C4gEarly", 257 % 256, 0);
  f = encode_diag_c4g(s, 0x490, 1);
  check_frame(f, 1);
  expect_sig(f, "C4gPage", 1);
  expect_sig(f, "C4gForeign", 9, 1);
  expect_sig(f, "C4gMalformed", 8, 1);
  expect_sig(f, "C4gImplausible", 7, 1);
  expect_sig(f, "C4gRestarts", 2, 1);
  f = encode_diag_c4g(s, 0x490, 2);
  check_frame(f, 2);
  expect_sig(f, "C4gPage", 2);
  expect_sig(f, "C4gReplyP50", 41, 2);
  expect_sig(f, "C4gReplyP99", 187, 2);
  expect_sig(f, "C4gReplyMax", 65535, 2);  // 70000 us saturates
  expect_sig(f, "C4gSeqErrors", 300 % 256, 2);

  f = encode_diag_bus(s, kBusId);
  check_frame(f);
  expect_sig(f, "CanState", 2);
  expect_sig(f, "CanTxErr", 130);
  expect_sig(f, "CanRxErr", 7);
  expect_sig(f, "CanErrorFrames", 1);  // mod 2^16
  expect_sig(f, "CanTxDropped", 42);
}

TEST_F(Dbc, SlotFrameMultiplexedBySlotIndex) {
  DiagSnapshot s;
  s.slot_count = kDiagMaxSlots;
  for (int i = 0; i < kDiagMaxSlots; ++i)
    s.slots[i] = SlotDiag{3.3 + 7.1 * i, 10.0 * (i + 1), static_cast<uint32_t>(1000 * i * i + 7)};
  for (int i = 0; i < kDiagMaxSlots; ++i) {
    const CanFrame f = encode_diag_slot(s, i, kSlotId);
    check_frame(f, i);
    expect_sig(f, "SlotIndex", i);
    const std::string k = std::to_string(i);
    expect_sig(f, ("SlotMaxExec_" + k).c_str(), s.slots[i].max_exec_us, i);
    expect_sig(f, ("SlotBudget_" + k).c_str(), s.slots[i].budget_us, i);
    expect_sig(f, ("SlotOverruns_" + k).c_str(), s.slots[i].overruns, i);
  }
}

TEST_F(Dbc, ToolFramePages) {
  DiagSnapshot s;
  s.tool.seq = 259;  // sent mod 256
  s.tool.result = 10;  // residual_force
  s.tool.poses = 7;
  s.tool.mass_kg = 2.7034;
  s.tool.condition = 1.6712;
  s.tool.com_S_m = Vec3(0.03002, -0.01998, 0.65534);
  s.tool.residual_force_n = 0.01234;
  s.tool.residual_torque_nm = 0.000456;
  s.tool.duration_s = 21.37;
  for (int page = 0; page < kDiagToolPages; ++page) {
    const CanFrame f = encode_diag_tool(s, page, kToolId);
    check_frame(f, page);
    expect_sig(f, "ToolPage", page);
    expect_sig(f, "ToolSeq", 3);
  }
  CanFrame f = encode_diag_tool(s, 0, kToolId);
  expect_sig(f, "ToolResult", 10, 0);
  expect_sig(f, "ToolPoses", 7, 0);
  expect_sig(f, "ToolMass", s.tool.mass_kg, 0);
  expect_sig(f, "ToolCondition", s.tool.condition, 0);
  f = encode_diag_tool(s, 1, kToolId);
  expect_sig(f, "ToolComX", s.tool.com_S_m.x(), 1);
  expect_sig(f, "ToolComY", s.tool.com_S_m.y(), 1);
  expect_sig(f, "ToolComZ", s.tool.com_S_m.z(), 1);
  f = encode_diag_tool(s, 2, kToolId);
  expect_sig(f, "ToolResidualForce", s.tool.residual_force_n, 2);
  expect_sig(f, "ToolResidualTorque", s.tool.residual_torque_nm, 2);
  expect_sig(f, "ToolDuration", s.tool.duration_s, 2);
  // Out of range and non-finite values: saturated to the signal range, non-finite 0.
  s.tool.mass_kg = -0.5;
  s.tool.condition = 1e15;
  s.tool.com_S_m = Vec3(-2.0, std::nan(""), 2.0);
  f = encode_diag_tool(s, 0, kToolId);
  EXPECT_EQ(phys_of(msg(kToolId).sig("ToolMass"), f), 0.0);
  EXPECT_NEAR(phys_of(msg(kToolId).sig("ToolCondition"), f), 655.35, 1e-9);
  f = encode_diag_tool(s, 1, kToolId);
  EXPECT_NEAR(phys_of(msg(kToolId).sig("ToolComX"), f), -0.65536, 1e-12);
  EXPECT_EQ(phys_of(msg(kToolId).sig("ToolComY"), f), 0.0);
  EXPECT_NEAR(phys_of(msg(kToolId).sig("ToolComZ"), f), 0.65534, 1e-12);
}

TEST_F(Dbc, SignedSignalsAtTheirLimits) {
  DiagSnapshot s;
  s.fh_n = Vec3(-327.68, 327.67, 0.0);
  s.th_nm = Vec3(-32.768, 32.767, -0.001);
  CanFrame f = encode_diag_force(s, 0x390);
  expect_sig(f, "ForceX", -327.68);
  expect_sig(f, "ForceY", 327.67);
  f = encode_diag_torque(s, kTorqueId);
  expect_sig(f, "TorqueX", -32.768);
  expect_sig(f, "TorqueY", 32.767);
  expect_sig(f, "TorqueZ", -0.001);
}

TEST_F(Dbc, StateFrameEnableAndGuidanceModeShareByteTwo) {
  DiagSnapshot s;
  for (Enable e : {Enable::released, Enable::center, Enable::panic, Enable::unknown})
    for (uint8_t mode = 0; mode < 8; ++mode) {
      s.enable = e;
      s.guidance_mode = mode;
      const CanFrame f = encode_diag_state(s, 0x190);
      check_frame(f);
      expect_sig(f, "Enable", static_cast<int>(e));
      expect_sig(f, "GuidanceMode", mode);
    }
  s.guidance_mode = 200;  // out of range: saturated to the 4-bit field, Enable intact
  s.enable = Enable::panic;
  const CanFrame f = encode_diag_state(s, 0x190);
  EXPECT_EQ(phys_of(msg(0x190).sig("GuidanceMode"), f), 15.0);
  expect_sig(f, "Enable", 2);
}

TEST(DiagScheduler, GuidanceModeChangeSendsTheStateFrameAtOnce) {
  DiagParams p;
  DiagScheduler d(p);
  DiagSnapshot s;
  s.state = BoxState::guiding;
  CanFrame out[DiagScheduler::kMaxFramesPerStep];
  d.step(0, s, out, DiagScheduler::kMaxFramesPerStep);  // boot-up and the first frames
  auto state_frames = [&](int n) {
    int k = 0;
    for (int i = 0; i < n; ++i) k += out[i].id == 0x190 ? 1 : 0;
    return k;
  };
  int n = d.step(20'000'000, s, out, DiagScheduler::kMaxFramesPerStep);  // 20 ms: nothing due
  EXPECT_EQ(state_frames(n), 0);
  s.guidance_mode = 3;
  n = d.step(40'000'000, s, out, DiagScheduler::kMaxFramesPerStep);
  ASSERT_EQ(state_frames(n), 1);
  n = d.step(45'000'000, s, out, DiagScheduler::kMaxFramesPerStep);
  EXPECT_EQ(state_frames(n), 0);  // sent once per change
}

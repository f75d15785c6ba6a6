// Closed-loop tests of the tool identification (README "Tool identification"):
// the box against the simulated cell on the virtual clock, the sensor
// carrying the scenario's true_tool (2.7 kg at (30, -20, 80) mm) while the
// configuration says 1.0 kg at (0, 0, 50) mm. Every figure is checked with
// quantities the test computes itself: the fitted tool against the scenario's
// true tool, speeds from the forward kinematics and Jacobian of the joint
// references, the operator force the wrong tool would have left from the
// closed form (m_true - m_conf)(g - R R_bias^T g), the tool file parsed from
// its text, the CANopen object 0x2040 read by SDO upload.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <regex>
#include <string>
#include <vector>

#include "../support/sim_rig.hpp"
#include "wtp/files/files.hpp"
#include "src/app/tool_writer.hpp"

namespace wtp {
namespace {

using testsupport::SimRig;

constexpr double kTrueMass = 2.7;
const Vec3 kTrueCom(0.030, -0.020, 0.080);
constexpr double kConfMass = 1.0;

Config cell_config() {
  Config c;
  std::string err;
  EXPECT_TRUE(testsupport::load_config_file("config/cell.yaml", c, &err)) << err;
  return c;
}

Scenario identify_scenario() {
  Scenario s;
  std::string err;
  EXPECT_TRUE(testsupport::load_scenario_file("config/scenarios/g_identify.yaml", s, &err)) << err;
  return s;
}

std::string slurp(const std::string& path) { return testsupport::read_text(path); }

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

/// The box against the cell with the tool writer attached, every report line kept.
struct Cell {
  SimRig rig;
  ToolWriter writer;
  std::vector<std::string> lines;
  Vec6 bias_before = Vec6::Zero();   // the bias in use at t_bias_probe
  double t_bias_probe = 2.9;

  bool run(const Config& cfg, const Scenario& sc, const std::string& tool_out,
           const std::function<void(const CycleRecord&)>& extra = {}) {
    std::string err;
    if (!rig.init(cfg, sc, 1, nullptr, &err)) {
      ADD_FAILURE() << err;
      return false;
    }
    writer.start(tool_out, true, -1, [this](const std::string& l) { lines.push_back(l); });
    writer.attach(rig.box().sinks);
    rig.run([&](const CycleRecord& r) {
      if (std::fabs(r.t - t_bias_probe) < 1e-3) bias_before = rig.box().core.sense.bias.estimator().bias_v();
      if (extra) extra(r);
    });
    writer.stop();  // every outcome reported, the file written
    return true;
  }
  const BoxCore& core() { return rig.box().core; }
};

const CycleRecord& at(const std::vector<CycleRecord>& rec, double t) {
  size_t best = 0;
  for (size_t i = 0; i < rec.size(); ++i)
    if (std::fabs(rec[i].t - t) < std::fabs(rec[best].t - t)) best = i;
  return rec[best];
}

Quat quat_of(const CycleRecord& r) { return Quat(r.q[0], r.q[1], r.q[2], r.q[3]).normalized(); }
Vec3 p_of(const CycleRecord& r) { return Vec3(r.p[0], r.p[1], r.p[2]); }
Vec3 fh_of(const CycleRecord& r) { return Vec3(r.fh[0], r.fh[1], r.fh[2]); }
double deg(double rad) { return rad * 180.0 / kPi; }

/// Hands-off window [t0, t1] while guiding: the mean estimated operator force
/// (its bias: the noise averages out), the drift of P and its largest speed.
struct Window {
  Vec3 mean_fh = Vec3::Zero();
  double drift_m = 0.0, max_v_mps = 0.0;
  int rows = 0;
  bool guiding = true;
};
Window window(const std::vector<CycleRecord>& rec, double t0, double t1) {
  Window w;
  const CycleRecord* first = nullptr;
  const CycleRecord* last = nullptr;
  for (const CycleRecord& r : rec) {
    if (r.t < t0 || r.t > t1) continue;
    if (!first) first = &r;
    last = &r;
    w.mean_fh += fh_of(r);
    w.max_v_mps = std::max(w.max_v_mps, Vec3(r.v[0], r.v[1], r.v[2]).norm());
    w.guiding = w.guiding && r.state == BoxState::guiding;
    ++w.rows;
  }
  if (w.rows > 0) {
    w.mean_fh /= w.rows;
    w.drift_m = (p_of(*last) - p_of(*first)).norm();
  }
  return w;
}

/// The operator force an auto bias taken at orientation R_bias with the
/// configured tool leaves at orientation R (hands off): (m_t - m_c)(g - R R_bias^T g).
Vec3 wrong_tool_force(const Mat3& R, const Mat3& R_bias) {
  const Vec3 g(0, 0, -kGravity_mps2);
  return (kTrueMass - kConfMass) * (g - R * R_bias.transpose() * g);
}

/// The figures of the tool file, parsed from its text.
struct ToolFile {
  bool ok = false;
  double mass = 0, rf = 0, rt = 0, cond = 0;
  Vec3 com = Vec3::Zero();
  Vec6 bias = Vec6::Zero();
  int poses = 0;
};
ToolFile parse_tool_file(const std::string& text) {
  ToolFile f;
  const std::regex tool(R"(tool: \{mass: ([-0-9.eE]+), com: \[([-0-9.eE]+), ([-0-9.eE]+), ([-0-9.eE]+)\]\})");
  const std::regex bias(R"(bias: \[([-0-9.eE]+), ([-0-9.eE]+), ([-0-9.eE]+), ([-0-9.eE]+), ([-0-9.eE]+), ([-0-9.eE]+)\])");
  const std::regex fit(
      R"(fit: \{poses: (\d+), residual_force: ([-0-9.eE]+), residual_torque: ([-0-9.eE]+), condition: ([-0-9.eE]+)\})");
  std::smatch m;
  if (!std::regex_search(text, m, tool)) return f;
  f.mass = std::stod(m[1]);
  f.com = Vec3(std::stod(m[2]), std::stod(m[3]), std::stod(m[4]));
  if (!std::regex_search(text, m, bias)) return f;
  for (int i = 0; i < 6; ++i) f.bias[i] = std::stod(m[size_t(i + 1)]);
  if (!std::regex_search(text, m, fit)) return f;
  f.poses = std::stoi(m[1]);
  f.rf = std::stod(m[2]);
  f.rt = std::stod(m[3]);
  f.cond = std::stod(m[4]);
  f.ok = true;
  return f;
}

/// SDO expedited upload of (index, sub) from the box's CANopen slave; the 4 data bytes.
uint32_t sdo_upload(canopen::Slave& s, uint16_t index, uint8_t sub) {
  CanFrame req;
  req.id = 0x600u + s.node_id();
  req.dlc = 8;
  req.data = {0x40, uint8_t(index & 0xFF), uint8_t(index >> 8), sub, 0, 0, 0, 0};
  CanFrame out[1];
  EXPECT_EQ(s.on_frame(req, 0, out, 1), 1);
  EXPECT_EQ(out[0].data[0] & 0xE0, 0x40) << "not an upload response: " << std::hex << int(out[0].data[0]);
  return uint32_t(out[0].data[4]) | uint32_t(out[0].data[5]) << 8 | uint32_t(out[0].data[6]) << 16 |
         uint32_t(out[0].data[7]) << 24;
}
float as_f32(uint32_t bits) {
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

/// First and last row of state identify, and the first ready after it.
struct IdentSpan {
  int first = -1, last = -1, ready_after = -1;
};
IdentSpan ident_span(const std::vector<CycleRecord>& rec) {
  IdentSpan s;
  for (int i = 0; i < int(rec.size()); ++i) {
    if (rec[size_t(i)].state == BoxState::identify) {
      if (s.first < 0) s.first = i;
      s.last = i;
    } else if (s.last >= 0 && s.ready_after < 0 && rec[size_t(i)].state == BoxState::ready) {
      s.ready_after = i;
    }
  }
  return s;
}

// ------------------------------------------------------------ the scenario

TEST(IdentifyCell, ScenarioMeetsTheTargets) {
  const std::string dir = testsupport::make_temp_dir("ident");
  ASSERT_FALSE(dir.empty());
  const std::string out = dir + "/T.yaml";
  const Config cfg = cell_config();
  ASSERT_EQ(cfg.tool.mass, kConfMass);
  ASSERT_EQ(cfg.tool.com, Vec3(0, 0, 0.05));
  const Scenario sc = identify_scenario();
  ASSERT_TRUE(sc.true_tool.given);
  ASSERT_EQ(sc.true_tool.mass, kTrueMass);
  ASSERT_EQ(sc.true_tool.com, kTrueCom);
  Cell cell;
  ASSERT_TRUE(cell.run(cfg, sc, out));
  const std::vector<CycleRecord>& rec = cell.rig.records();

  // No fault at any cycle.
  for (const CycleRecord& r : rec) ASSERT_EQ(r.faults, 0u) << "t = " << r.t << " " << to_string(r.fault);

  // --- the identification: one accepted outcome, within 30 s, back at the start pose.
  ASSERT_EQ(cell.lines.size(), 1u);
  EXPECT_NE(cell.lines[0].find("accepted"), std::string::npos) << cell.lines[0];
  EXPECT_EQ(cell.writer.written(), 1u);
  const IdentSpan sp = ident_span(rec);
  ASSERT_GE(sp.first, 0);
  ASSERT_GE(sp.ready_after, 0);
  const double t_press = 3.0;
  const double t_done = rec[size_t(sp.ready_after)].t;
  std::printf("identify: pressed at %.3f s, state identify %.3f .. %.3f s, ready at %.3f s (%.2f s after the press)\n",
              t_press, rec[size_t(sp.first)].t, rec[size_t(sp.last)].t, t_done, t_done - t_press);
  EXPECT_LE(t_done - t_press, 30.0);
  const Joints q_start = testsupport::rec_q(rec[size_t(sp.first)]);
  EXPECT_LE((testsupport::rec_q(rec[size_t(sp.ready_after)]) - q_start).cwiseAbs().maxCoeff(), 1e-9);

  // --- the motion: wrist only, at most 10 % of each joint's speed limit, flange / P / TCP under the limit.
  const kin::KinParams kp;
  const testsupport::ToolFramesT tf = testsupport::tool_frames(cfg);
  double peak_frac = 0.0, peak_v = 0.0, peak_q = 0.0;
  std::vector<int> trace;
  for (int i = sp.first; i <= sp.last; ++i) {
    const CycleRecord& r = rec[size_t(i)];
    const Joints q = testsupport::rec_q(r), dq = testsupport::rec_dq(r);
    for (int j = 0; j < 6; ++j) peak_frac = std::max(peak_frac, std::fabs(dq[j]) / kp.dq_max_radps[j]);
    for (int j = 0; j < 3; ++j) peak_q = std::max(peak_q, std::fabs(q[j] - q_start[j]));
    const testsupport::RefKinematics k = testsupport::ref_kinematics(kp, tf, q, dq);
    peak_v = std::max({peak_v, k.v_flange, k.v_p, k.v_tcp});
    if (trace.empty() || trace.back() != r.identify) trace.push_back(r.identify);
  }
  std::printf("identify: peak joint speed %.4f of the limit, peak point speed %.4f m/s, arm joints moved %.2g rad\n",
              peak_frac, peak_v, peak_q);
  EXPECT_LE(peak_frac, 0.1 + 1e-9);
  EXPECT_GT(peak_frac, 0.05);  // it really moved
  EXPECT_LE(peak_v, cfg.safety.max_tcp_speed);
  EXPECT_EQ(peak_q, 0.0);
  // Log column `identify`: 0 on the entry cycle, pose 1..7, 8 on the way back,
  // 0 once done (the start pose's reference at rest sent, then the state ends).
  const std::vector<int> want_trace = {0, 1, 2, 3, 4, 5, 6, 7, 8, 0};
  EXPECT_EQ(trace, want_trace);

  // --- the fit: the true tool within 1 % + 0.02 kg and 2 mm, in the file, in the box, on CAN.
  const ToolFile f = parse_tool_file(slurp(out));
  ASSERT_TRUE(f.ok) << slurp(out);
  std::printf("tool file: mass %.4f kg, com (%.2f, %.2f, %.2f) mm, %d poses, residuals %.4f N / %.5f N m, condition %.2f\n",
              f.mass, 1e3 * f.com.x(), 1e3 * f.com.y(), 1e3 * f.com.z(), f.poses, f.rf, f.rt, f.cond);
  EXPECT_LE(std::fabs(f.mass - kTrueMass), 0.01 * kTrueMass + 0.02);
  EXPECT_LE((f.com - kTrueCom).norm(), 0.002);
  EXPECT_GE(f.poses, 6);
  EXPECT_LE(f.rf, 0.3);
  EXPECT_LE(f.rt, 0.03);
  EXPECT_LE(f.cond, 10.0);
  const BoxCore& c = cell.core();
  EXPECT_NEAR(c.sense.wrench.tool.mass_kg, f.mass, 1e-4);
  EXPECT_LE((c.sense.wrench.tool.com_S_m - f.com).norm(), 1e-5);
  EXPECT_LE((c.sense.bias.estimator().bias_v() - f.bias).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_GT((cell.bias_before - f.bias).cwiseAbs().maxCoeff(), 1e-3);  // the bias really changed
  canopen::Slave& slave = cell.rig.box().core.diag.slave;
  EXPECT_EQ(sdo_upload(slave, 0x2040, 1), 1u);  // one outcome
  EXPECT_EQ(sdo_upload(slave, 0x2040, 2) & 0xFF, 0u);  // accepted
  EXPECT_NEAR(as_f32(sdo_upload(slave, 0x2040, 3)), f.mass, 1e-4);
  EXPECT_NEAR(as_f32(sdo_upload(slave, 0x2040, 4)), f.com.x(), 1e-5);
  EXPECT_NEAR(as_f32(sdo_upload(slave, 0x2040, 7)), f.rf, 1e-4);
  EXPECT_EQ(sdo_upload(slave, 0x2040, 10) & 0xFF, uint32_t(f.poses));

  // --- before: turned 60 deg with the wrong tool, hands off: several N and the robot creeps.
  const Mat3 R_bias = quat_of(at(rec, 0.25)).toRotationMatrix();
  const double turn1 = deg(quat_of(at(rec, 0.4)).angularDistance(quat_of(at(rec, 2.55))));
  const Window before = window(rec, 2.55, 2.95);
  const Vec3 closed_before = wrong_tool_force(quat_of(at(rec, 2.75)).toRotationMatrix(), R_bias);
  std::printf("before: turn %.1f deg, mean operator force %.2f N (closed form %.2f N), drift %.1f mm in %.1f s, v %.0f mm/s\n",
              turn1, before.mean_fh.norm(), closed_before.norm(), 1e3 * before.drift_m, 0.4, 1e3 * before.max_v_mps);
  EXPECT_NEAR(turn1, 60.0, 5.0);
  EXPECT_TRUE(before.guiding);
  EXPECT_GE(before.mean_fh.norm(), 3.0);
  EXPECT_LE((before.mean_fh - closed_before).norm(), 0.05 * closed_before.norm() + 0.3);
  EXPECT_GE(before.drift_m, 0.02);

  // --- after, at the same pose (turned 60 deg from the bias pose), hands off.
  const Window after1 = window(rec, 31.6, 32.45);
  // --- after a second 60 deg turn (about world x), hands off for 5 s.
  const double turn2 = deg(quat_of(at(rec, 32.45)).angularDistance(quat_of(at(rec, 36.5))));
  const Window after2 = window(rec, 36.5, 41.4);
  const Vec3 closed_after2 = wrong_tool_force(quat_of(at(rec, 39.0)).toRotationMatrix(), R_bias);
  std::printf("after: mean operator force %.3f N, drift %.3f mm in 0.85 s; turned %.1f deg more: %.3f N (the wrong tool "
              "would give %.2f N), drift %.3f mm in 4.9 s, v max %.2f mm/s\n",
              after1.mean_fh.norm(), 1e3 * after1.drift_m, turn2, after2.mean_fh.norm(), closed_after2.norm(),
              1e3 * after2.drift_m, 1e3 * after2.max_v_mps);
  EXPECT_TRUE(after1.guiding);
  EXPECT_TRUE(after2.guiding);
  EXPECT_NEAR(turn2, 60.0, 5.0);
  EXPECT_GE(closed_after2.norm(), 3.0);  // a pose where the wrong tool is felt
  EXPECT_LE(after1.mean_fh.norm(), 0.3);
  EXPECT_LE(after2.mean_fh.norm(), 0.3);
  EXPECT_LE(after1.drift_m, 0.001);  // no creep
  EXPECT_LE(after2.drift_m, 0.001);
  testsupport::remove_tree(dir);
}

// ------------------------------------------------------------ ends with nothing applied

TEST(IdentifyCell, ReleaseStopOrFaultEndsItWithNothingApplied) {
  const std::string dir = testsupport::make_temp_dir("ident_abort");
  ASSERT_FALSE(dir.empty());
  const std::string out = dir + "/T.yaml";
  const std::string sentinel = "tool: {mass: 1.0, com: [0, 0, 0.05]}\n# an earlier file, not to be touched\n";
  const Config cfg = cell_config();
  for (int variant = 0; variant < 3; ++variant) {
    ASSERT_TRUE(write_file_atomic(out, sentinel));
    Scenario sc = identify_scenario();
    sc.duration = 16.0;
    const double t_end = 15.3;  // mid-identification: the move from pose 4 to pose 5 (14.6 .. 15.9 s)
    sc.enabling = {{0.0, Enable::released}, {0.3, Enable::center}};
    if (variant == 0) sc.enabling.push_back({t_end, Enable::released});
    if (variant == 1) sc.pendant.push_back({t_end, Button::stop});
    if (variant == 2) {
      FaultInjection fi;
      fi.t = t_end;
      fi.kind = FaultKind::c4g_drop;
      fi.duration = 0.1;
      sc.faults.push_back(fi);
    }
    Cell cell;
    ASSERT_TRUE(cell.run(cfg, sc, out));
    const std::vector<CycleRecord>& rec = cell.rig.records();
    const IdentSpan sp = ident_span(rec);
    ASSERT_GE(sp.first, 0) << variant;
    EXPECT_NEAR(rec[size_t(sp.last)].t, t_end, 0.1) << variant;
    // Nothing applied: the configured tool, the boot bias, the file as it was.
    const BoxCore& c = cell.core();
    EXPECT_EQ(c.sense.wrench.tool.mass_kg, kConfMass) << variant;
    EXPECT_EQ(c.sense.wrench.tool.com_S_m, Vec3(0, 0, 0.05)) << variant;
    EXPECT_EQ(c.sense.bias.estimator().bias_v(), cell.bias_before) << variant;
    EXPECT_EQ(slurp(out), sentinel) << variant;
    EXPECT_EQ(cell.writer.written(), 0u);
    ASSERT_EQ(cell.lines.size(), 1u) << variant;
    EXPECT_NE(cell.lines[0].find("aborted"), std::string::npos) << cell.lines[0];
    EXPECT_NE(cell.lines[0].find("untouched"), std::string::npos) << cell.lines[0];
    EXPECT_EQ(c.motion.ident.diag.result, uint8_t(ident::Reason::aborted));
    EXPECT_EQ(sdo_upload(cell.rig.box().core.diag.slave, 0x2040, 2) & 0xFF, uint32_t(ident::Reason::aborted));
    // The wrist was moving when it ended; it comes to rest within the stop
    // time and the joints' deceleration, and the log column returns to 0.
    // With the link lost (variant 2) no servo follows a ramp: the reference
    // stays where the controller last had it, at rest (board/c4g_link.md).
    const Joints dq_end = testsupport::rec_dq(rec[size_t(sp.last)]);
    const Joints decel = cfg.safety.max_joint_decel;
    double moving = 0.0;
    bool rest = false;
    for (size_t i = size_t(sp.last) + 1; i < rec.size(); ++i) {
      const Joints dq = testsupport::rec_dq(rec[i]), dq_prev = testsupport::rec_dq(rec[i - 1]);
      if (variant == 2 && (rec[i].faults & fault_bit(Fault::c4g_link))) {
        EXPECT_EQ(testsupport::rec_q(rec[i]), testsupport::rec_q(rec[i - 1])) << rec[i].t;
        EXPECT_TRUE(dq.isZero(0.0)) << rec[i].t;
      } else {
        for (int j = 0; j < 6; ++j) EXPECT_LE(std::fabs(dq[j] - dq_prev[j]) / 0.002, 1.05 * decel[j] + 1e-9);
      }
      // (the first row after it still shows the pose of that cycle's motion source)
      if (i > size_t(sp.last) + 1) {
        EXPECT_EQ(rec[i].identify, 0);
      }
      if (!rest && dq.isZero()) {
        rest = true;
        moving = rec[i].t - rec[size_t(sp.last)].t;
      }
    }
    std::printf("variant %d: ended at %.3f s with |dq| %.4f rad/s, at rest %.3f s later; final state %s; %s\n", variant,
                rec[size_t(sp.last)].t, dq_end.norm(), moving, to_string(rec.back().state), cell.lines[0].c_str());
    EXPECT_TRUE(rest) << variant;
    EXPECT_LE(moving, cfg.safety.stop_time_s + 0.05);
    EXPECT_EQ(rec.back().state, variant == 2 ? BoxState::fault : BoxState::ready) << variant;
    if (variant == 0) {
      EXPECT_GT(dq_end.norm(), 1e-3) << "the release should fall into a move";
    }
  }
  testsupport::remove_tree(dir);
}

TEST(IdentifyCell, OperatorPushingDuringTheMeasurementIsRefused) {
  const std::string dir = testsupport::make_temp_dir("ident_push");
  ASSERT_FALSE(dir.empty());
  const std::string out = dir + "/T.yaml";
  const std::string sentinel = "# kept\n";
  ASSERT_TRUE(write_file_atomic(out, sentinel));
  const Config cfg = cell_config();
  Scenario sc = identify_scenario();
  sc.duration = 30.0;
  // The operator leans on the handle with 6 N (world x) from the first pose
  // on: the wrench in S turns with the wrist, which no tool explains.
  sc.operator_keys = {{0.0, Vec3::Zero(), Vec3::Zero()},
                      {0.5, Vec3::Zero(), Vec3(0, -6, 0)},
                      {0.7, Vec3::Zero(), Vec3(0, -6, 0)},
                      {2.3, Vec3::Zero(), Vec3(0, -6, 0)},
                      {2.5, Vec3::Zero(), Vec3::Zero()},
                      {3.3, Vec3::Zero(), Vec3::Zero()},
                      {3.4, Vec3(6, 0, 0), Vec3::Zero()}};
  Cell cell;
  ASSERT_TRUE(cell.run(cfg, sc, out));
  const std::vector<CycleRecord>& rec = cell.rig.records();
  const IdentSpan sp = ident_span(rec);
  ASSERT_GE(sp.ready_after, 0);
  ASSERT_EQ(cell.lines.size(), 1u);
  std::printf("%s\n", cell.lines[0].c_str());
  const ident::Reason why = ident::Reason(cell.core().motion.ident.diag.result);
  EXPECT_TRUE(why == ident::Reason::residual_force || why == ident::Reason::unsteady) << ident::to_string(why);
  EXPECT_NE(cell.lines[0].find("refused"), std::string::npos);
  EXPECT_NE(cell.lines[0].find("nothing applied"), std::string::npos);
  EXPECT_EQ(cell.core().sense.wrench.tool.mass_kg, kConfMass);
  EXPECT_EQ(cell.core().sense.bias.estimator().bias_v(), cell.bias_before);
  EXPECT_EQ(slurp(out), sentinel);
  EXPECT_EQ(cell.writer.written(), 0u);
  // It still went round and came back to the start, at rest, ready.
  EXPECT_LE((testsupport::rec_q(rec[size_t(sp.ready_after)]) - testsupport::rec_q(rec[size_t(sp.first)]))
                .cwiseAbs()
                .maxCoeff(),
            1e-9);
  for (const CycleRecord& r : rec) ASSERT_EQ(r.faults, 0u) << "t = " << r.t;
  testsupport::remove_tree(dir);
}

TEST(IdentifyCell, TourThroughAWallRefusedBeforeAnyMove) {
  // The flange 0.2 m in front of the front wall (x = 1.1 m), tool tilted:
  // the wrist's tour would take the TCP through it.
  Scenario sc;
  sc.duration = 8.0;
  sc.initial_joints << -0.0221, 1.0181, -1.3407, 0.0148, 1.8347, 0.0789;
  sc.noise = {0.3, 0.01};
  sc.true_tool = {true, kTrueMass, kTrueCom};
  sc.enabling = {{0.0, Enable::released}, {0.3, Enable::center}};
  sc.pendant = {{0.6, Button::identify}};
  const Config cfg = cell_config();
  ASSERT_FALSE(cfg.walls.empty());
  // Without the walls the same tour runs, and the TCP crosses the wall's plane.
  Config open;
  std::string err;
  ASSERT_TRUE(testsupport::load_config_text(testsupport::drop_yaml_block(testsupport::read_text("config/cell.yaml"),
                                                                         "walls:"),
                                            "config/cell.yaml", open, &err))
      << err;
  ASSERT_TRUE(open.walls.empty());
  double x_max_open = 0.0;
  {
    Scenario longer = sc;
    longer.duration = 30.0;
    Cell cell;
    ASSERT_TRUE(cell.run(open, longer, ""));
    for (const CycleRecord& r : cell.rig.records())
      if (r.state == BoxState::identify) x_max_open = std::max(x_max_open, r.tcp[0]);
    ASSERT_EQ(cell.lines.size(), 1u);
    EXPECT_NE(cell.lines[0].find("accepted"), std::string::npos) << cell.lines[0];
  }
  Cell cell;
  ASSERT_TRUE(cell.run(cfg, sc, ""));
  const std::vector<CycleRecord>& rec = cell.rig.records();
  const IdentSpan sp = ident_span(rec);
  ASSERT_GE(sp.first, 0);
  double x_max = 0.0;
  for (int i = sp.first; i <= sp.last; ++i) {
    x_max = std::max(x_max, rec[size_t(i)].tcp[0]);
    EXPECT_EQ(testsupport::rec_q(rec[size_t(i)]), testsupport::rec_q(rec[size_t(sp.first)]));  // nothing moves
  }
  std::printf("near the wall: without walls the TCP reaches x = %.3f m; with them refused after %.2f s: %s\n", x_max_open,
              rec[size_t(sp.last)].t - rec[size_t(sp.first)].t, cell.lines.empty() ? "" : cell.lines[0].c_str());
  EXPECT_GT(x_max_open, 1.1);
  EXPECT_LT(x_max, 1.0);
  EXPECT_EQ(cell.core().motion.ident.diag.result, uint8_t(ident::Reason::path_blocked));
  ASSERT_EQ(cell.lines.size(), 1u);
  EXPECT_NE(cell.lines[0].find("path_blocked"), std::string::npos);
  EXPECT_EQ(cell.core().sense.wrench.tool.mass_kg, kConfMass);
  for (const CycleRecord& r : rec) EXPECT_EQ(r.faults, 0u) << "t = " << r.t;
  EXPECT_EQ(rec.back().state, BoxState::ready);
}

// ------------------------------------------------------------ the command line

TEST(IdentifyCell, ToolOutOnTheCommandLine) {
  const std::string dir = testsupport::make_temp_dir("ident_cli");
  ASSERT_FALSE(dir.empty());
  const std::string out = dir + "/T.yaml", log = dir + "/L.csv";
  const std::string bin = testsupport::wtp_binary();
  auto sim = [&](std::vector<std::string> extra, std::string* text) {
    std::vector<std::string> argv = {bin, "sim", "--config", "config/cell.yaml", "--scenario",
                                     "config/scenarios/g_identify.yaml", "--quiet"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return testsupport::run_process(argv, text);
  };
  std::string text;
  ASSERT_EQ(sim({"--tool-out", out}, &text), 0) << text;
  EXPECT_NE(text.find("tool identification 1"), std::string::npos) << text;
  EXPECT_NE(text.find("written to " + out), std::string::npos) << text;
  const std::string first = slurp(out);
  const ToolFile f = parse_tool_file(first);
  ASSERT_TRUE(f.ok) << first;
  EXPECT_LE(std::fabs(f.mass - kTrueMass), 0.01 * kTrueMass + 0.02);
  EXPECT_LE((f.com - kTrueCom).norm(), 0.002);
  // The tool file is YAML the project's own parser reads.
  {
    Node root;
    Diagnostics d;
    EXPECT_TRUE(parse_yaml_string(first, out, root, d)) << d.str();
  }
  // An existing file needs --force, and is then left alone until the run writes it.
  ASSERT_EQ(sim({"--tool-out", out}, &text), 2);
  EXPECT_NE(text.find(out + ":1:1: --tool-out: file exists"), std::string::npos) << text;
  EXPECT_EQ(slurp(out), first);
  ASSERT_EQ(sim({"--tool-out", out, "--force"}, &text), 0) << text;
  EXPECT_TRUE(parse_tool_file(slurp(out)).ok);
  // Checked like every output before anything starts.
  ASSERT_EQ(sim({"--tool-out", dir + "/no/such/dir/T.yaml"}, &text), 2);
  EXPECT_NE(text.find("--tool-out: directory does not exist"), std::string::npos) << text;
  ASSERT_EQ(sim({"--log", log, "--tool-out", log}, &text), 2);
  EXPECT_NE(text.find("--tool-out: same file as --log"), std::string::npos) << text;
  EXPECT_FALSE(exists(log));  // nothing started
  ASSERT_EQ(sim({"--tool-out", "config/scenarios/g_identify.yaml", "--force"}, &text), 2);
  EXPECT_NE(text.find("same file as the input --scenario"), std::string::npos) << text;
  ASSERT_EQ(sim({"--tool-out"}, &text), 2);
  EXPECT_NE(text.find("--tool-out needs a file"), std::string::npos) << text;
  testsupport::remove_tree(dir);
}

}  // namespace
}  // namespace wtp

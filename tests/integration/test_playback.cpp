// Closed-loop tests of production playback (README, "Production playback"):
// the box runs in-process against the simulated cell on the virtual clock
// (SimRig, wired as `wtp sim`), and every check is made on the log rows with
// quantities the test computes itself: the forward kinematics and Jacobian of
// the joint references, the taught points, the scenario's operator wrench and
// its times, finite differences of the joint speeds. The rest-to-rest time it
// compares with is that of the quintic playback the box ran before the
// trajectory generator (include/wtp/program/recorder.hpp), at the same limits.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "../support/rest_to_rest.hpp"
#include "wtp/files/files.hpp"
#include "wtp/program/recorder.hpp"
#include "wtp/program/motion.hpp"
#include "wtp/program/trajectory.hpp"
#include "../support/sim_rig.hpp"

namespace wtp {
namespace {

using testsupport::RefKinematics;
using testsupport::SimRig;

constexpr double kDt = 0.002;
const char* kCell = "config/cell.yaml";
const char* kProduction = "config/f_production.yaml";

Config config_file(const std::string& path) {
  Config c;
  std::string err;
  EXPECT_TRUE(testsupport::load_config_file(path, c, &err)) << err;
  return c;
}

// config/cell.yaml with some lines of its `program:` block replaced (the key at the line start).
Config cell_with(const std::vector<std::pair<std::string, std::string>>& lines) {
  std::string text = testsupport::read_text(kCell);
  for (const auto& kv : lines) {
    const size_t at = text.find("\n" + kv.first);
    EXPECT_NE(at, std::string::npos) << kv.first;
    const size_t end = text.find('\n', at + 1);
    text = text.substr(0, at + 1) + kv.second + text.substr(end);
  }
  Config c;
  std::string err;
  EXPECT_TRUE(testsupport::load_config_text(text, kCell, c, &err)) << err;
  return c;
}

Scenario scenario_text(const std::string& text) {
  Scenario s;
  Diagnostics d;
  EXPECT_TRUE(load_scenario_string(text, "playback_test", s, d)) << d.str() << text;
  return s;
}

std::string num(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

// A scenario that only plays: the robot at q0, the device released then at center before
// `ready` (so no guiding starts), `play` at 0.5 s; more pendant and operator lines appended.
std::string play_scenario(const Joints& q0, double duration_s, const std::string& pendant,
                          const std::string& op = "") {
  std::string s = "duration: " + num(duration_s) + "\ninitial_joints: [";
  for (int i = 0; i < 6; ++i) s += num(q0[i]) + (i < 5 ? ", " : "]\n");
  s += "enabling:\n  - {t: 0.0, position: released}\n  - {t: 0.05, position: center}\n";
  if (!op.empty()) s += "operator:\n" + op;
  s += "pendant:\n  - {t: 0.5, button: play}\n" + pendant;
  return s;
}

// ------------------------------------------------------------ log helpers

struct Row {
  double t = 0;
  BoxState state = BoxState::boot;
  Fault fault = Fault::none;
  int segment = -1;
  double override_pct = 0;
  Joints q, dq;
  RefKinematics k;
  Vec3 fh = Vec3::Zero(), th = Vec3::Zero();
};

std::vector<Row> rows_of(const SimRig& rig) {
  const kin::KinParams kp;
  const testsupport::ToolFramesT tf = testsupport::tool_frames(rig.config());
  std::vector<Row> out;
  out.reserve(rig.records().size());
  for (const CycleRecord& r : rig.records()) {
    Row w;
    w.t = r.t;
    w.state = r.state;
    w.fault = r.fault;
    w.segment = r.segment;
    w.override_pct = r.override_pct;
    w.q = testsupport::rec_q(r);
    w.dq = testsupport::rec_dq(r);
    w.k = testsupport::ref_kinematics(kp, tf, w.q, w.dq);
    w.fh = Vec3(r.fh[0], r.fh[1], r.fh[2]);
    w.th = Vec3(r.th[0], r.th[1], r.th[2]);
    out.push_back(w);
  }
  return out;
}

// Rows [begin, end) of one stay in state playback.
struct PlayRun {
  size_t begin = 0, end = 0;
  double t0 = 0, t1 = 0;  // first row, one cycle after the last
  double duration() const { return t1 - t0; }
};

std::vector<PlayRun> playback_runs(const std::vector<Row>& rows) {
  std::vector<PlayRun> runs;
  for (size_t i = 0; i < rows.size(); ++i) {
    if (rows[i].state != BoxState::playback) continue;
    PlayRun r;
    r.begin = i;
    while (i < rows.size() && rows[i].state == BoxState::playback) ++i;
    r.end = i;
    r.t0 = rows[r.begin].t;
    r.t1 = rows[r.end - 1].t + kDt;
    runs.push_back(r);
  }
  return runs;
}

// Targets in the order the run approached them (log column `segment`).
std::vector<int> targets_of(const std::vector<Row>& rows, const PlayRun& r) {
  std::vector<int> t;
  for (size_t i = r.begin; i < r.end; ++i)
    if (rows[i].segment >= 0 && (t.empty() || t.back() != rows[i].segment)) t.push_back(rows[i].segment);
  return t;
}

// Time from the first row approaching `seg` to the first approaching the next target.
double segment_time(const std::vector<Row>& rows, const PlayRun& r, int seg) {
  double a = -1, b = -1;
  for (size_t i = r.begin; i < r.end; ++i) {
    if (a < 0 && rows[i].segment == seg) a = rows[i].t;
    if (a >= 0 && rows[i].segment != seg) {
      b = rows[i].t;
      break;
    }
  }
  return a >= 0 && b >= 0 ? b - a : -1;
}

// Closest approach of the TCP of rows [b, e) to point x.
double closest(const std::vector<Row>& rows, size_t b, size_t e, const Vec3& x) {
  double d = 1e9;
  for (size_t i = b; i < e; ++i) d = std::min(d, (rows[i].k.tcp - x).norm());
  return d;
}

// Largest joint acceleration (first difference of dq) over the rows in `states`, as a share of
// each joint's limit, and the largest P / flange / TCP speed.
struct Peaks {
  double accel_share = 0, v_max = 0;
};
Peaks peaks(const std::vector<Row>& rows, size_t b, size_t e) {
  const kin::KinParams kp;
  Peaks p;
  for (size_t i = std::max<size_t>(b, 1); i < e; ++i) {
    for (int j = 0; j < 6; ++j)
      p.accel_share =
          std::max(p.accel_share, std::fabs(rows[i].dq[j] - rows[i - 1].dq[j]) / kDt / kp.ddq_max_radps2[j]);
    p.v_max = std::max({p.v_max, rows[i].k.v_p, rows[i].k.v_flange, rows[i].k.v_tcp});
  }
  return p;
}

// ------------------------------------------------------------ today's playback, for the comparison

struct OldSpeedCtx {
  kin::KinParams kp;
  Pose flange_T_tcp;
};
// The monitored points of the box before the generator: flange and TCP.
double old_point_speed(const void* c, const Joints& q, const Joints& dq) {
  const OldSpeedCtx& x = *static_cast<const OldSpeedCtx*>(c);
  Mat6 J;
  const Pose f = kin::jacobian_flange(x.kp, q, J);
  const Vec6 tw = J * dq;
  const Vec3 v = tw.head<3>(), w = tw.tail<3>();
  return std::max(v.norm(), (v + w.cross(f.R * x.flange_T_tcp.p)).norm());
}

// Rest-to-rest time (s) of the quintic playback from pts[0] through the others, with the
// parameters the box gave it: joint speed and acceleration limits, safety.max_tcp_speed and
// program.playback_speed.
double rest_to_rest_s(const Config& cfg, const Program& prog) {
  OldSpeedCtx ctx;
  ctx.flange_T_tcp = testsupport::tool_frames(cfg).flange_T_tcp;
  PlaybackParams pp;
  pp.max_speed_rad_s = ctx.kp.dq_max_radps;
  pp.max_accel_rad_s2 = ctx.kp.ddq_max_radps2;
  pp.max_point_speed_mps = cfg.safety.max_tcp_speed;
  pp.fraction = cfg.program.playback_speed;
  pp.point_speed = &old_point_speed;
  pp.point_speed_ctx = &ctx;
  std::vector<Joints> q;
  for (size_t i = 1; i < prog.points.size(); ++i) q.push_back(prog.points[i].joints);
  Playback pb;
  EXPECT_TRUE(pb.load(q.data(), int(q.size())));
  pb.start(pp, prog.points[0].joints);
  int n = 0;
  while (!pb.step(pp, kDt).done && n < 10000000) ++n;
  return n * kDt;
}

// ------------------------------------------------------------ the f_production session

const double kPush_s = 51.5;  // config/scenarios/f_production.yaml: the push starts here

SimRig& production_session() {
  static SimRig rig;
  static bool ran = false;
  if (!ran) {
    ran = true;
    std::string err;
    Scenario sc;
    EXPECT_TRUE(testsupport::load_scenario_file("config/scenarios/f_production.yaml", sc, &err)) << err;
    EXPECT_TRUE(rig.init(config_file(kProduction), sc, 1, nullptr, &err)) << err;
    rig.run();
  }
  return rig;
}

const Program& taught_program() {
  static const Program p = SimRig::program_of(production_session().taught_points());
  return p;
}

TEST(ProductionPlayback, FProductionScenarioTeachPlayOverrideStepAndContactStop) {
  SimRig& rig = production_session();
  const Config& cfg = rig.config();
  ASSERT_EQ(cfg.program.blend, 0.03);
  ASSERT_TRUE(cfg.program.move_linear);
  const Program& prog = taught_program();
  ASSERT_EQ(prog.points.size(), 8u) << "points taught";
  std::vector<Vec3> P;
  for (const ProgramPoint& p : prog.points) P.push_back(p.tcp);
  const std::vector<Row> rows = rows_of(rig);
  const std::vector<PlayRun> runs = playback_runs(rows);
  ASSERT_EQ(runs.size(), 5u) << "play, step_back, step_back, play, play (stopped by the push)";
  const double r_blend = 0.03;

  // ---- 1. the whole program: back to point 0, then 1..7, blended, on straight lines
  const PlayRun& a = runs[0];
  EXPECT_EQ(targets_of(rows, a), (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7}));
  for (int i = 0; i < 7; ++i) {
    const double d = closest(rows, a.begin, a.end, P[size_t(i)]);
    EXPECT_LE(d, r_blend) << "blended point " << i << " passed within its radius";
    EXPECT_GT(d, 0.001) << "point " << i << " was blended, not stopped on";
  }
  EXPECT_LT((rows[a.end - 1].q - prog.points[7].joints).norm(), 1e-9) << "the last point, fine: exactly";
  // No stop inside: the TCP keeps moving between the start and the last point's approach.
  double v_min = 1e9;
  for (size_t i = a.begin + 50; i < a.end; ++i)
    if ((rows[i].k.tcp - P[7]).norm() > 0.05 && (rows[i].k.tcp - rows[a.begin].k.tcp).norm() > 0.05)
      v_min = std::min(v_min, rows[i].k.v_tcp);
  EXPECT_GT(v_min, 0.01) << "slowest TCP speed away from the ends (m/s)";
  // Linear legs: outside the blend spheres the TCP is on the line and its orientation the slerp.
  double dev_max = 0, ang_max = 0;
  int on_line = 0;
  for (size_t i = a.begin; i < a.end; ++i) {
    const int s = rows[i].segment;
    if (s < 0) continue;
    const Vec3 p0 = s == 0 ? rows[a.begin].k.tcp : P[size_t(s - 1)], p1 = P[size_t(s)];
    const Quat q0 = s == 0 ? rows[a.begin].k.tcp_q : prog.points[size_t(s - 1)].quat;
    Quat q1 = prog.points[size_t(s)].quat;
    const Vec3 x = rows[i].k.tcp;
    if ((x - p0).norm() < r_blend + 0.001 || (x - p1).norm() < r_blend + 0.001) continue;
    const Vec3 d = p1 - p0;
    const double u = (x - p0).dot(d) / d.squaredNorm();
    dev_max = std::max(dev_max, (x - (p0 + u * d)).norm());
    if (q0.dot(q1) < 0) q1.coeffs() = -q1.coeffs();
    ang_max = std::max(ang_max, rows[i].k.tcp_q.angularDistance(q0.slerp(u, q1)));
    ++on_line;
  }
  EXPECT_GT(on_line, 2000);
  EXPECT_LE(dev_max, 1e-4) << "TCP deviation from the line (m)";
  EXPECT_LE(ang_max, 1e-4) << "orientation against the slerp (rad)";

  // ---- 2. the override: 100 -> 75 -> 50 -> 75 -> 100 while playing, smoothly
  std::vector<double> ov;
  for (size_t i = a.begin; i < a.end; ++i)
    if (ov.empty() || ov.back() != rows[i].override_pct) ov.push_back(rows[i].override_pct);
  EXPECT_EQ(ov, (std::vector<double>{100, 75, 50, 75, 100}));

  // ---- 3. step back twice: onto point 6, then 5, stopping on each; play continues 6, 7
  EXPECT_EQ(targets_of(rows, runs[1]), std::vector<int>{6});
  EXPECT_LT((rows[runs[1].end - 1].q - prog.points[6].joints).norm(), 1e-9);
  EXPECT_EQ(targets_of(rows, runs[2]), std::vector<int>{5});
  EXPECT_LT((rows[runs[2].end - 1].q - prog.points[5].joints).norm(), 1e-9);
  EXPECT_EQ(targets_of(rows, runs[3]), (std::vector<int>{6, 7}));
  EXPECT_LE(closest(rows, runs[3].begin, runs[3].end, P[6]), r_blend);
  EXPECT_LT((rows[runs[3].end - 1].q - prog.points[7].joints).norm(), 1e-9);
  for (int k = 1; k < 4; ++k) EXPECT_EQ(rows[runs[size_t(k)].end].state, BoxState::stopping);

  // ---- 4. the push: fault contact within 2 ms, at rest within the stop time
  const PlayRun& e = runs[4];
  EXPECT_EQ(targets_of(rows, e), (std::vector<int>{0, 1, 2}));
  size_t c = 0;
  for (size_t i = 0; i < rows.size(); ++i)
    if (rows[i].fault != Fault::none) {
      c = i;
      break;
    }
  ASSERT_GT(c, 0u);
  EXPECT_EQ(rows[c].fault, Fault::contact);
  EXPECT_EQ(c, e.end) << "the playback ends in the cycle of the fault";
  const double detect_s = rows[c].t - kPush_s;
  EXPECT_GT(detect_s, 0.0);
  EXPECT_LE(detect_s, 0.002 + 1e-9) << "from the push to the fault";
  EXPECT_GT(rows[c].fh.norm(), cfg.program.contact_force) << "the wrench of the fault cycle";
  EXPECT_LE(rows[c - 1].fh.norm(), cfg.program.contact_force) << "the cycle before";
  size_t rest = c;
  while (rest < rows.size() && !rows[rest].dq.isZero(0.0)) ++rest;
  ASSERT_LT(rest, rows.size());
  const double stop_s = rows[rest].t - rows[c].t;
  EXPECT_LE(stop_s, cfg.safety.stop_time_s + kDt + 1e-9) << "from the fault to rest";
  EXPECT_EQ(rows[rest + 10].state, BoxState::fault);
  EXPECT_EQ(rows.back().state, BoxState::ready) << "reset";
  // The operator's light grip (3 N, 0.14 N m) during the plays never tripped the contact stop.
  for (size_t i = 0; i < c; ++i) ASSERT_EQ(rows[i].fault, Fault::none) << "t = " << rows[i].t;

  // ---- 5. limits over the whole session
  const Peaks pk = peaks(rows, 0, rows.size());
  EXPECT_LE(pk.accel_share, 1.0 + 1e-6) << "joint acceleration / limit";
  EXPECT_LE(pk.v_max, cfg.safety.max_tcp_speed * (1 + 1e-9)) << "P, flange, TCP speed";
  Peaks pb;
  for (const PlayRun& r : runs) {
    const Peaks x = peaks(rows, r.begin, r.end);
    pb.accel_share = std::max(pb.accel_share, x.accel_share);
    pb.v_max = std::max(pb.v_max, x.v_max);
  }
  double miss[8];
  for (int i = 0; i < 8; ++i) miss[i] = 1000.0 * closest(rows, a.begin, a.end, P[size_t(i)]);
  std::printf("[ f_production ] play %.3f s (override 50 %% for a while); closest approach (mm) %.1f %.1f %.1f %.1f "
              "%.1f %.1f %.1f %.4f; line deviation %.2e mm, slerp %.2e rad; in playback max |ddq|/lim %.3f, max "
              "speed %.4f m/s; push -> fault %.1f ms, fault -> rest %.1f ms\n",
              a.duration(), miss[0], miss[1], miss[2], miss[3], miss[4], miss[5], miss[6], miss[7], 1000 * dev_max,
              ang_max, pb.accel_share, pb.v_max, 1000 * detect_s, 1000 * stop_s);
}

// ------------------------------------------------------------ the same program, played four ways

struct PlayResult {
  double time_s = -1;
  Peaks pk;
  std::vector<double> miss_m;  // closest approach to each point
  std::vector<bool> rested;    // the reference rested exactly on the point
  bool no_fault = true;
};

PlayResult play_once(const Config& cfg, const Program& prog) {
  SimRig rig;
  std::string err;
  PlayResult res;
  const Scenario sc = scenario_text(play_scenario(prog.points[0].joints, 40.0, ""));
  EXPECT_TRUE(rig.init(cfg, sc, 1, &prog, &err)) << err;
  if (!err.empty()) return res;
  rig.run();
  const std::vector<Row> rows = rows_of(rig);
  const std::vector<PlayRun> runs = playback_runs(rows);
  EXPECT_EQ(runs.size(), 1u);
  if (runs.empty()) return res;
  const PlayRun& r = runs[0];
  res.time_s = r.duration();
  res.pk = peaks(rows, 0, rows.size());
  for (const ProgramPoint& p : prog.points) {
    res.miss_m.push_back(closest(rows, r.begin, r.end, p.tcp));
    bool rested = false;
    for (size_t i = r.begin; i < r.end; ++i)
      if (rows[i].q == p.joints && rows[i].dq.isZero(0.0)) rested = true;
    res.rested.push_back(rested);
  }
  for (const Row& w : rows)
    if (w.fault != Fault::none) res.no_fault = false;
  return res;
}

TEST(ProductionPlayback, BlendedProgramTakesAtMostSixtyPercentOfRestToRest) {
  const Program& prog = taught_program();
  ASSERT_EQ(prog.points.size(), 8u);
  const Config cell = config_file(kCell);
  const double t_old = rest_to_rest_s(cell, prog);
  // The same file, no playback fields, three configurations.
  const PlayResult fine = play_once(cell, prog);                                // old meaning: joint, fine
  const PlayResult joint30 = play_once(cell_with({{"  blend:", "  blend: 0.03"}}), prog);
  const PlayResult lin30 = play_once(config_file(kProduction), prog);          // linear, 30 mm
  for (const PlayResult* r : {&fine, &joint30, &lin30}) {
    ASSERT_GT(r->time_s, 0.0);
    EXPECT_TRUE(r->no_fault);
    EXPECT_LE(r->pk.accel_share, 1.0 + 1e-6);
    EXPECT_LE(r->pk.v_max, cell.safety.max_tcp_speed * (1 + 1e-9));
    EXPECT_LT(r->miss_m.back(), 1e-9) << "the last point, fine";
  }
  // A file without the new fields means what it meant: every point reached, at rest, exactly.
  for (size_t i = 0; i < prog.points.size(); ++i) {
    EXPECT_TRUE(fine.rested[i]) << "point " << i;
    EXPECT_LE(fine.miss_m[i], cell.program.playback_tolerance_m);
  }
  for (size_t i = 1; i + 1 < prog.points.size(); ++i) {
    EXPECT_LE(joint30.miss_m[i], 0.03) << i;
    EXPECT_LE(lin30.miss_m[i], 0.03) << i;
    EXPECT_FALSE(lin30.rested[i]) << i;
  }
  EXPECT_LT(fine.time_s, t_old);
  EXPECT_LE(joint30.time_s, 0.60 * t_old);
  EXPECT_LE(lin30.time_s, 0.60 * t_old);
  std::printf("[ 8 taught points ] rest-to-rest (quintic, before) %.3f s; fine joint points %.3f s (%.1f %%); "
              "joint, 30 mm blends %.3f s (%.1f %%); linear, 30 mm blends %.3f s (%.1f %%); max |ddq|/lim %.3f %.3f "
              "%.3f; max speed %.4f %.4f %.4f m/s\n",
              t_old, fine.time_s, 100 * fine.time_s / t_old, joint30.time_s, 100 * joint30.time_s / t_old,
              lin30.time_s, 100 * lin30.time_s / t_old, fine.pk.accel_share, joint30.pk.accel_share,
              lin30.pk.accel_share, fine.pk.v_max, joint30.pk.v_max, lin30.pk.v_max);
}

// ------------------------------------------------------------ override

TEST(ProductionPlayback, OverrideFiftyPercentDoublesTheCruiseSegmentTime) {
  const Program& prog = taught_program();
  ASSERT_EQ(prog.points.size(), 8u);
  // Play at 100 %; on the last leg speed_down twice (-> 50 %), which stays for the next play.
  SimRig rig;
  std::string err;
  const Scenario sc = scenario_text(play_scenario(prog.points[0].joints, 60.0,
                                                  "  - {t: 13.0, button: speed_down}\n"
                                                  "  - {t: 13.2, button: speed_down}\n"
                                                  "  - {t: 20.0, button: play}\n"));
  ASSERT_TRUE(rig.init(config_file(kProduction), sc, 1, &prog, &err)) << err;
  rig.run();
  const std::vector<Row> rows = rows_of(rig);
  const std::vector<PlayRun> runs = playback_runs(rows);
  ASSERT_EQ(runs.size(), 2u);
  ASSERT_LT(runs[0].t1, 20.0) << "the first play ended before the second";
  ASSERT_GT(runs[0].t1, 13.3) << "the override was changed while playing";
  EXPECT_EQ(rows[runs[1].begin].override_pct, 50.0);
  const Peaks pk = peaks(rows, 0, rows.size());
  EXPECT_LE(pk.accel_share, 1.0 + 1e-6);
  for (int seg = 2; seg <= 5; ++seg) {
    const double t100 = segment_time(rows, runs[0], seg), t50 = segment_time(rows, runs[1], seg);
    ASSERT_GT(t100, 0.5);
    EXPECT_GE(t50 / t100, 1.9) << "segment " << seg;
    EXPECT_LE(t50 / t100, 2.1) << "segment " << seg;
    std::printf("[ override ] segment %d: 100 %% %.3f s, 50 %% %.3f s, ratio %.3f\n", seg, t100, t50, t50 / t100);
  }
}

// ------------------------------------------------------------ a program file with the fields

TEST(ProductionPlayback, ProgramFieldsMoveSpeedBlendDwellAndStepMode) {
  Program prog = taught_program();
  ASSERT_EQ(prog.points.size(), 8u);
  prog.points[1].move = MoveKind::linear;
  prog.points[1].speed_mps = 0.05;
  prog.points[2].move = MoveKind::linear;
  prog.points[2].blend_m = 0.02;
  prog.points[3].dwell_s = 0.5;
  prog.points[3].blend_m = 0.05;  // a dwell makes it fine
  prog.points[4].move = MoveKind::linear;
  prog.points[4].blend_m = 0.0;
  prog.points[5].blend_m = 0.04;
  prog.points[6].move = MoveKind::linear;
  // cell.yaml: program.blend 0, so 0, 1, 6 and 7 are fine.
  const Config cfg = config_file(kCell);
  SimRig rig;
  std::string err;
  const Scenario sc = scenario_text(play_scenario(prog.points[0].joints, 50.0,
                                                  "  - {t: 34.0, button: step_fwd}\n"
                                                  "  - {t: 35.0, button: step_back}\n"
                                                  "  - {t: 38.0, button: step_back}\n"
                                                  "  - {t: 41.0, button: step_fwd}\n"
                                                  "  - {t: 44.0, button: play}\n"));
  ASSERT_TRUE(rig.init(cfg, sc, 1, &prog, &err)) << err;
  rig.run();
  const std::vector<Row> rows = rows_of(rig);
  const std::vector<PlayRun> runs = playback_runs(rows);
  ASSERT_EQ(runs.size(), 6u) << "play, step_fwd (nothing after the last point), step_back x2, step_fwd, play";
  const PlayRun& a = runs[0];
  ASSERT_LT(a.t1, 34.0);
  EXPECT_EQ(targets_of(rows, a), (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7}));
  // Fine points: at rest exactly on them; blended ones within their radius, not reached.
  for (int i : {0, 1, 3, 4, 6, 7}) {
    bool rested = false;
    for (size_t k = a.begin; k < a.end; ++k)
      if (rows[k].q == prog.points[size_t(i)].joints && rows[k].dq.isZero(0.0)) rested = true;
    EXPECT_TRUE(rested) << "fine point " << i;
  }
  EXPECT_LE(closest(rows, a.begin, a.end, prog.points[2].tcp), 0.02);
  EXPECT_GT(closest(rows, a.begin, a.end, prog.points[2].tcp), 0.001);
  EXPECT_LE(closest(rows, a.begin, a.end, prog.points[5].tcp), 0.04);
  EXPECT_GT(closest(rows, a.begin, a.end, prog.points[5].tcp), 0.001);
  // The speed cap of point 1 (its leg starts and ends at rest: fine points 0 and 1).
  double v1 = 0;
  for (size_t k = a.begin; k < a.end; ++k)
    if (rows[k].segment == 1) v1 = std::max(v1, rows[k].k.v_tcp);
  EXPECT_LE(v1, 0.05 * (1 + 1e-6));
  EXPECT_GT(v1, 0.04);
  // The dwell: resting on point 3 for 0.5 s.
  int dwell = 0;
  for (size_t k = a.begin; k < a.end; ++k)
    if (rows[k].q == prog.points[3].joints && rows[k].dq.isZero(0.0)) ++dwell;
  EXPECT_GE(dwell * kDt, 0.5 - 1e-9);
  EXPECT_LE(dwell * kDt, 0.5 + 3 * kDt);
  // Step mode: nothing after the last point; back to 6 and 5; forward to 6; play goes on to 7.
  EXPECT_TRUE(targets_of(rows, runs[1]).empty());
  EXPECT_EQ(rows[runs[1].end - 1].q, prog.points[7].joints);
  EXPECT_EQ(targets_of(rows, runs[2]), std::vector<int>{6});
  EXPECT_EQ(rows[runs[2].end - 1].q, prog.points[6].joints);
  EXPECT_EQ(targets_of(rows, runs[3]), std::vector<int>{5});
  EXPECT_EQ(rows[runs[3].end - 1].q, prog.points[5].joints);
  EXPECT_EQ(targets_of(rows, runs[4]), std::vector<int>{6});
  EXPECT_EQ(rows[runs[4].end - 1].q, prog.points[6].joints);
  EXPECT_EQ(targets_of(rows, runs[5]), std::vector<int>{7});
  EXPECT_EQ(rows[runs[5].end - 1].q, prog.points[7].joints);
  const Peaks pk = peaks(rows, 0, rows.size());
  EXPECT_LE(pk.accel_share, 1.0 + 1e-6);
  EXPECT_LE(pk.v_max, cfg.safety.max_tcp_speed * (1 + 1e-9));
  for (const Row& w : rows) ASSERT_EQ(w.fault, Fault::none) << "t = " << w.t;
  std::printf("[ fields ] play %.3f s; leg to point 1 at most %.4f m/s (speed 0.05); dwell %.3f s\n", a.duration(),
              v1, dwell * kDt);
}

// ------------------------------------------------------------ contact thresholds

TEST(ProductionPlayback, ContactStopOnForceOrTorqueAboveTheThresholdsOnly) {
  const Program& prog = taught_program();
  ASSERT_EQ(prog.points.size(), 8u);
  // 30 N at P from 2.0 s (below 40 N: ignored), then 5 N m from 3.0 s (above 4 N m: contact).
  const std::string op =
      "  - {t: 2.0}\n  - {t: 2.01, force: [0, 30, 0]}\n  - {t: 2.5, force: [0, 30, 0]}\n  - {t: 2.51}\n"
      "  - {t: 3.0}\n  - {t: 3.01, torque: [5, 0, 0]}\n  - {t: 3.3, torque: [5, 0, 0]}\n  - {t: 3.31}\n";
  auto first_fault = [&](const Config& cfg, Fault* f) {
    SimRig rig;
    std::string err;
    const Scenario sc = scenario_text(play_scenario(prog.points[0].joints, 4.0, "", op));
    EXPECT_TRUE(rig.init(cfg, sc, 1, &prog, &err)) << err;
    rig.run();
    for (const CycleRecord& r : rig.records())
      if (r.fault != Fault::none) {
        *f = r.fault;
        return r.t;
      }
    return -1.0;
  };
  Fault f = Fault::none;
  const double t_torque = first_fault(config_file(kProduction), &f);
  EXPECT_EQ(f, Fault::contact);
  EXPECT_GT(t_torque, 3.0);
  EXPECT_LE(t_torque, 3.01 + 0.002 + 1e-9) << "the torque above 4 N m, within 2 ms of its onset";
  // program.contact_force 25 N: the 30 N push is a contact now.
  f = Fault::none;
  const double t_force = first_fault(cell_with({{"  blend:", "  blend: 0.03"}, {"  contact_force:", "  contact_force: 25"}}), &f);
  EXPECT_EQ(f, Fault::contact);
  EXPECT_GT(t_force, 2.0);
  EXPECT_LE(t_force, 2.01 + 0.002 + 1e-9);
}

// ------------------------------------------------------------ refusals at load

TEST(ProductionPlayback, UnplayableLinearMoveIsRefusedWhenTheProgramLoads) {
  // The same TCP pose taught twice with the wrist flipped (J4 + pi, -J5, J6 + pi): a joint move
  // turns the wrist over, a straight line cannot (it keeps the arm configuration).
  const kin::KinParams kp;
  const testsupport::ToolFramesT tf = testsupport::tool_frames(config_file(kCell));
  Program prog;
  for (const Joints& q : {kin::make_joints(0.3, 0.2, -1.8, 0.4, 1.0, 0.2),
                          kin::make_joints(0.3, 0.2, -1.8, 0.4 - kPi, -1.0, 0.2 + kPi)}) {
    ProgramPoint p;
    p.joints = q;
    const Pose X = kin::fk(kp, p.joints, tf.flange_T_tcp);
    p.tcp = X.p;
    p.quat = Quat(X.R);
    p.t_s = double(prog.points.size());
    prog.points.push_back(p);
  }
  ASSERT_LT((prog.points[0].tcp - prog.points[1].tcp).norm(), 1e-9);
  ASSERT_LT(prog.points[0].quat.angularDistance(prog.points[1].quat), 1e-9);
  const Scenario sc = scenario_text(play_scenario(prog.points[0].joints, 1.0, ""));
  // Turning the wrist over swings the tool 0.25 m about the TCP: through wall right (y = -0.4 m)
  // of config/cell.yaml. So the joint move plays only without that wall, and is refused with it.
  double right = -1e300;
  for (int k = 0; k <= 20000; ++k) {
    const Joints q = prog.points[0].joints + (k / 20000.0) * (prog.points[1].joints - prog.points[0].joints);
    right = std::max({right, -0.4 - kin::fk(kp, q, tf.flange_T_tcp).p.y(), -0.4 - kin::fk_flange(kp, q).p.y()});
  }
  ASSERT_GT(right, 0.05);
  Config open_cell = config_file(kCell);
  open_cell.walls.clear();
  {
    SimRig rig;
    std::string err;
    EXPECT_TRUE(rig.init(open_cell, sc, 1, &prog, &err)) << "joint move, no walls: plays; " << err;
    SimRig walled;
    EXPECT_FALSE(walled.init(config_file(kCell), sc, 1, &prog, &err));
    char got[48];
    std::snprintf(got, sizeof got, "(got %.1f mm at", right * 1e3);
    EXPECT_NE(err.find("points[1]: the joint move from points[0] takes the "), std::string::npos) << err;
    EXPECT_NE(err.find("behind wall right"), std::string::npos) << err;
    EXPECT_NE(err.find(got), std::string::npos) << err << " / " << got;
  }
  prog.points[1].move = MoveKind::linear;
  SimRig rig;
  std::string err;
  EXPECT_FALSE(rig.init(open_cell, sc, 1, &prog, &err));
  EXPECT_NE(err.find("points[1]: the linear move"), std::string::npos) << err;
  EXPECT_NE(err.find("(got move: linear)"), std::string::npos) << err;
}

// ------------------------------------------------------------ the walls (config/program.md, "Walls")

// A program point at joints q: tcp and quat from the forward kinematics with the cell's tool.
ProgramPoint point_at(const Joints& q, double t_s) {
  const Pose X = kin::fk(kin::KinParams{}, q, testsupport::tool_frames(config_file(kCell)).flange_T_tcp);
  ProgramPoint p;
  p.t_s = t_s;
  p.joints = q;
  p.tcp = X.p;
  p.quat = Quat(X.R);
  return p;
}

// Joints putting the cell's TCP at p with orientation R (the closed-form IK nearest the seed).
Joints tcp_joints(const Vec3& p, const Mat3& R, const Joints& seed) {
  const Pose tool = testsupport::tool_frames(config_file(kCell)).flange_T_tcp;
  Pose X;
  X.p = p;
  X.R = R;
  Joints q;
  EXPECT_EQ(kin::ik_nearest(kin::KinParams{}, kin::flange_from_frame(X, tool), seed, Joints::Ones(), q),
            kin::IkResult::ok);
  return q;
}

const Joints& d_play_start() {  // config/scenarios/d_play.yaml: flange at (0.80, 0, 0.70), pointing down
  static const Joints q = kin::make_joints(0, 0.0622, -2.0853, 0, 0.9941, 0);
  return q;
}

// The program through the file loader (marks and file name for the messages).
Program through_file(const Program& p, const std::string& name) {
  Program out;
  Diagnostics d;
  const Pose tool = testsupport::tool_frames(config_file(kCell)).flange_T_tcp;
  EXPECT_TRUE(load_program_string(serialize_program(p), name, out, d, &tool)) << d.str();
  return out;
}

// LINE:COL of points[i] in the serialized program (each point one `  - {` line).
std::string point_place(const Program& p, size_t i) {
  const std::string text = serialize_program(p);
  size_t at = text.find("\npoints:\n");
  for (size_t k = 0; k <= i; ++k) at = text.find("\n  - {", at + 1);
  const size_t line = size_t(std::count(text.begin(), text.begin() + long(at) + 1, '\n')) + 1;
  return std::to_string(line) + ":5";
}

// The deepest the TCP (and the flange above it) goes behind the front wall (x = 1.1 m) on the
// joint line q0 -> q1: 20001 poses of the forward kinematics.
double front_depth_on_line(const Joints& q0, const Joints& q1) {
  const Pose tool = testsupport::tool_frames(config_file(kCell)).flange_T_tcp;
  double d = -1e300;
  for (int k = 0; k <= 20000; ++k) {
    const Joints q = q0 + (k / 20000.0) * (q1 - q0);
    d = std::max({d, kin::fk(kin::KinParams{}, q, tool).p.x() - 1.1, kin::fk_flange(kin::KinParams{}, q).p.x() - 1.1});
  }
  return d;
}

// Two points 20 mm in front of the front wall, the TCP pointing down at z = 0.60 m, 0.547 rad
// apart on J1: the TCP sweeps an arc of radius 1.1217 m about the base, 21.7 mm behind the wall.
struct ArcPoints {
  Joints a, b, mid;
};
const ArcPoints& arc_points() {
  static const ArcPoints pts = [] {
    ArcPoints r;
    const Mat3 down = kin::fk(kin::KinParams{}, d_play_start(), Pose{}).R;
    r.mid = tcp_joints(Vec3(1.1217, 0, 0.60), down, d_play_start());
    const double th = std::acos(1.08 / 1.1217);
    r.a = r.b = r.mid;
    r.a[0] -= th;
    r.b[0] += th;
    return r;
  }();
  return pts;
}

TEST(ProductionPlayback, APointBehindTheFrontWallIsRefusedWhenTheProgramLoads) {
  // The tool horizontal along +x at 0.70 m: one point 150 mm in front of the front wall, one
  // 245 mm behind it. Before, playback drove into the wall until the fault `penetration`.
  const Mat3 fwd = rpy_to_R(Vec3(0, kPi / 2, 0));
  const Joints q0 = tcp_joints(Vec3(0.95, 0, 0.70), fwd, d_play_start());
  const Joints q1 = tcp_joints(Vec3(1.345, 0, 0.70), fwd, q0);
  Program prog;
  prog.created = "2026-12-12T10:00:00Z";
  prog.points = {point_at(q0, 1.0), point_at(q1, 2.0)};
  ASSERT_NEAR(prog.points[1].tcp.x() - 1.1, 0.245, 1e-9);
  const Program file = through_file(prog, "behind.yaml");
  SimRig rig;
  std::string err;
  EXPECT_FALSE(rig.init(config_file(kCell), scenario_text(play_scenario(q0, 4.0, "")), 1, &file, &err));
  EXPECT_EQ(err, "behind.yaml:" + point_place(prog, 1) +
                     ": points[1]: the point puts the TCP behind wall front, deeper than the 18.0 mm a watched "
                     "point may go (0.9 x safety.max_penetration) (got 245.0 mm)");
  // Without a file (a program handed over in memory) the same words, without the place.
  SimRig rig2;
  EXPECT_FALSE(rig2.init(config_file(kCell), scenario_text(play_scenario(q0, 4.0, "")), 1, &prog, &err));
  EXPECT_EQ(err.rfind("program: points[1]: the point puts the TCP behind wall front", 0), 0u) << err;
}

TEST(ProductionPlayback, AJointArcBetweenTwoPointsInsideTheWallsIsRefusedWhenTheProgramLoads) {
  const ArcPoints& ap = arc_points();
  const double depth = front_depth_on_line(ap.a, ap.b);
  ASSERT_NEAR(depth, 0.0217, 0.0005);
  ASSERT_NEAR(point_at(ap.a, 0).tcp.x(), 1.08, 1e-9);
  ASSERT_NEAR(point_at(ap.b, 0).tcp.x(), 1.08, 1e-9);
  Program prog;
  prog.created = "2026-12-12T10:00:00Z";
  prog.points = {point_at(ap.a, 1.0), point_at(ap.b, 2.0)};
  const Program file = through_file(prog, "arc.yaml");
  SimRig rig;
  std::string err;
  EXPECT_FALSE(rig.init(config_file(kCell), scenario_text(play_scenario(ap.a, 4.0, "")), 1, &file, &err));
  char got[64];
  std::snprintf(got, sizeof got, "(got %.1f mm at 50 %% of the move)", depth * 1e3);
  EXPECT_EQ(err.rfind("arc.yaml:" + point_place(prog, 1) + ": points[1]: the joint move from points[0] takes the ", 0),
            0u) << err;
  EXPECT_NE(err.find("behind wall front, deeper than the 18.0 mm"), std::string::npos) << err;
  EXPECT_NE(err.find(got), std::string::npos) << err << " / " << got;
  // The same two points with a linear move between them: the TCP on the chord at x = 1.08 m stays
  // 20 mm in front of the wall, and the program plays to its end without a fault.
  prog.points[1].move = MoveKind::linear;
  const PlayResult r = play_once(config_file(kCell), through_file(prog, "chord.yaml"));
  EXPECT_TRUE(r.no_fault);
  EXPECT_LT(r.miss_m.back(), 1e-9);
}

TEST(ProductionPlayback, PlayOrStepWhoseApproachCrossesTheWallIsRefusedWithoutMoving) {
  // The program is inside (its first point 20 mm in front of the wall, its one motion away from
  // it), but the robot stands at the other end of the arc: the motion from there to the first
  // point would sweep 21.7 mm behind the wall. play and step_fwd are refused, nothing moves.
  const ArcPoints& ap = arc_points();
  Joints b2 = ap.b;
  b2[0] += 0.1;
  Program prog;
  prog.created = "2026-12-12T10:00:00Z";
  prog.points = {point_at(ap.b, 1.0), point_at(b2, 2.0)};
  const Program file = through_file(prog, "approach.yaml");
  SimRig rig;
  std::string err;
  ASSERT_TRUE(rig.init(config_file(kCell),
                       scenario_text(play_scenario(ap.a, 3.0, "  - {t: 1.5, button: step_fwd}\n")), 1, &file, &err))
      << err;
  rig.run();
  const std::vector<Row> rows = rows_of(rig);
  ASSERT_GT(rows.size(), 1000u);
  bool played = false;
  const Joints hold = rows.back().q;  // the joints the controller reported at boot
  ASSERT_LT((hold - ap.a).norm(), 1e-6);
  for (const Row& w : rows) {
    if (w.t < 0.1) continue;
    ASSERT_EQ(w.q, hold) << "t " << w.t;
    ASSERT_TRUE(w.dq.isZero(0.0)) << "t " << w.t;
    ASSERT_EQ(w.fault, Fault::none) << "t " << w.t;
    played = played || w.state == BoxState::playback;
  }
  EXPECT_TRUE(played) << "play and step_fwd were taken";
  EXPECT_EQ(rows.back().state, BoxState::ready);
  std::vector<PlanRefusal> refusals;
  for (const ProgramEvent& e : rig.program_events())
    if (e.kind == ProgramEvent::refused) refusals.push_back(e.refusal);
  ASSERT_EQ(refusals.size(), 2u);
  EXPECT_EQ(refusals[0].button, int8_t(Button::play));
  EXPECT_EQ(refusals[1].button, int8_t(Button::step_fwd));
  for (const PlanRefusal& r : refusals) {
    EXPECT_EQ(TrajError(r.error), TrajError::wall);
    EXPECT_EQ(r.point, 0);
    EXPECT_EQ(r.wall.from, -1);
    EXPECT_EQ(r.wall.wall, 0);
    EXPECT_NEAR(r.wall.depth_m, front_depth_on_line(ap.a, ap.b), kWallSampleError_m);
  }
  const std::string line = plan_refusal_line(refusals[0], {"front", "left", "right"});
  EXPECT_EQ(line.rfind("play refused, nothing moved: points[0]: the joint move from where the robot stands takes the ", 0),
            0u) << line;
  EXPECT_NE(line.find("behind wall front"), std::string::npos) << line;
  // From a pose beside the first point the same program plays to its end.
  Joints near = ap.b;
  near[0] += 0.02;
  SimRig ok;
  ASSERT_TRUE(ok.init(config_file(kCell), scenario_text(play_scenario(near, 4.0, "")), 1, &file, &err)) << err;
  ok.run();
  const std::vector<Row> r2 = rows_of(ok);
  EXPECT_EQ(r2.back().q, b2);
  for (const Row& w : r2) ASSERT_EQ(w.fault, Fault::none) << "t " << w.t;
  for (const ProgramEvent& e : ok.program_events()) EXPECT_NE(e.kind, ProgramEvent::refused);
}

TEST(ProductionPlayback, TheWallCheckLeavesTheTaughtProgramAsItPlayed) {
  // The eight points taught in f_production, played with the cell's walls and without any wall:
  // the same motion (no blend dropped, the same time but for the check's few planning cycles).
  const Program& prog = taught_program();
  ASSERT_EQ(prog.points.size(), 8u);
  for (const char* file : {kProduction, kCell}) {
    Config with = config_file(file);
    Config without = with;
    without.walls.clear();
    const PlayResult a = play_once(with, prog), b = play_once(without, prog);
    EXPECT_TRUE(a.no_fault);
    EXPECT_NEAR(a.time_s, b.time_s, 0.02) << file;
    ASSERT_EQ(a.miss_m.size(), b.miss_m.size());
    for (size_t i = 0; i < a.miss_m.size(); ++i) EXPECT_NEAR(a.miss_m[i], b.miss_m[i], 1e-6) << file << " point " << i;
    std::printf("[ walls ] %s: %.3f s with the cell's walls, %.3f s without\n", file, a.time_s, b.time_s);
  }
  for (const ProgramEvent& e : production_session().program_events()) EXPECT_NE(e.kind, ProgramEvent::refused);
}

// ------------------------------------------------------------ wtp export

TEST(ProductionPlayback, WtpExportWritesThePdl2ProgramOfTheTaughtPoints) {
  const Program& prog = taught_program();
  ASSERT_EQ(prog.points.size(), 8u);
  const std::string dir = testsupport::make_temp_dir("export");
  ASSERT_FALSE(dir.empty());
  const std::string in = dir + "/taught.yaml", out = dir + "/taught.pdl";
  ASSERT_TRUE(write_program_atomic(in, prog, nullptr));
  const std::string wtp = testsupport::wtp_binary();
  std::string text;
  ASSERT_EQ(testsupport::run_process({wtp, "export", "--program", in, "--format", "pdl2", "--name", "F_PRODUCTION",
                                      "--config", kProduction, "--out", out},
                                     &text),
            0)
      << text;
  const std::string pdl = testsupport::read_text(out);
  EXPECT_EQ(pdl.find("PROGRAM F_PRODUCTION\n"), pdl.find("PROGRAM "));
  EXPECT_NE(pdl.find("\nEND F_PRODUCTION\n"), std::string::npos);
  // program.move linear, program.blend 30 mm: points 0-6 fly by on straight lines, the last is fine.
  size_t fly = 0, fine = 0, dist = 0;
  for (size_t at = 0; (at = pdl.find("\n  MOVE", at)) != std::string::npos; ++at) {
    const std::string a = "\n  MOVEFLY LINEAR TO POS(", b = "\n  MOVE LINEAR TO POS(";
    if (pdl.compare(at, a.size(), a) == 0) ++fly;
    else if (pdl.compare(at, b.size(), b) == 0) ++fine;
  }
  for (size_t at = 0; (at = pdl.find("$FLY_DIST := 30.000", at)) != std::string::npos; ++at) ++dist;
  EXPECT_EQ(fly, 7u);
  EXPECT_EQ(fine, 1u);
  EXPECT_EQ(dist, 7u);
  // An existing --out needs --force; the message names the file at 1:1.
  EXPECT_EQ(testsupport::run_process({wtp, "export", "--program", in, "--format", "pdl2", "--out", out}, &text), 2);
  EXPECT_EQ(text.rfind(out + ":1:1: --out: ", 0), 0u) << text;
  EXPECT_EQ(testsupport::run_process({wtp, "export", "--program", in, "--format", "pdl2", "--out", out, "--force"},
                                     &text),
            0)
      << text;
  // Usage: --format is required, unknown options refused, --help describes the command.
  EXPECT_EQ(testsupport::run_process({wtp, "export", "--program", in}, &text), 2);
  EXPECT_NE(text.find("--format"), std::string::npos) << text;
  EXPECT_EQ(testsupport::run_process({wtp, "export", "--program", in, "--format", "pdl2", "--speed", "1"}, &text), 2);
  EXPECT_EQ(testsupport::run_process({wtp, "export", "--help"}, &text), 0);
  EXPECT_EQ(text.rfind("usage: wtp export --program P.yaml --format pdl2", 0), 0u) << text;
  EXPECT_EQ(testsupport::run_process({wtp, "--help"}, &text), 0);
  EXPECT_NE(text.find("export --program P.yaml"), std::string::npos);
  testsupport::remove_tree(dir);
}

// ------------------------------------------------------------ the experiment's configuration

TEST(ProductionPlayback, FProductionConfigIsCellYamlWithTheTwoProgramKeys) {
  auto body = [](const std::string& text) {
    std::vector<std::string> lines;
    size_t at = 0;
    bool header = true;
    while (at < text.size()) {
      const size_t nl = text.find('\n', at);
      const std::string l = text.substr(at, nl == std::string::npos ? std::string::npos : nl - at);
      at = nl == std::string::npos ? text.size() : nl + 1;
      if (header && (l.empty() || l[0] == '#')) continue;  // the leading comment block
      header = false;
      lines.push_back(l);
    }
    return lines;
  };
  const std::vector<std::string> a = body(testsupport::read_text(kCell)), b = body(testsupport::read_text(kProduction));
  ASSERT_EQ(a.size(), b.size());
  std::vector<std::string> changed;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i] != b[i]) changed.push_back(b[i].substr(0, b[i].find('#')));
  ASSERT_EQ(changed.size(), 2u);
  EXPECT_EQ(changed[0], "  blend: 0.03              ");
  EXPECT_EQ(changed[1], "  move: linear             ");
}

}  // namespace
}  // namespace wtp

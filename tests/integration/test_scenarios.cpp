// Closed-loop tests of the paper's experiments (config/scenarios/a-d): the box
// runs in-process against the simulated cell on the virtual clock (wired as
// `wtp sim`), and each test checks the physics on every control cycle with
// quantities it computes itself from the joint references (forward
// kinematics and the Jacobian of q1..q6 / dq1..dq6, wall geometry from the
// configuration, the operator wrench from the scenario), not snapshots of
// earlier output. The command-line tests run build/wtp ($WTP_BIN) from the
// repository root: determinism of the log, --program-out refusal, invalid
// scenario diagnostics.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "wtp/files/files.hpp"
#include "../support/sim_rig.hpp"

namespace wtp {
namespace {

using testsupport::RefKinematics;
using testsupport::SimRig;

const char* kCell = "config/cell.yaml";

Config cell_config() {
  Config c;
  std::string err;
  EXPECT_TRUE(testsupport::load_config_file(kCell, c, &err)) << err;
  return c;
}

Scenario scenario(const std::string& name) {
  Scenario s;
  std::string err;
  EXPECT_TRUE(testsupport::load_scenario_file("config/scenarios/" + name + ".yaml", s, &err)) << err;
  return s;
}

bool file_exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

/// Speeds of P, flange and TCP from q and dq of every record; returns the largest.
double check_speeds(const SimRig& rig, double limit_mps, int* bad) {
  const kin::KinParams kp;
  const testsupport::ToolFramesT tf = testsupport::tool_frames(rig.config());
  double vmax = 0;
  *bad = 0;
  for (const CycleRecord& r : rig.records()) {
    const RefKinematics k = testsupport::ref_kinematics(kp, tf, testsupport::rec_q(r), testsupport::rec_dq(r));
    const double v = std::max({k.v_p, k.v_flange, k.v_tcp});
    vmax = std::max(vmax, v);
    if (v > limit_mps) {
      if (*bad < 5)
        ADD_FAILURE() << "t = " << r.t << ": speed P " << k.v_p << ", flange " << k.v_flange << ", TCP " << k.v_tcp
                      << " m/s above " << limit_mps;
      ++*bad;
    }
  }
  return vmax;
}

/// The stability observer never acts on an ordinary walk-through: adapt exactly 1 in every cycle.
void expect_observer_quiet(const SimRig& rig) {
  int n = 0;
  for (const CycleRecord& r : rig.records())
    if (r.adapt != 1.0) {
      if (n++ < 3) ADD_FAILURE() << "t = " << r.t << ": adapt " << r.adapt << ", stability index " << r.stability;
    }
  EXPECT_EQ(n, 0) << "cycles with the stability observer acting";
}

void expect_no_fault(const SimRig& rig) {
  expect_observer_quiet(rig);
  int n = 0;
  for (const CycleRecord& r : rig.records())
    if (r.fault != Fault::none || r.faults != 0 || r.state == BoxState::fault) {
      if (n++ < 3) ADD_FAILURE() << "t = " << r.t << ": fault " << to_string(r.fault) << " (mask " << r.faults << ")";
    }
  EXPECT_EQ(n, 0) << "cycles with a fault";
}

// ------------------------------------------------------------ (a) free motion

TEST(ScenarioA, FiltersFollowTheExactModelSpeedHeldNoFault) {
  static SimRig rig;
  std::string err;
  const Config cfg = cell_config();
  ASSERT_TRUE(rig.init(cfg, scenario("a_free_motion"), 1, nullptr, &err)) << err;
  rig.run();
  const auto& rec = rig.records();
  ASSERT_EQ(rec.size(), size_t(24.0 / 0.002)) << "one row per 2 ms cycle from t = 0";
  double max_err = 0;
  int guiding = 0, exact_active = 0, wrench_bad = 0;
  for (const CycleRecord& r : rec) {
    max_err = std::max(max_err, r.exact_err);
    if (r.state == BoxState::guiding) {
      ++guiding;
      if (r.exact_err > 0) ++exact_active;
      // The estimated operator wrench is the scenario's (noise 0.05 N, filter lag on 16 N/s ramps).
      const Vec6 w = operator_wrench_at(rig.scenario(), r.t);
      for (int i = 0; i < 3; ++i) {
        if (std::fabs(r.fh[i] - w[i]) > 0.5 || std::fabs(r.th[i] - w[3 + i]) > 0.1) ++wrench_bad;
      }
    }
  }
  EXPECT_LE(max_err, 0.003) << "filters vs exact nonlinear model";
  EXPECT_GT(guiding, 11000) << "the operator guides from 0.3 s to 23.5 s";
  EXPECT_GT(exact_active, guiding / 2) << "the exact model ran beside the filters";
  EXPECT_EQ(wrench_bad, 0) << "operator wrench estimate vs the scenario's wrench";
  int bad = 0;
  const double vmax = check_speeds(rig, cfg.safety.max_tcp_speed * (1 + 1e-9), &bad);
  EXPECT_EQ(bad, 0);
  EXPECT_GT(vmax, 0.05) << "the robot moved";
  expect_no_fault(rig);
  // Physics: 1 s into the +8 N push along x (D between d_min and d_max) P moves along +x only.
  const CycleRecord& r2 = rec[size_t(2.0 / 0.002)];
  EXPECT_GT(r2.v[0], 0.8 * 8.0 / 100.0 * (1 - std::exp(-1.0 * 50.0 / 50.0)));
  EXPECT_LT(r2.v[0], 8.0 / 50.0);
  EXPECT_LT(std::fabs(r2.v[1]) + std::fabs(r2.v[2]), 0.02 * r2.v[0]);
}

// ------------------------------------------------------------ (b) walls

struct LeanWindow {
  double t0, t1;  // s
  int wall;       // index in cfg.walls
};

TEST(ScenarioB, WallsHoldSteadyPenetrationForceNeverPulls) {
  static SimRig rig;
  std::string err;
  const Config cfg = cell_config();
  ASSERT_EQ(cfg.walls.size(), 3u);
  ASSERT_TRUE(rig.init(cfg, scenario("b_walls"), 1, nullptr, &err)) << err;
  rig.run();
  const kin::KinParams kp;
  const testsupport::ToolFramesT tf = testsupport::tool_frames(cfg);
  // Windows in which the operator leans with a constant normal force on one
  // wall and the penetration has settled (config/scenarios/b_walls.yaml).
  const LeanWindow lean[] = {{4.2, 7.5, 0}, {8.5, 12.0, 1}, {18.2, 18.5, 2}};
  double max_pen = 0;
  int pulls = 0, far_force = 0, lean_bad = 0, tcp_mismatch = 0;
  int lean_cycles[3] = {0, 0, 0};
  double max_force_sum = 0;
  for (const auto& w : cfg.walls) max_force_sum += w.max_force;
  for (const CycleRecord& r : rig.records()) {
    const RefKinematics k = testsupport::ref_kinematics(kp, tf, testsupport::rec_q(r), testsupport::rec_dq(r));
    if ((k.tcp - Vec3(r.tcp[0], r.tcp[1], r.tcp[2])).norm() > 1e-9) ++tcp_mismatch;
    const Vec3 fw(r.fw[0], r.fw[1], r.fw[2]);
    // The virtual tool's own TCP (its pose at P and the tool's P -> TCP offset).
    const Quat qP(r.q[0], r.q[1], r.q[2], r.q[3]);
    const Vec3 tcp_v = Vec3(r.p[0], r.p[1], r.p[2]) + qP.normalized().toRotationMatrix() * cfg.tool.tcp.xyz;
    double clearance = 1e9;  // distance of the virtual TCP in front of the nearest wall (m)
    int near = 0;
    Vec3 n_near = Vec3::Zero();
    for (size_t i = 0; i < cfg.walls.size(); ++i) {
      const WallConfig& w = cfg.walls[i];
      max_pen = std::max({max_pen, testsupport::wall_depth(w, k.tcp), testsupport::wall_depth(w, k.flange)});
      const Vec3 n = w.normal.normalized();
      const double c = (tcp_v - w.point).dot(n);
      clearance = std::min(clearance, c);
      if (c <= 0.001) {
        // A wall the TCP touches (or nearly): its force pushes along +n only.
        ++near;
        n_near = n;
        if (fw.dot(n) < -1e-9) {
          if (pulls < 3) ADD_FAILURE() << "t = " << r.t << ": wall " << w.name << " pulls, fw . n = " << fw.dot(n);
          ++pulls;
        }
      }
    }
    if (near == 1 && (fw - fw.dot(n_near) * n_near).norm() > 1e-6) {
      if (pulls < 3) ADD_FAILURE() << "t = " << r.t << ": one wall touched, force not along its normal";
      ++pulls;
    }
    if (clearance > 0.001 && fw.norm() > 1e-9) ++far_force;
    EXPECT_LE(fw.norm(), max_force_sum + 1e-9);
    for (int j = 0; j < 3; ++j) {
      const LeanWindow& L = lean[j];
      if (r.t < L.t0 || r.t > L.t1) continue;
      const WallConfig& w = cfg.walls[size_t(L.wall)];
      const Vec3 n = w.normal.normalized();
      const double f_normal = -operator_wrench_at(rig.scenario(), r.t).head<3>().dot(n);  // into the wall, N
      const double expect = f_normal / w.stiffness;                                        // F / K, m
      const double mu = testsupport::wall_depth(w, k.tcp);
      ++lean_cycles[j];
      if (std::fabs(mu - expect) > 0.1 * expect) {
        if (lean_bad < 5)
          ADD_FAILURE() << "t = " << r.t << " wall " << w.name << ": penetration " << mu * 1e3 << " mm, F/K "
                        << expect * 1e3 << " mm";
        ++lean_bad;
      }
    }
  }
  EXPECT_LE(max_pen, cfg.safety.max_penetration) << "hard containment of TCP and flange";
  EXPECT_GT(max_pen, 0.004) << "the walls were touched";
  EXPECT_EQ(pulls, 0) << "a wall force pointing out of the allowed region";
  EXPECT_EQ(far_force, 0) << "wall force with the TCP more than 1 mm clear of every wall";
  EXPECT_EQ(lean_bad, 0);
  for (int j = 0; j < 3; ++j) EXPECT_GT(lean_cycles[j], 100) << "window " << j;
  EXPECT_EQ(tcp_mismatch, 0) << "logged tcp_* vs FK of q1..q6";
  int bad = 0;
  check_speeds(rig, cfg.safety.max_tcp_speed * (1 + 1e-9), &bad);
  EXPECT_EQ(bad, 0);
  expect_no_fault(rig);
}

// ------------------------------------------------------------ (c) speed limit

void run_speed_limit(const Config& cfg, const char* what) {
  SCOPED_TRACE(what);
  static SimRig rig_a, rig_b;
  SimRig& rig = cfg.virtual_tool.speed_limit.enabled ? rig_a : rig_b;
  std::string err;
  ASSERT_TRUE(rig.init(cfg, scenario("c_speed_limit"), 1, nullptr, &err)) << err;
  rig.run();
  int bad = 0;
  const double vmax = check_speeds(rig, 0.25, &bad);
  EXPECT_EQ(bad, 0);
  EXPECT_GT(vmax, 0.24) << "the pushes drive the tool to the limit";
  expect_no_fault(rig);
  int guiding = 0;
  for (const CycleRecord& r : rig.records()) guiding += r.state == BoxState::guiding;
  EXPECT_GT(guiding, 7000);
}

TEST(ScenarioC, SpeedOfPFlangeTcpAtMostQuarterMetrePerSecond) {
  const Config cfg = cell_config();
  ASSERT_TRUE(cfg.virtual_tool.speed_limit.enabled);
  ASSERT_DOUBLE_EQ(cfg.safety.max_tcp_speed, 0.25);
  run_speed_limit(cfg, "with eq 9");
}

TEST(ScenarioC, GovernorHoldsTheLimitWithoutTheEq9Term) {
  const std::string text = testsupport::drop_yaml_block(testsupport::read_text(kCell), "  speed_limit:");
  Config cfg;
  std::string err;
  ASSERT_TRUE(testsupport::load_config_text(text, "config/cell_without_speed_limit.yaml", cfg, &err)) << err;
  ASSERT_FALSE(cfg.virtual_tool.speed_limit.enabled);
  run_speed_limit(cfg, "without eq 9");
}

// ------------------------------------------------------------ (d) teach, then play

TEST(ScenarioD, TeachThreePointsWriteTheFileAndPlayThemBack) {
  const Config cfg = cell_config();
  const kin::KinParams kp;
  const testsupport::ToolFramesT tf = testsupport::tool_frames(cfg);
  std::string err;
  // Teaching in-process.
  static SimRig teach;
  ASSERT_TRUE(teach.init(cfg, scenario("d_teach"), 1, nullptr, &err)) << err;
  teach.run();
  const std::vector<RecordedPoint> pts = teach.taught_points();
  ASSERT_EQ(pts.size(), 3u) << "points taught";
  EXPECT_EQ(teach.records().back().points, 3);
  for (const RecordedPoint& p : pts) {
    const RefKinematics k = testsupport::ref_kinematics(kp, tf, p.q, Joints::Zero());
    EXPECT_LT((k.tcp - p.tcp).norm(), 1e-9) << "a taught point's TCP is the FK of its joints";
  }
  expect_no_fault(teach);

  // The same session through build/wtp writes the program file.
  const std::string dir = testsupport::make_temp_dir("teach");
  ASSERT_FALSE(dir.empty());
  const std::string prog_path = dir + "/program.yaml";
  std::string out;
  const int rc = testsupport::run_process({testsupport::wtp_binary(), "sim", "--config", kCell, "--scenario",
                                           "config/scenarios/d_teach.yaml", "--program-out", prog_path, "--seed", "1"},
                                          &out);
  ASSERT_EQ(rc, 0) << out;
  Program prog;
  Diagnostics d;
  ASSERT_TRUE(load_program(prog_path, prog, d)) << d.str();
  ASSERT_EQ(prog.points.size(), 3u);
  EXPECT_EQ(prog.robot, "comau_smart_six");
  for (size_t i = 0; i < 3; ++i) {
    // Same seed, same virtual clock: the file holds exactly the points taught in-process.
    EXPECT_EQ(prog.points[i].joints, pts[i].q) << "point " << i;
    EXPECT_LT((prog.points[i].tcp - pts[i].tcp).norm(), 1e-12) << "point " << i;
    EXPECT_NEAR(prog.points[i].t_s, pts[i].t_s, 1e-9);
  }

  // Playback of the file in-process.
  static SimRig play;
  ASSERT_TRUE(play.init(cfg, scenario("d_play"), 1, &prog, &err)) << err;
  play.run();
  const auto& rec = play.records();
  size_t next = 0;   // index of the point to pass next
  double best[3] = {1e9, 1e9, 1e9};
  int playback = 0, dq_bad = 0, not_playing_moving = 0;
  double t_pass[3] = {-1, -1, -1};
  for (size_t c = 0; c < rec.size(); ++c) {
    const CycleRecord& r = rec[c];
    const Joints q = testsupport::rec_q(r), dq = testsupport::rec_dq(r);
    if (r.state == BoxState::playback) ++playback;
    for (int i = 0; i < 6; ++i)
      if (std::fabs(dq[i]) > kp.dq_max_radps[i]) ++dq_bad;
    if (r.state != BoxState::playback && r.state != BoxState::stopping && r.state != BoxState::guiding &&
        dq.norm() > 0) {
      if (not_playing_moving++ < 3)
        ADD_FAILURE() << "t = " << r.t << ": joint velocity reference " << dq.transpose() << " in state "
                      << to_string(r.state);
    }
    const RefKinematics k = testsupport::ref_kinematics(kp, tf, q, dq);
    for (size_t i = 0; i < 3; ++i) best[i] = std::min(best[i], (k.tcp - prog.points[i].tcp).norm());
    if (next < 3 && (k.tcp - prog.points[next].tcp).norm() <= cfg.program.playback_tolerance_m) {
      t_pass[next] = r.t;
      ++next;
    }
  }
  EXPECT_EQ(next, 3u) << "points passed in order within " << cfg.program.playback_tolerance_m * 1e3
                      << " mm; closest approach (mm) " << best[0] * 1e3 << ", " << best[1] * 1e3 << ", "
                      << best[2] * 1e3;
  EXPECT_LE(cfg.program.playback_tolerance_m, 0.001);
  EXPECT_GT(playback, 100) << "cycles in playback";
  EXPECT_LT(t_pass[0], t_pass[1]);
  EXPECT_LT(t_pass[1], t_pass[2]);
  EXPECT_EQ(dq_bad, 0) << "joint speeds within the limits";
  EXPECT_EQ(not_playing_moving, 0) << "motion outside guiding / playback / stopping";
  int bad = 0;
  check_speeds(play, cfg.safety.max_tcp_speed * (1 + 1e-9), &bad);
  EXPECT_EQ(bad, 0);
  expect_no_fault(play);
  EXPECT_EQ(rec.back().state, BoxState::ready) << "at rest on the last point, then ready";
  testsupport::remove_tree(dir);
}

// The rows of a run log (config/log.md: comma-separated, a header row, no quoting).
std::vector<std::vector<std::string>> csv_rows(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  const std::string text = testsupport::read_text(path);
  size_t b = 0;
  while (b < text.size()) {
    size_t e = text.find('\n', b);
    if (e == std::string::npos) e = text.size();
    std::vector<std::string> cells;
    size_t c = b;
    while (c <= e) {
      size_t n = text.find(',', c);
      if (n == std::string::npos || n > e) n = e;
      cells.push_back(text.substr(c, n - c));
      c = n + 1;
    }
    rows.push_back(cells);
    b = e + 1;
  }
  return rows;
}

// (i) scan to program, the touch-up: on the program i_scan recorded, i_touch steps to point 3,
// guides the TCP away and presses touch_up. The file written (--program-out) differs from the
// one played (--program-in) in point 3 only: its joints are the references the log shows at the
// press, its time and fields stay; the step after it stops on the new pose.
TEST(ScenarioI, TouchUpChangesThatPointOnlyAndTheRobotStepsToItsNewPose) {
  const std::string dir = testsupport::make_temp_dir("touch");
  ASSERT_FALSE(dir.empty());
  const std::string in = dir + "/program.yaml", outp = dir + "/touched.yaml", log = dir + "/i_touch.csv";
  std::string out;
  ASSERT_EQ(testsupport::run_process({testsupport::wtp_binary(), "sim", "--config", kCell, "--scenario",
                                      "config/scenarios/i_scan.yaml", "--program-out", in, "--seed", "1"},
                                     &out),
            0)
      << out;
  ASSERT_EQ(testsupport::run_process({testsupport::wtp_binary(), "sim", "--config", kCell, "--scenario",
                                      "config/scenarios/i_touch.yaml", "--program-in", in, "--program-out", outp,
                                      "--log", log, "--seed", "1"},
                                     &out),
            0)
      << out;
  Program a, b;
  Diagnostics d;
  ASSERT_TRUE(load_program(in, a, d)) << d.str();
  ASSERT_TRUE(load_program(outp, b, d)) << d.str();
  ASSERT_EQ(a.points.size(), b.points.size());
  ASSERT_GT(a.points.size(), 4u);
  EXPECT_EQ(a.path.size(), b.path.size());
  for (size_t i = 0; i < a.points.size(); ++i) {
    const ProgramPoint &x = a.points[i], &y = b.points[i];
    EXPECT_EQ(x.t_s, y.t_s) << i;
    EXPECT_EQ(x.move, y.move) << i;
    EXPECT_EQ(x.speed_mps, y.speed_mps) << i;
    EXPECT_EQ(x.blend_m, y.blend_m) << i;
    EXPECT_EQ(x.dwell_s, y.dwell_s) << i;
    if (i != 3) {
      EXPECT_EQ(x.joints, y.joints) << "point " << i << " is not the one touched up";
      EXPECT_EQ(x.tcp, y.tcp) << i;
    }
  }
  const double moved_m = (b.points[3].tcp - a.points[3].tcp).norm();
  EXPECT_GT(moved_m, 0.005) << "guided away before the touch-up";
  // The log: the references at the press (9.5 s; the robot has come to rest) are the new joints,
  // and the last stay in playback (the step forward after a step back) ends on them.
  const std::vector<std::vector<std::string>> rows = csv_rows(log);
  ASSERT_GT(rows.size(), 100u);
  const std::vector<std::string>& head = rows[0];
  auto col = [&](const std::string& n) {
    for (size_t k = 0; k < head.size(); ++k)
      if (head[k] == n) return k;
    ADD_FAILURE() << "no column " << n;
    return size_t(0);
  };
  const size_t ct = col("t"), cs = col("state"), cq = col("q1");
  double at_press = 1e9, at_rest = 1e9;
  std::string last_state;
  for (size_t r = 1; r < rows.size(); ++r) {
    const double t = std::stod(rows[r][ct]);
    double dq = 0;
    for (int k = 0; k < 6; ++k) dq = std::max(dq, std::abs(std::stod(rows[r][cq + size_t(k)]) - b.points[3].joints[k]));
    if (t >= 9.49 && t <= 9.56) at_press = std::min(at_press, dq);
    if (last_state == "playback" && rows[r][cs] != "playback") at_rest = dq;  // the row after each stay
    last_state = rows[r][cs];
  }
  EXPECT_LT(at_press, 1e-6) << "the new joints are the references sent at the press";
  EXPECT_LT(at_rest, 1e-6) << "the step after the touch-up stops on the new pose";
  std::printf("i_touch: point 3 of %zu moved %.1f mm; references at the press %.1e rad, step end %.1e rad from it\n",
              b.points.size(), 1e3 * moved_m, at_press, at_rest);
  testsupport::remove_tree(dir);
}

// (i) scan to program: a half circle walked with a continuous recording on
// becomes at most one point per 20 mm of path, and the box's playback of the
// file passes within program.path_tolerance + 0.5 mm of every recorded sample.
TEST(ScenarioI, RecordedCurveBecomesFewPointsWhosePlaybackFollowsEverySample) {
  const Config cfg = cell_config();
  const kin::KinParams kp;
  const testsupport::ToolFramesT tf = testsupport::tool_frames(cfg);
  const std::string dir = testsupport::make_temp_dir("scan");
  ASSERT_FALSE(dir.empty());
  const std::string prog_path = dir + "/program.yaml";
  std::string out;
  const int rc = testsupport::run_process({testsupport::wtp_binary(), "sim", "--config", kCell, "--scenario",
                                           "config/scenarios/i_scan.yaml", "--program-out", prog_path, "--seed", "1"},
                                          &out);
  ASSERT_EQ(rc, 0) << out;
  Program prog;
  Diagnostics d;
  ASSERT_TRUE(load_program(prog_path, prog, d)) << d.str();
  ASSERT_GT(prog.path.size(), 100u) << "the raw path stays in the file";
  double len = 0;
  for (size_t i = 1; i < prog.path.size(); ++i) len += (prog.path[i].tcp - prog.path[i - 1].tcp).norm();
  EXPECT_GT(len, 0.35);
  ASSERT_GE(prog.points.size(), 3u);
  EXPECT_LE(double(prog.points.size()), len / 0.020) << prog.points.size() << " points for " << len << " m";
  for (size_t i = 1; i < prog.points.size(); ++i) {
    ASSERT_TRUE(prog.points[i].move.has_value() && prog.points[i].speed_mps.has_value());
    EXPECT_EQ(*prog.points[i].move, MoveKind::linear);
    EXPECT_LE(*prog.points[i].speed_mps, cfg.program.playback_speed * cfg.safety.max_tcp_speed + 1e-12);
  }
  static SimRig play;
  std::string err;
  ASSERT_TRUE(play.init(cfg, scenario("i_play"), 1, &prog, &err)) << err;
  play.run();
  std::vector<Vec3> played;
  for (const CycleRecord& r : play.records())
    if (r.state == BoxState::playback)
      played.push_back(testsupport::ref_kinematics(kp, tf, testsupport::rec_q(r), testsupport::rec_dq(r)).tcp);
  ASSERT_GT(played.size(), 500u);
  double worst = 0;
  for (const ProgramPoint& smp : prog.path) {
    double dmin = 1e9;
    for (size_t i = 0; i + 1 < played.size(); ++i) {
      const Vec3 a = played[i], ab = played[i + 1] - a;
      const double l2 = ab.squaredNorm();
      const double u = l2 > 0 ? std::clamp((smp.tcp - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
      dmin = std::min(dmin, (smp.tcp - a - u * ab).norm());
    }
    worst = std::max(worst, dmin);
  }
  EXPECT_LE(worst, cfg.program.path_tolerance + 0.0005) << "worst sample " << worst * 1e3 << " mm";
  std::printf("i_scan: %.3f m, %zu samples -> %zu points; playback within %.3f mm of every sample\n", len,
              prog.path.size(), prog.points.size(), worst * 1e3);
  int bad = 0;
  check_speeds(play, cfg.safety.max_tcp_speed * (1 + 1e-9), &bad);
  EXPECT_EQ(bad, 0);
  expect_no_fault(play);

  // The same offline: wtp reduce appends the points of the whole path again; bad input is one line, exit 2.
  const std::string q = dir + "/q.yaml";
  auto reduce = [&](std::vector<std::string> extra, std::string* o) {
    std::vector<std::string> a{testsupport::wtp_binary(), "reduce", "--config", kCell};
    a.insert(a.end(), extra.begin(), extra.end());
    return testsupport::run_process(a, o);
  };
  ASSERT_EQ(reduce({"--program", prog_path, "--out", q}, &out), 0) << out;
  Program qp;
  ASSERT_TRUE(load_program(q, qp, d)) << d.str();
  ASSERT_EQ(qp.points.size(), 2 * prog.points.size()) << "the same recording, the same points, appended";
  for (size_t i = 0; i < prog.points.size(); ++i) EXPECT_EQ(qp.points[prog.points.size() + i].joints, prog.points[i].joints);
  Program no_path = prog;
  no_path.path.clear();
  const std::string np = dir + "/no_path.yaml";
  ASSERT_TRUE(write_file_atomic(np, serialize_program(no_path), &err)) << err;
  struct Bad {
    std::vector<std::string> args;
    std::string says;
  };
  const std::vector<Bad> bad_runs{
      {{"--program", prog_path, "--out", q}, "--out: file exists"},
      {{"--program", prog_path, "--out", dir + "/r.yaml", "--tolerance", "0"}, "--tolerance:"},
      {{"--program", prog_path, "--out", dir + "/r.yaml", "--tolerance", "-0.001"}, "--tolerance:"},
      {{"--program", prog_path, "--out", dir + "/r.yaml", "--tolerance", "2mm"}, "--tolerance:"},
      {{"--program", np, "--out", dir + "/r.yaml"}, "no_path.yaml:1:1: path: "},
  };
  for (const Bad& b : bad_runs) {
    EXPECT_EQ(reduce(b.args, &out), 2) << out;
    EXPECT_NE(out.find(b.says), std::string::npos) << out;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  }
  struct stat st {};
  EXPECT_NE(::stat((dir + "/r.yaml").c_str(), &st), 0) << "nothing written on bad input";
  testsupport::remove_tree(dir);
}

// ------------------------------------------------------------ command line

TEST(WtpCommandLine, SameScenarioAndSeedGiveByteIdenticalLogs) {
  const std::string dir = testsupport::make_temp_dir("determinism");
  ASSERT_FALSE(dir.empty());
  auto run = [&](const std::string& log, const char* seed) {
    std::string out;
    const int rc = testsupport::run_process({testsupport::wtp_binary(), "sim", "--config", kCell, "--scenario",
                                             "config/scenarios/b_walls.yaml", "--log", log, "--seed", seed, "--quiet"},
                                            &out);
    EXPECT_EQ(rc, 0) << out;
  };
  run(dir + "/one.csv", "7");
  run(dir + "/two.csv", "7");
  run(dir + "/other.csv", "8");
  const std::string a = testsupport::read_text(dir + "/one.csv"), b = testsupport::read_text(dir + "/two.csv");
  const std::string c = testsupport::read_text(dir + "/other.csv");
  ASSERT_GT(a.size(), 1000u);
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), long(1 + 22.0 / 0.002)) << "header + one row per cycle";
  EXPECT_TRUE(a == b) << "two runs with seed 7 differ";
  EXPECT_FALSE(a == c) << "the seed drives the sensor noise: seed 8 must give another log";
  testsupport::remove_tree(dir);
}

TEST(WtpCommandLine, ProgramOutRefusesAnExistingFileWithoutForce) {
  const std::string dir = testsupport::make_temp_dir("progout");
  ASSERT_FALSE(dir.empty());
  const std::string p = dir + "/program.yaml";
  {
    FILE* f = std::fopen(p.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("precious\n", f);
    std::fclose(f);
  }
  const std::vector<std::string> base = {testsupport::wtp_binary(), "sim",         "--config", kCell, "--scenario",
                                         "config/scenarios/example.yaml", "--program-out", p, "--quiet"};
  std::string out;
  EXPECT_EQ(testsupport::run_process(base, &out), 2) << out;
  EXPECT_NE(out.find(p), std::string::npos) << out;
  EXPECT_EQ(testsupport::read_text(p), "precious\n") << "the existing file was touched";
  std::vector<std::string> forced = base;
  forced.push_back("--force");
  EXPECT_EQ(testsupport::run_process(forced, &out), 0) << out;
  Program prog;
  Diagnostics d;
  EXPECT_TRUE(load_program(p, prog, d)) << d.str();
  EXPECT_EQ(prog.points.size(), 2u) << "example.yaml records two points";
  testsupport::remove_tree(dir);
}

TEST(WtpCommandLine, InvalidScenarioExitsTwoWithFileLineColumn) {
  const std::string dir = testsupport::make_temp_dir("badscenario");
  ASSERT_FALSE(dir.empty());
  struct Case {
    const char* file;
    const char* where;  // FILE:LINE:COL: key.path of the problem (lines counted in the file)
  } cases[] = {
      {"tests/data/scenarios/bad_unknown_key.yaml", "tests/data/scenarios/bad_unknown_key.yaml:4:1: operater:"},
      {"tests/data/scenarios/bad_times.yaml", "tests/data/scenarios/bad_times.yaml:8:9: operator[2].t:"},
  };
  for (const Case& c : cases) {
    const std::string log = dir + "/never.csv", prog = dir + "/never.yaml";
    std::string out;
    const int rc = testsupport::run_process({testsupport::wtp_binary(), "sim", "--config", kCell, "--scenario", c.file,
                                             "--log", log, "--program-out", prog},
                                            &out);
    EXPECT_EQ(rc, 2) << c.file << ": " << out;
    EXPECT_EQ(out.rfind(c.where, 0), 0u) << "expected a line starting with '" << c.where << "', got: " << out;
    EXPECT_FALSE(file_exists(log)) << "nothing is half-started: no log";
    EXPECT_FALSE(file_exists(prog)) << "nothing is half-started: no program";
  }
  testsupport::remove_tree(dir);
}

}  // namespace
}  // namespace wtp

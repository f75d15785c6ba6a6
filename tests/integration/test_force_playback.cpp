// Closed-loop tests of force-controlled playback (config/playback.md "Force
// points") on the virtual clock: the box plays a finishing pass on a table of
// the simulated cell (scenario key `surfaces`), and the tests judge it on the
// simulated cell's own contact force and on the arm's actual joints, computed
// here independently of the box (forward kinematics of the reported joints,
// the plane's closed form k x depth).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "wtp/files/files.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/program/program_file.hpp"
#include "../support/sim_rig.hpp"

namespace wtp {
namespace {

using testsupport::SimRig;

const char* kCell = "config/cell.yaml";
constexpr double kForce_n = 15.0;

std::string num(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}
std::string vec3(const Vec3& v) { return "[" + num(v.x()) + ", " + num(v.y()) + ", " + num(v.z()) + "]"; }

Config cell() {
  Config c;
  std::string err;
  EXPECT_TRUE(testsupport::load_config_file(kCell, c, &err)) << err;
  return c;
}

// The pass: the start pose q0; the tool's z axis there presses on a table
// 30 mm beyond its TCP; the pass runs 0.3 m along world y (in the table's plane).
struct Pass {
  Joints q0 = kin::make_joints(0, 0, kin::deg_to_rad(-90), 0, kin::deg_to_rad(90), 0);
  Pose T0{};        // TCP at q0
  Vec3 z = Vec3::Zero();  // tool z at q0 (into the table)
  Vec3 along = Vec3::Zero();  // direction of the pass, in the table's plane
  Vec3 B = Vec3::Zero(), C = Vec3::Zero();  // start and end of the pass on the table (taught)
};

Pass pass_geometry(const Config& cfg) {
  Pass g;
  const kin::KinParams kp;
  g.T0 = kin::fk(kp, g.q0, flange_T_tcp(cfg));
  g.z = g.T0.R.col(2);
  g.along = (Vec3(0, 1, 0) - Vec3(0, 1, 0).dot(g.z) * g.z).normalized();
  g.B = g.T0.p + 0.03 * g.z - 0.15 * g.along;
  g.C = g.B + 0.3 * g.along;
  return g;
}

// A program point with the TCP at p and the orientation of q0's TCP.
ProgramPoint point_at(const Config& cfg, const Pass& g, const Vec3& p, const Joints& near) {
  const kin::KinParams kp;
  const Pose tool = flange_T_tcp(cfg);
  Pose T{p, g.T0.R};
  Joints q;
  EXPECT_EQ(kin::ik_nearest(kp, T * tool.inverse(), near, Joints::Ones(), q), kin::IkResult::ok);
  ProgramPoint pt;
  pt.joints = q;
  const Pose f = kin::fk(kp, q, tool);
  pt.tcp = f.p;
  pt.quat = Quat(f.R).normalized();
  return pt;
}

// A above B (no force), B on the table (force, rest 0.5 s), C 0.3 m along (force, linear at
// 50 mm/s), D above C (no force). `above_m` moves the points that far above the table's plane
// (into the air, against tool z).
Program pass_program(const Config& cfg, const Pass& g, double force_n, double above_m = 0.0, double dwell_s = 0.5) {
  Program prog;
  prog.created = "2026-12-12T10:00:00Z";
  const Vec3 up = -g.z * above_m;
  ProgramPoint a = point_at(cfg, g, g.B + up - 0.01 * g.z, g.q0);
  a.move = MoveKind::linear;
  ProgramPoint b = point_at(cfg, g, g.B + up, a.joints);
  b.move = MoveKind::linear;
  b.speed_mps = 0.01;
  b.force_n = force_n;
  b.dwell_s = dwell_s;
  ProgramPoint c = point_at(cfg, g, g.C + up, b.joints);
  c.move = MoveKind::linear;
  c.speed_mps = 0.05;
  c.force_n = force_n;
  ProgramPoint d = point_at(cfg, g, g.C - 0.02 * g.z, c.joints);
  d.move = MoveKind::linear;
  prog.points = {a, b, c, d};
  for (size_t i = 0; i < prog.points.size(); ++i) prog.points[i].t_s = double(i);
  return prog;
}

// The table: through B, normal against tool z, tilted by `slope` (rise per metre along the pass).
std::string scenario(const Pass& g, double duration_s, double stiffness, double friction, double slope = 0.0,
                     double noise_n = 0.05, const std::string& extra = "") {
  std::string s = "duration: " + num(duration_s) + "\ninitial_joints: [";
  for (int i = 0; i < 6; ++i) s += num(g.q0[i]) + (i < 5 ? ", " : "]\n");
  s += "noise: {force: " + num(noise_n) + ", torque: 0.002}\n";
  s += "enabling:\n  - {t: 0.0, position: released}\n  - {t: 0.05, position: center}\n";
  s += "pendant:\n  - {t: 0.5, button: play}\n";
  const Vec3 n = (-g.z + slope * g.along).normalized();
  s += "surfaces:\n  - {point: " + vec3(g.B) + ", normal: " + vec3(n) + ", stiffness: " + num(stiffness) +
       ", friction: " + num(friction) + "}\n";
  s += extra;
  return s;
}

// One cycle as the tests judge it: the box's log row and the cell's own contact force.
struct Sample {
  double t = 0;
  BoxState state = BoxState::boot;
  Fault fault = Fault::none;
  int segment = -1;
  double f_true_n = 0;    // the simulated table's normal force on the TCP
  double f_box_n = 0;     // the box's f_contact
  Vec3 tcp_actual = Vec3::Zero();  // TCP of the actual joints the controller reports
  Vec3 fh = Vec3::Zero();
  Vec3 tcp_ref = Vec3::Zero();     // TCP of the references sent
};

struct PassRun {
  std::vector<Sample> s;
  double k = 0;
};

PassRun run_pass(const Config& cfg, const Program& prog, const std::string& sc_text, double stiffness) {
  PassRun out;
  out.k = stiffness;
  Scenario sc;
  Diagnostics d;
  EXPECT_TRUE(load_scenario_string(sc_text, "force_test", sc, d)) << d.str();
  SimRig rig;
  std::string err;
  EXPECT_TRUE(rig.init(cfg, sc, 1, &prog, &err)) << err;
  const kin::KinParams kp;
  const Pose tool = flange_T_tcp(cfg);
  rig.run([&](const CycleRecord& r) {
    Sample x;
    x.t = r.t;
    x.state = r.state;
    x.fault = r.fault;
    x.segment = r.segment;
    x.f_true_n = rig.cell().contact_normal_n();
    x.f_box_n = r.f_contact;
    Joints qa;
    for (int i = 0; i < 6; ++i) qa[i] = r.qact[i];
    x.tcp_actual = kin::fk(kp, qa, tool).p;
    x.tcp_ref = kin::fk(kp, testsupport::rec_q(r), tool).p;
    x.fh = Vec3(r.fh[0], r.fh[1], r.fh[2]);
    out.s.push_back(x);
  });
  return out;
}

// Figures of a pass: the first touch, settling to +-1 N, the ripple on the pass, the peak.
struct Figures {
  double t_touch = -1, t_settled = -1, peak_n = 0, ripple_rms_n = 0, mean_n = 0, max_line_dev_m = 0;
  double t_pass0 = -1, t_pass1 = -1;
};

Figures figures_of(const PassRun& r, const Pass& g) {
  Figures f;
  for (const Sample& x : r.s) {
    if (f.t_touch < 0 && x.f_true_n > 0.0) f.t_touch = x.t;
    if (x.segment == 2 && f.t_pass0 < 0) f.t_pass0 = x.t;
    if (x.segment == 2) f.t_pass1 = x.t;
    f.peak_n = std::max(f.peak_n, x.f_true_n);
  }
  // Settled: from then on within +-1 N until the pass ends.
  double last_out = f.t_touch;
  for (const Sample& x : r.s)
    if (x.t >= f.t_touch && x.t <= f.t_pass1 && std::fabs(x.f_true_n - kForce_n) > 1.0) last_out = x.t;
  f.t_settled = last_out;
  // Ripple and line deviation over the pass (once settled, and after 0.3 s of the motion, until 0.3 s before its end).
  double s1 = 0, s2 = 0;
  int n = 0;
  for (const Sample& x : r.s) {
    if (!(x.t > std::max(f.t_pass0 + 0.3, f.t_settled) && x.t < f.t_pass1 - 0.3)) continue;
    s1 += x.f_true_n;
    s2 += x.f_true_n * x.f_true_n;
    ++n;
    // Distance from the taught line B-C within the table's plane (the z offset is the force's).
    Vec3 e = x.tcp_actual - g.B;
    e -= e.dot(g.along) * g.along;
    e -= e.dot(g.z) * g.z;
    f.max_line_dev_m = std::max(f.max_line_dev_m, e.norm());
  }
  if (n > 0) {
    f.mean_n = s1 / n;
    f.ripple_rms_n = std::sqrt(std::max(0.0, s2 / n - f.mean_n * f.mean_n));
  }
  return f;
}

TEST(ForcePlayback, FinishingPassOnTwentyKilonewtonsPerMetre) {
  const Config cfg = cell();
  const Pass g = pass_geometry(cfg);
  const Program prog = pass_program(cfg, g, kForce_n);
  const PassRun r = run_pass(cfg, prog, scenario(g, 12.0, 20000.0, 0.3), 20000.0);
  const Figures f = figures_of(r, g);
  std::printf("[ force ] 20 kN/m: touch %.3f s, settled +-1 N after %.3f s, peak %.2f N, mean %.2f N, ripple %.3f N "
              "RMS, line deviation %.3f mm\n",
              f.t_touch, f.t_settled - f.t_touch, f.peak_n, f.mean_n, f.ripple_rms_n, 1e3 * f.max_line_dev_m);
  ASSERT_GT(f.t_touch, 0.0);
  ASSERT_GT(f.t_pass1, f.t_pass0 + 5.0) << "the pass (0.3 m at 50 mm/s) was played";
  EXPECT_LE(f.t_settled - f.t_touch, 0.3);
  EXPECT_LE(f.peak_n, 1.2 * kForce_n);
  EXPECT_NEAR(f.mean_n, kForce_n, 0.5);
  EXPECT_LT(f.ripple_rms_n, 0.5);
  EXPECT_LE(f.max_line_dev_m, 0.0005);
  for (const Sample& x : r.s) {
    EXPECT_NE(x.state, BoxState::fault) << x.t;
    if (x.state == BoxState::fault) break;
  }
  // Leaving: the force ramps down without a spike, the references return to the path and
  // end exactly on the last point (D, off the table), at rest.
  double after_peak = 0;
  for (const Sample& x : r.s)
    if (x.t > f.t_pass1) after_peak = std::max(after_peak, x.f_true_n);
  EXPECT_LE(after_peak, kForce_n + 0.5);
  EXPECT_EQ(r.s.back().f_true_n, 0.0);
  EXPECT_LT((r.s.back().tcp_ref - kin::fk(kin::KinParams{}, prog.points[3].joints, flange_T_tcp(cfg)).p).norm(), 1e-9);
}

// The stiffness sweep of `make run` (j): stable from 2 to 200 kN/m, ripple below
// 0.5 N RMS, no oscillation (no peak above 1.2 F, no sign change of the error
// growing on the pass), the force mean on F.
TEST(ForcePlayback, StableFromTwoToTwoHundredKilonewtonsPerMetre) {
  const Config cfg = cell();
  const Pass g = pass_geometry(cfg);
  const Program prog = pass_program(cfg, g, kForce_n);
  for (double k : {2000.0, 5000.0, 20000.0, 50000.0, 200000.0}) {
    SCOPED_TRACE(k);
    const PassRun r = run_pass(cfg, prog, scenario(g, 12.0, k, 0.3), k);
    const Figures f = figures_of(r, g);
    std::printf("[ force ] %6.0f N/m: settled +-1 N after %.3f s, peak %.2f N, mean %.2f N, ripple %.3f N RMS, "
                "line deviation %.3f mm\n",
                k, f.t_settled - f.t_touch, f.peak_n, f.mean_n, f.ripple_rms_n, 1e3 * f.max_line_dev_m);
    ASSERT_GT(f.t_touch, 0.0);
    ASSERT_GT(f.t_pass1, f.t_pass0 + 5.0);
    EXPECT_LE(f.peak_n, 1.2 * kForce_n);
    EXPECT_LT(f.ripple_rms_n, 0.5);
    EXPECT_NEAR(f.mean_n, kForce_n, 0.5);
    EXPECT_LE(f.max_line_dev_m, 0.0005);
    for (const Sample& x : r.s) ASSERT_NE(x.state, BoxState::fault) << x.t;
  }
}

// Contact lost, two ways: a point taught 30 mm above the table, resting there 15 s (the
// search ends at program.force_search, 20 mm) and a table that falls away under the pass. Either
// raises contact_lost, and no reference takes the TCP further than force_search
// beyond the taught pose along tool z.
TEST(ForcePlayback, NoContactWithinForceSearchRaisesContactLost) {
  const Config cfg = cell();
  ASSERT_EQ(cfg.program.force_search, 0.02);
  const Pass g = pass_geometry(cfg);
  struct Case {
    const char* name;
    double above_m, slope, dwell_s;
  };
  for (const Case& c : {Case{"point above the table", 0.03, 0.0, 15.0}, Case{"a table that falls away", 0.0, 0.12, 0.5}}) {
    SCOPED_TRACE(c.name);
    const Program prog = pass_program(cfg, g, kForce_n, c.above_m, c.dwell_s);
    const PassRun r = run_pass(cfg, prog, scenario(g, 20.0, 20000.0, 0.3, c.slope), 20000.0);
    double t_fault = -1, beyond_max = 0, beyond_at_fault = 0;
    for (const Sample& x : r.s) {
      // How far the references put the TCP beyond the taught line B-C along tool z.
      const double beyond = (x.tcp_ref - (g.B - c.above_m * g.z)).dot(g.z);
      if (x.state == BoxState::playback) beyond_max = std::max(beyond_max, beyond);
      if (x.fault == Fault::contact_lost && t_fault < 0) {
        t_fault = x.t;
        beyond_at_fault = beyond;
      }
    }
    std::printf("[ force ] %s: contact_lost at %.3f s, %.2f mm beyond the taught pose (force_search %.0f mm)\n",
                c.name, t_fault, 1e3 * beyond_at_fault, 1e3 * cfg.program.force_search);
    ASSERT_GT(t_fault, 0.0) << "contact_lost raised";
    EXPECT_LE(beyond_max, cfg.program.force_search + 1e-6);
    EXPECT_NEAR(beyond_at_fault, cfg.program.force_search, 0.001);
    EXPECT_EQ(r.s.back().state, BoxState::fault);
  }
}

// The contact stop still acts on a force move: a push of 40 N sideways (in the table's plane) on
// top of the 15 N pressing takes the wrench at P above program.contact_force (40 N).
// Without the push, no cycle of the pass comes near the stop.
TEST(ForcePlayback, ContactStopStillActsAboveContactForce) {
  const Config cfg = cell();
  const Pass g = pass_geometry(cfg);
  const Program prog = pass_program(cfg, g, kForce_n);
  const PassRun calm = run_pass(cfg, prog, scenario(g, 12.0, 20000.0, 0.3), 20000.0);
  double fmax = 0;
  for (const Sample& x : calm.s) {
    fmax = std::max(fmax, x.fh.norm());
    ASSERT_NE(x.fault, Fault::contact) << x.t;
  }
  EXPECT_LT(fmax, cfg.program.contact_force);
  const std::string push = "operator:\n  - {t: 0.0, force: [0, 0, 0]}\n  - {t: 6.0, force: [0, 0, 0]}\n"
                           "  - {t: 6.2, force: " + vec3(40.0 * g.z.cross(g.along)) + "}\n";
  const PassRun pushed = run_pass(cfg, prog, scenario(g, 12.0, 20000.0, 0.3, 0.0, 0.05, push), 20000.0);
  double t_stop = -1;
  for (const Sample& x : pushed.s) {
    if (x.fault == Fault::contact) {
      t_stop = x.t;
      break;
    }
  }
  std::printf("[ force ] calm pass: largest |f| at P %.2f N; pushed: contact stop at %.3f s\n", fmax, t_stop);
  EXPECT_GT(t_stop, 6.0);
  EXPECT_LT(t_stop, 6.3);
}

// The static press, closed form: resting on B, the box's f_contact is the table's
// stiffness x the depth of the TCP the controller reports (computed here from its
// joints and the plane), through the sensor physics, the noise and the bias.
TEST(ForcePlayback, StaticPressMeasuresStiffnessTimesDepth) {
  const Config cfg = cell();
  const Pass g = pass_geometry(cfg);
  const Program prog = pass_program(cfg, g, kForce_n);
  for (double k : {5000.0, 50000.0}) {
    SCOPED_TRACE(k);
    const PassRun r = run_pass(cfg, prog, scenario(g, 4.5, k, 0.3), k);
    // The last 0.2 s of the dwell on B (segment 1, before the pass starts).
    double t_end = -1;
    for (const Sample& x : r.s)
      if (x.segment == 1) t_end = x.t;
    ASSERT_GT(t_end, 1.0);
    double box = 0, closed = 0;
    int n = 0;
    for (const Sample& x : r.s) {
      if (x.segment != 1 || x.t < t_end - 0.2) continue;
      box += x.f_box_n;
      closed += k * std::max(0.0, (g.B - x.tcp_actual).dot(-g.z));
      ++n;
    }
    ASSERT_GT(n, 50);
    box /= n;
    closed /= n;
    std::printf("[ force ] static press on %.0f N/m: f_contact %.3f N, stiffness x depth %.3f N\n", k, box, closed);
    EXPECT_NEAR(box, closed, 0.05);
  }
}

// The experiment (j) as shipped: config/scenarios/j_finishing.yaml with its program
// file, loaded as `wtp sim --program-in` loads them (the tool's FK check, the force at
// most half the contact stop), presses 15 N along the pass without a fault.
TEST(ForcePlayback, ShippedFinishingPassExperimentPlays) {
  const Config cfg = cell();
  Scenario sc;
  std::string err;
  ASSERT_TRUE(testsupport::load_scenario_file("config/scenarios/j_finishing.yaml", sc, &err)) << err;
  ASSERT_EQ(sc.surfaces.size(), 1u);
  Program prog;
  Diagnostics d;
  const Pose tool = flange_T_tcp(cfg);
  ASSERT_TRUE(load_program("config/scenarios/j_program.yaml", prog, d, &tool)) << d.str();
  ASSERT_TRUE(check_program_forces(prog, cfg.program.contact_force, d)) << d.str();
  SimRig rig;
  ASSERT_TRUE(rig.init(cfg, sc, 1, &prog, &err)) << err;
  double sum = 0;
  int n = 0;
  bool fault = false;
  rig.run([&](const CycleRecord& r) {
    fault = fault || r.state == BoxState::fault;
    if (r.segment == 2 && r.t > 4.5 && r.t < 9.0) {
      sum += r.f_contact;
      ++n;
    }
  });
  EXPECT_FALSE(fault);
  ASSERT_GT(n, 1000);
  EXPECT_NEAR(sum / n, 15.0, 0.2);
}

}  // namespace
}  // namespace wtp

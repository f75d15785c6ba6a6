#include <gtest/gtest.h>
#include <limits>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "../support/rest_to_rest.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/program/recorder.hpp"
#include "wtp/program/program_file.hpp"
#include "wtp/program/motion.hpp"
#include "wtp/program/trajectory.hpp"

// Heap use is counted around the real-time calls (begin, step, override, stop). Under
// AddressSanitizer the sanitizer owns malloc: the count is then not taken.
#if defined(__SANITIZE_ADDRESS__)
#define WTP_TRAJ_COUNT_MALLOC 0
#else
#define WTP_TRAJ_COUNT_MALLOC 1
#endif

#if WTP_TRAJ_COUNT_MALLOC
namespace {
volatile bool g_counting = false;
volatile long g_allocs = 0;
}  // namespace
// glibc: replacing malloc needs malloc, free, calloc and realloc; the originals stay reachable.
extern "C" void* __libc_malloc(std::size_t);
extern "C" void __libc_free(void*);
extern "C" void* __libc_calloc(std::size_t, std::size_t);
extern "C" void* __libc_realloc(void*, std::size_t);
extern "C" void* malloc(std::size_t n) {
  if (g_counting) g_allocs = g_allocs + 1;
  return __libc_malloc(n);
}
extern "C" void free(void* p) { __libc_free(p); }
extern "C" void* calloc(std::size_t n, std::size_t m) {
  if (g_counting) g_allocs = g_allocs + 1;
  return __libc_calloc(n, m);
}
extern "C" void* realloc(void* p, std::size_t n) {
  if (g_counting) g_allocs = g_allocs + 1;
  return __libc_realloc(p, n);
}
#endif

using namespace wtp;

namespace {

constexpr double kDt = 0.002;

// The monitored points of the box: flange and TCP (the box's own callback does the same with its
// configured tool); speeds from the geometric Jacobian of the kinematics module.
struct SpeedCtx {
  kin::KinParams kp;
  Pose tcp;
};
double monitored_speed(const void* c, const Joints& q, const Joints& dq) {
  const SpeedCtx& x = *static_cast<const SpeedCtx*>(c);
  Mat6 J;
  const Pose f = kin::jacobian_flange(x.kp, q, J);
  const Vec6 tw = J * dq;
  const Vec3 v = tw.head<3>(), w = tw.tail<3>();
  return std::max(v.norm(), (v + w.cross(f.R * x.tcp.p)).norm());
}

Pose tool_025() {
  Pose t;
  t.p << 0.0, 0.0, 0.25;  // config/cell.yaml: grasp 0.10 + tcp 0.15 on the sensor at the flange
  return t;
}

Joints home() { return kin::make_joints(0, 0, -kPi / 2, 0, kPi / 2, 0); }

TrajParams params(double fraction, const Pose& tool, const SpeedCtx* ctx) {
  TrajParams p;
  p.fraction = fraction;
  p.max_point_speed_mps = 0.25;
  p.flange_T_tcp = tool;
  if (ctx) {
    p.point_speed = &monitored_speed;
    p.point_speed_ctx = ctx;
  }
  return p;
}

Vec3 tcp_of(const Joints& q, const Pose& tool) { return kin::fk(kin::KinParams{}, q, tool).p; }

// Joints putting the TCP at home's TCP + dp, rotated by rpy (world) from home's orientation.
Joints joints_at(const Vec3& dp, const Vec3& rpy, const Pose& tool, const Joints& seed) {
  kin::KinParams kp;
  Pose X = kin::fk(kp, home(), tool);
  X.p += dp;
  X.R = rpy_to_R(rpy) * X.R;
  Joints q;
  EXPECT_EQ(kin::ik_nearest(kp, kin::flange_from_frame(X, tool), seed, Joints::Ones(), q), kin::IkResult::ok);
  return q;
}

// Eight points of a typical taught program around home, 0.18-0.29 m apart, with reorientations;
// every second motion linear.
std::vector<MotionPoint> eight_points(double blend_m) {
  const double off[8][6] = {{0, 0, 0, 0, 0, 0},           {0.15, 0.1, 0, 0, 0, 0.2},
                            {0.15, -0.15, 0.05, 0.1, 0, 0}, {-0.05, -0.25, -0.05, 0, 0.15, 0},
                            {-0.2, -0.1, 0.1, 0, 0, -0.2},  {-0.15, 0.15, 0, -0.1, 0, 0},
                            {0.05, 0.25, -0.1, 0, 0, 0.1},  {0.1, 0.05, 0.1, 0, -0.1, 0}};
  std::vector<MotionPoint> pts(8);
  Joints seed = home();
  for (int i = 0; i < 8; ++i) {
    pts[size_t(i)].joints = joints_at(Vec3(off[i][0], off[i][1], off[i][2]), Vec3(off[i][3], off[i][4], off[i][5]),
                                      tool_025(), seed);
    seed = pts[size_t(i)].joints;
    pts[size_t(i)].blend_m = blend_m;
    pts[size_t(i)].move = (i % 2) ? MoveType::linear : MoveType::joint;
  }
  return pts;
}

// Everything a run recorded, and checks made on every cycle against independent expectations.
struct Recording {
  std::vector<Joints> q, dq;
  std::vector<TrajSample> s;
  double time_s = 0.0;
  bool finished = false;
};

// Plays until done (or max_steps); on_step may act on the generator (override, stop ...).
template <typename F>
Recording play_all(Trajectory& tr, int max_steps, F on_step) {
  Recording r;
  for (int k = 0; k < max_steps; ++k) {
    on_step(k, tr);
    const TrajSample s = tr.step(kDt);
    r.q.push_back(s.q);
    r.dq.push_back(s.dq);
    r.s.push_back(s);
    if (s.done) {
      r.finished = true;
      r.time_s = (k + 1) * kDt;
      break;
    }
  }
  return r;
}
Recording play_all(Trajectory& tr, int max_steps) {
  return play_all(tr, max_steps, [](int, Trajectory&) {});
}

// Limits of a run, as fractions of the (fraction-scaled) limits: speed, acceleration (first
// difference of dq), jerk (second difference of dq); q consistent with dq (no jump).
struct Peaks {
  double v = 0, a = 0, j = 0, jump = 0;
};
Peaks peaks(const Recording& r, const TrajParams& p, const Joints& q_start) {
  Peaks pk;
  const Joints V = p.fraction * p.max_speed_radps, A = p.fraction * p.max_accel_radps2,
               J = p.fraction * p.max_jerk_radps3;
  Joints qp = q_start, dqp = Joints::Zero(), ap = Joints::Zero();
  for (size_t k = 0; k < r.q.size(); ++k) {
    const Joints a = (r.dq[k] - dqp) / kDt;
    for (int i = 0; i < 6; ++i) {
      pk.v = std::max(pk.v, std::fabs(r.dq[k][i]) / V[i]);
      pk.a = std::max(pk.a, std::fabs(a[i]) / A[i]);
      if (k > 0) pk.j = std::max(pk.j, std::fabs(a[i] - ap[i]) / kDt / J[i]);
      // Trapezoidal integration of dq must give the step of q (no position jump; the rule's own
      // error is about J dt^3 / 12, 1e-7 rad here).
      pk.jump = std::max(pk.jump, std::fabs(r.q[k][i] - qp[i] - 0.5 * (r.dq[k][i] + dqp[i]) * kDt));
    }
    qp = r.q[k];
    dqp = r.dq[k];
    ap = a;
  }
  return pk;
}

// Largest TCP speed, by finite differences of the forward kinematics.
double max_tcp_speed(const Recording& r, const Pose& tool, const Joints& q_start) {
  double v = 0.0;
  Vec3 pp = tcp_of(q_start, tool);
  for (const Joints& q : r.q) {
    const Vec3 p = tcp_of(q, tool);
    v = std::max(v, (p - pp).norm() / kDt);
    pp = p;
  }
  return v;
}

std::unique_ptr<Trajectory> make(const TrajParams& p, const std::vector<MotionPoint>& pts) {
  auto tr = std::make_unique<Trajectory>();
  TrajError e = TrajError::none;
  EXPECT_TRUE(tr->configure(p, &e)) << traj_error_text(e);
  int bad = -1;
  EXPECT_TRUE(tr->load(pts.data(), int(pts.size()), &e, &bad)) << traj_error_text(e) << " at " << bad;
  return tr;
}

}  // namespace

// ---------------------------------------------------------------------------
// Ramps
// ---------------------------------------------------------------------------

TEST(Ramp, FastestRampClosedForms) {
  // dv = 1 with a = 2, j = 10: a^2/j = 0.4 < 1, so trapezoidal: tau = dv/a + a/j = 0.7.
  Ramp r = fastest_ramp(0.5, 1.0, 2.0, 10.0);
  EXPECT_NEAR(r.tau, 0.7, 1e-12);
  EXPECT_NEAR(r.rho, 0.2 / 0.7, 1e-12);
  EXPECT_NEAR(r.distance(), (0.5 + 1.5) * 0.7 / 2.0, 1e-12);
  // dv = 0.1: below a^2/j, triangular: tau = 2 sqrt(dv/j) = 0.2, peak a = sqrt(dv j) = 1.
  Ramp t = fastest_ramp(0.0, -0.1, 2.0, 10.0);
  EXPECT_NEAR(t.tau, 0.2, 1e-12);
  EXPECT_DOUBLE_EQ(t.rho, 0.5);
  double s, v, a, j;
  t.eval(0.1, s, v, a, j);
  EXPECT_NEAR(a, -1.0, 1e-12);
  EXPECT_NEAR(v, -0.05, 1e-12);
  // Peak acceleration and jerk of the trapezoid, and the end values.
  r.eval(0.35, s, v, a, j);
  EXPECT_NEAR(a, 2.0, 1e-12);
  EXPECT_NEAR(v, 1.0, 1e-12);  // symmetric: half the change at mid-ramp
  r.eval(0.05, s, v, a, j);
  EXPECT_NEAR(j, 10.0, 1e-9);
  r.eval(0.7, s, v, a, j);
  EXPECT_NEAR(v, 1.5, 1e-12);
  EXPECT_NEAR(s, r.distance(), 1e-12);
  EXPECT_NEAR(a, 0.0, 1e-12);
  // s is the integral of v and v the integral of a (midpoint rule, fine grid).
  double si = 0.0, vi = 0.5;
  const int n = 70000;
  for (int k = 0; k < n; ++k) {
    const double tm = (k + 0.5) * 0.7 / n;
    r.eval(tm, s, v, a, j);
    si += v * 0.7 / n;
    vi += a * 0.7 / n;
  }
  EXPECT_NEAR(si, r.distance(), 1e-9);
  EXPECT_NEAR(vi, 1.5, 1e-9);
}

// ---------------------------------------------------------------------------
// The 8-point program: today's rest-to-rest playback against the blended trajectory
// ---------------------------------------------------------------------------

TEST(Trajectory, EightPointProgramBlendedVersusRestToRest) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  for (double f : {0.5, 1.0}) {
    const std::vector<MotionPoint> pts = eight_points(0.030);
    // Today's playback: rest-to-rest quintics, same limits and fraction, same monitored points.
    PlaybackParams pp;
    pp.max_speed_rad_s = kin::KinParams{}.dq_max_radps;
    pp.max_accel_rad_s2 = kin::KinParams{}.ddq_max_radps2;
    pp.max_point_speed_mps = 0.25;
    pp.fraction = f;
    pp.point_speed = &monitored_speed;
    pp.point_speed_ctx = &ctx;
    Joints qs[8];
    for (int i = 0; i < 8; ++i) qs[i] = pts[size_t(i)].joints;
    Playback pb;
    ASSERT_TRUE(pb.load(qs, 8));
    pb.start(pp, qs[0]);
    int n_old = 0;
    while (!pb.step(pp, kDt).done && n_old < 1000000) ++n_old;
    const double t_old = n_old * kDt;

    const TrajParams p = params(f, tool, &ctx);
    auto tr = make(p, pts);
    ASSERT_TRUE(tr->begin(qs[0], 0, 7));
    const Recording r = play_all(*tr, 1000000);
    ASSERT_TRUE(r.finished);
    for (const TrajSample& s : r.s) ASSERT_FALSE(s.fault) << traj_error_text(s.error);
    const Peaks pk = peaks(r, p, qs[0]);
    const double vtcp = max_tcp_speed(r, tool, qs[0]);
    // Monitored points (flange and TCP) from the Jacobian, on every sample.
    double vmon = 0.0;
    for (size_t k = 0; k < r.q.size(); ++k) vmon = std::max(vmon, monitored_speed(&ctx, r.q[k], r.dq[k]));
    // Distance of the TCP path to every point; fine ends within 1 mm, blended within 30 mm.
    double dmin[8];
    std::fill(dmin, dmin + 8, 1e9);
    for (const Joints& q : r.q)
      for (int i = 0; i < 8; ++i) dmin[i] = std::min(dmin[i], (tcp_of(q, tool) - tcp_of(qs[i], tool)).norm());
    std::printf("[ 8 points, f = %.1f ] rest-to-rest %.3f s, blended (30 mm) %.3f s = %.1f %%; max |dq|/lim %.3f, "
                "max |ddq|/lim %.3f, max jerk/lim %.3f; TCP max %.4f m/s (cap %.4f), monitored max %.4f m/s; "
                "closest approach to the blended points (mm):",
                f, t_old, r.time_s, 100.0 * r.time_s / t_old, pk.v, pk.a, pk.j, vtcp, f * 0.25, vmon);
    for (int i = 1; i < 7; ++i) std::printf(" %.1f", 1000.0 * dmin[i]);
    std::printf("\n");
    EXPECT_LE(r.time_s, 0.60 * t_old);
    EXPECT_LE(pk.v, 1.0 + 1e-9);
    EXPECT_LE(pk.a, 1.0 + 1e-6);
    EXPECT_LE(pk.j, 1.0 + 1e-6);
    EXPECT_LT(pk.jump, 1e-6);
    EXPECT_LE(vtcp, 0.25);
    EXPECT_LE(vtcp, f * 0.25 * 1.001);  // the default TCP cap: fraction x max_tcp_speed
    EXPECT_LE(vmon, 0.25);
    EXPECT_LT(dmin[0], 1e-12);
    EXPECT_LT((r.q.back() - qs[7]).norm(), 1e-12);  // the last point (fine) exactly
    for (int i = 1; i < 7; ++i) {
      EXPECT_LE(dmin[i], 0.030) << "point " << i;
      EXPECT_GT(dmin[i], 0.0005) << "point " << i << " was not blended";
    }
  }
}

TEST(Trajectory, BlendsKeepMovingStayInsideTheRadiusAndFollowThePathOutside) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(0.5, tool, &ctx);
  std::vector<MotionPoint> pts = eight_points(0.030);
  auto tr = make(p, pts);
  ASSERT_TRUE(tr->begin(pts[0].joints, 0, 7));
  const Recording r = play_all(*tr, 1000000);
  ASSERT_TRUE(r.finished);
  std::vector<Vec3> P(8);
  for (int i = 0; i < 8; ++i) P[size_t(i)] = tcp_of(pts[size_t(i)].joints, tool);
  bool started = false;
  int blends_seen = 0;
  for (size_t k = 0; k < r.q.size(); ++k) {
    const Vec3 x = tcp_of(r.q[k], tool);
    const double v = r.dq[k].norm();
    if (v > 1e-6) started = true;
    if (!started || r.s[k].done) continue;
    // Never at rest between the first and the last point: no stop at the blended points.
    const bool at_end = (x - P[7]).norm() < 1e-3;
    if (!at_end) {
      ASSERT_GT(v, 1e-4) << "stopped at step " << k;
    }
    // Away from every blended point (outside its sphere) the TCP is on the leg's own path: for the
    // linear legs on the straight line between the points.
    int leg = r.s[k].target;
    ASSERT_GE(leg, 1);
    bool inside = false;
    for (int i = 1; i < 7; ++i) inside = inside || (x - P[size_t(i)]).norm() < 0.030 + 1e-9;
    if (inside) {
      if (r.s[k].at_point) ++blends_seen;
      continue;
    }
    if (pts[size_t(leg)].move == MoveType::linear) {  // on the line
      const Vec3 a = P[size_t(leg - 1)], b = P[size_t(leg)];
      const Vec3 u = (b - a).normalized();
      const Vec3 d = (x - a) - u * u.dot(x - a);
      ASSERT_LE(d.norm(), 1e-4) << "step " << k << " leg " << leg;
    }
  }
  EXPECT_EQ(blends_seen, 6);
}

// ---------------------------------------------------------------------------
// Limits on every joint, dense sampling, through blends and override changes
// ---------------------------------------------------------------------------

TEST(Trajectory, JointLimitedProgramRespectsSpeedAccelerationAndJerkThroughBlendsAndOverride) {
  // Wrist moves with the TCP at the flange: the flange origin does not move with J6 and little
  // with J4/J5, so the joint limits (not the Cartesian one) shape the motion.
  const Pose tool;  // identity
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(1.0, tool, &ctx);
  std::vector<MotionPoint> pts(6);
  const double j6[6] = {0.0, 3.0, -1.0, 2.0, 2.2, -2.0};
  const double j5[6] = {1.5708, 1.4, 1.6, 1.3, 1.5, 1.5708};
  for (int i = 0; i < 6; ++i) {
    pts[size_t(i)].joints = kin::make_joints(0, 0, -kPi / 2, 0.1 * i, j5[i], j6[i]);
    pts[size_t(i)].blend_m = 0.02;  // the flange moves a few cm: room for blends
  }
  pts[3].dwell_s = 0.3;  // a fine point with a rest
  auto tr = make(p, pts);
  ASSERT_TRUE(tr->begin(pts[0].joints, 0, 5));
  // Override changes while moving: 100 -> 50 -> 25 -> 75 -> 100 %.
  const Recording r = play_all(*tr, 1000000, [](int k, Trajectory& t) {
    if (k == 150) t.set_override(0.5);
    if (k == 700) t.set_override(0.25);
    if (k == 1300) t.set_override(0.75);
    if (k == 1800) t.set_override(1.0);
  });
  ASSERT_TRUE(r.finished);
  const Peaks pk = peaks(r, p, pts[0].joints);
  std::printf("[ wrist program ] %.3f s; max |dq|/lim %.3f, max |ddq|/lim %.3f, max jerk/lim %.3f\n", r.time_s, pk.v,
              pk.a, pk.j);
  EXPECT_LE(pk.v, 1.0 + 1e-9);
  EXPECT_LE(pk.a, 1.0 + 1e-6);
  // Jerk: the profiles stay within the limit; while the time scaling changes it adds at most
  // 3 m (1 - m) A^2 / V (the cross term of d3q/dt3), documented in the header.
  EXPECT_LE(pk.j, 1.5);
  EXPECT_LT(pk.jump, 1e-6);
  EXPECT_GT(pk.a, 0.5);  // limit-shaped, not needlessly slow
  // The dwell: at rest on point 3 for 0.3 s.
  int rest = 0;
  for (size_t k = 0; k < r.q.size(); ++k)
    if (r.s[k].dwell) {
      ++rest;
      EXPECT_LT((r.q[k] - pts[3].joints).norm(), 1e-12);
      EXPECT_EQ(r.dq[k].norm(), 0.0);
    }
  EXPECT_NEAR(rest * kDt, 0.3, 2 * kDt);
}

// ---------------------------------------------------------------------------
// Linear moves: on the line, orientation by slerp
// ---------------------------------------------------------------------------

TEST(Trajectory, LinearMoveKeepsTheTcpOnTheLineWithSlerpOrientation) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(1.0, tool, &ctx);
  std::vector<MotionPoint> pts(3);
  pts[0].joints = joints_at(Vec3(0.1, -0.2, 0.0), Vec3(0, 0, 0), tool, home());
  pts[1].joints = joints_at(Vec3(-0.1, 0.25, 0.15), Vec3(0.3, -0.2, 0.6), tool, pts[0].joints);
  pts[1].move = MoveType::linear;
  pts[1].speed_mps = 0.2;
  pts[2].joints = joints_at(Vec3(0.2, 0.1, -0.1), Vec3(0.0, 0.3, -0.4), tool, pts[1].joints);
  pts[2].move = MoveType::linear;
  auto tr = make(p, pts);
  ASSERT_TRUE(tr->begin(pts[0].joints, 0, 2));
  const Recording r = play_all(*tr, 1000000);
  ASSERT_TRUE(r.finished);
  kin::KinParams kp;
  double dev = 0.0, rot = 0.0, vmax1 = 0.0;
  Vec3 prev = tcp_of(pts[0].joints, tool);
  for (size_t k = 0; k < r.q.size(); ++k) {
    const int leg = r.s[k].target < 0 ? 2 : r.s[k].target;
    if (leg < 1) continue;  // still at point 0: no leg yet
    const Pose X = kin::fk(kp, r.q[k], tool);
    const Pose A = kin::fk(kp, pts[size_t(leg - 1)].joints, tool), B = kin::fk(kp, pts[size_t(leg)].joints, tool);
    const Vec3 ab = B.p - A.p;
    const double s = clampd((X.p - A.p).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    dev = std::max(dev, (X.p - (A.p + s * ab)).norm());
    // Slerp computed here from the two end orientations at the TCP's own path parameter.
    const Quat qa(A.R), qb(B.R);
    const Mat3 Rs = qa.slerp(s, qb).toRotationMatrix();
    rot = std::max(rot, rotation_angle(Rs.transpose() * X.R));
    if (leg == 1) vmax1 = std::max(vmax1, (X.p - prev).norm() / kDt);
    prev = X.p;
  }
  std::printf("[ linear ] deviation from the line %.3g m, from slerp %.3g rad, TCP max %.4f m/s (speed 0.2)\n", dev,
              rot, vmax1);
  EXPECT_LE(dev, 1e-4);
  EXPECT_LE(rot, 1e-6);
  EXPECT_LE(vmax1, 0.2 * 1.001);
  EXPECT_GE(vmax1, 0.9 * 0.2);  // the cap is reached on a long line
  EXPECT_LT((r.q.back() - pts[2].joints).norm(), 1e-12);
}

// ---------------------------------------------------------------------------
// Override: 50 % takes twice the time on a cruise segment, changes are smooth
// ---------------------------------------------------------------------------

TEST(Trajectory, OverrideHalfSpeedDoublesTheCruiseTime) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(0.5, tool, &ctx);
  // One long linear move (0.5 m): a long cruise at the TCP cap.
  std::vector<MotionPoint> pts(2);
  pts[0].joints = joints_at(Vec3(0.0, -0.25, 0.0), Vec3(0, 0, 0), tool, home());
  pts[1].joints = joints_at(Vec3(0.0, 0.25, 0.0), Vec3(0, 0, 0), tool, pts[0].joints);
  pts[1].move = MoveType::linear;
  // Time for the TCP to cross from y = -0.05 to y = +0.15 (the middle of the cruise).
  auto window = [&](double ovr, int change_at) {
    auto tr = make(p, pts);
    EXPECT_TRUE(tr->begin(pts[0].joints, 0, 1));
    const Recording r = play_all(*tr, 1000000, [&](int k, Trajectory& t) {
      if (k == change_at) t.set_override(ovr);
    });
    EXPECT_TRUE(r.finished);
    double t_in = -1, t_out = -1;
    for (size_t k = 0; k < r.q.size(); ++k) {
      const double y = tcp_of(r.q[k], tool).y() - tcp_of(home(), tool).y();
      if (t_in < 0 && y >= -0.05) t_in = k * kDt;
      if (t_out < 0 && y >= 0.15) t_out = k * kDt;
    }
    return t_out - t_in;
  };
  const double t100 = window(1.0, -1);
  const double t50 = window(0.5, 100);  // changed at 0.2 s, while accelerating on the line
  std::printf("[ override ] cruise window 100 %% %.3f s, 50 %% %.3f s, ratio %.3f\n", t100, t50, t50 / t100);
  EXPECT_GE(t50 / t100, 1.9);
  EXPECT_LE(t50 / t100, 2.1);
}

TEST(Trajectory, SpeedUpAndDownStepThroughTheFiveOverrides) {
  Trajectory tr;
  EXPECT_DOUBLE_EQ(tr.override_factor(), 1.0);
  EXPECT_FALSE(tr.speed_up());
  const double want[4] = {0.75, 0.50, 0.25, 0.10};
  for (double w : want) {
    EXPECT_TRUE(tr.speed_down());
    EXPECT_DOUBLE_EQ(tr.override_factor(), w);
  }
  EXPECT_FALSE(tr.speed_down());
  EXPECT_TRUE(tr.speed_up());
  EXPECT_DOUBLE_EQ(tr.override_factor(), 0.25);
  tr.set_override(0.0);  // clamped
  EXPECT_DOUBLE_EQ(tr.override_factor(), 0.10);
}

// ---------------------------------------------------------------------------
// Step mode, stop and resume
// ---------------------------------------------------------------------------

TEST(Trajectory, StepForwardAndBackLandOnThePointsAndStop) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(0.5, tool, &ctx);
  std::vector<MotionPoint> pts = eight_points(0.030);  // blends are ignored by single steps
  auto tr = make(p, pts);
  Joints q = home();
  // Forward from "nowhere" (no point reached yet): point 0, then 1, 2, 3.
  for (int target = 0; target <= 3; ++target) {
    ASSERT_TRUE(tr->step_forward(q));
    const Recording r = play_all(*tr, 100000);
    ASSERT_TRUE(r.finished);
    q = r.q.back();
    EXPECT_LT((q - pts[size_t(target)].joints).norm(), 1e-12) << target;
    EXPECT_EQ(r.dq.back().norm(), 0.0);
    EXPECT_EQ(tr->last_point(), target);
    EXPECT_TRUE(tr->at_point());
    EXPECT_LE(peaks(r, p, r.q.front()).a, 1.0 + 1e-6);
  }
  // Back twice: 2, then 1 (the leg 2 -> 1 is the taught 1 -> 2 reversed, still linear).
  for (int target = 2; target >= 1; --target) {
    ASSERT_TRUE(tr->step_back(q));
    const Recording r = play_all(*tr, 100000);
    ASSERT_TRUE(r.finished);
    q = r.q.back();
    EXPECT_LT((q - pts[size_t(target)].joints).norm(), 1e-12) << target;
    EXPECT_EQ(tr->last_point(), target);
  }
  // play continues from the current point (1) to the end.
  ASSERT_TRUE(tr->play(q));
  const Recording r = play_all(*tr, 1000000);
  ASSERT_TRUE(r.finished);
  EXPECT_EQ(r.s.front().target, 2);
  EXPECT_LT((r.q.back() - pts[7].joints).norm(), 1e-12);
  EXPECT_EQ(tr->last_point(), 7);
  EXPECT_FALSE(tr->step_forward(r.q.back()));  // nothing after the last point
}

// Touch-up and delete (config/program.md, "Touch-up and delete"): one point changes, its fields
// stay, the steps land on the new pose; a deleted point is skipped and the later ones move up.
TEST(Trajectory, TouchUpReplacesOnePointAndDeleteSkipsIt) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(0.5, tool, &ctx);
  const std::vector<MotionPoint> pts = eight_points(0.030);
  auto tr = make(p, pts);
  Joints q = home();
  for (int target = 0; target <= 2; ++target) {  // step to point 2
    ASSERT_TRUE(tr->step_forward(q));
    const Recording r = play_all(*tr, 100000);
    ASSERT_TRUE(r.finished);
    q = r.q.back();
  }
  ASSERT_EQ(tr->last_point(), 2);
  // Guided 3 cm along x (a pose of its own): point 2 takes it, nothing else changes.
  const Joints moved = joints_at(Vec3(0.18, -0.15, 0.05), Vec3(0.1, 0, 0), tool, pts[2].joints);
  ASSERT_GT((moved - pts[2].joints).norm(), 1e-3);
  Joints bad = moved;
  bad[4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(tr->replace_joints(2, bad));
  bad = moved;
  bad[0] = p.kin.q_max_rad[0] + 0.1;
  EXPECT_FALSE(tr->replace_joints(2, bad)) << "outside the joint limits";
  EXPECT_FALSE(tr->replace_joints(8, moved)) << "no point 8";
  EXPECT_FALSE(tr->replace_joints(-1, moved));
  ASSERT_TRUE(tr->replace_joints(2, moved));
  EXPECT_FALSE(tr->at_point()) << "the robot is not known to rest on the new pose";
  for (int i = 0; i < 8; ++i) {
    const MotionPoint& m = tr->point(i);
    EXPECT_EQ(m.joints, i == 2 ? moved : pts[size_t(i)].joints) << i;
    EXPECT_EQ(m.move, pts[size_t(i)].move) << i;
    EXPECT_EQ(m.blend_m, pts[size_t(i)].blend_m) << i;
    EXPECT_EQ(m.speed_mps, pts[size_t(i)].speed_mps) << i;
    EXPECT_EQ(m.dwell_s, pts[size_t(i)].dwell_s) << i;
  }
  // step_back from the old pose goes to point 2 itself, now the new pose.
  ASSERT_TRUE(tr->step_back(q));
  Recording r = play_all(*tr, 100000);
  ASSERT_TRUE(r.finished);
  q = r.q.back();
  EXPECT_LT((q - moved).norm(), 1e-12);
  EXPECT_EQ(tr->last_point(), 2);
  // Delete point 2 (resting on it): 7 points, the last reached becomes 1, so step_fwd goes to
  // the old point 3, now index 2.
  EXPECT_FALSE(tr->remove(7 + 1));
  ASSERT_TRUE(tr->remove(2));
  ASSERT_EQ(tr->point_count(), 7);
  EXPECT_EQ(tr->last_point(), 1);
  EXPECT_FALSE(tr->at_point());
  for (int i = 0; i < 7; ++i) EXPECT_EQ(tr->point(i).joints, pts[size_t(i < 2 ? i : i + 1)].joints) << i;
  ASSERT_TRUE(tr->step_forward(q));
  r = play_all(*tr, 100000);
  ASSERT_TRUE(r.finished);
  EXPECT_LT((r.q.back() - pts[3].joints).norm(), 1e-12);
  EXPECT_EQ(tr->last_point(), 2);
  EXPECT_TRUE(tr->at_point());
  // A point before the last reached: the index follows, the robot still rests on it.
  ASSERT_TRUE(tr->remove(0));
  EXPECT_EQ(tr->last_point(), 1);
  EXPECT_TRUE(tr->at_point());
  EXPECT_EQ(tr->point(1).joints, pts[3].joints);
  // Not while a plan is active.
  ASSERT_TRUE(tr->step_forward(r.q.back()));
  EXPECT_FALSE(tr->replace_joints(0, moved));
  EXPECT_FALSE(tr->remove(0));
  EXPECT_EQ(tr->point_count(), 6);
}

TEST(Trajectory, StopRampsDownOnThePathAndResumeContinues) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(1.0, tool, &ctx);
  std::vector<MotionPoint> pts = eight_points(0.030);
  auto tr = make(p, pts);
  ASSERT_TRUE(tr->begin(pts[0].joints, 0, 7));
  int paused_at = -1;
  const Recording r = play_all(*tr, 1000000, [&](int k, Trajectory& t) {
    if (k == 800) t.request_stop();
    if (k == 2500) {
      EXPECT_TRUE(t.resume());
    }
  });
  ASSERT_TRUE(r.finished);
  for (size_t k = 0; k < r.s.size(); ++k)
    if (r.s[k].paused) {
      if (paused_at < 0) paused_at = int(k);
      EXPECT_EQ(r.dq[k].norm(), 0.0);
    }
  ASSERT_GT(paused_at, 800);
  std::printf("[ stop ] at rest %.3f s after the request\n", (paused_at - 800) * kDt);
  EXPECT_LT((paused_at - 800) * kDt, 2.0);
  const Peaks pk = peaks(r, p, pts[0].joints);
  EXPECT_LE(pk.a, 1.0 + 1e-6);
  EXPECT_LT(pk.jump, 1e-6);
  EXPECT_LT((r.q.back() - pts[7].joints).norm(), 1e-12);
}

// ---------------------------------------------------------------------------
// Bad input
// ---------------------------------------------------------------------------

TEST(Trajectory, RefusesBadInputClearly) {
  Trajectory tr;
  TrajError e = TrajError::none;
  int bad = -1;
  TrajParams p;
  MotionPoint m;
  m.joints = home();
  EXPECT_FALSE(tr.begin(home(), 0, 0, &e));
  EXPECT_EQ(e, TrajError::not_configured);
  p.fraction = 0.0;
  EXPECT_FALSE(tr.configure(p, &e));
  EXPECT_EQ(e, TrajError::bad_params);
  p.fraction = 0.5;
  p.max_accel_radps2[2] = std::nan("");
  EXPECT_FALSE(tr.configure(p, &e));
  p = TrajParams{};
  ASSERT_TRUE(tr.configure(p, &e));
  // Non-finite joints, fields, limits, too many points.
  std::vector<MotionPoint> pts(3, m);
  pts[1].joints[4] = std::nan("");
  EXPECT_FALSE(tr.load(pts.data(), 3, &e, &bad));
  EXPECT_EQ(e, TrajError::not_finite);
  EXPECT_EQ(bad, 1);
  pts[1].joints = home();
  pts[2].speed_mps = -0.1;
  EXPECT_FALSE(tr.load(pts.data(), 3, &e, &bad));
  EXPECT_EQ(e, TrajError::bad_field);
  EXPECT_EQ(bad, 2);
  pts[2].speed_mps = 0.0;
  pts[2].joints[2] = 0.5;  // J3 upper limit is 0
  EXPECT_FALSE(tr.load(pts.data(), 3, &e, &bad));
  EXPECT_EQ(e, TrajError::joint_limit);
  std::vector<MotionPoint> many(size_t(kMaxProgramPoints) + 1, m);
  EXPECT_FALSE(tr.load(many.data(), int(many.size()), &e, &bad));
  EXPECT_EQ(e, TrajError::too_many_points);
  EXPECT_TRUE(tr.load(many.data(), kMaxProgramPoints, &e, &bad));
  EXPECT_EQ(tr.point_count(), kMaxProgramPoints);
  EXPECT_FALSE(tr.append(m));
  // Bad indices and start.
  EXPECT_FALSE(tr.begin(home(), 0, kMaxProgramPoints, &e));
  EXPECT_EQ(e, TrajError::bad_index);
  Joints nan_q = home();
  nan_q[0] = std::nan("");
  EXPECT_FALSE(tr.begin(nan_q, 0, 1, &e));
  EXPECT_EQ(e, TrajError::not_finite);
  // Idle: steps are finite holds.
  const TrajSample s = tr.step(kDt);
  EXPECT_TRUE(all_finite(s.q));
  EXPECT_TRUE(s.done);
  EXPECT_NE(traj_error_text(TrajError::linear_branch), nullptr);
}

TEST(Trajectory, UnreachableOrBranchChangingLinearMovesAreRefusedBeforeMoving) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(0.5, tool, &ctx);
  kin::KinParams kp;
  struct Case {
    Joints a, b;
    TrajError want;
    const char* what;
  };
  // (1) From one side of the base to the other: the straight line passes the J1 axis region, only
  // the other shoulder branch follows it. (2) The same TCP pose in the other wrist branch: the line
  // (of zero length) cannot end in the taught joints. (3) Through the wrist singularity (q5 from
  // +0.3 to -0.3 rad). (4) Two far-out poses low in front: the line between them leaves the reach.
  const Joints a1 = kin::make_joints(0.0, 0.3, -1.2, 0.0, 1.0, 0.0);
  const Joints b1 = kin::make_joints(kPi - 0.2, 0.3, -1.2, 0.0, 1.0, 0.0);
  const Joints a2 = kin::make_joints(0.2, 0.1, -1.4, 0.5, 0.8, 0.3);
  const Joints b2 = kin::make_joints(0.2, 0.1, -1.4, 0.5 - kPi, -0.8, 0.3 + kPi);  // same pose, wrist flipped
  const Joints a3 = kin::make_joints(0.2, 0.1, -1.4, 0.5, 0.3, 0.3);
  const Joints b3 = kin::make_joints(0.2, 0.1, -1.4, 0.5, -0.3, 0.3);
  const Joints a4 = kin::make_joints(0.571, 1.149, -1.221, 0.277, 0.655, 1.054);
  const Joints b4 = kin::make_joints(0.072, 1.522, -0.449, -1.498, 0.589, -0.972);
  const std::vector<Case> cases = {{a1, b1, TrajError::linear_branch, "through the base"},
                                   {a2, b2, TrajError::linear_end_mismatch, "same pose, other wrist branch"},
                                   {a3, b3, TrajError::linear_branch, "through the wrist singularity"},
                                   {a4, b4, TrajError::linear_unreachable, "out of reach"}};
  for (const Case& c : cases) {
    // Same pose check for the wrist flip case.
    if (c.want == TrajError::linear_end_mismatch) {
      const Pose A = kin::fk(kp, c.a, tool), B = kin::fk(kp, c.b, tool);
      ASSERT_LT((A.p - B.p).norm(), 1e-9);
      ASSERT_LT(rotation_angle(A.R.transpose() * B.R), 1e-9);
    }
    std::vector<MotionPoint> pts(3);
    pts[0].joints = c.a;
    pts[1].joints = c.b;
    pts[1].move = MoveType::linear;
    pts[2].joints = c.a;
    auto tr = make(p, pts);
    TrajError e = TrajError::none;
    int bad = -1;
    EXPECT_FALSE(tr->validate(c.a, &e, &bad)) << c.what;
    EXPECT_EQ(bad, 1) << c.what;
    EXPECT_EQ(e, c.want) << c.what << ": " << traj_error_text(e);
    std::printf("[ refused: %s ] %s\n", c.what, traj_error_text(e));
    // Played anyway: the robot goes to point 0, stops there and reports the error; no NaN.
    ASSERT_TRUE(tr->begin(home(), 0, 2));
    const Recording r = play_all(*tr, 100000);
    ASSERT_TRUE(r.finished);
    for (const Joints& q : r.q) ASSERT_TRUE(all_finite(q));
    EXPECT_LT((r.q.back() - c.a).norm(), 1e-12);
    EXPECT_EQ(r.s.back().error, e);
    EXPECT_EQ(r.s.back().error_point, 1);
    EXPECT_EQ(tr->last_point(), 0);
  }
}

// ---------------------------------------------------------------------------
// Old files, duplicates, planning cost
// ---------------------------------------------------------------------------

TEST(Trajectory, PointsWithoutTheNewFieldsAreFinePointsAsBefore) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(0.5, tool, &ctx);  // default_blend_m = 0
  std::vector<MotionPoint> pts = eight_points(-1.0);  // blend absent
  for (MotionPoint& m : pts) m.move = MoveType::joint;
  pts.insert(pts.begin() + 3, pts[2]);  // a duplicated point: a leg of zero length
  auto tr = make(p, pts);
  ASSERT_TRUE(tr->begin(home(), 0, int(pts.size()) - 1));
  const Recording r = play_all(*tr, 1000000);
  ASSERT_TRUE(r.finished);
  // Every point reached at rest exactly.
  std::vector<bool> seen(pts.size(), false);
  for (size_t k = 0; k < r.q.size(); ++k)
    for (size_t i = 0; i < pts.size(); ++i)
      if ((r.q[k] - pts[i].joints).norm() < 1e-12 && r.dq[k].norm() == 0.0) seen[i] = true;
  for (size_t i = 0; i < pts.size(); ++i) EXPECT_TRUE(seen[i]) << i;
  EXPECT_LE(peaks(r, p, home()).a, 1.0 + 1e-6);
  // program.blend as the default radius makes them blended.
  TrajParams pb = p;
  pb.default_blend_m = 0.03;
  auto tb = make(pb, pts);
  ASSERT_TRUE(tb->begin(home(), 0, int(pts.size()) - 1));
  const Recording rb = play_all(*tb, 1000000);
  ASSERT_TRUE(rb.finished);
  EXPECT_LT(rb.time_s, r.time_s);
}

TEST(ProgramMotion, FileFieldsAndDefaultsMapToMotionPoints) {
  // Four points: none of the fields (an old file), all of them, only move, only blend = 0.
  const std::string text =
      "robot: comau_smart_six\n"
      "points:\n"
      "  - {t: 1, joints: [0, 0, -1.5, 0, 1.5, 0], tcp: [1, 0, 1], quat: [1, 0, 0, 0]}\n"
      "  - {t: 2, joints: [0.1, 0, -1.5, 0, 1.5, 0], tcp: [1, 0, 1], quat: [1, 0, 0, 0],\n"
      "     move: linear, speed: 0.2, blend: 0.03, dwell: 0.5}\n"
      "  - {t: 3, joints: [0.2, 0, -1.5, 0, 1.5, 0], tcp: [1, 0, 1], quat: [1, 0, 0, 0], move: joint}\n"
      "  - {t: 4, joints: [0.3, 0, -1.5, 0, 1.5, 0], tcp: [1, 0, 1], quat: [1, 0, 0, 0], blend: 0}\n";
  Program prog;
  Diagnostics d;
  ASSERT_TRUE(load_program_string(text, "p.yaml", prog, d)) << d.str();
  for (MoveType def : {MoveType::joint, MoveType::linear}) {
    MotionDefaults md;
    md.move = def;
    const std::vector<MotionPoint> m = motion_points_of(prog, md);
    ASSERT_EQ(m.size(), 4u);
    EXPECT_EQ(m[0].joints, prog.points[0].joints);
    EXPECT_EQ(m[0].move, def);  // absent: program.move
    EXPECT_EQ(m[0].speed_mps, 0.0);
    EXPECT_LT(m[0].blend_m, 0.0);  // absent: program.blend, applied by the generator
    EXPECT_EQ(m[0].dwell_s, 0.0);
    EXPECT_EQ(m[1].move, MoveType::linear);
    EXPECT_EQ(m[1].speed_mps, 0.2);
    EXPECT_EQ(m[1].blend_m, 0.03);
    EXPECT_EQ(m[1].dwell_s, 0.5);
    EXPECT_EQ(m[2].move, MoveType::joint);  // explicit: whatever the default
    EXPECT_LT(m[2].blend_m, 0.0);
    EXPECT_EQ(m[3].blend_m, 0.0);  // explicit fine point, whatever program.blend
    const MotionPoint t = taught_motion_point(prog.points[3].joints, md);
    EXPECT_EQ(t.joints, prog.points[3].joints);
    EXPECT_EQ(t.move, def);
    EXPECT_LT(t.blend_m, 0.0);
    EXPECT_EQ(t.speed_mps, 0.0);
    EXPECT_EQ(t.dwell_s, 0.0);
  }
  EXPECT_EQ(move_type_of(MoveKind::linear), MoveType::linear);
  EXPECT_EQ(move_type_of(MoveKind::joint), MoveType::joint);
}

TEST(Trajectory, PlansIncrementallyWithBoundedWorkPerStep) {
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(0.5, tool, &ctx);
  // The worst program: 256 points, every motion linear and blended.
  std::vector<MotionPoint> pts{size_t(kMaxProgramPoints)};
  Joints seed = home();
  for (int i = 0; i < kMaxProgramPoints; ++i) {
    const double a = 0.35 * i;
    pts[size_t(i)].joints = joints_at(Vec3(0.12 * std::cos(a), 0.2 * std::sin(a), 0.05 * std::sin(2 * a)),
                                      Vec3(0.1 * std::sin(a), 0.1 * std::cos(a), 0.0), tool, seed);
    seed = pts[size_t(i)].joints;
    pts[size_t(i)].move = MoveType::linear;
    pts[size_t(i)].blend_m = 0.02;
  }
  auto tr = make(p, pts);
  // Planning cost of the whole program in one go (what an at-play plan would cost).
  const auto t0 = std::chrono::steady_clock::now();
  TrajError e;
  int bad;
  ASSERT_TRUE(tr->validate(pts[0].joints, &e, &bad)) << traj_error_text(e) << " at " << bad;
  const double plan_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(tr->begin(pts[0].joints, 0, kMaxProgramPoints - 1));
  std::vector<double> cost;
  int waiting = 0;
  bool done = false;
  for (int k = 0; k < 2000000 && !done; ++k) {
    const auto a = std::chrono::steady_clock::now();
    const TrajSample s = tr->step(kDt);
    cost.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - a).count());
    ASSERT_FALSE(s.fault) << traj_error_text(s.error) << " at " << s.error_point;
    if (s.planning) ++waiting;
    done = s.done;
  }
  ASSERT_TRUE(done);
  std::sort(cost.begin(), cost.end());
  std::printf("[ planning ] whole 256-point linear program at once: %.0f us; incremental: moving after %d steps; "
              "step() median %.2f us, p99 %.2f us, p99.9 %.2f us, max %.1f us over %zu steps\n",
              plan_us, waiting, cost[cost.size() / 2], cost[cost.size() * 99 / 100], cost[cost.size() * 999 / 1000],
              cost.back(), cost.size());
  EXPECT_LT(waiting, 20);  // a few steps of planning, then moving
}

TEST(Trajectory, PlannerFallingBehindStopsAtAPointInsteadOfFailing) {
  // 40 linear points 0.5 mm apart, blended, with the smallest planning budget: the legs last a
  // few cycles, less than their planning takes, so some blends become stops. Still within the
  // limits, no fault, and the end exactly; backwards through the same points as well.
  const Pose tool = tool_025();
  TrajParams p = params(1.0, tool, nullptr);
  p.plan_units_per_step = 4;
  std::vector<MotionPoint> pts(40);
  Joints seed = home();
  for (int i = 0; i < 40; ++i) {
    pts[size_t(i)].joints = joints_at(Vec3(0.0005 * i, 0.00025 * (i % 2), 0.0), Vec3::Zero(), tool, seed);
    seed = pts[size_t(i)].joints;
    pts[size_t(i)].move = MoveType::linear;
    pts[size_t(i)].blend_m = 0.01;
  }
  auto tr = make(p, pts);
  ASSERT_TRUE(tr->begin(pts[0].joints, 0, 39));
  Recording r = play_all(*tr, 100000);
  ASSERT_TRUE(r.finished);
  int stops = 0;
  for (size_t k = 1; k + 1 < r.dq.size(); ++k)
    if (r.dq[k].norm() == 0.0 && r.dq[k - 1].norm() > 0.0) ++stops;
  std::printf("[ planner behind ] 39 legs of 0.5 mm: %d stops, %.3f s\n", stops, r.time_s);
  EXPECT_GT(stops, 0);
  for (const TrajSample& s : r.s) ASSERT_FALSE(s.fault);
  EXPECT_LE(peaks(r, p, pts[0].joints).a, 1.0 + 1e-6);
  EXPECT_LT((r.q.back() - pts[39].joints).norm(), 1e-12);
  // Backwards from the last point to the first.
  ASSERT_TRUE(tr->begin(pts[39].joints, 38, 0));
  r = play_all(*tr, 100000);
  ASSERT_TRUE(r.finished);
  for (const TrajSample& s : r.s) ASSERT_FALSE(s.fault);
  EXPECT_LE(peaks(r, p, pts[39].joints).a, 1.0 + 1e-6);
  EXPECT_LT((r.q.back() - pts[0].joints).norm(), 1e-12);
  EXPECT_EQ(tr->last_point(), 0);
}

TEST(Trajectory, RealTimeCallsDoNotTouchTheHeap) {
#if WTP_TRAJ_COUNT_MALLOC
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const TrajParams p = params(0.5, tool, &ctx);
  const std::vector<MotionPoint> pts = eight_points(0.03);
  auto tr = make(p, pts);
  g_allocs = 0;
  g_counting = true;
  bool ok = tr->begin(pts[0].joints, 0, 7);
  int steps = 0;
  bool done = false;
  for (; steps < 200000 && !done; ++steps) {
    if (steps == 1000) tr->speed_down();
    if (steps == 2000) tr->request_stop();
    if (steps == 3000) tr->resume();
    done = tr->step(kDt).done;
  }
  ok = ok && tr->step_back(pts[7].joints) && tr->play(pts[6].joints);
  g_counting = false;
  EXPECT_TRUE(ok);
  EXPECT_TRUE(done);
  EXPECT_EQ(g_allocs, 0) << "over " << steps << " steps";
#else
  GTEST_SKIP() << "malloc belongs to the sanitizer in this build";
#endif
}

// ---------------------------------------------------------------------------
// Walls: every motion of a plan is checked before anything moves
// ---------------------------------------------------------------------------

namespace {

// One wall and three watched points: the flange, the TCP and a point off the tool axis.
PlanWalls one_wall(const Vec3& point, const Vec3& normal, double allowed_m, const Pose& tool) {
  PlanWalls w;
  w.count = 1;
  w.point_m[0] = point;
  w.normal[0] = normal.normalized();
  w.watched = 3;
  w.flange_m[0] = Vec3::Zero();
  w.flange_m[1] = tool.p;
  w.flange_m[2] = Vec3(0.12, -0.05, 0.18);
  w.max_depth_m = allowed_m;
  return w;
}

// Deepest watched point behind any wall at joints q, straight from the forward kinematics.
double depth_at(const PlanWalls& w, const Joints& q, int* watched = nullptr) {
  const Pose F = kin::fk_flange(kin::KinParams{}, q);
  double d = -1e300;
  for (int p = 0; p < w.watched; ++p)
    for (int k = 0; k < w.count; ++k) {
      const double x = (w.point_m[size_t(k)] - (F.p + F.R * w.flange_m[size_t(p)])).dot(w.normal[size_t(k)]);
      if (x > d) {
        d = x;
        if (watched) *watched = p;
      }
    }
  return d;
}

// Brute force over a joint line: the deepest depth of n + 1 evenly spaced samples and where.
double joint_line_depth(const PlanWalls& w, const Joints& q0, const Joints& q1, int n, double* at = nullptr,
                        int* watched = nullptr) {
  double d = -1e300;
  for (int k = 0; k <= n; ++k) {
    int p = -1;
    const double x = depth_at(w, q0 + (double(k) / n) * (q1 - q0), &p);
    if (x > d) {
      d = x;
      if (at) *at = double(k) / n;
      if (watched) *watched = p;
    }
  }
  return d;
}

Joints with_j1(double j1) {
  Joints q = home();
  q[0] = j1;
  return q;
}

}  // namespace

TEST(TrajectoryWalls, JointArcBetweenTwoPointsInFrontOfAWallIsRefusedNamingPointMoveAndWall) {
  // J1 from -0.35 to +0.35 rad at home: the TCP sweeps an arc of radius 0.797 m about the base
  // axis; its ends are at x = 0.7485 m, the middle at 0.7971 m. A front wall at x = 0.78 m:
  // both points 31 mm in front of it, the middle of the arc 17 mm behind.
  const Pose tool = tool_025();
  TrajParams p = params(0.5, tool, nullptr);
  p.walls = one_wall(Vec3(0.78, 0, 0), Vec3(-1, 0, 0), 0.005, tool);
  const std::vector<MotionPoint> pts{{with_j1(-0.35)}, {with_j1(0.35)}};
  ASSERT_LT(depth_at(p.walls, pts[0].joints), -0.02);
  ASSERT_LT(depth_at(p.walls, pts[1].joints), -0.02);
  double at = 0;
  const double truth = joint_line_depth(p.walls, pts[0].joints, pts[1].joints, 20000, &at);
  ASSERT_NEAR(truth, 0.7971 - 0.78, 0.002);  // the closed form of the arc, TCP and flange alike
  auto tr = make(p, pts);
  TrajError e = TrajError::none;
  int bad = -1;
  EXPECT_FALSE(tr->validate(pts[0].joints, &e, &bad));
  EXPECT_EQ(e, TrajError::wall);
  EXPECT_EQ(bad, 1);
  const WallHit& h = tr->wall_hit();
  EXPECT_EQ(h.point, 1);
  EXPECT_EQ(h.from, 0);
  EXPECT_EQ(h.wall, 0);
  EXPECT_EQ(h.move, uint8_t(MoveType::joint));
  ASSERT_GE(h.watched, 0);
  ASSERT_LT(h.watched, 3);
  {
    // The depth reported is that of the named point at the place named, by forward kinematics.
    const Pose F = kin::fk_flange(kin::KinParams{}, pts[0].joints + h.s * (pts[1].joints - pts[0].joints));
    const Vec3 x = F.p + F.R * p.walls.flange_m[size_t(h.watched)];
    EXPECT_NEAR((p.walls.point_m[0] - x).dot(p.walls.normal[0]), h.depth_m, 1e-12);
  }
  EXPECT_LE(h.depth_m, truth + 1e-9) << "a depth the path really reaches";
  EXPECT_GE(h.depth_m, truth - kWallSampleError_m);
  EXPECT_GE(h.bound_m, truth);
  EXPECT_NEAR(h.s, at, 0.05);
  EXPECT_DOUBLE_EQ(h.allowed_m, 0.005);
  // The text names the point, the move, the wall and the depth.
  const MotionRefusalText t = wall_refusal_text(h, {"front"});
  EXPECT_NE(t.what.find("the joint move from points[0]"), std::string::npos) << t.what;
  EXPECT_NE(t.what.find("behind wall front"), std::string::npos) << t.what;
  EXPECT_NE(t.what.find("deeper than the 5.0 mm"), std::string::npos) << t.what;
  char want[32];
  std::snprintf(want, sizeof want, "%.1f mm at", h.depth_m * 1e3);
  EXPECT_EQ(t.got.rfind(want, 0), 0u) << t.got;
  const MotionRefusalText odd = wall_refusal_text(h, {"fr\nont"});  // a wall name is quoted on one line
  EXPECT_EQ(odd.what.find('\n'), std::string::npos) << odd.what;
  // The same points with the wall 25 mm further out: the arc stays 8 mm in front, accepted.
  p.walls.point_m[0].x() = 0.805;
  auto ok = make(p, pts);
  EXPECT_TRUE(ok->validate(pts[0].joints, &e, &bad)) << traj_error_text(e);
}

TEST(TrajectoryWalls, APointBehindTheWallIsRefusedAtThePoint) {
  // The second point puts the TCP 150 mm further along x than home: 97 mm behind a wall at 0.85 m.
  const Pose tool = tool_025();
  TrajParams p = params(0.5, tool, nullptr);
  p.walls = one_wall(Vec3(0.85, 0, 0), Vec3(-1, 0, 0), 0.018, tool);
  const std::vector<MotionPoint> pts{{home()}, {joints_at(Vec3(0.15, 0, 0), Vec3::Zero(), tool, home())}};
  int who = -1;
  const double truth = depth_at(p.walls, pts[1].joints, &who);
  ASSERT_GT(truth, 0.09);
  auto tr = make(p, pts);
  TrajError e = TrajError::none;
  int bad = -1;
  EXPECT_FALSE(tr->validate(pts[0].joints, &e, &bad));
  EXPECT_EQ(e, TrajError::wall);
  EXPECT_EQ(bad, 1);
  EXPECT_NEAR(tr->wall_hit().depth_m, truth, 1e-9);
  EXPECT_DOUBLE_EQ(tr->wall_hit().s, 1.0);
  const MotionRefusalText t = wall_refusal_text(tr->wall_hit(), {"front"});
  EXPECT_NE(t.what.find("the point puts the "), std::string::npos) << t.what;
}

TEST(TrajectoryWalls, RandomJointMovesAreAcceptedOnlyWhenTheirWholePathIsInside) {
  // Random joint moves and walls of random direction, each placed so that the deepest watched
  // point on the move (brute force: 20001 poses of the forward kinematics) is delta behind the
  // allowed depth, delta in [-2, 2] mm: accepted must mean delta <= 0, and a refusal delta >
  // -kWallSampleError_m (the check is that tight).
  std::mt19937 rng(20261212);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Pose tool = tool_025();
  const kin::KinParams kp;
  int accepted = 0, refused = 0;
  for (int trial = 0; trial < 160; ++trial) {
    Joints q0, q1;
    for (int i = 0; i < 6; ++i) {
      const double lo = std::max(kp.q_min_rad[i], -2.5), hi = std::min(kp.q_max_rad[i], 2.5);
      q0[i] = lo + (hi - lo) * 0.5 * (1.0 + u(rng));
      q1[i] = std::min(hi, std::max(lo, q0[i] + 0.8 * u(rng)));
    }
    const Vec3 n = Vec3(u(rng), u(rng), u(rng)).normalized();
    const double allowed = 0.01;
    const double delta = 0.002 * u(rng);
    PlanWalls w = one_wall(Vec3::Zero(), n, allowed, tool);
    const double m0 = joint_line_depth(w, q0, q1, 20000);  // with the plane through the origin
    w.point_m[0] = (allowed + delta - m0) * n;
    const double truth = joint_line_depth(w, q0, q1, 20000);
    ASSERT_NEAR(truth, allowed + delta, 1e-12);
    TrajParams p = params(0.5, tool, nullptr);
    p.walls = w;
    const std::vector<MotionPoint> pts{{q0}, {q1}};
    auto tr = make(p, pts);
    TrajError e = TrajError::none;
    int bad = -1;
    if (tr->validate(q0, &e, &bad)) {
      ++accepted;
      EXPECT_LE(delta, 1e-9) << "trial " << trial << ": accepted a move " << delta * 1e3 << " mm too deep";
    } else {
      ++refused;
      EXPECT_EQ(e, TrajError::wall) << "trial " << trial;
      EXPECT_GT(delta, -kWallSampleError_m - 1e-9) << "trial " << trial << ": refused a move inside by " << -delta;
      EXPECT_GT(tr->wall_hit().bound_m, allowed) << "trial " << trial;
      const double at_start = depth_at(w, q0);
      if (at_start > allowed) {
        // The first point itself is too deep: refused there, at its own depth.
        EXPECT_EQ(tr->wall_hit().point, 0) << "trial " << trial;
        EXPECT_NEAR(tr->wall_hit().depth_m, at_start, 1e-12) << "trial " << trial;
        continue;
      }
      // The depth reported is one the move reaches, within the check's resolution of the deepest.
      EXPECT_EQ(tr->wall_hit().point, 1) << "trial " << trial;
      EXPECT_LE(tr->wall_hit().depth_m, truth + 1e-9) << "trial " << trial;
      if (truth > allowed) {
        EXPECT_GE(tr->wall_hit().depth_m, truth - kWallSampleError_m - 1e-9) << "trial " << trial;
      }
    }
  }
  EXPECT_GT(accepted, 30);
  EXPECT_GT(refused, 30);
}

TEST(TrajectoryWalls, LinearMovesAreJudgedOnTheirOwnPath) {
  // A straight TCP line 0.2 m along +x with a 0.3 rad turn about y, against walls normal to x
  // placed from the path the robot really takes (closed-form IK along the line, then forward
  // kinematics of every watched point): accepted exactly when it is inside.
  const Pose tool = tool_025();
  const kin::KinParams kp;
  const Joints qa = joints_at(Vec3(-0.1, 0, 0), Vec3::Zero(), tool, home());
  const Joints qb = joints_at(Vec3(0.1, 0, 0), Vec3(0, 0.3, 0), tool, qa);
  PlanWalls w = one_wall(Vec3::Zero(), Vec3(-1, 0, 0), 0.01, tool);
  // The path: TCP p(s) on the line, orientation by slerp, joints by the IK nearest the last ones.
  const Pose Xa = kin::fk(kp, qa, tool), Xb = kin::fk(kp, qb, tool);
  const Quat Qa(Xa.R), Qb(Xb.R);
  double m0 = -1e300;
  Joints seed = qa;
  for (int k = 0; k <= 4000; ++k) {
    const double s = k / 4000.0;
    Pose X;
    X.p = Xa.p + s * (Xb.p - Xa.p);
    X.R = Qa.slerp(s, Qb).toRotationMatrix();
    Joints q;
    ASSERT_EQ(kin::ik_nearest(kp, kin::flange_from_frame(X, tool), seed, Joints::Ones(), q), kin::IkResult::ok);
    seed = q;
    m0 = std::max(m0, depth_at(w, q));
  }
  for (double delta : {-0.003, -0.001, 0.0005, 0.002}) {
    w.point_m[0].x() = -(0.01 + delta - m0);  // depth = (p_w - x).n with n = -x
    TrajParams p = params(0.5, tool, nullptr);
    p.walls = w;
    std::vector<MotionPoint> pts{{qa}, {qb}};
    pts[1].move = MoveType::linear;
    auto tr = make(p, pts);
    TrajError e = TrajError::none;
    int bad = -1;
    const bool ok = tr->validate(qa, &e, &bad);
    EXPECT_EQ(ok, delta <= 0.0) << "delta " << delta << ": " << traj_error_text(e);
    if (!ok) {
      EXPECT_EQ(tr->wall_hit().move, uint8_t(MoveType::linear));
      EXPECT_NEAR(tr->wall_hit().depth_m, 0.01 + delta, kWallSampleError_m);
    }
  }
}

TEST(TrajectoryWalls, PlayedReferencesStayWithinTheAllowedDepthBlendsIncluded) {
  // The blended eight-point program against a wall moved in from far away: while it is accepted,
  // every reference the generator gives (blends included) keeps every watched point within the
  // allowed depth; far from the wall nothing changes (same time, no blend dropped).
  const Pose tool = tool_025();
  SpeedCtx ctx{kin::KinParams{}, tool};
  const std::vector<MotionPoint> pts = eight_points(0.03);
  const TrajParams free_p = params(0.5, tool, &ctx);
  auto free_tr = make(free_p, pts);
  ASSERT_TRUE(free_tr->begin(pts[0].joints, 0, 7));
  const Recording free_run = play_all(*free_tr, 100000);
  ASSERT_TRUE(free_run.finished);
  double deepest = -1e300;  // of the free run against a wall at x = 0 with normal -x
  PlanWalls w = one_wall(Vec3::Zero(), Vec3(-1, 0, 0), 0.018, tool);
  for (const Joints& q : free_run.q) deepest = std::max(deepest, depth_at(w, q));
  int accepted = 0, dropped_blends = 0;
  for (double gap : {0.5, 0.1, 0.05, 0.03, 0.02, 0.01, 0.0, -0.01}) {
    // The wall `gap` in front of the free run's deepest point (negative: the free run crosses it).
    w.point_m[0].x() = -(w.max_depth_m - gap - deepest);
    TrajParams p = free_p;
    p.walls = w;
    auto tr = make(p, pts);
    ASSERT_TRUE(tr->begin(pts[0].joints, 0, 7));
    const Recording r = play_all(*tr, 100000);
    ASSERT_TRUE(r.finished) << "gap " << gap;
    if (r.s.back().error == TrajError::wall) {
      for (const Joints& q : r.q) EXPECT_EQ(q, pts[0].joints) << "refused: nothing moves";
      EXPECT_LE(gap, 0.03) << "refused with the path " << gap * 1e3 << " mm inside";
      continue;
    }
    ++accepted;
    ASSERT_EQ(r.s.back().error, TrajError::none) << traj_error_text(r.s.back().error);
    double d = -1e300;
    for (const Joints& q : r.q) d = std::max(d, depth_at(p.walls, q));
    EXPECT_LE(d, p.walls.max_depth_m) << "gap " << gap;
    dropped_blends += tr->wall_fine_points();
    if (gap >= 0.5) {
      EXPECT_EQ(tr->wall_fine_points(), 0);
      EXPECT_NEAR(r.time_s, free_run.time_s, 0.05) << "far from the wall: the same motion, planned a little later";
    }
  }
  EXPECT_GE(accepted, 4);
  EXPECT_LT(accepted, 8) << "the crossing wall is refused";
  std::printf("[ walls ] %d of 8 placements accepted, %d blends played as fine points\n", accepted, dropped_blends);
}

TEST(TrajectoryWalls, ApproachIntoAWallIsRefusedWithoutMoving) {
  // Both points are well in front of the wall; the robot stands so that the joint move to the
  // first one swings the TCP behind it: the plan is refused before any motion, once.
  const Pose tool = tool_025();
  TrajParams p = params(0.5, tool, nullptr);
  p.walls = one_wall(Vec3(0.78, 0, 0), Vec3(-1, 0, 0), 0.005, tool);
  const std::vector<MotionPoint> pts{{with_j1(0.35)}, {with_j1(0.45)}};
  auto tr = make(p, pts);
  TrajError e = TrajError::none;
  int bad = -1;
  ASSERT_TRUE(tr->validate(pts[0].joints, &e, &bad)) << traj_error_text(e);
  const Joints q_now = with_j1(-0.35);
  ASSERT_TRUE(tr->play(q_now, &e));
  int refusals = 0, steps = 0;
  TrajSample s;
  for (; steps < 1000 && !s.done; ++steps) {
    s = tr->step(kDt);
    EXPECT_EQ(s.q, q_now);
    EXPECT_TRUE(s.dq.isZero(0.0));
    refusals += s.refused ? 1 : 0;
  }
  EXPECT_TRUE(s.done);
  EXPECT_EQ(refusals, 1);
  EXPECT_EQ(s.error, TrajError::wall);
  EXPECT_EQ(tr->wall_hit().from, -1);
  EXPECT_EQ(tr->wall_hit().point, 0);
  EXPECT_FALSE(tr->active());
  EXPECT_LT(steps, 20) << "found by planning, a few cycles";
  const MotionRefusalText t = wall_refusal_text(tr->wall_hit(), {"front"});
  EXPECT_NE(t.what.find("from where the robot stands"), std::string::npos) << t.what;
  // From a pose beside the first point the same program plays.
  ASSERT_TRUE(tr->play(with_j1(0.3), &e));
  const Recording r = play_all(*tr, 100000);
  EXPECT_TRUE(r.finished);
  EXPECT_EQ(r.s.back().error, TrajError::none);
  EXPECT_EQ(r.q.back(), pts[1].joints);
}

TEST(TrajectoryWalls, WallCheckInRealTimeCallsDoesNotTouchTheHeap) {
#if WTP_TRAJ_COUNT_MALLOC
  const Pose tool = tool_025();
  TrajParams p = params(0.5, tool, nullptr);
  p.walls = one_wall(Vec3(0.805, 0, 0), Vec3(-1, 0, 0), 0.005, tool);  // near: intervals are halved
  const std::vector<MotionPoint> pts{{with_j1(-0.35)}, {with_j1(0.35)}, {with_j1(-0.2)}};
  auto tr = make(p, pts);
  g_allocs = 0;
  g_counting = true;
  bool ok = tr->begin(pts[0].joints, 0, 2);
  bool done = false;
  int steps = 0;
  for (; steps < 100000 && !done; ++steps) done = tr->step(kDt).done;
  ok = ok && tr->play(with_j1(0.8));  // the approach passes near the wall: intervals halved again
  for (int k = 0; k < 100000 && tr->active(); ++k) tr->step(kDt);
  g_counting = false;
  EXPECT_TRUE(ok);
  EXPECT_TRUE(done);
  EXPECT_EQ(g_allocs, 0) << "over " << steps << " steps";
#else
  GTEST_SKIP() << "malloc belongs to the sanitizer in this build";
#endif
}

TEST(Trajectory, DegenerateFieldsAreRefused) {
  Trajectory tr;
  ASSERT_TRUE(tr.configure(TrajParams{}));
  TrajError e = TrajError::none;
  int bad = -1;
  struct Case {
    double speed, blend, dwell;
    bool ok;
  };
  for (const Case& c : {Case{1e-300, -1, 0, false}, Case{0.0009, -1, 0, false}, Case{0.001, -1, 0, true},
                        Case{0, 1e-4, 0, false}, Case{0, 0, 0, true}, Case{0, 0.001, 0, true},
                        Case{0, -1, 1e-6, false}, Case{0, -1, 0.01, true}}) {
    std::vector<MotionPoint> pts(2);
    pts[0].joints = pts[1].joints = home();
    pts[1].speed_mps = c.speed;
    pts[1].blend_m = c.blend;
    pts[1].dwell_s = c.dwell;
    EXPECT_EQ(tr.load(pts.data(), 2, &e, &bad), c.ok) << c.speed << " " << c.blend << " " << c.dwell;
    if (!c.ok) {
      EXPECT_EQ(e, TrajError::bad_field);
      EXPECT_EQ(bad, 1);
    }
    ASSERT_TRUE(tr.load(pts.data(), 1));
    EXPECT_EQ(tr.append(pts[1]), c.ok);
  }
}

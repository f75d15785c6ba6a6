// The force loop of force-controlled playback (wtp/program/force.hpp): the
// admittance against a spring plant simulated here with a pure delay, its
// ramps, the stiffness it adapts its damping to, the search limit, the return
// to the path, and the offset along tool z in joint space.
#include <gtest/gtest.h>

#include <cmath>
#include <deque>

#include "wtp/kin/kin.hpp"
#include "wtp/program/force.hpp"

using namespace wtp;

namespace {

constexpr double kDt = 0.002;

// A surface at depth `gap` beyond the path (m), stiffness k, seen through a pure delay of
// `delay` cycles of the offset (the arm's lag): f = k max(0, z(t - delay) - gap).
struct Plant {
  double k = 20000.0, gap = 0.0;
  std::deque<double> z;
  explicit Plant(double k_, double gap_, int delay) : k(k_), gap(gap_), z(size_t(delay), 0.0) {}
  double force(double z_now) {
    z.push_back(z_now);
    const double zd = z.front();
    z.pop_front();
    return k * std::max(0.0, zd - gap);
  }
};

struct Trace {
  double peak = 0, last = 0, t_settle = -1;
  bool lost = false;
};

// Runs `n` cycles at target F with the path on the point; records the force.
Trace press(force::ForceState& s, const force::ForceParams& p, Plant& pl, double F, int n) {
  Trace tr;
  double f = 0.0;
  for (int i = 0; i < n; ++i) {
    force::ForceInput in;
    in.target_n = F;
    in.f_n = f;
    in.on_point = true;
    force::step(p, in, kDt, s);
    f = pl.force(s.z_m);
    tr.peak = std::max(tr.peak, f);
    if (std::fabs(f - F) > 1.0) tr.t_settle = -1;
    else if (tr.t_settle < 0) tr.t_settle = i * kDt;
    tr.lost = tr.lost || s.lost;
  }
  tr.last = f;
  return tr;
}

}  // namespace

TEST(ForceLoop, HoldsFifteenNewtonsWithoutOvershootAcrossStiffness) {
  const force::ForceParams p;
  for (double k : {2000.0, 20000.0, 200000.0}) {
    SCOPED_TRACE(k);
    force::ForceState s;
    Plant pl(k, 0.0, 10);  // 20 ms delay
    const Trace tr = press(s, p, pl, 15.0, 2000);
    EXPECT_NEAR(tr.last, 15.0, 0.01);
    EXPECT_LE(tr.peak, 1.2 * 15.0);
    EXPECT_FALSE(tr.lost);
    // At steady state the offset is the surface's depth F / k (the closed form of the spring).
    EXPECT_NEAR(s.z_m, 15.0 / k, 1e-3 * 15.0 / k + 1e-7);
    // The damping came down to the measured stiffness: loop gain k / D = bandwidth.
    EXPECT_NEAR(k / force::damping(p, s), p.bandwidth_rps, 0.2 * p.bandwidth_rps);
  }
}

TEST(ForceLoop, DampingStartsAtTheStiffestSurface) {
  const force::ForceParams p;
  force::ForceState s;
  EXPECT_DOUBLE_EQ(force::damping(p, s), p.stiffness_max_npm / p.bandwidth_rps);
  s.k_npm = 10.0;  // below the softest surface: clamped
  EXPECT_DOUBLE_EQ(force::damping(p, s), p.stiffness_min_npm / p.bandwidth_rps);
}

TEST(ForceLoop, ReferenceRampsInOverTheRampTime) {
  force::ForceParams p;
  force::ForceState s;
  force::ForceInput in;
  in.target_n = 10.0;
  in.f_n = 5.0;  // touching
  force::step(p, in, kDt, s);
  EXPECT_TRUE(s.touched);
  EXPECT_NEAR(s.f_ref_n, 10.0 * kDt / p.ramp_s, 1e-12);
  for (int i = 0; i < int(p.ramp_s / kDt) + 5; ++i) force::step(p, in, kDt, s);
  EXPECT_DOUBLE_EQ(s.f_ref_n, 10.0);
}

TEST(ForceLoop, NoSearchBeforeTheTouchOrThePoint) {
  const force::ForceParams p;
  force::ForceState s;
  force::ForceInput in;
  in.target_n = 15.0;
  for (int i = 0; i < 500; ++i) force::step(p, in, kDt, s);
  EXPECT_EQ(s.z_m, 0.0);  // the path moves towards the point; nothing is added yet
  EXPECT_EQ(s.f_ref_n, 0.0);
  in.on_point = true;  // on the point: the search starts at search_speed (after the ramp)
  for (int i = 0; i < 500; ++i) force::step(p, in, kDt, s);
  EXPECT_NEAR(s.z_m, p.search_speed_mps * (500 * kDt - p.ramp_s / 2), 2e-5);
}

TEST(ForceLoop, NoContactWithinTheSearchIsLost) {
  force::ForceParams p;
  p.search_m = 0.01;
  force::ForceState s;
  Plant pl(20000.0, 0.03, 10);  // 30 mm beyond: never reached
  const Trace tr = press(s, p, pl, 15.0, int((p.search_m / p.search_speed_mps + 1.0) / kDt));
  EXPECT_TRUE(tr.lost);
  EXPECT_NEAR(s.z_m, p.search_m, 1e-12);  // never beyond force_search
  // A table 5 mm beyond is found within the search.
  force::ForceState s2;
  Plant near(20000.0, 0.005, 10);
  const Trace t2 = press(s2, p, near, 15.0, int(5.0 / kDt));
  EXPECT_FALSE(t2.lost);
  EXPECT_NEAR(t2.last, 15.0, 0.05);
}

TEST(ForceLoop, ASurfaceThatEndsIsLostAfterTheSearchDistance) {
  force::ForceParams p;
  force::ForceState s;
  Plant pl(20000.0, 0.0, 10);
  press(s, p, pl, 15.0, 1000);
  ASSERT_TRUE(s.touched);
  pl.gap = 1.0;  // the surface is gone
  const double z0 = s.z_m;
  const Trace tr = press(s, p, pl, 15.0, 2000);
  EXPECT_TRUE(tr.lost);
  EXPECT_LE(s.z_m, p.search_m + 1e-12);
  EXPECT_GT(s.z_m, z0);
}

TEST(ForceLoop, ReleaseRampsDownThenReturnsToThePath) {
  const force::ForceParams p;
  force::ForceState s;
  Plant pl(20000.0, 0.0, 10);
  press(s, p, pl, 15.0, 1000);
  double f = pl.force(s.z_m), prev_f = f;
  double max_step = 0;
  int i = 0;
  for (; i < 2000 && force::active(s); ++i) {
    force::ForceInput in;
    in.f_n = f;  // target 0: release
    force::step(p, in, kDt, s);
    f = pl.force(s.z_m);
    max_step = std::max(max_step, std::fabs(f - prev_f));
    prev_f = f;
  }
  EXPECT_FALSE(force::active(s));
  EXPECT_EQ(s.z_m, 0.0);
  for (int k = 0; k < 10; ++k) f = pl.force(s.z_m);  // the arm's lag catches up
  EXPECT_EQ(f, 0.0);
  // Smooth: the force falls by at most what the ramp takes per cycle, with margin for the lag.
  EXPECT_LE(max_step, 2.0 * 15.0 * kDt / p.ramp_s);
  EXPECT_LT(i * kDt, 1.0);
}

TEST(ForceOffset, MovesTheTcpAlongItsZAxisOnly) {
  const kin::KinParams kp;
  const Pose tool{Vec3(0, 0, 0.25), Mat3::Identity()};
  const Joints q = kin::make_joints(0.1, 0.2, -1.4, 0.1, 1.3, 0.2);
  const Joints dq = Joints::Zero();
  Joints q1, dq1;
  Mat6 J_tcp;
  const Pose tcp = kin::jacobian(kp, q, tool, J_tcp);
  ASSERT_TRUE(force::offset_along_tool_z(kp, tool, q, dq, tcp, J_tcp, 0.01, 0.005, q1, dq1));
  const Pose a = kin::fk(kp, q, tool), b = kin::fk(kp, q1, tool);
  EXPECT_LT((b.p - (a.p + 0.01 * a.R.col(2))).norm(), 1e-7);  // 10 mm along tool z, the rest within 0.1 um
  EXPECT_LT(Eigen::AngleAxisd(a.R.transpose() * b.R).angle(), 1e-7);
  Mat6 J;
  kin::jacobian(kp, q, tool, J);
  const Vec6 v = J * dq1;
  EXPECT_LT((v.head<3>() - 0.005 * a.R.col(2)).norm(), 1e-9);
  EXPECT_LT(v.tail<3>().norm(), 1e-9);
}

TEST(ForceOffset, RefusesAtASingularity) {
  const kin::KinParams kp;
  const Pose tool{Vec3(0, 0, 0.25), Mat3::Identity()};
  const Joints q = kin::make_joints(0.1, 0.2, -1.4, 0.1, 0.0, 0.2);  // J5 = 0: wrist singular
  Joints q1 = Joints::Constant(7.0), dq1 = Joints::Constant(7.0);
  Mat6 J_tcp;
  const Pose tcp = kin::jacobian(kp, q, tool, J_tcp);
  EXPECT_FALSE(force::offset_along_tool_z(kp, tool, q, Joints::Zero(), tcp, J_tcp, 0.01, 0.0, q1, dq1));
  EXPECT_EQ(q1, Joints::Constant(7.0));
}

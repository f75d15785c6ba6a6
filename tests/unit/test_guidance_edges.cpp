// The edges of guiding (include/wtp/guidance/edges.hpp, board/robot.md "Edges").
// Expected values are computed here independently of src/guidance/edges.cpp:
// the distances e(q) from the DH frames of the forward kinematics, their rates
// by finite differences of e along a joint motion whose twist at P comes from
// finite differences of the forward kinematics, the braking bound in closed
// form; the closed-loop cases run the guiding cycle itself and judge the joints
// it produced.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "wtp/guidance/cycle.hpp"
#include "wtp/guidance/edges.hpp"

namespace wtp {
namespace {

using guidance::Edge;
using guidance::EdgeParams;
using guidance::EdgeSet;

constexpr double kDeg = kPi / 180.0;
constexpr double kDt = 0.002;

Pose flange_T_P() {
  Pose p;
  p.p = Vec3(0, 0, 0.10);
  return p;
}

// e of every edge at q, from the DH frames (independent of the edges' own code).
double e_reach(const kin::KinParams& kp, const Joints& q) {
  std::array<Pose, 7> f;
  kin::fk_frames(kp, q, f);
  double best = 0;
  // Full stretch by a scan of J3 (the distance depends on J3 only).
  for (double q3 = -3.0; q3 <= 0.0; q3 += 1e-4) {
    std::array<Pose, 7> g;
    Joints qq = q;
    qq[2] = q3;
    kin::fk_frames(kp, qq, g);
    best = std::max(best, (g[4].p - g[1].p).norm());
  }
  return best - (f[4].p - f[1].p).norm();
}
double e_shoulder(const kin::KinParams& kp, const Joints& q) {
  std::array<Pose, 7> f;
  kin::fk_frames(kp, q, f);
  return std::sqrt(f[4].p.x() * f[4].p.x() + f[4].p.y() * f[4].p.y());
}

// The linearisation the inverse kinematics keeps at q (one step to a target at rest there).
kin::IkLinearisation linearise(const kin::IkParams& ip, const Joints& q) {
  kin::IkState st;
  kin::ik_reset(st, q);
  kin::IkInputs in;
  in.q_prev_rad = q;
  in.target = kin::fk_flange(ip.kin, q);
  in.keep_linearisation = true;
  kin::IkOutputs out;
  kin::ik_step(ip, in, st, out);
  return st.lin;
}

// P's twist [v; w] for the joint motion dq (finite differences of the forward kinematics).
Vec6 twist_P(const kin::KinParams& kp, const Joints& q, const Joints& dq) {
  const double h = 1e-6;
  const Pose a = kin::fk(kp, q, flange_T_P()), b = kin::fk(kp, q + h * dq, flange_T_P());
  Vec6 t;
  t.head<3>() = (b.p - a.p) / h;
  const Eigen::AngleAxisd aa(Mat3(b.R * a.R.transpose()));
  t.tail<3>() = aa.axis() * aa.angle() / h;
  return t;
}

const guidance::EdgeConstraint* find(const EdgeSet& es, Edge e) {
  for (int i = 0; i < es.n; ++i)
    if (es.c[size_t(i)].edge == e) return &es.c[size_t(i)];
  return nullptr;
}

EdgeSet edges_at(const EdgeParams& p, const kin::IkParams& ip, const Joints& q) {
  EdgeSet es;
  guidance::find_edges(p, ip.kin, linearise(ip, q), q, flange_T_P(), kDt, es);
  return es;
}

TEST(EdgeGeometry, FullReachIsTheLargestDistanceOfTheWristCentre) {
  const kin::KinParams kp;
  const Joints q = kin::make_joints(0, 0, -1.0, 0, 1.0, 0);
  const double full = e_reach(kp, q) + [&] {
    std::array<Pose, 7> f;
    kin::fk_frames(kp, q, f);
    return (f[4].p - f[1].p).norm();
  }();
  EXPECT_NEAR(guidance::full_reach_m(kp), full, 1e-6);
  EdgeParams p;
  const double def = p.full_reach_m;
  guidance::edge_geometry(kp, p);
  EXPECT_NEAR(p.full_reach_m, def, 1e-12);  // the defaults are the Smart SiX's
}

TEST(FindEdges, FarFromEveryEdgeNoneAndLaterCyclesSkipped) {
  const kin::IkParams ip;
  EdgeParams p;
  const Joints q = kin::make_joints(0, 0, -kPi / 2, 0, kPi / 2, 0);
  EdgeSet es = edges_at(p, ip, q);
  EXPECT_EQ(es.n, 0);
  EXPECT_EQ(es.nearest, Edge::none);
  // The reach is 0.36 m away; the wrist centre moves at most wrist_speed_max: the skipped
  // cycles stay within what that speed needs to reach the reach zone.
  const double away = e_reach(ip.kin, q) - p.reach_stop_m - p.reach_zone_m;
  ASSERT_GT(es.skip, 0);
  EXPECT_LE((es.skip + 1) * kDt * p.wrist_speed_max_mps, away);
}

TEST(FindEdges, JointLimitDepthAndRate) {
  const kin::IkParams ip;
  EdgeParams p;
  p.joint_stop_rad = 3 * kDeg;
  // J1 4 deg short of its stop line (10 deg zone), J2 far.
  const Joints q = kin::make_joints(170 * kDeg - 7 * kDeg, 0.2, -1.4, 0.3, 1.2, 0.1);
  const EdgeSet es = edges_at(p, ip, q);
  const guidance::EdgeConstraint* c = find(es, Edge::joint1);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(es.nearest, Edge::joint1);
  EXPECT_NEAR(c->margin, 4 * kDeg, 1e-12);
  // de/dt = -dq1 (towards the upper limit e falls) for any joint motion, through P's twist.
  const Joints dqs[] = {kin::make_joints(1, 0, 0, 0, 0, 0), kin::make_joints(0.3, -0.5, 0.2, 1, -0.4, 0.7)};
  for (const Joints& dq : dqs) EXPECT_NEAR(c->h.dot(twist_P(ip.kin, q, dq)), -dq[0], 1e-4);
  // The depth in metres: (zone - margin) / |h| in the metric of L.
  const double hn = std::sqrt(c->h.head<3>().squaredNorm() + c->h.tail<3>().squaredNorm() / 0.01);
  EXPECT_NEAR(es.nearest_depth_m, (p.joint_zone_rad - 4 * kDeg) / hn, 1e-9);
}

TEST(FindEdges, ReachShoulderAndWristRatesMatchTheirDistances) {
  const kin::IkParams ip;
  const EdgeParams p;
  struct Case {
    Edge edge;
    Joints q;
  };
  const Case cases[] = {
      {Edge::reach, kin::make_joints(0.3, 0.4, -0.62, 0.2, 1.0, 0.1)},
      {Edge::shoulder, kin::make_joints(0.3, -0.70, -1.0, 0.2, 1.0, 0.1)},
      {Edge::wrist, kin::make_joints(0.3, 0.1, -1.5, 0.4, 0.28, 0.1)},
  };
  const Joints dq = kin::make_joints(0.2, -0.3, 0.4, 0.5, -0.6, 0.3);
  for (const Case& k : cases) {
    const EdgeSet es = edges_at(p, ip, k.q);
    const guidance::EdgeConstraint* c = find(es, k.edge);
    ASSERT_NE(c, nullptr) << guidance::to_string(k.edge);
    double e0 = 0, e1 = 0, stop = 0;
    const double h = 1e-6;
    if (k.edge == Edge::reach) {
      e0 = e_reach(ip.kin, k.q), e1 = e_reach(ip.kin, k.q + h * dq), stop = p.reach_stop_m;
    } else if (k.edge == Edge::shoulder) {
      e0 = e_shoulder(ip.kin, k.q), e1 = e_shoulder(ip.kin, k.q + h * dq), stop = p.shoulder_stop_m;
    } else {
      e0 = std::fabs(k.q[4]), e1 = std::fabs(k.q[4] + h * dq[4]), stop = p.wrist_stop_rad;
    }
    EXPECT_NEAR(c->margin, e0 - stop, 2e-5) << guidance::to_string(k.edge);
    EXPECT_NEAR(c->h.dot(twist_P(ip.kin, k.q, dq)), (e1 - e0) / h, 2e-3 * (1 + std::fabs((e1 - e0) / h)))
        << guidance::to_string(k.edge);
  }
}

TEST(BrakeIntoEdges, RateIntoTheEdgeHeldUnderTheEnvelopeAlongItFree) {
  EdgeSet es;
  es.n = 1;
  guidance::EdgeConstraint& c = es.c[0];
  c.edge = Edge::reach;
  c.margin = 0.01;
  c.zone = 0.025;
  c.h << -1, 0, 0, 0, 0, 0;  // moving P along +x eats the edge
  c.h_norm = 1;
  c.brake = 1.0;
  const guidance::Subspace all;
  Vec3 v(0.25, 0.1, 0), w(0, 0, 0.3);
  EXPECT_TRUE(guidance::brake_into_edges(es, all, kDt, v, w));
  // Closed form of the discrete bound: v dt / 2 + v^2 / (2 a) = d.
  const double a = 1.0, d = 0.01, hh = 0.5 * a * kDt;
  const double vb = -hh + std::sqrt(hh * hh + 2 * a * d);
  EXPECT_NEAR(v.x(), vb, 1e-12);
  EXPECT_DOUBLE_EQ(v.y(), 0.1);   // along the edge: untouched
  EXPECT_DOUBLE_EQ(w.z(), 0.3);
  // Away from the edge: untouched.
  Vec3 v2(-0.2, 0, 0), w2 = Vec3::Zero();
  EXPECT_FALSE(guidance::brake_into_edges(es, all, kDt, v2, w2));
  EXPECT_DOUBLE_EQ(v2.x(), -0.2);
  // At the stop line nothing more goes in.
  c.margin = 0;
  Vec3 v3(0.1, 0, 0), w3 = Vec3::Zero();
  guidance::brake_into_edges(es, all, kDt, v3, w3);
  EXPECT_LE(v3.x(), 1e-15);
}

TEST(EdgeWrench, SpringAlongTheGradientNeverPulling) {
  EdgeParams p;
  EdgeSet es;
  es.n = 1;
  guidance::EdgeConstraint& c = es.c[0];
  c.margin = 0.005;
  c.zone = 0.025;
  c.h << 0, 0, -1, 0, 0, 0;  // up eats the edge: the spring pushes down
  c.h_norm = 1;
  Vec3 f = Vec3::Zero(), tau = Vec3::Zero();
  const double fm = guidance::edge_wrench(p, es, 50, 20, kDt, Vec3::Zero(), Vec3::Zero(), f, tau);
  EXPECT_NEAR(fm, p.stiffness_npm * 0.02, 1e-9);
  EXPECT_NEAR(f.z(), -p.stiffness_npm * 0.02, 1e-9);
  EXPECT_NEAR(f.head<2>().norm() + tau.norm(), 0, 1e-12);
  // Moving in at 0.05 m/s adds the damper; moving out fast the force ends at 0, never pulling.
  f.setZero();
  guidance::edge_wrench(p, es, 50, 20, kDt, Vec3(0, 0, 0.05), Vec3::Zero(), f, tau);
  EXPECT_NEAR(f.z(), -(p.stiffness_npm * 0.02 + p.damping_nspm * 0.05), 1e-9);
  f.setZero();
  guidance::edge_wrench(p, es, 50, 20, kDt, Vec3(0, 0, -1.0), Vec3::Zero(), f, tau);
  EXPECT_EQ(f.z(), 0.0);
  // A light tool: the damper is held to what its explicit step keeps stable (D dt / m <= 0.5)
  f.setZero();
  guidance::edge_wrench(p, es, 0.5, 20, kDt, Vec3(0, 0, 0.05), Vec3::Zero(), f, tau);
  // ... and to critical damping with the spring (2 sqrt(K m)).
  EXPECT_NEAR(-f.z(), p.stiffness_npm * 0.02 + std::min(0.5 * 0.5 / kDt, 2 * std::sqrt(p.stiffness_npm * 0.5)) * 0.05,
              1e-9);
}

// The guiding cycle alone (the arm follows its references exactly) pushed with a constant wrench.
struct PushRun {
  double min_margin = 1e9;  // of the edge pushed, e-units
  double max_acc_ratio = 0; // max |ddq_i| / ddq_max_i
  double t_meet = -1;       // first cycle in the zone
  double v_end = 0;         // P's speed at the end, m/s
  bool ik_failed = false;
  Joints q_end = Joints::Zero();
  Joints dq_end = Joints::Zero();
};

PushRun push(const Joints& q0, const Vec3& f, const Vec3& tau, double dur, Edge edge, const Vec3& f2 = Vec3::Zero(),
         double t2 = 1e9) {
  guidance::CycleParams p;
  p.flange_T_P = flange_T_P();
  p.adm.frames.grasp.p = Vec3(0, 0, 0.10);
  p.adm.frames.tcp.p = Vec3(0, 0, 0.15);
  p.ik.limit_margin_rad = 2 * kDeg;
  p.edges.joint_stop_rad = 3 * kDeg;
  p.stability = control::make_stability(control::StabilitySpec{}, kDt);
  guidance::CycleState s;
  guidance::init(p, control::ExactToolParams{}, s);
  guidance::seed(q0, s);
  Joints q = q0, dq = Joints::Zero();
  PushRun r;
  for (int k = 0; k * kDt < dur; ++k) {
    const double t = k * kDt;
    guidance::CycleInputs in;
    in.force_w_n = t < t2 ? f : f2;
    in.torque_w_nm = t < t2 ? tau : Vec3::Zero();
    in.q_prev_rad = q;
    in.dq_prev_radps = dq;
    guidance::CycleOutputs o;
    guidance::step(p, in, kDt, s, o);
    r.ik_failed = r.ik_failed || o.ik_failed;
    r.max_acc_ratio = std::max(r.max_acc_ratio,
                               ((o.dq_rad - dq) / kDt).cwiseAbs().cwiseQuotient(p.ik.kin.ddq_max_radps2).maxCoeff());
    q = o.q_rad;
    dq = o.dq_rad;
    if (o.off_target) guidance::follow_arm(p, kin::fk_flange(p.ik.kin, q), 1.0, s);
    const guidance::EdgeConstraint* c = find(s.edges, edge);
    if (c) {
      if (r.t_meet < 0) r.t_meet = t;
      r.min_margin = std::min(r.min_margin, c->margin);
    }
  }
  r.v_end = s.tool.v_P_mps.norm();
  r.q_end = q;
  r.dq_end = dq;
  return r;
}

TEST(EdgesClosedLoop, PushIntoTheReachRestsAtTheStopLine) {
  const Joints q0 = kin::make_joints(0, 0, -kPi / 2, 0, kPi / 2, 0);
  const kin::KinParams kp;
  // Forward, along the stretch: at rest at the edge, never past it.
  const PushRun r = push(q0, Vec3(30, 0, 0), Vec3::Zero(), 6.0, Edge::reach);
  ASSERT_GE(r.t_meet, 0);
  EXPECT_FALSE(r.ik_failed);
  EXPECT_GT(e_reach(kp, r.q_end), 0.02 - 1e-4);  // the stop line, 0.02 m short of full stretch
  EXPECT_GT(r.min_margin, -1e-4);
  EXPECT_LE(r.max_acc_ratio, 1.0 + 1e-9);
}

TEST(EdgesClosedLoop, PushIntoAJointLimitRestsAndPullsBackFreely) {
  const kin::KinParams kp;
  // J1 at 150 deg, pushed sideways (turning J1 up): the stop line is 167 deg.
  const double q1 = 150 * kDeg;
  const Joints q0 = kin::make_joints(q1, 0, -kPi / 2, 0, kPi / 2, 0);
  const Vec3 tangent(std::sin(q1), -std::cos(q1), 0);  // P moves so for +J1 (the base turned by pi about x)
  const PushRun r = push(q0, 30 * tangent, Vec3::Zero(), 4.0, Edge::joint1);
  ASSERT_GE(r.t_meet, 0);
  EXPECT_FALSE(r.ik_failed);
  EXPECT_LE(r.q_end[0], 167 * kDeg + 1e-4);
  EXPECT_GT(r.q_end[0], 160 * kDeg);
  // What is left of the push slides along the edge (J2, J3), as a wall lets it, here into the
  // shoulder's zone too: J1 stays inside its zone, short of the stop line (the joint-space mode is
  // the one that rests at a joint limit: test_guidance_joint, experiment h).
  EXPECT_GT(r.q_end[0], 157 * kDeg);
  EXPECT_LE(r.max_acc_ratio, 1.0 + 1e-9);
  // Then pulled back: at least 40 mm in 2 s.
  const PushRun b = push(q0, 30 * tangent, Vec3::Zero(), 6.0, Edge::joint1, -30 * tangent, 4.0);
  const Pose at = kin::fk(kp, r.q_end, flange_T_P()), back = kin::fk(kp, b.q_end, flange_T_P());
  EXPECT_GT((at.p - back.p).norm(), 0.04);
}

TEST(EdgesClosedLoop, TwistIntoTheWristSingularityStopsAtTenDegrees) {
  // Tool pointing down, J5 at 40 deg; a torque about y tilts it towards J5 = 0.
  const Joints q0 = kin::make_joints(0, 0.3, -1.9, 0, 40 * kDeg, 0);
  const PushRun r = push(q0, Vec3::Zero(), Vec3(0, -2.0, 0), 5.0, Edge::wrist);
  ASSERT_GE(r.t_meet, 0);
  EXPECT_FALSE(r.ik_failed);
  EXPECT_GT(std::fabs(r.q_end[4]), 10 * kDeg - 1e-3);
  EXPECT_LT(std::fabs(r.q_end[4]), 20 * kDeg);  // inside the zone (10 .. 20 deg): its spring holds the push
  EXPECT_GT(r.min_margin, -1e-3);
  EXPECT_LE(r.max_acc_ratio, 1.0 + 1e-9);
}

}  // namespace
}  // namespace wtp

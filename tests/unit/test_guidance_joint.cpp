// Joint-space guiding (src/guidance/joint.cpp, config/guidance.md
// "Joint-space modes"): the guiding cycle in a mode with space: joint, on
// the virtual clock, the references it returns fed back as the next cycle's
// (a perfect position loop). Expected values come from outside the code under
// test: the joint torques from the virtual work of the force at P (finite
// differences of the forward kinematics), the steady joint speed tau / D,
// point speeds from the forward kinematics of consecutive references.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "wtp/guidance/cycle.hpp"

namespace wtp {
namespace {

constexpr double kDeg = kPi / 180.0;
constexpr double kDt = 0.002;

Pose flange_T_P() {
  Pose p;
  p.p = Vec3(0, 0, 0.10);
  return p;
}

guidance::Mode joint_mode(guidance::AxisMask free) {
  guidance::Mode m;
  m.joint_space = true;
  m.free = free;
  m.max_speed_mps = 0.25;
  return m;
}

guidance::CycleParams params(const guidance::Mode* modes, int n) {
  guidance::CycleParams p;
  p.flange_T_P = flange_T_P();
  p.adm.frames.grasp.p = Vec3(0, 0, 0.10);
  p.adm.frames.tcp.p = Vec3(0, 0, 0.15);
  p.adm.max_tcp_speed_mps = 0.225;  // the tool's governor keeps 10 % below the limit
  p.ik.limit_margin_rad = 2 * kDeg;
  p.edges.joint_stop_rad = 3 * kDeg;
  p.stability = control::make_stability(control::StabilitySpec{}, kDt);
  p.modes.count = n;
  for (int i = 0; i < n; ++i) p.modes.mode[size_t(i)] = modes[i];
  return p;
}

// The joint torques of a force f at P by virtual work: tau_i = f . dP/dq_i (central differences).
Joints virtual_work(const Joints& q, const Vec3& f) {
  const kin::KinParams kp;
  Joints tau;
  for (int i = 0; i < 6; ++i) {
    Joints a = q, b = q;
    a[i] += 1e-6;
    b[i] -= 1e-6;
    tau[i] = f.dot((kin::fk(kp, a, flange_T_P()).p - kin::fk(kp, b, flange_T_P()).p) / 2e-6);
  }
  return tau;
}

struct JointRun {
  Joints q_end = Joints::Zero(), dq_end = Joints::Zero();
  double max_moved_locked = 0;   // largest change of a locked joint, rad
  double max_acc_ratio = 0;      // largest |ddq| / ddq_max
  double max_point_speed = 0;    // largest speed of P, flange or TCP, m/s
  double max_edge_force = 0;     // N
  double min_q5 = 1e9;           // least |J5|, rad
  bool fault = false;            // ik_failed, joint_limit or non_finite
  guidance::Edge last_edge = guidance::Edge::none;
};

struct Push {
  Vec3 f = Vec3::Zero(), tau = Vec3::Zero();
  double until_s = 1e9;          // then f2
  Vec3 f2 = Vec3::Zero();
};

JointRun run(const guidance::CycleParams& p, const Joints& q0, const Push& push, double dur, guidance::AxisMask locked,
        int switch_at = -1, Joints* q_switch = nullptr, Joints* dq_switch = nullptr) {
  const kin::KinParams kp;
  guidance::CycleState s;
  guidance::init(p, control::ExactToolParams{}, s);
  guidance::seed(q0, s);
  Joints q = q0, dq = Joints::Zero(), q_locked = q0;
  JointRun r;
  for (int k = 0; k * kDt < dur; ++k) {
    if (std::getenv("JOINT_TRACE") && k % 50 == 0) std::printf("t %.2f q %s dq %.3f %.3f %.3f e %s\n", k * kDt, "", dq[0], dq[1], dq[2], guidance::to_string(s.edge));
    const double t = k * kDt;
    if (k == switch_at) {
      guidance::select_next_mode(p, s);
      if (q_switch) *q_switch = q;
      if (dq_switch) *dq_switch = dq;
    }
    if (k == switch_at + 500) q_locked = q;
    guidance::CycleInputs in;
    in.force_w_n = t < push.until_s ? push.f : push.f2;
    in.torque_w_nm = t < push.until_s ? push.tau : Vec3::Zero();
    in.q_prev_rad = q;
    in.dq_prev_radps = dq;
    guidance::CycleOutputs o;
    guidance::step(p, in, kDt, s, o);
    r.fault = r.fault || o.ik_failed || o.joint_limit || o.non_finite;
    r.max_acc_ratio = std::max(r.max_acc_ratio, ((o.dq_rad - dq) / kDt).cwiseAbs().cwiseQuotient(kp.ddq_max_radps2).maxCoeff());
    for (const Vec3& off : {Vec3(0, 0, 0.10), Vec3(0, 0, 0), Vec3(0, 0, 0.25)}) {  // P, flange, TCP (0.15 m past P)
      Pose o_off;
      o_off.p = off;
      r.max_point_speed =
          std::max(r.max_point_speed, (kin::fk(kp, o.q_rad, o_off).p - kin::fk(kp, q, o_off).p).norm() / kDt);
    }
    if (switch_at < 0 || k >= switch_at + 500)  // a switch's locked joints have come to rest by then
      for (int i = 0; i < 6; ++i)
        if (locked & (1u << i)) r.max_moved_locked = std::max(r.max_moved_locked, std::fabs(o.q_rad[i] - q_locked[i]));
    r.max_edge_force = std::max(r.max_edge_force, s.edge_force_n);
    r.min_q5 = std::min(r.min_q5, std::fabs(o.q_rad[4]));
    if (s.edge != guidance::Edge::none) r.last_edge = s.edge;
    q = o.q_rad;
    dq = o.dq_rad;
  }
  r.q_end = q;
  r.dq_end = dq;
  return r;
}

const Joints kReady = kin::make_joints(0, 0, -kPi / 2, 0, kPi / 2, 0);

TEST(JointGuiding, OneJointFreeTheOthersDoNotMoveAndItsSpeedIsTauOverD) {
  const guidance::Mode m = joint_mode(0x01);  // J1 only
  const guidance::CycleParams p = params(&m, 1);
  Push push;
  push.f = Vec3(0, 4, 0);  // sideways at P: a torque about axis 1
  const JointRun r = run(p, kReady, push, 2.0, 0x3e);
  EXPECT_FALSE(r.fault);
  EXPECT_LT(r.max_moved_locked, 1e-6);
  EXPECT_EQ(r.max_moved_locked, 0.0);  // to the bit: a locked joint's reference is the one sent
  // Steady state: dq1 = tau1 / D1 with tau1 by virtual work at the end pose.
  const double tau1 = virtual_work(r.q_end, push.f)[0];
  ASSERT_GT(std::fabs(tau1), 1.0);
  EXPECT_NEAR(r.dq_end[0], tau1 / m.joint_damping[0], 0.01 * std::fabs(tau1 / m.joint_damping[0]));
  EXPECT_LE(r.max_acc_ratio, 1.0 + 1e-9);
  std::printf("[ joint ] J1 free, 4 N sideways: tau1 %.3f N m, dq1 %.5f rad/s (tau/D %.5f), locked joints moved %.1e rad\n",
              tau1, r.dq_end[0], tau1 / m.joint_damping[0], r.max_moved_locked);
}

TEST(JointGuiding, TheWrenchBecomesJointTorquesJTransposeW) {
  // All joints free, a small push for one cycle from rest: dq = tau / M dt to first order, per joint.
  const guidance::Mode m = joint_mode(0x3f);
  const guidance::CycleParams p = params(&m, 1);
  const Joints q0 = kin::make_joints(0.2, 0.3, -1.7, 0.4, 1.1, 0.2);
  guidance::CycleState s;
  guidance::init(p, control::ExactToolParams{}, s);
  guidance::seed(q0, s);
  guidance::CycleInputs in;
  in.force_w_n = Vec3(3, -2, 5);
  in.q_prev_rad = q0;
  guidance::CycleOutputs o;
  guidance::step(p, in, kDt, s, o);
  const Joints tau = virtual_work(q0, in.force_w_n);
  for (int i = 0; i < 6; ++i) {
    const double M = m.joint_inertia[i], D = m.joint_damping[i];
    const double want = tau[i] / D * (1 - std::exp(-D * kDt / M));
    EXPECT_NEAR(o.dq_rad[i], want, 1e-6 + 1e-4 * std::fabs(want)) << "J" << i + 1;
  }
}

TEST(JointGuiding, PointSpeedsStayWithinTheModesLimit) {
  guidance::Mode m = joint_mode(0x3f);
  m.max_speed_mps = 0.1;
  const guidance::CycleParams p = params(&m, 1);
  Push push;
  push.f = Vec3(40, 30, 0);
  const JointRun r = run(p, kReady, push, 2.0, 0);
  EXPECT_FALSE(r.fault);
  EXPECT_LE(r.max_point_speed, 0.1 + 1e-6);
  EXPECT_GT(r.max_point_speed, 0.08);  // the push was strong enough to reach it
  EXPECT_LE(r.max_acc_ratio, 1.0 + 1e-9);
  std::printf("[ joint ] 50 N push, max_speed 0.1: fastest point %.4f m/s\n", r.max_point_speed);
}

TEST(JointGuiding, AJointLimitIsASoftWallAndPullingBackIsFree) {
  const guidance::Mode m = joint_mode(0x01);
  const guidance::CycleParams p = params(&m, 1);
  const Joints q0 = kin::make_joints(150 * kDeg, 0, -kPi / 2, 0, kPi / 2, 0);
  Push push;
  push.f = 20 * Vec3(std::sin(150 * kDeg), -std::cos(150 * kDeg), 0);  // turns J1 up (towards +170 deg)
  const double tau1 = virtual_work(q0, push.f)[0];
  ASSERT_GT(tau1, 5.0);
  const JointRun r = run(p, q0, push, 4.0, 0x3e);
  const double stop = 170 * kDeg - p.edges.joint_stop_rad;
  EXPECT_FALSE(r.fault);
  EXPECT_LE(r.q_end[0], stop + 1e-6);
  EXPECT_GT(r.q_end[0], stop - p.edges.joint_zone_rad);
  EXPECT_LT(std::fabs(r.dq_end[0]) * 0.8, 0.005);  // at rest: P about 0.8 m from axis 1
  EXPECT_EQ(r.last_edge, guidance::Edge::joint1);
  EXPECT_GT(r.max_edge_force, 0.0);
  EXPECT_LE(r.max_acc_ratio, 1.0 + 1e-9);
  EXPECT_EQ(r.max_moved_locked, 0.0);
  Push back = push;
  back.until_s = 4.0;
  back.f2 = -push.f;
  const JointRun b = run(p, q0, back, 6.0, 0x3e);
  EXPECT_LT(b.q_end[0], r.q_end[0] - 0.04 / 0.8);  // pulled back at least 40 mm in 2 s
  std::printf("[ joint ] J1 into +170 deg: rests at %.3f deg (stop line %.3f), |dq| %.5f rad/s; pulled back %.1f mm\n",
              r.q_end[0] / kDeg, stop / kDeg, std::fabs(r.dq_end[0]), 800 * (r.q_end[0] - b.q_end[0]));
}

TEST(JointGuiding, TheWristEdgeHoldsInJointSpace) {
  const guidance::Mode m = joint_mode(0x10);  // J5 only
  const guidance::CycleParams p = params(&m, 1);
  const Joints q0 = kin::make_joints(0, 0, -kPi / 2, 0, 40 * kDeg, 0);
  // A torque about J5's axis that turns it towards 0.
  Mat6 J;
  kin::jacobian(kin::KinParams{}, q0, flange_T_P(), J);
  const Vec3 axis5 = J.block<3, 1>(3, 4).normalized();
  Push push;
  push.tau = -5.0 * axis5;
  const JointRun r = run(p, q0, push, 4.0, 0x2f);
  EXPECT_FALSE(r.fault);
  EXPECT_GT(r.min_q5, p.edges.wrist_stop_rad - 1e-6);
  EXPECT_LT(std::fabs(r.q_end[4]), p.edges.wrist_stop_rad + p.edges.wrist_zone_rad);
  EXPECT_EQ(r.last_edge, guidance::Edge::wrist);
  EXPECT_LE(r.max_acc_ratio, 1.0 + 1e-9);
  EXPECT_EQ(r.max_moved_locked, 0.0);
}

TEST(JointGuiding, SwitchingInAndOutWhileMovingHasNoJump) {
  guidance::Mode modes[2];
  modes[0] = guidance::Mode{};     // Cartesian, all free
  modes[1] = joint_mode(0x04);     // J3 only
  const guidance::CycleParams p = params(modes, 2);
  Push push;
  push.f = Vec3(15, 10, 8);
  Joints q_sw, dq_sw;
  // Moving in Cartesian guiding, then into joint mode at 1 s: the other joints come to rest within
  // their acceleration limits and are then held.
  const JointRun r = run(p, kReady, push, 3.0, 0x3b, 500, &q_sw, &dq_sw);
  EXPECT_FALSE(r.fault);
  EXPECT_GT(dq_sw.norm(), 0.05);  // it was moving at the switch
  EXPECT_LE(r.max_acc_ratio, 1.0 + 1e-9);
  EXPECT_LT(r.max_moved_locked, 1e-6);
  // And back to Cartesian (the cyclic next mode) at 2 s: the velocity carries on.
  guidance::CycleState s;
  guidance::init(p, control::ExactToolParams{}, s);
  guidance::seed(kReady, s);
  Joints q = kReady, dq = Joints::Zero();
  double max_acc = 0;
  for (int k = 0; k < 1500; ++k) {
    if (k == 500 || k == 1000) guidance::select_next_mode(p, s);
    guidance::CycleInputs in;
    in.force_w_n = push.f;
    in.q_prev_rad = q;
    in.dq_prev_radps = dq;
    guidance::CycleOutputs o;
    guidance::step(p, in, kDt, s, o);
    EXPECT_FALSE(o.ik_failed || o.non_finite) << k;
    if (o.off_target) guidance::follow_arm(p, kin::fk_flange(p.ik.kin, o.q_rad), 1.0, s);
    max_acc = std::max(max_acc, ((o.dq_rad - dq) / kDt).cwiseAbs().cwiseQuotient(p.ik.kin.ddq_max_radps2).maxCoeff());
    q = o.q_rad;
    dq = o.dq_rad;
  }
  EXPECT_LE(max_acc, 1.0 + 1e-9);
  EXPECT_GT(dq.norm(), 0.01);  // guiding on after the way back
  std::printf("[ joint ] switch at %.3f rad/s: peak joint acceleration %.2f of its limit (in), %.2f (in and out)\n",
              dq_sw.norm(), r.max_acc_ratio, max_acc);
}

}  // namespace
}  // namespace wtp

// The guiding cycle (include/wtp/guidance/cycle.hpp): one straight sequence
// of named phases, each a call of a pure function of control/, kin/ or this
// module's mode geometry (modes.cpp):
//   enter the mode -> speed limit -> brake in front of the containment ->
//   the edges of the arm (edges.cpp) -> observer factor -> the mode's share
//   of the wrench and the edges' -> filters (eqs 6-9) -> hold the locked axes
//   -> hold at the edges -> exact model -> inverse kinematics.
#include "wtp/control/brake.hpp"
#include "wtp/guidance/cycle.hpp"
#include "wtp/control/reference.hpp"

#include "joint.hpp"

namespace wtp {
namespace guidance {

namespace {

/// Deceleration (m/s^2) the cycle plans with in front of the hard containment:
/// well within what the Smart SiX's joint accelerations give at the flange.
constexpr double kWallBrake_mps2 = 2.5;
/// The observer's Jacobian is refreshed every this many cycles (10 ms): the
/// arm's joints move by some 0.01 rad in that time, far below what changes
/// the band power's sign, and the Jacobian is most of the observer's cost.
constexpr int kJacobianEvery = 5;

constexpr int kPoints = 2 + control::kMaxMonitored;

/// The watched points as offsets from P, in P: TCP, flange, monitored points.
struct Watched {
  Vec3 pts[kPoints];
  int n = 0;
};

Watched watched_points(const control::AdmittanceParams& a) {
  Watched w;
  w.pts[w.n++] = a.frames.tcp.p;
  w.pts[w.n++] = control::flange_offset_P(a.frames);
  for (int i = 0; i < a.monitored_count; ++i) w.pts[w.n++] = a.monitored_P_m[size_t(i)];
  return w;
}

void to_world(const Mat3& R, const Watched& w, Vec3* out) {
  for (int i = 0; i < w.n; ++i) out[i] = R * w.pts[i];
}

/// Mode entry (first guiding cycle) or a change while guiding: the new mode's
/// axes are frozen at the present pose; on a change, what the new mode takes
/// away (the twist along its locked axes, the speed above its max_speed) is
/// ramped out over a time the joints' accelerations allow.
void enter_mode(const CycleParams& p, const Watched& pts, const Joints& q_prev, CycleState& s) {
  State& g = s.mode;
  const bool switching = g.active;
  const bool from_joint = switching && p.modes.mode[size_t(g.mode)].joint_space;
  const Mat3 R_P = s.tool.q_P.normalized().toRotationMatrix();
  enter(p.modes, s.mode_index, s.tool.r_P_m, s.tool.q_P, R_P * p.adm.frames.tcp.R, g);
  const Mode& md = p.modes.mode[size_t(g.mode)];
  // Into joint space: the joint cycle brings the newly locked joints to rest itself. Out of it: the
  // inverse kinematics starts again from the references being sent (the tool followed the arm).
  if (md.joint_space) return;
  if (from_joint) kin::ik_reset(s.ik, q_prev);
  if (!switching) return;
  Vec3 v = s.tool.v_P_mps, w = s.tool.w_P_radps;
  project_twist(g.sub, v, w);
  Vec6 locked;
  locked << s.tool.v_P_mps - v, s.tool.w_P_radps - w;
  Vec3 off[kPoints];
  to_world(R_P, pts, off);
  const double speed = control::max_point_speed(v, w, off, pts.n);
  const double keep = speed > md.max_speed_mps ? md.max_speed_mps / speed : 1.0;
  // The change of the twist at P over the transition, then at the flange.
  Vec6 d_P;
  d_P << locked.head<3>() + (1.0 - keep) * v, locked.tail<3>() + (1.0 - keep) * w;
  Vec6 d_f;
  d_f << d_P.head<3>() + d_P.tail<3>().cross(off[1]), d_P.tail<3>();
  Mat6 J;
  kin::jacobian_flange(p.ik.kin, q_prev, J);
  const double T = ramp_time_s(J, d_f, p.ik.kin.ddq_max_radps2, kRampAccelFraction, kRampMax_s);
  // The virtual tool's governor keeps its margin below the limit: start the
  // limit's ramp where that governor lets the present speed through.
  const double margin = p.adm.max_tcp_speed_mps / p.max_tcp_speed_mps;
  g.ramp = make_ramp(locked, T, speed / margin, md.max_speed_mps);
  // The filters carry the free part; the ramp carries the rest.
  s.tool.v_P_mps = v;
  s.tool.w_P_radps = w;
}

/// Brake in front of the hard containment so the arm can stop in time (inside the free subspace).
void brake(const CycleParams& p, const Watched& pts, double dt, CycleState& s) {
  control::AdmittanceState& t = s.tool;
  const Mat3 R = t.q_P.toRotationMatrix();
  if (s.mode.sub.locks_translation())
    brake_into_walls_free(p.walls, p.adm.max_penetration_m, kWallBrake_mps2, dt, t.r_P_m, R, pts.pts, pts.n,
                          s.mode.sub, t.v_P_mps, t.w_P_radps, p.stop_time_s);
  else
    control::brake_into_walls(p.walls, p.adm.max_penetration_m, kWallBrake_mps2, dt, t.r_P_m, R, pts.pts, pts.n,
                              t.v_P_mps, t.w_P_radps, p.stop_time_s);
}

/// The stability observer (virtual_tool.stability): the operator's force at
/// P and P's actual velocity J_v(q) dq from the latest cycle packet, J_v
/// refreshed every kJacobianEvery cycles. Returns the factor >= 1.
double observe(const CycleParams& p, const CycleInputs& in, double dt, ObserverState& o) {
  control::StabilityInputs si;
  si.force_w_n = in.force_w_n;
  si.valid = in.has_actual && in.wrench_finite;
  if (si.valid) {
    if (o.J_age < 0 || o.J_age >= kJacobianEvery - 1) {
      Mat6 J;
      kin::jacobian(p.ik.kin, in.q_actual_rad, p.flange_T_P, J);
      o.Jv_P = J.topRows<3>();
      o.J_age = 0;
    } else {
      ++o.J_age;
    }
    si.v_P_mps = o.Jv_P * in.dq_actual_radps;
  }
  control::StabilityOutputs so;
  control::stability_step(p.stability, si, dt, o.filters, so);
  o.index = so.index;
  o.adapt = so.adapt;
  return so.adapt;
}

/// The wrench admittance_step should see so that, with the walls' wrench it
/// adds (evaluated exactly as it will be, at the start of the step) and the
/// virtual tool's weight, the total acting on the filters lies in the free
/// subspace (the walls still act on the free axes).
void free_wrench(const control::AdmittanceParams& pa, const control::AdmittanceState& s, const control::WallSet& walls,
                 const Subspace& sub, double dt, Vec3& f, Vec3& tau) {
  const Quat q0 = s.q_P.normalized();
  const Mat3 R0 = q0.toRotationMatrix();
  const Vec3 tcp_off0 = R0 * pa.frames.tcp.p;
  control::WallStability stab;
  stab.inv_mass_w = Mat3::Identity() / pa.mass_kg;
  stab.inv_inertia_w = R0 * pa.inertia_P_kgm2.cwiseInverse().asDiagonal() * R0.transpose();
  stab.dt_s = dt;
  const control::WallResult wr = control::evaluate_walls(walls, s.r_P_m, s.r_P_m + tcp_off0,
                                                         s.v_P_mps + s.w_P_radps.cross(tcp_off0),
                                                         pa.wall_stability_guard ? &stab : nullptr);
  const Vec3 grav = pa.gravity ? Vec3(pa.mass_kg * gravity_world()) : Vec3::Zero();
  const Vec3 ft = free_part(sub, f + wr.force_w_n + grav, false);
  f = ft - wr.force_w_n - grav;
  // eq (7) about the centre of mass: tau + f_ext x r_B,P, f_ext = operator + walls
  const Vec3 lever = f + wr.force_w_n;
  const Vec3 coupling = lever.cross(R0 * pa.com_P_m);
  const Vec3 tt = free_part(sub, tau + wr.torque_w_nm + coupling, true);
  tau = tt - wr.torque_w_nm - coupling;
}

/// The outputs from the tool's final state after a hold, keeping what the filters' step measured
/// over the step (the wall force, the damping) and taking the governor scale and containment given.
void outputs_after_hold(const control::AdmittanceParams& pa, const control::AdmittanceState& s,
                        const control::WallSet& walls, double governor_scale, bool contained,
                        control::AdmittanceOutputs& o) {
  const Vec3 fw = o.wall_force_w_n;
  const double damping = o.damping_nspm;
  control::admittance_outputs_from_state(pa, s, walls, o);
  o.wall_force_w_n = fw;
  o.damping_nspm = damping;
  o.governor_scale = governor_scale;
  o.contained = contained;
}

/// After the filters' step (r0, q0) -> state: the ramp's part added, the
/// locked axes held, the containment guard inside the free subspace and the
/// speed limit on the whole twist; the outputs follow the final state.
void constrain(const control::AdmittanceParams& pa, const control::WallSet& walls, const Vec3& r0, const Quat& q0,
               const Watched& pts, double dt, CycleState& cs) {
  State& g = cs.mode;
  control::AdmittanceState& s = cs.tool;
  project_twist(g.sub, s.v_P_mps, s.w_P_radps);
  const bool ramping = g.ramp.active;
  Vec6 tw_end, disp;
  ramp_step(g.ramp, dt, tw_end, disp);
  Vec3 r = s.r_P_m, v = s.v_P_mps, w = s.w_P_radps;
  Quat q = s.q_P;
  if (ramping) {
    r += disp.head<3>();
    q = (control::quat_exp(disp.tail<3>()) * q).normalized();
    v += tw_end.head<3>();
    w += tw_end.tail<3>();
    if (!g.ramp.active) {  // the newly locked axes stopped: they hold this pose
      g.anchor.r_m = r;
      g.anchor.q = q;
    }
  }
  if (!g.ramp.active) hold_pose(g.sub, g.anchor, r, q);
  const bool guarded = contain_free_step(walls, pa.max_penetration_m, r0, q0, pts.pts, pts.n, g.sub, r, q);
  Vec3 off[kPoints];
  to_world(q.toRotationMatrix(), pts, off);
  const double sc = control::governor_scale(v, w, off, pts.n, pa.max_tcp_speed_mps);
  if (sc < 1.0) {
    v *= sc;
    w *= sc;
    g.ramp.twist0 *= sc;
  }
  s.r_P_m = r;
  s.q_P = q;
  s.v_P_mps = v;
  s.w_P_radps = w;
  control::AdmittanceOutputs& o = cs.out;
  outputs_after_hold(pa, s, walls, std::min(o.governor_scale, sc), o.contained || guarded, o);
}

/// The edges after the filters' step (r0, q0) -> state: pose and twist held under each edge's
/// braking envelope (inside the free subspace); the outputs follow the final state.
void hold_at_edges(const control::AdmittanceParams& pa, const control::WallSet& walls, const EdgeSet& es,
                   const Vec3& r0, const Quat& q0, double dt, CycleState& cs) {
  control::AdmittanceState& s = cs.tool;
  if (!hold_edges(es, cs.mode.sub, dt, r0, q0, s.r_P_m, s.q_P, s.v_P_mps, s.w_P_radps)) return;
  control::AdmittanceOutputs& o = cs.out;
  outputs_after_hold(pa, s, walls, o.governor_scale, o.contained, o);
}

/// The exact nonlinear model on the same operator and wall wrench (the
/// reference of the unconstrained virtual tool: only in a mode that changes nothing).
void exact_model(const CycleParams& p, bool plain, const Vec3& f, const Vec3& tau, double dt, CycleState& s) {
  if (!plain) {
    s.exact_active = false;
    return;
  }
  if (!p.exact_reference) return;
  const control::AdmittanceOutputs& o = s.out;
  if (!s.exact_active) {
    control::ExactToolState xs;
    xs.r_P_m = o.P.p;
    xs.q_P = o.q_P;
    xs.v_P_mps = o.v_P_mps;
    xs.w_P_radps = o.w_P_radps;
    s.exact.reset(xs);
    s.exact_active = true;
    return;
  }
  control::ExactToolInputs xi;
  xi.force_w_n = f;
  xi.torque_w_nm = tau;
  xi.wall_force_w_n = o.wall_force_w_n;
  xi.wall_torque_w_nm = (o.tcp_m - o.P.p).cross(o.wall_force_w_n);
  s.exact.step(xi, dt);
}

/// The 500 Hz inverse kinematics to the tool's flange pose and twist.
void solve_ik(const CycleParams& p, const CycleInputs& in, double dt, CycleState& s, CycleOutputs& out) {
  kin::IkInputs ki;
  ki.q_prev_rad = in.q_prev_rad;
  ki.dq_prev_radps = in.dq_prev_radps;
  ki.target = s.out.flange;
  ki.twist << s.out.v_flange_mps, s.out.w_flange_radps;
  ki.has_target = true;
  ki.keep_linearisation = s.edges.skip == 0;  // the edges look at it next cycle
  ki.dt_s = dt;
  kin::IkOutputs& ko = s.ik_out;
  kin::ik_step(p.ik, ki, s.ik, ko);
  out.q_rad = ko.q_ref_rad;
  out.dq_rad = ko.dq_ref_radps;
  out.ik_failed = ko.status == kin::IkStatus::no_solution;
  out.joint_limit = ko.status == kin::IkStatus::joint_limit;
  out.non_finite = out.non_finite || ko.status == kin::IkStatus::non_finite;
  out.off_target = ko.err_p_m > 1e-5 || ko.err_r_rad > 1e-4;
}

}  // namespace

void init(const CycleParams& p, const control::ExactToolParams& exact, CycleState& s) {
  s = CycleState();
  s.exact = control::VirtualToolExact(exact);
  s.mode_index = 0;
  s.mode_name = p.modes.mode[0].name.data();
  s.speed_limit_mps = p.max_tcp_speed_mps;
}

void step(const CycleParams& p, const CycleInputs& in, double dt, CycleState& s, CycleOutputs& out) {
  out = CycleOutputs{};
  control::AdmittanceInputs ai;
  ai.force_w_n = in.force_w_n;
  ai.torque_w_nm = in.torque_w_nm;
  ai.enable = true;
  ai.walls = p.walls;
  if (!s.tool.initialised) control::admittance_reset_to(p.adm, kin::fk_flange(p.ik.kin, in.q_prev_rad), s.tool);
  const Watched pts = watched_points(p.adm);
  State& g = s.mode;
  if (!g.active || g.mode != s.mode_index) enter_mode(p, pts, in.q_prev_rad, s);
  const Mode& md = p.modes.mode[size_t(g.mode)];
  const bool constrained = g.constrained();
  // The speed limit of this cycle: the mode's (moving towards it after a change).
  const double vlim = g.ramp.active ? ramp_speed_limit(g.ramp, dt) : md.max_speed_mps;
  s.speed_limit_mps = vlim;
  if (md.joint_space) {  // joint-space guiding (joint.cpp): no Cartesian filter, no inverse kinematics
    s.exact_active = false;
    const double k = observe(p, in, dt, s.observer);
    detail::joint_cycle(p, md, in, k, pts.pts, pts.n, dt, s, out);
    return;
  }
  // The filters integrate the free part of the twist only (the ramp adds the rest).
  if (constrained) project_twist(g.sub, s.tool.v_P_mps, s.tool.w_P_radps);
  brake(p, pts, dt, s);
  // The edges of the arm (reach, singularities, joint limits) at the references being sent.
  EdgeSet& es = s.edges;
  find_edges(p.edges, p.ik.kin, s.ik.lin, in.q_prev_rad, p.flange_T_P, dt, es);
  s.edge = es.nearest;
  s.edge_depth_m = es.nearest_depth_m;
  s.edge_force_n = 0.0;
  if (es.n > 0) brake_into_edges(es, g.sub, dt, s.tool.v_P_mps, s.tool.w_P_radps);
  // The observer may make the virtual tool heavier and more damped (factor >=
  // 1); the mode sets the speed limit of its governor.
  const double k = observe(p, in, dt, s.observer);
  const bool own_speed = vlim != p.max_tcp_speed_mps;
  control::AdmittanceParams pa_mod;
  const control::AdmittanceParams* pa = &p.adm;
  if (k != 1.0 || own_speed) {
    pa_mod = k != 1.0 ? control::scaled_tool(p.adm, k) : p.adm;
    if (own_speed) pa_mod.max_tcp_speed_mps = p.adm.max_tcp_speed_mps * (vlim / p.max_tcp_speed_mps);
    pa = &pa_mod;
  }
  // The mode's share of the operator's wrench, on the free axes only.
  if (md.scale != 1.0) {
    ai.force_w_n *= md.scale;
    ai.torque_w_nm *= md.scale;
  }
  if (es.n > 0) {
    const double inv_i = pa->inertia_P_kgm2.cwiseInverse().maxCoeff();
    s.edge_force_n = edge_wrench(p.edges, es, pa->mass_kg, inv_i, dt, s.tool.v_P_mps, s.tool.w_P_radps,
                                 ai.force_w_n, ai.torque_w_nm);
  }
  if (constrained) free_wrench(*pa, s.tool, ai.walls, g.sub, dt, ai.force_w_n, ai.torque_w_nm);
  const Vec3 r0 = s.tool.r_P_m;
  const Quat q0 = s.tool.q_P.normalized();
  control::admittance_step(*pa, ai, s.tool, s.out, dt);
  if (constrained && !s.out.non_finite) constrain(*pa, ai.walls, r0, q0, pts, dt, s);
  if (es.n > 0 && !s.out.non_finite) hold_at_edges(*pa, ai.walls, es, r0, q0, dt, s);
  out.non_finite = s.out.non_finite;
  exact_model(p, !constrained && md.plain(), ai.force_w_n, ai.torque_w_nm, dt, s);
  solve_ik(p, in, dt, s, out);
}

void idle(const CycleParams& p, CycleState& s) {
  s.tool.initialised = false;
  s.exact_active = false;
  s.mode.active = false;
  s.mode.ramp = SwitchRamp{};
  s.speed_limit_mps = p.max_tcp_speed_mps;
  control::stability_reset(s.observer.filters);
  s.observer.J_age = -1;
  s.observer.index = 0.0;
  s.observer.adapt = 1.0;
  s.edge = Edge::none;
  s.edge_force_n = 0.0;
  s.edge_depth_m = 0.0;
  s.edges.skip = 0;
}

void seed(const Joints& q_rad, CycleState& s) {
  kin::ik_reset(s.ik, q_rad);
  s.edges.skip = 0;
}

void select_next_mode(const CycleParams& p, CycleState& s) {
  s.mode_index = next_mode(p.modes, s.mode_index);
  s.mode_name = p.modes.mode[size_t(s.mode_index)].name.data();
}

void follow_arm(const CycleParams& p, const Pose& flange_reached, double scale, CycleState& s) {
  control::reanchor_tool(flange_reached, p.flange_T_P, scale, s.tool);
}

}  // namespace guidance
}  // namespace wtp

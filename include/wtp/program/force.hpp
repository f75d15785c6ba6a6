// Layer 2 (program module): the force loop of force-controlled playback
// (config/playback.md "Force points"). Along the TCP's z axis an admittance
// adds an offset z to the playback reference: dz/dt = (f_ref - f) / D, f the
// measured pressing force and f_ref the point's force, ramped. The damping D
// follows the stiffness the loop measures, D = k / w_c, so the loop gain k / D
// is w_c on every surface (the servo's lag and delay set w_c); before the
// first touch D assumes the stiffest surface. The other five directions are
// the playback's own. Pure, allocation-free, time passed in.
#pragma once
#include "wtp/kin/kin.hpp"
#include "wtp/math/math.hpp"

namespace wtp {
namespace force {

/// Gains and limits of the force loop.
struct ForceParams {
  double search_m = 0.02;            ///< program.force_search: farthest advance along tool z without contact, m (> 0)
  double ramp_s = 0.1;               ///< the reference ramps 0 <-> F in this time, s (> 0)
  double bandwidth_rps = 22.0;       ///< loop gain k / D, 1/s: well below the servo's bandwidth and delay
  double lag_s = 0.03;               ///< lag of the arm behind the references (servo, its delay, the cycle), s
  double stiffness_drop_s = 0.025;   ///< the stiffness estimate falls at most by e in this time, s (rises at once)
  double stiffness_max_npm = 2.5e5;  ///< stiffest surface assumed before the loop has measured one, N/m
  double stiffness_min_npm = 1000.0; ///< softest surface the damping is set for, N/m
  double search_speed_mps = 0.002;   ///< advance along tool z while searching for contact, m/s
  double max_speed_mps = 0.02;       ///< largest |dz/dt| of the loop, m/s
  double touch_share = 0.05;         ///< a force above this share of F is a contact
  double return_s = 0.1;             ///< time constant of the return to the path after a release, s
};

/// What the force loop knows of this cycle.
struct ForceInput {
  double target_n = 0.0;  ///< force of the motion being played, N (0: none, the loop releases)
  double f_n = 0.0;       ///< measured force along tool z, N, pressing positive
  bool on_point = false;  ///< the path has reached a force point (the search may start without a touch)
};

/// The loop's state (all zero: no force move).
struct ForceState {
  double f_ref_n = 0.0;       ///< the ramped reference, N
  double f_peak_n = 0.0;      ///< the force the ramp runs to or from, N (ramp rate f_peak / ramp_s)
  double z_m = 0.0;           ///< offset along tool z, pressing positive, m (|z| <= search_m)
  double dz_mps = 0.0;        ///< its rate, m/s
  double k_npm = 0.0;         ///< stiffness measured since the touch, N/m (0: none yet)
  double z_touch_m = 0.0;     ///< offset at the touch, m
  double f_touch_n = 0.0;     ///< force at the touch, N
  bool touched = false;       ///< a contact was made in this force run
  bool searching = false;     ///< the search along tool z has started
  bool lost = false;          ///< no contact within search_m (fault contact_lost), latched until reset
};

/// True while a force run is on: pressing, or releasing back to the path.
bool active(const ForceState& s);

/// One cycle of the loop (dt_s > 0): updates the reference ramp, the
/// stiffness estimate, z and dz; sets s.lost when the offset reached
/// p.search_m without contact after a touch or once on the point.
void step(const ForceParams& p, const ForceInput& in, double dt_s, ForceState& s);

/// The damping the loop uses now, N s/m: k / bandwidth, k the measured stiffness
/// (stiffness_max before one is measured) within [stiffness_min, stiffness_max].
double damping(const ForceParams& p, const ForceState& s);

/// The pressing force along the TCP's z axis, N (pressing positive): f_w the
/// wrench's force at P, world (what the tool feels), R_tcp the TCP's orientation.
inline double pressing_n(const Mat3& R_tcp, const Vec3& f_w) { return -R_tcp.col(2).dot(f_w); }

/// Joint references of the path references q (rad), dq (rad/s) moved by z
/// along the TCP's own z axis (flange_T_tcp) at the rate dz: the TCP's
/// other five coordinates stay the path's (one Newton correction on top of
/// the Jacobian step). tcp and J_tcp are the TCP's pose and Jacobian at q
/// (kin::jacobian with flange_T_tcp). False (q_out, dq_out untouched) when
/// the Jacobian is singular there or the step is not finite or larger than 0.1 rad.
bool offset_along_tool_z(const kin::KinParams& kp, const Pose& flange_T_tcp, const Joints& q, const Joints& dq,
                         const Pose& tcp, const Mat6& J_tcp, double z_m, double dz_mps, Joints& q_out,
                         Joints& dq_out);

}  // namespace force
}  // namespace wtp

// The edges of guiding (board/robot.md "Edges"): near the arm's reach (elbow
// stretched), the shoulder singularity (wrist centre over axis 1), the wrist
// singularity (J5 = 0) and every joint limit the virtual tool meets a soft
// wall instead of a fault. Each edge is a scalar e(q) (m or rad) with a stop
// line e_stop and a zone (e_stop, e_stop + zone] in front of it:
//  - in the zone a one-sided spring and damper pushes the tool out, the
//    force growing with the depth into the zone (never pulling);
//  - the tool's rate into the edge is held under the braking envelope
//    de/dt >= -sqrt(2 a (e - e_stop)), a within a share of the joints'
//    accelerations, so the tool comes to rest at the stop line and never
//    passes it; motion along the edge and away from it is untouched.
// The gradient of e in the tool's twist space at P comes from the geometry
// (reach, shoulder: the wrist centre) or from the inverse kinematics'
// Jacobian and its decomposition of the previous step (joint limits, wrist:
// J^-T e_i), so an edge costs a few comparisons while it is far away.
// Twists and wrenches mix m and rad through a length scale L (a rotation
// of 1 rad counts as L metres): the depth in metres is depth / |h|, |h|^2 =
// |h_v|^2 + |h_w|^2 / L^2.
// Pure: no I/O, no clock, no allocation, no exceptions.
#pragma once
#include <array>
#include <cstdint>

#include "wtp/guidance/modes.hpp"
#include "wtp/kin/kin.hpp"

namespace wtp {
namespace guidance {

/// The edges, as the log column `edge` names them.
enum class Edge : uint8_t { none = 0, joint1, joint2, joint3, joint4, joint5, joint6, reach, shoulder, wrist };
constexpr int kEdgeCount = 10;  ///< including `none`

/// Log and CAN name of an edge ("none", "joint1".."joint6", "reach", "shoulder", "wrist").
const char* to_string(Edge e);

/// Boot-time parameters (config safety.edges; the stop lines are the arm's, board/robot.md).
struct EdgeParams {
  bool enabled = true;                  ///< false: no edge acts (the log still says none)
  double joint_zone_rad = 0.17453292519943295;     ///< zone before each joint's stop line, rad (> 0)
  double joint_stop_rad = 0.05235987755982988;     ///< stop line inside each joint limit, rad (>= 0)
  double reach_zone_m = 0.025;          ///< zone before the reach stop line, m (> 0)
  double reach_stop_m = 0.02;           ///< stop line: the wrist centre this much short of full stretch, m
  double shoulder_zone_m = 0.10;        ///< zone before the shoulder stop line, m (> 0)
  double shoulder_stop_m = 0.15;        ///< stop line: the wrist centre this far from axis 1, m
  double wrist_zone_rad = 0.17453292519943295;      ///< zone before the wrist stop line, rad (> 0)
  double wrist_stop_rad = 0.17453292519943295;     ///< stop line: |J5| this far from 0 (10 deg), rad
  double stiffness_npm = 2000.0;        ///< spring of the zone at P, N/m (rotations: N m/rad x 1/L^2)
  double damping_nspm = 600.0;          ///< damper of the zone at P, N s/m (one-sided, limited to stability)
  double length_m = 0.1;                ///< L, m (> 0): a rotation of 1 rad counts as L metres
  double brake_fraction = 0.5;          ///< share (0, 1] of the joints' accelerations the braking envelope uses
  double max_force_n = 300.0;           ///< largest force of one edge, N (> 0)
  /// Full stretch, m: the wrist centre's largest distance from the origin of DH frame 1 (edge_geometry;
  /// this default: the Smart SiX of kin::KinParams).
  double full_reach_m = 1.250029097843421;
  /// Bound on the wrist centre's speed, m/s: (dq_max1 + dq_max2 + dq_max3) (full reach + 2 |a1|)
  /// (edge_geometry); the edges far away are looked at again only when the arm could have reached them.
  double wrist_speed_max_mps = (140.0 + 160.0 + 170.0) * kPi / 180.0 * (1.250029097843421 + 0.3);
};

/// Sets the arm's geometry of p from the robot model (boot time).
void edge_geometry(const kin::KinParams& kp, EdgeParams& p);

/// One edge the arm is in the zone of this cycle.
struct EdgeConstraint {
  Edge edge = Edge::none;
  double margin = 0.0;    ///< e - e_stop at the joints of the cycle (m or rad; < zone; <= 0 at or past the stop line)
  double zone = 1.0;      ///< the zone's width (same unit)
  Vec6 h = Vec6::Zero();  ///< de/dt per twist [v (m/s); w (rad/s)] of P, world
  double h_norm = 1.0;    ///< |h| over the part of the twist the edge holds, metric of L (e per metre), > 0:
                          ///< reach, shoulder the translation of P; wrist the rotation; a joint limit both
  double brake = 1.0;     ///< deceleration of e the envelope plans with (e per s^2), > 0
  Joints g = Joints::Zero();  ///< de/dq per joint (e per rad): the edge in joint space
};

constexpr int kMaxEdges = 9;  ///< six joints, reach, shoulder, wrist

/// The edges in whose zone the arm is.
struct EdgeSet {
  std::array<EdgeConstraint, kMaxEdges> c{};
  int n = 0;                     ///< 0..kMaxEdges
  Edge nearest = Edge::none;     ///< the deepest (smallest margin / zone), or none
  double nearest_depth_m = 0.0;  ///< its depth into the zone, m in the metric of L (>= 0; > zone past the stop line)
  double length_m = 0.1;         ///< L of the parameters, m
  int skip = 0;                  ///< cycles to come in which no zone can be reached (find_edges looks at none)
};

/// The edges at joints q_rad (the references being sent), from the inverse kinematics'
/// linearisation of the previous step (lin, at most a few steps old: else none this cycle);
/// flange_T_P is the grasp point on the flange, dt_s the cycle. When every zone is farther than
/// the joints' speed limits can bring it in a few cycles, those cycles are skipped (out.skip;
/// set it to 0 whenever the joints may have moved otherwise). Bounded work, no allocation.
void find_edges(const EdgeParams& p, const kin::KinParams& kp, const kin::IkLinearisation& lin, const Joints& q_rad,
                const Pose& flange_T_P, double dt_s, EdgeSet& out);

/// The braking envelope on the virtual tool's twist at P (in place): each edge's rate
/// h . [v; w] kept >= -v_brake(margin), the correction along the free part (sub) of the metric
/// direction of h. Returns true if the twist changed.
bool brake_into_edges(const EdgeSet& es, const Subspace& sub, double dt_s, Vec3& v_mps, Vec3& w_radps);

/// After the tool's step (r0, q0) -> (r1, q1) ending at twist (v1, w1) (P, world): each edge's
/// change over the step h . [r1 - r0; log(q1 q0^-1)] kept >= -v_brake(margin) dt, and its rate at
/// the end >= -v_brake(margin - that change); pose and twist corrected along the free part of the
/// metric direction of h, in a few passes (edges that meet at a corner). True if anything changed.
bool hold_edges(const EdgeSet& es, const Subspace& sub, double dt_s, const Vec3& r0_m, const Quat& q0, Vec3& r1_m,
                Quat& q1, Vec3& v1_mps, Vec3& w1_radps);

/// The zones' wrench on the tool at P (added to f_n, tau_nm): per edge f = K depth + D rate in,
/// at least 0, at most max_force, along h / |h| (force h_v, torque h_w); the damper limited to
/// what the explicit step of the tool (mass_kg, largest inverse inertia inv_inertia) keeps stable.
/// Returns the largest edge force, N.
double edge_wrench(const EdgeParams& p, const EdgeSet& es, double mass_kg, double inv_inertia_max, double dt_s,
                   const Vec3& v_mps, const Vec3& w_radps, Vec3& f_n, Vec3& tau_nm);

// Joint-space guiding (a mode with space: joint): the same edges on the joint velocities.
// free_joints: bit i = joint i+1 free (the others never move); inv_inertia: 1 / the virtual
// inertia of each joint (1/(kg m^2)).

/// The braking envelope on the joint velocities (in place): each edge's rate g . dq kept
/// >= -v_brake(margin), the correction along the free joints of diag(inv_inertia) g (the least
/// change in the virtual inertias' metric). Returns true if dq changed.
bool brake_joints(const EdgeSet& es, uint8_t free_joints, const Joints& inv_inertia, double dt_s, Joints& dq_radps);

/// The zones' torques on the free joints (added to tau_nm): per edge the force of edge_wrench,
/// f = K depth + D rate in, on the joints as (f / |h|) g; spring and damper limited to what the
/// explicit step keeps stable along g. Returns the largest edge force, N.
double edge_torques(const EdgeParams& p, const EdgeSet& es, uint8_t free_joints, const Joints& inv_inertia,
                    double dt_s, const Joints& dq_radps, Joints& tau_nm);

/// Full stretch: the largest distance of the wrist centre from the shoulder point, m.
double full_reach_m(const kin::KinParams& kp);

}  // namespace guidance
}  // namespace wtp

// Joint-space guiding (config/guidance.md "Joint-space modes"), the guiding
// cycle's branch for a mode with `space: joint`: the operator's wrench at P
// becomes joint torques tau = J_P(q)^T w; each free joint is a virtual
// inertia with damping, M_i ddq_i + D_i dq_i = tau_i (integrated exactly over
// the cycle, tau held); a locked joint never moves (its reference is the one
// sent, to the bit). The edges act on the joint velocities (edges.hpp
// brake_joints, edge_torques), the speed limit of P, the flange, the TCP and
// the monitored points scales the free joints, and the joints' position,
// speed and acceleration bounds of the inverse kinematics (kin::joint_bounds)
// hold every step. The virtual tool follows the arm, so a switch back to a
// Cartesian mode starts from the arm's pose and twist. Pure, no allocation.
#pragma once
#include "wtp/guidance/cycle.hpp"

namespace wtp {
namespace guidance {
namespace detail {

/// One guiding cycle of dt_s in joint mode md: k >= 1 the stability observer's factor on the
/// inertias and dampings; points_P the n watched points (TCP, flange, monitored) as offsets from
/// P in P, whose speeds the mode limits. Candidate references in out; the edges and the tool in s.
void joint_cycle(const CycleParams& p, const Mode& md, const CycleInputs& in, double k, const Vec3* points_P, int n,
                 double dt_s, CycleState& s, CycleOutputs& out);

}  // namespace detail
}  // namespace guidance
}  // namespace wtp

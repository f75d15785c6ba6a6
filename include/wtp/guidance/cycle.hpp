// The guiding cycle (admittance slot, state guiding): the paper's virtual
// tool on the operator's wrench (eqs 6-9), the virtual walls in front of the
// hard containment, the edges of the arm (edges.hpp: reach, singularities,
// joint limits as soft walls), the active guidance mode (guidance.hpp), the stability
// observer's factor on the virtual tool, the exact nonlinear model beside the
// filters (sim) and the 500 Hz inverse kinematics, in that order, as one
// pure step: inputs in, the candidate joint references out. The box only
// wires this step to the wrench it measured and the references it sends.
#pragma once
#include "wtp/control/control.hpp"
#include "wtp/control/exact.hpp"
#include "wtp/guidance/edges.hpp"
#include "wtp/guidance/modes.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/control/stability.hpp"

namespace wtp {
namespace guidance {

/// Boot-time parameters of the guiding cycle (from the configuration).
struct CycleParams {
  control::AdmittanceParams adm{};        ///< the virtual tool: mass, inertia, friction, frames, governor, containment
  control::WallSet walls{};               ///< virtual walls (soft force on the TCP, braking, containment)
  ModeSet modes{};                        ///< guidance.modes (the first is active at boot)
  kin::IkParams ik{};                     ///< the robot model and the 500 Hz inverse kinematics
  control::StabilityParams stability{};   ///< the stability observer (virtual_tool.stability)
  EdgeParams edges{};                     ///< the edges of guiding (safety.edges)
  Pose flange_T_P{};                      ///< P in the flange frame (the observer's Jacobian)
  double max_tcp_speed_mps = 0.25;        ///< safety.max_tcp_speed, m/s (0, 0.25]: a mode's limit is relative to it
  double stop_time_s = 0.1;               ///< safety.stop_time_s, s: braking in front of the containment
  bool exact_reference = false;           ///< integrate the exact nonlinear model beside the filters (sim)
};

/// The stability observer's part of the cycle.
struct ObserverState {
  control::StabilityState filters{};      ///< band filters and adaptation
  Eigen::Matrix<double, 3, 6> Jv_P = Eigen::Matrix<double, 3, 6>::Zero();  ///< P's velocity Jacobian at the actual joints
  int J_age = -1;                         ///< cycles since Jv_P was computed (-1: never)
  double index = 0.0;                     ///< the observer's index (log column `stability`), >= 0
  double adapt = 1.0;                     ///< factor >= 1 on the virtual tool's mass and damping (log column `adapt`)
};

/// Everything the guiding cycle keeps between cycles.
struct CycleState {
  control::AdmittanceState tool{};        ///< the virtual tool's filters (eqs 6-7)
  control::AdmittanceOutputs out{};       ///< the virtual tool at the end of the latest step (poses, wall force, damping)
  control::VirtualToolExact exact;        ///< exact nonlinear model (eqs 2-5), beside the filters (sim)
  bool exact_active = false;              ///< the exact model runs (guiding in a plain mode, exact_reference set)
  kin::IkState ik{};                      ///< the inverse kinematics' state
  kin::IkOutputs ik_out{};                ///< its latest step (status, residual errors, speed scale)
  State mode{};                           ///< the entered mode: frozen axes, anchor, transition ramp
  int mode_index = 0;                     ///< selected mode, 0..modes.count-1 (entered at the next guiding cycle)
  const char* mode_name = "free";         ///< its name (log column `mode`; points into CycleParams::modes)
  double speed_limit_mps = 0.25;          ///< limit of this cycle's reference governor (the mode's while guiding)
  ObserverState observer{};               ///< the stability observer
  EdgeSet edges{};                        ///< the edges of this cycle (kept: no per-cycle initialisation)
  Edge edge = Edge::none;                 ///< the nearest edge in whose zone the arm is (log column `edge`)
  double edge_force_n = 0.0;              ///< the largest edge force of the latest cycle, N
  double edge_depth_m = 0.0;              ///< the nearest edge's depth into its zone, m (metric of L)
};

/// What one guiding cycle reads.
struct CycleInputs {
  Vec3 force_w_n = Vec3::Zero();          ///< operator force at P, world, after the deadband, N
  Vec3 torque_w_nm = Vec3::Zero();        ///< operator torque at P, world, N m
  bool wrench_finite = true;              ///< the wrench estimate is finite (the observer's input is valid)
  Joints q_prev_rad = Joints::Zero();     ///< the references being sent, rad
  Joints dq_prev_radps = Joints::Zero();  ///< their velocity, rad/s
  bool has_actual = false;                ///< the controller reported its joints (the observer's input is valid)
  Joints q_actual_rad = Joints::Zero();   ///< actual joints of the latest cycle packet, rad
  Joints dq_actual_radps = Joints::Zero();///< actual joint velocities, rad/s
};

/// What one guiding cycle produces.
struct CycleOutputs {
  Joints q_rad = Joints::Zero();          ///< candidate joint references, rad
  Joints dq_rad = Joints::Zero();         ///< their velocity, rad/s
  bool ik_failed = false;                 ///< the inverse kinematics found no solution
  bool joint_limit = false;               ///< the inverse kinematics stopped at a joint limit
  bool non_finite = false;                ///< a non-finite value in the filters or the inverse kinematics
  bool off_target = false;                ///< the arm could not follow the tool exactly (re-anchor it)
};

/// Builds the state of the cycle for its parameters (boot time): mode 0, the exact model's mass matrix.
void init(const CycleParams& p, const control::ExactToolParams& exact, CycleState& s);

/// One guiding cycle of dt_s (s, > 0): walls, friction, virtual tool, mode, observer, IK.
void step(const CycleParams& p, const CycleInputs& in, double dt_s, CycleState& s, CycleOutputs& out);

/// Not guiding this cycle: the tool is re-anchored at the next entry, the mode re-entered, the observer relaxes.
void idle(const CycleParams& p, CycleState& s);

/// The inverse kinematics starts from joints q (the first reference the box sends).
void seed(const Joints& q_rad, CycleState& s);

/// The pendant's `mode` button (any state): the next mode, entered at the next guiding cycle.
void select_next_mode(const CycleParams& p, CycleState& s);

/// The arm reached flange pose `flange_reached` instead of the tool's: the tool follows the arm
/// (its twist scaled by `scale`, the reference governor's), so a correction never becomes a velocity.
void follow_arm(const CycleParams& p, const Pose& flange_reached, double scale, CycleState& s);

}  // namespace guidance
}  // namespace wtp

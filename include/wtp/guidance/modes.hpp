// Layer 2 (control): guidance modes, the constrained walk-through of
// README.md "Guidance modes". A mode frees some of the six axes of the
// virtual tool [x, y, z, rx, ry, rz] (translations of the grasp point P,
// rotations about axes through P) in the world frame or in the TCP's axes
// frozen at mode entry; the other axes are locked:
//  - the twist and the operator's (and walls') wrench are projected onto the
//    free subspace, so the paper's filters (eqs 6-9) act on the free axes only;
//  - the pose along the locked axes is held at its value at mode entry (a
//    deadbeat correction of the virtual tool's pose after every step, so
//    rounding, containment and the arm's re-anchoring never accumulate);
//  - a mode change while guiding ramps the velocity along the newly locked
//    axes (and above the new speed limit) to zero over a time derived from
//    the joints' acceleration limits, and the locked axes then hold the pose
//    reached when they stopped;
//  - braking in front of the walls and the containment guard work inside the
//    free subspace (an oblique wall is approached along the free directions).
// Pure: no I/O, no clock, no allocation, no exceptions.
#pragma once
#include <array>
#include <cstdint>

#include "wtp/control/control.hpp"
#include "wtp/math/math.hpp"

namespace wtp {
namespace guidance {

constexpr int kMaxModes = 8;       ///< guidance.modes entries (1..8)
constexpr int kModeNameChars = 24; ///< name storage, NUL included (names of at most 23 characters)
constexpr int kAxes = 6;           ///< x, y, z, rx, ry, rz

/// Bit i set = axis i free (0 x, 1 y, 2 z, 3 rx, 4 ry, 5 rz).
using AxisMask = uint8_t;
constexpr AxisMask kAllFree = 0x3f;  ///< every axis free

/// The frame a mode's flags refer to.
enum class ModeFrame : uint8_t {
  world = 0,  ///< the world axes
  tool = 1,   ///< the TCP's axes at the moment the mode was entered (fixed while it stays active)
};

/// One guidance mode (config guidance.modes[i]).
struct Mode {
  std::array<char, kModeNameChars> name{{'f', 'r', 'e', 'e', '\0'}};  ///< NUL-terminated, log column `mode`
  AxisMask free = kAllFree;        ///< free axes, at least one
  ModeFrame frame = ModeFrame::world;  ///< frame of the flags
  double scale = 1.0;              ///< (0, 1]: factor on the operator's wrench
  double max_speed_mps = 0.25;     ///< (0, safety.max_tcp_speed]: speed limit of P, flange, TCP, monitored points
  bool joint_space = false;        ///< space: joint: `free` bit i = joint i+1 (guidance/joint.cpp)
  Joints joint_inertia = (Joints() << 8, 8, 6, 0.3, 0.3, 0.2).finished();  ///< space joint: kg m^2, each > 0
  Joints joint_damping = (Joints() << 60, 60, 40, 3, 3, 2).finished();     ///< space joint: N m s/rad, each > 0
  /// True when the mode changes nothing: Cartesian, every axis free and the wrench unscaled.
  bool plain() const { return !joint_space && free == kAllFree && scale == 1.0; }
};

/// The configured modes; the first is active at boot.
struct ModeSet {
  std::array<Mode, kMaxModes> mode{};  ///< first `count` used
  int count = 1;                        ///< 1..kMaxModes
};

/// Index of the mode after `index` (cyclic), as the pendant's `mode` button selects it.
int next_mode(const ModeSet& s, int index);

/// The free subspace of an active mode: the mode's axes frozen in the world.
struct Subspace {
  Mat3 axes = Mat3::Identity();  ///< columns: the mode's x, y, z axes in the world (orthonormal)
  AxisMask free = kAllFree;      ///< free axes
  bool world = true;             ///< axes are the world's (components are then set exactly)
  /// True when no axis is locked.
  bool all_free() const { return (free & kAllFree) == kAllFree; }
  /// True when some translation (resp. rotation) is locked.
  bool locks_translation() const { return (free & 0x07) != 0x07; }
  bool locks_rotation() const { return (free & 0x38) != 0x38; }
};

/// The subspace of mode m entered with the TCP at orientation R_tcp (world).
Subspace subspace_of(const Mode& m, const Mat3& R_tcp);

/// The part of a world vector along the free translations (rotation = false) or
/// rotations (true): the locked components removed one by one (a component along
/// a locked mode axis is exactly zero in the world frame, zero to rounding in a
/// tool frame; a free component is untouched in the world frame).
Vec3 free_part(const Subspace& s, const Vec3& x, bool rotation);
/// Twist [v (m/s); w (rad/s)] at P (world) projected onto the free subspace, in place.
void project_twist(const Subspace& s, Vec3& v_mps, Vec3& w_radps);
/// Operator wrench [f (N); tau (N m)] at P (world): multiplied by `scale`, then projected, in place.
void project_wrench(const Subspace& s, double scale, Vec3& f_n, Vec3& tau_nm);

/// Rotation vector (rad, |.| <= pi) of a unit quaternion: q = exp(theta).
Vec3 quat_log(const Quat& q);

/// The pose the locked axes hold: P at mode entry (or where a ramp stopped).
struct Anchor {
  Vec3 r_m = Vec3::Zero();    ///< position of P (world, m)
  Quat q = Quat::Identity();  ///< orientation of P (unit)
};

/// Pose of P against the anchor, in the mode's axes: [d; theta] with
/// d = axes^T (r - r_a) (m) and theta = axes^T log(R R_a^T) (rad, world
/// rotation vector); the free components set to 0, so what is left is the
/// drift of the locked axes.
Vec6 locked_error(const Subspace& s, const Anchor& a, const Vec3& r_m, const Quat& q);

/// Deadbeat hold: the locked components of the pose against the anchor are
/// removed (translation: r - sum_locked a_i (a_i . (r - r_a)); rotation:
/// R = exp(theta_free) R_a when a rotation is locked). The free components
/// stay (to rounding).
void hold_pose(const Subspace& s, const Anchor& a, Vec3& r_m, Quat& q);

// ---------------------------------------------------------------------------
// Mode change while guiding: the transition ramp
// ---------------------------------------------------------------------------

/// Share of each joint's acceleration limit a transition ramp may use (the
/// rest is left for the free axes and the Jacobian's change along the path).
constexpr double kRampAccelFraction = 0.5;
/// Longest transition ramp, s (near a singularity the joint rates of a small
/// twist are large; the inverse kinematics' own bounds still hold there).
constexpr double kRampMax_s = 1.0;

/// Time (s, 0..t_max_s) over which a linear ramp of the flange twist change
/// dtwist_flange ([v (m/s); w (rad/s)], world) keeps every joint's
/// acceleration within fraction * ddq_max: T = max_i |J^-1 dtwist|_i /
/// (fraction ddq_max_i), J the geometric flange Jacobian (world) at the
/// joints of the switch. 0 for a zero change; t_max_s when J is singular or
/// an input is not finite.
double ramp_time_s(const Mat6& J_flange, const Vec6& dtwist_flange, const Joints& ddq_max_radps2, double fraction,
                   double t_max_s);

/// A running transition: the twist along the newly locked axes decays
/// linearly, s(t) = 1 - t/T, and the speed limit moves linearly from v_from to v_to.
struct SwitchRamp {
  bool active = false;
  Vec6 twist0 = Vec6::Zero();  ///< [v; w] at P (world) along the locked axes at the switch
  double T_s = 0.0;            ///< duration, s (>= 0)
  double t_s = 0.0;            ///< time since the switch, s
  double v_from_mps = 0.0;     ///< speed limit at the switch (the speed then, at least v_to)
  double v_to_mps = 0.0;       ///< the new mode's max_speed
};

/// Plans the transition of a switch: the twist at P (world) along the newly
/// locked axes `twist_locked`, T from ramp_time_s, speeds in m/s.
SwitchRamp make_ramp(const Vec6& twist_locked, double T_s, double speed_now_mps, double v_to_mps);

/// One step of dt_s: the ramp's twist at the end of the step (twist0 s(t+dt))
/// and its exact integral over the step (m, rad: twist0 times the integral of
/// s); advances t and ends the ramp when t >= T.
void ramp_step(SwitchRamp& r, double dt_s, Vec6& twist_end, Vec6& displacement);

/// The speed limit (m/s) ahead_s after the ramp's present time (v_to when inactive).
double ramp_speed_limit(const SwitchRamp& r, double ahead_s = 0.0);

// ---------------------------------------------------------------------------
// Walls inside the free subspace
// ---------------------------------------------------------------------------

/// brake_into_walls (wtp/control/brake.hpp) with the correction taken along
/// the free part of each wall normal, so the braked velocity stays in the
/// free subspace: v += g (into - allowed) / (g . n), g = free_part(n). A wall
/// whose normal has no free translational part (g . n <= 1e-9) cannot be
/// approached by translating and is left to the containment guard. Returns
/// true if v was changed.
bool brake_into_walls_free(const control::WallSet& walls, double limit_m, double a_mps2, double dt_s,
                           const Vec3& r_P, const Mat3& R_P, const Vec3* points_P_m, int n, const Subspace& s,
                           Vec3& v_mps, const Vec3& w_radps, double stop_time_s);

/// Containment guard of a held step (r0, q0) -> (r1, q1): no point (offsets
/// from P in P) may end deeper than max(max_pen, its start depth) behind a
/// wall. The excess is taken back along the free part of the wall normal,
/// then, if some remains (a rotation, a normal without a free part), the step
/// is scaled back (fraction of the translation and the rotation, bisection);
/// the start pose is always admissible. Returns true if (r1, q1) was changed.
bool contain_free_step(const control::WallSet& walls, double max_pen_m, const Vec3& r0, const Quat& q0,
                       const Vec3* points_P_m, int n, const Subspace& s, Vec3& r1, Quat& q1);

// ---------------------------------------------------------------------------
// The state of the active mode
// ---------------------------------------------------------------------------

/// What the guiding source keeps about the active mode.
struct State {
  bool active = false;  ///< a mode was entered since guiding started
  int mode = 0;         ///< index of the entered mode
  Subspace sub{};       ///< its free subspace (frozen at entry)
  Anchor anchor{};      ///< the pose the locked axes hold
  SwitchRamp ramp{};          ///< transition after a switch while guiding
  /// True when the filters' output must be projected and held this cycle.
  bool constrained() const { return ramp.active || !sub.all_free(); }
};

/// Enters mode `index` of `set` at pose (r, q) of P with the TCP at R_tcp:
/// subspace frozen, anchor = the pose, no ramp.
void enter(const ModeSet& set, int index, const Vec3& r_m, const Quat& q, const Mat3& R_tcp, State& st);

}  // namespace guidance
}  // namespace wtp

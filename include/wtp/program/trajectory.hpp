// Layer 2: production playback of a taught program (README, "Production playback").
//
// One trajectory for the whole program, not one per segment:
//  - every leg (the motion towards one program point) runs along a path q(s),
//    s in [0, 1]: joint interpolation (`move: joint`) or the TCP on a straight
//    line with its orientation by slerp (`move: linear`, joints by the
//    closed-form IK nearest to the previous joints, refused when that leaves
//    the joint limits, changes the arm branch or passes a singularity);
//  - the path speed ds/dt follows a jerk-limited profile built from velocity
//    ramps with a trapezoidal acceleration (the 7-phase S-curve of the
//    Ruckig / Kroeger family, written here for a scalar path): rest-to-rest it
//    is the time-optimal S-curve for the leg's path limits, which come from
//    the joint speed / acceleration / jerk limits along the path (dq/ds and
//    d2q/ds2 sampled) and from the Cartesian limits (TCP cap, monitored
//    points);
//  - a blended point (fly-by radius r > 0) is passed by overlapping the end
//    ramp of one leg with the start ramp of the next, both with the same
//    duration and shape, and adding their joint displacements: the velocity
//    is then a convex combination of the two legs' velocities (continuous,
//    within every speed limit), the corner is cut inside the sphere of radius
//    r around the point (each ramp covers at most the part of its leg that is
//    within r of the point, judged on the TCP from the forward kinematics),
//    and the ramps' common duration is chosen so that the sum of the two
//    accelerations and jerks stays within the limits;
//  - fine points (r = 0) are reached exactly (the leg ends at s = 1, at rest);
//  - a speed override (10/25/50/75/100 %) and a stop request act on one
//    time-scaling factor k: the trajectory runs on its own clock tau with
//    dtau/dt = k, and k ramps with |dk/dt| <= m min_i A_i/V_i and
//    |d2k/dt2| <= m min_i J_i/V_i, where m = kOverrideMargin is the share of
//    every acceleration and jerk limit the profiles leave free for it; so the
//    joint accelerations stay within their limits while k changes;
//  - step mode: a plan through one point only (begin with first == last);
//  - the walls (TrajParams::walls, config/program.md "Walls"): before a plan
//    moves the robot, every leg of it (the first one from wherever the robot
//    stands) is checked: no watched point (flange, TCP, monitored points) may
//    go deeper than walls.max_depth_m behind any wall anywhere on the leg.
//    The check bounds the depth between samples: on a joint leg
//    q(s) = q0 + s d a point x fixed to the flange has
//    |d2x/ds2| <= M = sum_ij |d_i| |d_j| r_max(i,j), r_k a bound of the
//    point's distance from joint axis k (from the DH lengths), so on [a, b]
//    its depth is at most the larger of the depths at a and b plus
//    M (b - a)^2 / 8; on a linear leg the TCP's depth is linear in s and a
//    point at distance r from the TCP has M = |w|^2 r (w the slerp's rotation
//    vector). An interval whose bound is within the allowed depth is done;
//    else it is halved, down to the width at which M h^2 / 8 is
//    kWallSampleError_m, where a bound still beyond refuses (so a refusal
//    means the path really goes deeper than allowed - kWallSampleError_m).
//    A leg far from every wall costs its two end samples. One leg that fails
//    refuses the whole plan (nothing moves: TrajError::wall, wall_hit() says
//    where). A blend is kept only when the blended corner is proven inside as
//    well: near the point each leg's depth is at most the point's plus
//    z max(0, rate into the wall) + z^2 M / 2 (z the blend's share of the
//    leg, the rate from dx/ds at the corner), and the superposed joint motions add at most
//    sum_ij |a_i| |b_j| r_max(i,j) (a, b the two legs' joint motions in the
//    blend); else the point is passed as a fine point.
//
// Real time: every buffer is allocated in the constructor and configure()
// (boot time); begin() is O(1) and the planning itself runs in step(), a
// bounded number of work units per call (TrajParams::plan_units_per_step):
// first the wall check of every leg, then the legs a few ahead of the
// motion; playback starts once the wall check is complete and the first leg
// (and its successor, for its blend) is planned. Every sample step() returns is checked: finite, within the joint
// position and speed limits, the joint acceleration (finite difference)
// within its limit and the monitored points within max_point_speed_mps;
// anything else ends the playback with a fault and the last good sample.
// No exceptions, no heap after construction, no I/O, no clock reads.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "wtp/kin/kin.hpp"
#include "wtp/math/math.hpp"
#include "wtp/program/recorder.hpp"

namespace wtp {

/// `move` of a program point: how the motion towards it is interpolated.
enum class MoveType : uint8_t {
  joint = 0,   ///< joint interpolation (the default)
  linear = 1,  ///< TCP on a straight line, orientation by slerp
};

/// One program point with the playback fields (README, "Production playback"; keys `joints`,
/// `move`, `speed`, `blend`, `dwell`, units in the names as in ProgramPoint).
struct MotionPoint {
  Joints joints = Joints::Zero();   ///< `joints`, rad
  MoveType move = MoveType::joint;  ///< `move`: joint | linear, of the motion towards this point
  double speed_mps = 0.0;           ///< `speed`: TCP speed cap of that motion, m/s (>= 0.001); 0 = absent
  double blend_m = -1.0;            ///< `blend`: fly-by radius, m (0 = fine, else >= 0.001); < 0 = absent (program.blend)
  double dwell_s = 0.0;             ///< `dwell`: rest here, s (0 or >= 0.01); a point with a dwell is a fine point
  double force_n = 0.0;             ///< `force`: press with this along tool z towards and on this point, N (>= 0; 0 = off)
};

/// Share of every acceleration and jerk limit the profiles leave free for the
/// override / stop ramps of the time scaling (see the file comment).
constexpr double kOverrideMargin = 0.2;
/// Cartesian speeds are planned at this share of their limit (the path is
/// sampled; the margin covers what falls between samples and inside blends).
constexpr double kCartesianMargin = 0.97;
/// Samples per leg for the path limits (joint legs) ...
constexpr int kJointLegSamples = 32;
/// ... and for linear legs (each sample is one closed-form IK and one Jacobian solve).
constexpr int kLinearLegSamples = 48;
/// Largest part of a leg (in s) a blend may use at each end.
constexpr double kMaxBlendShare = 0.4;
/// Default jerk limit: this many times the acceleration limit, 1/s (200 rad/s^3 on J1-J3 of the Smart SiX).
constexpr double kDefaultJerkPerAccel_1ps = 10.0;
/// The override steps of the pendant's speed_up / speed_down, in order.
constexpr std::array<double, 5> kOverrideSteps{{0.10, 0.25, 0.50, 0.75, 1.00}};
/// Slowest TCP speed cap a point may ask for, m/s (1 mm/s; a slower `speed` is refused).
constexpr double kMinLegSpeed_mps = 0.001;
/// Smallest fly-by radius a point may ask for, m (0 = fine; below 1 mm is refused: it is no blend).
constexpr double kMinLegBlend_m = 0.001;
/// Shortest rest a point may ask for, s (0 = none; below 10 ms is refused).
constexpr double kMinLegDwell_s = 0.01;
/// Most walls of the wall check (the configuration's limit).
constexpr int kMaxPlanWalls = 8;
/// Most watched points of the wall check: the flange, the TCP and 8 monitored points.
constexpr int kMaxWatched = 10;
/// Largest amount by which a watched point's depth may exceed the sampled one between two
/// samples of the wall check at its finest, m: the finest sample step of a leg follows from it.
constexpr double kWallSampleError_m = 0.0005;
/// Finest wall-check sample step of a leg is at least 2^-kWallMaxHalvings of it (the
/// between-sample bound then grows beyond kWallSampleError_m, still added).
constexpr int kWallMaxHalvings = 12;

/// The walls every planned motion is checked against (config/program.md, "Walls").
struct PlanWalls {
  PlanWalls() {
    point_m.fill(Vec3::Zero());
    normal.fill(Vec3::UnitX());
    flange_m.fill(Vec3::Zero());
  }
  int count = 0;                              ///< walls, 0..kMaxPlanWalls (0: no wall check)
  std::array<Vec3, kMaxPlanWalls> point_m{};  ///< a point of each wall's plane, world, m
  std::array<Vec3, kMaxPlanWalls> normal{};   ///< unit normal of each wall into the allowed region, world
  int watched = 0;                            ///< watched points, 0..kMaxWatched
  std::array<Vec3, kMaxWatched> flange_m{};   ///< each watched point in the flange frame, m
  double max_depth_m = 0.0;                   ///< deepest a watched point may go behind a wall on any motion, m (>= 0)
};

/// Velocity ramp of a path parameter: speed from v0 to v0 + dv in tau seconds,
/// acceleration trapezoidal (rising for rho*tau, flat, falling for rho*tau),
/// so the jerk is piecewise constant; symmetric, so it covers (2 v0 + dv) tau / 2.
struct Ramp {
  double v0 = 0.0;   ///< speed at the start, 1/s (path units)
  double dv = 0.0;   ///< speed change, 1/s (any sign)
  double tau = 0.0;  ///< duration, s (>= 0; 0 = no ramp)
  double rho = 0.5;  ///< share of tau in each jerk phase, (0, 0.5]
  /// Distance covered, path units.
  double distance() const { return (2.0 * v0 + dv) * 0.5 * tau; }
  /// Distance s, speed v, acceleration a, jerk j at time t in [0, tau] from the ramp's start.
  void eval(double t, double& s, double& v, double& a, double& j) const;
};

/// The shortest ramp from v0 by dv with |acceleration| <= a_max and |jerk| <= j_max (both > 0).
Ramp fastest_ramp(double v0, double dv, double a_max, double j_max);

/// Why a plan was refused or a playback ended early.
enum class TrajError : uint8_t {
  none = 0,
  bad_params,            ///< a limit is not finite / not > 0, fraction outside (0, 1]
  not_configured,        ///< configure() was not called (or failed)
  too_many_points,       ///< more than kMaxProgramPoints points
  not_finite,            ///< a joint value or field of a point is not finite, or the start is not
  joint_limit,           ///< a point or the start is outside the joint limits
  bad_field,             ///< speed, blend or dwell outside its range (below its minimum, negative)
  bad_index,             ///< first / last outside the program, or an empty program
  linear_unreachable,    ///< a linear leg leaves the workspace
  linear_out_of_limits,  ///< a linear leg is reachable only outside the joint limits
  linear_branch,         ///< a linear leg changes the arm branch (shoulder, elbow or wrist flip)
  linear_singular,       ///< a linear leg passes (too) near a singularity
  linear_end_mismatch,   ///< the linear leg's IK ends in another arm configuration than the taught joints
  output_check,          ///< a sample failed the output check (non-finite or out of limits): fault
  wall,                  ///< a leg takes a watched point deeper behind a wall than allowed (wall_hit())
};

/// One line saying what the error means.
const char* traj_error_text(TrajError e);

/// Limits and robot model of the trajectory generator.
struct TrajParams {
  kin::KinParams kin;  ///< robot model and joint position limits
  /// Joint speed limits, rad/s (> 0); default: kin.dq_max_radps.
  Joints max_speed_radps = kin::KinParams{}.dq_max_radps;
  /// Joint acceleration limits, rad/s^2 (> 0); default: kin.ddq_max_radps2.
  Joints max_accel_radps2 = kin::KinParams{}.ddq_max_radps2;
  /// Joint jerk limits, rad/s^3 (> 0); default kDefaultJerkPerAccel_1ps x the acceleration limits.
  Joints max_jerk_radps3 = kDefaultJerkPerAccel_1ps * kin::KinParams{}.ddq_max_radps2;
  /// Share of the joint speed, acceleration and jerk limits used (program.playback_speed), (0, 1];
  /// also the default TCP speed cap: fraction x max_point_speed_mps.
  double fraction = 0.5;
  /// Hard Cartesian limit of the monitored points (safety.max_tcp_speed), m/s (> 0).
  double max_point_speed_mps = 0.25;
  /// Largest speed of the monitored points (P, flange, TCP) at (q, dq); may be null (TCP only).
  PointSpeedFn point_speed = nullptr;
  const void* point_speed_ctx = nullptr;  ///< passed to point_speed
  Pose flange_T_tcp;                      ///< the TCP w.r.t. the flange
  double default_blend_m = 0.0;           ///< program.blend: radius of points without `blend`, m (>= 0)
  double tolerance_m = 0.001;             ///< program.playback_tolerance_m; radii below it are fine points
  /// Planning work per step() (one unit ~ one joint-leg sample; a linear sample is two), >= 4.
  int plan_units_per_step = 12;
  /// The walls and watched points every leg is checked against (count 0: none).
  PlanWalls walls{};
};

/// One reference of the playback.
struct TrajSample {
  Joints q = Joints::Zero();   ///< joint reference, rad
  Joints dq = Joints::Zero();  ///< joint speed reference, rad/s
  int target = -1;             ///< program index of the point being approached (-1: none)
  int last_point = -1;         ///< program index of the last point reached or passed (-1: none)
  bool done = false;           ///< the plan is finished (at rest on its last point, or idle)
  bool at_point = false;       ///< resting on last_point, or passing it (blend) in this step
  bool dwell = false;          ///< resting on a point for its dwell
  bool planning = false;       ///< at rest waiting for the planner (start of a plan)
  bool paused = false;         ///< stopped on the path by request_stop() (resume() continues)
  bool fault = false;          ///< the output check failed: q, dq are the last good sample
  bool refused = false;        ///< the plan was refused before it moved (once; error, error_point say why)
  TrajError error = TrajError::none;  ///< why the plan ends early (the failing leg), or the fault
  int error_point = -1;        ///< program index of the point whose leg failed
  double speed_scale = 1.0;    ///< current time scaling k (the override as applied), [0, 1]
};

/// Plans and plays a program of up to kMaxProgramPoints MotionPoints.
class Trajectory {
 public:
  /// Allocates every buffer (boot time).
  Trajectory();
  /// Sets the limits (boot time); false (err set) if a limit is not finite or not > 0.
  bool configure(const TrajParams& p, TrajError* err = nullptr);
  /// Copies the program (O(count); refused while active): finite joints within the limits, speed 0
  /// or >= kMinLegSpeed_mps, blend < 0, 0 or >= kMinLegBlend_m, dwell 0 or >= kMinLegDwell_s, at
  /// most kMaxProgramPoints. On refusal err / bad_point say why and where.
  bool load(const MotionPoint* pts, int count, TrajError* err = nullptr, int* bad_point = nullptr);
  /// Appends one point (false when full, invalid or while active).
  bool append(const MotionPoint& pt);
  /// Touch-up: point i (0 <= i < point_count()) takes joints q, keeping its other fields. False
  /// (nothing changed) while active, for a bad index, or q not finite or outside the limits. O(1).
  bool replace_joints(int i, const Joints& q);
  /// Deletes point i (0 <= i < point_count()); the later points move up one. last_point() follows
  /// the points: the deleted point itself becomes the one before it (not resting on it). False
  /// (nothing changed) while active or for a bad index. O(point_count()).
  bool remove(int i);
  /// Number of points loaded.
  int point_count() const { return plan_.count; }
  /// The loaded point i (0 <= i < point_count()).
  const MotionPoint& point(int i) const { return plan_.pts[size_t(i)]; }

  /// Starts a plan from q_now (at rest) through the points first, first +- 1, ..., last (either
  /// direction; first == last: one point, the step mode). O(1): the planning runs in step().
  /// False (err set) on a bad index, a non-finite q_now or one outside the limits.
  bool begin(const Joints& q_now, int first, int last, TrajError* err = nullptr);
  /// `play`: begin() from the point after last_point() to the end (from point 0 when at the end).
  bool play(const Joints& q_now, TrajError* err = nullptr);
  /// `step_fwd`: begin() to the point after last_point() only.
  bool step_forward(const Joints& q_now, TrajError* err = nullptr);
  /// `step_back`: begin() to the point before last_point() (to last_point() itself when the robot is
  /// not resting on it).
  bool step_back(const Joints& q_now, TrajError* err = nullptr);

  /// Sets the speed override, (0, 1] (values outside are clamped to [0.10, 1]); applied smoothly.
  void set_override(double factor);
  /// `speed_up` / `speed_down`: the next / previous step of kOverrideSteps; false at the end.
  bool speed_up();
  bool speed_down();
  /// The override asked for, (0, 1].
  double override_factor() const { return run_.override; }
  /// Ramps the time scaling to 0: the robot stops on the path (sample.paused once at rest).
  void request_stop();
  /// After request_stop(): ramps the time scaling back to the override; false if nothing to resume.
  bool resume();
  /// Abandons the plan at once (the caller ramps the robot to rest from the last sample).
  void cancel();
  /// True between begin() and the end of the plan (or a fault / cancel).
  bool active() const { return run_.mode != Mode::idle && run_.mode != Mode::done; }
  /// Program index of the last point reached or passed (-1: none).
  int last_point() const { return run_.last_point; }
  /// True when the robot rests on last_point() (as far as this generator knows).
  bool at_point() const { return run_.at_point; }
  /// Tells the generator where the robot is after it was moved by other means (guiding):
  /// last point `idx` (-1: none), not resting on it.
  void set_position(int idx) { run_.last_point = idx; run_.at_point = false; }

  /// Advances by dt_s (> 0) and returns the reference; plans at most plan_units_per_step first.
  TrajSample step(double dt_s);

  /// Boot-time / non-RT check of a whole plan from q_start through every point: runs the planner
  /// to its end without moving. True when every leg can be played; else err and bad_point (the
  /// program index of the failing leg's point). Leaves the generator idle.
  bool validate(const Joints& q_start, TrajError* err, int* bad_point);
  /// Duration of the planned motion at 100 % (s), after validate() or once the plan is complete;
  /// dwells excluded. Negative when unknown.
  double planned_duration_s() const;
  /// Where the last plan refused for a wall (TrajError::wall) went behind it; point -1: none.
  const WallHit& wall_hit() const { return wall_.hit; }
  /// Blends of the last plan passed as fine points because their corner was not proven inside the walls.
  int wall_fine_points() const { return wall_.wall_fine; }

 private:
  enum class Mode : uint8_t { idle = 0, waiting, running, done };
  enum class LegState : uint8_t { empty = 0, setup, analyzing, analyzed, finalized, failed };

  // A leg's speed profile along its path parameter s: up to 5 jerk-limited stages.
  struct LegProfile {
    bool has_in = false, has_out = false;
    std::array<Ramp, 5> st{};        // stages
    std::array<double, 6> ts{};      // stage start times (local), ts[n] = T
    std::array<double, 5> ss{};      // stage start distances
    int nst = 0;
    double T = 0.0;                  // duration on the trajectory clock
    double t0 = 0.0;                 // start on the trajectory clock
    double tau_out = 0.0;            // overlap with the next leg (0 = fine end)
    Ramp in{};                       // start ramp given by the previous blend
  };

  struct Leg {
    int point = -1;                  // program index of the target
    Joints q0 = Joints::Zero();      // start joints
    Joints q1 = Joints::Zero();      // end joints (the point's)
    MoveType move = MoveType::joint;
    double cap_mps = 0.0;            // TCP speed cap
    double r_in_m = 0.0, r_out_m = 0.0;  // blend radius at the start / end point (0 = fine)
    double dwell_s = 0.0;            // rest at the end
    bool zero = false;               // no motion
    // linear path: TCP p0 + s dp, orientation slerp(Q0, Q1, s) = exp(s [w]) R0
    Vec3 p0 = Vec3::Zero(), dp = Vec3::Zero(), w = Vec3::Zero();
    Quat Q0 = Quat::Identity(), Q1 = Quat::Identity();
    uint8_t branch = 0;
    // path limits (per unit s)
    double Vs = 0.0, As = 0.0, Js = 0.0;
    Joints g0 = Joints::Zero(), g1 = Joints::Zero();      // dq/ds at s = 0, 1
    Joints gmax = Joints::Zero(), hmax = Joints::Zero();  // max |dq/ds|, max |d2q/ds2|
    double zone_in = 0.0, zone_out = 0.0;                 // blend zones, s units
    LegProfile prof{};               // its speed profile along s
    // runtime
    Joints seed = Joints::Zero();    // IK seed of a linear leg
    // wall check: bounds of the joint motion within the blend zones at each end, rad
    Joints dev_head = Joints::Zero(), dev_tail = Joints::Zero();
    LegState state = LegState::empty;
    TrajError err = TrajError::none;
  };

  // planning
  bool begin_dir(const Joints& q_now, int first, int last, int dir, TrajError* err);
  double radius_of(const MotionPoint& m) const;
  void plan_some(int units);
  void setup_leg(int l);
  int analyze_some(int l, int units);
  bool path_at(Leg& L, double s, Joints& q, Joints& g, bool update_seed);
  void finish_analysis(int l);
  void finalize(int l, bool force_fine);
  bool build_profile(Leg& L, double v_out, double tau_out, double rho_out, bool has_out);
  double profile_distance(const Leg& L, double Vc, bool has_out, double v_out, double tau_out,
                          double rho_out) const;
  void leg_eval(const Leg& L, double t, double& s, double& v) const;
  bool leg_state(Leg& L, double t_local, Joints& q, Joints& dq_dtau, bool update_seed);
  void fail_leg(int l, TrajError e);
  void update_scale(double dt_s);
  bool check_output(const Joints& q, const Joints& dq, double dt_s);
  TrajSample hold_sample() const;
  // the phases of step()
  bool start_playing(TrajSample& o);           // false: o is the sample (refused, still planning)
  bool leave_point(double dt, TrajSample& o);  // at a fine point: false while it stays (o the sample)
  bool fail_output(int point);                 // the output check failed at the leg to `point`: done
  bool stop_at_fine_end(const Leg& C, double dt);  // the fine end of leg C reached: rest there
  bool pass_blend(double tau);                 // blends into the next leg; true when its point was passed
  TrajSample superpose(double tau, double dt, bool passed);  // the sample of the active legs at tau
  // wall check
  void configure_walls();
  int wall_check_some(int units);
  void wall_setup(int l);
  void wall_depths(double s, double* f) const;
  void wall_interval();
  void wall_finish(int l);
  double joint_curvature(int watched, const Joints& d) const;
  bool blend_inside_walls(int l) const;

  // The limits scaled for planning.
  struct ScaledLimits {
    Joints V = Joints::Zero(), A = Joints::Zero(), J = Joints::Zero();  // joint speed, acceleration, jerk
    double kdot_max = 0.0, kddot_max = 0.0;                             // override rate limits
  };
  // The program and its legs.
  struct Plan {
    std::vector<MotionPoint> pts;
    int count = 0;
    std::vector<Leg> legs;
    int n_legs = 0;       // legs of the plan
    int end_legs = 0;     // legs that can be played (a failing leg cuts the plan)
    int first = 0, dir = 1;
    Joints q_start = Joints::Zero();
  };
  // The planner's progress (one leg analysed at a time) and its scratch.
  struct Analysis {
    int leg = 0;          // leg being analyzed
    int next_final = 0;   // next leg to finalize
    int sample = 0;       // next sample of the leg being analyzed
    bool set_up = false;  // leg `leg` is set up
    std::vector<Vec3> tcp;  // TCP positions at the samples (joint legs)
    Joints prev_q = Joints::Zero(), prev_g = Joints::Zero();
    double tcp_per_s = 0.0, pt_per_s = 0.0;
  };
  // Playing the plan.
  struct Run {
    Mode mode = Mode::idle;
    int cur = 0;          // leg being played (the first not yet finished)
    double tau = 0.0;     // trajectory clock, s
    bool holding = false; // resting at the fine end of leg cur
    double dwell_left = 0.0;
    double k = 1.0, kdot = 0.0, k_target = 1.0;  // speed scale, its rate, where it goes
    double override = 1.0;
    bool stop_req = false;
    int last_point = -1;
    bool at_point = false;
    int passed_leg = -1;  // last leg whose point was reported passed
    Joints q_out = Joints::Zero(), dq_out = Joints::Zero();
    bool have_out = false;
    TrajError err = TrajError::none;
    int err_point = -1;
    bool fault = false;
  };
  // wall check (see the file comment)
  static constexpr int kWallCombos = kMaxPlanWalls * kMaxWatched;
  using WallDepths = std::array<double, kWallCombos>;
  struct WallSpan {                  // an interval [a, b] of a leg still to be judged
    double a = 0.0, b = 0.0;
    WallDepths fa{}, fb{};           // depths at a and b, per (watched point, wall)
  };
  struct WallCheck {
    int combos = 0;                  // walls x watched points (0: no check)
    std::array<std::array<double, 6>, kMaxWatched> reach{};  // bound of each point's distance from axis k, m
    std::array<Vec3, kMaxWatched> tcp_off{};  // each watched point in the TCP frame, m
    int leg = 0;                     // next leg to check
    int phase = 0;                   // leg `leg`: 0 set up, 1 sample its start, 2 its end, 3 judge intervals
    bool w_joint = true;             // the leg is a joint line (or no motion)
    bool w_zero = false;             // the leg does not move
    bool w_failed = false;           // an interval of the leg failed at the finest step
    Joints w_q0 = Joints::Zero(), w_d = Joints::Zero();
    Vec3 w_p0 = Vec3::Zero(), w_dp = Vec3::Zero();
    Quat w_Q0 = Quat::Identity(), w_Q1 = Quat::Identity();
    std::array<double, kMaxWatched> w_M{};  // curvature bound of each point's path, m per unit s^2
    double w_hmin = 1.0;             // finest interval width
    std::array<WallSpan, kWallMaxHalvings + 2> stack{};  // intervals to judge (leftmost on top)
    int depth = 0;                   // its size
    WallDepths w_deep{}, w_bound{}, w_deep_s{};  // deepest sample, largest failing bound, where
    WallHit hit{};
    int wall_fine = 0;
  };

  TrajParams p_;
  bool configured_ = false;
  ScaledLimits lim_;
  Plan plan_;
  Analysis an_;
  Run run_;
  WallCheck wall_;
};

}  // namespace wtp

// Teaching: the taught points and the continuous recording of the path
// (the Recorder of the teach stage) and the program events they become for
// the program writer. The production playback of a program is
// trajectory.hpp's. Allocation-free.
#pragma once
#include <array>
#include <cstdint>

#include "wtp/math/math.hpp"
#include "wtp/math/types.hpp"

namespace wtp {

constexpr int kMaxProgramPoints = 256;   ///< waypoints a program can hold

/// Largest Cartesian point speed (m/s) of the monitored points for joints q
/// moving at dq; provided by the caller (forward kinematics + Jacobian).
using PointSpeedFn = double (*)(const void* ctx, const Joints& q, const Joints& dq);

/// Recorder of taught points and of the continuous path (RT side: fixed arrays).
struct RecordedPoint {
  double t_s = 0.0;           ///< time since boot, s
  Joints q = Joints::Zero();  ///< joint references, rad
  Vec3 tcp = Vec3::Zero();    ///< TCP position, m (world)
  Quat quat = Quat::Identity();  ///< TCP orientation
};

/// Where a planned motion was found to take a watched point too far behind a
/// wall (trajectory.hpp, TrajError::wall; config/program.md "Walls").
struct WallHit {
  int point = -1;         ///< program index of the point the motion goes towards
  int from = -1;          ///< program index it starts from; -1: the pose the robot stood in
  uint8_t move = 0;       ///< MoveType of the motion (0 joint, 1 linear)
  int wall = -1;          ///< index of the wall (the configuration's walls, in order)
  int watched = -1;       ///< index of the watched point (0 flange, 1 TCP, 2 + i tool.monitored_points[i])
  double depth_m = 0.0;   ///< deepest depth of that point behind that wall found on the motion, m
  double bound_m = 0.0;   ///< proven bound of its depth on the whole motion (> the allowed depth), m
  double s = 0.0;         ///< where the deepest depth was found: share of the motion, [0, 1] (1 = the point)
  double allowed_m = 0.0; ///< the deepest a watched point may go behind a wall, m
};

/// A play / step refused before the robot moved (ProgramEvent::refused): the
/// program module's one-line text says why (program_motion.hpp).
struct PlanRefusal {
  uint8_t error = 0;   ///< the TrajError (trajectory.hpp), never none
  int8_t button = -1;  ///< Button that asked for the motion (play, step_fwd, step_back)
  int point = -1;      ///< program index of the point whose motion was refused
  WallHit wall{};      ///< TrajError::wall: which point, which wall, how deep
};

/// Program-file events from the real-time side to the program writer.
struct ProgramEvent {
  enum Kind : uint8_t { point = 0, path_start, path_sample, path_stop, flush, refused, touch_up, delete_point };
  Kind kind = point;  ///< what happened
  RecordedPoint pt;   ///< the point (joints, TCP) it happened at (refused: the pose the robot stays in;
                      ///< touch_up: the new pose of the point)
  PlanRefusal refusal{};  ///< kind refused: why (the program file is not touched)
  /// The point's index in the session's playback program (point: where the taught point was
  /// appended, -1 not playable; touch_up / delete_point: the point changed, -1 none was chosen).
  int index = -1;
  bool applied = false;   ///< touch_up / delete_point: the playback program was changed (else why not: index)
};

/// Teaching: turns the pendant's record_point / record_toggle edges into
/// program events, in ready and guiding. A continuous recording (toggle) takes
/// one path sample per period while guiding.
class Recorder {
 public:
  /// Most events one step makes (a point, a toggle, a path sample).
  static constexpr int kMaxEventsPerStep = 3;
  /// period_s (> 0): path sampling period (1 / program.record_rate_hz).
  void configure(double period_s) { period_s_ = period_s > 0 ? period_s : 0.02; }
  /// One control cycle after the safety step: box state st, time t_s, button
  /// edges. make() returns the RecordedPoint of the references being sent
  /// (called only when an event needs one). Writes up to kMaxEventsPerStep
  /// events into out (cap >= kMaxEventsPerStep); returns their count.
  template <class Make>
  int step(BoxState st, double t_s, ButtonMask edges, Make&& make, ProgramEvent* out, int cap) {
    if (st != BoxState::guiding && st != BoxState::ready) return 0;
    int n = 0;
    auto push = [&](ProgramEvent::Kind k, const RecordedPoint& p) {
      if (n >= cap) return;
      out[n] = ProgramEvent{};
      out[n].kind = k;
      out[n++].pt = p;
    };
    if (edges & (1u << unsigned(Button::record_point))) {
      ++points_;
      push(ProgramEvent::point, make());
    }
    if (edges & (1u << unsigned(Button::record_toggle))) {
      recording_ = !recording_;
      push(recording_ ? ProgramEvent::path_start : ProgramEvent::path_stop, make());
      next_path_s_ = t_s;
    }
    if (recording_ && st == BoxState::guiding && t_s + 1e-9 >= next_path_s_) {
      push(ProgramEvent::path_sample, make());
      ++samples_;
      next_path_s_ += period_s_;
      if (next_path_s_ < t_s) next_path_s_ = t_s + period_s_;
    }
    return n;
  }
  bool recording() const { return recording_; }  ///< a continuous recording is on
  uint32_t points() const { return points_; }     ///< points taught so far
  uint32_t path_samples() const { return samples_; }  ///< path samples taken so far

 private:
  double period_s_ = 0.02, next_path_s_ = 0;
  bool recording_ = false;
  uint32_t points_ = 0, samples_ = 0;
};

}  // namespace wtp

// Layer 2 (program module): the significant points of a continuous recording
// (config/program.md, "Significant points"): the fewest program points whose
// production playback passes within a tolerance of every recorded sample.
//
//  1. Ramer-Douglas-Peucker on the TCP path: a sample run [a, b] is replaced
//     by its chord when every sample between lies within eps =
//     kReduceChordShare x tolerance
//     of the chord's segment (and its orientation within
//     kReduceAngleTolerance_rad of the chord's slerp), else it is split at
//     the sample farthest from it. So every sample is within eps of the
//     polyline through the kept samples (the classic bound of the method).
//  2. Each kept sample becomes a point `move: linear` with a `speed` (the
//     recorded TCP speed over the samples of its motion, capped) and, at the
//     corners, a `blend` radius r with r sin(phi / 2) <= tolerance - eps for
//     the turn phi there (a corner cut symmetrically inside the sphere of
//     radius r stays that close to the corner's two sides); the blend is
//     also at most kMaxBlendShare of the shorter side. What proves the bound
//     is the check:
//  3. The check: the program is played by the very trajectory generator of
//     production playback (Trajectory, the box's limits), the joint
//     references sampled at the box's period, the TCP from their forward
//     kinematics; every recorded sample must lie within tolerance of that
//     played polyline. Where a sample does not, the motion it belongs to is
//     refined: the blend of a corner it lies next to is halved (below 1 mm:
//     a fine point), else the motion is split at its sample farthest from the
//     played path; a motion the generator refuses (a linear move through a
//     singularity, out of reach) is split, or becomes a joint move between
//     two neighbouring samples. The check is run again until it passes.
// Not real-time: it allocates; run by the program writer thread and
// `wtp reduce`.
#pragma once
#include <string>
#include <vector>

#include "wtp/program/program_file.hpp"
#include "wtp/program/trajectory.hpp"

namespace wtp {

/// Largest angle between a sample's TCP orientation and the chord's slerp that
/// the reduction leaves out, rad (0.02 rad, about 1.1 deg).
constexpr double kReduceAngleTolerance_rad = 0.02;
/// Share of the tolerance the chords may take (the rest is the blends' room).
constexpr double kReduceChordShare = 0.7;
/// Playback period of the check, s (the box's control period).
constexpr double kReduceCheckPeriod_s = 0.002;
/// The played path is kept as the TCP positions of the steps that moved it at
/// least this far from the last one kept, m: a sample's distance from the
/// nearest of them is an upper bound of its distance from the played path.
constexpr double kReducePlayedSpacing_m = 0.0002;
/// Most check-and-refine rounds before the reduction gives up.
constexpr int kReduceMaxRounds = 40;

/// What the reduction is asked for.
struct ReduceParams {
  double tolerance_m = 0.002;     ///< program.path_tolerance: largest sample-to-playback distance, m (> 0)
  double max_speed_mps = 0.125;   ///< cap of each point's `speed`, m/s (the default playback cap)
  int max_points = kMaxProgramPoints;  ///< most points the result may have (room left in the program), >= 2
  /// Earliest `t` of a point, s: the program's last point's (a file's times never decrease); a
  /// sample recorded before it gives its point this time.
  double not_before_s = 0.0;
};

/// The significant points and how well their playback follows the samples.
struct ReduceResult {
  std::vector<ProgramPoint> points;  ///< the points to append, in order (empty on failure)
  double worst_m = 0.0;              ///< largest distance of a sample from the played path, m
  int worst_sample = -1;             ///< the sample it is, index into the path
  int rdp_points = 0;                ///< points after step 1 (before refinement)
  int rounds = 0;                    ///< check rounds run
  double played_s = 0.0;             ///< duration of the checked playback at 100 %, s
  std::string error;                 ///< why it failed: one line ("" on success)
};

/// Ramer-Douglas-Peucker on the TCP positions and orientations of path[first..last]:
/// the indices of the kept samples (first and last always), ascending. eps_m > 0.
std::vector<int> rdp_indices(const std::vector<ProgramPoint>& path, double eps_m, double angle_rad);

/// Distance of x from the segment [a, b], m.
double segment_distance(const Vec3& x, const Vec3& a, const Vec3& b);

/// Reduces a continuous recording (at least 2 samples, as recorded: joints and
/// the TCP pose from them) to its significant points, checked on a trajectory
/// generator configured with `tp` (the production playback's limits, robot and
/// tool). False with out.error when no program within max_points passes the check.
bool reduce_path(const std::vector<ProgramPoint>& path, const ReduceParams& p, const TrajParams& tp,
                 ReduceResult& out);

}  // namespace wtp

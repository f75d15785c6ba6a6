// Taught program file (config/program.md): strict loader and exact
// serializer (%.17g, so a write/read round trip gives the same doubles).
// No file I/O here: the files module (wtp/files/files.hpp) reads and writes the
// file (atomically). Not real-time: boot time and the non-RT helper thread.
#pragma once
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "wtp/math/math.hpp"
#include "wtp/yaml/yaml.hpp"

namespace wtp {

/// How playback moves towards a point (config/program.md `move`).
enum class MoveKind : uint8_t {
  joint = 0,  ///< joint interpolation (the default)
  linear      ///< the TCP on a straight line, orientation by slerp
};
/// `joint` | `linear`.
const char* to_string(MoveKind m);

/// Fastest accepted `speed` of a point, m/s (the Cartesian limit of config/keys.md).
constexpr double kMaxPointSpeed_mps = 0.25;
/// Slowest accepted `speed` of a point, m/s (1 mm/s).
constexpr double kMinPointSpeed_mps = 0.001;
/// Largest accepted `blend` radius, m.
constexpr double kMaxBlend_m = 1.0;
/// Smallest accepted non-zero `blend` radius, m (1 mm: program.playback_tolerance_m at most).
constexpr double kMinBlend_m = 0.001;
/// Longest accepted `dwell`, s.
constexpr double kMaxDwell_s = 3600.0;
/// Shortest accepted non-zero `dwell`, s (10 ms).
constexpr double kMinDwell_s = 0.01;
/// Largest `force` a file may hold, N (half the largest program.contact_force; the
/// configured bound, half of program.contact_force, is checked by check_program_forces).
constexpr double kMaxPointForce_n = 500.0;

/// One taught point or path sample. The optional fields (config/program.md) are
/// empty when absent from the file, meaning the defaults: move joint, speed
/// program.playback_speed x the limit, blend program.blend, no dwell.
struct ProgramPoint {
  double t_s = 0.0;                   ///< s since boot, finite, >= 0
  Vec6 joints = Vec6::Zero();         ///< rad, within the joint limits (board/robot.md)
  Vec3 tcp = Vec3::Zero();            ///< TCP position, world, m
  Quat quat = Quat::Identity();       ///< TCP orientation, unit, file order [w, x, y, z]
  std::optional<MoveKind> move;       ///< `move`: joint | linear
  std::optional<double> speed_mps;    ///< `speed`: TCP speed cap towards this point, [0.001, 0.25] m/s
  std::optional<double> blend_m;      ///< `blend`: fly-by radius, 0 (stop exactly here) or [0.001, 1] m
  std::optional<double> dwell_s;      ///< `dwell`: rest at this point, 0 or [0.01, 3600] s
  std::optional<double> force_n;      ///< `force`: press along tool z towards and on this point, [0, 500] N (0 = off)
  Mark force_mark{};                  ///< where `force` is in the file (0:0 absent)
  Mark mark{};                        ///< where the point starts in the file it was loaded from (0:0 none)
};

/// The taught program.
struct Program {
  std::string robot = "comau_smart_six";  ///< robot model, only comau_smart_six
  std::string created;                    ///< creation time, ISO 8601 UTC (e.g. 2026-12-12T10:00:00Z)
  std::vector<ProgramPoint> points;       ///< taught waypoints, in teaching order, at most kMaxProgramFilePoints
  std::vector<ProgramPoint> path;         ///< optional continuous recording, at most kMaxPathSamples
  std::string source;                     ///< the file it was loaded from, for messages ("" none; not written)
};

/// Largest accepted | |q| - 1 | of a quaternion in a program file.
constexpr double kProgramQuatTolerance = 1e-6;
/// Most `points` in a file (the playback holds 256, kMaxProgramPoints).
constexpr std::size_t kMaxProgramFilePoints = 256;
/// Most `path` samples in a file (400 s at the default 50 Hz recording); a
/// recorder must stop at this many, or the file it writes cannot be loaded.
constexpr std::size_t kMaxPathSamples = 20000;
/// Largest distance between a point's `tcp` and the forward kinematics of its
/// joints with the configured tool, m.
constexpr double kProgramTcpTolerance_m = 0.001;
/// Largest angle between a point's `quat` and that forward kinematics, rad.
constexpr double kProgramQuatAngleTolerance_rad = 0.001;

/// Loads and validates a program from its text (6 joints within the joint
/// limits, finite tcp, unit quaternion within kProgramQuatTolerance,
/// non-decreasing t, optional fields in range, at most kMaxProgramFilePoints
/// points and kMaxPathSamples path samples, counted while parsing). With
/// `flange_T_tcp` (the configured tool: flange_T_tcp(cfg)), each point's
/// tcp must lie within kProgramTcpTolerance_m and its quat within
/// kProgramQuatAngleTolerance_rad of the forward kinematics of its joints;
/// nullptr skips that check. `name` stands for the file name in messages. On
/// any problem every error goes to `diag`, false is returned and `out` is
/// untouched. Limits: InputKind::program.
bool load_program_string(const std::string& text, const std::string& name, Program& out, Diagnostics& diag,
                         const Pose* flange_T_tcp = nullptr);

/// Checks every point's `force` against the cell's contact stop: at most half
/// of program.contact_force (contact_force_n), so that the pressing force stays
/// well clear of the stop. Each point above it is an error at its `force`
/// (`p.yaml:4:90: points[1].force: must be at most 20 N, half of
/// program.contact_force (got 25)`); false when there is one.
bool check_program_forces(const Program& p, double contact_force_n, Diagnostics& diag);

/// YAML text of a program; doubles as %.17g (exact round trip); optional
/// fields written only when set. Non-finite values are written as .nan/.inf,
/// which the loader refuses.
std::string serialize_program(const Program& p);

}  // namespace wtp

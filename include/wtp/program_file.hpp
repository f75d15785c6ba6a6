// Taught program file (CONTRACT section 8): strict loader, exact serializer
// (%.17g, so a write/read round trip gives the same doubles) and a power-cut
// safe atomic writer. Not real-time: called from the non-RT helper thread.
#pragma once
#include <string>
#include <vector>

#include "wtp/math.hpp"
#include "wtp/yaml.hpp"

namespace wtp {

/// One taught point or path sample.
struct ProgramPoint {
  double t_s = 0.0;                   ///< s since boot, finite, >= 0
  Vec6 joints = Vec6::Zero();         ///< rad
  Vec3 tcp = Vec3::Zero();            ///< TCP position, world, m
  Quat quat = Quat::Identity();       ///< TCP orientation, unit, file order [w, x, y, z]
};

/// The taught program.
struct Program {
  std::string robot = "comau_smart_six";  ///< robot model, only comau_smart_six
  std::string created;                    ///< creation time, ISO 8601 UTC (e.g. 2026-12-12T10:00:00Z)
  std::vector<ProgramPoint> points;       ///< taught waypoints, in teaching order
  std::vector<ProgramPoint> path;         ///< optional continuous recording
};

/// Largest accepted | |q| - 1 | of a quaternion in a program file.
constexpr double kProgramQuatTolerance = 1e-6;

/// Loads and validates a program file (6 finite joints, finite tcp, unit
/// quaternion within kProgramQuatTolerance, non-decreasing t). On any problem
/// every error goes to `diag`, false is returned and `out` is untouched.
bool load_program(const std::string& path, Program& out, Diagnostics& diag);
/// Same from a string; `name` stands for the file name in messages.
bool load_program_string(const std::string& text, const std::string& name, Program& out, Diagnostics& diag);

/// YAML text of a program; doubles as %.17g (exact round trip). Non-finite
/// values are written as .nan/.inf, which load_program refuses.
std::string serialize_program(const Program& p);

/// Writes `content` to `path` atomically: temporary file in the same
/// directory, write, fsync, rename over `path`, fsync the directory. After a
/// power cut the file is the old or the new content, never a mix. Overwrites
/// an existing file (refusing is the caller's policy). False with `err` set
/// on failure; the temporary file is removed.
bool write_file_atomic(const std::string& path, const std::string& content, std::string* err = nullptr);

/// serialize_program + write_file_atomic.
bool write_program_atomic(const std::string& path, const Program& p, std::string* err = nullptr);

}  // namespace wtp

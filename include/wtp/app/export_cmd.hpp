// Layer 4: `wtp export --program P.yaml --format pdl2 [--name NAME] [--out F.pdl [--force]]
// [--config F]` (README, "Production playback"): loads a program file, exports it, writes
// stdout or F.
#pragma once
#include <string>
#include <vector>

#include "wtp/kin/kin.hpp"
#include "wtp/program/program_file.hpp"

namespace wtp {

/// Options of `wtp export`.
struct ExportOptions {
  std::string program;  ///< --program: the program file (required)
  std::string format;   ///< --format: pdl2 (the only one)
  std::string name;     ///< --name: PDL2 program name ("" = made from the program's file name)
  std::string out;      ///< --out: the file written atomically ("" = stdout)
  bool force = false;   ///< --force: --out may replace an existing file
  /// --config: the cell the program was taught on: its program.blend, program.move and
  /// program.playback_speed x safety.max_tcp_speed stand in for absent fields, its tool is $TOOL
  /// and every point's TCP is checked against it. "" = the built-in defaults (blend 0, joint,
  /// 0.125 m/s) and the tool the program's own points give.
  std::string config;
};

/// The flange -> TCP transform points were taught with (each holds its joints and the TCP pose
/// from them, so flange^-1 * TCP is the same for all); false with err
/// (`KEY[i].tcp: ...`) when one differs by more than 1e-6 m or rad. Empty pts: true, tool untouched.
bool taught_tool(const kin::KinParams& kp, const std::vector<ProgramPoint>& pts, const char* key, Pose& tool,
                 std::string* err);

/// Runs the export. Returns 0, or 2 with one line per problem on stderr as
/// `FILE:LINE:COL: key.path: what (got X)`; nothing is written then.
int cmd_export(const ExportOptions& o);

}  // namespace wtp

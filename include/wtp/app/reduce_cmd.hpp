// Layer 4: `wtp reduce --program P.yaml [--tolerance M] --out Q.yaml [--force]
// [--config F]` (config/program.md, "Significant points"): the significant
// points of P's continuous recording appended to its points, written to Q.
#pragma once
#include <string>

namespace wtp {

/// Options of `wtp reduce`.
struct ReduceOptions {
  std::string program;     ///< --program: the program file with a `path` (required)
  std::string tolerance;   ///< --tolerance: m, > 0 ("" = the configuration's program.path_tolerance)
  std::string out;         ///< --out: the program written atomically (required)
  bool force = false;      ///< --force: --out may replace an existing file
  /// --config: the cell the program was taught on (its limits, walls and tool play the check;
  /// every point's TCP is checked against its tool). "" = the built-in defaults and the tool of
  /// the recording's own samples.
  std::string config;
};

/// Runs the reduction. Returns 0, or 2 with one line per problem on stderr as
/// `FILE:LINE:COL: key.path: what (got X)` (no path in P, a tolerance not > 0,
/// Q existing without --force, a recording no points can follow); nothing is
/// written then.
int cmd_reduce(const ReduceOptions& o);

}  // namespace wtp

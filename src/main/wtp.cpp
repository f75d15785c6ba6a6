// The `wtp` command: check | run | sim | export | reduce (README, "The `wtp` command").
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "wtp/app/app.hpp"
#include "wtp/app/export_cmd.hpp"
#include "wtp/app/reduce_cmd.hpp"
#include "wtp/yaml/yaml.hpp"

namespace {

const char* kUsage =
    "usage: wtp <command> [options]\n"
    "\n"
    "commands:\n"
    "  check --config F            validate the configuration and print its summary\n"
    "  run   --config F            boot the box on the board named in F until a stop signal\n"
    "  sim   --config F --scenario S [--log L.csv] [--program-out P.yaml [--force]]\n"
    "        [--program-in P.yaml] [--tool-out T.yaml] [--realtime] [--seed N]\n"
    "                              run the executive against the simulated cell\n"
    "  export --program P.yaml --format pdl2 [--name NAME] [--out F.pdl [--force]] [--config F]\n"
    "                              write the program as a COMAU PDL2 program\n"
    "  reduce --program P.yaml [--tolerance M] --out Q.yaml [--force] [--config F]\n"
    "                              append the significant points of P's recording\n"
    "\n"
    "exit status: 0 ok, 1 runtime failure, 2 invalid input\n"
    "`wtp <command> --help` describes one command.\n";

const char* kCheckHelp =
    "usage: wtp check --config F\n"
    "Validates F (every key typed and range-checked; unknown keys are errors) and prints\n"
    "a summary: robot, sensor, tool, virtual tool, walls, limits and the slot table with\n"
    "budgets. Problems are printed one per line as FILE:LINE:COL: key.path: what (got X).\n"
    "Exit 0 valid, 2 invalid.\n";

const char* kRunHelp =
    "usage: wtp run --config F [--scenario S] [--log L.csv] [--program-out P.yaml [--force]]\n"
    "               [--program-in P.yaml] [--tool-out T.yaml] [--duration S]\n"
    "Boots the box on the board named in F (sim: the simulated cell in real time; cell:\n"
    "Comedi, C4G UDP, SocketCAN) and runs until a stop signal (or --duration seconds).\n"
    "SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM, SIGTSTP and the other\n"
    "terminating signals (board/cli.md, \"Signals\") stop it in order: the robot is\n"
    "brought to a hold, the C4G is told to leave open mode, the log and program are\n"
    "flushed, the meta file is written; SIGPIPE, SIGXFSZ, SIGTTIN and SIGTTOU are ignored.\n"
    "On board: sim the operator comes from --scenario or from the pendant tool\n"
    "(scripts/pendant.py, CAN over UDP). --tool-out writes the tool file of an accepted\n"
    "tool identification (pendant `identify`; refuses an existing file unless --force).\n"
    "Nothing is written before every input and output has been checked and the box\n"
    "booted; each output is locked, and a second run on one of them is refused. A log,\n"
    "program or tool file write that fails is reported at once and stops the run the\n"
    "same way.\n"
    "Exit 0 (also after a stop signal), 1 runtime failure (also a failed write), 2 invalid\n"
    "input (also an output another run is writing).\n";

const char* kSimHelp =
    "usage: wtp sim --config F --scenario S [--log L.csv] [--program-out P.yaml [--force]]\n"
    "               [--program-in P.yaml] [--tool-out T.yaml] [--realtime] [--seed N]\n"
    "Runs the executive against the simulated cell driven by scenario S, on a virtual\n"
    "clock (deterministic: same scenario and seed give the same log) unless --realtime.\n"
    "--log writes the run log (CSV) and L.meta.yaml beside it; --program-out writes the\n"
    "taught program (refuses an existing file unless --force); --program-in loads the\n"
    "program that `play` on the pendant plays back; --tool-out writes the tool file of an\n"
    "accepted tool identification (refuses an existing file unless --force).\n"
    "Every input and output is checked, the program planned and the box booted before\n"
    "any file is touched; each output is locked, and a second run on one is refused. A\n"
    "write that fails during the run is reported at once and stops it (the robot brought\n"
    "to a hold); a stop signal (as for `wtp run`) stops it the same way, and the summary\n"
    "and the meta file say it is incomplete (the simulated time reached, complete: false).\n"
    "Exit 0 the scenario ran to its end (faults it caused are in the log), 1 it did not\n"
    "(a stop signal, a failed write), 2 invalid input (also an output another run is\n"
    "writing).\n";

const char* kExportHelp =
    "usage: wtp export --program P.yaml --format pdl2 [--name NAME] [--out F.pdl [--force]]\n"
    "                  [--config F]\n"
    "Writes the taught program P as a COMAU PDL2 program that the C4G runs without the box:\n"
    "one motion per point, in order (MOVE TO {joints} for joint points, MOVE LINEAR TO POS(...)\n"
    "for linear ones, MOVEFLY ... ADVANCE with $FLY_DIST for blended ones, $LIN_SPD, DELAY for\n"
    "a dwell), $TOOL before the first motion. --name is the program name (default: made from\n"
    "the file name): a letter, then letters, digits or _, at most 31, not a PDL2 reserved\n"
    "word. Without --out the program goes to stdout; --out refuses an existing file unless\n"
    "--force, is locked while written and written only once every check has passed.\n"
    "--config F: the cell the program was taught on; its program.blend,\n"
    "program.move and program.playback_speed stand in for absent fields and its tool is $TOOL\n"
    "(each point's TCP is checked against it); without it the built-in defaults and the tool\n"
    "of the program's own points.\n"
    "Problems are printed one per line as FILE:LINE:COL: key.path: what (got X).\n"
    "Exit 0 written, 2 invalid input.\n";

const char* kReduceHelp =
    "usage: wtp reduce --program P.yaml [--tolerance M] --out Q.yaml [--force] [--config F]\n"
    "Writes Q: the program P with the significant points of its continuous recording (`path`)\n"
    "appended to its points, as the box appends them when a recording ends: the fewest linear\n"
    "points (with blend and speed) whose playback passes within M metres (default\n"
    "program.path_tolerance, 0.002) of every recorded sample, checked by playing them with the\n"
    "production playback's limits. The whole path is reduced as one recording; the raw path\n"
    "stays. --config F: the cell the program was taught on (limits, walls, tool; each point's\n"
    "TCP is checked against its tool); without it the built-in defaults and the tool of the\n"
    "recording's own samples. --out refuses an existing file unless --force and is written\n"
    "atomically once every check has passed.\n"
    "Problems are printed one per line as FILE:LINE:COL: key.path: what (got X).\n"
    "Exit 0 written, 2 invalid input (no path in P, M not > 0, Q existing without --force).\n";

bool is_help(const char* a) { return std::strcmp(a, "--help") == 0 || std::strcmp(a, "-h") == 0; }

int bad_usage(const char* what, const char* arg) {
  // The argument quoted with its control characters escaped: one line whatever it holds.
  std::fprintf(stderr, "wtp: %s%s%s\n", what, arg ? ": " : "", arg ? wtp::escape_one_line(arg).c_str() : "");
  std::fprintf(stderr, "try 'wtp --help'\n");
  return 2;
}

// The value after option argv[i] into dst (i moves on to it); false when it is missing.
bool take_value(int argc, char** argv, int& i, std::string& dst) {
  if (i + 1 >= argc) return false;
  dst = argv[++i];
  return true;
}

int export_main(int argc, char** argv) {
  wtp::ExportOptions o;
  for (int i = 2; i < argc; ++i) {
    const char* a = argv[i];
    auto value = [&](std::string& dst) { return take_value(argc, argv, i, dst); };
    if (is_help(a)) { std::fputs(kExportHelp, stdout); return 0; }
    if (std::strcmp(a, "--program") == 0) { if (!value(o.program)) return bad_usage("--program needs a file", nullptr); }
    else if (std::strcmp(a, "--format") == 0) { if (!value(o.format)) return bad_usage("--format needs a name", nullptr); }
    else if (std::strcmp(a, "--name") == 0) { if (!value(o.name)) return bad_usage("--name needs a name", nullptr); }
    else if (std::strcmp(a, "--out") == 0) { if (!value(o.out)) return bad_usage("--out needs a file", nullptr); }
    else if (std::strcmp(a, "--config") == 0) { if (!value(o.config)) return bad_usage("--config needs a file", nullptr); }
    else if (std::strcmp(a, "--force") == 0) o.force = true;
    else return bad_usage("unknown option for export", a);
  }
  if (o.program.empty()) return bad_usage("--program P.yaml is required", nullptr);
  if (o.format.empty()) return bad_usage("--format pdl2 is required", nullptr);
  if (o.force && o.out.empty()) return bad_usage("--force goes with --out", nullptr);
  return wtp::cmd_export(o);
}

int reduce_main(int argc, char** argv) {
  wtp::ReduceOptions o;
  for (int i = 2; i < argc; ++i) {
    const char* a = argv[i];
    auto value = [&](std::string& dst) { return take_value(argc, argv, i, dst); };
    if (is_help(a)) { std::fputs(kReduceHelp, stdout); return 0; }
    if (std::strcmp(a, "--program") == 0) { if (!value(o.program)) return bad_usage("--program needs a file", nullptr); }
    else if (std::strcmp(a, "--tolerance") == 0) { if (!value(o.tolerance)) return bad_usage("--tolerance needs metres", nullptr); }
    else if (std::strcmp(a, "--out") == 0) { if (!value(o.out)) return bad_usage("--out needs a file", nullptr); }
    else if (std::strcmp(a, "--config") == 0) { if (!value(o.config)) return bad_usage("--config needs a file", nullptr); }
    else if (std::strcmp(a, "--force") == 0) o.force = true;
    else return bad_usage("unknown option for reduce", a);
  }
  if (o.program.empty()) return bad_usage("--program P.yaml is required", nullptr);
  if (o.out.empty()) return bad_usage("--out Q.yaml is required", nullptr);
  return wtp::cmd_reduce(o);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) { std::fputs(kUsage, stderr); return 2; }
  const char* cmd = argv[1];
  if (is_help(cmd)) { std::fputs(kUsage, stdout); return 0; }
  if (std::strcmp(cmd, "export") == 0) return export_main(argc, argv);
  if (std::strcmp(cmd, "reduce") == 0) return reduce_main(argc, argv);
  const bool is_check = std::strcmp(cmd, "check") == 0;
  const bool is_run = std::strcmp(cmd, "run") == 0;
  const bool is_sim = std::strcmp(cmd, "sim") == 0;
  if (!is_check && !is_run && !is_sim) return bad_usage("unknown command", cmd);

  wtp::AppOptions o;
  for (int i = 2; i < argc; ++i) {
    const char* a = argv[i];
    auto value = [&](std::string& dst) { return take_value(argc, argv, i, dst); };
    if (is_help(a)) {
      std::fputs(is_check ? kCheckHelp : is_run ? kRunHelp : kSimHelp, stdout);
      return 0;
    }
    std::string num;
    if (std::strcmp(a, "--config") == 0) { if (!value(o.config)) return bad_usage("--config needs a file", nullptr); }
    else if (is_check) return bad_usage("unknown option for check", a);
    else if (std::strcmp(a, "--scenario") == 0) { if (!value(o.scenario)) return bad_usage("--scenario needs a file", nullptr); }
    else if (std::strcmp(a, "--log") == 0) { if (!value(o.log)) return bad_usage("--log needs a file", nullptr); }
    else if (std::strcmp(a, "--program-out") == 0) { if (!value(o.program_out)) return bad_usage("--program-out needs a file", nullptr); }
    else if (std::strcmp(a, "--program-in") == 0) { if (!value(o.program_in)) return bad_usage("--program-in needs a file", nullptr); }
    else if (std::strcmp(a, "--tool-out") == 0) { if (!value(o.tool_out)) return bad_usage("--tool-out needs a file", nullptr); }
    else if (std::strcmp(a, "--force") == 0) o.force = true;
    else if (std::strcmp(a, "--quiet") == 0) o.quiet = true;
    else if (is_sim && std::strcmp(a, "--realtime") == 0) o.realtime = true;
    else if (is_sim && std::strcmp(a, "--seed") == 0) {
      if (!value(num)) return bad_usage("--seed needs a number", nullptr);
      char* end = nullptr;
      o.seed = std::strtoull(num.c_str(), &end, 0);
      if (num.empty() || *end != '\0' || num[0] == '-') return bad_usage("--seed is not a non-negative integer", num.c_str());
    } else if (is_run && std::strcmp(a, "--duration") == 0) {
      if (!value(num)) return bad_usage("--duration needs seconds", nullptr);
      char* end = nullptr;
      o.duration_s = std::strtod(num.c_str(), &end);
      if (num.empty() || *end != '\0' || !(o.duration_s > 0)) return bad_usage("--duration is not a positive number", num.c_str());
    } else return bad_usage("unknown option", a);
  }
  if (o.config.empty()) return bad_usage("--config F is required", nullptr);
  if (is_sim && o.scenario.empty()) return bad_usage("--scenario S is required", nullptr);
  if (o.force && o.program_out.empty() && o.tool_out.empty())
    return bad_usage("--force goes with --program-out or --tool-out", nullptr);
  if (is_check) return wtp::cmd_check(o);
  if (is_run) return wtp::cmd_run(o);
  return wtp::cmd_sim(o);
}

// The instruction budget of one major frame: callgrind counts the
// instructions executed inside wtp_rig_measured_minor (the executive and every
// slot of the box as deployed, guiding with the simulated cell, the cell
// advanced outside) over N major frames; the figure per frame must not grow
// by more than the committed tolerance (10 %) over tests/bench/budget.json.
//
// The driver is this binary itself (a disabled test, selected by filter,
// under valgrind): the same tests/bench/box_rig.hpp code that
// `build/bench/bench_box --frame-driver=N` runs for scripts/run-bench.sh.
// The budget is for the default build (-O2 -g); skipped in AddressSanitizer
// builds and when valgrind is not installed. Takes about 2 s.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "../bench/box_rig.hpp"

namespace {

constexpr int kFrames = 500;  // 1 s of guiding

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// "key": number from a flat JSON object; false when absent.
bool json_number(const std::string& text, const std::string& key, double& out) {
  std::smatch m;
  const std::regex re("\"" + key + "\"\\s*:\\s*([-+0-9.eE]+)");
  if (!std::regex_search(text, m, re)) return false;
  out = std::strtod(m[1].str().c_str(), nullptr);
  return true;
}

// Total Ir of a callgrind output file ("totals:" or "summary:" line).
bool callgrind_total(const std::string& path, double& ir) {
  std::ifstream f(path);
  std::string line;
  bool found = false;
  while (std::getline(f, line)) {
    if (line.rfind("totals:", 0) == 0 || line.rfind("summary:", 0) == 0) {
      ir = std::strtod(line.c_str() + line.find(':') + 1, nullptr);
      found = true;
    }
  }
  return found;
}

// The driver (runs only when selected explicitly, under valgrind).
TEST(InstructionBudget, DISABLED_Driver) {
  const char* n = std::getenv("WTP_FRAME_DRIVER");
  ASSERT_EQ(wtp::rig::run_frame_driver(n ? std::atoi(n) : kFrames, 1.0, "config/cell.yaml"), 0);
}

TEST(InstructionBudget, MajorFrameWithinCommittedBudget) {
  // (Not run by make test-asan: valgrind cannot run a sanitized binary, and the
  // budget is the -O2 build's.)
  ASSERT_EQ(std::system("valgrind --version >/dev/null 2>&1"), 0)
      << "valgrind not installed (scripts/install-deps.sh installs it)";
  const std::string budget_text = slurp("tests/bench/budget.json");
  double budget = 0, tolerance = 0.10;
  ASSERT_TRUE(json_number(budget_text, "instructions_per_major_frame", budget))
      << "tests/bench/budget.json: no instructions_per_major_frame (run from the repository root)";
  json_number(budget_text, "tolerance", tolerance);
  ASSERT_GT(budget, 0.0);

  char self[4096];
  const ssize_t len = readlink("/proc/self/exe", self, sizeof self - 1);
  ASSERT_GT(len, 0);
  self[len] = '\0';
  const std::string out = "/tmp/wtp_budget_callgrind." + std::to_string(getpid());
  const std::string cmd = "WTP_FRAME_DRIVER=" + std::to_string(kFrames) +
                          " valgrind --tool=callgrind --collect-atstart=no"
                          " --toggle-collect=wtp_rig_measured_minor --callgrind-out-file=" + out + " " +
                          std::string(self) +
                          " --gtest_also_run_disabled_tests --gtest_filter=InstructionBudget.DISABLED_Driver"
                          " >" + out + ".log 2>&1";
  const int rc = std::system(cmd.c_str());
  ASSERT_EQ(rc, 0) << cmd << "\n" << slurp(out + ".log");
  double ir = 0;
  ASSERT_TRUE(callgrind_total(out, ir)) << out;
  std::remove(out.c_str());
  std::remove((out + ".log").c_str());
  const double per_frame = ir / kFrames;
  std::printf("instructions per major frame: %.0f (budget %.0f, limit %.0f, %+.1f %%)\n", per_frame, budget,
              budget * (1.0 + tolerance), 100.0 * (per_frame / budget - 1.0));
  RecordProperty("instructions_per_major_frame", std::to_string(int64_t(per_frame)));
  EXPECT_LE(per_frame, budget * (1.0 + tolerance))
      << "one major frame grew by more than " << 100 * tolerance << " % over tests/bench/budget.json";
  // A frame that does (almost) nothing means the driver did not measure the box.
  EXPECT_GT(per_frame, 0.2 * budget);
}

}  // namespace

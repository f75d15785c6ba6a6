// Power loss while the taught program is written (config/program.md: written
// atomically, temporary file + fsync + rename). Processes are killed with
// SIGKILL at random moments, which stops them as a power cut would stop the
// firmware (no handler, no flush); after each kill the program file must be
// the complete old or the complete new version, and every file left beside it
// must be a temporary that cannot be mistaken for the program.
//   1. build/program_writer_stress rewrites a file in a loop through
//      write_program_atomic with growing, fully predictable versions: 200 kills.
//   2. build/wtp sim --program-out on a teaching session with 45 record_point
//      presses and a continuous recording (tests/data/scenarios/teach_many.yaml):
//      100 kills; each surviving file must be a prefix (exactly, bit for bit) of
//      the program of an unkilled run; the temporaries the kills leave are removed by
//      the next run (a final run to its end leaves none).
//   3. build/wtp sim --program-in P --program-out Q on a touch-up session
//      (config/scenarios/i_touch.yaml, Q starting as a copy of P): 40 kills;
//      Q must hold either P's points or the points after the touch-up, never
//      anything else.
#include <gtest/gtest.h>

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "wtp/files/files.hpp"
#include "../support/sim_rig.hpp"

namespace wtp {
namespace {

std::string stress_binary() {
  const char* e = std::getenv("WTP_STRESS_BIN");
  return e != nullptr && e[0] != '\0' ? std::string(e) : std::string("build/program_writer_stress");
}

/// Version v as src/tools/program_writer_stress.cpp writes it (J3 negative: inside its
/// -170..0 deg limit, which the program loader checks).
ProgramPoint stress_sample(long v, int i, int kind) {
  ProgramPoint p;
  p.t_s = double(v);
  for (int j = 0; j < 6; ++j)
    p.joints[j] = (j == 2 ? -1.0 : 1.0) * (1e-3 * double(v % 1000) + 1e-4 * i + 0.1 * j + 0.05 * kind);
  p.tcp = Vec3(0.5 + 1e-4 * i, double(v % 97) * 1e-3, 0.4);
  p.quat = Quat::Identity();
  return p;
}
Program stress_version(long v) {
  Program p;
  p.created = "2026-12-12T10:00:00Z";
  const int n = 1 + int(v % 64);
  for (int i = 0; i < n; ++i) p.points.push_back(stress_sample(v, i, 0));
  for (int i = 0; i < 8 * int(v % 64); ++i) p.path.push_back(stress_sample(v, i, 1));
  return p;
}

pid_t spawn(const std::vector<std::string>& argv) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open("/dev/null", O_WRONLY);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    std::vector<char*> a;
    for (const std::string& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    ::execv(a[0], a.data());
    ::_exit(127);
  }
  return pid;
}

/// Kills pid with SIGKILL after delay_s; returns true if it was still running (a real kill).
bool kill_after(pid_t pid, double delay_s) {
  timespec ts{time_t(delay_s), long((delay_s - double(time_t(delay_s))) * 1e9)};
  while (::nanosleep(&ts, &ts) != 0 && errno == EINTR) {
  }
  const bool alive = ::kill(pid, SIGKILL) == 0;
  int st = 0;
  while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  return alive && WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL;
}

/// Names in dir other than `keep`; each must be a hidden temporary of write_file_atomic
/// (".<keep>.tmp.<pid>.<n>") or the lock file of a killed run (".<keep>.lock", no lock
/// without its process), which no loader takes for the program. Returns how many;
/// removes them; bad gets the ones that could be mistaken for the program.
int leftovers(const std::string& dir, const std::string& keep, std::vector<std::string>& bad, bool remove = true,
              std::set<std::string>* names_out = nullptr) {
  int n = 0;
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) return 0;
  std::vector<std::string> names;
  while (dirent* e = ::readdir(d)) names.push_back(e->d_name);
  ::closedir(d);
  const std::string prefix = "." + keep + ".tmp.";
  for (const std::string& s : names) {
    if (s == "." || s == ".." || s == keep) continue;
    ++n;
    const bool ok = (s.rfind(prefix, 0) == 0 && s.size() > prefix.size() &&
                     s.compare(s.size() - 5, 5, ".yaml") != 0 && s.compare(s.size() - 4, 4, ".yml") != 0) ||
                    s == "." + keep + ".lock";
    if (!ok) bad.push_back(s);
    if (names_out && s != "." + keep + ".lock") names_out->insert(s);
    if (remove) ::unlink((dir + "/" + s).c_str());
  }
  return n;
}

bool same_point(const ProgramPoint& a, const ProgramPoint& b) {
  return a.t_s == b.t_s && a.joints == b.joints && a.tcp == b.tcp && a.quat.coeffs() == b.quat.coeffs();
}

ino_t inode_of(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0 ? st.st_ino : 0;
}

TEST(PowerLoss, AtomicWriterKilledAtRandomLeavesACompleteVersion) {
  const std::string bin = stress_binary();
  ASSERT_EQ(::access(bin.c_str(), X_OK), 0) << bin << " is not built";
  const std::string dir = testsupport::make_temp_dir("powerloss_stress");
  ASSERT_FALSE(dir.empty());
  const std::string name = "program.yaml", path = dir + "/" + name;
  std::mt19937_64 rng(424242);
  const int kKills = 200;
  int kills = 0, absent = 0, unchanged = 0, advanced = 0, temps = 0, broken = 0;
  long prev_v = 0, versions_seen = 0;
  for (int i = 0; i < kKills; ++i) {
    const double delay = double(rng() % 60000) * 1e-6;  // 0 .. 60 ms: start-up, load, several writes
    const pid_t pid = spawn({bin, path});
    ASSERT_GT(pid, 0);
    kills += kill_after(pid, delay);
    std::vector<std::string> bad;
    temps += leftovers(dir, name, bad);
    EXPECT_TRUE(bad.empty()) << "kill " << i << ": file that could be taken for the program: " << bad.front();
    const std::string text = testsupport::read_text(path);
    if (text.empty() && inode_of(path) == 0) {
      ++absent;
      EXPECT_EQ(prev_v, 0) << "kill " << i << ": the program file vanished";
      continue;
    }
    Program p;
    Diagnostics d;
    if (!load_program_string(text, path, p, d) || p.points.empty()) {
      ++broken;
      ADD_FAILURE() << "kill " << i << ": the file does not load: " << d.str();
      continue;
    }
    const long v = long(p.points[0].t_s);
    if (text != serialize_program(stress_version(v))) {
      ++broken;
      ADD_FAILURE() << "kill " << i << ": the file is not the complete version " << v;
      continue;
    }
    EXPECT_GE(v, prev_v) << "kill " << i << ": an older version came back";
    if (v == prev_v) ++unchanged;
    else ++advanced;
    versions_seen = std::max(versions_seen, v);
    prev_v = v;
  }
  std::printf("stress writer: %d kills (%d of a running writer): %d no file yet, %d old version kept, %d new version, "
              "%d torn/invalid; %d temporaries left by kills mid-write (hidden .%s.tmp.*); last version %ld\n",
              kKills, kills, absent, unchanged, advanced, broken, temps, name.c_str(), versions_seen);
  EXPECT_EQ(broken, 0);
  EXPECT_GE(kills, 150) << "the writer runs until killed";
  EXPECT_GT(advanced, 0) << "kills land after some writes";
  testsupport::remove_tree(dir);
}

TEST(PowerLoss, WtpKilledWhileTeachingLeavesTheOldOrANewCompleteProgram) {
  const std::string wtp = testsupport::wtp_binary();
  ASSERT_EQ(::access(wtp.c_str(), X_OK), 0) << wtp << " is not built";
  const std::string dir = testsupport::make_temp_dir("powerloss_wtp");
  ASSERT_FALSE(dir.empty());
  const std::string scen = "tests/data/scenarios/teach_many.yaml";
  auto argv = [&](const std::string& out) {
    return std::vector<std::string>{wtp, "sim", "--config", "config/cell.yaml", "--scenario", scen,
                                    "--program-out", out, "--force", "--seed", "3", "--quiet"};
  };
  // The program of an unkilled run, and how long a run takes here.
  const std::string ref_path = dir + "/reference.yaml";
  double run_s = 1e9;  // the shorter of two runs (the first one may be slowed by a cold cache)
  for (int k = 0; k < 2; ++k) {
    const auto w0 = std::chrono::steady_clock::now();
    std::string out;
    ASSERT_EQ(testsupport::run_process(argv(ref_path), &out), 0) << out;
    run_s = std::min(run_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count());
  }
  Program ref;
  Diagnostics d;
  ASSERT_TRUE(load_program(ref_path, ref, d)) << d.str();
  // The taught points (no playback fields) and, appended when the recording ends, its significant points
  // (each with a `blend`: 0 on the first and the last).
  size_t taught = 0, significant = 0;
  for (const ProgramPoint& pt : ref.points) (pt.blend_m ? significant : taught) += 1;
  ASSERT_EQ(taught, 45u) << "record_point presses of " << scen;
  ASSERT_GE(significant, 2u) << "significant points of the recording";
  ASSERT_GT(ref.path.size(), 500u) << "continuous recording 0.5 .. 11.8 s at 50 Hz";
  ::unlink(ref_path.c_str());

  Config cfg;
  std::string err;
  ASSERT_TRUE(testsupport::load_config_file("config/cell.yaml", cfg, &err)) << err;
  const double record_period_s = 1.0 / cfg.program.record_rate_hz;
  const std::string name = "program.yaml", path = dir + "/" + name;
  std::mt19937_64 rng(777);
  const int kKills = 100;
  int kills = 0, absent = 0, kept = 0, replaced = 0, complete = 0, broken = 0;
  std::set<std::string> temps;  // temporaries left by kills, left for the next run to remove
  for (int i = 0; i < kKills; ++i) {
    const ino_t before = inode_of(path);
    const double delay = double(rng() % 1000000) * 1e-6 * 0.85 * run_s;  // mostly while it writes
    const pid_t pid = spawn(argv(path));
    ASSERT_GT(pid, 0);
    kills += kill_after(pid, delay);
    std::vector<std::string> bad;
    leftovers(dir, name, bad, false, &temps);
    EXPECT_TRUE(bad.empty()) << "kill " << i << ": file that could be taken for the program: " << bad.front();
    const ino_t after = inode_of(path);
    if (after == 0) {
      ++absent;
      EXPECT_EQ(before, ino_t(0)) << "kill " << i << ": the program file vanished";
      continue;
    }
    (after == before ? kept : replaced) += 1;
    const std::string text = testsupport::read_text(path);
    Program p;
    Diagnostics dd;
    bool ok = load_program_string(text, path, p, dd);
    std::string why = dd.str();
    if (ok && text != serialize_program(p)) ok = false, why = "not a complete file as the writer writes it";
    if (ok && (p.points.size() > ref.points.size() || p.path.size() > ref.path.size())) ok = false, why = "too long";
    for (size_t k = 0; ok && k < p.points.size(); ++k)
      if (!same_point(p.points[k], ref.points[k])) ok = false, why = "point " + std::to_string(k) + " differs";
    for (size_t k = 0; ok && k < p.path.size(); ++k)
      if (!same_point(p.path[k], ref.path[k])) ok = false, why = "path sample " + std::to_string(k) + " differs";
    // Every version holds all events up to its write: the recording started before the first
    // point, and a version written at a point has the path up to the cycle before it.
    if (ok && p.path.empty()) ok = false, why = "no path (a truncated file?)";
    if (ok && !p.points.empty() && p.path.back().t_s < p.points.back().t_s - record_period_s - 1e-9)
      ok = false, why = "path ends before the last point (a truncated file?)";
    if (!ok) {
      ++broken;
      ADD_FAILURE() << "kill " << i << " after " << delay << " s: " << why;
      continue;
    }
    if (p.points.size() == ref.points.size() && p.path.size() == ref.path.size()) ++complete;
  }
  // A run to its end after the kills: it removes every temporary the killed runs left (at
  // start: their processes are gone) and its own (at exit), and writes the whole session.
  ASSERT_EQ(testsupport::run_process(argv(path), nullptr), 0);
  std::vector<std::string> bad;
  const int after_full_run = leftovers(dir, name, bad);
  EXPECT_EQ(after_full_run, 0) << "temporaries left after a run to its end";
  Program last;
  Diagnostics dl;
  ASSERT_TRUE(load_program(path, last, dl)) << dl.str();
  EXPECT_EQ(last.points.size(), ref.points.size());
  EXPECT_EQ(last.path.size(), ref.path.size());
  std::printf("wtp sim --program-out: %d kills (%d of a running process) within %.2f s runs: %d no file yet, "
              "%d old file kept, %d replaced by a newer version (%d of them the whole session), %d torn/invalid; "
              "%zu temporaries left by kills mid-write, %d after the next run to its end\n",
              kKills, kills, run_s, absent, kept, replaced, complete, broken, temps.size(), after_full_run);
  EXPECT_EQ(broken, 0);
  EXPECT_GE(kills, 50) << "most kills hit a running process";
  EXPECT_GT(replaced, 10);
  testsupport::remove_tree(dir);
}

// A touch-up rewrites the program at once: a kill at any moment leaves the old program or the new one.
TEST(PowerLoss, WtpKilledAroundATouchUpLeavesTheOldOrTheNewProgram) {
  const std::string wtp = testsupport::wtp_binary();
  ASSERT_EQ(::access(wtp.c_str(), X_OK), 0) << wtp << " is not built";
  const std::string dir = testsupport::make_temp_dir("powerloss_touch");
  ASSERT_FALSE(dir.empty());
  const std::string in = dir + "/scanned.yaml", ref_path = dir + "/touched_ref.yaml";
  auto sim = [&](const std::string& scen, std::vector<std::string> extra) {
    std::vector<std::string> a{wtp, "sim", "--config", "config/cell.yaml", "--scenario", scen, "--seed", "1", "--quiet"};
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  std::string out;
  ASSERT_EQ(testsupport::run_process(sim("config/scenarios/i_scan.yaml", {"--program-out", in}), &out), 0) << out;
  const auto touch_argv = [&](const std::string& q) {
    return sim("config/scenarios/i_touch.yaml", {"--program-in", in, "--program-out", q, "--force"});
  };
  const auto w0 = std::chrono::steady_clock::now();
  ASSERT_EQ(testsupport::run_process(touch_argv(ref_path), &out), 0) << out;
  const double run_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  Program old_p, new_p;
  Diagnostics d;
  ASSERT_TRUE(load_program(in, old_p, d)) << d.str();
  ASSERT_TRUE(load_program(ref_path, new_p, d)) << d.str();
  ASSERT_EQ(old_p.points.size(), new_p.points.size());
  int differ = 0;
  for (size_t k = 0; k < old_p.points.size(); ++k) differ += same_point(old_p.points[k], new_p.points[k]) ? 0 : 1;
  ASSERT_EQ(differ, 1) << "the touch-up changes one point";
  auto same_points = [](const Program& a, const Program& b) {
    if (a.points.size() != b.points.size()) return false;
    for (size_t k = 0; k < a.points.size(); ++k)
      if (!same_point(a.points[k], b.points[k])) return false;
    return true;
  };
  const std::string wdir = dir + "/out";  // the program alone: every other name there is a leftover
  ASSERT_EQ(::mkdir(wdir.c_str(), 0755), 0);
  const std::string name = "program.yaml", path = wdir + "/" + name;
  const std::string old_text = testsupport::read_text(in);
  std::mt19937_64 rng(4242);
  int kills = 0, old_kept = 0, new_seen = 0, broken = 0;
  for (int i = 0; i < 40; ++i) {
    {  // Q starts as a copy of P
      std::FILE* f = std::fopen(path.c_str(), "wb");
      ASSERT_NE(f, nullptr);
      ASSERT_EQ(std::fwrite(old_text.data(), 1, old_text.size(), f), old_text.size());
      std::fclose(f);
    }
    const double delay = double(rng() % 1000000) * 1e-6 * 1.1 * run_s;
    const pid_t pid = spawn(touch_argv(path));
    ASSERT_GT(pid, 0);
    kills += kill_after(pid, delay);
    std::vector<std::string> bad;
    leftovers(wdir, name, bad, true);
    for (const std::string& b : bad) ADD_FAILURE() << "kill " << i << ": left " << b;
    Program p;
    Diagnostics dd;
    if (!load_program(path, p, dd)) {
      ++broken;
      ADD_FAILURE() << "kill " << i << " after " << delay << " s: " << dd.str();
      continue;
    }
    if (same_points(p, old_p)) ++old_kept;
    else if (same_points(p, new_p)) ++new_seen;
    else {
      ++broken;
      ADD_FAILURE() << "kill " << i << " after " << delay << " s: neither the old nor the new program";
    }
  }
  std::printf("touch-up: %d kills (%d of a running process) within %.2f s runs: %d old program, %d new, %d other\n",
              40, kills, run_s, old_kept, new_seen, broken);
  EXPECT_EQ(broken, 0);
  EXPECT_GT(old_kept, 0);
  EXPECT_GT(new_seen, 0);
  testsupport::remove_tree(dir);
}

}  // namespace
}  // namespace wtp

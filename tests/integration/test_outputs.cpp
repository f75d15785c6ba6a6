// The outputs of a run (src/app/outputs.hpp; README.md, "Output files of
// `wtp sim` and `wtp run`"), in process: the program writer's failure report,
// safe-stop flag and retry, its point and path caps, the tool writer's retry by
// the same mechanism, the log's loud failure on a full disk (RLIMIT_FSIZE, in a
// child process) and the meta file's name. Then separate build/wtp ($WTP_BIN)
// processes: two runs on one output (the second refused, the first intact).
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "wtp/files/files.hpp"
#include "src/app/outputs.hpp"
#include "src/app/tool_writer.hpp"
#include "../support/sim_rig.hpp"

namespace wtp {
namespace {

ProgramEvent event(ProgramEvent::Kind k, double t_s, double j1_rad) {
  ProgramEvent e;
  e.kind = k;
  e.pt.t_s = t_s;
  e.pt.q = Joints::Zero();
  e.pt.q[0] = j1_rad;
  e.pt.tcp = Vec3(0.5, 0.1 * j1_rad, 0.4);
  return e;
}

template <class F>
bool wait_for(F&& f, double timeout_s = 10.0) {
  const auto t0 = std::chrono::steady_clock::now();
  while (!f()) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > timeout_s) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

bool loads(const std::string& path, Program& p) {
  Diagnostics d;
  const bool ok = load_program(path, p, d);
  if (!ok) ADD_FAILURE() << d.str();
  return ok;
}

TEST(Outputs, MetaFileBesideTheLog) {
  EXPECT_EQ(meta_path("/d/L.csv"), "/d/L.meta.yaml");
  EXPECT_EQ(meta_path("L.csv"), "L.meta.yaml");
  EXPECT_EQ(meta_path("/d/X"), "/d/X.meta.yaml");
  EXPECT_EQ(meta_path("/d/.csv"), "/d/.csv.meta.yaml");  // nothing left to name it by
  EXPECT_EQ(meta_path(""), "");
}

// A program write that fails is reported, sets the stop flag and keeps the last good
// file; the next taught point writes again and the file catches up with every point.
TEST(Outputs, ProgramWriteFailureStopsTheRunAndTheNextPointCatchesUp) {
  const std::string dir = testsupport::make_temp_dir("outputs_retry");
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/P.yaml";
  Config cfg;
  OutputOptions o;
  o.program_out = path;
  std::atomic<bool> stop{false};
  Outputs out;
  out.stop_on_failure(&stop);
  std::string err;
  ASSERT_TRUE(out.open(o, cfg, nullptr, true, false, &err)) << err;
  const BoxSinks s = out.sinks();
  ASSERT_TRUE(s.program(s.program_ctx, event(ProgramEvent::point, 1.0, 0.1)));
  ASSERT_TRUE(wait_for([&] { return ::access(path.c_str(), F_OK) == 0; }));
  Program p;
  ASSERT_TRUE(wait_for([&] {
    Program q;
    Diagnostics d;
    return load_program(path, q, d) && q.points.size() == 1;
  }));
  EXPECT_FALSE(out.failed());
  EXPECT_FALSE(stop.load());

  // The target becomes a directory: write_file_atomic refuses it (as any failed write).
  ASSERT_EQ(::unlink(path.c_str()), 0);
  ASSERT_EQ(::mkdir(path.c_str(), 0755), 0);
  ASSERT_TRUE(s.program(s.program_ctx, event(ProgramEvent::point, 2.0, 0.2)));
  ASSERT_TRUE(wait_for([&] { return out.failed(); })) << "a failed write is reported";
  EXPECT_TRUE(stop.load()) << "and stops the run";
  EXPECT_TRUE(out.program_failed());
  EXPECT_FALSE(out.log_failed());

  // Room again: the next point writes the whole program, points 1..3.
  ASSERT_EQ(::rmdir(path.c_str()), 0);
  ASSERT_TRUE(s.program(s.program_ctx, event(ProgramEvent::point, 3.0, 0.3)));
  out.stop();
  ASSERT_TRUE(loads(path, p));
  ASSERT_EQ(p.points.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(p.points[size_t(i)].t_s, 1.0 + i);
    EXPECT_DOUBLE_EQ(p.points[size_t(i)].joints[0], 0.1 * (i + 1));
  }
  EXPECT_EQ(remove_stale_temporaries(path), 0) << "stop() removed this run's temporaries";
  testsupport::remove_tree(dir);
}

// At most 256 points and 20000 path samples are kept: the file loads again.
TEST(Outputs, ProgramWriterKeepsWhatTheLoaderAccepts) {
  const std::string dir = testsupport::make_temp_dir("outputs_caps");
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/P.yaml";
  Config cfg;
  OutputOptions o;
  o.program_out = path;
  std::atomic<bool> stop{false};
  Outputs out;
  out.stop_on_failure(&stop);
  std::string err;
  ASSERT_TRUE(out.open(o, cfg, nullptr, true, false, &err)) << err;
  const BoxSinks s = out.sinks();
  for (int i = 0; i < 260; ++i) ASSERT_TRUE(s.program(s.program_ctx, event(ProgramEvent::point, 0.001 * i, 1e-3 * i)));
  // 20005 samples within 0.2 s of program time: one write, at path_stop.
  ASSERT_TRUE(s.program(s.program_ctx, event(ProgramEvent::path_start, 1.0, 0.0)));
  for (int i = 1; i < 20005; ++i)
    ASSERT_TRUE(s.program(s.program_ctx, event(ProgramEvent::path_sample, 1.0 + 1e-5 * i, 1e-5 * i)));
  ASSERT_TRUE(s.program(s.program_ctx, event(ProgramEvent::path_stop, 1.3, 0.0)));
  out.stop();
  EXPECT_FALSE(out.failed()) << "a cap is reported, not a failure";
  EXPECT_FALSE(stop.load());
  Program p;
  ASSERT_TRUE(loads(path, p));
  ASSERT_EQ(p.points.size(), kMaxProgramFilePoints);
  ASSERT_EQ(p.path.size(), kMaxPathSamples);
  EXPECT_EQ(p.points.back().t_s, 0.001 * 255);
  EXPECT_EQ(p.path.back().t_s, 1.0 + 1e-5 * 19999);
  testsupport::remove_tree(dir);
}

// touch_up / delete_point (config/program.md, "Touch-up and delete"): the file starts as the
// program played (--program-in); each edit names a point of the box's playback program, which
// the writer maps to the file's point (the taught points come after the loaded ones). The file
// is written at once; only that point changes, keeping its time and optional fields.
TEST(Outputs, TouchUpAndDeleteChangeOnePointOfTheFileAtOnce) {
  const std::string dir = testsupport::make_temp_dir("outputs_touch");
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/P.yaml";
  Program base;
  for (int i = 0; i < 3; ++i) base.points.push_back(ProgramPoint{});
  for (int i = 0; i < 3; ++i) {
    ProgramPoint& q = base.points[size_t(i)];
    q.t_s = 1.0 + i;
    q.joints[0] = 0.1 * (i + 1);
    q.tcp = Vec3(0.5, 0.01 * i, 0.4);
  }
  base.points[1].move = MoveKind::linear;
  base.points[1].speed_mps = 0.05;
  base.points[1].blend_m = 0.01;
  base.points[1].dwell_s = 0.5;
  Config cfg;
  OutputOptions o;
  o.program_out = path;
  Outputs out;
  std::string err;
  ASSERT_TRUE(out.open(o, cfg, &base, true, false, &err)) << err;
  const BoxSinks s = out.sinks();
  auto edit = [&](ProgramEvent::Kind k, int index, bool applied, double j1) {
    ProgramEvent e = event(k, 9.0, j1);
    e.index = index;
    e.applied = applied;
    return s.program(s.program_ctx, e);
  };
  auto file_has = [&](size_t n, int i, double j1) {  // the file holds n points, point i with joints[0] j1
    return wait_for([&] {
      Program q;
      Diagnostics d;
      return load_program(path, q, d) && q.points.size() == n && q.points[size_t(i)].joints[0] == j1;
    });
  };
  ProgramEvent taught = event(ProgramEvent::point, 5.0, 0.4);
  taught.index = 3;  // the box appended it after the three points it loaded
  ASSERT_TRUE(s.program(s.program_ctx, taught));
  ASSERT_TRUE(file_has(4, 3, 0.4));
  ASSERT_TRUE(edit(ProgramEvent::touch_up, 1, true, 0.25));
  ASSERT_TRUE(file_has(4, 1, 0.25)) << "written at once";
  ASSERT_TRUE(edit(ProgramEvent::delete_point, 0, true, 0.0));
  ASSERT_TRUE(file_has(3, 0, 0.25)) << "the later points move up";
  // The box's point 2 is now the taught one (its 3 before the delete).
  ASSERT_TRUE(edit(ProgramEvent::touch_up, 2, true, 0.45));
  ASSERT_TRUE(file_has(3, 2, 0.45));
  ASSERT_TRUE(edit(ProgramEvent::touch_up, -1, false, 0.9));  // refused by the box: the file stays
  ASSERT_TRUE(edit(ProgramEvent::delete_point, 7, true, 0.0));  // a point the file does not hold
  out.stop();
  EXPECT_FALSE(out.failed());
  Program p;
  ASSERT_TRUE(loads(path, p));
  ASSERT_EQ(p.points.size(), 3u);
  EXPECT_EQ(p.points[0].t_s, 2.0);
  EXPECT_EQ(p.points[0].joints[0], 0.25);
  EXPECT_NEAR(p.points[0].tcp.y(), 0.1 * 0.25, 1e-12) << "the new pose's TCP";
  ASSERT_TRUE(p.points[0].move && p.points[0].speed_mps && p.points[0].blend_m && p.points[0].dwell_s);
  EXPECT_EQ(*p.points[0].move, MoveKind::linear);
  EXPECT_EQ(*p.points[0].speed_mps, 0.05);
  EXPECT_EQ(*p.points[0].blend_m, 0.01);
  EXPECT_EQ(*p.points[0].dwell_s, 0.5);
  EXPECT_EQ(p.points[1].t_s, 3.0);
  EXPECT_EQ(p.points[1].joints[0], 0.1 * 3) << "untouched";
  EXPECT_FALSE(p.points[1].move);
  EXPECT_EQ(p.points[2].t_s, 5.0) << "the taught point keeps its time";
  EXPECT_EQ(p.points[2].joints[0], 0.45);
  testsupport::remove_tree(dir);
}

// The log on a full disk (the file size limit): the failure is seen at once, the stop
// flag set, nothing written beyond the limit; in a child, whose limit does not matter.
TEST(Outputs, LogWriteFailureIsLoudAndStopsTheRun) {
  const std::string dir = testsupport::make_temp_dir("outputs_log");
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/L.csv";
  constexpr long kLimit = 50000;
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    rlimit rl{rlim_t(kLimit), rlim_t(kLimit)};
    ::setrlimit(RLIMIT_FSIZE, &rl);
    Config cfg;
    OutputOptions o;
    o.log = path;
    std::atomic<bool> stop{false};
    int code = 0;
    {
      Outputs out;
      out.stop_on_failure(&stop);
      std::string err;
      if (!out.open(o, cfg, nullptr, true, false, &err)) ::_exit(10);
      const BoxSinks s = out.sinks();
      CycleRecord r;
      for (int i = 0; i < 3000 && !stop.load(); ++i) {  // ~1.5 MB of rows: more than the 1 MiB buffer
        r.t = 0.002 * i;
        s.record(s.record_ctx, r);
      }
      out.stop();
      if (!out.log_failed()) code = 11;
      else if (!out.failed() || !stop.load()) code = 12;
    }
    ::_exit(code);
  }
  int st = 0;
  ASSERT_EQ(::waitpid(pid, &st, 0), pid);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 0) << "10 open failed, 11 no failure seen, 12 not reported / stop not set";
  struct stat fs {};
  ASSERT_EQ(::stat(path.c_str(), &fs), 0);
  EXPECT_LE(fs.st_size, kLimit);
  EXPECT_EQ(testsupport::read_text(path).rfind(csv_header() + "\n", 0), 0u) << "the log starts with its header";
  testsupport::remove_tree(dir);
}

// The tool file is written by the program writer's mechanism (RetriedFile): a failed write
// is reported at once and stops the run, the file is left as it was, and the write is tried
// again at stop; once there is room, the file is the accepted fit. The failure stays on
// record (the command exits 1).
TEST(Outputs, ToolWriteFailureStopsTheRunAndIsRetriedAtStop) {
  const std::string dir = testsupport::make_temp_dir("outputs_tool");
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/T.yaml";
  ASSERT_EQ(::mkdir(path.c_str(), 0755), 0);  // the target is a directory: every write fails
  std::atomic<bool> stop{false};
  OutputFailure fail;
  fail.stop = &stop;
  std::vector<std::string> lines;
  ToolWriter w;
  w.stop_on_failure(&fail);
  ASSERT_TRUE(w.start(path, true, -1, [&](const std::string& l) { lines.push_back(l); }));
  ToolResult r;
  r.applied = true;
  r.seq = 1;
  r.fit.accepted = true;
  r.fit.mass_kg = 2.5;
  r.fit.com_S_m = Vec3(0.01, -0.02, 0.08);
  r.fit.poses = 8;
  r.fit.condition = 3.0;
  ASSERT_TRUE(w.push(r));
  ASSERT_TRUE(wait_for([&] { return fail.failed.load(); })) << "a failed write is reported";
  EXPECT_TRUE(stop.load()) << "and stops the run";
  ASSERT_TRUE(wait_for([&] { return w.outcomes() == 1; }));
  EXPECT_TRUE(w.failed());
  EXPECT_EQ(w.written(), 0u);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_NE(lines[0].find(path + " not written (tried again at stop)"), std::string::npos) << lines[0];
  // Room again before the end of the run: stop() writes it.
  ASSERT_EQ(::rmdir(path.c_str()), 0);
  w.stop();
  EXPECT_EQ(w.written(), 1u);
  EXPECT_TRUE(w.failed()) << "the failure stays on record";
  const std::string text = testsupport::read_text(path);
  EXPECT_EQ(text, tool_file_text(r));
  EXPECT_NE(text.find("mass: 2.5"), std::string::npos) << text;
  ASSERT_FALSE(text.empty());
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[1], "tool file: " + path + " written again after 1 failed writes");
  EXPECT_EQ(remove_stale_temporaries(path), 0);
  testsupport::remove_tree(dir);
}

// ------------------------------------------------------------ two runs, one output

namespace {

std::string write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
  return path;
}

// An idle scenario: the pendant released throughout (nothing taught, nothing moves).
std::string idle_scenario(const std::string& dir, double duration_s) {
  std::ostringstream s;
  s << "duration: " << duration_s << "\ninitial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]\n"
    << "enabling:\n  - {t: 0.0, position: released}\n";
  return write_text(dir + "/idle_" + std::to_string(int(duration_s)) + ".yaml", s.str());
}

bool present(const std::string& p) { return ::access(p.c_str(), F_OK) == 0; }

// A program that exports: three joint points, each TCP the forward kinematics of its joints
// with the tool of config/cell.yaml.
std::string valid_program(const std::string& dir) {
  Config cfg;
  std::string err;
  if (!testsupport::load_config_file("config/cell.yaml", cfg, &err)) return std::string();
  Program prog;
  prog.created = "2026-12-12T10:00:00Z";
  for (int i = 0; i < 3; ++i) {
    ProgramPoint pt;
    pt.t_s = double(i);
    pt.joints << 0.1 * i, 0.1, -1.4, 0.5, 0.8, 0.3;
    const Pose X = kin::fk(kin::KinParams{}, pt.joints, flange_T_tcp(cfg));
    pt.tcp = X.p;
    pt.quat = Quat(X.R);
    prog.points.push_back(pt);
  }
  const std::string path = dir + "/valid.yaml";
  return write_program_atomic(path, prog, &err) ? path : std::string();
}

// The first `t` values of the log's rows: 0, 0.002, 0.004, ... without a gap or a restart.
bool log_continuous(const std::string& path, size_t* rows) {
  std::ifstream f(path);
  std::string line;
  if (!std::getline(f, line) || line.rfind("t,state,", 0) != 0) return false;
  size_t n = 0;
  while (std::getline(f, line)) {
    const double t = std::atof(line.c_str());
    if (std::fabs(t - 0.002 * double(n)) > 1e-6) return false;
    ++n;
  }
  *rows = n;
  return n > 0;
}

}  // namespace

// A run holds a lock on each of its outputs: a second run (or an export) on any of them is
// refused before it touches anything, with one line naming the holder, exit 2; the first
// run's files are intact. After the first run the lock files are gone; a run killed with
// SIGKILL leaves its lock file but no lock, and the next run takes it over.
TEST(Outputs, ASecondRunOnAnOutputIsRefusedAndTheFirstKeepsItsFiles) {
  const std::string wtp = testsupport::wtp_binary();
  ASSERT_EQ(::access(wtp.c_str(), X_OK), 0) << wtp << " is not built";
  const std::string dir = testsupport::make_temp_dir("outputs_locks");
  ASSERT_FALSE(dir.empty());
  const std::string long_scen = idle_scenario(dir, 120), short_scen = idle_scenario(dir, 2);
  const std::string L = dir + "/L.csv", P = dir + "/P.yaml", T = dir + "/T.yaml", valid = valid_program(dir);
  ASSERT_FALSE(valid.empty());
  auto sim = [&](const std::string& scen, std::vector<std::string> extra, bool realtime) {
    std::vector<std::string> a = {wtp, "sim", "--config", "config/cell.yaml", "--scenario", scen, "--quiet"};
    if (realtime) a.push_back("--realtime");
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  // The first run: in real time, so that it is still running while the others try.
  testsupport::Process first;
  ASSERT_TRUE(first.start(sim(long_scen, {"--log", L, "--program-out", P, "--tool-out", T}, true)));
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(wait_for([&] { return present(L) || first.poll(); }, 30.0)) << first.err;
  ASSERT_FALSE(first.poll()) << "the first run ended early: " << first.err;
  const std::string holder = "held by process " + std::to_string(first.pid);
  struct Try {
    const char* what;
    std::vector<std::string> argv;
    std::string out, option;
  };
  std::vector<Try> tries = {
      {"the same --log", sim(short_scen, {"--log", L}, false), L, "--log"},
      {"the same --program-out", sim(short_scen, {"--program-out", P, "--force"}, false), P, "--program-out"},
      {"the same --tool-out", sim(short_scen, {"--tool-out", T, "--force"}, false), T, "--tool-out"},
      {"wtp run on the same --log", {wtp, "run", "--config", "config/cell.yaml", "--scenario", short_scen, "--log", L},
       L, "--log"},
      {"wtp export onto the --program-out",
       {wtp, "export", "--program", valid, "--format", "pdl2", "--out", P, "--force"},
       P,
       "--out"},
  };
  for (const Try& t : tries) {
    SCOPED_TRACE(t.what);
    std::string text;
    const int rc = testsupport::run_process(t.argv, &text);
    EXPECT_EQ(rc, 2) << text;
    const std::string line = t.out + ":1:1: " + t.option + ": in use by another run (" + holder +
                             "), refusing to write it too (got " + lock_path(t.out) + ")";
    EXPECT_NE(text.find(line + "\n"), std::string::npos) << text;
    std::printf("second run on %s: exit %d, %s\n", t.what, rc,
                text.find(line) != std::string::npos ? line.c_str() : "?");
  }
  EXPECT_FALSE(first.poll()) << "the first run goes on";
  const double held_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ::kill(first.pid, SIGTERM);
  ASSERT_TRUE(first.wait(30.0));
  EXPECT_EQ(first.code(), 1) << "a sim stopped by a signal is incomplete\n" << first.err;
  // The first run's files are its own: a log from t = 0 without a restart, its meta file,
  // the empty program it taught.
  size_t rows = 0;
  EXPECT_TRUE(log_continuous(L, &rows)) << "the log was rewritten by another run";
  EXPECT_GT(double(rows), 0.5 * held_s / 0.002);
  EXPECT_NE(testsupport::read_text(dir + "/L.meta.yaml").find("scenario: " + long_scen), std::string::npos);
  Program p;
  EXPECT_TRUE(loads(P, p));
  for (const std::string& f : {L, P, T, dir + "/L.meta.yaml"})
    EXPECT_FALSE(present(lock_path(f))) << lock_path(f) << " left behind by an orderly exit";
  // Free again: the next run writes them.
  std::string text;
  EXPECT_EQ(testsupport::run_process(sim(short_scen, {"--log", L, "--program-out", P, "--force"}, false), &text), 0)
      << text;
  // A run killed with SIGKILL leaves its lock file, and no lock.
  testsupport::Process killed;
  ASSERT_TRUE(killed.start(sim(long_scen, {"--log", L}, true)));
  ASSERT_TRUE(wait_for([&] { return present(lock_path(L)) && present(L); }, 30.0));
  ::kill(killed.pid, SIGKILL);
  killed.wait(10.0);
  EXPECT_EQ(killed.code(), 128 + SIGKILL);
  EXPECT_TRUE(present(lock_path(L)));
  EXPECT_EQ(testsupport::run_process(sim(short_scen, {"--log", L}, false), &text), 0) << text;
  EXPECT_FALSE(present(lock_path(L)));
  testsupport::remove_tree(dir);
}

}  // namespace
}  // namespace wtp

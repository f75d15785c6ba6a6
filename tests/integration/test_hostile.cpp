// Hostile and broken files (tests/hostile/manifest.txt): each case runs build/wtp
// ($WTP_BIN) on an input the runner makes at test time where it must be a special
// file (FIFO, dangling link, directory, read-only directory, device, sparse 1 GiB
// file, big generated sequences), with a timeout, and checks the exit status, the
// message, the one-line format of every diagnostic, the peak RSS of the run
// (wait4's rusage, at most 64 MiB) and its wall time.
//
// Also: every seed of the libFuzzer corpora (tests/fuzz/corpus/<loader>/) and every
// file of tests/hostile/inputs/ through every pure loader: each loads or is refused
// with one-line diagnostics, never a crash; and the big generated inputs through the
// pure loaders in a child process, whose peak RSS is measured the same way.
//
// At the end the table of every case (input, exit, message, wall time, peak RSS) is
// printed.
#include <gtest/gtest.h>

#include <dirent.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "wtp/sim/c4g_sim.hpp"
#include "wtp/config/config.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/program/program_file.hpp"
#include "wtp/config/scenario.hpp"

namespace {

#if defined(__SANITIZE_ADDRESS__)
// Under AddressSanitizer (make test-asan) shadow memory and the free quarantine multiply the
// resident memory and the time: the bounds are those of the plain build times 16 and 4.
constexpr long kMaxRssKiB = 16 * 64 * 1024;
constexpr double kSlowdown = 4.0;
#else
constexpr long kMaxRssKiB = 64 * 1024;  // 64 MiB, for any input
constexpr double kSlowdown = 1.0;
#endif

int run_pure_loader(const std::string& spec);

// Launcher mode. A child forked from this test process starts with the test's own
// resident memory, and ru_maxrss counts it (also across exec). So runs are measured
// through the test binary re-executed with WTP_HOSTILE_LAUNCH set: before main, with
// the few MiB of a fresh process, it forks the command (or runs one pure loader on a
// file: WTP_HOSTILE_LOAD=loader:path), waits for it with wait4 and writes
// "status maxrss_kib" to fd 3.
int launcher() {
  const char* launch = std::getenv("WTP_HOSTILE_LAUNCH");
  if (launch == nullptr) return 0;
  std::vector<std::string> args;
  {
    std::ifstream f("/proc/self/cmdline", std::ios::binary);
    std::string a;
    while (std::getline(f, a, '\0')) args.push_back(a);
  }
  const char* load = std::getenv("WTP_HOSTILE_LOAD");
  const long fsize = std::getenv("WTP_HOSTILE_FSIZE") ? std::atol(std::getenv("WTP_HOSTILE_FSIZE")) : 0;
  const bool drop = std::getenv("WTP_HOSTILE_UNPRIVILEGED") != nullptr;
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (load != nullptr) ::_exit(run_pure_loader(load));
    if (fsize > 0) {
      ::signal(SIGXFSZ, SIG_IGN);  // inherited through exec: the write fails with EFBIG instead
      rlimit rl{rlim_t(fsize), rlim_t(fsize)};
      ::setrlimit(RLIMIT_FSIZE, &rl);
    }
    if (drop && ::geteuid() == 0 && (::setgid(65534) != 0 || ::setuid(65534) != 0)) ::_exit(126);
    ::unsetenv("WTP_HOSTILE_LAUNCH");
    ::close(3);
    if (args.size() < 2) ::_exit(127);
    std::vector<char*> a;
    for (size_t i = 1; i < args.size(); ++i) a.push_back(const_cast<char*>(args[i].c_str()));
    a.push_back(nullptr);
    ::execv(a[0], a.data());
    ::_exit(127);
  }
  int st = 0;
  rusage ru{};
  while (::wait4(pid, &st, 0, &ru) < 0 && errno == EINTR) {
  }
  const int code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  char out[64];
  const int n = std::snprintf(out, sizeof out, "%d %ld\n", code, long(ru.ru_maxrss));
  if (::write(3, out, size_t(n)) < 0) {
  }
  ::_exit(0);
}
const int g_launcher = launcher();

std::string repo_root() {
  const std::string f = __FILE__;  // .../tests/integration/test_hostile.cpp
  const size_t p = f.rfind("tests/integration/");
  std::string r = p == std::string::npos || p == 0 ? std::string(".") : f.substr(0, p - 1);
  char buf[4096];
  if (r[0] != '/' && ::getcwd(buf, sizeof buf)) r = std::string(buf) + "/" + (r == "." ? "" : r);
  while (r.size() > 1 && r.back() == '/') r.pop_back();
  return r;
}

std::string wtp_bin() {
  const char* e = std::getenv("WTP_BIN");
  std::string b = e != nullptr && e[0] != '\0' ? std::string(e) : std::string("build/wtp");
  if (b[0] != '/') b = repo_root() + "/" + b;
  return b;
}



std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary | std::ios::ate);
  if (!f) return std::string();
  std::string s(size_t(f.tellg()), '\0');
  f.seekg(0);
  f.read(&s[0], std::streamsize(s.size()));
  return s;
}

void put(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

std::vector<std::string> files_in(const std::string& dir) {
  std::vector<std::string> out;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (const dirent* e = ::readdir(d))
      if (e->d_name[0] != '.') out.push_back(dir + "/" + e->d_name);
    ::closedir(d);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string regex_escape(const std::string& s) {
  static const std::string special = R"(\^$.|?*+()[]{}/)";
  std::string o;
  for (char c : s) {
    if (special.find(c) != std::string::npos) o += '\\';
    o += c;
  }
  return o;
}

// One line of the error format: FILE:LINE:COL: key.path: what (got X).
const std::regex& one_line_format() {
  static const std::regex r(R"(^[^:]+:[0-9]+:[0-9]+: [^ ][^:]*: .+ \(got .*\)$)");
  return r;
}

// ------------------------------------------------------------------ manifest

struct Case {
  std::string name, input, run, stderr_re, needs, format, user;
  int exit = 0;
  long fsize = 0;
  double timeout_s = 10.0;
  std::vector<std::string> after;
  int kills = 0;             // `kills: N PATH`: N runs killed with SIGKILL first (power loss)
  std::string kill_path;     // the program those runs write
};

std::vector<Case> load_manifest() {
  std::vector<Case> out;
  std::ifstream f(repo_root() + "/tests/hostile/manifest.txt");
  std::string line;
  Case c;
  bool open = false;
  auto flush = [&] {
    if (open) out.push_back(c);
    c = Case{};
    open = false;
  };
  while (std::getline(f, line)) {
    if (line.empty()) {
      flush();
      continue;
    }
    if (line[0] == '#') continue;
    const size_t colon = line.find(": ");
    if (colon == std::string::npos) continue;
    const std::string k = line.substr(0, colon), v = line.substr(colon + 2);
    open = true;
    if (k == "case") c.name = v;
    else if (k == "input") c.input = v;
    else if (k == "run") c.run = v;
    else if (k == "exit") c.exit = std::atoi(v.c_str());
    else if (k == "stderr") c.stderr_re = v;
    else if (k == "needs") c.needs = v;
    else if (k == "format") c.format = v;
    else if (k == "user") c.user = v;
    else if (k == "fsize") c.fsize = std::atol(v.c_str());
    else if (k == "timeout") c.timeout_s = std::atof(v.c_str());
    else if (k == "after") c.after.push_back(v);
    else if (k == "kills") {
      const size_t sp = v.find(' ');
      c.kills = std::atoi(v.substr(0, sp).c_str());
      c.kill_path = sp == std::string::npos ? std::string() : v.substr(sp + 1);
    }
  }
  flush();
  return out;
}

// ------------------------------------------------------------------ generated inputs

// The test run's directory (0755: an unprivileged run must reach it) and its generated files.
class Workspace {
 public:
  static Workspace& get() {
    static Workspace w;
    return w;
  }
  const std::string& tmp() const { return tmp_; }
  // Path of generated input `name`, made on first use.
  std::string gen(const std::string& name) {
    auto it = made_.find(name);
    if (it != made_.end()) return it->second;
    const std::string p = make_generated(name);
    made_[name] = p;
    return p;
  }
  ~Workspace() {
    if (!tmp_.empty() && std::getenv("WTP_HOSTILE_KEEP") == nullptr) {
      const std::string cmd = "chmod -R u+rwx '" + tmp_ + "' 2>/dev/null; rm -rf '" + tmp_ + "'";
      if (std::system(cmd.c_str()) != 0) {
      }
    }
  }

 private:
  Workspace() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/wtp_hostile_XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    if (char* p = ::mkdtemp(buf.data())) tmp_ = p;
    ::chmod(tmp_.c_str(), 0755);
  }
  std::string cell() const { return slurp(repo_root() + "/config/cell.yaml"); }
  std::string cell_with_sim(const std::string& sim) const {
    std::string c = cell();
    const std::string from = "  # sim: c4g_sim.yaml";
    const size_t at = c.find(from);
    if (at == std::string::npos) return c;
    const size_t eol = c.find('\n', at);
    return c.substr(0, at) + (sim.empty() ? std::string() : "  sim: " + sim) +
           c.substr(sim.empty() ? eol + 1 : eol);
  }
  std::string make_generated(const std::string& n) {
    const std::string p = tmp_ + "/" + n + ".yaml";
    const std::string head = "robot: comau_smart_six\ncreated: 2026-12-12T10:00:00Z\npoints:\n";
    const std::string pt = "  - {t: 0, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], quat: [1, 0, 0, 0]}\n";
    if (n == "fifo") {
      ::mkfifo(p.c_str(), 0644);
    } else if (n == "dir") {
      ::mkdir(p.c_str(), 0755);
    } else if (n == "dangling") {
      if (::symlink((tmp_ + "/nothing_here.yaml").c_str(), p.c_str()) != 0) {}
    } else if (n == "sparse1g") {
      const int fd = ::open(p.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) {
        if (::ftruncate(fd, off_t(1) << 30) != 0) {}
        ::close(fd);
      }
    } else if (n == "flow20m") {  // "board: [" ... "]": 20,000,002 bytes
      std::string s = "[";
      s.reserve(20000002);
      while (s.size() < 20000000) s += "1, ";
      s.resize(20000000);
      s += "]\n";
      put(p, s);
    } else if (n == "flow15m") {  // a 15 MiB root flow sequence of 1s
      std::string s = "[";
      s.reserve(15u << 20);
      while (s.size() + 4 < (15u << 20)) s += "1, ";
      s += "1]\n";
      put(p, s);
    } else if (n == "operator_flow") {  // the operator list as a 15 MiB flow sequence of scalars
      std::string s = "duration: 10\ninitial_joints: [0, 0, -1.5708, 0, 1.5708, 0]\noperator: [";
      while (s.size() + 4 < (15u << 20)) s += "1, ";
      s += "1]\n";
      put(p, s);
    } else if (n == "keys100001") {
      std::string s = "duration: 3600\ninitial_joints: [0, 0, -1.5708, 0, 1.5708, 0]\nenabling:\n";
      for (size_t i = 0; i <= wtp::kMaxScenarioKeys; ++i)
        s += "  - {t: " + std::to_string(i) + ".01, position: center}\n";
      put(p, s);
    } else if (n == "prog1m") {
      std::string s = head;
      s.reserve(head.size() + 1000000 * pt.size());
      for (int i = 0; i < 1000000; ++i) s += pt;
      put(p, s);
    } else if (n == "prog300") {
      std::string s = head;
      for (int i = 0; i < 300; ++i) s += pt;
      put(p, s);
    } else if (n == "path20001") {
      std::string s = "robot: comau_smart_six\npoints: []\npath:\n";
      for (size_t i = 0; i <= wtp::kMaxPathSamples; ++i) s += pt;
      put(p, s);
    } else if (n == "deep") {
      put(p, "board: " + std::string(100000, '[') + "\n");
    } else if (n == "longscalar") {
      put(p, "duration: 1\nnoise: \"" + std::string(4u << 20, 'x') + "\"\n");
    } else if (n == "scalar5k") {
      put(p, "board: " + std::string(5000, 's') + "\n");
    } else if (n == "crlf_cell") {
      std::string s;
      for (char ch : cell_with_sim("")) {
        if (ch == '\n') s += '\r';
        s += ch;
      }
      put(p, s);
    } else if (n == "bom_cell") {
      put(p, "\xef\xbb\xbf" + cell_with_sim(""));
    } else if (n == "cell_nosim") {
      put(p, cell_with_sim(""));
    } else if (n == "cell_copy") {
      put(p, cell_with_sim("c4g_sim.yaml"));
    } else if (n == "cell_sim_fifo") {
      put(p, cell_with_sim(gen("fifo")));
    } else if (n == "cell_sim_unknown") {
      put(p, cell_with_sim(repo_root() + "/tests/hostile/inputs/c4g_sim_unknown_key.yaml"));
    } else if (n == "cell_sim_bad_utf8") {
      put(p, cell_with_sim(repo_root() + "/tests/hostile/inputs/c4g_sim_bad_utf8.yaml"));
    } else if (n == "existing") {
      put(p, "old program\n");
    } else if (n == "link") {
      put(tmp_ + "/target.yaml", "not to be touched\n");
      if (::symlink("target.yaml", p.c_str()) != 0) {}
    } else if (n == "dangling_out") {
      if (::symlink("nowhere.yaml", p.c_str()) != 0) {}
    } else if (n == "stale_tmp") {
      put(tmp_ + "/.P.yaml.tmp.999999999.0", "partial program of a killed run");
      return tmp_ + "/P.yaml";
    } else if (n == "rodir") {
      const std::string d = tmp_ + "/rodir";
      ::mkdir(d.c_str(), 0555);
      ::chmod(d.c_str(), 0555);
      return d;
    } else if (n == "devnode") {
      // The null device's numbers; a FIFO where mknod is not allowed (both must be refused).
      if (::mknod(p.c_str(), S_IFCHR | 0666, makedev(1, 3)) != 0) ::mkfifo(p.c_str(), 0644);
    } else if (n == "cell_rate500") {  // cell.yaml (c4g.sim removed), path recording at 500 Hz
      std::string c = cell_with_sim("");
      const std::string from = "record_rate_hz: 50 ";
      const size_t at = c.find(from);
      if (at != std::string::npos) c.replace(at, from.size(), "record_rate_hz: 500");
      put(p, c);
    } else if (n == "teach_270_points") {  // 270 record_point presses 0.1 s apart
      std::string s = "duration: 28\ninitial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]\n"
                      "enabling:\n  - {t: 0.0, position: released}\n  - {t: 0.3, position: center}\n"
                      "  - {t: 27.8, position: released}\npendant:\n";
      for (int i = 0; i < 270; ++i) s += "  - {t: " + std::to_string(0.5 + 0.1 * i) + ", button: record_point}\n";
      put(p, s);
    } else if (n == "record_45s") {  // a continuous recording of 43.5 s (21750 samples at 500 Hz)
      std::string s = "duration: 45\ninitial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]\n"
                      "enabling:\n  - {t: 0.0, position: released}\n  - {t: 0.3, position: center}\n"
                      "  - {t: 44.8, position: released}\noperator:\n  - {t: 0.0}\n";
      for (int i = 1; i < 44; ++i)
        s += "  - {t: " + std::to_string(i) + ", force: [" + (i % 2 ? "3" : "-3") + ", 0, 0]}\n";
      s += "  - {t: 44.5}\npendant:\n  - {t: 0.5, button: record_toggle}\n  - {t: 1.0, button: record_point}\n"
           "  - {t: 44.0, button: record_toggle}\n  - {t: 44.2, button: record_point}\n";
      put(p, s);
    } else if (n == "taught_copy") {  // a valid program, outside the repository
      put(p, slurp(repo_root() + "/tests/fuzz/corpus/program/taught.yaml"));
    } else if (n.rfind("plan_dir", 0) == 0) {
      // A directory of outputs that exist (a log, its meta file, a program and a PDL2 file),
      // and a program that loads (every TCP the forward kinematics of its joints with the
      // tool of config/cell.yaml) but is refused when planned: a linear move through the
      // wrist singularity (J5 from +0.3 to -0.3 rad), both ends well inside the walls.
      const std::string d = tmp_ + "/" + n;
      ::mkdir(d.c_str(), 0755);
      put(d + "/L.csv", "old log\n");
      put(d + "/L.meta.yaml", "old meta\n");
      put(d + "/P.yaml", "old program\n");
      put(d + "/X.pdl", "old pdl\n");
      wtp::Config cfg;
      wtp::Diagnostics diag;
      wtp::load_config_string(cell_with_sim(""), "cell.yaml", cfg, diag);
      const wtp::Pose tool = wtp::flange_T_tcp(cfg);
      wtp::Program prog;
      prog.created = "2026-12-12T10:00:00Z";
      const double j5[3] = {0.3, -0.3, 0.3};
      for (int i = 0; i < 3; ++i) {
        wtp::ProgramPoint pt;
        pt.t_s = double(i);
        pt.joints << 0.0, -0.15, -1.4, 0.5, j5[i], 0.3;
        const wtp::Pose X = wtp::kin::fk(wtp::kin::KinParams{}, pt.joints, tool);
        pt.tcp = X.p;
        pt.quat = wtp::Quat(X.R);
        if (i == 1) pt.move = wtp::MoveKind::linear;
        prog.points.push_back(pt);
      }
      put(tmp_ + "/" + n + "_refused.yaml", wtp::serialize_program(prog));
      return d;
    } else if (n == "valid_program") {  // three joint moves, consistent with the tool of config/cell.yaml
      wtp::Config cfg;
      wtp::Diagnostics diag;
      wtp::load_config_string(cell_with_sim(""), "cell.yaml", cfg, diag);
      const wtp::Pose tool = wtp::flange_T_tcp(cfg);
      wtp::Program prog;
      prog.created = "2026-12-12T10:00:00Z";
      for (int i = 0; i < 3; ++i) {
        wtp::ProgramPoint pt;
        pt.t_s = double(i);
        pt.joints << 0.1 * i, 0.1, -1.4, 0.5, 0.8, 0.3;
        const wtp::Pose X = wtp::kin::fk(wtp::kin::KinParams{}, pt.joints, tool);
        pt.tcp = X.p;
        pt.quat = wtp::Quat(X.R);
        prog.points.push_back(pt);
      }
      put(p, wtp::serialize_program(prog));
    } else if (n == "meta_dir") {
      ::mkdir((tmp_ + "/L.meta.yaml").c_str(), 0755);
      return tmp_ + "/L.csv";
    }
    return p;
  }
  std::string tmp_;
  std::map<std::string, std::string> made_;
};

// Replaces the placeholders of `s`; `for_regex` escapes what is substituted.
std::string expand(const std::string& s, bool for_regex) {
  Workspace& w = Workspace::get();
  std::string o;
  size_t i = 0;
  while (i < s.size()) {
    if (s[i] == '{') {
      const size_t e = s.find('}', i);
      const std::string key = e == std::string::npos ? "" : s.substr(i + 1, e - i - 1);
      std::string v;
      bool known = true;
      if (key == "tmp") v = w.tmp();
      else if (key == "repo") v = repo_root();
      else if (key == "cell") v = repo_root() + "/config/cell.yaml";
      else if (key == "scen") v = repo_root() + "/config/scenarios/example.yaml";
      else if (key.rfind("in:", 0) == 0) v = repo_root() + "/tests/hostile/inputs/" + key.substr(3);
      else if (key.rfind("gen:", 0) == 0) v = w.gen(key.substr(4));
      else known = false;
      if (known) {
        o += for_regex ? regex_escape(v) : v;
        i = e + 1;
        continue;
      }
    }
    o += s[i++];
  }
  return o;
}

// ------------------------------------------------------------------ running wtp

struct RunResult {
  int exit = -1;          // exit status, or 128 + signal
  bool timed_out = false;
  double wall_s = 0;
  long maxrss_kib = 0;
  std::string err;        // stderr
};

// Runs argv through the launcher (see launcher()); `load` = "loader:path" runs a pure loader instead.
RunResult run_measured(const std::vector<std::string>& argv, const Case& c, const std::string& load = "") {
  RunResult r;
  int errp[2], resp[2];
  if (::pipe2(errp, O_CLOEXEC) != 0 || ::pipe2(resp, O_CLOEXEC) != 0) return r;
  timespec t0{};
  ::clock_gettime(CLOCK_MONOTONIC, &t0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setpgid(0, 0);  // the launcher and what it runs: one group, killed together on a timeout
    const int devnull = ::open("/dev/null", O_RDWR);
    ::dup2(devnull, 0);
    ::dup2(devnull, 1);
    ::dup2(errp[1], 2);
    ::dup2(resp[1], 3);
    ::setenv("WTP_HOSTILE_LAUNCH", "1", 1);
    if (!load.empty()) ::setenv("WTP_HOSTILE_LOAD", load.c_str(), 1);
    if (c.fsize > 0) ::setenv("WTP_HOSTILE_FSIZE", std::to_string(c.fsize).c_str(), 1);
    if (c.user == "unprivileged") ::setenv("WTP_HOSTILE_UNPRIVILEGED", "1", 1);
    std::vector<char*> a;
    std::string self = "/proc/self/exe";
    a.push_back(const_cast<char*>(self.c_str()));
    for (const std::string& x : argv) a.push_back(const_cast<char*>(x.c_str()));
    a.push_back(nullptr);
    ::execv("/proc/self/exe", a.data());
    ::_exit(127);
  }
  ::setpgid(pid, pid);
  ::close(errp[1]);
  ::close(resp[1]);
  ::fcntl(errp[0], F_SETFL, O_NONBLOCK);
  std::string res;
  int status = 0;
  bool done = false;
  for (;;) {
    pollfd pf[2] = {{errp[0], POLLIN, 0}, {resp[0], POLLIN, 0}};
    ::poll(pf, 2, 20);
    char buf[65536];
    ssize_t n;
    while ((n = ::read(errp[0], buf, sizeof buf)) > 0) r.err.append(buf, size_t(n));
    if (pf[1].revents & (POLLIN | POLLHUP)) {
      const ssize_t m = ::read(resp[0], buf, sizeof buf);
      if (m > 0) res.append(buf, size_t(m));
    }
    if (!done && ::waitpid(pid, &status, WNOHANG) == pid) done = true;
    if (done && n <= 0) break;
    timespec t{};
    ::clock_gettime(CLOCK_MONOTONIC, &t);
    const double el = double(t.tv_sec - t0.tv_sec) + 1e-9 * double(t.tv_nsec - t0.tv_nsec);
    if (!done && el > c.timeout_s * kSlowdown) {
      r.timed_out = true;
      ::kill(-pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      done = true;
    }
  }
  char buf[256];
  ssize_t m;
  while ((m = ::read(resp[0], buf, sizeof buf)) > 0) res.append(buf, size_t(m));
  ::close(errp[0]);
  ::close(resp[0]);
  timespec t1{};
  ::clock_gettime(CLOCK_MONOTONIC, &t1);
  r.wall_s = double(t1.tv_sec - t0.tv_sec) + 1e-9 * double(t1.tv_nsec - t0.tv_nsec);
  if (std::sscanf(res.c_str(), "%d %ld", &r.exit, &r.maxrss_kib) != 2) r.exit = -1;
  if (r.timed_out) r.exit = -1;
  return r;
}

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> v;
  std::stringstream ss(s);
  std::string l;
  while (std::getline(ss, l)) v.push_back(l);
  return v;
}

// Temporaries of `path` (`.NAME.tmp.*` beside it).
std::vector<std::string> temporaries_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : path.substr(0, slash);
  const std::string prefix = "." + path.substr(slash == std::string::npos ? 0 : slash + 1) + ".tmp.";
  std::vector<std::string> out;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (const dirent* e = ::readdir(d))
      if (std::strncmp(e->d_name, prefix.c_str(), prefix.size()) == 0) out.push_back(e->d_name);
    ::closedir(d);
  }
  return out;
}

// A directory's state: its mtime, then each entry (hidden ones too) with inode, size, mtime.
std::string snapshot(const std::string& dir) {
  std::ostringstream o;
  struct stat ds {};
  if (::stat(dir.c_str(), &ds) != 0) return "missing";
  o << "dir mtime " << ds.st_mtim.tv_sec << "." << ds.st_mtim.tv_nsec << "\n";
  std::vector<std::string> names;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (const dirent* e = ::readdir(d))
      if (std::strcmp(e->d_name, ".") != 0 && std::strcmp(e->d_name, "..") != 0) names.push_back(e->d_name);
    ::closedir(d);
  }
  std::sort(names.begin(), names.end());
  for (const std::string& n : names) {
    struct stat st {};
    ::lstat((dir + "/" + n).c_str(), &st);
    o << n << " ino " << st.st_ino << " size " << st.st_size << " mtime " << st.st_mtim.tv_sec << "."
      << st.st_mtim.tv_nsec << "\n";
  }
  return o.str();
}

// The program file at `path` loads (no tool: the tcp check is the box's); "" or the first problem.
std::string program_problem(const std::string& path, wtp::Program* out = nullptr) {
  wtp::Program p;
  wtp::Diagnostics d;
  if (!wtp::load_program_string(slurp(path), path, p, d)) return d.items().empty() ? "refused" : d.items()[0].str();
  if (out) *out = p;
  return std::string();
}

// The table printed at the end.
struct Row {
  std::string name, input, status, message;
  double wall_s;
  long rss_kib;
};
std::vector<Row>& table() {
  static std::vector<Row> t;
  return t;
}

class TablePrinter : public ::testing::Environment {
 public:
  void TearDown() override {
    if (table().empty()) return;
    std::printf("\npeak RSS bound %ld MiB%s\n", kMaxRssKiB / 1024,
                kSlowdown > 1.0 ? " (sanitized build: 16 x the plain build's 64 MiB)" : "");
    std::printf("%-40s %-5s %8s %9s  %s\n", "case (input)", "exit", "wall", "peak RSS", "message");
    for (const Row& r : table()) {
      std::string m = r.message.size() > 150 ? r.message.substr(0, 147) + "..." : r.message;
      std::printf("%-40s %-5s %7.3fs %6.1f MiB  %s\n    (%s)\n", r.name.c_str(), r.status.c_str(), r.wall_s,
                  double(r.rss_kib) / 1024.0, m.c_str(), r.input.c_str());
    }
    std::fflush(stdout);
  }
};
::testing::Environment* const g_table = ::testing::AddGlobalTestEnvironment(new TablePrinter);

// ------------------------------------------------------------------ the cases

class Hostile : public ::testing::TestWithParam<Case> {};

TEST_P(Hostile, Case) {
  const Case& c = GetParam();
  ASSERT_FALSE(c.run.empty()) << c.name << ": no run line";
  const std::string bin = wtp_bin();
  ASSERT_EQ(::access(bin.c_str(), X_OK), 0) << bin << " is not built";
  ASSERT_FALSE(Workspace::get().tmp().empty());
  std::vector<std::string> args{bin};
  {
    std::stringstream ss(expand(c.run, false));
    std::string a;
    while (ss >> a) args.push_back(a);
  }
  std::string kill_note;
  if (c.kills > 0) {
    // Power loss: the same run killed with SIGKILL (no handler, no flush) at random moments
    // of a run's length; after each kill the program is absent or a complete file, and the
    // temporaries a kill leaves are removed by a later run (the measured run below ends with none).
    const std::string prog = expand(c.kill_path, false);
    const RunResult full = run_measured(args, c);
    ASSERT_EQ(full.exit, c.exit) << c.name << ": the unkilled run: " << full.err;
    uint64_t seed = 0x5eed;
    int killed = 0, present = 0;
    std::set<std::string> left;
    for (int k = 0; k < c.kills; ++k) {
      seed = seed * 6364136223846793005ull + 1442695040888963407ull;
      Case kc = c;
      kc.timeout_s = (0.05 + 0.9 * double(seed >> 11) / double(1ull << 53)) * full.wall_s / kSlowdown;
      const RunResult kr = run_measured(args, kc);
      killed += kr.timed_out;
      for (const std::string& t : temporaries_of(prog)) left.insert(t);
      if (::access(prog.c_str(), F_OK) == 0) {
        ++present;
        const std::string why = program_problem(prog);
        EXPECT_TRUE(why.empty()) << c.name << ": after kill " << k << ": " << why;
      }
    }
    EXPECT_GE(killed, c.kills / 2) << c.name << ": most kills hit a running process";
    kill_note = std::to_string(c.kills) + " SIGKILLs (" + std::to_string(killed) + " mid-run): program complete after " +
                std::to_string(present) + ", " + std::to_string(left.size()) +
                " temporaries left by kills, none after the next full run; ";
  }
  // `untouched DIR`: the directory's listing, every entry's identity, size and mtime,
  // and the directory's own mtime (a file created and removed in it changes that).
  std::map<std::string, std::string> before;
  for (const std::string& a : c.after)
    if (a.rfind("untouched ", 0) == 0) before[a] = snapshot(expand(a.substr(10), false));
  const RunResult r = run_measured(args, c);
  const std::vector<std::string> lines = lines_of(r.err);
  const bool want_empty = c.stderr_re == "^$";
  const std::regex re(want_empty ? std::string("^$") : expand(c.stderr_re, true));
  std::string matched;
  for (const std::string& l : lines)
    if (matched.empty() && std::regex_search(l, re)) matched = l;
  table().push_back(Row{c.name, c.input, r.timed_out ? "hung" : std::to_string(r.exit),
                        kill_note + (!matched.empty() ? matched : lines.empty() ? std::string("(nothing)") : lines[0]),
                        r.wall_s, r.maxrss_kib});
  EXPECT_FALSE(r.timed_out) << c.name << ": still running after " << c.timeout_s * kSlowdown << " s";
  EXPECT_EQ(r.exit, c.exit) << c.name << ": stderr:\n" << r.err;
  EXPECT_LE(r.maxrss_kib, kMaxRssKiB) << c.name << ": peak RSS " << r.maxrss_kib << " KiB";
  if (want_empty) {
    EXPECT_TRUE(r.err.empty()) << c.name << ": stderr:\n" << r.err;
  } else {
    EXPECT_FALSE(matched.empty()) << c.name << ": no stderr line matches " << expand(c.stderr_re, true)
                                  << "\nstderr:\n" << r.err;
  }
  if (c.exit == 2 && c.format != "free") {
    EXPECT_FALSE(lines.empty()) << c.name << ": refused without a message";
    for (const std::string& l : lines)
      EXPECT_TRUE(std::regex_match(l, one_line_format())) << c.name << ": not FILE:LINE:COL: key.path: what (got X): "
                                                          << l;
  }
  for (const std::string& a : c.after) {
    const size_t sp = a.find(' ');
    const std::string what = a.substr(0, sp);
    std::string rest = expand(a.substr(sp + 1), false);
    if (what == "absent") {
      EXPECT_NE(::access(rest.c_str(), F_OK), 0) << c.name << ": " << rest << " exists";
    } else if (what == "regular") {
      struct stat st {};
      EXPECT_TRUE(::lstat(rest.c_str(), &st) == 0 && S_ISREG(st.st_mode)) << c.name << ": " << rest
                                                                           << " is not a regular file";
    } else if (what == "content") {
      const size_t sp2 = rest.find(' ');
      const std::string path = rest.substr(0, sp2);
      std::string want = rest.substr(sp2 + 1);
      for (size_t k; (k = want.find("\\n")) != std::string::npos;) want.replace(k, 2, "\n");
      EXPECT_EQ(slurp(path), want) << c.name << ": " << path;
    } else if (what == "contains") {  // `contains PATH TEXT`: the file holds TEXT
      const size_t sp2 = rest.find(' ');
      const std::string path = rest.substr(0, sp2);
      const std::string want = rest.substr(sp2 + 1);
      EXPECT_NE(slurp(path).find(want), std::string::npos) << c.name << ": " << path << " lacks " << want;
    } else if (what == "untouched") {  // `untouched DIR`: nothing in DIR created, changed or removed
      EXPECT_EQ(snapshot(rest), before[a]) << c.name << ": " << rest << " was touched";
    } else if (what == "no_temporary") {  // `no_temporary PATH`: no .NAME.tmp.* beside PATH
      const std::vector<std::string> t = temporaries_of(rest);
      EXPECT_TRUE(t.empty()) << c.name << ": " << t.size() << " temporaries beside " << rest << ", e.g. " << t[0];
    } else if (what == "loads") {  // `loads PATH [POINTS [PATH_SAMPLES]]`: a complete program (with that many)
      std::stringstream ss(rest);
      std::string path;
      long want_points = -1, want_path = -1;
      ss >> path >> want_points >> want_path;
      wtp::Program p;
      const std::string why = program_problem(path, &p);
      EXPECT_TRUE(why.empty()) << c.name << ": " << path << ": " << why;
      if (want_points >= 0) {
        EXPECT_EQ(long(p.points.size()), want_points) << c.name << ": " << path;
      }
      if (want_path >= 0) {
        EXPECT_EQ(long(p.path.size()), want_path) << c.name << ": " << path;
      }
    } else {
      ADD_FAILURE() << c.name << ": unknown after: " << a;
    }
  }
}

std::string case_name(const ::testing::TestParamInfo<Case>& i) { return i.param.name; }

INSTANTIATE_TEST_SUITE_P(Manifest, Hostile, ::testing::ValuesIn(load_manifest()), case_name);

TEST(HostileManifest, HasTheCasesOfTheIssue) {
  const std::vector<Case> v = load_manifest();
  EXPECT_GE(v.size(), 50u) << "tests/hostile/manifest.txt not found from " << repo_root();
  for (const Case& c : v) {
    EXPECT_FALSE(c.name.empty());
    EXPECT_FALSE(c.run.empty()) << c.name;
    EXPECT_FALSE(c.stderr_re.empty()) << c.name;
  }
}

// ------------------------------------------------------------------ names that hold newlines

// File names and --name values with newlines (a manifest line cannot hold them): the
// exported .pdl never gets a line from them, and every refusal is one line in the format.
TEST(HostileExport, NewlinesInNamesNeverReachThePdlOrBreakAMessage) {
  const std::string bin = wtp_bin();
  ASSERT_EQ(::access(bin.c_str(), X_OK), 0) << bin << " is not built";
  Workspace& w = Workspace::get();
  ASSERT_FALSE(w.tmp().empty());
  const std::string evil = w.tmp() + "/evil\nEND P\nPROGRAM INJECTED\nBEGIN\n  MOVE TO {0, 0, 0, 0, 0, 0}\n.yaml";
  put(evil, slurp(w.gen("valid_program")));
  const std::string out = w.tmp() + "/evil_out.pdl";
  Case c;
  c.name = "export_newline_file_name";
  const RunResult r = run_measured({bin, "export", "--program", evil, "--format", "pdl2", "--out", out}, c);
  EXPECT_EQ(r.exit, 0) << r.err;
  const std::string pdl = slurp(out);
  int programs = 0, ends = 0;
  for (const std::string& l : lines_of(pdl)) {
    EXPECT_NE(l, "PROGRAM INJECTED");
    EXPECT_NE(l, "END P");
    programs += l.rfind("PROGRAM ", 0) == 0;
    ends += l.rfind("END ", 0) == 0;
  }
  EXPECT_EQ(programs, 1) << pdl;
  EXPECT_EQ(ends, 1) << pdl;
  EXPECT_NE(pdl.find("exported from " + w.tmp() + "/evil\\x0AEND P\\x0APROGRAM INJECTED"), std::string::npos) << pdl;
  // The same program from a plain file name: the lines the file name added.
  const std::string plain = w.tmp() + "/plain.yaml", plain_out = w.tmp() + "/plain_out.pdl";
  put(plain, slurp(evil));
  EXPECT_EQ(run_measured({bin, "export", "--program", plain, "--format", "pdl2", "--out", plain_out}, c).exit, 0);
  const long injected = long(lines_of(pdl).size()) - long(lines_of(slurp(plain_out)).size());
  EXPECT_EQ(injected, 0);
  table().push_back(Row{c.name, "wtp export --program 'evil\\nEND P\\nPROGRAM INJECTED...yaml'", std::to_string(r.exit),
                        std::to_string(injected) + " lines injected into the .pdl", r.wall_s, r.maxrss_kib});
  // --name values: refused, one line each in the format, the value escaped.
  struct Bad {
    std::string name, want;
  } bad[] = {{"A\nEND A\nPROGRAM B", "not a PDL2 program name"},
             {"END", "a PDL2 reserved word"},
             {"while", "a PDL2 reserved word"},
             {"VAR", "a PDL2 reserved word"},
             {"\x1b[2J", "not a PDL2 program name"}};
  for (const Bad& b : bad) {
    Case k;
    k.name = "export_bad_name";
    const RunResult q = run_measured({bin, "export", "--program", w.gen("valid_program"), "--format", "pdl2", "--name",
                                      b.name, "--out", out, "--force"},
                                     k);
    EXPECT_EQ(q.exit, 2) << q.err;
    const std::vector<std::string> ls = lines_of(q.err);
    ASSERT_EQ(ls.size(), 1u) << q.err;
    EXPECT_TRUE(std::regex_match(ls[0], one_line_format())) << ls[0];
    EXPECT_NE(ls[0].find("--name: " + b.want), std::string::npos) << ls[0];
    EXPECT_EQ(ls[0].find('\x1b'), std::string::npos) << ls[0];
  }
  EXPECT_EQ(slurp(out), pdl) << "a refused export leaves the old file";
  // A file name with a newline in an error: still one line.
  Case m;
  m.name = "export_missing_newline_name";
  const RunResult q = run_measured({bin, "export", "--program", w.tmp() + "/no\nsuch.yaml", "--format", "pdl2"}, m);
  EXPECT_EQ(q.exit, 2);
  ASSERT_EQ(lines_of(q.err).size(), 1u) << q.err;
  EXPECT_TRUE(std::regex_match(lines_of(q.err)[0], one_line_format())) << q.err;
}

// ------------------------------------------------------------------ the pure loaders

struct Loaded {
  bool ok;
  std::vector<std::string> lines;
};

Loaded through(int loader, const std::string& text, const std::string& name) {
  Loaded r{false, {}};
  wtp::Diagnostics d;
  switch (loader) {
    case 0: {
      wtp::Config c;
      r.ok = wtp::load_config_string(text, name, c, d);
      break;
    }
    case 1: {
      wtp::Scenario s;
      r.ok = wtp::load_scenario_string(text, name, s, d);
      break;
    }
    case 2: {
      wtp::Program p;
      const wtp::Pose tool;
      r.ok = wtp::load_program_string(text, name, p, d, &tool);
      break;
    }
    default: {
      wtp::C4gSimConfig c;
      r.ok = wtp::parse_c4g_sim_config(text, name, c, r.lines);
      if (r.ok != r.lines.empty()) r.lines.push_back("result and errors disagree");
      return r;
    }
  }
  if (r.ok != d.ok()) r.lines.push_back("result and diagnostics disagree");
  for (const wtp::Diagnostic& e : d.items()) r.lines.push_back(e.str());
  return r;
}

const char* const kLoaderNames[4] = {"config", "scenario", "program", "c4g_sim_config"};

// Every seed of the fuzz corpora and every hostile input through all four loaders.
TEST(HostileCorpus, EveryFileLoadsOrIsRefusedOnOneLine) {
  std::vector<std::string> files;
  for (const char* k : kLoaderNames)
    for (const std::string& f : files_in(repo_root() + "/tests/fuzz/corpus/" + k)) files.push_back(f);
  const size_t seeds = files.size();
  for (const std::string& f : files_in(repo_root() + "/tests/hostile/inputs")) files.push_back(f);
  ASSERT_GE(seeds, 8u);
  ASSERT_GE(files.size(), seeds + 15);
  const std::regex& fmt = one_line_format();
  for (const std::string& f : files) {
    const std::string text = slurp(f);
    for (int l = 0; l < 4; ++l) {
      const Loaded r = through(l, text, f);
      if (!r.ok) {
        EXPECT_FALSE(r.lines.empty()) << f << " as " << kLoaderNames[l] << ": refused without a message";
      }
      for (const std::string& line : r.lines) {
        EXPECT_EQ(line.find('\n'), std::string::npos) << f << " as " << kLoaderNames[l] << ": " << line;
        EXPECT_EQ(line.rfind(f, 0), 0u) << f << " as " << kLoaderNames[l] << ": " << line;
        if (l != 3) {
          EXPECT_TRUE(std::regex_match(line, fmt)) << f << " as " << kLoaderNames[l] << ": " << line;
        }
      }
    }
  }
  // a seed of a loader's own corpus is a valid file of that kind (the program seed has no tool)
  for (int l = 0; l < 4; ++l)
    for (const std::string& f : files_in(repo_root() + "/tests/fuzz/corpus/" + kLoaderNames[l])) {
      const std::string text = slurp(f);
      if (l == 2) {
        wtp::Program p;
        wtp::Diagnostics d;
        EXPECT_TRUE(wtp::load_program_string(text, f, p, d)) << d.str();
      } else {
        const Loaded r = through(l, text, f);
        EXPECT_TRUE(r.ok) << f << (r.lines.empty() ? "" : ": " + r.lines[0]);
      }
    }
}

// One pure loader on one file, in the launcher's child: 0 refused with one-line
// diagnostics, 1 loaded, 2 refused without a message.
int run_pure_loader(const std::string& spec) {
  const size_t colon = spec.find(':');
  const int loader = std::atoi(spec.substr(0, colon).c_str());
  const std::string path = spec.substr(colon + 1);
  const Loaded r = through(loader, slurp(path), path);
  return r.ok ? 1 : r.lines.empty() ? 2 : 0;
}

// The big inputs through the pure loaders: refused, fast, peak RSS measured.
TEST(HostileCorpus, BigInputsThroughThePureLoadersStayBounded) {
  struct Big {
    const char* gen;
    int loader;
  } bigs[] = {{"flow15m", 1}, {"operator_flow", 1}, {"keys100001", 1}, {"path20001", 2},
              {"prog300", 2}, {"deep", 0},          {"longscalar", 1}, {"flow15m", 0}};
  for (const Big& b : bigs) {
    const std::string path = Workspace::get().gen(b.gen);
    Case c;
    c.name = b.gen;
    const RunResult r = run_measured({}, c, std::to_string(b.loader) + ":" + path);
    EXPECT_EQ(r.exit, 0) << b.gen << " as " << kLoaderNames[b.loader] << " (1 = loaded, 2 = refused silently)";
    EXPECT_LE(r.maxrss_kib, kMaxRssKiB) << b.gen;
    EXPECT_LT(r.wall_s, 10.0 * kSlowdown) << b.gen;
    table().push_back(Row{std::string("pure ") + kLoaderNames[b.loader] + ": " + b.gen, "the loader on the bytes",
                          r.exit == 0 ? "refused" : std::to_string(r.exit), "", r.wall_s, r.maxrss_kib});
  }
}

}  // namespace

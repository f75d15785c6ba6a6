// Shared helpers of the integration tests (see sim_rig.hpp).
#include "wtp/files/files.hpp"
#include "sim_rig.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

namespace wtp {
namespace testsupport {

bool load_config_file(const std::string& path, Config& cfg, std::string* err) {
  Diagnostics d;
  if (load_config(path, cfg, d)) return true;
  if (err) *err = d.str();
  return false;
}

bool load_config_text(const std::string& text, const std::string& name, Config& cfg, std::string* err) {
  Diagnostics d;
  if (load_config_string(text, name, cfg, d)) return true;
  if (err) *err = d.str();
  return false;
}

bool load_scenario_file(const std::string& path, Scenario& sc, std::string* err) {
  Diagnostics d;
  if (load_scenario(path, sc, d)) return true;
  if (err) *err = d.str();
  return false;
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return std::string();
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string drop_yaml_block(const std::string& text, const std::string& needle) {
  std::istringstream in(text);
  std::string line, out;
  int skip_indent = -1;  // >= 0: dropping lines more indented than this
  while (std::getline(in, line)) {
    const size_t first = line.find_first_not_of(' ');
    const int indent = first == std::string::npos ? -1 : int(first);
    const bool blank_or_comment = first == std::string::npos || line[first] == '#';
    if (skip_indent >= 0) {
      if (blank_or_comment || indent > skip_indent) continue;
      skip_indent = -1;
    }
    if (line.find(needle) != std::string::npos) {
      skip_indent = indent;
      continue;
    }
    out += line;
    out += '\n';
  }
  return out;
}

// ------------------------------------------------------------ C4G arrivals

namespace {
int32_t le_i32(const uint8_t* p) {
  return int32_t(uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24);
}
double le_f32(const uint8_t* p) {
  const uint32_t u = uint32_t(le_i32(p));
  float f;
  std::memcpy(&f, &u, sizeof f);
  return double(f);
}
}  // namespace

void C4gArrivalLog::note(bool reply, const uint8_t* buf, int len, int64_t t_ns) {
  if (buf == nullptr || len != 12 + 6 * 36) return;  // cycle packets and their replies only
  C4gWireRecord w;
  w.reply = reply;
  w.t_ns = t_ns;
  w.seq = le_i32(buf);
  w.status = uint8_t(le_i32(buf + 4) & 0xFF);
  for (int b = 0; b < 6; ++b) {
    const uint8_t* blk = buf + 12 + 36 * b;
    w.mode[size_t(b)] = le_i32(blk);
    // target_position at +4 in a reply, actual_position at +12 in a packet; velocities 4 bytes after
    w.position[size_t(b)] = le_f32(blk + (reply ? 4 : 12));
    w.velocity[size_t(b)] = le_f32(blk + (reply ? 8 : 16));
  }
  wire_.push_back(w);
}

int C4gArrivalLog::receive(C4gDatagram& out) {
  const int n = in_.receive(out);
  if (n > 0) {
    arrivals_.push_back(out.arrival_ns);
    note(false, out.bytes.data(), out.len, out.arrival_ns);
  }
  return n;
}

bool C4gArrivalLog::send(const uint8_t* buf, int len, uint32_t a, uint16_t p, int64_t& sent_ns) {
  // Every reply that left, also one the controller no longer takes (it came after the controller's next packet).
  sent_ns = now_ns_;
  const bool ok = in_.send(buf, len, a, p, sent_ns);
  note(true, buf, len, sent_ns);
  return ok;
}

// ------------------------------------------------------------ CAN transmissions

bool CanTxLog::send(const CanFrame& f) {
  if (sent_.size() < max_) sent_.push_back({now_ns_, f});
  return in_.send(f);
}

void CanTxLog::record(size_t max) {
  max_ = max;
  sent_.clear();
  sent_.reserve(max);
}

// ------------------------------------------------------------ rig

SimRig::SimRig() = default;
SimRig::~SimRig() = default;

BoxPorts SimRig::wrap(void* ctx, const BoxPorts& inner) {
  SimRig& r = *static_cast<SimRig*>(ctx);
  r.c4g_log_ = std::make_unique<C4gArrivalLog>(*inner.c4g);
  r.can_log_ = std::make_unique<CanTxLog>(*inner.can);
  BoxPorts p = inner;
  p.c4g = r.c4g_log_.get();
  p.can = r.can_log_.get();
  return p;
}

bool SimRig::init(const Config& cfg, const Scenario& sc, uint64_t seed, const Program* prog, std::string* err,
                  bool exact_reference) {
  cfg_ = cfg;
  sc_ = sc;
  if (prog != nullptr) prog_ = *prog;
  std::vector<std::string> errs;
  if (!load_c4g_sim_config(cfg_.c4g.sim_path, c4g_, errs)) {
    if (err) *err = cfg_.c4g.sim_path + ": simulated C4G configuration does not load";
    return false;
  }
  BootPlan plan;
  plan.cfg = &cfg_;
  plan.c4g_sim = &c4g_;
  plan.scenario = &sc_;
  plan.seed = seed;
  plan.virtual_clock = true;
  plan.box.exact_reference = exact_reference;
  plan.program_in = prog != nullptr ? &prog_ : nullptr;
  plan.sinks.record = &SimRig::on_record;
  plan.sinks.record_ctx = this;
  plan.sinks.program = &SimRig::on_program;
  plan.sinks.program_ctx = this;
  plan.wrap = &SimRig::wrap;
  plan.wrap_ctx = this;
  if (!st_.boot(plan, err)) return false;
  rec_.reserve(size_t(std::min(sc_.duration, 600.0) * 500.0) + 16);
  return true;
}

bool SimRig::on_record(void* ctx, const CycleRecord& r) {
  SimRig& s = *static_cast<SimRig*>(ctx);
  s.rec_.push_back(r);
  if (s.cb_ != nullptr && *s.cb_) (*s.cb_)(r);
  return true;
}

bool SimRig::on_program(void* ctx, const ProgramEvent& e) {
  static_cast<SimRig*>(ctx)->prog_ev_.push_back(e);
  return true;
}

void SimRig::run(const std::function<void(const CycleRecord&)>& on_cycle) {
  cb_ = &on_cycle;
  const int64_t t_end = int64_t(std::llround(sc_.duration * 1e9));
  while (st_.next_ns() < t_end) {
    c4g_log_->set_now(st_.next_ns());
    can_log_->set_now(st_.next_ns());
    st_.step();
  }
  cb_ = nullptr;
}

std::vector<RecordedPoint> SimRig::taught_points() const {
  std::vector<RecordedPoint> v;
  for (const ProgramEvent& e : prog_ev_)
    if (e.kind == ProgramEvent::point) v.push_back(e.pt);
  return v;
}

Program SimRig::program_of(const std::vector<RecordedPoint>& pts) {
  Program p;
  p.created = "2026-12-12T10:00:00Z";
  for (const RecordedPoint& r : pts) {
    ProgramPoint q;
    q.t_s = r.t_s;
    q.joints = r.q;
    q.tcp = r.tcp;
    q.quat = r.quat;
    p.points.push_back(q);
  }
  return p;
}

std::vector<C4gWireJoints> wire_joints(SimRig& rig) {
  std::vector<C4gWireJoints> out;
  const C4gSimController* ctrl = rig.cell().controller();
  if (ctrl == nullptr) return out;
  const C4gSimConfig& k = ctrl->config();
  const std::array<double, 6> zero{};
  const std::array<double, 6> q0 = ctrl->joint_of_motor(zero);
  out.reserve(rig.c4g_arrivals().wire().size());
  for (const C4gWireRecord& r : rig.c4g_arrivals().wire()) {
    std::array<double, 6> m{}, v{};
    bool all4 = true;
    for (int i = 0; i < 6; ++i) {
      const size_t b = size_t(k.axes_map[size_t(i)]);  // logical axis i is in block axes_map[i]
      m[size_t(i)] = r.position[b];
      v[size_t(i)] = r.velocity[b] / k.velocity_scale;
      all4 = all4 && r.mode[b] == 4;
    }
    const std::array<double, 6> q = ctrl->joint_of_motor(m), qv = ctrl->joint_of_motor(v);
    C4gWireJoints w;
    w.reply = r.reply;
    w.t_ns = r.t_ns;
    w.seq = r.seq;
    w.drive_on = r.status == 5 && all4;
    for (int i = 0; i < 6; ++i) {
      w.q[i] = q[size_t(i)];
      w.dq[i] = qv[size_t(i)] - q0[size_t(i)];  // velocities map without the offsets
    }
    out.push_back(w);
  }
  return out;
}

bool seq_newer(int32_t a, int32_t b) {
  const int32_t M = 0x7FFF;
  const int32_t d = ((a - 1) - (b - 1) + 2 * M) % M;
  return d != 0 && d < M / 2;
}

double one_cycle_rad(const kin::KinParams& kp, int i, double dq_prev) {
  const double T = 0.002;
  return std::min(kp.dq_max_radps[i] * T, (std::fabs(dq_prev) + kp.ddq_max_radps2[i] * T) * T);
}

// ------------------------------------------------------------ kinematics

ToolFramesT tool_frames(const Config& cfg) {
  ToolFramesT t;
  t.flange_T_P = cfg.robot.flange_to_sensor.pose() * cfg.tool.grasp.pose();
  t.flange_T_tcp = t.flange_T_P * cfg.tool.tcp.pose();
  return t;
}

RefKinematics ref_kinematics(const kin::KinParams& kp, const ToolFramesT& tf, const Joints& q, const Joints& dq) {
  RefKinematics k;
  Mat6 J;
  const Pose f = kin::jacobian_flange(kp, q, J);
  const Vec6 tw = J * dq;
  const Vec3 v = tw.head<3>(), w = tw.tail<3>();
  k.flange = f.p;
  const Pose P = f * tf.flange_T_P;
  const Pose T = f * tf.flange_T_tcp;
  k.p = P.p;
  k.tcp = T.p;
  k.tcp_q = Quat(T.R);
  k.v_flange = v.norm();
  k.v_p = (v + w.cross(P.p - f.p)).norm();
  k.v_tcp = (v + w.cross(T.p - f.p)).norm();
  return k;
}

double wall_depth(const WallConfig& w, const Vec3& r) {
  const Vec3 n = w.normal.normalized();
  return std::max(0.0, (w.point - r).dot(n));
}

Joints rec_q(const CycleRecord& r) {
  Joints q;
  for (int i = 0; i < 6; ++i) q[i] = r.qref[i];
  return q;
}

Joints rec_dq(const CycleRecord& r) {
  Joints q;
  for (int i = 0; i < 6; ++i) q[i] = r.dqref[i];
  return q;
}

bool record_finite(const CycleRecord& r) {
  auto fin = [](const double* a, int n) {
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(a[i])) return false;
    return true;
  };
  return std::isfinite(r.t) && fin(r.fh, 3) && fin(r.th, 3) && fin(r.fw, 3) && fin(r.p, 3) && fin(r.q, 4) &&
         fin(r.v, 3) && fin(r.w, 3) && fin(r.tcp, 3) && std::isfinite(r.tcp_speed) && std::isfinite(r.flange_speed) &&
         std::isfinite(r.damping) && std::isfinite(r.wall_mu) && fin(r.qref, 6) && fin(r.dqref, 6) &&
         fin(r.qact, 6) && fin(r.tcp_v, 3) && std::isfinite(r.gov_scale) && fin(r.xp, 3) &&
         std::isfinite(r.exact_err) && std::isfinite(r.exact_err_rot) && fin(r.volts, 6);
}

// ------------------------------------------------------------ processes, files

std::string wtp_binary() {
  const char* e = std::getenv("WTP_BIN");
  return e != nullptr && e[0] != '\0' ? std::string(e) : std::string("build/wtp");
}

int run_process(const std::vector<std::string>& argv, std::string* out) {
  int pfd[2];
  if (::pipe(pfd) != 0) return -1;
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(pfd[0]);
    ::close(pfd[1]);
    return -1;
  }
  if (pid == 0) {
    ::dup2(pfd[1], 1);
    ::dup2(pfd[1], 2);
    ::close(pfd[0]);
    ::close(pfd[1]);
    std::vector<char*> a;
    for (const std::string& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    ::execv(a[0], a.data());
    ::_exit(127);
  }
  ::close(pfd[1]);
  std::string text;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(pfd[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    text.append(buf, size_t(n));
  }
  ::close(pfd[0]);
  int st = 0;
  while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  if (out) *out = text;
  if (WIFEXITED(st)) return WEXITSTATUS(st);
  if (WIFSIGNALED(st)) return 128 + WTERMSIG(st);
  return -1;
}

bool Process::start(const std::vector<std::string>& argv) {
  int o[2], e[2];
  if (::pipe2(o, O_CLOEXEC) != 0) return false;
  if (::pipe2(e, O_CLOEXEC) != 0) {
    ::close(o[0]);
    ::close(o[1]);
    return false;
  }
  pid = ::fork();
  if (pid < 0) return false;
  if (pid == 0) {
    for (int s = 1; s < NSIG; ++s) ::signal(s, SIG_DFL);
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    ::dup2(o[1], 1);
    ::dup2(e[1], 2);
    std::vector<char*> a;
    for (const std::string& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    ::execv(a[0], a.data());
    ::_exit(127);
  }
  ::close(o[1]);
  ::close(e[1]);
  out_fd_ = o[0];
  err_fd_ = e[0];
  ::fcntl(out_fd_, F_SETFL, O_NONBLOCK);
  ::fcntl(err_fd_, F_SETFL, O_NONBLOCK);
  return true;
}

void Process::drain() {
  char buf[8192];
  for (int* fd : {&out_fd_, &err_fd_}) {
    while (*fd >= 0) {
      const ssize_t n = ::read(*fd, buf, sizeof buf);
      if (n > 0) {
        (fd == &out_fd_ ? out : err).append(buf, size_t(n));
        continue;
      }
      if (n == 0 || (errno != EINTR && errno != EAGAIN)) {
        ::close(*fd);
        *fd = -1;
      }
      break;
    }
  }
}

bool Process::poll() {
  drain();
  if (!done && pid > 0 && ::waitpid(pid, &status, WNOHANG) == pid) done = true;
  if (done) drain();
  return done;
}

bool Process::wait(double timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  while (!poll()) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > timeout_s) {
      ::kill(pid, SIGKILL);
      while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
      }
      done = true;
      drain();
      return false;
    }
    ::usleep(5000);
  }
  return true;
}

int Process::code() const {
  if (!done) return -1;
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

Process::~Process() {
  if (pid > 0 && !done) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
  }
  if (out_fd_ >= 0) ::close(out_fd_);
  if (err_fd_ >= 0) ::close(err_fd_);
}

std::string make_temp_dir(const std::string& tag) {
  const char* base = std::getenv("TMPDIR");
  std::string tmpl = std::string(base != nullptr && base[0] != '\0' ? base : "/tmp") + "/wtp_" + tag + "_XXXXXX";
  std::vector<char> b(tmpl.begin(), tmpl.end());
  b.push_back('\0');
  if (::mkdtemp(b.data()) == nullptr) return std::string();
  return std::string(b.data());
}

void remove_tree(const std::string& dir) {
  if (dir.empty()) return;
  DIR* d = ::opendir(dir.c_str());
  if (d != nullptr) {
    while (dirent* e = ::readdir(d)) {
      const std::string n = e->d_name;
      if (n == "." || n == "..") continue;
      const std::string p = dir + "/" + n;
      struct stat st;
      if (::lstat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) remove_tree(p);
      else ::unlink(p.c_str());
    }
    ::closedir(d);
  }
  ::rmdir(dir.c_str());
}

}  // namespace testsupport
}  // namespace wtp

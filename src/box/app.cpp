// The `wtp` commands: configuration check, the box on its board, and the
// simulated cell on the virtual clock. Boot-time and exit code only: the
// real-time path is the executive running the box's slots.
#include "wtp/app.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "wtp/box.hpp"
#include "wtp/c4g_sim.hpp"
#include "wtp/c4g_udp.hpp"
#include "wtp/can_ports.hpp"
#include "wtp/clock.hpp"
#include "wtp/comedi_port.hpp"
#include "wtp/config.hpp"
#include "wtp/drain.hpp"
#include "wtp/exec.hpp"
#include "wtp/program_file.hpp"
#include "wtp/rt.hpp"
#include "wtp/runlog.hpp"
#include "wtp/scenario.hpp"
#include "wtp/sim_cell.hpp"

#ifndef WTP_VERSION
#define WTP_VERSION "0.1.0"
#endif

namespace wtp {
namespace {

bool file_exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

std::string read_file(const std::string& p) {
  std::string bytes;
  read_file_bytes(p, bytes);  // the YAML layer's reader; "" when unreadable
  return bytes;
}

std::string utc_now() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}

// ------------------------------------------------------------ loading

bool load_cfg(const std::string& path, Config& cfg) {
  Diagnostics d;
  if (!load_config(path, cfg, d)) {
    d.print(std::cerr);
    return false;
  }
  return true;
}

bool load_c4g_sim(const Config& cfg, C4gSimConfig& out) {
  std::vector<std::string> errs;
  if (!load_c4g_sim_config(cfg.c4g.sim_path, out, errs)) {
    for (const auto& e : errs) std::cerr << e << "\n";
    if (errs.empty()) std::cerr << cfg.source << ": c4g.sim: cannot load '" << cfg.c4g.sim_path << "'\n";
    return false;
  }
  return true;
}

/// Checks the program options before anything starts (exit 2 on a problem).
bool check_program_options(const AppOptions& o, Program& in, bool& have_in) {
  have_in = false;
  if (!o.program_in.empty()) {
    Diagnostics d;
    if (!load_program(o.program_in, in, d)) {
      d.print(std::cerr);
      return false;
    }
    have_in = true;
  }
  if (!o.program_out.empty() && file_exists(o.program_out) && !o.force) {
    std::cerr << o.program_out << ":1:1: --program-out: file exists, refusing to overwrite it without --force (got "
              << o.program_out << ")\n";
    return false;
  }
  if (!o.log.empty()) {
    const std::string dir = o.log.find('/') == std::string::npos ? "." : o.log.substr(0, o.log.rfind('/'));
    if (!dir.empty() && !file_exists(dir)) {
      std::cerr << o.log << ":1:1: --log: directory does not exist (got " << dir << ")\n";
      return false;
    }
  }
  return true;
}

// ------------------------------------------------------------ log writer

/// CSV writer of the run log on the drain thread, with an optional size cap
/// and rotation (wtp run): L.csv -> L.csv.1 -> ... L.csv.keep.
class LogWriter {
 public:
  /// durable: fsync at close and rotation (wtp run); a simulated run's log is not.
  bool open(const std::string& path, int64_t max_bytes, int keep, bool durable, std::string* err) {
    path_ = path;
    durable_ = durable;
    max_bytes_ = max_bytes;
    keep_ = keep;
    return reopen(err);
  }
  void write(const CycleRecord& r) {
    if (!f_) return;
    char buf[4096];
    const size_t n = csv_row(r, buf, sizeof buf);
    if (n == 0) return;
    std::fwrite(buf, 1, n, f_);
    bytes_ += int64_t(n);
    ++rows_;
    if (max_bytes_ > 0 && bytes_ >= max_bytes_) rotate();
  }
  void flush() {
    if (f_) std::fflush(f_);
  }
  void close() {
    if (f_) {
      std::fflush(f_);
      if (durable_) fsync(fileno(f_));
      std::fclose(f_);
      f_ = nullptr;
    }
  }
  uint64_t rows() const { return rows_; }
  ~LogWriter() { close(); }

 private:
  bool reopen(std::string* err) {
    f_ = std::fopen(path_.c_str(), "w");
    if (!f_) {
      if (err) *err = path_ + ": cannot open the log: " + std::strerror(errno);
      return false;
    }
    std::setvbuf(f_, nullptr, _IOFBF, 1 << 20);
    const std::string h = csv_header() + "\n";
    std::fwrite(h.data(), 1, h.size(), f_);
    bytes_ = int64_t(h.size());
    return true;
  }
  void rotate() {
    close();
    for (int i = keep_ - 1; i >= 1; --i) {
      const std::string a = path_ + "." + std::to_string(i), b = path_ + "." + std::to_string(i + 1);
      if (file_exists(a)) std::rename(a.c_str(), b.c_str());
    }
    std::rename(path_.c_str(), (path_ + ".1").c_str());
    reopen(nullptr);
  }
  std::string path_;
  std::FILE* f_ = nullptr;
  int64_t max_bytes_ = 0, bytes_ = 0;
  int keep_ = 5;
  bool durable_ = true;
  uint64_t rows_ = 0;
};

// ------------------------------------------------------------ program writer

/// Builds the taught program from the box's events and writes it atomically
/// at each taught point, at most once a second (program time) while a path
/// is recorded, and at stop.
class ProgramWriter {
 public:
  void init(const std::string& path, const Program* base) {
    path_ = path;
    remove_stale_temporaries();
    if (base) prog_ = *base;
    prog_.robot = "comau_smart_six";
    prog_.created = utc_now();
  }
  void on_event(const ProgramEvent& e) {
    ProgramPoint p;
    p.t_s = e.pt.t_s;
    p.joints = e.pt.q;
    p.tcp = e.pt.tcp;
    p.quat = e.pt.quat;
    switch (e.kind) {
      case ProgramEvent::point:
        prog_.points.push_back(p);
        write();
        break;
      case ProgramEvent::path_start:
        prog_.path.push_back(p);
        dirty_ = true;
        last_write_t_ = p.t_s;
        break;
      case ProgramEvent::path_sample:
        prog_.path.push_back(p);
        dirty_ = true;
        if (p.t_s - last_write_t_ >= 1.0) write();
        break;
      case ProgramEvent::path_stop:
      case ProgramEvent::flush:
        write();
        break;
    }
    if (e.kind == ProgramEvent::path_sample || e.kind == ProgramEvent::path_start) last_t_ = p.t_s;
  }
  void finish() {
    if (!path_.empty() && (dirty_ || writes_ == 0)) write();
  }
  /// Temporary files of an earlier run killed while writing (".NAME.tmp.*"
  /// beside the program; never mistaken for it) are removed at start.
  void remove_stale_temporaries() {
    if (path_.empty()) return;
    const size_t slash = path_.rfind('/');
    const std::string dir = slash == std::string::npos ? "." : path_.substr(0, slash);
    const std::string prefix = "." + (slash == std::string::npos ? path_ : path_.substr(slash + 1)) + ".tmp.";
    DIR* d = ::opendir(dir.empty() ? "/" : dir.c_str());
    if (!d) return;
    while (dirent* e = ::readdir(d)) {
      if (std::strncmp(e->d_name, prefix.c_str(), prefix.size()) == 0) ::unlinkat(dirfd(d), e->d_name, 0);
    }
    ::closedir(d);
  }
  size_t points() const { return prog_.points.size(); }
  size_t path_samples() const { return prog_.path.size(); }
  bool failed() const { return failed_; }

 private:
  void write() {
    if (path_.empty()) return;
    std::string err;
    if (!write_program_atomic(path_, prog_, &err)) {
      std::fprintf(stderr, "wtp: program file: %s\n", err.c_str());
      failed_ = true;
      return;
    }
    ++writes_;
    dirty_ = false;
    last_write_t_ = last_t_;
  }
  std::string path_;
  Program prog_;
  bool dirty_ = false, failed_ = false;
  double last_write_t_ = 0, last_t_ = 0;
  int writes_ = 0;
};

// ------------------------------------------------------------ box sinks

struct Outputs {
  std::unique_ptr<LogWriter> log;
  std::unique_ptr<ProgramWriter> prog;
  std::unique_ptr<DrainThread<CycleRecord, 8192>> log_thread;
  std::unique_ptr<DrainThread<ProgramEvent, 1024>> prog_thread;

  bool open(const AppOptions& o, const Config& cfg, const Program* base, bool virtual_clock, bool rotate,
            std::string* err) {
    DrainParams dp;
    dp.mode = virtual_clock ? DrainMode::block : DrainMode::drop;
    if (!virtual_clock) dp.avoid_cpu = int(cfg.rt.cpu);  // file writing stays off the executive's CPU
    if (!o.log.empty()) {
      log = std::make_unique<LogWriter>();
      if (!log->open(o.log, rotate ? cfg.log.max_bytes : 0, cfg.log.keep, !virtual_clock, err)) return false;
      LogWriter* lw = log.get();
      log_thread = std::make_unique<DrainThread<CycleRecord, 8192>>([lw](const CycleRecord& r) { lw->write(r); },
                                                                    [lw]() { lw->flush(); }, nullptr, dp);
      log_thread->start();
    }
    prog = std::make_unique<ProgramWriter>();
    prog->init(o.program_out, base);
    ProgramWriter* pw = prog.get();
    prog_thread = std::make_unique<DrainThread<ProgramEvent, 1024>>([pw](const ProgramEvent& e) { pw->on_event(e); },
                                                                    [pw]() { pw->finish(); }, nullptr, dp);
    prog_thread->start();
    return true;
  }
  BoxSinks sinks() {
    BoxSinks s;
    if (log_thread) {
      s.record = [](void* c, const CycleRecord& r) {
        return static_cast<DrainThread<CycleRecord, 8192>*>(c)->push(r);
      };
      s.record_ctx = log_thread.get();
    }
    s.program = [](void* c, const ProgramEvent& e) { return static_cast<DrainThread<ProgramEvent, 1024>*>(c)->push(e); };
    s.program_ctx = prog_thread.get();
    return s;
  }
  void stop() {
    if (log_thread) log_thread->stop();
    if (prog_thread) prog_thread->stop();
    if (log) log->close();
  }
};

void write_meta(const AppOptions& o, const Config& cfg, const std::string& scenario_hash, double duration_s,
                uint64_t cycles, const char* clock) {
  if (o.log.empty()) return;
  std::ostringstream m;
  m << "# run metadata of " << o.log << "\n";
  m << "version: " << WTP_VERSION << "\n";
  m << "created: " << utc_now() << "\n";
  m << "config: " << cfg.source << "\n";
  m << "config_hash: \"" << cfg.hash << "\"\n";
  m << "board: {sensor: " << to_string(cfg.board.sensor) << ", c4g: " << to_string(cfg.board.c4g)
    << ", can: " << to_string(cfg.board.can) << "}\n";
  m << "scenario: " << (o.scenario.empty() ? "~" : o.scenario) << "\n";
  if (!scenario_hash.empty()) m << "scenario_hash: \"" << scenario_hash << "\"\n";
  m << "seed: " << o.seed << "\n";
  m << "clock: " << clock << "\n";
  m << "duration: " << duration_s << "\n";
  m << "cycles: " << cycles << "\n";
  m << "program_in: " << (o.program_in.empty() ? "~" : o.program_in) << "\n";
  m << "program_out: " << (o.program_out.empty() ? "~" : o.program_out) << "\n";
  std::string path = o.log;
  if (path.size() > 4 && path.compare(path.size() - 4, 4, ".csv") == 0) path.resize(path.size() - 4);
  write_file_atomic(path + ".meta.yaml", m.str(), nullptr);
}

void print_summary(const Box& box, const exec::ExecutiveCore& ex, double duration_s, double wall_s,
                   const std::vector<double>* frame_us) {
  const BoxSummary& s = box.summary();
  std::printf("summary\n");
  std::printf("  duration        %.3f s simulated/run, %.3f s wall (%.1fx real time)\n", duration_s, wall_s,
              wall_s > 0 ? duration_s / wall_s : 0.0);
  std::printf("  cycles          %llu\n", (unsigned long long)s.cycles);
  std::printf("  final state     %s (fault %s)\n", to_string(box.state()), to_string(box.fault()));
  std::printf("  faults          ");
  if (s.faults_seen == 0) std::printf("none");
  for (int i = 1; i < kFaultCount; ++i)
    if (s.faults_seen & (FaultMask(1) << i)) std::printf("%s ", to_string(Fault(i)));
  std::printf(" (%u entries)\n", s.fault_entries);
  std::printf("  max speed       TCP %.1f mm/s, flange %.1f mm/s, P %.1f mm/s\n", 1e3 * s.max_tcp_speed_mps,
              1e3 * s.max_flange_speed_mps, 1e3 * s.max_p_speed_mps);
  std::printf("  max penetration %.3f mm (soft wall mu %.3f mm)\n", 1e3 * s.max_penetration_m, 1e3 * s.max_wall_mu_m);
  std::printf("  filters vs exact model: max %.6f mm\n", 1e3 * s.max_exact_err_m);
  std::printf("  taught          %u points, %u path samples\n", s.points_taught, s.path_samples);
  std::printf("  c4g             %u missed, %u late; log ring full %u\n", s.c4g_missed, s.c4g_late, s.ring_full);
  std::printf("  states          ");
  for (int i = 0; i < kBoxStateCount; ++i)
    if (s.state_cycles[size_t(i)]) std::printf("%s %.2fs  ", to_string(BoxState(i)), s.state_cycles[size_t(i)] * 0.002);
  std::printf("\n");
  if (frame_us && !frame_us->empty()) {
    std::vector<double> v = *frame_us;
    std::sort(v.begin(), v.end());
    double sum = 0;
    for (double x : v) sum += x;
    std::printf("  major frame compute (wall, box + simulated cell): min %.1f us, avg %.1f us, p99 %.1f us, max %.1f us\n",
                v.front(), sum / double(v.size()), v[size_t(double(v.size() - 1) * 0.99)], v.back());
  }
  std::fflush(stdout);
  ex.print_report(stdout);
  std::fflush(stdout);
}

/// Boots the box on its ports and loads the program to play; on a problem
/// prints it, stops the writer threads and returns false (exit 2).
bool boot_box(Box& box, const AppOptions& o, const Config& cfg, const BoxPorts& ports, Outputs& out,
              const BoxOptions& bo, const Program* prog_in) {
  std::string err;
  if (!box.init(cfg, ports, out.sinks(), bo, &err)) {
    std::cerr << o.config << ": " << err << "\n";
    out.stop();
    return false;
  }
  if (prog_in != nullptr && !box.load_program(*prog_in, &err)) {
    std::cerr << o.program_in << ": " << err << "\n";
    out.stop();
    return false;
  }
  return true;
}

exec::ExecSnapshot g_unused_snapshot;  // keeps the snapshot type instantiated for tools

}  // namespace

// ============================================================ wtp check

int cmd_check(const AppOptions& o) {
  Config cfg;
  if (!load_cfg(o.config, cfg)) return 2;
  C4gSimConfig c4g;
  if (cfg.board.c4g == C4gBoard::sim && !load_c4g_sim(cfg, c4g)) return 2;
  std::ostringstream os;
  print_config_summary(cfg, os);
  std::cout << os.str();
  exec::SlotSpec specs[kBoxSlotCount];
  for (size_t i = 0; i < kBoxSlotCount; ++i) specs[i] = kBoxSlots[i].spec;
  const std::vector<std::string> problems = exec::validate_table(specs, kBoxSlotCount);
  std::printf("slot table (minor frame 100 us, major frame 2 ms):\n");
  std::printf("  %-12s %8s %6s %6s %10s\n", "slot", "rate_hz", "period", "phase", "budget_us");
  for (size_t i = 0; i < kBoxSlotCount; ++i)
    std::printf("  %-12s %8.0f %6u %6u %10u\n", specs[i].name, 10000.0 / specs[i].period_minor,
                unsigned(specs[i].period_minor), unsigned(specs[i].phase_minor), unsigned(specs[i].budget_us));
  std::printf("  worst minor frame budget: %u us of 100\n", unsigned(exec::worst_minor_budget_us(specs, kBoxSlotCount)));
  for (const auto& p : problems) std::fprintf(stderr, "%s: slot table: %s\n", o.config.c_str(), p.c_str());
  std::printf("configuration valid (hash %s)\n", cfg.hash.c_str());
  return problems.empty() ? 0 : 2;
}

// ============================================================ wtp sim

int cmd_sim(const AppOptions& o) {
  Config cfg;
  bool ok = load_cfg(o.config, cfg);
  Scenario sc;
  {
    Diagnostics d;
    if (!load_scenario(o.scenario, sc, d)) {
      d.print(std::cerr);
      ok = false;
    }
  }
  Program prog_in;
  bool have_in = false;
  if (!check_program_options(o, prog_in, have_in)) ok = false;
  C4gSimConfig c4g;
  if (ok && !load_c4g_sim(cfg, c4g)) ok = false;
  if (ok && cfg.board.c4g == C4gBoard::udp) {
    std::cerr << o.config << ": board.c4g: udp is driven by `wtp run` (the peer paces the box); wtp sim needs c4g: sim"
              << " (got udp)\n";
    ok = false;
  }
  for (const FaultInjection& f : sc.faults)
    if (f.kind == FaultKind::slot_overrun) {
      bool found = false;
      for (size_t i = 0; i < kBoxSlotCount; ++i) found = found || f.slot == kBoxSlots[i].spec.name;
      if (!found) {
        std::cerr << o.scenario << ": faults: slot_overrun names an unknown slot (got " << f.slot << ")\n";
        ok = false;
      }
    }
  if (!ok) return 2;

  SimCell cell;
  std::string err;
  if (!cell.init(cfg, c4g, sc, o.seed, &err)) {
    std::cerr << "wtp: simulated cell: " << err << "\n";
    return 2;
  }
  Outputs out;
  if (!out.open(o, cfg, have_in ? &prog_in : nullptr, !o.realtime, false, &err)) {
    std::cerr << "wtp: " << err << "\n";
    return 2;
  }
  static Box box;  // large: keep it off the stack
  BoxOptions bo;
  bo.exact_reference = true;
  if (!boot_box(box, o, cfg, cell.ports(), out, bo, have_in ? &prog_in : nullptr)) return 2;
  box.set_time_origin(0);
  VirtualClock measure(0);
  exec::Executive ex(kBoxSlots, box, measure);
  if (!ex.ok()) {
    std::cerr << "wtp: slot table invalid\n";
    return 1;
  }
  box.attach_executive(&ex);

  std::atomic<bool> stop{false};
  install_stop_signals(stop);
  RealClock real;
  const int64_t t_start = cell.start_ns();
  const int64_t t_end = int64_t(std::llround(sc.duration * 1e9));
  const int64_t wall0 = real.now_ns();
  std::vector<double> frame_us;
  frame_us.reserve(size_t(sc.duration * 500) + 64);
  int64_t frame_t0 = 0;
  for (int64_t t = t_start; t < t_end && !stop.load(std::memory_order_relaxed); t += exec::kMinorNs) {
    if (o.realtime) real.sleep_until(wall0 + (t - t_start));
    const bool major = ((t - t_start) / exec::kMinorNs) % exec::kMinorsPerMajor == 0;
    if (major) frame_t0 = real.now_ns();
    measure.set_ns(measure.now_ns());
    cell.advance_to(t, &ex);
    ex.run_minor(t);
    if (major) frame_us.push_back(double(real.now_ns() - frame_t0) * 1e-3);
  }
  const double wall_s = double(real.now_ns() - wall0) * 1e-9;
  out.stop();
  const std::string sh = config_hash(read_file(o.scenario));
  write_meta(o, cfg, sh, sc.duration, box.summary().cycles, o.realtime ? "real" : "virtual");
  if (!o.quiet) print_summary(box, ex, sc.duration, wall_s, &frame_us);
  if (out.prog && out.prog->failed()) return 1;
  return 0;
}

// ============================================================ wtp run

namespace {

/// The simulated sensor advanced lazily to the real clock (a bench with a
/// real C4G link but no sensor): each read produces the scans due by now.
class LiveSimSensor final : public SensorPort {
 public:
  LiveSimSensor(SimSensorPort& s, const C4gLink& link, const Config& cfg, const Scenario& sc, int64_t t0_ns)
      : s_(s), link_(link), sc_(sc), t0_(t0_ns), next_(t0_ns), flange_T_S_(cfg.robot.flange_to_sensor.pose()) {}
  int read_scans(RawScan* out, int max, SensorStatus& st) override {
    const int64_t now = RealClock().now_ns();
    Joints q = link_.has_actual() ? link_.actual().q_rad : Joints::Zero();
    const Pose S = kin::fk(kin_, q, flange_T_S_);
    int guard = 0;
    while (next_ <= now && guard++ < max) {
      const double t = double(next_ - t0_) * 1e-9;
      const Vec6 w = operator_wrench_at(sc_, t);
      SimSensorInputs in;
      in.f_h_world_n = w.head<3>();
      in.tau_h_world_nm = w.tail<3>();
      in.R_S = S.R;
      s_.advance(t, in);
      next_ += exec::kMinorNs;
    }
    if (next_ <= now) next_ = now;  // fell far behind: do not try to catch up for ever
    return s_.read_scans(out, max, st);
  }
  AdcFormat format() const override { return s_.format(); }

 private:
  SimSensorPort& s_;
  const C4gLink& link_;
  const Scenario& sc_;
  int64_t t0_, next_;
  Pose flange_T_S_;
  kin::KinParams kin_{};
};

}  // namespace

int cmd_run(const AppOptions& o) {
  Config cfg;
  bool ok = load_cfg(o.config, cfg);
  Scenario sc;
  const bool have_sc = !o.scenario.empty();
  if (have_sc) {
    Diagnostics d;
    if (!load_scenario(o.scenario, sc, d)) {
      d.print(std::cerr);
      ok = false;
    }
  } else {
    sc.duration = 1e12;  // no script: the operator is at the pendant
    sc.initial_joints << 0, 0, -kPi / 2, 0, kPi / 2, 0;
  }
  Program prog_in;
  bool have_in = false;
  if (!check_program_options(o, prog_in, have_in)) ok = false;
  C4gSimConfig c4g;
  if (ok && cfg.board.c4g == C4gBoard::sim && !load_c4g_sim(cfg, c4g)) ok = false;
  if (!ok) return 2;

  std::printf("wtp %s: board sensor=%s c4g=%s can=%s\n", WTP_VERSION, to_string(cfg.board.sensor),
              to_string(cfg.board.c4g), to_string(cfg.board.can));
  // Real-time set-up, reported line by line; enforced unless every port is simulated.
  RtSetup rt;
  RtParams rp;
  rp.lock_memory = cfg.rt.lock_memory;
  rp.priority = cfg.rt.priority;
  rp.cpu = cfg.rt.cpu < long(sysconf(_SC_NPROCESSORS_ONLN)) ? cfg.rt.cpu : -1;
  rp.dma_latency = cfg.rt.dma_latency;
  rp.enforce = cfg.rt.enforce && !cfg.board.all_sim();
  rp.require_rt_kernel = rp.enforce;

  // ---- ports
  std::string err;
  SimCell cell;
  if (!cell.init(cfg, c4g, sc, o.seed, &err)) {
    std::cerr << "wtp: simulated cell: " << err << "\n";
    return 1;
  }
  BoxPorts ports = cell.ports();
  std::unique_ptr<ComediSensorPort> comedi;
  std::unique_ptr<C4gUdpPort> udp;
  std::unique_ptr<SocketCanPort> scan;
  std::unique_ptr<UdpCanPort> ucan;
  std::unique_ptr<LiveSimSensor> live;
  static Box box;

  // Major-frame pacing (exec.pacing: major, or WTP_EXEC_PACING=major; the emulated box: board/init
  // exports it in wtp.mode=emu). An emulated CPU (qemu TCG) cannot wake a
  // thread every 100 us (wake-up latency ~0.1-0.5 ms, stalls of tens of ms),
  // so the default pacing skips most minor frames there, the 500 Hz ones with
  // them. With major-frame pacing minor 0 still starts at the C4G packet (or
  // on the clock when none comes) but minor frames 1..19 follow at once and
  // none is skipped: every slot runs its 10000 / 500 times per major frame,
  // the 10 kHz slots catching up on the scans the DAQ's own 10 kHz scan
  // clock has buffered.
  // Every C4G packet gets a major frame of its own (OnePacketPerFrame): after
  // a stall the box works through the queued packets, answering each (late),
  // instead of answering the newest only. The real box keeps the default
  // minor-frame pacing (exec.pacing: minor).
  // exec.pacing in the config; the environment (WTP_EXEC_PACING) may override it.
  const char* pacing = std::getenv("WTP_EXEC_PACING");
  const bool major_pacing =
      (pacing != nullptr && std::strcmp(pacing, "major") == 0) || (cfg.exec.major_pacing && (pacing == nullptr || pacing[0] == '\0'));
  if (pacing != nullptr && !major_pacing && pacing[0] != '\0' && std::strcmp(pacing, "minor") != 0) {
    std::fprintf(stderr, "wtp: WTP_EXEC_PACING: expected minor or major (got %s)\n", pacing);
    return 2;
  }
  if (major_pacing && cfg.board.c4g != C4gBoard::udp) {
    std::fprintf(stderr, "%s: exec.pacing: major needs board c4g: udp (the C4G packet paces the frames)\n",
                 o.config.c_str());
    return 2;
  }
  /// At most one datagram per major frame reaches the box (major-frame pacing).
  class OnePacketPerFrame final : public C4gPort {
   public:
    void attach(C4gPort* p) { p_ = p; }
    void new_frame() { taken_ = false; }
    int receive(uint8_t* buf, int cap, int64_t deadline_ns) override {
      if (taken_) return 0;
      const int n = p_->receive(buf, cap, deadline_ns);
      if (n > 0) taken_ = true;
      return n;
    }
    bool send(const uint8_t* buf, int len) override { return p_->send(buf, len); }
    uint64_t foreign_dropped() const override { return p_->foreign_dropped(); }

   private:
    C4gPort* p_ = nullptr;
    bool taken_ = false;
  };
  OnePacketPerFrame c4g_gate;
  if (cfg.board.sensor == SensorBoard::comedi) {
    comedi = std::make_unique<ComediSensorPort>();
    ComediParams cp;
    cp.device = cfg.sensor.comedi.device;
    cp.subdevice = unsigned(cfg.sensor.comedi.subdevice);
    for (int i = 0; i < 6; ++i) cp.channels[size_t(i)] = unsigned(cfg.sensor.comedi.channels[size_t(i)]);
    cp.range = unsigned(cfg.sensor.comedi.range);
    cp.aref = ComediAref(uint8_t(cfg.sensor.comedi.aref));
    cp.buffer_scans = unsigned(cfg.sensor.comedi.buffer_scans);
    if (!comedi->open(cp, &err)) {
      std::cerr << "wtp: sensor: " << err << "\n";
      return 1;
    }
    std::printf("sensor: comedi %s subdevice %d streaming at 10 kHz\n", cp.device.c_str(), cfg.sensor.comedi.subdevice);
    ports.sensor = comedi.get();
  }
  if (cfg.board.c4g == C4gBoard::udp) {
    udp = std::make_unique<C4gUdpPort>();
    C4gUdpParams up;
    up.bind = cfg.c4g.bind;
    up.port = cfg.c4g.port;
    up.peer = cfg.c4g.peer;
    if (!udp->open(up, err)) {
      std::cerr << "wtp: c4g: " << err << "\n";
      return 1;
    }
    std::printf("c4g: listening on %s:%d, peer %s\n", cfg.c4g.bind.c_str(), udp->local_port(), cfg.c4g.peer.c_str());
    ports.c4g = udp.get();
    if (major_pacing) {
      c4g_gate.attach(udp.get());
      ports.c4g = &c4g_gate;
    }
  }
  char cerr_buf[256] = {};
  if (cfg.board.can == CanBoard::socketcan) {
    scan = std::make_unique<SocketCanPort>();
    SocketCanOptions so;
    so.interface = cfg.can.interface.c_str();
    if (!scan->open(so, cerr_buf, sizeof cerr_buf)) {
      std::cerr << "wtp: can: " << cerr_buf << "\n";
      return 1;
    }
    if (scan->warning()[0]) std::printf("can: %s\n", scan->warning());
    std::printf("can: socketcan %s, node 0x%02x\n", cfg.can.interface.c_str(), cfg.can.node_id);
    ports.can = scan.get();
  } else if (cfg.board.can == CanBoard::udp || (cfg.board.can == CanBoard::sim && !have_sc)) {
    // No scripted operator: the pendant tool (scripts/pendant.py --bus udp) is the operator.
    ucan = std::make_unique<UdpCanPort>();
    UdpCanOptions uo;
    uo.port = uint16_t(cfg.can.udp_port);
    if (!ucan->open(uo, cerr_buf, sizeof cerr_buf)) {
      std::cerr << "wtp: can: " << cerr_buf << "\n";
      return 1;
    }
    std::printf("can: udp 127.0.0.1:%d (scripts/pendant.py --bus udp --port %d)\n", cfg.can.udp_port, cfg.can.udp_port);
    ports.can = ucan.get();
    cell.set_external_pendant(true);
  }

  Outputs out;
  if (!out.open(o, cfg, have_in ? &prog_in : nullptr, false, true, &err)) {
    std::cerr << "wtp: " << err << "\n";
    return 2;
  }
  RealClock clock;
  const int64_t boot_ns = clock.now_ns();
  if (cfg.board.sensor == SensorBoard::sim && cfg.board.c4g == C4gBoard::udp) {
    live = std::make_unique<LiveSimSensor>(*static_cast<SimSensorPort*>(cell.ports().sensor), box.link(), cfg, sc,
                                           boot_ns);
    ports.sensor = live.get();
  }
  BoxOptions bo;
  bo.c4g_event_paced = cfg.board.c4g == C4gBoard::udp;
  if (!boot_box(box, o, cfg, ports, out, bo, have_in ? &prog_in : nullptr)) return 2;
  // Watchdog: a hung box resets (the write happens once per second from this thread).
  int wd = -1;
  if (!cfg.exec.watchdog.empty()) {
    wd = ::open(cfg.exec.watchdog.c_str(), O_WRONLY | O_CLOEXEC);
    std::printf("watchdog: %s %s\n", cfg.exec.watchdog.c_str(), wd >= 0 ? "open" : std::strerror(errno));
  }

  std::atomic<bool> stop{false};
  install_stop_signals(stop);
  const bool rt_ok = rt.apply(rp);
  rt.print(stdout);
  if (!rt_ok) {
    std::fprintf(stderr, "wtp: real-time set-up incomplete and rt.enforce is true on board %s\n", cfg.board.name.c_str());
    out.stop();
    return 1;
  }
  std::fflush(stdout);

  exec::Executive ex(kBoxSlots, box, clock);
  box.attach_executive(&ex);
  const int64_t end_ns = o.duration_s > 0 ? boot_ns + int64_t(o.duration_s * 1e9) : INT64_MAX;
  uint64_t cycles = 0;
  int64_t last_pet = boot_ns;
  if (cfg.board.c4g == C4gBoard::udp) {
    // The C4G is the clock master: each major frame starts at its packet.
    auto source = [&](int64_t deadline, int64_t& arrival) { return box.wait_c4g(deadline, arrival); };
    exec::EventAlignedPacer pacer(clock, source);

    // Major-frame pacing (see above). Minor 0 waits for the packet until half
    // a frame after it is due, then runs on the clock (a missed packet). It is
    // due one major frame after the previous frame's start, or after the
    // previous packet was read when the box is behind (the controller's
    // cadence: a box that is behind does not run frames without packets).
    // Time base: real time. Minor 0 starts when its packet was read (as with
    // the event-aligned pacer, so the link's cycle timer sees one clock),
    // minor frames 1..19 when they actually run, never less than 1 ns apart.
    class MajorFramePacer final : public exec::Pacer {
     public:
      MajorFramePacer(Clock& c, Box& b, OnePacketPerFrame& g) : clock_(c), box_(b), gate_(g) {}
      int64_t start() override { return std::max(clock_.now_ns(), t_ + 1); }
      exec::Wake wait_minor(uint64_t cycle, int64_t) override {
        if (cycle % exec::kMinorsPerMajor != 0) {
          const int64_t now = clock_.now_ns();
          t_ = std::max(now, t_ + 1);
          return exec::Wake{t_, now, false};
        }
        gate_.new_frame();
        const int64_t expected = have_ ? frame0_ + exec::kMajorNs : clock_.now_ns();
        const int64_t due = have_read_ ? std::max(expected, last_read_ + exec::kMajorNs) : expected;
        int64_t arrival = 0;
        const bool got = box_.wait_c4g(due + exec::kMajorNs / 2, arrival);
        const int64_t now = clock_.now_ns();
        int64_t sched = got ? arrival : expected;
        if (!got && now - sched > 100000000) sched = now;  // far behind without packets: resynchronise
        sched = std::max(sched, t_ + 1);                    // never backwards
        if (got) {
          have_read_ = true;
          last_read_ = arrival;
        }
        have_ = true;
        frame0_ = sched;
        t_ = sched;
        return exec::Wake{sched, now, got};
      }
      int64_t now_ns() override { return t_; }  // schedule time: run() never skips a minor frame

     private:
      Clock& clock_;
      Box& box_;
      OnePacketPerFrame& gate_;
      bool have_ = false, have_read_ = false;
      int64_t frame0_ = 0, t_ = 0, last_read_ = 0;
    };
    MajorFramePacer major_pacer(clock, box, c4g_gate);
    exec::Pacer& pace = major_pacing ? static_cast<exec::Pacer&>(major_pacer) : static_cast<exec::Pacer&>(pacer);
    std::printf("exec: %s\n", major_pacing ? "major-frame pacing (exec.pacing: major): minor frames 1..19 back to back"
                                            : "minor-frame pacing: minor 0 at the C4G packet, 100 us minor frames");
    std::fflush(stdout);
    box.set_time_origin(boot_ns);
    std::atomic<bool> inner_stop{false};
    for (;;) {
      ex.run(pace, inner_stop, 50);  // 0.1 s at a time, then housekeeping
      cycles += 50;
      const int64_t now = clock.now_ns();
      if (wd >= 0 && now - last_pet > 500000000) {
        if (::write(wd, "w", 1) < 0) {}
        last_pet = now;
      }
      if ((stop.load() || now >= end_ns) && !box.shutdown_complete()) box.request_shutdown();
      if (box.shutdown_complete()) {
        ex.run(pace, inner_stop, 5);  // a few cycles to send the exit request
        break;
      }
    }
  } else {
    // Simulated controller: the box paces itself on the clock and the cell
    // advances in lock-step (cell time = executive time).
    const int64_t t_start = cell.start_ns();
    box.set_time_origin(0);
    const int64_t wall0 = clock.now_ns() + exec::kMinorNs;
    for (int64_t t = t_start;; t += exec::kMinorNs) {
      const int64_t wake = wall0 + (t - t_start);
      clock.sleep_until(wake);
      ex.record_wake(wake, clock.now_ns());
      cell.advance_to(t, &ex);
      ex.run_minor(t);
      ++cycles;
      if ((t - t_start) % 100000000 == 0) {
        const int64_t now = clock.now_ns();
        if (wd >= 0 && now - last_pet > 500000000) {
          if (::write(wd, "w", 1) < 0) {}
          last_pet = now;
        }
        if ((stop.load() || now >= end_ns || (have_sc && t >= int64_t(sc.duration * 1e9))) && !box.shutdown_complete())
          box.request_shutdown();
      }
      if (box.shutdown_complete() && (t - t_start) % exec::kMajorNs == 0) {
        // A few more frames so the exit request reaches the controller.
        static int tail = 0;
        if (++tail > 5) break;
      }
    }
  }
  if (wd >= 0) {
    if (::write(wd, "V", 1) < 0) {}  // magic close: an orderly exit does not reset the box
    ::close(wd);
  }
  out.stop();
  const double dur = double(clock.now_ns() - boot_ns) * 1e-9;
  write_meta(o, cfg, have_sc ? config_hash(read_file(o.scenario)) : std::string(), dur, box.summary().cycles, "real");
  if (!o.quiet) print_summary(box, ex, dur, dur, nullptr);
  (void)cycles;
  (void)g_unused_snapshot;
  return 0;
}

}  // namespace wtp

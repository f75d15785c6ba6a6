// Outputs of a run: log writer, program writer, metadata, summary.
#include "wtp/files/files.hpp"
#include "outputs.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <sstream>

#include "wtp/exec/rt.hpp"
#include "wtp/program/motion.hpp"
#include "wtp/program/reduce.hpp"
#include "wtp/box/runlog.hpp"
#include "wtp/yaml/yaml.hpp"

#ifndef WTP_VERSION
#define WTP_VERSION "0.1.0"
#endif

namespace wtp {

namespace {

std::string utc_now() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}

}  // namespace

std::string read_file(const std::string& p) {
  std::string bytes;
  read_file_bytes(p, bytes);  // the YAML layer's reader; "" when unreadable
  return bytes;
}


/// CSV writer of the run log on the drain thread (AppendFile: a fixed buffer,
/// the first write failure sticky and reported at once), with an optional size
/// cap and rotation (wtp run): L.csv -> L.csv.1 -> ... L.csv.keep.
class LogWriter {
 public:
  /// durable: fsync at close and rotation (wtp run); a simulated run's log is not.
  bool open(const std::string& path, int64_t max_bytes, int keep, bool durable, OutputFailure* fail,
            std::string* err) {
    path_ = path;
    durable_ = durable;
    max_bytes_ = max_bytes;
    keep_ = keep;
    fail_ = fail;
    if (!reopen()) {
      if (err) *err = file_.error_text();
      return false;
    }
    return true;
  }
  void write(const CycleRecord& r) {
    if (!file_.is_open() || !file_.ok()) return;
    char buf[4096];
    const size_t n = csv_row(r, buf, sizeof buf);
    if (n == 0) return;
    if (!file_.append(buf, n)) return;  // reported by on_error
    ++rows_;
    if (max_bytes_ > 0 && int64_t(file_.bytes()) >= max_bytes_) rotate();
  }
  void flush() {
    if (file_.is_open()) file_.flush();
  }
  void close() {
    if (file_.is_open()) file_.close();
  }
  bool failed() const { return failed_.load(); }
  uint64_t rows() const { return rows_; }
  ~LogWriter() { close(); }

 private:
  static void on_error(void* ctx, const std::string&, int, const char*) {
    auto* self = static_cast<LogWriter*>(ctx);
    self->failed_.store(true);
    if (self->fail_ && self->opened_)
      self->fail_->report("run log: " + self->file_.error_text() + "; the log ends here, stopping the box");
  }
  bool reopen() {
    AppendFile::Options ao;
    ao.durable = durable_;
    ao.on_error = &LogWriter::on_error;
    ao.ctx = this;
    if (!file_.open(path_, ao)) return false;
    opened_ = true;
    return file_.append(csv_header() + "\n");
  }
  void rotate() {
    if (!file_.close()) return;  // reported
    std::string err;
    if (!rotate_numbered(path_, keep_, &err)) {
      failed_.store(true);
      if (fail_) fail_->report("run log: " + err + "; the log ends here, stopping the box");
      return;
    }
    reopen();
  }
  std::string path_;
  AppendFile file_;
  OutputFailure* fail_ = nullptr;
  std::atomic<bool> failed_{false};
  bool opened_ = false;  // failures of the first open are returned by open(), not reported twice
  int64_t max_bytes_ = 0;
  int keep_ = 5;
  bool durable_ = true;
  uint64_t rows_ = 0;
};

// ------------------------------------------------------------ retried whole-file writes

void RetriedFile::init(const std::string& path, const std::string& label, OutputFailure* fail, ReportFn report) {
  path_ = path;
  label_ = label;
  fail_ = fail;
  report_ = report ? std::move(report) : ReportFn([](const std::string& l) {
    std::fprintf(stderr, "wtp: %s\n", escape_one_line(l).c_str());
    std::fflush(stderr);
  });
}

void RetriedFile::say(const std::string& line) { report_(line); }

bool RetriedFile::write(const std::string& content, const std::string& what, int tries) {
  if (path_.empty()) return true;
  content_ = content;
  what_ = what;
  pending_ = true;
  return attempt(tries);
}

bool RetriedFile::retry(int tries) { return !pending_ || attempt(tries); }

bool RetriedFile::attempt(int tries) {
  std::string err;
  for (int i = 0; i < (tries < 1 ? 1 : tries); ++i) {
    if (i > 0) ::usleep(100000);
    err.clear();
    // Empty content: the text could not be made (out of memory); never an empty file.
    if (content_.empty()) err = "cannot format " + path_ + ": out of memory";
    else if (write_file_atomic(path_, content_, &err)) {
      if (failing_) say(label_ + ": " + path_ + " written again after " + std::to_string(failures_) + " failed writes");
      failing_ = pending_ = false;
      ++writes_;
      good_what_ = what_;
      std::string().swap(content_);
      return true;
    }
    failed_ = true;
    ++failures_;
    if (!failing_) {
      failing_ = true;
      const std::string kept = writes_ == 0 ? path_ + " left as it was"
                                            : path_ + " keeps its last good version: " + good_what_;
      const std::string line = label_ + ": " + err + " (" + kept + "); stopping the box";
      if (fail_) fail_->report(line);
      else say(line);
    }
  }
  return false;
}

// ------------------------------------------------------------ program writer

/// Builds the taught program from the box's events and writes it atomically
/// at each taught point, at most once a second (program time) while a path
/// is recorded, and at stop (RetriedFile: a failed write is reported at once,
/// the run is stopped, the last good file stays as it was, and the write is
/// tried again at the next event and at stop, three tries 0.1 s apart).
/// At most kMaxProgramFilePoints points and kMaxRecordedPathSamples path
/// samples are kept (what the program loader accepts back); the first one
/// refused beyond either is reported once. When a continuous recording ends,
/// its significant points (wtp/program/reduce.hpp, program.path_tolerance)
/// are appended to the points and the file written at once; the reduction
/// runs here, on the writer's thread, never in a slot.
class ProgramWriter {
 public:
  void init(const std::string& path, const Program* base, OutputFailure* fail, const Config& cfg) {
    file_.init(path, "program file", fail);
    for (const WallConfig& w : cfg.walls) walls_.push_back(w.name);
    if (base) prog_ = *base;
    for (size_t i = 0; i < prog_.points.size(); ++i) rt_.push_back(int(i));  // the box plays the same points
    prog_.robot = "comau_smart_six";
    prog_.created = utc_now();
    cell_ = std::make_unique<CellParams>();
    cell_params(cfg, *cell_);
    traj_ = playback_traj_params(cfg, *cell_);
    reduce_.tolerance_m = cfg.program.path_tolerance;
    reduce_.max_speed_mps = cfg.program.playback_speed * cfg.safety.max_tcp_speed;
  }
  void on_event(const ProgramEvent& e) {
    if (e.kind == ProgramEvent::refused) {  // a play / step the box refused: said, the file untouched
      report(plan_refusal_line(e.refusal, walls_));
      return;
    }
    ProgramPoint p;
    p.t_s = e.pt.t_s;
    p.joints = e.pt.q;
    p.tcp = e.pt.tcp;
    p.quat = e.pt.quat;
    switch (e.kind) {
      case ProgramEvent::point:
        if (prog_.points.size() >= kMaxProgramFilePoints) {
          if (!points_full_) {
            points_full_ = true;
            report("program file: point " + std::to_string(prog_.points.size() + 1) +
                   " not stored: a program holds at most " + std::to_string(kMaxProgramFilePoints) +
                   " points (the playback's limit); the file keeps the first " +
                   std::to_string(kMaxProgramFilePoints));
          }
          map_playback(e.index, -1);
          break;
        }
        map_playback(e.index, int(prog_.points.size()));
        prog_.points.push_back(p);
        write();
        break;
      case ProgramEvent::path_start:
        path_begin_ = prog_.path.size();
        if (!add_path(p)) break;
        dirty_ = true;
        last_write_t_ = p.t_s;
        break;
      case ProgramEvent::path_sample:
        if (!add_path(p)) break;
        dirty_ = true;
        if (p.t_s - last_write_t_ >= 1.0) write();
        break;
      case ProgramEvent::path_stop:
        append_significant_points();
        write();
        break;
      case ProgramEvent::flush:
        write();
        break;
      case ProgramEvent::touch_up:
      case ProgramEvent::delete_point:
        edit(e, p);
        break;
      case ProgramEvent::refused:
        break;
    }
    if (e.kind == ProgramEvent::path_sample || e.kind == ProgramEvent::path_start) last_t_ = p.t_s;
  }
  void finish() {
    if (file_.path().empty() || !(dirty_ || file_.writes() == 0 || file_.pending())) return;
    write(3);
  }
  size_t points() const { return prog_.points.size(); }
  size_t path_samples() const { return prog_.path.size(); }
  bool failed() const { return file_.failed(); }

 private:
  // The recording that just ended (path samples path_begin_ ..) as its significant points.
  void append_significant_points() {
    if (file_.path().empty() || path_begin_ >= prog_.path.size()) return;
    const std::vector<ProgramPoint> rec(prog_.path.begin() + long(path_begin_), prog_.path.end());
    path_begin_ = prog_.path.size();
    const size_t first = prog_.points.size();
    reduce_.max_points = int(kMaxProgramFilePoints) - int(first);
    reduce_.not_before_s = first > 0 ? prog_.points.back().t_s : 0.0;
    ReduceResult r;
    char what[160];
    std::snprintf(what, sizeof what, "the recording of %zu samples", rec.size());
    if (reduce_.max_points < 2 || !reduce_path(rec, reduce_, traj_, r)) {
      report(std::string("program file: ") + what + " gives no points: " +
             (reduce_.max_points < 2 ? "the program is full" : r.error) + "; its samples stay in the path");
      return;
    }
    prog_.points.insert(prog_.points.end(), r.points.begin(), r.points.end());
  }
  // Taught point `index` of the box's playback program is points[file] of the file (-1: not in it).
  void map_playback(int index, int file) {
    if (index < 0) return;
    if (rt_.size() <= size_t(index)) rt_.resize(size_t(index) + 1, -1);
    rt_[size_t(index)] = file;
  }
  // A touch-up or a delete the box made on its playback program, made on the file and written at once.
  void edit(const ProgramEvent& e, const ProgramPoint& pose) {
    const bool touch = e.kind == ProgramEvent::touch_up;
    const char* what = touch ? "touch_up" : "delete_point";
    if (!e.applied) {
      report(std::string("program: ") + what +
             (e.index < 0 ? ": no point reached in playback or taught yet; nothing changed"
                          : ": the pose is outside the joint limits; nothing changed"));
      return;
    }
    const bool known = e.index >= 0 && size_t(e.index) < rt_.size();
    const int j = known ? rt_[size_t(e.index)] : -1;
    if (!touch && known) rt_.erase(rt_.begin() + e.index);  // the box's program lost that point in any case
    if (j < 0 || size_t(j) >= prog_.points.size()) {
      report(std::string("program file: ") + what + " of a point the file does not hold; the file is unchanged");
      return;
    }
    if (touch) {
      ProgramPoint& q = prog_.points[size_t(j)];  // the pose only: t and the optional fields stay
      q.joints = pose.joints;
      q.tcp = pose.tcp;
      q.quat = pose.quat;
    } else {
      prog_.points.erase(prog_.points.begin() + j);
      for (int& k : rt_)
        if (k > j) --k;
    }
    write();
  }
  bool add_path(const ProgramPoint& p) {
    if (prog_.path.size() < kMaxRecordedPathSamples) {
      prog_.path.push_back(p);
      return true;
    }
    if (!path_full_) {
      path_full_ = true;
      report("program file: path recording full at " + std::to_string(kMaxRecordedPathSamples) +
             " samples (a program's limit); later samples are not stored, taught points still are");
    }
    return false;
  }
  void report(const std::string& line) { std::fprintf(stderr, "wtp: %s\n", escape_one_line(line).c_str()); }
  bool write(int tries = 1) {
    if (file_.path().empty()) return true;
    const std::string what = std::to_string(prog_.points.size()) + " points, " + std::to_string(prog_.path.size()) +
                             " path samples";
    const bool ok = file_.write(serialize_program(prog_), what, tries);
    last_write_t_ = last_t_;  // after a failure a path is tried again a second later, a point at once
    if (ok) dirty_ = false;
    return ok;
  }
  RetriedFile file_;
  Program prog_;
  std::vector<std::string> walls_;  // wall names, for the refusals
  std::unique_ptr<CellParams> cell_;  // the cell the reduction's check plays on (traj_ points into it)
  TrajParams traj_;
  ReduceParams reduce_;
  std::vector<int> rt_;             // the box's playback program point i is points[rt_[i]] of the file (-1 none)
  size_t path_begin_ = 0;           // first path sample of the recording under way
  bool dirty_ = false, points_full_ = false, path_full_ = false;
  double last_write_t_ = 0, last_t_ = 0;
};

// ------------------------------------------------------------ outputs

void OutputFailure::report(const std::string& line) {
  std::fprintf(stderr, "wtp: %s\n", escape_one_line(line).c_str());  // one line whatever a path holds
  std::fflush(stderr);
  failed.store(true);
  if (stop) stop->store(true);
}

std::string meta_path(const std::string& log) {
  if (log.empty()) return std::string();
  std::string path = log;
  const size_t base = path.rfind('/') == std::string::npos ? 0 : path.rfind('/') + 1;
  if (path.size() > base + 4 && path.compare(path.size() - 4, 4, ".csv") == 0) path.resize(path.size() - 4);
  return path + ".meta.yaml";
}

Outputs::Outputs() = default;
Outputs::~Outputs() { stop(); }

void Outputs::prepare(const OutputOptions& o, const Config& cfg, const Program* base, bool virtual_clock,
                      bool rotate) {
  DrainParams dp;
  dp.mode = virtual_clock ? DrainMode::block : DrainMode::drop;
  if (!virtual_clock) dp.avoid_cpu = int(cfg.rt.cpu);  // file writing stays off the executive's CPU
  for (const std::string& p : {o.log, meta_path(o.log), o.program_out})
    if (!p.empty()) paths_.push_back(p);
  log_path_ = o.log;
  log_max_bytes_ = rotate ? cfg.log.max_bytes : 0;
  log_keep_ = cfg.log.keep;
  durable_ = !virtual_clock;
  if (!o.log.empty()) {
    log_ = std::make_unique<LogWriter>();
    LogWriter* lw = log_.get();
    log_thread_ = std::make_unique<DrainThread<CycleRecord, 8192>>([lw](const CycleRecord& r) { lw->write(r); },
                                                                   [lw]() { lw->flush(); }, nullptr, dp);
  }
  prog_ = std::make_unique<ProgramWriter>();
  prog_->init(o.program_out, base, &fail_, cfg);
  ProgramWriter* pw = prog_.get();
  prog_thread_ = std::make_unique<DrainThread<ProgramEvent, 1024>>([pw](const ProgramEvent& e) { pw->on_event(e); },
                                                                   [pw]() { pw->finish(); }, nullptr, dp);
}

bool Outputs::open(std::string* err) {
  if (!prog_ || opened_ || stopped_) {
    if (err) *err = "outputs not prepared";
    return false;
  }
  if (log_ && !log_->open(log_path_, log_max_bytes_, log_keep_, durable_, &fail_, err)) return false;
  opened_ = true;
  if (log_thread_) log_thread_->start();
  prog_thread_->start();
  return true;
}

bool Outputs::open(const OutputOptions& o, const Config& cfg, const Program* base, bool virtual_clock, bool rotate,
                   std::string* err) {
  prepare(o, cfg, base, virtual_clock, rotate);
  return open(err);
}

BoxSinks Outputs::sinks() {
  BoxSinks s;
  if (log_thread_) {
    s.record = [](void* c, const CycleRecord& r) { return static_cast<DrainThread<CycleRecord, 8192>*>(c)->push(r); };
    s.record_ctx = log_thread_.get();
  }
  if (prog_thread_) {
    s.program = [](void* c, const ProgramEvent& e) {
      return static_cast<DrainThread<ProgramEvent, 1024>*>(c)->push(e);
    };
    s.program_ctx = prog_thread_.get();
  }
  return s;
}

void Outputs::stop() {
  if (stopped_) return;
  stopped_ = true;
  if (!opened_) return;  // prepared only: nothing was touched, nothing to do
  if (log_thread_) log_thread_->stop();
  if (prog_thread_) prog_thread_->stop();
  if (log_) log_->close();
  for (const std::string& p : paths_) remove_stale_temporaries(p);
}

bool Outputs::program_failed() const { return prog_ && prog_->failed(); }
bool Outputs::log_failed() const { return log_ && log_->failed(); }

std::string stop_cause(const RunEnd& e) {
  if (e.write_failed) return "a failed write";
  if (e.signal != 0) return signal_name(e.signal);
  return std::string();
}

bool write_meta(const OutputOptions& o, const Config& cfg, const std::string& scenario_hash, double duration_s,
                const BoxSummary& sum, const char* clock, std::string* err, bool log_complete, const RunEnd& end) {
  const uint64_t cycles = sum.cycles;
  if (o.log.empty()) return true;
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
  if (end.planned_s > 0) m << "scenario_duration: " << end.planned_s << "\n";
  m << "complete: " << (end.complete ? "true" : "false") << "\n";
  if (end.write_failed) m << "stopped_by: write_failure\n";
  else if (end.signal != 0) m << "stopped_by: " << signal_name(end.signal) << "\n";
  if (end.stopped_at_s >= 0) m << "stopped_at: " << end.stopped_at_s << "\n";
  m << "cycles: " << cycles << "\n";
  if (!log_complete) m << "log_complete: false\n";
  const C4gLinkDiag& c = sum.c4g;
  m << "c4g: {answered: " << c.answered << ", missed: " << c.missed << ", late: " << c.late << ", early: " << c.early
    << ", foreign: " << c.foreign << ", overflow: " << c.overflow << ", malformed: " << c.malformed
    << ", implausible: " << c.implausible
    << ", restarts: " << c.restarts << ", reply_latency_us: {p50: " << c.reply_p50_us << ", p99: " << c.reply_p99_us
    << ", max: " << c.reply_max_us << "}}\n";
  m << "program_in: " << (o.program_in.empty() ? "~" : o.program_in) << "\n";
  m << "program_out: " << (o.program_out.empty() ? "~" : o.program_out) << "\n";
  const std::string path = meta_path(o.log);
  const bool ok = write_file_atomic(path, m.str(), err);
  remove_stale_temporaries(path);
  return ok;
}

void print_summary(const Box& box, const exec::ExecutiveCore& ex, double duration_s, double wall_s,
                   const std::vector<double>* frame_us, const RunEnd& end) {
  const BoxSummary& s = box.summary();
  std::printf("summary\n");
  std::printf("  duration        %.3f s simulated/run, %.3f s wall (%.1fx real time)\n", duration_s, wall_s,
              wall_s > 0 ? duration_s / wall_s : 0.0);
  if (!end.complete && end.planned_s > 0)
    std::printf("  INCOMPLETE      stopped by %s at %.3f s of the scenario's %.3f s\n", stop_cause(end).c_str(),
                end.stopped_at_s, end.planned_s);
  else if (!end.complete)
    std::printf("  INCOMPLETE      stopped by %s at %.3f s\n", stop_cause(end).c_str(), end.stopped_at_s);
  if (end.signal != 0 || end.write_failed || box.core.safety.shutdown.done())
    std::printf("  stop            %s%s\n", stop_cause(end).empty() ? "end of the run" : stop_cause(end).c_str(),
                box.core.safety.shutdown.done() ? ": robot held, the C4G told to leave open mode"
                                         : ": the robot did not come to rest, no exit request sent");
  std::printf("  cycles          %llu\n", (unsigned long long)s.cycles);
  std::printf("  final state     %s (fault %s)\n", to_string(box.state()), to_string(box.fault()));
  // Not ready because no pendant frame ever arrived (README "CAN"): said in words.
  if (!box.core.bus.pendant.seen)
    std::printf("  not ready       waiting for the pendant (no valid pendant frame since boot)\n");
  {
    uint64_t n = 0;
    for (size_t i = 0; i < ex.size(); ++i) n += ex.stats(i).overruns;
    std::printf("  overruns        %llu over budget; %s\n", (unsigned long long)n,
                box.core.p.safety.overrun_fault ? "exec.overrun_limit in a row is the fault overrun"
                                                : "counted and reported, not a fault (exec.overrun_fault)");
  }
  std::printf("  host stalls     %llu counted; %s\n", (unsigned long long)box.core.link.link.status().n.stalls,
              box.core.link.link.params().count_stalls ? "a host stall is counted, not a fault (c4g.stall_fault)"
                                                   : "c4g.missed_limit in a row is the fault c4g_link");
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
  const C4gLinkDiag& c = s.c4g;
  std::printf("  c4g             %u answered, %u missed, %u late, %u early, %u foreign, %u overflow, %u malformed, "
              "%u implausible, %u restarts; reply latency p50 %u us, p99 %u us, max %u us\n",
              c.answered, c.missed, c.late, c.early, c.foreign, c.overflow, c.malformed, c.implausible, c.restarts,
              c.reply_p50_us, c.reply_p99_us, c.reply_max_us);
  if (box.ports.can != nullptr) {
    const CanBusStatus cs = box.ports.can->status();
    std::printf("  can             %llu rx, %llu tx, %llu tx dropped, %llu malformed, %llu foreign, %llu rx dropped\n",
                (unsigned long long)cs.rx_frames, (unsigned long long)cs.tx_frames,
                (unsigned long long)cs.tx_dropped, (unsigned long long)cs.error_frames,
                (unsigned long long)cs.foreign, (unsigned long long)cs.rx_dropped);
  }
  std::printf("  log ring full   %u\n", s.ring_full);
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

}  // namespace wtp

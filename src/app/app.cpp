// The `wtp` commands: configuration check, the box on its board, and the
// simulated cell on the virtual clock. Boot-time and exit code only: the
// real-time path is the executive running the box's slots, built by the
// composition root (boot.hpp).
#include "wtp/files/files.hpp"
#include "wtp/app/app.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "wtp/app/boot.hpp"
#include "wtp/sim/c4g_sim.hpp"
#include "wtp/config/config.hpp"
#include "outputs.hpp"
#include "wtp/program/program_file.hpp"
#include "wtp/exec/rt.hpp"
#include "wtp/config/scenario.hpp"
#include "tool_writer.hpp"

#ifndef WTP_VERSION
#define WTP_VERSION "0.1.0"
#endif

namespace wtp {
namespace {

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
    for (const auto& e : errs) std::cerr << escape_one_line(e) << "\n";
    if (errs.empty())
      std::cerr << escape_one_line(cfg.source) << ": c4g.sim: cannot load '" << escape_one_line(cfg.c4g.sim_path)
                << "'\n";
    return false;
  }
  return true;
}

/// Loads --program-in before anything starts (exit 2 on a problem); with the
/// configuration (cfg, null when it did not load) every point's tcp is checked
/// against its joints and the configured tool.
bool check_program_options(const AppOptions& o, const Config* cfg, Program& in, bool& have_in) {
  have_in = false;
  if (!o.program_in.empty()) {
    Diagnostics d;
    const Pose tool = cfg != nullptr ? flange_T_tcp(*cfg) : Pose{};
    if (!load_program(o.program_in, in, d, cfg != nullptr ? &tool : nullptr) ||
        (cfg != nullptr && !check_program_forces(in, cfg->program.contact_force, d))) {
      d.print(std::cerr);
      return false;
    }
    have_in = true;
  }
  return true;
}

OutputOptions output_options(const AppOptions& o) {
  OutputOptions x;
  x.log = o.log;
  x.program_out = o.program_out;
  x.program_in = o.program_in;
  x.scenario = o.scenario;
  x.config = o.config;
  x.seed = o.seed;
  return x;
}

/// The inputs every command that runs the box loads first; false: exit 2.
struct RunInputs {
  Config cfg;
  Scenario sc;
  bool have_sc = false;
  Program prog_in;
  bool have_in = false;
  C4gSimConfig c4g;
};

bool load_run_inputs(const AppOptions& o, bool need_scenario, RunInputs& in) {
  const bool cfg_ok = load_cfg(o.config, in.cfg);
  bool ok = cfg_ok;
  in.have_sc = !o.scenario.empty();
  if (in.have_sc || need_scenario) {
    Diagnostics d;
    if (!load_scenario(o.scenario, in.sc, d)) {
      d.print(std::cerr);
      ok = false;
    }
  }
  if (!check_program_options(o, cfg_ok ? &in.cfg : nullptr, in.prog_in, in.have_in)) ok = false;
  if (ok && in.cfg.board.c4g == C4gBoard::sim && !load_c4g_sim(in.cfg, in.c4g)) ok = false;
  if (ok && in.have_sc)
    for (const FaultInjection& f : in.sc.faults)
      if (f.kind == FaultKind::slot_overrun && box_slot_index(f.slot.c_str()) < 0) {
        std::cerr << escape_one_line(o.scenario) << ": faults: slot_overrun names an unknown slot (got "
                  << escape_one_line(f.slot) << ")\n";
        ok = false;
      }
  return ok;
}

/// The output files of `wtp sim` / `wtp run`, one line per output option: a
/// new output option is one more line here.
std::vector<OutputSpec> run_outputs(const AppOptions& o) {
  OutputSpec log{o.log, "--log", o.force, ""}, meta{meta_path(o.log), "--log (meta file)", o.force, ""};
  log.replace_regular = meta.replace_regular = true;  // every run rewrites its log
  return {
      log,
      meta,
      {o.program_out, "--program-out", o.force, "--program-in"},
      {o.tool_out, "--tool-out", o.force, ""},
  };
}

/// Every output file of `wtp sim` / `wtp run` checked (README.md, "Output
/// files"): its directory exists and takes a file, the target is absent or a
/// regular file (--force for the program; links only with --force, then the
/// link itself is replaced), no two outputs and no output and input on one
/// file. probe false: nothing is created (checked with the inputs); true: the
/// probe file and free space too (after every input check has passed).
/// False: every problem printed in the one-line format, exit 2.
bool check_run_outputs(const AppOptions& o, const RunInputs& in, bool probe) {
  std::vector<InputRef> ins{{o.config, "--config"}, {o.scenario, "--scenario"}, {o.program_in, "--program-in"}};
  if (in.cfg.board.c4g == C4gBoard::sim) ins.push_back({in.cfg.c4g.sim_path, "c4g.sim"});
  Diagnostics d;
  if (!check_outputs(run_outputs(o), ins, d, probe)) {
    d.print(std::cerr);
    return false;
  }
  return true;
}

/// The step from checking to writing (board/cli.md, "Output files"): every
/// check of every input and output has passed (the program planned, the box
/// booted) and nothing has been touched yet. Takes the lock of every output
/// (another run writing one of them: one line each, exit 2) and removes the
/// temporaries that an earlier run killed while writing left beside them
/// (Outputs::stop removes this run's at exit). A stop signal received during
/// the checks ends here too, before any file is touched. Returns 0 to go on,
/// else the exit status.
int claim_outputs(const AppOptions& o, const RunInputs& in, std::vector<OutputLock>& locks,
                  const std::atomic<bool>& stop, int code_on_signal) {
  if (!check_run_outputs(o, in, true)) return 2;
  Diagnostics d;
  if (!lock_outputs(run_outputs(o), locks, d)) {
    d.print(std::cerr);
    return 2;
  }
  if (stop.load()) {
    locks.clear();
    std::cerr << "wtp: stopped by " << signal_name(last_stop_signal()) << " before the run started; nothing written\n";
    return code_on_signal;
  }
  for (const OutputSpec& x : run_outputs(o))
    if (!x.path.empty()) remove_stale_temporaries(x.path);
  return 0;
}

/// The run's stop flag, set by the stop signals (installed first thing: a
/// signal during the checks stops the run before it starts) and by a failed
/// write. Static: the handlers outlive the command.
std::atomic<bool> g_stop{false};

/// After a stop signal or a run-time write failure (reported at once, the
/// stop flag set): the box brings the robot to a hold and tells the
/// controller it leaves open mode, the heartbeat says `stopped`, as on a
/// signal to `wtp run`; at most 10 s of simulated time.
void sim_safe_stop(Station& st) {
  st.box().request_shutdown();
  const int64_t end = st.next_ns() + 10'000'000'000LL;
  while (!st.box().shutdown_complete() && st.next_ns() < end) st.step();
  for (int i = 0; i < 5 * int(exec::kMinorsPerMajor); ++i) st.step();  // the exit request reaches the controller
}

/// The meta file, its failure reported; false: exit 1.
bool meta_written(const AppOptions& o, const Config& cfg, const std::string& scenario_hash, double dur,
                  const BoxSummary& sum, const char* clock, const Outputs& out, const RunEnd& end) {
  std::string err;
  if (write_meta(output_options(o), cfg, scenario_hash, dur, sum, clock, &err, !out.log_failed(), end)) return true;
  std::cerr << "wtp: meta file: " << escape_one_line(err) << "\n";
  return false;
}

int pet_fd = -1;
int64_t last_pet_ns = 0;
void pet_watchdog(void*) {
  if (pet_fd < 0) return;
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  const int64_t now = int64_t(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
  if (now - last_pet_ns > 500000000) {
    if (::write(pet_fd, "w", 1) < 0) {}
    last_pet_ns = now;
  }
}

// ---- exec.overrun_fault (README "Configuration reference"): whether slot
// overruns beyond exec.overrun_limit are a fault on this host. Returns the
// line `wtp check` and `wtp run` print; fault gets the decision.
std::string overrun_policy_line(const Config& cfg, bool rt_complete, const std::string& why_not, bool& fault) {
  using M = ExecConfig::OverrunFault;
  std::string why;
  if (cfg.exec.overrun_fault == M::always) {
    fault = true;
    why = "exec.overrun_fault: always";
  } else if (cfg.exec.overrun_fault == M::never) {
    fault = false;
    why = "exec.overrun_fault: never";
  } else {
    fault = rt_complete;
    why = rt_complete ? "exec.overrun_fault: auto, real-time set-up complete"
                      : "exec.overrun_fault: auto, real-time set-up incomplete: " + why_not;
  }
  const std::string limit = std::to_string(cfg.exec.overrun_limit);
  return std::string("overruns: ") +
         (fault ? limit + " in a row of one slot are the fault overrun" : "counted and reported, never a fault") +
         " (" + why + ")";
}

// ---- c4g.stall_fault (board/c4g_link.md, "A bench PC"): whether a host stall
// (c4g.missed_limit packets missed in a row, then the stream goes on in
// sequence) is the fault c4g_link on this host; resolved as the overrun policy.
std::string stall_policy_line(const Config& cfg, bool rt_complete, const std::string& why_not, bool& fault) {
  using M = C4gConfig::StallFault;
  std::string why;
  if (cfg.c4g.stall_fault == M::always) {
    fault = true;
    why = "c4g.stall_fault: always";
  } else if (cfg.c4g.stall_fault == M::never) {
    fault = false;
    why = "c4g.stall_fault: never";
  } else {
    fault = rt_complete;
    why = rt_complete ? "c4g.stall_fault: auto, real-time set-up complete"
                      : "c4g.stall_fault: auto, real-time set-up incomplete: " + why_not;
  }
  const std::string limit = std::to_string(cfg.c4g.missed_limit);
  return std::string("c4g stalls: ") +
         (fault ? limit + " missed packets in a row are the fault c4g_link"
                : "counted and reported; c4g_link only with a packet lost or " +
                      std::to_string(cfg.c4g.restart_after_ms) + " ms of silence") +
         " (" + why + ")";
}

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
  std::printf("slot table (minor frame 100 us, major frame 2 ms; a C4G packet starts the major frame):\n");
  std::printf("  %-12s %8s %6s %6s %10s\n", "slot", "rate_hz", "period", "phase", "budget_us");
  for (size_t i = 0; i < kBoxSlotCount; ++i)
    std::printf("  %-12s %8.0f %6u %6u %10u\n", specs[i].name, 10000.0 / specs[i].period_minor,
                unsigned(specs[i].period_minor), unsigned(specs[i].phase_minor), unsigned(specs[i].budget_us));
  std::printf("  worst minor frame budget: %u us of 100\n", unsigned(exec::worst_minor_budget_us(specs, kBoxSlotCount)));
  for (const auto& p : problems)
    std::fprintf(stderr, "%s: slot table: %s\n", escape_one_line(o.config).c_str(), p.c_str());
  {  // the overrun policy `wtp run` would apply on this host (the rt knobs are applied at start)
    std::string why;
    const bool ready = rt_host_ready(cfg.rt.cpu, &why);
    bool fault = false;
    std::printf("%s%s\n", overrun_policy_line(cfg, ready, why, fault).c_str(),
                ready && cfg.exec.overrun_fault == ExecConfig::OverrunFault::auto_detect
                    ? "; wtp run checks the rt knobs too"
                    : "");
    std::printf("%s%s\n", stall_policy_line(cfg, ready, why, fault).c_str(),
                ready && cfg.c4g.stall_fault == C4gConfig::StallFault::auto_detect ? "; wtp run checks the rt knobs too"
                                                                                  : "");
  }
  std::printf("configuration valid (hash %s)\n", cfg.hash.c_str());
  return problems.empty() ? 0 : 2;
}

// ============================================================ wtp sim

int cmd_sim(const AppOptions& o) {
  std::atomic<bool>& stop = g_stop;
  install_stop_signals(stop);
  static RunInputs in;  // large: off the stack
  bool ok = load_run_inputs(o, true, in);
  if (ok && in.cfg.board.c4g == C4gBoard::udp) {
    std::cerr << escape_one_line(o.config)
              << ": board.c4g: udp is driven by `wtp run` (the peer paces the box); wtp sim needs c4g: sim (got udp)\n";
    ok = false;
  }
  if (!check_run_outputs(o, in, false)) ok = false;
  if (!ok) return 2;

  // Booted before any file is touched: the box's own checks (the program's
  // planning among them) refuse with exit 2 and leave every output as it was.
  Outputs out;
  out.stop_on_failure(&stop);
  out.prepare(output_options(o), in.cfg, in.have_in ? &in.prog_in : nullptr, !o.realtime, false);
  static Station st;
  BootPlan plan;
  plan.cfg = &in.cfg;
  plan.c4g_sim = &in.c4g;
  plan.scenario = &in.sc;
  plan.seed = o.seed;
  plan.virtual_clock = true;
  plan.box.exact_reference = true;
  plan.program_in = in.have_in ? &in.prog_in : nullptr;
  plan.sinks = out.sinks();
  ToolWriter tool;  // --tool-out and the identification reports
  tool.stop_on_failure(out.failure());
  tool.attach(plan.sinks);
  std::string err;
  int code = 2;
  if (!st.boot(plan, &err, &code)) {
    std::cerr << "wtp: " << escape_one_line(err) << "\n";
    return code;
  }
  std::vector<OutputLock> locks;  // held until the command returns
  if (const int c = claim_outputs(o, in, locks, stop, 1)) return c;
  if (!out.open(&err)) {
    std::cerr << "wtp: " << escape_one_line(err) << "\n";
    return 2;
  }
  tool.start(o.tool_out, !o.realtime);

  RealClock real;
  const int64_t t_start = st.next_ns();
  const int64_t t_end = int64_t(std::llround(in.sc.duration * 1e9));
  const int64_t wall0 = real.now_ns();
  // Wall time of each major frame (box + simulated cell), for the summary:
  // a fixed number of samples whatever the duration.
  constexpr size_t kFrameSamples = 200000;
  std::vector<double> frame_us;
  frame_us.reserve(kFrameSamples);
  int64_t frame_t0 = 0;
  while (st.next_ns() < t_end && !stop.load(std::memory_order_relaxed)) {
    const int64_t t = st.next_ns();
    if (o.realtime) real.sleep_until(wall0 + (t - t_start));
    const bool major = ((t - t_start) / exec::kMinorNs) % exec::kMinorsPerMajor == 0;
    if (major) frame_t0 = real.now_ns();
    st.step();
    if (major && frame_us.size() < kFrameSamples) frame_us.push_back(double(real.now_ns() - frame_t0) * 1e-3);
  }
  // Stopped before the scenario's end (a signal, a failed write): an orderly
  // stop, and the run is reported incomplete (exit 1).
  RunEnd end;
  end.planned_s = in.sc.duration;
  end.complete = st.next_ns() >= t_end;
  if (!end.complete) {
    end.stopped_at_s = double(st.next_ns() - t_start) * 1e-9;
    end.write_failed = out.failed();
    end.signal = end.write_failed ? 0 : last_stop_signal();
    sim_safe_stop(st);
  }
  // Simulated seconds run: the scenario's duration, or up to the end of the orderly stop.
  const double ran_s = end.complete ? in.sc.duration : double(st.next_ns() - t_start) * 1e-9;
  const double wall_s = double(real.now_ns() - wall0) * 1e-9;
  out.stop();
  tool.stop();
  const std::string sh = config_hash(read_file(o.scenario));
  const bool meta_ok =
      meta_written(o, in.cfg, sh, ran_s, st.box().summary(), o.realtime ? "real" : "virtual", out, end);
  if (!o.quiet) print_summary(st.box(), st.executive(), ran_s, wall_s, &frame_us, end);
  if (!end.complete && !end.write_failed)
    std::fprintf(stderr, "wtp: stopped by %s at %.3f s of the scenario's %.3f s: the run is incomplete\n",
                 stop_cause(end).c_str(), end.stopped_at_s, end.planned_s);
  if (out.failed() || !meta_ok || !end.complete) return 1;
  return 0;
}

// ============================================================ wtp run

int cmd_run(const AppOptions& o) {
  std::atomic<bool>& stop = g_stop;
  install_stop_signals(stop);
  static RunInputs in;
  bool ok = load_run_inputs(o, false, in);
  if (!check_run_outputs(o, in, false)) ok = false;
  if (!ok) return 2;
  const Config& cfg = in.cfg;
  std::printf("wtp %s: board sensor=%s c4g=%s can=%s\n", WTP_VERSION, to_string(cfg.board.sensor),
              to_string(cfg.board.c4g), to_string(cfg.board.can));

  // Booted before any file is touched (see cmd_sim).
  Outputs out;
  out.stop_on_failure(&stop);  // a write failure stops the run like a signal
  out.prepare(output_options(o), cfg, in.have_in ? &in.prog_in : nullptr, false, true);
  static Station st;
  BootPlan plan;
  plan.cfg = &cfg;
  plan.c4g_sim = &in.c4g;
  plan.scenario = in.have_sc ? &in.sc : nullptr;
  plan.seed = o.seed;
  plan.virtual_clock = false;
  plan.program_in = in.have_in ? &in.prog_in : nullptr;
  plan.sinks = out.sinks();
  ToolWriter tool;  // --tool-out and the identification reports
  tool.stop_on_failure(out.failure());
  tool.attach(plan.sinks);
  plan.verbose = true;
  std::string err;
  int code = 1;
  if (!st.boot(plan, &err, &code)) {
    std::cerr << "wtp: " << escape_one_line(err) << "\n";
    return code;
  }
  // Real-time set-up, reported line by line; enforced unless every port is simulated.
  RtSetup rt;
  RtParams rp;
  rp.lock_memory = cfg.rt.lock_memory;
  rp.priority = cfg.rt.priority;
  rp.cpu = cfg.rt.cpu < long(sysconf(_SC_NPROCESSORS_ONLN)) ? cfg.rt.cpu : -1;
  rp.dma_latency = cfg.rt.dma_latency;
  rp.enforce = cfg.rt.enforce && !cfg.board.all_sim();
  rp.require_rt_kernel = rp.enforce;
  const bool rt_ok = rt.apply(rp);
  rt.print(stdout);
  if (!rt_ok) {
    std::fprintf(stderr, "wtp: real-time set-up incomplete and rt.enforce is true on board %s\n", cfg.board.name.c_str());
    return 1;
  }
  {  // overrun policy, decided on the set-up just applied
    std::string why;
    const bool complete = rt.complete(&why);
    bool fault = true;
    std::printf("%s\n", overrun_policy_line(cfg, complete, why, fault).c_str());
    st.box().core.p.safety.overrun_fault = fault;
    std::printf("%s\n", stall_policy_line(cfg, complete, why, fault).c_str());
    st.box().core.link.link.set_count_stalls(!fault);
  }
  std::printf("exec: %s\n", st.real_c4g() && major_pacing_requested(cfg, nullptr)
                                ? "major-frame pacing (exec.pacing: major): minor frames 1..19 back to back"
                                : "minor-frame pacing: 100 us minor frames, a C4G packet starts the major frame");
  std::fflush(stdout);

  std::vector<OutputLock> locks;  // held until the command returns
  if (const int c = claim_outputs(o, in, locks, stop, 0)) return c;
  if (!out.open(&err)) {
    std::cerr << "wtp: " << escape_one_line(err) << "\n";
    return 2;
  }
  tool.start(o.tool_out, false, int(cfg.rt.cpu));
  // Watchdog: a hung box resets (petted twice a second from the executive's thread).
  if (!cfg.exec.watchdog.empty()) {
    pet_fd = ::open(cfg.exec.watchdog.c_str(), O_WRONLY | O_CLOEXEC);
    std::printf("watchdog: %s %s\n", cfg.exec.watchdog.c_str(), pet_fd >= 0 ? "open" : std::strerror(errno));
  }
  std::fflush(stdout);

  const double dur = st.run_realtime(stop, o.duration_s, &pet_watchdog, nullptr);
  // A signal is how a run ends (exit 0); a failed write that stopped it is not (exit 1).
  RunEnd end;
  end.write_failed = out.failed();
  end.complete = !end.write_failed;
  end.signal = end.write_failed ? 0 : last_stop_signal();
  if (pet_fd >= 0) {
    if (::write(pet_fd, "V", 1) < 0) {}  // magic close: an orderly exit does not reset the box
    ::close(pet_fd);
  }
  out.stop();
  tool.stop();
  const bool meta_ok = meta_written(o, cfg, in.have_sc ? config_hash(read_file(o.scenario)) : std::string(), dur,
                                    st.box().summary(), "real", out, end);
  if (!o.quiet) print_summary(st.box(), st.executive(), dur, dur, nullptr, end);
  return out.failed() || !meta_ok ? 1 : 0;
}

}  // namespace wtp

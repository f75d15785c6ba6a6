// Zero heap allocations on the real-time path. malloc/calloc/realloc/free,
// the aligned allocators and every operator new/delete are interposed by this
// binary (forwarding to glibc's __libc_* functions) and counted only while
// the executive's thread has armed the counter, i.e. inside
// ExecutiveCore::run_minor() (the executive and every slot of the box). The
// simulated cell (advanced on the same thread between minor frames) and the
// log/program drain threads are not the real-time path and are not counted.
//
// The box runs against the simulated cell on the virtual clock for 11 s of
// executive time, armed after the first second, through every state: ready,
// guiding, teaching (record_point, record_toggle start/stop), stopping,
// fault (pendant_lost, pendant_invalid, sensor_saturated,
// overrun, c4g_link; a stuck channel, which the configuration does not
// monitor), reset, playback of a loaded program; in a second run,
// production playback (blends, linear moves, override, step mode, the
// contact stop); and a third run through state identify (README "Tool
// identification"): one identification to the end (fit applied, outcome
// handed to the tool writer), guiding with the new tool, a second one
// released mid-move.
//
// Not for sanitizer builds (they interpose malloc themselves): the Makefile's
// test-asan leaves test_zero_alloc out. WTP_ALLOC_ABORT=1 aborts at the first
// counted allocation (run under gdb for the stack).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>

#include "../bench/box_rig.hpp"
#include "src/app/tool_writer.hpp"
#include <fstream>
#include <sstream>

// ------------------------------------------------------------ interposition

extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void __libc_free(void*);
void* __libc_memalign(size_t, size_t);
}

namespace {

thread_local bool t_armed = false;       // set by the executive's thread around run_minor
std::atomic<uint64_t> g_allocs{0};      // counted allocations (malloc, calloc, realloc, new, aligned)
std::atomic<uint64_t> g_frees{0};       // counted frees / deletes of non-null pointers
std::atomic<uint64_t> g_bytes{0};       // bytes requested by the counted allocations
std::atomic<size_t> g_first_size{0};    // size of the first counted allocation
bool g_abort = false;

inline void count_alloc(size_t n) {
  if (!t_armed) return;
  if (g_allocs.fetch_add(1, std::memory_order_relaxed) == 0) g_first_size.store(n);
  g_bytes.fetch_add(n, std::memory_order_relaxed);
  if (g_abort) std::abort();
}
inline void count_free(void* p) {
  if (t_armed && p != nullptr) {
    g_frees.fetch_add(1, std::memory_order_relaxed);
    if (g_abort) std::abort();
  }
}

void* aligned(size_t align, size_t n) {
  if (align < sizeof(void*)) align = sizeof(void*);
  return __libc_memalign(align, n);
}

}  // namespace

extern "C" {
void* malloc(size_t n) {
  count_alloc(n);
  return __libc_malloc(n);
}
void* calloc(size_t k, size_t n) {
  count_alloc(k * n);
  return __libc_calloc(k, n);
}
void* realloc(void* p, size_t n) {
  count_alloc(n);
  return __libc_realloc(p, n);
}
void free(void* p) {
  count_free(p);
  __libc_free(p);
}
void* memalign(size_t align, size_t n) {
  count_alloc(n);
  return __libc_memalign(align, n);
}
void* aligned_alloc(size_t align, size_t n) {
  count_alloc(n);
  return aligned(align, n);
}
int posix_memalign(void** out, size_t align, size_t n) {
  count_alloc(n);
  void* p = aligned(align, n);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
}

void* operator new(size_t n) {
  count_alloc(n);
  void* p = __libc_malloc(n ? n : 1);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
void* operator new(size_t n, const std::nothrow_t&) noexcept {
  count_alloc(n);
  return __libc_malloc(n ? n : 1);
}
void* operator new[](size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void* operator new(size_t n, std::align_val_t a) {
  count_alloc(n);
  void* p = aligned(size_t(a), n ? n : 1);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](size_t n, std::align_val_t a) { return operator new(n, a); }
void* operator new(size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  count_alloc(n);
  return aligned(size_t(a), n ? n : 1);
}
void* operator new[](size_t n, std::align_val_t a, const std::nothrow_t& t) noexcept { return operator new(n, a, t); }
void operator delete(void* p) noexcept {
  count_free(p);
  __libc_free(p);
}
void operator delete[](void* p) noexcept { operator delete(p); }
void operator delete(void* p, size_t) noexcept { operator delete(p); }
void operator delete[](void* p, size_t) noexcept { operator delete(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { operator delete(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { operator delete(p); }
void operator delete(void* p, std::align_val_t) noexcept { operator delete(p); }
void operator delete[](void* p, std::align_val_t) noexcept { operator delete(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { operator delete(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { operator delete(p); }

// ------------------------------------------------------------ the run

using namespace wtp;
using namespace wtp::rig;

namespace {

// Every state of the box in 11 s (t = executive time, s). Enabling device
// and buttons as the operator would use them (while guiding, `mode` goes
// through every guidance mode of config/cell.yaml, changes while moving
// included); faults as README "Scenario files".
const char* kScenario = R"(
duration: 11.0
initial_joints: [0, 0, -1.5708, 0, 1.5708, 0]
noise: {force: 0.05, torque: 0.002}
drive_on_at: 0.0
enabling:
  - {t: 0.0, position: released}
  - {t: 1.2, position: center}
  - {t: 2.9, position: released}
  - {t: 6.4, position: center}
  - {t: 9.0, position: released}
operator:
  - {t: 0.0}
  - {t: 1.3}
  - {t: 1.5, force: [8, 0, 0], torque: [0, 0, 0.5]}
  - {t: 2.0, force: [8, 0, 0], torque: [0, 0, 0.5]}
  - {t: 2.2, force: [-6, 4, 3]}
  - {t: 2.6, force: [-6, 4, 3]}
  - {t: 2.8}
pendant:
  - {t: 1.45, button: mode}
  - {t: 1.6, button: record_point}
  - {t: 1.7, button: mode}
  - {t: 1.8, button: record_toggle}
  - {t: 1.95, button: mode}
  - {t: 2.15, button: mode}
  - {t: 2.4, button: record_toggle}
  - {t: 2.55, button: mode}
  - {t: 2.7, button: record_point}
  - {t: 3.6, button: reset}
  - {t: 4.2, button: reset}
  - {t: 4.8, button: reset}
  - {t: 5.4, button: reset}
  - {t: 6.0, button: reset}
  - {t: 6.6, button: play}
  - {t: 9.6, button: reset}
  - {t: 10.4, button: reset}
faults:
  - {t: 3.1, kind: pendant_silence, duration: 0.2}
  - {t: 3.9, kind: pendant_bad_crc, duration: 0.1}
  - {t: 4.4, kind: sensor_stuck, duration: 0.2, channel: 2}
  - {t: 5.0, kind: sensor_saturate, duration: 0.1, channel: 0}
  - {t: 5.6, kind: slot_overrun, duration: 0.05, slot: admittance, extra_us: 60}
  - {t: 9.2, kind: c4g_drop, duration: 0.1}
)";

// A program of three waypoints near the initial joints (playback).
Program test_program() {
  Program p;
  p.created = "2026-01-01T00:00:00Z";
  const double q[3][6] = {{0.15, 0.05, -1.5, 0.0, 1.5, 0.1},
                          {0.1, -0.05, -1.62, 0.1, 1.6, -0.1},
                          {0.0, 0.0, -1.5708, 0.0, 1.5708, 0.0}};
  for (int k = 0; k < 3; ++k) {
    ProgramPoint pt;
    pt.t_s = 1.0 + k;
    for (int i = 0; i < 6; ++i) pt.joints[i] = q[k][i];
    p.points.push_back(pt);
  }
  return p;
}

// Runs the rig to until_s (s) with the counters at zero and armed around each minor frame of the
// box only (the simulated cell's step is not the real-time path); after_minor runs after each.
template <class F>
void run_armed(Rig& r, double until_s, F&& after_minor) {
  g_allocs = 0;
  g_frees = 0;
  g_bytes = 0;
  const int64_t end = int64_t(until_s * 1e9);
  while (r.t_ns() < end) {
    r.advance();
    t_armed = true;
    r.run_minor();
    t_armed = false;
    after_minor();
  }
}

struct Result {
  uint64_t allocs = 0, frees = 0, bytes = 0, cell_allocs = 0;
  size_t first_size = 0;
  std::array<uint32_t, kBoxStateCount> armed_state_cycles{};
  FaultMask faults_seen = 0;
  uint32_t points = 0, path_samples = 0, fault_entries = 0;
  uint64_t drained_points = 0, drained_path = 0, rows = 0;
  uint32_t modes_guided = 0;  ///< bit i: guidance mode i was active while guiding
};

Result run_all_states(bool exact_reference) {
  Result res;
  Scenario sc;
  Diagnostics d;
  EXPECT_TRUE(load_scenario_string(kScenario, "zero_alloc", sc, d));
  const Program prog = test_program();
  auto drains = std::make_unique<Drains>(DrainMode::block);
  auto r = std::make_unique<Rig>();
  RigOptions o;
  o.exact_reference = exact_reference;
  std::string err;
  EXPECT_TRUE(r->init(sc, o, drains->sinks(), &prog, nullptr, &err)) << err;
  if (!err.empty()) return res;

  g_abort = std::getenv("WTP_ALLOC_ABORT") != nullptr;
  r->run_until_s(1.0);  // start-up: boot, handshake, bias, first cycles
  const BoxSummary before = r->box().summary();
  run_armed(*r, 11.0, [&] {
    if (r->box().state() == BoxState::guiding) res.modes_guided |= 1u << (r->box().core.motion.guide.mode_index & 31);
  });
  res.allocs = g_allocs.load();
  res.frees = g_frees.load();
  res.bytes = g_bytes.load();
  res.first_size = g_first_size.load();
  g_abort = false;
  drains->stop();
  const BoxSummary& s = r->box().summary();
  for (int i = 0; i < kBoxStateCount; ++i)
    res.armed_state_cycles[size_t(i)] = s.state_cycles[size_t(i)] - before.state_cycles[size_t(i)];
  res.faults_seen = s.faults_seen & ~before.faults_seen;
  res.points = s.points_taught - before.points_taught;
  res.path_samples = s.path_samples - before.path_samples;
  res.fault_entries = s.fault_entries - before.fault_entries;
  res.drained_points = drains->points();
  res.drained_path = drains->path_events();
  res.rows = drains->rows();
  return res;
}

void check(const Result& r) {
  EXPECT_EQ(r.allocs, 0u) << r.bytes << " bytes; first allocation of " << r.first_size << " bytes";
  EXPECT_EQ(r.frees, 0u);
  // The run really went through every state while armed (2 ms cycles).
  EXPECT_GT(r.armed_state_cycles[size_t(BoxState::ready)], 50u);
  EXPECT_GT(r.armed_state_cycles[size_t(BoxState::guiding)], 250u);
  EXPECT_EQ(r.modes_guided, 0x1fu) << "every guidance mode of config/cell.yaml while guiding";
  EXPECT_GT(r.armed_state_cycles[size_t(BoxState::stopping)], 5u);
  EXPECT_GT(r.armed_state_cycles[size_t(BoxState::fault)], 50u);
  EXPECT_GT(r.armed_state_cycles[size_t(BoxState::playback)], 100u);
  // Several fault kinds entered.
  std::string seen;
  for (int i = 1; i < kFaultCount; ++i)
    if (r.faults_seen & (FaultMask(1) << i)) seen += std::string(" ") + to_string(Fault(i));
  std::printf("faults entered while armed:%s; state cycles ready %u guiding %u stopping %u fault %u playback %u\n",
              seen.c_str(), r.armed_state_cycles[size_t(BoxState::ready)],
              r.armed_state_cycles[size_t(BoxState::guiding)], r.armed_state_cycles[size_t(BoxState::stopping)],
              r.armed_state_cycles[size_t(BoxState::fault)], r.armed_state_cycles[size_t(BoxState::playback)]);
  for (Fault f : {Fault::pendant_lost, Fault::sensor_saturated, Fault::overrun, Fault::c4g_link})
    EXPECT_TRUE(r.faults_seen & fault_bit(f)) << to_string(f) << " never active";
  EXPECT_GE(r.fault_entries, 5u);
  // Teaching: two points and a recorded path reached the program drain.
  EXPECT_EQ(r.points, 2u);
  EXPECT_GT(r.path_samples, 10u);
  EXPECT_EQ(r.drained_points, 2u);
  EXPECT_GT(r.drained_path, 10u);
  EXPECT_GE(r.rows, 5000u);  // one log row per cycle from t = 0
}

// State identify, armed after the first second: from guiding (stopping
// first), to the end with the fit applied, then guiding, then a second
// identification released mid-move (abandoned, nothing applied).
const char* kIdentifyScenario = R"(
duration: 34.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]
noise: {force: 0.3, torque: 0.01}
true_tool: {mass: 2.7, com: [0.030, -0.020, 0.080]}
enabling:
  - {t: 0.0, position: released}
  - {t: 1.2, position: center}
  - {t: 26.0, position: released}
  - {t: 26.3, position: center}
  - {t: 30.9, position: released}
operator:
  - {t: 0.0}
  - {t: 26.5}
  - {t: 26.7, force: [5, 0, 0]}
  - {t: 27.2, force: [5, 0, 0]}
  - {t: 27.4}
pendant:
  - {t: 1.5, button: identify}
  - {t: 28.0, button: identify}
)";

TEST(ZeroAlloc, IdentifyState) {
  Scenario sc;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(kIdentifyScenario, "zero_alloc_identify", sc, d)) << d.str();
  auto drains = std::make_unique<Drains>(DrainMode::block);
  ToolWriter tool;
  std::vector<std::string> lines;
  tool.start("", true, -1, [&lines](const std::string& l) { lines.push_back(l); });
  BoxSinks sinks = drains->sinks();
  tool.attach(sinks);
  auto r = std::make_unique<Rig>();
  std::string err;
  ASSERT_TRUE(r->init(sc, RigOptions{}, sinks, nullptr, nullptr, &err)) << err;
  g_abort = std::getenv("WTP_ALLOC_ABORT") != nullptr;
  r->run_until_s(1.0);
  const BoxSummary before = r->box().summary();
  run_armed(*r, 34.0, [] {});
  const uint64_t allocs = g_allocs.load(), frees = g_frees.load();
  g_abort = false;
  drains->stop();
  tool.stop();
  EXPECT_EQ(allocs, 0u) << g_bytes.load() << " bytes; first allocation of " << g_first_size.load() << " bytes";
  EXPECT_EQ(frees, 0u);
  const BoxSummary& s = r->box().summary();
  const uint32_t ident = s.state_cycles[size_t(BoxState::identify)] - before.state_cycles[size_t(BoxState::identify)];
  const uint32_t guiding = s.state_cycles[size_t(BoxState::guiding)] - before.state_cycles[size_t(BoxState::guiding)];
  std::printf("state cycles identify %u guiding %u; outcomes:\n", ident, guiding);
  for (const std::string& l : lines) std::printf("  %s\n", l.c_str());
  EXPECT_GT(ident, 11000u);  // 22 s and more
  EXPECT_GT(guiding, 800u);
  EXPECT_EQ(s.faults_seen & ~before.faults_seen, 0u);
  // Both ends of the state: a fit applied, a run abandoned.
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NE(lines[0].find("accepted"), std::string::npos);
  EXPECT_NE(lines[1].find("aborted"), std::string::npos);
  EXPECT_NEAR(r->box().core.sense.wrench.tool.mass_kg, 2.7, 0.047);
}

TEST(ZeroAlloc, InterposerCountsOnlyArmedThread) {
  // The counter works: an allocation on the armed thread counts, one elsewhere does not.
  g_allocs = 0;
  t_armed = true;
  void* p = std::malloc(24);
  int* q = new int(3);
  t_armed = false;
  delete q;
  std::free(p);
  EXPECT_EQ(g_allocs.load(), 2u);
  g_allocs = 0;
  std::string s(100, 'x');  // not armed
  EXPECT_EQ(g_allocs.load(), 0u);
  EXPECT_EQ(s.size(), 100u);
}

// Production playback (README, "Production playback"), armed from 1 s: linear
// and joint moves with 30 mm blends, a dwell and a speed cap, the speed
// override down and up while playing, step_back and step_fwd, play again, and
// a push at P that the contact stop ends; reset.
const char* kProductionScenario = R"(
duration: 10.0
initial_joints: [0, 0, -1.5708, 0, 1.5708, 0]
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.05, position: center}
  - {t: 8.6, position: released}
operator:
  - {t: 0.0}
  - {t: 8.0}
  - {t: 8.002, force: [0, 60, 0]}
  - {t: 8.2, force: [0, 60, 0]}
  - {t: 8.21}
pendant:
  - {t: 1.1, button: play}
  - {t: 1.4, button: speed_down}
  - {t: 1.5, button: speed_down}
  - {t: 1.9, button: speed_up}
  - {t: 2.0, button: speed_up}
  - {t: 5.4, button: step_back}
  - {t: 6.4, button: step_fwd}
  - {t: 7.4, button: play}
  - {t: 9.2, button: reset}
)";

Program production_program() {
  Program p = test_program();
  const double q[6] = {-0.1, 0.05, -1.65, -0.1, 1.5, 0.1};
  ProgramPoint pt = p.points.back();
  pt.t_s = 4.0;
  for (int i = 0; i < 6; ++i) pt.joints[i] = q[i];
  p.points.push_back(pt);
  p.points[0].move = MoveKind::linear;
  p.points[0].blend_m = 0.03;
  p.points[1].move = MoveKind::linear;
  p.points[1].blend_m = 0.03;
  p.points[2].dwell_s = 0.2;
  p.points[3].move = MoveKind::linear;
  p.points[3].speed_mps = 0.1;
  return p;
}

TEST(ZeroAlloc, ProductionPlaybackOverrideStepAndContactStop) {
  Scenario sc;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(kProductionScenario, "zero_alloc_production", sc, d)) << d.str();
  const Program prog = production_program();
  auto drains = std::make_unique<Drains>(DrainMode::block);
  auto r = std::make_unique<Rig>();
  std::string err;
  ASSERT_TRUE(r->init(sc, RigOptions{}, drains->sinks(), &prog, nullptr, &err)) << err;
  r->run_until_s(1.0);
  const BoxSummary before = r->box().summary();
  run_armed(*r, 10.0, [] {});
  const uint64_t allocs = g_allocs.load(), frees = g_frees.load();
  drains->stop();
  const BoxSummary& s = r->box().summary();
  EXPECT_EQ(allocs, 0u) << g_bytes.load() << " bytes; first allocation of " << g_first_size.load() << " bytes";
  EXPECT_EQ(frees, 0u);
  const uint32_t playback = s.state_cycles[size_t(BoxState::playback)] - before.state_cycles[size_t(BoxState::playback)];
  const uint32_t fault = s.state_cycles[size_t(BoxState::fault)] - before.state_cycles[size_t(BoxState::fault)];
  EXPECT_GT(playback, 1000u);
  EXPECT_GT(fault, 100u);
  EXPECT_TRUE(s.faults_seen & fault_bit(Fault::contact));
  EXPECT_EQ(s.faults_seen & ~fault_bit(Fault::contact), 0u) << "no other fault";
  EXPECT_EQ(r->box().state(), BoxState::ready) << "reset after the contact stop";
  std::printf("production playback armed: %u cycles in playback, %u in fault\n", playback, fault);
}

TEST(ZeroAlloc, EveryStateAsDeployed) { check(run_all_states(false)); }

TEST(ZeroAlloc, EveryStateWithSimExactModel) { check(run_all_states(true)); }

}  // namespace

std::string testsupport_read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Force-controlled playback (config/playback.md "Force points"), armed from 1 s:
// the finishing pass of experiment (j) onto its table, pressing, the pass, the
// release; then, on a table 30 mm lower, the search that ends in contact_lost.
TEST(ZeroAlloc, ForcePlaybackPassReleaseAndContactLost) {
  Program prog;
  Diagnostics d;
  ASSERT_TRUE(load_program("config/scenarios/j_program.yaml", prog, d)) << d.str();
  prog.points[1].dwell_s = 12.0;  // long enough on the lower table to search to the end
  for (double table_z : {0.795, 0.765}) {
    SCOPED_TRACE(table_z);
    std::string text = testsupport_read("config/scenarios/j_finishing.yaml");
    const size_t at = text.find("point: [0.7971, 0, 0.795]");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 25, "point: [0.7971, 0, " + std::to_string(table_z) + "]");
    text.replace(text.find("duration: 12.0"), 14, "duration: 18.0");
    text.replace(text.find("{t: 11.5, position: released}"), 29, "{t: 17.5, position: released}");
    Scenario sc;
    ASSERT_TRUE(load_scenario_string(text, "zero_alloc_force", sc, d)) << d.str();
    auto drains = std::make_unique<Drains>(DrainMode::block);
    auto r = std::make_unique<Rig>();
    std::string err;
    ASSERT_TRUE(r->init(sc, RigOptions{}, drains->sinks(), &prog, nullptr, &err)) << err;
    r->run_until_s(1.0);
    run_armed(*r, 18.0, [] {});
    const uint64_t allocs = g_allocs.load(), frees = g_frees.load();
    drains->stop();
    EXPECT_EQ(allocs, 0u) << g_bytes.load() << " bytes; first allocation of " << g_first_size.load() << " bytes";
    EXPECT_EQ(frees, 0u);
    const BoxSummary& s = r->box().summary();
    if (table_z > 0.79) EXPECT_EQ(s.faults_seen, 0u);
    else EXPECT_EQ(s.faults_seen, fault_bit(Fault::contact_lost));
  }
}

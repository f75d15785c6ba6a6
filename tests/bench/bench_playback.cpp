// Benchmarks of production playback in the box (README, "Production
// playback"): the admittance slot (the trajectory generator's step(), its
// planning included, then the measure and governor of the references) and
// the safety slot (the contact stop) timed per call while the box is in state
// playback, on the simulated cell and the virtual clock, with
// config/f_production.yaml (30 mm blends, linear moves). The program: eight
// points 0.18-0.29 m apart around the scenarios' start pose, played again and
// again (`play` every 16 s), with speed_down / speed_up while playing. And the
// admittance slot in force playback: the finishing pass of experiment (j) on
// its table (config/playback.md "Force points"), played again every 12 s.
//
// Counters as tests/bench/bench_box.cpp: min_ns, median_ns, p99_ns, p999_ns,
// max_ns, mean_ns of the slot function (ports excluded) and playback_fraction
// (share of the timed calls made in state playback: only those are timed).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

#include "box_rig.hpp"

using namespace wtp;
using namespace wtp::rig;

namespace {

constexpr int kCalls = 20000;  // timed calls per entry (40 s of playback)

// The program: the TCP of the start pose moved by these offsets (m), rotated by these rpy (rad).
Program bench_program(const Config& cfg, const Joints& q0) {
  const double off[8][6] = {{0, 0, 0, 0, 0, 0},           {0.15, 0.1, 0, 0, 0, 0.2},
                            {0.15, -0.15, 0.05, 0.1, 0, 0}, {-0.05, -0.25, -0.05, 0, 0.15, 0},
                            {-0.2, -0.1, 0.1, 0, 0, -0.2},  {-0.15, 0.15, 0, -0.1, 0, 0},
                            {0.05, 0.25, -0.1, 0, 0, 0.1},  {0.1, 0.05, 0.1, 0, -0.1, 0}};
  const kin::KinParams kp;
  const Pose tool = flange_T_tcp(cfg);
  const Pose X0 = kin::fk(kp, q0, tool);
  Program p;
  p.created = "2026-12-12T10:00:00Z";
  Joints seed = q0;
  for (int i = 0; i < 8; ++i) {
    Pose X = X0;
    X.p += Vec3(off[i][0], off[i][1], off[i][2]);
    X.R = rpy_to_R(Vec3(off[i][3], off[i][4], off[i][5])) * X0.R;
    Joints q = seed;
    kin::ik_nearest(kp, kin::flange_from_frame(X, tool), seed, Joints::Ones(), q);
    seed = q;
    ProgramPoint pt;
    pt.t_s = double(i);
    pt.joints = q;
    const Pose T = kin::fk(kp, q, tool);
    pt.tcp = T.p;
    pt.quat = Quat(T.R).normalized();
    p.points.push_back(pt);
  }
  return p;
}

Scenario playback_scenario(const Joints& q0, double duration_s) {
  Scenario s;
  s.duration = duration_s;
  s.initial_joints = q0;
  s.noise.force = 0.05;
  s.noise.torque = 0.002;
  s.enabling.push_back({0.0, Enable::released});
  s.enabling.push_back({0.05, Enable::center});
  for (double t = 0.5; t < duration_s - 1.0; t += 16.0) {
    s.pendant.push_back({t, Button::play});
    s.pendant.push_back({t + 3.0, Button::speed_down});
    s.pendant.push_back({t + 6.0, Button::speed_up});
  }
  s.source = "bench_playback";
  return s;
}

struct Probe {
  PortMeter* meter = nullptr;
  double overhead_ns = 0;
  bool fresh = false;
  double last_ns = 0;
  bool last_playback = false;
};
Probe g_probe;

template <size_t I>
void timed_slot(Box& b, const exec::SlotTick& t) {
  PortMeter& m = *g_probe.meter;
  const int64_t p0 = m.ns;
  g_probe.last_playback = b.state() == BoxState::playback;
  m.on = true;
  const int64_t a = mono_ns();
  kBoxSlots[I].fn(b, t);
  const int64_t z = mono_ns();
  m.on = false;
  g_probe.last_ns = std::max(0.0, double(z - a) - g_probe.overhead_ns - double(m.ns - p0));
  g_probe.fresh = true;
}

// Force playback: the finishing pass of experiment (j) (config/scenarios/j_finishing.yaml,
// its program, config/cell.yaml) played again every 12 s, the device held throughout.
bool force_setup(Scenario& sc, Program& prog, std::string* err) {
  Diagnostics d;
  if (!load_scenario("config/scenarios/j_finishing.yaml", sc, d) ||
      !load_program("config/scenarios/j_program.yaml", prog, d)) {
    *err = "config/scenarios/j_finishing.yaml or j_program.yaml does not load";
    return false;
  }
  sc.duration = 1.0 + 2.0 * kCalls * 0.002 * 1.4;
  sc.enabling.resize(2);
  sc.pendant.clear();
  for (double t = 0.5; t < sc.duration - 1.0; t += 12.0) sc.pendant.push_back({t, Button::play});
  return true;
}

template <size_t I, bool kForce>
void BM_playback_slot(benchmark::State& st) {
  SlotTable table = box_table();
  table[I].fn = &timed_slot<I>;
  auto drains = std::make_unique<Drains>();
  auto r = std::make_unique<Rig>();
  RigOptions o;
  o.config_path = kForce ? "config/cell.yaml" : "config/f_production.yaml";
  Config cfg;
  Diagnostics d;
  if (!load_config(o.config_path, cfg, d)) {
    st.SkipWithError("the configuration does not load");
    return;
  }
  const Joints q0 = kin::make_joints(0, 0.0622, -2.0853, 0, 0.9941, 0);
  Program prog = bench_program(cfg, q0);
  Scenario sc = playback_scenario(q0, 1.0 + 2.0 * kCalls * 0.002);
  std::string err;
  if (kForce && !force_setup(sc, prog, &err)) {
    st.SkipWithError(err.c_str());
    return;
  }
  if (!r->init(sc, o, drains->sinks(), &prog, &table, &err)) {
    st.SkipWithError(err.c_str());
    return;
  }
  g_probe = Probe{};
  g_probe.meter = &r->meter();
  g_probe.overhead_ns = clock_pair_overhead_ns();
  r->run_until_s(0.4);
  std::vector<double> ns;
  ns.reserve(size_t(kCalls));
  uint64_t calls = 0;
  for (auto _ : st) {
    // The next call made in state playback (the others run untimed).
    do {
      g_probe.fresh = false;
      while (!g_probe.fresh) r->step();
      ++calls;
    } while (!g_probe.last_playback);
    st.SetIterationTime(g_probe.last_ns * 1e-9);
    ns.push_back(g_probe.last_ns);
  }
  drains->stop();
  const Stats s = stats_of(ns);
  st.counters["min_ns"] = s.min;
  st.counters["median_ns"] = s.median;
  st.counters["p99_ns"] = s.p99;
  st.counters["p999_ns"] = s.p999;
  st.counters["max_ns"] = s.max;
  st.counters["mean_ns"] = s.mean;
  st.counters["playback_fraction"] = calls ? double(ns.size()) / double(calls) : 0.0;
  st.counters["budget_ns"] = 1000.0 * kBoxSlots[I].spec.budget_us;
  st.SetLabel(kBoxSlots[I].spec.name);
}

}  // namespace

int main(int argc, char** argv) {
  const int adm = box_slot_index("admittance"), saf = box_slot_index("safety");
  if (adm != 6 || saf != 7) {
    std::fprintf(stderr, "bench_playback: the slot table changed (admittance %d, safety %d)\n", adm, saf);
    return 1;
  }
  benchmark::RegisterBenchmark("BM_playback_slot/admittance", &BM_playback_slot<6, false>)
      ->UseManualTime()
      ->Iterations(kCalls)
      ->Unit(benchmark::kNanosecond);
  benchmark::RegisterBenchmark("BM_force_playback_slot/admittance", &BM_playback_slot<6, true>)
      ->UseManualTime()
      ->Iterations(kCalls)
      ->Unit(benchmark::kNanosecond);
  benchmark::RegisterBenchmark("BM_playback_slot/safety", &BM_playback_slot<7, false>)
      ->UseManualTime()
      ->Iterations(kCalls)
      ->Unit(benchmark::kNanosecond);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

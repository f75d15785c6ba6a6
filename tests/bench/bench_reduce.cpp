// Benchmark of the significant points of a continuous recording
// (include/wtp/program/reduce.hpp; config/program.md, "Significant points"):
// reduce_path() on 20000 samples, the file's most, as the program writer runs
// it when a recording ends: a figure-eight walked twice around the scenarios'
// start pose (about 2 m of TCP path at 0.05 m/s, recorded at 500 Hz), the
// limits and tool of config/cell.yaml's defaults, program.path_tolerance 2 mm.
// Counters: points (the result), worst_mm (largest sample distance from the
// played path), rounds (check rounds), played_s (the checked playback).
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <vector>

#include "wtp/box/core.hpp"
#include "wtp/config/config.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/program/reduce.hpp"

using namespace wtp;

namespace {

constexpr int kSamples = 20000;

std::vector<ProgramPoint> figure_eight(const Pose& tool) {
  const kin::KinParams kp;
  const Joints q0 = kin::make_joints(0, 0.0622, -2.0853, 0, 0.9941, 0);
  const Pose X0 = kin::fk(kp, q0, tool);
  std::vector<ProgramPoint> path;
  Joints seed = q0;
  for (int i = 0; i < kSamples; ++i) {
    const double a = 4.0 * kPi * double(i) / double(kSamples - 1);  // two loops
    Pose X = X0;
    X.p += Vec3(0.15 * std::sin(a), 0.12 * std::sin(0.5 * a) * std::cos(0.5 * a) * 2.0, 0.03 * std::sin(1.5 * a));
    X.R = rpy_to_R(Vec3(0.0, 0.0, 0.2 * std::sin(0.5 * a))) * X0.R;
    Joints q = seed;
    kin::ik_nearest(kp, kin::flange_from_frame(X, tool), seed, Joints::Ones(), q);
    seed = q;
    ProgramPoint p;
    p.t_s = double(i) / 500.0;
    p.joints = q;
    const Pose T = kin::fk(kp, q, tool);
    p.tcp = T.p;
    p.quat = Quat(T.R).normalized();
    path.push_back(p);
  }
  return path;
}

void BM_reduce_20000_samples(benchmark::State& state) {
  const Config cfg;
  auto cell = std::make_unique<CellParams>();
  cell_params(cfg, *cell);
  const TrajParams tp = playback_traj_params(cfg, *cell);
  const std::vector<ProgramPoint> path = figure_eight(tp.flange_T_tcp);
  ReduceParams rp;
  rp.tolerance_m = cfg.program.path_tolerance;
  rp.max_speed_mps = cfg.program.playback_speed * cfg.safety.max_tcp_speed;
  ReduceResult r;
  for (auto _ : state) {
    const bool ok = reduce_path(path, rp, tp, r);
    benchmark::DoNotOptimize(ok);
    if (!ok) state.SkipWithError(r.error.c_str());
  }
  state.counters["points"] = double(r.points.size());
  state.counters["worst_mm"] = 1e3 * r.worst_m;
  state.counters["rounds"] = r.rounds;
  state.counters["played_s"] = r.played_s;
}
BENCHMARK(BM_reduce_20000_samples)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();

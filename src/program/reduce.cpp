// The significant points of a continuous recording (reduce.hpp).
#include "wtp/program/reduce.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <utility>

#include "wtp/kin/kin.hpp"

namespace wtp {

double segment_distance(const Vec3& x, const Vec3& a, const Vec3& b) {
  const Vec3 d = b - a;
  const double l2 = d.squaredNorm();
  const double u = l2 > 0.0 ? std::clamp((x - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  return (x - (a + u * d)).norm();
}

namespace {

// How far sample x is from the chord a-b, as a share of the bounds (> 1: keep it).
double chord_excess(const ProgramPoint& x, const ProgramPoint& a, const ProgramPoint& b, double frac, double eps_m,
                    double angle_rad) {
  const Vec3 d = b.tcp - a.tcp;
  const double l2 = d.squaredNorm();
  const double u = l2 > 1e-18 ? std::clamp((x.tcp - a.tcp).dot(d) / l2, 0.0, 1.0) : frac;
  const double dist = (x.tcp - (a.tcp + u * d)).norm();
  const Quat q = a.quat.normalized().slerp(u, b.quat.normalized());
  const double ang = q.angularDistance(x.quat.normalized());
  return std::max(dist / eps_m, ang / angle_rad);
}

// One kept sample and the playback fields of the motion towards it.
struct KeptSample {
  int sample = 0;
  MoveType move = MoveType::linear;
  double blend_m = 0.0;
  bool blend_set = false;  // computed once; the refinement only shrinks it
};

// The farthest sample from the chord of (a, b), -1 when none lies between.
int farthest_between(const std::vector<ProgramPoint>& path, int a, int b) {
  int best = -1;
  double worst = -1.0;
  for (int i = a + 1; i < b; ++i) {
    const double e = chord_excess(path[size_t(i)], path[size_t(a)], path[size_t(b)], double(i - a) / double(b - a),
                                  1.0, 1.0);
    if (e > worst) {
      worst = e;
      best = i;
    }
  }
  return best;
}

// Recorded TCP speed of the motion a -> b: its length over the time spent
// moving (intervals faster than 5 mm/s), capped into [kMinPointSpeed_mps, cap].
double recorded_speed(const std::vector<ProgramPoint>& path, int a, int b, double cap_mps) {
  double len = 0.0, moving_s = 0.0;
  for (int i = a; i < b; ++i) {
    const double dl = (path[size_t(i + 1)].tcp - path[size_t(i)].tcp).norm();
    const double dt = path[size_t(i + 1)].t_s - path[size_t(i)].t_s;
    if (dt > 0.0 && dl > 0.005 * dt) {
      len += dl;
      moving_s += dt;
    }
  }
  const double v = moving_s > 0.0 ? len / moving_s : kMinPointSpeed_mps;
  return std::clamp(v, kMinPointSpeed_mps, std::max(kMinPointSpeed_mps, cap_mps));
}

// The first blend radius of the corner at node k (see the header): r sin(phi/2) <= room.
double corner_blend(const std::vector<ProgramPoint>& path, const std::vector<KeptSample>& n, size_t k, double room_m) {
  if (k == 0 || k + 1 >= n.size()) return 0.0;
  const Vec3 a = path[size_t(n[k].sample)].tcp - path[size_t(n[k - 1].sample)].tcp;
  const Vec3 b = path[size_t(n[k + 1].sample)].tcp - path[size_t(n[k].sample)].tcp;
  const double la = a.norm(), lb = b.norm();
  if (la < 1e-6 || lb < 1e-6) return 0.0;
  const double c = std::clamp(a.dot(b) / (la * lb), -1.0, 1.0);
  const double half = 0.5 * std::acos(c);
  double r = room_m / std::max(std::sin(half), 1e-3);
  r = std::min(r, kMaxBlendShare * std::min(la, lb));
  return r >= kMinLegBlend_m ? r : 0.0;
}

std::vector<MotionPoint> motion_of(const std::vector<ProgramPoint>& path, const std::vector<KeptSample>& n, double cap) {
  std::vector<MotionPoint> m(n.size());
  for (size_t k = 0; k < n.size(); ++k) {
    m[k].joints = path[size_t(n[k].sample)].joints;
    m[k].move = k == 0 ? MoveType::joint : n[k].move;
    m[k].blend_m = (k == 0 || k + 1 == n.size()) ? 0.0 : n[k].blend_m;
    m[k].speed_mps = k == 0 ? 0.0 : recorded_speed(path, n[k - 1].sample, n[k].sample, cap);
  }
  return m;
}

// The played TCP path: positions and the program index each was played towards.
struct Played {
  std::vector<Vec3> p;
  std::vector<int> target;
  TrajError error = TrajError::none;
  int error_point = -1;
  double duration_s = 0.0;
};

bool play(Trajectory& traj, const TrajParams& tp, const std::vector<MotionPoint>& m, Played& out) {
  out = Played{};
  TrajError e = TrajError::none;
  int bad = -1;
  if (!traj.load(m.data(), int(m.size()), &e, &bad) || !traj.begin(m[0].joints, 0, int(m.size()) - 1, &e)) {
    out.error = e == TrajError::none ? TrajError::bad_index : e;
    out.error_point = bad;
    return false;
  }
  Vec3 last = Vec3::Constant(1e9);
  int last_target = -2;
  for (long i = 0; i < 50000000L; ++i) {
    const TrajSample s = traj.step(kReduceCheckPeriod_s);
    if (s.refused || s.fault || s.error != TrajError::none) {
      out.error = s.error == TrajError::none ? TrajError::output_check : s.error;
      out.error_point = s.error_point;
      traj.cancel();
      return false;
    }
    if (!s.planning) out.duration_s += kReduceCheckPeriod_s;
    const Vec3 x = kin::fk(tp.kin, s.q, tp.flange_T_tcp).p;
    if ((x - last).norm() >= kReducePlayedSpacing_m || s.target != last_target || s.done) {
      out.p.push_back(x);
      out.target.push_back(std::max(s.target, 0));
      last = x;
      last_target = s.target;
    }
    if (s.done) return true;
  }
  out.error = TrajError::output_check;
  return false;
}

// Distance of every sample from the played path, judged against the played
// positions of the motions towards nodes k - 1 .. k + 1 for a sample of motion k.
std::vector<double> deviations(const std::vector<ProgramPoint>& path, const std::vector<KeptSample>& n, const Played& pl) {
  std::vector<double> dev(path.size(), 0.0);
  const int legs = int(n.size());
  std::vector<int> first(size_t(legs + 1), int(pl.p.size())), last(size_t(legs + 1), -1);
  for (int i = 0; i < int(pl.p.size()); ++i) {
    const int t = std::clamp(pl.target[size_t(i)], 0, legs - 1);
    first[size_t(t)] = std::min(first[size_t(t)], i);
    last[size_t(t)] = std::max(last[size_t(t)], i);
  }
  for (int k = 0; k < legs; ++k) {
    int lo = int(pl.p.size()), hi = -1;
    for (int t = std::max(0, k - 1); t <= std::min(legs - 1, k + 1); ++t) {
      lo = std::min(lo, first[size_t(t)]);
      hi = std::max(hi, last[size_t(t)]);
    }
    const int a = k == 0 ? 0 : n[size_t(k - 1)].sample + 1, b = n[size_t(k)].sample;
    for (int j = a; j <= b; ++j) {
      double d = 1e9;
      for (int i = lo; i <= hi; ++i) d = std::min(d, (path[size_t(j)].tcp - pl.p[size_t(i)]).squaredNorm());
      dev[size_t(j)] = std::sqrt(d);
    }
  }
  return dev;
}

// Refines node k's motion (k >= 1), which the generator refused or whose
// sample `worst` strayed; false when nothing is left to refine.
bool refine(const std::vector<ProgramPoint>& path, std::vector<KeptSample>& n, size_t k, int worst, double tol,
            std::vector<std::pair<size_t, KeptSample>>& inserts) {
  const int a = n[k - 1].sample, b = n[k].sample;
  if (worst >= 0) {
    // Next to a blended corner: a smaller blend.
    for (size_t c : {k - 1, k}) {
      if (n[c].blend_m <= 0.0) continue;
      if ((path[size_t(worst)].tcp - path[size_t(n[c].sample)].tcp).norm() <= n[c].blend_m + tol) {
        n[c].blend_m = 0.5 * n[c].blend_m >= kMinLegBlend_m ? 0.5 * n[c].blend_m : 0.0;
        return true;
      }
    }
  }
  int split = (worst > a && worst < b) ? worst : farthest_between(path, a, b);
  if (split > a && split < b) {
    KeptSample s;
    s.sample = split;
    inserts.emplace_back(k, s);
    return true;
  }
  if (n[k].move == MoveType::linear) {
    n[k].move = MoveType::joint;  // two neighbouring samples: a joint move between them
    return true;
  }
  return false;
}

void apply_inserts(std::vector<KeptSample>& n, std::vector<std::pair<size_t, KeptSample>>& ins) {
  std::sort(ins.begin(), ins.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
  for (auto& [k, s] : ins) n.insert(n.begin() + long(k), s);
  ins.clear();
}

void set_blends(const std::vector<ProgramPoint>& path, std::vector<KeptSample>& n, double room_m) {
  for (size_t k = 0; k < n.size(); ++k) {
    if (n[k].blend_set) continue;
    n[k].blend_m = corner_blend(path, n, k, room_m);
    n[k].blend_set = true;
  }
  // A corner next to a new point: never larger than before the split.
  for (size_t k = 1; k + 1 < n.size(); ++k) n[k].blend_m = std::min(n[k].blend_m, corner_blend(path, n, k, room_m));
}

ProgramPoint point_of(const ProgramPoint& s, const MotionPoint& m, bool first, double not_before_s) {
  ProgramPoint p = s;
  p.t_s = std::max(p.t_s, not_before_s);
  p.move.reset();
  p.speed_mps.reset();
  p.blend_m.reset();
  p.dwell_s.reset();
  p.mark = Mark{};
  if (first) {  // the motion towards the first point is the program's; the recording starts exactly there
    p.blend_m = 0.0;
    return p;
  }
  p.move = m.move == MoveType::linear ? MoveKind::linear : MoveKind::joint;
  p.speed_mps = m.speed_mps;
  p.blend_m = m.blend_m;
  return p;
}

}  // namespace

std::vector<int> rdp_indices(const std::vector<ProgramPoint>& path, double eps_m, double angle_rad) {
  std::vector<int> out;
  const int n = int(path.size());
  if (n == 0 || !(eps_m > 0.0) || !(angle_rad > 0.0)) return out;
  std::vector<char> keep(size_t(n), 0);
  keep[0] = keep[size_t(n - 1)] = 1;
  std::vector<std::pair<int, int>> stack{{0, n - 1}};
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    if (b - a < 2) continue;
    int best = -1;
    double worst = 1.0;
    for (int i = a + 1; i < b; ++i) {
      const double e = chord_excess(path[size_t(i)], path[size_t(a)], path[size_t(b)], double(i - a) / double(b - a),
                                    eps_m, angle_rad);
      if (e > worst) {
        worst = e;
        best = i;
      }
    }
    if (best < 0) continue;
    keep[size_t(best)] = 1;
    stack.emplace_back(a, best);
    stack.emplace_back(best, b);
  }
  for (int i = 0; i < n; ++i)
    if (keep[size_t(i)]) out.push_back(i);
  return out;
}

bool reduce_path(const std::vector<ProgramPoint>& path, const ReduceParams& p, const TrajParams& tp,
                 ReduceResult& out) {
  out = ReduceResult{};
  auto fail = [&out](const std::string& why) {
    out.points.clear();
    out.error = why;
    return false;
  };
  if (path.size() < 2) return fail("the recording has fewer than 2 samples");
  if (!(p.tolerance_m > 0.0) || !std::isfinite(p.tolerance_m)) return fail("the tolerance is not > 0");
  auto traj = std::make_unique<Trajectory>();
  TrajParams cp = tp;
  cp.plan_units_per_step = 1 << 16;  // the same plan, made before the first step (not real time here)
  TrajError te = TrajError::none;
  if (!traj->configure(cp, &te)) return fail(std::string("the playback limits: ") + traj_error_text(te));
  const double eps = kReduceChordShare * p.tolerance_m;
  std::vector<KeptSample> nodes;
  for (int i : rdp_indices(path, eps, kReduceAngleTolerance_rad)) nodes.push_back(KeptSample{i});
  out.rdp_points = int(nodes.size());
  std::vector<std::pair<size_t, KeptSample>> inserts;
  for (int round = 1; round <= kReduceMaxRounds; ++round) {
    out.rounds = round;
    if (int(nodes.size()) > p.max_points)
      return fail("the recording needs more than " + std::to_string(p.max_points) + " points (room left in the program)");
    set_blends(path, nodes, p.tolerance_m - eps);
    const std::vector<MotionPoint> m = motion_of(path, nodes, p.max_speed_mps);
    Played pl;
    if (!play(*traj, cp, m, pl)) {
      const size_t k = size_t(std::clamp(pl.error_point, 1, int(nodes.size()) - 1));
      if (!refine(path, nodes, k, -1, p.tolerance_m, inserts))
        return fail("points[" + std::to_string(k) + "] cannot be played: " + traj_error_text(pl.error));
      apply_inserts(nodes, inserts);
      continue;
    }
    const std::vector<double> dev = deviations(path, nodes, pl);
    out.worst_m = 0.0;
    bool refined = false;
    for (size_t k = 0; k < nodes.size(); ++k) {
      const int a = k == 0 ? 0 : nodes[k - 1].sample + 1, b = nodes[k].sample;
      int worst = -1;
      for (int j = a; j <= b; ++j) {
        if (dev[size_t(j)] > out.worst_m) {
          out.worst_m = dev[size_t(j)];
          out.worst_sample = j;
        }
        if (dev[size_t(j)] > p.tolerance_m && (worst < 0 || dev[size_t(j)] > dev[size_t(worst)])) worst = j;
      }
      if (worst >= 0 && k >= 1) refined |= refine(path, nodes, k, worst, p.tolerance_m, inserts);
      else if (worst >= 0) return fail("the playback does not start on the recording's first sample");
    }
    if (!refined) {
      if (out.worst_m > p.tolerance_m) return fail("no refinement brings the playback within the tolerance");
      out.played_s = pl.duration_s;
      for (size_t k = 0; k < nodes.size(); ++k) out.points.push_back(point_of(path[size_t(nodes[k].sample)], m[k], k == 0, p.not_before_s));
      return true;
    }
    apply_inserts(nodes, inserts);
  }
  return fail("the playback is not within the tolerance after " + std::to_string(kReduceMaxRounds) + " refinements");
}

}  // namespace wtp

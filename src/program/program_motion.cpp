#include "wtp/program/motion.hpp"

#include <algorithm>
#include <cstdio>

#include "wtp/yaml/yaml.hpp"

namespace wtp {

MoveType move_type_of(MoveKind k) { return k == MoveKind::linear ? MoveType::linear : MoveType::joint; }

MotionPoint motion_point_of(const ProgramPoint& p, const MotionDefaults& d) {
  MotionPoint m;
  m.joints = p.joints;
  m.move = p.move ? move_type_of(*p.move) : d.move;
  m.speed_mps = p.speed_mps ? *p.speed_mps : 0.0;
  m.blend_m = p.blend_m ? *p.blend_m : -1.0;
  m.dwell_s = p.dwell_s ? *p.dwell_s : 0.0;
  m.force_n = p.force_n ? *p.force_n : 0.0;
  return m;
}

MotionPoint taught_motion_point(const Joints& q, const MotionDefaults& d) {
  MotionPoint m;
  m.joints = q;
  m.move = d.move;
  return m;
}

std::vector<MotionPoint> motion_points_of(const Program& prog, const MotionDefaults& d) {
  std::vector<MotionPoint> out;
  out.reserve(prog.points.size());
  for (const ProgramPoint& p : prog.points) out.push_back(motion_point_of(p, d));
  return out;
}

PlanWalls plan_walls_of(const control::WallSet& walls, const control::WatchedPoints& watched, double max_depth_m) {
  PlanWalls w;
  w.count = std::min(walls.count, kMaxPlanWalls);
  for (int i = 0; i < w.count; ++i) {
    w.point_m[size_t(i)] = walls.wall[size_t(i)].point_m;
    w.normal[size_t(i)] = walls.wall[size_t(i)].normal.normalized();
  }
  w.watched = 2 + std::min(watched.monitored_count, kMaxWatched - 2);
  w.flange_m[0] = Vec3::Zero();
  w.flange_m[1] = watched.flange_T_tcp.p;
  for (int i = 2; i < w.watched; ++i) w.flange_m[size_t(i)] = watched.monitored_flange_m[size_t(i - 2)];
  w.max_depth_m = max_depth_m;
  return w;
}

std::string watched_point_name(int i) {
  if (i == 0) return "flange";
  if (i == 1) return "TCP";
  return "tool.monitored_points[" + std::to_string(i - 2) + "]";
}

namespace {

std::string mm(double m) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f mm", m * 1e3);
  return b;
}

std::string wall_name(const std::vector<std::string>& names, int i) {
  if (i >= 0 && size_t(i) < names.size()) return escape_one_line(names[size_t(i)]);
  return "walls[" + std::to_string(i) + "]";
}

}  // namespace

MotionRefusalText wall_refusal_text(const WallHit& h, const std::vector<std::string>& wall_names) {
  MotionRefusalText t;
  const std::string who = watched_point_name(h.watched);
  const std::string wall = wall_name(wall_names, h.wall);
  char share[64];
  std::snprintf(share, sizeof share, " a watched point may go (%.2g x safety.max_penetration)", kPlanDepthShare);
  const std::string limit = ", deeper than the " + mm(h.allowed_m) + share;
  const bool sampled = h.depth_m > h.allowed_m;  // a sample itself is too deep (else only the bound)
  if (sampled && h.s >= 1.0) {
    t.what = "the point puts the " + who + " behind wall " + wall + limit;
    t.got = mm(h.depth_m);
    return t;
  }
  if (sampled && h.s <= 0.0 && h.from == -1) {
    t.what = "the robot stands with the " + who + " behind wall " + wall + limit;
    t.got = mm(h.depth_m);
    return t;
  }
  const std::string move = h.move == uint8_t(MoveType::linear) ? "linear" : "joint";
  const std::string from = h.from >= 0 ? "from points[" + std::to_string(h.from) + "]" : "from where the robot stands";
  t.what = "the " + move + " move " + from + " takes the " + who + " behind wall " + wall + limit;
  char at[64];
  if (sampled) {
    std::snprintf(at, sizeof at, " at %.0f %% of the move", 100.0 * h.s);
    t.got = mm(h.depth_m) + at;
  } else {
    // Refused on the bound between samples: the samples themselves stayed within.
    t.got = "up to " + mm(h.bound_m) + " between the samples of the check";
  }
  return t;
}

std::string plan_refusal_line(const PlanRefusal& r, const std::vector<std::string>& wall_names) {
  const char* what = r.button == int8_t(Button::step_fwd)    ? "step_fwd"
                     : r.button == int8_t(Button::step_back) ? "step_back"
                                                             : "play";
  std::string line = std::string(what) + " refused, nothing moved: ";
  if (r.point >= 0) line += "points[" + std::to_string(r.point) + "]: ";
  if (TrajError(r.error) == TrajError::wall) {
    const MotionRefusalText t = wall_refusal_text(r.wall, wall_names);
    return line + t.what + " (got " + t.got + ")";
  }
  return line + traj_error_text(TrajError(r.error));
}

}  // namespace wtp

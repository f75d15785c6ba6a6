// The significant points of a continuous recording (wtp/program/reduce.hpp):
// the Ramer-Douglas-Peucker bound checked by brute force, and the reduced
// program played by a trajectory generator of the test's own against every
// recorded sample.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "wtp/kin/kin.hpp"
#include "wtp/program/motion.hpp"
#include "wtp/program/reduce.hpp"
#include "wtp/program/trajectory.hpp"

using namespace wtp;

namespace {

Pose tool_025() {
  Pose t;
  t.p << 0.0, 0.0, 0.25;  // config/cell.yaml: grasp 0.10 + tcp 0.15 on the sensor at the flange
  return t;
}

Joints home() { return kin::make_joints(0, 0, -kPi / 2, 0, kPi / 2, 0); }

// A recording as the box takes it: samples every 1 / rate_hz s of joints
// putting the TCP at home's TCP + offset(u), u in [0, 1] at constant speed, and
// the TCP pose of those joints.
template <class F>
std::vector<ProgramPoint> record(F offset, double length_m, double speed_mps, double rate_hz, double roll_rad = 0.0) {
  kin::KinParams kp;
  const Pose X0 = kin::fk(kp, home(), tool_025());
  const double T = length_m / speed_mps;
  const int n = int(std::ceil(T * rate_hz)) + 1;
  std::vector<ProgramPoint> path;
  Joints seed = home();
  for (int i = 0; i < n; ++i) {
    const double u = std::min(1.0, double(i) / (rate_hz * T));
    Pose X = X0;
    X.p += offset(u);
    X.R = rpy_to_R(Vec3(roll_rad * std::sin(kPi * u), 0, 0)) * X0.R;  // out and back
    Joints q;
    EXPECT_EQ(kin::ik_nearest(kp, kin::flange_from_frame(X, tool_025()), seed, Joints::Ones(), q), kin::IkResult::ok);
    seed = q;
    ProgramPoint p;
    p.t_s = 10.0 + double(i) / rate_hz;
    p.joints = q;
    const Pose Y = kin::fk(kp, q, tool_025());
    p.tcp = Y.p;
    p.quat = Quat(Y.R).normalized();
    path.push_back(p);
  }
  return path;
}

// About 0.4 m of a walked curve: a half circle of radius 0.127 m in the horizontal plane.
Vec3 half_circle(double u) {
  const double r = 0.127, a = kPi * u;
  return Vec3(r * (1.0 - std::cos(a)), r * std::sin(a), 0.02 * std::sin(2 * a));
}

double path_length(const std::vector<ProgramPoint>& p) {
  double l = 0;
  for (size_t i = 1; i < p.size(); ++i) l += (p[i].tcp - p[i - 1].tcp).norm();
  return l;
}

TrajParams box_params() {
  TrajParams p;  // program.playback_speed 0.5, safety.max_tcp_speed 0.25 (config/cell.yaml)
  p.fraction = 0.5;
  p.max_point_speed_mps = 0.25;
  p.flange_T_tcp = tool_025();
  return p;
}

// The test's own distance of x from a polyline (segments).
double polyline_distance(const Vec3& x, const std::vector<Vec3>& line) {
  double d = 1e9;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const Vec3 a = line[i], ab = line[i + 1] - a;
    const double l2 = ab.squaredNorm();
    const double u = l2 > 0 ? std::clamp((x - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
    d = std::min(d, (x - a - u * ab).norm());
  }
  if (line.size() == 1) d = (x - line[0]).norm();
  return d;
}

// Plays the points (as a program file would give them to the box) on a generator of the
// test's own, every 2 ms; the TCP path of the joint references.
std::vector<Vec3> play_points(const std::vector<ProgramPoint>& pts) {
  Program prog;
  prog.points = pts;
  const std::vector<MotionPoint> m = motion_points_of(prog, MotionDefaults{});
  Trajectory tr;
  EXPECT_TRUE(tr.configure(box_params()));
  EXPECT_TRUE(tr.load(m.data(), int(m.size())));
  EXPECT_TRUE(tr.begin(m[0].joints, 0, int(m.size()) - 1));
  std::vector<Vec3> out;
  for (int k = 0; k < 200000; ++k) {
    const TrajSample s = tr.step(0.002);
    EXPECT_FALSE(s.fault || s.refused);
    if (s.fault || s.refused) break;
    out.push_back(kin::fk(kin::KinParams{}, s.q, tool_025()).p);
    if (s.done) break;
  }
  return out;
}

}  // namespace

TEST(Rdp, StraightLineKeepsItsEnds) {
  const auto path = record([](double u) { return Vec3(0.3 * u, 0, 0); }, 0.3, 0.1, 50);
  const std::vector<int> k = rdp_indices(path, 0.001, kReduceAngleTolerance_rad);
  ASSERT_EQ(k.size(), 2u);
  EXPECT_EQ(k.front(), 0);
  EXPECT_EQ(k.back(), int(path.size()) - 1);
}

TEST(Rdp, CornerOfAnLIsKept) {
  // 0.2 m along x, then 0.2 m along y: the corner sample (u = 0.5) is the one kept between the ends.
  const auto path = record(
      [](double u) { return u <= 0.5 ? Vec3(0.4 * u, 0, 0) : Vec3(0.2, 0.4 * (u - 0.5), 0); }, 0.4, 0.1, 50);
  const std::vector<int> k = rdp_indices(path, 0.001, kReduceAngleTolerance_rad);
  ASSERT_EQ(k.size(), 3u);
  const double corner = (path[size_t(k[1])].tcp - path[0].tcp - Vec3(0.2, 0, 0)).norm();
  EXPECT_LT(corner, 0.003);  // within one sample (2 mm at 50 Hz, 0.1 m/s) of the corner
}

TEST(Rdp, EverySampleWithinEpsOfThePolyline) {
  const auto path = record([](double u) { return Vec3(0.2 * std::sin(3 * u), 0.1 * u, 0.05 * std::cos(5 * u)); }, 0.5,
                           0.1, 100);
  const double eps = 0.0007;
  const std::vector<int> k = rdp_indices(path, eps, 10.0);  // position only
  std::vector<Vec3> line;
  for (int i : k) line.push_back(path[size_t(i)].tcp);
  for (size_t j = 0; j < path.size(); ++j) EXPECT_LE(polyline_distance(path[j].tcp, line), eps + 1e-12) << j;
  EXPECT_LT(k.size(), path.size() / 4);
}

TEST(Rdp, OrientationAloneKeepsSamples) {
  // The TCP stands still, rolls out by 0.3 rad and back: the position bound alone keeps the
  // ends; with the angle bound the turning sample is kept and the polyline of slerps stays within it.
  const auto path = record([](double) { return Vec3::Zero(); }, 0.3, 0.1, 50, 0.3);
  EXPECT_EQ(rdp_indices(path, 0.001, 10.0).size(), 2u);
  const std::vector<int> k = rdp_indices(path, 0.001, 0.02);
  EXPECT_GE(k.size(), 5u);
  for (size_t i = 0; i + 1 < k.size(); ++i)
    for (int j = k[i]; j <= k[i + 1]; ++j) {
      const double u = double(j - k[i]) / double(k[i + 1] - k[i]);
      const Quat q = path[size_t(k[i])].quat.slerp(u, path[size_t(k[i + 1])].quat);
      EXPECT_LE(q.angularDistance(path[size_t(j)].quat), 0.02 + 1e-9);
    }
}

TEST(Reduce, HalfCircleBecomesFewPointsWithinTolerance) {
  const auto path = record(half_circle, kPi * 0.127, 0.1, 50);
  const double len = path_length(path);
  ASSERT_GT(len, 0.38);
  ReduceParams rp;
  rp.tolerance_m = 0.002;
  rp.max_speed_mps = 0.125;
  ReduceResult r;
  ASSERT_TRUE(reduce_path(path, rp, box_params(), r)) << r.error;
  // At most one point per 20 mm of the recording.
  EXPECT_LE(double(r.points.size()), len / 0.020) << r.points.size();
  EXPECT_GE(r.points.size(), 3u);
  // The points are recorded samples, in order, starting and ending on the recording's ends.
  EXPECT_EQ(r.points.front().joints, path.front().joints);
  EXPECT_EQ(r.points.back().joints, path.back().joints);
  for (size_t k = 1; k < r.points.size(); ++k) {
    ASSERT_TRUE(r.points[k].move && *r.points[k].move == MoveKind::linear);
    ASSERT_TRUE(r.points[k].speed_mps && r.points[k].blend_m);
    EXPECT_NEAR(*r.points[k].speed_mps, 0.1, 0.01);  // the recorded 0.1 m/s
    EXPECT_GT(r.points[k].t_s, r.points[k - 1].t_s);
  }
  EXPECT_EQ(*r.points.back().blend_m, 0.0);
  int blended = 0;
  for (const ProgramPoint& p : r.points) blended += (p.blend_m && *p.blend_m > 0.0);
  EXPECT_GT(blended, 0);
  // The test's own playback passes within the tolerance of every sample.
  const std::vector<Vec3> played = play_points(r.points);
  ASSERT_GT(played.size(), 100u);
  double worst = 0;
  for (const ProgramPoint& s : path) worst = std::max(worst, polyline_distance(s.tcp, played));
  EXPECT_LE(worst, rp.tolerance_m);
  EXPECT_LE(worst, r.worst_m + 1e-9);  // the reduction's figure is an upper bound
  EXPECT_GT(r.played_s, 0.8 * len / 0.1);
  std::printf("half circle %.3f m, %zu samples -> %zu points (%d after RDP, %d rounds), worst %.3f mm (test's own "
              "playback %.3f mm), %.2f s\n", len, path.size(), r.points.size(), r.rdp_points, r.rounds,
              1e3 * r.worst_m, 1e3 * worst, r.played_s);
}

TEST(Reduce, SpeedIsCapped) {
  const auto path = record(half_circle, kPi * 0.127, 0.2, 50);
  ReduceParams rp;
  rp.max_speed_mps = 0.125;
  ReduceResult r;
  ASSERT_TRUE(reduce_path(path, rp, box_params(), r)) << r.error;
  for (size_t k = 1; k < r.points.size(); ++k) EXPECT_LE(*r.points[k].speed_mps, 0.125);
}

TEST(Reduce, TighterToleranceMorePoints) {
  const auto path = record(half_circle, kPi * 0.127, 0.1, 50);
  ReduceParams loose, tight;
  loose.tolerance_m = 0.004;
  tight.tolerance_m = 0.0005;
  ReduceResult a, b;
  ASSERT_TRUE(reduce_path(path, loose, box_params(), a)) << a.error;
  ASSERT_TRUE(reduce_path(path, tight, box_params(), b)) << b.error;
  EXPECT_LT(a.points.size(), b.points.size());
  const std::vector<Vec3> played = play_points(b.points);
  for (const ProgramPoint& s : path) EXPECT_LE(polyline_distance(s.tcp, played), 0.0005);
}

TEST(Reduce, RefusesWhatItCannotDo) {
  const auto path = record(half_circle, kPi * 0.127, 0.1, 50);
  ReduceResult r;
  ReduceParams rp;
  EXPECT_FALSE(reduce_path(std::vector<ProgramPoint>(path.begin(), path.begin() + 1), rp, box_params(), r));
  EXPECT_NE(r.error, "");
  rp.tolerance_m = 0.0;
  EXPECT_FALSE(reduce_path(path, rp, box_params(), r));
  EXPECT_TRUE(r.points.empty());
  rp.tolerance_m = 0.002;
  rp.max_points = 3;  // the half circle needs more
  EXPECT_FALSE(reduce_path(path, rp, box_params(), r));
  EXPECT_NE(r.error.find("more than 3 points"), std::string::npos) << r.error;
}

TEST(Reduce, PointsNeverEarlierThanTheProgramsLast) {
  // A point taught while the recording was on has a later time than the recording's first
  // samples: the points appended after it keep the file's times non-decreasing.
  const auto path = record(half_circle, kPi * 0.127, 0.1, 50);
  ReduceParams rp;
  rp.not_before_s = path[50].t_s;
  ReduceResult r;
  ASSERT_TRUE(reduce_path(path, rp, box_params(), r)) << r.error;
  for (size_t k = 0; k < r.points.size(); ++k) {
    EXPECT_GE(r.points[k].t_s, rp.not_before_s);
    if (k > 0) {
      EXPECT_GE(r.points[k].t_s, r.points[k - 1].t_s);
    }
  }
  EXPECT_EQ(r.points.back().t_s, path.back().t_s);
}

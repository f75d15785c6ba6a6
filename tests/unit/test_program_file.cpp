// Program file (config/program.md): exact round trip, loader errors, joint limits,
// forward-kinematics check of tcp/quat, optional point fields, element caps while parsing.
// The file side (atomic writer, reading files) is tested in test_files.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>

#include "wtp/program/program_file.hpp"

using namespace wtp;

namespace {

ProgramPoint pt(double t, double j0, double x) {
  ProgramPoint p;
  p.t_s = t;
  p.joints << j0, 0.1, -1.5707963267948966, 1.0 / 3.0, 1.5707963267948966, -2.0 / 7.0;
  p.tcp << x, -0.1, 1.0750000000000002;
  p.quat = Quat(Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()));
  return p;
}

Program sample() {
  Program p;
  p.created = "2026-12-12T10:00:00Z";
  p.points = {pt(2.0, 0.0, 0.7971), pt(5.123456789012345, -0.0, 0.1 + 0.2)};
  p.path = {pt(3.0, 1e-300, 0.8), pt(3.02, 2.9670597283903604, 0.80000000000000004), pt(3.04, -1e-17, 0.8)};
  return p;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void expect_same(const std::vector<ProgramPoint>& a, const std::vector<ProgramPoint>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(same_bits(a[i].t_s, b[i].t_s)) << i;
    for (int k = 0; k < 6; ++k) EXPECT_TRUE(same_bits(a[i].joints[k], b[i].joints[k])) << i << " " << k;
    for (int k = 0; k < 3; ++k) EXPECT_TRUE(same_bits(a[i].tcp[k], b[i].tcp[k])) << i << " " << k;
    EXPECT_TRUE(same_bits(a[i].quat.w(), b[i].quat.w()));
    EXPECT_TRUE(same_bits(a[i].quat.x(), b[i].quat.x()));
    EXPECT_TRUE(same_bits(a[i].quat.y(), b[i].quat.y()));
    EXPECT_TRUE(same_bits(a[i].quat.z(), b[i].quat.z()));
  }
}

::testing::AssertionResult fails_at(const std::string& text, const std::string& path, int line, int col) {
  Program p;
  p.created = "sentinel";
  Diagnostics d;
  if (load_program_string(text, "p.yaml", p, d)) return ::testing::AssertionFailure() << "loaded";
  if (p.created != "sentinel" || !p.points.empty()) return ::testing::AssertionFailure() << "partial state";
  const Diagnostic* x = d.find(path);
  if (!x) return ::testing::AssertionFailure() << "no error at " << path << ":\n" << d.str();
  if (x->mark.line != line || (col && x->mark.col != col))
    return ::testing::AssertionFailure() << "wanted " << line << ":" << col << ", got " << x->str();
  return ::testing::AssertionSuccess();
}

const std::string kHead = "robot: comau_smart_six\ncreated: 2026-12-12T10:00:00Z\npoints:\n";
const std::string kQ = "quat: [1, 0, 0, 0]";

}  // namespace

TEST(ProgramFile, ContractExampleLoads) {
  const std::string t = kHead +
                        "  - {t: 2.0, joints: [0, 0, -1.5708, 0, 1.5708, 0], tcp: [0.7971, 0, 1.075], quat: [0, 1, 0, 0]}\n"
                        "path:\n"
                        "  - {t: 3.0, joints: [0, 0, -1.5708, 0, 1.5708, 0], tcp: [0.7971, 0, 1.075], quat: [0, 1, 0, 0]}\n";
  Program p;
  Diagnostics d;
  ASSERT_TRUE(load_program_string(t, "p.yaml", p, d)) << d.str();
  EXPECT_EQ(p.robot, "comau_smart_six");
  EXPECT_EQ(p.created, "2026-12-12T10:00:00Z");
  ASSERT_EQ(p.points.size(), 1u);
  EXPECT_EQ(p.points[0].t_s, 2.0);
  EXPECT_EQ(p.points[0].joints[2], -1.5708);
  EXPECT_EQ(p.points[0].tcp, Vec3(0.7971, 0, 1.075));
  EXPECT_EQ(p.points[0].quat.w(), 0.0);
  EXPECT_EQ(p.points[0].quat.x(), 1.0);  // file order is [w, x, y, z]
  ASSERT_EQ(p.path.size(), 1u);
}

TEST(ProgramFile, PathIsOptionalAndPointsMayBeEmpty) {
  Program p;
  Diagnostics d;
  ASSERT_TRUE(load_program_string("robot: comau_smart_six\npoints: []\n", "p.yaml", p, d)) << d.str();
  EXPECT_TRUE(p.points.empty());
  EXPECT_TRUE(p.path.empty());
  EXPECT_EQ(p.created, "");
}

TEST(ProgramFile, SerializeRoundTripIsExact) {
  Program a = sample();
  std::string text = serialize_program(a);
  Program b;
  Diagnostics d;
  ASSERT_TRUE(load_program_string(text, "rt.yaml", b, d)) << d.str() << text;
  EXPECT_EQ(b.robot, a.robot);
  EXPECT_EQ(b.created, a.created);
  expect_same(a.points, b.points);
  expect_same(a.path, b.path);
  // serializing again gives the same bytes
  EXPECT_EQ(serialize_program(b), text);
  // %.17g: 0.1 + 0.2 is written with all its digits
  EXPECT_NE(text.find("0.30000000000000004"), std::string::npos) << text;
  EXPECT_NE(text.find("created: 2026-12-12T10:00:00Z\n"), std::string::npos);
}

TEST(ProgramFile, SerializeQuotesAwkwardStrings) {
  Program a;
  a.created = "a: \"b\" # c\\";
  Program b;
  Diagnostics d;
  ASSERT_TRUE(load_program_string(serialize_program(a), "q.yaml", b, d)) << d.str();
  EXPECT_EQ(b.created, a.created);
  a.created = "";
  ASSERT_TRUE(load_program_string(serialize_program(a), "q.yaml", b, d)) << d.str();
  EXPECT_EQ(b.created, "");
  a.created = "null";
  ASSERT_TRUE(load_program_string(serialize_program(a), "q.yaml", b, d)) << d.str();
  EXPECT_EQ(b.created, "null");
}

TEST(ProgramFile, EmptyProgramSerializes) {
  Program a;
  Program b;
  Diagnostics d;
  std::string t = serialize_program(a);
  ASSERT_TRUE(load_program_string(t, "e.yaml", b, d)) << d.str() << t;
  EXPECT_TRUE(b.points.empty());
  EXPECT_NE(t.find("points: []"), std::string::npos);
}

// ------------------------------------------------------------ loader errors

TEST(ProgramFileErrors, FiveJoints) {
  EXPECT_TRUE(fails_at(kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n", "points[0].joints",
                       4, 20));
}

TEST(ProgramFileErrors, NonUnitQuaternion) {
  EXPECT_TRUE(fails_at(kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], quat: [1, 0, 0, 0.01]}\n",
                       "points[0].quat", 4, 62));
  // within 1e-6 of unit is accepted
  Program p;
  Diagnostics d;
  EXPECT_TRUE(load_program_string(
      kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], quat: [1.0000005, 0, 0, 0]}\n", "p.yaml", p, d))
      << d.str();
}

TEST(ProgramFileErrors, NotFinite) {
  EXPECT_TRUE(fails_at(kHead + "  - {t: 1, joints: [0, .nan, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n",
                       "points[0].joints[1]", 4, 24));
  EXPECT_TRUE(fails_at(kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [.inf, 0, 0], " + kQ + "}\n",
                       "points[0].tcp[0]", 4, 46));
  // what serialize writes for a non-finite value is refused on load
  Program a = sample();
  a.points[1].tcp[2] = std::numeric_limits<double>::quiet_NaN();
  Program b;
  Diagnostics d;
  EXPECT_FALSE(load_program_string(serialize_program(a), "nan.yaml", b, d));
  ASSERT_NE(d.find("points[1].tcp[2]"), nullptr) << d.str();
}

TEST(ProgramFileErrors, WrongRobot) { EXPECT_TRUE(fails_at("robot: kuka\npoints: []\n", "robot", 1, 8)); }

TEST(ProgramFileErrors, MissingPointsAndUnknownKey) {
  EXPECT_TRUE(fails_at("robot: comau_smart_six\n", "points", 1, 1));
  EXPECT_TRUE(fails_at("robot: comau_smart_six\npoints: []\nspeed: 1\n", "speed", 3, 1));
  EXPECT_TRUE(fails_at(kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + ", v: 2}\n",
                       "points[0].v", 4, 76));
}

TEST(ProgramFileErrors, MissingQuat) {
  EXPECT_TRUE(fails_at(kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0]}\n", "points[0].quat", 4, 5));
}

TEST(ProgramFileErrors, TimeGoesBack) {
  const std::string j = ", joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n";
  EXPECT_TRUE(fails_at(kHead + "  - {t: 2" + j + "  - {t: 1" + j, "points[1].t", 5, 9));
  Program p;
  Diagnostics d;
  EXPECT_TRUE(load_program_string(kHead + "  - {t: 2" + j + "  - {t: 2" + j, "p.yaml", p, d)) << d.str();
}

TEST(ProgramFileErrors, PathNotASequence) {
  EXPECT_TRUE(fails_at("robot: comau_smart_six\npoints: []\npath: 3\n", "path", 3, 7));
}

// ------------------------------------------------------------ joint limits (board/robot.md)

TEST(ProgramFileErrors, JointOutsideItsLimitAtItsPosition) {
  // J3 is -170..0 deg: +0.1 rad is outside; reported at that joint's own column.
  EXPECT_TRUE(fails_at(kHead + "  - {t: 1, joints: [0, 0, 0.1, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n",
                       "points[0].joints[2]", 4, 27));
  // J1 +-170 deg = +-2.96706 rad: in a path sample
  EXPECT_TRUE(fails_at("robot: comau_smart_six\npoints: []\npath:\n  - {t: 0, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " +
                           kQ + "}\n  - {t: 1, joints: [-2.97, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n",
                       "path[1].joints[0]", 5, 21));
  Program p;
  Diagnostics d;
  EXPECT_FALSE(load_program_string(kHead + "  - {t: 1, joints: [0, 2.8, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n",
                                   "p.yaml", p, d));
  EXPECT_EQ(d.str(),
            "p.yaml:4:24: points[0].joints[1]: outside the joint limits of J2, -85..155 deg (-1.4835..2.7053 rad); "
            "it is 160.43 deg (got 2.8)\n");
  // the limits themselves are inside: J2 = 155 deg, J6 = -2700 deg
  d.clear();
  EXPECT_TRUE(load_program_string(kHead + "  - {t: 1, joints: [0, 2.705260340591211, 0, 0, 0, -47.12388980384690], "
                                          "tcp: [0, 0, 0], " + kQ + "}\n",
                                  "p.yaml", p, d))
      << d.str();
}

// ------------------------------------------------------------ tcp against the forward kinematics

namespace {
// board/robot.md: q = (0, 0, -pi/2, 0, pi/2, 0) puts the flange at (0.7971, 0, 1.0750), its z
// axis pointing down; the DH table multiplied out by hand gives the flange rotation diag(-1, 1, -1)
// = Ry(pi), quaternion [0, 0, 1, 0]. A tool 0.15 m along the flange z axis then has its TCP at
// (0.7971, 0, 0.925), same orientation.
const std::string kJ = "joints: [0, 0, -1.5707963267948966, 0, 1.5707963267948966, 0]";
Pose tool_015() {
  Pose T;
  T.p = Vec3(0, 0, 0.15);
  return T;
}
std::string one_point(const std::string& tcp, const std::string& quat = "[0, 0, 1, 0]") {
  return kHead + "  - {t: 1, " + kJ + ", tcp: " + tcp + ", quat: " + quat + "}\n";
}
}  // namespace

TEST(ProgramFileTcp, AgreesWithTheForwardKinematicsOfItsJoints) {
  const Pose T = tool_015();
  Program p;
  Diagnostics d;
  EXPECT_TRUE(load_program_string(one_point("[0.7971, 0, 0.925]"), "p.yaml", p, d, &T)) << d.str();
  EXPECT_TRUE(load_program_string(one_point("[0.7971, 0.0004, 0.9253]"), "p.yaml", p, d, &T)) << d.str();  // 0.5 mm
  // without the tool the tcp is not checked
  EXPECT_TRUE(load_program_string(one_point("[0, 0, 0]"), "p.yaml", p, d)) << d.str();
}

TEST(ProgramFileTcp, MoreThanOneMillimetreIsAnErrorAtTheTcp) {
  const Pose T = tool_015();
  Program p;
  p.created = "sentinel";
  Diagnostics d;
  EXPECT_FALSE(load_program_string(one_point("[0.7971, 0, 0.9265]"), "p.yaml", p, d, &T));  // 1.5 mm
  EXPECT_EQ(p.created, "sentinel");
  ASSERT_EQ(d.size(), 1u) << d.str();
  const Diagnostic& e = d.items()[0];
  EXPECT_EQ(e.path, "points[0].tcp");
  EXPECT_EQ(e.mark.line, 4);
  EXPECT_EQ(e.mark.col, 80);
  EXPECT_NE(e.what.find("by 1.500 mm (more than 1 mm"), std::string::npos) << e.str();
  // the flange position (no tool) is 150 mm away from the TCP
  d.clear();
  const Pose none;
  EXPECT_FALSE(load_program_string(one_point("[0.7971, 0, 0.925]"), "p.yaml", p, d, &none));
  ASSERT_NE(d.find("points[0].tcp"), nullptr);
  EXPECT_NE(d.find("points[0].tcp")->what.find("by 150.000 mm"), std::string::npos) << d.str();
}

TEST(ProgramFileTcp, OrientationMustAgreeToo) {
  const Pose T = tool_015();
  Program p;
  Diagnostics d;
  // [1, 0, 0, 0]: the identity, pi away from Ry(pi)
  EXPECT_FALSE(load_program_string(one_point("[0.7971, 0, 0.925]", "[1, 0, 0, 0]"), "p.yaml", p, d, &T));
  ASSERT_EQ(d.size(), 1u) << d.str();
  EXPECT_EQ(d.items()[0].path, "points[0].quat");
  EXPECT_NE(d.items()[0].what.find("by 180.000 deg"), std::string::npos) << d.str();
  // -q is the same rotation
  d.clear();
  EXPECT_TRUE(load_program_string(one_point("[0.7971, 0, 0.925]", "[0, 0, -1, 0]"), "p.yaml", p, d, &T)) << d.str();
}

// ------------------------------------------------------------ config/program.md optional fields

TEST(ProgramFile, OptionalPointFieldsRoundTripAndAbsentMeansUnset) {
  const std::string t = kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ +
                        ", move: linear, speed: 0.1, blend: 0.02, dwell: 1.5}\n"
                        "  - {t: 2, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + ", move: joint}\n"
                        "  - {t: 3, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n";
  Program p;
  Diagnostics d;
  ASSERT_TRUE(load_program_string(t, "p.yaml", p, d)) << d.str();
  ASSERT_EQ(p.points.size(), 3u);
  EXPECT_EQ(p.points[0].move, MoveKind::linear);
  EXPECT_EQ(p.points[0].speed_mps, 0.1);
  EXPECT_EQ(p.points[0].blend_m, 0.02);
  EXPECT_EQ(p.points[0].dwell_s, 1.5);
  EXPECT_EQ(p.points[1].move, MoveKind::joint);
  EXPECT_FALSE(p.points[1].speed_mps.has_value());
  EXPECT_FALSE(p.points[2].move.has_value());
  EXPECT_FALSE(p.points[2].blend_m.has_value());
  EXPECT_FALSE(p.points[2].dwell_s.has_value());
  const std::string s = serialize_program(p);
  EXPECT_NE(s.find(", quat: [1, 0, 0, 0], move: linear, speed: 0.10000000000000001, blend: 0.02, dwell: 1.5}\n"),
            std::string::npos)
      << s;
  EXPECT_NE(s.find(", quat: [1, 0, 0, 0], move: joint}\n"), std::string::npos) << s;
  EXPECT_NE(s.find("t: 3, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], quat: [1, 0, 0, 0]}\n"), std::string::npos) << s;
  Program b;
  ASSERT_TRUE(load_program_string(s, "p.yaml", b, d)) << d.str();
  EXPECT_EQ(serialize_program(b), s);
  EXPECT_TRUE(same_bits(*b.points[0].speed_mps, 0.1));
}

TEST(ProgramFileErrors, OptionalFieldRanges) {
  const std::string a = kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ;
  EXPECT_TRUE(fails_at(a + ", speed: 0.3}\n", "points[0].speed", 4, 0));
  EXPECT_TRUE(fails_at(a + ", speed: 0}\n", "points[0].speed", 4, 0));
  EXPECT_TRUE(fails_at(a + ", blend: -0.01}\n", "points[0].blend", 4, 0));
  EXPECT_TRUE(fails_at(a + ", dwell: -1}\n", "points[0].dwell", 4, 0));
  EXPECT_TRUE(fails_at(a + ", move: circular}\n", "points[0].move", 4, 0));
  Program p;
  Diagnostics d;
  EXPECT_TRUE(load_program_string(a + ", speed: 0.25, blend: 0, dwell: 0}\n", "p.yaml", p, d)) << d.str();
}

TEST(ProgramFileErrors, DegenerateFieldsAreRefusedAtTheField) {
  // config/program.md: speed at least 1 mm/s, blend 0 or at least 1 mm, dwell 0 or at least 10 ms.
  const std::string a = kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ;
  for (const char* f : {", speed: 1e-300}", ", speed: 0.0009}", ", blend: 1e-300}", ", blend: 0.0009}",
                        ", dwell: 1e-300}", ", dwell: 0.009}"}) {
    const std::string key = std::string(f).substr(2, 5);
    EXPECT_TRUE(fails_at(a + f + "\n", "points[0]." + key, 4, 0)) << f;
  }
  Program p;
  Diagnostics d;
  // One line each, at the value (its column in the point's line, 1-based).
  const std::string col = std::to_string((a.size() - a.rfind('\n')) + std::string(", speed: ").size());
  ASSERT_FALSE(load_program_string(a + ", speed: 1e-300}\n", "p.yaml", p, d));
  EXPECT_EQ(d.str(), "p.yaml:4:" + col + ": points[0].speed: must be in [0.001, 0.25] (got 1e-300)\n");
  d.clear();
  ASSERT_FALSE(load_program_string(a + ", dwell: 1e-6}\n", "p.yaml", p, d));
  EXPECT_EQ(d.str(), "p.yaml:4:" + col + ": points[0].dwell: must be 0 or at least 0.01 s (got 1e-6)\n");
  d.clear();
  EXPECT_TRUE(load_program_string(a + ", speed: 0.001, blend: 0.001, dwell: 0.01}\n", "p.yaml", p, d)) << d.str();
  // The loader keeps where each point starts, and the file's name, for the planner's messages.
  EXPECT_EQ(p.source, "p.yaml");
  EXPECT_EQ(p.points[0].mark.line, 4);
  EXPECT_EQ(p.points[0].mark.col, 5);
}

// ------------------------------------------------------------ element caps while parsing

TEST(ProgramFileErrors, MoreThan256PointsRefusedAtThe257th) {
  std::string t = kHead;
  for (int i = 0; i < 300; ++i) t += "  - {t: " + std::to_string(i) + ", joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n";
  Program p;
  Diagnostics d;
  EXPECT_FALSE(load_program_string(t, "p.yaml", p, d));
  ASSERT_EQ(d.size(), 1u) << d.str();
  EXPECT_EQ(d.str(), "p.yaml:260:5: points[256]: more than 256 points (the playback holds 256) (got item 257)\n");
  // 256 are accepted
  std::string ok = kHead;
  for (int i = 0; i < 256; ++i) ok += "  - {t: " + std::to_string(i) + ", joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n";
  d.clear();
  ASSERT_TRUE(load_program_string(ok, "p.yaml", p, d)) << d.str();
  EXPECT_EQ(p.points.size(), 256u);
}

TEST(ProgramFileErrors, PathLongerThanTheCapRefusedWhileParsing) {
  std::string t = "robot: comau_smart_six\npoints: []\npath:\n";
  for (std::size_t i = 0; i <= kMaxPathSamples; ++i) t += "  - {t: 0, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n";
  Program p;
  Diagnostics d;
  EXPECT_FALSE(load_program_string(t, "p.yaml", p, d));
  ASSERT_EQ(d.size(), 1u) << d.str();
  EXPECT_EQ(d.items()[0].path, "path[20000]");
  EXPECT_EQ(d.items()[0].mark.line, 4 + 20000);
  EXPECT_EQ(d.items()[0].what, "more than 20000 path samples");
}

// ------------------------------------------------------------ force points (config/program.md `force`)

TEST(ProgramFile, ForceFieldRoundTripsAndIsWrittenOnlyWhenSet) {
  const std::string t = kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ +
                        ", move: linear, force: 15, dwell: 0.5}\n"
                        "  - {t: 2, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ + "}\n";
  Program p;
  Diagnostics d;
  ASSERT_TRUE(load_program_string(t, "p.yaml", p, d)) << d.str();
  ASSERT_EQ(p.points.size(), 2u);
  EXPECT_EQ(p.points[0].force_n, 15.0);
  EXPECT_FALSE(p.points[1].force_n.has_value());
  const std::string s = serialize_program(p);
  EXPECT_NE(s.find(", move: linear, dwell: 0.5, force: 15}\n"), std::string::npos) << s;
  EXPECT_NE(s.find("t: 2, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], quat: [1, 0, 0, 0]}\n"), std::string::npos) << s;
  Program b;
  ASSERT_TRUE(load_program_string(s, "p.yaml", b, d)) << d.str();
  EXPECT_EQ(serialize_program(b), s);
}

TEST(ProgramFileErrors, ForceOutOfRangeOrNotFinite) {
  const std::string a = kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ;
  for (const char* f : {", force: -1}", ", force: .nan}", ", force: .inf}", ", force: 501}", ", force: x}"})
    EXPECT_TRUE(fails_at(a + f + "\n", "points[0].force", 4, 0)) << f;
  Program p;
  Diagnostics d;
  EXPECT_TRUE(load_program_string(a + ", force: 0}\n", "p.yaml", p, d)) << d.str();
}

TEST(ProgramFileErrors, ForceAboveHalfTheContactStopIsRefusedAtTheField) {
  const std::string a = kHead + "  - {t: 1, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ;
  Program p;
  Diagnostics d;
  const std::string b = "  - {t: 2, joints: [0, 0, 0, 0, 0, 0], tcp: [0, 0, 0], " + kQ;
  ASSERT_TRUE(load_program_string(a + ", force: 20}\n" + b + ", force: 20.5}\n", "p.yaml", p, d)) << d.str();
  EXPECT_TRUE(check_program_forces(p, 41.0, d)) << d.str();  // 20.5 = 41 / 2: allowed
  EXPECT_FALSE(check_program_forces(p, 40.0, d));
  const std::string col = std::to_string((a.size() - a.rfind('\n')) + std::string(", force: ").size());
  EXPECT_EQ(d.str(), "p.yaml:5:" + col + ": points[1].force: must be at most 20 N, half of program.contact_force (got 20.5)\n");
}

// Bad configurations: every error reported with the exact key path, line and
// column (hand-counted on the numbered base below), all problems at once, and
// no partial state on failure.
#include <gtest/gtest.h>

#include <sstream>
#include <vector>

#include "wtp/config/config.hpp"

using namespace wtp;

namespace {

// A complete valid config; the comment at the right of each line is its line number.
const char* const kBase[] = {
    "board: sim",                                               // 1
    "c4g:",                                                     // 2
    "  bind: 0.0.0.0",                                          // 3
    "  port: 1000",                                             // 4
    "  peer: 192.168.0.2",                                      // 5
    "can:",                                                     // 6
    "  interface: can0",                                        // 7
    "  node_id: 0x10",                                          // 8
    "sensor:",                                                  // 9
    "  deadband: {force: 0.0, torque: 0.0}",                    // 10
    "  comedi:",                                                // 11
    "    channels: [0, 1, 2, 3, 4, 5]",                         // 12
    "    aref: diff",                                           // 13
    "  limits: {force: [130, 130, 400], torque: [10, 10, 10]}", // 14
    "  bias: auto",                                             // 15
    "robot:",                                                   // 16
    "  flange_to_sensor: {xyz: [0, 0, 0.0], rpy: [0, 0, 0]}",   // 17
    "tool:",                                                    // 18
    "  mass: 1.0",                                              // 19
    "  com: [0, 0, 0.05]",                                      // 20
    "  grasp: {xyz: [0, 0, 0.10], rpy: [0, 0, 0]}",             // 21
    "  tcp:   {xyz: [0, 0, 0.15], rpy: [0, 0, 0]}",             // 22
    "virtual_tool:",                                            // 23
    "  mass: 50.0",                                             // 24
    "  inertia: [0.05, 0.05, 0.05]",                            // 25
    "  com: [0, 0, 0]",                                         // 26
    "  gravity: false",                                         // 27
    "  damping:",                                               // 28
    "    translational: 50.0",                                  // 29
    "    rotational: 10.0",                                     // 30
    "  variable_damping:",                                      // 31
    "    d_min: 50.0",                                          // 32
    "    d_max: 100.0",                                         // 33
    "    v_min: 0.010",                                         // 34
    "    v_max: 0.040",                                         // 35
    "    fit: v_max",                                           // 36
    "  speed_limit:",                                           // 37
    "    v_safe: 0.25",                                         // 38
    "    d_safe: 800.0",                                        // 39
    "    dv_safe: 0.01",                                        // 40
    "walls:",                                                   // 41
    "  - {name: front, point: [1.1, 0, 0], normal: [-1, 0, 0], stiffness: 5000, damping: 1000, max_force: 50}",  // 42
    "  - {name: left, point: [0, 0.4, 0], normal: [0, -1, 0], stiffness: 5000, damping: 1000, max_force: 50}",   // 43
    "safety:",                                                  // 44
    "  max_tcp_speed: 0.25",                                    // 45
    "  max_penetration: 0.02",                                  // 46
    "rt:",                                                      // 47
    "  priority: 80",                                           // 48
    "program:",                                                 // 49
    "  record_rate_hz: 50",                                     // 50
    "log:",                                                     // 51
    "  max_bytes: 100e6",                                       // 52
};
constexpr int kLines = sizeof(kBase) / sizeof(kBase[0]);

// The base with some lines replaced (line -> text); text "" with drop = removed.
struct Cfg {
  std::vector<std::string> lines{kBase, kBase + kLines};
  Cfg& set(int line, const std::string& text) {
    lines[static_cast<std::size_t>(line - 1)] = text;
    return *this;
  }
  Cfg& drop(int line) {
    lines.erase(lines.begin() + (line - 1));
    return *this;
  }
  Cfg& insert_after(int line, const std::string& text) {
    lines.insert(lines.begin() + line, text);
    return *this;
  }
  std::string text() const {
    std::string s;
    for (const std::string& l : lines) s += l + "\n";
    return s;
  }
};

// A config with recognisable values: a failed load must leave it untouched.
Config sentinel() {
  Config c;
  c.can.node_id = 99;
  c.virtual_tool.mass = 123.0;
  c.walls.push_back(WallConfig{});
  c.walls.back().name = "sentinel";
  c.source = "sentinel";
  return c;
}

bool untouched(const Config& c) {
  return c.can.node_id == 99 && c.virtual_tool.mass == 123.0 && c.walls.size() == 1 && c.walls[0].name == "sentinel" &&
         c.source == "sentinel" && c.hash.empty();
}

// Loads `text`, expects failure with an error at `path` line:col (col 0 = not checked).
::testing::AssertionResult fails_at(const std::string& text, const std::string& path, int line, int col,
                                    std::size_t count = 0) {
  Config c = sentinel();
  Diagnostics d;
  if (load_config_string(text, "bad.yaml", c, d)) return ::testing::AssertionFailure() << "loaded";
  if (!untouched(c)) return ::testing::AssertionFailure() << "partial state written";
  const Diagnostic* x = d.find(path);
  if (!x) return ::testing::AssertionFailure() << "no error at " << path << ", got:\n" << d.str();
  if (x->file != "bad.yaml" || x->mark.line != line || (col && x->mark.col != col))
    return ::testing::AssertionFailure() << "wrong position, wanted " << line << ":" << col << ", got " << x->str();
  if (count && d.size() != count)
    return ::testing::AssertionFailure() << "wanted " << count << " errors, got:\n" << d.str();
  return ::testing::AssertionSuccess() << x->str();
}

}  // namespace

TEST(ConfigErrors, BaseIsValid) {
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg().text(), "base.yaml", c, d)) << d.str();
  EXPECT_EQ(c.can.node_id, 0x10);
  EXPECT_EQ(c.walls.size(), 2u);
}

TEST(ConfigErrors, HexNodeIdAccepted) {
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg().set(8, "  node_id: 0x7F").text(), "hex.yaml", c, d)) << d.str();
  EXPECT_EQ(c.can.node_id, 127);
  ASSERT_TRUE(load_config_string(Cfg().set(8, "  node_id: 42").text(), "dec.yaml", c, d)) << d.str();
  EXPECT_EQ(c.can.node_id, 42);
}

// --- out of range / wrong type, one problem each (exact message checked for some)

TEST(ConfigErrors, NodeIdOutOfRange) {
  EXPECT_TRUE(fails_at(Cfg().set(8, "  node_id: 0x80").text(), "can.node_id", 8, 12, 1));
  EXPECT_TRUE(fails_at(Cfg().set(8, "  node_id: 0").text(), "can.node_id", 8, 12, 1));
  Config c;
  Diagnostics d;
  load_config_string(Cfg().set(8, "  node_id: 0x80").text(), "bad.yaml", c, d);
  EXPECT_EQ(d.str(), "bad.yaml:8:12: can.node_id: must be in [1, 127] (got 0x80)\n");
}

TEST(ConfigErrors, CanopenKeysDefaultsAndValues) {
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg().text(), "base.yaml", c, d)) << d.str();
  EXPECT_TRUE(c.can.auto_start);
  EXPECT_EQ(c.can.sdo_timeout_ms, 1000);
  EXPECT_EQ(c.can.torque_cob_id, 0);
  EXPECT_EQ(c.can.slot_cob_id, 0);
  EXPECT_EQ(c.can.bus_cob_id, 0);
  EXPECT_EQ(c.can.tool_cob_id, 0);
  const std::string t = Cfg()
                            .insert_after(8, "  auto_start: false")
                            .insert_after(9, "  sdo_timeout_ms: 250")
                            .insert_after(10, "  torque_cob_id: 0x6A0")
                            .insert_after(11, "  slot_cob_id: 0x1B5")
                            .insert_after(12, "  bus_cob_id: 0")
                            .insert_after(13, "  tool_cob_id: 0x6A3")
                            .text();
  ASSERT_TRUE(load_config_string(t, "co.yaml", c, d)) << d.str();
  EXPECT_FALSE(c.can.auto_start);
  EXPECT_EQ(c.can.sdo_timeout_ms, 250);
  EXPECT_EQ(c.can.torque_cob_id, 0x6A0);
  EXPECT_EQ(c.can.slot_cob_id, 0x1B5);  // TPDO1 of node 0x35: an id of the PDO range
  EXPECT_EQ(c.can.bus_cob_id, 0);
  EXPECT_EQ(c.can.tool_cob_id, 0x6A3);
}

TEST(ConfigErrors, CanopenCobIdsValidated) {
  // line 9 holds the key; column 18 is the value of "  torque_cob_id: "
  const char* bad[] = {
      "  torque_cob_id: 0x800",  // not 11-bit (range)
      "  torque_cob_id: 0x181",  // the pendant frame
      "  torque_cob_id: 0x190",  // own TPDO1 (node 0x10)
      "  torque_cob_id: 0x210",  // own RPDO1
      "  torque_cob_id: 0x091",  // an EMCY id
      "  torque_cob_id: 0x080",  // SYNC
      "  torque_cob_id: 0x100",  // TIME
      "  torque_cob_id: 0x050",  // restricted
      "  torque_cob_id: 0x5A0",  // SDO range
      "  torque_cob_id: 0x611",  // SDO range
      "  torque_cob_id: 0x6E5",  // restricted
      "  torque_cob_id: 0x711",  // heartbeat range
      "  torque_cob_id: -1",     // range
      "  torque_cob_id: 1.5",    // not an integer
  };
  for (const char* line : bad) EXPECT_TRUE(fails_at(Cfg().insert_after(8, line).text(), "can.torque_cob_id", 9, 18, 1)) << line;
  Config c;
  Diagnostics d;
  load_config_string(Cfg().insert_after(8, "  torque_cob_id: 0x181").text(), "bad.yaml", c, d);
  EXPECT_EQ(d.str(), "bad.yaml:9:18: can.torque_cob_id: COB-ID is the pendant frame's id 0x181 (got 0x181)\n");
  // a repeated id is an error at the second key
  EXPECT_TRUE(fails_at(Cfg().insert_after(8, "  torque_cob_id: 0x6A0").insert_after(9, "  bus_cob_id: 0x6A0").text(),
                       "can.bus_cob_id", 10, 15, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(8, "  slot_cob_id: 0x6A3").insert_after(9, "  tool_cob_id: 0x6A3").text(),
                       "can.tool_cob_id", 10, 16, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(8, "  tool_cob_id: 0x710").text(), "can.tool_cob_id", 9, 16, 1));
  // node-relative: 0x1A0 is own TPDO1 of node 0x20 only
  EXPECT_TRUE(fails_at(Cfg().set(8, "  node_id: 0x20").insert_after(8, "  slot_cob_id: 0x1A0").text(), "can.slot_cob_id",
                       9, 16, 1));
  ASSERT_TRUE(load_config_string(Cfg().insert_after(8, "  slot_cob_id: 0x1A0").text(), "ok.yaml", c, d)) << d.str();
  // the other new keys
  EXPECT_TRUE(fails_at(Cfg().insert_after(8, "  sdo_timeout_ms: 5").text(), "can.sdo_timeout_ms", 9, 19, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(8, "  auto_start: maybe").text(), "can.auto_start", 9, 15, 1));
}

// A Linux interface name has at most 15 characters (IFNAMSIZ 16 with the NUL);
// the message quotes the name as written, without quotes.
TEST(ConfigErrors, InterfaceNameLongerThanALinuxName) {
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg().set(7, "  interface: abcdefghijklmno").text(), "ok.yaml", c, d)) << d.str();
  EXPECT_FALSE(load_config_string(Cfg().set(7, "  interface: \"abcdefghijklmnop\"").text(), "bad.yaml", c, d));
  EXPECT_EQ(d.str(), "bad.yaml:7:14: can.interface: interface name longer than 15 characters (got abcdefghijklmnop)\n");
}

TEST(ConfigErrors, PortOutOfRange) { EXPECT_TRUE(fails_at(Cfg().set(4, "  port: 70000").text(), "c4g.port", 4, 9, 1)); }

TEST(ConfigErrors, PortNotAnInteger) { EXPECT_TRUE(fails_at(Cfg().set(4, "  port: 10.5").text(), "c4g.port", 4, 9, 1)); }

TEST(ConfigErrors, BindNotIpv4) { EXPECT_TRUE(fails_at(Cfg().set(3, "  bind: 300.1.2.3").text(), "c4g.bind", 3, 9, 1)); }

TEST(ConfigErrors, PeerNotIpv4) { EXPECT_TRUE(fails_at(Cfg().set(5, "  peer: robot").text(), "c4g.peer", 5, 9, 1)); }

TEST(ConfigErrors, BoardUnknownName) {
  EXPECT_TRUE(fails_at(Cfg().set(1, "board: simulator").text(), "board", 1, 8, 1));
}

TEST(ConfigErrors, BoardPerPortUnknownImplementation) {
  // "board: {sensor: comedi, " is 24 characters
  EXPECT_TRUE(fails_at(Cfg().set(1, "board: {sensor: comedi, c4g: tcp, can: sim}").text(), "board.c4g", 1, 30, 1));
}

TEST(ConfigErrors, BoardPerPortMissingPort) {
  EXPECT_TRUE(fails_at(Cfg().set(1, "board: {sensor: comedi, c4g: udp}").text(), "board.can", 1, 8, 1));
}

TEST(ConfigErrors, VirtualMassNegative) {
  Config c;
  Diagnostics d;
  EXPECT_FALSE(load_config_string(Cfg().set(24, "  mass: -5").text(), "bad.yaml", c, d));
  EXPECT_EQ(d.str(), "bad.yaml:24:9: virtual_tool.mass: must be in (0, 10000] (got -5)\n");
}

TEST(ConfigErrors, VirtualMassWrongType) {
  EXPECT_TRUE(fails_at(Cfg().set(24, "  mass: heavy").text(), "virtual_tool.mass", 24, 9, 1));
  EXPECT_TRUE(fails_at(Cfg().set(24, "  mass: [50]").text(), "virtual_tool.mass", 24, 9, 1));
  EXPECT_TRUE(fails_at(Cfg().set(24, "  mass: \"50\"").text(), "virtual_tool.mass", 24, 9, 1));
  EXPECT_TRUE(fails_at(Cfg().set(24, "  mass: .nan").text(), "virtual_tool.mass", 24, 9, 1));
}

TEST(ConfigErrors, InertiaWrongLength) {
  EXPECT_TRUE(fails_at(Cfg().set(25, "  inertia: [0.05, 0.05]").text(), "virtual_tool.inertia", 25, 12, 1));
}

TEST(ConfigErrors, InertiaElementNotPositive) {
  EXPECT_TRUE(fails_at(Cfg().set(25, "  inertia: [0.05, 0, 0.05]").text(), "virtual_tool.inertia[1]", 25, 19, 1));
}

TEST(ConfigErrors, GravityNotBool) {
  EXPECT_TRUE(fails_at(Cfg().set(27, "  gravity: yes").text(), "virtual_tool.gravity", 27, 12, 1));
}

TEST(ConfigErrors, DampingZero) {
  EXPECT_TRUE(
      fails_at(Cfg().set(29, "    translational: 0").text(), "virtual_tool.damping.translational", 29, 20, 1));
}

TEST(ConfigErrors, DMaxTooCloseToDMin) {
  // 1.021 * 50 = 51.05
  EXPECT_TRUE(fails_at(Cfg().set(33, "    d_max: 51").text(), "virtual_tool.variable_damping.d_max", 33, 12, 1));
  EXPECT_TRUE(fails_at(Cfg().set(33, "    d_max: 40").text(), "virtual_tool.variable_damping.d_max", 33, 12, 1));
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg().set(33, "    d_max: 51.1").text(), "ok.yaml", c, d)) << d.str();
}

TEST(ConfigErrors, VMaxNotAboveVMin) {
  EXPECT_TRUE(fails_at(Cfg().set(35, "    v_max: 0.010").text(), "virtual_tool.variable_damping.v_max", 35, 12, 1));
}

TEST(ConfigErrors, VMinNotPositive) {
  EXPECT_TRUE(fails_at(Cfg().set(34, "    v_min: 0").text(), "virtual_tool.variable_damping.v_min", 34, 12, 1));
}

TEST(ConfigErrors, FitUnknown) {
  EXPECT_TRUE(fails_at(Cfg().set(36, "    fit: middle").text(), "virtual_tool.variable_damping.fit", 36, 10, 1));
}

TEST(ConfigErrors, DSafeNotAboveDMax) {
  EXPECT_TRUE(fails_at(Cfg().set(39, "    d_safe: 100").text(), "virtual_tool.speed_limit.d_safe", 39, 13, 1));
}

TEST(ConfigErrors, DSafeNotAboveTranslationalWithoutVariableDamping) {
  Cfg c;
  for (int i = 0; i < 6; ++i) c.drop(31);  // remove variable_damping (lines 31-36)
  c.set(33, "    d_safe: 50");              // old line 39; must be > damping.translational = 50
  EXPECT_TRUE(fails_at(c.text(), "virtual_tool.speed_limit.d_safe", 33, 13, 1));
}

TEST(ConfigErrors, DvSafeZero) {
  EXPECT_TRUE(fails_at(Cfg().set(40, "    dv_safe: 0").text(), "virtual_tool.speed_limit.dv_safe", 40, 14, 1));
}

TEST(ConfigErrors, SpeedLimitMissingKey) {
  // speed_limit mapping starts at its first key, line 38 col 5
  EXPECT_TRUE(fails_at(Cfg().drop(40).text(), "virtual_tool.speed_limit.dv_safe", 38, 5, 1));
}

TEST(ConfigErrors, WallNormalZero) {
  const std::string l = "  - {name: left, point: [0, 0.4, 0], normal: [0, 0, 0], stiffness: 5000, damping: 1000, max_force: 50}";
  int col = static_cast<int>(l.find("[0, 0, 0]")) + 1;
  EXPECT_EQ(col, 46);
  EXPECT_TRUE(fails_at(Cfg().set(43, l).text(), "walls[1].normal", 43, 46, 1));
  Config c;
  Diagnostics d;
  load_config_string(Cfg().set(43, l).text(), "bad.yaml", c, d);
  EXPECT_EQ(d.str(), "bad.yaml:43:46: walls[1].normal: normal must not be zero (got [0, 0, 0])\n");
}

TEST(ConfigErrors, DuplicateWallName) {
  const std::string l = "  - {name: front, point: [0, 0.4, 0], normal: [0, -1, 0], stiffness: 5000, damping: 1000, max_force: 50}";
  EXPECT_TRUE(fails_at(Cfg().set(43, l).text(), "walls[1].name", 43, 12, 1));
}

TEST(ConfigErrors, WallStiffnessNegative) {
  const std::string l = "  - {name: front, point: [1.1, 0, 0], normal: [-1, 0, 0], stiffness: -1, damping: 1000, max_force: 50}";
  EXPECT_TRUE(fails_at(Cfg().set(42, l).text(), "walls[0].stiffness", 42, static_cast<int>(l.find("stiffness: -1")) + 12, 1));
}

TEST(ConfigErrors, WallMissingMaxForce) {
  const std::string l = "  - {name: front, point: [1.1, 0, 0], normal: [-1, 0, 0], stiffness: 5000, damping: 1000}";
  // reported at the wall mapping's '{', column 5
  EXPECT_TRUE(fails_at(Cfg().set(42, l).text(), "walls[0].max_force", 42, 5, 1));
}

TEST(ConfigErrors, WallUnknownKey) {
  const std::string l = "  - {name: front, point: [1.1, 0, 0], normal: [-1, 0, 0], stiffness: 5000, damping: 1000, max_force: 50, color: red}";
  EXPECT_TRUE(fails_at(Cfg().set(42, l).text(), "walls[0].color", 42, static_cast<int>(l.find("color")) + 1, 1));
}

TEST(ConfigErrors, WallsNotASequence) {
  Cfg c;
  c.set(41, "walls: {name: front}").drop(42).drop(42);
  EXPECT_TRUE(fails_at(c.text(), "walls", 41, 8, 1));
}

TEST(ConfigErrors, TooManyWalls) {
  Cfg c;
  for (int i = 0; i < 15; ++i)
    c.insert_after(43, "  - {name: w" + std::to_string(i) +
                           ", point: [0, 0, 0], normal: [0, 0, 1], stiffness: 1, damping: 0, max_force: 1}");
  EXPECT_TRUE(fails_at(c.text(), "walls", 42, 3, 1));  // 17 walls; the sequence starts at line 42 col 3
}

TEST(ConfigErrors, UnknownKeyInTool) {
  // `mas` instead of `mass`: unknown key at 19:3 and the missing required mass at the mapping (19:3)
  EXPECT_TRUE(fails_at(Cfg().set(19, "  mas: 1.0").text(), "tool.mas", 19, 3, 2));
  EXPECT_TRUE(fails_at(Cfg().set(19, "  mas: 1.0").text(), "tool.mass", 19, 3, 2));
}

TEST(ConfigErrors, UnknownTopLevelKey) {
  Cfg c;
  c.insert_after(52, "colour: blue");
  EXPECT_TRUE(fails_at(c.text(), "colour", 53, 1, 1));
}

TEST(ConfigErrors, UnknownKeyInOptionalSection) {
  EXPECT_TRUE(fails_at(Cfg().set(48, "  prio: 80").text(), "rt.prio", 48, 3, 1));
}

TEST(ConfigErrors, MissingRequiredKey) {
  // without max_tcp_speed the safety mapping starts at max_penetration, now line 45
  EXPECT_TRUE(fails_at(Cfg().drop(45).text(), "safety.max_tcp_speed", 45, 3, 1));
}

TEST(ConfigErrors, MissingRequiredSection) {
  // tool renamed: `tool` missing (reported at the document, 1:1) and `tools` unknown
  Cfg c;
  c.set(18, "tools:");
  EXPECT_TRUE(fails_at(c.text(), "tool", 1, 1, 2));
  EXPECT_TRUE(fails_at(c.text(), "tools", 18, 1, 2));
}

// A required section written with nothing under it counts as given: each of
// its required keys is missing, reported where the empty value is (it once
// took the built-in defaults without a word).
TEST(ConfigErrors, RequiredSectionGivenEmptyReportsItsKeys) {
  {  // tool: lines 19-22 dropped, `tool:` left empty at line 18 (its empty value is at 18:6, after the colon)
    Config c;
    Diagnostics d;
    EXPECT_FALSE(load_config_string(Cfg().drop(22).drop(21).drop(20).drop(19).text(), "e.yaml", c, d));
    EXPECT_EQ(d.str(),
              "e.yaml:18:6: tool.mass: missing required key (got nothing)\n"
              "e.yaml:18:6: tool.com: missing required key (got nothing)\n"
              "e.yaml:18:6: tool.grasp: missing required key (got nothing)\n"
              "e.yaml:18:6: tool.tcp: missing required key (got nothing)\n");
  }
  // `safety: ~`, `deadband: ~`, `flange_to_sensor: ~`, `grasp: ~`: positions hand-counted on the base
  EXPECT_TRUE(fails_at(Cfg().set(44, "safety: ~").drop(46).drop(45).text(), "safety.max_tcp_speed", 44, 9, 2));
  EXPECT_TRUE(fails_at(Cfg().set(44, "safety: ~").drop(46).drop(45).text(), "safety.max_penetration", 44, 9, 2));
  EXPECT_TRUE(fails_at(Cfg().set(10, "  deadband: ~").text(), "sensor.deadband.force", 10, 13, 2));
  EXPECT_TRUE(fails_at(Cfg().set(10, "  deadband: ~").text(), "sensor.deadband.torque", 10, 13, 2));
  EXPECT_TRUE(fails_at(Cfg().set(17, "  flange_to_sensor: ~").text(), "robot.flange_to_sensor.xyz", 17, 21, 2));
  EXPECT_TRUE(fails_at(Cfg().set(21, "  grasp: ~").text(), "tool.grasp.rpy", 21, 10, 2));
  // an optional section given empty is absent: variable damping off, the load passes
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg().set(31, "  variable_damping: ~").drop(36).drop(35).drop(34).drop(33).drop(32)
                                     .text(),
                                 "o.yaml", c, d))
      << d.str();
  EXPECT_FALSE(c.virtual_tool.variable_damping.enabled);
}

TEST(ConfigErrors, DuplicateKey) {
  Cfg c;
  c.insert_after(24, "  mass: 60.0");
  EXPECT_TRUE(fails_at(c.text(), "virtual_tool.mass", 25, 3, 1));
}

TEST(ConfigErrors, ChannelsNotDistinct) {
  // "    channels: [0, 1, 2, 3, 4, " is 30 characters
  EXPECT_TRUE(fails_at(Cfg().set(12, "    channels: [0, 1, 2, 3, 4, 4]").text(), "sensor.comedi.channels[5]", 12, 31, 1));
}

TEST(ConfigErrors, ArefUnknown) {
  EXPECT_TRUE(fails_at(Cfg().set(13, "    aref: differential").text(), "sensor.comedi.aref", 13, 11, 1));
}

TEST(ConfigErrors, BiasWrongShape) {
  EXPECT_TRUE(fails_at(Cfg().set(15, "  bias: [0, 0, 0]").text(), "sensor.bias", 15, 9, 1));
  EXPECT_TRUE(fails_at(Cfg().set(15, "  bias: manual").text(), "sensor.bias", 15, 9, 1));
}

TEST(ConfigErrors, FixedBiasAccepted) {
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg().set(15, "  bias: [0.1, -0.2, 0, 0, 0, 1.5]").text(), "b.yaml", c, d))
      << d.str();
  EXPECT_FALSE(c.sensor.bias_auto);
  EXPECT_EQ(c.sensor.bias_v[5], 1.5);
}

TEST(ConfigErrors, DeadbandAboveSensorRange) {
  // inconsistent limits: a deadband as large as the smallest force limit (130 N) hides every force
  EXPECT_TRUE(
      fails_at(Cfg().set(10, "  deadband: {force: 130, torque: 0.0}").text(), "sensor.deadband.force", 10, 21, 1));
}

TEST(ConfigErrors, DeadbandNegativeAndMissing) {
  EXPECT_TRUE(
      fails_at(Cfg().set(10, "  deadband: {force: -1, torque: 0.0}").text(), "sensor.deadband.force", 10, 21, 1));
  EXPECT_TRUE(fails_at(Cfg().set(10, "  deadband: {force: 1}").text(), "sensor.deadband.torque", 10, 13, 1));
}

TEST(ConfigErrors, SensorLimitNotPositive) {
  const std::string l = "  limits: {force: [130, 130, 400], torque: [10, -10, 10]}";
  EXPECT_TRUE(fails_at(Cfg().set(14, l).text(), "sensor.limits.torque[1]", 14,
                       static_cast<int>(l.find("-10")) + 1, 1));
}

TEST(ConfigErrors, MaxTcpSpeedAboveContractLimit) {
  EXPECT_TRUE(fails_at(Cfg().set(45, "  max_tcp_speed: 0.3").text(), "safety.max_tcp_speed", 45, 18, 1));
  EXPECT_TRUE(fails_at(Cfg().set(45, "  max_tcp_speed: \"0.25\"").text(), "safety.max_tcp_speed", 45, 18, 1));
}

TEST(ConfigErrors, RtPriorityOutOfRange) {
  EXPECT_TRUE(fails_at(Cfg().set(48, "  priority: 99").text(), "rt.priority", 48, 13, 1));
}

TEST(ConfigErrors, RecordRateOutOfRange) {
  EXPECT_TRUE(fails_at(Cfg().set(50, "  record_rate_hz: 1000").text(), "program.record_rate_hz", 50, 19, 1));
}

TEST(ConfigErrors, ProductionPlaybackKeys) {
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg()
                                     .insert_after(50, "  blend: 0.03")
                                     .insert_after(51, "  move: linear")
                                     .insert_after(52, "  contact_force: 25")
                                     .insert_after(53, "  contact_torque: 2.5")
                                     .text(),
                                 "ok.yaml", c, d))
      << d.str();
  EXPECT_EQ(c.program.blend, 0.03);
  EXPECT_TRUE(c.program.move_linear);
  EXPECT_EQ(c.program.contact_force, 25.0);
  EXPECT_EQ(c.program.contact_torque, 2.5);
  EXPECT_TRUE(fails_at(Cfg().insert_after(50, "  blend: -0.01").text(), "program.blend", 51, 10, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(50, "  blend: 1.5").text(), "program.blend", 51, 10, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(50, "  move: circular").text(), "program.move", 51, 9, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(50, "  contact_force: 0").text(), "program.contact_force", 51, 18, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(50, "  contact_torque: .nan").text(), "program.contact_torque", 51, 19, 1));
}

TEST(ConfigErrors, LogMaxBytesTooSmall) {
  EXPECT_TRUE(fails_at(Cfg().set(52, "  max_bytes: 1000").text(), "log.max_bytes", 52, 14, 1));
}

TEST(ConfigErrors, FlangeToSensorMissingRpy) {
  EXPECT_TRUE(fails_at(Cfg().set(17, "  flange_to_sensor: {xyz: [0, 0, 0.0]}").text(), "robot.flange_to_sensor.rpy", 17,
                       21, 1));
}

TEST(ConfigErrors, RobotModelUnknown) {
  Cfg c;
  c.insert_after(16, "  model: kuka_kr6");
  EXPECT_TRUE(fails_at(c.text(), "robot.model", 17, 10, 1));
}

TEST(ConfigErrors, SectionNotAMapping) {
  EXPECT_TRUE(fails_at(Cfg().set(47, "rt: fast").drop(48).text(), "rt", 47, 5, 1));
}

TEST(ConfigErrors, NonInvertibleCalibration) {
  Cfg c;
  c.insert_after(15, "  calibration:");
  c.insert_after(16, "    matrix:");
  // rank 5: row 6 = row 1
  const char* rows[] = {"      - [1, 0, 0, 0, 0, 0]", "      - [0, 1, 0, 0, 0, 0]", "      - [0, 0, 1, 0, 0, 0]",
                        "      - [0, 0, 0, 1, 0, 0]", "      - [0, 0, 0, 0, 1, 0]", "      - [1, 0, 0, 0, 0, 0]"};
  for (int i = 0; i < 6; ++i) c.insert_after(17 + i, rows[i]);
  EXPECT_TRUE(fails_at(c.text(), "sensor.calibration.matrix", 18, 7, 1));
}

TEST(ConfigErrors, IllConditionedCalibration) {
  Cfg c;
  c.insert_after(15, "  calibration:");
  c.insert_after(16, "    matrix: [[1,0,0,0,0,0],[0,1,0,0,0,0],[0,0,1,0,0,0],[0,0,0,1,0,0],[0,0,0,0,1,0],[0,0,0,0,0,1e-9]]");
  EXPECT_TRUE(fails_at(c.text(), "sensor.calibration.matrix", 17, 13, 1));
  // condition 1e6 is accepted (threshold kMaxCalibrationCondition = 1e8)
  Cfg ok;
  ok.insert_after(15, "  calibration:");
  ok.insert_after(16, "    matrix: [[1,0,0,0,0,0],[0,1,0,0,0,0],[0,0,1,0,0,0],[0,0,0,1,0,0],[0,0,0,0,1,0],[0,0,0,0,0,1e-6]]");
  Config cfg;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(ok.text(), "ok.yaml", cfg, d)) << d.str();
  EXPECT_NEAR(cfg.sensor.calibration.condition, 1e6, 1e-3);
  EXPECT_NEAR(cfg.sensor.calibration.matrix_inv(5, 5), 1e6, 1e-6);
}

TEST(ConfigErrors, CalibrationWrongShape) {
  Cfg c;
  c.insert_after(15, "  calibration: {matrix: [[1,0,0,0,0,0],[0,1,0,0,0,0,0]]}");
  EXPECT_TRUE(fails_at(c.text(), "sensor.calibration.matrix", 16, 25, 1));
}

TEST(ConfigErrors, SyntaxErrorStopsWithPosition) {
  Config c = sentinel();
  Diagnostics d;
  EXPECT_FALSE(load_config_string(Cfg().set(25, "  inertia: [0.05, 0.05, 0.05").text(), "bad.yaml", c, d));
  EXPECT_TRUE(untouched(c));
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d.items()[0].mark.line, 26);  // the flow sequence is found unterminated at the next key
  EXPECT_EQ(d.items()[0].path.rfind("virtual_tool.inertia", 0), 0u) << d.str();
}

TEST(ConfigErrors, AliasIsAnError) {
  Cfg c;
  c.set(24, "  mass: &m 50.0").set(27, "  gravity: *m");
  Config cfg;
  Diagnostics d;
  EXPECT_FALSE(load_config_string(c.text(), "bad.yaml", cfg, d));
  ASSERT_NE(d.find("virtual_tool.mass"), nullptr);
  EXPECT_EQ(d.find("virtual_tool.mass")->mark.line, 24);
  ASSERT_NE(d.find("virtual_tool.gravity"), nullptr);
  EXPECT_EQ(d.find("virtual_tool.gravity")->mark.line, 27);
  EXPECT_EQ(d.find("virtual_tool.gravity")->mark.col, 12);
}

TEST(ConfigErrors, EmptyAndNonMappingDocuments) {
  EXPECT_TRUE(fails_at("", "(document)", 1, 1, 1));
  EXPECT_TRUE(fails_at("- a\n- b\n", "(document)", 1, 1, 1));
}

// Several problems in one file: all reported at once, in file order.
TEST(ConfigErrors, MultipleErrorsReportedAtOnce) {
  Cfg c;
  c.set(4, "  port: 0")                    // 1
      .set(8, "  node_id: 200")            // 2
      .set(19, "  mass: -1")               // 3
      .set(27, "  gravity: maybe")         // 4
      .set(33, "    d_max: 10")            // 5
      .set(43, "  - {name: left, point: [0, 0.4, 0], normal: [0, 0, 0], stiffness: 5000, damping: 1000, max_force: 50}")  // 6
      .set(46, "  max_penetration: 0")     // 7
      .set(50, "  record_rate: 50");       // 8 (unknown key)
  Config cfg = sentinel();
  Diagnostics d;
  EXPECT_FALSE(load_config_string(c.text(), "multi.yaml", cfg, d));
  EXPECT_TRUE(untouched(cfg));
  EXPECT_EQ(d.str(),
            "multi.yaml:4:9: c4g.port: must be in [1, 65535] (got 0)\n"
            "multi.yaml:8:12: can.node_id: must be in [1, 127] (got 200)\n"
            "multi.yaml:19:9: tool.mass: must be in [0, 100] (got -1)\n"
            "multi.yaml:27:12: virtual_tool.gravity: expected true or false (got maybe)\n"
            "multi.yaml:33:12: virtual_tool.variable_damping.d_max: must be > 1.021 * d_min = 51.05 so that a2 > 0 "
            "(got 10)\n"
            "multi.yaml:43:46: walls[1].normal: normal must not be zero (got [0, 0, 0])\n"
            "multi.yaml:46:20: safety.max_penetration: must be in (0, 1] (got 0)\n"
            "multi.yaml:50:3: program.record_rate: unknown key, expected one of: record_rate_hz, playback_speed, "
            "playback_tolerance_m, blend, move, path_tolerance, contact_force, contact_torque, force_search (got record_rate)\n");
}

TEST(ConfigErrors, DuplicateKeyAndOtherErrorsTogether) {
  Cfg c;
  c.insert_after(4, "  port: 1001");  // duplicate at line 5
  c.set(9, "  node_id: 0");            // old line 8
  Config cfg;
  Diagnostics d;
  EXPECT_FALSE(load_config_string(c.text(), "bad.yaml", cfg, d));
  ASSERT_EQ(d.size(), 2u) << d.str();
  EXPECT_EQ(d.find("c4g.port")->mark.line, 5);
  EXPECT_EQ(d.find("can.node_id")->mark.line, 9);
}

// virtual_tool.stability (README, "Stability observer"): optional, every key optional.
TEST(ConfigErrors, StabilityObserverDefaultsAndValues) {
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg().text(), "base.yaml", c, d)) << d.str();
  const control::StabilitySpec def;
  EXPECT_TRUE(c.virtual_tool.stability.enabled) << "absent = on";
  EXPECT_EQ(c.virtual_tool.stability.threshold_w, def.threshold_w);
  ASSERT_TRUE(load_config_string(
      Cfg().insert_after(40, "  stability: {enabled: false, band_hz: [10, 50], window_s: 0.2, threshold_w: 0.1, "
                             "rise_s: 0.05, adapt_max: 8, hold_s: 2, relax_s: 3, floor_keep: 0.5, floor_relax_s: 40}")
          .text(),
      "s.yaml", c, d))
      << d.str();
  const control::StabilitySpec& s = c.virtual_tool.stability;
  EXPECT_FALSE(s.enabled);
  EXPECT_EQ(s.band_lo_hz, 10.0);
  EXPECT_EQ(s.band_hi_hz, 50.0);
  EXPECT_EQ(s.window_s, 0.2);
  EXPECT_EQ(s.threshold_w, 0.1);
  EXPECT_EQ(s.rise_s, 0.05);
  EXPECT_EQ(s.adapt_max, 8.0);
  EXPECT_EQ(s.hold_s, 2.0);
  EXPECT_EQ(s.relax_s, 3.0);
  EXPECT_EQ(s.floor_keep, 0.5);
  EXPECT_EQ(s.floor_relax_s, 40.0);
}

TEST(ConfigErrors, StabilityObserverChecked) {
  // line 41 is the inserted block
  EXPECT_TRUE(fails_at(Cfg().insert_after(40, "  stability: {enabled: 3}").text(), "virtual_tool.stability.enabled",
                       41, 24, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(40, "  stability: {band_hz: [30, 10]}").text(),
                       "virtual_tool.stability.band_hz", 41, 24, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(40, "  stability: {band_hz: [10]}").text(), "virtual_tool.stability.band_hz",
                       41, 24, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(40, "  stability: {threshold_w: 0}").text(),
                       "virtual_tool.stability.threshold_w", 41, 28, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(40, "  stability: {adapt_max: 1}").text(),
                       "virtual_tool.stability.adapt_max", 41, 26, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(40, "  stability: {window: 1}").text(), "virtual_tool.stability.window", 41,
                       15, 1));
  EXPECT_TRUE(fails_at(Cfg().insert_after(40, "  stability: on").text(), "virtual_tool.stability", 41, 14, 1));
}

// ---------------------------------------------------------------- guidance.modes (README "Guidance modes")

namespace {

// The base with a guidance block after safety (lines 47..52); `line5x` replaces one of its lines.
Cfg with_guidance() {
  Cfg c;
  c.insert_after(46, "guidance:")                                                       // 47
      .insert_after(47, "  modes:")                                                     // 48
      .insert_after(48, "    - {name: free}")                                           // 49
      .insert_after(49, "    - {name: translate, free: [1, 1, 1, 0, 0, 0], frame: world}")  // 50
      .insert_after(50, "    - {name: along_tool_z, free: [0, 0, 1, 0, 0, 0], frame: tool}")  // 51
      .insert_after(51, "    - {name: fine, scale: 0.25, max_speed: 0.05}");           // 52
  return c;
}

// 1-based column of `needle` in `line`.
int col_of(const std::string& line, const std::string& needle) { return int(line.find(needle)) + 1; }

}  // namespace

TEST(ConfigErrors, GuidanceModesLoad) {
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(with_guidance().text(), "g.yaml", c, d)) << d.str();
  ASSERT_EQ(c.guidance.modes.size(), 4u);
  const GuidanceModeConfig& f = c.guidance.modes[0];
  EXPECT_EQ(f.name, "free");
  for (bool b : f.free) EXPECT_TRUE(b);
  EXPECT_FALSE(f.tool_frame);
  EXPECT_EQ(f.scale, 1.0);
  EXPECT_EQ(f.max_speed, 0.25);  // safety.max_tcp_speed
  const GuidanceModeConfig& t = c.guidance.modes[1];
  EXPECT_EQ(t.name, "translate");
  EXPECT_TRUE(t.free[0] && t.free[1] && t.free[2]);
  EXPECT_FALSE(t.free[3] || t.free[4] || t.free[5]);
  const GuidanceModeConfig& z = c.guidance.modes[2];
  EXPECT_TRUE(z.tool_frame);
  EXPECT_TRUE(z.free[2]);
  EXPECT_FALSE(z.free[0] || z.free[1] || z.free[3] || z.free[4] || z.free[5]);
  EXPECT_EQ(c.guidance.modes[3].scale, 0.25);
  EXPECT_EQ(c.guidance.modes[3].max_speed, 0.05);
  // a lower safety limit is every mode's default
  Config c2;
  ASSERT_TRUE(load_config_string(with_guidance().set(45, "  max_tcp_speed: 0.1").text(), "g.yaml", c2, d)) << d.str();
  EXPECT_EQ(c2.guidance.modes[0].max_speed, 0.1);
  EXPECT_EQ(c2.guidance.modes[3].max_speed, 0.05);
}

TEST(ConfigErrors, JointSpaceModes) {
  Config c;
  Diagnostics d;
  const std::string l = "    - {name: joints, space: joint, free: [1, 0, 0, 0, 0, 1], joint_damping: [50, 60, 40, 3, 3, 1.5]}";
  ASSERT_TRUE(load_config_string(with_guidance().set(52, l).text(), "g.yaml", c, d)) << d.str();
  const GuidanceModeConfig& j = c.guidance.modes[3];
  EXPECT_TRUE(j.joint_space);
  EXPECT_TRUE(j.free[0] && j.free[5] && !j.free[1]);
  EXPECT_EQ(j.joint_damping[0], 50.0);
  EXPECT_EQ(j.joint_damping[5], 1.5);
  EXPECT_EQ(j.joint_inertia[0], 8.0);  // the default
  EXPECT_EQ(j.joint_inertia[5], 0.2);
  EXPECT_FALSE(c.guidance.modes[0].joint_space);  // cartesian is the default
  {  // frame tool means nothing with space joint
    const std::string e = "    - {name: joints, space: joint, frame: tool, free: [1, 0, 0, 0, 0, 0]}";
    auto r = fails_at(with_guidance().set(52, e).text(), "guidance.modes[3].frame", 52, col_of(e, "tool"), 1);
    EXPECT_TRUE(r);
    EXPECT_NE(std::string(r.message()).find("space: joint"), std::string::npos) << r.message();
  }
  {  // unknown space, inertia <= 0, a damping list of the wrong length
    const std::string e = "    - {name: joints, space: joints}";
    EXPECT_TRUE(fails_at(with_guidance().set(52, e).text(), "guidance.modes[3].space", 52, col_of(e, "joints}"), 1));
    const std::string e2 = "    - {name: joints, space: joint, joint_inertia: [1, 1, 0, 1, 1, 1]}";
    EXPECT_TRUE(fails_at(with_guidance().set(52, e2).text(), "guidance.modes[3].joint_inertia[2]", 52,
                         col_of(e2, "0, 1, 1, 1]"), 1));
    const std::string e3 = "    - {name: joints, space: joint, joint_damping: [1, 1, 1]}";
    EXPECT_TRUE(fails_at(with_guidance().set(52, e3).text(), "guidance.modes[3].joint_damping", 52,
                         col_of(e3, "[1, 1, 1]"), 1));
  }
}

TEST(ConfigErrors, GuidanceAbsentIsOneFreeMode) {
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg().set(45, "  max_tcp_speed: 0.2").text(), "base.yaml", c, d)) << d.str();
  ASSERT_EQ(c.guidance.modes.size(), 1u);
  EXPECT_EQ(c.guidance.modes[0].name, "free");
  for (bool b : c.guidance.modes[0].free) EXPECT_TRUE(b);
  EXPECT_EQ(c.guidance.modes[0].max_speed, 0.2);
}

TEST(ConfigErrors, GuidanceModeErrorsWithPosition) {
  {  // unknown key in a mode
    const std::string l = "    - {name: fine, scale: 0.25, speed: 0.05}";
    EXPECT_TRUE(fails_at(with_guidance().set(52, l).text(), "guidance.modes[3].speed", 52, col_of(l, "speed"), 1));
  }
  {  // every axis locked
    const std::string l = "    - {name: translate, free: [0, 0, 0, 0, 0, 0]}";
    EXPECT_TRUE(fails_at(with_guidance().set(50, l).text(), "guidance.modes[1].free", 50, col_of(l, "["), 1));
  }
  {  // max_speed above safety.max_tcp_speed
    const std::string l = "    - {name: fine, max_speed: 0.3}";
    auto r = fails_at(with_guidance().set(52, l).text(), "guidance.modes[3].max_speed", 52, col_of(l, "0.3"), 1);
    EXPECT_TRUE(r);
    EXPECT_NE(std::string(r.message()).find("must be <= safety.max_tcp_speed = 0.25 (got 0.3)"), std::string::npos)
        << r.message();
    const std::string l2 = "    - {name: fine, max_speed: 0.2}";  // fine against 0.25, too fast against 0.15
    EXPECT_TRUE(fails_at(with_guidance().set(45, "  max_tcp_speed: 0.15").set(52, l2).text(),
                         "guidance.modes[3].max_speed", 52, col_of(l2, "0.2"), 1));
    const std::string l3 = "    - {name: fine, max_speed: 0}";
    EXPECT_TRUE(fails_at(with_guidance().set(52, l3).text(), "guidance.modes[3].max_speed", 52, col_of(l3, "0}"), 1));
  }
  {  // a flag that is not 0 or 1, a list of the wrong length
    const std::string l = "    - {name: translate, free: [1, 1, 2, 0, 0, 0]}";
    EXPECT_TRUE(fails_at(with_guidance().set(50, l).text(), "guidance.modes[1].free[2]", 50, col_of(l, "2,"), 1));
    const std::string l2 = "    - {name: translate, free: [1, 1, 1, 0, 0]}";
    EXPECT_TRUE(fails_at(with_guidance().set(50, l2).text(), "guidance.modes[1].free", 50, col_of(l2, "["), 1));
  }
  {  // names: missing, duplicate, bad characters, too long
    const std::string l = "    - {free: [1, 1, 1, 0, 0, 0]}";
    EXPECT_TRUE(fails_at(with_guidance().set(50, l).text(), "guidance.modes[1].name", 50, 0, 1));
    const std::string l2 = "    - {name: free, free: [1, 1, 1, 0, 0, 0]}";
    EXPECT_TRUE(fails_at(with_guidance().set(50, l2).text(), "guidance.modes[1].name", 50, col_of(l2, "free,"), 1));
    const std::string l3 = "    - {name: \"two words\", free: [1, 1, 1, 0, 0, 0]}";
    EXPECT_TRUE(fails_at(with_guidance().set(50, l3).text(), "guidance.modes[1].name", 50, col_of(l3, "\""), 1));
    const std::string l4 = "    - {name: a23456789012345678901234}";
    EXPECT_TRUE(fails_at(with_guidance().set(52, l4).text(), "guidance.modes[3].name", 52, col_of(l4, "a2"), 1));
  }
  {  // frame and scale
    const std::string l = "    - {name: translate, frame: flange}";
    EXPECT_TRUE(fails_at(with_guidance().set(50, l).text(), "guidance.modes[1].frame", 50, col_of(l, "flange"), 1));
    const std::string l2 = "    - {name: fine, scale: 0}";
    EXPECT_TRUE(fails_at(with_guidance().set(52, l2).text(), "guidance.modes[3].scale", 52, col_of(l2, "0}"), 1));
    const std::string l3 = "    - {name: fine, scale: 1.5}";
    EXPECT_TRUE(fails_at(with_guidance().set(52, l3).text(), "guidance.modes[3].scale", 52, col_of(l3, "1.5"), 1));
  }
  {  // the list itself
    EXPECT_TRUE(fails_at(with_guidance().set(48, "  modes: []").drop(52).drop(51).drop(50).drop(49).text(),
                         "guidance.modes", 48, 10, 1));
    Cfg nine = with_guidance();
    for (int i = 0; i < 5; ++i) nine.insert_after(52, "    - {name: m" + std::to_string(i) + "}");
    EXPECT_TRUE(fails_at(nine.text(), "guidance.modes", 49, 5, 1));
    EXPECT_TRUE(fails_at(with_guidance().set(48, "  mode:").text(), "guidance.mode", 48, 3));
    EXPECT_TRUE(fails_at(with_guidance().set(47, "guidance: 3").drop(52).drop(51).drop(50).drop(49).drop(48).text(),
                         "guidance", 47, 11, 1));
  }
}

TEST(ConfigErrors, DegenerateProgramValuesAreRefusedAtTheirKey) {
  // Each program.* key has a documented minimum (config/keys.md): a value that would only make
  // playback creep, a tolerance or a blend too small to mean anything, a contact stop on a touch.
  struct Case {
    const char* line;
    const char* path;
    int col;
  };
  for (const Case& c : {Case{"  playback_speed: 1e-300", "program.playback_speed", 19},
                        Case{"  playback_speed: 0.009", "program.playback_speed", 19},
                        Case{"  playback_tolerance_m: 1e-300", "program.playback_tolerance_m", 25},
                        Case{"  blend: 1e-300", "program.blend", 10}, Case{"  blend: 0.0009", "program.blend", 10},
                        Case{"  contact_force: 1e-300", "program.contact_force", 18},
                        Case{"  contact_force: 4.9", "program.contact_force", 18},
                        Case{"  contact_torque: 0.49", "program.contact_torque", 19},
                        Case{"  record_rate_hz: 1e-300", "program.record_rate_hz", 19}})
    EXPECT_TRUE(fails_at(Cfg().set(50, c.line).text(), c.path, 50, c.col, 1)) << c.line;
  // The minimums themselves are accepted, and blend 0 (none).
  Config cfg;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(Cfg()
                                     .set(50, "  playback_speed: 0.01")
                                     .insert_after(50, "  playback_tolerance_m: 1e-5")
                                     .insert_after(51, "  blend: 0.001")
                                     .insert_after(52, "  contact_force: 5")
                                     .insert_after(53, "  contact_torque: 0.5")
                                     .text(),
                                 "ok.yaml", cfg, d))
      << d.str();
  EXPECT_EQ(cfg.program.playback_speed, 0.01);
  EXPECT_EQ(cfg.program.blend, 0.001);
  ASSERT_TRUE(load_config_string(Cfg().set(50, "  blend: 0").text(), "ok.yaml", cfg, d)) << d.str();
}

TEST(ConfigErrors, TheTwoUdpPortsOfTheBoxMustDiffer) {
  // c4g.port (line 4) and can.udp_port are both UDP ports the box binds on its host.
  EXPECT_TRUE(fails_at(Cfg().insert_after(8, "  udp_port: 1000").text(), "can.udp_port", 9, 13, 1));
  // can.udp_port left at its default 11898: the error is at c4g.port, saying so.
  Config c = sentinel();
  Diagnostics d;
  EXPECT_FALSE(load_config_string(Cfg().set(4, "  port: 11898").text(), "bad.yaml", c, d));
  ASSERT_EQ(d.size(), 1u) << d.str();
  EXPECT_EQ(d.items()[0].str(),
            "bad.yaml:4:9: c4g.port: must differ from can.udp_port (its default 11898; both are UDP ports of the box) "
            "(got 11898)");
  EXPECT_TRUE(untouched(c));
  // Different ports are fine.
  Config ok;
  EXPECT_TRUE(load_config_string(Cfg().insert_after(8, "  udp_port: 1001").text(), "ok.yaml", ok, d)) << d.str();
}

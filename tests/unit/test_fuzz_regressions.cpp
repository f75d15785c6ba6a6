// Replays every input the fuzz targets (tests/fuzz/) found crashing, through the same harness
// the fuzzer runs (tests/fuzz/fuzz_harness.hpp), and checks the clean rejection directly on the
// decoder. Also replays the committed seed corpora: each seed must pass its harness.
// Under `make test-asan` the sanitizers catch the undefined behaviour the fixes removed.
#include <gtest/gtest.h>

#include <cstdint>
#include <dirent.h>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "../fuzz/fuzz_harness.hpp"

namespace {

using wtp::fuzz::Bytes;

std::string repo_dir() {
  const std::string f = __FILE__;  // .../tests/unit/test_fuzz_regressions.cpp
  const size_t p = f.rfind("tests/unit/");
  return p == std::string::npos ? std::string(".") : (p == 0 ? std::string(".") : f.substr(0, p - 1));
}

std::vector<std::string> files_in(const std::string& dir) {
  std::vector<std::string> out;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (const dirent* e = ::readdir(d))
      if (e->d_name[0] != '.') out.push_back(dir + "/" + e->d_name);
    ::closedir(d);
  }
  return out;
}

std::vector<uint8_t> read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

void put_i32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + size_t(i)] = uint8_t(v >> (8 * i));
}

// ---------------------------------------------------------------- C4gSimController::on_reply

// Found by fuzz_c4g_sim: a reply whose seq field is near INT32_MIN overflowed the
// "how far behind" distance (signed overflow in on_reply) before the range check.
const uint8_t kSimSeqOverflow[] = {
    0x00, 0x00, 0x00, 0xff, 0x40, 0xff, 0xff, 0x21, 0x40, 0x7a, 0xff, 0xff, 0x00, 0x00, 0x00, 0x80, 0x00, 0x8c, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x80, 0x00, 0x8c, 0x00, 0x00, 0x00, 0x00, 0x00, 0x8c, 0x00, 0x8d, 0x8d, 0x8d, 0x8d, 0xad,
    0x8d, 0x8d, 0x8d, 0x8d, 0x8d, 0x8d, 0x8d, 0x8d, 0x8d, 0x8d, 0x8d, 0x8d, 0x00, 0x80, 0x00, 0x8c, 0x00, 0x00, 0x00,
    0xdd, 0xdc, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x8c, 0x00, 0x00, 0x00};

TEST(FuzzRegressionC4gSim, SeqOverflowInputReplaysClean) {
  EXPECT_EQ(wtp::fuzz::run_c4g_sim(kSimSeqOverflow, sizeof kSimSeqOverflow), nullptr);
}

TEST(FuzzRegressionC4gSim, ReplyWithSeqOutsideRangeIsABadReply) {
  wtp::C4gSimController sim{wtp::C4gSimConfig()};
  // Nothing sent yet: any reply is unexpected. seq = INT32_MIN, INT32_MIN + 1, -1, 0x7FFFFFFF.
  const uint32_t seqs[] = {0x80000000u, 0x80000001u, 0xFFFFFFFFu, 0x7FFFFFFFu};
  std::vector<uint8_t> r(12, 0);
  uint64_t n = 0;
  for (uint32_t s : seqs) {
    put_i32(r, 0, s);
    EXPECT_FALSE(sim.on_reply(r.data(), int(r.size()), 0.0));
    EXPECT_EQ(sim.stats().bad_replies, ++n);
    EXPECT_EQ(sim.stats().late_replies, 0u);
  }
  // Awaiting the reply to the first synchronisation packet (732 bytes, seq 1 -> reply seq 2):
  // a reply of the right size whose seq is far outside 1..0x7FFF is bad, not late.
  uint8_t pkt[1500];
  const int len = sim.make_packet(0.0, pkt, int(sizeof pkt));
  ASSERT_EQ(len, 732);
  std::vector<uint8_t> echo(pkt, pkt + len);
  for (uint32_t s : seqs) {
    put_i32(echo, 0, s);
    EXPECT_FALSE(sim.on_reply(echo.data(), len, 1e-4));
    EXPECT_EQ(sim.stats().bad_replies, ++n);
    EXPECT_EQ(sim.stats().late_replies, 0u);
  }
  // The correct echo (seq + 1) is still accepted afterwards.
  put_i32(echo, 0, 2);
  EXPECT_TRUE(sim.on_reply(echo.data(), len, 2e-4));
  EXPECT_EQ(sim.stats().replies, 1u);
}

// ---------------------------------------------------------------- one line per diagnostic

// Found by fuzz_scenario (minimised): a plain scalar spanning lines ("9", empty line, "9" is the
// scalar "9\n9") was echoed raw in `(got X)`, so one problem printed as several lines.
TEST(FuzzRegressionYaml, ScenarioMultiLineScalarReplaysClean) {
  const std::string in = "9\n\n9";
  EXPECT_EQ(wtp::fuzz::run_scenario(reinterpret_cast<const uint8_t*>(in.data()), in.size()), nullptr);
  wtp::Scenario s;
  wtp::Diagnostics d;
  EXPECT_FALSE(wtp::load_scenario_string(in, "s.yaml", s, d));
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d.items()[0].str(), "s.yaml:1:1: (document): expected a mapping (got 9\\n9)");
  EXPECT_EQ(d.str(), d.items()[0].str() + "\n");
}

// Found by fuzz_program: carriage returns inside a plain scalar, echoed raw.
const char kProgramCr[] =
    "# wtp taught program (CONTRA\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r-*0"
    "\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r\r,\r\rCT s#ec ";

TEST(FuzzRegressionYaml, ProgramCarriageReturnsReplayClean) {
  const std::string in = kProgramCr;
  ASSERT_EQ(in.size(), 116u);
  EXPECT_EQ(wtp::fuzz::run_program(reinterpret_cast<const uint8_t*>(in.data()), in.size()), nullptr);
  wtp::Program p;
  wtp::Diagnostics d;
  EXPECT_FALSE(wtp::load_program_string(in, "p.yaml", p, d));
  ASSERT_GE(d.size(), 1u);
  for (const wtp::Diagnostic& e : d.items()) {
    EXPECT_EQ(e.str().find('\r'), std::string::npos) << e.str();
    EXPECT_EQ(e.str().find('\n'), std::string::npos) << e.str();
  }
}

// The same for a key: a quoted key with a line break is an unknown key whose path is escaped.
TEST(FuzzRegressionYaml, ConfigKeyWithLineBreakStaysOneLine) {
  wtp::Config c;
  wtp::Diagnostics d;
  EXPECT_FALSE(wtp::load_config_string("\"bo\\nard\": sim\n", "c.yaml", c, d));
  ASSERT_GE(d.size(), 1u);
  bool seen = false;
  for (const wtp::Diagnostic& e : d.items()) {
    EXPECT_EQ(e.str().find('\n'), std::string::npos) << e.str();
    seen |= e.str().find("bo\\nard") != std::string::npos;
  }
  EXPECT_TRUE(seen) << d.str();
}

TEST(FuzzRegressionC4gSimConfig, ErrorWithLineBreakStaysOneLine) {
  wtp::C4gSimConfig c;
  std::vector<std::string> errors;
  EXPECT_FALSE(wtp::parse_c4g_sim_config("sample_time_ms: \"a\\nb\"\n\"x\\ty\": 1\n", "s.yaml", c, errors));
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0], "s.yaml:1:17: sample_time_ms: expected an integer (got a\\nb)");
  EXPECT_EQ(errors[1], "s.yaml:2:1: x\\ty: unknown key (got x\\ty)");
}

// ---------------------------------------------------------------- committed seeds

struct Target {
  const char* name;
  const char* (*run)(const uint8_t*, size_t);
};
const Target kTargets[] = {
    {"config", wtp::fuzz::run_config},       {"scenario", wtp::fuzz::run_scenario},
    {"program", wtp::fuzz::run_program},     {"c4g_sim_config", wtp::fuzz::run_c4g_sim_config},
    {"c4g_codec", wtp::fuzz::run_c4g_codec}, {"c4g_link", wtp::fuzz::run_c4g_link},
    {"c4g_sim", wtp::fuzz::run_c4g_sim},     {"can", wtp::fuzz::run_can},
};

TEST(FuzzSeeds, EverySeedPassesItsHarness) {
  int seen = 0;
  for (const Target& t : kTargets) {
    for (const std::string& f : files_in(repo_dir() + "/tests/fuzz/corpus/" + t.name)) {
      const std::vector<uint8_t> b = read_bytes(f);
      const char* e = t.run(b.data(), b.size());
      EXPECT_EQ(e, nullptr) << f << ": " << (e ? e : "");
      ++seen;
    }
  }
  EXPECT_GE(seen, 8) << "tests/fuzz/corpus/<target>/ not found from " << repo_dir();
}

// The valid YAML seeds load without a single error (so the fuzzer starts from accepted files).
TEST(FuzzSeeds, YamlSeedsAreValidFiles) {
  const std::string root = repo_dir() + "/tests/fuzz/corpus/";
  const std::vector<std::string> cfgs = files_in(root + "config");
  ASSERT_FALSE(cfgs.empty()) << root << "config: no seeds found";
  for (const std::string& f : cfgs) {
    wtp::Config c;
    wtp::Diagnostics d;
    std::vector<uint8_t> b = read_bytes(f);
    EXPECT_TRUE(wtp::load_config_string(std::string(b.begin(), b.end()), f, c, d)) << d.str();
  }
  for (const std::string& f : files_in(root + "scenario")) {
    wtp::Scenario s;
    wtp::Diagnostics d;
    std::vector<uint8_t> b = read_bytes(f);
    EXPECT_TRUE(wtp::load_scenario_string(std::string(b.begin(), b.end()), f, s, d)) << d.str();
  }
  for (const std::string& f : files_in(root + "program")) {
    wtp::Program p;
    wtp::Diagnostics d;
    std::vector<uint8_t> b = read_bytes(f);
    EXPECT_TRUE(wtp::load_program_string(std::string(b.begin(), b.end()), f, p, d)) << d.str();
    EXPECT_EQ(p.points.size(), 2u);
    EXPECT_EQ(p.path.size(), 1u);
  }
  for (const std::string& f : files_in(root + "c4g_sim_config")) {
    wtp::C4gSimConfig c;
    std::vector<std::string> errors;
    std::vector<uint8_t> b = read_bytes(f);
    EXPECT_TRUE(wtp::parse_c4g_sim_config(std::string(b.begin(), b.end()), f, c, errors)) << errors.size();
  }
}

// The binary C4G seeds are real exchanges: replayed through a link, the start-up completes.
TEST(FuzzSeeds, C4gLinkSeedReachesTheCycle) {
  const std::vector<uint8_t> b = read_bytes(repo_dir() + "/tests/fuzz/corpus/c4g_link/startup_cycles");
  ASSERT_FALSE(b.empty()) << "tests/fuzz/corpus/c4g_link/startup_cycles: seed not found";
  Bytes in{b.data(), b.size()};
  wtp::C4gLink link;
  uint8_t rep[wtp::c4g::kMaxPacketBytes];
  int cycles = 0, syncs = 0, inits = 0;
  while (!in.empty()) {
    const uint8_t op = in.u8();
    if ((op & 7) < 4) {
      size_t got = 0;
      const uint8_t* dg = in.take(in.u16(), got);
      int rl = 0;
      const wtp::C4gEvent ev = link.on_datagram(dg, int(got), 0, rep, rl);
      cycles += ev == wtp::C4gEvent::cycle;
      syncs += ev == wtp::C4gEvent::sync;
      inits += ev == wtp::C4gEvent::init;
    } else if ((op & 7) == 4) {
      for (int i = 0; i < 12; ++i) in.f32();
    }
  }
  EXPECT_EQ(syncs, 11);  // 9 before the init packet, 2 after it
  EXPECT_EQ(inits, 1);
  EXPECT_GE(cycles, 10);
  EXPECT_EQ(link.status().phase, wtp::C4gPhase::cycle);
}

}  // namespace

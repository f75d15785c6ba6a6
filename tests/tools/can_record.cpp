// build/can_record: the TPDO frames the box really sends, recorded from box
// rig runs on the virtual clock (tests/support/sim_rig.hpp: the box, the
// simulated cell and the executive as `wtp sim` boots them): the teaching of
// config/scenarios/d_teach.yaml, the playback of what it taught
// (d_play.yaml), and tests/data/scenarios/can_tour.yaml (drive off, ready,
// guiding, guidance mode, stopping, an aborted tool identification, a fault
// and its reset, a C4G drop, a slot overrun). A test tool: it links the
// engine of tests/support/ like the test binaries do.
//
//   can_record [--config F] [--frames N] [--seed S]
//
// Prints N frames (default 1000) as candump -L lines, "(SEC.USEC) can0
// ID#HEX", the times of run i (0, 1, 2) offset by 10 s + i x 100 s: first
// one frame of each TPDO id and multiplexor value and of each box state
// WTP_State shows, then frames evenly spread over the rest, in time order. Exit 0, 1 when a run
// fails or fewer than N frames were sent, 2 on bad usage.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "../support/sim_rig.hpp"
#include "wtp/can/canopen.hpp"

using namespace wtp;

namespace {

struct Rec {
  int64_t t_ns;
  CanFrame f;
};

// TPDO ids of the configuration (0 = not sent) and whether each is multiplexed.
std::vector<std::pair<uint32_t, bool>> tpdo_ids(const Config& cfg) {
  DiagParams p;
  p.node_id = static_cast<uint8_t>(cfg.can.node_id);
  p.torque_cob_id = cfg.can.torque_cob_id;
  p.slot_cob_id = cfg.can.slot_cob_id;
  p.bus_cob_id = cfg.can.bus_cob_id;
  p.tool_cob_id = cfg.can.tool_cob_id;
  std::vector<std::pair<uint32_t, bool>> v;
  for (int k = 0; k < kDiagTpdoCount; ++k)
    v.push_back({diag_cob_id(p, static_cast<DiagTpdo>(k)), canopen::tpdo_def(k).mux_count > 0});
  return v;
}

// One rig run; its TPDO frames appended to out (time offset t0_ns). False on a failure.
bool run(const Config& cfg, const std::string& scenario, const Program* prog, uint64_t seed, int64_t t0_ns,
         std::vector<Rec>& out, std::vector<RecordedPoint>* taught) {
  Scenario sc;
  std::string err;
  if (!testsupport::load_scenario_file(scenario, sc, &err)) {
    std::fprintf(stderr, "can_record: %s\n", err.c_str());
    return false;
  }
  testsupport::SimRig rig;
  if (!rig.init(cfg, sc, seed, prog, &err)) {
    std::fprintf(stderr, "can_record: %s: %s\n", scenario.c_str(), err.c_str());
    return false;
  }
  rig.can_tx().record(size_t(sc.duration * 4000.0) + 1000);  // far above the box's frame rate
  rig.run();
  const auto ids = tpdo_ids(cfg);
  for (const testsupport::CanTxLog::Sent& s : rig.can_tx().sent())
    for (const auto& id : ids)
      if (id.first != 0 && s.f.id == id.first) out.push_back({t0_ns + 10'000'000'000 + s.t_ns, s.f});
  if (taught) *taught = rig.taught_points();
  return true;
}

// n frames: one per (id, multiplexor value) and per WTP_State state first, then evenly spread.
std::vector<Rec> select(const std::vector<Rec>& all, size_t n, const std::vector<std::pair<uint32_t, bool>>& ids) {
  std::vector<bool> take(all.size(), false);
  std::set<std::pair<uint32_t, int>> seen;
  size_t taken = 0;
  for (size_t i = 0; i < all.size() && taken < n; ++i) {
    const CanFrame& f = all[i].f;
    int key = -1;
    for (const auto& id : ids)
      if (id.first == f.id && id.second) key = f.data[0];
    if (f.id == ids[0].first) key = f.data[0];  // WTP_State: the box state
    if (seen.insert({f.id, key}).second) {
      take[i] = true;
      ++taken;
    }
  }
  const size_t rest = all.size() - taken, want = n - taken;
  size_t k = 0, picked = 0;
  for (size_t i = 0; i < all.size() && picked < want; ++i) {
    if (take[i]) continue;
    if ((k * want) / rest != ((k + 1) * want) / rest) {  // evenly spaced over the frames left
      take[i] = true;
      ++picked;
    }
    ++k;
  }
  std::vector<Rec> out;
  for (size_t i = 0; i < all.size(); ++i)
    if (take[i]) out.push_back(all[i]);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config = "config/cell.yaml";
  size_t frames = 1000;
  uint64_t seed = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc) config = argv[++i];
    else if (a == "--frames" && i + 1 < argc) frames = std::strtoul(argv[++i], nullptr, 0);
    else if (a == "--seed" && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 0);
    else {
      std::fprintf(stderr, "usage: can_record [--config F] [--frames N] [--seed S]\n");
      return 2;
    }
  }
  Config cfg;
  std::string err;
  if (!testsupport::load_config_file(config, cfg, &err)) {
    std::fprintf(stderr, "can_record: %s\n", err.c_str());
    return 1;
  }
  std::vector<Rec> all;
  std::vector<RecordedPoint> taught;
  if (!run(cfg, "config/scenarios/d_teach.yaml", nullptr, seed, 0, all, &taught)) return 1;
  const Program prog = testsupport::SimRig::program_of(taught);
  if (prog.points.empty()) {
    std::fprintf(stderr, "can_record: d_teach.yaml taught no point\n");
    return 1;
  }
  if (!run(cfg, "config/scenarios/d_play.yaml", &prog, seed, 100'000'000'000, all, nullptr)) return 1;
  if (!run(cfg, "tests/data/scenarios/can_tour.yaml", nullptr, seed, 200'000'000'000, all, nullptr)) return 1;
  if (all.size() < frames) {
    std::fprintf(stderr, "can_record: only %zu TPDO frames sent, %zu asked\n", all.size(), frames);
    return 1;
  }
  for (const Rec& r : select(all, frames, tpdo_ids(cfg))) {
    std::printf("(%lld.%06lld) can0 %03X#", static_cast<long long>(r.t_ns / 1'000'000'000),
                static_cast<long long>((r.t_ns / 1000) % 1'000'000), r.f.id);
    for (int b = 0; b < r.f.dlc; ++b) std::printf("%02X", r.f.data[static_cast<size_t>(b)]);
    std::printf("\n");
  }
  return 0;
}

// Writes the binary seed inputs of the fuzz targets (formats in fuzz_harness.hpp) into
// DIR/<target>/: valid C4G start-up + cycle exchanges (the simulated controller talking to the
// box-side link), init and cycle packets, a valid pendant stream, a taught program.
// Usage: seedgen DIR   (scripts/fuzz.sh seeds)
#include <cstdio>
#include <string>
#include <sys/stat.h>
#include <vector>

#include "fuzz_harness.hpp"

namespace {

using Buf = std::vector<uint8_t>;

bool write(const std::string& dir, const std::string& target, const std::string& name, const Buf& b) {
  ::mkdir(dir.c_str(), 0755);
  const std::string d = dir + "/" + target;
  ::mkdir(d.c_str(), 0755);
  const std::string path = d + "/" + name;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return false;
  const bool ok = std::fwrite(b.data(), 1, b.size(), f) == b.size();
  return std::fclose(f) == 0 && ok;
}

void put_u16(Buf& b, int v) {
  b.push_back(uint8_t(v & 0xFF));
  b.push_back(uint8_t((v >> 8) & 0xFF));
}
void put_f32(Buf& b, float v) {
  uint8_t t[4];
  wtp::c4g::put_f32(t, v);
  b.insert(b.end(), t, t + 4);
}

// c4g_link record of one datagram, dt_units x 125 us after the previous record.
void link_datagram(Buf& b, int dt_units, const uint8_t* p, int n) {
  b.push_back(uint8_t((dt_units << 3) | 0));
  put_u16(b, n);
  b.insert(b.end(), p, p + n);
}

// A controller + link exchange: `cycles` cycle packets after the handshake; optional client
// restart after `restart_at` cycles; references held at the actual position.
Buf link_session(const wtp::C4gSimConfig& cfg, int cycles, int restart_at, bool with_refs) {
  wtp::C4gSimController sim(cfg);
  wtp::C4gLinkParams prm;
  prm.velocity_scale = cfg.velocity_scale;
  wtp::C4gLink link(prm);
  uint8_t pkt[1500], rep[1500];
  Buf out;
  double t = 0.0;
  for (int i = 0, c = 0; c < cycles && i < 200; ++i) {
    sim.advance(0.002);
    t += 0.002;
    if (c == restart_at) sim.client_restart();
    const int n = sim.make_packet(t, pkt, int(sizeof pkt));
    if (n <= 0) continue;
    if (sim.phase() == wtp::C4gSimPhase::cycle || n == wtp::c4g::kCycleBytes) ++c;
    link_datagram(out, 16, pkt, n);
    int rl = 0;
    const wtp::C4gEvent ev = link.on_datagram(pkt, n, int64_t(t * 1e9), rep, rl);
    if (with_refs && ev == wtp::C4gEvent::cycle) {
      out.push_back(4);  // set_references at the actual position, zero velocity
      for (int k = 0; k < 6; ++k) put_f32(out, float(link.actual().q_rad[k]));
      for (int k = 0; k < 6; ++k) put_f32(out, 0.0f);
      out.push_back(7);  // rebuild_reply
      wtp::Joints z = wtp::Joints::Zero();
      link.set_references(link.actual().q_rad.cast<float>().cast<double>(), z);
      link.rebuild_reply(rep, rl);
    }
    if (rl > 0) sim.on_reply(rep, rl, t + 1e-4);
  }
  out.push_back(5);  // poll
  return out;
}

// c4g_sim: config selector, then `n` make-and-answer steps of 2 ms, optional extra ops.
Buf sim_ops(uint8_t sel, int n, const std::vector<std::pair<int, uint8_t>>& extra) {
  Buf b{sel};
  for (int i = 0; i < n; ++i) {
    for (const auto& e : extra)
      if (e.first == i) b.push_back(e.second);
    b.push_back(uint8_t((8 << 3) | 0));
  }
  return b;
}

Buf pendant_record(int step_ms, bool sample, const wtp::CanFrame& f) {
  Buf b{uint8_t((step_ms & 0x7F) | (sample ? 0x80 : 0))};
  uint8_t rec[wtp::kCanRecordBytes];
  wtp::can_frame_to_record(f, rec);
  b.insert(b.end(), rec, rec + wtp::kCanRecordBytes);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: seedgen DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  bool ok = true;
  wtp::C4gSimConfig plain;
  plain.drive_on_delay_s = 0.0;
  wtp::C4gSimConfig mapped = wtp::fuzz::sim_config(1 | 4);

  // c4g_link: start-up + cycles, a permuted/calibrated controller, a client restart.
  ok &= write(dir, "c4g_link", "startup_cycles", link_session(plain, 12, -1, true));
  ok &= write(dir, "c4g_link", "startup_mapped", link_session(mapped, 8, -1, false));
  ok &= write(dir, "c4g_link", "client_restart", link_session(plain, 10, 4, true));

  // c4g_codec: an accepted init packet followed by a cycle packet; a cycle packet alone.
  {
    // Packets of a controller answered by a link, so its handshake completes.
    auto packets = [](const wtp::C4gSimConfig& cfg, Buf& init, Buf& cyc) {
      wtp::C4gSimController sim(cfg);
      wtp::C4gLinkParams prm;
      prm.velocity_scale = cfg.velocity_scale;
      wtp::C4gLink link(prm);
      uint8_t pkt[1500], rep[1500];
      for (int i = 0; i < 16; ++i) {
        sim.advance(0.002);
        const int n = sim.make_packet(0.002 * i, pkt, int(sizeof pkt));
        if (n == wtp::c4g::kInitBytes) init.assign(pkt, pkt + n);
        if (n == wtp::c4g::kCycleBytes) cyc.assign(pkt, pkt + n);
        int rl = 0;
        link.on_datagram(pkt, n, int64_t(i) * 2000000, rep, rl);
        if (rl > 0) sim.on_reply(rep, rl, 0.002 * i + 1e-4);
      }
    };
    Buf init, cyc;
    packets(mapped, init, cyc);
    Buf a{0};
    a.insert(a.end(), init.begin(), init.end());
    a.insert(a.end(), cyc.begin(), cyc.end());
    ok &= init.size() == 1200 && cyc.size() == 228;
    ok &= write(dir, "c4g_codec", "init_then_cycle", a);
    Buf init2, cyc2;
    packets(plain, init2, cyc2);
    Buf c{1};
    c.insert(c.end(), cyc2.begin(), cyc2.end());
    ok &= cyc2.size() == 228;
    ok &= write(dir, "c4g_codec", "cycle_default_calib", c);
  }

  // c4g_sim: handshake + cycles; with a restart; with an exit request; permuted config.
  ok &= write(dir, "c4g_sim", "startup_cycles", sim_ops(4, 30, {}));
  ok &= write(dir, "c4g_sim", "restart", sim_ops(4, 40, {{20, 4}}));
  ok &= write(dir, "c4g_sim", "exit", sim_ops(4 | 2, 30, {{20, 6}, {25, 7}}));
  ok &= write(dir, "c4g_sim", "mapped", sim_ops(1 | 4, 20, {{16, 5}}));

  // can: released -> center (debounced), record_point press, release; then a bad CRC frame.
  {
    Buf s;
    wtp::PendantFrame f;
    const uint8_t chan[] = {0, 0, 1, 1, 1, 1, 1, 0, 0, 2};
    const uint8_t btn[] = {0, 0, 0, 0, 1, 1, 0, 0, 32, 0};
    for (int i = 0; i < 10; ++i) {
      f.chan_a = f.chan_b = chan[i];
      f.buttons = btn[i];
      f.counter = uint8_t(i & 15);
      const Buf r = pendant_record(10, true, wtp::encode_pendant(f));
      s.insert(s.end(), r.begin(), r.end());
    }
    ok &= write(dir, "can", "pendant_stream", s);
    f.counter = 10;
    Buf bad = pendant_record(10, true, wtp::encode_pendant(f, true));
    f.counter = 11;
    f.chan_a = 1;
    f.chan_b = 0;  // channels disagree
    const Buf r2 = pendant_record(30, true, wtp::encode_pendant(f));
    bad.insert(bad.end(), r2.begin(), r2.end());
    ok &= write(dir, "can", "bad_crc_disagree", bad);
  }

  // program: a taught program with points and a path.
  {
    wtp::Program p;
    p.created = "2026-12-12T10:00:00Z";
    for (int i = 0; i < 3; ++i) {
      wtp::ProgramPoint q;
      q.t_s = 2.0 + i;
      q.joints << 0.1 * i, 0.2, -1.5708, 0.0, 1.5708, -0.3 * i;
      q.tcp << 0.8, 0.1 * i, 0.9;
      q.quat = wtp::Quat(0.0, 1.0, 0.0, 0.0);
      (i < 2 ? p.points : p.path).push_back(q);
    }
    const std::string s = wtp::serialize_program(p);
    ok &= write(dir, "program", "taught.yaml", Buf(s.begin(), s.end()));
  }
  if (!ok) std::fprintf(stderr, "seedgen: could not write every seed under %s\n", dir.c_str());
  return ok ? 0 : 1;
}

// The box's slot table and its I/O shell (the only code that calls a port).
#include "wtp/box/box.hpp"

#include "stages.hpp"

#include <algorithm>

namespace wtp {

// ------------------------------------------------------------------ the rows: one control cycle's data flow
//
// Each row wires stage functions (src/box/stages.hpp) to the
// hand-offs of the bus (include/wtp/box/core.hpp) and the frame I/O; read
// top to bottom they are the data flow of a cycle:
//
//   c4g_receive  datagrams, command            -> replies, frame gate           (link)
//   adc_sample   scans                         -> volts                         (sense)
//   ft_filter    scans                         -> filtered volts                (sense)
//   pendant_rx   CAN frames                    -> pendant monitor; SDO answers  (pendant, diag)
//   wrench       link view, command, verdict', pendant' -> wrench at P, drift   (sense)
//   admittance   link, wrench, verdict', command', pendant' -> motion ref      (motion)
//   safety       pendant, link, wrench, motion -> verdict, command; EMCY, summary; buttons -> motion;
//                                                 taught points -> program events, playback (safety, teach)
//   c4g_send     command                       -> the cycle's reply; a refused one -> command (link)
//   record       everything published          -> log row, sent kinematics      (record)
//   diag_tx      everything published          -> heartbeat, EMCY, TPDOs        (diag)
//
// (' = the previous cycle's value.)
namespace flow {

void c4g_receive(FrameIo& io, BoxCore& c, const exec::SlotTick& t) {
  io.frame = stage::c4g_receive(io.in.c4g, t, c.link, io.out.c4g, c.bus.command);
}

void adc_sample(FrameIo& io, BoxCore& c, const exec::SlotTick&) { stage::adc_sample(io.in.scan, c.p.sense, c.sense); }

// The volts are converted only in minor 0, where the control cycle reads them.
void ft_filter(FrameIo& io, BoxCore& c, const exec::SlotTick& t) {
  stage::ft_filter(io.in.scan, c.p.sense, t.minor == 0, c.sense);
}

void pendant_rx(FrameIo& io, BoxCore& c, const exec::SlotTick& t) {
  stage::pendant_rx(io.in.can, t.t_ns, c.pendant);
  stage::canopen_rx(io.in.can, t.t_ns, c.diag, io.out.can);
}

void wrench(FrameIo&, BoxCore& c, const exec::SlotTick& t) {
  stage::link_view(c.link, t.t_ns, c.bus.link);  // the controller as this control cycle sees it
  stage::wrench(c.bus.link, c.bus.command, c.bus.verdict, c.bus.pendant, c.bus.tool, c.p.cell, c.p.sense, c.sense,
                c.bus.wrench);
}

void admittance(FrameIo& io, BoxCore& c, const exec::SlotTick& t) {
  if (!c.bus.command.valid) {
    if (!stage::command_seed(c.bus.link, c.bus.command)) return;  // nothing to move before the C4G reported
    guidance::seed(c.bus.command.q_rad, c.motion.guide);
  }
  const stage::MotionInputs in{c.bus.link, c.bus.wrench, c.bus.verdict, c.bus.command, c.bus.pendant};
  stage::motion(in, c.p.cell, c.p.motion, t.dt_s, stage::log_time_s(t.t_ns, c.log), c.motion, c.bus.motion,
                stage::MotionReports{c.bus.tool, io.out.tool, io.out.program});
}

void safety(FrameIo& io, BoxCore& c, const exec::SlotTick& t) {
  Bus& bus = c.bus;
  stage::pendant_sample(t.t_ns, c.pendant, bus.pendant);
  // The longest overrun run since the previous cycle (a burst of a 10 kHz
  // slot that ended before this read still counts).
  ExecView& ex = io.in.exec;
  const stage::SafetyEnv env{io.in.shutdown_request, int(ex.worst_streak), ex.worst_slot};
  ex.worst_streak = 0;
  ex.worst_slot = -1;
  ButtonMask edges = 0;
  Enable enable = Enable::unknown;
  stage::safety_edges(bus.pendant, env, c.safety, edges, enable);
  // A reset (device released) also clears the link's latches whose cause is gone.
  if ((edges & button_bit(Button::reset)) && enable == Enable::released) {
    stage::link_reset(t.t_ns, c.link);
    stage::link_view(c.link, t.t_ns, bus.link);
  }
  stage::safety(bus.pendant, edges, enable, bus.link, bus.wrench, bus.motion, env, c.p.cell, c.p.safety, t.dt_s,
                c.safety, bus.verdict, bus.command);
  stage::diag_faults(bus.verdict, c.diag);
  stage::log_faults(bus.verdict, c.log);
  if (stage::safety_exit_due(env, bus.verdict, c.safety)) stage::link_exit(c.link);
  // Buttons of the motion sources (mode in any state; override and step in playback).
  stage::motion_buttons(edges, bus.verdict, bus.command, bus.wrench, c.p.cell, c.p.motion, c.motion);
  // Teaching: taught points and path samples for the program writer, taught points played at once.
  const int first = io.out.program.n;
  stage::teach(bus.verdict, edges, bus.command, stage::log_time_s(t.t_ns, c.log), c.p.cell, c.teach,
               io.out.program);
  stage::playback_append(io.out.program, first, c.p.motion, c.motion.play, bus.motion);
  stage::program_edit(edges, bus.verdict.state, bus.command, stage::log_time_s(t.t_ns, c.log), c.p.cell,
                      c.motion.play, io.out.program, bus.motion);
}

void c4g_send(FrameIo& io, BoxCore& c, const exec::SlotTick&) { stage::c4g_send(c.link, io.out.c4g, c.bus.command); }

void record(FrameIo& io, BoxCore& c, const exec::SlotTick& t) {
  const Bus& bus = c.bus;
  const C4gLinkDiag lc = stage::link_diag(c.link, io.in.c4g.foreign, io.in.c4g.overflow);
  const stage::RecordInputs in{bus.verdict, bus.pendant, bus.wrench, bus.motion, bus.command, bus.link, lc,
                               c.motion.guide, c.motion.play, c.motion.ident, c.teach.recorder, c.sense.filt.volts,
                               io.in.record_dropped};
  stage::record(in, t.t_ns, c.p.cell, c.p.motion.guide.adm.friction, c.log, io.out.record, c.bus.sent);
  io.out.record_ready = io.out.record.t >= -1e-9;
}

void diag_tx(FrameIo& io, BoxCore& c, const exec::SlotTick& t) {
  const Bus& bus = c.bus;
  const C4gLinkDiag lc = stage::link_diag(c.link, io.in.c4g.foreign, io.in.c4g.overflow);
  const stage::DiagInputs in{bus.verdict,          bus.pendant,
                             bus.wrench,           bus.sent,
                             c.motion.guide,       c.motion.ident.diag,
                             io.in.exec,         lc,
                             io.in.can.status,   bus.motion.program_loaded,
                             c.teach.recorder.recording(), c.safety.shutdown.done(),
                             c.p.safety.overrun_fault};
  stage::diag_tx(in, t.t_ns, c.diag, io.out.can);
}

}  // namespace flow

// Slot table: name, period (100 us minor frames), phase, budget (us).
// io_in and io_out bracket every minor frame. c4g_receive runs in every
// minor frame too: a packet of the controller starts the major frame at once
// (the frame gate follows it), so every 500 Hz slot runs in the minor frame
// the packet arrived in and the reply leaves at its end. diag_tx runs in the
// middle of the major frame, away from the control slots; its scheduler
// sends each frame at its own period (heartbeat 100 ms, diagnostics 20-100
// ms), so a call sends one or two frames.
#define WTP_ROW(fn) [](Box& b, const exec::SlotTick& t) { flow::fn(b.io, b.core, t); }
constexpr exec::Slot<Box> kBoxSlots[kBoxSlotCount] = {
    {{"io_in", 1, 0, 12}, &io_in},
    {{"c4g_receive", 1, 0, 6}, WTP_ROW(c4g_receive)},
    {{"adc_sample", 1, 0, 4}, WTP_ROW(adc_sample)},
    {{"ft_filter", 1, 0, 3}, WTP_ROW(ft_filter)},
    {{"pendant_rx", 1, 0, 5}, WTP_ROW(pendant_rx)},
    {{"wrench", 20, 0, 6}, WTP_ROW(wrench)},
    {{"admittance", 20, 0, 25}, WTP_ROW(admittance)},
    {{"safety", 20, 0, 8}, WTP_ROW(safety)},
    {{"c4g_send", 20, 0, 6}, WTP_ROW(c4g_send)},
    {{"record", 20, 0, 6}, WTP_ROW(record)},
    {{"diag_tx", 20, 10, 40}, WTP_ROW(diag_tx)},
    {{"io_out", 1, 0, 12}, &io_out},
};
#undef WTP_ROW
static_assert(exec::table_ok(kBoxSlots), "box slot table");
static_assert(exec::worst_minor_budget_us(kBoxSlots) <= 100, "the budgets of one minor frame exceed 100 us");
static_assert(exec::names_equal(kBoxSlots[kBoxGateSlot].spec.name, "c4g_receive") &&
                  kBoxSlots[kBoxGateSlot].spec.period_minor == 1,
              "the frame gate follows c4g_receive, a slot of every minor frame");

int box_slot_index(const char* name) {
  for (size_t i = 0; i < kBoxSlotCount; ++i)
    if (name != nullptr && exec::names_equal(kBoxSlots[i].spec.name, name)) return int(i);
  return -1;
}

bool Box::init(const Config& cfg, const BoxPorts& p, const BoxSinks& s, const BoxOptions& opt, std::string* err) {
  if (!p.sensor || !p.c4g || !p.can) {
    if (err) *err = "box: a port is missing";
    return false;
  }
  ports = p;
  sinks = s;
  return box_init(core, cfg, p.sensor->format(), opt, err);
}

void io_in(Box& b, const exec::SlotTick& t) {
  FrameInputs& in = b.io.in;
  in.scan.status = SensorStatus::ok;
  in.scan.n = b.ports.sensor->read_scans(in.scan.scans.data(), kIoScans, in.scan.status);
  if (in.scan.n < 0) in.scan.n = 0;
  // Every receive path reads a bounded number of frames / datagrams (the ports
  // bound their reads per call): a flood costs the same as a busy bus.
  in.can.n = std::max(0, b.ports.can->receive_at(in.can.frames.data(), kIoCanRx, t.t_ns));
  in.c4g.drained = false;  // true once the port has nothing more (misses are counted only then)
  while (in.c4g.n < kIoC4gRx) {
    if (b.ports.c4g->receive(in.c4g.datagrams[size_t(in.c4g.n)]) <= 0) {
      in.c4g.drained = true;
      break;
    }
    ++in.c4g.n;
  }
  in.shutdown_request = b.shutdown_req.load(std::memory_order_relaxed);
  // Status counters for the diagnostics: once per 20 minor frames.
  const bool refresh = b.stats_countdown-- <= 0;
  if (refresh) {
    b.stats_countdown = int(exec::kMinorsPerMajor) - 1;
    in.can.status = b.ports.can->status();
    in.c4g.foreign = b.ports.c4g->foreign_dropped();
    in.c4g.overflow = b.ports.c4g->overflow_dropped();
  }
  if (b.ex != nullptr) {
    // The executive's measurements up to the previous slot. The longest
    // overrun run accumulates until the safety slot reads it; the per-slot
    // figures for the diagnostics are refreshed once per 20 minor frames.
    exec::ExecutiveCore& ex = *b.ex;
    int slot = -1;
    const uint32_t w = ex.take_worst_streak(slot);
    if (w > in.exec.worst_streak) {
      in.exec.worst_streak = w;
      in.exec.worst_slot = slot;
    }
    if (refresh) {
      in.exec.slot_count = int(std::min<size_t>(ex.size(), size_t(kIoSlots)));
      for (int i = 0; i < in.exec.slot_count; ++i) {
        const exec::SlotStats& st = ex.stats(size_t(i));
        SlotDiag& d = in.exec.slots[size_t(i)];
        d.max_exec_us = double(st.max_ns) * 1e-3;
        d.budget_us = ex.spec(size_t(i)).budget_us;
        d.overruns = uint32_t(st.overruns);
      }
    }
  }
}

void io_out(Box& b, const exec::SlotTick&) {
  FrameOutputs& out = b.io.out;
  FrameInputs& in = b.io.in;
  // The controller's replies first: they are the ones with a deadline.
  for (int i = 0; i < out.c4g.n; ++i) {
    const C4gOutgoing& o = out.c4g.datagrams[size_t(i)];
    int64_t sent = 0;
    const bool ok = b.ports.c4g->send(o.bytes.data(), o.len, o.dst_addr, o.dst_port, sent);
    if (ok && o.cycle_reply && in.c4g.n_sent < kIoC4gTx) in.c4g.sent[size_t(in.c4g.n_sent++)] = C4gSent{o.rx_ns, sent};
  }
  out.c4g.n = 0;
  for (int i = 0; i < out.can.n; ++i) b.ports.can->send(out.can.frames[size_t(i)]);
  out.can.n = 0;
  if (out.record_ready) {
    if (b.sinks.record && !b.sinks.record(b.sinks.record_ctx, out.record)) ++in.record_dropped;
    out.record_ready = false;
  }
  for (int i = 0; i < out.program.n; ++i)
    if (b.sinks.program && !b.sinks.program(b.sinks.program_ctx, out.program.events[size_t(i)])) ++in.program_dropped;
  out.program.n = 0;
  if (out.tool.ready && b.sinks.tool) b.sinks.tool(b.sinks.tool_ctx, out.tool.result);
  out.tool.ready = false;
}

}  // namespace wtp

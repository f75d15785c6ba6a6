// Layer 4: the per-minor-frame I/O of the box, a plain struct between the two
// I/O slots and the pure slots. io_in (first in every minor frame) fills the
// "in" part from the ports and the executive; the pure slots read it and fill
// the "out" part; io_out (last in every minor frame) sends that and clears it.
// Nothing here points anywhere: a unit test builds one with literal values.
#pragma once
#include <array>
#include <cstdint>

#include "wtp/link/c4g.hpp"
#include "wtp/can/can.hpp"
#include "wtp/exec/exec.hpp"
#include "wtp/identify/identify.hpp"
#include "wtp/math/io_types.hpp"
#include "wtp/program/recorder.hpp"
#include "wtp/box/runlog.hpp"
#include "wtp/sense/sense.hpp"

namespace wtp {

constexpr int kIoScans = sense::kMaxScansPerSlot;  ///< DAQ scans taken per minor frame at most
constexpr int kIoCanRx = 8;                        ///< CAN frames taken per minor frame at most
constexpr int kIoCanTx = DiagScheduler::kMaxFramesPerStep;  ///< CAN frames sent per minor frame at most
constexpr int kIoC4gRx = 4;                        ///< C4G datagrams waiting at most (a FIFO)
constexpr int kIoC4gTx = 4;                        ///< C4G datagrams sent per minor frame at most
constexpr int kIoProgramEvents = Recorder::kMaxEventsPerStep + 2;  ///< program events per minor frame (+ a refused play, an edit)
constexpr int kIoSlots = kDiagMaxSlots;            ///< executive slots mirrored for diagnostics

/// One datagram for the controller.
struct C4gOutgoing {
  std::array<uint8_t, c4g::kMaxPacketBytes> bytes{};  ///< payload, first `len` bytes
  int len = 0;                 ///< 1..kMaxPacketBytes
  uint32_t dst_addr = 0;       ///< destination IPv4 (host order; 0 on the simulated link)
  uint16_t dst_port = 0;       ///< destination UDP port
  bool cycle_reply = false;    ///< the reply to a cycle packet (its latency is measured)
  int64_t rx_ns = 0;           ///< arrival of the packet it answers (cycle replies)
};

/// A reply that left, fed back to the link's latency statistics.
struct C4gSent {
  int64_t rx_ns = 0;    ///< arrival of the packet answered
  int64_t sent_ns = 0;  ///< when the reply left
};

/// The outcome of a tool identification (README "Tool identification"),
/// handed once, when the run ends, to the tool writer (BoxSinks::tool): it
/// writes --tool-out when the fit was applied and reports every outcome.
struct ToolResult {
  uint32_t seq = 0;           ///< 1, 2, ...: identification outcomes since boot
  bool applied = false;       ///< accepted and applied to the gravity compensation and the gauge bias
  double duration_s = 0.0;    ///< from the start of state identify to the outcome, s
  ident::FitResult fit{};     ///< the fit (reason aborted after an abort; a refusal keeps its figures)
  ident::FitLimits limits{};  ///< the acceptance limits it was judged against
};

/// What the executive measured, as the box's slots see it.
struct ExecView {
  uint32_t worst_streak = 0;                       ///< longest run of consecutive overruns of any slot since the safety slot read it
  int worst_slot = -1;                             ///< that slot's table index (-1 none)
  int slot_count = 0;                              ///< slots mirrored (0..kIoSlots)
  std::array<SlotDiag, kIoSlots> slots{};          ///< max execution time, budget, overruns per slot (refreshed every 2 ms)
};

/// The minor frame's DAQ scans.
struct ScanInbox {
  std::array<RawScan, kIoScans> scans{};  ///< oldest first
  int n = 0;                              ///< 0..kIoScans
  SensorStatus status = SensorStatus::ok; ///< the DAQ read's status
};

/// CAN frames received in the minor frame and the bus status.
struct CanInbox {
  std::array<CanFrame, kIoCanRx> frames{};  ///< oldest first
  int n = 0;                                ///< 0..kIoCanRx
  CanBusStatus status{};                    ///< the CAN port's status (refreshed every 2 ms)
};

/// C4G datagrams not handled yet and the replies that left.
struct C4gInbox {
  std::array<C4gDatagram, kIoC4gRx> datagrams{};  ///< a FIFO, oldest first (c4g_receive takes them)
  int n = 0;                                      ///< 0..kIoC4gRx
  bool drained = true;                            ///< io_in emptied the C4G port (false: the FIFO filled first)
  uint64_t foreign = 0;                           ///< datagrams the port dropped as foreign (cumulative)
  uint64_t overflow = 0;                          ///< datagrams the C4G socket's queue had no room for (cumulative)
  std::array<C4gSent, kIoC4gTx> sent{};           ///< cycle replies that left in the previous minor frame
  int n_sent = 0;                                 ///< 0..kIoC4gTx
};

/// The "in" part: filled by io_in at the start of every minor frame.
struct FrameInputs {
  ScanInbox scan{};                 ///< DAQ
  CanInbox can{};                   ///< CAN
  C4gInbox c4g{};                   ///< C4G
  ExecView exec{};                  ///< the executive's statistics
  bool shutdown_request = false;    ///< an orderly exit was asked for
  uint32_t record_dropped = 0;      ///< log rows the ring refused (cumulative)
  uint32_t program_dropped = 0;     ///< program events the ring refused (cumulative)
};

/// Datagrams for the controller.
struct C4gOutbox {
  std::array<C4gOutgoing, kIoC4gTx> datagrams{};
  int n = 0;  ///< 0..kIoC4gTx
};

/// CAN frames to send.
struct CanOutbox {
  std::array<CanFrame, kIoCanTx> frames{};
  int n = 0;  ///< 0..kIoCanTx
};

/// Taught points and path samples for the program writer.
struct ProgramOutbox {
  std::array<ProgramEvent, kIoProgramEvents> events{};
  int n = 0;  ///< 0..kIoProgramEvents
};

/// A tool identification's outcome for the tool writer.
struct ToolOutbox {
  ToolResult result{};              ///< the outcome
  bool ready = false;               ///< result is to be handed to the tool writer
};

/// The "out" part: filled by the slots, sent and cleared by io_out at the end of the minor frame.
struct FrameOutputs {
  C4gOutbox c4g{};                  ///< replies and handshake answers
  CanOutbox can{};                  ///< SDO answers, heartbeat, EMCY, TPDOs
  CycleRecord record{};             ///< this cycle's log row
  bool record_ready = false;        ///< record is to be pushed
  ProgramOutbox program{};          ///< program events
  ToolOutbox tool{};                ///< a tool identification's outcome
};

/// The per-minor-frame I/O struct.
struct FrameIo {
  FrameInputs in{};                                  ///< io_in -> the slots
  exec::FrameStart frame = exec::FrameStart::clock;  ///< frame gate: set by c4g_receive, read by the executive right after it
  FrameOutputs out{};                                ///< the slots -> io_out
};

}  // namespace wtp

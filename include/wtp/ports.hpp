// Layer 3 interfaces: the only way the executive talks to hardware (or to the
// simulated cell). Implementations: Comedi / C4G UDP / SocketCAN on the box,
// in-process simulated peers for `board: sim`. All calls are non-blocking
// unless stated; none allocates after open().
#pragma once
#include <array>
#include <cstdint>
#include <cstddef>

namespace wtp {

constexpr int kFtChannels = 6;  ///< gauge channels of the F/T sensor

/// One 6-channel scan as the DAQ delivers it: raw counts, 0..maxdata.
struct RawScan {
  std::array<uint32_t, kFtChannels> counts{};
};

/// How raw counts map to volts (per channel: linear between min and max).
struct AdcFormat {
  uint32_t maxdata = 65535;                ///< largest raw count (2^bits - 1)
  std::array<double, kFtChannels> min_v{};  ///< volts at count 0
  std::array<double, kFtChannels> max_v{};  ///< volts at count maxdata
};

/// Result codes of SensorPort::read_scans.
enum class SensorStatus : uint8_t { ok = 0, read_error = 1, overflow = 2 };

/// Streaming F/T DAQ (Comedi on the box, the sensor physics in sim).
class SensorPort {
 public:
  virtual ~SensorPort() = default;
  /// Copies up to max_scans complete scans that are available now, oldest
  /// first, into out; never blocks. Returns the count (0..max_scans) and sets
  /// status (read_error / overflow on a broken stream; count is then 0).
  virtual int read_scans(RawScan* out, int max_scans, SensorStatus& status) = 0;
  /// Count-to-volt mapping of the configured channels and range.
  virtual AdcFormat format() const = 0;
};

/// Datagram link to the C4G controller (UDP on the box, simulated controller in sim).
class C4gPort {
 public:
  virtual ~C4gPort() = default;
  /// Waits until a datagram from the accepted peer is there or until the
  /// absolute deadline (CLOCK_MONOTONIC ns; virtual time in sim) passes.
  /// Returns its length (copied into buf, truncated to cap) or 0 on timeout,
  /// -1 on a socket error. Datagrams from other sources are counted and dropped.
  virtual int receive(uint8_t* buf, int cap, int64_t deadline_ns) = 0;
  /// Sends one datagram to the peer. Returns false on error.
  virtual bool send(const uint8_t* buf, int len) = 0;
  /// Datagrams dropped because they came from another address.
  virtual uint64_t foreign_dropped() const = 0;
};

/// A classic CAN frame (the payload of `struct can_frame`).
struct CanFrame {
  uint32_t id = 0;      ///< 11-bit identifier (bit 31 set: error frame)
  uint8_t dlc = 0;      ///< 0..8
  std::array<uint8_t, 8> data{};
};

/// Bus state as the port sees it.
struct CanBusStatus {
  uint64_t rx_frames = 0, tx_frames = 0, tx_dropped = 0, error_frames = 0;
  uint8_t state = 0;  ///< 0 error-active, 1 warning, 2 passive, 3 bus-off
  uint16_t tx_err = 0, rx_err = 0;
};

/// CAN bus (SocketCAN raw socket, UDP tunnel on loopback, or in-process sim bus).
class CanPort {
 public:
  virtual ~CanPort() = default;
  /// Copies up to max frames that have arrived into out; never blocks.
  virtual int receive(CanFrame* out, int max) = 0;
  /// Queues one frame; never blocks (a full queue drops and counts it).
  virtual bool send(const CanFrame& f) = 0;
  virtual CanBusStatus status() const = 0;
};

}  // namespace wtp

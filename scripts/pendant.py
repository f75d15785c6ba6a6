#!/usr/bin/python3
"""Simulated enabling-device / pendant unit for the wtp box (CONTRACT section 7).

Sends the pendant frame (id 0x181, DLC 8) every 10 ms with the alive counter
and the CRC-8 SAE J1850, and shows the box's frames (heartbeat, EMCY,
diagnostics) decoded with board/wtp.dbc (parsed here; no cantools needed).

Buses:
  --bus socketcan --channel vcan0      SocketCAN (python3-can, or the socket module)
  --bus udp --port N                   16-byte struct can_frame records in UDP on
                                       loopback: the box listens on N, this script
                                       binds N+1 (--local-port) and sends to N.

Interactive (a terminal, no --script): keys
  c center   r release   p panic
  k record_point   t record_toggle   y play   s stop   x reset   b bias
  e toggle bad CRC   q quit
Scripted (non-interactive, for tests):
  --script "0:released 0.5:center 2:record_point 3:released"
  events are TIME:WORD, WORD one of released|center|panic, a button name
  (pressed for --press-s), or silent|talk (stop / resume sending),
  bad_crc|good_crc. Runs for --duration s (default: last event + 1 s) and
  prints every received frame, decoded, one per line (--json: JSON lines).
Exit status: 0 ok, 1 bus error, 2 usage error.
"""
import argparse
import json
import os
import re
import select
import socket
import struct
import sys
import time

BUTTONS = ["record_point", "record_toggle", "play", "stop", "reset", "bias"]
POSITIONS = {"released": 0, "center": 1, "panic": 2}
PENDANT_ID = 0x181
RECORD = struct.Struct("<IB3x8s")  # struct can_frame: can_id (LE), can_dlc, pad, res0, res1, data[8]


def crc8_j1850(data):
    """CRC-8 SAE J1850: poly 0x1D, init 0xFF, xor-out 0xFF (check "123456789" = 0x4B)."""
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def pendant_frame(chan_a, chan_b, buttons, counter, bad_crc=False):
    """The 8 data bytes of a pendant frame."""
    d = bytearray(8)
    d[0] = (chan_a & 3) | ((chan_b & 3) << 2)
    d[1] = buttons & 0x3F
    d[6] = counter & 0x0F
    d[7] = crc8_j1850(d[:7])
    if bad_crc:
        d[7] ^= 0xFF
    return bytes(d)


# ---------------------------------------------------------------- DBC

class Signal:
    def __init__(self, name, mux, start, length, intel, signed, factor, offset, vmin, vmax, unit):
        self.name, self.start, self.length = name, start, length
        self.is_mux = mux == "M"
        self.mux_value = int(mux[1:]) if mux and mux.startswith("m") else None
        self.intel, self.signed = intel, signed
        self.factor, self.offset, self.min, self.max, self.unit = factor, offset, vmin, vmax, unit
        self.values = {}

    def decode(self, data):
        if not self.intel:
            raise ValueError("Motorola byte order not supported: " + self.name)
        raw = (int.from_bytes(bytes(data).ljust(8, b"\0"), "little") >> self.start) & ((1 << self.length) - 1)
        if self.signed and raw >> (self.length - 1):
            raw -= 1 << self.length
        if self.factor == 1 and self.offset == 0:
            return raw
        return raw * self.factor + self.offset


class Message:
    def __init__(self, frame_id, name, dlc, sender):
        self.id, self.name, self.dlc, self.sender = frame_id, name, dlc, sender
        self.signals = []

    def decode(self, data):
        mux = None
        for s in self.signals:
            if s.is_mux:
                mux = s.decode(data)
        out = {}
        for s in self.signals:
            if s.mux_value is not None and s.mux_value != mux:
                continue
            out[s.name] = s.decode(data)
        return out


BO_RE = re.compile(r"^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+)")
SG_RE = re.compile(r"^\s*SG_\s+(\w+)\s*(M|m\d+)?\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*\(([^,]+),([^)]+)\)\s*"
                   r"\[([^|]+)\|([^\]]+)\]\s*\"([^\"]*)\"")
VAL_RE = re.compile(r"^VAL_\s+(\d+)\s+(\w+)\s+(.*);")


def parse_dbc(path):
    """{frame id: Message} from a Vector DBC file (BO_, SG_, VAL_)."""
    msgs = {}
    cur = None
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            m = BO_RE.match(line)
            if m:
                cur = Message(int(m.group(1)), m.group(2), int(m.group(3)), m.group(4))
                msgs[cur.id] = cur
                continue
            m = SG_RE.match(line)
            if m and cur is not None:
                cur.signals.append(Signal(m.group(1), m.group(2), int(m.group(3)), int(m.group(4)),
                                          m.group(5) == "1", m.group(6) == "-", float(m.group(7)),
                                          float(m.group(8)), float(m.group(9)), float(m.group(10)), m.group(11)))
                continue
            if not line.strip():
                cur = None
            m = VAL_RE.match(line)
            if m and int(m.group(1)) in msgs:
                pairs = re.findall(r'(-?\d+)\s+"([^"]*)"', m.group(3))
                for s in msgs[int(m.group(1))].signals:
                    if s.name == m.group(2):
                        s.values = {int(k): v for k, v in pairs}
    return msgs


def decode_frame(msgs, node_id, frame_id, data):
    """(name, {signal: value}) of a received frame; ids of node-dependent CANopen frames are mapped."""
    key = frame_id
    if frame_id == 0x700 + node_id:
        key = 0x700 + 0x10
    elif frame_id == 0x080 + node_id:
        key = 0x080 + 0x10
    m = msgs.get(key)
    if m is None:
        return "0x%03X" % frame_id, {"raw": bytes(data).hex()}
    vals = m.decode(data)
    for s in m.signals:
        if s.name in vals and s.values and vals[s.name] in s.values:
            vals[s.name] = s.values[vals[s.name]]
    return m.name, vals


# ---------------------------------------------------------------- buses

class UdpBus:
    def __init__(self, host, port, local_port):
        self.dest = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((host, local_port))
        self.sock.setblocking(False)
        self.send_errors = 0

    def send(self, frame_id, data):
        try:
            self.sock.sendto(RECORD.pack(frame_id, len(data), bytes(data).ljust(8, b"\0")), self.dest)
        except OSError:
            self.send_errors += 1  # box not listening yet: keep going

    def recv(self):
        out = []
        while True:
            try:
                pkt = self.sock.recv(4096)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            for i in range(0, len(pkt) - len(pkt) % 16, 16):
                can_id, dlc, data = RECORD.unpack_from(pkt, i)
                if dlc <= 8:
                    out.append((can_id, data[:dlc]))
        return out

    def close(self):
        self.sock.close()


class SocketCanBus:
    def __init__(self, channel):
        self.bus = None
        self.sock = None
        self.send_errors = 0
        try:
            import can  # python3-can
            self.can = can
            self.bus = can.interface.Bus(channel=channel, interface="socketcan")
        except ImportError:
            self.sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
            self.sock.bind((channel,))
            self.sock.setblocking(False)

    def send(self, frame_id, data):
        try:
            if self.bus is not None:
                self.bus.send(self.can.Message(arbitration_id=frame_id, data=bytes(data), is_extended_id=False))
            else:
                self.sock.send(RECORD.pack(frame_id, len(data), bytes(data).ljust(8, b"\0")))
        except Exception:  # tx queue full, interface down: counted, never fatal
            self.send_errors += 1

    def recv(self):
        out = []
        if self.bus is not None:
            while True:
                m = self.bus.recv(timeout=0)
                if m is None:
                    break
                if not m.is_error_frame and not m.is_remote_frame:
                    out.append((m.arbitration_id, bytes(m.data)))
        else:
            while True:
                try:
                    pkt = self.sock.recv(16)
                except (BlockingIOError, InterruptedError):
                    break
                can_id, dlc, data = RECORD.unpack(pkt)
                if not can_id & 0xE0000000:
                    out.append((can_id & 0x7FF, data[:min(dlc, 8)]))
        return out

    def close(self):
        if self.bus is not None:
            self.bus.shutdown()
        if self.sock is not None:
            self.sock.close()


# ---------------------------------------------------------------- pendant state

class Pendant:
    def __init__(self, args):
        self.position = POSITIONS["released"]
        self.pressed_until = {}  # button -> time its level drops
        self.counter = 0
        self.bad_crc = args.bad_crc
        self.stuck_counter = args.stuck_counter
        self.disagree = args.disagree
        self.silent = False
        self.press_s = args.press_s

    def press(self, name, now):
        self.pressed_until[name] = now + self.press_s

    def frame(self, now):
        buttons = 0
        for i, b in enumerate(BUTTONS):
            if self.pressed_until.get(b, -1.0) > now:
                buttons |= 1 << i
        if not self.stuck_counter:
            self.counter = (self.counter + 1) & 0x0F
        chan_b = self.position
        if self.disagree and self.position == POSITIONS["center"]:
            chan_b = POSITIONS["released"]
        return pendant_frame(self.position, chan_b, buttons, self.counter, self.bad_crc)

    def apply(self, word, now):
        if word in POSITIONS:
            self.position = POSITIONS[word]
        elif word in BUTTONS:
            self.press(word, now)
        elif word == "silent":
            self.silent = True
        elif word == "talk":
            self.silent = False
        elif word == "bad_crc":
            self.bad_crc = True
        elif word == "good_crc":
            self.bad_crc = False
        else:
            raise ValueError(word)


def parse_script(text):
    events = []
    words = set(POSITIONS) | set(BUTTONS) | {"silent", "talk", "bad_crc", "good_crc"}
    for tok in text.split():
        t, sep, word = tok.partition(":")
        try:
            tv = float(t)
        except ValueError:
            tv = -1.0
        if not sep or tv < 0 or word not in words:
            raise ValueError("bad script event '%s' (TIME:WORD, WORD in %s)" % (tok, "|".join(sorted(words))))
        events.append((tv, word))
    events.sort(key=lambda e: e[0])
    return events


# ---------------------------------------------------------------- display

def fmt_vals(vals):
    parts = []
    for k, v in vals.items():
        parts.append("%s=%s" % (k, ("%.4g" % v) if isinstance(v, float) else v))
    return " ".join(parts)


class Display:
    KEYS = {"c": "center", "r": "released", "p": "panic", "k": "record_point", "t": "record_toggle",
            "y": "play", "s": "stop", "x": "reset", "b": "bias"}

    def __init__(self):
        self.latest = {}
        self.emcy = []
        self.last_draw = 0.0

    def feed(self, name, vals, now):
        if name == "Emcy":
            self.emcy.append("%.2f %s" % (now, fmt_vals(vals)))
            self.emcy = self.emcy[-3:]
        self.latest[name] = vals

    def draw(self, pendant, now, bus):
        if now - self.last_draw < 0.1:
            return
        self.last_draw = now
        pos = [k for k, v in POSITIONS.items() if v == pendant.position][0]
        lines = ["\x1b[H\x1b[J wtp pendant  t=%.1f s  device=%s  bad_crc=%s  send_errors=%d" %
                 (now, pos, pendant.bad_crc, bus.send_errors),
                 " keys: c center, r release, p panic, k record_point, t record_toggle, y play, s stop,"
                 " x reset, b bias, e bad CRC, q quit", ""]
        for name in ("Heartbeat", "WTP_State", "WTP_Motion", "WTP_OpForce", "WTP_OpTorque", "WTP_Slot",
                     "WTP_C4gLink", "WTP_CanBus"):
            if name in self.latest:
                lines.append(" %-13s %s" % (name, fmt_vals(self.latest[name])))
        lines.append("")
        lines += [" EMCY " + e for e in self.emcy]
        sys.stdout.write("\r\n".join(lines) + "\r\n")
        sys.stdout.flush()


# ---------------------------------------------------------------- main

def main(argv=None):
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description="Simulated enabling-device / pendant unit of the wtp box.")
    ap.add_argument("--bus", choices=["socketcan", "udp"], default="udp")
    ap.add_argument("--channel", default="vcan0", help="SocketCAN interface")
    ap.add_argument("--host", default="127.0.0.1", help="udp: box address (loopback)")
    ap.add_argument("--port", type=int, default=11898, help="udp: the box's port (can.udp_port)")
    ap.add_argument("--local-port", type=int, default=0, help="udp: our port (default port + 1)")
    ap.add_argument("--dbc", default=os.path.join(here, "..", "board", "wtp.dbc"))
    ap.add_argument("--node-id", type=lambda s: int(s, 0), default=0x10)
    ap.add_argument("--script", help='events "TIME:WORD ..." (non-interactive)')
    ap.add_argument("--duration", type=float, help="s to run in script mode (default last event + 1)")
    ap.add_argument("--period-ms", type=float, default=10.0, help="pendant frame period")
    ap.add_argument("--press-s", type=float, default=0.1, help="how long a button is held")
    ap.add_argument("--bad-crc", action="store_true", help="send every frame with a wrong CRC")
    ap.add_argument("--stuck-counter", action="store_true", help="never advance the alive counter")
    ap.add_argument("--disagree", action="store_true", help="channel B stays released when A is center")
    ap.add_argument("--json", action="store_true", help="script mode: print received frames as JSON lines")
    ap.add_argument("--quiet", action="store_true", help="script mode: print nothing but the summary")
    args = ap.parse_args(argv)

    events = []
    if args.script is not None:
        try:
            events = parse_script(args.script)
        except ValueError as e:
            print("pendant.py: %s" % e, file=sys.stderr)
            return 2
    if args.period_ms <= 0 or args.press_s <= 0:
        print("pendant.py: --period-ms and --press-s must be > 0", file=sys.stderr)
        return 2
    interactive = args.script is None and sys.stdin.isatty() and sys.stdout.isatty()
    if args.script is None and not interactive and args.duration is None:
        print("pendant.py: not a terminal: give --script (and/or --duration)", file=sys.stderr)
        return 2
    try:
        msgs = parse_dbc(args.dbc)
    except OSError as e:
        print("pendant.py: cannot read DBC %s: %s" % (args.dbc, e), file=sys.stderr)
        return 2
    try:
        if args.bus == "udp":
            bus = UdpBus(args.host, args.port, args.local_port or args.port + 1)
        else:
            bus = SocketCanBus(args.channel)
    except Exception as e:  # no AF_CAN, no interface, port in use
        print("pendant.py: cannot open %s bus: %s" % (args.bus, e), file=sys.stderr)
        return 1

    duration = args.duration
    if duration is None and not interactive:
        duration = (events[-1][0] if events else 0.0) + 1.0
    pendant = Pendant(args)
    display = Display() if interactive else None
    counts = {}
    period = args.period_ms / 1000.0
    old_tty = None
    if interactive:
        import termios
        import tty
        old_tty = termios.tcgetattr(sys.stdin.fileno())
        tty.setcbreak(sys.stdin.fileno())
    t0 = time.monotonic()
    next_tx = t0
    ev = 0
    try:
        while True:
            now = time.monotonic() - t0
            if duration is not None and now >= duration:
                break
            while ev < len(events) and events[ev][0] <= now:
                pendant.apply(events[ev][1], now)
                ev += 1
            if interactive:
                r, _, _ = select.select([sys.stdin], [], [], 0)
                if r:
                    ch = sys.stdin.read(1)
                    if ch == "q":
                        break
                    if ch == "e":
                        pendant.bad_crc = not pendant.bad_crc
                    elif ch in Display.KEYS:
                        pendant.apply(Display.KEYS[ch], now)
            if time.monotonic() >= next_tx:
                if not pendant.silent:
                    bus.send(PENDANT_ID, pendant.frame(now))
                next_tx += period
                if next_tx < time.monotonic() - period:  # fell behind (suspended): no burst
                    next_tx = time.monotonic() + period
            for frame_id, data in bus.recv():
                name, vals = decode_frame(msgs, args.node_id, frame_id, data)
                counts[name] = counts.get(name, 0) + 1
                if display is not None:
                    display.feed(name, vals, now)
                elif not args.quiet:
                    if args.json:
                        print(json.dumps({"t": round(now, 4), "id": frame_id, "name": name, "signals": vals}))
                    else:
                        print("%.4f 0x%03X %s %s" % (now, frame_id, name, fmt_vals(vals)))
            if display is not None:
                display.draw(pendant, now, bus)
            sleep = min(next_tx - time.monotonic(), 0.002)
            if sleep > 0:
                time.sleep(sleep)
    except KeyboardInterrupt:
        pass
    finally:
        if old_tty is not None:
            import termios
            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, old_tty)
        bus.close()
    summary = " ".join("%s=%d" % kv for kv in sorted(counts.items()))
    print("pendant.py: received %s; send errors %d" % (summary or "nothing", bus.send_errors), file=sys.stderr)
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
